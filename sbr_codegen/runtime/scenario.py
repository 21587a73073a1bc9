"""Scenario files (TOML): the paper's seven cases over one shared defaults file.

A scenario is ``scenarios/defaults.toml`` overlaid with a case file. Each section is a
frozen dataclass below; its fields carry their validation rule, so the schema (known
keys, types, allowed values) is read off the dataclasses, never typed twice. An error is
one line naming the file, the key, the value and what is allowed (:class:`ScenarioError`).

Keys are unique across sections, so ``Scenario.with_changes(duration=2.0, M_R=250.0)``
changes any setting by name and re-validates it.

Text is validated as text before it is parsed (:mod:`sbr_codegen.runtime.textfile`),
and names and values quoted in a refusal are shortened (``show``, ``name``), so every
refusal is one short line. Keys that constrain each other (the duration and Ts, the yaw
reference and Ts) are checked together (:func:`_consistent`); the work a scenario asks
for is checked against its ``[limits]`` by :mod:`sbr_codegen.runtime.limits` before
anything runs.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from sbr_codegen.runtime.controllers import KNOWN, PAPER
from sbr_codegen.runtime.manifest import INPUT_NAMES, STATE_NAMES
from sbr_codegen.runtime.plants import ENGINES, engine_missing
from sbr_codegen.runtime.plants import NAMES as PLANTS
from sbr_codegen.runtime.textfile import TextError, name, read_toml, show

#: The paper's two controllers (Tables 1-6); every selectable one: ``controllers.KNOWN``.
CONTROLLERS = PAPER
N_XA = len(STATE_NAMES) + 2  # the EKF's state: x + (M_R, L_r)
C_INT_MAX = 2**31 - 1  # the C rollout counts steps and substeps in an int
MAX_TEXT = 1000  # characters of a text setting (a title, the paper's statement)
TEXT = f"one line of at most {MAX_TEXT} printable characters"


class ScenarioError(ValueError):
    """A bad scenario: the message is one line naming file, key, value and what is allowed."""


@dataclass(frozen=True)
class Rule:
    """How one key is validated: its kind, an extra check and the words for what is allowed."""

    kind: str  # number | integer | flag | text | names | vector | matrix
    allowed: str
    check: Callable[[Any], bool] | None = None
    size: int = 0  # vector length / matrix order


def _key(kind: str, allowed: str, check: Callable[[Any], bool] | None = None, size: int = 0,
         optional: bool = False):
    meta = {"rule": Rule(kind, allowed, check, size)}
    return field(default=None, metadata=meta) if optional else field(metadata=meta)


def _pos(v: float) -> bool:
    return v > 0


def _nonneg(v: float) -> bool:
    return v >= 0


def _any(v: float) -> bool:
    return True


def _c_int(v: int) -> bool:
    return 1 <= v <= C_INT_MAX


# ----------------------------------------------------------------------------- sections
@dataclass(frozen=True)
class Case:
    """[case]: which of the paper's cases this is."""

    number: int | None = _key("integer", "an integer >= 1", lambda v: v >= 1, optional=True)
    title: str | None = _key("text", TEXT, optional=True)


@dataclass(frozen=True)
class Rider:
    """[rider]: the true rider (the controllers never see it)."""

    M_R: float = _key("number", "a mass >= 0 kg", _nonneg)
    L_r: float = _key("number", "a height >= 0 m", _nonneg)


@dataclass(frozen=True)
class Simulation:
    """[simulation]: time grid, integrators (plant, EKF prediction), plant, the settling
    band of the metrics and the controllers to run."""

    Ts: float = _key("number", "a sampling time > 0 s", _pos)
    substeps: int = _key("integer", f"an integer >= 1 (at most {C_INT_MAX})", _c_int)
    ekf_substeps: int = _key("integer", f"an integer >= 1 (at most {C_INT_MAX})", _c_int)
    duration: float = _key("number", "a duration > 0 s", _pos)
    model: str = _key("text", f"one of {', '.join(PLANTS)}", lambda v: v in PLANTS)
    settle_band: float = _key("number", "a band > 0 rad", _pos)
    skip: float = _key("number", "a time >= 0 s", _nonneg)
    controllers: tuple[str, ...] = _key(
        "names", f"a list of distinct controllers out of {', '.join(KNOWN)}", KNOWN.__contains__)


