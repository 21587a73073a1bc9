"""The input contract (issue 10), one test per symptom found by hand: every input runs to
the end or is refused in one line (exit 2, nothing written); physics that leaves the
valid region is a result; work is estimated and refused before anything is allocated."""

import json
import math
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from sbr_codegen import atomic
from sbr_codegen.cli import main
from sbr_codegen.runtime import comparison, limits, metrics, sim
from sbr_codegen.runtime.scenario import ScenarioError, load, load_case
from sbr_codegen.studies.reproduce import cases
from tests.test_scenarios import BASE  # a minimal scenario: a rider and both gains


def scenario_file(tmp_path, extra: str = "", base: str = BASE, name: str = "s.toml"):
    p = tmp_path / name
    p.write_text(base + extra, encoding="utf-8")
    return p


def strict(path):
    def refuse(token):
        raise AssertionError(f"{path.name}: non-strict JSON token {token}")

    return json.loads(path.read_text(encoding="utf-8"), parse_constant=refuse)


def refused(argv, capsys, tmp_path, *needles) -> str:
    """``argv`` exits 2 with one stderr line holding every needle; nothing is written."""
    before = sorted(tmp_path.rglob("*"))
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    assert sorted(tmp_path.rglob("*")) == before
    return lines[0]


def every_null_has_a_reason(m: dict) -> None:
    for key, value in m.items():
        if isinstance(value, dict) and key != "null_reasons":
            every_null_has_a_reason(value)
        elif value is None and "null_reasons" in m:
            assert key in m["null_reasons"], key
        assert not (isinstance(value, float) and not math.isfinite(value)), key


# --------------------------------------------------------------------- falls are results
@pytest.mark.parametrize("extra", ["[initial]\ntheta_p = 10.0\n",
                                   "[simulation]\nduration = 0.5\n"])
def test_a_run_that_falls_in_its_first_period_is_a_result(tmp_path, capsys, extra):
    base = BASE.replace("M_R = 100.0", "M_R = 1e300") if "duration" in extra else BASE
    path = scenario_file(tmp_path, extra, base)
    out = tmp_path / "out"
    assert main(["simulate", "--scenario", str(path), "--out", str(out), "--duration",
                 "0.5"]) == 0
    stdout = capsys.readouterr().out
    assert stdout.count("fell at t = 0.001 s") == 2
    s = strict(out / "summary.json")
    for c in ("ESMC", "SMC"):
        assert s[c]["fell"] is True and s[c]["fell_at"] == 0.001 and s[c]["steps"] == 0
        assert s[c]["v_theta_initial"] is None
    every_null_has_a_reason(s)
    for png in ("states.png", "ekf.png"):
        assert (out / png).stat().st_size > 10_000
    data = np.load(out / "timeseries.npz")
    assert data["ESMC_x"].shape == (1, 6) and data["ESMC_u"].shape == (0, 2)
    assert data["ESMC_fell_at"].tolist() == [0.001]


@pytest.mark.parametrize("extra", ["[initial]\nx_wm = 1e308\nx_wm_dot = -1e308\n",
                                   "[case]\ntitle = \"$\\\\frac{$ is text, not TeX\"\n"])
def test_extreme_states_and_titles_are_drawn(tmp_path, extra):
    out = tmp_path / "out"
    assert main(["simulate", "--scenario", str(scenario_file(tmp_path, extra)), "--duration",
                 "0.01", "--out", str(out)]) == 0
    assert (out / "states.png").stat().st_size > 10_000
    strict(out / "summary.json")


def test_huge_gain_falls_at_the_first_period_without_nan():
    sc = load_case(1).with_changes(duration=0.1)
    run = sim.simulate(sc.with_gains("SMC", np.array([1e300, 1.0, 1.0, 1.0])), "SMC")
    assert run.fell_at == 0.001 and len(run.u) == 0 and np.isfinite(run.x).all()


