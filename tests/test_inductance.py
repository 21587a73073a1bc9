"""The motor-inductance variant ``paper_inductance`` (derivation/inductance.py): Eq 30
with its L_i di/dt, the armature currents i_L, i_R two more states.

Symbolic identities (at Eq 43's currents the mechanics is the paper's, exactly, and the
currents stand still), the generated C against SymPy and central differences at the
variant's own dimensions (read from the manifest), and its linearisation converging to the
paper's as L_i -> 0: six of its poles go to the paper's, the other two to -r / L_i.
"""

import numpy as np
import pytest
import sympy as sp

from sbr_codegen.derivation import check, inductance, newton
from sbr_codegen.derivation import symbols as S
from sbr_codegen.runtime import compiled as g
from tests.points import physical_points

MODEL = "paper_inductance"
STATE = S.STATE + S.CURRENTS
ARGS = STATE + S.INPUT + S.PARAMS + S.DISTURBANCE
N = 200


@pytest.fixture(scope="module")
def m():
    return g.model(MODEL)


@pytest.fixture(scope="module")
def pts(m):
    return physical_points(N, seed=31, nx=m.nx)


def test_the_manifest_gives_the_variant_its_own_state(m):
    assert m.state_names == S.names(STATE) and m.nx == len(STATE)
    assert m.state_names[:len(g.STATE_NAMES)] == g.STATE_NAMES  # the paper's six come first
    sig = g.MANIFEST["models"][MODEL]["signatures"]
    assert sig["dynamics"]["args"][0] == ["x", m.nx, 1]
    assert sig["dynamics_jacobians"]["outs"][0] == ["df_dx", m.nx, m.nx]
    assert sig["quasi_static"]["outs"] == [["x_qs", m.nx - len(g.STATE_NAMES), 1]]
    assert m.singular_at_zero == ("L_i",)
    assert not hasattr(m, "smc") and not hasattr(m, "ekf_predict")  # a plant only


def test_at_eq43s_currents_the_mechanics_is_the_papers_and_the_currents_stand_still():
    """Substituting the quasi-static currents (Eq 30 with L_i = 0, i.e. Eq 43) into the
    variant's rows gives the paper's x_dot (Eqs 52, 53, 58) exactly, and di/dt = 0."""
    rows = inductance.state_derivative()
    qs = dict(zip(S.CURRENTS, inductance.quasi_static_currents(), strict=True))
    paper = newton.state_derivative()
    for k, (mine, theirs) in enumerate(zip(rows, paper, strict=False)):
        assert check.is_zero(mine.subs(qs) - theirs), S.names(S.STATE)[k]
    for row in rows[len(S.STATE):]:
        assert sp.simplify(row.subs(qs)) == 0
    # the currents' rows are Eq 30: L_i di/dt = v - r i - K_e theta_W_dot
    for row, i in zip(rows[len(S.STATE):], S.CURRENTS, strict=True):
        assert sp.diff(row, i) == -S.r / S.L_i
        assert not row.has(S.M_R, S.L_r, S.J_v)  # the motor's circuit, not the mechanics


def test_the_mechanics_sees_the_voltages_only_through_the_currents():
    rows = inductance.state_derivative()
    for row in rows[:len(S.STATE)]:
        assert not row.has(S.v_theta, S.v_delta) and not row.has(S.L_i)
    assert all(r.has(S.v_theta) for r in rows[len(S.STATE):])


def test_dynamics_and_quasi_static_generated_vs_sympy(m, pts):
    f_sym = sp.lambdify(ARGS, inductance.state_derivative(), "numpy")
    qs_sym = sp.lambdify(S.STATE + S.INPUT + S.PARAMS, inductance.quasi_static_currents(),
                         "numpy")
    gen = m.dynamics(pts["x"], pts["u"], pts["p"], pts["d"])
    six = pts["x"][:, :len(S.STATE)]
    qs = m.quasi_static(six, pts["u"], pts["p"])
    # each row's size over the points: a row that is a small difference of large terms at
    # one point carries their rounding (as in tests/test_generated.py)
    floor = 1e-3 * np.abs(gen).max(axis=0)
    for i in range(N):
        x, u, p, d = (pts[k][i] for k in "xupd")
        ref = np.array(f_sym(*x, *u, *p, *d), float)
        assert np.all(np.abs(gen[i] - ref) <= 1e-12 * np.maximum(np.abs(ref), floor))
        ref_qs = np.array(qs_sym(*x[:len(S.STATE)], *u, *p), float)
        assert np.abs(qs[i] - ref_qs).max() <= 1e-13 * np.abs(ref_qs).max()


