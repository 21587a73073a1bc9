"""The EKF's measurement update (Joseph form) for any measurement model, as CasADi SX.

A measurement model is z = h(xa) + v, v ~ N(0, R), linearised at the prediction xa_pred:
``h`` (m x 1) and ``H = dh/dxa`` (m x n) as SX expressions (:class:`Measurement`). Two
generators, exact alternatives of each other for a diagonal R:

- :func:`joseph_update` (any symmetric positive-definite R): K = P H^T S^-1 with
  S = H P H^T + R (Cholesky), xa = xa_pred + K (z - h),
  P = (I - K H) P (I - K H)^T + K R K^T.
- :func:`sequential_update` (R = diag(r)): the m scalar channels one after the other, each
  a Joseph update with its row H_i and variance r_i, linearised at the same xa_pred (the
  innovation of channel i is nu_i - H_i (xa - xa_pred), xa the estimate so far). For a
  diagonal R this is the batch update in exact arithmetic (independent channels: the
  posterior of all is that of one after the other), at a fraction of the operations: no
  m x m solve and rank-one work per channel.

Per channel, with c = P H_i^T, s = H_i c + r_i, k = c / s:
- a row that selects one entry j of xa (H_i = e_j^T, structurally: one entry, the constant
  1; the paper's y = x) takes the Joseph form in closed form: with the optimal k, entry by
  entry, (I - k e_j^T) P (I - k e_j^T)^T + r_i k k^T has rows and columns a, b != j equal to
  P_ab - k_a c_b and row/column j equal to r_i k (using 1 - k_j = r_i / s). The row of the
  measured entry is then computed without the cancellation c_a - k_a c_j that the simple
  form (I - k h) P suffers when r_i << P_jj (the project's R = 1e-14 against P ~ 1e-8),
  which is where the Joseph form is more accurate than the simple one; the other entries
  round as the Joseph product does (a subtraction of k_a c_b from P_ab either way).
- any other row takes the Joseph product: A = P - k c^T, P' = A - (A H_i^T) k^T + r_i k k^T,
  formed as P' = A - g k^T with g = A H_i^T - r_i k (one vector per channel instead of a
  third term per entry; A H_i^T itself is still the product of A with the row: written
  as c - k (H_i c) it cancels when r_i << H_i c).
Each channel's covariance is formed from its upper triangle, so it is exactly symmetric.
On the project's ill-conditioned numbers (tests/test_measurement_update.py) the posterior
of the measured states comes out to 1e-13 of its size in the closed form, 5e-13 in the
product form (had the rows been taken as general ones) and 1e-7 in the simple form.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca


@dataclass(frozen=True)
class Measurement:
    """z = h(xa) + v linearised at the prediction: ``h`` (m x 1) and ``H`` (m x n)."""

    h: ca.SX
    H: ca.SX

    @classmethod
    def of(cls, xa: ca.SX, h: ca.SX) -> Measurement:
        """The model ``h`` (an SX expression of ``xa``) with its Jacobian by CasADi's AD."""
        return cls(h, ca.jacobian(h, xa))

    def selected_entry(self, i: int) -> int | None:
        """The index j if row ``i`` of H is structurally e_j^T (one structural entry, the
        constant 1), else None."""
        row = self.H[i, :]
        cols = row.sparsity().get_col()
        if len(cols) != 1 or not row.nz[0].is_one():
            return None
        return cols[0]


def symmetric_from_upper(M: ca.SX) -> ca.SX:
    """The symmetric matrix with M's upper triangle: a covariance comes out exactly
    symmetric, and the lower triangle's operations are never emitted."""
    n = M.shape[0]
    out = ca.SX(n, n)
    for i in range(n):
        for j in range(i, n):
            out[i, j] = M[i, j]
            out[j, i] = M[i, j]
    return out


def spd_solve(S_mat: ca.SX, B: ca.SX) -> ca.SX:
    """S^-1 B for symmetric positive-definite S: Cholesky S = U^T U, then two triangular
    substitutions (about half the operations of CasADi's generic symbolic solve)."""
    n = S_mat.shape[0]
    U = ca.chol(S_mat)
    z: list[ca.SX] = []
    for i in range(n):  # U^T z = B
        row = B[i, :]
        for j in range(i):
            row = row - U[j, i] * z[j]
        z.append(row / U[i, i])
    x: list[ca.SX | None] = [None] * n
    for i in reversed(range(n)):  # U x = z
        row = z[i]
        for j in range(i + 1, n):
            row = row - U[i, j] * x[j]
        x[i] = row / U[i, i]
    return ca.vertcat(*x)


