"""`sbr-codegen export`: the exported C controller balances the project's plant.

The export is compiled as a user would (-std=c99 -Wall -Wextra -Werror -pedantic -O2,
plus -Wdouble-promotion) and closes the loop on the generated plant (true rider
200 kg / 3 m, case 1's 60 s): from Python through ctypes, and in C under the address
and undefined-behaviour sanitizers. In double it must reproduce the compiled rollout's
ESMC; in float32 it must balance the robot and estimate the rider as well.
"""

import ctypes
import os
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from sbr_codegen.bench import firmware as B
from sbr_codegen.cli import main
from sbr_codegen.codegen import export as E
from sbr_codegen.codegen import functions as F
from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import sim
from sbr_codegen.runtime.scenario import load_case
from sbr_codegen.runtime.signals import reference_signal

ROOT = Path(__file__).resolve().parents[1]
REAL = {"double": (ctypes.c_double, np.float64), "float": (ctypes.c_float, np.float32)}
_P = ctypes.POINTER(ctypes.c_double)


@pytest.fixture(scope="module")
def case1():
    return load_case(1)


@pytest.fixture(scope="module")
def settings(case1):
    return B.controller_settings(case1)


@pytest.fixture(scope="module")
def exports(tmp_path_factory, settings):
    """Both precisions rendered and written; the files of each by name."""
    root = tmp_path_factory.mktemp("export")
    files = {p: E.render(settings, p) for p in E.PRECISIONS}
    for p, f in files.items():
        E.write_folder(root / p, f)
    return {p: (root / p, f) for p, f in files.items()}


def make_shared(folder: Path) -> Path:
    """`make` as shipped (its own -std=c99 -Wall -Wextra -Werror -pedantic -O2
    -Wdouble-promotion; position-independent), then its objects as a shared library."""
    subprocess.run(["make", "-s", "ARCHFLAGS=-fPIC"], cwd=folder, check=True,
                   capture_output=True)
    lib = folder / "libsbr_esmc.so"
    subprocess.run(["cc", "-shared", "sbr_esmc.o", "sbr_esmc_math.o", "-lm", "-o", lib.name],
                   cwd=folder, check=True, capture_output=True)
    return lib


@pytest.fixture(scope="module")
def builds(exports, tmp_path_factory):
    """Per precision: the Makefile's build as a shared library (for ctypes) and the
    sanitized closed-loop harness, each from its own copy of the sources, in parallel."""
    jobs = {}
    with ThreadPoolExecutor(2) as pool:
        for p, (folder, _) in exports.items():
            for kind in ("strict", "sanitized"):
                work = tmp_path_factory.mktemp(f"{p}-{kind}")
                shutil.copytree(folder, work, dirs_exist_ok=True)
                jobs[p, kind] = (pool.submit(make_shared, work) if kind == "strict" else
                                 pool.submit(B.build_harness, work, (*B.STRICT, *B.SANITIZE)))
        return {key: job.result() for key, job in jobs.items()}


def _lib(path: Path) -> ctypes.CDLL:
    lib = ctypes.CDLL(str(path))
    lib.sbr_esmc_state_size.restype = ctypes.c_size_t
    return lib


def config_type(precision: str) -> type[ctypes.Structure]:
    """sbr_esmc_config of sbr_esmc.h in ``precision``."""
    real = REAL[precision][0]

    class Config(ctypes.Structure):
        _fields_ = [("p", real * F.NP), ("gains", real * F.NGAINS),
                    ("P0", real * F.NXA**2), ("Q", real * F.NXA**2), ("R", real * F.NX**2),
                    ("Ts", real), ("saturate", ctypes.c_int), ("v_max", real)]

    return Config


def config_of(precision: str, sc) -> ctypes.Structure:
    """The exported controller's configuration for scenario ``sc`` (what
    ``sbr-codegen export`` writes in as defaults for case 1), for sbr_esmc_init."""
    st = B.controller_settings(sc)
    cfg = config_type(precision)()
    for name in ("p", "gains", "P0", "Q", "R"):
        getattr(cfg, name)[:] = getattr(st, name)
    cfg.Ts, cfg.saturate, cfg.v_max = st.Ts, int(st.saturate), st.v_max
    return cfg


