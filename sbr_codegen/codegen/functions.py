"""Assemble the CasADi Functions of one model from its SymPy expressions.

Every function takes its arguments in the fixed order x, u, p, d, then extras, and is
named ``<prefix>_<function>`` (acados style). Vectors are the ordered tuples of
``derivation/symbols.py``; ``p`` carries every constant of the table (M_R and L_r
included), so a user changes the robot without regenerating.

Functions (the shapes are in :data:`SIGNATURES`):
- dynamics(x, u, p, d) -> x_dot                          Eqs 52, 53, 58 + kinematic rows
- dynamics_jacobians(x, u, p, d) -> (df/dx, df/du, df/d(M_R, L_r))
- rk4_step(x, u, p, d, dt) -> x_next                     one classical RK4 step
- <law>(x, ref, p_hat, gains) -> (v_theta, v_delta, diag_0, diag_1, v_l, v_r)  one per file of
  derivation/controllers/ (smc: Eqs 61-70, diagnostics S_theta, S_delta); v_l, v_r Eqs 50-51
- ekf_predict(xa, P, u, p, Q, dt) -> (xa_pred, P_pred)   augmented RK4 map, exact Jacobian
- ekf_update(xa_pred, P_pred, y, R_meas) -> (xa, P, innovation)  Joseph form, y = x
- geometry(p) -> (M, L, J_r, J)                          Eqs 24, 26, 27 (rider effect, Fig 28)
- wheel_speeds(x, p) -> (omega_l, omega_r)               Eqs 14-15, 21: wheel-chassis speeds
- quasi_static(x, u, p) -> x_qs                          a variant's extra states (Eq 43)

The closed loop's kernels (rk4_step, the EKF's predictions, the laws) also get a run-constant
pair, <kernel>_constants and <kernel>_hoisted (codegen/hoisting.py, applied by
codegen/emit.py).

A plant variant with more states (paper_inductance: x + (i_L, i_R)) has the plant
functions at its own size (:func:`plant_signatures`) and ``quasi_static``; the control
laws and the EKF exist on the paper's six-state model only.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import sympy as sp

from sbr_codegen.codegen.measurement_update import (
    Measurement,
    joseph_update,
    sequential_update,
    symmetric_from_upper,
)
from sbr_codegen.codegen.sympy2casadi import Translator, bind
from sbr_codegen.derivation import symbols as S
from sbr_codegen.derivation.controllers import ControlLaw

NX, NU, ND, NP = len(S.STATE), len(S.INPUT), len(S.DISTURBANCE), len(S.PARAMS)
NXA = NX + len(S.ESTIMATED)
NREF, NGAINS = len(S.REFERENCE), len(S.GAINS)  # NGAINS: the SMC law's gains
EST_INDEX = tuple(S.PARAMS.index(s) for s in S.ESTIMATED)  # where M_R, L_r sit in p

Signature = tuple[tuple[tuple[str, int, int], ...], tuple[tuple[str, int, int], ...]]


def plant_signatures(nx: int) -> dict[str, Signature]:
    """The signatures of a plant's functions (dynamics, dynamics_jacobians, rk4_step) for a
    state of ``nx`` entries (the paper's six, or a variant's more)."""
    return {
        "dynamics": ((("x", nx, 1), ("u", NU, 1), ("p", NP, 1), ("d", ND, 1)),
                     (("x_dot", nx, 1),)),
        "dynamics_jacobians": ((("x", nx, 1), ("u", NU, 1), ("p", NP, 1), ("d", ND, 1)),
                               (("df_dx", nx, nx), ("df_du", nx, NU), ("df_dtheta", nx, 2))),
        "rk4_step": ((("x", nx, 1), ("u", NU, 1), ("p", NP, 1), ("d", ND, 1), ("dt", 1, 1)),
                     (("x_next", nx, 1),)),
    }


def quasi_static_signature(n_extra: int) -> Signature:
    """quasi_static(x, u, p) -> x_qs: a variant's states beyond the paper's six at their
    quasi-static values (paper_inductance: the currents of Eq 43) at the paper's state."""
    return (("x", NX, 1), ("u", NU, 1), ("p", NP, 1)), (("x_qs", n_extra, 1),)


