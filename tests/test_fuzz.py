"""Fuzz of the input contract (issue 10): mutated case files and argument lists for every
subcommand, run in-process through ``sbr_codegen.cli.main``.

The contract checked on every example: the exit status is 0 or 2 and no traceback
reaches stderr; on 2 stderr is exactly one line and nothing was written (the example's
folder is as before); on 0 every JSON file written (and a ``--json`` stdout) is strict
JSON, and no CSV, report or NPZ holds a NaN or an infinity.

``make test`` runs a few hundred examples; ``make fuzz`` (``SBR_FUZZ_EXAMPLES=10000``)
runs the campaign, keeps going past failures and prints the tally (tried, refused, ran,
failed). Both use a fixed seed. Two things are cut short so that examples stay fast:
figures are built, their ticks and TeX titles computed, but not rasterised (``make fuzz``
rasterises one saved figure in :data:`RASTER_EVERY`; tests/test_hardening.py draws fallen
runs and extreme values), and the subcommands whose work is fixed and slow (``audit``,
``bench``, ``diff``, ``export``) stop at their computation once their arguments passed
(counted as ran; their own tests run them for real). Runs are kept short: a case file's
duration is set to a few ms unless the mutation is the duration itself. A new subcommand
is fuzzed from its parser's options; if its work is slow, stub it here like those.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
import tempfile
import time
import tomllib
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sbr_codegen import cli
from sbr_codegen.cli import progress
from sbr_codegen.report import files
from sbr_codegen.runtime import scenario
from sbr_codegen.runtime.controllers import REGISTRY

CAMPAIGN = int(os.environ.get("SBR_FUZZ_EXAMPLES", "0"))
SCENARIO_EXAMPLES = int(0.7 * CAMPAIGN) if CAMPAIGN else 150
ARGV_EXAMPLES = CAMPAIGN - SCENARIO_EXAMPLES if CAMPAIGN else 150
RASTER_EVERY = 50
FUZZ = settings(deadline=None, derandomize=True, database=None, print_blob=True,
                suppress_health_check=list(HealthCheck))
LOG = os.environ.get("SBR_FUZZ_LOG")  # a file to log every example to (debugging)
TALLY: Counter = Counter()
BAR: dict = {}  # the campaign's progress bar (drawn on a terminal only)
FAILURES: list[str] = []
NON_FINITE = re.compile(r"\b(nan|inf|infinity)\b", re.IGNORECASE)


class Reached(BaseException):
    """A stubbed slow computation was reached with validated arguments (not an Exception,
    so the CLI's own error handling does not see it)."""


def _reach(*args, **kwargs):
    raise Reached


# ------------------------------------------------------------------------ the contract
def _snapshot(root: Path) -> dict[str, tuple]:
    return {str(p.relative_to(root)): (p.is_dir(), None if p.is_dir() else p.stat().st_size)
            for p in root.rglob("*")}


def _strict(text: str) -> None:
    def refuse(token: str):
        raise ValueError(f"non-strict JSON token {token}")

    json.loads(text, parse_constant=refuse)


def _check_outputs(root: Path) -> None:
    for p in root.rglob("*"):
        if p.name.startswith(".") and p.is_dir():
            raise AssertionError(f"a staging folder was left behind: {p.name}")
        if p.suffix == ".json":
            _strict(p.read_text(encoding="utf-8"))
        elif p.suffix in (".csv", ".md") and NON_FINITE.search(p.read_text(encoding="utf-8")):
            raise AssertionError(f"{p.name} holds a NaN or an infinity")
        elif p.suffix == ".npz":
            with np.load(p) as data:
                for k in data.files:
                    a = data[k]
                    if a.dtype.kind == "f" and not np.isfinite(a).all():
                        raise AssertionError(f"{p.name}: {k} holds a NaN or an infinity")


def contract(argv: list[str], root: Path) -> str:
    """Run ``argv`` in ``root`` and check the contract; the outcome (refused / ran)."""
    before = _snapshot(root)
    t0 = time.perf_counter()
    out, err = io.StringIO(), io.StringIO()
    reached = False
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = cli.main(argv)
        except Reached:
            rc, reached = 0, True
    lines = err.getvalue().strip().splitlines()
    if LOG:  # one line per example: seconds, exit status, argv, last stderr line
        with open(LOG, "a", encoding="utf-8") as log:
            log.write(f"{time.perf_counter() - t0:.3f} {rc} {argv[:6]} "
                      f"{lines[-1][:100] if lines else ''}\n")
    assert "Traceback" not in err.getvalue(), err.getvalue()
    assert "Warning" not in err.getvalue(), err.getvalue()[-500:]
    assert rc in (0, 2), f"exit {rc}: {err.getvalue()[-500:]}"
    if rc == 2:
        assert len(lines) == 1, f"{len(lines)} stderr lines: {lines[:3]}"
        assert _snapshot(root) == before, "a refused command wrote something"
        return "refused"
    _check_outputs(root)
    if "--json" in argv and not reached and "--help" not in argv and "-h" not in argv:
        _strict(out.getvalue())
    return "ran"


@contextlib.contextmanager
def example_folder():
    """A fresh working folder for one example (default outputs land there too)."""
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory() as d:
        os.chdir(d)
        try:
            yield Path(d)
        finally:
            os.chdir(cwd)


def tally(argv: list[str], root: Path) -> None:
    TALLY["tried"] += 1
    BAR["bar"].update()
    try:
        TALLY[contract(argv, root)] += 1
    except (AssertionError, ValueError) as exc:
        TALLY["failed"] += 1
        if not CAMPAIGN:
            raise
        FAILURES.append(f"{argv[:8]}: {str(exc)[:300]}")


@pytest.fixture(scope="module", autouse=True)
def fast_and_tallied():
    """Stub the slow fixed computations and the rasterisation; print the tally."""
    from matplotlib import cbook, mathtext

    from sbr_codegen.bench import suite as bench
    from sbr_codegen.codegen import changes, export
    from sbr_codegen.derivation import check
    from sbr_codegen.studies import audit
    from sbr_codegen.studies.calibration import calibrate

    real_save = files.save_figure
    saved = Counter()

    def save(fig, path):
        saved["n"] += 1
        if CAMPAIGN and saved["n"] % RASTER_EVERY == 0:
            real_save(fig, path)
            return
        texts = [*fig.texts, *(ax.title for ax in fig.axes)]  # where user text goes
        for text in texts:  # what drawing computes, short of the pixels: TeX and ticks
            if text.get_parse_math() and cbook.is_math_text(text.get_text()):
                mathtext.MathTextParser("path").parse(text.get_text())
        for ax in fig.axes:
            for axis in (ax.xaxis, ax.yaxis):
                axis.get_major_formatter().format_ticks(axis.get_majorticklocs())
        files.atomic.write_text(path, "figure built, not rasterised\n")

    with pytest.MonkeyPatch.context() as mp, \
            progress.bar(SCENARIO_EXAMPLES + ARGV_EXAMPLES, "example",
                         quiet=not CAMPAIGN) as BAR["bar"]:
        for module, name in ((audit, "compute"), (bench, "run_bench"), (check, "compare"),
                             (changes, "changes"), (export, "render"), (calibrate, "fit")):
            mp.setattr(module, name, _reach)
        mp.setattr(files, "save_figure", save)
        yield
    if CAMPAIGN:
        print(f"\nfuzz tally: tried {TALLY['tried']}, refused {TALLY['refused']}, "
              f"ran {TALLY['ran']}, failed {TALLY['failed']}")
        for f in FAILURES[:20]:
            print("  FAILED", f)
    assert not FAILURES, f"{len(FAILURES)} examples broke the contract"


# ------------------------------------------------------------------------ TOML writing
def _key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) \
            else repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    return str(v)  # dates and times print as TOML


