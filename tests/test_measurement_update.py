"""``codegen/measurement_update.py`` on its own: the CasADi updates built here in the test
process, against the dense Joseph form written out in NumPy (and, where that form itself
loses digits, against the exact posterior in 40-digit arithmetic).

Tolerances are on the scales at which every form of the update rounds: a covariance entry
P_ab on sqrt(P_aa P_bb) of the prior (its correlation scale), an estimate entry on
|xa_a| + sqrt(P_aa). Relative to those, the forward error of any form is about
eps * kappa(S), kappa the condition number of the (diagonally scaled) innovation
covariance S = H P H^T + R.
"""

import casadi as ca
import mpmath
import numpy as np
import pytest

from sbr_codegen.codegen import measurement_update as MU

N, M = 8, 6  # the EKF's augmented state and the paper's measurement (y = x)
EPS = np.finfo(float).eps


def _dense_joseph(xa, P, z, h, H, R):
    """The reference: K = P H^T S^-1, Joseph covariance, in float64."""
    K = np.linalg.solve(H @ P @ H.T + R, H @ P).T
    I_KH = np.eye(len(xa)) - K @ H
    return xa + K @ (z - h), I_KH @ P @ I_KH.T + K @ R @ K.T


def _exact(xa, P, z, h, H, R):
    """The posterior in 40-digit arithmetic (the simple form: exact arithmetic)."""
    mpmath.mp.dps = 40
    Pm, Rm, Hm = (mpmath.matrix(a.tolist()) for a in (P, R, H))
    K = Pm * Hm.T * (Hm * Pm * Hm.T + Rm) ** -1
    x = mpmath.matrix(xa.tolist()) + K * mpmath.matrix((z - h).tolist())
    return (np.array(x.tolist(), dtype=float).ravel(),
            np.array((Pm - K * Hm * Pm).tolist(), dtype=float))


def _functions(h_of, m: int):
    """(sequential, batch) CasADi updates of the model ``h_of(xa)`` (m channels)."""
    xa, P, z = ca.SX.sym("xa", N), ca.SX.sym("P", N, N), ca.SX.sym("z", m)
    r, R = ca.SX.sym("r", m), ca.SX.sym("R", m, m)
    meas = MU.Measurement.of(xa, h_of(xa))
    seq = ca.Function("seq", [xa, P, z, r], list(MU.sequential_update(xa, P, z, meas, r)))
    batch = ca.Function("batch", [xa, P, z, R], list(MU.joseph_update(xa, P, z, meas, R)))
    return seq, batch


def _np(outs) -> list[np.ndarray]:
    return [np.array(o, dtype=float).squeeze() for o in outs]


def _covariance(rng, decades: float) -> tuple[np.ndarray, np.ndarray]:
    """A random SPD matrix: eigenvalues spread over ``decades`` (condition number up to
    10**decades), then variances spread over 12 decades; and those scales."""
    Q, _ = np.linalg.qr(rng.normal(size=(N, N)))
    P = (Q * 10.0 ** rng.uniform(-decades, 0, N)) @ Q.T
    s = 10.0 ** rng.uniform(-6, 6, N)
    P = P * np.outer(s, s)
    return (P + P.T) / 2, s


def _case(rng, decades: float, r_lo: float):
    """Prediction, covariance, measurement of y = x and variances r_i in
    [10**r_lo, 10] x P_ii."""
    P, s = _covariance(rng, decades)
    r = np.diag(P)[:M] * 10.0 ** rng.uniform(r_lo, 1, M)
    xa = rng.normal(size=N) * s
    y = xa[:M] + rng.normal(size=M) * np.sqrt(np.diag(P)[:M] + r)
    return xa, P, y, r


def _errors(x, P_new, x_ref, P_ref, xa, P) -> tuple[float, float]:
    d = np.sqrt(np.diag(P))
    return (float((np.abs(x - x_ref) / (np.abs(xa) + d)).max()),
            float((np.abs(P_new - P_ref) / np.outer(d, d)).max()))


@pytest.fixture(scope="module")
def full_state():
    return _functions(lambda xa: xa[:M], M)


def test_selection_rows_are_recognised_structurally():
    xa = ca.SX.sym("xa", N)
    h = ca.vertcat(xa[3], 2 * xa[1], xa[0] + xa[2], ca.sin(xa[4]), xa[5] * xa[6], xa[7] + 0)
    meas = MU.Measurement.of(xa, h)
    assert [meas.selected_entry(i) for i in range(6)] == [3, None, None, None, None, 7]


