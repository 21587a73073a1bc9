"""Forward sensitivities of one EKF step of a log's replay, for the batch fit's Jacobian.

A replay (``runtime/csrc/replay.c``) runs, per row of a log, the EKF's update with the
row's reading and its prediction to the next row. The batch fit
(:mod:`sbr_codegen.studies.identify`) minimises the whitened innovations
e_k = L_k^-1 nu_k (L_k L_k^T = S_k, the innovation's covariance over the channels used)
over constants theta, entries of p (and, for the rider, M_R and L_r held in xa with zero
variance). Its Jacobian de_k/dtheta follows from propagating, per direction (one constant),
the tangents dxa = dxa/dtheta and dP = dP/dtheta through every step: each function here is
an EKF step's generated Function (:mod:`sbr_codegen.codegen.functions`,
:mod:`sbr_codegen.codegen.sensor_functions`) called on SX symbols and differentiated in
forward mode (``casadi.jtimes``) on that same graph: the RK4 map's F = dPhi/dxa, its
dPhi/dp, H = dh/dxa and dh/dp (of Eqs 52, 53, 58 and the set's h) and their own
derivatives (the tangent of P_pred = F P F^T + Q needs dF) are all the graph's exact chain
rule, nothing is differenced. One direction per call (the C loops over the fitted
constants); the nominal outputs come with the tangents, so a pass needs no other call.

- ``replay_predict(xa, P, u, p, Q, dt, dxa, dP, dp) -> (xa_pred, P_pred, dxa_pred,
  dP_pred)``: ``ekf_predict`` with its tangent (Q and dt do not depend on theta);
  with bias states ``replay_predict_<set>_bias`` (``ekf_predict_<set>_bias``).
- ``replay_update_<set>[_bias](xa_pred, P_pred, z, r_meas, valid, u, p, dxa, dP, dp, dz)
  -> (xa, P, e, dxa_new, dP_new, de)``: the set's masked sequential update (the full
  state's ``ekf_update_diagonal``), e = L^-1 (valid * nu) with L the Cholesky factor of
  S restricted to the valid channels (S * valid valid^T + diag(1 - valid); S = H P H^T +
  diag(r) from the set's ``innovation_covariance``, the full state's P[0:6, 0:6] + diag(r)),
  and every tangent; dz is the reading's own tangent (an encoder's zero is h at the
  initial estimate, which moves with theta).
- ``replay_measure_<set>(xa, u, p, dxa, dp) -> (z, dz)``: ``measure_<set>`` with its
  tangent (the encoders' zero).
"""

from __future__ import annotations

import casadi as ca

from sbr_codegen.codegen import functions as F
from sbr_codegen.codegen import sensor_functions as SF
from sbr_codegen.derivation.sensors import SensorSet


def _predict_sig(n: int) -> tuple:
    return ((("xa", n, 1), ("P", n, n), ("u", F.NU, 1), ("p", F.NP, 1), ("Q", n, n),
             ("dt", 1, 1), ("dxa", n, 1), ("dP", n, n), ("dp", F.NP, 1)),
            (("xa_pred", n, 1), ("P_pred", n, n), ("dxa_pred", n, 1), ("dP_pred", n, n)))


def _update_sig(n: int, m: int) -> tuple:
    return ((("xa_pred", n, 1), ("P_pred", n, n), ("z", m, 1), ("r_meas", m, 1),
             ("valid", m, 1), ("u", F.NU, 1), ("p", F.NP, 1), ("dxa", n, 1), ("dP", n, n),
             ("dp", F.NP, 1), ("dz", m, 1)),
            (("xa", n, 1), ("P", n, n), ("e", m, 1), ("dxa_new", n, 1), ("dP_new", n, n),
             ("de", m, 1)))


def signatures(name: str, sset: SensorSet) -> dict[str, tuple]:
    """The signatures of one sensor set's replay functions (module docstring).

    Parameters
    ----------
    name : str
        The set's name.
    sset : SensorSet
        The set.

    Returns
    -------
    dict
        Short function name -> ((argument, rows, cols), ...), ((output, rows, cols), ...);
        the full state's set also carries ``replay_predict`` (every set without bias
        states predicts with it).
    """
    m, nb = len(sset.channels), len(sset.biases)
    if sset.is_full_state:
        return {"replay_predict": _predict_sig(F.NXA),
                f"replay_update_{name}": _update_sig(F.NXA, m)}
    out = {f"replay_update_{name}": _update_sig(F.NXA, m),
           f"replay_measure_{name}": ((("xa", F.NXA + nb, 1), ("u", F.NU, 1), ("p", F.NP, 1),
                                       ("dxa", F.NXA + nb, 1), ("dp", F.NP, 1)),
                                      (("z", m, 1), ("dz", m, 1)))}
    if nb:
        out[f"replay_update_{name}_bias"] = _update_sig(F.NXA + nb, m)
        out[f"replay_predict_{name}_bias"] = _predict_sig(F.NXA + nb)
    return out


def set_signatures(sets: dict[str, SensorSet]) -> dict[str, tuple]:
    """:func:`signatures` of every set, merged."""
    return {k: v for n, s in sets.items() for k, v in signatures(n, s).items()}


