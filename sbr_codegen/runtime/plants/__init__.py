"""Plants: whatever advances the true state one controller period given the held voltages.

A plant plugs into the compiled rollout (``runtime/csrc/rollout.c``) as an ``sbr_plant``:
a C step function ``step(ctx, x, u, d, Ts, x_next)``, an optional ``reset(ctx, x0)`` run
before the first period, and a per-run context (one per run, so batches on threads share
nothing mutable). The controllers and the EKF only ever see the six states the plant
writes (the paper's x, Eqs 20-22), so every controller runs on every plant. Two kinds:

- :mod:`.generated`: the generated models of ``generated/manifest.json`` (paper,
  lagrangian, lagrangian_relative), ``substeps`` x ``<prefix>_rk4_step`` per period;
- :mod:`.inductance`: the paper's model with the motors' inductance (paper_inductance),
  eight states of which it reports the six, its substeps set by the currents' time
  constant;
- :mod:`.mujoco`: the MuJoCo twin (3-D rigid bodies, wheel-floor contact with friction,
  DC motors between chassis and wheels), its MJCF written from p by :mod:`.mjcf`, stepped
  in C against MuJoCo's C API (the ``mujoco`` extra).

A scenario selects one by ``[simulation] model``; :func:`make` builds the plant of one run.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sbr_codegen.runtime.manifest import MODELS

#: The engine plants (beyond the generated models of the manifest).
ENGINES: tuple[str, ...] = ("mujoco",)
#: The plant registry: every selectable plant, the generated models, then the engines.
REGISTRY: tuple[str, ...] = (*MODELS, *ENGINES)


def engine_missing(name: str) -> str | None:
    """Why an engine plant cannot run here.

    Parameters
    ----------
    name : str
        A plant of :data:`REGISTRY`.

    Returns
    -------
    str or None
        One line naming the extra to install, or None if it can run (or is generated).
    """
    if name == "mujoco":
        from sbr_codegen.runtime.plants import mujoco

        return mujoco.missing()
    return None


def steps_per_period(sc: Any) -> int:
    """Plant steps per controller period.

    Parameters
    ----------
    sc : Scenario
        The scenario (its plant model, substeps, Ts and ``[mujoco]`` timestep).

    Returns
    -------
    int
        The RK4 substeps of a generated model (paper_inductance: as many as its currents'
        time constant needs), or Ts / timestep MuJoCo steps (a whole number by the
        scenario's rules).
    """
    if sc.simulation.model == "mujoco":
        from sbr_codegen.runtime.plants import mujoco

        return mujoco.steps_per_period(sc)
    if sc.simulation.model == "paper_inductance":
        from sbr_codegen.runtime.plants import inductance

        return inductance.steps_per_period(sc)
    return sc.simulation.substeps


def make(sc: Any, p: np.ndarray) -> Any:
    """The plant of one run.

    Parameters
    ----------
    sc : Scenario
        The scenario (its ``[simulation] model``).
    p : numpy.ndarray
        The plant's true parameters.

    Returns
    -------
    object
        An object whose ``c`` is the ``sbr_plant`` struct the rollout calls and which keeps
        its buffers alive.
    """
    if sc.simulation.model in ENGINES:
        from sbr_codegen.runtime.plants import mujoco

        return mujoco.plant(sc, p)
    if sc.simulation.model == "paper_inductance":
        from sbr_codegen.runtime.plants import inductance

        return inductance.plant(sc, p)
    from sbr_codegen.runtime.plants import generated

    return generated.plant(sc.simulation.model, p, sc.simulation.substeps)
