"""No hand-written code re-types a dimension: the state's 6 (paper) or 8 (paper_inductance),
the EKF's 8, the parameter vector's length (14 once, 16 now) come from the manifest and the
generated headers.

The scan reads the hand-written Python of ``sbr_codegen/`` and ``derivation/`` with
``ast`` (strings and comments are not code: a docstring's "shape (N, 6)" is prose) and the
hand-written C (``runtime/csrc``, ``runtime/plants/csrc``, ``bench/c``, the export
templates) by pattern, and reports a literal 6, 8 or 14 where it sizes or indexes an array:
an argument of an array constructor, ``range``, ``reshape`` or a random draw, a subscript
or a slice bound, a comparison with ``len(...)`` or ``.shape``; in C an array's extent, a
``sizeof`` multiple, a loop bound. A new hit fails here naming its file and line.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DIMS = {6, 8, 14}
#: Calls whose integer arguments are sizes (numpy constructors, range, reshape, draws).
SIZED = {"zeros", "ones", "empty", "full", "eye", "identity", "reshape", "range", "tile",
         "broadcast_to", "resize", "normal", "uniform", "standard_normal", "integers",
         "random", "arange"}
#: file -> the literals it may keep, each with its reason (what the number counts).
_COUNTS = ("the argument or result pointer array of a generated call, fixed by its "
           "signature, not a vector's length: ekf_predict's six arguments (xa, P, u, p, Q, "
           "dt), rk4_step_hoisted's (x, u, p, d, dt, c), a replay update's six results")
ALLOWED: dict[str, dict[int, str]] = {
    "sbr_codegen/runtime/csrc/replay.c": {6: _COUNTS},
    "sbr_codegen/runtime/csrc/rollout.c": {6: _COUNTS},
    "sbr_codegen/runtime/csrc/extended_plant.c": {6: _COUNTS},
    "sbr_codegen/bench/c/bench_calls.c": {6: _COUNTS},
}
C_PATTERNS = (re.compile(r"\[\s*(\d+)\s*\]"), re.compile(r"\b(\d+)\s*\*\s*sizeof"),
              re.compile(r"<\s*(\d+)\s*;"))


def python_sources() -> list[Path]:
    files = [*(ROOT / "sbr_codegen").rglob("*.py"), *(ROOT / "derivation").rglob("*.py")]
    return sorted(p for p in files if "_generated" not in p.parts and p.is_file())


def c_sources() -> list[Path]:
    return sorted(p for p in (ROOT / "sbr_codegen").rglob("*") if p.suffix in (".c", ".h")
                  and "_generated" not in p.parts)


def _ints(node: ast.AST) -> list[ast.Constant]:
    """Integer literals in ``node``, through tuples, lists, unary minus and arithmetic."""
    return [n for n in ast.walk(node) if isinstance(n, ast.Constant) and type(n.value) is int]


def _name(func: ast.AST) -> str:
    return func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")


def _is_size(node: ast.AST) -> bool:
    """``len(...)`` or ``<...>.shape`` / ``<...>.shape[k]`` / ``.size`` / ``.ndim``."""
    if isinstance(node, ast.Call) and _name(node.func) == "len":
        return True
    while isinstance(node, ast.Subscript):
        node = node.value
    return isinstance(node, ast.Attribute) and node.attr in ("shape", "size")


def python_hits(path: Path) -> list[tuple[int, int, str]]:
    """(line, literal, what) of every dimension-like literal in one Python file."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    hits = []
    for node in ast.walk(tree):
        found: list[tuple[ast.Constant, str]] = []
        if isinstance(node, ast.Call) and _name(node.func) in SIZED:
            args = [*node.args, *(k.value for k in node.keywords)]
            found += [(c, f"{_name(node.func)}()") for a in args for c in _ints(a)]
        elif isinstance(node, ast.Subscript):
            found += [(c, "subscript") for c in _ints(node.slice)]
        elif isinstance(node, ast.Compare) and any(map(_is_size, [node.left, *node.comparators])):
            found += [(c, "size comparison") for a in [node.left, *node.comparators]
                      for c in _ints(a)]
        hits += [(c.lineno, c.value, what) for c, what in found if c.value in DIMS]
    return sorted(set(hits))


def c_hits(path: Path) -> list[tuple[int, int, str]]:
    hits = []
    for k, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        code = line.split("//")[0]
        code = re.sub(r"/\*.*?\*/", "", code)
        if code.lstrip().startswith(("*", "/*")):
            continue  # a comment line
        for pat in C_PATTERNS:
            hits += [(k, int(m.group(1)), "C extent") for m in pat.finditer(code)
                     if int(m.group(1)) in DIMS]
    return hits


def test_the_scan_sees_what_it_looks_for(tmp_path):
    """The scan itself: each kind of literal dimension is found, prose and counts are not."""
    src = tmp_path / "probe.py"
    src.write_text('"""shape (N, 6)"""\nimport numpy as np\n'
                   "a = np.zeros(6)\nb = np.eye(8) * 2\nc = x.reshape(-1, 14)\n"
                   "for i in range(6):\n    pass\nd = xa[6]\ne = x[:, :6]\n"
                   "f = len(x) == 8\ng = rng.normal(0, 1, (n, 6))\nh = dt / 6\n"
                   "k = (1, 2, 4, 8)\n")
    assert [(line, v) for line, v, _ in python_hits(src)] == [
        (3, 6), (4, 8), (5, 14), (6, 6), (8, 6), (9, 6), (10, 8), (11, 6)]
    c = tmp_path / "probe.c"
    c.write_text("/* x[6] */\ndouble v[6];\nmemcpy(a, b, 8 * sizeof(double));\n"
                 "for (int i = 0; i < 14; ++i) {}\ndouble w[NX];\n")
    assert [(line, v) for line, v, _ in c_hits(c)] == [(2, 6), (3, 8), (4, 14)]


def test_no_hand_written_code_types_a_dimension():
    found = []
    for path in python_sources():
        rel = str(path.relative_to(ROOT))
        allowed = ALLOWED.get(rel, {})
        found += [f"{rel}:{line}: {v} in {what}" for line, v, what in python_hits(path)
                  if v not in allowed]
    for path in c_sources():
        rel = str(path.relative_to(ROOT))
        allowed = ALLOWED.get(rel, {})
        found += [f"{rel}:{line}: {v} in {what}" for line, v, what in c_hits(path)
                  if v not in allowed]
    assert not found, "\n".join(found)


def test_every_allowance_is_still_needed():
    for rel, allowed in ALLOWED.items():
        path = ROOT / rel
        present = {v for _, v, _ in (c_hits if path.suffix in (".c", ".h") else python_hits)(
            path)}
        assert set(allowed) <= present, rel