def ctypes_loop(lib: ctypes.CDLL, precision: str, sc, config: ctypes.Structure | None = None):
    """Close the loop in Python: the export's step, then the plant's generated RK4
    substeps (sbr_paper_rk4_step of the runtime library), as the compiled rollout does.
    The controller starts from its defaults, or from ``config`` (sbr_esmc_init)."""
    real, dtype = REAL[precision]
    rp = ctypes.POINTER(real)
    n, substeps = sc.n_steps, sc.simulation.substeps
    ref = reference_signal(sc, n).astype(dtype)
    state = ctypes.create_string_buffer(lib.sbr_esmc_state_size())
    if config is None:
        lib.sbr_esmc_init_default(state)
    else:
        assert lib.sbr_esmc_init(state, ctypes.byref(config)) == 0
    y, r, u, est = (np.zeros(k, dtype) for k in (6, 6, 2, 2))
    x, xn, u_d = sc.x0.copy(), np.zeros(6), np.zeros(2)
    p, d, h = sc.plant_params(), np.zeros(3), np.array([sc.simulation.Ts / substeps])
    arg = (_P * 5)(*(a.ctypes.data_as(_P) for a in (x, u_d, p, d, h)))
    res = (_P * 1)(xn.ctypes.data_as(_P))
    rk4 = g.runtime_library().sbr_paper_rk4_step
    step, estimate = lib.sbr_esmc_step, lib.sbr_esmc_estimate
    y_p, r_p, u_p, est_p = (a.ctypes.data_as(rp) for a in (y, r, u, est))
    xs, us, ests = np.empty((n + 1, 6)), np.empty((n, 2)), np.empty((n + 1, 2))
    xs[0] = x
    estimate(state, est_p)
    ests[0] = est
    for k in range(n):
        y[:], r[:] = x, ref[k]
        if step(state, y_p, r_p, u_p) != 0 or abs(x[0]) >= np.pi / 2:
            return xs[:k + 1], us[:k], ests[:k + 1]
        u_d[:] = u
        for _ in range(substeps):
            rk4(arg, res, None, None, 0)
            x[:] = xn
        estimate(state, est_p)
        xs[k + 1], us[k], ests[k + 1] = x, u_d, est
    return xs, us, ests


@pytest.fixture(scope="module")
def rollout(case1):
    return sim.simulate(case1, "ESMC")


@pytest.fixture(scope="module")
def loops(builds, case1):
    return {p: ctypes_loop(_lib(builds[p, "strict"]), p, case1) for p in E.PRECISIONS}


def assert_reproduces(loop, rollout) -> None:
    """The double export's closed loop is the compiled rollout's run, sample for sample,
    to 1e-9 (x, u, estimates)."""
    x, u, est = loop
    assert len(x) == len(rollout.x)
    assert np.abs(x - rollout.x).max() <= 1e-9
    assert np.abs(u - rollout.u).max() <= 1e-9
    assert np.abs(est - rollout.estimate).max() <= 1e-9


def test_double_export_reproduces_the_compiled_rollout(loops, rollout):
    assert rollout.fell_at is None
    assert_reproduces(loops["double"], rollout)


def test_float_export_balances_the_robot_and_finds_the_rider(loops, case1):
    """Upright for 60 s; pitch within 1 % of the double controller's; the EKF's rider
    within 1 % of the truth (what double reaches)."""
    (x_f, _, est_f), (x_d, _, _) = loops["float"], loops["double"]
    assert len(x_f) == case1.n_steps + 1
    theta_diff = np.abs(x_f[:, 0] - x_d[:, 0]).max()
    assert theta_diff <= 0.01 * np.abs(x_d[:, 0]).max()
    rider = case1.rider
    m_r_err, l_r_err = est_f[-1, 0] - rider.M_R, est_f[-1, 1] - rider.L_r
    assert abs(m_r_err) <= 0.01 * rider.M_R and abs(l_r_err) <= 0.01 * rider.L_r
    print(f"float32 vs double: max |theta_P| difference {theta_diff:.3g} rad; final "
          f"M_R error {m_r_err:.3g} kg, L_r error {l_r_err:.3g} m")


