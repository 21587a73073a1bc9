"""The solve_ivp face (sbr_codegen.runtime.scipy_face) against the compiled paths: the
generated rk4_step stepped open loop, and the compiled closed-loop rollout replayed."""

import numpy as np
import pytest

from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import sim
from sbr_codegen.runtime.scenario import load_case
from sbr_codegen.runtime.scipy_face import ode

solve_ivp = pytest.importorskip("scipy.integrate").solve_ivp
P = g.params(M_R=200.0, L_r=3.0)
X0 = np.array([0.05, -0.1, 0.0, 0.2, 0.1, 0.0])
Z2, Z3 = np.zeros(2), np.zeros(3)
TIGHT = {"rtol": 1e-11, "atol": 1e-14}


def _close(a, b, rtol):
    """Agreement to the integrator's tolerance: within 10 rtol of the trajectory's scale."""
    return np.abs(a - b).max() <= 10 * rtol * np.abs(b).max()


def test_open_loop_agrees_with_the_compiled_rk4_steps():
    u, d, dt, n = np.array([0.5, 0.2]), np.array([1.0, 0.5, -0.5]), 1e-3, 400
    x, xs = X0.copy(), [X0]
    for _ in range(n):
        x = g.rk4_step(x, u, P, d, dt)
        xs.append(x)
    t = np.arange(n + 1) * dt
    sol = solve_ivp(ode(u=u, p=P, d=d), (0, t[-1]), X0, method="DOP853", t_eval=t, **TIGHT)
    assert sol.success
    assert _close(sol.y.T, np.array(xs), TIGHT["rtol"])
    # vectorized: an implicit method's Jacobian columns go through the batch path
    vec = solve_ivp(ode(u=u, p=P, d=d), (0, t[-1]), X0, method="Radau", t_eval=t,
                    vectorized=True, rtol=1e-9, atol=1e-11)
    assert vec.success
    assert _close(vec.y.T, np.array(xs), 1e-9)


def test_vectorized_call_is_the_columns_of_single_calls_bit_for_bit():
    rng = np.random.default_rng(4)
    X = rng.uniform(-0.5, 0.5, (6, 9))
    law = lambda t, x: np.array([np.sin(t) + x[0], x[4] - 0.1 * t])  # noqa: E731
    for rhs in (ode(u=[0.3, -0.2], p=P), ode(u=law, p=P, d=lambda t: [t, 0.0, -t])):
        cols = rhs(0.7, X)
        assert cols.shape == (6, 9)
        for k in range(9):
            assert np.array_equal(cols[:, k], rhs(0.7, X[:, k]))


def test_closed_loop_continuous_smc_against_rk4_of_the_same_law():
    """u(t, x) = SMC (Eqs 61-70) with the nominal rider, continuous in time: solve_ivp
    (one point at a time, and vectorized through the batch path) against classical RK4
    of the closed-loop vector field on the generated functions; the loop holds."""
    gains, ref = np.array([6.0, 1.0, 1.0, 1.0]), np.zeros(6)

    def smc(t, x):
        v = g.smc(x.T if x.ndim == 2 else x, ref, g.NOMINAL, gains)
        return np.array(v[:2])

    rhs = ode(u=smc, p=P)
    dt, n = 1e-3, 1000
    x, xs = X0.copy(), [X0]
    for k in range(n):
        t = k * dt
        k1 = rhs(t, x)
        k2 = rhs(t + dt / 2, x + dt / 2 * k1)
        k3 = rhs(t + dt / 2, x + dt / 2 * k2)
        k4 = rhs(t + dt, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        xs.append(x)
    t = np.arange(n + 1) * dt
    sol = solve_ivp(rhs, (0, t[-1]), X0, method="DOP853", t_eval=t, **TIGHT)
    assert _close(sol.y.T, np.array(xs), TIGHT["rtol"])
    vec = solve_ivp(rhs, (0, t[-1]), X0, method="BDF", t_eval=t, vectorized=True,
                    rtol=1e-8, atol=1e-10)
    assert vec.success and _close(vec.y.T, np.array(xs), 1e-8)
    assert abs(sol.y[0, -1]) < abs(X0[0])  # the pitch is being brought back


def test_closed_loop_replay_of_the_compiled_rollout():
    """The compiled rollout's SMC run (zero-order hold over Ts, RK4 substeps) replayed
    through solve_ivp, one sample period at a time with the held input u(t, x) = u_k."""
    sc = load_case(1).with_changes(duration=0.3)
    run = sim.simulate(sc, "SMC")
    Ts, x = sc.simulation.Ts, run.x[0]
    k_now = [0]
    rhs = ode(u=lambda t, x: run.u[k_now[0]], p=sc.plant_params())
    for k in range(len(run.u)):
        k_now[0] = k
        sol = solve_ivp(rhs, (k * Ts, (k + 1) * Ts), x, method="DOP853", **TIGHT)
        x = sol.y[:, -1]
        assert _close(x, run.x[k + 1], TIGHT["rtol"]), k


def test_bad_inputs_are_one_line_errors():
    with pytest.raises(ValueError, match="ode: u has 3 values, expected 2 or a callable"):
        ode(u=[1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match=r"ode: x has shape \(6, 2, 1\)"):
        ode()(0.0, np.zeros((6, 2, 1)))
    with pytest.raises(ValueError, match="dynamics: argument 'x' has shape \\(5,\\)"):
        ode()(0.0, np.zeros(5))
    with pytest.raises(ValueError, match="^ode: d has 1 values, expected 3 or a callable$"):
        ode(d=[1.0])
    ind = g.params(M_R=200.0, L_r=3.0, L_i=0.0)
    with pytest.raises(ValueError, match="^ode: model paper_inductance needs L_i > 0 in p"):
        ode(p=ind, model="paper_inductance")


def test_the_defaults_are_the_nominal_robot_at_rest_and_the_state_a_float():
    """No p: the nominal parameters; no u, no d: zero. A law u(t, x) is given the state
    as float64 even for integers (as solve_ivp passes it): 1 ** -1 is 1.0, where NumPy
    refuses an integer to a negative power."""
    assert np.array_equal(ode()(0.0, X0), g.dynamics(X0, Z2, g.NOMINAL, Z3))
    u = np.array([0.5, -0.2])
    assert np.array_equal(ode(u=u)(0.0, X0), g.dynamics(X0, u, g.NOMINAL, Z3))
    law = ode(u=lambda t, x: np.array([x[0] ** -1, 0.0]))
    assert np.array_equal(law(0.0, [1, 0, 0, 0, 0, 0]),
                          g.dynamics(np.r_[1.0, np.zeros(5)], [1.0, 0.0], g.NOMINAL, Z3))
