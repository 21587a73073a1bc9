"""The closed loop written the way a user would without code generation (speed baseline).

Plain NumPy + ``sympy.lambdify`` (``modules="math"``, scalar arguments) and a Python
loop per controller period: the same SymPy expressions the code generator starts
from, evaluated through Python instead of through the generated C. The order of
operations follows ``sbr_codegen/runtime/csrc/rollout.c`` (``sbr_closed_loop_step``) and
the EKF of ``sbr_codegen/codegen/functions.py`` exactly, so the trajectory agrees with
``sim.simulate`` to rounding (``tests/test_closed_loops.py``):

  y_k     = x_k + noise_k
  EKF     update with y_k (Joseph form, H = [I6 0], (M_R, L_r) projected onto >= 0)
  p_hat   = nominal p, with (M_R, L_r) <- the estimate for ESMC
  u_k     = smc(y_k, ref_k, p_hat, gains), optional wheel-voltage clip
  x_{k+1} = substeps x RK4(x, u_k, p_true, d_k, Ts/substeps)
  EKF     predict with u_k over Ts (ekf_substeps maps of Ts/ekf_substeps, Q added at
          the last): RK4 map of xa = x + (M_R, L_r) with d = 0; its
          Jacobian F by the exact chain rule through the four RK4 stages (the 8x8
          sensitivity propagated with the lambdified SymPy Jacobians of the augmented
          dynamics at each stage), P_pred = F P F^T + Q
  fall    when |theta_p| >= pi/2 or anything is non-finite (the step is not recorded)

Nothing here calls the generated code (the input signals come from
``sbr_codegen.runtime.signals``, shared with the fast path). ``python -m
sbr_codegen.baselines.numpy_loop`` prints the microseconds per controller period.
"""

from __future__ import annotations

import argparse
import functools
import math
import sys
import time

import numpy as np
import sympy as sp

from sbr_codegen.derivation import symbols as S
from sbr_codegen.runtime.controllers import REGISTRY
from sbr_codegen.runtime.scenario import Scenario, load_case
from sbr_codegen.runtime.signals import disturbance_signal, noise_signal, reference_signal
from sbr_codegen.runtime.sim import Run

#: The controllers of the SMC law (ESMC, SMC), the only law this loop writes out.
SMC_CONTROLLERS = tuple(c for c, k in REGISTRY.items() if k.law == "smc")

NX, NXA = len(S.STATE), len(S.STATE) + len(S.ESTIMATED)
EST_INDEX = tuple(S.PARAMS.index(s) for s in S.ESTIMATED)  # (M_R, L_r) in p
HALF_PI = math.pi / 2