def test_sequential_update_equals_the_dense_joseph_form(full_state):
    """500 random covariances with condition numbers up to 1e16 and variances spread over
    12 decades, R diagonal with r_i >= 1e-3 P_ii (kappa(S) up to ~5e3): the generated
    sequential update agrees with the dense Joseph form to 1e-12 (both round to about
    eps * kappa(S) ~ 1e-12 at worst; measured worst: 1.6e-13 on the estimate, 5e-15 on P)."""
    seq, _ = full_state
    H = np.hstack([np.eye(M), np.zeros((M, N - M))])
    rng = np.random.default_rng(0)
    worst = [0.0, 0.0]
    for _ in range(500):
        xa, P, y, r = _case(rng, 16, -3)
        x_new, P_new, innovation = _np(seq(xa, P, y, r))
        x_ref, P_ref = _dense_joseph(xa, P, y, xa[:M], H, np.diag(r))
        np.testing.assert_array_equal(innovation, y - xa[:M])
        np.testing.assert_array_equal(P_new, P_new.T)
        worst = np.maximum(worst, _errors(x_new, P_new, x_ref, P_ref, xa, P))
    assert worst[0] <= 1e-12 and worst[1] <= 1e-12, worst


def test_sequential_update_is_as_accurate_as_the_dense_form_when_ill_conditioned(full_state):
    """r_i down to 1e-8 P_ii (the project's R = 1e-14 against P ~ 1e-8 is 1e-6), kappa(S)
    up to ~1e7: against the exact posterior, both forms stay within 4 eps kappa(S) (the
    forward error of a backward-stable update; measured: 0.22 and 0.74 eps kappa(S) on the
    estimate, sequential and dense, 0.03 and 0.05 on P)."""
    seq, _ = full_state
    H = np.hstack([np.eye(M), np.zeros((M, N - M))])
    rng = np.random.default_rng(1)
    kappas = []
    for _ in range(60):
        xa, P, y, r = _case(rng, 16, -8)
        S = P[:M, :M] + np.diag(r)
        d = np.sqrt(np.diag(S))
        kappa = np.linalg.cond(S / np.outer(d, d))
        kappas.append(kappa)
        exact = _exact(xa, P, y, xa[:M], H, np.diag(r))
        x_new, P_new, _ = _np(seq(xa, P, y, r))
        for form in ((x_new, P_new), _dense_joseph(xa, P, y, xa[:M], H, np.diag(r))):
            err_x, err_P = _errors(*form, *exact, xa, P)
            assert err_x <= 4 * EPS * kappa and err_P <= 4 * EPS * kappa, (err_x, err_P, kappa)
    assert max(kappas) > 1e6  # the cases do reach the ill-conditioned range


def test_the_measured_states_keep_their_small_posterior(full_state):
    """The Joseph property, on the project's own ill-conditioned numbers (state variances
    1e-8, rider variances 576 and 0.29, R = 1e-14, a made-up coupling F): the posterior
    state block (~1e-14 out of entries ~1e2) to 1e-13 of its own size, where the simple
    form (I - K H) P, computed here too, loses it (> 1e-7: the test can tell them apart)."""
    seq, _ = full_state
    H = np.hstack([np.eye(M), np.zeros((M, N - M))])
    rng = np.random.default_rng(2)
    for _ in range(3):
        F = np.eye(N) + 1e-3 * rng.normal(size=(N, N))
        F[M:, :] = np.eye(N)[M:]
        P = F @ np.diag([1e-8] * M + [576.0, 0.2916]) @ F.T + np.diag([1e-14] * M + [1e-6] * 2)
        P = (P + P.T) / 2
        xa, r = np.r_[rng.normal(0, 1e-3, M), 80.0, 1.8], np.full(M, 1e-14)
        _, P_exact = _exact(xa, P, xa[:M], xa[:M], H, np.diag(r))
        _, P_new, _ = _np(seq(xa, P, xa[:M], r))
        K = np.linalg.solve(P[:M, :M] + np.diag(r), P[:M, :]).T
        simple = (np.eye(N) - K @ H) @ P
        block = np.abs(P_exact[:M, :M]).max()
        assert np.abs(P_new - P_exact)[:M, :M].max() <= 1e-13 * block
        assert np.abs(simple - P_exact)[:M, :M].max() > 1e-7 * block


def _imu_like(xa):
    """A measurement model that is not a selection: sums, a scaled entry, products and a
    sine of estimate entries, with one selection row among them."""
    return ca.vertcat(xa[0] + 2 * xa[1], ca.sin(xa[2]) * xa[6], xa[3] * xa[7], xa[4],
                      2 * xa[5])


def _imu_like_numpy(xa):
    h = np.array([xa[0] + 2 * xa[1], np.sin(xa[2]) * xa[6], xa[3] * xa[7], xa[4], 2 * xa[5]])
    H = np.zeros((5, N))
    H[0, [0, 1]] = 1, 2
    H[1, 2], H[1, 6] = np.cos(xa[2]) * xa[6], np.sin(xa[2])
    H[2, 3], H[2, 7] = xa[7], xa[3]
    H[3, 4] = 1
    H[4, 5] = 2
    return h, H


