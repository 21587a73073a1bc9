"""The "Timing and code size" section of an export's README (``sbr-codegen export
--measure``), from :func:`sbr_codegen.bench.firmware.measure`'s figures."""

from __future__ import annotations

from collections.abc import Iterable


def _number(v: float | None, fmt: str = ".0f") -> str:
    return "n/a" if v is None else format(v, fmt)


def timing_section(fig: dict) -> str:
    """Markdown: where and how it was measured, then one row per figure, one column per
    exported precision."""
    precisions = list(fig["host"])
    rows = ["| figure | " + " | ".join(precisions) + " |", "|---|" + "---|" * len(precisions)]

    def row(label: str, values: Iterable[str]) -> None:
        rows.append(f"| {label} | " + " | ".join(values) + " |")

    def host(key: str, fmt: str = ".0f") -> list[str]:
        return [_number(fig["host"][p][key], fmt) for p in precisions]

    def flag(key: str) -> list[str]:
        return ["n/a" if fig["host"][p][key] is None else str(fig["host"][p][key]).lower()
                for p in precisions]

    row("ns per `sbr_esmc_step` (host)", host("ns_per_step"))
    row("ns per step, subnormals flushed to zero (x86 FTZ/DAZ)",
        host("ns_per_step_subnormals_flushed"))
    row("flushing subnormals changes no voltage of the run",
        flag("flushing_subnormals_changes_no_voltage"))
    row("`.text` bytes, host", host("text_bytes", "d"))
    row("`.rodata` bytes, host", host("rodata_bytes", "d"))
    row("state bytes", host("state_bytes", "d"))
    row("stack bytes of one step (gcc `-fstack-usage`, libm excluded)",
        host("stack_bytes", "d"))
    row("closed loop: upright", flag("upright"))
    row("closed loop: final M_R estimate - true [kg]", host("final_M_R_error", ".3g"))
    row("closed loop: final L_r estimate - true [m]", host("final_L_r_error", ".3g"))
    arm = fig["cortex_m4f"]
    if arm["reason"] is None:
        for label, key in (("`.text` bytes", "text_bytes"),
                           ("double-precision call sites", "double_precision_calls"),
                           ("stack bytes of one step", "stack_bytes")):
            row(f"{label}, Cortex-M4F", [str(arm[key][p]) for p in precisions])
        cross = f"Cortex-M4F: {arm['compiler']}, {arm['flags']}."
    else:
        cross = f"Cortex-M4F not measured: {arm['reason']}."
    return "\n".join([
        f"Measured at export time on {fig['machine']} ({fig['host_compiler']}, "
        f"{fig['host_flags']}); {fig['run']}, on the project's plant (true rider "
        f"200 kg, 3 m). {cross}", "", *rows])
