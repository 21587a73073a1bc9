"""What a calibration cannot determine: flat directions and the ranges that fit equally well.

"Fits equally well" means no fitted row moves by more than the paper's rounding of it
(:func:`~sbr_codegen.studies.calibration.evaluate.tolerance`). In units of that rounding
(``Jw``, the Jacobian with each row divided by its rounding) a direction is flat when
crossing the whole box along it moves the rows by less than one rounding. Ranges are
checked nonlinearly by
walks (flat directions, and the profile of each loosely determined setting) and widened
to first order along flat directions.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sbr_codegen.studies.calibration.evaluate import Problem, moved, z_of
from sbr_codegen.studies.calibration.open_settings import SETTINGS

#: a setting that can move more than this share of its box and fit equally well (along its
#: walked range, or along a flat direction across the box) is reported as undetermined
UNDETERMINED_Z = 0.25
PROFILE_Z = 0.05  # a linearised range wider than this share of the box is walked


@dataclass(frozen=True)
class Flat:
    """A direction of the settings' z space along which the fit stays within tolerance."""

    direction: dict[str, float]   # setting -> component (unit vector in z)
    singular_value: float
    note: str = ""
    exact: bool = False  # an invariance of the model (only ratios are determined)


EKF_SCALING = ("P0_states", "P0_M_R", "P0_L_r", "Q_states", "Q_M_R", "Q_L_r", "R_states")


def ekf_scaling(p: Problem, at: dict[str, float], active: Sequence[str], r0: np.ndarray,
                 tau: np.ndarray) -> tuple[Flat, ...]:
    """The EKF's exact invariance: P0, Q and R scaled by one factor leave its gain and
    estimates unchanged (K = P H^T (H P H^T + R)^-1; P stays scaled through prediction
    and update), so the data fix only their ratios. Checked with one evaluation at a
    factor of 10 (or as far as the box allows); reported as a flat direction if the
    rows stay within their rounding (finite differences of time-quantised rows may hide
    it from the Jacobian)."""
    if not all(n in active for n in EKF_SCALING):
        return ()
    v = np.array([1 / math.log10(SETTINGS[n].hi / SETTINGS[n].lo) for n in EKF_SCALING])
    v /= np.linalg.norm(v)
    z = z_of(at, EKF_SCALING)
    room = float(np.min([(1 - zi) / vi for zi, vi in zip(z, v, strict=True)]))
    down = float(np.min([zi / vi for zi, vi in zip(z, v, strict=True)]))
    step = v[0] * math.log10(SETTINGS[EKF_SCALING[0]].hi / SETTINGS[EKF_SCALING[0]].lo)
    t = min(1.0 / step, room) if room >= down else -min(1.0 / step, down)
    (r,) = p.residuals([moved(at, EKF_SCALING, z + t * v)])
    worst = float(np.max(np.abs(r - r0) / tau))
    if worst > 1.0 or t == 0:
        return ()
    return (Flat({n: float(c) for n, c in zip(EKF_SCALING, v, strict=True)}, worst,
                 f"exact: P0, Q, R scaled together by 10^{t * step:+.2g} moved the rows by "
                 f"{worst:.2g} of their rounding: only their ratios are determined", True),)


def extent(f: Flat, at: dict[str, float]) -> dict[str, tuple[float, float]]:
    """Each setting's values along the straight line through ``at`` in a flat direction,
    as far as it runs inside the box: to first order, the rows cannot tell them apart."""
    names = list(f.direction)
    v, z = np.array([f.direction[n] for n in names]), z_of(at, names)
    with np.errstate(divide="ignore", invalid="ignore"):
        up = float(np.min(np.where(v > 0, (1 - z) / v, np.where(v < 0, -z / v, np.inf))))
        down = float(np.min(np.where(v > 0, z / v, np.where(v < 0, (z - 1) / v, np.inf))))
    out = {}
    for n, zn, c in zip(names, z, v, strict=True):
        ends = sorted(SETTINGS[n].from_z(zn + c * t) for t in (-down, up))
        out[n] = (ends[0], ends[1])
    return out


def setting_range(n: str, active: Sequence[str], Jw: np.ndarray, at: dict[str, float],
           region: Sequence[dict[str, float]]) -> tuple[float, float]:
    """Values of setting n that fit equally well: the evaluated region's extent, widened
    by the linearised profile interval z +- sqrt((Jw^T Jw)^+_nn) over the determined
    directions (Jw: the Jacobian with each row divided by its rounding); the whole box
    for a setting the fitted rows do not depend on."""
    s = SETTINGS[n]
    if n not in active:
        return s.lo, s.hi
    _, sv, Vt = np.linalg.svd(Jw, full_matrices=False)
    keep = sv >= 1.0
    half = math.sqrt(float(np.sum((Vt[keep, list(active).index(n)] / sv[keep]) ** 2)))
    z = s.to_z(at[n])
    seen = [v[n] for v in region] + [s.from_z(z - half), s.from_z(z + half)]
    return min(seen), max(seen)


