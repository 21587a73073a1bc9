"""`sbr-codegen simulate --case N | --scenario FILE.toml [--out DIR]`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sbr_codegen.scenario import MODELS, ScenarioError, load, load_case


def add_arguments(p: argparse.ArgumentParser) -> None:
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--case", type=int, help="the paper's case 1-7")
    src.add_argument("--scenario", type=Path, help="a scenario TOML file")
    p.add_argument("--out", type=Path, help="output folder (default results/caseN)")
    p.add_argument("--duration", type=float, help="override the duration [s]")
    p.add_argument("--model", choices=MODELS, help="override the plant model")


def run(args: argparse.Namespace) -> int:
    from sbr_codegen import report

    try:
        sc = load_case(args.case) if args.case is not None else load(args.scenario)
        changes = {k: v for k, v in (("duration", args.duration), ("model", args.model))
                   if v is not None}
        sc = sc.with_changes(**changes) if changes else sc
    except ScenarioError as exc:
        print(f"sbr-codegen simulate: error: {exc}", file=sys.stderr)
        return 2
    out = args.out or Path("results") / (f"case{args.case}" if args.case else sc.name)
    summary = report.simulate_one(sc, out)
    for c in ("ESMC", "SMC"):
        m = summary[c]
        state = f"fell at t = {m['fell_at']:.3f} s" if m["fell"] else "upright"
        print(f"{c:<4}: {state}; max|theta_P| after {sc.sim['skip']:g} s = "
              f"{m['max_abs_theta_after_skip']}; initial v_theta = {m['v_theta_initial']:.3f} V")
    print(f"wrote {out}")
    return 0
