"""Scenario files (TOML): the paper's seven cases over one shared defaults file.

A scenario is ``defaults.toml`` overlaid with a case file. Every key is validated
(unknown keys, wrong types, non-finite or non-physical values); an error is one line
naming the file, the key, the value and what is allowed (:class:`ScenarioError`).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

CONTROLLERS = ("ESMC", "SMC")
GAIN_KEYS = ("K_theta", "a_theta", "K_delta", "a_delta")
STATE_KEYS = ("theta_p", "theta_p_dot", "x_wm", "x_wm_dot", "delta", "delta_dot")
MODELS = ("paper", "lagrangian", "lagrangian_relative")


class ScenarioError(ValueError):
    """A bad scenario: the message is one line naming file, key, value and what is allowed."""


def _pos(v: float) -> bool:
    return v > 0


def _nonneg(v: float) -> bool:
    return v >= 0


# section -> key -> (type, check, what is allowed)
_NUM = (int, float)
SCHEMA: dict[str, dict[str, tuple]] = {
    "case": {"number": (int, lambda v: 1 <= v, "an integer >= 1"),
             "title": (str, None, "a string")},
    "rider": {"M_R": (_NUM, _nonneg, "a mass >= 0 kg"), "L_r": (_NUM, _nonneg, "a height >= 0 m")},
    "simulation": {
        "Ts": (_NUM, _pos, "a sampling time > 0 s"),
        "substeps": (int, lambda v: v >= 1, "an integer >= 1"),
        "duration": (_NUM, _pos, "a duration > 0 s"),
        "model": (str, lambda v: v in MODELS, f"one of {', '.join(MODELS)}"),
        "settle_band": (_NUM, _pos, "a band > 0 rad"),
        "skip": (_NUM, _nonneg, "a time >= 0 s"),
    },
    "initial": {k: (_NUM, None, "a number") for k in STATE_KEYS},
    "reference": {"delta_amplitude": (_NUM, None, "a number (rad)"),
                  "delta_frequency": (_NUM, _nonneg, "a frequency >= 0 Hz")},
    "ekf": {"P0_diag": (list, 8, "a list of 8 variances > 0"),
            "Q_diag": (list, 8, "a list of 8 variances >= 0"),
            "R_diag": (list, 6, "a list of 6 variances > 0"),
            # Full matrices, instead of the diagonals:
            "P0": ("matrix", 8, "a symmetric positive-definite 8x8 matrix"),
            "Q": ("matrix", 8, "a symmetric positive-semidefinite 8x8 matrix"),
            "R": ("matrix", 6, "a symmetric positive-definite 6x6 matrix")},
    "realism": {
        "noise_std": (list, 6, "a list of 6 standard deviations >= 0"),
        "seed": (int, _nonneg, "an integer >= 0"),
        "saturation": (bool, None, "true or false"),
        "v_max": (_NUM, _pos, "a voltage > 0 V"),
        "disturbance_f_dp": (_NUM, None, "a force (N)"),
        "disturbance_f_dl": (_NUM, None, "a force (N)"),
        "disturbance_f_dr": (_NUM, None, "a force (N)"),
        "disturbance_start": (_NUM, _nonneg, "a time >= 0 s"),
        "disturbance_duration": (_NUM, _nonneg, "a duration >= 0 s"),
    },
}
_LIST_MIN = {"P0_diag": _pos, "Q_diag": _nonneg, "R_diag": _pos, "noise_std": _nonneg}


@dataclass(frozen=True)
class Scenario:
    """A validated scenario; ``paper`` holds what the article reports for it (may be empty)."""

    name: str
    case: int | None
    title: str
    M_R: float
    L_r: float
    gains: dict[str, np.ndarray]  # controller -> (K_theta, a_theta, K_delta, a_delta)
    sim: dict[str, Any]
    x0: np.ndarray
    reference: dict[str, float]
    P0: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    realism: dict[str, Any]
    paper: dict[str, Any]

    @property
    def n_steps(self) -> int:
        return int(round(self.sim["duration"] / self.sim["Ts"]))

    def with_changes(self, **sim: Any) -> Scenario:
        """A copy with simulation settings replaced (e.g. a shorter duration), re-validated."""
        merged = dict(self.sim, **sim)
        for key, value in sim.items():
            _check_value(self.name, "simulation", key, value)
        return Scenario(**{**self.__dict__, "sim": merged})


def _fail(fname: str, key: str, value: Any, allowed: str) -> None:
    raise ScenarioError(f"{fname}: {key} = {value!r} is not allowed; expected {allowed}")


def _check_value(fname: str, section: str, key: str, value: Any) -> None:
    spec = SCHEMA[section].get(key)
    if spec is None:
        known = ", ".join(SCHEMA[section])
        raise ScenarioError(f"{fname}: unknown key {section}.{key}; known keys: {known}")
    typ, check, allowed = spec
    where = f"{section}.{key}"
    if typ == "matrix":
        _check_matrix(fname, where, value, check, allowed, semidefinite=key == "Q")
        return
    if typ is list:
        if not isinstance(value, list) or len(value) != check:
            _fail(fname, where, value, allowed)
        for v in value:
            if isinstance(v, bool) or not isinstance(v, _NUM) or not math.isfinite(v) \
                    or not _LIST_MIN[key](v):
                _fail(fname, where, value, allowed)
        return
    bad_type = isinstance(value, bool) and typ is not bool or not isinstance(value, typ)
    if bad_type or (isinstance(value, float) and not math.isfinite(value)):
        _fail(fname, where, value, allowed)
    if check is not None and not check(value):
        _fail(fname, where, value, allowed)


def _check_matrix(fname: str, where: str, value: Any, n: int, allowed: str,
                  semidefinite: bool) -> None:
    rows_ok = isinstance(value, list) and len(value) == n and all(
        isinstance(r, list) and len(r) == n and all(
            isinstance(v, _NUM) and not isinstance(v, bool) for v in r) for r in value)
    if not rows_ok:
        _fail(fname, where, "<not an n x n table of numbers>", allowed)
    m = np.array(value, dtype=float)
    if not np.isfinite(m).all():
        _fail(fname, where, "<non-finite entries>", allowed)
    if not np.allclose(m, m.T, rtol=0, atol=1e-12 * max(1.0, np.abs(m).max())):
        _fail(fname, where, "<a non-symmetric matrix>", allowed)
    low = np.linalg.eigvalsh(m).min()
    if low < 0 or (low == 0 and not semidefinite):
        _fail(fname, where, f"<a matrix with smallest eigenvalue {low:.3g}>", allowed)


def _covariance(ekf: dict, key: str) -> np.ndarray:
    """The full matrix if the scenario gives one, else the diagonal (defaults.toml)."""
    full = ekf.get(key)
    return np.array(full, dtype=float) if full is not None else np.diag(ekf[f"{key}_diag"])


def _read(path: Path | Any) -> dict:
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path.name}: not valid TOML ({exc})") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot be read ({exc.strerror})") from None


def _merge(fname: str, base: dict, over: dict) -> dict:
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in base.items()}
    for section, table in over.items():
        if section == "paper":
            out["paper"] = dict(table)
            continue
        if section == "gains":
            if not isinstance(table, dict):
                raise ScenarioError(f"{fname}: [gains] must be a table of controllers")
            for ctrl, g in table.items():
                if ctrl not in CONTROLLERS:
                    raise ScenarioError(f"{fname}: unknown key gains.{ctrl}; "
                                        f"known keys: {', '.join(CONTROLLERS)}")
                for key, value in g.items():
                    if key not in GAIN_KEYS:
                        raise ScenarioError(f"{fname}: unknown key gains.{ctrl}.{key}; "
                                            f"known keys: {', '.join(GAIN_KEYS)}")
                    if isinstance(value, bool) or not isinstance(value, _NUM) \
                            or not math.isfinite(value) or value <= 0:
                        _fail(fname, f"gains.{ctrl}.{key}", value, "a number > 0")
            out.setdefault("gains", {}).update(table)
            continue
        if section not in SCHEMA:
            known = ", ".join([*SCHEMA, "gains", "paper"])
            raise ScenarioError(f"{fname}: unknown section [{section}]; known: {known}")
        if not isinstance(table, dict):
            raise ScenarioError(f"{fname}: [{section}] must be a table")
        for key, value in table.items():
            _check_value(fname, section, key, value)
        out.setdefault(section, {}).update(table)
    return out


def defaults_path() -> Any:
    return resources.files("sbr_codegen.scenarios") / "defaults.toml"


def case_path(n: int) -> Any:
    return resources.files("sbr_codegen.scenarios") / f"case{n}.toml"


def load(path: Path | Any) -> Scenario:
    """Load and validate a scenario file (over the shared defaults)."""
    fname = getattr(path, "name", str(path))
    data = _merge("defaults.toml", {}, _read(defaults_path()))
    data = _merge(fname, data, _read(path))
    for section in ("rider", "gains"):
        if section not in data:
            raise ScenarioError(f"{fname}: missing [{section}] (the true rider and the gains)")
    for ctrl in CONTROLLERS:
        missing = [k for k in GAIN_KEYS if k not in data["gains"].get(ctrl, {})]
        if missing:
            raise ScenarioError(f"{fname}: gains.{ctrl} lacks {', '.join(missing)}")
    for key in ("M_R", "L_r"):
        if key not in data["rider"]:
            raise ScenarioError(f"{fname}: rider.{key} is missing")
    case = data.get("case", {})
    return Scenario(
        name=fname.removesuffix(".toml"),
        case=case.get("number"),
        title=case.get("title", fname),
        M_R=float(data["rider"]["M_R"]),
        L_r=float(data["rider"]["L_r"]),
        gains={c: np.array([float(data["gains"][c][k]) for k in GAIN_KEYS]) for c in CONTROLLERS},
        sim=dict(data["simulation"]),
        x0=np.array([float(data["initial"][k]) for k in STATE_KEYS]),
        reference={k: float(v) for k, v in data["reference"].items()},
        P0=_covariance(data["ekf"], "P0"),
        Q=_covariance(data["ekf"], "Q"),
        R=_covariance(data["ekf"], "R"),
        realism=dict(data["realism"]),
        paper=dict(data.get("paper", {})),
    )


def load_case(n: int) -> Scenario:
    if not 1 <= n <= 7:
        raise ScenarioError(f"--case {n} is not allowed; expected a case number 1-7")
    return load(case_path(n))