@pytest.fixture(scope="module")
def saturated():
    """Case 3 (a 16-17 V voltage demand at its start) with each wheel clipped at 7.6 V
    (sbr_esmc_init, saturate = 1): the left wheel is clipped in 43 steps, the right one in
    24, one of them alone in 19 (so the clip of each wheel and the recombination
    v_theta = v_l + v_r, v_delta = v_l - v_r all matter); the robot stays up."""
    sc = load_case(3).with_changes(saturation=True, v_max=7.6)
    return sc, sim.simulate(sc, "ESMC")


def _wheels(u: np.ndarray) -> np.ndarray:
    return np.c_[u[:, 0] + u[:, 1], u[:, 0] - u[:, 1]] / 2  # (v_l, v_r), Eqs 50-51


def test_saturated_double_export_reproduces_the_compiled_rollout(builds, saturated):
    sc, rollout = saturated
    clipped = np.abs(_wheels(rollout.u)) >= sc.realism.v_max * (1 - 1e-12)  # v_l +- v_r rounded
    assert rollout.fell_at is None and (clipped.sum(axis=0) >= 20).all()
    assert (clipped[:, 0] != clipped[:, 1]).sum() >= 10
    loop = ctypes_loop(_lib(builds["double", "strict"]), "double", sc, config_of("double", sc))
    assert_reproduces(loop, rollout)  # measured: 4e-17, 1e-13, 8e-11


def test_saturated_float_export_clips_as_the_compiled_rollout(builds, saturated):
    """float32: upright; every wheel within v_max up to the one rounding of v_l +- v_r; the
    clip of each wheel active as in double; voltages within 1 mV of the double rollout's
    (measured 0.23 mV: float32 rounding through the EKF; a wrong clip or recombination
    moves them by volts); pitch and rider within 1 % as in the unsaturated float test
    (measured 3e-7 of the peak pitch, 6e-6 of the rider)."""
    sc, rollout = saturated
    x, u, est = ctypes_loop(_lib(builds["float", "strict"]), "float", sc,
                            config_of("float", sc))
    v_max = sc.realism.v_max
    assert len(x) == sc.n_steps + 1
    wheels = np.abs(_wheels(u))
    assert wheels.max() <= v_max * (1 + 2.0**-22)
    assert ((wheels >= v_max * (1 - 2.0**-22)).sum(axis=0) >= 20).all()
    assert np.abs(u - rollout.u).max() <= 1e-3
    assert np.abs(x[:, 0] - rollout.x[:, 0]).max() <= 0.01 * np.abs(rollout.x[:, 0]).max()
    rider = sc.rider
    assert abs(est[-1, 0] - rider.M_R) <= 0.01 * rider.M_R
    assert abs(est[-1, 1] - rider.L_r) <= 0.01 * rider.L_r


def test_export_with_a_full_measurement_covariance_reproduces_the_rollout(builds, case1):
    """Correlated measurement errors (R with off-diagonal terms, through sbr_esmc_init): the
    export's batch update, as the rollout's; the correlations change the estimate."""
    std = np.sqrt(np.array([1e-10, 1e-8, 1e-10, 1e-8, 1e-10, 1e-8]))
    sc = case1.with_changes(R=(np.full((6, 6), 0.6) + 0.4 * np.eye(6)) * np.outer(std, std))
    rollout = sim.simulate(sc, "ESMC")
    loop = ctypes_loop(_lib(builds["double", "strict"]), "double", sc, config_of("double", sc))
    assert_reproduces(loop, rollout)  # measured: 8e-16, 2e-13, 8e-11
    assert np.abs(loop[2] - sim.simulate(case1, "ESMC").estimate).max() > 1.0


def test_sanitized_closed_loop_in_c_is_clean_and_agrees(builds, case1, rollout, loops):
    for p in E.PRECISIONS:
        run = B.run_loop(builds[p, "sanitized"], case1)  # raises on a sanitizer abort
        assert "runtime error" not in run.stderr and "Sanitizer" not in run.stderr
        assert len(run.u) == case1.n_steps
        np.testing.assert_allclose(run.x, loops[p][0], rtol=0, atol=1e-9)
        if p == "double":
            assert np.abs(run.x - rollout.x).max() <= 1e-9


