"""Generated C (through sbr_codegen.runtime.compiled) against independent paths.

SymPy expressions (lambdified) and the paper's printed closed forms (Eqs 52, 53, 58)
must agree with the compiled code at 1,000 seeded points over the physical range.
"""

import numpy as np
import pytest
import sympy as sp

from sbr_codegen.codegen.models import smc_law
from sbr_codegen.derivation import newton, printed, smc
from sbr_codegen.derivation import symbols as S
from sbr_codegen.runtime import compiled as g
from tests.points import physical_points

ARGS = S.STATE + S.INPUT + S.PARAMS + S.DISTURBANCE
N = 1000


def _rel(a, b, floor=0.0):
    """|a - b| relative to the larger of |a|, |b| and ``floor``: a value that is a small
    difference of large terms (a row near 0 at one point) carries the rounding of those
    terms, so its error is judged against the row's size (``floor``), not its own."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = np.maximum(np.maximum(np.abs(a), np.abs(b)), floor)
    return np.where(scale > 0, np.abs(a - b) / np.where(scale > 0, scale, 1), 0.0)


@pytest.fixture(scope="module")
def pts():
    return physical_points(N, seed=11)


def _printed_x_dot():
    pr = printed.BY_NAME
    return [S.theta_p_dot, newton.expand_aux(pr["theta_p_ddot"].expr),
            S.x_wm_dot, newton.expand_aux(pr["x_wm_ddot"].expr),
            S.delta_dot, newton.expand_aux(pr["delta_ddot"].expr)]


def test_dynamics_generated_vs_sympy_vs_printed(pts):
    f_sym = sp.lambdify(ARGS, newton.state_derivative(), "numpy")
    f_pri = sp.lambdify(ARGS, _printed_x_dot(), "numpy")
    # each row's size over the points; 1e-3 of it is where cancellation starts to dominate
    floor = 1e-3 * np.abs(g.dynamics(pts["x"], pts["u"], pts["p"], pts["d"])).max(axis=0)
    for i in range(N):
        x, u, p, d = (pts[k][i] for k in "xupd")
        gen = g.dynamics(x, u, p, d)
        assert _rel(gen, f_sym(*x, *u, *p, *d), floor).max() <= 1e-12
        # the printed forms are the paper's flat floor: compared with the slope at 0
        flat = p.copy()
        flat[S.PARAMS.index(S.alpha_slope)] = 0.0
        assert _rel(g.dynamics(x, u, flat, d), f_pri(*x, *u, *flat, *d), floor).max() <= 1e-12


def test_jacobians_vs_symbolic_and_central_differences(pts):
    xdot = sp.Matrix(newton.state_derivative())
    jac = sp.lambdify(ARGS, [xdot.jacobian(S.STATE), xdot.jacobian(S.INPUT),
                             xdot.jacobian(S.ESTIMATED)], "numpy")
    for i in range(0, N, 5):
        x, u, p, d = (pts[k][i] for k in "xupd")
        jx, ju, jt = g.dynamics_jacobians(x, u, p, d)
        sx, su, st = (np.array(m, float) for m in jac(*x, *u, *p, *d))
        for gen, ref in ((jx, sx), (ju, su), (jt, st)):
            big = np.abs(ref).max()
            assert np.abs(gen - ref).max() <= 1e-12 * big
        # central differences on x (step scaled to each entry)
        for j in range(6):
            h = 1e-6 * max(1.0, abs(x[j]))
            e = np.zeros(6)
            e[j] = h
            fd = (g.dynamics(x + e, u, p, d) - g.dynamics(x - e, u, p, d)) / (2 * h)
            assert np.abs(fd - jx[:, j]).max() <= 1e-6 * max(1.0, np.abs(jx[:, j]).max())


def test_rk4_step_is_classical_rk4_of_dynamics(pts):
    x, u, p, d = (pts[k][0] for k in "xupd")
    dt = 1e-3
    k1 = g.dynamics(x, u, p, d)
    k2 = g.dynamics(x + dt / 2 * k1, u, p, d)
    k3 = g.dynamics(x + dt / 2 * k2, u, p, d)
    k4 = g.dynamics(x + dt * k3, u, p, d)
    ref = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.abs(g.rk4_step(x, u, p, d, dt) - ref).max() <= 1e-14 * np.abs(ref).max()


def test_smc_enforces_reaching_law_through_generated_dynamics(pts):
    """Eqs 63-64: v = smc(x, ref, p_hat) in dynamics(x, v, p_hat, 0) gives S_dot = -K tanh S."""
    rng = np.random.default_rng(5)
    for i in range(200):
        x, p = pts["x"][i], pts["p"][i]
        ref = rng.uniform(-0.5, 0.5, 6)
        gains = rng.uniform(0.5, 50, 4)
        v_th, v_de, s_th, s_de, v_l, v_r = g.smc(x, ref, p, gains)
        xdot = g.dynamics(x, [v_th, v_de], p, np.zeros(3))
        sdot_th = xdot[1] - ref[2] + gains[1] * (x[1] - ref[1])
        sdot_de = xdot[5] - ref[5] + gains[3] * (x[5] - ref[4])
        assert abs(sdot_th + gains[0] * np.tanh(s_th)) <= 1e-9 * max(1, abs(sdot_th))
        assert abs(sdot_de + gains[2] * np.tanh(s_de)) <= 1e-9 * max(1, abs(sdot_de))
        assert v_l == pytest.approx((v_th + v_de) / 2, rel=1e-15)
        assert v_r == pytest.approx((v_th - v_de) / 2, rel=1e-15)


def test_smc_generated_vs_sympy(pts):
    law = smc_law()
    args = S.STATE + S.REFERENCE + S.PARAMS + S.GAINS
    f = sp.lambdify(args, [law["v_theta"], law["v_delta"], smc.S_theta, smc.S_delta], "numpy")
    rng = np.random.default_rng(6)
    for i in range(200):
        x, p = pts["x"][i], pts["p"][i]
        ref, gains = rng.uniform(-0.5, 0.5, 6), rng.uniform(0.5, 50, 4)
        assert _rel(g.smc(x, ref, p, gains)[:4], f(*x, *ref, *p, *gains)).max() <= 1e-12


def _spd(P):
    """Positive definite (P is symmetric by construction: symmetric_from_upper)."""
    try:
        np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        return False
    return True


def _open_loop_ekf(theta_p0: float, P_diag, Q_diag, R_diag):
    """The true rider 200 kg / 3 m, the filter starting at the nominal rider:
    (p_true, x, xa, P, Q, R)."""
    x = np.r_[theta_p0, np.zeros(5)]
    xa = np.r_[x, g.NOMINAL[list(g.ESTIMATED_INDEX)]]
    return (g.params(M_R=200.0, L_r=3.0), x, xa, *map(np.diag, (P_diag, Q_diag, R_diag)))


def test_ekf_covariance_stays_spd_over_10000_noisy_cycles():
    rng = np.random.default_rng(3)
    p_true, x, xa, P, Q, R = _open_loop_ekf(0.01, [1e-6] * 6 + [24.0**2, 0.54**2],
                                            [1e-10] * 6 + [1e-2, 1e-4], [1e-6] * 6)
    dt = 1e-3
    for k in range(10_000):
        u = np.array([np.sin(2e-3 * k), 0.3 * np.cos(1e-3 * k)])
        x = g.rk4_step(x, u, p_true, np.zeros(3), dt)
        if abs(x[0]) > 0.3:  # keep the open-loop plant near upright
            x[:2] = 0.0
        xa, P = g.ekf_predict(xa, P, u, p_true, Q, dt)
        xa, P, _ = g.ekf_update(xa, P, x + rng.normal(0, 1e-3, 6), R)
        assert _spd(P), k
    assert np.isfinite(xa).all()


def test_ekf_converges_with_true_model_and_exact_measurements():
    p_true, x, xa, P, Q, R = _open_loop_ekf(0.05, [1e-8] * 6 + [40.0**2, 1.0**2],
                                            [1e-12] * 6 + [1e-6, 1e-8], [1e-10] * 6)
    dt = 1e-3
    for k in range(3000):
        u = np.array([2.0 * np.sin(6e-3 * k), 0.0])
        x = g.rk4_step(x, u, p_true, np.zeros(3), dt)
        xa, P = g.ekf_predict(xa, P, u, p_true, Q, dt)
        xa, P, _ = g.ekf_update(xa, P, x, R)
    assert xa[6] == pytest.approx(200.0, rel=0.01)
    assert xa[7] == pytest.approx(3.0, rel=0.01)


def test_shape_errors_name_the_argument():
    x, u, p, d = np.zeros(6), np.zeros(2), g.NOMINAL, np.zeros(3)
    with pytest.raises(ValueError, match="argument 'u' has shape \\(3,\\), expected \\(2,\\)"):
        g.dynamics(x, np.zeros(3), p, d)
    with pytest.raises(ValueError, match="'P'.*expected \\(8, 8\\)"):
        g.ekf_predict(np.zeros(8), np.eye(6), u, p, np.eye(8), 1e-3)
    with pytest.raises(TypeError, match="takes 4 arguments"):
        g.dynamics(x, u, p)


def test_params_and_names():
    assert g.STATE_NAMES == ("theta_p", "theta_p_dot", "x_wm", "x_wm_dot", "delta", "delta_dot")
    assert g.PARAM_NAMES == tuple(S.names(S.PARAMS))
    p = g.params(M_R=200.0)
    assert p[g.PARAM_NAMES.index("M_R")] == 200.0 and g.NOMINAL[g.PARAM_NAMES.index("M_R")] == 80
    with pytest.raises(ValueError, match="unknown parameter 'M_r'"):
        g.params(M_r=1.0)


@pytest.mark.parametrize("name,back_emf", [("lagrangian", "absolute"),
                                           ("lagrangian_relative", "relative")])
def test_lagrangian_generated_vs_sympy(pts, name, back_emf):
    """The independent model goes through the same codegen: C == SymPy to 1e-12."""
    from sbr_codegen.derivation import lagrange

    f_sym = sp.lambdify(ARGS, lagrange.state_derivative(back_emf), "numpy")
    model = g.model(name)
    for i in range(N):
        x, u, p, d = (pts[k][i] for k in "xupd")
        assert _rel(model.dynamics(x, u, p, d), f_sym(*x, *u, *p, *d)).max() <= 1e-12


def test_missing_compiler_is_one_clear_error(monkeypatch):
    from sbr_codegen.runtime import build

    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setattr(build.shutil, "which", lambda name: None)
    with pytest.raises(build.CompilerNotFound, match="no C compiler found .* install gcc"):
        build.find_compiler()
