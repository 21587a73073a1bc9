"""The closed loop as a Python loop over the generated functions, one call per step.

The reference the compiled rollout is tested against (same operations in the same order
as ``sbr_closed_loop_step`` in ``sbr_codegen/runtime/csrc/rollout.c``): it checks the C
wiring, not the math (it calls the same generated functions), and is the "per-step
calls" line of the benchmark.
"""

from __future__ import annotations

import numpy as np

from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import lqr, signals, sim
from sbr_codegen.runtime.controllers import controller as controller_named
from sbr_codegen.runtime.plants import inductance
from sbr_codegen.runtime.scenario import Scenario

HALF_PI = np.pi / 2


def plant_stepper(sc: Scenario, p_true: np.ndarray):
    """The true plant one period at a time, as the rollout's plant steps it: ``substeps``
    x ``rk4_step`` of a generated model, or, for paper_inductance at L_i > 0
    (``runtime/csrc/extended_plant.c``), its eight states kept here, the currents set on
    the first period (Eq 43's at the first voltages, or 0), the six states returned.

    Parameters
    ----------
    sc : Scenario
        The scenario (its plant model, Ts and substeps).
    p_true : numpy.ndarray
        The plant's parameters.

    Returns
    -------
    callable
        ``step(x, u, d) -> x_next``, the paper's six states.
    """
    Ts, model = sc.simulation.Ts, sc.simulation.model
    if model == inductance.MODEL and inductance.tau(p_true) > 0:
        m, n = g.model(model), inductance.steps_per_period(sc, p_true)
        full: list[np.ndarray] = []  # the whole state, once the first period set it

        def step_extended(x, u, d):
            if not full:
                extra = m.quasi_static(x, u, p_true) if \
                    sc.inductance.initial_current == "quasi_static" else np.zeros(m.nx - len(x))
                full.append(np.r_[x, extra])
            for _ in range(n):
                full[0] = m.rk4_step(full[0], u, p_true, d, Ts / n)
            return full[0][:len(x)]

        return step_extended
    plant = g.model("paper" if model == inductance.MODEL else model)  # L_i = 0: the paper's
    sub = sc.simulation.substeps

    def step(x, u, d):
        for _ in range(sub):
            x = plant.rk4_step(x, u, p_true, d, Ts / sub)
        return x

    return step


def run(sc: Scenario, controller: str, p_plant: np.ndarray | None = None,
        n_steps: int | None = None) -> sim.Run:
    """One closed-loop run, the same :class:`~sbr_codegen.runtime.run.Run` as the
    compiled path (cut at a fall; the plant's parameters ``p_plant``, by default
    ``sc.plant_params()``)."""
    n = sc.n_steps if n_steps is None else n_steps
    paper = g.model("paper")
    Ts, m = sc.simulation.Ts, sc.simulation.ekf_substeps
    Qs = (np.zeros_like(sc.ekf.Q), sc.ekf.Q)  # the EKF's Q: none, then at the last substep
    v_max = sc.realism.v_max
    p_true = sc.plant_params() if p_plant is None else np.asarray(p_plant, float)
    plant_step = plant_stepper(sc, p_true)
    p_ctrl = sc.robot_params()
    i_mr, i_lr = g.ESTIMATED_INDEX
    ctrl = controller_named(controller)
    law = getattr(paper, ctrl.law)
    gains = sim.gains_of(sc, controller)
    table = lqr.schedule(sc) if ctrl.designed and ctrl.estimated else None
    ref = signals.reference_signal(sc, n)
    dist = signals.disturbance_signal(sc, n)
    noise = signals.noise_signal(sc, n)
    R = sc.ekf.R
    if np.array_equal(R, np.diag(np.diag(R))):  # as rollout.c: channel by channel
        def update(xa, P, y):
            return paper.ekf_update_diagonal(xa, P, y, np.diag(R))
    else:
        def update(xa, P, y):
            return paper.ekf_update(xa, P, y, R)
    x = sc.x0
    xa = sim.initial_estimate(x)
    P = sc.ekf.P0.copy()
    xs, us, surfaces, est = [x.copy()], [], [], [xa[g.XA_ESTIMATED].copy()]
    fell_at = None
    for k in range(n):
        y = x + (noise[k] if noise is not None else 0.0)
        xa_u, P_u, _ = update(xa, P, y)
        p_hat = p_ctrl.copy()
        if ctrl.estimated:
            p_hat[i_mr], p_hat[i_lr] = xa_u[g.XA_ESTIMATED]
        if table is not None:
            gains = lqr.interpolated(table, p_hat[i_mr], p_hat[i_lr])
        v = law(y, ref[k], p_hat, gains)
        if sc.realism.saturation:
            vl, vr = (min(max(vi, -v_max), v_max) for vi in v[-2:])  # v_l, v_r: the last two
            u = np.array([vl + vr, vl - vr])
        else:
            u = np.array(v[:2])
        d = dist[k] if dist is not None else np.zeros(g.ND)
        xn = plant_step(x, u, d)
        xa_p, P_p = xa_u, P_u
        for s in range(m):  # Q once per Ts, at the last substep
            xa_p, P_p = paper.ekf_predict(xa_p, P_p, u, p_ctrl, Qs[s == m - 1], Ts / m)
        ok = all(np.isfinite(a).all() for a in (xn, u, xa_p, P_p)) and abs(xn[0]) < HALF_PI
        if not ok:
            fell_at = round((k + 1) * Ts, 12)
            break
        x, xa, P = xn, xa_p, P_p
        xs.append(x.copy())
        us.append(u)
        surfaces.append(v[2:4])
        est.append(xa[g.XA_ESTIMATED].copy())
    done = len(us)
    return sim.Run(controller, np.arange(done + 1) * Ts, np.array(xs),
                   np.array(us).reshape(-1, 2), np.array(surfaces).reshape(-1, 2),
                   np.array(est), ref[:done], fell_at)
