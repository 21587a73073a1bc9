"""A sensor set's run and the motors' non-idealities, as the compiled rollout reads them.

For a sensor set other than the paper's full state (``[sensors] sensor_set``), the rollout
(``runtime/csrc/rollout.c``) takes the plant's ideal reading of every channel each period
and this module prepares everything else (:func:`prepare`):

- the offsets of every reading (:func:`offsets`, seeded by ``[realism] seed``): white noise
  of std density x sqrt(1 / (2 Ts)) on a gyro or an accelerometer channel; on a gyro its
  bias, a constant drawn per run (std ``gyro_bias_std``) plus a random walk (increments of
  std ``gyro_bias_walk`` x sqrt(Ts)); NaN where a reading is lost (an outage of
  ``drop_kind`` channels from ``drop_start`` for ``drop_duration``, and each reading with
  probability ``drop_rate``);
- an encoder's count q = 2 pi / counts_per_rev and its angle at the start as the EKF's h
  has it (the encoder reads counts since the start; the EKF adds that angle back);
- the EKF's measurement variances (:func:`variances`) and, with ``bias_states``, its longer
  xa, P0 and Q (:func:`ekf_start`, :func:`process_noise`).

The motors (``[actuators]``, :func:`actuators`): a driver dead zone per wheel and the dry
friction as the voltage r T_c / K_m that gives the same torque (the plant's own motor
constants), or NULL for the paper's ideal ones. On MuJoCo the dry friction is the hinges'
own ``frictionloss`` (runtime/plants/mjcf.py), so the rollout adds none there.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np

from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime.manifest import PARAM_NAMES
from sbr_codegen.runtime.scenario import Scenario
from sbr_codegen.runtime.sensors import SensorSet, sensor_set

_P = ctypes.POINTER(ctypes.c_double)
NXA = len(g.STATE_NAMES) + len(g.ESTIMATED_INDEX)  # the full-state EKF's xa
#: The longest xa of any sensor set (rollout.c's SBR_PAPER_MAX_NXA: a batch's strides).
MAX_NXA = NXA + max((len(b["biases"]) for b in g.MANIFEST["sensors"].values()), default=0)
#: A stream of the run's seed of its own, so the sensors' draws never repeat the
#: full-state noise of ``[realism]`` (signals.noise_signal) for the same seed.
STREAM = 22


class SensingC(ctypes.Structure):
    """Mirror of ``sbr_sensing`` in rollout.c."""

    _fields_ = [("m", ctypes.c_int), ("nxa", ctypes.c_int), ("delay", ctypes.c_int),
                ("sense", ctypes.c_void_p), ("dynamics", ctypes.c_void_p),
                ("update", ctypes.c_void_p), ("predict", ctypes.c_void_p),
                ("predict_constants", ctypes.c_void_p), ("p_plant", _P), ("r", _P),
                ("offsets", _P), ("quantum", _P), ("zero", _P), ("ring", _P)]


class ActuatorsC(ctypes.Structure):
    """Mirror of ``sbr_actuators`` in rollout.c."""

    _fields_ = [("deadband", ctypes.c_double), ("friction_volts", ctypes.c_double),
                ("friction_speed", ctypes.c_double), ("wheel_speeds", ctypes.c_void_p),
                ("p_plant", _P)]


def chosen(sc: Scenario) -> SensorSet | None:
    """The scenario's sensor set, or None for the full state (today's loop).

    Parameters
    ----------
    sc : Scenario
        Its ``[sensors] sensor_set``.

    Returns
    -------
    SensorSet or None
        The set read through the sensing path.
    """
    s = sensor_set(sc.sensors.sensor_set)
    return None if s.full_state else s


def with_biases(sc: Scenario) -> bool:
    """Whether the EKF estimates the set's bias states (``bias_states`` and a set that has
    some).

    Parameters
    ----------
    sc : Scenario
        The scenario.

    Returns
    -------
    bool
        True when xa is longer than (x, M_R, L_r).
    """
    s = chosen(sc)
    return bool(s is not None and s.biases and sc.sensors.bias_states)


def ekf_size(sc: Scenario) -> int:
    """The EKF's state size: NXA, plus the bias states when estimated.

    Parameters
    ----------
    sc : Scenario
        The scenario.

    Returns
    -------
    int
        len(xa).
    """
    return NXA + (len(chosen(sc).biases) if with_biases(sc) else 0)


def quantum(sc: Scenario) -> float:
    """An encoder's count [rad]: 2 pi / counts_per_rev.

    Parameters
    ----------
    sc : Scenario
        Its ``[sensors] counts_per_rev``.

    Returns
    -------
    float
        The angle of one count.
    """
    return 2 * np.pi / sc.sensors.counts_per_rev


def noise_std(sc: Scenario, s: SensorSet) -> np.ndarray:
    """Each channel's white-noise std per sample: density x sqrt(1 / (2 Ts)) (the noise
    density over the Nyquist band of the sampling); 0 for an encoder.

    Parameters
    ----------
    sc : Scenario
        Its ``[sensors]`` densities and Ts.
    s : SensorSet
        The set.

    Returns
    -------
    numpy.ndarray, shape (m,)
        Standard deviations in each channel's unit.
    """
    band = np.sqrt(0.5 / sc.simulation.Ts)
    density = {"gyro": sc.sensors.gyro_noise_density,
               "accelerometer": sc.sensors.accel_noise_density}
    return np.array([density.get(k, 0.0) * band for k in s.kinds])


def variances(sc: Scenario, s: SensorSet) -> np.ndarray:
    """The EKF's R (diagonal): each channel's noise variance, an encoder's quantization
    q^2 / 12 (uniform over a count), at least ``R_min``.

    Parameters
    ----------
    sc : Scenario
        The scenario.
    s : SensorSet
        The set.

    Returns
    -------
    numpy.ndarray, shape (m,)
        Variances.
    """
    q2 = np.array([quantum(sc) ** 2 / 12 if k == "encoder" else 0.0 for k in s.kinds])
    return np.maximum(noise_std(sc, s) ** 2 + q2, sc.sensors.R_min)


def offsets(sc: Scenario, s: SensorSet, n: int) -> np.ndarray:
    """What is added to every ideal reading (module docstring): noise, gyro bias, NaN for
    a lost reading.

    Parameters
    ----------
    sc : Scenario
        The scenario (``[sensors]``, ``[realism] seed``, Ts).
    s : SensorSet
        The set.
    n : int
        Periods (one row more: every sample).

    Returns
    -------
    numpy.ndarray, shape (n + 1, m)
        The offsets, in each channel's unit.
    """
    se, Ts = sc.sensors, sc.simulation.Ts
    rng = np.random.default_rng([sc.realism.seed, STREAM])
    bias0 = rng.normal(0.0, 1.0, len(s.biases)) * se.gyro_bias_std
    with np.errstate(over="ignore", invalid="ignore"):  # an absurd std: non-finite, a fall
        out = rng.normal(0.0, 1.0, (n + 1, len(s.channels))) * noise_std(sc, s)
        steps = rng.normal(0.0, 1.0, (n + 1, len(s.biases))) * se.gyro_bias_walk * np.sqrt(Ts)
        steps[0] = 0.0
        walk = bias0 + np.cumsum(steps, axis=0)
    for k, channel in enumerate(s.bias_channels):
        out[:, s.channels.index(channel)] += walk[:, k]
    t = np.arange(n + 1) * Ts
    if se.drop_kind != "none" and se.drop_duration > 0:
        out[np.ix_((t >= se.drop_start) & (t < se.drop_start + se.drop_duration),
                   [i for i, k in enumerate(s.kinds) if k == se.drop_kind])] = np.nan
    if se.drop_rate > 0:
        out[rng.random(out.shape) < se.drop_rate] = np.nan
    return out


def drawn_biases(sc: Scenario) -> np.ndarray:
    """Each bias state's constant in this run (the first draw of :func:`offsets`).

    Parameters
    ----------
    sc : Scenario
        The scenario.

    Returns
    -------
    numpy.ndarray, shape (nb,)
        The constants [rad/s] (empty for a set without biases or the full state).
    """
    s = chosen(sc)
    if s is None:
        return np.empty(0)
    rng = np.random.default_rng([sc.realism.seed, STREAM])
    return rng.normal(0.0, 1.0, len(s.biases)) * sc.sensors.gyro_bias_std


def ekf_start(sc: Scenario, xa0: np.ndarray, P0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The EKF's initial xa and P with the bias states (zero, variance gyro_bias_std^2 or
    at least R_min) appended when estimated.

    Parameters
    ----------
    sc : Scenario
        The scenario.
    xa0, P0 : numpy.ndarray
        The full-state EKF's (NXA, NXA x NXA).

    Returns
    -------
    tuple of numpy.ndarray
        (xa0, P0) of :func:`ekf_size`.
    """
    nb = ekf_size(sc) - NXA
    if not nb:
        return xa0, P0
    var = max(sc.sensors.gyro_bias_std ** 2, sc.sensors.R_min)
    return np.r_[xa0, np.zeros(nb)], _block(P0, np.full(nb, var))


