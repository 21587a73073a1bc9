"""``codegen/functions.py`` on its own: the CasADi functions it assembles, built here in the
test process from a small made-up plant and control law, against NumPy written out by hand.

The paper's model goes through the same assembly (``emit.build_functions``); what is
checked here is the assembly itself (argument order, names, the RK4 step, the Jacobians,
the EKF's prediction and Joseph update with the estimate projection, the SMC outputs),
independently of the derivation and of the committed ``generated/`` code.
"""

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from sbr_codegen.codegen import functions as F
from sbr_codegen.derivation import symbols as S
from sbr_codegen.derivation.controllers import ControlLaw

NX, NXA = F.NX, F.NXA
I_MR, I_LR = F.EST_INDEX
P_NOM = np.array([c.nominal for c in S.TABLE])


def _toy_x_dot() -> list[sp.Expr]:
    """A plant in the project's symbols using every argument vector (and M_R, L_r)."""
    th, thd, xw, xwd, de, ded = S.STATE
    return [thd,
            S.g * sp.sin(th) / (S.h + S.L_r) - S.K_m * S.v_theta / (S.M_R + S.M_V) + S.f_dp / S.M_V,
            xwd,
            -S.K_e * xwd + S.R * S.v_theta + S.M_R * th / 100 + sp.tan(th) / 10,
            ded,
            S.v_delta / (S.J_v + S.M_R * S.L_r**2) - S.K_f * ded + S.f_dl - 2 * S.f_dr
            + S.g * sp.tan(de) / 10]


def toy_f(x, u, p, d) -> np.ndarray:
    """The same plant, by hand."""
    P = dict(zip(S.names(S.PARAMS), p, strict=True))
    th, thd, _, xwd, _, ded = x
    return np.array([
        thd,
        P["g"] * np.sin(th) / (P["h"] + P["L_r"]) - P["K_m"] * u[0] / (P["M_R"] + P["M_V"])
        + d[0] / P["M_V"],
        xwd,
        -P["K_e"] * xwd + P["R"] * u[0] + P["M_R"] * th / 100 + np.tan(th) / 10,
        ded,
        u[1] / (P["J_v"] + P["M_R"] * P["L_r"] ** 2) - P["K_f"] * ded + d[1] - 2 * d[2]
        + P["g"] * np.tan(x[4]) / 10])


def toy_rk4(x, u, p, d, dt) -> np.ndarray:
    k1 = toy_f(x, u, p, d)
    k2 = toy_f(x + dt / 2 * k1, u, p, d)
    k3 = toy_f(x + dt / 2 * k2, u, p, d)
    k4 = toy_f(x + dt * k3, u, p, d)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def toy_law() -> ControlLaw:
    """A law using the state, the reference, the rider and all four SMC gains."""
    return ControlLaw(
        v_theta=S.K_theta * S.theta_p + S.a_theta * S.theta_d_dot + S.M_R,
        v_delta=S.K_delta * (S.delta - S.delta_d) + S.a_delta * S.delta_d_ddot * S.L_r,
        diagnostics=(("S_theta", S.theta_p_dot + S.theta_d),
                     ("S_delta", S.delta_dot - S.delta_d_dot)),
        gains=(S.K_theta, S.a_theta, S.K_delta, S.a_delta))


#: made-up wheel voltages (Eqs 50-51 have v_r = (v_theta - v_delta) / 2)
TOY_WHEELS = {"v_l": (S.v_theta + S.v_delta) / 2, "v_r": (S.v_theta - 3 * S.v_delta) / 2}


@pytest.fixture(scope="module")
def fns() -> dict[str, ca.Function]:
    plant = F.Plant.from_sympy(_toy_x_dot())
    funcs = [*F.plant_functions("toy", plant),
             F.controller_function("toy", "smc", toy_law(), TOY_WHEELS),
             *F.ekf_functions("toy", plant),
             F.geometry_function("toy", {"M": S.M_R + S.M_V, "L": S.h * S.L_r,
                                         "J_r": S.M_R * S.L_r**2, "J": S.J_v - S.M_R}),
             F.wheel_speeds_function("toy", {"omega_l": S.x_wm_dot / S.R - S.theta_p_dot,
                                             "omega_r": S.delta_dot * S.D - S.theta_p_dot})]
    return {f.name().removeprefix("toy_"): f for f in funcs}


def _np(*outs) -> list[np.ndarray]:
    return [np.array(o, dtype=float) for o in outs]