#: name -> ((argument, rows, cols), ...), ((output, rows, cols), ...): the paper's model
#: (a variant with more states has :func:`plant_signatures` of its own size).
SIGNATURES: dict[str, Signature] = {
    **plant_signatures(NX),
    "ekf_predict": ((("xa", NXA, 1), ("P", NXA, NXA), ("u", NU, 1), ("p", NP, 1),
                     ("Q", NXA, NXA), ("dt", 1, 1)),
                    (("xa_pred", NXA, 1), ("P_pred", NXA, NXA))),
    "geometry": ((("p", NP, 1),),
                 (("M", 1, 1), ("L", 1, 1), ("J_r", 1, 1), ("J", 1, 1))),
    "wheel_speeds": ((("x", NX, 1), ("p", NP, 1)), (("omega_l", 1, 1), ("omega_r", 1, 1))),
    "ekf_update": ((("xa_pred", NXA, 1), ("P_pred", NXA, NXA), ("y", NX, 1),
                    ("R_meas", NX, NX)),
                   (("xa", NXA, 1), ("P", NXA, NXA), ("innovation", NX, 1))),
    "ekf_update_diagonal": ((("xa_pred", NXA, 1), ("P_pred", NXA, NXA), ("y", NX, 1),
                             ("r_meas", NX, 1)),
                            (("xa", NXA, 1), ("P", NXA, NXA), ("innovation", NX, 1))),
}


def controller_signature(law: ControlLaw) -> tuple:
    """The one signature of every control law: (x, ref, p_hat, gains) -> (v_theta, v_delta,
    its two diagnostics, v_l, v_r); only the number of gains differs between laws."""
    return ((("x", NX, 1), ("ref", NREF, 1), ("p_hat", NP, 1), ("gains", len(law.gains), 1)),
            (("v_theta", 1, 1), ("v_delta", 1, 1), *((n, 1, 1) for n, _ in law.diagnostics),
             ("v_l", 1, 1), ("v_r", 1, 1)))


def signatures(laws: dict[str, ControlLaw]) -> dict:
    """SIGNATURES with one entry per control law."""
    return {**SIGNATURES, **{name: controller_signature(law) for name, law in laws.items()}}


def _args(sig: tuple) -> list[ca.SX]:
    """One symbol per argument of the signature ``sig`` (its names and shapes)."""
    return [ca.SX.sym(a, r, c) for a, r, c in sig[0]]


def _function(prefix: str, name: str, args: list[ca.SX], outs: list[ca.SX],
              sig: tuple | None = None) -> ca.Function:
    arg_names = [a for a, _, _ in (sig or SIGNATURES[name])[0]]
    out_names = [o for o, _, _ in (sig or SIGNATURES[name])[1]]
    # Dense outputs: the C API then writes every entry, column-major, so callers can
    # hand it plain buffers.
    return ca.Function(f"{prefix}_{name}", args, [ca.densify(o) for o in outs],
                       arg_names, out_names, {"cse": True})