@pytest.mark.parametrize("seed", range(20))
def test_a_general_measurement_model_both_ways(seed):
    """The generators for a model with general rows (the sensors issue's gyro, accelerometer
    and encoders will be such rows): sequential (diagonal R) and batch (full R) updates
    against the dense Joseph form with the model's Jacobian written by hand, to 1e-12
    (well-conditioned: r_i >= 1e-2 of H P H^T's diagonal)."""
    seq, batch = _functions(_imu_like, 5)
    rng = np.random.default_rng(100 + seed)
    A = rng.normal(size=(N, N))
    P = A @ A.T / N + 0.1 * np.eye(N)  # O(1) entries: the model's sums mix them
    xa = rng.normal(size=N)
    h, H = _imu_like_numpy(xa)
    S0 = np.diag(H @ P @ H.T)
    r = S0 * 10.0 ** rng.uniform(-2, 1, 5)
    B = rng.normal(size=(5, 5))
    R = B @ B.T * S0.mean() / 5 + np.diag(r)
    z = h + rng.normal(size=5) * np.sqrt(S0 + r)
    for fn, Rm, arg in ((seq, np.diag(r), r), (batch, R, R)):
        x_new, P_new, innovation = _np(fn(xa, P, z, arg))
        x_ref, P_ref = _dense_joseph(xa, P, z, h, H, Rm)
        np.testing.assert_allclose(innovation, z - h, rtol=1e-15, atol=1e-15)
        err_x, err_P = _errors(x_new, P_new, x_ref, P_ref, xa, P)
        assert err_x <= 1e-12 and err_P <= 1e-12, (fn.name(), err_x, err_P)



@pytest.mark.parametrize("seed", range(6))
def test_a_masked_channel_is_skipped_exactly(seed):
    """``valid`` (a dropped sample): the update over the valid channels only, the masked
    channels' innovations reported as 0; for y = x (every row a selection, the closed form's
    masked row j) and for the general rows of ``_imu_like`` (its one selection row masked
    or not), against the dense Joseph form of the valid rows, to the 1e-12 of
    test_sequential_update_equals_the_dense_joseph_form (same draws of P and r)."""
    rng = np.random.default_rng(300 + seed)
    xa0, P0, y0, r0 = _case(rng, 16, -3)
    for h_of, m in ((lambda xa: xa[:M], M), (_imu_like, 5)):
        xa, P, z, r, valid = (ca.SX.sym(n, k) for n, k in
                              (("xa", N), ("P", N * N), ("z", m), ("r", m), ("valid", m)))
        Pm = ca.reshape(P, N, N)
        meas = MU.Measurement.of(xa, h_of(xa))
        fn = ca.Function("masked", [xa, P, z, r, valid],
                         list(MU.sequential_update(xa, Pm, z, meas, r, valid)))
        if m == M:
            h, H, z0, r_ = xa0[:M], np.hstack([np.eye(M), np.zeros((M, N - M))]), y0, r0
        else:
            h, H = _imu_like_numpy(xa0)
            r_ = np.diag(H @ P0 @ H.T) * 10.0 ** rng.uniform(-2, 1, m)
            z0 = h + rng.normal(size=m) * np.sqrt(r_)
        on = rng.permutation(np.arange(m) % 2).astype(float)  # about half masked
        x_new, P_new, innovation = _np(fn(xa0, P0.ravel(order="F"), z0, r_, on))
        keep = on == 1
        x_ref, P_ref = _dense_joseph(xa0, P0, z0[keep], h[keep], H[keep], np.diag(r_[keep]))
        np.testing.assert_array_equal(innovation, np.where(keep, z0 - h, 0.0))
        err_x, err_P = _errors(x_new, P_new, x_ref, P_ref, xa0, P0)
        assert err_x <= 1e-12 and err_P <= 1e-12, (m, err_x, err_P)
        x_all, P_all, _ = _np(fn(xa0, P0.ravel(order="F"), z0, r_, np.zeros(m)))
        np.testing.assert_array_equal(x_all, xa0)  # every channel masked: nothing moves
        np.testing.assert_array_equal(P_all, P0)

def test_spd_solve_and_symmetric_from_upper():
    rng = np.random.default_rng(9)
    A = rng.normal(size=(5, 5))
    S_num, B_num = A @ A.T + np.eye(5), rng.normal(size=(5, 3))
    Ssym, Bsym = ca.SX.sym("S", 5, 5), ca.SX.sym("B", 5, 3)
    solve = ca.Function("s", [Ssym, Bsym], [MU.spd_solve(Ssym, Bsym)])
    np.testing.assert_allclose(np.array(solve(S_num, B_num)), np.linalg.solve(S_num, B_num),
                               rtol=1e-12)
    Msym = ca.SX.sym("M", 4, 4)
    sym = ca.Function("u", [Msym], [MU.symmetric_from_upper(Msym)])
    X = rng.normal(size=(4, 4))  # not symmetric: the upper triangle wins
    np.testing.assert_array_equal(np.array(sym(X)), np.triu(X) + np.triu(X, 1).T)


def test_the_sequential_update_has_far_fewer_operations(full_state):
    """What the structure buys (y = x, diagonal R): no 6 x 6 solve, rank-one work per
    channel. Measured: 682 against 3085 instructions (4.5x)."""
    seq, batch = full_state
    assert seq.n_instructions() * 4 < batch.n_instructions()