def _point(seed: int):
    rng = np.random.default_rng(seed)
    p = P_NOM.copy()
    p[I_MR], p[I_LR] = rng.uniform(0, 250), rng.uniform(0.1, 3)
    p[list(S.PARAMS).index(S.K_f)] = rng.uniform(0, 0.5)
    return rng.uniform(-1, 1, NX), rng.uniform(-10, 10, 2), p, rng.uniform(-5, 5, 3), rng


def test_names_signatures_and_dense_outputs(fns):
    sigs = F.signatures({"smc": toy_law()})
    assert set(fns) == set(sigs)
    for name, f in fns.items():
        args, outs = sigs[name]
        assert f.name() == f"toy_{name}"
        assert f.name_in() == [a for a, _, _ in args]
        assert f.name_out() == [o for o, _, _ in outs]
        for k, (_, r, c) in enumerate(args):
            assert (f.size1_in(k), f.size2_in(k)) == (r, c)
        for k, (_, r, c) in enumerate(outs):
            assert (f.size1_out(k), f.size2_out(k)) == (r, c) and f.nnz_out(k) == r * c


def test_a_control_law_has_the_one_documented_signature(fns):
    """derivation/controllers: <law>(x, ref, p_hat, gains) -> (v_theta, v_delta, its two
    diagnostics, v_l, v_r), the names the generated header documents and the rollout
    calls by position."""
    f = fns["smc"]
    assert f.name_in() == ["x", "ref", "p_hat", "gains"]
    assert [f.size1_in(k) for k in range(4)] == [6, 6, len(S.PARAMS), 4]
    assert f.name_out() == ["v_theta", "v_delta", "S_theta", "S_delta", "v_l", "v_r"]


def test_common_subexpressions_are_computed_once():
    """The emitted functions share repeated subexpressions (CasADi's cse option): sin(x0)
    appears in two outputs and is evaluated once."""
    x = ca.SX.sym("x", 6)
    outs = [ca.sin(x[0]) * x[1], ca.sin(x[0]) * x[2]]
    sig = ((("x", 6, 1),), (("a", 1, 1), ("b", 1, 1)))
    shared = F._function("toy", "pair", [x], outs, sig)
    plain = ca.Function("plain", [x], outs)
    assert plain.n_instructions() - shared.n_instructions() == 1  # one sin fewer
    np.testing.assert_array_equal(np.array(shared(np.arange(6.0)), float).ravel(),
                                  np.array(plain(np.arange(6.0)), float).ravel())


@pytest.mark.parametrize("seed", range(5))
def test_dynamics_rk4_and_jacobians(fns, seed):
    x, u, p, d, _ = _point(seed)
    (xdot,) = _np(fns["dynamics"](x, u, p, d))
    np.testing.assert_allclose(xdot.ravel(), toy_f(x, u, p, d), rtol=1e-14, atol=1e-14)
    (xn,) = _np(fns["rk4_step"](x, u, p, d, 0.01))
    np.testing.assert_allclose(xn.ravel(), toy_rk4(x, u, p, d, 0.01), rtol=1e-14, atol=1e-15)
    jx, ju, jt = _np(*fns["dynamics_jacobians"](x, u, p, d))
    for jac, vec, arg in ((jx, x, 0), (ju, u, 1), (jt, p[[I_MR, I_LR]], 2)):
        for j in range(vec.size):
            args = [x.copy(), u.copy(), p.copy(), d]
            h = 1e-6 * max(1.0, abs(vec[j]))
            target, idx = (args[arg], j) if arg < 2 else (args[2], (I_MR, I_LR)[j])
            target[idx] += h
            up = toy_f(*args)
            target[idx] -= 2 * h
            fd = (up - toy_f(*args)) / (2 * h)
            np.testing.assert_allclose(jac[:, j], fd, rtol=1e-6, atol=1e-7)



