"""Closed-loop simulation of any controller on the generated functions (thin runtime).

Each run is one call into the compiled rollout driver (``runtime/csrc/rollout.c``),
which steps the true plant (:mod:`sbr_codegen.runtime.plants`: a generated model's
``rk4_step``, or the MuJoCo twin), the controller's generated law
(``smc``, ``lqr``, ...; :mod:`sbr_codegen.runtime.controllers`) and the ``ekf_*``
functions; this module only prepares buffers and reads the results. The controller and
the EKF see the nominal rider (SMC, LQR) or the EKF's estimate (ESMC, ELQR), never the
true one.

Every entry point checks the run's size against the scenario's ``[limits]``
(:mod:`sbr_codegen.runtime.limits`) before it allocates anything. A run that falls during
its first period keeps one state (``t = [0]``) and no controls.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np

from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import limits, lqr, plants, sensing
from sbr_codegen.runtime.controllers import controller as controller_named
from sbr_codegen.runtime.plants.generated import PlantC
from sbr_codegen.runtime.run import Run
from sbr_codegen.runtime.scenario import Scenario
from sbr_codegen.runtime.signals import disturbance_signal, noise_signal, reference_signal

_P = ctypes.POINTER(ctypes.c_double)


class Cfg(ctypes.Structure):
    """Mirror of ``sbr_cfg`` in rollout.c."""

    _fields_ = [("plant", PlantC), ("control", ctypes.c_void_p),
                ("control_constants", ctypes.c_void_p),
                ("n_steps", ctypes.c_int),
                ("ekf_substeps", ctypes.c_int), ("estimate", ctypes.c_int),
                ("saturate", ctypes.c_int),
                ("Ts", ctypes.c_double), ("v_max", ctypes.c_double),
                ("settle_band", ctypes.c_double), ("skip", ctypes.c_double),
                ("p_ctrl", _P), ("gains", _P), ("Q", _P), ("R", _P),
                ("ref", _P), ("dist", _P), ("noise", _P),
                ("schedule", ctypes.POINTER(lqr.Schedule)),
                ("sensing", ctypes.POINTER(sensing.SensingC)),
                ("actuators", ctypes.POINTER(sensing.ActuatorsC))]


class Summary(ctypes.Structure):
    """Mirror of ``sbr_summary`` in rollout.c."""

    _fields_ = [(name, ctypes.c_double) for name in (
        "steps_done", "fell", "last_outside_band", "max_abs_v_theta",
        "max_abs_theta_after_skip", "M_R_hat", "L_r_hat", "x_wm_end", "skipped")]


def _lib() -> ctypes.CDLL:
    lib = g.runtime_library()
    lib.sbr_rollout.restype = ctypes.c_int
    lib.sbr_rollout_batch.restype = ctypes.c_int
    return lib


def initial_estimate(x0: np.ndarray) -> np.ndarray:
    """The EKF's initial augmented state: the initial state and the nominal rider.

    Parameters
    ----------
    x0 : numpy.ndarray, shape (6,)
        The initial state.

    Returns
    -------
    numpy.ndarray, shape (8,)
        xa = x0 + (M_R, L_r) nominal.
    """
    return np.r_[x0, g.NOMINAL[list(g.ESTIMATED_INDEX)]]


@dataclass
class Prepared:
    """Buffers of one run, kept alive while the C code holds pointers to them.

    Parameters
    ----------
    cfg : Cfg
        The C configuration (pointers into ``arrays``).
    arrays : dict of str to numpy.ndarray or None
        The buffers it points to.
    plant : object
        The true plant (:mod:`sbr_codegen.runtime.plants`), kept alive with its context.
    x0 : numpy.ndarray, shape (6,)
        The initial state.
    xa0 : numpy.ndarray, shape (nxa,)
        The EKF's initial augmented state (8 entries, more with bias states).
    P0 : numpy.ndarray, shape (nxa, nxa)
        The EKF's initial covariance (column-major).
    sensing : object, optional
        A sensor set's :class:`~sbr_codegen.runtime.sensing.Sensing` (None: the full
        state), kept alive with its buffers.
    actuators : object, optional
        The motors' struct and its buffer (None: ideal motors).
    """

    cfg: Cfg
    arrays: dict[str, np.ndarray | None]
    plant: object
    x0: np.ndarray
    xa0: np.ndarray
    P0: np.ndarray
    sensing: object = None
    actuators: object = None


def _ptr(a: np.ndarray | None):
    return None if a is None else a.ctypes.data_as(_P)


def gains_of(sc: Scenario, controller: str) -> np.ndarray:
    """A controller's gains: set in the scenario, or designed.

    Parameters
    ----------
    sc : Scenario
        Its ``[gains.<name>]`` (a set controller) or ``[lqr]`` (a designed one).
    controller : str
        The controller's name.

    Returns
    -------
    numpy.ndarray
        The gains in the law's order (LQR: K at the nominal rider,
        :func:`sbr_codegen.runtime.lqr.nominal_gain`).
    """
    c = controller_named(controller)
    return lqr.nominal_gain(sc) if c.designed else sc.gains[controller]
HINT = "use a shorter duration or a longer Ts"


def run_signals(sc: Scenario) -> dict[str, np.ndarray | None]:
    """The input signals of a run, shareable across runs (checked against the limits).

    Parameters
    ----------
    sc : Scenario
        The scenario.

    Returns
    -------
    dict of str to numpy.ndarray or None
        ``"ref"``, ``"dist"`` and ``"noise"`` (:mod:`sbr_codegen.runtime.signals`), and a
        sensor set's readings' ``"offsets"`` (:func:`sbr_codegen.runtime.sensing.offsets`).
    """
    limits.check(limits.runs(sc, 1), sc.limits, sc.source, HINT)
    n, chosen = sc.n_steps, sensing.chosen(sc)
    out = {"ref": np.ascontiguousarray(reference_signal(sc, n)),
           "dist": disturbance_signal(sc, n), "noise": noise_signal(sc, n)}
    if chosen is not None:
        out["offsets"] = sensing.offsets(sc, chosen, n)
    return out


def prepare(sc: Scenario, controller: str, *, p_plant: np.ndarray | None = None,
            gains: np.ndarray | None = None, x0: np.ndarray | None = None,
            signals: dict[str, np.ndarray | None] | None = None) -> Prepared:
    """Build the C configuration of one run (the true rider from ``sc`` unless p_plant).

    ``signals`` (from :func:`run_signals`) lets a batch share one copy of its inputs. An
    estimated controller with designed gains (ELQR) interpolates them in the gain table of
    :func:`sbr_codegen.runtime.lqr.schedule` at the EKF's estimate.

    Parameters
    ----------
    sc : Scenario
        The scenario.
    controller : str
        The controller's name.
    p_plant : numpy.ndarray, optional
        The plant's parameters (default ``sc.plant_params()``).
    gains : numpy.ndarray, optional
        The controller's gains (default :func:`gains_of`).
    x0 : numpy.ndarray, optional
        The initial state (default the scenario's).
    signals : dict, optional
        The input signals (default :func:`run_signals`).

    Returns
    -------
    Prepared
        The configuration and its buffers.
    """
    n, sim = sc.n_steps, sc.simulation
    ctrl = controller_named(controller)
    # the law as the rollout calls it: hoisted with its run constants (codegen/hoisting.py)
    constants, law = g.model("paper").hoisted(ctrl.law) or \
        (None, getattr(g.model("paper"), ctrl.law))
    table = lqr.schedule(sc) if ctrl.designed and ctrl.estimated else None
    p_true = sc.plant_params() if p_plant is None else p_plant
    plant = plants.make(sc, p_true)
    signals = run_signals(sc) if signals is None else signals
    x0 = np.ascontiguousarray(sc.x0 if x0 is None else x0, float)
    p_ctrl = np.ascontiguousarray(sc.robot_params(), float)
    xa0, P0 = sensing.ekf_start(sc, initial_estimate(x0), sc.ekf.P0)
    sensed = sensing.prepare(sc, p_true, xa0, p_ctrl, signals.get("offsets"))
    motors = sensing.actuators(sc, p_true)
    arrays = dict(
        p_ctrl=p_ctrl,
        gains=np.ascontiguousarray(gains_of(sc, controller) if gains is None else gains, float),
        Q=np.asfortranarray(sensing.process_noise(sc)), R=np.asfortranarray(sc.ekf.R),
        **{k: v for k, v in signals.items() if k != "offsets"})
    cfg = Cfg(plant=plant.c, control=law.address,
              control_constants=constants and constants.address,
              n_steps=n, ekf_substeps=sim.ekf_substeps,
              estimate=int(ctrl.estimated),
              saturate=int(sc.realism.saturation), Ts=sim.Ts, v_max=sc.realism.v_max,
              settle_band=sim.settle_band, skip=sim.skip,
              schedule=None if table is None else ctypes.pointer(table.c),
              sensing=None if sensed is None else ctypes.pointer(sensed.c),
              actuators=None if motors is None else ctypes.pointer(motors[0]),
              **{k: _ptr(v) for k, v in arrays.items()})
    if sensed is not None and hasattr(plant, "attach"):  # an engine reads its own sensors
        plant.attach(sensed.sensors)
        cfg.plant = plant.c
    return Prepared(cfg, arrays, plant, x0, xa0, np.asfortranarray(P0), sensed, motors)


def series_block(shapes: list[tuple[int, int]]) -> list[np.ndarray]:
    """C-contiguous arrays of the given shapes, views into one block of memory.

    One allocation per run for all of its series instead of one per series: glibc raises
    its threshold for fresh mappings to the largest block freed, so from the second run
    on the block (and the run's reference, smaller) is served from memory freed by the
    previous run instead of a new mapping whose pages fault in one by one (a 20 s run of
    the full state: about 470 page faults before, none after; 2-3 µs each on this virtual
    machine, about 0.1 µs per period).

    Parameters
    ----------
    shapes : list of (int, int)
        The (rows, columns) of each array.

    Returns
    -------
    list of numpy.ndarray
        Uninitialised float arrays, one per shape, in that order.
    """
    sizes = [rows * cols for rows, cols in shapes]
    block = np.empty(sum(sizes))
    starts = np.cumsum([0, *sizes[:-1]])
    return [block[i:i + k].reshape(shape) for i, k, shape in zip(starts, sizes, shapes)]


def simulate(sc: Scenario, controller: str, p_plant: np.ndarray | None = None) -> Run:
    """One closed-loop run in one compiled call.

    Parameters
    ----------
    sc : Scenario
        The scenario (checked against its ``[limits]`` first).
    controller : str
        ESMC, SMC, LQR, ELQR, or a law you added (ValueError for an unknown name).
    p_plant : numpy.ndarray, optional
        The plant's parameters (default ``sc.plant_params()``).

    Returns
    -------
    Run
        The time series, up to the fall if the robot fell.
    """
    limits.check(limits.runs(sc, 1, kept=1), sc.limits, sc.source, HINT, "summarize()")
    pr = prepare(sc, controller, p_plant=p_plant)
    n = sc.n_steps
    sensed = pr.sensing
    n_est = len(g.ESTIMATED_INDEX)
    shapes = [(n + 1, g.NX), (n, g.NU), (n + 1, n_est), (n, n_est)]
    if sensed is not None:
        shapes += [(n, len(pr.xa0)), (n, sensed.c.m)]
    x, u, est, S, *sensor_series = series_block(shapes)
    xhat, z = sensor_series or (None, None)
    done = _lib().sbr_rollout(ctypes.byref(pr.cfg), _ptr(pr.x0), _ptr(pr.xa0), _ptr(pr.P0),
                              _ptr(x), _ptr(u), _ptr(est), _ptr(S), _ptr(xhat), _ptr(z), None)
    t = np.arange(done + 1) * sc.simulation.Ts
    ref = pr.arrays["ref"][:done]  # this run's own array (prepare made it), not shared
    run = Run(controller, t, x[:done + 1], u[:done], S[:done], est[:done + 1], ref,
              fell_time(sc, done), sc.sensors.sensor_set)
    if sensed is not None:  # the period that fell wrote its reading and no posterior
        run.xhat = xhat[:done]
        run.z_valid = np.isfinite(z[:done])
        run.z = np.where(run.z_valid, z[:done], 0.0) + 0.0  # + 0.0: no -0 counts
    return run


def fell_time(sc: Scenario, done: int | float) -> float | None:
    """When a run that completed ``done`` periods fell.

    Parameters
    ----------
    sc : Scenario
        The scenario (its periods and Ts).
    done : int or float
        The periods completed.

    Returns
    -------
    float or None
        The end of the period during which it fell (12 significant digits), or None if it
        completed them all.
    """
    return None if done >= sc.n_steps else float(f"{(done + 1) * sc.simulation.Ts:.12g}")


def _as_dict(s: Summary) -> dict[str, float]:
    return {name: getattr(s, name) for name, _ in Summary._fields_}


def summarize(sc: Scenario, controller: str) -> dict[str, float]:
    """One run that keeps no time series, only the rollout's online summary (what a sweep
    keeps): memory of its input signals only, so long runs fit.

    Parameters
    ----------
    sc : Scenario
        The scenario.
    controller : str
        The controller's name.

    Returns
    -------
    dict of str to float
        steps_done, fell, last_outside_band, max_abs_v_theta, max_abs_theta_after_skip,
        M_R_hat, L_r_hat, x_wm_end, skipped (the readings a sensor set's EKF skipped).
    """
    pr = prepare(sc, controller)
    s = Summary()
    _lib().sbr_rollout(ctypes.byref(pr.cfg), _ptr(pr.x0), _ptr(pr.xa0), _ptr(pr.P0),
                       None, None, None, None, None, None, ctypes.byref(s))
    return _as_dict(s)


def simulate_batch(preps: list[Prepared], n_threads: int = 2) -> list[dict[str, float]]:
    """Summaries of many independent runs, spread over threads in C.

    Parameters
    ----------
    preps : list of Prepared
        The runs (:func:`prepare`).
    n_threads : int, optional
        C threads (1-64).

    Returns
    -------
    list of dict
        One summary per run, as :func:`summarize` returns it.
    """
    n, big = len(preps), sensing.MAX_NXA
    cfgs = (Cfg * n)(*[p.cfg for p in preps])
    x0 = np.ascontiguousarray(np.stack([p.x0 for p in preps]))
    xa0, P0 = np.zeros((n, big)), np.zeros((n, big * big))  # rollout.c's strides
    for i, p in enumerate(preps):
        xa0[i, :len(p.xa0)] = p.xa0
        P0[i, :p.P0.size] = p.P0.ravel(order="F")
    sums = (Summary * n)()
    n_threads = max(1, min(int(n_threads), 64))  # the C driver runs at most 64 threads
    if _lib().sbr_rollout_batch(n, cfgs, _ptr(x0), _ptr(xa0), _ptr(P0), sums, n_threads):
        raise RuntimeError("could not start the rollout threads")
    return [_as_dict(s) for s in sums]
