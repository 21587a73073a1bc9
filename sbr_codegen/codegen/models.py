"""The models that go through code generation, and what each is made from.

A model is a plant (its continuous dynamics in STATE order); the SMC law and the EKF
are always the paper's (the controller is designed on the paper's model, as in the
article), so only the paper's model also emits ``smc`` and ``ekf_*``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import sympy as sp


@dataclass(frozen=True)
class ModelSource:
    name: str
    prefix: str
    sources: tuple[str, ...]  # derivation files (hashed into the generated header)
    x_dot: Callable[[], list[sp.Expr]]
    coefficients: Callable[[], dict[str, sp.Expr]]  # recorded in the manifest
    controller: bool  # emits smc + ekf (paper only)


def _paper_x_dot() -> list[sp.Expr]:
    from derivation.newton import state_derivative

    return state_derivative()


def _paper_coefficients() -> dict[str, sp.Expr]:
    from derivation.newton import derive, expand_aux
    from derivation.smc import derive_smc

    d, law = derive(), derive_smc()
    names = ("A", "B1", "C1", "B2", "C2", "M1", "M2", "D_theta", "D_x",
             "A3", "B3", "M3", "D_delta")
    out = {n: expand_aux(d[n]) for n in names}
    out.update({n: expand_aux(law[n]) for n in ("D1", "E1", "D3", "E3")})
    return out


def smc_law() -> dict[str, sp.Expr]:
    """The paper's SMC law in table constants: v_theta, v_delta, S_theta, S_delta, v_l, v_r."""
    from derivation import smc
    from derivation.newton import derive, expand_aux

    law = smc.derive_smc()
    d = derive()
    return {
        "v_theta": expand_aux(law["v_theta"]),
        "v_delta": expand_aux(law["v_delta"]),
        "S_theta": smc.S_theta,
        "S_delta": smc.S_delta,
        "v_l": d["v_l"],
        "v_r": d["v_r"],
    }


def _lagrange_x_dot(back_emf: str) -> Callable[[], list[sp.Expr]]:
    def x_dot() -> list[sp.Expr]:
        from derivation.lagrange import state_derivative

        return state_derivative(back_emf)

    return x_dot


def _no_coefficients() -> dict[str, sp.Expr]:
    return {}


def _lagrange_model(name: str, prefix: str, back_emf: str) -> ModelSource:
    return ModelSource(name=name, prefix=prefix,
                       sources=("derivation/symbols.py", "derivation/lagrange.py"),
                       x_dot=_lagrange_x_dot(back_emf), coefficients=_no_coefficients,
                       controller=False)


MODELS: dict[str, ModelSource] = {
    "paper": ModelSource(
        name="paper",
        prefix="sbr_paper",
        sources=("derivation/symbols.py", "derivation/newton.py", "derivation/smc.py"),
        x_dot=_paper_x_dot,
        coefficients=_paper_coefficients,
        controller=True,
    ),
    # The independent Lagrangian model (issue 6): plant functions only. "lagrangian" uses
    # the paper's back-EMF on the wheel speed; "lagrangian_relative" on the wheel speed
    # relative to the chassis (the passive variant).
    "lagrangian": _lagrange_model("lagrangian", "sbr_lagrange", "absolute"),
    "lagrangian_relative": _lagrange_model("lagrangian_relative", "sbr_lagrange_rel", "relative"),
}


def geometry() -> dict[str, sp.Expr]:
    """The paper's derived rider quantities in table constants (Eqs 24, 26, 27)."""
    from derivation import newton as n

    return {"M": n.expand_aux(n.M), "L": n.expand_aux(n.L), "J_r": n.expand_aux(n.J_r),
            "J": n.expand_aux(n.J)}
