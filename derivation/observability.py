"""Local identifiability of the rider (M_R, L_r) from the measured states.

The EKF of the paper augments the state with the two rider parameters,
``xa = (x, M_R, L_r)`` with ``xa_dot = (f(x, u, p), 0, 0)``, and measures the six states
``y = h(xa) = x`` (the IMU and wheel encoders, Sec. 4). The parameters can be estimated
near a point only where the observability matrix

    O = d/dxa [h, L_f h, L_f^2 h, ..., L_f^k h]

has full rank 8 (Hermann-Krener rank condition). Its rows are computed by automatic
differentiation in CasADi: the SymPy expressions (inputs held at the point's values,
disturbances zero, the remaining constants substituted) are converted to CasADi SX, and
every Lie derivative ``L_f^{j+1} h = (d L_f^j h / dxa) f_a`` and its Jacobian is exact up
to floating point. All orders up to ``order`` are stacked (a few tenths of a second),
with no early stop: a rank that stalls at one order at a single point may still grow at
the next. The numerical rank counts the singular values above
``tol * s_max`` (relative tolerance, default 1e-9); structurally invisible directions
give exactly zero columns, so the gap is many orders of magnitude wide.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np
import sympy as sp

from sbr_codegen.derivation import symbols as S

_CASADI = {"sin": ca.sin, "cos": ca.cos, "tan": ca.tan, "sec": lambda a: 1 / ca.cos(a),
           "csc": lambda a: 1 / ca.sin(a), "cot": lambda a: 1 / ca.tan(a),
           "sqrt": ca.sqrt, "exp": ca.exp, "log": ca.log, "Abs": ca.fabs, "tanh": ca.tanh}


def _to_casadi(exprs: Sequence[sp.Expr], args: Sequence[sp.Symbol], x: ca.SX) -> ca.SX:
    """The column vector of ``exprs`` as CasADi SX in the symbols ``x`` (for ``args``)."""
    fn = sp.lambdify([list(args)], list(exprs), modules=[_CASADI])
    return ca.vertcat(*(ca.SX(e) for e in fn(ca.vertsplit(x))))


def observability_matrix(f: Sequence[sp.Expr], point: dict[sp.Symbol, float],
                         order: int = 3, *, state: Sequence[sp.Symbol] = S.STATE,
                         estimated: Sequence[sp.Symbol] = S.ESTIMATED,
                         output: Sequence[sp.Expr] | None = None) -> np.ndarray:
    """O = d/dxa [h, L_f h, ..., L_f^order h] at ``point``, xa = (state, estimated).

    ``f`` is x_dot in ``state`` order; ``output`` is h (default: the whole state).
    Disturbances are zero; every other free symbol must have a value in ``point``.
    """
    xa = tuple(state) + tuple(estimated)
    h = list(state) if output is None else list(output)
    zero_d = {d: 0 for d in S.DISTURBANCE}
    held = {s: v for s, v in point.items() if s not in xa}
    exprs = [sp.sympify(e).subs(zero_d).subs(held) for e in (*f, *h)]
    missing = set().union(*(e.free_symbols for e in exprs)) - set(xa)
    if missing:
        raise KeyError(f"no value in point for {sorted(map(str, missing))}")
    x = ca.SX.sym("xa", len(xa))
    both = _to_casadi(exprs, xa, x)
    f_a = ca.vertcat(both[: len(f)], ca.SX.zeros(len(estimated)))
    lie = both[len(f):]
    rows = [ca.jacobian(lie, x)]
    for _ in range(order):
        lie = ca.jtimes(lie, x, f_a)  # L_f of every row: (d lie / dxa) f_a
        rows.append(ca.jacobian(lie, x))
    O = ca.Function("O", [x], [ca.vertcat(*rows)])
    return np.array(O([point[s] for s in xa]), dtype=float)


def observability_rank(f: Sequence[sp.Expr], point: dict[sp.Symbol, float], order: int = 3,
                       tol: float = 1e-9, *, state: Sequence[sp.Symbol] = S.STATE,
                       estimated: Sequence[sp.Symbol] = S.ESTIMATED,
                       output: Sequence[sp.Expr] | None = None) -> tuple[int, np.ndarray]:
    """(rank, singular values in descending order) of the observability matrix.

    The rank counts singular values above ``tol`` times the largest (relative
    tolerance). Keyword arguments as in :func:`observability_matrix`.
    """
    O = observability_matrix(f, point, order, state=state, estimated=estimated, output=output)
    sv = np.linalg.svd(O, compute_uv=False)
    return int(np.sum(sv > tol * sv[0])), sv


def observable_coordinates(O: np.ndarray, tol: float = 1e-9,
                           null_tol: float = 1e-6) -> tuple[int, np.ndarray]:
    """Which coordinates of xa are locally observable, one by one.

    A coordinate xa_i can be recovered from the outputs near the point when the unit
    vector e_i lies in the row space of O, i.e. has no component in its null space (the
    directions the outputs and their Lie derivatives cannot see): with N an orthonormal
    basis of null(O), xa_i is observable iff |N^T e_i| is below ``null_tol`` (an
    unobservable coordinate that is a direction of its own gives 1; one seen only through
    a combination with others, e.g. M_R L_r, a fraction of 1).

    Parameters
    ----------
    O : numpy.ndarray
        The observability matrix (:func:`observability_matrix`).
    tol : float, optional
        The relative rank tolerance, as :func:`observability_rank`.
    null_tol : float, optional
        Below this a coordinate's null-space component counts as zero.

    Returns
    -------
    tuple of (int, numpy.ndarray of bool)
        The rank and, per coordinate, whether it is observable.
    """
    _, sv, Vt = np.linalg.svd(O)
    rank = int(np.sum(sv > tol * sv[0]))
    null = Vt[rank:]  # rows: an orthonormal basis of null(O)
    return rank, np.linalg.norm(null, axis=0) < null_tol


def standard_points() -> dict[str, dict[sp.Symbol, float]]:
    """Sample points (state, inputs, every table constant from ``symbols.NOMINAL``).

    - ``generic``: moving in pitch, travel and yaw, nominal rider, both voltages on;
    - ``rest``: upright, every rate zero, no voltage (an equilibrium for every rider);
    - ``no_rider``: as generic with M_R = 0;
    - ``yaw_only``: turning on the spot, pitch and travel at rest, v_theta = 0 (the
      generic point with those set to zero: the same position, yaw and v_delta).
    """
    params = {c.symbol: c.nominal for c in S.TABLE}
    moving = dict(zip(S.STATE, (0.13, -0.41, 0.7, 0.93, 0.37, 0.59), strict=True))
    inputs = {S.v_theta: 3.1, S.v_delta: -1.7}
    rest = {**dict.fromkeys(S.STATE, 0.0), S.v_theta: 0.0, S.v_delta: 0.0}
    yaw = {**rest, S.x_wm: 0.7, S.delta: 0.37, S.delta_dot: 0.59, S.v_delta: -1.7}
    return {
        "generic": {**params, **moving, **inputs},
        "rest": {**params, **rest},
        "no_rider": {**params, **moving, **inputs, S.M_R: 0.0},
        "yaw_only": {**params, **yaw},
    }


_MEANING = {
    "generic": {
        8: "both M_R and L_r are locally observable: a moving, driven robot lets the EKF "
           "separate the rider's mass from its height.",
    },
    "rest": {
        6: "the parameters are invisible: upright and at rest the robot stays at rest for "
           "every rider, so once the robot has settled the innovations are zero and the "
           "estimates of M_R and L_r cannot move (their covariance only grows with Q).",
    },
    "no_rider": {
        7: "with M_R = 0 the rider height has no effect on the dynamics (L_r enters only "
           "through M_R L_r), so L_r cannot converge; M_R itself is still observable.",
    },
    "yaw_only": {
        7: "turning on the spot only sees the total mass M = M_R + M_V (through the yaw "
           "inertia J_delta = M D^2/12, Eq 5) while pitch stays at rest, so M_R is "
           "observable but L_r is not.",
    },
}


def explain(ranks: dict[str, int]) -> str:
    """Plain-words meaning, for an EKF, of the ranks found at the points of
    :func:`standard_points` (full rank is 8: six states and two parameters)."""
    full = len(S.STATE) + len(S.ESTIMATED)
    lines = []
    for name, rank in ranks.items():
        known = _MEANING.get(name, {}).get(rank)
        if known is None:
            lost = full - rank
            known = ("full rank: the state and both parameters are locally observable."
                     if lost == 0 else
                     f"{lost} direction(s) of (x, M_R, L_r) are unobservable here: the EKF "
                     "cannot correct the estimate along them from the measurements.")
        lines.append(f"{name} (rank {rank} of {full}): {known}")
    return "\n".join(lines)
