"""The rules between keys of a scenario (:func:`consistent`): a duration of at least one
sampling period, a yaw reference Ts can sample, an engine plant installed whose step divides
Ts and that expresses every constant, an inductance variant whose currents' substeps fit the
rollout, a sensor set's settings that it can run."""

from __future__ import annotations

import math
from typing import Any

from sbr_codegen.runtime.manifest import PARAM_NAMES
from sbr_codegen.runtime.plants import ENGINES, engine_missing
from sbr_codegen.runtime.scenario.rules import C_INT_MAX, ScenarioError
from sbr_codegen.runtime.sensors import sensor_set
from sbr_codegen.runtime.textfile import show

#: The scenario (:class:`sbr_codegen.runtime.scenario.Scenario`, which imports this module).
Scenario = Any


def consistent(fname: str, sc: Scenario) -> None:
    """Rules between keys: at least one sampling period, a yaw reference Ts can sample
    (below the Nyquist frequency 1/(2 Ts)) whose derivatives are finite numbers.

    Parameters
    ----------
    fname : str
        The file, for refusals.
    sc : Scenario
        The scenario (ScenarioError, one line, if a rule fails).
    """
    sim, ref = sc.simulation, sc.reference
    if sim.duration < sim.Ts:  # so n_steps = round(duration / Ts) >= 1
        raise ScenarioError(f"{fname}: simulation.duration = {sim.duration:g} s is not allowed "
                            f"with Ts = {sim.Ts:g} s; expected at least one sampling period "
                            "(duration >= Ts)")
    if ref.delta_frequency > 0.5 / sim.Ts:
        raise ScenarioError(
            f"{fname}: reference.delta_frequency = {ref.delta_frequency:g} Hz is not allowed "
            f"with Ts = {sim.Ts:g} s; expected at most the Nyquist frequency {0.5 / sim.Ts:g} Hz")
    if sim.model in ENGINES:
        _engine_consistent(fname, sc)
    if sim.model == "paper_inductance":
        _inductance_consistent(fname, sc)
    _sensors_consistent(fname, sc)
    _actuators_consistent(fname, sc)
    w = 2 * math.pi * ref.delta_frequency
    if not math.isfinite(w * w * max(abs(ref.delta_amplitude), 1.0)):
        raise ScenarioError(
            f"{fname}: reference.delta_amplitude = {ref.delta_amplitude:g} rad is not allowed "
            f"at {ref.delta_frequency:g} Hz; expected a yaw reference whose acceleration "
            "A (2 pi f)^2 is a finite number")


def _sensors_consistent(fname: str, sc: Scenario) -> None:
    """A delay or a dropped reading needs a set of real sensors (the full-state set is
    the paper's exact y = x); a kind dropped must be one the set reads; on MuJoCo every
    channel needs the sensor element that reads it there."""
    se = sc.sensors
    Ts = sc.simulation.Ts
    for k, variance in (  # the entries of runtime/sensing.py's R, P0 and Q (v * v: inf, not
            # the OverflowError of v ** 2, where the square is too large)
            ("gyro_noise_density", se.gyro_noise_density * se.gyro_noise_density * 0.5 / Ts),
            ("accel_noise_density", se.accel_noise_density * se.accel_noise_density * 0.5 / Ts),
            ("gyro_bias_std", se.gyro_bias_std * se.gyro_bias_std),
            ("gyro_bias_walk", se.gyro_bias_walk * se.gyro_bias_walk * Ts)):
        if not math.isfinite(variance):
            raise ScenarioError(f"{fname}: sensors.{k} = {show(getattr(se, k))} is not "
                                f"allowed with Ts = {Ts:g} s; expected a value whose variance "
                                "per sample is a finite number")
    chosen = sensor_set(se.sensor_set)
    if chosen.full_state:
        for k, v in (("delay", se.delay), ("drop_kind", se.drop_kind),
                     ("drop_rate", se.drop_rate)):
            if v not in (0, "none"):
                raise ScenarioError(f"{fname}: sensors.{k} = {show(v)} is not allowed with "
                                    f"sensor_set = {se.sensor_set}; expected a set of real "
                                    "sensors (e.g. imu_encoders): the full state is read "
                                    "exactly, its noise is [realism] noise_std")
    elif se.drop_kind != "none" and se.drop_kind not in chosen.kinds:
        raise ScenarioError(f"{fname}: sensors.drop_kind = {se.drop_kind} is not allowed with "
                            f"sensor_set = {se.sensor_set}; expected one of its kinds: "
                            f"{', '.join(sorted(set(chosen.kinds)))}")
    if sc.simulation.model == "mujoco" and not chosen.full_state and None in chosen.elements:
        raise ScenarioError(f"{fname}: sensors.sensor_set = {se.sensor_set} is not allowed "
                            "with model = mujoco; expected a set whose every channel names "
                            "its MuJoCo sensor element")


def _actuators_consistent(fname: str, sc: Scenario) -> None:
    """A motor's dry friction must be a finite voltage r tau / K_m (runtime/sensing.py's
    friction_volts, where the generated plant turns the torque into a voltage)."""
    p = sc.plant_params()
    tau = sc.actuators.coulomb_torque
    if not math.isfinite(tau * float(p[PARAM_NAMES.index("r")])
                         / float(p[PARAM_NAMES.index("K_m")])):
        raise ScenarioError(f"{fname}: actuators.coulomb_torque = {show(tau)} N m is not "
                            "allowed; expected a torque whose voltage r tau / K_m is a finite "
                            "number")


def _engine_consistent(fname: str, sc: Scenario) -> None:
    """An engine plant must be installed, and its step must divide Ts."""
    why = engine_missing(sc.simulation.model)
    if why:
        raise ScenarioError(f"{fname}: simulation.model = {sc.simulation.model}: {why}")
    ratio = sc.simulation.Ts / sc.mujoco.timestep
    if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
        raise ScenarioError(f"{fname}: mujoco.timestep = {sc.mujoco.timestep:g} s is not "
                            f"allowed with Ts = {sc.simulation.Ts:g} s; expected Ts / timestep "
                            "a whole number >= 1")
    from sbr_codegen.runtime.plants import mjcf  # the writer knows what it expresses

    p = sc.plant_params()
    missing = mjcf.unexpressed(p, sc.mujoco)
    if missing:
        name = missing[0]
        raise ScenarioError(f"{fname}: robot.{name} = {p[PARAM_NAMES.index(name)]:g} is not "
                            "allowed with model = mujoco; the MuJoCo model does not express "
                            "it (runtime/plants/mjcf.py): expected its nominal value")


def _inductance_consistent(fname: str, sc: Scenario) -> None:
    """The currents' substeps per period must fit the rollout's int."""
    from sbr_codegen.runtime.plants import inductance

    n = inductance.steps_per_period(sc)
    if n > C_INT_MAX:
        L_i = sc.plant_params()[PARAM_NAMES.index("L_i")]
        raise ScenarioError(
            f"{fname}: robot.L_i = {L_i:g} H is not allowed with model = paper_inductance at "
            f"Ts = {sc.simulation.Ts:g} s: its currents would need {n:.3g} RK4 substeps per "
            f"period (at most {C_INT_MAX}); expected a larger L_i, or L_i = 0 (the paper's model)")
