"""The largest motor inductance at which each controller still holds the upright.

The controllers and the EKF are designed on the paper's model, whose Eq 43 takes the
armature inductance L_i = 0; the plant ``paper_inductance`` keeps it (the currents lag the
voltages by tau = L_i / r). For each controller the scenario (by default the paper's
upper limit, 200 kg / 3 m, with case 4's gains, at its Ts = 1 ms) is run over a grid of
L_i, tenfold apart from tau = Ts / 10 up; the first inductance at which it falls brackets
the threshold with the last at which it held, and a bisection on log L_i narrows the
bracket to a relative width of ``rel_width``. The bisection assumes one threshold: the
grid is checked for it (every inductance below the bracket holds, every one above falls),
and a controller for which it does not hold says so (``monotone`` false). A controller
that falls at L_i = 0 already has no threshold (``holds_at_zero`` false).

Nothing is written here; the result is plain data (strict JSON).
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass

from sbr_codegen.runtime import sim
from sbr_codegen.runtime.controllers import REGISTRY
from sbr_codegen.runtime.manifest import PARAM_NAMES
from sbr_codegen.runtime.plants import inductance
from sbr_codegen.runtime.scenario import Scenario, load_case

#: The paper's upper limit (200 kg, 3 m) with gains both controllers hold it with.
CASE = 4
#: The grid: L_i from tau = Ts / 10, tenfold apart, this many points.
GRID_POINTS = 6
_R = PARAM_NAMES.index("r")


@dataclass(frozen=True)
class Threshold:
    """One controller's inductance threshold.

    Parameters
    ----------
    controller : str
        The controller.
    holds_at_zero : bool
        Whether it holds the scenario on the paper's model (L_i = 0).
    largest_holding, smallest_falling : float or None
        The bracket [H] after the bisection (None: no fall on the grid, or no hold).
    fell_at : float or None
        When it fell [s] at ``smallest_falling``.
    monotone : bool
        Whether the grid has one threshold (every L_i below holds, every one above falls).
    grid : list of list
        ``[L_i, fell_at or None]`` at each grid inductance (0 first).
    runs : int
        Closed-loop runs spent.
    """

    controller: str
    holds_at_zero: bool
    largest_holding: float | None
    smallest_falling: float | None
    fell_at: float | None
    monotone: bool
    grid: list
    runs: int


def grid(sc: Scenario, points: int = GRID_POINTS) -> list[float]:
    """The grid's inductances [H]: 0, then tau = L_i / r from Ts / 10, tenfold apart."""
    low = float(sc.simulation.Ts / 10 * sc.plant_params()[_R])
    return [0.0] + [low * 10.0 ** k for k in range(points)]


def _fell_at(sc: Scenario, controller: str, L_i: float) -> float | None:
    run = sim.simulate(sc.with_changes(model=inductance.MODEL).with_robot(L_i=L_i), controller)
    return run.fell_at


def threshold(sc: Scenario, controller: str, rel_width: float = 0.01,
              points: int = GRID_POINTS) -> Threshold:
    """The inductance threshold of one controller on one scenario.

    Parameters
    ----------
    sc : Scenario
        The scenario (its plant model is set to paper_inductance).
    controller : str
        The controller.
    rel_width : float, optional
        The bisection stops when smallest_falling / largest_holding <= 1 + rel_width.
    points : int, optional
        Grid points above L_i = 0.

    Returns
    -------
    Threshold
        The bracket, the grid, whether the grid has one threshold.
    """
    values = grid(sc, points)
    falls = [_fell_at(sc, controller, L) for L in values]
    rows = [[L, f] for L, f in zip(values, falls, strict=True)]
    first = next((k for k, f in enumerate(falls) if f is not None), None)
    n = len(values)
    if first is None or first == 0:
        return Threshold(controller, first != 0, None if first == 0 else values[-1], None,
                         falls[0], first is None or all(f is not None for f in falls), rows, n)
    monotone = all(f is not None for f in falls[first:])
    lo, hi, fell = values[first - 1], values[first], falls[first]
    while hi > lo * (1 + rel_width):
        mid = math.sqrt(lo * hi) if lo > 0 else hi / 2  # log bisection above 0
        f = _fell_at(sc, controller, mid)
        n += 1
        if f is None:
            lo = mid
        else:
            hi, fell = mid, f
    return Threshold(controller, True, lo, hi, fell, monotone, rows, n)


def compute(sc: Scenario | None = None, controllers: tuple[str, ...] | None = None,
            rel_width: float = 0.01, n_threads: int | None = None) -> dict:
    """Every controller's inductance threshold (threads: ctypes releases the GIL).

    Parameters
    ----------
    sc : Scenario, optional
        The scenario (default: case 4, the upper limit).
    controllers : tuple of str, optional
        The controllers (default: every controller of the registry).
    rel_width : float, optional
        The bisection's relative bracket width.
    n_threads : int, optional
        Threads (default: every core).

    Returns
    -------
    dict
        ``scenario``, ``Ts``, ``r`` [ohm], ``rel_width`` and ``thresholds`` (one per
        controller, :class:`Threshold` as a dict, with ``tau_over_Ts`` of its bracket).
    """
    sc = sc or load_case(CASE)
    controllers = controllers or tuple(REGISTRY)
    with ThreadPoolExecutor(n_threads or os.cpu_count() or 1) as pool:
        found = list(pool.map(lambda c: threshold(sc, c, rel_width), controllers))
    r, Ts = float(sc.plant_params()[_R]), sc.simulation.Ts

    def entry(t: Threshold) -> dict:
        tau = {k: None if v is None else v / r / Ts for k, v in
               (("largest_holding", t.largest_holding), ("smallest_falling", t.smallest_falling))}
        return {**asdict(t), "tau_over_Ts": tau}

    return {"scenario": sc.name, "title": sc.title, "Ts": Ts, "r": r,
            "duration": sc.simulation.duration, "rel_width": rel_width,
            "thresholds": [entry(t) for t in found]}
