"""Scenario files (TOML): a validated, frozen :class:`Scenario` from ``defaults.toml``, an
optional overlay of it and a case or scenario file.

Three concerns, one module each: :mod:`.rules` (how a key is validated, the one-line
:class:`~sbr_codegen.runtime.scenario.rules.ScenarioError`), :mod:`.sections` (one frozen
dataclass per section, whose fields carry their rules: the schema is read off them) and
:mod:`.overlays` (reading and layering the files; the case files are discovered). This
module holds the scenario itself; the rules between keys are :mod:`.consistency`'s.

Keys are unique across sections, so ``Scenario.with_changes(duration=2.0, M_R=250.0)``
changes any setting by name and re-validates it. The work a scenario asks for is checked
against its ``[limits]`` by :mod:`sbr_codegen.runtime.limits` before anything runs.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sbr_codegen.runtime.controllers import REGISTRY
from sbr_codegen.runtime.manifest import STATE_NAMES, params
from sbr_codegen.runtime.scenario.consistency import consistent
from sbr_codegen.runtime.scenario.overlays import (
    case_numbers,
    case_path,
    defaults_path,
    merge,
    read,
    read_defaults,
)
from sbr_codegen.runtime.scenario.rules import Rule, ScenarioError
from sbr_codegen.runtime.scenario.sections import (
    KEY_SECTION,
    SECTIONS,
    Actuators,
    Case,
    Ekf,
    Inductance,
    Initial,
    Limits,
    Lqr,
    Mujoco,
    Realism,
    Reference,
    Rider,
    Robot,
    Sensors,
    Simulation,
    check_setting,
    checked,
    rules,
)
from sbr_codegen.runtime.textfile import name, show

__all__ = ["KEY_SECTION", "SECTIONS", "Rule", "Scenario", "ScenarioError", "case_numbers",
           "case_path", "check_setting", "defaults_path", "load", "load_case", "read_defaults",
           "rules"]


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario: one attribute per section (``sc.simulation.Ts``), the set gains
    per controller, and ``paper``, the case file's ``[paper]`` table passed through as data
    (what the article reports for this case; read by :mod:`sbr_codegen.studies.claims`).
    Made by :func:`load` and :func:`load_case`; the sections' keys are those of the
    scenario reference.

    Parameters
    ----------
    name : str
        The scenario's name (its file's stem).
    case : Case
        ``[case]``.
    robot : Robot
        ``[robot]``, the robot's constants that differ from the table's.
    rider : Rider
        ``[rider]``, the true rider.
    gains : Mapping of str to numpy.ndarray
        Controller -> its set gains (SMC: K_theta, a_theta, K_delta, a_delta).
    simulation : Simulation
        ``[simulation]``.
    initial : Initial
        ``[initial]``.
    reference : Reference
        ``[reference]``.
    ekf : Ekf
        ``[ekf]``.
    realism : Realism
        ``[realism]``.
    sensors : Sensors
        ``[sensors]``, what the EKF reads and how the sensors depart from ideal ones.
    actuators : Actuators
        ``[actuators]``, the motor drivers' dead zone and the motors' dry friction.
    lqr : Lqr
        ``[lqr]``.
    limits : Limits
        ``[limits]``.
    mujoco : Mujoco
        ``[mujoco]``, the MuJoCo twin's modelling choices.
    inductance : Inductance
        ``[inductance]``, how the paper_inductance plant integrates its currents.
    paper : Mapping, optional
        ``[paper]``, passed through as data.
    file : str, optional
        The file name it was read from, for refusals.
    """

    name: str
    case: Case
    robot: Robot
    rider: Rider
    gains: Mapping[str, np.ndarray]
    simulation: Simulation
    initial: Initial
    reference: Reference
    ekf: Ekf
    realism: Realism
    sensors: Sensors
    actuators: Actuators
    lqr: Lqr
    limits: Limits
    mujoco: Mujoco
    inductance: Inductance
    paper: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    file: str = ""

    @property
    def source(self) -> str:
        """Where the scenario comes from, as a refusal names it (its file)."""
        return self.file or self.name

    def __post_init__(self):
        for c in self.simulation.controllers:
            if not REGISTRY[c].designed and c not in self.gains:
                raise ScenarioError(f"{self.source}: controller {c} has no [gains.{c}] "
                                    f"({', '.join(REGISTRY[c].gain_names)})")

    @property
    def title(self) -> str:
        """The case's title, else the scenario's name."""
        return self.case.title or self.name

    @property
    def x0(self) -> np.ndarray:
        """The initial state, shape (6,), in STATE_NAMES order."""
        return np.array([getattr(self.initial, k) for k in STATE_NAMES], dtype=float)

    @property
    def n_steps(self) -> int:
        """The controller periods of a run, round(duration / Ts)."""
        return int(round(self.simulation.duration / self.simulation.Ts))

    def with_changes(self, origin: str | None = None, /, **changes: Any) -> Scenario:
        """A copy with settings replaced by key, re-validated.

        Parameters
        ----------
        origin : str, optional
            Where the changes come from, for a refusal (e.g. "--duration 5").
        **changes : object
            New values by key (unique across sections: ``duration=2.0``, ``M_R=250.0``,
            ``R=...``).

        Returns
        -------
        Scenario
            The copy (ScenarioError, one line, for an unknown key or a value not allowed).
        """
        where = self.source if origin is None else f"{self.source} with {origin}"
        by_section: dict[str, dict[str, Any]] = {}
        for key, value in changes.items():
            section = KEY_SECTION.get(key)
            if section is None:
                raise ScenarioError(f"{where}: unknown setting {show(key)}; known: "
                                    f"{', '.join(KEY_SECTION)}")
            by_section.setdefault(section, {})[key] = checked(where, section, key, value)
        out = dataclasses.replace(self, **{
            s: dataclasses.replace(getattr(self, s), **v) for s, v in by_section.items()})
        consistent(where, out)
        return out

    def robot_overrides(self) -> dict[str, float]:
        """The robot's constants this scenario sets.

        Returns
        -------
        dict of str to float
            ``[robot]``'s set keys, by name.
        """
        return {k: v for k, v in dataclasses.asdict(self.robot).items() if v is not None}

    def robot_params(self) -> np.ndarray:
        """The parameter vector as the controllers and the EKF know it.

        Returns
        -------
        numpy.ndarray
            The robot (``[robot]`` over the table's nominal values) with the nominal rider.
        """
        return params(**self.robot_overrides())

    def plant_params(self, M_R: float | None = None, L_r: float | None = None) -> np.ndarray:
        """The plant's parameter vector: the robot with the true rider.

        Parameters
        ----------
        M_R, L_r : float, optional
            Another rider (a sweep's grid point) instead of ``[rider]``'s.

        Returns
        -------
        numpy.ndarray
            p in PARAM_NAMES order.
        """
        return params(**self.robot_overrides(), M_R=self.rider.M_R if M_R is None else M_R,
                      L_r=self.rider.L_r if L_r is None else L_r)

    def with_robot(self, origin: str | None = None, /, **constants: float) -> Scenario:
        """A copy with robot constants set by name, each validated by its ``[robot]`` rule.

        Parameters
        ----------
        origin : str, optional
            Where they come from, for a refusal.
        **constants : float
            Values by name (e.g. ``K_m=0.12``).

        Returns
        -------
        Scenario
            The copy.
        """
        where = self.source if origin is None else f"{self.source} with {origin}"
        values = {k: checked(where, "robot", k, v) for k, v in constants.items()}
        return dataclasses.replace(self, robot=dataclasses.replace(self.robot, **values))

    def with_gains(self, controller: str, gains: np.ndarray) -> Scenario:
        """A copy with one controller's set gains replaced.

        Parameters
        ----------
        controller : str
            A controller whose gains are set.
        gains : numpy.ndarray
            Its gains in the law's order, each > 0.

        Returns
        -------
        Scenario
            The copy (ScenarioError, one line, for gains not allowed).
        """
        g = np.asarray(gains, dtype=float)
        n = len(REGISTRY[controller].gain_names)
        if g.shape != (n,) or not (np.isfinite(g).all() and (g > 0).all()):
            raise ScenarioError(f"{self.source}: gains.{controller} = {show(g.tolist())} is not "
                                f"allowed; expected {n} numbers > 0")
        return dataclasses.replace(self, gains={**self.gains, controller: g})


