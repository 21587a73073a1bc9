"""The MuJoCo twin as a plant: the MJCF of :mod:`.mjcf`, stepped in C (``csrc/mujoco_plant.c``,
built by :mod:`.mujoco_library` against the ``mujoco`` wheel). A compiled model is cached
per MJCF text (a sweep over riders compiles one per rider); each run owns one ``mjData``.
"""

from __future__ import annotations

import ctypes
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np

from sbr_codegen.runtime.manifest import NU, NX
from sbr_codegen.runtime.plants import mjcf
from sbr_codegen.runtime.plants.generated import PlantC
from sbr_codegen.runtime.plants.mujoco_library import library
from sbr_codegen.runtime.plants.mujoco_library import missing as missing

MODEL_CACHE = 64  # compiled models kept (one per rider of a sweep; ~0.1 MB each)


class MujocoModelError(ValueError):
    """MuJoCo refused the model written from these parameters and settings."""


class Model:
    """One compiled MuJoCo model (freed when the last run using it is gone).

    Parameters
    ----------
    xml, nsub : str and int
        The MJCF text and the MuJoCo steps per controller period
        (:class:`MujocoModelError` if MuJoCo refuses the model).
    """

    def __init__(self, xml: str, nsub: int):
        lib = library()
        err = ctypes.create_string_buffer(1000)
        self._lib, self.xml, self.nsub = lib, xml, nsub
        self.ptr = lib.sbr_mj_model_new(xml.encode(), nsub, err, len(err))
        if not self.ptr:
            reason = " ".join(err.value.decode(errors="replace").split())
            raise MujocoModelError(f"MuJoCo refused the robot's model: {reason}")

    @property
    def rest_height(self) -> float:
        """The axle height at rest on the (soft) floor [m]."""
        return self._lib.sbr_mj_rest_height(self.ptr)

    def __del__(self):
        if getattr(self, "ptr", None):
            self._lib.sbr_mj_model_free(self.ptr)
            self.ptr = None


_models: OrderedDict[tuple[str, int], Model] = OrderedDict()


def model(xml: str, nsub: int) -> Model:
    """The compiled model of ``xml`` (cached: the same text compiles once).

    Parameters
    ----------
    xml, nsub : str and int
        The MJCF text and the MuJoCo steps per controller period.

    Returns
    -------
    Model
        The compiled model.
    """
    key = (xml, nsub)
    if key in _models:
        _models.move_to_end(key)
        return _models[key]
    m = _models[key] = Model(xml, nsub)
    while len(_models) > MODEL_CACHE:
        _models.popitem(last=False)
    return m


@dataclass(eq=False)
class MujocoPlant:
    """One run's MuJoCo plant: the sbr_plant struct, its own mjData, the model it steps.

    Parameters
    ----------
    c : PlantC
        The ``sbr_plant`` struct the rollout calls.
    model : Model
        The compiled model it steps.
    ctx : int
        The address of the run's C context (its mjData).
    n_channels : int, optional
        The channels of the attached sensor set (0: none, :meth:`attach`).
    """

    c: PlantC
    model: Model
    ctx: int
    n_channels: int = 0

    def reset(self, x0: np.ndarray) -> np.ndarray:
        """Put the robot at ``x0``.

        Parameters
        ----------
        x0 : numpy.ndarray, shape (6,)
            The paper's six states.

        Returns
        -------
        numpy.ndarray, shape (6,)
            The six states as measured there (FloatingPointError if MuJoCo cannot start
            from it).
        """
        x0, x = np.ascontiguousarray(x0, float), np.empty(NX)
        if self.model._lib.sbr_mj_reset(self.ctx, _ptr(x0), _ptr(x)):
            raise FloatingPointError("MuJoCo could not start from this state")
        return x

    def derivative(self, x: np.ndarray, u) -> np.ndarray:
        """d/dt of the six measured states at ``x`` (placed on the floor, rolling) with
        ``u`` held: MuJoCo's accelerations read as the paper's (this run's data is
        overwritten).

        Parameters
        ----------
        x, u : numpy.ndarray, shape (6,), and array_like, shape (2,)
            The state and the voltages [V].

        Returns
        -------
        numpy.ndarray, shape (6,)
            dx/dt.
        """
        x, u, out = np.ascontiguousarray(x, float), np.ascontiguousarray(u, float), np.empty(NX)
        self.model._lib.sbr_mj_derivative(self.ctx, _ptr(x), _ptr(u), _ptr(out))
        return out

    def energy(self) -> float:
        """Kinetic + gravitational energy of the state now.

        Returns
        -------
        float
            The energy [J].
        """
        return self.model._lib.sbr_mj_energy(self.ctx)

    def step(self, u, d=(0.0, 0.0, 0.0), Ts: float = 0.0) -> tuple[np.ndarray, bool]:
        """One controller period with ``u`` (and ``d``) held.

        Parameters
        ----------
        u : array_like, shape (2,)
            The voltages [V].
        d : array_like, shape (3,), optional
            The disturbance forces [N].
        Ts : float, optional
            The period [s] (0: the model's).

        Returns
        -------
        tuple of numpy.ndarray and bool
            The measured states after it, and whether MuJoCo's state went bad.
        """
        u, d = np.ascontiguousarray(u, float), np.ascontiguousarray(d, float)
        x = np.empty(NX)
        bad = self.model._lib.sbr_mj_step(self.ctx, None, _ptr(u), _ptr(d), Ts, _ptr(x))
        return x, bool(bad)

    def measure(self) -> np.ndarray:
        """The six states of the robot now, as the paper measures them.

        Returns
        -------
        numpy.ndarray, shape (6,)
            x.
        """
        x = np.empty(NX)
        self.model._lib.sbr_mj_measure(self.ctx, _ptr(x))
        return x

    def attach(self, sensors: Any) -> None:
        """Read a sensor set off MuJoCo's own elements (the model must have them:
        :func:`plant` writes them for a set other than the full state): each channel's
        ``element`` (type, axis or joint) names its entry of ``sensordata``; the rollout
        then calls this run's sense hook.

        Parameters
        ----------
        sensors : SensorSet
            The set (:mod:`sbr_codegen.runtime.sensors`).
        """
        lib, adr = self.model._lib, []
        for name, element in zip(sensors.channels, sensors.elements, strict=True):
            kind, what = element
            base = lib.sbr_mj_sensor_adr(self.model.ptr, mjcf.sensor_name(kind, what).encode())
            if base < 0:
                raise ValueError(f"channel {name}: the MuJoCo model has no {kind} element")
            adr.append(base + ("xyz".index(what) if kind != "jointpos" else 0))
        lib.sbr_mj_attach(self.ctx, (ctypes.c_int * len(adr))(*adr), len(adr))
        self.n_channels = len(adr)
        self.c.sense = ctypes.cast(lib.sbr_mj_sense, ctypes.c_void_p).value

    def sense(self) -> np.ndarray:
        """The attached sensor set's channels now (:meth:`attach`), as the rollout reads them.

        Returns
        -------
        numpy.ndarray
            One reading per channel (FloatingPointError if MuJoCo's state went bad).
        """
        z = np.empty(self.n_channels)
        if self.model._lib.sbr_mj_sense(self.ctx, _ptr(z)):
            raise FloatingPointError("MuJoCo's state went bad")
        return z

    @property
    def data_address(self) -> int:
        """The address of this run's mjData (for the ``mujoco`` bindings in studies)."""
        return self.model._lib.sbr_mj_data(self.ctx)

    def __del__(self):
        if getattr(self, "ctx", None):
            self.model._lib.sbr_mj_run_free(self.ctx)
            self.ctx = None


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