def to_toml(data: dict, prefix: str = "") -> str:
    plain = [f"{_key(k)} = {_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    head = [f"[{prefix}]"] if prefix and plain else []
    out = "\n".join(head + plain) + ("\n" if plain or head else "")
    for k, v in data.items():
        if isinstance(v, dict):
            out += to_toml(v, f"{prefix}.{_key(k)}" if prefix else _key(k))
    return out


# ------------------------------------------------------------------------ strategies
CASE_TEXT = {n: scenario.case_path(n).read_text(encoding="utf-8") for n in range(1, 8)}
SECTION_KEYS = {s: list(scenario.rules(s)) for s in scenario.SECTIONS}
SECTION_KEYS |= {f"gains.{c}": list(scenario.rules(f"gains.{c}")) for c, k in REGISTRY.items()
                 if not k.designed}
NAN, INF = float("nan"), float("inf")
SPECIAL = [0, -1, 1, 2, 0.5, 1.5, 10, 100, 1e-9, 1e9, 1e300, -1e300, 5e-324, 1e-300, NAN, INF,
           -INF, -0.0, 1e308, -1.7e308, 2**31, 2**63 - 1, -2**63, 10**400, True, False, "",
           "x", "paper", "lagrangian", "$\\frac{$", "a\nb", "\u00e9\u4e2d", ["LQR"], ["ELQR"],
           ["ESMC", "SMC", "LQR", "ELQR"], ["SMC", "SMC"], ["PID"],
           [], [1.0], [0.0] * 6, [1.0] * 8, [1e300] * 6, [[1.0]], {}, {"a": 1}]


def _matrix(n: int, kind: str) -> list[list[float]]:
    m = np.eye(n)
    if kind == "asymmetric":
        m[0, 1] = 0.5
    elif kind == "indefinite":
        m[0, 0] = -1.0
    elif kind == "singular":
        m[:] = 0.0
    elif kind == "huge":
        m *= 1e300
    elif kind == "nan":
        m[1, 1] = NAN
    return m.tolist()


MATRICES = st.builds(_matrix, st.sampled_from([6, 8, 7]),
                     st.sampled_from(["asymmetric", "indefinite", "singular", "huge", "nan",
                                      "identity"]))
NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                    st.integers(min_value=-2**63, max_value=2**63 - 1))
PLAUSIBLE = st.one_of(st.floats(-1e3, 1e3), st.sampled_from([1e-6, 1e6, 1e300, 1e308, 5e-324]),
                      st.integers(0, 10))
