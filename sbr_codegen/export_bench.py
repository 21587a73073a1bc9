"""What the exported controller costs: code size, state and stack, ns per step, and on a
Cortex-M4F (if ``arm-none-eabi-gcc`` is installed) its code size and double-precision
calls. Measured here, now; returned as data (``sbr-codegen bench --json`` under
``"export"``, the export's README with ``--measure``).

The closed loop of ``benchmarks/c/esmc_loop.c`` drives an export on the project's plant
(the compiled ``sbr_paper_rk4_step`` of the runtime library): the tests run it under
the sanitizers, and its replay of the recorded measurements times ``sbr_esmc_step``.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sbr_codegen.codegen import export as E
from sbr_codegen.codegen.build import ROOT, ensure_built, find_compiler
from sbr_codegen.scenario import Scenario, load_case

HARNESS = ROOT / "benchmarks" / "c" / "esmc_loop.c"
SOURCES = ("sbr_esmc.c", "sbr_esmc_math.c")
#: the export's Makefile flags (what the package is checked with)
STRICT = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wdouble-promotion")
SANITIZE = ("-fsanitize=address,undefined", "-fno-sanitize-recover=all",
            "-fno-omit-frame-pointer")
CORTEX_M4F = ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard")
ARM_CC = "arm-none-eabi-gcc"
#: libm routines in double precision (gcc may merge sin + cos into sincos)
DOUBLE_LIBM = frozenset({"sin", "cos", "tan", "tanh", "sqrt", "fabs", "exp", "log", "fmax",
                         "fmin", "sincos", "pow"})
#: ARM EABI soft-float routines: double arithmetic and float <-> double conversions
_AEABI_DOUBLE = re.compile(r"^__aeabi_(d\w+|f2d|[iu]2d|[lu]l2d|ul2d)$")


def _run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    proc = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd[:3])} ... failed:\n{proc.stderr}")
    return proc


def compile_objects(folder: Path, flags: tuple[str, ...] = STRICT, cc: str | None = None,
                    ) -> list[Path]:
    """Compile the export's two sources into objects (plus gcc's .su stack reports)."""
    objs = []
    for src in SOURCES:
        obj = folder / src.replace(".c", ".o")
        _run([cc or find_compiler(), *flags, "-fstack-usage", "-c", str(folder / src),
              "-o", str(obj)])
        objs.append(obj)
    return objs


def build_harness(folder: Path, flags: tuple[str, ...] = STRICT) -> Path:
    """The closed-loop harness over the export and the runtime library's plant."""
    exe, runtime = folder / "esmc_loop", ensure_built()
    _run([find_compiler(), *flags, f"-I{folder}", str(HARNESS),
          *(str(folder / s) for s in SOURCES), str(runtime), f"-Wl,-rpath,{runtime.parent}",
          "-lm", "-o", str(exe)])
    return exe


@dataclass(frozen=True)
class LoopRun:
    """A closed loop of the harness; arrays end where the run stopped."""

    x: np.ndarray         # (done + 1, 6)
    u: np.ndarray         # (done, 2)
    estimate: np.ndarray  # (done + 1, 2)
    ns_per_step: float | None      # None when not timed
    ns_per_step_ftz: float | None  # subnormals flushed to zero (x86 only)
    ftz_same_u: bool | None        # flushing changed no voltage of the run
    stderr: str


def run_loop(exe: Path, sc: Scenario, timing_reps: int = 0) -> LoopRun:
    """Drive ``exe`` (from :func:`build_harness`) through ``sc``'s run: true rider, x0,
    reference, Ts and substeps of the scenario, no noise and no disturbance."""
    from sbr_codegen import sim
    from sbr_codegen.signals import reference_signal

    n = sc.n_steps
    head = np.array([n, sc.sim["substeps"], timing_reps], np.int32).tobytes()
    data = np.r_[sc.sim["Ts"], sim.p_true(sc), sc.x0, reference_signal(sc, n).ravel()]
    proc = subprocess.run([str(exe)], input=head + data.astype(np.float64).tobytes(),
                          capture_output=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{exe.name} exited with {proc.returncode}:\n"
                           f"{proc.stderr.decode(errors='replace')}")
    out = proc.stdout
    done = int(np.frombuffer(out[:4], np.int32)[0])
    vals = np.frombuffer(out[4:-4], np.float64)
    sizes = np.cumsum([(done + 1) * 6, done * 2, (done + 1) * 2])
    x, u, est, (ns, ns_ftz) = np.split(vals, sizes)
    same = int(np.frombuffer(out[-4:], np.int32)[0])
    return LoopRun(x.reshape(-1, 6), u.reshape(-1, 2), est.reshape(-1, 2),
                   None if ns < 0 else float(ns), None if ns_ftz < 0 else float(ns_ftz),
                   None if same < 0 else bool(same), proc.stderr.decode(errors="replace"))


