"""Evaluations for a calibration: claims measured under settings, as residuals.

:class:`Evaluator` runs the compiled rollouts a set of claims needs (deduplicated across
cases and points, on C threads) and measures the claims; :class:`Problem` turns them
into residuals (ln ours/paper) and remembers every full evaluation; :func:`jacobian`
takes forward differences in the settings' z coordinates, one batch per Jacobian.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from sbr_codegen.runtime import sim
from sbr_codegen.runtime.scenario import Scenario
from sbr_codegen.studies.calibration.open_settings import METRIC_SETTINGS, SETTINGS, with_settings
from sbr_codegen.studies.claims import FIG29
from sbr_codegen.studies.claims.catalog import Claim, Measure


class Evaluator:
    """Measures claims under given settings with as few compiled runs as possible: a
    run is shared by every case and point that asks for the same controller, rider,
    gains and run inputs (settings that only define metrics, like the settling band,
    are not run inputs); batches run on ``threads`` threads (the compiled rollout
    releases the GIL), ``chunk`` runs at a time to bound memory; ``evaluated`` is told
    the number of points each finished batch measured."""

    def __init__(self, scenarios: dict[int, Scenario], claims: dict[str, Claim],
                 threads: int = 2, chunk: int = 24,
                 evaluated: Callable[[int], None] | None = None):
        self.scenarios, self.claims, self.chunk = scenarios, claims, chunk
        self.evaluated = evaluated or (lambda _n: None)
        self.threads = max(1, threads)
        self.pool = ThreadPoolExecutor(self.threads)
        self.n_runs = 0
        self.n_evals = 0

    @staticmethod
    def _identity(sc: Scenario, rk: tuple, values: dict[str, float]) -> tuple:
        inputs = tuple(values[n] for n in SETTINGS if n not in METRIC_SETTINGS)
        if rk[0] == "fig29":
            return (*rk, tuple(sc.gains[rk[1]]), inputs)
        return rk[1], sc.rider.M_R, sc.rider.L_r, tuple(sc.gains[rk[1]]), inputs

    def _summaries(self, jobs: list[tuple[Scenario, tuple]]) -> list[dict[str, float]]:
        """Fig 29's runs (case 1's scenario with another rider): compiled batch summaries."""
        preps = []
        for sc, (_, ctrl, m, lr) in jobs:
            base = sc.with_changes(duration=min(FIG29.duration, sc.simulation.duration))
            preps.append(sim.prepare(base, ctrl, p_plant=base.plant_params(M_R=m, L_r=lr)))
        return sim.simulate_batch(preps, self.threads) if preps else []

    def measure(self, points: Sequence[dict[str, float]], keys: Sequence[str],
                ranking: bool = False) -> list[dict[str, Measure]]:
        """The claims ``keys`` at each point of settings. A run is as long as the longest
        horizon of the claims that read it (one step for an initial voltage); with
        ``ranking``, as long as their ranking horizons (a cheaper, approximate measurement
        to rank search points)."""
        horizon: dict[tuple, float | None] = {}
        for k in keys:
            c = self.claims[k]
            for rk in c.runs:
                h, old = (c.ranking if ranking else c.horizon), horizon.get(rk, 0.0)
                horizon[rk] = None if h is None or old is None else max(h, old)
        need = sorted(horizon, key=str)
        out: list[dict[str, Measure]] = []
        todo = list(points)
        while todo:
            batch, jobs, index = [], {}, []
            while todo and (not batch or len(jobs) + len(need) <= self.chunk):
                values = todo.pop(0)
                scs = {n: with_settings(sc, values) for n, sc in self.scenarios.items()}
                ids = {}
                for rk in need:
                    sc = scs[1 if rk[0] == "fig29" else rk[0]]
                    h = horizon[rk]
                    if h is not None and h < sc.simulation.duration:
                        sc = sc.with_changes(duration=max(h, sc.simulation.Ts))
                    ids[rk] = (*self._identity(sc, rk, values), sc.simulation.duration)
                    jobs.setdefault(ids[rk], (sc, rk))
                batch.append(scs)
                index.append(ids)
            full = {i: j for i, j in jobs.items() if j[1][0] != "fig29"}
            done = dict(zip(full, self.pool.map(lambda j: sim.simulate(j[0], j[1][1]),
                                                full.values()), strict=True))
            summary = [i for i, j in jobs.items() if j[1][0] == "fig29"]
            done.update(zip(summary, self._summaries([jobs[i] for i in summary]), strict=True))
            self.n_runs += len(jobs)
            out += [{k: self.claims[k].measure({rk: done[i] for rk, i in ids.items()}, scs)
                     for k in keys} for scs, ids in zip(batch, index, strict=True)]
            self.evaluated(len(batch))
        self.n_evals += len(points)
        return out

    def close(self) -> None:
        self.pool.shutdown()


def tolerance(claim: Claim) -> float:
    """The paper's rounding as a log-ratio: half a unit of the last printed digit
    (at least 1 %); half the scale for a reported 0."""
    if claim.kind == "zero":
        return 0.5
    digits = f"{abs(claim.paper):.10e}".split("e")[0].replace(".", "").rstrip("0")
    return math.log1p(max(0.01, 0.5 * 10 ** (1 - max(1, len(digits)))
                          * 10 ** math.floor(math.log10(abs(claim.paper))) / abs(claim.paper)))


class BudgetSpent(Exception):
    """The evaluation budget of a fit is spent."""


@dataclass
class Problem:
    """Residuals of claims under settings; remembers every evaluation of all ``rows``."""

    ev: Evaluator
    rows: tuple[str, ...]
    budget: int
    history: list = field(default_factory=list)  # (values, residuals, {row: Measure} | None)

    def residuals(self, points: Sequence[dict[str, float]], rows: Sequence[str] | None = None,
                  ranking: bool = False) -> list[np.ndarray]:
        """Residuals of ``rows`` (default: all) at each point; with ``ranking``, of runs
        cut to the rows' ranking horizons (for ranking only: not remembered)."""
        rows = tuple(self.rows if rows is None else rows)
        if self.ev.n_evals + len(points) > self.budget:
            raise BudgetSpent
        out = []
        for values, m in zip(points, self.ev.measure(points, rows, ranking), strict=True):
            r = np.array([self.ev.claims[k].residual(m[k]) for k in rows])
            if rows == self.rows and not ranking:
                self.history.append((values, r, m))
            out.append(r)
        return out


