"""A structural model edit flows through the whole toolchain with no other edit: a constant
added to the table (``t_a``, the load torque on each motor shaft that the paper's Eq 31
names and then sets to zero) and used in one free-body equation reaches the generated
functions, the scenario schema ([robot]), simulate, sweep, export and the faces after
``make regenerate`` -- in a temporary copy of the tree (nothing is left in the checkout).
The MuJoCo model, which does not express t_a, refuses it in one line."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: The two edits a user makes: a row of the table, and the constant in Eq 31.
ROW = ('    _c0("K_f", 0.0, "N m s/rad", "K_f", "motor viscous friction constant (paper: 0)"),\n',
       '    _c0("K_f", 0.0, "N m s/rad", "K_f", "motor viscous friction constant (paper: 0)"),\n'
       '    _c0("t_a", 0.0, "N m", "t_a", "load torque on each motor shaft (Eq 31)"),\n')
EQ31 = ("    return K_m * current - K_f * theta_W_dot  # Eqs 28, 31 -> 46, 47\n",
        "    return K_m * current - K_f * theta_W_dot - S.t_a  # Eqs 28, 31 -> 46, 47\n")


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert text.count(old) == 1, f"{path.name}: the edit's anchor moved"
    path.write_text(text.replace(old, new))


def _run(cmd, cwd, env, check=True):
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, check=check)


@pytest.fixture(scope="module")
def edited(tmp_path_factory):
    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler")
    tree = tmp_path_factory.mktemp("edit") / "tree"
    shutil.copytree(ROOT, tree, symlinks=True, ignore=shutil.ignore_patterns(
        ".git", ".venv", "build", "*.egg-info", "results", "__pycache__", ".*_cache", "tests",
        "docs", "site"))
    _edit(tree / "derivation" / "symbols.py", *ROW)
    _edit(tree / "derivation" / "newton.py", *EQ31)
    if "import symbols as S" not in (tree / "derivation" / "newton.py").read_text():
        pytest.fail("newton.py no longer imports the symbols module as S")
    env = {k: v for k, v in os.environ.items() if k != "SBR_CODEGEN_CACHE"}
    env["PYTHONPATH"] = str(tree)  # the copy's packages, not the checkout's
    _run([sys.executable, "-m", "sbr_codegen.codegen.emit", "--out", "generated"], tree, env)
    _run([sys.executable, "-m", "sbr_codegen.runtime.build"], tree, env)
    return tree, env


def test_the_generated_code_carries_the_new_constant(edited):
    tree, _ = edited
    manifest = json.loads((tree / "generated" / "manifest.json").read_text())
    names = manifest["param_names"]
    before = json.loads((ROOT / "generated" / "manifest.json").read_text())["param_names"]
    assert names == before[:before.index("K_f") + 1] + ["t_a"] + before[before.index("K_f") + 1:]
    assert "t_a" in manifest["models"]["paper"]["expressions"]["x_dot[1]"]
    header = (tree / "generated" / "sbr_paper.h").read_text()
    assert f"#define SBR_PAPER_NP {len(names)}" in header
    assert f"#define SBR_PAPER_P_t_a {names.index('t_a')}" in header


def test_simulate_and_sweep_take_the_constant_from_the_robot_section(edited, tmp_path):
    tree, env = edited
    base = (tree / "sbr_codegen" / "runtime" / "scenarios" / "case1.toml").read_text()
    ends = {}
    for t_a in (0.0, 0.5):
        scenario = tmp_path / f"t_a_{t_a}.toml"
        scenario.write_text(base + f"\n[robot]\nt_a = {t_a}\n")
        out = tmp_path / f"sim_{t_a}"
        _run([sys.executable, "-m", "sbr_codegen", "simulate", "--scenario", str(scenario),
              "--duration", "1", "--out", str(out), "--controllers", "ESMC"], tree, env)
        summary = json.loads((out / "summary.json").read_text())
        assert summary["settings"]["robot"] == {"t_a": t_a}
        ends[t_a] = summary["ESMC"]["x_wm_end"]
    # a load torque on both wheels (Eq 31) drives the robot: the run must change
    assert ends[0.5] != ends[0.0]
    _run([sys.executable, "-m", "sbr_codegen", "sweep", "--scenario", str(scenario),
          "--mr", "0:200:2", "--lr", "0:3:2", "--duration", "0.5", "--out",
          str(tmp_path / "sweep")], tree, env)
    assert (tmp_path / "sweep" / "sweep.npz").is_file()
    bad = tmp_path / "bad.toml"
    bad.write_text(base + "\n[robot]\nt_a = -1.0\n")
    refused = _run([sys.executable, "-m", "sbr_codegen", "simulate", "--scenario", str(bad),
                    "--out", str(tmp_path / "no")], tree, env, check=False)
    assert refused.returncode == 2 and "robot.t_a = -1.0 is not allowed" in refused.stderr
    assert not (tmp_path / "no").exists()


def test_the_faces_and_the_export_follow(edited, tmp_path):
    tree, env = edited
    code = ("import numpy as np\n"
            "from sbr_codegen.runtime import compiled as g, ode, linearize\n"
            "p = g.params(t_a=0.2)\n"
            "assert p.shape == (len(g.PARAM_NAMES),) and p[g.PARAM_NAMES.index('t_a')] == 0.2\n"
            "x0 = np.zeros(6)\n"
            "f = ode(u=[0.0, 0.0], p=p)(0.0, x0)\n"
            "f0 = ode(u=[0.0, 0.0], p=g.params())(0.0, x0)\n"
            "assert f[3] != f0[3]  # the load torque accelerates the travel (Eq 42)\n"
            "lin = linearize(x0, np.zeros(2), p)\n"
            "print(lin.nstates, len(lin.input_labels))\n")
    assert _run([sys.executable, "-c", code], tree, env).stdout.split() == ["6", "2"]
    out = tmp_path / "export"
    _run([sys.executable, "-m", "sbr_codegen", "export", "--out", str(out)], tree, env)
    names = json.loads((tree / "generated" / "manifest.json").read_text())["param_names"]
    assert f"SBR_ESMC_P_t_a {names.index('t_a')}" in (out / "sbr_esmc.h").read_text()
    _run(["make", "-C", str(out)], tree, env)  # the export's strict flags


def test_the_mujoco_model_refuses_a_constant_it_cannot_express(edited, tmp_path):
    tree, env = edited
    base = (tree / "sbr_codegen" / "runtime" / "scenarios" / "case1.toml").read_text()
    scenario = tmp_path / "mj.toml"
    scenario.write_text(base + "\n[robot]\nt_a = 0.5\n")
    out = _run([sys.executable, "-m", "sbr_codegen", "simulate", "--scenario", str(scenario),
                "--model", "mujoco", "--out", str(tmp_path / "no")], tree, env, check=False)
    assert out.returncode == 2
    assert "robot.t_a = 0.5 is not allowed with model = mujoco" in out.stderr
    assert out.stderr.count("\n") == 1 and not (tmp_path / "no").exists()
