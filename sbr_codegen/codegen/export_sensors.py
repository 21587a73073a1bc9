"""`sbr-codegen export --sensors NAME`: the controller step on a robot's sensors, added to
the exported package (:mod:`sbr_codegen.codegen.export`).

With a sensor set other than the paper's full state (``derivation/sensors/<NAME>.py``) the
package also holds ``sbr_esmc_sensors.h`` / ``sbr_esmc_sensors.c`` (from templates) and,
in ``sbr_esmc_math.c``, the set's generated ``measure``, EKF update (channel by channel,
a non-finite reading skipped) and, with bias states, the longer prediction: the same
CasADi Functions as ``generated/``. The step takes the raw sensor vector (gyros in rad/s,
the accelerometer in m/s^2, encoders in counts since init) in the layout the header
documents channel by channel, and returns ``SBR_ESMC_SKIPPED`` when it skipped a channel,
its voltages finite. The settings (:class:`SensorSettings`) come from a scenario's
``[sensors]`` (:func:`sbr_codegen.bench.firmware.sensor_settings`).
"""

from __future__ import annotations

import hashlib
import textwrap
from dataclasses import dataclass

from sbr_codegen.codegen import cprint
from sbr_codegen.derivation import sensors as Se
from sbr_codegen.derivation import symbols as S

#: The files the sensors step adds to the package.
FILES = ("sbr_esmc_sensors.h", "sbr_esmc_sensors.c")
#: The unit each kind of channel is delivered in (an encoder: counts, not its h's rad).
RAW_UNIT = {"gyro": "rad/s", "accelerometer": "m/s^2", "encoder": "count"}


class SensorExportError(ValueError):
    """A sensor set the export cannot carry: one line naming it."""


@dataclass(frozen=True)
class SensorSettings:
    """The sensors step's defaults besides the controller's (matrices column-major)."""

    name: str                   # the sensor set
    biases: bool                # the EKF estimates the set's bias states
    x0: tuple[float, ...]       # NX: the state at init
    P0: tuple[float, ...]       # nxa x nxa
    Q: tuple[float, ...]        # nxa x nxa
    r: tuple[float, ...]        # m: each channel's variance in h's unit
    quantum: tuple[float, ...]  # m: an encoder's rad per count, else 0
    origin: str                 # where the values come from

    def sha256(self) -> str:
        values = (self.name, self.biases, self.x0, self.P0, self.Q, self.r, self.quantum)
        return hashlib.sha256(repr(values).encode()).hexdigest()


def sensor_set(name: str) -> Se.SensorSet:
    """The set ``name`` of ``derivation/sensors/``, one the step can read.

    Parameters
    ----------
    name : str
        A sensor set other than the full state.

    Returns
    -------
    SensorSet
        The set (:class:`SensorExportError` for the full state or an unknown name).
    """
    sets = Se.sets()
    if name not in sets or sets[name].is_full_state:
        sensed = [n for n, s in sets.items() if not s.is_full_state]
        raise SensorExportError(f"--sensors {name!r} is not allowed; expected one of "
                                f"{', '.join(sensed)} (the full state is the default step)")
    return sets[name]


def step_functions(st: SensorSettings) -> tuple[str, ...]:
    """The generated functions the sensors step calls, by short name (measure, update,
    predict)."""
    suffix = "_bias" if st.biases else ""
    return (f"measure_{st.name}", f"ekf_update_{st.name}{suffix}",
            f"ekf_predict_{st.name}_bias" if st.biases else "ekf_predict")


def _channel_rows(sset: Se.SensorSet) -> list[tuple[str, str, str, str]]:
    return [(f"raw[{i}]", c.name, RAW_UNIT[c.kind], c.meaning)
            for i, c in enumerate(sset.channels)]


