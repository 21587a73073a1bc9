"""One case of the reproduction as data: the scenario's controllers (the paper's ESMC and SMC,
and LQR, ELQR, ... when selected) with every metric, the verdicts against the paper's numbers,
the EKF convergence (Figs 16-17), the R alternative and the Table 7 row. Nothing is written.

Every verdict is :func:`sbr_codegen.studies.claims.agrees`'s (the kind of each claim comes
from the paper model :class:`~sbr_codegen.studies.claims.Paper`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from sbr_codegen.runtime import comparison, metrics, sim
from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime.scenario import Scenario
from sbr_codegen.studies.claims import PAIR, Paper, Verdict, agrees, judge, kind_of, paper_of
from sbr_codegen.studies.claims.rules import ekf_figure_reproduced
from sbr_codegen.timing import PartTimes

NOMINAL_M_R, NOMINAL_L_R = (float(g.NOMINAL[i]) for i in g.ESTIMATED_INDEX)  # the nominal rider
UPPER_CASE, LOWER_CASE = 1, 5  # cases whose ESMC run shows the EKF (Figs 16, 17)
R_ALTERNATIVE = 1e-6  # (1e-3 rad or m)^2: an IMU/odometry-grade measurement variance
EKF_KEYS = ("truth", "initial", "fraction_at_0.5s", "time_within_4pct", "time_within_1pct",
            "overshoot_pct", "final_error")
FELL_NOTE = "a run fell: differences are over the common span only"


@dataclass
class CaseResult:
    """What one case gives: per controller its metrics (:mod:`sbr_codegen.runtime.metrics`,
    each None with its reason under ``null_reasons``), the EKF's convergence (from ESMC's run),
    the ESMC-SMC comparison of Tables 1-6 (when both ran), the verdicts against the paper and,
    where the paper quotes the EKF (Figs 16-17), the EKF verdicts."""

    metrics: dict[str, dict]
    paper: Paper
    ekf: dict | None = None
    comparison: dict | None = None
    verdicts: dict[str, Verdict] = field(default_factory=dict)
    ekf_verdicts: dict | None = None

    def fell(self, controller: str) -> bool:
        return bool(self.metrics[controller]["fell"])

    def to_json(self) -> dict:
        """The case's entry of ``summary.json`` (controllers by name, then the rest)."""
        out: dict = dict(self.metrics)
        for name in ("ekf", "comparison"):
            if getattr(self, name) is not None:
                out[name] = getattr(self, name)
        out["verdicts"] = {k: v.to_json() for k, v in self.verdicts.items()}
        out["paper"] = self.paper.claims()
        if self.ekf_verdicts is not None:
            out["ekf_verdicts"] = self.ekf_verdicts
        return out


def _riders(sc: Scenario) -> tuple[tuple[str, float], ...]:
    return ("M_R", sc.rider.M_R), ("L_r", sc.rider.L_r)


def ekf_convergence(run: sim.Run, sc: Scenario) -> dict[str, dict]:
    """Convergence of the EKF's M_R and L_r estimates towards the true rider."""
    out = {}
    for k, (name, truth) in enumerate(_riders(sc)):
        est = run.estimate[:, k]
        m = metrics.ekf_metrics(run.t, est, truth)
        m["fraction_at_0.5s"] = metrics.estimate_fraction_at(run.t, est, truth, 0.5)
        if m["fraction_at_0.5s"] is None:
            m["null_reasons"]["fraction_at_0.5s"] = "the truth is 0" if truth == 0 else \
                "the run ended before 0.5 s" if run.t[-1] < 0.5 else metrics.OVERFLOW
        out[name] = {**m, "truth": truth, "initial": float(est[0])}
    return out


def controller_metrics(r: sim.Run, sc: Scenario) -> dict:
    """Every metric of :func:`runtime.metrics.run_metrics` of one run, and its length (a run
    that fell during its first period has no sample: its metrics are None)."""
    n = len(r.u)
    m = metrics.run_metrics(r.t[:n], r.x[:n], r.u[:, 0], r.ref[:, 3], r.fell_at,
                            settle_band=sc.simulation.settle_band, skip=sc.simulation.skip,
                            theta_d=r.ref[:, 0])
    m["x_wm_end"] = float(r.x[-1, 2])  # the last state (after the last control)
    m["null_reasons"].pop("x_wm_end", None)
    m["steps"] = n
    if r.z_valid is not None:  # a sensor set's run: the readings its EKF skipped
        m["skipped"] = r.skipped
    return m