def section_bytes(objs: list[Path], size_tool: str = "size") -> dict[str, int]:
    """.text and .rodata bytes summed over ``objs`` (``size -A``)."""
    out = {".text": 0, ".rodata": 0}
    for obj in objs:
        for line in _run([size_tool, "-A", str(obj)]).stdout.splitlines():
            parts = line.split()
            if len(parts) >= 2 and parts[1].isdigit():
                for sec in out:
                    if parts[0] == sec or parts[0].startswith(sec + "."):
                        out[sec] += int(parts[1])
    return out


def undefined_symbols(obj: Path, nm_tool: str = "nm") -> set[str]:
    return {line.split()[-1] for line in _run([nm_tool, "-u", str(obj)]).stdout.splitlines()
            if line.strip()}


def double_precision_calls(objs: list[Path], readelf: str = "readelf") -> int:
    """Call sites (relocations) of double-precision libm or soft-float routines."""
    count = 0
    for obj in objs:
        for line in _run([readelf, "-rW", str(obj)]).stdout.splitlines():
            parts = line.split()
            if len(parts) >= 5 and parts[2].endswith(("CALL", "JUMP24", "PLT32", "PC32")):
                name = parts[4].split("@")[0]
                count += name in DOUBLE_LIBM or bool(_AEABI_DOUBLE.match(name))
    return count


def stack_bytes(folder: Path) -> int:
    """Stack of one sbr_esmc_step: its frame plus the largest generated function's
    (gcc -fstack-usage; libm not counted)."""
    frames = {}
    for su in folder.glob("*.su"):
        for line in su.read_text().splitlines():
            where, size, _ = line.split("\t")
            frames[where.rsplit(":", 1)[-1]] = int(size)
    callees = [frames[f"sbr_esmc_{name}"] for name in E.STEP_FUNCTIONS]
    return frames["sbr_esmc_step"] + max(callees)


def _export_to(folder: Path, settings: E.ControllerSettings, precision: str,
               model: str) -> Path:
    out = folder / precision
    E.write_folder(out, E.render(settings, precision, model))
    return out


def measure_precision(folder: Path, precision: str, sc: Scenario, timing_reps: int,
                      ) -> tuple[dict, LoopRun]:
    """Host figures of one export folder (sizes, state, stack, ns per step) and its
    closed loop through ``sc``."""
    objs = compile_objects(folder)
    run = run_loop(build_harness(folder), sc, timing_reps)
    sections = section_bytes(objs)
    figures = {"text_bytes": sections[".text"], "rodata_bytes": sections[".rodata"],
               "state_bytes": E.state_bytes(precision), "stack_bytes": stack_bytes(folder),
               "ns_per_step": run.ns_per_step,
               "ns_per_step_subnormals_flushed": run.ns_per_step_ftz,
               "flushing_subnormals_changes_no_voltage": run.ftz_same_u,
               "upright": len(run.u) == sc.n_steps,
               "final_M_R_error": float(run.estimate[-1, 0] - sc.M_R),
               "final_L_r_error": float(run.estimate[-1, 1] - sc.L_r)}
    return figures, run


def cortex_m4f(folders: dict[str, Path]) -> dict:
    """Cortex-M4F .text of each precision and the double-precision calls of each, or
    nulls with the reason when the cross compiler is absent."""
    if shutil.which(ARM_CC) is None:
        reason = f"{ARM_CC} not found (Debian: apt-get install gcc-arm-none-eabi)"
        return {"text_bytes": None, "double_precision_calls": None, "stack_bytes": None,
                "reason": reason}
    text, calls, stack = {}, {}, {}
    for precision, folder in folders.items():
        arm = folder / "arm"
        arm.mkdir(exist_ok=True)
        for src in SOURCES:
            shutil.copy(folder / src, arm / src)
        for hdr in folder.glob("*.h"):
            shutil.copy(hdr, arm / hdr.name)
        objs = compile_objects(arm, (*CORTEX_M4F, *STRICT), cc=ARM_CC)
        text[precision] = section_bytes(objs, "arm-none-eabi-size")[".text"]
        calls[precision] = double_precision_calls(objs, "arm-none-eabi-readelf")
        stack[precision] = stack_bytes(arm)
    return {"text_bytes": text, "double_precision_calls": calls, "stack_bytes": stack,
            "reason": None, "compiler": _version(ARM_CC),
            "flags": " ".join((*CORTEX_M4F, *STRICT))}