def test_jacobians_vs_symbolic_and_central_differences(m, pts):
    xdot = sp.Matrix(inductance.state_derivative())
    jac = sp.lambdify(ARGS, [xdot.jacobian(STATE), xdot.jacobian(S.INPUT),
                             xdot.jacobian(S.ESTIMATED)], "numpy")
    for i in range(0, N, 4):
        x, u, p, d = (pts[k][i] for k in "xupd")
        jx, ju, jt = m.dynamics_jacobians(x, u, p, d)
        assert jx.shape == (m.nx, m.nx) and ju.shape == (m.nx, len(g.INPUT_NAMES))
        for gen, ref in zip((jx, ju, jt), jac(*x, *u, *p, *d), strict=True):
            ref = np.array(ref, float)
            # rounding of the generated expression against SymPy's, both in doubles
            assert np.abs(gen - ref).max() <= 1e-12 * np.abs(ref).max()
        for j in range(m.nx):  # central differences, the step scaled to each entry
            h = 1e-6 * max(1.0, abs(x[j]))
            e = np.zeros(m.nx)
            e[j] = h
            fd = (m.dynamics(x + e, u, p, d) - m.dynamics(x - e, u, p, d)) / (2 * h)
            # O(h^2) truncation plus rounding / h: 1e-6 of the column's size
            assert np.abs(fd - jx[:, j]).max() <= 1e-6 * max(1.0, np.abs(jx[:, j]).max())


def test_rk4_step_is_classical_rk4_of_dynamics(m, pts):
    x, u, p, d = (pts[k][0] for k in "xupd")
    dt = 1e-5  # within the currents' tau (p's L_i / r >= 1e-4 s)
    k1 = m.dynamics(x, u, p, d)
    k2 = m.dynamics(x + dt / 2 * k1, u, p, d)
    k3 = m.dynamics(x + dt / 2 * k2, u, p, d)
    k4 = m.dynamics(x + dt * k3, u, p, d)
    ref = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.abs(m.rk4_step(x, u, p, d, dt) - ref).max() <= 1e-14 * np.abs(ref).max()


def test_the_linearisation_converges_to_the_papers_as_L_i_goes_to_zero(m):
    """At the upright (x = 0, the currents 0, u = 0) the variant's A has the paper's six
    poles plus two at about -r / L_i; the six differ from the paper's by O(L_i): halving
    L_i halves the difference (the singular perturbation's first-order term)."""
    x6, u = np.zeros(len(S.STATE)), np.zeros(len(S.INPUT))
    d = np.zeros(len(S.DISTURBANCE))
    p = g.params(M_R=200.0, L_r=3.0)
    paper = np.sort_complex(np.linalg.eigvals(g.dynamics_jacobians(x6, u, p, d)[0]))
    errs = []
    for L_i in (1e-4, 5e-5, 2.5e-5, 1.25e-5):
        q = p.copy()
        q[g.PARAM_NAMES.index("L_i")] = L_i
        ev = np.linalg.eigvals(m.dynamics_jacobians(np.zeros(m.nx), u, q, d)[0])
        ev = ev[np.argsort(ev.real)]
        fast, slow = ev[:m.nx - len(S.STATE)], np.sort_complex(ev[m.nx - len(S.STATE):])
        tau = L_i / q[g.PARAM_NAMES.index("r")]
        # the two electrical poles: -1/tau up to the mechanics' relative O(tau) shift
        # (measured <= 6e-7 here)
        assert np.all(np.abs(fast.real * tau + 1) < 1e-5)
        errs.append(np.abs(slow - paper).max())
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    # first order in L_i: the ratio is 2 up to the O(L_i^2) term, which shrinks with L_i
    # (measured 2.00024, 2.00012, 2.00005); a rate of L_i^0.9 or L_i^1.1 is 1.87 or 2.14
    assert np.all(np.abs(ratios - 2) < 0.005), ratios


def test_the_faces_refuse_L_i_zero_in_one_line(m):
    """At L_i = 0 the variant's x_dot divides by zero (that limit is model='paper')."""
    from sbr_codegen.runtime import scipy_face

    with pytest.raises(ValueError) as err:
        scipy_face.ode(p=g.NOMINAL, model=MODEL)
    assert "\n" not in str(err.value) and "L_i > 0" in str(err.value)
    p = g.params(L_i=1e-3)
    rhs = scipy_face.ode(u=[1.0, 0.5], p=p, model=MODEL)
    x = np.linspace(-0.1, 0.1, m.nx)
    assert rhs(0.0, x).shape == (m.nx,)
    assert rhs(0.0, np.c_[x, x]).shape == (m.nx, 2)
    np.testing.assert_array_equal(rhs(0.0, x), m.dynamics(x, [1.0, 0.5], p,
                                                          np.zeros(len(S.DISTURBANCE))))


def test_the_python_control_face_names_the_variants_eight_states(m):
    """control_face.linearize on the variant: its own state names (the currents last), A
    and B the generated Jacobians; L_i = 0 refused in one line."""
    from sbr_codegen.runtime import control_face as cf

    p = g.params(M_R=200.0, L_r=3.0, L_i=1e-3)
    x0, u0 = np.zeros(m.nx), np.zeros(len(S.INPUT))
    lin = cf.linearize(x0, u0, p, model=MODEL)
    A, B, _ = m.dynamics_jacobians(x0, u0, p, np.zeros(len(S.DISTURBANCE)))
    assert [lin.state_labels[k] for k in range(m.nx)] == list(m.state_names)
    np.testing.assert_array_equal(lin.A, A)
    np.testing.assert_array_equal(lin.B, B)
    with pytest.raises(ValueError, match=r"^linearize: model paper_inductance needs L_i > 0"):
        cf.linearize(x0, u0, g.NOMINAL, model=MODEL)