@dataclass(frozen=True)
class Plant:
    """A model's continuous dynamics as a CasADi map (x, u, p, d) -> x_dot.

    ``f_tan`` is the same map with every tan(x_j) an argument t (tan of x[``tan_of``]):
    f(x, ..) = f_tan(x, .., tan(x[tan_of])) operation for operation, and the Jacobian takes
    d tan(x_j) / dx_j = 1 + tan(x_j)^2 from the value already computed, where CasADi's AD
    of tan would call cos (a libm call per differentiated stage of the EKF prediction).
    """

    f: ca.Function
    f_tan: ca.Function  # (x, u, p, d, t) -> x_dot
    tan_of: tuple[int, ...]

    @property
    def nx(self) -> int:
        """The number of states."""
        return self.f.size1_in(0)

    @classmethod
    def from_sympy(cls, x_dot: list[sp.Expr], state: tuple[sp.Symbol, ...] = S.STATE,
                   coefficients: dict[sp.Symbol, sp.Expr] | None = None) -> Plant:
        """Each row is translated in the shorter of its two exact forms, as derived or
        ``sp.cancel``-ed (one fraction): the paper's yaw row (Eq 58 as derived, 867
        operations) cancels to 85, the other rows stay as derived. ``state`` is the
        model's state vector (the paper's six, or a variant's more). With
        ``coefficients`` (symbol -> expression in the parameters: the rows of
        :func:`~sbr_codegen.codegen.collected.undisturbed_rows`) the rows are translated
        as given, each coefficient symbol bound to its translated expression."""
        x, u, p, d = _args(plant_signatures(len(state))["dynamics"])
        binding = {**bind(state, x), **bind(S.INPUT, u), **bind(S.PARAMS, p),
                   **bind(S.DISTURBANCE, d)}
        if coefficients is None:
            rows = [min((e, sp.cancel(e)), key=sp.count_ops) for e in x_dot]
        else:
            rows = list(x_dot)
            tr_p = Translator(binding)
            binding.update({k: tr_p(v) for k, v in coefficients.items()})
        tans = sorted({a for e in rows for a in e.atoms(sp.tan) if a.args[0] in state},
                      key=sp.default_sort_key)
        t = ca.SX.sym("t", len(tans))
        # The same translation (same operand order) with each tan(x_j) bound to t_k.
        tan_binding = dict(zip(tans, ca.vertsplit(t), strict=True))
        tr, tr_tan = Translator(binding), Translator({**binding, **tan_binding})
        return cls(ca.Function("f", [x, u, p, d], [ca.vertcat(*[tr(e) for e in rows])]),
                   ca.Function("f_tan", [x, u, p, d, t], [ca.vertcat(*[tr_tan(e) for e in rows])]),
                   tuple(state.index(a.args[0]) for a in tans))

    def derivatives(self, z, theta, u, p):
        """f at (z, theta) with d = 0, and its Jacobians df/dz, df/dtheta (tan's derivative
        from its value: class docstring)."""
        t = ca.vertcat(*[ca.tan(z[j]) for j in self.tan_of])
        t_s = ca.SX.sym("t", len(self.tan_of))
        zs, ths = ca.SX.sym("z", NX), ca.SX.sym("theta", 2)
        us, ps = ca.SX.sym("u", NU), ca.SX.sym("p", NP)
        f_t = self.f_tan(zs, us, with_estimates(ps, ths), ca.SX.zeros(ND), t_s)
        dt_dz = ca.SX(len(self.tan_of), NX)  # d tan(z_j) / dz = (1 + tan^2) e_j
        for k, j in enumerate(self.tan_of):
            dt_dz[k, j] = 1 + t_s[k] ** 2
        df_dz = ca.jacobian(f_t, zs) + ca.jacobian(f_t, t_s) @ dt_dz
        stage = ca.Function("stage", [zs, ths, us, ps, t_s],
                            [f_t, df_dz, ca.jacobian(f_t, ths)])
        return stage(z, theta, u, p, t)

    def rk4(self, x, u, p, d, dt):
        """One classical Runge-Kutta 4 step of the continuous dynamics."""
        k1 = self.f(x, u, p, d)
        k2 = self.f(x + dt / 2 * k1, u, p, d)
        k3 = self.f(x + dt / 2 * k2, u, p, d)
        k4 = self.f(x + dt * k3, u, p, d)
        return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    def rk4_augmented(self, x, theta, u, p, dt):
        """The RK4 step of the augmented model (x, theta), theta = (M_R, L_r) held constant
        with d = 0, and its Jacobian [A B] = d x_next / d(x, theta) (NX x NXA).

        The sensitivities go stage by stage (the exact chain rule of the four stages):
        with S_1 = [I 0] and z_1 = x, stage i gives k_i = f(z_i) and
        dk_i = df/dx(z_i) S_i + df/dtheta(z_i) [0 I]; then z_i+1 = x + c_i dt k_i,
        S_i+1 = [I 0] + c_i dt dk_i (c = 1/2, 1/2, 1), and
        [A B] = [I 0] + dt/6 (dk_1 + 2 dk_2 + 2 dk_3 + dk_4). Each stage differentiates f
        once at one point (sparse, 16 entries) instead of pushing every direction through
        the whole RK4 graph as AD of the map would.
        """
        E = ca.horzcat(ca.SX.eye(NX), ca.SX(NX, 2))       # d x / d(x, theta)
        E_theta = ca.horzcat(ca.SX(2, NX), ca.SX.eye(2))  # d theta / d(x, theta)
        z_i, S_i, ks, dks = x, E, [], []
        for c in (0.5, 0.5, 1.0, None):
            k, df_dx, df_dtheta = self.derivatives(z_i, theta, u, p)
            dk = df_dx @ S_i + df_dtheta @ E_theta
            ks.append(k)
            dks.append(dk)
            if c is not None:
                z_i, S_i = x + c * dt * k, E + c * dt * dk
        x_next = x + dt / 6 * (ks[0] + 2 * ks[1] + 2 * ks[2] + ks[3])
        jac = E + dt / 6 * (dks[0] + 2 * dks[1] + 2 * dks[2] + dks[3])
        return x_next, jac


