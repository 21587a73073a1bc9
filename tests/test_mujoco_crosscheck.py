"""`sbr-codegen crosscheck` and `--model mujoco` through the command line: the JSON shape,
strict JSON, the refusals (the same limits; the missing extra named in one line)."""

import json

import pytest

from sbr_codegen.cli import main
from sbr_codegen.runtime.plants import mujoco as mj
from sbr_codegen.runtime.plants import mujoco_library

needs_mujoco = pytest.mark.skipif(mj.missing() is not None, reason=str(mj.missing()))


def _strict(text: str) -> dict:
    return json.loads(text, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c)))


@needs_mujoco
def test_crosscheck_writes_its_report_and_the_promised_json(tmp_path, capsys):
    out = tmp_path / "cc"
    assert main(["crosscheck", "--out", str(out), "--json", "--duration", "7",
                 "--cases", "1,5"]) == 0
    res = _strict(capsys.readouterr().out)
    assert res == _strict((out / "crosscheck.json").read_text())
    assert [(r["M_R"], r["L_r"]) for r in res["riders"]] == [(0.0, 0.0), (80.0, 1.8),
                                                             (200.0, 3.0)]
    for r in res["riders"]:
        assert set(r["unstable_pole"]) == {"paper", "lagrangian", "lagrangian_relative",
                                           "mujoco"}
        # MuJoCo's pole is the physical models', not the paper's (which counts the rider
        # twice) -- except without a rider, where the two agree
        assert r["unstable_pole"]["mujoco"] == pytest.approx(
            r["unstable_pole"]["lagrangian_relative"], rel=1e-3)
    case1 = res["cases"]["1"]
    assert set(case1) == {"ESMC", "SMC", "LQR", "ELQR"}
    assert case1["ESMC"]["fell"] is False and case1["ESMC"]["fell_at"] is None
    assert case1["SMC"]["fell"] is True and 4 < case1["SMC"]["fell_at"] < 6  # 4.65 s
    assert case1["SMC"]["paper_plant"]["fell_at"] == pytest.approx(6.917)
    assert abs(case1["ESMC"]["M_R_hat_final"] - 200) < 10
    fw = res["firmware"]
    assert fw["fell_at"] is None and fw["max_abs_theta_p_difference"] < 1e-12
    assert fw["estimate_final"] == pytest.approx(fw["compiled_estimate_final"], rel=1e-9)
    claims = {c["claim"]: c for c in res["conclusions"]}
    first = next(c for k, c in claims.items() if k.startswith("Case 1"))
    assert first["on_paper_plant"] is True and first["on_mujoco"] is True
    # the EKF's conclusions give each case's final estimate in the quantity's unit
    for name, unit, other in (("M_R", "kg", "m"), ("L_r", "m", "kg")):
        ekf = next(c for k, c in claims.items() if k.startswith(f"The EKF finds {name}"))
        assert f" {unit} (true " in ekf["evidence"] and f" {other} (true " not in ekf["evidence"]
    md = (out / "crosscheck.md").read_text()
    for heading in ("Which of the paper's conclusions hold", "What differs", "1. Lin",
                    "2. Open", "3. The seven", "4. The exported", "5. Candidate"):
        assert heading in md
    for name in ("open_loop.png", "firmware.png"):
        assert (out / name).stat().st_size > 0


