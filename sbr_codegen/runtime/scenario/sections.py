"""The sections of a scenario file, one frozen dataclass each, and the rule of every key.

Each field carries its validation :class:`~sbr_codegen.runtime.scenario.rules.Rule`, so the
schema (known keys, types, allowed values) is read off the dataclasses (:func:`rules`).
Keys are unique across the settable sections (:data:`KEY_SECTION`), so a setting can be
changed by its name alone. Two sections are not settings: ``[case]`` names the case, and
``[paper]`` (what the article reports for it) is passed through as data the studies read
(:data:`PASSTHROUGH`: each entry a number, a flag or one line of text; the studies' own
model of the paper's claims validates the keys).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from sbr_codegen.runtime.controllers import REGISTRY
from sbr_codegen.runtime.manifest import (
    ESTIMATED_NAMES,
    INPUT_NAMES,
    PARAM_NAMES,
    PARAM_SIGNS,
    PARAM_UNITS,
    STATE_NAMES,
)
from sbr_codegen.runtime.plants import REGISTRY as PLANTS
from sbr_codegen.runtime.scenario.rules import (
    C_INT_MAX,
    TEXT,
    Rule,
    ScenarioError,
    anything,
    c_int,
    key,
    nonnegative,
    positive,
    validate,
)
from sbr_codegen.runtime.sensors import REGISTRY as SENSOR_SETS
from sbr_codegen.runtime.textfile import name

N_XA = len(STATE_NAMES) + 2  # the EKF's state: x + (M_R, L_r)


@dataclass(frozen=True)
class Case:
    """[case]: which case this is (the paper's are 1-7) and its title."""

    number: int | None = key("integer", "an integer >= 1", lambda v: v >= 1, optional=True)
    title: str | None = key("text", TEXT, optional=True)


#: The robot's constants: every row of derivation/symbols.py's table but the rider's.
ROBOT_NAMES = tuple(n for n in PARAM_NAMES if n not in ESTIMATED_NAMES)
#: A constant's sign in the manifest -> its check and how the refusal says it.
_SIGNS = {"positive": (positive, "> 0"), "nonnegative": (nonnegative, ">= 0"),
          "real": (anything, "of either sign")}
Robot = dataclasses.make_dataclass(
    "Robot", [(n, float | None, key("number", f"a value {_SIGNS[sign][1]} ({unit})",
                                    _SIGNS[sign][0], optional=True))
              for n, sign, unit in zip(PARAM_NAMES, PARAM_SIGNS, PARAM_UNITS, strict=True)
              if n in ROBOT_NAMES],
    frozen=True, namespace={"__module__": __name__, "__doc__": (
        "[robot]: the robot's constants (every row of derivation/symbols.py's table but the "
        "rider's M_R and L_r), each optional: unset, the table's nominal value. The "
        "controllers and the EKF know the robot (only the rider is unknown to them); the keys "
        "and their units come from generated/manifest.json, so a constant added to the table "
        "is a key here.")})


@dataclass(frozen=True)
class Rider:
    """[rider]: the true rider (the controllers never see it)."""

    M_R: float = key("number", "a mass >= 0 kg", nonnegative)
    L_r: float = key("number", "a height >= 0 m", nonnegative)


@dataclass(frozen=True)
class Simulation:
    """[simulation]: time grid, integrators (plant, EKF prediction), plant, the settling
    band of the metrics and the controllers to run."""

    Ts: float = key("number", "a sampling time > 0 s", positive)
    substeps: int = key("integer", f"an integer >= 1 (at most {C_INT_MAX})", c_int)
    ekf_substeps: int = key("integer", f"an integer >= 1 (at most {C_INT_MAX})", c_int)
    duration: float = key("number", "a duration > 0 s", positive)
    model: str = key("text", f"one of {', '.join(PLANTS)}", lambda v: v in PLANTS)
    settle_band: float = key("number", "a band > 0 rad", positive)
    skip: float = key("number", "a time >= 0 s", nonnegative)
    controllers: tuple[str, ...] = key(
        "names", f"a list of distinct controllers out of {', '.join(REGISTRY)}",
        REGISTRY.__contains__)


Initial = dataclasses.make_dataclass(
    "Initial", [(n, float, key("number", "a number", anything)) for n in STATE_NAMES],
    frozen=True, namespace={"__module__": __name__, "__doc__": (
        "[initial]: the initial state, one key per state in STATE_NAMES order (theta_p, "
        "...).")})


@dataclass(frozen=True)
class Reference:
    """[reference]: theta_Pd = theta_pd (a constant pitch, 0 in the paper);
    delta_d = delta_amplitude sin(2 pi delta_frequency t)."""

    theta_pd: float = key("number", "a number (rad)", anything)
    delta_amplitude: float = key("number", "a number (rad)", anything)
    delta_frequency: float = key("number", "a frequency >= 0 Hz", nonnegative)


@dataclass(frozen=True, eq=False)
class Ekf:
    """[ekf]: initial covariance, process and measurement noise (full matrices, or their
    diagonals as ``P0_diag``, ``Q_diag``, ``R_diag``)."""

    P0: np.ndarray = key("matrix", "a symmetric positive-definite 8x8 matrix", size=N_XA)
    Q: np.ndarray = key("matrix", "a symmetric positive-semidefinite 8x8 matrix", size=N_XA)
    R: np.ndarray = key("matrix", "a symmetric positive-definite 6x6 matrix",
                        size=len(STATE_NAMES))


#: The diagonal forms of the [ekf] matrices: key -> (matrix, rule of the entries).
EKF_DIAGONALS = {"P0_diag": ("P0", Rule("vector", "a list of 8 variances > 0", positive, N_XA)),
                 "Q_diag": ("Q", Rule("vector", "a list of 8 variances >= 0", nonnegative,
                                      N_XA)),
                 "R_diag": ("R", Rule("vector", "a list of 6 variances > 0", positive,
                                      len(STATE_NAMES)))}


@dataclass(frozen=True)
class Realism:
    """[realism]: measurement noise, voltage saturation and a disturbance pulse."""

    noise_std: tuple[float, ...] = key("vector", "a list of 6 standard deviations >= 0",
                                       nonnegative, len(STATE_NAMES))
    seed: int = key("integer", "an integer >= 0", nonnegative)
    saturation: bool = key("flag", "true or false")
    v_max: float = key("number", "a voltage > 0 V", positive)
    disturbance_f_dp: float = key("number", "a force (N)", anything)
    disturbance_f_dl: float = key("number", "a force (N)", anything)
    disturbance_f_dr: float = key("number", "a force (N)", anything)
    disturbance_start: float = key("number", "a time >= 0 s", nonnegative)
    disturbance_duration: float = key("number", "a duration >= 0 s", nonnegative)


#: The kinds of channel a scenario may drop (the full-state set reads no sensor kind).
DROP_KINDS = ("none", "gyro", "accelerometer", "encoder")
MAX_DELAY = 1000  # samples of measurement delay (the rollout keeps that many readings)


@dataclass(frozen=True)
class Sensors:
    """[sensors]: the sensor set the EKF reads and, for a set of real sensors (gyros,
    accelerometer, encoders; not ``full_state``, whose noise is ``[realism] noise_std``),
    how each kind of channel departs from its ideal reading: white noise per sample from a
    noise density (std = density x sqrt(1 / (2 Ts)), the Nyquist band of the controller's
    sampling), each gyro's bias (a constant drawn per run, plus a random walk), encoder
    quantization to whole counts, a delay in samples, and dropped readings (an outage of
    one kind of channel, and readings lost at random). The EKF's R per channel is that
    noise's variance (an encoder's q^2 / 12), at least ``R_min``; with ``bias_states`` it
    also estimates the gyro biases (P0 their constant's variance, Q their walk's per
    period). All noise is seeded by ``[realism] seed``."""

    sensor_set: str = key("text", f"one of {', '.join(SENSOR_SETS)}", SENSOR_SETS.__contains__)
    bias_states: bool = key("flag", "true or false")
    gyro_noise_density: float = key("number", "a density >= 0 (rad/s/sqrt(Hz))", nonnegative)
    gyro_bias_std: float = key("number", "a standard deviation >= 0 (rad/s)", nonnegative)
    gyro_bias_walk: float = key("number", "a random walk >= 0 (rad/s/sqrt(s))", nonnegative)
    accel_noise_density: float = key("number", "a density >= 0 (m/s^2/sqrt(Hz))",
                                     nonnegative)
    counts_per_rev: int = key("integer", f"an integer >= 1 (at most {C_INT_MAX})", c_int)
    delay: int = key("integer", f"a whole number of samples 0-{MAX_DELAY}",
                     lambda v: 0 <= v <= MAX_DELAY)
    drop_kind: str = key("text", f"one of {', '.join(DROP_KINDS)}", DROP_KINDS.__contains__)
    drop_start: float = key("number", "a time >= 0 s", nonnegative)
    drop_duration: float = key("number", "a duration >= 0 s", nonnegative)
    drop_rate: float = key("number", "a probability 0-1", lambda v: 0 <= v <= 1)
    R_min: float = key("number", "a variance > 0", positive)


@dataclass(frozen=True)
class Actuators:
    """[actuators]: each wheel's motor driver and motor beyond the paper's ideal ones: a
    dead zone of the driver (``|v| <= deadband`` gives 0 V, beyond it ``v - sign(v) deadband``),
    and a Coulomb (dry) friction torque between wheel and chassis, opposing their relative
    speed, smoothed over ``coulomb_speed`` (the plant's own friction on MuJoCo, a hinge
    ``frictionloss``); the voltage saturation is ``[realism]``'s."""

    deadband: float = key("number", "a voltage >= 0 V", nonnegative)
    coulomb_torque: float = key("number", "a torque >= 0 N m", nonnegative)
    coulomb_speed: float = key("number", "a speed > 0 rad/s", positive)


Lqr = dataclasses.make_dataclass(
    "Lqr", [*((f"max_{n}", float, key("number", "a maximum deviation from 1e-150 to 1e150",
                                       lambda v: 1e-150 <= v <= 1e150))
              for n in (*STATE_NAMES, *INPUT_NAMES)),
            ("schedule_M_R_max", float, key("number", "a mass > 0 kg", positive)),
            ("schedule_L_r_max", float, key("number", "a height > 0 m", positive)),
            ("schedule_n_M_R", int, key("integer", "an integer 2-500", lambda v: 2 <= v <= 500)),
            ("schedule_n_L_r", int, key("integer", "an integer 2-500", lambda v: 2 <= v <= 500))],
    frozen=True, namespace={"__module__": __name__, "__doc__": (
        "[lqr]: Bryson's rule, Q = diag(1 / max_state^2), R = diag(1 / max_input^2), one "
        "``max_<name>`` per state and input; and the grid of ELQR's gain table "
        "(runtime/lqr.py). A weight 1/max^2 must be a finite non-zero number; a table node "
        "is one LQR design.")})


@dataclass(frozen=True)
class Limits:
    """[limits]: the most work and memory one command may take; estimated before anything
    runs (:mod:`sbr_codegen.runtime.limits`), refused beyond (defaults.toml gives each
    default's reason; a scenario may raise them deliberately)."""

    max_steps_per_run: int = key("integer", f"an integer >= 1 (at most {C_INT_MAX})", c_int)
    max_substeps_per_run: int = key("integer", "an integer >= 1", lambda v: v >= 1)
    max_steps_per_command: int = key("integer", "an integer >= 1", lambda v: v >= 1)
    max_memory_gb: float = key("number", "a memory size > 0 GB", positive)
    max_grid_points: int = key("integer", "an integer >= 1", lambda v: v >= 1)


def _one_of(*names: Any):
    return lambda v: v in names


@dataclass(frozen=True)
class Mujoco:
    """[mujoco]: the MuJoCo twin's modelling choices (runtime/plants/mjcf.py writes them
    into the MJCF; defaults.toml gives each one's reason). Used when model = "mujoco"."""

    timestep: float = key("number", "a MuJoCo step > 0 s that divides Ts", positive)
    integrator: str = key("text", "one of Euler, RK4, implicit, implicitfast",
                          _one_of("Euler", "RK4", "implicit", "implicitfast"))
    cone: str = key("text", "one of pyramidal, elliptic", _one_of("pyramidal", "elliptic"))
    impratio: float = key("number", "a ratio >= 1", lambda v: v >= 1)
    noslip_iterations: int = key("integer", "an integer 0-1000", lambda v: 0 <= v <= 1000)
    solver: str = key("text", "one of PGS, CG, Newton", _one_of("PGS", "CG", "Newton"))
    iterations: int = key("integer", "an integer 1-10000", lambda v: 1 <= v <= 10000)
    tolerance: float = key("number", "a tolerance >= 0", nonnegative)
    contact: str = key("text", "one of frictionless, frictional, torsional, rolling",
                       _one_of("frictionless", "frictional", "torsional", "rolling"))
    friction: tuple[float, ...] = key("vector", "a list of 3 coefficients >= 0 (sliding, "
                                      "torsional [m], rolling [m])", nonnegative, 3)
    solref: tuple[float, ...] = key("vector", "a list of 2 numbers > 0 (time constant [s], "
                                    "damping ratio)", positive, 2)
    solimp: tuple[float, ...] = key("vector", "a list of 5 numbers > 0 (d0, dwidth, width "
                                    "[m], midpoint, power)", positive, 5)
    wheel_geom: str = key("text", "one of sphere, cylinder", _one_of("sphere", "cylinder"))
    wheel_half_width: float = key("number", "a half width > 0 m", positive)
    yaw_inertia_factor: float = key("number", "a factor > 0", positive)
    roll_inertia_factor: float = key("number", "a factor > 0", positive)


@dataclass(frozen=True)
class Inductance:
    """[inductance]: how the paper_inductance plant integrates its armature currents
    (defaults.toml gives each choice's reason). Used when model = "paper_inductance"."""

    # The substep as a fraction of tau = L_i / r. RK4 is stable on the current's decay
    # for h / tau below 2.78 (2 keeps a margin); below 1e-3 the substeps grow a
    # thousandfold past any accuracy a double shows.
    step_per_tau: float = key("number", "a fraction of tau = L_i / r from 0.001 to 2",
                              lambda v: 0.001 <= v <= 2)
    min_substeps: int = key("integer", f"an integer >= 1 (at most {C_INT_MAX})", c_int)
    initial_current: str = key("text", "one of quasi_static, zero",
                               _one_of("quasi_static", "zero"))


#: Every section of a scenario file -> its dataclass.
SECTIONS: dict[str, type] = {"case": Case, "robot": Robot, "rider": Rider,
                             "simulation": Simulation,
                             "initial": Initial, "reference": Reference, "ekf": Ekf,
                             "realism": Realism, "sensors": Sensors,
                             "actuators": Actuators, "lqr": Lqr, "limits": Limits,
                             "mujoco": Mujoco, "inductance": Inductance}
#: Sections passed through as data (any key, each value by this rule).
PASSTHROUGH: dict[str, Rule] = {
    "paper": Rule("scalar", "a number, true or false, or " + TEXT)}
#: The rule of every gain of a [gains.<controller>] table.
GAIN_RULE = Rule("number", "a number > 0", positive)
#: Every settable key -> its section (keys are unique across these sections; the robot's
#: constants are set by ``Scenario.with_robot``: the wheel radius R is not the EKF's R).
KEY_SECTION: dict[str, str] = {f.name: s for s, cls in SECTIONS.items()
                               for f in dataclasses.fields(cls) if s not in ("case", "robot")}


def rules(section: str) -> dict[str, Rule]:
    """The accepted keys of a section and their rules.

    Parameters
    ----------
    section : str
        A section name of :data:`SECTIONS`, ``gains.<controller>`` (its gains share one
        rule) or ``gains`` (every settable gain).

    Returns
    -------
    dict of str to Rule
        Key -> its rule, read off the section's dataclass.
    """
    head, _, ctrl = section.partition(".")
    if head == "gains":
        names = REGISTRY[ctrl].gain_names if ctrl else [
            n for c in REGISTRY.values() if not c.designed for n in c.gain_names]
        return dict.fromkeys(names, GAIN_RULE)
    out = {f.name: f.metadata["rule"] for f in dataclasses.fields(SECTIONS[section])}
    if section == "ekf":
        out.update({k: r for k, (_, r) in EKF_DIAGONALS.items()})
    return out


def checked(fname: str, section: str, key_name: str, value: Any) -> Any:
    """The validated (and converted) value of one key.

    Parameters
    ----------
    fname : str
        The file it comes from, for refusals ("" for none).
    section : str
        Its section (or ``gains.<controller>``, or a passed-through section).
    key_name : str
        The key.
    value : object
        The value as read.

    Returns
    -------
    object
        The value converted by the key's rule (ScenarioError, one line, if it is not
        allowed or the key is unknown).
    """
    if section in PASSTHROUGH:
        return validate(fname, f"{section}.{name(key_name)}", PASSTHROUGH[section], value)
    rule = rules(section).get(key_name)
    if rule is None:
        lead = f"{fname}: " if fname else ""
        raise ScenarioError(f"{lead}unknown key {section}.{name(key_name)}; known keys: "
                            f"{', '.join(rules(section))}")
    return validate(fname, f"{section}.{key_name}", rule, value, semidefinite=key_name == "Q")


def check_setting(section: str, key_name: str, value: Any) -> Any:
    """``value`` validated by the rule of ``section.key_name`` (the command line's arguments
    go through here: one rule per setting, whether it comes from a file or an option).

    Parameters
    ----------
    section : str
        The key's section.
    key_name : str
        The key.
    value : object
        The value.

    Returns
    -------
    object
        The converted value (ScenarioError, one line, if it is not allowed).
    """
    return checked("", section, key_name, value)