def entries(prefix: str, name: str, sset: SensorSet) -> dict[str, str]:
    """The manifest's keys for one set's replay functions (``replay_update``, and
    ``replay_measure``, ``replay_update_bias``, ``replay_predict_bias`` where they exist)."""
    return {k.replace(f"_{name}", "", 1): f"{prefix}_{k}" for k in signatures(name, sset)
            if k != "replay_predict"}


def _forward(outs: list[ca.SX], wrt: list[ca.SX], seeds: list[ca.SX]) -> list[ca.SX]:
    """The directional derivatives of ``outs`` along ``seeds`` (one per symbol of ``wrt``,
    of its shape), each of its output's shape: CasADi's forward mode on the graph."""
    x = ca.vertcat(*[ca.vec(w) for w in wrt])
    v = ca.vertcat(*[ca.vec(s) for s in seeds])
    return [ca.reshape(ca.jtimes(ca.vec(o), x, v), o.shape[0], o.shape[1]) for o in outs]


def whiten(S_mat: ca.SX, nu: ca.SX, valid: ca.SX) -> ca.SX:
    """L^-1 (valid * nu), L L^T = S restricted to the valid channels (a skipped channel
    gives 0): the identity on the skipped rows and columns keeps the factor defined."""
    m = S_mat.shape[0]
    Sm = S_mat * (valid @ valid.T) + ca.diag(1 - valid)
    U = ca.chol(Sm)  # Sm = U^T U, so L = U^T
    b = valid * nu
    e: list[ca.SX] = []
    for i in range(m):  # L e = b, forward substitution
        acc = b[i]
        for j in range(i):
            acc = acc - U[j, i] * e[j]
        e.append(acc / U[i, i])
    return ca.vertcat(*e)


def _predict(prefix: str, short: str, sig: tuple, predict: ca.Function) -> ca.Function:
    args = SF.arguments(sig)
    xa, P, u, p, Q, dt, dxa, dP, dp = args
    outs = list(predict(xa, P, u, p, Q, dt))
    return SF.function(prefix, short, sig, args, outs + _forward(outs, [xa, P, p], [dxa, dP, dp]))


def _update(prefix: str, short: str, sig: tuple, update: ca.Function,
            covariance: ca.Function | None) -> ca.Function:
    args = SF.arguments(sig)
    xp, Pp, z, r, valid, u, p, dxa, dP, dp, dz = args
    if covariance is None:  # the full state's ekf_update_diagonal, H = [I 0]
        xa, P, nu = update(xp, Pp, z, r)
        S_mat = Pp[:F.NX, :F.NX] + ca.diag(r)
    else:
        xa, P, nu = update(xp, Pp, z, r, valid, u, p)
        n, n_h = xp.shape[0], covariance.size1_in(0)  # h reads zero unestimated biases
        pad = ca.SX(n_h - n, 1)
        P_h = ca.blockcat([[Pp, ca.SX(n, n_h - n)], [ca.SX(n_h - n, n), ca.SX(n_h - n, n_h - n)]])
        S_mat = covariance(ca.vertcat(xp, pad), P_h, r, u, p)
    outs = [xa, P, whiten(S_mat, nu, valid)]
    return SF.function(prefix, short, sig, args,
                     outs + _forward(outs, [xp, Pp, p, z], [dxa, dP, dp, dz]))


def _measure(prefix: str, short: str, sig: tuple, measure: ca.Function) -> ca.Function:
    args = SF.arguments(sig)
    xa, u, p, dxa, dp = args
    outs = [measure(xa, u, p)]
    return SF.function(prefix, short, sig, args, outs + _forward(outs, [xa, p], [dxa, dp]))


def replay_functions(prefix: str, built: dict[str, ca.Function],
                     sets: dict[str, SensorSet]) -> list[ca.Function]:
    """Every replay function (module docstring), in :func:`set_signatures` order.

    Parameters
    ----------
    prefix : str
        The model's prefix (``sbr_paper``).
    built : dict of str to casadi.Function
        The model's functions by full name (``sbr_paper_ekf_predict``, ...): the steps
        whose sensitivities these are.
    sets : dict of str to SensorSet
        The sensor sets.

    Returns
    -------
    list of casadi.Function
        The replay functions.
    """
    funcs = []
    for name, sset in sets.items():
        for short, sig in signatures(name, sset).items():
            step = short.replace("replay_", "", 1)  # predict_..., update_..., measure_...
            if step.startswith("predict"):
                funcs.append(_predict(prefix, short, sig, built[f"{prefix}_ekf_{step}"]))
            elif step.startswith("measure_"):
                funcs.append(_measure(prefix, short, sig, built[f"{prefix}_{step}"]))
            elif sset.is_full_state:
                funcs.append(_update(prefix, short, sig, built[f"{prefix}_ekf_update_diagonal"],
                                     None))
            else:
                funcs.append(_update(prefix, short, sig, built[f"{prefix}_ekf_{step}"],
                                     built[f"{prefix}_innovation_covariance_{name}"]))
    return funcs

