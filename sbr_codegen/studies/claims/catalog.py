"""The paper's reported numbers as claims that closed-loop runs are checked against.

A claim is one number or verdict of a case file's ``[paper]`` table (Results section,
Tables 1-7, Figs 16-17 and 29), keyed ``"<case>.<key>"`` (``"2.smc_stable"``,
``"3.max_delta_difference"``, ``"4.table7_settling_time"``). It names the runs it needs
and measures itself on them with the definitions of :mod:`sbr_codegen.runtime.metrics`:

- ``(case, controller)``: a full run of that case (:func:`sim.simulate`);
- ``("fig29", controller, M_R, L_r)``: a summary run (compiled batch) of case 1's
  scenario with that rider, ``FIG29.duration`` long (the grid of
  :data:`~sbr_codegen.studies.claims.paper.FIG29`, as the report's Fig 29 sweep; shorter if
  the case is), at case 1's low gains.

A measurement carries, besides the value, a positive ``fit`` number for least squares on
log-ratios where the value is undefined or flat (an estimate that never settles, an
overshoot that does not happen): ``fit`` continues it smoothly so a fit sees which way to go.
Nothing here writes files.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sbr_codegen.runtime import comparison, metrics
from sbr_codegen.runtime.scenario import Scenario
from sbr_codegen.runtime.sim import Run
from sbr_codegen.studies.claims.paper import FIG29, PAIR, Paper, kind_of, paper_of
from sbr_codegen.studies.claims.rules import TABLE7_SCALE, agrees

RunKey = tuple  # (case, controller) or ("fig29", controller, M_R, L_r)
#: claims settled early in a run (key prefix -> s): a global search may rank its samples
#: on runs cut there (the Tables' maxima over 60 s and x_wm at the end are not)
RANKING = {"ekf_convergence_time": 20.0, "ekf_": 10.0, "table7_": 10.0,
           "esmc_oscillation": 1.0, "smc_oscillation": 1.0, "v_theta_difference_at": 1.0}
#: claims that read the first sample only (their runs can stop after one step)
FIRST_SAMPLE = ("esmc_v_theta_initial", "smc_v_theta_initial", "initial_v_theta_difference",
                "table7_initial_tilt", "table7_v_initial")


@dataclass(frozen=True)
class Measure:
    """A claim measured on runs: ``value`` as reported; ``fit`` > 0 for the log-ratio."""

    value: float | bool | None
    fit: float | None = None


@dataclass(frozen=True)
class Claim:
    """One reported number, of a ``kind`` of :data:`~sbr_codegen.studies.claims.rules.KINDS`
    (judged by :func:`~sbr_codegen.studies.claims.rules.agrees`). Fitted as: "ratio", the
    log-ratio; "remaining", the first-order log-ratio of the error left,
    (paper - ours) / (1 - paper), smooth where the estimate crosses 1; "zero",
    |ours| / ``scale``; "bound" and "bool" are never fitted."""

    key: str
    paper: float | bool
    runs: tuple[RunKey, ...]
    measure: Callable[[dict[RunKey, object], dict[int, Scenario]], Measure]
    kind: str = "ratio"
    scale: float = 1.0
    label: str = ""
    horizon: float | None = None  # s of the runs the claim reads (None: all of them)
    ranking: float | None = None  # s of the runs enough to rank search points (None: all)

    def residual(self, m: Measure) -> float:
        """ln(ours/paper) (to first order, of the error left, for "remaining"); ours/scale
        for "zero". A value of the wrong sign (or 0) is continued smoothly: ours ->
        k ln(1 + e^(ours/k)) with k = 1 % of the paper's number (~ours where ours >> k)."""
        value = m.fit if m.fit is not None else m.value
        if self.kind == "zero":
            return abs(float(value)) / self.scale
        if not self.fittable:
            raise ValueError(f"{self.key} is a verdict or a bound: it is not fitted")
        ours, paper = float(value), float(self.paper)
        if self.kind == "remaining":  # ln of the error left, to first order: smooth at 1
            return (paper - ours) / (1 - paper)
        ours = math.copysign(1.0, paper) * ours  # same sign as the paper's: positive
        k = 0.01 * abs(paper)
        return math.log(max(_softplus(ours, k) if ours < 30 * k else ours, 1e-300) / abs(paper))

    def agrees(self, value) -> bool:
        """Reproduced, by the one rule of :func:`~sbr_codegen.studies.claims.rules.agrees`."""
        return agrees(self.kind, value, self.paper, self.scale)

    @property
    def fittable(self) -> bool:
        return self.kind not in ("bool", "bound")


# --- helpers --------------------------------------------------------------------------------

