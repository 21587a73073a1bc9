"""`sbr-codegen reproduce [--out DIR] [--cases 1-7] [--duration S] [--controllers LIST]`: the
paper's seven cases with every controller (ESMC, SMC, LQR, ELQR, ...), Table 7 measured,
report.md, summary.json, the time series and the figures (of ESMC and SMC)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from sbr_codegen import atomic
from sbr_codegen.cli.args import (
    UsageError,
    case_list,
    controller_list,
    out_folder,
    positive_seconds,
)
from sbr_codegen.report import animation, files, plots, reproduce_md
from sbr_codegen.runtime.controllers import KNOWN
from sbr_codegen.runtime.scenario import CONTROLLERS, load_case
from sbr_codegen.studies import cases, table7


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    p.add_argument("--duration", type=positive_seconds,
                   help="override every case's duration [s]")
    p.add_argument("--cases", type=case_list, default=list(range(1, 8)),
                   help="cases to run, e.g. 1-7 or 1,4,7")
    p.add_argument("--controllers", type=controller_list,
                   help=f"controllers to run (default every one with gains: {','.join(KNOWN)}"
                        "); ESMC and SMC always, for the paper's comparison")


def run(args: argparse.Namespace) -> int:
    if args.controllers and not set(CONTROLLERS) <= set(args.controllers):
        raise UsageError(f"--controllers {','.join(args.controllers)}: reproduce needs "
                         f"{' and '.join(CONTROLLERS)} (the paper's comparison)")
    scenarios = {}
    for n in args.cases:  # default: every controller that has its gains (designed or set)
        sc = load_case(n)
        every = [c for c, k in KNOWN.items() if k.designed or c in sc.gains]
        scenarios[n] = sc.with_changes(controllers=args.controllers or every)
    if args.duration is not None:
        scenarios = {n: sc.with_changes(duration=args.duration) for n, sc in scenarios.items()}
    out = out_folder(args.out)
    t0 = time.perf_counter()
    last = [t0]  # when the previous case finished

    def write_case(n, sc, runs, res) -> None:
        runs = {c: runs[c] for c in CONTROLLERS}  # the paper's Figs 18-27 and time series
        files.save_figure(plots.case_figure(runs, f"Case {n}: {sc.title}"),
                          out / f"case{n}_states.png")
        if sc.paper.ekf_convergence_time is not None:
            files.save_figure(plots.ekf_figure(runs["ESMC"], (sc.rider.M_R, sc.rider.L_r),
                                               f"EKF, case {n} ({sc.title})"),
                              out / f"ekf_case{n}.png")
        files.write_timeseries(runs, out / f"case{n}")
        if n == 1:  # the README's animation: SMC falling beside ESMC holding
            animation.save_case_gif(runs, sc, out / "case1.gif")
        fell = ", ".join(f"{c} fell at {res[c]['fell_at']:.3f} s"
                         for c in sc.simulation.controllers if res[c]["fell"]) or "all upright"
        done, now = list(scenarios).index(n) + 1, time.perf_counter()
        print(f"[{done}/{len(scenarios)}] case {n}: {fell} ({now - last[0]:.2f} s)",
              file=sys.stderr, flush=True)
        last[0] = now

    summary = cases.reproduce(scenarios, args.duration, on_case=write_case)
    summary["table7"] = table7.measure(scenarios, summary["cases"])
    files.save_figure(plots.rider_figure(summary["fig28"]), out / "fig28.png")
    grid = summary.pop("sensitivity_grid")
    files.write_sweep(out / "sweep", grid["M_R"], grid["L_r"], grid["maps"], grid["meta"],
                      plots.sweep_figure(grid["M_R"], grid["L_r"], grid["maps"]))
    summary["elapsed_seconds"] = time.perf_counter() - t0
    files.write_json(out / "summary.json", {**summary, "cases": {
        str(n): r for n, r in summary["cases"].items()}})
    atomic.write_text(out / "report.md", reproduce_md.render(scenarios, summary["cases"], summary))
    print(f"wrote {out / 'report.md'} ({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
    return 0