def run_scenario(sc: Scenario, times: PartTimes | None = None
                 ) -> tuple[dict[str, sim.Run], CaseResult]:
    """The scenario's controllers (``simulation.controllers``) on one scenario, with every
    metric and the verdicts against its ``[paper]`` claims (``times`` gets the seconds of
    the parts "simulate" and "metrics")."""
    times = times or PartTimes()
    paper = paper_of(sc)  # a bad [paper] table is refused before anything runs
    with times("simulate"):
        runs = {c: sim.simulate(sc, c) for c in sc.simulation.controllers}
    with times("metrics"):
        res = CaseResult({c: controller_metrics(r, sc) for c, r in runs.items()}, paper)
        if "ESMC" in runs:
            res.ekf = ekf_convergence(runs["ESMC"], sc)
        if set(PAIR) <= runs.keys():
            res.comparison = _comparison(runs)
        res.verdicts = verdicts(paper, res)
    return runs, res


def _comparison(runs: dict[str, sim.Run]) -> dict:
    pair = {c: {"t": r.t[:len(r.u)], "x": r.x[:len(r.u)], "v_theta": r.u[:, 0]}
            for c, r in runs.items()}
    out = comparison.comparison_rows(pair["ESMC"], pair["SMC"])
    out["v_theta_difference_at_0.01s"] = at = comparison.v_theta_difference_at(
        pair["ESMC"], pair["SMC"], 0.01)
    if at is None:
        out["null_reasons"]["v_theta_difference_at_0.01s"] = "a run ended before 0.01 s"
    return out


def run_summary(sc: Scenario) -> CaseResult:
    """The scenario's controllers keeping no time series (``simulate --summary-only``): what
    the rollouts' online summaries give; the metrics that need a time series are None
    (reason: summary-only)."""
    paper, out = paper_of(sc), {}
    ekf = None
    for c in sc.simulation.controllers:
        s = sim.summarize(sc, c)
        out[c] = metrics.summary_metrics(
            s, sim.fell_time(sc, s["steps_done"]), Ts=sc.simulation.Ts,
            settle_band=sc.simulation.settle_band, skip=sc.simulation.skip)
        out[c]["steps"] = int(s["steps_done"])
        if c == "ESMC":
            ekf = _final_estimates(sc, s["steps_done"] * sc.simulation.Ts,
                                   (s["M_R_hat"], s["L_r_hat"]))
    res = CaseResult(out, paper, ekf=ekf)
    if set(PAIR) <= out.keys():
        keys = [k for k, _, _ in comparison.COMPARISON_ROWS] + ["v_theta_difference_at_0.01s"]
        res.comparison = metrics.with_reasons(dict.fromkeys(keys),
                                              dict.fromkeys(keys, metrics.SUMMARY_ONLY))
    res.verdicts = verdicts(paper, res)
    return res


def _final_estimates(sc: Scenario, t_end: float, est: tuple[float, float]) -> dict:
    """:func:`ekf_convergence` of a run that kept only its final estimates."""
    out = {}
    for k, (name, truth) in enumerate(_riders(sc)):
        m = metrics.ekf_metrics(np.array([t_end]), np.array([est[k]]), truth)
        m["fraction_at_0.5s"] = None
        for key in [key for key in m if key not in ("final_error", "final_error_pct",
                                                     "null_reasons")]:
            m[key], m["null_reasons"][key] = None, metrics.SUMMARY_ONLY
        out[name] = {**m, "truth": truth, "initial": (NOMINAL_M_R, NOMINAL_L_R)[k]}
    return out


def verdicts(paper: Paper, ours: CaseResult) -> dict[str, Verdict]:
    """Each paper claim of Tables 1-6 (and the stability statements) beside our number."""
    claims = paper.claims()
    v: dict[str, Verdict] = {}
    for key, ctrl in (("smc_stable", "SMC"), ("esmc_stable", "ESMC")):
        if key in claims and ctrl in ours.metrics:
            v[key] = judge(key, kind_of(key), not ours.fell(ctrl), claims[key])
    if ours.comparison is None:  # ESMC or SMC did not run: no Tables 1-6 rows
        return v
    rows = {k: ours.comparison.get(k) for k, _, _ in comparison.COMPARISON_ROWS}
    rows["v_theta_difference_at_0_01s"] = ours.comparison["v_theta_difference_at_0.01s"]
    rows["esmc_v_theta_initial"] = ours.metrics["ESMC"]["v_theta_initial"]
    rows["smc_v_theta_initial"] = ours.metrics["SMC"]["v_theta_initial"]
    a_run_fell = ours.fell("SMC") or ours.fell("ESMC")
    for key, mine in rows.items():
        if key in claims:
            ok = agrees(kind_of(key), mine, claims[key])
            v[key] = Verdict(key, claims[key], mine, ok,
                             FELL_NOTE if a_run_fell and not ok else None)
    return v


