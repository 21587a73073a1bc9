"""The python-control face (sbr_codegen.runtime.control_face): the StateSpace is the
generated Jacobians, its unstable pole is the audit's, LQR on it stabilises the linear
model and the nonlinear generated plant."""

import sys

import numpy as np
import pytest

from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import control_face as cf
from sbr_codegen.studies import audit

ct = pytest.importorskip("control")
Z6, Z2, Z3 = np.zeros(6), np.zeros(2), np.zeros(3)
RIDERS = [(80.0, 1.8), (200.0, 3.0), (0.0, 0.0)]


@pytest.mark.parametrize("model", ["paper", "lagrangian"])
@pytest.mark.parametrize("M_R,L_r", RIDERS)
def test_state_space_is_the_generated_jacobians_with_named_signals(model, M_R, L_r):
    p = g.params(M_R=M_R, L_r=L_r)
    lin = cf.linearize(Z6, Z2, p, model=model)
    A, B, _ = g.model(model).dynamics_jacobians(Z6, Z2, p, Z3)
    assert np.array_equal(lin.A, A) and np.array_equal(lin.B, B)
    assert np.array_equal(lin.C, np.eye(6)) and not lin.D.any()
    assert lin.state_labels == list(g.STATE_NAMES)
    assert lin.input_labels == list(g.INPUT_NAMES)
    assert lin.output_labels == list(g.STATE_NAMES)
    assert max(lin.poles().real) == pytest.approx(audit.unstable_pole(model, M_R, L_r),
                                                  rel=1e-12)


def test_linearize_away_from_upright_uses_the_point():
    x0, u0, p = np.array([0.3, 0.5, 0.0, -0.2, 0.4, 0.1]), np.array([1.0, -0.5]), g.NOMINAL
    A, B, _ = g.dynamics_jacobians(x0, u0, p, Z3)
    lin = cf.linearize(x0, u0, p)
    assert np.array_equal(lin.A, A) and np.array_equal(lin.B, B)
    with pytest.raises(ValueError, match="linearize: x0, u0 and p must be one point each"):
        cf.linearize(np.zeros((3, 6)), Z2, p)


def test_lqr_on_the_linearization_stabilises_linear_and_nonlinear_plant():
    p = g.params(M_R=200.0, L_r=3.0)
    lin = cf.linearize(Z6, Z2, p)
    assert max(lin.poles().real) > 1.0  # open loop: the upright is unstable
    K, _, _ = ct.lqr(lin, np.diag([100.0, 1, 100, 10, 100, 1]), np.eye(2))
    A_cl = lin.A - lin.B @ K
    assert max(np.linalg.eigvals(A_cl).real) < 0
    t, x0 = np.linspace(0.0, 10.0, 501), np.r_[0.01, Z6[1:]]
    linear = ct.initial_response(ct.ss(A_cl, np.zeros((6, 1)), np.eye(6), 0), t, x0).states
    ctrl, closed = ct.create_statefbk_iosystem(cf.nonlinear_system(p), K)
    plant = ct.input_output_response(closed, t, 0, X0=x0).states
    # the generated nonlinear plant under the same gain follows the linear closed loop
    # to second order in the 0.01 rad initial tilt, and is brought back upright
    assert np.abs(plant - linear).max() <= x0[0] ** 2
    assert abs(plant[0, -1]) < 0.1 * x0[0] and abs(plant[1, -1]) < 0.1 * x0[0]


def test_nonlinear_system_is_the_generated_dynamics():
    p, d = g.params(M_R=120.0, L_r=2.0), np.array([2.0, -1.0, 0.5])
    nl = cf.nonlinear_system(p, d=d)
    rng = np.random.default_rng(8)
    for _ in range(20):
        x, u = rng.uniform(-1, 1, 6), rng.uniform(-10, 10, 2)
        assert np.array_equal(nl.dynamics(0.0, x, u), g.dynamics(x, u, p, d))
        assert np.array_equal(nl.output(0.0, x, u), x)
    # open loop, constant input, against the compiled rk4_step
    u, dt, n = np.array([0.4, 0.1]), 1e-3, 300
    x, xs = np.r_[0.02, Z6[1:]], []
    for _ in range(n + 1):
        xs.append(x)
        x = g.rk4_step(x, u, p, d, dt)
    t = np.arange(n + 1) * dt
    res = ct.input_output_response(nl, t, np.tile(u, (n + 1, 1)).T, X0=xs[0],
                                   solve_ivp_method="DOP853",
                                   solve_ivp_kwargs={"rtol": 1e-11, "atol": 1e-14})
    xs = np.array(xs).T
    assert np.abs(res.states - xs).max() <= 1e-10 * np.abs(xs).max()


@pytest.mark.parametrize("model", ["paper", "lagrangian"])
def test_the_systems_are_named_by_their_model(model):
    """python-control connects systems by name: the linearisation and the nonlinear system
    of one model have distinct names, and the nonlinear system's outputs are its states,
    named as the generated code names them."""
    p = g.params(M_R=120.0, L_r=2.0)
    assert cf.linearize(Z6, Z2, p, model=model).name == f"sbr_{model}_linear"
    nl = cf.nonlinear_system(p, model=model)
    assert nl.name == f"sbr_{model}"
    assert nl.output_labels == nl.state_labels == list(g.STATE_NAMES)
    assert nl.input_labels == list(g.INPUT_NAMES)


def test_without_python_control_the_error_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "control", None)  # `import control` raises ImportError
    for call in (lambda: cf.linearize(Z6, Z2, g.NOMINAL), lambda: cf.nonlinear_system(g.NOMINAL)):
        with pytest.raises(ImportError) as err:
            call()
        assert str(err.value) == ("python-control is not installed: pip install "
                                  "'sbr-codegen[control]' (or pip install control)")