def test_metrics_of_an_empty_run_are_null_with_reasons():
    empty = np.zeros(0)
    m = metrics.run_metrics(empty, np.zeros((0, 6)), empty, empty, 0.001, settle_band=1e-5)
    assert m["fell"] is True and m["fell_at"] == 0.001
    assert all(v is None for k, v in m.items() if k not in ("fell", "fell_at", "null_reasons"))
    assert set(m["null_reasons"]) == {k for k, v in m.items() if v is None}
    rows = comparison.comparison_rows({"t": empty, "x": np.zeros((0, 6)), "v_theta": empty},
                                   {"t": np.zeros(3), "x": np.zeros((3, 6)),
                                    "v_theta": np.zeros(3)})
    assert all(rows[k] is None for k, _, _ in comparison.COMPARISON_ROWS)
    assert metrics.ekf_metrics(empty, empty, 3.0)["final_error"] is None


def test_a_run_that_falls_in_its_last_period(tmp_path):
    sc = load_case(1).with_changes(duration=10.0)
    fell_at = sim.simulate(sc, "SMC").fell_at
    assert fell_at is not None and 5.0 < fell_at < 10.0
    last = sc.with_changes(duration=fell_at)  # the fall happens in the last period
    run = sim.simulate(last, "SMC")
    assert run.fell_at == fell_at and len(run.u) == last.n_steps - 1
    runs, res = cases.run_scenario(last)
    m = res.metrics
    assert m["SMC"]["fell"] and m["SMC"]["steps"] == last.n_steps - 1
    assert m["ESMC"]["fell"] is False and m["ESMC"]["steps"] == last.n_steps
    every_null_has_a_reason(res.to_json())
    out = tmp_path / "out"
    assert main(["simulate", "--case", "1", "--duration", f"{fell_at!r}", "--out",
                 str(out)]) == 0
    s = strict(out / "summary.json")
    assert s["SMC"]["fell_at"] == fell_at and s["SMC"]["settling_time"] is None
    assert s["SMC"]["null_reasons"]["settling_time"].startswith("the run fell")


def test_huge_voltages_give_null_not_infinity():
    v = np.array([1e200, -1e200, 1e308, -1e308])
    t = np.arange(4) * 1e-3
    m = metrics.run_metrics(t, np.zeros((4, 6)), v, np.zeros(4), None, settle_band=1e-5)
    assert m["rms_v_theta"] == pytest.approx(1e308 * math.sqrt(0.5 + 2e-216), rel=1e-12)
    assert m["chattering"] is None and m["null_reasons"]["chattering"] == metrics.OVERFLOW


@pytest.mark.parametrize("M_R", [0.0, 5e-324])
def test_zero_or_tiny_true_mass_gives_strict_json(tmp_path, M_R):
    path = scenario_file(tmp_path, base=BASE.replace("M_R = 100.0", f"M_R = {M_R!r}"))
    out = tmp_path / "out"
    assert main(["simulate", "--scenario", str(path), "--duration", "0.6", "--out",
                 str(out)]) == 0
    ekf = strict(out / "summary.json")["ekf"]["M_R"]
    if M_R == 0:
        assert ekf["final_error_pct"] is None
        assert ekf["null_reasons"]["final_error_pct"] == "the truth is 0"
    huge = metrics.ekf_metrics(np.arange(2.0), np.array([1e300, 1e300]), 1e-320)
    assert huge["final_error_pct"] is None
    assert huge["null_reasons"]["final_error_pct"] == metrics.OVERFLOW


# --------------------------------------------------------------------- work is estimated
@pytest.fixture
def no_runs(monkeypatch):
    """The compiled rollout made unreachable: a refusal that comes up front never gets to it
    (the check is of what ran, not of how long it took)."""
    def started(*_args):
        raise AssertionError("a closed-loop run started before the work was refused")

    monkeypatch.setattr(sim, "_lib", started)


