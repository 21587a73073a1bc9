"""`sbr-codegen crosscheck [--out DIR] [--json] [--duration S] [--cases LIST] [--threads N]`:
the MuJoCo twin beside the generated models (linearisations, open-loop steps, the seven
cases with every controller, the exported controller in the loop, the candidate
differences switched off one at a time); writes crosscheck.md, crosscheck.json, figures.
Needs the mujoco extra (exit 2 naming it where it is missing)."""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

from sbr_codegen import atomic
from sbr_codegen.cli import progress
from sbr_codegen.cli.args import MAX_THREADS, UsageError, case_list, integer_in, out_folder, setting
from sbr_codegen.report import files
from sbr_codegen.runtime import limits
from sbr_codegen.runtime.plants import engine_missing

PROG = "sbr-codegen crosscheck"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, help="write crosscheck.md, crosscheck.json and figures")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--duration", type=setting("simulation", "duration"),
                   help="every run's duration [s] (default the cases': 60)")
    p.add_argument("--cases", type=case_list, default=list(range(1, 8)),
                   help="cases to run, e.g. 1-7 or 1,5 (the firmware loop runs case 1)")
    p.add_argument("--threads", type=integer_in(1, MAX_THREADS, "a number of C threads"),
                   default=min(os.cpu_count() or 1, MAX_THREADS), help="C threads")


def _firmware(sc, tmp: Path):
    """Part 4: export the double controller here (codegen as a library), run it."""
    from sbr_codegen.bench.firmware import controller_settings
    from sbr_codegen.codegen import export
    from sbr_codegen.studies.crosscheck_firmware import firmware

    folder = tmp / "export"
    export.write_folder(folder, export.render(controller_settings(sc), "double", "paper"))
    return firmware(folder, sc)


def run(args: argparse.Namespace) -> int:
    why = engine_missing("mujoco")
    if why:
        raise UsageError(f"{PROG}: error: {why}")
    from sbr_codegen.report import crosscheck_md
    from sbr_codegen.studies import crosscheck

    scenarios = crosscheck.scenarios(args.duration, args.cases)
    origin = "defaults" if args.duration is None else f"--duration {args.duration:g}"
    first = next(iter(scenarios.values()))
    limits.check(crosscheck.work(scenarios), first.limits, f"crosscheck with {origin}",
                 "use a shorter --duration or fewer --cases")
    final = None if args.out is None else out_folder(args.out)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        fw = _firmware(scenarios[1], Path(tmp)) if 1 in scenarios else None
    with progress.bar(crosscheck.n_runs(scenarios), "run", quiet=args.json) as runs_bar:
        result = crosscheck.compute(scenarios, fw, args.threads, runs_bar.update)
    data = crosscheck_md.as_json(result)
    if final is not None:
        with atomic.staged_folder(final) as out:
            files.save_figure(crosscheck_md.open_loop_figure(result.responses),
                              out / crosscheck_md.FIGURES[0])
            if fw is not None:
                files.save_figure(crosscheck_md.firmware_figure(fw),
                                  out / crosscheck_md.FIGURES[1])
            files.write_json(out / "crosscheck.json", data)
            atomic.write_text(out / "crosscheck.md", crosscheck_md.render(result))
    if args.json:
        print(files.to_json(data), end="")
    else:
        print(crosscheck_md.summary(result))
    where = f"; wrote {final / 'crosscheck.md'}" if final is not None else ""
    print(f"{PROG}: done in {time.perf_counter() - t0:.1f} s{where}", file=sys.stderr)
    return 0