#: [initial]: the initial state, one key per state in STATE_NAMES order (theta_p, ...).
Initial = dataclasses.make_dataclass(
    "Initial", [(n, float, _key("number", "a number", _any)) for n in STATE_NAMES],
    frozen=True, namespace={"__module__": __name__})


@dataclass(frozen=True)
class Reference:
    """[reference]: theta_Pd = 0; delta_d = delta_amplitude sin(2 pi delta_frequency t)."""

    delta_amplitude: float = _key("number", "a number (rad)", _any)
    delta_frequency: float = _key("number", "a frequency >= 0 Hz", _nonneg)


@dataclass(frozen=True, eq=False)
class Ekf:
    """[ekf]: initial covariance, process and measurement noise (full matrices, or their
    diagonals as ``P0_diag``, ``Q_diag``, ``R_diag``)."""

    P0: np.ndarray = _key("matrix", "a symmetric positive-definite 8x8 matrix", size=N_XA)
    Q: np.ndarray = _key("matrix", "a symmetric positive-semidefinite 8x8 matrix", size=N_XA)
    R: np.ndarray = _key("matrix", "a symmetric positive-definite 6x6 matrix",
                         size=len(STATE_NAMES))


#: The diagonal forms of the [ekf] matrices: key -> (matrix, rule of the entries).
EKF_DIAGONALS = {"P0_diag": ("P0", Rule("vector", "a list of 8 variances > 0", _pos, N_XA)),
                 "Q_diag": ("Q", Rule("vector", "a list of 8 variances >= 0", _nonneg, N_XA)),
                 "R_diag": ("R", Rule("vector", "a list of 6 variances > 0", _pos,
                                      len(STATE_NAMES)))}


@dataclass(frozen=True)
class Realism:
    """[realism]: measurement noise, voltage saturation and a disturbance pulse."""

    noise_std: tuple[float, ...] = _key("vector", "a list of 6 standard deviations >= 0",
                                        _nonneg, len(STATE_NAMES))
    seed: int = _key("integer", "an integer >= 0", _nonneg)
    saturation: bool = _key("flag", "true or false")
    v_max: float = _key("number", "a voltage > 0 V", _pos)
    disturbance_f_dp: float = _key("number", "a force (N)", _any)
    disturbance_f_dl: float = _key("number", "a force (N)", _any)
    disturbance_f_dr: float = _key("number", "a force (N)", _any)
    disturbance_start: float = _key("number", "a time >= 0 s", _nonneg)
    disturbance_duration: float = _key("number", "a duration >= 0 s", _nonneg)


#: [lqr]: Bryson's rule, Q = diag(1 / max_state^2), R = diag(1 / max_input^2), one
#: ``max_<name>`` per state and input; and the grid of ELQR's gain table (runtime/lqr.py).
#: A weight 1/max^2 must be a finite non-zero number; a table node is one LQR design.
Lqr = dataclasses.make_dataclass(
    "Lqr", [*((f"max_{n}", float, _key("number", "a maximum deviation from 1e-150 to 1e150",
                                        lambda v: 1e-150 <= v <= 1e150))
              for n in (*STATE_NAMES, *INPUT_NAMES)),
            ("schedule_M_R_max", float, _key("number", "a mass > 0 kg", _pos)),
            ("schedule_L_r_max", float, _key("number", "a height > 0 m", _pos)),
            ("schedule_n_M_R", int, _key("integer", "an integer 2-500", lambda v: 2 <= v <= 500)),
            ("schedule_n_L_r", int, _key("integer", "an integer 2-500", lambda v: 2 <= v <= 500))],
    frozen=True, namespace={"__module__": __name__})


@dataclass(frozen=True)
class Limits:
    """[limits]: the most work and memory one command may take; estimated before anything
    runs (:mod:`sbr_codegen.runtime.limits`), refused beyond (defaults.toml gives each
    default's reason; a scenario may raise them deliberately)."""

    max_steps_per_run: int = _key("integer", f"an integer >= 1 (at most {C_INT_MAX})", _c_int)
    max_substeps_per_run: int = _key("integer", "an integer >= 1", lambda v: v >= 1)
    max_steps_per_command: int = _key("integer", "an integer >= 1", lambda v: v >= 1)
    max_memory_gb: float = _key("number", "a memory size > 0 GB", _pos)
    max_grid_points: int = _key("integer", "an integer >= 1", lambda v: v >= 1)


def _one_of(*names: str) -> Callable[[Any], bool]:
    return lambda v: v in names