@needs_mujoco
def test_crosscheck_refuses_work_beyond_the_limits(tmp_path, capsys):
    assert main(["crosscheck", "--duration", "1e7", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "max_steps_per_run" in err[0]
    assert not (tmp_path / "x").exists()


@needs_mujoco
def test_simulate_with_model_mujoco_runs_every_controller(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(["simulate", "--case", "1", "--model", "mujoco", "--duration", "1",
                 "--controllers", "ESMC,SMC,LQR,ELQR", "--out", str(out)]) == 0
    s = _strict((out / "summary.json").read_text())
    assert s["settings"]["simulation"]["model"] == "mujoco"
    assert s["settings"]["mujoco"]["timestep"] == 0.001  # the plant's settings are stated
    assert all(s[c]["fell"] is False for c in ("ESMC", "SMC", "LQR", "ELQR"))


def test_without_the_extra_every_mujoco_command_exits_2_naming_it(tmp_path, capsys,
                                                                 monkeypatch):
    monkeypatch.setattr(mujoco_library, "wheel_folder", lambda: None)
    commands = [["simulate", "--case", "1", "--model", "mujoco", "--out", str(tmp_path / "a")],
                ["sweep", "--model", "mujoco", "--mr", "0:1:2", "--lr", "0:1:2",
                 "--out", str(tmp_path / "b")],
                ["reproduce", "--model", "mujoco", "--out", str(tmp_path / "c")],
                ["crosscheck", "--out", str(tmp_path / "d")]]
    for argv in commands:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "mujoco extra" in err[0], (argv, err)
    assert not any(tmp_path.iterdir())


def test_a_bad_mujoco_setting_is_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('[rider]\nM_R = 80.0\nL_r = 1.8\n[mujoco]\ncone = "round"\n'
                   "[gains.ESMC]\nK_theta = 2.0\na_theta = 1.0\nK_delta = 1.0\na_delta = 1.0\n"
                   "[gains.SMC]\nK_theta = 2.0\na_theta = 1.0\nK_delta = 1.0\na_delta = 1.0\n")
    assert main(["simulate", "--scenario", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert "mujoco.cone" in err and "pyramidal, elliptic" in err


class _Counted(Exception):
    """Raised by the stand-in of _run_all once it has counted a part's runs."""


@needs_mujoco
def test_the_progress_total_is_every_run_of_parts_3_and_5(monkeypatch):
    """n_runs, the total the progress bar counts to, is what the parts hand to the runner,
    each part handing it the progress it was given."""
    from sbr_codegen.studies import crosscheck

    made, told = [], []

    def count(jobs, threads, progress):
        made.append(len(jobs))
        told.append(progress)
        raise _Counted

    def progress(n):  # the bar's own (never called: the stand-in runs nothing)
        raise AssertionError(n)

    monkeypatch.setattr(crosscheck, "_run_all", count)
    cases_ = crosscheck.scenarios(1.0, (1, 5))
    for part in (crosscheck.cases, crosscheck.differences):
        with pytest.raises(_Counted):
            part(cases_, progress=progress)
    assert sum(made) == crosscheck.n_runs(cases_)
    assert told == [progress, progress]


def test_the_yaw_distrusting_switch_scales_only_the_yaw_variances_by_1e8():
    """Its description's "1e8 times less" on R of delta and delta_dot, the rest as the
    case's (1e-12: x * 1e8 / x rounds to 1e8 within an ulp or two)."""
    import numpy as np

    from sbr_codegen.runtime.scenario import load_case
    from sbr_codegen.studies import crosscheck

    sc = load_case(1)
    switch = next(s for s in crosscheck.SWITCHES if s.name == "mujoco_ekf_distrusts_yaw")
    R = crosscheck._changes(switch, sc)["R"]
    base = sc.ekf.R
    assert np.diag(R) / np.diag(base) == pytest.approx([1, 1, 1, 1, 1e8, 1e8], rel=1e-12)
    off = ~np.eye(6, dtype=bool)
    assert np.array_equal(R[off], base[off])


def test_without_a_duration_each_case_keeps_its_own():
    from sbr_codegen.runtime.scenario import load_case
    from sbr_codegen.studies import crosscheck

    for n, sc in crosscheck.scenarios(case_numbers=(1, 5)).items():
        assert sc.simulation.duration == load_case(n).simulation.duration
        assert tuple(sc.simulation.controllers) == crosscheck.EVERY


def test_the_firmware_loop_falls_when_the_engine_reports_a_bad_step(monkeypatch):
    """A MuJoCo step that reports its state bad ends the firmware's run at that period even
    when the states it returns are finite and upright (stand-ins for the exported library
    and the engine; the compiled run beside it is the real one)."""
    from pathlib import Path
    from types import SimpleNamespace

    import numpy as np

    from sbr_codegen.runtime.scenario import load_case
    from sbr_codegen.studies import crosscheck_firmware as cf

    def esmc_step(state, y, ref, u):  # the exported step: writes its two voltages
        u[0], u[1] = 1.0, 0.0
        return 0

    def estimate(state, est):
        est[0], est[1] = 80.0, 1.8

    lib = SimpleNamespace(sbr_esmc_state_size=lambda: 8, sbr_esmc_init_default=lambda s: None,
                          sbr_esmc_step=esmc_step, sbr_esmc_estimate=estimate)
    steps = iter(range(10**6))

    class Engine:
        def reset(self, x0):
            return np.asarray(x0, float)

        def step(self, u, d, Ts):
            k = next(steps)
            return np.full(6, 0.01), k == 3  # finite and upright; bad at the 4th period

    monkeypatch.setattr(cf, "_library", lambda folder: lib)
    monkeypatch.setattr(cf, "mj", SimpleNamespace(plant=lambda sc, p: Engine()))
    sc = load_case(1).with_changes(None, duration=0.02)
    out = cf.firmware(Path("unused"), sc)
    assert out.fell_at == pytest.approx(4 * sc.simulation.Ts)
    assert len(out.theta_p) == 4  # x0 and the three good periods
