"""What an exported controller (``sbr-codegen export``) costs and does: code size, state
and stack, ns per step, its closed loop on the project's plant, and on a Cortex-M4F (if
``arm-none-eabi-gcc`` is installed) code size, stack and double-precision calls.
Measured here, now, on export folders already written; returned as data
(``sbr-codegen bench --json`` under ``"export"``; the export's README with ``--measure``).

The harness ``bench/c/esmc_loop.c`` closes the loop of an export on the compiled
``sbr_paper_rk4_step`` of the runtime library (the plant of the simulations); the tests
run it under the sanitizers, and its replays of the recorded measurements time
``sbr_esmc_step``.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sbr_codegen.runtime.build import ensure_built, find_compiler, generated_dir
from sbr_codegen.runtime.manifest import ESTIMATED_NAMES, NU, NX
from sbr_codegen.runtime.scenario import Scenario, defaults_path, load_case
from sbr_codegen.runtime.signals import reference_signal
from sbr_codegen.timing import machine

if TYPE_CHECKING:
    from sbr_codegen.codegen.export import ControllerSettings
    from sbr_codegen.codegen.export_sensors import SensorSettings

HARNESS = Path(__file__).resolve().parent / "c" / "esmc_loop.c"
SOURCES = ("sbr_esmc.c", "sbr_esmc_math.c")
#: the flags of the export's Makefile (what the package is checked with)
STRICT = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wdouble-promotion")
SANITIZE = ("-fsanitize=address,undefined", "-fno-sanitize-recover=all",
            "-fno-omit-frame-pointer")
CORTEX_M4F = ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard")
ARM_CC = "arm-none-eabi-gcc"
#: libm routines in double precision (gcc may merge sin + cos into sincos)
DOUBLE_LIBM = frozenset({"sin", "cos", "tan", "tanh", "sqrt", "fabs", "exp", "log", "fmax",
                         "fmin", "sincos", "pow"})
#: ARM EABI soft-float routines: double arithmetic and float <-> double conversions
_AEABI_DOUBLE = re.compile(r"^__aeabi_(d\w+|f2d|[iu]2d|[lu]l2d)$")


def controller_settings(sc: Scenario, controller: str = "ESMC") -> ControllerSettings:
    """The exported controller's defaults from a scenario: the controller's gains, the
    EKF's P0, Q, R, Ts and the saturation, with the nominal rider of the symbol table
    (the controller never sees the scenario's true rider)."""
    from sbr_codegen.codegen.export import ControllerSettings  # SymPy/CasADi only here

    return ControllerSettings(
        p=tuple(float(v) for v in sc.robot_params()), gains=_flat(sc.gains[controller]),
        P0=_flat(sc.ekf.P0), Q=_flat(sc.ekf.Q), R=_flat(sc.ekf.R), Ts=sc.simulation.Ts,
        saturate=sc.realism.saturation, v_max=sc.realism.v_max,
        origin=f"the nominal rider of derivation/symbols.py; P0, Q, R, Ts, saturation and "
               f"gains.{controller} of {_defaults()} + {sc.name}.toml")


def sensor_settings(sc: Scenario) -> SensorSettings:
    """The exported sensors step's defaults from a scenario reading a set of real sensors:
    the EKF's start (the scenario's x0, the bias states at 0), its P0 and Q with the bias
    states', each channel's variance and an encoder's count (runtime/sensing.py, the
    simulations' own values)."""
    from sbr_codegen.codegen.export_sensors import SensorSettings
    from sbr_codegen.runtime import sensing, sim

    s = sensing.chosen(sc)
    xa0, P0 = sensing.ekf_start(sc, sim.initial_estimate(sc.x0), sc.ekf.P0)
    q = sensing.quantum(sc)
    return SensorSettings(
        name=sc.sensors.sensor_set, biases=sensing.with_biases(sc),
        x0=tuple(float(v) for v in sc.x0), P0=_flat(P0), Q=_flat(sensing.process_noise(sc)),
        r=tuple(float(v) for v in sensing.variances(sc, s)),
        quantum=tuple(q if k == "encoder" else 0.0 for k in s.kinds),
        origin=f"[sensors], [initial] and [ekf] of {_defaults()} + {sc.name}.toml")


def _flat(m: np.ndarray) -> tuple[float, ...]:
    """A matrix column-major as a tuple of floats."""
    return tuple(float(v) for v in np.asarray(m, float).ravel(order="F"))


def _defaults() -> str:
    """defaults.toml's path in the package."""
    package_root = Path(__file__).resolve().parents[2]
    return Path(str(defaults_path())).relative_to(package_root).as_posix()


def _run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    proc = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd[:3])} ... failed:\n{proc.stderr}")
    return proc


