"""Golden files of the rendered outputs (SymForce's compare_or_update pattern).

``pytest --update-goldens`` rewrites them; otherwise a rendered text must equal its
golden file, except that a number may differ by at most one unit in the last digit it is
printed with (the last bits of a floating-point result may differ between CPUs; what a
reader sees may not).
"""

from __future__ import annotations

import difflib
import re
from pathlib import Path

GOLDEN = Path(__file__).resolve().parent / "golden"
_NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")


def _ulp(token: str) -> float:
    """One unit in the last printed digit of a number token."""
    mantissa, _, exponent = token.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 10.0 ** (int(exponent or 0) - decimals)


def same_to_printed_digits(old: str, new: str) -> bool:
    """``old`` and ``new`` have the same text, and every number agrees to its last digit."""
    if _NUMBER.split(old) != _NUMBER.split(new):
        return False
    a, b = _NUMBER.findall(old), _NUMBER.findall(new)
    return len(a) == len(b) and all(
        x == y or abs(float(x) - float(y)) <= max(_ulp(x), _ulp(y)) * (1 + 1e-9)
        for x, y in zip(a, b, strict=True))


def check(name: str, text: str, update: bool) -> None:
    """Compare ``text`` with ``tests/golden/<name>`` (or rewrite it when ``update``)."""
    path = GOLDEN / name
    if update:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        return
    assert path.exists(), f"no golden file {path}: run pytest --update-goldens"
    old = path.read_text(encoding="utf-8")
    if not same_to_printed_digits(old, text):
        diff = "".join(difflib.unified_diff(old.splitlines(True), text.splitlines(True),
                                            f"golden/{name}", "rendered", n=1))
        raise AssertionError(f"{name} differs from its golden file (pytest --update-goldens "
                             f"if the change is intended):\n{diff[:6000]}")
