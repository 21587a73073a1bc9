"""The closed loop as a Python loop over the generated functions, one call per step.

This is the reference path the compiled rollout is tested against (same operations in
the same order as ``sbr_closed_loop_step`` in sbr_codegen/csrc/rollout.c), and the
"per-step calls" line of the benchmark. Not used by the product itself.
"""

from __future__ import annotations

import numpy as np

from sbr_codegen import generated as g
from sbr_codegen import signals, sim
from sbr_codegen.scenario import Scenario

HALF_PI = np.pi / 2


def run(sc: Scenario, controller: str, n_steps: int | None = None) -> dict[str, np.ndarray]:
    """x (n+1, 6), u (n, 2), estimate (n+1, 2), fell_at; cut at a fall like sim.simulate."""
    n = sc.n_steps if n_steps is None else n_steps
    plant, paper = g.model(sc.sim["model"]), g.model("paper")
    Ts, sub = sc.sim["Ts"], sc.sim["substeps"]
    p_true, p_ctrl = sim.p_true(sc), g.NOMINAL.copy()
    gains = sc.gains[controller]
    ref = signals.reference_signal(sc, n)
    dist = signals.disturbance_signal(sc, n)
    noise = signals.noise_signal(sc, n)
    x = sc.x0.copy()
    xa = np.r_[x, g.NOMINAL[sim.IDX_MR], g.NOMINAL[sim.IDX_LR]]
    P = sc.P0.copy()
    xs, us, est = [x.copy()], [], [xa[6:].copy()]
    fell_at = None
    for k in range(n):
        y = x + (noise[k] if noise is not None else 0.0)
        xa_u, P_u, _ = paper.ekf_update(xa, P, y, sc.R)
        p_hat = p_ctrl.copy()
        if controller == "ESMC":
            p_hat[sim.IDX_MR], p_hat[sim.IDX_LR] = xa_u[6], xa_u[7]
        v = paper.smc(y, ref[k], p_hat, gains)
        if sc.realism["saturation"]:
            vl, vr = (min(max(vi, -sc.realism["v_max"]), sc.realism["v_max"]) for vi in v[4:6])
            u = np.array([vl + vr, vl - vr])
        else:
            u = np.array(v[:2])
        d = dist[k] if dist is not None else np.zeros(3)
        xn = x
        for _ in range(sub):
            xn = plant.rk4_step(xn, u, p_true, d, Ts / sub)
        xa_p, P_p = paper.ekf_predict(xa_u, P_u, u, p_ctrl, sc.Q, Ts)
        ok = all(np.isfinite(a).all() for a in (xn, u, xa_p, P_p)) and abs(xn[0]) < HALF_PI
        if not ok:
            fell_at = round((k + 1) * Ts, 12)
            break
        x, xa, P = xn, xa_p, P_p
        xs.append(x.copy())
        us.append(u)
        est.append(xa[6:].copy())
    return {"x": np.array(xs), "u": np.array(us).reshape(-1, 2), "estimate": np.array(est),
            "fell_at": fell_at}
