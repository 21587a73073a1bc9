"""The paper's sliding-mode controller (Eqs 59-70): the law ``derivation/smc.py`` solves from
its reaching law, with the sliding surfaces (Eqs 61-62) as diagnostics. Gains (K_theta,
a_theta, K_delta, a_delta); the voltages depend on p_hat, so ESMC (EKF estimate) and SMC
(nominal rider) are its two instances."""

from __future__ import annotations

from sbr_codegen.derivation import smc
from sbr_codegen.derivation import symbols as S
from sbr_codegen.derivation.controllers import ControlLaw
from sbr_codegen.derivation.newton import expand_aux


def law() -> ControlLaw:
    d = smc.derive_smc()
    return ControlLaw(v_theta=expand_aux(d["v_theta"]), v_delta=expand_aux(d["v_delta"]),
                      diagnostics=(("S_theta", smc.S_theta), ("S_delta", smc.S_delta)),
                      gains=S.GAINS)
