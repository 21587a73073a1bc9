"""The one rule that judges a measured number against the paper's, and the verdict it gives.

Every claim of the paper has a *kind* (:data:`KINDS`), and :func:`agrees` is the only place
that decides "reproduced": the reproduction's report, ``summary.json`` and the calibration's
classes all call it, so a number cannot read "reproduced" in one and "differs" in another.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

#: A number is reproduced within this factor of the paper's, with the same sign (the paper
#: prints one or two significant digits; a factor of 2 is "the same size").
FACTOR = 2.0
#: rad: Table 7 prints tilt angles to 1e-5 (1.9e-4), so its "0" means below 1e-5.
TABLE7_SCALE = 1e-5
#: "ratio": within FACTOR, same sign. "remaining": a fraction of the truth reached, compared
#: as the error left (1 - value) within FACTOR and on the same side. "zero": reported as 0,
#: agrees if |ours| <= scale. "bound": the paper's number is a lower bound, agrees if ours is
#: at least it or never happens. "bool": a verdict, agrees if equal.
KINDS = ("ratio", "remaining", "zero", "bound", "bool")
REPRODUCED, DIFFERS = "reproduced", "differs"


def agrees(kind: str, ours: Any, paper: Any, scale: float = 1.0) -> bool:
    """Whether our value reproduces the paper's.

    Parameters
    ----------
    kind : str
        The claim's kind, one of :data:`KINDS`.
    ours : float, bool or None
        Our measured value (None: not measurable, e.g. the run fell before it; for a
        "bound" it means the event never happened).
    paper : float or bool
        The paper's value.
    scale : float
        The resolution of a "zero" claim (|ours| <= scale agrees).

    Returns
    -------
    bool
        True when reproduced. A ratio of opposite signs never agrees.
    """
    if kind not in KINDS:
        raise ValueError(f"unknown claim kind {kind!r}; known: {', '.join(KINDS)}")
    if kind == "bound":
        return ours is None or ours >= paper
    if ours is None:
        return False
    if kind == "bool":
        return bool(ours) == bool(paper)
    if kind == "zero":
        return abs(ours) <= scale
    a, b = (1 - ours, 1 - paper) if kind == "remaining" else (ours, paper)
    return b != 0 and 1 / FACTOR <= a / b <= FACTOR


@dataclass(frozen=True)
class Verdict:
    """One claim of the paper beside our number: ``verdict`` is "reproduced" or "differs";
    ``note`` qualifies it (e.g. a run fell, so a difference covers the common span only)."""

    key: str
    paper: Any
    ours: Any
    reproduced: bool
    note: str | None = None

    @property
    def verdict(self) -> str:
        return REPRODUCED if self.reproduced else DIFFERS

    def to_json(self) -> dict:
        """The entry of ``summary.json`` (``{"paper", "ours", "verdict"[, "note"]}``)."""
        out = {"paper": self.paper, "ours": self.ours, "verdict": self.verdict}
        return out if self.note is None else {**out, "note": self.note}


def judge(key: str, kind: str, ours: Any, paper: Any, scale: float = 1.0,
          note: str | None = None) -> Verdict:
    """The :class:`Verdict` of one claim by :func:`agrees`."""
    return Verdict(key, paper, ours, agrees(kind, ours, paper, scale), note)


#: Figs 16-17 at the upper limit: M_R_hat and L_r_hat at 0.5 s within these fractions of the
#: truth of the paper's (its 96 % and 86.6 % read off a figure), and L_r_hat within 1 % by
#: this many times the paper's convergence time (its "100 % at 3.3 s").
EKF_FRACTION_POINTS = (0.03, 0.05)
EKF_TIME_MULTIPLE = 2.0


def ekf_figure_reproduced(paper: Any, f_m: float | None, f_l: float | None,
                          t_m: float | None, t_l: float | None) -> bool:
    """Whether an EKF run reproduces the convergence the paper shows in Figs 16-17.

    Parameters
    ----------
    paper : Paper
        The case's claims: the upper limit quotes ``ekf_M_R_fraction_at_0_5s`` (Fig 16), the
        lower limit only ``ekf_convergence_time`` (Fig 17).
    f_m, f_l : float or None
        M_R_hat / M_R and L_r_hat / L_r at 0.5 s.
    t_m, t_l : float or None
        When M_R_hat and L_r_hat stay within 1 % (of the truth; at M_R = 0, of M_R_hat's
        initial error).

    Returns
    -------
    bool
        Upper limit: both fractions within :data:`EKF_FRACTION_POINTS` of the paper's and
        L_r_hat settled by :data:`EKF_TIME_MULTIPLE` times its time. Lower limit: M_R_hat's
        time agrees by :func:`agrees` ("ratio", within :data:`FACTOR`).
    """
    if paper.ekf_M_R_fraction_at_0_5s is None:
        return agrees("ratio", t_m, paper.ekf_convergence_time)
    (d_m, d_l) = EKF_FRACTION_POINTS
    return (f_m is not None and abs(f_m - paper.ekf_M_R_fraction_at_0_5s) <= d_m
            and f_l is not None and abs(f_l - paper.ekf_L_r_fraction_at_0_5s) <= d_l
            and t_l is not None and t_l <= EKF_TIME_MULTIPLE * paper.ekf_convergence_time)
