"""Seeded random points over the physical range, shared by the agreement tests."""

from __future__ import annotations

import numpy as np

from sbr_codegen.derivation import symbols as S

#: The armature inductance sampled [H]: tau = L_i / r from 0.1 to 10 ms at r = 1 ohm (the
#: paper's model has no L_i; paper_inductance divides by it, so it is never 0 here).
L_I_RANGE = (1e-4, 1e-2)
#: The armature currents sampled [A] (paper_inductance's states beyond the paper's six):
#: Eq 43's currents (v - K_e theta_W_dot) / r reach about 20 A at the voltages below.
CURRENT_RANGE = (-30.0, 30.0)
#: The IMU's mounting offset sampled [rad]: +-0.1 (6 deg), a crooked bracket; 0 (nominal)
#: would hide its terms. Drawn last, so the other draws do not depend on it.
OFFSET_RANGE = (-0.1, 0.1)


def physical_points(n: int, seed: int, nx: int = len(S.STATE)) -> dict[str, np.ndarray]:
    """x, u, p, d arrays (n rows): M_R 0-250 kg, L_r 0-3 m, slopes +-0.3 rad (17 deg; 0 is
    the nominal flat floor, which would hide the slope's terms), |theta_p|, |delta| < 1.2
    rad, rates +-5, voltages +-20 V, disturbance forces +-20 N, L_i of :data:`L_I_RANGE`,
    theta_offset of :data:`OFFSET_RANGE`; other constants nominal. ``nx`` beyond the
    paper's six states adds the currents (:data:`CURRENT_RANGE`) of paper_inductance; the
    draws before them do not depend on it."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-5, 5, (n, len(S.STATE)))
    x[:, [0, 4]] = rng.uniform(-1.2, 1.2, (n, 2))
    p = np.tile([c.nominal for c in S.TABLE], (n, 1))
    p[:, S.PARAMS.index(S.M_R)] = rng.uniform(0, 250, n)
    p[:, S.PARAMS.index(S.L_r)] = rng.uniform(0, 3, n)
    p[:, S.PARAMS.index(S.alpha_slope)] = rng.uniform(-0.3, 0.3, n)
    u, d = rng.uniform(-20, 20, (n, len(S.INPUT))), rng.uniform(-20, 20, (n, len(S.DISTURBANCE)))
    p[:, S.PARAMS.index(S.L_i)] = rng.uniform(*L_I_RANGE, n)
    x = np.c_[x, rng.uniform(*CURRENT_RANGE, (n, nx - len(S.STATE)))]
    p[:, S.PARAMS.index(S.theta_offset)] = rng.uniform(*OFFSET_RANGE, n)  # the last draw
    return {"x": x, "u": u, "p": p, "d": d}
