"""What the paper reports, as one typed model: :class:`Paper` (a case file's ``[paper]``
table, validated key by key), the kind of every claim (read by :func:`kind_of`), the
controllers the paper compares (:data:`PAIR`) and the grid its Fig 29 sweep is measured on
(:data:`FIG29`).

The numbers themselves live only in the case files (``runtime/scenarios/case<N>.toml``,
each key cited there with the table or figure it comes from); the runtime passes the
``[paper]`` table through as data, and :func:`paper_of` turns it into a :class:`Paper`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from sbr_codegen.runtime.scenario import Scenario, ScenarioError
from sbr_codegen.runtime.scenario.rules import TEXT, Rule, anything, validate
from sbr_codegen.runtime.textfile import name

#: The paper's comparison: ESMC (SMC + EKF) against SMC (Tables 1-6, Figs 18-27).
PAIR = ("ESMC", "SMC")


def _claim(kind: str, rule: Rule | None = None):
    """A [paper] key (None: the paper reports nothing for this case) of claim ``kind``."""
    rule = rule or Rule("number", "a number (the paper's value)", anything)
    return dataclasses.field(default=None, metadata={"rule": rule, "kind": kind})


_FLAG = Rule("flag", "true or false")


@dataclass(frozen=True)
class Paper:
    """[paper]: what the article reports for a case, each key cited in the case file with
    the table or figure it comes from (None: the paper reports nothing for this case)."""

    statement: str | None = dataclasses.field(
        default=None, metadata={"rule": Rule("text", TEXT), "kind": None})
    smc_stable: bool | None = _claim("bool", _FLAG)
    esmc_stable: bool | None = _claim("bool", _FLAG)
    # Tables 1-6: maximum difference between the ESMC and SMC runs.
    max_theta_p_difference: float | None = _claim("ratio")
    max_delta_difference: float | None = _claim("ratio")
    x_wm_difference_at_end: float | None = _claim("ratio")
    max_x_wm_dot_difference: float | None = _claim("ratio")
    initial_v_theta_difference: float | None = _claim("ratio")
    v_theta_difference_at_0_01s: float | None = _claim("ratio")
    esmc_v_theta_initial: float | None = _claim("ratio")
    smc_v_theta_initial: float | None = _claim("ratio")
    # Case 6 text: "oscillations come to a halt after 0.01 seconds (ESMC), 0.04 seconds (SMC)".
    esmc_oscillation_end: float | None = _claim("ratio")
    smc_oscillation_end: float | None = _claim("ratio")
    # Figs 16-17 (Results text): the EKF's convergence.
    ekf_M_R_fraction_at_0_5s: float | None = _claim("remaining")
    ekf_L_r_fraction_at_0_5s: float | None = _claim("remaining")
    ekf_convergence_time: float | None = _claim("ratio")
    ekf_L_r_overshoot_pct: float | None = _claim("ratio")
    # Fig 29: sensitivity to the rider at low gains.
    fig29_smc_unstable_M_R: float | None = _claim("ratio")
    fig29_smc_unstable_L_r: float | None = _claim("ratio")
    fig29_esmc_stable_up_to_M_R: float | None = _claim("bound")
    # Table 7, "Proposed Work" row (ESMC).
    table7_initial_tilt: float | None = _claim("zero")
    table7_max_deflection: float | None = _claim("ratio")
    table7_ss_error: float | None = _claim("zero")
    table7_settling_time: float | None = _claim("ratio")
    table7_undershoot: float | None = _claim("zero")
    table7_v_initial: float | None = _claim("ratio")
    table7_v_max: float | None = _claim("ratio")

    def claims(self) -> dict[str, Any]:
        """The keys the paper reports for this case (those that are not None)."""
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}


_FIELDS = {f.name: f for f in dataclasses.fields(Paper)}


def kind_of(key: str) -> str:
    """The kind of the claim ``key`` (:data:`~sbr_codegen.studies.claims.rules.KINDS`)."""
    kind = _FIELDS[key].metadata["kind"]
    if kind is None:
        raise KeyError(f"paper.{key} is prose, not a claim")
    return kind


def paper_of(sc: Scenario) -> Paper:
    """The scenario's ``[paper]`` table as a :class:`Paper`.

    Parameters
    ----------
    sc : Scenario
        A loaded scenario (its ``paper`` mapping passed through by the runtime).

    Returns
    -------
    Paper
        The validated claims; ScenarioError (one line naming the file and the key) for an
        unknown key or a value of the wrong type.
    """
    values = {}
    for key, value in sc.paper.items():
        if key not in _FIELDS:
            raise ScenarioError(f"{sc.source}: unknown key paper.{name(key)}; known keys: "
                                f"{', '.join(_FIELDS)}")
        values[key] = validate(sc.source, f"paper.{key}", _FIELDS[key].metadata["rule"], value)
    return Paper(**values)


@dataclass(frozen=True)
class Fig29Grid:
    """The (M_R, L_r) grid Fig 29's claims are measured on, at case 1's low gains: the axes
    (the paper's own point is added to them by :meth:`axes`) and the duration of each run."""

    case: int
    M_R: tuple[float, ...]
    L_r: tuple[float, ...]
    duration: float

    def axes(self, paper: Paper) -> tuple[np.ndarray, np.ndarray]:
        """The M_R and L_r axes with the paper's point (fig29_smc_unstable_*) on them."""
        return (np.unique(np.r_[self.M_R, paper.fig29_smc_unstable_M_R]),
                np.unique(np.r_[self.L_r, paper.fig29_smc_unstable_L_r]))


#: Fig 29: M_R 0-250 kg (beyond the paper's 200 kg) x L_r 0-3 m, 20 s per run.
FIG29 = Fig29Grid(case=1, M_R=tuple(np.linspace(0.0, 250.0, 11)),
                  L_r=tuple(np.linspace(0.0, 3.0, 7)), duration=20.0)
