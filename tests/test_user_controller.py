"""The PD example of the docs (tutorial 3), done for real: a user adds a PD law as one SymPy
file under derivation/controllers/, regenerates, runs a scenario with it and measures it in
Table 7 -- in a temporary copy of the tree (nothing is left in the checkout)."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: derivation/controllers/pd.py of the walk-through (docs/tutorials/03-control-law-and-table7.md).
PD_LAW = '''"""PD control of the pitch and yaw errors (Eqs 59-60)."""

import sympy as sp

from sbr_codegen.derivation import symbols as S
from sbr_codegen.derivation.controllers import ControlLaw

K_p, K_d, K_yaw_p, K_yaw_d = sp.symbols("K_p K_d K_yaw_p K_yaw_d", positive=True)


def law() -> ControlLaw:
    e, e_dot = S.theta_p - S.theta_d, S.theta_p_dot - S.theta_d_dot
    e_yaw, e_yaw_dot = S.delta - S.delta_d, S.delta_dot - S.delta_d_dot
    return ControlLaw(v_theta=K_p * e + K_d * e_dot,
                      v_delta=-(K_yaw_p * e_yaw + K_yaw_d * e_yaw_dot),
                      diagnostics=(("theta_e", e), ("delta_e", e_yaw)),
                      gains=(K_p, K_d, K_yaw_p, K_yaw_d))
'''

#: pd.toml of the walk-through: the nominal rider, PD and the paper's SMC side by side.
PD_SCENARIO = '''[case]
title = "PD against SMC, nominal rider"

[rider]
M_R = 80.0
L_r = 1.8

[simulation]
duration = 5.0
controllers = ["PD", "SMC"]

[gains.PD]
K_p = 4000.0
K_d = 1000.0
K_yaw_p = 100.0
K_yaw_d = 50.0

[gains.SMC]
K_theta = 2.0
a_theta = 1.0
K_delta = 1.0
a_delta = 1.0
'''


def _run(cmd, cwd, env):
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, check=True)


def test_pd_law_regenerates_runs_and_stays_upright(tmp_path):
    if shutil.which("cc") is None and shutil.which("gcc") is None:
        pytest.skip("no C compiler")
    tree = tmp_path / "tree"
    shutil.copytree(ROOT, tree, symlinks=True, ignore=shutil.ignore_patterns(
        ".git", ".venv", "build", "*.egg-info", "results", "__pycache__", ".*_cache", "tests",
        "docs"))  # symlinks: sbr_codegen/derivation stays the link to the copy's derivation/
    (tree / "derivation" / "controllers" / "pd.py").write_text(PD_LAW)
    (tree / "pd.toml").write_text(PD_SCENARIO)
    env = {k: v for k, v in os.environ.items() if k != "SBR_CODEGEN_CACHE"}
    env["PYTHONPATH"] = str(tree)  # the copy's packages, not the checkout's
    # make regenerate = emit + build
    _run([sys.executable, "-m", "sbr_codegen.codegen.emit", "--out", "generated"], tree, env)
    _run([sys.executable, "-m", "sbr_codegen.runtime.build"], tree, env)
    assert "int sbr_paper_pd(" in (tree / "generated" / "sbr_paper.h").read_text()
    out = _run([sys.executable, "-m", "sbr_codegen", "simulate", "--scenario", "pd.toml",
                "--out", "out"], tree, env).stdout
    assert "PD  : upright" in out
    s = json.loads((tree / "out" / "summary.json").read_text())
    assert s["PD"]["fell"] is False and s["PD"]["steps"] == 5000
    assert s["PD"]["max_abs_theta_after_skip"] < 1e-4
    assert s["PD"]["steady_state_error"] < 1e-5
    # Table 7 measures the new law beside the others, and names K_theta only for the laws
    # that have one (PD's first gain is K_p)
    code = ("import json\n"
            "from sbr_codegen.runtime.scenario import load_case\n"
            "from sbr_codegen.studies.reproduce import cases, table7\n"
            "sc = load_case(4).with_gains('PD', [4000.0, 1000.0, 100.0, 50.0])\n"
            "sc = sc.with_changes(duration=1.0, controllers=['PD', 'ESMC', 'SMC'])\n"
            "t = table7.measure({4: sc}, {4: cases.run_scenario(sc)[1]}, threads=1)\n"
            "print(json.dumps({'rows': list(t['rows']), 'K_theta': t['K_theta']}))\n")
    t7 = json.loads(_run([sys.executable, "-c", code], tree, env).stdout)
    assert t7 == {"rows": ["PD", "ESMC", "SMC"], "K_theta": {"ESMC": 2.0, "SMC": 50.0}}
    assert not (ROOT / "derivation" / "controllers" / "pd.py").exists()