def with_estimates(p: ca.SX, theta: ca.SX) -> ca.SX:
    """The parameter vector p with (M_R, L_r) replaced by the entries of ``theta``."""
    entries = [p[i] for i in range(NP)]
    for k, i in enumerate(EST_INDEX):
        entries[i] = theta[k]
    return ca.vertcat(*entries)


def plant_functions(prefix: str, plant: Plant, stepper: Plant | None = None) -> list[ca.Function]:
    """dynamics, dynamics_jacobians, rk4_step of one plant model (of its own state size);
    rk4_step from ``stepper`` if given (the same rows in another exact form: the
    collected one of codegen/collected.py, which the closed loop evaluates four times per
    period)."""
    sigs = plant_signatures(plant.nx)
    x, u, p, d = _args(sigs["dynamics"])
    xdot = plant.f(x, u, p, d)
    theta = ca.SX.sym("theta", 2)
    xdot_theta = plant.f(x, u, with_estimates(p, theta), d)
    jac_theta = ca.substitute(ca.jacobian(xdot_theta, theta), theta,
                              ca.vertcat(*[p[i] for i in EST_INDEX]))
    xs, us, ps, ds, dt = _args(sigs["rk4_step"])
    return [
        _function(prefix, "dynamics", [x, u, p, d], [xdot], sigs["dynamics"]),
        _function(prefix, "dynamics_jacobians", [x, u, p, d],
                  [ca.jacobian(xdot, x), ca.jacobian(xdot, u), jac_theta],
                  sigs["dynamics_jacobians"]),
        _function(prefix, "rk4_step", [xs, us, ps, ds, dt],
                  [(stepper or plant).rk4(xs, us, ps, ds, dt)], sigs["rk4_step"]),
    ]


def quasi_static_function(prefix: str, values: tuple[sp.Expr, ...]) -> ca.Function:
    """quasi_static(x, u, p) -> x_qs: a variant's extra states as functions of the paper's
    state, the voltages and the parameters (paper_inductance: Eq 43's currents)."""
    sig = quasi_static_signature(len(values))
    x, u, p = _args(sig)
    tr = Translator({**bind(S.STATE, x), **bind(S.INPUT, u), **bind(S.PARAMS, p)})
    return _function(prefix, "quasi_static", [x, u, p], [ca.vertcat(*[tr(e) for e in values])],
                     sig)


def controller_function(prefix: str, name: str, law: ControlLaw, wheels: dict[str, sp.Expr],
                        collected: tuple[list[sp.Expr], dict[sp.Symbol, sp.Expr]] | None = None
                        ) -> ca.Function:
    """One control law from its SymPy expressions; ``wheels`` are v_l, v_r in v_theta,
    v_delta (Eqs 50-51). A symbol outside x, ref, p_hat and the law's gains is an error.
    With ``collected`` (the voltages and coefficients of
    :func:`~sbr_codegen.codegen.collected.collected_law`) the law is translated in the
    form of fewer operations: that one (the SMC: 207 against 304) or as derived (a linear
    law such as LQR: 65 against 75), each coefficient symbol bound to its translation."""
    sig = controller_signature(law)
    args = _args(sig)
    x, ref, p_hat, gains = args
    binding = {**bind(S.STATE, x), **bind(S.REFERENCE, ref), **bind(S.PARAMS, p_hat),
               **bind(law.gains, gains)}

    def translated(voltages: tuple[sp.Expr, ...], coefficients: dict) -> ca.Function:
        tr_p = Translator(binding)
        tr = Translator({**binding, **{k: tr_p(v) for k, v in coefficients.items()}})
        v_th, v_de = (tr(v) for v in voltages)
        tr_v = Translator({**binding, S.v_theta: v_th, S.v_delta: v_de})
        outs = [v_th, v_de, *(tr(e) for _, e in law.diagnostics), tr_v(wheels["v_l"]),
                tr_v(wheels["v_r"])]
        return _function(prefix, name, args, outs, sig)

    forms = [translated((law.v_theta, law.v_delta), {})]
    if collected is not None:
        forms.append(translated(tuple(collected[0]), collected[1]))
    return min(forms, key=lambda f: f.n_instructions())  # a tie: as derived


