"""mutmut 3 over one module at a time, with that module's tests, in a copy of the tree.

Each module gets its own copy (``<work>/<stem>``) with a ``[tool.mutmut]`` section naming
the module (``only_mutate``) and its tests (``pytest_add_cli_args_test_selection``). The
mutants run in a fork server (``process_isolation = "forkserver"``) that has collected the
tests (imported them and the project) but run none, so nothing an unmutated run computes
or caches (the derivation, ``functools.cache`` results) leaks into a mutant, while the
imports are paid once. Code that runs at import time (the scenario rules' ``_key``, the
symbol table's ``_c``) is then never mutated in a mutant's process, so the survivors are
run once more by a fork server that preloads only third-party modules: each of them
imports the project afresh with its mutant active, under every test of the module (mutmut
credits what runs at import to whichever test ran first); so are the mutants mutmut found
no test for, which includes code a test module calls at import. The time limit per mutant
is mutmut's:
``(expected test time + constant) * multiplier`` of CPU time, half that of wall time
(generous: the machine is shared).
"""

from __future__ import annotations

import json
import os
import random
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from tests.mutation.equivalent import Entry, explain
from tests.mutation.workspace import copy_tree

#: What the second pass's fork server imports before forking (never the project itself).
PRELOAD = ("numpy", "scipy", "scipy.optimize", "sympy", "casadi", "matplotlib",
           "matplotlib.pyplot", "hypothesis", "mpmath")
TIMEOUT_MULTIPLIER = 8.0
KILLED = ("killed", "timeout", "segfault", "suspicious")
TIMEOUT_CONSTANT = 10.0  # s


@dataclass
class Survivor:
    name: str
    function: str
    removed: str  # the source lines the mutant removes ...
    added: str    # ... and the ones it puts in their place
    reason: str | None = None  # why it is equivalent (tests/mutation/equivalent.md)


@dataclass
class ModuleResult:
    module: str
    counts: dict[str, int] = field(default_factory=dict)
    survivors: list[Survivor] = field(default_factory=list)
    untested: list[str] = field(default_factory=list)  # "name (status)": no test, not run
    seconds: float = 0.0
    error: str | None = None
    population: int | None = None  # with --sample: how many mutants the module has

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    @property
    def killed(self) -> int:
        """Mutants whose tests failed, ran out of time or crashed the test process (mutmut's
        "segfault", and "suspicious" for other signals such as glibc's abort on a heap the
        mutant corrupted)."""
        return sum(self.counts.get(k, 0) for k in KILLED)

    @property
    def equivalent(self) -> int:
        return sum(s.reason is not None for s in self.survivors)


def mutated_path(module: str) -> str:
    """Where mutmut mutates ``module`` in a copy: the derivation (``derivation/x.py``) as
    ``sbr_codegen/derivation/x.py``, the package every import names it by (mutated as the
    top-level folder, its mutants would be reached by no test: mutmut's copy drops the link
    ``sbr_codegen/derivation``, and the editable install then imports the checkout's
    unmutated folder)."""
    return f"sbr_codegen/{module}" if module.startswith("derivation/") else module


def _config(module: str, tests: list[str], also_copy: list[str]) -> str:
    return "\n".join([
        "", "[tool.mutmut]",
        'source_paths = ["sbr_codegen"]',
        f"only_mutate = {json.dumps([mutated_path(module)])}",
        f"also_copy = {json.dumps(also_copy)}",
        f"pytest_add_cli_args_test_selection = {json.dumps(tests)}",
        # one process per mutant (mutmut forks): no xdist workers (-n 0 over the addopts)
        'pytest_add_cli_args = ["-p", "no:cacheprovider", "-n", "0"]',
        'process_isolation = "forkserver"',
        'forkserver_warmup = "collect"',
        f"timeout_multiplier = {TIMEOUT_MULTIPLIER}",
        f"timeout_constant = {TIMEOUT_CONSTANT}",
        "use_git_change_detection = false", ""])


def prepare(source: Path, work: Path, module: str, tests: list[str]) -> Path:
    """A copy of ``source`` in ``work`` configured to mutate ``module`` with ``tests``."""
    copy_tree(source, work)
    link = work / "sbr_codegen" / "derivation"
    if link.is_symlink():  # a real folder, so that mutmut's copy keeps it (mutated_path)
        link.unlink()
        shutil.copytree(work / "derivation", link)
    also_copy = sorted(p.name for p in work.iterdir()
                       if p.name not in ("sbr_codegen", "tests", "pyproject.toml"))
    with open(work / "pyproject.toml", "a") as f:
        f.write(_config(module, tests, also_copy))
    return work


#: the mutmut of this environment (installed by `make mutate`)
MUTMUT = Path(sys.executable).with_name("mutmut")


def _mutmut(*args: str, cwd: Path, log=None) -> subprocess.CompletedProcess:
    exe = MUTMUT
    env = {k: v for k, v in os.environ.items()
           if k not in ("MUTANT_UNDER_TEST", "PYTEST_ADDOPTS", "SBR_CODEGEN_CACHE")}
    return subprocess.run([str(exe), *args], cwd=cwd, env=env, text=True,
                          stdout=log or subprocess.PIPE, stderr=subprocess.STDOUT)


_RESULT = re.compile(r"^\s+(\S+): (.+)$")


def _statuses(work: Path, only: list[str]) -> dict[str, str]:
    """mutant name -> mutmut's status of it (killed, survived, no tests, timeout, ...), of
    the mutants in ``only`` (every mutant if it is empty)."""
    listing = _mutmut("results", "--all", "True", cwd=work).stdout
    found = {m.group(1): m.group(2) for m in map(_RESULT.match, listing.splitlines()) if m}
    return {n: found[n] for n in only if n in found} if only else found