def test_the_estimate_refuses_before_allocating(no_runs):
    sc = load_case(1).with_changes(duration=1e12)
    tracemalloc.start()
    with pytest.raises(ScenarioError, match=r"1e\+15 periods per run.*max_steps_per_run"):
        sim.simulate(sc, "ESMC")
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 1_000_000  # 1e15 periods' series would be petabytes


@pytest.mark.parametrize("argv,needles", [
    (["reproduce", "--duration", "1e12"], ["reproduce with --duration 1e+12", "max_steps_per_run"]),
    (["simulate", "--case", "1", "--duration", "1e7"],
     ["case1.toml with --duration 1e+07", "1e+10 periods per run", "TB of memory"]),
    (["simulate", "--case", "1", "--duration", "1e4"],
     ["1e+07 periods", "GB of memory", "use a shorter duration or --summary-only"]),
    (["sweep", "--mr", "0:250:2000", "--lr", "0:3:1000"], ["2,000,000 grid points"]),
    (["sweep", "--duration", "1e6"], ["periods in all", "max_steps_per_command"]),
    (["audit", "--closed-loop-duration", "1e9"], ["max_steps_per_run"]),
])
def test_commands_refuse_runaway_work_up_front(tmp_path, capsys, monkeypatch, no_runs, argv,
                                               needles):
    monkeypatch.chdir(tmp_path)
    refused([*argv, "--out", str(tmp_path / "out")], capsys, tmp_path, *needles)


@pytest.mark.parametrize("extra,needle", [
    ("[simulation]\nTs = 1e-300\n", "max_steps_per_run"),
    ("[simulation]\nTs = 1e-9\n", "6e+10 periods per run"),
    ("[simulation]\nsubsteps = 2000000000\n", "max_substeps_per_run"),
    ("[simulation]\nsubsteps = 20000000000\n", "simulation.substeps = 20000000000"),
    ("[simulation]\nTs = 100.0\n", "expected at least one sampling period"),
    ("[simulation]\nduration = 1e-9\n", "expected at least one sampling period"),
    ("[reference]\ndelta_frequency = 1e300\n", "Nyquist frequency 500 Hz"),
    ("[reference]\ndelta_amplitude = 1e305\ndelta_frequency = 400.0\n", "finite number"),
    ("[limits]\nmax_memory_gb = 1e-6\n", "max_memory_gb"),
])
def test_runaway_or_inconsistent_settings_are_refused(tmp_path, capsys, extra, needle):
    path = scenario_file(tmp_path, extra)
    refused(["simulate", "--scenario", str(path), "--out", str(tmp_path / "o")], capsys,
            tmp_path, "s.toml", needle)