def _build(cls: type, fname: str, section: str, values: dict) -> Any:
    missing = [f.name for f in dataclasses.fields(cls)
               if f.name not in values and f.default is dataclasses.MISSING]
    if missing:
        raise ScenarioError(f"{fname}: {section}.{missing[0]} is missing")
    return cls(**values)


def load(path: Path | str | Any, defaults: Path | None = None) -> Scenario:
    """Load and validate a scenario file.

    Parameters
    ----------
    path : path-like or importlib resource
        The scenario (or case) file, laid over the shared defaults.
    defaults : path-like, optional
        An overlay of defaults.toml laid over it first (e.g. ``calibrated.toml``).

    Returns
    -------
    Scenario
        The validated scenario (ScenarioError, one line, for anything wrong).
    """
    path = Path(path) if isinstance(path, str) else path
    fname = name(getattr(path, "name", str(path)))
    data = merge(fname, read_defaults(defaults), read(path))
    for section in ("rider", "gains"):
        if section not in data:
            raise ScenarioError(f"{fname}: missing [{section}] (the true rider and the gains)")
    gains = {}
    for ctrl, table in data["gains"].items():
        names = REGISTRY[ctrl].gain_names
        missing = [k for k in names if k not in table]
        if missing:
            raise ScenarioError(f"{fname}: gains.{ctrl} lacks {', '.join(missing)}")
        gains[ctrl] = np.array([table[k] for k in names])
    sections = {s: _build(cls, fname, s, data.get(s, {})) for s, cls in SECTIONS.items()}
    sc = Scenario(name=fname.removesuffix(".toml"), gains=gains, file=fname,
                  paper=dict(data.get("paper", {})), **sections)
    consistent(fname, sc)
    return sc


def load_case(n: int, defaults: Path | None = None) -> Scenario:
    """A case shipped with the package (the paper's 1-7,
    :func:`~sbr_codegen.runtime.scenario.overlays.case_numbers`).

    Parameters
    ----------
    n : int
        The case number.
    defaults : path-like, optional
        An overlay of defaults.toml (as :func:`load`).

    Returns
    -------
    Scenario
        The case over the defaults (ScenarioError naming the known cases for another n).
    """
    known = case_numbers()
    if n not in known:
        raise ScenarioError(f"case {n} is not one of the paper's cases {known[0]}-{known[-1]}")
    return load(case_path(n), defaults)
