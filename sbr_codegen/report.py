"""Run scenarios and write their results: `sbr-codegen simulate` and `sbr-codegen reproduce`.

A paper number is "reproduced" when ours lies within a factor of 2 of it (same size, the
paper prints one or two significant digits), and a stability claim when the verdicts
agree; everything else "differs", and both numbers are printed.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from sbr_codegen import atomic, metrics, plots, sim
from sbr_codegen import generated as g
from sbr_codegen.scenario import CONTROLLERS, Scenario

FACTOR = 2.0
UPPER_CASE, LOWER_CASE = 1, 5  # cases whose ESMC run shows the EKF (Figs 16, 17)


def _num(v):
    return None if v is None else float(v)


def run_scenario(sc: Scenario) -> tuple[dict[str, sim.Run], dict]:
    """Both controllers on one scenario, with every metric of :mod:`sbr_codegen.metrics`."""
    runs = {c: sim.simulate(sc, c) for c in CONTROLLERS}
    out: dict = {}
    for c, r in runs.items():
        n = len(r.u)
        m = metrics.run_metrics(r.t[:n], r.x[:n], r.u[:, 0], r.ref[:, 3], r.fell_at,
                                settle_band=sc.sim["settle_band"], skip=sc.sim["skip"])
        m["x_wm_end"] = float(r.x[-1, 2])
        m["steps"] = n
        out[c] = m
    e = runs["ESMC"]
    out["ekf"] = {
        name: {**metrics.ekf_metrics(e.t, e.estimate[:, k], truth),
               "fraction_at_0.5s": metrics.estimate_fraction_at(e.t, e.estimate[:, k], truth, 0.5),
               "truth": truth, "initial": float(e.estimate[0, k])}
        for k, (name, truth) in enumerate((("M_R", sc.M_R), ("L_r", sc.L_r)))}
    pair = {c: {"t": r.t[:len(r.u)], "x": r.x[:len(r.u)], "v_theta": r.u[:, 0]}
            for c, r in runs.items()}
    out["comparison"] = metrics.comparison_rows(pair["ESMC"], pair["SMC"])
    out["comparison"]["v_theta_difference_at_0.01s"] = metrics.v_theta_difference_at(
        pair["ESMC"], pair["SMC"], 0.01)
    return runs, out


def verdicts(paper: dict, ours: dict) -> dict[str, dict]:
    """Each paper claim beside our number, with 'reproduced' / 'differs'."""
    v: dict[str, dict] = {}
    for key, ctrl in (("smc_stable", "SMC"), ("esmc_stable", "ESMC")):
        if key in paper:
            mine = not ours[ctrl]["fell"]
            v[key] = {"paper": paper[key], "ours": mine,
                      "verdict": "reproduced" if mine == paper[key] else "differs"}
    rows = {k: ours["comparison"].get(k) for k, _, _ in metrics.TABLE_ROWS}
    rows["v_theta_difference_at_0_01s"] = ours["comparison"]["v_theta_difference_at_0.01s"]
    rows["esmc_v_theta_initial"] = ours["ESMC"]["v_theta_initial"]
    rows["smc_v_theta_initial"] = ours["SMC"]["v_theta_initial"]
    for key, mine in rows.items():
        if key in paper:
            ok = mine is not None and paper[key] != 0 and \
                1 / FACTOR <= abs(mine) / abs(paper[key]) <= FACTOR
            v[key] = {"paper": paper[key], "ours": mine,
                      "verdict": "reproduced" if ok else "differs"}
    if ours["SMC"]["fell"] or ours["ESMC"]["fell"]:
        for key in rows:
            if key in v and v[key]["verdict"] == "differs":
                v[key]["note"] = "a run fell: differences are over the common span only"
    return v


def settings_of(sc: Scenario) -> dict:
    return {"simulation": sc.sim, "initial_state": sc.x0.tolist(), "reference": sc.reference,
            "P0_diag": np.diag(sc.P0).tolist(), "Q_diag": np.diag(sc.Q).tolist(),
            "R_diag": np.diag(sc.R).tolist(), "realism": sc.realism}


def to_json(obj) -> str:
    return json.dumps(obj, indent=1, default=lambda o: o.tolist() if hasattr(o, "tolist")
                      else float(o)) + "\n"


def write_timeseries(runs: dict[str, sim.Run], out: Path) -> None:
    """timeseries.npz (all signals) and timeseries.csv (one row per sample, both runs)."""
    arrays = {f"{c}_{k}": v for c, r in runs.items()
              for k, v in asdict(r).items() if isinstance(v, np.ndarray)}
    arrays.update({f"{c}_fell_at": np.array(np.nan if r.fell_at is None else r.fell_at)
                   for c, r in runs.items()})
    atomic.write_with(out / "timeseries.npz", lambda p: np.savez_compressed(p.open("wb"), **arrays))
    buf = io.StringIO()
    w = csv.writer(buf)
    cols = ["t"] + [f"{c}_{n}" for c in runs for n in (*g.STATE_NAMES, "v_theta", "v_delta",
                                                         "M_R_hat", "L_r_hat", "delta_d")]
    w.writerow(cols)
    n = max(len(r.u) for r in runs.values())
    Ts = next(iter(runs.values())).t[1]
    for k in range(n):
        row = [f"{k * Ts:.6f}"]
        for r in runs.values():
            if k < len(r.u):
                row += [f"{v:.10g}" for v in (*r.x[k], *r.u[k], *r.estimate[k], r.ref[k, 3])]
            else:
                row += [""] * 11
        w.writerow(row)
    atomic.write_text(out / "timeseries.csv", buf.getvalue())


def simulate_one(sc: Scenario, out: Path) -> dict:
    """`sbr-codegen simulate`: one scenario, both controllers, series + summary + figure."""
    runs, result = run_scenario(sc)
    write_timeseries(runs, out)
    plots.case_figure(runs, sc.title, out / "states.png")
    plots.ekf_figure(runs["ESMC"], (sc.M_R, sc.L_r), f"{sc.title}: EKF", out / "ekf.png")
    summary = {"settings": settings_of(sc), "scenario": sc.name, **result,
               "verdicts": verdicts(sc.paper, result)}
    atomic.write_text(out / "summary.json", to_json(summary))
    return summary


def fig28(out: Path) -> dict:
    """L and J_r against +10 % steps of L_r and of M_R (Eqs 26-27 via generated geometry)."""
    steps = np.arange(0, 11) * 0.10

    def geo(**kw) -> tuple[float, float]:  # (L, J_r)
        _, L, J_r, _ = g.geometry(g.params(**kw))
        return L, J_r

    by_lr = np.array([geo(L_r=1.8 * (1 + s)) for s in steps])
    by_mr = np.array([geo(M_R=80.0 * (1 + s)) for s in steps])
    plots.rider_figure(steps, by_lr[:, 0], by_lr[:, 1], by_mr[:, 0], by_mr[:, 1], out / "fig28.png")
    return {"steps": steps, "L_vs_L_r": by_lr[:, 0], "J_r_vs_L_r": by_lr[:, 1],
            "L_vs_M_R": by_mr[:, 0], "J_r_vs_M_R": by_mr[:, 1]}