@dataclass(frozen=True)
class Mujoco:
    """[mujoco]: the MuJoCo twin's modelling choices (runtime/plants/mjcf.py writes them
    into the MJCF; defaults.toml gives each one's reason). Used when model = "mujoco"."""

    timestep: float = _key("number", "a MuJoCo step > 0 s that divides Ts", _pos)
    integrator: str = _key("text", "one of Euler, RK4, implicit, implicitfast",
                           _one_of("Euler", "RK4", "implicit", "implicitfast"))
    cone: str = _key("text", "one of pyramidal, elliptic", _one_of("pyramidal", "elliptic"))
    impratio: float = _key("number", "a ratio >= 1", lambda v: v >= 1)
    noslip_iterations: int = _key("integer", "an integer 0-1000", lambda v: 0 <= v <= 1000)
    solver: str = _key("text", "one of PGS, CG, Newton", _one_of("PGS", "CG", "Newton"))
    iterations: int = _key("integer", "an integer 1-10000", lambda v: 1 <= v <= 10000)
    tolerance: float = _key("number", "a tolerance >= 0", _nonneg)
    contact: str = _key("text", "one of frictionless, frictional, torsional, rolling",
                        _one_of("frictionless", "frictional", "torsional", "rolling"))
    friction: tuple[float, ...] = _key("vector", "a list of 3 coefficients >= 0 (sliding, "
                                       "torsional [m], rolling [m])", _nonneg, 3)
    solref: tuple[float, ...] = _key("vector", "a list of 2 numbers > 0 (time constant [s], "
                                     "damping ratio)", _pos, 2)
    solimp: tuple[float, ...] = _key("vector", "a list of 5 numbers > 0 (d0, dwidth, width "
                                     "[m], midpoint, power)", _pos, 5)
    wheel_geom: str = _key("text", "one of sphere, cylinder", _one_of("sphere", "cylinder"))
    wheel_half_width: float = _key("number", "a half width > 0 m", _pos)
    yaw_inertia_factor: float = _key("number", "a factor > 0", _pos)
    roll_inertia_factor: float = _key("number", "a factor > 0", _pos)


def _claim(allowed: str = "a number (the paper's value)"):
    return _key("number", allowed, _any, optional=True)


@dataclass(frozen=True)
class Paper:
    """[paper]: what the article reports for a case, each key cited in the case file with
    the table or figure it comes from (None: the paper reports nothing for this case)."""

    statement: str | None = _key("text", TEXT, optional=True)
    smc_stable: bool | None = _key("flag", "true or false", optional=True)
    esmc_stable: bool | None = _key("flag", "true or false", optional=True)
    # Tables 1-6: maximum difference between the ESMC and SMC runs.
    max_theta_p_difference: float | None = _claim()
    max_delta_difference: float | None = _claim()
    x_wm_difference_at_end: float | None = _claim()
    max_x_wm_dot_difference: float | None = _claim()
    initial_v_theta_difference: float | None = _claim()
    v_theta_difference_at_0_01s: float | None = _claim()
    esmc_v_theta_initial: float | None = _claim()
    smc_v_theta_initial: float | None = _claim()
    # Case 6 text: "oscillations come to a halt after 0.01 seconds (ESMC), 0.04 seconds (SMC)".
    esmc_oscillation_end: float | None = _claim()
    smc_oscillation_end: float | None = _claim()
    # Figs 16-17 (Results text): the EKF's convergence.
    ekf_M_R_fraction_at_0_5s: float | None = _claim()
    ekf_L_r_fraction_at_0_5s: float | None = _claim()
    ekf_convergence_time: float | None = _claim()
    ekf_L_r_overshoot_pct: float | None = _claim()
    # Fig 29: sensitivity to the rider at low gains.
    fig29_smc_unstable_M_R: float | None = _claim()
    fig29_smc_unstable_L_r: float | None = _claim()
    fig29_esmc_stable_up_to_M_R: float | None = _claim()
    # Table 7, "Proposed Work" row (ESMC).
    table7_initial_tilt: float | None = _claim()
    table7_max_deflection: float | None = _claim()
    table7_ss_error: float | None = _claim()
    table7_settling_time: float | None = _claim()
    table7_undershoot: float | None = _claim()
    table7_v_initial: float | None = _claim()
    table7_v_max: float | None = _claim()

    def claims(self) -> dict[str, Any]:
        """The keys the paper reports for this case (those that are not None)."""
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}