def substitutions(st: SensorSettings, controller, prec: cprint.Precision,
                  values) -> dict[str, str]:
    """The templates' values for the sensors step.

    Parameters
    ----------
    st : SensorSettings
        Its defaults.
    controller : ControllerSettings
        The controller's (p, gains, Ts, the saturation).
    prec : Precision
        The real type's printer.
    values : callable
        ``values(prec, tuple, per_line)``: the C initialiser of a tuple of reals.

    Returns
    -------
    dict of str to str
        For ``sbr_esmc_sensors.h.in`` and ``.c.in`` (besides the package's own).
    """
    sset = sensor_set(st.name)
    m, nb = len(sset.channels), len(sset.biases) if st.biases else 0
    nxa = len(S.STATE) + len(S.ESTIMATED) + nb
    rows = _channel_rows(sset)
    widths = [max(len(r[k]) for r in rows) for k in range(3)]
    table = "\n".join(" *   " + "  ".join(v.ljust(w) for v, w in zip(r[:3], widths,
                                                                       strict=True))
                      + "  " + r[3] for r in rows)
    measure, update, predict = step_functions(st)
    biases = [b.symbol.name for b in sset.biases][:nb]
    fields = [(".p", values(prec, controller.p, 7)), (".gains", values(prec, controller.gains, 8)),
              (".x0", values(prec, st.x0, 6)), (".P0", values(prec, st.P0, 8)),
              (".Q", values(prec, st.Q, 8)), (".r", values(prec, st.r, 6)),
              (".quantum", values(prec, st.quantum, 6)), (".Ts", prec.literal(controller.Ts)),
              (".saturate", str(int(controller.saturate))),
              (".v_max", prec.literal(controller.v_max))]
    # the opaque state: xa, P, u_prev, zero, skipped, p, gains, Q, r, quantum, Ts, saturate,
    # v_max (sbr_esmc_sensors.c.in's esmc_sensors_state)
    reals = (nxa + nxa * nxa + 2 + 2 * m + len(S.PARAMS) + len(S.GAINS) + nxa * nxa + 2 * m
             + 3)
    return {
        "sensor_set": st.name, "m": str(m), "nxa_s": str(nxa),
        "bias_clause": f" and the bias states ({', '.join(biases)})" if nb else "",
        "bias_names": "".join(f", {b}" for b in biases),
        "channel_defines": "\n".join(f"#define SBR_ESMC_Z_{c.name} {i}"
                                     for i, c in enumerate(sset.channels)),
        "channel_table": table, "measure_fn": f"sbr_esmc_{measure}",
        "update_fn": f"sbr_esmc_{update}", "predict_fn": f"sbr_esmc_{predict}",
        "state_reals_s": str(reals),
        "c_sensor_origin": "\n".join(" * " + line for line in textwrap.wrap(st.origin, 86)),
        "default_sensors_config": ",\n".join(f"    {k} = {v}" for k, v in fields),
    }


def makefile(text: str) -> str:
    """The package's Makefile with the sensors step's object and header."""
    return text.replace("OBJS      := sbr_esmc.o sbr_esmc_math.o",
                        "OBJS      := sbr_esmc.o sbr_esmc_math.o sbr_esmc_sensors.o").replace(
        "%.o: %.c sbr_esmc.h sbr_esmc_math.h",
        "%.o: %.c sbr_esmc.h sbr_esmc_math.h sbr_esmc_sensors.h")


def md_section(st: SensorSettings) -> str:
    """The README's section on the sensors step: the raw vector channel by channel."""
    sset = sensor_set(st.name)
    rows = ["| array | name | unit | meaning |", "|---|---|---|---|"]
    rows += [f"| `{a}` | `{n}` | {u} | {mean} |" for a, n, u, mean in _channel_rows(sset)]
    measure, update, predict = step_functions(st)
    return "\n".join([
        f"## The step on the robot's sensors (`{st.name}`)", "",
        "`sbr_esmc_sensors.h` / `sbr_esmc_sensors.c`: the same controller with the EKF "
        "reading the robot's sensors instead of the state (the SMC law then acts on the "
        "EKF's estimate of the six states), in the order of the project's simulation with "
        f"this set: the readings in h's units, `sbr_esmc_{update}` (channel by channel, a "
        f"non-finite reading skipped), the SMC law, `sbr_esmc_{predict}`. "
        f"`sbr_esmc_{measure}` gives the encoders' angle at init. "
        "`sbr_esmc_sensors_step` returns `SBR_ESMC_SKIPPED` when it skipped a channel "
        "(the voltages are finite, the EKF went on without it).", "",
        "The raw vector, one reading per period:", "", *rows, "",
        f"Defaults (`sbr_esmc_sensors_init_default`) from {st.origin}.", ""])