def _version(cc: str) -> str:
    return f"{Path(cc).name} {_run([cc, '-dumpfullversion']).stdout.strip()}"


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
    _run([find_compiler(), *flags, f"-I{folder}", f"-I{generated_dir()}", str(HARNESS),
          *(str(folder / s) for s in SOURCES), str(runtime), f"-Wl,-rpath,{runtime.parent}",
          "-lm", "-o", str(exe)])
    return exe


@dataclass(frozen=True)
class LoopRun:
    """A closed loop of the harness; arrays end where the run stopped."""

    state_bytes: int      # sbr_esmc_state_size()
    x: np.ndarray         # (done + 1, NX)
    u: np.ndarray         # (done, NU)
    estimate: np.ndarray  # (done + 1, number of estimates)
    ns_per_step: float | None      # None when not timed
    ns_per_step_ftz: float | None  # subnormals flushed to zero (x86 only)
    ftz_same_u: bool | None        # flushing changed no voltage of the run
    stderr: str


def run_loop(exe: Path, sc: Scenario, timing_reps: int = 0) -> LoopRun:
    """Drive ``exe`` (from :func:`build_harness`) through ``sc``'s run: true rider, x0,
    reference, Ts and substeps of the scenario, no noise and no disturbance."""
    n = sc.n_steps
    head = np.array([n, sc.simulation.substeps, timing_reps], np.int32).tobytes()
    data = np.r_[sc.simulation.Ts, sc.plant_params(), sc.x0, reference_signal(sc, n).ravel()]
    proc = subprocess.run([str(exe)], input=head + data.astype(np.float64).tobytes(),
                          capture_output=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{exe.name} exited with {proc.returncode}:\n"
                           f"{proc.stderr.decode(errors='replace')}")
    out = proc.stdout
    i32, n_est = np.dtype(np.int32).itemsize, len(ESTIMATED_NAMES)
    size, done = (int(v) for v in np.frombuffer(out, np.int32, count=2))  # two int32 first
    vals = np.frombuffer(out[2 * i32:-i32], np.float64)  # one int32 last
    sizes = np.cumsum([(done + 1) * NX, done * NU, (done + 1) * n_est])
    x, u, est, (ns, ns_ftz) = np.split(vals, sizes)
    same = int(np.frombuffer(out[-i32:], np.int32)[0])
    return LoopRun(size, x.reshape(-1, NX), u.reshape(-1, NU), est.reshape(-1, n_est),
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
    """Stack of one sbr_esmc_step: its frame plus the largest frame of the generated
    functions it calls (those of sbr_esmc_math.c), from gcc -fstack-usage; libm excluded."""
    def frames(su: Path) -> dict[str, int]:
        rows = (line.split("\t") for line in su.read_text().splitlines())
        return {where.rsplit(":", 1)[-1]: int(size) for where, size, _ in rows}

    return frames(folder / "sbr_esmc.su")["sbr_esmc_step"] + \
        max(frames(folder / "sbr_esmc_math.su").values())


def host_figures(folder: Path, sc: Scenario, timing_reps: int) -> tuple[dict, LoopRun]:
    """Host figures of one export folder (sizes, state, stack, ns per step, its closed
    loop through ``sc``) and the run itself."""
    objs = compile_objects(folder)
    run = run_loop(build_harness(folder), sc, timing_reps)
    sections = section_bytes(objs)
    figures = {"text_bytes": sections[".text"], "rodata_bytes": sections[".rodata"],
               "state_bytes": run.state_bytes, "stack_bytes": stack_bytes(folder),
               "ns_per_step": run.ns_per_step,
               "ns_per_step_subnormals_flushed": run.ns_per_step_ftz,
               "flushing_subnormals_changes_no_voltage": run.ftz_same_u,
               "upright": len(run.u) == sc.n_steps,
               "final_M_R_error": float(run.estimate[-1, 0] - sc.rider.M_R),
               "final_L_r_error": float(run.estimate[-1, 1] - sc.rider.L_r)}
    return figures, run


def cortex_m4f(folders: dict[str, Path]) -> dict:
    """Cortex-M4F .text, stack and double-precision call sites of each export, or nulls
    with the reason when the cross compiler is absent."""
    if shutil.which(ARM_CC) is None:
        reason = f"{ARM_CC} not found (Debian: apt-get install gcc-arm-none-eabi)"
        return {"text_bytes": None, "double_precision_calls": None, "stack_bytes": None,
                "reason": reason}
    text, calls, stack = {}, {}, {}
    for precision, folder in folders.items():
        arm = folder / "arm"
        arm.mkdir(exist_ok=True)
        for src in folder.glob("*.[ch]"):
            shutil.copy(src, arm / src.name)
        objs = compile_objects(arm, (*CORTEX_M4F, *STRICT), cc=ARM_CC)
        text[precision] = section_bytes(objs, "arm-none-eabi-size")[".text"]
        calls[precision] = double_precision_calls(objs, "arm-none-eabi-readelf")
        stack[precision] = stack_bytes(arm)
    return {"text_bytes": text, "double_precision_calls": calls, "stack_bytes": stack,
            "reason": None, "compiler": _version(ARM_CC),
            "flags": " ".join((*CORTEX_M4F, *STRICT))}


def measure(folders: dict[str, Path], quick: bool = False) -> dict:
    """Every figure of the exports in ``folders`` (precision -> folder), on case 1's run
    (true rider 200 kg, 3 m; 60 s, or 5 s when ``quick``); ns per step from replays of
    its measurements (best of 3, or 1)."""
    sc = load_case(1)
    sc = sc.with_changes(duration=5.0) if quick else sc
    reps = 1 if quick else 3
    results = {p: host_figures(f, sc, reps) for p, f in folders.items()}
    out = {"host": {p: r[0] for p, r in results.items()}, "cortex_m4f": cortex_m4f(folders),
           "host_compiler": _version(find_compiler()), "host_flags": " ".join(STRICT),
           "machine": machine(),
           "run": f"case 1, {sc.simulation.duration:g} s; ns per step: best of {reps} "
                  "replays"}
    if {"double", "float"} <= set(results):
        x_d, x_f = results["double"][1].x, results["float"][1].x
        n = min(len(x_d), len(x_f))
        out["max_abs_theta_p_float_minus_double"] = float(np.abs(x_f[:n, 0] - x_d[:n, 0]).max())
    return out


def export_folder(folder: Path, sc: Scenario, precision: str, model: str = "paper",
                  measured: str | None = None) -> None:
    """Export ``sc``'s ESMC controller (:func:`controller_settings`) into ``folder``, as
    `sbr-codegen export` does (SymPy and CasADi are loaded here, on first use)."""
    from sbr_codegen.codegen import export

    export.write_folder(folder, export.render(controller_settings(sc), precision, model,
                                              measured=measured))


def run_export_bench(quick: bool = False) -> dict:
    """The ``"export"`` entry of ``sbr-codegen bench --json``: case 1's controller exported
    in every precision (one after the other: CasADi objects are built in one thread), then
    measured."""
    from sbr_codegen.codegen.export import PRECISIONS

    with tempfile.TemporaryDirectory() as tmp:
        folders = {p: Path(tmp) / p for p in PRECISIONS}
        for p, f in folders.items():
            export_folder(f, load_case(1), p)
        return measure(folders, quick)