def test_float_build_calls_only_single_precision_libm(builds):
    """The same libm routines as the double build, each in its f variant, no other."""
    def libm(p):
        out = subprocess.run(["nm", "-D", "--undefined-only", str(builds[p, "strict"])],
                             capture_output=True, text=True, check=True).stdout
        names = {line.split()[-1].split("@")[0] for line in out.splitlines() if line.strip()}
        return {n for n in names if n in B.DOUBLE_LIBM or n[:-1] in B.DOUBLE_LIBM}

    double, single = libm("double"), libm("float")
    assert {"sqrt", "tanh", "tan", "fmax"} <= double <= B.DOUBLE_LIBM
    assert single == {n + "f" for n in double}


def test_double_precision_call_counter_sees_the_double_build(builds):
    """The counter behind the Cortex-M4F figure, on the host objects: it finds the
    double build's libm calls and none in the float build."""
    calls = {p: B.double_precision_calls([builds[p, "strict"].parent / o
                                          for o in ("sbr_esmc.o", "sbr_esmc_math.o")])
             for p in E.PRECISIONS}
    assert calls["double"] > 0 and calls["float"] == 0


@pytest.mark.skipif(shutil.which(B.ARM_CC) is None, reason=f"{B.ARM_CC} not installed")
def test_cortex_m4f_float_build_has_no_double_precision_calls(exports, tmp_path):
    shutil.copytree(exports["float"][0], tmp_path / "float")
    fig = B.cortex_m4f({"float": tmp_path / "float"})
    assert fig["reason"] is None and fig["double_precision_calls"] == {"float": 0}
    assert fig["text_bytes"]["float"] > 0


def test_cortex_m4f_figures_are_null_with_a_reason_without_the_cross_compiler(monkeypatch):
    monkeypatch.setattr(B.shutil, "which", lambda name: None)
    fig = B.cortex_m4f({"float": Path("unused")})
    assert fig["text_bytes"] is None and fig["double_precision_calls"] is None
    assert fig["stack_bytes"] is None
    assert B.ARM_CC in fig["reason"] and "not found" in fig["reason"]


def test_defaults_are_the_single_sources_values(builds, settings, case1):
    """sbr_esmc_default_config reads back the nominal table, defaults.toml and case 1."""
    for p in E.PRECISIONS:
        dtype = REAL[p][1]
        cfg = config_type(p)()
        _lib(builds[p, "strict"]).sbr_esmc_default_config(ctypes.byref(cfg))

        def same(got, want, dtype=dtype):
            np.testing.assert_array_equal(np.array(got, dtype), np.array(want, dtype))

        same(cfg.p, g.NOMINAL)
        same(cfg.gains, case1.gains["ESMC"])
        for name in ("P0", "Q", "R"):
            same(getattr(cfg, name), getattr(case1.ekf, name).ravel(order="F"))
        same([cfg.Ts, cfg.v_max], [case1.simulation.Ts, case1.realism.v_max])
        assert cfg.saturate == int(case1.realism.saturation)


def test_state_size_bad_config_and_non_finite_values(builds):
    for p in E.PRECISIONS:
        real, dtype = REAL[p]
        rp = ctypes.POINTER(real)
        lib = _lib(builds[p, "strict"])
        assert lib.sbr_esmc_state_size() == E.state_bytes(p)
        state = ctypes.create_string_buffer(lib.sbr_esmc_state_size())
        lib.sbr_esmc_init_default(state)
        y, ref, u = np.full(6, 1e-3, dtype), np.zeros(6, dtype), np.ones(2, dtype)
        assert lib.sbr_esmc_step(state, y.ctypes.data_as(rp), ref.ctypes.data_as(rp),
                                 u.ctypes.data_as(rp)) == 0
        before = state.raw
        for bad, code in ((np.nan, 2), (np.inf, 2), (1e300 if p == "double" else 1e30, 3)):
            y_bad, u[:] = y.copy(), 1.0
            y_bad[1] = bad
            rc = lib.sbr_esmc_step(state, y_bad.ctypes.data_as(rp), ref.ctypes.data_as(rp),
                                   u.ctypes.data_as(rp))
            assert (rc, list(u), state.raw) == (code, [0.0, 0.0], before), (p, bad)
        cfg = ctypes.create_string_buffer(4096)
        lib.sbr_esmc_default_config(cfg)
        good = cfg.raw
        assert lib.sbr_esmc_init(state, cfg) == 0
        ts_offset = (F.NP + F.NGAINS + 2 * F.NXA**2 + F.NX**2) * ctypes.sizeof(real)
        for value in (0.0, -1e-3, np.nan):
            ctypes.memmove(ctypes.addressof(cfg) + ts_offset,
                           np.array([value], dtype).tobytes(), ctypes.sizeof(real))
            before = state.raw
            assert lib.sbr_esmc_init(state, cfg) == 1 and state.raw == before
        ctypes.memmove(cfg, good, len(good))
        assert lib.sbr_esmc_init(state, cfg) == 0