@pytest.mark.parametrize("seed", [5, 6])
def test_a_plant_from_coefficient_rows_binds_each_coefficient_to_its_parameters(seed):
    """``coefficients`` (codegen/collected.py's form): rows in coefficient symbols, each
    bound to its expression in the parameters, give the plant of the rows as written out
    (the toy plant by hand, to the same rounding)."""
    k1, k2, k3 = sp.symbols("kappa_1 kappa_2 kappa_3")
    coefficients = {k1: S.g / (S.h + S.L_r), k2: S.K_m / (S.M_R + S.M_V),
                    k3: 1 / (S.J_v + S.M_R * S.L_r**2)}
    rows = [e.subs({v: k for k, v in coefficients.items()}) for e in _toy_x_dot()]
    assert all(sum(r.has(k) for r in rows) == 1 for k in coefficients)  # each one used
    plant = F.Plant.from_sympy(rows, coefficients=coefficients)
    x, u, p, d, _ = _point(seed)
    (xdot,) = _np(plant.f(x, u, p, d))
    np.testing.assert_allclose(xdot.ravel(), toy_f(x, u, p, d), rtol=1e-14, atol=1e-14)

def test_smc_outputs_in_order_with_the_wheel_voltages_of_the_law(fns):
    x, _, p, _, rng = _point(7)
    ref, gains = rng.uniform(-1, 1, 6), rng.uniform(0.5, 5, 4)
    v_th, v_de, s_th, s_de, v_l, v_r = (float(o) for o in fns["smc"](x, ref, p, gains))
    assert v_th == pytest.approx(gains[0] * x[0] + gains[1] * ref[1] + p[I_MR], rel=1e-14)
    assert v_de == pytest.approx(gains[2] * (x[4] - ref[3]) + gains[3] * ref[5] * p[I_LR],
                                 rel=1e-14)
    assert (s_th, s_de) == pytest.approx((x[1] + ref[0], x[5] - ref[4]), rel=1e-14)
    assert (v_l, v_r) == pytest.approx(((v_th + v_de) / 2, (v_th - 3 * v_de) / 2), rel=1e-14)


def test_geometry_outputs_in_order(fns):
    p = P_NOM.copy()
    M, L, J_r, J = (float(o) for o in fns["geometry"](p))
    P = dict(zip(S.names(S.PARAMS), p, strict=True))
    assert (M, L, J_r, J) == pytest.approx((P["M_R"] + P["M_V"], P["h"] * P["L_r"],
                                            P["M_R"] * P["L_r"] ** 2, P["J_v"] - P["M_R"]))


def test_wheel_speeds_outputs_in_order(fns):
    x, _, p, _, _ = _point(5)
    P = dict(zip(S.names(S.PARAMS), p, strict=True))
    got = [float(o) for o in fns["wheel_speeds"](x, p)]
    assert got == pytest.approx([x[3] / P["R"] - x[1], x[5] * P["D"] - x[1]], rel=1e-14)


def _augmented(xa, u, p, dt):
    q = p.copy()
    q[[I_MR, I_LR]] = xa[NX:]
    return np.r_[toy_rk4(xa[:NX], u, q, np.zeros(3), dt), xa[NX:]]


@pytest.mark.parametrize("seed", range(3))
def test_ekf_prediction(fns, seed):
    """xa_pred = RK4 map with (M_R, L_r) from xa and d = 0; P_pred = F P F^T + Q."""
    x, u, p, _, rng = _point(seed)
    xa = np.r_[x, rng.uniform(1, 250), rng.uniform(0.1, 3)]
    A = rng.normal(size=(NXA, NXA))
    P, Q = A @ A.T, np.diag(rng.uniform(0, 0.1, NXA))
    Q[0, 1] = Q[1, 0] = 0.01
    xa_pred, P_pred = _np(*fns["ekf_predict"](xa, P, u, p, Q, 0.01))
    np.testing.assert_allclose(xa_pred.ravel(), _augmented(xa, u, p, 0.01), rtol=1e-13)
    Fd = np.empty((NXA, NXA))
    for j in range(NXA):
        h = 1e-6 * max(1.0, abs(xa[j]))
        e = np.zeros(NXA)
        e[j] = h
        Fd[:, j] = (_augmented(xa + e, u, p, 0.01) - _augmented(xa - e, u, p, 0.01)) / (2 * h)
    np.testing.assert_allclose(P_pred, Fd @ P @ Fd.T + Q, rtol=1e-6, atol=1e-8)


def test_the_prediction_differentiates_tan_from_its_value(fns):
    """d tan(x_j)/dx_j = 1 + tan(x_j)^2 from the value each RK4 stage already has: the
    prediction's only cos calls are the derivative of the toy's sin(theta_p), one per
    stage (CasADi's AD of tan would add cos(delta) at every stage: 4 more here; the
    cos(theta_p) of tan(theta_p)'s it would share with sin's derivative)."""
    cg = ca.CodeGenerator("toy.c")
    cg.add(fns["ekf_predict"])
    text = cg.dump()
    assert text.count("=cos(") == 4 and text.count("=tan(") == 8