def ekf_functions(prefix: str, plant: Plant) -> list[ca.Function]:
    """EKF on xa = x + (M_R, L_r) with random-walk parameters and y = x (six states).

    Prediction: xa_pred = Phi(xa) with Phi the RK4 map of the augmented model (no
    disturbance, d = 0, as the paper assumes), F = dPhi/dxa = [[A, B], [0, I]] exactly
    (:meth:`Plant.rk4_augmented`; the parameter rows are identity),
    P_pred = F P F^T + Q (Q is the covariance added per step), formed from the blocks:
    with M = [A B] P, P_pred = [[M [A B]^T, M[:, 6:]], [., P_theta]] + Q.
    Update (Joseph form): K = P H^T (H P H^T + R)^-1, xa = xa_pred + K (y - H xa_pred),
    P = (I - K H) P (I - K H)^T + K R K^T, H = [I_6 0].
    The corrected (M_R, L_r) are then projected onto the physical set M_R >= 0, L_r >= 0
    (estimate projection, a standard constrained-EKF step): without it the estimate at
    the paper's lower limit (M_R = 0) crosses into negative masses and diverges.
    """
    xa, P, u, p, Q, dt = _args(SIGNATURES["ekf_predict"])
    x, theta = xa[:NX], xa[NX:]
    x_next, AB = plant.rk4_augmented(x, theta, u, p, dt)
    M = AB @ P  # the state rows of F P
    P_pred = ca.vertcat(ca.horzcat(M @ AB.T, M[:, NX:]),
                        ca.horzcat(M[:, NX:].T, P[NX:, NX:])) + Q
    predict = _function(prefix, "ekf_predict", [xa, P, u, p, Q, dt],
                        [ca.vertcat(x_next, theta), symmetric_from_upper(P_pred)])

    xp, Pp, y, Rm = _args(SIGNATURES["ekf_update"])
    full_state = Measurement.of(xp, xp[:NX])  # y = x: H = [I_6 0]
    corrected, P_new, innovation = joseph_update(xp, Pp, y, full_state, Rm)
    update = _function(prefix, "ekf_update", [xp, Pp, y, Rm],
                       [physical(corrected), P_new, innovation])
    xd, Pd, yd, rd = _args(SIGNATURES["ekf_update_diagonal"])
    corrected, P_new, innovation = sequential_update(xd, Pd, yd, Measurement.of(xd, xd[:NX]), rd)
    diagonal = _function(prefix, "ekf_update_diagonal", [xd, Pd, yd, rd],
                         [physical(corrected), P_new, innovation])
    return [predict, update, diagonal]


def physical(xa: ca.SX) -> ca.SX:
    """The estimate with (M_R, L_r) projected onto M_R >= 0, L_r >= 0 (a sensor set's bias
    states beyond them are signed)."""
    return ca.vertcat(xa[:NX], ca.fmax(xa[NX:NXA], 0), xa[NXA:])


def geometry_function(prefix: str, quantities: dict[str, sp.Expr]) -> ca.Function:
    """M (below Eq 27), L (Eq 27), J_r (Eq 26), J = J_r + J_v (Eq 24) from p."""
    (p,) = _args(SIGNATURES["geometry"])
    tr = Translator(bind(S.PARAMS, p))
    names = [o for o, _, _ in SIGNATURES["geometry"][1]]
    return _function(prefix, "geometry", [p], [tr(quantities[n]) for n in names])


def wheel_speeds_function(prefix: str, speeds: dict[str, sp.Expr]) -> ca.Function:
    """Each wheel's speed relative to the chassis (what its motor turns), from x and p:
    ``speeds`` are omega_l, omega_r in the state and the constants (Eqs 14-15, 21)."""
    x, p = _args(SIGNATURES["wheel_speeds"])
    tr = Translator({**bind(S.STATE, x), **bind(S.PARAMS, p)})
    return _function(prefix, "wheel_speeds", [x, p], [tr(speeds[n]) for n in
                                                      ("omega_l", "omega_r")])
