"""Calibration: the settings the paper leaves open, fitted to the numbers it reports.

One set of open settings (defaults.toml: yaw reference, sampling time, EKF covariances,
initial state, settling band) for all seven cases, fitted by least squares on the
log-ratios ours/paper of a chosen subset of claims (:mod:`sbr_codegen.claims`):

1. *screen*: forward differences of every fitted row by every setting at the start point
   (the sensitivity matrix: which paper number depends on which setting);
2. *groups*: for each group of settings (yaw, sampling, EKF, initial state, band) a seeded
   Latin-hypercube search over the group's box, then a local fit, on the rows it moves;
3. *joint*: a trust-region least-squares fit (``scipy.optimize.least_squares``, finite
   differences) of all settings on all fitted rows;
4. *flat directions*: the SVD of the Jacobian at the optimum; a direction along which
   crossing the whole box raises the cost by less than the paper's rounding tolerance is
   flat, and is probed (bisection) to find the range that fits equally well.

Coordinates: each setting maps to z in [0, 1] over its box (log10 for scales). Every
evaluation is a handful of compiled runs (deduplicated across cases, on C threads).
This module computes and returns data; it writes nothing.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import sim
from sbr_codegen.runtime.scenario import Scenario, load_case
from sbr_codegen.studies.claims import FIG29_DURATION, Claim, Measure, claims_of

CASES = tuple(range(1, 8))


@dataclass(frozen=True)
class OpenSetting:
    """A setting the paper leaves open, with the box the fit may search."""

    name: str
    group: str
    lo: float
    hi: float
    log: bool
    unit: str
    doc: str

    def to_z(self, v: float) -> float:
        if self.log:
            return (math.log10(v) - math.log10(self.lo)) / math.log10(self.hi / self.lo)
        return (v - self.lo) / (self.hi - self.lo)

    def from_z(self, z: float) -> float:
        z = min(max(float(z), 0.0), 1.0)
        if self.log:
            return 10 ** (math.log10(self.lo) + z * math.log10(self.hi / self.lo))
        return self.lo + z * (self.hi - self.lo)


_S = OpenSetting
OPEN_SETTINGS: tuple[OpenSetting, ...] = (
    _S("delta_amplitude", "yaw", 1e-3, 1.0, True, "rad", "amplitude of delta_d"),
    _S("delta_frequency", "yaw", 1e-2, 1.0, True, "Hz", "frequency of delta_d"),
    _S("Ts", "sampling", 5e-4, 1e-2, True, "s", "sampling time of SMC and EKF"),
    _S("P0_states", "ekf", 1e-12, 1e-2, True, "", "P0 of the six states"),
    _S("P0_M_R", "ekf", 1e-1, 1e5, True, "kg^2", "P0 of M_R"),
    _S("P0_L_r", "ekf", 1e-4, 1e2, True, "m^2", "P0 of L_r"),
    _S("Q_states", "ekf", 1e-20, 1e-6, True, "", "Q (per step) of the six states"),
    _S("Q_M_R", "ekf", 1e-8, 1e2, True, "kg^2", "Q (per step) of M_R"),
    _S("Q_L_r", "ekf", 1e-12, 1e0, True, "m^2", "Q (per step) of L_r"),
    _S("R_states", "ekf", 1e-16, 1e-2, True, "", "R of the six measured states"),
    _S("theta_p0", "initial", -1e-3, 1e-3, False, "rad", "initial theta_P"),
    _S("theta_p_dot0", "initial", -1e-2, 1e-2, False, "rad/s", "initial theta_P_dot"),
    _S("x_wm_dot0", "initial", -1.0, 1.0, False, "m/s", "initial x_wm_dot"),
    _S("settle_band", "band", 1e-7, 1e-3, True, "rad", "settling band of theta_P"),
)
SETTINGS = {s.name: s for s in OPEN_SETTINGS}
METRIC_SETTINGS = ("settle_band",)  # define metrics only: changing them needs no new run
#: a setting that can move more than this share of its box and fit equally well (along its
#: walked range, or along a flat direction across the box) is reported as undetermined
UNDETERMINED_Z = 0.25
PROFILE_Z = 0.05  # a linearised range wider than this share of the box is walked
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


# --- settings <-> scenarios ------------------------------------------------------------------

def setting_values(sc: Scenario) -> dict[str, float]:
    """The open settings of a scenario (its defaults)."""
    P0, Q, R = (np.diag(m) for m in (sc.ekf.P0, sc.ekf.Q, sc.ekf.R))
    return {"delta_amplitude": sc.reference.delta_amplitude,
            "delta_frequency": sc.reference.delta_frequency, "Ts": sc.simulation.Ts,
            "P0_states": float(P0[0]), "P0_M_R": float(P0[6]), "P0_L_r": float(P0[7]),
            "Q_states": float(Q[0]), "Q_M_R": float(Q[6]), "Q_L_r": float(Q[7]),
            "R_states": float(R[0]), "theta_p0": sc.initial.theta_p,
            "theta_p_dot0": sc.initial.theta_p_dot, "x_wm_dot0": sc.initial.x_wm_dot,
            "settle_band": sc.simulation.settle_band}


def overlay(values: dict[str, float]) -> dict[str, dict]:
    """The defaults overlay (TOML tables of defaults.toml) that sets these values."""
    v = values
    return {
        "simulation": {"Ts": v["Ts"], "settle_band": v["settle_band"]},
        "initial": {"theta_p": v["theta_p0"], "theta_p_dot": v["theta_p_dot0"],
                    "x_wm_dot": v["x_wm_dot0"]},
        "reference": {"delta_amplitude": v["delta_amplitude"],
                      "delta_frequency": v["delta_frequency"]},
        "ekf": {"P0_diag": [v["P0_states"]] * 6 + [v["P0_M_R"], v["P0_L_r"]],
                "Q_diag": [v["Q_states"]] * 6 + [v["Q_M_R"], v["Q_L_r"]],
                "R_diag": [v["R_states"]] * 6},
    }


def with_settings(sc: Scenario, values: dict[str, float]) -> Scenario:
    """``sc`` with the open settings replaced (validated; every other setting kept)."""
    o = overlay(values)
    ekf = {k.removesuffix("_diag"): np.diag(d) for k, d in o["ekf"].items()}
    return sc.with_changes(**o["simulation"], **o["initial"], **o["reference"], **ekf)


# --- evaluation ---------------------------------------------------------------------------------

class Evaluator:
    """Measures claims under given settings with as few compiled runs as possible: a
    run is shared by every case and point that asks for the same controller, rider,
    gains and run inputs (settings that only define metrics, like the settling band,
    are not run inputs); batches run on ``threads`` threads (the compiled rollout
    releases the GIL), ``chunk`` runs at a time to bound memory."""

    def __init__(self, scenarios: dict[int, Scenario], claims: dict[str, Claim],
                 threads: int = 2, chunk: int = 24):
        self.scenarios, self.claims, self.chunk = scenarios, claims, chunk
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
            base = sc.with_changes(duration=min(FIG29_DURATION, sc.simulation.duration))
            preps.append(sim.prepare(base, ctrl, p_plant=g.params(M_R=m, L_r=lr)))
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


# --- the fit ----------------------------------------------------------------------------------

class _BudgetSpent(Exception):
    pass


@dataclass
class _Problem:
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
            raise _BudgetSpent
        out = []
        for values, m in zip(points, self.ev.measure(points, rows, ranking), strict=True):
            r = np.array([self.ev.claims[k].residual(m[k]) for k in rows])
            if rows == self.rows and not ranking:
                self.history.append((values, r, m))
            out.append(r)
        return out


def _moved(at: dict[str, float], names: Sequence[str], z: np.ndarray) -> dict[str, float]:
    return dict(at, **{n: SETTINGS[n].from_z(zi) for n, zi in zip(names, z, strict=True)})


def _z(at: dict[str, float], names: Sequence[str]) -> np.ndarray:
    return np.clip([SETTINGS[n].to_z(at[n]) for n in names], 0.0, 1.0)


def _fd_points(at: dict[str, float], names: Sequence[str], step: float
               ) -> tuple[list[dict[str, float]], np.ndarray]:
    """Forward-difference points (backward at the upper bound) and their signed steps."""
    z0 = _z(at, names)
    h = np.where(z0 + step <= 1.0, step, -step)
    return [_moved(at, names, z0 + h[j] * np.eye(len(names))[j])
            for j in range(len(names))], h


def jacobian(p: _Problem, at: dict[str, float], names: Sequence[str], rows: Sequence[str],
             step: float) -> tuple[np.ndarray, np.ndarray]:
    """(residuals at ``at``, d residual / dz) by forward differences, one batch."""
    pts, h = _fd_points(at, names, step)
    r = p.residuals([at, *pts], rows)
    return r[0], np.stack([(rj - r[0]) / hj for rj, hj in zip(r[1:], h, strict=True)], axis=1)


def _local_fit(p: _Problem, names: Sequence[str], rows: Sequence[str],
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
        v = _moved(start, names, z)
        (r,) = p.residuals([v], rows, ranking)
        keep(v, r)
        cache[z.tobytes()] = r
        return r

    def jac(z: np.ndarray) -> np.ndarray:
        v = _moved(start, names, z)
        pts, h = _fd_points(v, names, step)
        rs = p.residuals(pts, rows, ranking)
        for vj, rj in zip(pts, rs, strict=True):
            keep(vj, rj)
        r0 = cache.get(z.tobytes())
        if r0 is None:
            r0 = fun(z)
        return np.stack([(rj - r0) / hj for rj, hj in zip(rs, h, strict=True)], axis=1)

    try:
        least_squares(fun, _z(start, names), jac=jac, bounds=(0, 1), max_nfev=max_nfev,
                      x_scale=1.0)
    except _BudgetSpent:
        pass
    return best[0] if best[1] < math.inf else start


def _latin_hypercube(rng: np.random.Generator, n: int, dim: int) -> np.ndarray:
    cells = np.stack([rng.permutation(n) for _ in range(dim)], axis=1)
    return (cells + rng.random((n, dim))) / n


def _group_search(p: _Problem, names: list[str], rows: Sequence[str],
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
    pts = [current] + [_moved(current, names, z) for z in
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
    link = (strength >= rel * strength.max(axis=1, keepdims=True)) & (strength > 0)
    for j in range(len(groups)):  # a group that moves some row joins its strongest row
        if strength[:, j].max() > 0 and not link[:, j].any():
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
class Flat:
    """A direction of the settings' z space along which the fit stays within tolerance."""

    direction: dict[str, float]   # setting -> component (unit vector in z)
    singular_value: float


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
    flat: tuple[Flat, ...]
    ranges: dict[str, tuple[float, float]]   # setting -> (low, high) fitting equally well
    undetermined: tuple[str, ...]     # settings reported as ranges
    region: tuple[dict[str, float], ...]     # evaluated settings fitting equally well
    n_evals: int
    n_runs: int
    seconds: float