def test_summary_only_runs_what_keeping_the_series_cannot(tmp_path, capsys):
    rider = BASE.replace("M_R = 100.0", "M_R = 200.0").replace("L_r = 2.0", "L_r = 3.0")
    path = scenario_file(tmp_path, "[limits]\nmax_memory_gb = 0.005\n", rider)
    out = tmp_path / "o"
    refused(["simulate", "--scenario", str(path), "--duration", "10", "--out", str(out)],
            capsys, tmp_path, "--summary-only")
    assert main(["simulate", "--scenario", str(path), "--duration", "10", "--out", str(out),
                 "--summary-only"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]
    s = strict(out / "summary.json")
    every_null_has_a_reason(s)
    res = cases.run_scenario(load(path).with_changes(duration=10.0, max_memory_gb=4.0))[1]
    full, full_ekf = res.metrics, res.ekf
    for c in ("ESMC", "SMC"):  # the online summary agrees with the kept series
        for key in ("fell", "fell_at", "max_abs_v_theta", "x_wm_end"):
            want = full[c][key]
            assert s[c][key] == (want if want is None else pytest.approx(want, rel=1e-12))
        assert s[c]["rms_v_theta"] is None
    assert s["SMC"]["fell"] and not s["ESMC"]["fell"]  # case 1's rider: SMC falls at 6.9 s
    assert s["ESMC"]["settling_time"] == pytest.approx(full["ESMC"]["settling_time"], abs=1e-3)
    assert s["ekf"]["M_R"]["final_error"] == pytest.approx(full_ekf["M_R"]["final_error"])


def test_limits_estimate_message_names_the_limit_and_the_estimate():
    sc = load_case(1).with_changes(duration=1e4)
    over = limits.excess(limits.runs(sc, 2, kept=2), sc.limits)
    assert any("max_memory_gb" in o and "GB of memory" in o for o in over)
    assert limits.excess(limits.runs(sc, 2), sc.limits) == []  # summaries only: fits


# --------------------------------------------------------------------- text is text
@pytest.mark.parametrize("body,needle", [
    (b"[rider\x00]", "NUL character at offset 6"),
    (b"\xff\xfe[\x00r", "UTF-16 text"),
    ("[rider]\nM_R = 1.0\n".encode("utf-16"), "UTF-16 text"),
    (b"\x80abc", "not UTF-8 text (byte 0x80 at offset 0)"),
    (b"[rider]\nM_R = 1.0 # caf\xe9\n", "not UTF-8 text (byte 0xe9"),
    (("x = " + "[" * 5000 + "]" * 5000).encode(), "nested too deeply"),
    (b"[rider]\nM_R = " + b"9" * 5000 + b"\n", "not valid TOML"),
    (b"[rider]\n" + b"k" * 100_000 + b" = 1\n", "unknown key rider."),
    (b"#" * 1_000_001, "larger than 1,000,000 bytes"),
    (b"[gains]\nESMC = 3\n", "gains.ESMC = 3 is not allowed"),
    # [paper] passes through the runtime as data; the studies' paper model refuses it
    (BASE.encode() + b"[paper]\nsmc_stabel = true\n", "unknown key paper.smc_stabel"),
    (BASE.encode() + b"[paper]\nsmc_stable = \"yes\"\n",
     "paper.smc_stable = 'yes' is not allowed"),
    (b"[paper]\nsmc_stable = nan\n", "paper.smc_stable = nan is not allowed"),
    (b"[case]\ntitle = \"a\\nb\"\n", "case.title = 'a\\nb' is not allowed"),
    (b"[ekf]\nR = [[1e400]]\n", "ekf.R = <not an 6 x 6 table"),
])
def test_text_that_is_not_a_scenario_is_refused_in_one_short_line(tmp_path, capsys, body, needle):
    path = tmp_path / "s.toml"
    path.write_bytes(body)
    line = refused(["simulate", "--scenario", str(path), "--out", str(tmp_path / "o")],
                   capsys, tmp_path, "s.toml", needle)
    assert len(line) < 800


def test_folders_missing_and_unreadable_files_are_refused(tmp_path, capsys, monkeypatch):
    (tmp_path / "d.toml").mkdir()
    refused(["simulate", "--scenario", str(tmp_path / "d.toml")], capsys, tmp_path, "is a folder")
    refused(["simulate", "--scenario", str(tmp_path / "no.toml")], capsys, tmp_path,
            "does not exist")
    path = scenario_file(tmp_path)

    def denied(self, *a, **k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(type(path), "open", denied)
    refused(["simulate", "--scenario", str(path)], capsys, tmp_path, "cannot be read",
            "Permission denied")


# --------------------------------------------------------------------- arguments
@pytest.mark.parametrize("argv,needle", [
    (["simulate", "--case", "1", "--duration", "nan"], "simulation.duration = nan"),
    (["simulate", "--case", "1", "--duration", "inf"], "simulation.duration = inf"),
    (["simulate", "--case", "1", "--duration", "-1"], "expected a duration > 0 s"),
    (["simulate", "--case", "1", "--duration", "0x10"], "'0x10' is not a number"),
    (["sweep", "--k-theta", "0"], "gains.K_theta = 0.0 is not allowed"),
    (["sweep", "--mr=-1:250:3"], "rider.M_R = -1.0 is not allowed"),
    (["sweep", "--lr", "0:nan:3"], "rider.L_r = nan"),
    (["sweep", "--mr", "0:250:0"], "count >= 2"),
    (["sweep", "--mr", "5:1:3"], "start < stop"),
    (["sweep", "--threads", "0"], "a number of C threads, an integer 1-64"),
    (["sweep", "--threads", "99999999999999999999"], "an integer 1-64"),
    (["sweep", "--workers", "1000"], "a number of Dask workers"),
    (["sweep", "--case", "9"], "one of the paper's cases"),
    (["reproduce", "--cases", "1-1000000000"], "case numbers 1-7"),
    (["reproduce", "--cases", "7-1"], "case numbers 1-7"),
    (["audit", "--closed-loop-duration", "1e-9"], "at least one sampling period"),
    (["diff", "--item", "x" * 10_000], "unknown item"),
    (["simulate", "--case", "1", "--out", "x" * 300], "--out"),
])
def test_bad_arguments_are_one_line_refusals(tmp_path, capsys, monkeypatch, argv, needle):
    monkeypatch.chdir(tmp_path)
    line = refused(argv, capsys, tmp_path, needle)
    assert len(line) < 600


def test_output_folder_under_a_file_is_refused(tmp_path, capsys):
    (tmp_path / "f").write_text("x")
    refused(["simulate", "--case", "1", "--out", str(tmp_path / "f" / "o")], capsys, tmp_path,
            "is not a folder")


# --------------------------------------------------------------------- errors and outputs
def test_an_internal_error_is_one_line_with_a_log(tmp_path, capsys, monkeypatch):
    def broken(*a, **k):
        raise IndexError("index -1 is out of bounds")

    monkeypatch.setattr(cases, "run_scenario", broken)
    out = tmp_path / "out"
    assert main(["simulate", "--case", "1", "--duration", "0.01", "--out", str(out)]) == 1
    line = capsys.readouterr().err.strip()
    assert "\n" not in line and "internal error (IndexError" in line and "--debug" in line
    log = Path(line.split("saved in ")[1].split(" ")[0])
    assert "Traceback" in log.read_text()
    log.unlink()
    assert not out.exists() and list(tmp_path.iterdir()) == []
    with pytest.raises(IndexError):
        main(["--debug", "simulate", "--case", "1", "--duration", "0.01", "--out", str(out)])


def test_a_failed_write_leaves_nothing_and_a_good_one_merges(tmp_path):
    out = tmp_path / "a" / "b"
    with pytest.raises(RuntimeError), atomic.staged_folder(out) as d:
        (d / "x.txt").write_text("partial")
        raise RuntimeError("disk full")
    assert list(tmp_path.iterdir()) == []
    out.mkdir(parents=True)
    (out / "keep.txt").write_text("old")
    with atomic.staged_folder(out) as d:
        (d / "sub").mkdir()
        (d / "sub" / "new.txt").write_text("new")
    assert sorted(p.name for p in out.rglob("*")) == ["keep.txt", "new.txt", "sub"]
    assert [p.name for p in (tmp_path / "a").iterdir()] == ["b"]  # no staging folder left


def test_sweep_outputs_hold_no_nan(tmp_path):
    out = tmp_path / "sw"
    assert main(["sweep", "--mr", "0:250:2", "--lr", "0:3:2", "--duration", "8",
                 "--out", str(out)]) == 0
    s = strict(out / "summary.json")
    assert None in s["SMC"]["fell_at"][1]  # an upright point has no fall time ...
    data = np.load(out / "sweep.npz")
    assert all(np.isfinite(data[k]).all() for k in data.files if data[k].dtype.kind == "f")
    assert (data["ESMC_fell_at"] == -1.0).all()  # ... written as the documented -1