SECTIONS: dict[str, type] = {"case": Case, "rider": Rider, "simulation": Simulation,
                             "initial": Initial, "reference": Reference, "ekf": Ekf,
                             "realism": Realism, "lqr": Lqr, "limits": Limits, "paper": Paper,
                             "mujoco": Mujoco}
#: The rule of every gain of a [gains.<controller>] table.
GAIN_RULE = Rule("number", "a number > 0", _pos)
#: Every settable key -> its section (keys are unique across sections).
KEY_SECTION: dict[str, str] = {f.name: s for s, cls in SECTIONS.items()
                               for f in dataclasses.fields(cls) if s not in ("case", "paper")}


def rules(section: str) -> dict[str, Rule]:
    """The accepted keys of ``section`` and their rules (read off its dataclass; the
    gains of ``gains.<controller>`` share one rule; ``gains``: every settable gain)."""
    head, _, ctrl = section.partition(".")
    if head == "gains":
        names = KNOWN[ctrl].gain_names if ctrl else [
            n for c in KNOWN.values() if not c.designed for n in c.gain_names]
        return dict.fromkeys(names, GAIN_RULE)
    out = {f.name: f.metadata["rule"] for f in dataclasses.fields(SECTIONS[section])}
    if section == "ekf":
        out.update({k: r for k, (_, r) in EKF_DIAGONALS.items()})
    return out


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated scenario; ``paper`` holds what the article reports for it."""

    name: str
    case: Case
    rider: Rider
    gains: Mapping[str, np.ndarray]  # controller -> its set gains (SMC: K_theta, a_theta, ...)
    simulation: Simulation
    initial: Initial
    reference: Reference
    ekf: Ekf
    realism: Realism
    lqr: Lqr
    limits: Limits
    paper: Paper
    mujoco: Mujoco
    file: str = ""  # the file name it was read from, for refusals

    @property
    def source(self) -> str:
        """Where the scenario comes from, as a refusal names it (its file)."""
        return self.file or self.name

    def __post_init__(self):
        for c in self.simulation.controllers:
            if not KNOWN[c].designed and c not in self.gains:
                raise ScenarioError(f"{self.source}: controller {c} has no [gains.{c}] "
                                    f"({', '.join(KNOWN[c].gain_names)})")

    @property
    def title(self) -> str:
        return self.case.title or self.name

    @property
    def x0(self) -> np.ndarray:
        return np.array([getattr(self.initial, k) for k in STATE_NAMES], dtype=float)

    @property
    def n_steps(self) -> int:
        return int(round(self.simulation.duration / self.simulation.Ts))

    def with_changes(self, origin: str | None = None, /, **changes: Any) -> Scenario:
        """A copy with settings replaced by key (e.g. duration, M_R, R), re-validated;
        ``origin`` names where the changes come from in a refusal (e.g. "--duration 5")."""
        where = self.source if origin is None else f"{self.source} with {origin}"
        by_section: dict[str, dict[str, Any]] = {}
        for key, value in changes.items():
            section = KEY_SECTION.get(key)
            if section is None:
                raise ScenarioError(f"{where}: unknown setting {show(key)}; known: "
                                    f"{', '.join(KEY_SECTION)}")
            by_section.setdefault(section, {})[key] = _checked(where, section, key, value)
        out = dataclasses.replace(self, **{
            s: dataclasses.replace(getattr(self, s), **v) for s, v in by_section.items()})
        _consistent(where, out)
        return out

    def with_gains(self, controller: str, gains: np.ndarray) -> Scenario:
        """A copy with one controller's set gains replaced (each > 0)."""
        g = np.asarray(gains, dtype=float)
        n = len(KNOWN[controller].gain_names)
        if g.shape != (n,) or not (np.isfinite(g).all() and (g > 0).all()):
            raise ScenarioError(f"{self.source}: gains.{controller} = {show(g.tolist())} is not "
                                f"allowed; expected {n} numbers > 0")
        return dataclasses.replace(self, gains={**self.gains, controller: g})


# ----------------------------------------------------------------------------- checks
def _fail(fname: str, key: str, value: Any, allowed: str, said: str | None = None) -> None:
    """Refuse ``key = value`` (or what ``said`` describes) naming what is allowed."""
    lead = f"{fname}: " if fname else ""
    raise ScenarioError(f"{lead}{key} = {said or show(value)} is not allowed; expected {allowed}")


