"""Seeded random points over the physical range, shared by the agreement tests."""

from __future__ import annotations

import numpy as np

from sbr_codegen.derivation import symbols as S


def physical_points(n: int, seed: int) -> dict[str, np.ndarray]:
    """x, u, p, d arrays (n rows): M_R 0-250 kg, L_r 0-3 m, slopes +-0.3 rad (17 deg; 0 is
    the nominal flat floor, which would hide the slope's terms), |theta_p|, |delta| < 1.2
    rad, rates +-5, voltages +-20 V, disturbance forces +-20 N; other constants nominal."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-5, 5, (n, 6))
    x[:, [0, 4]] = rng.uniform(-1.2, 1.2, (n, 2))
    p = np.tile([c.nominal for c in S.TABLE], (n, 1))
    p[:, S.PARAMS.index(S.M_R)] = rng.uniform(0, 250, n)
    p[:, S.PARAMS.index(S.L_r)] = rng.uniform(0, 3, n)
    p[:, S.PARAMS.index(S.alpha_slope)] = rng.uniform(-0.3, 0.3, n)
    return {"x": x, "u": rng.uniform(-20, 20, (n, 2)), "p": p, "d": rng.uniform(-20, 20, (n, 3))}
