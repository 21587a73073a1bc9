"""The "With the robot's sensors" section of report.md (`reproduce --sensors NAME`): which of
the paper's claims survive when the EKF reads a sensor set instead of the exact state, and
its rider estimate beside the full state's (:mod:`sbr_codegen.studies.sensors`)."""

from __future__ import annotations

from sbr_codegen.studies.claims import PAIR
from sbr_codegen.studies.reproduce.cases import CaseResult
from sbr_codegen.studies.sensors import survival


def _v(v) -> str:
    if v is None:
        return "—"
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def _state(r: CaseResult, c: str) -> str:
    return f"fell at {r.metrics[c]['fell_at']:.2f} s" if r.fell(c) else "upright"


def section(sensed: dict | None, full: dict[int, CaseResult]) -> list[str]:
    """The section's lines (none without ``--sensors``).

    Parameters
    ----------
    sensed : dict or None
        :func:`sbr_codegen.studies.sensors.rerun`'s result.
    full : dict of int to CaseResult
        The full-state cases.

    Returns
    -------
    list of str
        Markdown lines.
    """
    if not sensed:
        return []
    s, cases = sensed["settings"]["sensors"], sensed["cases"]
    surv = survival(full, cases)
    c = surv["counts"]
    act = sensed["settings"]["actuators"]
    L = ["", f"## With the robot's sensors (`{sensed['sensor_set']}`)", "",
         f"The same cases, ESMC and SMC, with the EKF reading `{sensed['sensor_set']}` and the "
         "controllers acting on its estimate: gyro noise "
         f"{s['gyro_noise_density']:.3g} rad/s/√Hz, accelerometer noise "
         f"{s['accel_noise_density']:.3g} m/s²/√Hz, gyro bias std {s['gyro_bias_std']:.3g} "
         f"rad/s (walk {s['gyro_bias_walk']:.3g} rad/s/√s; bias states "
         f"{'on' if s['bias_states'] else 'off'}), {s['counts_per_rev']} counts per wheel "
         f"revolution, delay {s['delay']} sample(s); motor dead zone {act['deadband']:g} V, "
         f"dry friction {act['coulomb_torque']:g} N m.", "",
         f"Of the {c['kept'] + c['lost']} claims reproduced with the full state, "
         f"**{c['kept']} survive** the sensors and {c['lost']} do not; {c['gained']} more "
         f"are reproduced with the sensors only, {c['neither']} with neither.", "",
         "| case | ESMC / SMC (full state) | ESMC / SMC (sensors) | kept | lost | gained |",
         "|---|---|---|---|---|---|"]
    for n, res in full.items():
        fates = surv["cases"][n]
        lost = ", ".join(k for k, f in fates.items() if f == "lost") or "—"
        gained = ", ".join(k for k, f in fates.items() if f == "gained") or "—"
        kept = sum(f == "kept" for f in fates.values())
        L.append(f"| {n} | {' / '.join(_state(res, c) for c in PAIR)} | "
                 f"{' / '.join(_state(cases[n], c) for c in PAIR)} | {kept} | {lost} | "
                 f"{gained} |")
    L += ["", "The EKF's rider estimate (ESMC's run), full state → sensors:", "",
          "| case | quantity | fraction at 0.5 s | within 1 % after [s] | final error |",
          "|---|---|---|---|---|"]
    for n, by in surv["ekf"].items():
        for q, figs in by.items():
            cells = [f"{_v(a)} → {_v(b)}" for a, b in
                     (figs[f] for f in ("fraction_at_0.5s", "time_within_1pct", "final_error"))]
            L.append(f"| {n} | {q} | " + " | ".join(cells) + " |")
    return L
