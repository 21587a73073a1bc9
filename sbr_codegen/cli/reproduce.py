"""`sbr-codegen reproduce [--out DIR] [--cases 1-7] [--duration S] [--controllers LIST]
[--jobs N] [--csv] [--compress]`: the paper's seven cases with every controller (ESMC, SMC,
LQR, ELQR, ...), Table 7 measured, report.md, summary.json, the time series and the figures
(of ESMC and SMC); the cases run on N processes (default: every core), the Fig 29 boundary
in one more, forked first: the figure code (matplotlib) is imported after that fork, while
the boundary is being located."""

from __future__ import annotations

import argparse
import functools
import os
import sys
import time
from pathlib import Path

from sbr_codegen import atomic
from sbr_codegen.cli.args import (
    MAX_THREADS,
    UsageError,
    case_list,
    controller_list,
    integer_in,
    out_folder,
    setting,
)
from sbr_codegen.cli.options import add_sensors_argument, add_series_arguments
from sbr_codegen.runtime import limits
from sbr_codegen.runtime.controllers import REGISTRY
from sbr_codegen.runtime.plants import REGISTRY as PLANTS
from sbr_codegen.runtime.scenario import case_numbers, load_case
from sbr_codegen.studies import sensors
from sbr_codegen.studies.claims import PAIR
from sbr_codegen.studies.reproduce import reproduction, table7
from sbr_codegen.studies.reproduce.cases import CaseResult
from sbr_codegen.timing import PartTimes


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    p.add_argument("--duration", type=setting("simulation", "duration"),
                   help="override every case's duration [s]")
    p.add_argument("--cases", type=case_list, default=list(case_numbers()),
                   help="cases to run, e.g. 1-7 or 1,4,7")
    p.add_argument("--controllers", type=controller_list,
                   help=f"controllers to run (default every one with gains: {','.join(REGISTRY)}"
                        "); ESMC and SMC always, for the paper's comparison")
    p.add_argument("--model", choices=PLANTS,
                   help="the plant of every case (default the scenarios': paper; mujoco: the "
                        "MuJoCo twin, the mujoco extra)")
    p.add_argument("--jobs", type=integer_in(1, MAX_THREADS, "a number of processes"),
                   default=min(os.cpu_count() or 1, MAX_THREADS),
                   help="processes for the cases (default: one per core)")
    p.add_argument("--defaults", type=Path, metavar="FILE",
                   help="also run every case over this overlay of defaults.toml (e.g. a "
                        "calibration's calibrated.toml): a 'calibrated' column in the report")
    add_sensors_argument(p, "also run ESMC and SMC of every case with this sensor set "
                         "(imu_encoders: gyros, accelerometer, encoders; the controllers on "
                         "the EKF's estimate): which verdicts survive, in the report")
    add_series_arguments(p)


def run(args: argparse.Namespace) -> int:
    if args.controllers and not set(PAIR) <= set(args.controllers):
        raise UsageError(f"--controllers {','.join(args.controllers)}: reproduce needs "
                         f"{' and '.join(PAIR)} (the paper's comparison)")
    changes = {k: v for k, v in (("duration", args.duration), ("model", args.model))
               if v is not None}
    origin = " ".join(f"--{k} {v:g}" if isinstance(v, float) else f"--{k} {v}"
                      for k, v in changes.items()) or None
    scenarios = {}
    for n in args.cases:  # default: every controller that has its gains (designed or set)
        sc = load_case(n)
        every = [c for c, k in REGISTRY.items() if k.designed or c in sc.gains]
        scenarios[n] = sc.with_changes(origin, controllers=args.controllers or every,
                                       **changes)
    calibrated = {n: load_case(n, args.defaults).with_changes(
        origin, controllers=list(PAIR), **changes)
        for n in args.cases} if args.defaults else {}
    work = reproduction.reproduce_work(scenarios, args.duration, args.jobs)
    parts = [work, table7.work(scenarios)]
    sensed = sensors.with_sensors(scenarios, args.sensors) if args.sensors else {}
    for extra in (calibrated, sensed):
        if extra:
            parts.append(reproduction.reproduce_work(extra, args.duration, args.jobs))
    limits.check(limits.combine(f"{work.what} and Table 7", *parts),
                 next(iter(scenarios.values())).limits, f"reproduce with {origin or 'defaults'}",
                 "use a shorter --duration or fewer --cases")
    final = out_folder(args.out)
    t0 = time.perf_counter()
    sweep_process = reproduction.SweepProcess(args.duration, next(iter(scenarios.values()))
                                              .simulation.model)
    with sweep_process:
        return _run(args, scenarios, calibrated, sensed, final, t0, sweep_process)


def _run(args: argparse.Namespace, scenarios: dict, calibrated: dict, sensed: dict,
         final: Path, t0: float, sweep_process: reproduction.SweepProcess) -> int:
    """:func:`run` from the cases' start: everything but the Fig 29 sweep, then the report."""
    # The report's writers (matplotlib: about 0.4 s of imports) and the progress bar (tqdm,
    # importlib.metadata) only now, with the sweep's process forked and at work beside.
    from sbr_codegen.cli import progress
    from sbr_codegen.report import files, reproduce_files, reproduce_md
    times = PartTimes()

    def done(n: int, res: CaseResult, seconds: float) -> None:
        sc = scenarios[n]
        fell = ", ".join(f"{c} fell at {res.metrics[c]['fell_at']:.3f} s"
                         for c in sc.simulation.controllers if res.fell(c)) or "all upright"
        i = list(scenarios).index(n) + 1
        progress.say(cases_bar, f"[{i}/{len(scenarios)}] case {n}: {fell} ({seconds:.2f} s in "
                     f"its process, {time.perf_counter() - t0:.1f} s so far)")
        cases_bar.update()
        if n == 1:  # here, while the workers go on with the other cases
            reproduce_files.write_animation(sc, res, times, out=out)

    with atomic.staged_folder(final) as out, progress.bar(len(scenarios), "case") as cases_bar:
        on_case = functools.partial(reproduce_files.write_case, out=out, csv=args.csv,
                                    compress=args.compress)
        on_sweep = functools.partial(reproduce_files.write_boundary, out=out)
        rep = reproduction.reproduce(scenarios, args.duration, on_case=on_case, on_done=done,
                                     on_sweep=on_sweep, workers=args.jobs, times=times,
                                     sweep_process=sweep_process)
        if calibrated:  # the 'calibrated' column: ESMC and SMC over the overlay
            rep.calibrated = {"defaults": str(args.defaults), **reproduction.rerun(calibrated)}
        if sensed:  # ESMC and SMC with the sensor set: which verdicts survive
            with times("simulate"):
                rep.sensors = sensors.rerun(sensed)
        with times("files"):
            rep.extra = {"elapsed_seconds": time.perf_counter() - t0,
                         "profile_seconds": dict(times.seconds)}  # summed over the processes
            files.write_json(out / "summary.json", rep.to_json())
            atomic.write_text(out / "report.md", reproduce_md.render(scenarios, rep))
    parts = ", ".join(f"{k} {v:.2f}" for k, v in times.seconds.items())
    print(f"wrote {final / 'report.md'} ({time.perf_counter() - t0:.1f} s; seconds per part, "
          f"summed over {min(args.jobs, len(scenarios))} processes: {parts})", file=sys.stderr)
    return 0
