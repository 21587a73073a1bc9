"""What each sensor set can estimate (`sbr-codegen audit`'s ``sensors`` section): the
Hermann-Krener rank of the EKF's xa = (x, M_R, L_r, the set's bias states) from the set's
h (:mod:`sbr_codegen.derivation.sensors`, the expressions ``make regenerate`` emits as
``measure_<set>``: the accelerations of Eqs 52, 53 and 58 at the input, the paper's model),
and which coordinates are observable one by one
(:func:`sbr_codegen.derivation.observability.observable_coordinates`), at rest and in
motion. Data only, nothing written.
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from sbr_codegen.derivation import newton as Nw
from sbr_codegen.derivation import observability as Ob
from sbr_codegen.derivation import sensors as Se
from sbr_codegen.derivation import symbols as S

#: The points (:func:`~sbr_codegen.derivation.observability.standard_points`): upright at
#: rest with no voltage, and moving in pitch, travel and yaw with both voltages on.
POINTS = {"rest": "rest", "moving": "generic"}
#: The value of every bias state at the points (rad/s: a gyro offset of a few 0.1 deg/s).
BIAS_AT_POINT = 0.005
#: How many Lie derivatives are stacked (h and three more, as the full-state audit).
ORDER = 3


def output(sset: Se.SensorSet, f: Sequence[sp.Expr]) -> list[sp.Expr]:
    """The set's h with the accelerations of the model ``f`` (x_dot in STATE order).

    Parameters
    ----------
    sset : SensorSet
        The set.
    f : sequence of sympy.Expr
        The model's x_dot.

    Returns
    -------
    list of sympy.Expr
        Every channel's h in the state, the input, the parameters and the biases.
    """
    return sset.measurement({a: f[S.STATE_DOT.index(a)] for a in Se.ACCELERATIONS})


def identifiability(sset: Se.SensorSet, f: Sequence[sp.Expr] | None = None) -> dict:
    """The rank and the observable coordinates of xa at :data:`POINTS`.

    Parameters
    ----------
    sset : SensorSet
        The set.
    f : sequence of sympy.Expr, optional
        The model's x_dot (default the paper's, Eqs 52, 53, 58).

    Returns
    -------
    dict
        ``xa`` (the coordinates' names) and per point ``rank``, ``of`` (len(xa)),
        ``observable`` and ``unobservable`` (names), ``rider`` (M_R and L_r: True where
        observable) and ``biases`` (each bias state: True where observable).
    """
    f = Nw.state_derivative() if f is None else f
    estimated = (*S.ESTIMATED, *sset.bias_symbols)
    names = [s.name for s in (*S.STATE, *estimated)]
    h = output(sset, f)
    out: dict = {"xa": names}
    standard = Ob.standard_points()
    for label, point in POINTS.items():
        at = {**standard[point], **dict.fromkeys(sset.bias_symbols, BIAS_AT_POINT)}
        O = Ob.observability_matrix(f, at, ORDER, estimated=estimated, output=h)
        rank, seen = Ob.observable_coordinates(O)
        by_name = dict(zip(names, (bool(v) for v in seen), strict=True))
        out[label] = {"rank": rank, "of": len(names),
                      "observable": [n for n in names if by_name[n]],
                      "unobservable": [n for n in names if not by_name[n]],
                      "rider": {s.name: by_name[s.name] for s in S.ESTIMATED},
                      "biases": {b.name: by_name[b.name] for b in sset.bias_symbols}}
    return out


def sensor_sets() -> dict[str, dict]:
    """:func:`identifiability` of every sensor set of ``derivation/sensors/`` (the audit's
    ``sensors`` section: ``{"full_state": {...}, "imu_encoders": {...}}``).

    Returns
    -------
    dict
        Set name -> its identifiability.
    """
    return {name: identifiability(sset) for name, sset in Se.sets().items()}
