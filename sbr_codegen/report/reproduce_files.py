"""The files ``reproduce`` writes as its parts finish, each in the process or thread that
computed it: a case's figures and time series, case1.gif, the Fig 29 boundary's maps with
Fig 28."""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

from sbr_codegen.report import animation, files, plots
from sbr_codegen.runtime import sim
from sbr_codegen.runtime.scenario import Scenario
from sbr_codegen.runtime.sim import Run
from sbr_codegen.studies.claims import PAIR
from sbr_codegen.studies.reproduce import reproduction
from sbr_codegen.studies.reproduce.cases import CaseResult
from sbr_codegen.timing import PartTimes

#: The case figure of this process, redrawn for each case it writes (a forked worker makes
#: its own on its first case).
_case_figure = functools.cache(plots.CaseFigure)


def write_case(n: int, sc: Scenario, runs: dict[str, Run], res: CaseResult, times: PartTimes, *,
               out: Path, csv: bool, compress: bool) -> None:
    """A case's figures and time series, of ESMC and SMC (in the process that ran it)."""
    runs = {c: runs[c] for c in PAIR}  # the paper's Figs 18-27 and time series
    with times("figures"):
        files.save_figure(_case_figure().draw(runs, f"Case {n}: {sc.title}"),
                          out / f"case{n}_states.png")
        if res.paper.ekf_convergence_time is not None:
            files.save_figure(plots.ekf_figure(runs["ESMC"], (sc.rider.M_R, sc.rider.L_r),
                                               f"EKF, case {n} ({sc.title})"),
                              out / f"ekf_case{n}.png")
    with times("files"):
        files.write_timeseries(runs, out / f"case{n}", with_csv=csv, compress=compress)


def write_animation(sc: Scenario, res: CaseResult, times: PartTimes, *, out: Path) -> None:
    """case1.gif, the README's animation (SMC falling beside ESMC holding), drawn in this
    process while the workers run the other cases: from the first
    :data:`~sbr_codegen.report.animation.CASE_GIF_SECONDS` of case 1's ESMC and SMC runs,
    simulated again here (tens of ms; the same samples as the case's runs, which are
    deterministic) with the case's fall times: the frames the whole runs give."""
    with times("figures"):
        short = sc.with_changes(duration=min(animation.CASE_GIF_SECONDS, sc.simulation.duration))
        runs = {c: dataclasses.replace(sim.simulate(short, c), fell_at=res.metrics[c]["fell_at"])
                for c in PAIR}
        animation.save_case_gif(runs, sc, out / "case1.gif")


def write_boundary(grid: dict, times: PartTimes, *, out: Path) -> None:
    """The Fig 29 boundary's maps and figure, and Fig 28 (on the thread that located the
    boundary, while the cases run)."""
    with times("figures"):
        files.save_figure(plots.boundary_figure(grid["M_R"], grid["L_r"], grid["maps"]),
                          out / "sweep" / "sweep.png")
        files.save_figure(plots.rider_figure(reproduction.rider_geometry()), out / "fig28.png")
    with times("files"):
        files.write_sweep(out / "sweep", grid["M_R"], grid["L_r"], grid["maps"], grid["meta"])