def test_makefile_builds_the_library_and_the_example(exports, builds, loops, case1):
    """The Makefile's flags are the checked ones; its example prints the ctypes run's
    voltages to the bit; a malformed line is refused with its number."""
    make = exports["float"][1]["Makefile"]
    assert f"CFLAGS    ?= {' '.join(B.STRICT)}\n" in make
    folder = builds["float", "strict"].parent
    assert (folder / "libsbr_esmc.a").is_file()
    _, u, _ = loops["float"]
    x, n = loops["float"][0], 300
    ref = reference_signal(case1, n)
    lines = ["theta_p,theta_p_dot,x_wm,x_wm_dot,delta,delta_dot,ref..."] + [
        ",".join(f"{v:.17g}" for v in np.r_[x[k], ref[k]]) for k in range(n)]
    out = subprocess.run([str(folder / "example")], input="\n".join(lines) + "\n",
                         capture_output=True, text=True, check=True).stdout
    got = np.array([line.split(",") for line in out.split()], float).astype(np.float32)
    np.testing.assert_array_equal(got, u[:n].astype(np.float32))  # %.9g: exact for float32
    bad = subprocess.run([str(folder / "example")], input="1,2,x\n", capture_output=True,
                         text=True)
    assert bad.returncode == 2 and "line 1" in bad.stderr


def test_cli_export_is_deterministic_across_processes(exports, tmp_path):
    """A second process (another hash seed) writes the same bytes; every file says it is
    generated, from what, and how to regenerate it."""
    out = tmp_path / "again"
    env = dict(os.environ, PYTHONHASHSEED="4321")
    subprocess.run([sys.executable, "-m", "sbr_codegen", "export", "--out", str(out),
                    "--precision", "float"], check=True, cwd=ROOT, env=env, capture_output=True)
    folder, files = exports["float"]
    assert sorted(p.name for p in out.iterdir()) == sorted(E.FILES) == sorted(files)
    for name in E.FILES:
        assert (out / name).read_bytes() == (folder / name).read_bytes(), name
        head = (out / name).read_text().splitlines()[:4]
        assert any("DO NOT EDIT" in line and "sbr-codegen export" in line for line in head)
        assert any("sbr-codegen export --out <this folder> --precision float" in line
                   for line in head)