def _version(cc: str) -> str:
    return f"{Path(cc).name} {_run([cc, '-dumpfullversion']).stdout.strip()}"


def measure(settings: E.ControllerSettings, precisions: tuple[str, ...] = E.PRECISIONS,
            model: str = "paper", quick: bool = False) -> dict:
    """Every figure of the export in each precision, on case 1's run (true rider 200 kg,
    3 m; 60 s, or 5 s when ``quick``); ns per step from replays of its measurements."""
    from sbr_codegen.bench import _machine

    sc = load_case(1)
    sc = sc.with_changes(duration=5.0) if quick else sc
    reps = 1 if quick else 3
    with tempfile.TemporaryDirectory() as tmp:
        folders = {p: _export_to(Path(tmp), settings, p, model) for p in precisions}
        results = {p: measure_precision(f, p, sc, reps) for p, f in folders.items()}
        arm = cortex_m4f(folders)
    out = {"host": {p: r[0] for p, r in results.items()}, "cortex_m4f": arm,
           "host_compiler": _version(find_compiler()), "host_flags": " ".join(STRICT),
           "machine": _machine(),
           "run": f"case 1, {sc.sim['duration']:g} s; ns per step: best of {reps} replays"}
    if set(results) == {"double", "float"}:
        x_d, x_f = results["double"][1].x, results["float"][1].x
        n = min(len(x_d), len(x_f))
        out["max_abs_theta_p_float_minus_double"] = float(np.abs(x_f[:n, 0] - x_d[:n, 0]).max())
    return out


def run_export_bench(quick: bool = False) -> dict:
    """The ``"export"`` entry of ``sbr-codegen bench --json``: both precisions, case 1."""
    return measure(E.ControllerSettings.from_scenario(load_case(1)), quick=quick)


def markdown(fig: dict) -> str:
    """The README's "Timing and code size" section from :func:`measure`'s figures."""
    rows = ["| figure | " + " | ".join(fig["host"]) + " |", "|---|" + "---|" * len(fig["host"])]

    def row(label: str, values) -> None:
        rows.append(f"| {label} | " + " | ".join(values) + " |")

    host = fig["host"].values()
    row("ns per `sbr_esmc_step` (host)", (f"{h['ns_per_step']:.0f}" for h in host))
    row("ns per step, subnormals flushed to zero (x86 FTZ/DAZ)",
        ("n/a" if h["ns_per_step_subnormals_flushed"] is None
         else f"{h['ns_per_step_subnormals_flushed']:.0f}" for h in host))
    row("flushing subnormals changes no voltage of the run",
        (str(h["flushing_subnormals_changes_no_voltage"]).lower() for h in host))
    row("`.text` bytes, host", (str(h["text_bytes"]) for h in host))
    row("`.rodata` bytes, host", (str(h["rodata_bytes"]) for h in host))
    row("state bytes", (str(h["state_bytes"]) for h in host))
    row("stack bytes of one step (gcc `-fstack-usage`, libm excluded)",
        (str(h["stack_bytes"]) for h in host))
    row("closed loop: upright", (str(h["upright"]).lower() for h in host))
    row("closed loop: final M_R estimate - true [kg]",
        (f"{h['final_M_R_error']:.3g}" for h in host))
    row("closed loop: final L_r estimate - true [m]",
        (f"{h['final_L_r_error']:.3g}" for h in host))
    arm = fig["cortex_m4f"]
    if arm["reason"] is None:
        row("`.text` bytes, Cortex-M4F", (str(arm["text_bytes"][p]) for p in fig["host"]))
        row("double-precision call sites, Cortex-M4F",
            (str(arm["double_precision_calls"][p]) for p in fig["host"]))
        row("stack bytes of one step, Cortex-M4F",
            (str(arm["stack_bytes"][p]) for p in fig["host"]))
        cross = f"Cortex-M4F: {arm['compiler']}, {arm['flags']}."
    else:
        cross = f"Cortex-M4F not measured: {arm['reason']}."
    return "\n".join([
        f"Measured at export time on {fig['machine']} ({fig['host_compiler']}, "
        f"{fig['host_flags']}); {fig['run']} on the project's plant (true rider "
        f"200 kg, 3 m). {cross}", "", *rows])
