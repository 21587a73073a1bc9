"""`sbr-codegen audit [--out DIR] [--json] [--closed-loop-duration S]`: the paper's model
(Eqs 3-58) against the independent Lagrangian model, through the generated C functions.
Findings are reported, not failed: exit 0, or 2 on bad usage."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from sbr_codegen import atomic
from sbr_codegen.cli.args import out_folder, setting
from sbr_codegen.report import files, plots
from sbr_codegen.runtime import limits
from sbr_codegen.runtime.scenario import load_case

PROG = "sbr-codegen audit"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, help="write audit.md, audit.json and figures here")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--closed-loop-duration", type=setting("simulation", "duration"),
                   default=60.0, metavar="S",
                   help="duration of each closed-loop run [s] (default 60)")


def run(args: argparse.Namespace) -> int:
    # SymPy (the audit rebuilds variants of the model) loads here, not for every command.
    from sbr_codegen.report import audit_md
    from sbr_codegen.studies import audit

    source = f"--closed-loop-duration {args.closed_loop_duration:g}"
    sc = load_case(1).with_changes(source, duration=args.closed_loop_duration)
    limits.check(audit.closed_loop_work(sc), sc.limits, f"audit with {source}",
                 "use a shorter --closed-loop-duration")
    final = None if args.out is None else out_folder(args.out)
    t0 = time.perf_counter()
    result, extra = audit.compute(args.closed_loop_duration)
    if final is not None:
        with atomic.staged_folder(final) as out:
            files.save_figure(plots.pole_figure(extra["sweep"]), out / audit_md.FIGURES[0])
            files.save_figure(plots.large_angle_figure(extra["curves"]),
                              out / audit_md.FIGURES[1])
            files.write_json(out / "audit.json", result)
            atomic.write_text(out / "audit.md", audit_md.render(result, extra))
    if args.json:
        print(files.to_json(result), end="")
    else:
        print(audit_md.summary(result, extra["riders"]))
    where = f"; wrote {final / 'audit.md'}" if final is not None else ""
    print(f"{PROG}: done in {time.perf_counter() - t0:.1f} s{where}", file=sys.stderr)
    return 0
