"""The layout is the architecture: each room imports only the rooms before it, no module
imports itself back through others (no cycle, function-local imports included), the command
line is the only code that runs the command line, the runtime (the compiled face,
simulations) never loads SymPy or CasADi, and the public API can be found with dir()."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: The flow derive -> generate -> run -> bench -> study -> report -> cli; a room may import
#: its own and earlier rooms. ``atomic`` (the one file writer) and ``timing`` are leaves
#: every room may use.
ORDER = ("derivation", "codegen", "runtime", "baselines", "bench", "studies", "report", "cli")
#: Earlier rooms a room must not import although they come before it.
FORBIDDEN = {"runtime": {"derivation", "codegen"}}
#: What a subprocess may not be asked to run outside the command line (cli/) and the tests.
CLI_CALLS = ("sbr-codegen", "sbr_codegen", "sbr_codegen.cli", "sbr_codegen.__main__")


def _room(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] == "sbr_codegen" and len(parts) > 1 and parts[1] in ORDER:
        return parts[1]
    return None


def _module(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = ("sbr_codegen", *rel.parts) if rel.parts[0] == "derivation" else rel.parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


SOURCES = sorted([*ROOT.glob("derivation/**/*.py"), *ROOT.glob("sbr_codegen/**/*.py")])
MODULES = {_module(p): p for p in SOURCES}


def _imports(path: Path) -> set[str]:
    """Every module ``path`` imports, at module level or inside functions: ``from X import
    Y`` names X.Y where that is a module of the tree, else X; relative imports resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    here = _module(path)
    package = here if path.name == "__init__.py" else here.rpartition(".")[0]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join([*up, *([base] if base else [])])
            for a in node.names:
                out.add(f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base)
    return out


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_run_one_way(path):
    module = _module(path)
    here = _room(module)
    if here is None:  # sbr_codegen/__init__ (lazy names), __main__ (-> cli), atomic, timing
        allowed = {"cli"} if path.name == "__main__.py" else \
            {"runtime"} if module == "sbr_codegen" else set()
    else:
        allowed = set(ORDER[:ORDER.index(here) + 1]) - FORBIDDEN.get(here, set())
    for name in _imports(path):
        assert name.split(".")[0] != "derivation", \
            f"{module} imports the top-level {name}; the package is sbr_codegen.derivation"
        room = _room(name)
        if room is not None:
            assert room in allowed, f"{module} ({here}) imports {name} ({room})"


def test_no_import_cycle_anywhere():
    """Tarjan's strongly connected components of the import graph (every import statement,
    function-local ones included): each component must be a single module."""
    graph = {m: sorted(n for n in _imports(p) if n in MODULES and n != m)
             for m, p in MODULES.items()}
    index, low, stack, on, cycles = {}, {}, [], set(), []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    assert not cycles, cycles


def _cli_calls(path: Path) -> list[int]:
    """Lines where a list or tuple of constants asks to run the command line
    (``[..., "-m", "sbr_codegen", ...]`` or ``["sbr-codegen", ...]``)."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.List | ast.Tuple):
            words = [e.value if isinstance(e, ast.Constant) else None for e in node.elts]
            pairs = zip(words[:-1], words[1:], strict=True)
            if "sbr-codegen" in words or any(a == "-m" and b in CLI_CALLS for a, b in pairs):
                out.append(node.lineno)
    return out


def test_only_the_command_line_runs_the_command_line():
    offenders = {str(p.relative_to(ROOT)): lines for p in SOURCES
                 if "cli" not in p.relative_to(ROOT).parts and (lines := _cli_calls(p))}
    assert not offenders
    # the check itself sees such a call
    assert _cli_calls(ROOT / "sbr_codegen" / "cli" / "bench.py")


def test_runtime_never_loads_sympy_or_casadi():
    code = ("import sys\n"
            "import sbr_codegen.runtime as r\n"
            "from sbr_codegen.runtime import compiled, manifest, metrics, scenario, signals, sim\n"
            "from sbr_codegen.runtime import control_face, scipy_face, plants, sensors\n"
            "r.simulate(r.load_case(1).with_changes(duration=0.01), 'ESMC')\n"
            "print(sorted(m for m in ('sympy', 'casadi') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"


def test_the_public_api_is_listed_and_documented():
    import sbr_codegen
    import sbr_codegen.runtime as r

    public = {"load_case", "simulate", "simulate_batch", "compiled", "ode", "linearize",
              "nonlinear_system", "Run"}
    assert public <= set(r.__all__) <= set(dir(r))
    assert public <= set(sbr_codegen.__all__) <= set(dir(sbr_codegen))
    for name in public:
        obj = getattr(sbr_codegen, name)
        assert obj is getattr(r, name) and (obj.__doc__ or "").strip(), name
    with pytest.raises(AttributeError, match="has no attribute 'simulat'"):
        r.simulat  # noqa: B018


def test_subcommand_modules_are_thin():
    for path in (ROOT / "sbr_codegen" / "cli").glob("*.py"):
        assert len(path.read_text().splitlines()) <= 150, path.name


def test_no_module_is_long():
    """One concern per module: none over 400 lines (outside generated/)."""
    long = {str(p.relative_to(ROOT)): n for p in SOURCES
            if (n := len(p.read_text().splitlines())) > 400}
    assert not long
