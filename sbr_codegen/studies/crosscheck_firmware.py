"""Part 4 of `sbr-codegen crosscheck`: the exported C controller (`sbr-codegen export`,
double) in the loop with the MuJoCo twin at Ts, beside the compiled ESMC on the same plant.

The caller writes the export folder (the CLI uses :mod:`sbr_codegen.codegen.export` as a
library); this module compiles its two sources into a shared library and closes the loop
period by period: y = MuJoCo's measurement, u = ``sbr_esmc_step(y, ref)``, MuJoCo advances
one Ts with u held (the export's own defaults: case 1's gains, the nominal rider, P0, Q, R).
"""

from __future__ import annotations

import ctypes
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sbr_codegen.runtime import sim
from sbr_codegen.runtime.build import find_compiler
from sbr_codegen.runtime.plants import mujoco as mj
from sbr_codegen.runtime.scenario import Scenario
from sbr_codegen.runtime.signals import reference_signal

SOURCES = ("sbr_esmc.c", "sbr_esmc_math.c")


@dataclass(frozen=True)
class Firmware:
    """The exported controller on MuJoCo beside the compiled ESMC on MuJoCo."""

    case: int
    duration: float
    fell_at: float | None           # the firmware loop
    compiled_fell_at: float | None  # the compiled ESMC
    estimate_final: tuple[float, float]
    compiled_estimate_final: tuple[float, float]
    max_abs_theta_p_difference: float  # rad, over the common span
    max_abs_v_theta_difference: float  # V
    t: np.ndarray
    theta_p: np.ndarray
    compiled_theta_p: np.ndarray


def _library(folder: Path) -> ctypes.CDLL:
    lib = folder / "libsbr_esmc_loop.so"
    proc = subprocess.run([find_compiler(), "-std=c99", "-O2", "-fPIC", "-shared", "-o",
                           str(lib), *(str(folder / s) for s in SOURCES), "-lm"],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling the exported controller failed:\n{proc.stderr}")
    c = ctypes.CDLL(str(lib))
    c.sbr_esmc_state_size.restype = ctypes.c_size_t
    c.sbr_esmc_step.restype = ctypes.c_int
    return c


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def firmware(folder: Path, sc: Scenario, case: int = 1) -> Firmware:
    """Run the double export in ``folder`` against MuJoCo through ``sc`` (its true rider,
    x0, reference, Ts; no noise, no disturbance), and the compiled ESMC the same way."""
    sc = sc.with_changes(model="mujoco")
    lib = _library(folder)
    state = ctypes.create_string_buffer(lib.sbr_esmc_state_size())
    lib.sbr_esmc_init_default(state)
    n, Ts = sc.n_steps, sc.simulation.Ts
    ref = np.ascontiguousarray(reference_signal(sc, n))
    plant = mj.plant(sc, sc.plant_params())
    y, u, est = plant.reset(sc.x0), np.zeros(2), np.zeros(2)
    theta, volts, fell_at, zero_d = [y[0]], [], None, np.zeros(3)
    for k in range(n):
        if lib.sbr_esmc_step(state, _ptr(y), _ptr(ref[k]), _ptr(u)):
            fell_at = (k + 1) * Ts
            break
        y, bad = plant.step(u, zero_d, Ts)
        if bad or not np.isfinite(y).all() or abs(y[0]) >= np.pi / 2:
            fell_at = (k + 1) * Ts
            break
        theta.append(y[0])
        volts.append(u[0])
    lib.sbr_esmc_estimate(state, _ptr(est))
    run = sim.simulate(sc, "ESMC")
    m = min(len(theta), len(run.x))
    k = min(len(volts), len(run.u))
    return Firmware(case, sc.simulation.duration, fell_at, run.fell_at,
                    (float(est[0]), float(est[1])),
                    (float(run.estimate[-1, 0]), float(run.estimate[-1, 1])),
                    float(np.abs(np.array(theta[:m]) - run.x[:m, 0]).max()),
                    float(np.abs(np.array(volts[:k]) - run.u[:k, 0]).max()) if k else 0.0,
                    np.arange(m) * Ts, np.array(theta[:m]), run.x[:m, 0])
