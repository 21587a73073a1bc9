"""Calibration: the settings the paper leaves open, fitted to the numbers it reports.

One set of open settings (:mod:`~sbr_codegen.studies.calibration.open_settings`: yaw reference,
sampling time, EKF covariances, initial state, settling band) for all seven cases,
fitted by least squares on the log-ratios ours/paper of a chosen subset of claims
(:mod:`~sbr_codegen.studies.claims.catalog`):

1. *screen*: forward differences of every fitted row by every setting at the defaults
   (the sensitivity matrix), which splits the problem into independent blocks of rows
   and groups of settings;
2. *groups*, block by block, in :data:`GROUP_ORDER`: a seeded Latin hypercube over the
   group's box and local fits from its best points on runs cut to the rows' ranking
   horizons, then a trust-region fit (``scipy.optimize.least_squares``, finite-difference
   Jacobians as one batch of runs each) on full runs; then a joint fit of the block;
3. *what the rows cannot determine* (:mod:`~sbr_codegen.studies.calibration.flat`): flat directions
   from the Jacobian at the optimum in units of the paper's rounding, the EKF's exact
   scaling invariance, and the ranges that fit equally well, walked nonlinearly.

Coordinates: each setting maps to z in [0, 1] over its box (log10 for scales). Every
evaluation is a handful of compiled runs (deduplicated across cases, on C threads).
This module computes and returns data; it writes nothing.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from sbr_codegen.runtime.scenario import Scenario, load_case
from sbr_codegen.studies.calibration import flat as F
from sbr_codegen.studies.calibration.evaluate import (
    BudgetSpent,
    Evaluator,
    Problem,
    fd_points,
    jacobian,
    moved,
    tolerance,
    z_of,
)
from sbr_codegen.studies.calibration.open_settings import SETTINGS, setting_values
from sbr_codegen.studies.claims.catalog import Measure, claims_of

CASES = tuple(range(1, 8))
NOISE = 1e-6  # |d residual / dz| below this is rounding, not a dependence
BUDGET = 3000  # the search's evaluations at most (the analysis after it adds a few)
#: Search order: the sampling time first (it sets what every later run costs), the
#: EKF before the initial state and band (it shapes the ESMC runs those rows read).
#: Search order: the sampling time first (it sets what every later run costs), the
#: EKF before the initial state and band (it shapes the ESMC runs those rows read).
GROUP_ORDER = ("sampling", "ekf", "initial", "band", "yaw")

#: the default fit: the rows that depend on settings the paper leaves open (issue 16)
DEFAULT_FIT = (
    *(f"{n}.max_delta_difference" for n in range(2, 8)),
    "6.v_theta_difference_at_0_01s", "6.esmc_oscillation_end", "6.smc_oscillation_end",
    "1.ekf_M_R_fraction_at_0_5s", "1.ekf_L_r_fraction_at_0_5s", "1.ekf_convergence_time",
    "1.ekf_L_r_overshoot_pct", "5.ekf_convergence_time",
    *(f"4.table7_{k}" for k in ("initial_tilt", "max_deflection", "ss_error", "settling_time",
                                "undershoot", "v_initial", "v_max")),
    "4.smc_v_theta_initial",  # 9.8 V: with Table 7's 0.8 V, what fixes the initial state
)


def _local_fit(p: Problem, names: Sequence[str], rows: Sequence[str],
               start: dict[str, float], max_nfev: int, step: float = 0.02,
               ranking: bool = False) -> dict[str, float]:
    """Trust-region least squares over ``names`` on ``rows``, finite-difference Jacobians
    evaluated as one batch each (on runs cut to the ranking horizons with ``ranking``);
    returns the best point evaluated."""
    from scipy.optimize import least_squares

    best = [start, math.inf]
    cache: dict[bytes, np.ndarray] = {}

    def keep(v: dict[str, float], r: np.ndarray) -> None:
        if 0.5 * float(r @ r) < best[1]:
            best[:] = [v, 0.5 * float(r @ r)]

    def fun(z: np.ndarray) -> np.ndarray:
        v = moved(start, names, z)
        (r,) = p.residuals([v], rows, ranking)
        keep(v, r)
        cache[z.tobytes()] = r
        return r

    def jac(z: np.ndarray) -> np.ndarray:
        v = moved(start, names, z)
        pts, h = fd_points(v, names, step)
        rs = p.residuals(pts, rows, ranking)
        for vj, rj in zip(pts, rs, strict=True):
            keep(vj, rj)
        r0 = cache.get(z.tobytes())
        if r0 is None:
            r0 = fun(z)
        return np.stack([(rj - r0) / hj for rj, hj in zip(rs, h, strict=True)], axis=1)

    try:
        least_squares(fun, z_of(start, names), jac=jac, bounds=(0, 1), max_nfev=max_nfev,
                      x_scale=1.0)
    except BudgetSpent:
        pass
    return best[0] if best[1] < math.inf else start


def _latin_hypercube(rng: np.random.Generator, n: int, dim: int) -> np.ndarray:
    cells = np.stack([rng.permutation(n) for _ in range(dim)], axis=1)
    return (cells + rng.random((n, dim))) / n


def _group_search(p: Problem, names: list[str], rows: Sequence[str],
                  current: dict[str, float], rng: np.random.Generator, samples_per_dim: int,
                  iterations: int) -> dict[str, float]:
    """Global search over one group's box: a seeded Latin hypercube and local fits from
    its four best points, both on runs cut to the rows' ranking horizons (cheap), then a
    local fit on full runs from the best of those. Samples: ``samples_per_dim`` per
    setting (three times that for a single setting: a sampling time's rows are jagged).
    Where some row needs whole runs to rank, an eighth of that, and one local fit."""
    whole = any(p.ev.claims[k].ranking is None for k in rows)
    per_dim = max(2, samples_per_dim // 8) if whole else samples_per_dim
    n = 2 + per_dim * len(names) * (3 if len(names) == 1 else 1)
    pts = [current] + [moved(current, names, z) for z in
                       _latin_hypercube(rng, n, len(names))]
    order = np.argsort([float(r @ r) for r in p.residuals(pts, rows, ranking=True)])
    if whole:
        return _local_fit(p, names, rows, pts[int(order[0])], iterations)
    cheap = [_local_fit(p, names, rows, pts[int(i)], iterations, ranking=True)
             for i in order[:4]]
    best = int(np.argmin([float(r @ r) for r in p.residuals(cheap, rows)]))
    return _local_fit(p, names, rows, cheap[best], iterations)


def blocks(strength: np.ndarray, rows: Sequence[str], groups: Sequence[str], rel: float = 0.1
           ) -> list[tuple[list[str], list[str]]]:
    """Independent sub-problems: connected (rows, groups of settings), linked where a
    group's sensitivity is at least ``rel`` of the row's strongest (``strength``: rows x
    groups, max |d residual / dz| over the group's settings)."""
    link = (strength >= rel * strength.max(axis=1, keepdims=True)) & (strength > NOISE)
    for j in range(len(groups)):  # a group that moves some row joins its strongest row
        if strength[:, j].max() > NOISE and not link[:, j].any():
            link[np.argmax(strength[:, j]), j] = True
    seen, out = set(), []
    for i0 in range(len(rows)):
        if i0 in seen or not link[i0].any():
            continue
        rs, gs, todo = {i0}, set(), [("row", i0)]
        while todo:
            kind, i = todo.pop()
            for j in np.flatnonzero(link[i] if kind == "row" else link[:, i]):
                bag = gs if kind == "row" else rs
                if j not in bag:
                    bag.add(int(j))
                    todo.append(("group" if kind == "row" else "row", int(j)))
        seen |= rs
        out.append(([rows[i] for i in sorted(rs)], [groups[j] for j in sorted(gs)]))
    return out


@dataclass(frozen=True)
class Fit:
    rows: tuple[str, ...]
    names: tuple[str, ...]            # the settings offered to the fit
    active: tuple[str, ...]           # those the fitted rows depend on
    start: dict[str, float]
    values: dict[str, float]
    cost: float
    tolerances: dict[str, float]      # per row: how far it may move and fit equally well
    residuals: dict[str, float]
    measures: dict[str, Measure]
    sensitivity: np.ndarray           # rows x names at the start (d residual / dz)
    jacobian: np.ndarray              # rows x active at the optimum
    blocks: tuple[tuple[tuple[str, ...], tuple[str, ...]], ...]  # (rows, groups)
    flat: tuple[F.Flat, ...]
    ranges: dict[str, tuple[float, float]]   # setting -> (low, high) fitting equally well
    undetermined: tuple[str, ...]     # settings reported as ranges
    region: tuple[dict[str, float], ...]     # evaluated settings fitting equally well
    n_evals: int
    n_runs: int
    seconds: float


def fit(rows: Sequence[str], names: Sequence[str] | None = None, *,
        scenarios: dict[int, Scenario] | None = None, targets: dict[str, float] | None = None,
        seed: int = 0, threads: int = 2, budget: int = BUDGET, samples_per_dim: int = 30,
        progress: Callable[[str], None] | None = None,
        evaluated: Callable[[int], None] | None = None) -> Fit:
    """Fit the open settings ``names`` (default: all) to the claims ``rows``.

    ``targets`` replaces the paper's numbers (synthetic data for tests); ``scenarios``
    replaces the seven cases (e.g. shortened). At most about ``budget`` evaluations;
    ``progress`` is told each phase's end in a line, ``evaluated`` the number of
    evaluations each batch made.
    """
    t0 = time.perf_counter()
    say = progress or (lambda _msg: None)
    scenarios = scenarios or {n: load_case(n) for n in CASES}
    claims = claims_of(scenarios)
    if targets:
        claims.update({k: dataclasses.replace(claims[k], paper=v) for k, v in targets.items()})
    rows, names = tuple(rows), tuple(names or SETTINGS)
    for k in rows:
        if not claims[k].fittable:
            raise ValueError(f"{k} is a verdict or a bound, not a number: it cannot be fitted")
    start = setting_values(next(iter(scenarios.values())))
    ev = Evaluator(scenarios, claims, threads, evaluated=evaluated)
    p = Problem(ev, rows, budget)
    rng = np.random.default_rng(seed)
    tau = np.array([tolerance(claims[k]) for k in rows])
    _, S = jacobian(p, start, names, rows, step=0.05)
    say(f"screen: {ev.n_evals} evaluations, {ev.n_runs} runs")
    groups = [g for g in GROUP_ORDER if any(SETTINGS[n].group == g for n in names)]
    strength = np.stack([np.abs(S[:, [j for j, n in enumerate(names)
                                      if SETTINGS[n].group == g]]).max(axis=1)
                         for g in groups], axis=1)
    live = [g for j, g in enumerate(groups) if strength[:, j].max() > NOISE]
    parts = sorted(blocks(strength[:, [groups.index(g) for g in live]], rows, live),
                   key=lambda part: min(GROUP_ORDER.index(g) for g in part[1]))
    active = tuple(n for n in names if SETTINGS[n].group in live)
    current = dict(start)
    try:
        for b_rows, b_groups in parts:
            for group in b_groups:
                g_names = [n for n in active if SETTINGS[n].group == group]
                current = _group_search(p, g_names, b_rows, current, rng, samples_per_dim,
                                        iterations=5)
                say(f"  {group} ({', '.join(g_names)}): {ev.n_evals} evaluations, "
                    f"{ev.n_runs} runs")
            if len(b_groups) > 1:
                b_names = [n for n in active if SETTINGS[n].group in b_groups]
                current = _local_fit(p, b_names, b_rows, current, max_nfev=4)
            say(f"block of {len(b_rows)} rows, groups {', '.join(b_groups)}: "
                f"{ev.n_evals} evaluations, {ev.n_runs} runs")
    except BudgetSpent:
        say("evaluation budget spent")
    p.budget = ev.n_evals + 50 * len(names) + 20  # the analysis below always completes
    r, J = jacobian(p, current, active, rows, step=0.02)
    cost = 0.5 * float(r @ r)
    Jw = J / tau[:, None]  # rows in units of their rounding
    flat = F.flat_directions(Jw, active) + F.ekf_scaling(p, current, active, r, tau)
    F.probe(p, flat, active, Jw, current, r, tau)
    say(f"flat directions: {len(flat)}; ranges walked: {ev.n_evals} evaluations, "
        f"{ev.n_runs} runs")
    region = tuple(h[0] for h in p.history if np.max(np.abs(h[1] - r) / tau) <= 1.0)
    ranges = {n: F.setting_range(n, active, Jw, current, region) for n in names}
    for f in flat:  # the straight line along a flat direction, inside the box
        for n, (a, b) in F.extent(f, current).items():
            lo, hi = ranges[n]
            ranges[n] = (min(lo, a), max(hi, b))
    undetermined = tuple(n for n in names if n not in active or
                         SETTINGS[n].to_z(ranges[n][1]) - SETTINGS[n].to_z(ranges[n][0])
                         > F.UNDETERMINED_Z or any(f.exact and n in f.direction for f in flat))
    measures = next(h[2] for h in p.history if h[0] is current and h[2] is not None)
    ev.close()
    return Fit(rows, names, active, start, current, cost,
               {k: float(t) for k, t in zip(rows, tau, strict=True)},
               {k: float(x) for k, x in zip(rows, r, strict=True)}, measures, S, J,
               tuple((tuple(a), tuple(b)) for a, b in parts), flat, ranges, undetermined,
               region, ev.n_evals, ev.n_runs, time.perf_counter() - t0)
