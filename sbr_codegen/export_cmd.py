"""`sbr-codegen export --out DIR [--precision double|float] [--model paper] [--measure]`.

Writes the ESMC controller step as a self-contained C99 package (see
:mod:`sbr_codegen.codegen.export`), with case 1's settings as its defaults.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    from sbr_codegen.codegen.export import CONTROLLER_MODELS, PRECISIONS

    p.add_argument("--out", type=Path, required=True, help="output folder (replaced whole)")
    p.add_argument("--precision", choices=PRECISIONS, default="double",
                   help="the real type sbr_real (default double)")
    p.add_argument("--model", choices=CONTROLLER_MODELS, default="paper",
                   help="the model the controller is designed on (default paper)")
    p.add_argument("--measure", action="store_true",
                   help="compile and time the export here and write the numbers into its "
                        "README (the README's bytes then depend on this machine)")


def run(args: argparse.Namespace) -> int:
    from sbr_codegen.cli import UsageError
    from sbr_codegen.codegen import export as E
    from sbr_codegen.scenario import load_case

    try:
        E.check_out(args.out)
        settings = E.ControllerSettings.from_scenario(load_case(1))
        measured = None
        if args.measure:
            from sbr_codegen import export_bench

            figures = export_bench.measure(settings, (args.precision,), args.model)
            measured = export_bench.markdown(figures)
        names = E.export(args.out, settings, args.precision, args.model, measured)
    except E.ExportError as exc:
        raise UsageError(f"sbr-codegen export: error: {exc}") from None
    print(f"wrote {args.out}: {', '.join(names)} ({args.precision}, model {args.model})")
    return 0
