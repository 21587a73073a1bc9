"""The work and memory a command will take, estimated from its scenario before anything
runs, and refused beyond the scenario's ``[limits]`` in one line that gives the estimate.

The limits are settings of the scenario (section ``[limits]``, defaults in
``scenarios/defaults.toml`` with their reasons). A run of ``n = round(duration / Ts)``
controller periods costs ``n`` periods and ``n * (substeps + ekf_substeps)`` RK4 steps
(the plant's and the EKF prediction's; an engine plant's steps per period instead of
``substeps``, :func:`sbr_codegen.runtime.plants.steps_per_period`); keeping its
time series (``simulate``, ``reproduce``, ``audit``) costs :data:`KEPT_BYTES_PER_STEP`
per period, a run that keeps only its summary (sweeps, ``simulate --summary-only``) its
input signals only. Parts of a command that run one after another add their periods;
their memory is the largest part's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sbr_codegen.runtime import plants
from sbr_codegen.runtime.scenario import Limits, Scenario, ScenarioError

#: One controller period without the plant (SMC, EKF, driver) and one plant RK4 step on
#: one core, from `sbr-codegen bench` (2.04 µs per period with 4 substeps of 169 ns):
#: only for the "about ... of compute" in a refusal.
SECONDS_PER_STEP, SECONDS_PER_SUBSTEP = 1.4e-6, 0.17e-6
#: Memory per period of one run that keeps its time series: the series (x, u, S, the
#: estimates, the reference, t), their copies in the metrics and in the writers (NPZ, CSV,
#: figures). tracemalloc measures 400 B on `simulate` (60 s against 20 s); 1.5 x margin.
KEPT_BYTES_PER_STEP = 600.0
#: Memory per grid point of a sweep: 12 maps, their CSV and JSON text and the plan.
GRID_POINT_BYTES = 2000.0


@dataclass(frozen=True)
class Work:
    """What (part of) a command will do.

    Parameters
    ----------
    what : str
        The settings that size it, as a refusal names them.
    steps_per_run : float
        Controller periods of its longest run.
    substeps_per_run : float
        RK4 steps (plant and EKF) of its longest run.
    steps : float
        Periods summed over its runs.
    substeps : float
        RK4 steps summed over its runs.
    peak_bytes : float
        Memory it holds at once.
    grid_points : int, optional
        Points of a sweep grid (0: not a sweep).
    """

    what: str
    steps_per_run: float
    substeps_per_run: float
    steps: float
    substeps: float
    peak_bytes: float
    grid_points: int = 0


#: No work at all (a part of a command that does not run).
NOTHING = Work("nothing", 0.0, 0.0, 0.0, 0.0, 0.0)


def periods(sc: Scenario) -> float:
    """The periods of one run of ``sc``, round(duration / Ts).

    Parameters
    ----------
    sc : Scenario
        The scenario.

    Returns
    -------
    float
        As a float, so it never overflows (inf for absurd inputs).
    """
    n = sc.simulation.duration / sc.simulation.Ts
    return float(round(n)) if math.isfinite(n) else math.inf


def signal_bytes(sc: Scenario) -> float:
    """Memory of a run's input signals (:func:`sbr_codegen.runtime.sim.run_signals`).

    Parameters
    ----------
    sc : Scenario
        The scenario.

    Returns
    -------
    float
        Bytes: the reference (6 doubles a period), the noise (6) and the disturbances (3)
        when they are on.
    """
    r = sc.realism
    noise = any(r.noise_std)
    dist = any((r.disturbance_f_dp, r.disturbance_f_dl, r.disturbance_f_dr)) and \
        r.disturbance_duration > 0
    return periods(sc) * 8.0 * (6 + 6 * noise + 3 * dist)


def runs(sc: Scenario, n_runs: int, kept: int = 0, what: str | None = None) -> Work:
    """Runs of one scenario, one after another.

    Parameters
    ----------
    sc : Scenario
        The scenario of every run.
    n_runs : int
        How many runs.
    kept : int, optional
        How many of them hold their time series at the same time (0: summaries only).
    what : str, optional
        What a refusal calls them (default: the count, duration, Ts and substeps).

    Returns
    -------
    Work
        Their work and peak memory.
    """
    n, sim = periods(sc), sc.simulation
    plant = plants.steps_per_period(sc)
    rk4 = plant + sim.ekf_substeps
    what = what or (f"{n_runs} run{'s' * (n_runs != 1)} of simulation.duration = "
                    f"{sim.duration:g} s at Ts = {sim.Ts:g} s ({_count(n)} periods, "
                    f"{plant} + {sim.ekf_substeps} substeps)")
    return Work(what, n, n * rk4, n * n_runs, n * rk4 * n_runs,
                signal_bytes(sc) + kept * n * KEPT_BYTES_PER_STEP)


def grid(sc: Scenario, n_points: int, what: str) -> Work:
    """A sweep over a grid of riders, every controller of ``sc`` at every point.

    Parameters
    ----------
    sc : Scenario
        The sweep's scenario.
    n_points : int
        Grid points.
    what : str
        What a refusal calls the sweep.

    Returns
    -------
    Work
        Its work and peak memory (summaries only, plus the maps).
    """
    n_ctrl = len(sc.simulation.controllers)
    w = runs(sc, n_ctrl * n_points)
    return Work(f"{what} ({n_points:,} points x {n_ctrl} controllers, "
                f"{_count(w.steps_per_run)} periods each)",
                w.steps_per_run, w.substeps_per_run, w.steps, w.substeps,
                w.peak_bytes + n_points * GRID_POINT_BYTES, n_points)


def combine(what: str, *parts: Work) -> Work:
    """Parts that run one after another: periods add up, memory is the largest part's.

    Parameters
    ----------
    what : str
        What a refusal calls the whole.
    *parts : Work
        The parts.

    Returns
    -------
    Work
        The whole.
    """
    return Work(what, max(p.steps_per_run for p in parts),
                max(p.substeps_per_run for p in parts), sum(p.steps for p in parts),
                sum(p.substeps for p in parts), max(p.peak_bytes for p in parts),
                max(p.grid_points for p in parts))


def _count(x: float) -> str:
    return f"{x:.3g}" if math.isfinite(x) else "more than 1e308"


def _size(b: float) -> str:
    if not math.isfinite(b):
        return "more than 1e308 bytes"
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if b >= scale:
            return f"{b / scale:.3g} {unit}"
    return f"{b / 1e3:.3g} kB"


def _duration(s: float) -> str:
    if not math.isfinite(s):
        return "forever"
    for unit, scale in (("years", 3.15e7), ("days", 86400), ("h", 3600), ("min", 60)):
        if s >= scale:
            return f"{s / scale:.3g} {unit}"
    return f"{s:.2g} s"


def excess(work: Work, lim: Limits) -> list[str]:
    """The limits ``work`` exceeds.

    Parameters
    ----------
    work : Work
        The estimate.
    lim : Limits
        The scenario's ``[limits]``.

    Returns
    -------
    list of str
        One "estimate (limit ..., [limits] key)" per limit exceeded (empty: within all).
    """
    steps_s = work.steps * SECONDS_PER_STEP + work.substeps * SECONDS_PER_SUBSTEP
    checks = [
        (work.grid_points, lim.max_grid_points, "max_grid_points",
         f"{work.grid_points:,} grid points", f"{lim.max_grid_points:,}"),
        (work.steps_per_run, lim.max_steps_per_run, "max_steps_per_run",
         f"{_count(work.steps_per_run)} periods per run", f"{lim.max_steps_per_run:.3g}"),
        (work.substeps_per_run, lim.max_substeps_per_run, "max_substeps_per_run",
         f"{_count(work.substeps_per_run)} RK4 steps per run", f"{lim.max_substeps_per_run:.3g}"),
        (work.steps, lim.max_steps_per_command, "max_steps_per_command",
         f"{_count(work.steps)} periods in all (about {_duration(steps_s)} of compute on one core)",
         f"{lim.max_steps_per_command:.3g}"),
        (work.peak_bytes, lim.max_memory_gb * 1e9, "max_memory_gb",
         f"{_size(work.peak_bytes)} of memory", f"{lim.max_memory_gb:g} GB")]
    return [f"{text} (limit {shown}, [limits] {key})"
            for value, limit, key, text, shown in checks if not value <= limit]


def check(work: Work, lim: Limits, source: str, hint: str,
          memory_hint: str | None = None) -> None:
    """Refuse ``work`` if it exceeds any of ``lim``; return quietly otherwise.

    Parameters
    ----------
    work : Work
        The estimate.
    lim : Limits
        The scenario's ``[limits]``.
    source : str
        What the refusal names first (the scenario file, the command).
    hint : str
        What to do instead, ending the refusal.
    memory_hint : str, optional
        Added to ``hint`` when memory is the only limit exceeded.
    """
    over = excess(work, lim)
    if over:
        if memory_hint and all("max_memory_gb" in o for o in over):
            hint = f"{hint} or {memory_hint}"
        raise ScenarioError(f"{source}: {work.what} would take {'; '.join(over)}; {hint}")