def _time_fit(t: np.ndarray, e: np.ndarray, band: float, settled: float | None) -> float:
    """A settling time, continued past the end of a run that never settles:
    t_end * |e_end| / band (>= t_end), so 'almost settled' is close to 'settled'."""
    if settled is not None:
        return max(settled, float(t[1] - t[0]))
    return float(t[-1]) * max(1.0, abs(float(e[-1])) / band)


def _softplus(y: float, k: float) -> float:
    """k ln(1 + e^(y/k)): ~y for y >> k, positive and smooth through 0."""
    return k * float(np.logaddexp(0.0, y / k))


def _span(r: Run) -> dict[str, np.ndarray]:
    n = len(r.u)
    return {"t": r.t[:n], "x": r.x[:n], "v_theta": r.u[:, 0]}


def _run_metrics(r: Run, sc: Scenario) -> dict:
    k = len(r.u)
    return metrics.run_metrics(r.t[:k], r.x[:k], r.u[:, 0], r.ref[:, 3], r.fell_at,
                               settle_band=sc.simulation.settle_band, skip=sc.simulation.skip,
                               theta_d=r.ref[:, 0])


# --- measurements ---------------------------------------------------------------------------

def _comparison(n: int, key: str):
    return lambda R, _: Measure(
        comparison.comparison_rows(_span(R[n, "ESMC"]), _span(R[n, "SMC"]))[key])


def _stable(n: int, ctrl: str):
    return lambda R, _: Measure(R[n, ctrl].fell_at is None)


def _initial_voltage(n: int, ctrl: str):
    return lambda R, _: Measure(float(R[n, ctrl].u[0, 0]))


def _v_theta_at(n: int, when: float):
    return lambda R, _: Measure(
        comparison.v_theta_difference_at(_span(R[n, "ESMC"]), _span(R[n, "SMC"]), when))


def _oscillation(n: int, ctrl: str):
    def measure(R, _):
        r = R[n, ctrl]
        return Measure(metrics.oscillation_end(r.t[:len(r.u)], r.u[:, 0]))
    return measure


def _ekf(n: int, what: str):
    """Figs 16-17 on the ESMC run of case n: fractions of the truth at 0.5 s, the time
    after which the estimates stay within 1 % of the truth (both at the upper limit; M_R
    alone at M_R = 0, where L_r has no effect, within 1 % of its initial error), the
    L_r overshoot in % of the truth."""
    def measure(R, scs):
        r, sc = R[n, "ESMC"], scs[n]
        truths = (sc.rider.M_R, sc.rider.L_r)
        if what in ("M_R", "L_r"):
            k = ("M_R", "L_r").index(what)
            return Measure(metrics.estimate_fraction_at(r.t, r.estimate[:, k], truths[k], 0.5))
        if what == "overshoot":
            m = metrics.ekf_metrics(r.t, r.estimate[:, 1], truths[1])
            signed = 100 * (float(r.estimate[:, 1].max()) - truths[1]) / truths[1]
            return Measure(m["overshoot_pct_of_truth"], _softplus(signed, 1.0))
        times, fits = [], []
        for k in ((0, 1) if truths[0] > 0 else (0,)):
            e = r.estimate[:, k] - truths[k]
            band = 0.01 * (abs(truths[k]) if truths[k] != 0 else abs(e[0]))
            settled = metrics.settling_time(r.t, e, band)
            times.append(settled)
            fits.append(_time_fit(r.t, e, band, settled))
        return Measure(None if None in times else max(times), max(fits))
    return measure


def _table7(n: int, what: str):
    """Table 7's "Proposed Work" row on the ESMC run of case n (metrics as the report's
    Table 7 section: max deflection after the first second, the settling band)."""
    def measure(R, scs):
        r, sc = R[n, "ESMC"], scs[n]
        if what == "initial_tilt":
            return Measure(abs(float(r.x[0, 0])))
        if what == "undershoot":
            return Measure(metrics.undershoot(r.x[:, 0], float(r.x[0, 1])))
        m = _run_metrics(r, sc)
        if what == "settling_time":
            k = len(r.u)
            return Measure(m["settling_time"], _time_fit(
                r.t[:k], r.x[:k, 0], sc.simulation.settle_band, m["settling_time"]))
        return Measure(m[what])
    return measure


def _fig29_runs(ctrl: str, axis: str, at: float, p: Paper) -> tuple[RunKey, ...]:
    """Runs along one axis of the Fig 29 grid (through the paper's point), at ``at``."""
    m_r, l_r = FIG29.axes(p)
    if axis == "M_R":
        return tuple(("fig29", ctrl, float(m), at) for m in m_r)
    return tuple(("fig29", ctrl, at, float(lr)) for lr in l_r)


def _first_fall(runs: tuple[RunKey, ...], axis: int):
    """The smallest M_R (axis 2) or L_r (axis 3) of ``runs`` at which the run fell."""
    def measure(R, _):
        fell = [rk[axis] for rk in runs if R[rk]["fell"]]
        return Measure(min(fell) if fell else None)
    return measure