def process_noise(sc: Scenario) -> np.ndarray:
    """The EKF's Q per period: ``[ekf] Q`` with the bias states' walk (gyro_bias_walk^2
    Ts) appended when estimated.

    Parameters
    ----------
    sc : Scenario
        The scenario.

    Returns
    -------
    numpy.ndarray
        Q of :func:`ekf_size`.
    """
    nb = ekf_size(sc) - NXA
    walk = sc.sensors.gyro_bias_walk ** 2 * sc.simulation.Ts
    return _block(sc.ekf.Q, np.full(nb, walk)) if nb else sc.ekf.Q


def _block(M: np.ndarray, diag: np.ndarray) -> np.ndarray:
    n = M.shape[0]
    out = np.zeros((n + len(diag),) * 2)
    out[:n, :n] = M
    out[n:, n:] = np.diag(diag)
    return out


@dataclass
class Sensing:
    """One run's sensing: the struct the rollout reads and the buffers it points to.

    Parameters
    ----------
    c : SensingC
        The ``sbr_sensing`` struct.
    arrays : dict of str to numpy.ndarray
        Its buffers (kept alive with it).
    sensors : SensorSet
        The set.
    """

    c: SensingC
    arrays: dict[str, np.ndarray]
    sensors: SensorSet


def encoder_start(sc: Scenario, s: SensorSet, xa0: np.ndarray,
                  p_ctrl: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each channel's count and, for an encoder, its angle at the start as the EKF's h has
    it (h at the initial estimate, biases zero): the EKF reads counts q + zero.

    Parameters
    ----------
    sc : Scenario
        Its ``[sensors] counts_per_rev``.
    s : SensorSet
        The set.
    xa0 : numpy.ndarray
        The EKF's initial estimate.
    p_ctrl : numpy.ndarray
        The parameters the EKF knows.

    Returns
    -------
    tuple of numpy.ndarray, shape (m,)
        (quantum [rad] or 0, zero [rad] or 0), per channel.
    """
    q = np.array([quantum(sc) if k == "encoder" else 0.0 for k in s.kinds])
    full_xa = np.r_[xa0[:NXA], np.zeros(len(s.biases))]  # h reads the biases: zero here
    h0 = getattr(g.model("paper"), s.short("measure"))(full_xa, np.zeros(2), p_ctrl)
    return q, np.where(q > 0, h0, 0.0)


def _address(s: SensorSet, key: str) -> int:
    return getattr(g.model("paper"), s.short(key)).address


def prepare(sc: Scenario, p_plant: np.ndarray, xa0: np.ndarray, p_ctrl: np.ndarray,
            shared_offsets: np.ndarray | None = None) -> Sensing | None:
    """The sensing of one run, or None for the full state.

    Parameters
    ----------
    sc : Scenario
        The scenario.
    p_plant : numpy.ndarray
        The plant's true parameters.
    xa0 : numpy.ndarray
        The EKF's initial estimate (:func:`ekf_size` entries).
    p_ctrl : numpy.ndarray
        The parameters the EKF knows (its h's encoder angles at the start).
    shared_offsets : numpy.ndarray, optional
        :func:`offsets` computed once for a batch of runs.

    Returns
    -------
    Sensing or None
        The struct and its buffers.
    """
    s = chosen(sc)
    if s is None:
        return None
    n, m = sc.n_steps, len(s.channels)
    q, zero = encoder_start(sc, s, xa0, p_ctrl)
    arrays = {"p_plant": np.ascontiguousarray(p_plant, float),
              "r": np.ascontiguousarray(variances(sc, s)),
              "offsets": np.ascontiguousarray(offsets(sc, s, n) if shared_offsets is None
                                              else shared_offsets),
              "quantum": q, "zero": zero,
              "ring": np.zeros((sc.sensors.delay + 1) * m)}
    bias = with_biases(sc)
    model = g.model(sc.simulation.model) if sc.simulation.model in g.MANIFEST["models"] \
        else g.model("paper")
    pair = g.model("paper").hoisted(s.short("ekf_predict_bias")) if bias else None  # hoisting.py
    c = SensingC(m=m, nxa=ekf_size(sc), delay=sc.sensors.delay,
                 sense=_address(s, "sense"), dynamics=model.dynamics.address,
                 update=_address(s, "ekf_update_bias" if bias else "ekf_update"),
                 predict=pair and pair[1].address, predict_constants=pair and pair[0].address,
                 **{k: v.ctypes.data_as(_P) for k, v in arrays.items()})
    return Sensing(c, arrays, s)


def actuators(sc: Scenario, p_plant: np.ndarray) -> tuple[ActuatorsC, np.ndarray] | None:
    """The motors' non-idealities of one run (module docstring), or None when ideal.

    Parameters
    ----------
    sc : Scenario
        Its ``[actuators]`` and plant.
    p_plant : numpy.ndarray
        The plant's true parameters (its K_m and r turn the friction into a voltage).

    Returns
    -------
    tuple of ActuatorsC and numpy.ndarray, or None
        The struct and the parameters it points to.
    """
    a = sc.actuators
    engine = sc.simulation.model not in g.MANIFEST["models"]  # its own hinge friction
    volts = 0.0 if engine else a.coulomb_torque * p_plant[PARAM_NAMES.index("r")] / \
        p_plant[PARAM_NAMES.index("K_m")]
    if a.deadband == 0 and volts == 0:
        return None
    p = np.ascontiguousarray(p_plant, float)
    return (ActuatorsC(deadband=a.deadband, friction_volts=volts,
                       friction_speed=a.coulomb_speed,
                       wheel_speeds=g.model("paper").wheel_speeds.address,
                       p_plant=p.ctypes.data_as(_P)), p)