def _diff(work: Path, name: str) -> tuple[str, str]:
    out = _mutmut("show", name, cwd=work).stdout.splitlines()
    removed = [ln[1:] for ln in out if ln.startswith("-") and not ln.startswith("---")]
    added = [ln[1:] for ln in out if ln.startswith("+") and not ln.startswith("+++")]
    return "\n".join(removed), "\n".join(added)


def _every_test_for(work: Path, mutants: list[str]) -> None:
    """Let mutmut run every collected test on ``mutants`` (its stats file: mangled function
    name -> the tests that reached it)."""
    path = work / "mutants" / "mutmut-stats.json"
    stats = json.loads(path.read_text())
    every = sorted(stats["duration_by_test"])
    for name in mutants:
        stats["tests_by_mangled_function_name"][name.rsplit("__mutmut_", 1)[0]] = every
    path.write_text(json.dumps(stats))


def mutant_names(work: Path, module: str) -> list[str]:
    """The names mutmut gives the mutants of ``module`` (``pkg.mod.x_func__mutmut_3``),
    without running anything."""
    code = ("import sys; from pathlib import Path; from mutmut.mutation.file_mutation import "
            "mutate_file_contents as m; p = sys.argv[1]; "
            "print(*m(p, Path(p).read_text()).mutant_names)")
    path = mutated_path(module)
    out = subprocess.run([sys.executable, "-c", code, path], cwd=work, check=True,
                         capture_output=True, text=True).stdout
    # a package's __init__.py: mutmut names its mutants by the package (pkg.x_func__mutmut_3)
    prefix = path.removesuffix(".py").replace("/", ".").removesuffix(".__init__")
    return [f"{prefix}.{n}" for n in out.split()]


def count_mutants(work: Path, module: str) -> int:
    """How many mutants mutmut makes of ``module``."""
    return len(mutant_names(work, module))


def sample_of(names: list[str], n: int, module: str) -> list[str]:
    """``n`` of ``names`` drawn without replacement, the same draw for the same module."""
    return sorted(random.Random(module).sample(sorted(names), n))


def function_of(name: str) -> str:
    """``pkg.mod.x_func__mutmut_3`` -> ``func``; ``pkg.mod.xǁClassǁmeth__mutmut_1`` ->
    ``Class.meth``."""
    mangled = name.rsplit(".", 1)[1].rsplit("__mutmut_", 1)[0]
    if mangled.startswith("xǁ"):
        return mangled[2:].replace("ǁ", ".")
    return mangled.removeprefix("x_")


def run_module(source: Path, work: Path, module: str, tests: list[str], jobs: int,
               equivalents: list[Entry], sample: int | None = None,
               only: list[str] | None = None) -> ModuleResult:
    """Mutate ``module`` in a fresh copy at ``work`` and collect what survived (``sample``:
    only that many of its mutants, drawn at random with a fixed seed, when it has more;
    ``only``: just the mutants of these names)."""
    result = ModuleResult(module)
    present = [t for t in tests if (source / t.split("::")[0]).is_file()]
    prepare(source, work, module, present)
    if not present:  # no tests at all: every mutant survives untested
        n = count_mutants(work, module)
        result.counts["no tests"] = n
        result.untested = [f"all {n} mutants (none of {', '.join(tests)} exists)"]
        return result
    chosen: list[str] = []
    if only:
        names = mutant_names(work, module)
        unknown = sorted(set(only) - set(names))
        if unknown:
            result.error = f"no mutant {unknown[0]} in {module}"
            return result
        chosen, result.population = sorted(only), len(names)
    elif sample is not None:
        names = mutant_names(work, module)
        if len(names) > sample:
            chosen, result.population = sample_of(names, sample, module), len(names)
    t0 = time.perf_counter()
    with open(work / "mutmut.log", "w") as log:
        proc = _mutmut("run", "--max-children", str(jobs), *chosen, cwd=work, log=log)
    statuses = _statuses(work, chosen)
    # the survivors and the mutants no test reached (as mutmut saw it: code that a test
    # module calls at import, e.g. ``POINTS = standard_points()``, is credited to no test)
    survived = [n for n, st in statuses.items() if st in ("survived", "no tests")]
    if proc.returncode == 0 and survived:  # second pass: the project imported per mutant
        config = work / "pyproject.toml"
        config.write_text(config.read_text().replace(
            'forkserver_warmup = "collect"', 'forkserver_warmup = "import"\n'
            'preload_modules_file = "mutmut_preload.txt"'))
        (work / "mutmut_preload.txt").write_text("\n".join(PRELOAD) + "\n")
        _every_test_for(work, survived)
        with open(work / "mutmut-second-pass.log", "w") as log:
            proc = _mutmut("run", "--max-children", str(jobs), *survived, cwd=work, log=log)
        statuses = _statuses(work, chosen)
    result.seconds = time.perf_counter() - t0
    if proc.returncode != 0 or not statuses:
        tail = (work / "mutmut.log").read_text(errors="replace").replace("\r", "\n")
        result.error = f"mutmut exited {proc.returncode}: " + " | ".join(
            ln.strip() for ln in tail.splitlines()[-6:] if ln.strip())
        return result
    for name, status in sorted(statuses.items()):
        result.counts[status] = result.counts.get(status, 0) + 1
        if status == "survived":
            removed, added = _diff(work, name)
            func = function_of(name)
            result.survivors.append(Survivor(name, func, removed, added,
                                             explain(equivalents, module, func, removed, added)))
        elif status not in KILLED:  # no tests, not checked, ...
            result.untested.append(f"{name} ({status})")
    return result