VALUES = st.one_of(PLAUSIBLE, PLAUSIBLE, st.sampled_from(SPECIAL), NUMBERS, st.text(max_size=12),
                   st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=9),
                   MATRICES, st.dates(), st.booleans())
#: A duration is short (a fast example), absurd (refused) or not a duration.
SHORT = st.one_of(st.floats(-1.0, 0.03), st.sampled_from([1e7, 1e12, 1e300, INF, NAN, "1", 0]))
#: [limits] are only lowered or broken: raising them is a deliberate choice, not a fuzz.
LIMIT_VALUES = st.sampled_from([0, -1, 1, 2, 100, 10**4, 0.5, 1e-9, NAN, INF, "x", True, []])
NAMES = st.one_of(st.text(min_size=1, max_size=12), st.just("k" * 5000),
                  st.sampled_from(["smc_stabel", "TS", "rider_mass", "ESMC", "K_theta"]))


@st.composite
def mutation(draw, tame: bool = False):
    """One change to a case file's table: set, delete, add unknown or break a section
    (``tame``: set a number, often a valid one, to see physics leave the valid region)."""
    kind = "set" if tame else draw(st.sampled_from(
        ["set", "set", "set", "delete", "drop_section", "unknown_key", "unknown_section",
         "not_a_table"]))
    section = draw(st.sampled_from(sorted(SECTION_KEYS)))
    key = draw(st.sampled_from(SECTION_KEYS[section]))
    value = draw(LIMIT_VALUES if section == "limits" else SHORT if key == "duration"
                 else PLAUSIBLE if tame else VALUES)
    return kind, section, key, value, draw(NAMES)


def _table(data: dict, section: str) -> dict:
    t = data
    for part in section.split("."):
        t = t.setdefault(part, {}) if isinstance(t, dict) else {}
    return t if isinstance(t, dict) else {}


def apply(data: dict, change: tuple) -> None:
    kind, section, key, value, name = change
    table = _table(data, section)
    if kind == "set":
        table[key] = value
    elif kind == "delete":
        table.pop(key, None)
    elif kind == "drop_section":
        data.pop(section.split(".")[0], None)
    elif kind == "unknown_key":
        table[name] = value
    elif kind == "unknown_section":
        data[name] = {"x": value}
    else:
        data[section.split(".")[0]] = value