def new_run(m: Model) -> MujocoPlant:
    """A fresh run (its own mjData) of a compiled model.

    Parameters
    ----------
    m : Model
        The model.

    Returns
    -------
    MujocoPlant
        The run's plant.
    """
    lib = m._lib
    ctx = lib.sbr_mj_run_new(m.ptr)
    step = ctypes.cast(lib.sbr_mj_step, ctypes.c_void_p).value
    reset = ctypes.cast(lib.sbr_mj_reset, ctypes.c_void_p).value
    return MujocoPlant(PlantC(step, reset, ctx), m, ctx)


def steps_per_period(sc: Any) -> int:
    """MuJoCo steps per controller period.

    Parameters
    ----------
    sc : Scenario
        Its Ts and ``[mujoco]`` timestep.

    Returns
    -------
    int
        Ts / timestep (a whole number by the scenario's rules).
    """
    return max(1, round(sc.simulation.Ts / sc.mujoco.timestep))


def plant(sc: Any, p: np.ndarray) -> MujocoPlant:
    """The MuJoCo plant of one run.

    Parameters
    ----------
    sc : Scenario
        The scenario (its ``[mujoco]`` settings and Ts).
    p : numpy.ndarray
        The true parameters.

    Returns
    -------
    MujocoPlant
        The run's plant.
    """
    from sbr_codegen.runtime.sensors import sensor_set

    reads = not sensor_set(sc.sensors.sensor_set).full_state
    return new_run(model(mjcf.mjcf(p, sc.mujoco, sensors=reads,
                                   friction=sc.actuators.coulomb_torque), steps_per_period(sc)))


#: Central-difference steps of :func:`linearize`: states (rad, rad/s, m, m/s, rad, rad/s)
#: and volts. The derivative is smooth at the upright (the contacts stay closed), so the
#: truncation error h^2 f''' / 6 is below 1e-10 of the entries at 1e-6; a volt enters
#: linearly (the motor torque is affine in v), so any step is exact.
FD_STATE_STEP, FD_INPUT_STEP = 1e-6, 1e-3


def linearize(sc: Any, p: np.ndarray, x0: np.ndarray | None = None,
              u0: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time (A, B) of the MuJoCo twin at ``x0``, ``u0`` (default the upright at
    rest): central differences of :meth:`MujocoPlant.derivative`, the accelerations MuJoCo
    solves at each placed state (contacts included), in the paper's six states.

    Parameters
    ----------
    sc : Scenario
        The scenario (its ``[mujoco]`` settings).
    p : numpy.ndarray
        The parameters.
    x0, u0 : numpy.ndarray, optional
        The state and the voltages (default the upright at rest, zero volts).

    Returns
    -------
    A : numpy.ndarray, shape (6, 6)
        df/dx.
    B : numpy.ndarray, shape (6, 2)
        df/du.
    """
    x0 = np.zeros(NX) if x0 is None else np.asarray(x0, float)
    u0 = np.zeros(NU) if u0 is None else np.asarray(u0, float)
    run = plant(sc, p)
    A, B = np.empty((NX, NX)), np.empty((NX, NU))
    for i in range(NX):
        e = np.zeros(NX)
        e[i] = FD_STATE_STEP
        A[:, i] = (run.derivative(x0 + e, u0) - run.derivative(x0 - e, u0)) / (2 * e[i])
    for j in range(NU):
        e = np.zeros(NU)
        e[j] = FD_INPUT_STEP
        B[:, j] = (run.derivative(x0, u0 + e) - run.derivative(x0, u0 - e)) / (2 * e[j])
    return A, B