def moved(at: dict[str, float], names: Sequence[str], z: np.ndarray) -> dict[str, float]:
    return dict(at, **{n: SETTINGS[n].from_z(zi) for n, zi in zip(names, z, strict=True)})


def z_of(at: dict[str, float], names: Sequence[str]) -> np.ndarray:
    return np.clip([SETTINGS[n].to_z(at[n]) for n in names], 0.0, 1.0)


def fd_points(at: dict[str, float], names: Sequence[str], step: float
               ) -> tuple[list[dict[str, float]], np.ndarray]:
    """Forward-difference points (backward at the upper bound) and their signed steps."""
    z0 = z_of(at, names)
    h = np.where(z0 + step <= 1.0, step, -step)
    return [moved(at, names, z0 + h[j] * np.eye(len(names))[j])
            for j in range(len(names))], h


def jacobian(p: Problem, at: dict[str, float], names: Sequence[str], rows: Sequence[str],
             step: float) -> tuple[np.ndarray, np.ndarray]:
    """(residuals at ``at``, d residual / dz) by forward differences, one batch."""
    pts, h = fd_points(at, names, step)
    r = p.residuals([at, *pts], rows)
    return r[0], np.stack([(rj - r[0]) / hj for rj, hj in zip(r[1:], h, strict=True)], axis=1)
