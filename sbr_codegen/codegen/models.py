"""The models that go through code generation, and what each is made from.

A model is a plant (its continuous dynamics in its state's order: the paper's STATE, or
a variant's that extends it); the control laws
(``derivation/controllers/``: the paper's SMC, the LQR, any user law) and the EKF are
designed on the paper's model, as in the article, so only the paper's model also emits
them and ``ekf_*``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import sympy as sp

from sbr_codegen.derivation import controllers, sensors
from sbr_codegen.derivation import symbols as S


@dataclass(frozen=True)
class ModelSource:
    """One generated model: its prefix, its sources, its x_dot in ``state`` order, the
    coefficients recorded in the manifest, whether it carries the controllers, and, for
    a variant whose state extends the paper's six, its extra states' quasi-static values
    (``quasi_static``: functions of the paper's state, the voltages and p)."""

    name: str
    prefix: str
    sources: tuple[str, ...]  # derivation files (hashed into the generated header)
    x_dot: Callable[[], list[sp.Expr]]
    coefficients: Callable[[], dict[str, sp.Expr]]  # recorded in the manifest
    controller: bool  # emits the control laws + ekf (paper only)
    state: tuple[sp.Symbol, ...] = S.STATE
    state_dot: tuple[sp.Symbol, ...] = S.STATE_DOT
    quasi_static: Callable[[], tuple[sp.Expr, ...]] | None = None

    def __post_init__(self):
        # The plant reports the paper's six states to the rollout: they come first.
        if self.state[:len(S.STATE)] != S.STATE or len(self.state_dot) != len(self.state):
            raise ValueError(f"model {self.name}: its state must start with the paper's "
                             f"{', '.join(S.names(S.STATE))}")
        if (len(self.state) > len(S.STATE)) != (self.quasi_static is not None):
            raise ValueError(f"model {self.name}: a state beyond the paper's needs its "
                             "quasi-static values (and only then)")


def _paper_x_dot() -> list[sp.Expr]:
    from sbr_codegen.derivation.newton import state_derivative

    return state_derivative()


def _paper_coefficients() -> dict[str, sp.Expr]:
    from sbr_codegen.derivation.newton import derive, expand_aux
    from sbr_codegen.derivation.smc import derive_smc

    d, law = derive(), derive_smc()
    names = ("A", "B1", "C1", "B2", "C2", "M1", "M2", "D_theta", "D_x",
             "A3", "B3", "M3", "D_delta")
    out = {n: expand_aux(d[n]) for n in names}
    out.update({n: expand_aux(law[n]) for n in ("D1", "E1", "D3", "E3")})
    return out


def wheel_voltages() -> dict[str, sp.Expr]:
    """v_l, v_r in v_theta, v_delta (Eqs 50-51 inverted), appended to every law's outputs."""
    from sbr_codegen.derivation.newton import derive

    d = derive()
    return {"v_l": d["v_l"], "v_r": d["v_r"]}


def law_outputs(law: controllers.ControlLaw) -> dict[str, sp.Expr]:
    """A law's outputs by name, in its generated order (v_theta, v_delta, the two
    diagnostics, v_l, v_r)."""
    return {"v_theta": law.v_theta, "v_delta": law.v_delta, **dict(law.diagnostics),
            **wheel_voltages()}


def smc_law() -> dict[str, sp.Expr]:
    """The paper's SMC law in table constants: v_theta, v_delta, S_theta, S_delta, v_l, v_r."""
    from sbr_codegen.derivation.controllers import smc

    return law_outputs(smc.law())


#: The files the control laws and the sensor sets are read from (hashed into the paper
#: model's header).
CONTROLLER_SOURCES = tuple(f"derivation/controllers/{n}.py"
                           for n in ("__init__", *controllers.names()))
SENSOR_SOURCES = tuple(f"derivation/sensors/{n}.py" for n in ("__init__", *sensors.names()))


def _lagrange_x_dot(back_emf: str) -> Callable[[], list[sp.Expr]]:
    def x_dot() -> list[sp.Expr]:
        from sbr_codegen.derivation.lagrange import state_derivative

        return state_derivative(back_emf)

    return x_dot


def _no_coefficients() -> dict[str, sp.Expr]:
    return {}


def _lagrange_model(name: str, prefix: str, back_emf: str) -> ModelSource:
    return ModelSource(name=name, prefix=prefix,
                       sources=("derivation/symbols.py", "derivation/lagrange.py"),
                       x_dot=_lagrange_x_dot(back_emf), coefficients=_no_coefficients,
                       controller=False)


def _inductance_x_dot() -> list[sp.Expr]:
    from sbr_codegen.derivation.inductance import state_derivative

    return state_derivative()


def _inductance_quasi_static() -> tuple[sp.Expr, ...]:
    from sbr_codegen.derivation.inductance import quasi_static_currents

    return quasi_static_currents()


MODELS: dict[str, ModelSource] = {
    "paper": ModelSource(
        name="paper",
        prefix="sbr_paper",
        sources=("derivation/symbols.py", "derivation/newton.py", "derivation/smc.py",
                 *CONTROLLER_SOURCES, *SENSOR_SOURCES),
        x_dot=_paper_x_dot,
        coefficients=_paper_coefficients,
        controller=True,
    ),
    # The independent Lagrangian model (issue 6): plant functions only. "lagrangian" uses
    # the paper's back-EMF on the wheel speed; "lagrangian_relative" on the wheel speed
    # relative to the chassis (the passive variant).
    "lagrangian": _lagrange_model("lagrangian", "sbr_lagrange", "absolute"),
    "lagrangian_relative": _lagrange_model("lagrangian_relative", "sbr_lagrange_rel", "relative"),
    # The paper's model without Eq 43's L_i = 0 (issue 24): the armature currents are two
    # more states; a plant only (the controllers and the EKF keep the paper's six states).
    "paper_inductance": ModelSource(
        name="paper_inductance",
        prefix="sbr_paper_ind",
        sources=("derivation/symbols.py", "derivation/newton.py", "derivation/inductance.py"),
        x_dot=_inductance_x_dot,
        coefficients=_no_coefficients,
        controller=False,
        state=S.STATE + S.CURRENTS,
        state_dot=S.STATE_DOT + S.CURRENTS_DOT,
        quasi_static=_inductance_quasi_static,
    ),
}


def wheel_speeds() -> dict[str, sp.Expr]:
    """Each wheel's speed relative to the chassis, x_W_dot / R - theta_p_dot (Eqs 14-15
    with x_WL, x_WR of Eq 21 differentiated), in the state and the constants."""
    from sbr_codegen.derivation import newton as n
    from sbr_codegen.derivation import symbols as S

    return {k: n.to_state(w.diff(S.t)) / S.R - S.theta_p_dot
            for k, w in (("omega_l", n.WHEEL_L), ("omega_r", n.WHEEL_R))}


def geometry() -> dict[str, sp.Expr]:
    """The paper's derived rider quantities in table constants (Eqs 24, 26, 27)."""
    from sbr_codegen.derivation import newton as n

    return {"M": n.expand_aux(n.M), "L": n.expand_aux(n.L), "J_r": n.expand_aux(n.J_r),
            "J": n.expand_aux(n.J)}