def joseph_update(xa: ca.SX, P: ca.SX, z: ca.SX, meas: Measurement,
                  R: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """The batch Joseph-form update for a full R (m x m, symmetric positive definite).

    Parameters
    ----------
    xa, P : the prediction (n x 1) and its covariance (n x n, symmetric).
    z : the measurement (m x 1).
    meas : h and H at the prediction.
    R : the measurement covariance.

    Returns
    -------
    (xa_new, P_new, innovation) with innovation = z - h.
    """
    H = meas.H
    innovation = z - meas.h
    K = spd_solve(H @ P @ H.T + R, H @ P).T  # = P H^T S^-1, S symmetric positive definite
    I_KH = ca.SX.eye(P.shape[0]) - K @ H
    P_new = symmetric_from_upper(I_KH @ P @ I_KH.T + K @ R @ K.T)
    return xa + K @ innovation, P_new, innovation


def sequential_update(xa: ca.SX, P: ca.SX, z: ca.SX, meas: Measurement, r: ca.SX,
                      valid: ca.SX | None = None) -> tuple[ca.SX, ca.SX, ca.SX]:
    """The update for R = diag(r), channel by channel (see the module docstring).

    Parameters
    ----------
    xa, P : the prediction (n x 1) and its covariance (n x n, symmetric).
    z : the measurement (m x 1).
    meas : h and H at the prediction.
    r : the variances of the m channels (m x 1, > 0).
    valid : optional m x 1 of 0 or 1: a channel whose entry is 0 is skipped (a dropped
        sample: its gain is zero, so the estimate and the covariance pass through it
        unchanged, exactly; its innovation is reported as 0). Its z must still be finite.

    Returns
    -------
    (xa_new, P_new, innovation), equal in exact arithmetic to :func:`joseph_update` with
    R = diag(r) (over the valid channels); innovation = z - h.
    """
    n = P.shape[0]
    innovation = z - meas.h
    Pc = [[P[a, b] for b in range(n)] for a in range(n)]
    dx = [ca.SX(0)] * n  # xa - xa_pred so far
    for i in range(innovation.shape[0]):
        row = [meas.H[i, b] for b in range(n)]  # structural zeros and ones simplify away
        c = [sum(Pc[a][b] * row[b] for b in range(n)) for a in range(n)]  # P H_i^T
        s = sum(row[a] * c[a] for a in range(n)) + r[i]
        on = None if valid is None else valid[i]
        k = [c[a] / s if on is None else on * (c[a] / s) for a in range(n)]
        nu = innovation[i] - sum(row[b] * dx[b] for b in range(n))
        Pc = _channel_covariance(Pc, c, k, r[i], meas.selected_entry(i), row, on)
        dx = [dx[a] + k[a] * nu for a in range(n)]
    P_new = ca.vertcat(*[ca.horzcat(*Pc[a]) for a in range(n)])
    if valid is not None:
        innovation = ca.vertcat(*[valid[i] * innovation[i] for i in range(z.shape[0])])
    return xa + ca.vertcat(*dx), P_new, innovation


def _channel_covariance(P: list[list[ca.SX]], c: list[ca.SX], k: list[ca.SX], r: ca.SX,
                        j: int | None, row: list[ca.SX],
                        on: ca.SX | None = None) -> list[list[ca.SX]]:
    """One channel's Joseph update of P (nested lists, symmetric), from its upper
    triangle: closed form for a selection of entry ``j``, the product form otherwise
    (module docstring). ``on`` (0 or 1) masks the channel: ``k`` is then already zero, which
    leaves every entry of the product form and the entries P_ab - k_a c_b of the closed
    form at P_ab exactly; the closed form's row j (r k, true for the optimal k only) is
    selected between r k and P."""
    n = len(c)
    upper: dict[tuple[int, int], ca.SX] = {}
    if j is None:
        A = [[P[a][b] - k[a] * c[b] for b in range(n)] for a in range(n)]  # (I - k h) P
        Ah = [sum(A[a][b] * row[b] for b in range(n)) for a in range(n)]
        g = [Ah[a] - r * k[a] for a in range(n)]  # (A h^T - r k)_a, once per row
        for a in range(n):
            for b in range(a, n):
                upper[a, b] = A[a][b] - g[a] * k[b]
    else:
        for a in range(n):
            for b in range(a, n):
                if j not in (a, b):
                    upper[a, b] = P[a][b] - k[a] * c[b]
                    continue
                measured = r * k[b if a == j else a]
                upper[a, b] = measured if on is None else ca.if_else(on, measured, P[a][b])
    return [[upper[min(a, b), max(a, b)] for b in range(n)] for a in range(n)]