@pytest.mark.parametrize("argv, message", [
    (["--precision", "quad"], "invalid choice: 'quad'"),
    (["--model", "lagrangian"], "invalid choice: 'lagrangian'"),
])
def test_cli_bad_options_exit_2_and_write_nothing(tmp_path, capsys, argv, message):
    out = tmp_path / "pkg"
    assert main(["export", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_cli_refuses_to_replace_a_foreign_folder_or_a_file(tmp_path, capsys):
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    afile = tmp_path / "a_file"
    afile.write_text("x")
    for out, message in ((foreign, "not a previous export"), (afile, "not a folder")):
        assert main(["export", "--out", str(out)]) == 2
        assert message in capsys.readouterr().err
    assert (foreign / "notes.txt").read_text() == "keep me" and afile.read_text() == "x"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file", "mine"]


def test_a_previous_export_is_replaced_whole(exports, settings, tmp_path):
    out = tmp_path / "pkg"
    shutil.copytree(exports["double"][0], out)
    (out / "sbr_esmc.o").write_text("stale build product")
    E.write_folder(out, exports["float"][1])
    assert sorted(p.name for p in out.iterdir()) == sorted(E.FILES)
    assert "typedef float sbr_real;" in (out / "sbr_esmc.h").read_text()
    assert [p.name for p in tmp_path.iterdir()] == ["pkg"]  # no temporary folder left


def test_render_refuses_what_the_cli_never_passes(settings):
    """The API's own checks (the CLI's choices stop these before render): one line naming
    the value and the allowed ones."""
    with pytest.raises(E.ExportError, match=r"^--precision 'quad' is not allowed; expected "
                                            r"one of double, float$"):
        E.render(settings, "quad")
    with pytest.raises(E.ExportError, match=r"^--model 'lagrangian' is not allowed"):
        E.render(settings, "double", "lagrangian")


def test_export_writes_the_package_and_a_failed_write_leaves_nothing(exports, settings,
                                                                     tmp_path, monkeypatch):
    """export() writes every file and names them; when a rename of the replacement fails
    (moving the previous export aside, or the new one into place), the previous export
    is where it was, unchanged, and no temporary folder is left."""
    out = tmp_path / "pkg"
    assert E.export(out, settings, "float") == sorted(E.FILES)
    assert (out / "sbr_esmc.h").read_text() == exports["float"][1]["sbr_esmc.h"]
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    real_replace = E.os.replace
    for failing_call in (1, 2):
        calls = []

        def replace(src, dst, failing_call=failing_call, calls=calls):
            calls.append(src)
            if len(calls) == failing_call:
                raise OSError("disk full")
            real_replace(src, dst)

        monkeypatch.setattr(E.os, "replace", replace)
        with pytest.raises(OSError, match="disk full"):
            E.write_folder(out, exports["double"][1])
        monkeypatch.undo()
        assert [p.name for p in tmp_path.iterdir()] == ["pkg"], failing_call
        assert {p.name: p.read_bytes() for p in out.iterdir()} == before, failing_call


def test_printer_refuses_what_it_cannot_print():
    import casadi as ca

    from sbr_codegen.codegen import cprint

    x = ca.SX.sym("x")
    with pytest.raises(ValueError, match="no rule for CasADi operation 'atan2'"):
        cprint.print_function(ca.Function("f", [x], [ca.atan2(x, 2 * x)]), "f",
                              cprint.PRECISIONS["float"])
    with pytest.raises(ValueError, match="non-finite constant"):
        cprint.PRECISIONS["float"].literal(float("inf"))
    with pytest.raises(TypeError, match="needs an SX Function"):
        cprint.print_function(ca.Function("m", [ca.MX.sym("m")], [ca.MX.sym("m") * 0]), "m",
                              cprint.PRECISIONS["double"])
    sparse = ca.Function("s", [x], [ca.SX(2, 1)])
    with pytest.raises(ValueError, match="output o0 is sparse; build it with densify"):
        cprint.print_function(sparse, "s", cprint.PRECISIONS["double"])
    with pytest.raises(ValueError, match="input i0 is sparse"):
        cprint.print_function(ca.Function("t", [ca.SX.sym("v", ca.Sparsity.lower(2))],
                                          [ca.SX(1.0)]), "t", cprint.PRECISIONS["double"])
    assert cprint.PRECISIONS["float"].literal(1 / 6) == "0.16666667f"
    assert cprint.PRECISIONS["double"].literal(2.0) == "2.0"


@pytest.mark.parametrize("precision", E.PRECISIONS)
def test_the_example_prints_enough_digits_to_read_back_each_precision(exports, precision):
    """SBR_ESMC_REAL_DIGITS (main.c's %.*g) is the round-trip digit count of the package's
    real: 1 + p log10(2) rounded up for a p-bit significand (IEEE: 17 for a double, 9 for
    a float), so a printed voltage reads back to the bit."""
    bits = np.finfo(REAL[precision][1]).nmant + 1
    digits = int(np.ceil(1 + bits * np.log10(2)))
    header = exports[precision][1]["sbr_esmc.h"]
    assert f"#define SBR_ESMC_REAL_DIGITS {digits} " in header
    assert digits == {"double": 17, "float": 9}[precision]


def _md_rows(readme: str, head: str) -> list[list[str]]:
    """The rows of the README's markdown table whose header line is ``head``."""
    lines = readme.splitlines()
    start = lines.index(head) + 2
    rows = []
    for line in lines[start:]:
        if not line.startswith("|"):
            break
        rows.append([c.strip().strip("`") for c in line.strip("|").split("|")])
    return rows


@pytest.mark.parametrize("precision", E.PRECISIONS)
def test_the_readme_states_the_defaults_and_constants_it_was_exported_with(
        exports, settings, precision):
    """The package README's tables read back as the settings it was rendered from: the
    gains by name, the diagonals of P0, Q and R, Ts and the clip; the constants' table
    has the nominal value of every constant of p."""
    readme = exports[precision][1]["README.md"]  # numbers printed with %g: 6 significant
    # digits, so each reads back within 5e-6 relative (compared at 1e-5)
    defaults = dict(_md_rows(readme, "| setting | default |"))
    gains = dict(item.split(" = ") for item in defaults["gains"].split(", "))
    assert list(gains) == list(g.GAIN_NAMES)
    assert [float(v) for v in gains.values()] == pytest.approx(settings.gains, rel=1e-5)
    for name, n in (("P0", F.NXA), ("Q", F.NXA), ("R", F.NX)):
        text = defaults[name]
        assert text.startswith("diag(") and text.endswith(")")  # all three are diagonal
        values = [float(v) for v in text[len("diag("):-1].split(", ")]
        full = np.reshape(getattr(settings, name), (n, n), order="F")
        assert values == pytest.approx(np.diag(full), rel=1e-5)
    assert defaults["Ts"] == f"{settings.Ts:g} s"
    params = _md_rows(readme, "| array | name | nominal | unit | meaning |")
    assert [r[1] for r in params] == list(g.PARAM_NAMES)
    assert [float(r[2]) for r in params] == pytest.approx(g.NOMINAL, rel=1e-5)


def test_export_creates_the_missing_folders_above_the_package(settings, tmp_path):
    out = tmp_path / "a" / "b" / "pkg"
    assert E.export(out, settings, "float") == sorted(E.FILES)
    assert sorted(p.name for p in out.iterdir()) == sorted(E.FILES)


@pytest.mark.parametrize("precision", E.PRECISIONS)
def test_the_readme_regenerates_with_the_command_of_its_header(exports, precision):
    """The README's "Regenerate" section gives the command its header names (the precision
    and the model it was exported for), so that following it rebuilds the same package."""
    readme = exports[precision][1]["README.md"]
    head, body = readme.split("-->", 1)
    command = body.split("## Regenerate", 1)[1].split("```sh\n", 1)[1].split("\n```", 1)[0]
    assert command == (f"sbr-codegen export --out <this folder> --precision {precision} "
                       "--model paper")
    assert f"Regenerate with: {command}" in head


def test_the_header_documents_the_constants_and_where_the_rider_sits(exports):
    """The exported header's comment lists every constant of cfg->p[] by index, name and
    nominal value (repr: reads back exactly), and names the two entries holding the rider
    the EKF starts from (M_R and L_r, by their index in p)."""
    header = exports["double"][1]["sbr_esmc.h"]
    i_mr, i_lr = g.PARAM_NAMES.index("M_R"), g.PARAM_NAMES.index("L_r")
    assert f"p[{i_mr}] and p[{i_lr}] are the rider the\n * EKF starts from" in header
    rows = [line.split() for line in header.splitlines() if line.startswith(" *   p[")]
    assert [r[1] for r in rows] == [f"p[{i}]" for i in range(len(g.PARAM_NAMES))]
    assert [r[2] for r in rows] == list(g.PARAM_NAMES)
    assert [float(r[3]) for r in rows] == list(g.NOMINAL)


def test_the_readme_lists_every_signal_with_its_array_and_index(exports):
    """The README's units table: y[i] the state, ref[i] the reference, u[i] the input, each
    by its manifest name and in the API's order."""
    rows = _md_rows(exports["float"][1]["README.md"], "| array | name | unit | meaning |")
    want = [(f"{v}[{i}]", n) for v, names in (("y", g.STATE_NAMES), ("ref", g.REFERENCE_NAMES),
                                              ("u", g.INPUT_NAMES)) for i, n in enumerate(names)]
    assert [(r[0], r[1]) for r in rows] == want


def test_export_writes_the_sensors_step_when_given_a_sensor_set(tmp_path):
    """export(..., sensors=) writes the package with the step on the robot's sensors (its
    two extra files), as render does."""
    from sbr_codegen.codegen import export_sensors as ES

    case = load_case(1).with_changes(sensor_set="imu_encoders")
    out = tmp_path / "pkg"
    names = E.export(out, B.controller_settings(case), "float", sensors=B.sensor_settings(case))
    assert names == sorted(E.FILES + ES.FILES) == sorted(p.name for p in out.iterdir())
