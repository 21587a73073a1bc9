"""How one scenario key is validated: a :class:`Rule` carried in a dataclass field's metadata,
and the checks of a value against it.

A field declared with :func:`key` carries its rule (kind, what is allowed, an extra check), so
a section's schema (its keys, their types and allowed values) is read off the dataclass and
never typed twice. Every refusal is one :class:`ScenarioError` line naming the file, the key,
the value (shortened by :func:`~sbr_codegen.runtime.textfile.show`) and what is allowed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sbr_codegen.runtime.textfile import show

#: The largest count of steps or substeps: the C rollout counts them in an int.
C_INT_MAX = 2**31 - 1
MAX_TEXT = 1000  # characters of a text setting (a title, the paper's statement)
TEXT = f"one line of at most {MAX_TEXT} printable characters"
#: The kinds of value a key may hold.
KINDS = ("number", "integer", "flag", "text", "names", "vector", "matrix", "scalar")


class ScenarioError(ValueError):
    """A bad scenario: the message is one line naming file, key, value and what is allowed."""


@dataclass(frozen=True)
class Rule:
    """How one key is validated: its kind, an extra check and the words for what is allowed.

    Parameters
    ----------
    kind : str
        One of :data:`KINDS` ("scalar": a number, a flag or a text, as a section passed
        through as data holds).
    allowed : str
        What is allowed, as a refusal says it.
    check : callable, optional
        An extra check of the value (True: allowed).
    size : int, optional
        A vector's length or a matrix's order.
    """

    kind: str
    allowed: str
    check: Callable[[Any], bool] | None = None
    size: int = 0


def key(kind: str, allowed: str, check: Callable[[Any], bool] | None = None, size: int = 0,
        optional: bool = False):
    """A dataclass field validated by ``Rule(kind, allowed, check, size)``.

    Parameters
    ----------
    kind : str
        As :class:`Rule`.
    allowed : str
        As :class:`Rule`.
    check : callable, optional
        As :class:`Rule`.
    size : int, optional
        As :class:`Rule`.
    optional : bool, optional
        Whether the key may be absent (its default is then None).

    Returns
    -------
    dataclasses.Field
        The field, its rule in ``metadata["rule"]``.
    """
    meta = {"rule": Rule(kind, allowed, check, size)}
    return field(default=None, metadata=meta) if optional else field(metadata=meta)


def positive(v: float) -> bool:
    """A check of :class:`Rule`: ``v > 0``.

    Parameters
    ----------
    v : float
        The value.

    Returns
    -------
    bool
        Whether it is allowed.
    """
    return v > 0


def nonnegative(v: float) -> bool:
    """A check of :class:`Rule`: ``v >= 0``.

    Parameters
    ----------
    v : float
        The value.

    Returns
    -------
    bool
        Whether it is allowed.
    """
    return v >= 0


def anything(v: float) -> bool:
    """A check of :class:`Rule` that allows every value of the kind.

    Parameters
    ----------
    v : float
        The value.

    Returns
    -------
    bool
        True.
    """
    return True


def c_int(v: int) -> bool:
    """A check of :class:`Rule`: a count the C rollout can hold, 1 to :data:`C_INT_MAX`.

    Parameters
    ----------
    v : int
        The value.

    Returns
    -------
    bool
        Whether it is allowed.
    """
    return 1 <= v <= C_INT_MAX


def fail(fname: str, where: str, value: Any, allowed: str, said: str | None = None) -> None:
    """Refuse ``where = value`` naming what is allowed: raises :class:`ScenarioError`.

    Parameters
    ----------
    fname : str
        The file, for the refusal ("" for none).
    where : str
        The key, ``section.key``.
    value : object
        The value refused.
    allowed : str
        What is allowed.
    said : str, optional
        How to show the value instead (e.g. "<a non-symmetric matrix>").
    """
    lead = f"{fname}: " if fname else ""
    raise ScenarioError(f"{lead}{where} = {said or show(value)} is not allowed; "
                        f"expected {allowed}")


def as_float(v: Any) -> float | None:
    """``v`` as a float if it is a number (not a bool).

    Parameters
    ----------
    v : object
        A value as read.

    Returns
    -------
    float or None
        The float (infinite for an integer past the float range, so the finiteness rule
        refuses it), or None if ``v`` is not a number.
    """
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    try:
        return float(v)
    except OverflowError:
        return math.inf


def _is_number(v: Any) -> bool:
    f = as_float(v)
    return f is not None and math.isfinite(f)


def _is_text(v: Any) -> bool:
    return isinstance(v, str) and len(v) <= MAX_TEXT and v.isprintable()


def _is_integer(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and -2**63 <= v < 2**63  # TOML's


def validate(fname: str, where: str, rule: Rule, value: Any, semidefinite: bool = False) -> Any:
    """``value`` checked against ``rule`` and converted.

    Parameters
    ----------
    fname : str
        The file, for refusals.
    where : str
        The key, ``section.key``.
    rule : Rule
        Its rule.
    value : object
        The value as read.
    semidefinite : bool, optional
        Whether a matrix may be singular (Q).

    Returns
    -------
    object
        Numbers as float, lists of names as tuples, matrices as arrays (ScenarioError, one
        line, if not allowed).
    """
    if rule.kind == "matrix":
        return _matrix(fname, where, value, rule, semidefinite)
    if rule.kind == "names":
        if not (isinstance(value, list | tuple) and value and len(set(value)) == len(value)
                and all(isinstance(v, str) and rule.check(v) for v in value)):
            fail(fname, where, value, rule.allowed)
        return tuple(value)
    if rule.kind == "vector":
        if isinstance(value, np.ndarray):
            value = value.tolist()
        if not (isinstance(value, list | tuple) and len(value) == rule.size
                and all(_is_number(v) and rule.check(v) for v in value)):
            fail(fname, where, value, rule.allowed)
        return tuple(float(v) for v in value)
    ok = {"number": _is_number(value), "integer": _is_integer(value),
          "flag": isinstance(value, bool), "text": _is_text(value),
          "scalar": _is_number(value) or isinstance(value, bool) or _is_text(value)}[rule.kind]
    if not ok or (rule.check is not None and not rule.check(value)):
        fail(fname, where, value, rule.allowed)
    return float(value) if rule.kind == "number" else value


def _matrix(fname: str, where: str, value: Any, rule: Rule, semidefinite: bool) -> np.ndarray:
    n = rule.size
    if isinstance(value, np.ndarray):
        value = value.tolist()
    rows_ok = isinstance(value, list) and len(value) == n and all(
        isinstance(r, list) and len(r) == n and all(as_float(v) is not None for v in r)
        for r in value)
    if not rows_ok:
        fail(fname, where, value, rule.allowed, f"<not an {n} x {n} table of numbers>")
    m = np.array([[as_float(v) for v in r] for r in value], dtype=float)
    if not np.isfinite(m).all():
        fail(fname, where, value, rule.allowed, "<non-finite entries>")
    scale = float(np.abs(m).max())
    if not np.allclose(m, m.T, rtol=0, atol=1e-12 * max(1.0, scale)):
        fail(fname, where, value, rule.allowed, "<a non-symmetric matrix>")
    low = float(np.linalg.eigvalsh(m / scale).min()) * scale if scale > 0 else 0.0
    if low < 0 or (low == 0 and not semidefinite):
        fail(fname, where, value, rule.allowed, f"<a matrix with smallest eigenvalue {low:.3g}>")
    return m
