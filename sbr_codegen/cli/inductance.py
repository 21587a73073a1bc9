"""`sbr-codegen inductance [--case N | --scenario FILE] [--controllers LIST] [--duration S]
[--rel-width W] [--json]`: the largest motor inductance L_i at which each controller still
holds the scenario (by default the paper's upper limit with case 4's gains), the plant the
paper's model with its currents as states (paper_inductance). Prints the table; writes
nothing."""

from __future__ import annotations

import argparse
import sys
import time

from sbr_codegen.cli.args import UsageError, case_number, controller_list, setting
from sbr_codegen.cli.paths import scenario_file
from sbr_codegen.report import files, inductance_md
from sbr_codegen.runtime.scenario import load, load_case
from sbr_codegen.studies import inductance

PROG = "sbr-codegen inductance"


def _width(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not 1e-6 <= v <= 1.0:  # NaN fails too
        raise UsageError(f"{PROG}: error: argument --rel-width: {text!r} is not allowed; "
                         "expected a number from 1e-6 to 1")
    return v


def add_arguments(p: argparse.ArgumentParser) -> None:
    src = p.add_mutually_exclusive_group()
    src.add_argument("--case", type=case_number,
                     help=f"the paper's case 1-7 (default {inductance.CASE}: the upper limit)")
    src.add_argument("--scenario", type=scenario_file, help="a scenario TOML file, or a "
                     "shipped one by name (slope5)")
    p.add_argument("--controllers", type=controller_list,
                   help="controllers, e.g. ESMC,SMC (default: every controller)")
    p.add_argument("--duration", type=setting("simulation", "duration"),
                   help="override the duration [s] (a run holds if it does not fall in it)")
    p.add_argument("--rel-width", type=_width, default=0.01, metavar="W",
                   help="stop the bisection at a bracket this wide, relative (default 0.01)")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    sc = load(args.scenario) if args.scenario is not None else \
        load_case(args.case or inductance.CASE)
    if args.duration is not None:
        sc = sc.with_changes(f"--duration {args.duration:g}", duration=args.duration)
    t0 = time.perf_counter()
    result = inductance.compute(sc, args.controllers, args.rel_width)
    print(files.to_json(result) if args.json else inductance_md.render(result), end="")
    print(f"{PROG}: done in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0
