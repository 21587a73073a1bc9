"""`sbr-codegen export --out DIR [--precision double|float] [--model paper] [--measure]`:
the ESMC controller step as a self-contained C99 package (see
:mod:`sbr_codegen.codegen.export`), with case 1's settings as its defaults."""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from sbr_codegen.bench.firmware import controller_settings, measure
from sbr_codegen.cli.args import UsageError, out_folder
from sbr_codegen.codegen import export
from sbr_codegen.report.export_md import timing_section
from sbr_codegen.runtime.scenario import load_case


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, required=True, help="output folder (replaced whole)")
    p.add_argument("--precision", choices=export.PRECISIONS, default="double",
                   help="the real type sbr_real (default double)")
    p.add_argument("--model", choices=export.CONTROLLER_MODELS, default="paper",
                   help="the model the controller is designed on (default paper)")
    p.add_argument("--measure", action="store_true",
                   help="compile, run and time the export here and write the numbers into "
                        "its README (the README then depends on this machine)")


def run(args: argparse.Namespace) -> int:
    out_folder(args.out)  # a usable path, then the export's own rule (replaced whole)
    try:
        export.check_out(args.out)
    except export.ExportError as exc:
        raise UsageError(f"sbr-codegen export: error: {exc}") from None
    settings = controller_settings(load_case(1))
    files = export.render(settings, args.precision, args.model)
    if args.measure:
        with tempfile.TemporaryDirectory() as tmp:
            folder = Path(tmp) / args.precision
            export.write_folder(folder, files)
            section = timing_section(measure({args.precision: folder}))
        files = export.render(settings, args.precision, args.model, measured=section)
    export.write_folder(args.out, files)
    print(f"wrote {args.out}: {', '.join(sorted(files))} ({args.precision}, model "
          f"{args.model})")
    return 0
