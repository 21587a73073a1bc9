"""The paper's cases as data: the scenario's controllers (the paper's ESMC and SMC, and
LQR, ELQR, ... when selected) per scenario with every metric, the verdicts
against the paper's numbers, the EKF convergence (Figs 16-17), the rider geometry (Fig 28),
the sensitivity sweep (Fig 29), the R alternative and the Table 7 row. Nothing is written.

A paper number is "reproduced" when ours lies within a factor of :data:`FACTOR` of it
(same size; the paper prints one or two significant digits), and a stability claim when
the verdicts agree; everything else "differs".
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import multiprocessing
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np

from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import limits, metrics, sim
from sbr_codegen.runtime.scenario import CONTROLLERS, Paper, Scenario, load_case
from sbr_codegen.studies.reproduce import sweep
from sbr_codegen.timing import PartTimes

FACTOR = 2.0
NOMINAL_M_R, NOMINAL_L_R = (float(g.NOMINAL[i]) for i in g.ESTIMATED_INDEX)  # the nominal rider
UPPER_CASE, LOWER_CASE = 1, 5  # cases whose ESMC run shows the EKF (Figs 16, 17)
R_ALTERNATIVE = 1e-6  # (1e-3 rad or m)^2: an IMU/odometry-grade measurement variance
EKF_KEYS = ("truth", "initial", "fraction_at_0.5s", "time_within_4pct", "time_within_1pct",
            "overshoot_pct", "final_error")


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
                            settle_band=sc.simulation.settle_band, skip=sc.simulation.skip)
    m["x_wm_end"] = float(r.x[-1, 2])  # the last state (after the last control)
    m["null_reasons"].pop("x_wm_end", None)
    m["steps"] = n
    return m


def run_scenario(sc: Scenario, times: PartTimes | None = None
                 ) -> tuple[dict[str, sim.Run], dict]:
    """The scenario's controllers (``simulation.controllers``) on one scenario, with every
    metric of :mod:`runtime.metrics`; the EKF's convergence (from ESMC's run) and the
    ESMC-SMC comparison of Tables 1-6 when those two ran (``times`` gets the seconds of
    the parts "simulate" and "metrics")."""
    times = times or PartTimes()
    with times("simulate"):
        runs = {c: sim.simulate(sc, c) for c in sc.simulation.controllers}
    with times("metrics"):
        return runs, _run_metrics(runs, sc)


def _run_metrics(runs: dict[str, sim.Run], sc: Scenario) -> dict:
    out: dict = {c: controller_metrics(r, sc) for c, r in runs.items()}
    if "ESMC" in runs:
        out["ekf"] = ekf_convergence(runs["ESMC"], sc)
    if not set(CONTROLLERS) <= runs.keys():
        return out
    pair = {c: {"t": r.t[:len(r.u)], "x": r.x[:len(r.u)], "v_theta": r.u[:, 0]}
            for c, r in runs.items()}
    out["comparison"] = metrics.comparison_rows(pair["ESMC"], pair["SMC"])
    at = metrics.v_theta_difference_at(pair["ESMC"], pair["SMC"], 0.01)
    out["comparison"]["v_theta_difference_at_0.01s"] = at
    if at is None:
        out["comparison"]["null_reasons"]["v_theta_difference_at_0.01s"] = \
            "a run ended before 0.01 s"
    return out


def run_summary(sc: Scenario) -> dict:
    """The scenario's controllers keeping no time series (``simulate --summary-only``): the
    result of :func:`run_scenario` with what the rollouts' online summaries give; the
    metrics that need a time series are None (reason: summary-only)."""
    out: dict = {}
    for c in sc.simulation.controllers:
        s = sim.summarize(sc, c)
        out[c] = metrics.summary_metrics(
            s, sim.fell_time(sc, s["steps_done"]), Ts=sc.simulation.Ts,
            settle_band=sc.simulation.settle_band, skip=sc.simulation.skip)
        out[c]["steps"] = int(s["steps_done"])
        if c == "ESMC":
            out["ekf"] = _final_estimates(sc, s["steps_done"] * sc.simulation.Ts,
                                          (s["M_R_hat"], s["L_r_hat"]))
    if set(CONTROLLERS) <= out.keys():
        keys = [k for k, _, _ in metrics.TABLE_ROWS] + ["v_theta_difference_at_0.01s"]
        out["comparison"] = metrics.with_reasons(dict.fromkeys(keys),
                                                 dict.fromkeys(keys, metrics.SUMMARY_ONLY))
    return out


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


def within_factor(ours: float | None, paper: float) -> bool:
    """``ours`` within a factor FACTOR of a non-zero ``paper`` number."""
    return ours is not None and paper != 0 and 1 / FACTOR <= abs(ours) / abs(paper) <= FACTOR


def verdicts(paper: Paper, ours: dict) -> dict[str, dict]:
    """Each paper claim of Tables 1-6 beside our number, with 'reproduced' / 'differs'."""
    claims = paper.claims()
    v: dict[str, dict] = {}
    for key, ctrl in (("smc_stable", "SMC"), ("esmc_stable", "ESMC")):
        if key in claims and ctrl in ours:
            mine = not ours[ctrl]["fell"]
            v[key] = {"paper": claims[key], "ours": mine,
                      "verdict": "reproduced" if mine == claims[key] else "differs"}
    if "comparison" not in ours:  # ESMC or SMC did not run: no Tables 1-6 rows
        return v
    rows = {k: ours["comparison"].get(k) for k, _, _ in metrics.TABLE_ROWS}
    rows["v_theta_difference_at_0_01s"] = ours["comparison"]["v_theta_difference_at_0.01s"]
    rows["esmc_v_theta_initial"] = ours["ESMC"]["v_theta_initial"]
    rows["smc_v_theta_initial"] = ours["SMC"]["v_theta_initial"]
    for key, mine in rows.items():
        if key in claims:
            ok = within_factor(mine, claims[key])
            v[key] = {"paper": claims[key], "ours": mine,
                      "verdict": "reproduced" if ok else "differs"}
    if ours["SMC"]["fell"] or ours["ESMC"]["fell"]:
        for key in rows:
            if key in v and v[key]["verdict"] == "differs":
                v[key]["note"] = "a run fell: differences are over the common span only"
    return v


def settings_of(sc: Scenario) -> dict:
    """The settings a report states (the paper leaves them open)."""
    return {"simulation": dataclasses.asdict(sc.simulation), "initial_state": sc.x0.tolist(),
            "reference": dataclasses.asdict(sc.reference),
            "P0_diag": np.diag(sc.ekf.P0).tolist(), "Q_diag": np.diag(sc.ekf.Q).tolist(),
            "R_diag": np.diag(sc.ekf.R).tolist(),
            "lqr": dataclasses.asdict(sc.lqr),
            "realism": {k: list(v) if isinstance(v, tuple) else v
                        for k, v in dataclasses.asdict(sc.realism).items()}}


def rider_geometry() -> dict:
    """Fig 28: L and J_r against +10 % steps of L_r and of M_R from the nominal rider
    (Eqs 26-27 through the generated ``geometry``)."""
    steps = np.arange(0, 11) * 0.10
    i_mr, i_lr = g.ESTIMATED_INDEX

    def geo(**kw) -> tuple[float, float]:  # (L, J_r)
        _, L, J_r, _ = g.geometry(g.params(**kw))
        return L, J_r

    by_lr = np.array([geo(L_r=g.NOMINAL[i_lr] * (1 + s)) for s in steps])
    by_mr = np.array([geo(M_R=g.NOMINAL[i_mr] * (1 + s)) for s in steps])
    return {"steps": steps, "L_vs_L_r": by_lr[:, 0], "J_r_vs_L_r": by_lr[:, 1],
            "L_vs_M_R": by_mr[:, 0], "J_r_vs_M_R": by_mr[:, 1]}


SENS_MR = np.linspace(0.0, 250.0, 11)  # kg: the grid of the Fig 29 sweep, plus the paper's
SENS_LR = np.linspace(0.0, 3.0, 7)     # m   point (case 1's [paper] fig29_* claims)


def _sensitivity_grid(duration: float | None) -> tuple[Scenario, np.ndarray, np.ndarray]:
    """The scenario and the (M_R, L_r) grid of the Fig 29 sweep (with the paper's point)."""
    sc = load_case(1).with_changes(duration=duration or 20.0)
    p = sc.paper
    return (sc, np.unique(np.r_[SENS_MR, p.fig29_smc_unstable_M_R]),
            np.unique(np.r_[SENS_LR, p.fig29_smc_unstable_L_r]))


def sensitivity(duration: float | None) -> tuple[dict, dict]:
    """Fig 29's claims from a sweep at case 1's low gains (K_theta = 2): the summary and
    the sweep itself (grid and maps)."""
    sc, mr, lr = _sensitivity_grid(duration)
    p, k = sc.paper, {c: float(sc.gains[c][0]) for c in CONTROLLERS}
    m0, l0, m_max = p.fig29_smc_unstable_M_R, p.fig29_smc_unstable_L_r, \
        p.fig29_esmc_stable_up_to_M_R
    res = sweep.sweep(sc, mr, lr, k)
    i, j = int(np.flatnonzero(mr == m0)[0]), int(np.flatnonzero(lr == l0)[0])
    esmc_ok = ~res["ESMC_fell"][mr <= m_max]
    summary = {"duration": sc.simulation.duration, "M_R": mr.tolist(), "L_r": lr.tolist(),
               "K_theta": k, "paper": {"smc_unstable_at": [m0, l0], "esmc_stable_up_to": m_max},
               f"SMC_fell_at_{m0:g}kg_{l0:g}m": bool(res["SMC_fell"][i, j]),
               f"ESMC_upright_everywhere_up_to_{m_max:g}kg": bool(esmc_ok.all()),
               "ESMC_fell_anywhere": bool(res["ESMC_fell"].any()),
               "SMC_boundary": sweep.stability_boundary(mr, lr, res["SMC_fell"]),
               "ESMC_boundary": sweep.stability_boundary(mr, lr, res["ESMC_fell"])}
    grid = {"M_R": mr, "L_r": lr, "maps": res,
            "meta": {"k_theta": k["SMC"], "duration": sc.simulation.duration, "base": sc.name}}
    return summary, grid


def r_alternative(sc: Scenario, times: PartTimes | None = None) -> dict:
    """The EKF tuning changes how fast the estimates converge: the case's ESMC again with
    R = R_ALTERNATIVE * I instead of the default (reported side by side, never per case)."""
    times = times or PartTimes()
    with times("simulate"):
        run = sim.simulate(sc.with_changes(R=np.eye(6) * R_ALTERNATIVE), "ESMC")
    with times("metrics"):
        return {"ESMC_fell": run.fell_at is not None, "ESMC_fell_at": run.fell_at,
                **ekf_convergence(run, sc)}


def ekf_verdicts(paper: Paper, default: dict, alternative: dict) -> dict[str, dict]:
    """The EKF's convergence against Figs 16-17 under the default and the alternative R.

    Upper limit (``ekf_M_R_fraction_at_0_5s`` given): reproduced when M̂_R and L̂_r at 0.5 s
    are within 3 and 5 points of the paper's fractions and L̂_r is within 1 % by twice the
    paper's convergence time. Lower limit: reproduced when M̂_R is within 1 % of its initial
    error no earlier than half and no later than twice the paper's time."""
    out = {}
    for label, res in (("default", default), ("alternative", alternative)):
        f_m, f_l = res["M_R"]["fraction_at_0.5s"], res["L_r"]["fraction_at_0.5s"]
        t_m, t_l = res["M_R"]["time_within_1pct"], res["L_r"]["time_within_1pct"]
        if paper.ekf_M_R_fraction_at_0_5s is not None:
            ok = (f_m is not None and abs(f_m - paper.ekf_M_R_fraction_at_0_5s) <= 0.03
                  and f_l is not None and abs(f_l - paper.ekf_L_r_fraction_at_0_5s) <= 0.05
                  and t_l is not None and t_l <= 2 * paper.ekf_convergence_time)
        else:
            ok = t_m is not None and within_factor(t_m, paper.ekf_convergence_time)
        out[label] = {"fraction_M_R": f_m, "fraction_L_r": f_l, "time_M_R": t_m,
                      "time_L_r": t_l, "verdict": "reproduced" if ok else "differs"}
    return out


def table7_row(sc: Scenario, result: dict) -> list[tuple[str, float, float | None]]:
    """Table 7's "Proposed Work" row beside ours (ESMC of the case that carries it)."""
    p, r = sc.paper, result["ESMC"]
    return [("initial tilt [rad]", p.table7_initial_tilt, float(sc.x0[0])),
            ("max deflection [rad]", p.table7_max_deflection, r["max_abs_theta_after_skip"]),
            ("steady-state error [rad]", p.table7_ss_error, r["steady_state_error"]),
            ("settling time [s]", p.table7_settling_time, r["settling_time"]),
            ("initial control [V]", p.table7_v_initial, r["v_theta_initial"]),
            ("maximum control [V]", p.table7_v_max, r["max_abs_v_theta"])]


def rerun(scenarios: dict[int, Scenario]) -> dict:
    """The cases again under other settings (``--defaults FILE``, e.g. calibrated): each
    case's metrics and verdicts, for the report's "calibrated" column."""
    results = {}
    for n, sc in scenarios.items():
        _, res = run_scenario(sc)
        res["verdicts"] = verdicts(sc.paper, res)
        results[n] = res
    return {"settings": settings_of(next(iter(scenarios.values()))), "cases": results}


def case_study(sc: Scenario, times: PartTimes | None = None
               ) -> tuple[dict[str, sim.Run], dict, dict]:
    """One case of the reproduction: its controllers' runs, their metrics and the verdicts
    against the paper, the R alternative (:func:`r_alternative`) and, where the paper
    quotes the EKF's convergence (Figs 16-17), the EKF verdicts."""
    times = times or PartTimes()
    runs, res = run_scenario(sc, times)
    alt = r_alternative(sc, times)
    with times("metrics"):
        res["verdicts"] = verdicts(sc.paper, res)
        res["paper"] = sc.paper.claims()
        if sc.paper.ekf_convergence_time is not None:
            res["ekf_verdicts"] = ekf_verdicts(sc.paper, res["ekf"], alt)
    return runs, res, alt


OnCase = Callable[[int, Scenario, dict[str, sim.Run], dict, PartTimes], None]


def reproduce_work(scenarios: dict[int, Scenario], sensitivity_duration: float | None,
                   workers: int = 1) -> limits.Work:
    """What :func:`reproduce` will run, estimated before it runs: per case its controllers
    keeping their series and its ESMC again (R alternative), ``workers`` cases at a time,
    beside the Fig 29 sweep."""
    sens, mr, lr = _sensitivity_grid(sensitivity_duration)
    first = next(iter(scenarios.values())).simulation
    per_case = [limits.runs(sc, len(sc.simulation.controllers) + 1,
                            kept=len(sc.simulation.controllers)) for sc in scenarios.values()]
    sweep_work = limits.grid(sens, mr.size * lr.size, "the Fig 29 sweep")
    total = limits.combine(f"{len(scenarios)} case(s) and the Fig 29 sweep of "
                           f"{sens.simulation.duration:g} s runs at Ts = {first.Ts:g} s",
                           *per_case, sweep_work)
    at_once = min(workers, len(scenarios)) * max(w.peak_bytes for w in per_case)
    return dataclasses.replace(total, peak_bytes=at_once + sweep_work.peak_bytes)


def _case_task(item: tuple[int, Scenario], on_case: OnCase | None
               ) -> tuple[dict, dict, dict[str, float]]:
    """:func:`case_study` of one case, then ``on_case`` on its runs (in a worker process)."""
    n, sc = item
    times = PartTimes()
    runs, res, alt = case_study(sc, times)
    if on_case is not None:
        on_case(n, sc, runs, res, times)
    return res, alt, times.seconds


def _sensitivity_task(duration: float | None, times: PartTimes,
                      on_sweep: Callable[[dict, PartTimes], None] | None) -> dict:
    with times("sweep"):
        sens, grid = sensitivity(duration)
    if on_sweep is not None:
        on_sweep(grid, times)
    return sens


def reproduce(scenarios: dict[int, Scenario], sensitivity_duration: float | None,
              on_case: OnCase | None = None,
              on_done: Callable[[int, dict, float], None] | None = None,
              on_sweep: Callable[[dict, PartTimes], None] | None = None, workers: int = 1,
              times: PartTimes | None = None) -> dict:
    """Everything `sbr-codegen reproduce` reports: per case its runs, their metrics and the
    verdicts, the R alternative and the EKF verdicts (Figs 16-17); Fig 28 and the Fig 29
    sweep's summary.

    The cases run on ``workers`` processes (forked, so they share what is imported);
    ``on_case(n, sc, runs, res, times)`` runs there on each case's runs (e.g. to write
    them; it must pickle: a module-level function or a ``functools.partial`` of one), and
    ``on_done(n, res, seconds)`` here, in case order, as each case is done (``seconds``:
    what the case took in its process). Meanwhile the sweep runs
    on a thread of this process (its C threads release the GIL), then ``on_sweep(grid,
    times)`` on the same thread with its grid and maps. ``times`` gets the seconds of every
    part, summed over the processes and threads.
    """
    limits.check(reproduce_work(scenarios, sensitivity_duration, workers),
                 next(iter(scenarios.values())).limits, "reproduce", "use shorter durations")
    times = times or PartTimes()
    task = functools.partial(_case_task, on_case=on_case)
    with contextlib.ExitStack() as stack:
        if workers > 1:  # the processes fork at the first submit, before the thread starts
            pool = stack.enter_context(ProcessPoolExecutor(
                min(workers, len(scenarios)), mp_context=multiprocessing.get_context("fork")))
            done = pool.map(task, scenarios.items())
        else:
            done = map(task, scenarios.items())
        thread = stack.enter_context(ThreadPoolExecutor(1))
        sweep_future = thread.submit(_sensitivity_task, sensitivity_duration, times, on_sweep)
        results, r_alt = {}, {"R_diag": R_ALTERNATIVE, "cases": {}}
        for n, (res, alt, seconds) in zip(scenarios, done, strict=True):
            results[n], r_alt["cases"][str(n)] = res, alt
            times.add(seconds)
            if on_done is not None:
                on_done(n, res, sum(seconds.values()))
        sens = sweep_future.result()
    first = next(iter(scenarios.values()))
    return {"settings": settings_of(first), "cases": results, "fig28": rider_geometry(),
            "sensitivity": sens, "ekf_R_alternative": r_alt}