def fit(rows: Sequence[str], names: Sequence[str] | None = None, *,
        scenarios: dict[int, Scenario] | None = None, targets: dict[str, float] | None = None,
        seed: int = 0, threads: int = 2, budget: int = 3000, samples_per_dim: int = 30,
        progress: Callable[[str], None] | None = None) -> Fit:
    """Fit the open settings ``names`` (default: all) to the claims ``rows``.

    ``targets`` replaces the paper's numbers (synthetic data for tests); ``scenarios``
    replaces the seven cases (e.g. shortened). At most about ``budget`` evaluations.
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
    ev = Evaluator(scenarios, claims, threads)
    p = _Problem(ev, rows, budget)
    rng = np.random.default_rng(seed)
    tau = np.array([tolerance(claims[k]) for k in rows])
    _, S = jacobian(p, start, names, rows, step=0.05)
    say(f"screen: {ev.n_evals} evaluations, {ev.n_runs} runs")
    groups = [g for g in GROUP_ORDER if any(SETTINGS[n].group == g for n in names)]
    strength = np.stack([np.abs(S[:, [j for j, n in enumerate(names)
                                      if SETTINGS[n].group == g]]).max(axis=1)
                         for g in groups], axis=1)
    live = [g for j, g in enumerate(groups) if strength[:, j].max() > 1e-6]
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
    except _BudgetSpent:
        say("evaluation budget spent")
    p.budget = ev.n_evals + 50 * len(names) + 20  # the analysis below always completes
    r, J = jacobian(p, current, active, rows, step=0.02)
    cost = 0.5 * float(r @ r)
    Jw = J / tau[:, None]  # rows in units of their rounding
    flat = _flat_directions(Jw, active)
    _probe(p, flat, active, Jw, current, r, tau)
    say(f"flat directions: {len(flat)}; ranges walked: {ev.n_evals} evaluations, "
        f"{ev.n_runs} runs")
    region = tuple(h[0] for h in p.history if np.max(np.abs(h[1] - r) / tau) <= 1.0)
    ranges = {n: _range(n, active, Jw, current, region) for n in names}
    for f in flat:  # the straight line along a flat direction, inside the box
        for n, (a, b) in _extent(f, current).items():
            lo, hi = ranges[n]
            ranges[n] = (min(lo, a), max(hi, b))
    undetermined = tuple(n for n in names if n not in active or
                         SETTINGS[n].to_z(ranges[n][1]) - SETTINGS[n].to_z(ranges[n][0])
                         > UNDETERMINED_Z)
    measures = next(h[2] for h in p.history if h[0] is current and h[2] is not None)
    ev.close()
    return Fit(rows, names, active, start, current, cost,
               {k: float(t) for k, t in zip(rows, tau, strict=True)},
               {k: float(x) for k, x in zip(rows, r, strict=True)}, measures, S, J,
               tuple((tuple(a), tuple(b)) for a, b in parts), flat, ranges, undetermined,
               region, ev.n_evals, ev.n_runs, time.perf_counter() - t0)


def _extent(f: Flat, at: dict[str, float]) -> dict[str, tuple[float, float]]:
    """Each setting's values along the straight line through ``at`` in a flat direction,
    as far as it runs inside the box: to first order, the rows cannot tell them apart."""
    names = list(f.direction)
    v, z = np.array([f.direction[n] for n in names]), _z(at, names)
    with np.errstate(divide="ignore", invalid="ignore"):
        up = float(np.min(np.where(v > 0, (1 - z) / v, np.where(v < 0, -z / v, np.inf))))
        down = float(np.min(np.where(v > 0, z / v, np.where(v < 0, (z - 1) / v, np.inf))))
    out = {}
    for n, zn, c in zip(names, z, v, strict=True):
        ends = sorted(SETTINGS[n].from_z(zn + c * t) for t in (-down, up))
        out[n] = (ends[0], ends[1])
    return out


def _range(n: str, active: Sequence[str], Jw: np.ndarray, at: dict[str, float],
           region: Sequence[dict[str, float]]) -> tuple[float, float]:
    """Values of setting n that fit equally well: the evaluated region's extent, widened
    by the linearised profile interval z +- sqrt((Jw^T Jw)^+_nn) over the determined
    directions (Jw: the Jacobian with each row divided by its rounding); the whole box
    for a setting the fitted rows do not depend on."""
    s = SETTINGS[n]
    if n not in active:
        return s.lo, s.hi
    _, sv, Vt = np.linalg.svd(Jw, full_matrices=False)
    keep = sv >= 1.0
    half = math.sqrt(float(np.sum((Vt[keep, list(active).index(n)] / sv[keep]) ** 2)))
    z = s.to_z(at[n])
    seen = [v[n] for v in region] + [s.from_z(z - half), s.from_z(z + half)]
    return min(seen), max(seen)


def _flat_directions(Jw: np.ndarray, names: Sequence[str]) -> tuple[Flat, ...]:
    """Unit directions v in z with |Jw v| < 1: crossing the whole box along v moves the
    fitted rows by less than their rounding (Jw: rows divided by their rounding)."""
    if not names:
        return ()
    _, s, Vt = np.linalg.svd(Jw, full_matrices=True)
    s = np.r_[s, np.zeros(Vt.shape[0] - len(s))]
    out = []
    for k in np.flatnonzero(s < 1.0):
        v = Vt[k] * np.sign(Vt[k][np.argmax(np.abs(Vt[k]))])
        out.append(Flat({n: float(c) for n, c in zip(names, v, strict=True) if abs(c) > 1e-3},
                        float(s[k])))
    return tuple(out)


def _pinv(A: np.ndarray) -> np.ndarray:
    """Least-squares inverse over the directions A moves by at least one rounding."""
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    keep = s >= 1.0
    return (Vt[keep].T / s[keep]) @ U[:, keep].T


def _probe(p: _Problem, flat: Sequence[Flat], names: Sequence[str], Jw: np.ndarray,
           at: dict[str, float], r0: np.ndarray, tau: np.ndarray) -> None:
    """Nonlinear checks of the ranges: walk each flat direction, and the profile of each
    setting whose linearised range is wide (the setting moves, the others follow), both
    ways towards the box edge while every fitted row stays within its rounding of the
    optimum. Accepted points join the history (and so the region)."""
    walks = [(np.array([f.direction.get(n, 0.0) for n in names]), _pinv(Jw), None)
             for f in flat]
    H = _pinv(Jw) @ _pinv(Jw).T  # (Jw^T Jw)^+ over the determined directions
    for j, n in enumerate(names):
        if 2 * math.sqrt(max(H[j, j], 0.0)) > PROFILE_Z and all(
                abs(f.direction.get(n, 0.0)) <= 0.3 for f in flat):
            d = H[:, j] / np.linalg.norm(H[:, j])
            others = np.eye(len(names))[:, [i for i in range(len(names)) if i != j]]
            walks.append((d, others @ _pinv(Jw @ others), j))
    for d, Jp, _ in walks:
        _walk(p, at, names, d, Jp, Jw, r0, tau)


def _walk(p: _Problem, at: dict[str, float], names: Sequence[str], v: np.ndarray,
          Jp: np.ndarray, Jw: np.ndarray, r0: np.ndarray, tau: np.ndarray,
          fractions: tuple[float, ...] = (0.125, 0.25, 0.5, 1.0), corrections: int = 2
          ) -> None:
    """Walk along +-v towards the box edge (to the given fractions of the room; after a
    step that fails, once halfway back, then stop). Only the rows v moves (|Jw| at least
    1 % of the row's largest) are evaluated; the valley may curve, so each step starts
    from the last accepted point and is pulled back by Gauss-Newton steps ``Jp`` (which
    leave the walked coordinate alone)."""
    z_at = _z(at, names)
    row_max = np.abs(Jw).max(axis=1) + 1e-300
    moved = np.abs(Jw[:, np.abs(v) > 0.05]).max(axis=1) >= 0.01 * row_max
    rows = [k for k, m in zip(p.rows, moved, strict=True) if m]
    if not rows:
        return
    Jp = Jp[:, moved]
    walks = []
    for d in (v, -v):
        with np.errstate(divide="ignore", invalid="ignore"):
            room = np.where(d > 0, (1 - z_at) / d, np.where(d < 0, -z_at / d, np.inf))
        walks.append({"d": d, "z": z_at, "t": 0.0, "room": float(np.min(room)),
                      "live": float(np.min(room)) > 1e-9})
    steps = [(frac, False) for frac in fractions]
    while steps:
        frac, retry = steps.pop(0)
        live = [w for w in walks if w["live"] and (w.get("retry") if retry else True)]
        if not live:
            continue
        targets = [0.5 * (w["t"] / w["room"] + w["failed"]) if retry else frac for w in live]
        pts = [np.clip(w["z"] + (f * w["room"] - w["t"]) * w["d"], 0, 1)
               for w, f in zip(live, targets, strict=True)]
        best = [(math.inf, z, None) for z in pts]
        for _ in range(1 + corrections):  # evaluate, then Gauss-Newton-correct
            rs = p.residuals([_moved(at, names, z) for z in pts], rows)
            dev = [(r - r0[moved]) / tau[moved] for r in rs]
            best = [min(b, (float(np.max(np.abs(e))), z, r), key=lambda x: x[0])
                    for b, z, r, e in zip(best, pts, rs, dev, strict=True)]
            if max(b[0] for b in best) <= 1.0:
                break
            pts = [np.clip(z - Jp @ e, 0, 1) for z, e in zip(pts, dev, strict=True)]
        for w, f, (worst, z, r) in zip(live, targets, best, strict=True):
            w["retry"] = False
            if worst <= 1.0:
                w["z"], w["t"] = z, f * w["room"]
                full = r0.copy()
                full[moved] = r
                p.history.append((_moved(at, names, z), full, None))
            elif retry:
                w["live"] = False
            else:  # one bisection towards the failed step, then stop
                w["failed"], w["retry"] = f, True
                steps.insert(0, (f, True))