def _as_float(v: Any) -> float | None:
    """``v`` as a float if it is a number (not a bool); integers past the float range
    become infinite, so the finiteness rule refuses them."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    try:
        return float(v)
    except OverflowError:
        return math.inf


def _is_number(v: Any) -> bool:
    f = _as_float(v)
    return f is not None and math.isfinite(f)


def _is_text(v: Any) -> bool:
    return isinstance(v, str) and len(v) <= MAX_TEXT and v.isprintable()


def check_setting(section: str, key: str, value: Any) -> Any:
    """``value`` validated by the rule of ``section.key`` (the command line's arguments go
    through here: one rule per setting, whether it comes from a file or an option)."""
    return _checked("", section, key, value)


def _checked(fname: str, section: str, key: str, value: Any) -> Any:
    """The validated (and converted) value of ``section.key``."""
    rule = rules(section).get(key)
    if rule is None:
        lead = f"{fname}: " if fname else ""
        raise ScenarioError(f"{lead}unknown key {section}.{name(key)}; known keys: "
                            f"{', '.join(rules(section))}")
    where = f"{section}.{key}"
    if rule.kind == "matrix":
        return _matrix(fname, where, value, rule, semidefinite=key == "Q")
    if rule.kind == "names":
        if not (isinstance(value, list | tuple) and value and len(set(value)) == len(value)
                and all(isinstance(v, str) and rule.check(v) for v in value)):
            _fail(fname, where, value, rule.allowed)
        return tuple(value)
    if rule.kind == "vector":
        if isinstance(value, np.ndarray):
            value = value.tolist()
        if not (isinstance(value, list | tuple) and len(value) == rule.size
                and all(_is_number(v) and rule.check(v) for v in value)):
            _fail(fname, where, value, rule.allowed)
        return tuple(float(v) for v in value)
    ok = {"number": _is_number(value),
          "integer": isinstance(value, int) and not isinstance(value, bool)
          and -2**63 <= value < 2**63,  # TOML's integers are 64-bit
          "flag": isinstance(value, bool), "text": _is_text(value)}[rule.kind]
    if not ok or (rule.check is not None and not rule.check(value)):
        _fail(fname, where, value, rule.allowed)
    return float(value) if rule.kind == "number" else value


def _matrix(fname: str, where: str, value: Any, rule: Rule, semidefinite: bool) -> np.ndarray:
    n = rule.size
    if isinstance(value, np.ndarray):
        value = value.tolist()
    rows_ok = isinstance(value, list) and len(value) == n and all(
        isinstance(r, list) and len(r) == n and all(_as_float(v) is not None for v in r)
        for r in value)
    if not rows_ok:
        _fail(fname, where, value, rule.allowed, f"<not an {n} x {n} table of numbers>")
    m = np.array([[_as_float(v) for v in r] for r in value], dtype=float)
    if not np.isfinite(m).all():
        _fail(fname, where, value, rule.allowed, "<non-finite entries>")
    scale = float(np.abs(m).max())
    if not np.allclose(m, m.T, rtol=0, atol=1e-12 * max(1.0, scale)):
        _fail(fname, where, value, rule.allowed, "<a non-symmetric matrix>")
    low = float(np.linalg.eigvalsh(m / scale).min()) * scale if scale > 0 else 0.0
    if low < 0 or (low == 0 and not semidefinite):
        _fail(fname, where, value, rule.allowed,
              f"<a matrix with smallest eigenvalue {low:.3g}>")
    return m


def _consistent(fname: str, sc: Scenario) -> None:
    """Rules between keys: at least one sampling period, a yaw reference Ts can sample
    (below the Nyquist frequency 1/(2 Ts)) whose derivatives are finite numbers."""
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
    w = 2 * math.pi * ref.delta_frequency
    if not math.isfinite(w * w * max(abs(ref.delta_amplitude), 1.0)):
        raise ScenarioError(
            f"{fname}: reference.delta_amplitude = {ref.delta_amplitude:g} rad is not allowed "
            f"at {ref.delta_frequency:g} Hz; expected a yaw reference whose acceleration "
            "A (2 pi f)^2 is a finite number")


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


# ----------------------------------------------------------------------------- loading
def _read(path: Path | Any) -> dict:
    try:
        return read_toml(path)
    except TextError as exc:
        raise ScenarioError(str(exc)) from None


def _gains(fname: str, table: Any) -> dict[str, dict[str, float]]:
    if not isinstance(table, dict):
        _fail(fname, "gains", table, "a table of controllers ([gains.ESMC], [gains.SMC], ...)")
    out: dict[str, dict[str, float]] = {}
    settable = [c for c, k in KNOWN.items() if not k.designed]
    for ctrl, g in table.items():
        if ctrl not in settable:
            raise ScenarioError(f"{fname}: unknown key gains.{name(ctrl)}; "
                                f"known keys: {', '.join(settable)}")
        if not isinstance(g, dict):
            _fail(fname, f"gains.{ctrl}", g,
                  f"a table of the gains {', '.join(KNOWN[ctrl].gain_names)} ([gains.{ctrl}])")
        out[ctrl] = {key: _checked(fname, f"gains.{ctrl}", key, value)
                     for key, value in g.items()}
    return out


def _merge(fname: str, base: dict, over: dict) -> dict:
    """``base`` updated with the validated sections of ``over`` ([paper] replaces)."""
    out = {k: {c: dict(g) for c, g in v.items()} if k == "gains" else dict(v)
           for k, v in base.items()}
    for section, table in over.items():
        if section == "gains":
            for ctrl, g in _gains(fname, table).items():
                out.setdefault("gains", {}).setdefault(ctrl, {}).update(g)
            continue
        if section not in SECTIONS:
            known = ", ".join([*SECTIONS, "gains"])
            raise ScenarioError(f"{fname}: unknown section [{name(section)}]; known: {known}")
        if not isinstance(table, dict):
            raise ScenarioError(f"{fname}: [{section}] must be a table")
        checked = {key: _checked(fname, section, key, value) for key, value in table.items()}
        if section == "ekf":  # a diagonal and a full matrix name the same setting
            for key in [k for k in checked if k in EKF_DIAGONALS]:
                checked[EKF_DIAGONALS[key][0]] = np.diag(checked.pop(key))
        if section == "paper":
            out["paper"] = checked
        else:
            out.setdefault(section, {}).update(checked)
    return out


def _build(cls: type, fname: str, section: str, values: dict) -> Any:
    missing = [f.name for f in dataclasses.fields(cls)
               if f.name not in values and f.default is dataclasses.MISSING]
    if missing:
        raise ScenarioError(f"{fname}: {section}.{missing[0]} is missing")
    return cls(**values)


def defaults_path() -> Any:
    return resources.files("sbr_codegen.runtime.scenarios") / "defaults.toml"


def case_path(n: int) -> Any:
    return resources.files("sbr_codegen.runtime.scenarios") / f"case{n}.toml"


def read_defaults(overlay: Path | None = None) -> dict:
    """defaults.toml, validated, with an optional overlay file (``--defaults FILE``, e.g. a
    calibration's calibrated.toml) merged over it under the same rules; an overlay may set
    only the sections of defaults.toml."""
    data = _merge("defaults.toml", {}, _read(defaults_path()))
    if overlay is None:
        return data
    over = _read(overlay)
    fname = name(getattr(overlay, "name", str(overlay)))
    for section in over:
        if section not in data:
            raise ScenarioError(f"{fname}: [{section}] is not a section of defaults.toml; "
                                f"an overlay may set {', '.join(data)}")
    return _merge(fname, data, over)


def load(path: Path | str | Any, defaults: Path | None = None) -> Scenario:
    """Load and validate a scenario file over the shared defaults (and an overlay of them)."""
    path = Path(path) if isinstance(path, str) else path
    fname = name(getattr(path, "name", str(path)))
    data = _merge(fname, read_defaults(defaults), _read(path))
    for section in ("rider", "gains"):
        if section not in data:
            raise ScenarioError(f"{fname}: missing [{section}] (the true rider and the gains)")
    gains = {}
    for ctrl, table in data["gains"].items():
        names = KNOWN[ctrl].gain_names
        missing = [k for k in names if k not in table]
        if missing:
            raise ScenarioError(f"{fname}: gains.{ctrl} lacks {', '.join(missing)}")
        gains[ctrl] = np.array([table[k] for k in names])
    sections = {s: _build(cls, fname, s, data.get(s, {})) for s, cls in SECTIONS.items()}
    sc = Scenario(name=fname.removesuffix(".toml"), gains=gains, file=fname, **sections)
    _consistent(fname, sc)
    return sc


def load_case(n: int, defaults: Path | None = None) -> Scenario:
    """The paper's case ``n`` (1-7), over the defaults (and an overlay of them)."""
    if not 1 <= n <= 7:
        raise ScenarioError(f"case {n} is not one of the paper's cases 1-7")
    return load(case_path(n), defaults)