#: [paper] key -> (controllers whose run of the case it needs, measure(n), label); the
#: kind of each claim is the paper model's (:func:`kind_of`).
_KEYS: dict[str, tuple] = {
    **{f"{c.lower()}_{key}": ((c,), (lambda n, f=f, c=c: f(n, c)), f"{label}, {c}")
       for c in PAIR for key, f, label in (
           ("stable", _stable, "stable"),
           ("v_theta_initial", _initial_voltage, "initial v_theta [V]"),
           ("oscillation_end", _oscillation, "oscillation stops [s]"))},
    **{key: (PAIR, (lambda n, key=key: _comparison(n, key)), f"{label} [{unit}]")
       for key, label, unit in comparison.COMPARISON_ROWS},
    "v_theta_difference_at_0_01s": (PAIR, lambda n: _v_theta_at(n, 0.01),
                                    "v_theta difference at 0.01 s [V]"),
    **{key: (("ESMC",), (lambda n, what=what: _ekf(n, what)), label)
       for key, what, label in (
           ("ekf_M_R_fraction_at_0_5s", "M_R", "Fig 16: M_R_hat / M_R at 0.5 s"),
           ("ekf_L_r_fraction_at_0_5s", "L_r", "Fig 16: L_r_hat / L_r at 0.5 s"),
           ("ekf_convergence_time", "time", "Figs 16-17: within 1 % from [s]"),
           ("ekf_L_r_overshoot_pct", "overshoot", "Fig 16: L_r_hat overshoot [%]"))},
    **{f"table7_{key}": (("ESMC",), (lambda n, what=what: _table7(n, what)),
                         f"Table 7: {label}") for key, what, label in (
        ("initial_tilt", "initial_tilt", "initial tilt [rad]"),
        ("max_deflection", "max_abs_theta_after_skip", "max deflection after 1 s"),
        ("ss_error", "steady_state_error", "steady-state error [rad]"),
        ("settling_time", "settling_time", "settling time [s]"),
        ("undershoot", "undershoot", "undershoot [rad]"),
        ("v_initial", "v_theta_initial", "initial control [V]"),
        ("v_max", "max_abs_v_theta", "maximum control [V]"))},
}


def _fig29(key: str, p: Paper) -> tuple[tuple[RunKey, ...], Callable, str]:
    """Fig 29 (case 1's low gains), on the grid lines through the paper's point: SMC falls
    from 120 kg at 2.7 m and from 2.7 m at 120 kg (the smallest grid value where it falls);
    ESMC stays up to 200 kg (at 2.7 m and at the grid's largest L_r)."""
    m0, l0 = p.fig29_smc_unstable_M_R, p.fig29_smc_unstable_L_r
    if key == "fig29_smc_unstable_M_R":
        runs = _fig29_runs("SMC", "M_R", l0, p)
        return runs, _first_fall(runs, 2), f"Fig 29: SMC falls from M_R [kg], {l0:g} m"
    if key == "fig29_smc_unstable_L_r":
        runs = _fig29_runs("SMC", "L_r", m0, p)
        return runs, _first_fall(runs, 3), f"Fig 29: SMC falls from L_r [m], {m0:g} kg"
    runs = _fig29_runs("ESMC", "M_R", l0, p) + _fig29_runs("ESMC", "M_R", max(FIG29.L_r), p)
    return runs, _first_fall(runs, 2), \
        f"Fig 29: ESMC falls from M_R [kg] (grid up to {max(FIG29.M_R):g} kg)"


def _claim(n: int, key: str, paper: Paper) -> Claim:
    """The claim of case n's [paper] key."""
    if key.startswith("fig29_"):
        runs, measure, label = _fig29(key, paper)
    else:
        ctrls, factory, label = _KEYS[key]
        runs, measure = tuple((n, c) for c in ctrls), factory(n)
    kind = kind_of(key)
    scale = TABLE7_SCALE if kind == "zero" else 1.0
    horizon = 0.0 if key in FIRST_SAMPLE else None
    ranking = horizon if horizon is not None else next(
        (t for prefix, t in RANKING.items() if key.startswith(prefix)), None)
    return Claim(f"{n}.{key}", getattr(paper, key), runs, measure, kind, scale, label,
                 horizon, ranking)


def claims_of(scenarios: dict[int, Scenario]) -> dict[str, Claim]:
    """Every claim in the cases' [paper] tables (``statement`` is prose, not a claim)."""
    papers = {n: paper_of(sc) for n, sc in scenarios.items()}
    return {f"{n}.{key}": _claim(n, key, p) for n, p in papers.items()
            for key in p.claims() if key != "statement"}