class NumpyClosedLoop:
    """ESMC/SMC + EKF closed loop on lambdified SymPy expressions (no generated code)."""

    def __init__(self, model: str = "paper"):
        from sbr_codegen.codegen.models import MODELS, smc_law

        if model not in MODELS:
            raise ValueError(f"unknown model {model!r}; known: {', '.join(MODELS)}")
        if MODELS[model].state != S.STATE:  # this loop writes the six-state plant out
            raise ValueError(f"model {model!r} has states beyond the paper's six; the NumPy "
                             "baseline runs the six-state models only")
        self.model = model
        args = [S.STATE, S.INPUT, S.PARAMS, S.DISTURBANCE]
        # The true plant (model) and the controller's model (the paper's, as in rollout.c).
        plant = MODELS[model].x_dot()
        paper = plant if model == "paper" else MODELS["paper"].x_dot()
        self._f_plant = sp.lambdify(args, plant, modules="math", cse=True)
        f_paper = sp.Matrix(paper)
        # EKF: dynamics, df/dx and df/d(M_R, L_r) of the paper's model, evaluated together.
        # One flat output list (lambdify's cse does not look into nested lists): f, then
        # df/dx and df/d(M_R, L_r) row by row.
        jac = f_paper.jacobian(S.STATE).row_join(f_paper.jacobian(S.ESTIMATED))
        self._f_ekf = sp.lambdify(args, [*f_paper, *jac], modules="math", cse=True)
        law = smc_law()
        volts = {S.v_theta: law["v_theta"], S.v_delta: law["v_delta"]}
        outs = [law["v_theta"], law["v_delta"], law["S_theta"], law["S_delta"],
                law["v_l"].subs(volts), law["v_r"].subs(volts)]
        self._smc = sp.lambdify([S.STATE, S.REFERENCE, S.PARAMS, S.GAINS], outs,
                                modules="math", cse=True)

    # -- pieces ------------------------------------------------------------------------

    def _plant_rk4(self, x: np.ndarray, u, p, d, dt: float) -> np.ndarray:
        f = self._f_plant
        k1 = np.array(f(x, u, p, d))
        k2 = np.array(f(x + dt / 2 * k1, u, p, d))
        k3 = np.array(f(x + dt / 2 * k2, u, p, d))
        k4 = np.array(f(x + dt * k3, u, p, d))
        return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    def _stage(self, x, u, p_est, d0):
        """k = f(x) and the 8x8 Jacobian A of the augmented dynamics (rows 6, 7 zero)."""
        out = self._f_ekf(x, u, p_est, d0)
        A = np.zeros((NXA, NXA))
        A[:NX] = np.reshape(out[NX:], (NX, NXA))
        return np.array(out[:NX]), A

    def ekf_predict(self, xa, P, u, p, Q, dt):
        """Augmented RK4 map and its exact Jacobian (chain rule through the stages)."""
        x, theta = xa[:NX], xa[NX:]
        p_est = p.copy()
        p_est[list(EST_INDEX)] = theta
        p_est = p_est.tolist()
        d0 = (0.0, 0.0, 0.0)
        eye = np.eye(NXA)
        k1, A1 = self._stage(x, u, p_est, d0)
        S1 = A1                                   # d k1 / d xa
        k2, A2 = self._stage(x + dt / 2 * k1, u, p_est, d0)
        S2 = A2 @ (eye + dt / 2 * S1)
        k3, A3 = self._stage(x + dt / 2 * k2, u, p_est, d0)
        S3 = A3 @ (eye + dt / 2 * S2)
        k4, A4 = self._stage(x + dt * k3, u, p_est, d0)
        S4 = A4 @ (eye + dt * S3)
        x_next = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        F = eye + dt / 6 * (S1 + 2 * S2 + 2 * S3 + S4)
        return np.r_[x_next, theta], F @ P @ F.T + Q

    @staticmethod
    def ekf_update(xp, Pp, y, Rm):
        """Joseph-form update with H = [I6 0]; (M_R, L_r) projected onto >= 0."""
        innovation = y - xp[:NX]
        S_cov = Pp[:NX, :NX] + Rm                 # H P H^T + R
        K = np.linalg.solve(S_cov, Pp[:NX, :]).T  # P H^T S^-1 (S symmetric)
        I_KH = np.eye(NXA)
        I_KH[:, :NX] -= K
        P_new = I_KH @ Pp @ I_KH.T + K @ Rm @ K.T
        corrected = xp + K @ innovation
        corrected[NX:] = np.maximum(corrected[NX:], 0.0)
        return corrected, P_new, innovation

    # -- the loop ------------------------------------------------------------------------

    def run(self, sc: Scenario, controller: str, p_plant: np.ndarray | None = None) -> Run:
        """One closed-loop run, the same :class:`~sbr_codegen.runtime.run.Run` as the
        compiled path (arrays cut at a fall; the plant's parameters ``p_plant``, by default
        the nominal ones with the scenario's rider)."""
        if controller not in SMC_CONTROLLERS:
            raise ValueError(f"unknown controller {controller!r}; expected {SMC_CONTROLLERS}")
        if sc.simulation.model != self.model:
            raise ValueError(f"scenario plant {sc.simulation.model!r} but this loop was "
                             f"built for {self.model!r}")
        n = sc.n_steps
        Ts, substeps, m = sc.simulation.Ts, sc.simulation.substeps, sc.simulation.ekf_substeps
        h = Ts / substeps
        esmc, saturate, v_max = controller == "ESMC", sc.realism.saturation, sc.realism.v_max
        ref = reference_signal(sc, n)
        dist, noise = disturbance_signal(sc, n), noise_signal(sc, n)
        p_true = sc.plant_params() if p_plant is None else np.asarray(p_plant, float)
        p_true_l = p_true.tolist()
        p_ctrl = sc.robot_params()
        gains = [float(v) for v in sc.gains[controller]]
        Q, Rm = sc.ekf.Q, sc.ekf.R
        d_zero = [0.0, 0.0, 0.0]

        x = sc.x0
        xa = np.r_[x, p_ctrl[EST_INDEX[0]], p_ctrl[EST_INDEX[1]]]
        P = sc.ekf.P0.copy()
        xs, us, est = np.empty((n + 1, NX)), np.empty((n, 2)), np.empty((n + 1, 2))
        surfaces = np.empty((n, 2))
        xs[0], est[0] = x, xa[NX:]
        k = 0
        fell = False
        for k in range(n):
            y = x + noise[k] if noise is not None else x.copy()
            xa_u, P_u, _ = self.ekf_update(xa, P, y, Rm)
            p_hat = p_ctrl.copy()
            if esmc:
                p_hat[EST_INDEX[0]], p_hat[EST_INDEX[1]] = xa_u[NX], xa_u[NX + 1]
            v = self._smc(y.tolist(), ref[k].tolist(), p_hat.tolist(), gains)
            if saturate:
                vl = min(max(v[4], -v_max), v_max)
                vr = min(max(v[5], -v_max), v_max)
                u = [vl + vr, vl - vr]
            else:
                u = [v[0], v[1]]
            d = dist[k].tolist() if dist is not None else d_zero
            xn = x
            for _ in range(substeps):
                xn = self._plant_rk4(xn, u, p_true_l, d, h)
            xa_p, P_p = xa_u, P_u
            for s in range(m):  # ekf_substeps maps of Ts / m; Q added at the last only
                xa_p, P_p = self.ekf_predict(xa_p, P_p, u, p_ctrl, Q if s == m - 1 else 0 * Q,
                                             Ts / m)
            if (not np.isfinite(xn).all() or abs(xn[0]) >= HALF_PI
                    or not (math.isfinite(u[0]) and math.isfinite(u[1]))
                    or not np.isfinite(xa_p).all() or not np.isfinite(P_p).all()):
                fell = True
                break
            x, xa, P = xn, xa_p, P_p
            xs[k + 1], us[k], est[k + 1], surfaces[k] = x, u, xa[NX:], v[2:4]
        done = k if fell else n
        return Run(controller, np.arange(done + 1) * Ts, xs[:done + 1], us[:done],
                   surfaces[:done], est[:done + 1], ref[:done],
                   None if not fell else round((done + 1) * Ts, 12))


