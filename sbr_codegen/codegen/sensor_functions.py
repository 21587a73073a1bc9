"""The CasADi Functions of the sensor sets (``derivation/sensors/``) but the paper's y = x.

For a set ``S`` of m channels and nb bias states (xa = x + (M_R, L_r) + biases, NXA + nb):

- ``sense_S(x, u, p, x_dot) -> z``: the ideal reading, biases zero, from the state and its
  derivative (a plant's own accelerations: the rollout's simulated sensors);
- ``measure_S(xa, u, p) -> z``: the EKF's model, z = h(xa, u, p) with x_dot the paper's
  Eqs 52, 53, 58 at u and the estimated rider (d = 0), the biases from xa;
- ``ekf_update_S(xa_pred, P_pred, z, r_meas, valid, u, p) -> (xa, P, innovation)`` on the
  8 entries (x, M_R, L_r), the biases taken as zero: the Joseph-form update channel by
  channel (:func:`~sbr_codegen.codegen.measurement_update.sequential_update`, R diagonal),
  H = dh/dxa by AD at the prediction, channels with ``valid = 0`` skipped, (M_R, L_r)
  projected onto >= 0 as in the full-state update;
- with bias states, ``ekf_update_S_bias`` (the same on NXA + nb entries) and
  ``ekf_predict_S_bias(xa, P, u, p, Q, dt)``: the full-state prediction's RK4 map on
  (x, M_R, L_r), each bias a random walk (its rows of F the identity).
"""

from __future__ import annotations

import casadi as ca

from sbr_codegen.codegen import functions as F
from sbr_codegen.codegen.measurement_update import (
    Measurement,
    sequential_update,
    symmetric_from_upper,
)
from sbr_codegen.codegen.sympy2casadi import Translator, bind
from sbr_codegen.derivation import symbols as S
from sbr_codegen.derivation.sensors import ACCELERATIONS, SensorSet


def signatures(name: str, sset: SensorSet) -> dict[str, tuple]:
    """The signatures of one set's functions (the shapes of :data:`F.SIGNATURES`).

    Parameters
    ----------
    name : str
        The set's name.
    sset : SensorSet
        The set.

    Returns
    -------
    dict
        Short function name -> ((argument, rows, cols), ...), ((output, rows, cols), ...).
    """
    m, nb = len(sset.channels), len(sset.biases)
    out = {f"sense_{name}": ((("x", F.NX, 1), ("u", F.NU, 1), ("p", F.NP, 1),
                              ("x_dot", F.NX, 1)), (("z", m, 1),)),
           f"measure_{name}": ((("xa", F.NXA + nb, 1), ("u", F.NU, 1), ("p", F.NP, 1)),
                               (("z", m, 1),)),
           f"innovation_covariance_{name}": (
               (("xa", F.NXA + nb, 1), ("P", F.NXA + nb, F.NXA + nb), ("r_meas", m, 1),
                ("u", F.NU, 1), ("p", F.NP, 1)), (("S", m, m),))}
    for suffix, n in (("", F.NXA), *((("_bias", F.NXA + nb),) if nb else ())):
        out[f"ekf_update_{name}{suffix}"] = (
            (("xa_pred", n, 1), ("P_pred", n, n), ("z", m, 1), ("r_meas", m, 1),
             ("valid", m, 1), ("u", F.NU, 1), ("p", F.NP, 1)),
            (("xa", n, 1), ("P", n, n), ("innovation", m, 1)))
        if suffix:
            out[f"ekf_predict_{name}{suffix}"] = (
                (("xa", n, 1), ("P", n, n), ("u", F.NU, 1), ("p", F.NP, 1), ("Q", n, n),
                 ("dt", 1, 1)), (("xa_pred", n, 1), ("P_pred", n, n)))
    return out


def set_signatures(sets: dict[str, SensorSet]) -> dict[str, tuple]:
    """:func:`signatures` of every set but the full-state ones (read by the full-state
    ``ekf_update``), merged."""
    return {k: v for n, s in sets.items() if not s.is_full_state
            for k, v in signatures(n, s).items()}


def arguments(sig: tuple) -> list[ca.SX]:
    """One SX symbol per argument of the signature ``sig`` (its names and shapes)."""
    return [ca.SX.sym(a, r, c) for a, r, c in sig[0]]


