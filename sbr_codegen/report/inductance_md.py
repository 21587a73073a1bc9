"""The inductance study (:mod:`sbr_codegen.studies.inductance`) as a Markdown table."""

from __future__ import annotations


def _henry(v: float | None) -> str:
    return "—" if v is None else f"{v:.4g} H"


def _row(t: dict, Ts: float) -> str:
    if not t["holds_at_zero"]:
        return (f"| {t['controller']} | falls at L_i = 0 (at {t['fell_at']:.4g} s) | — | — | "
                f"{t['runs']} |")
    if t["smallest_falling"] is None:
        return (f"| {t['controller']} | holds up to {_henry(t['largest_holding'])} (the grid's "
                f"end) | — | — | {t['runs']} |")
    tau = t["tau_over_Ts"]["largest_holding"]
    note = "" if t["monotone"] else " (the grid has more than one threshold)"
    return (f"| {t['controller']} | {_henry(t['largest_holding'])}{note} | "
            f"{tau:.4g} (tau = {tau * Ts * 1e3:.4g} ms) | "
            f"{_henry(t['smallest_falling'])}, fell at {t['fell_at']:.4g} s | {t['runs']} |")


def render(result: dict) -> str:
    """The table of every controller's threshold.

    Parameters
    ----------
    result : dict
        :func:`sbr_codegen.studies.inductance.compute`'s result.

    Returns
    -------
    str
        Markdown: a sentence on the setting, then one row per controller.
    """
    Ts = result["Ts"]
    lines = [f"The largest armature inductance L_i at which each controller still holds "
             f"the scenario \"{result['title']}\" for {result['duration']:g} s at Ts = "
             f"{Ts * 1e3:g} ms (plant paper_inductance, r = {result['r']:g} ohm; bisection "
             f"on log L_i to {result['rel_width']:.2%}):", "",
             "| controller | largest L_i holding | tau / Ts | smallest L_i falling | runs |",
             "|---|---|---|---|---|"]
    lines += [_row(t, Ts) for t in result["thresholds"]]
    return "\n".join(lines) + "\n"