def flat_directions(Jw: np.ndarray, names: Sequence[str]) -> tuple[Flat, ...]:
    """Unit directions v in z with |Jw v| < 1: crossing the whole box along v moves the
    fitted rows by less than their rounding (Jw: rows divided by their rounding)."""
    if not names:
        return ()
    _, s, Vt = np.linalg.svd(Jw, full_matrices=True)
    s = np.r_[s, np.zeros(Vt.shape[0] - len(s))]
    out = []
    for k in np.flatnonzero(s < 1.0):
        v = Vt[k] * np.sign(Vt[k][np.argmax(np.abs(Vt[k]))])
        out.append(Flat({n: float(c) for n, c in zip(names, v, strict=True) if abs(c) > 1e-3},
                        float(s[k])))
    return tuple(out)


def _pinv(A: np.ndarray) -> np.ndarray:
    """Least-squares inverse over the directions A moves by at least one rounding."""
    U, s, Vt = np.linalg.svd(A, full_matrices=False)
    keep = s >= 1.0
    return (Vt[keep].T / s[keep]) @ U[:, keep].T


def probe(p: Problem, flat: Sequence[Flat], names: Sequence[str], Jw: np.ndarray,
           at: dict[str, float], r0: np.ndarray, tau: np.ndarray) -> None:
    """Nonlinear checks of the ranges: walk each flat direction, and the profile of each
    setting whose linearised range is wide (the setting moves, the others follow), both
    ways towards the box edge while every fitted row stays within its rounding of the
    optimum. Accepted points join the history (and so the region)."""
    walks = [(np.array([f.direction.get(n, 0.0) for n in names]), _pinv(Jw), None)
             for f in flat]
    H = _pinv(Jw) @ _pinv(Jw).T  # (Jw^T Jw)^+ over the determined directions
    for j, n in enumerate(names):
        if 2 * math.sqrt(max(H[j, j], 0.0)) > PROFILE_Z and all(
                abs(f.direction.get(n, 0.0)) <= 0.3 for f in flat):
            d = H[:, j] / np.linalg.norm(H[:, j])
            others = np.eye(len(names))[:, [i for i in range(len(names)) if i != j]]
            walks.append((d, others @ _pinv(Jw @ others), j))
    for d, Jp, _ in walks:
        _walk(p, at, names, d, Jp, Jw, r0, tau)


def _walk(p: Problem, at: dict[str, float], names: Sequence[str], v: np.ndarray,
          Jp: np.ndarray, Jw: np.ndarray, r0: np.ndarray, tau: np.ndarray,
          fractions: tuple[float, ...] = (0.125, 0.25, 0.5, 1.0), corrections: int = 2
          ) -> None:
    """Walk along +-v towards the box edge (to the given fractions of the room; after a
    step that fails, once halfway back, then stop). Only the rows v moves (|Jw| at least
    1 % of the row's largest) are evaluated; the valley may curve, so each step starts
    from the last accepted point and is pulled back by Gauss-Newton steps ``Jp`` (which
    leave the walked coordinate alone)."""
    z_at = z_of(at, names)
    row_max = np.abs(Jw).max(axis=1) + 1e-300
    hit = np.abs(Jw[:, np.abs(v) > 0.05]).max(axis=1) >= 0.01 * row_max
    rows = [k for k, m in zip(p.rows, hit, strict=True) if m]
    if not rows:
        return
    Jp = Jp[:, hit]
    walks = []
    for d in (v, -v):
        with np.errstate(divide="ignore", invalid="ignore"):
            room = np.where(d > 0, (1 - z_at) / d, np.where(d < 0, -z_at / d, np.inf))
        walks.append({"d": d, "z": z_at, "t": 0.0, "room": float(np.min(room)),
                      "live": float(np.min(room)) > 1e-9})
    steps = [(frac, False) for frac in fractions]
    while steps:
        frac, retry = steps.pop(0)
        live = [w for w in walks if w["live"] and (w.get("retry") if retry else True)]
        if not live:
            continue
        targets = [0.5 * (w["t"] / w["room"] + w["failed"]) if retry else frac for w in live]
        pts = [np.clip(w["z"] + (f * w["room"] - w["t"]) * w["d"], 0, 1)
               for w, f in zip(live, targets, strict=True)]
        best = [(math.inf, z, None) for z in pts]
        for _ in range(1 + corrections):  # evaluate, then Gauss-Newton-correct
            rs = p.residuals([moved(at, names, z) for z in pts], rows)
            dev = [(r - r0[hit]) / tau[hit] for r in rs]
            best = [min(b, (float(np.max(np.abs(e))), z, r), key=lambda x: x[0])
                    for b, z, r, e in zip(best, pts, rs, dev, strict=True)]
            if max(b[0] for b in best) <= 1.0:
                break
            pts = [np.clip(z - Jp @ e, 0, 1) for z, e in zip(pts, dev, strict=True)]
        for w, f, (worst, z, r) in zip(live, targets, best, strict=True):
            w["retry"] = False
            if worst <= 1.0:
                w["z"], w["t"] = z, f * w["room"]
                full = r0.copy()
                full[hit] = r
                p.history.append((moved(at, names, z), full, None))
            elif retry:
                w["live"] = False
            else:  # one bisection towards the failed step, then stop
                w["failed"], w["retry"] = f, True
                steps.insert(0, (f, True))
