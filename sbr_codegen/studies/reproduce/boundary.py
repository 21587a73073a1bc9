"""Where a controller stops holding the rider, found by bisection instead of the full grid:
data only, nothing written.

Fig 29 and Table 7's payload range are about the boundary between the riders a controller
holds and those it drops. Along each line of the grid over M_R (one per L_r) the outcome
is assumed to change **at most once** (heavier riders at the same height are the harder
ones, or, near the nominal rider the controllers assume, the easier ones; never an island
of falls between riders held on both sides). Each line then needs its two ends, and a
bisection between them where they differ: about 2 + log2(n) runs instead of n. The
outcome of every other point of the line is the one the bisection brackets it with; its
other summaries (fall time, settling time, peak voltage, estimates) are known only where a
run was made (``<controller>_ran``). ``tests/test_boundary.py`` checks the assumption
against the full grid (:func:`~sbr_codegen.studies.reproduce.sweep.sweep`, which `sbr-codegen
sweep` runs) on the Fig 29 grid and on Table 7's payload grids.
"""

from __future__ import annotations

import math

import numpy as np

from sbr_codegen.runtime import sim
from sbr_codegen.runtime.scenario import Scenario
from sbr_codegen.studies.reproduce.sweep import KEYS, run_runs


def max_runs(n_mr: int, n_lr: int) -> int:
    """Runs per controller at most: per L_r line both ends, then at most ceil(log2(n - 1))
    bisection steps (never more than the line's own points)."""
    return n_lr * min(n_mr, 2 + math.ceil(math.log2(max(n_mr - 1, 1))))


def locate(sc: Scenario, mr: np.ndarray, lr: np.ndarray, k_theta: dict[str, float], *,
           threads: int, progress=None) -> dict[str, np.ndarray]:
    """The maps of a sweep over ``mr`` x ``lr`` from the runs a bisection along M_R needs.

    Parameters
    ----------
    sc : Scenario
        The base scenario; every controller of ``sc.simulation.controllers`` is located.
    mr, lr : ndarray
        The grid's axes [kg], [m] (increasing).
    k_theta : dict
        K_theta replacing the scenario's for the controllers it names.
    threads : int
        C threads of each round's batch (every line of every controller advances by one
        bisection step per round, in one compiled batch).
    progress : callable, optional
        ``progress(runs_done, runs_at_most)`` after each round.

    Returns
    -------
    dict
        Arrays shaped [M_R][L_r] as :func:`~sbr_codegen.studies.reproduce.sweep.sweep`
        returns them: ``<c>_fell`` everywhere (run or bracketed), the other summaries
        where a run was made and NaN elsewhere, and ``<c>_ran`` (True where a run was made).
    """
    ctrls, n = sc.simulation.controllers, len(mr)
    out: dict[str, np.ndarray] = {}
    for c in ctrls:
        out.update({f"{c}_{k}": np.full((n, len(lr)), np.nan) for k in KEYS})
        out[f"{c}_fell"] = np.zeros((n, len(lr)), bool)
        out[f"{c}_ran"] = np.zeros((n, len(lr)), bool)
    open_: dict[tuple[str, int], tuple[int, int]] = {}  # line -> (lo, hi): ends unlike
    probes = [(c, j, i) for c in ctrls for j in range(len(lr)) for i in sorted({0, n - 1})]
    shared, done, at_most = sim.run_signals(sc), 0, len(ctrls) * max_runs(n, len(lr))
    first = True
    while probes:
        res = run_runs(sc, [(c, mr[i], lr[j]) for c, j, i in probes], k_theta, threads, shared)
        for k, (c, j, i) in enumerate(probes):
            out[f"{c}_ran"][i, j] = True
            for key in KEYS:
                out[f"{c}_{key}"][i, j] = res[key][k]
        done += len(probes)
        if progress:
            progress(done, at_most)
        if first:  # the two ends of each line: alike, the whole line is alike
            for c, j in dict.fromkeys((c, j) for c, j, _ in probes):
                fell = out[f"{c}_fell"][:, j]  # a view: filled in place
                if fell[0] == fell[-1]:
                    fell[:] = fell[0]
                else:
                    open_[(c, j)] = (0, n - 1)
        else:  # each probe between lo and hi halves its line's bracket
            for c, j, i in probes:
                lo, hi = open_[(c, j)]
                same = out[f"{c}_fell"][i, j] == out[f"{c}_fell"][lo, j]
                open_[(c, j)] = (i, hi) if same else (lo, i)
        first, probes = False, []
        for (c, j), (lo, hi) in list(open_.items()):
            if hi - lo > 1:
                probes.append((c, j, (lo + hi) // 2))
                continue
            fell = out[f"{c}_fell"][:, j]  # the change is between lo and hi = lo + 1
            fell[:hi], fell[hi:] = fell[lo], fell[hi]
            del open_[(c, j)]
    return out