def garble(text: str, how: str, at: int) -> bytes:
    """The text broken as text: cut, shuffled, not UTF-8, NUL bytes, nested, giant."""
    at %= max(len(text), 1)
    if how == "cut":
        return text[:at].encode()
    if how == "dup_line":
        lines = text.splitlines()
        return "\n".join(lines + lines[at % max(len(lines), 1):][:3]).encode()
    if how == "junk":
        return (text[:at] + "]=[\"'{" + text[at:]).encode()
    if how == "utf16":
        return text.encode("utf-16")
    if how == "latin1":
        return (text + "\n# caf\u00e9\n").encode("latin-1")
    if how == "ff":
        return text[:at].encode() + b"\xff\xfe" + text[at:].encode()
    if how == "nul":
        return text[:at].encode() + b"\0" + text[at:].encode()
    if how == "bom":
        return b"\xef\xbb\xbf" + text.encode()
    if how == "nested":
        return (text + "\nx = " + "[" * (10 ** (1 + at % 4)) + "]" * (10 ** (1 + at % 4))).encode()
    if how == "giant_key":
        return (text + "\n[rider]\n" + "k" * 200_000 + " = 1\n").encode()
    if how == "giant_int":
        return (text + "\n[simulation]\nsubsteps = " + "9" * 5000 + "\n").encode()
    if how == "huge_file":
        return (text + "\n#" + "x" * 1_100_000 + "\n").encode()
    return b""  # empty file


GARBLES = ["cut", "dup_line", "junk", "utf16", "latin1", "ff", "nul", "bom", "nested",
           "giant_key", "giant_int", "huge_file", "empty"]


@st.composite
def scenario_example(draw) -> tuple[bytes | None, list[str]]:
    """A mutated case file (or no file at all) and the command that reads it."""
    data = tomllib.loads(CASE_TEXT[draw(st.integers(1, 7))])
    tame = draw(st.booleans())
    changes = draw(st.lists(mutation(tame), min_size=0, max_size=3))
    sim = data.setdefault("simulation", {})
    sim["duration"] = draw(st.sampled_from([0.001, 0.003, 0.01, 0.02]))
    for c in changes:
        apply(data, c)
    text = to_toml(data)
    how = "none" if tame else \
        draw(st.sampled_from(["none"] * 6 + GARBLES + ["folder", "missing"]))
    body = None if how in ("folder", "missing") else \
        text.encode() if how == "none" else garble(text, how, draw(st.integers(0, 10**6)))
    command = draw(st.sampled_from(["simulate"] * 6 + ["simulate-summary", "sweep"]))
    argv = {"simulate": ["simulate", "--scenario", "s.toml", "--out", "out"],
            "simulate-summary": ["simulate", "--scenario", "s.toml", "--summary-only"],
            "sweep": ["sweep", "--scenario", "s.toml", "--mr", "0:200:2", "--lr", "1:3:2",
                      "--duration", "0.01", "--out", "out"]}[command]
    return (b"<folder>" if how == "folder" else body), argv


@given(scenario_example())
@settings(FUZZ, max_examples=SCENARIO_EXAMPLES)
def test_mutated_scenario_files_run_or_are_refused_in_one_line(example):
    body, argv = example
    with example_folder() as root:
        if body == b"<folder>":
            (root / "s.toml").mkdir()
        elif body is not None:
            (root / "s.toml").write_bytes(body)
        tally(argv, root)


def _not_long(text: str) -> bool:
    """False for a valid duration that would make an example slow (0.02 s to 1e7 s)."""
    try:
        return not 0.02 < float(text) < 1e7
    except ValueError:
        return True


DURATIONS = st.one_of(
    st.sampled_from(["0", "-1", "nan", "inf", "-inf", "1e12", "1e7", "1e-12", "1e-9", "0.001",
                     "0.004", "0.02", "abc", "", " ", "1e400", "0x10", "1_0", "\u0661", "5e-324"]),
    st.floats(min_value=-1e3, max_value=0.02).map(repr),
    st.floats(min_value=1e7).map(repr),
    st.text(max_size=8).filter(_not_long))
INTEGERS = st.one_of(st.sampled_from(["0", "1", "2", "7", "8", "-1", "65", "1e3", "x", "",
                                      "99999999999999999999"]),
                     st.integers(-10, 100).map(str), st.text(max_size=6))