def function(prefix: str, short: str, sig: tuple, args: list, outs: list) -> ca.Function:
    """``<prefix>_<short>`` of ``args`` -> ``outs`` named by ``sig``, dense outputs, CSE."""
    return ca.Function(f"{prefix}_{short}", args, [ca.densify(o) for o in outs],
                       [a for a, _, _ in sig[0]], [o for o, _, _ in sig[1]], {"cse": True})


def _reading(sset: SensorSet, x: ca.SX, u: ca.SX, p: ca.SX, x_dot: ca.SX,
             biases: ca.SX | None) -> ca.SX:
    """Every channel's h in CasADi: the accelerations bound to x_dot's entries (STATE_DOT
    order), the biases to ``biases`` (None: zero)."""
    binding = {**bind(S.STATE, x), **bind(S.INPUT, u), **bind(S.PARAMS, p),
               **{a: x_dot[S.STATE_DOT.index(a)] for a in ACCELERATIONS}}
    values = biases if biases is not None else ca.SX.zeros(len(sset.biases))
    binding.update({b: values[k] for k, b in enumerate(sset.bias_symbols)})
    tr = Translator(binding)
    return ca.vertcat(*[tr(c.h) for c in sset.channels])


def measurement(plant: F.Plant, sset: SensorSet, xa: ca.SX, u: ca.SX, p: ca.SX) -> ca.SX:
    """h(xa, u, p): the reading with x_dot = the model's f at the estimated rider (d = 0);
    xa = (x, M_R, L_r) or (x, M_R, L_r, biases)."""
    x, theta = xa[:F.NX], xa[F.NX:F.NXA]
    p_hat = F.with_estimates(p, theta)
    x_dot = plant.f(x, u, p_hat, ca.SX.zeros(F.ND))
    biases = xa[F.NXA:] if xa.shape[0] > F.NXA else None
    return _reading(sset, x, u, p_hat, x_dot, biases)


def sensor_functions(prefix: str, plant: F.Plant, name: str,
                     sset: SensorSet) -> list[ca.Function]:
    """Every Function of one sensor set (module docstring), in :func:`signatures` order.

    Parameters
    ----------
    prefix : str
        The model's prefix (``sbr_paper``).
    plant : Plant
        The model the EKF is designed on (its f gives the accelerations of h).
    name : str
        The set's name.
    sset : SensorSet
        The set.

    Returns
    -------
    list of casadi.Function
        The set's functions.
    """
    sigs = signatures(name, sset)
    funcs = []
    for short, sig in sigs.items():
        args = arguments(sig)
        if short.startswith("sense_"):
            x, u, p, x_dot = args
            outs = [_reading(sset, x, u, p, x_dot, None)]
        elif short.startswith("measure_"):
            xa, u, p = args
            outs = [measurement(plant, sset, xa, u, p)]
        elif short.startswith("innovation_covariance_"):
            xa, P, r, u, p = args
            H = ca.jacobian(measurement(plant, sset, xa, u, p), xa)
            outs = [symmetric_from_upper(H @ P @ H.T + ca.diag(r))]
        elif short.startswith("ekf_update_"):
            xp, Pp, z, r, valid, u, p = args
            meas = Measurement.of(xp, measurement(plant, sset, xp, u, p))
            corrected, P_new, innovation = sequential_update(xp, Pp, z, meas, r, valid)
            outs = [F.physical(corrected), P_new, innovation]
        else:
            outs = list(_predict(plant, *args))
        funcs.append(function(prefix, short, sig, args, outs))
    return funcs


def _predict(plant: F.Plant, xa: ca.SX, P: ca.SX, u: ca.SX, p: ca.SX, Q: ca.SX,
             dt: ca.SX) -> tuple[ca.SX, ca.SX]:
    """The prediction on (x, M_R, L_r, biases): F = [[A B 0], [0 I 0], [0 0 I]], the
    full-state prediction's blocks (functions.ekf_functions) with the biases' rows and
    columns carried: with M = [A B 0] P, P_pred = [[M [A B 0]^T, M[:, 6:]], [., P_rest]] + Q."""
    n = xa.shape[0]
    x, theta = xa[:F.NX], xa[F.NX:F.NXA]
    x_next, AB = plant.rk4_augmented(x, theta, u, p, dt)
    AB0 = ca.horzcat(AB, ca.SX(F.NX, n - F.NXA))
    M = AB0 @ P
    P_pred = ca.vertcat(ca.horzcat(M @ AB0.T, M[:, F.NX:]),
                        ca.horzcat(M[:, F.NX:].T, P[F.NX:, F.NX:])) + Q
    return ca.vertcat(x_next, xa[F.NX:]), symmetric_from_upper(P_pred)
