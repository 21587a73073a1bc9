"""The layout is the architecture: each room imports only the rooms before it, and the
runtime (the compiled face, simulations) never loads SymPy or CasADi."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: The flow derive -> generate -> run -> study -> report -> cli; a room may import its own
#: and earlier rooms. ``atomic`` (the one file writer) is a leaf every room may use.
ORDER = ("derivation", "codegen", "runtime", "baselines", "bench", "studies", "report", "cli")
#: Earlier rooms a room must not import although they come before it.
FORBIDDEN = {"runtime": {"derivation", "codegen"}}


def _room(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] == "derivation":
        return "derivation"
    if parts[0] == "sbr_codegen" and len(parts) > 1 and parts[1] in ORDER:
        return parts[1]
    return None


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = set()
    for node in ast.walk(tree):  # function-level imports count too
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
            out.update(f"{node.module}.{a.name}" for a in node.names)
    return out


SOURCES = sorted([*ROOT.glob("derivation/**/*.py"), *ROOT.glob("sbr_codegen/**/*.py")])


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_run_one_way(path):
    module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
    here = _room(module)
    if here is None:  # sbr_codegen/__init__, __main__ (-> cli), atomic (imports nothing)
        allowed = {"cli"} if path.name == "__main__.py" else set()
    else:
        allowed = set(ORDER[:ORDER.index(here) + 1]) - FORBIDDEN.get(here, set())
    for name in _imports(path):
        room = _room(name)
        if room is not None:
            assert room in allowed, f"{module} ({here}) imports {name} ({room})"


def test_runtime_never_loads_sympy_or_casadi():
    code = ("import sys\n"
            "import sbr_codegen.runtime as r\n"
            "from sbr_codegen.runtime import compiled, manifest, metrics, scenario, signals, sim\n"
            "from sbr_codegen.runtime import control_face, scipy_face\n"
            "r.simulate(r.load_case(1).with_changes(duration=0.01), 'ESMC')\n"
            "print(sorted(m for m in ('sympy', 'casadi') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]"


def test_subcommand_modules_are_thin():
    for path in (ROOT / "sbr_codegen" / "cli").glob("*.py"):
        assert len(path.read_text().splitlines()) <= 150, path.name