GRIDS = st.one_of(
    st.sampled_from(["0:250:2", "0:3:2", "100:100:1", "0:250:1", "5:1:3", "0:1:0", "-1:2:2",
                     "0:nan:2", "0:inf:2", "0:1:1000000000000", "0:1:1001", "a:b:c", "1:2",
                     "1:2:3:4", "", "0:1e400:2"]),
    st.tuples(st.floats(-10, 300), st.floats(-10, 300), st.integers(-2, 4)).map(
        lambda t: f"{t[0]:g}:{t[1]:g}:{t[2]}"),
    st.text(max_size=10))
CASE_LISTS = st.one_of(st.sampled_from(["1", "7", "1,4", "1-2", "0", "8", "7-1", "1,,2",
                                        "1-1000000000", "-", "", "a"]), st.text(max_size=6))
PATHS = st.sampled_from(["out", "out/a/b", "afile", "afile/x", "", ".", "x" * 300, "s.toml",
                         "missing.toml", "adir"])
SCENARIO_PATHS = st.sampled_from(["s.toml", "missing.toml", "adir", "afile", "", "x" * 300])
TEXTS = st.one_of(st.sampled_from(["", "paper", "lagrangian", "B1", "eq42", "-1", "nan"]),
                  st.text(max_size=20))


def _values_for(action) -> st.SearchStrategy[str]:
    kind = getattr(action.type, "__name__", "")
    if action.dest == "workers":  # only refused counts: a valid one starts a LocalCluster
        return st.sampled_from(["0", "-1", "65", "x", "1.5", ""])
    if action.choices:
        return st.one_of(st.sampled_from(sorted(action.choices)), TEXTS)
    if action.dest == "scenario":
        return SCENARIO_PATHS
    if kind == "Path":
        return PATHS
    if "duration" in action.dest:
        return DURATIONS
    return {"grid": GRIDS, "integer": INTEGERS, "case_list": CASE_LISTS}.get(kind, TEXTS)


def _options(sub) -> list:
    """Every option but --help and --scheduler (an address would start a Dask client)."""
    return [a for a in sub._actions if a.option_strings and a.dest not in ("help", "scheduler")]


PARSER = cli.build_parser()
SUBPARSERS = PARSER._subparsers._group_actions[0].choices


@st.composite
def argv_example(draw) -> list[str]:
    """An argument list: a subcommand (or not) and a few of its options, right or wrong."""
    name = draw(st.sampled_from([*SUBPARSERS, "bogus", ""]))
    argv = [name] if name else []
    if draw(st.integers(0, 9)) == 0:
        argv.insert(0, "--debug")
    for action in draw(st.lists(st.sampled_from(_options(SUBPARSERS[name])), max_size=4)
                       if name in SUBPARSERS else st.just([])):
        argv.append(draw(st.sampled_from(action.option_strings)))
        if action.nargs != 0:
            argv.append(draw(_values_for(action)))
    if name == "simulate" and "--case" not in argv and "--scenario" not in argv \
            and draw(st.booleans()):
        argv += ["--case", str(draw(st.integers(1, 7)))]
    extra = draw(st.sampled_from([[], [], [], ["--bogus"], ["junk"], ["-h"], ["--out"]]))
    return argv + extra


@given(argv_example())
@settings(FUZZ, max_examples=ARGV_EXAMPLES)
def test_argument_lists_run_or_are_refused_in_one_line(argv):
    if "reproduce" in argv[:2]:  # keep a valid reproduce to one case, in-process
        argv += [*(["--cases", "1"] if "--cases" not in argv else []),
                 *(["--jobs", "1"] if "--jobs" not in argv else [])]
    if "reproduce" in argv or "sweep" in argv or "simulate" in argv or "audit" in argv:
        if not any("duration" in a for a in argv):
            argv += ["--duration" if "audit" not in argv else "--closed-loop-duration",
                     "0.005"]
    with example_folder() as root:
        (root / "s.toml").write_text(CASE_TEXT[1], encoding="utf-8")
        (root / "afile").write_text("not a folder\n")
        (root / "adir").mkdir()
        tally(argv, root)
