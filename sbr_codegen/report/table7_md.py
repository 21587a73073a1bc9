"""The "Table 7, measured" section of report.md (its data:
:mod:`sbr_codegen.studies.reproduce.table7`)."""

from __future__ import annotations

from sbr_codegen.studies.reproduce import table7


def _fmt(v) -> str:
    if v is None:
        return "—"
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def _state(r: dict) -> str:
    return f"fell at {r['fell_at']:.2f} s" if r["fell"] else "upright"


def _standing(items: list[dict], mode: str) -> list[str]:
    wins = [i["label"] for i in items
            if i["mode"] == mode and i["esmc_wins"] and i["ESMC"] is not None]
    loses = [f"{i['label']} (ESMC {_fmt(i['ESMC'])}; better: " + ", ".join(
        f"{c} {_fmt(v)}" for c, v in i["better"].items()) + ")"
        for i in items if i["mode"] == mode and not i["esmc_wins"]]
    return [f"- {mode}: ESMC is best or tied on " + ("; ".join(wins) or "nothing") + ".",
            f"- {mode}: ESMC is beaten on " + ("; ".join(loses) or "nothing") + "."]


def section(t: dict | None) -> list[str]:
    """The measured Table 7 beside the paper's quoted rows (nothing if it did not run)."""
    if not t:
        return []
    g = t["payload_grid"]
    gains = ", ".join(f"{c} {k:g}" for c, k in t["K_theta"].items())
    L = ["", "## Table 7, measured: every controller on the same plant", "",
         f"Case {t['case']} ({t['rider']['M_R']:g} kg, {t['rider']['L_r']:g} m; K_θ {gains}; "
         "LQR and ELQR designed from the [lqr] weights of defaults.toml). *Payload held*: "
         f"the fraction of a {len(g['M_R'])} × {len(g['L_r'])} grid over M_R "
         f"{g['M_R'][0]:g}-{g['M_R'][-1]:g} kg × L_r {g['L_r'][0]:g}-{g['L_r'][-1]:g} m "
         f"where the controller stays up for {g['duration']:g} s (located by bisection "
         f"along M_R on each L_r line, as for Fig 29: {g['runs']} runs instead of "
         f"{len(table7.MODES) * len(t['rows']) * len(g['M_R']) * len(g['L_r'])}). "
         "*Saturated*: each wheel "
         f"voltage clipped at ±{t['v_max_saturated']:g} V. Max deflection is max |θ_P| "
         "after the first second; chattering is the total variation of v_θ per second.", "",
         "| controller | voltages | state | payload held | "
         + " | ".join(label for _, label in table7.METRICS) + " |",
         "|---|---|---|---|" + "---|" * len(table7.METRICS)]
    for c, r in t["rows"].items():
        for mode in table7.MODES:
            m = r[mode]
            L.append(f"| {c} | {mode} | {_state(m)} | {100 * m['payload_held']:.0f} % | "
                     + " | ".join(_fmt(m[k]) for k, _ in table7.METRICS) + " |")
    later = [f"{c} (fell at {r[m]['fell_at']:.2f} s, {m})" for c, r in t["rows"].items()
             for m in table7.MODES
             if r[m]["fell"] and r[m]["fell_at"] > g["duration"] and r[m]["payload_held"] == 1]
    if later:
        L += ["", f"The payload runs last {g['duration']:g} s: a controller that falls later in "
              "the case run still counts as holding the whole grid there: "
              + ", ".join(later) + "."]
    if t["esmc_standing"]:
        L += ["", "Where ESMC wins and where it does not (smaller magnitudes are better, "
              "a larger payload range is better; within 5 % or 1e-9 is a tie; a controller "
              "that fell has no value):", ""]
        for mode in table7.MODES:
            L += _standing(t["esmc_standing"], mode)
    L += ["", "The paper's Table 7, **quoted from other robots** (other plants, riders and "
          "tests; not comparable with the rows above), and its own row:", "",
          "| " + " | ".join(table7.QUOTED_COLUMNS) + " |",
          "|" + "---|" * len(table7.QUOTED_COLUMNS)]
    L += ["| " + " | ".join(row) + " |" for row in table7.QUOTED]
    p = t["paper_proposed"]
    L.append("| Proposed Work (the paper's ESMC) | varying, 200 kg max | SMC + EKF | "
             + " | ".join(_fmt(p[k]) for k in (
                 "initial tilt [rad]", "max deflection [rad]", "steady-state error [rad]",
                 "settling time [s]", "undershoot [rad]")) + " | "
             + " | ".join(f"{_fmt(p[k])} V" for k in (
                 "initial control [V]", "maximum control [V]")) + " |")
    return L