def settings_of(sc: Scenario) -> dict:
    """The settings a report states (the paper leaves them open; on the MuJoCo plant its
    [mujoco] settings too, on paper_inductance its [inductance] ones)."""
    section = {"mujoco": "mujoco", "paper_inductance": "inductance"}.get(sc.simulation.model)
    engine = {} if section is None else {section: {
        k: list(v) if isinstance(v, tuple) else v
        for k, v in dataclasses.asdict(getattr(sc, section)).items()}}
    robot = {"robot": sc.robot_overrides()} if sc.robot_overrides() else {}
    if sc.sensors.sensor_set != "full_state":  # the robot's sensors (the default: y = x)
        robot["sensors"] = dataclasses.asdict(sc.sensors)
    if any(dataclasses.astuple(sc.actuators)[:2]):  # a dead zone or dry friction
        robot["actuators"] = dataclasses.asdict(sc.actuators)
    return {**robot, "simulation": dataclasses.asdict(sc.simulation),
            "initial_state": sc.x0.tolist(),
            "reference": dataclasses.asdict(sc.reference),
            "P0_diag": np.diag(sc.ekf.P0).tolist(), "Q_diag": np.diag(sc.ekf.Q).tolist(),
            "R_diag": np.diag(sc.ekf.R).tolist(),
            "lqr": dataclasses.asdict(sc.lqr),
            "realism": {k: list(v) if isinstance(v, tuple) else v
                        for k, v in dataclasses.asdict(sc.realism).items()}, **engine}


def r_alternative(sc: Scenario, times: PartTimes | None = None) -> dict:
    """The EKF tuning changes how fast the estimates converge: the case's ESMC again with
    R = R_ALTERNATIVE * I instead of the default (reported side by side, never per case)."""
    times = times or PartTimes()
    with times("simulate"):
        run = sim.simulate(sc.with_changes(R=np.eye(g.NX) * R_ALTERNATIVE), "ESMC")
    with times("metrics"):
        return {"ESMC_fell": run.fell_at is not None, "ESMC_fell_at": run.fell_at,
                **ekf_convergence(run, sc)}


def ekf_verdicts(paper: Paper, default: dict, alternative: dict) -> dict[str, dict]:
    """The EKF's convergence against Figs 16-17 under the default and the alternative R
    (judged by :func:`sbr_codegen.studies.claims.rules.ekf_figure_reproduced`)."""
    out = {}
    for label, res in (("default", default), ("alternative", alternative)):
        f_m, f_l = res["M_R"]["fraction_at_0.5s"], res["L_r"]["fraction_at_0.5s"]
        t_m, t_l = res["M_R"]["time_within_1pct"], res["L_r"]["time_within_1pct"]
        ok = ekf_figure_reproduced(paper, f_m, f_l, t_m, t_l)
        out[label] = {"fraction_M_R": f_m, "fraction_L_r": f_l, "time_M_R": t_m,
                      "time_L_r": t_l, "verdict": "reproduced" if ok else "differs"}
    return out


def table7_row(sc: Scenario, result: CaseResult) -> list[tuple[str, float, float | None]]:
    """Table 7's "Proposed Work" row beside ours (ESMC of the case that carries it)."""
    p, r = result.paper, result.metrics["ESMC"]
    return [("initial tilt [rad]", p.table7_initial_tilt, float(sc.x0[0])),
            ("max deflection [rad]", p.table7_max_deflection, r["max_abs_theta_after_skip"]),
            ("steady-state error [rad]", p.table7_ss_error, r["steady_state_error"]),
            ("settling time [s]", p.table7_settling_time, r["settling_time"]),
            ("initial control [V]", p.table7_v_initial, r["v_theta_initial"]),
            ("maximum control [V]", p.table7_v_max, r["max_abs_v_theta"])]


def case_study(sc: Scenario, times: PartTimes | None = None
               ) -> tuple[dict[str, sim.Run], CaseResult, dict]:
    """One case of the reproduction: its controllers' runs, their metrics and the verdicts
    against the paper, the R alternative (:func:`r_alternative`) and, where the paper
    quotes the EKF's convergence (Figs 16-17), the EKF verdicts."""
    times = times or PartTimes()
    runs, res = run_scenario(sc, times)
    alt = r_alternative(sc, times)
    judge_ekf(res, alt, times)
    return runs, res, alt


def judge_ekf(res: CaseResult, alternative: dict, times: PartTimes) -> None:
    """``res.ekf_verdicts`` from its EKF's convergence and the R alternative's
    (:func:`r_alternative`), where the paper quotes the EKF's convergence (Figs 16-17)."""
    with times("metrics"):
        if res.paper.ekf_convergence_time is not None:
            res.ekf_verdicts = ekf_verdicts(res.paper, res.ekf, alternative)