@pytest.mark.parametrize("seed", range(3))
def test_ekf_update_joseph_form_with_projection(fns, seed):
    rng = np.random.default_rng(seed)
    A, B = rng.normal(size=(NXA, NXA)), rng.normal(size=(NX, NX))
    P, R = A @ A.T + 0.1 * np.eye(NXA), B @ B.T + 0.1 * np.eye(NX)
    xa, y = np.r_[rng.normal(size=NX), 0.3, 0.2], rng.normal(size=NX) * 3
    xa_new, P_new, innov = _np(*fns["ekf_update"](xa, P, y, R))
    H = np.hstack([np.eye(NX), np.zeros((NX, 2))])
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    I_KH = np.eye(NXA) - K @ H
    corrected = xa + K @ (y - xa[:NX])
    np.testing.assert_allclose(innov.ravel(), y - xa[:NX], rtol=1e-15)
    np.testing.assert_allclose(xa_new.ravel(), np.r_[corrected[:NX], np.maximum(corrected[NX:], 0)],
                               rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(P_new, I_KH @ P @ I_KH.T + K @ R @ K.T, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_ekf_update_diagonal_is_the_joseph_form_with_projection(fns, seed):
    """The channel-by-channel update takes R's diagonal (r_meas): the Joseph posterior of
    R = diag(r_meas), the rider projected onto >= 0 (innovations large enough to cross 0)."""
    rng = np.random.default_rng(10 + seed)
    A = rng.normal(size=(NXA, NXA))
    P, r = A @ A.T + 0.1 * np.eye(NXA), rng.uniform(0.1, 2.0, NX)
    xa, y = np.r_[rng.normal(size=NX), 0.3, 0.2], rng.normal(size=NX) * 3
    xa_new, P_new, innov = _np(*fns["ekf_update_diagonal"](xa, P, y, r))
    H = np.hstack([np.eye(NX), np.zeros((NX, 2))])
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + np.diag(r))
    I_KH = np.eye(NXA) - K @ H
    corrected = xa + K @ (y - xa[:NX])
    np.testing.assert_allclose(innov.ravel(), y - xa[:NX], rtol=1e-15)
    np.testing.assert_allclose(xa_new.ravel(), np.r_[corrected[:NX], np.maximum(corrected[NX:], 0)],
                               rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(P_new, I_KH @ P @ I_KH.T + K @ np.diag(r) @ K.T, rtol=1e-10,
                               atol=1e-12)
    assert (corrected[NX:] < 0).any() or seed > 0  # seed 0 exercises the projection



def test_with_estimates_replaces_exactly_the_rider():
    p, theta = ca.SX.sym("p", F.NP), ca.SX.sym("t", 2)
    f = ca.Function("w", [p, theta], [F.with_estimates(p, theta)])
    out = np.array(f(P_NOM, [7.0, 9.0])).ravel()
    want = P_NOM.copy()
    want[[I_MR, I_LR]] = 7.0, 9.0
    np.testing.assert_array_equal(out, want)


def test_quasi_static_has_its_signatures_names_and_shapes_and_its_values():
    """quasi_static(x, u, p) -> x_qs (a variant's extra states, Eq 43's currents for
    paper_inductance): the arguments named and shaped as its signature, the values the
    expressions'."""
    values = (S.v_theta / S.r - S.K_e * S.theta_p_dot, S.M_R * S.delta)
    f = F.quasi_static_function("t", values)
    (args, outs) = F.quasi_static_signature(len(values))
    assert [(f.name_in(i), f.size1_in(i), f.size2_in(i)) for i in range(f.n_in())] == \
        [tuple(a) for a in args]
    assert [(f.name_out(i), f.size1_out(i), f.size2_out(i)) for i in range(f.n_out())] == \
        [tuple(o) for o in outs]
    x, u = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6]), np.array([2.0, -1.0])
    p = np.array([c.nominal for c in S.TABLE])
    P = dict(zip(S.names(S.PARAMS), p, strict=True))
    want = [u[0] / P["r"] - P["K_e"] * x[1], P["M_R"] * x[4]]
    np.testing.assert_allclose(np.array(f(x, u, p)).ravel(), want, rtol=1e-15)
