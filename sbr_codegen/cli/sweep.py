"""`sbr-codegen sweep --mr 0:250:26 --lr 0:3:16 --k-theta 2 --duration 10`: stability maps
of SMC and ESMC (or ``--controllers LIST``) over the rider's (M_R, L_r); C threads, or Dask
(``--scheduler ADDRESS``, ``--workers N``; ``pip install .[distributed]``)."""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from sbr_codegen import atomic
from sbr_codegen.cli import progress
from sbr_codegen.cli.args import (
    MAX_THREADS,
    UsageError,
    case_number,
    controller_list,
    grid,
    integer_in,
    out_folder,
    setting,
)
from sbr_codegen.cli.paths import scenario_file
from sbr_codegen.report import files, plots
from sbr_codegen.runtime import limits
from sbr_codegen.runtime.controllers import controller
from sbr_codegen.runtime.plants import REGISTRY as PLANTS
from sbr_codegen.runtime.scenario import load, load_case
from sbr_codegen.runtime.textfile import show
from sbr_codegen.studies.reproduce import sweep


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--mr", type=grid("rider", "M_R"), default="0:250:26",
                   help="M_R grid start:stop:count [kg]")
    p.add_argument("--lr", type=grid("rider", "L_r"), default="0:3:16",
                   help="L_r grid start:stop:count [m]")
    p.add_argument("--k-theta", type=setting("gains", "K_theta"), default=2.0,
                   help="K_theta of every controller that has one (SMC, ESMC)")
    p.add_argument("--controllers", type=controller_list,
                   help="controllers to run, e.g. ESMC,SMC,LQR,ELQR (default: the scenario's)")
    p.add_argument("--duration", type=setting("simulation", "duration"), default=10.0,
                   help="run length [s]")
    p.add_argument("--model", choices=PLANTS,
                   help="the plant (default the scenario's; mujoco: the MuJoCo twin)")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--case", type=case_number, default=1,
                     help="base scenario: paper case (default 1)")
    src.add_argument("--scenario", type=scenario_file,
                     help="base scenario TOML file, or a shipped one by name (slope5)")
    p.add_argument("--threads", type=integer_in(1, MAX_THREADS, "a number of C threads"),
                   default=min(os.cpu_count() or 1, MAX_THREADS), help="C threads")
    p.add_argument("--scheduler", help="Dask scheduler address (distributed run)")
    p.add_argument("--workers", type=integer_in(1, MAX_THREADS, "a number of Dask workers"),
                   help="start a Dask LocalCluster with N workers")
    p.add_argument("--out", type=Path, default=Path("results/sweep"), help="output folder")
    p.add_argument("--defaults", type=Path, metavar="FILE",
                   help="an overlay of defaults.toml, e.g. a calibration's calibrated.toml")


def run(args: argparse.Namespace) -> int:
    base = load(args.scenario, args.defaults) if args.scenario else \
        load_case(args.case, args.defaults)
    origin = f"--duration {args.duration:g}" + (
        f" --controllers {','.join(args.controllers)}" if args.controllers else "") + (
        f" --model {args.model}" if args.model else "")
    sc = base.with_changes(origin, duration=args.duration, **(
        {"controllers": args.controllers} if args.controllers else {}), **(
        {"model": args.model} if args.model else {}))
    what = f"--mr {args.mr.count} x --lr {args.lr.count} points"
    limits.check(sweep.work(sc, args.mr.count, args.lr.count, what), sc.limits,
                 f"{sc.source} with {origin}",
                 "use fewer grid points or a shorter --duration")
    final = out_folder(args.out)
    if args.scheduler is not None or args.workers is not None:
        try:
            import dask.distributed  # noqa: F401
        except ImportError:
            raise UsageError("--scheduler/--workers need Dask: pip install .[distributed]") \
                from None
    t0 = time.perf_counter()
    mr, lr = args.mr.values(), args.lr.values()
    try:
        with sweep.dask_client(args.scheduler, args.workers) as client, \
                progress.bar(mr.size * lr.size, "point") as points_bar:
            k_theta = {c: args.k_theta for c in sc.simulation.controllers
                       if "K_theta" in controller(c).gain_names}
            res = sweep.sweep(sc, mr, lr, k_theta, threads=args.threads, client=client,
                              progress=lambda done, _: points_bar.update(done - points_bar.n))
    except (OSError, TimeoutError) as exc:  # no scheduler at that address
        if args.scheduler is None:
            raise
        raise UsageError(f"--scheduler {show(args.scheduler)}: cannot connect ({exc})") \
            from None
    elapsed = time.perf_counter() - t0
    meta = {"k_theta": args.k_theta, "duration": args.duration, "base": sc.name,
            "elapsed_seconds": elapsed}
    with atomic.staged_folder(final) as out:
        files.write_sweep(out, mr, lr, res, meta, plots.sweep_figure(mr, lr, res))
    n = len(sc.simulation.controllers) * mr.size * lr.size
    print(f"{n} runs in {elapsed:.2f} s ({n / max(elapsed, 1e-9):.0f} runs/s); wrote {final}")
    return 0