@functools.cache
def closed_loop(model: str = "paper") -> NumpyClosedLoop:
    """The baseline of ``model``, built once per process (lambdify takes seconds; a
    NumpyClosedLoop keeps no state between runs)."""
    return NumpyClosedLoop(model)


def us_per_step(sc: Scenario, controller: str = "ESMC", steps: int = 2000,
                loop: NumpyClosedLoop | None = None) -> float:
    """Microseconds per controller period of the baseline (best of 3 runs of ``steps``)."""
    loop = loop or closed_loop(sc.simulation.model)
    sc = sc.with_changes(duration=steps * sc.simulation.Ts)
    best = math.inf
    for _ in range(3):
        t0 = time.perf_counter()
        out = loop.run(sc, controller)
        dt = time.perf_counter() - t0
        done = len(out.u)
        if done == 0:
            raise RuntimeError("the run fell at its first step; nothing to time")
        best = min(best, dt / done)
    return best * 1e6


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", type=int, default=1)
    ap.add_argument("--controller", default="ESMC", choices=SMC_CONTROLLERS)
    ap.add_argument("--steps", type=int, default=2000)
    a = ap.parse_args(argv)
    us = us_per_step(load_case(a.case), a.controller, a.steps)
    print(f"numpy baseline, case {a.case} {a.controller}: {us:.1f} us/step "
          f"(best of 3 x {a.steps} steps)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
