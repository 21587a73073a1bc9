"""A robot's log (issue 23): what it commanded and what its sensors read, one row a sample.

The format (README, "Logs"): CSV, one header row of names, then one row per sample:

- ``t`` [s] first, strictly increasing (uniform or jittered);
- the inputs, ``v_theta`` and ``v_delta`` [V] (or the wheels' ``v_l`` and ``v_r``, turned
  into them by Eqs 50-51: v_theta = v_l + v_r, v_delta = v_l - v_r), the voltages commanded
  at ``t`` and held until the next row;
- the channels of one sensor set under their generated names
  (:func:`sbr_codegen.runtime.sensors.log_columns`), in any order, each in its raw unit
  (an encoder in whole counts since the start): the reading that reached the estimator at
  ``t``. An empty cell is a lost reading (the EKF skips it, as a dropped sample).

Every cell but an empty channel is a finite decimal number. :func:`read` refuses anything
else in one line naming the row (the file's line number, the header being row 1) and the
column, and a log larger than the scenario's ``[limits]`` before it parses a number
(:func:`sbr_codegen.runtime.limits.log_pass`). :func:`rows_text` writes one (``simulate
--log-out``), every number in the shortest text that reads back exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sbr_codegen.runtime import limits
from sbr_codegen.runtime.manifest import INPUT_NAMES
from sbr_codegen.runtime.scenario import Scenario, ScenarioError
from sbr_codegen.runtime.sensors import REGISTRY, sensor_set
from sbr_codegen.runtime.textfile import show

#: The wheels' voltages, accepted instead of INPUT_NAMES (Eqs 50-51).
WHEEL_INPUTS = ("v_l", "v_r")


class LogError(ScenarioError):
    """A log refused: one line naming the file, the row and the column."""


@dataclass(frozen=True)
class Log:
    """A log read and checked.

    Parameters
    ----------
    source : str
        Where it came from (the file, as a refusal names it).
    sensors : str
        The sensor set its channels are.
    t : numpy.ndarray, shape (n,)
        Sample times [s], strictly increasing.
    u : numpy.ndarray, shape (n, 2)
        v_theta, v_delta [V] commanded at each row.
    z : numpy.ndarray, shape (n, m)
        The readings in the set's channel order and raw units; NaN where lost.
    """

    source: str
    sensors: str
    t: np.ndarray
    u: np.ndarray
    z: np.ndarray

    @property
    def valid(self) -> np.ndarray:
        """Where a reading arrived, (n, m) of bool."""
        return np.isfinite(self.z)


def _header(source: str, names: list[str], wanted: str | None) -> tuple[str, list[str]]:
    """The sensor set and the input columns of a header (LogError otherwise)."""
    where = f"{source}: row 1 (the header)"
    if not names or names[0] != "t":
        raise LogError(f"{where}: the first column must be t [s], not {show(names[:1])}")
    seen = set()
    for n in names:
        if n in seen:
            raise LogError(f"{where}: column {show(n)} appears twice")
        seen.add(n)
    inputs = [n for n in (*INPUT_NAMES, *WHEEL_INPUTS) if n in seen]
    if sorted(inputs) not in (sorted(INPUT_NAMES), sorted(WHEEL_INPUTS)):
        raise LogError(f"{where}: the inputs must be {' and '.join(INPUT_NAMES)} or "
                       f"{' and '.join(WHEEL_INPUTS)} [V]; found {show(inputs)}")
    channels = set(names[1:]) - set(inputs)
    candidates = [wanted] if wanted else [k for k, s in REGISTRY.items()
                                          if set(s.channels) == channels]
    if not candidates:  # name the set closest to the columns
        candidates = [max(REGISTRY, key=lambda k: len(set(REGISTRY[k].channels) & channels))]
    s = sensor_set(candidates[0])
    unknown = [n for n in names[1:] if n not in inputs and n not in s.channels]
    missing = [c for c in s.channels if c not in channels]
    if unknown or missing:
        parts = [f"unknown column{'s' * (len(unknown) > 1)} {', '.join(unknown)}"] * bool(unknown)
        parts += [f"missing column{'s' * (len(missing) > 1)} {', '.join(missing)}"] * bool(missing)
        raise LogError(f"{where}: {'; '.join(parts)} for the sensor set {s.name} (its "
                       f"columns: {', '.join(s.channels)})")
    return s.name, inputs


def _cells(source: str, lines: list[str], names: list[str]) -> np.ndarray:
    """The numbers of the data rows (NaN for an empty cell), checked cell by cell."""
    rows = [ln.split(",") for ln in lines]
    for i, r in enumerate(rows):
        if len(r) != len(names):
            raise LogError(f"{source}: row {i + 2} has {len(r)} cells; the header has "
                           f"{len(names)}")
    text = np.array(rows, dtype=str)
    text = np.char.strip(text)
    empty = text == ""
    try:
        values = np.where(empty, "nan", text).astype(float)
        bad = ~np.isfinite(values) & ~empty
    except ValueError:  # find the first cell that is not a number
        bad = np.zeros(text.shape, bool)
        for (i, j), cell in np.ndenumerate(text):
            try:
                float(cell)
            except ValueError:
                bad[i, j] = True
                break
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise LogError(f"{source}: row {i + 2}, column {names[j]}: {show(str(text[i, j]))} "
                       "is not a finite number")
    return values


def read(path: Path, sc: Scenario, sensors: str | None = None) -> Log:
    """Read and check a log (module docstring).

    Parameters
    ----------
    path : Path
        The CSV file.
    sc : Scenario
        The robot's scenario (its ``[limits]`` size the log).
    sensors : str, optional
        The sensor set the channels must be (default: the set whose channels the header has).

    Returns
    -------
    Log
        The log (LogError, one line naming the row and column, for anything wrong).
    """
    source = show(str(path))
    try:
        raw = Path(path).read_bytes()
    except (OSError, ValueError) as exc:
        raise LogError(f"{source}: cannot read the log "
                       f"({getattr(exc, 'strerror', None) or exc})") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise LogError(f"{source}: not UTF-8 text (byte {exc.start})") from None
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        raise LogError(f"{source}: empty; a log has a header row and at least two samples")
    names = [n.strip() for n in lines[0].split(",")]
    name, inputs = _header(source, names, sensors)
    if len(lines) < 3:
        raise LogError(f"{source}: {len(lines) - 1} sample row(s); a log needs at least two")
    limits.check(limits.log_pass(sc, len(lines) - 1, len(names)), sc.limits, source,
                 "split the log")
    values = _cells(source, lines[1:], names)
    col = {n: values[:, i] for i, n in enumerate(names)}
    for n in ("t", *inputs):
        empty = np.isnan(col[n])
        if empty.any():
            raise LogError(f"{source}: row {int(np.argmax(empty)) + 2}, column {n}: empty; "
                           f"only a sensor channel may be")
    t = col["t"]
    back = np.flatnonzero(np.diff(t) <= 0)
    if back.size:
        k = int(back[0]) + 1
        raise LogError(f"{source}: row {k + 2}, column t: {t[k]!r} s is not after the "
                       f"previous row's {t[k - 1]!r} s; times must increase")
    u = np.c_[col["v_theta"], col["v_delta"]] if "v_theta" in col else \
        np.c_[col["v_l"] + col["v_r"], col["v_l"] - col["v_r"]]  # Eqs 50-51
    s = sensor_set(name)
    z = np.column_stack([col[c] for c in s.channels])
    return Log(source, name, t, u, z)


def _cell(v: float) -> str:
    return "" if not np.isfinite(v) else repr(float(v) + 0.0)  # + 0.0: no "-0.0"


def rows_text(t: np.ndarray, u: np.ndarray, z: np.ndarray, sensors: str) -> str:
    """A log's text (module docstring): the header and one row per sample.

    Parameters
    ----------
    t : numpy.ndarray, shape (n,)
        Sample times [s].
    u : numpy.ndarray, shape (n, 2)
        v_theta, v_delta [V].
    z : numpy.ndarray, shape (n, m)
        The readings in raw units, NaN where lost (an empty cell).
    sensors : str
        The sensor set.

    Returns
    -------
    str
        The CSV text.
    """
    out = [",".join(("t", *INPUT_NAMES, *sensor_set(sensors).channels))]
    out += [",".join(_cell(v) for v in row) for row in np.c_[t, u, z]]
    return "\n".join(out) + "\n"


def recorded(run, sc: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What the robot of a simulated run recorded (``simulate --log-out``): per period, its
    time, the voltages it commanded and the reading that reached its EKF (NaN where none
    did: lost, or not yet arrived under a delay).

    Parameters
    ----------
    run : Run
        A run of :func:`sbr_codegen.runtime.sim.simulate` (its sensor set's readings, or
        for the full state the states).
    sc : Scenario
        Its scenario (the full state's measurement noise, ``[realism]``).

    Returns
    -------
    tuple of numpy.ndarray
        (t (n,), u (n, 2), z (n, m)) over the run's n periods.
    """
    from sbr_codegen.runtime.signals import noise_signal

    n = len(run.u)
    if run.z is not None:
        return run.t[:n], run.u, np.where(run.z_valid, run.z, np.nan)
    noise = noise_signal(sc, sc.n_steps)  # y = x + noise (rollout.c), None when off
    y = run.x[:n] + (0.0 if noise is None else noise[:n])
    return run.t[:n], run.u, y
