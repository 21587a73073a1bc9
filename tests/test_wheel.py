"""The package works installed as a wheel, outside the checkout: the wheel carries the
generated C (packaged from the top-level generated/) and builds its library on first use."""

import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(cmd, cwd, env, **kw):
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, check=True, **kw)


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A fresh venv with the wheel installed (dependencies from this venv, offline)."""
    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler")
    tmp = tmp_path_factory.mktemp("wheel")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "SBR_CODEGEN_CACHE")}
    src = tmp / "src"  # build from a copy: the build leaves nothing in the checkout
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        ".git", ".venv", "build", "*.egg-info", "results", "__pycache__", ".*_cache"))
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
          "-w", str(tmp / "dist"), str(src)], tmp, env)
    (wheel,) = (tmp / "dist").glob("sbr_codegen-*.whl")
    venv = tmp / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], tmp, env)
    py = venv / "bin" / "python"
    site = Path(_run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                     tmp, env).stdout.strip())
    (site / "deps-from-test-venv.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    _run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps",
          "--no-index", "-q", str(wheel)], tmp, env)
    elsewhere = tmp / "elsewhere"
    elsewhere.mkdir()
    return venv, site, elsewhere, env


def test_wheel_carries_the_generated_code_and_no_checkout_paths(installed):
    _, site, _, _ = installed
    names = {p.name for p in (site / "sbr_codegen" / "_generated").iterdir()}
    assert {"manifest.json", "sbr_paper.c", "sbr_paper.h"} <= names
    assert (site / "sbr_codegen" / "runtime" / "csrc" / "rollout.c").is_file()
    assert (site / "sbr_codegen" / "bench" / "c" / "bench_calls.c").is_file()
    # the derivation is sbr_codegen.derivation: nothing generic at the top of site-packages
    assert (site / "sbr_codegen" / "derivation" / "symbols.py").is_file()
    assert not (site / "derivation").exists()
    top = {p.name for p in site.iterdir() if not p.name.endswith((".dist-info", ".pth"))}
    assert top <= {"sbr_codegen", "__pycache__"}, top


def test_pyproject_lists_every_package_of_the_tree():
    """Every folder with an __init__.py is a package of the wheel (the list is explicit, for
    the package-dir mappings of generated/ and derivation/)."""
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"][
        "packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts)
             for p in (ROOT / "sbr_codegen").glob("**/__init__.py")}
    found |= {"sbr_codegen.derivation." + ".".join(p.parent.relative_to(ROOT / "derivation")
                                                  .parts) for p in
              (ROOT / "derivation").glob("*/__init__.py")}
    found |= {"sbr_codegen.derivation", "sbr_codegen._generated"}
    assert listed == found


def test_installed_commands_run_from_another_folder(installed):
    venv, site, elsewhere, env = installed
    code = ("from sbr_codegen.runtime import load_case, simulate\n"
            "import sbr_codegen.runtime.build as b\n"
            "run = simulate(load_case(1).with_changes(duration=0.5), 'ESMC')\n"
            "print(run.fell_at, b.ensure_built())")
    out = _run([str(venv / "bin" / "python"), "-c", code], elsewhere, env).stdout.split()
    assert out[0] == "None" and out[1].startswith(str(site))  # built beside the package
    _run([str(venv / "bin" / "sbr-codegen"), "simulate", "--case", "1", "--duration", "1",
          "--out", "c1"], elsewhere, env)
    assert (elsewhere / "c1" / "summary.json").is_file()
    # the C call-cost loop of the benchmark compiles the installed bench_calls.c
    costs = _run([str(venv / "bin" / "python"), "-c", "from sbr_codegen.bench import "
                  "call_costs; print(sorted(call_costs.c_ns_per_call(1000)))"],
                 elsewhere, env).stdout
    assert "'rk4_step'" in costs and "'ekf_update'" in costs
    # the exporter reads the derivation from the installed sbr_codegen.derivation
    _run([str(venv / "bin" / "sbr-codegen"), "export", "--out", "exp"], elsewhere, env)
    assert "derivation/symbols.py" in (elsewhere / "exp" / "sbr_esmc_math.c").read_text()
