"""`sbr-codegen export --sensors imu_encoders`: the step on the robot's sensors, compiled as
a user would (the package's Makefile: -std=c99 -Wall -Wextra -Werror -pedantic -O2
-Wdouble-promotion) in both precisions, fed the raw readings of the robot's sensors as
a plant takes them (gyros, accelerometer, encoder counts; NaN where a reading is lost) in
a closed loop on the generated plant: in double it reproduces the compiled rollout's run,
in float32 it balances the robot; a dropped channel is skipped with a status that says so
and finite voltages; the header documents every channel of the raw vector."""

import ctypes
import subprocess

import numpy as np
import pytest

from sbr_codegen.bench import firmware as B
from sbr_codegen.cli import main
from sbr_codegen.codegen import export as E
from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import sensing, sim
from sbr_codegen.runtime.scenario import load_case
from sbr_codegen.runtime.sensors import sensor_set
from sbr_codegen.runtime.signals import reference_signal
from tests.test_export import REAL

SET = "imu_encoders"
DURATION = 10.0  # s of case 1: the rider estimate converging, the robot balancing
OK, SKIPPED = 0, 4  # SBR_ESMC_OK, SBR_ESMC_SKIPPED of the headers
#: Over its first EXACT seconds the double export must equal the rollout to 1e-9. Beyond,
#: rounding-level differences (the functions printed by cprint rather than CasADi's C)
#: grow about tenfold per 0.5 s in this loop (measured: 4e-13 V at 1 s, 7e-11 V at 2 s,
#: 4e-9 V at 3 s), as the rollout's own run does from its initial pitch changed by 1e-12
#: relative (3e-13 V at once, 2.8e-8 V at 2 s): the robot's-sensor loop amplifies any
#: rounding (and a count that then rounds the other way), where the full state's damps it.
EXACT = 2.0  # s


@pytest.fixture(scope="module")
def case():
    return load_case(1).with_changes(duration=DURATION, sensor_set=SET)


@pytest.fixture(scope="module")
def exports(tmp_path_factory, case):
    root = tmp_path_factory.mktemp("export_sensors")
    settings, sensed = B.controller_settings(case), B.sensor_settings(case)
    out = {}
    for p in E.PRECISIONS:
        files = E.render(settings, p, sensors=sensed)
        E.write_folder(root / p, files)
        out[p] = (root / p, files)
    return out


@pytest.fixture(scope="module")
def libs(exports):
    """`make` as shipped, then its objects as a shared library (for ctypes)."""
    out = {}
    for p, (folder, _) in exports.items():
        subprocess.run(["make", "-s", "ARCHFLAGS=-fPIC"], cwd=folder, check=True,
                       capture_output=True)
        objs = ["sbr_esmc.o", "sbr_esmc_math.o", "sbr_esmc_sensors.o"]
        subprocess.run(["cc", "-shared", *objs, "-lm", "-o", "libsbr.so"], cwd=folder,
                       check=True, capture_output=True)
        lib = ctypes.CDLL(str(folder / "libsbr.so"))
        lib.sbr_esmc_sensors_state_size.restype = ctypes.c_size_t
        out[p] = lib
    return out


def closed_loop(lib, precision: str, sc):
    """The exported sensors step in the loop on the generated plant, in Python: each
    period the plant's reading as the compiled rollout takes it (``sense_<set>`` at the
    plant's own x_dot with the last voltages held, an encoder's start subtracted, the run's
    seeded noise, bias and lost readings of runtime/sensing.py, encoders rounded to whole
    counts), the step, then the plant's RK4 substeps. Returns (x, u, statuses, the
    encoders' counts before rounding), ending where the run fell."""
    real, dtype = REAL[precision]
    rp = ctypes.POINTER(real)
    s, model = sensor_set(sc.sensors.sensor_set), g.model("paper")
    sense = getattr(model, s.short("sense"))
    n, m = sc.n_steps, len(s.channels)
    offsets = sensing.offsets(sc, s, n)
    enc = np.array([k == "encoder" for k in s.kinds])
    q = sensing.quantum(sc)
    state = ctypes.create_string_buffer(lib.sbr_esmc_sensors_state_size())
    lib.sbr_esmc_sensors_init_default(state)
    ref = reference_signal(sc, n).astype(dtype)
    z, r, u = np.zeros(m, dtype), np.zeros(6, dtype), np.zeros(2, dtype)
    zp, rp_, up = (a.ctypes.data_as(rp) for a in (z, r, u))
    x, u_prev, d = sc.x0.copy(), np.zeros(2), np.zeros(3)
    p, h = sc.plant_params(), sc.simulation.Ts / sc.simulation.substeps
    xs, us, status, unrounded = [x.copy()], [], [], []
    for k in range(n):
        raw = sense(x, u_prev, p, model.dynamics(x, u_prev, p, d))
        if k == 0:
            boot = raw[enc].copy()
        raw[enc] -= boot
        raw = raw + offsets[k]
        unrounded.append(raw[enc] / q)
        raw[enc] = np.rint(unrounded[-1])
        z[:], r[:] = raw, ref[k]
        status.append(lib.sbr_esmc_sensors_step(state, zp, rp_, up))
        u_prev = u.astype(float)
        for _ in range(sc.simulation.substeps):
            x = model.rk4_step(x, u_prev, p, d, h)
        if status[-1] not in (OK, SKIPPED) or abs(x[0]) >= np.pi / 2:
            break
        xs.append(x.copy())
        us.append(u_prev)
    return np.array(xs), np.array(us), np.array(status), np.array(unrounded)


@pytest.fixture(scope="module")
def rollout(case):
    r = sim.simulate(case, "ESMC")
    assert r.fell_at is None and r.z_valid.all()  # the default settings lose no reading
    return r


def test_double_export_reproduces_the_compiled_rollout(libs, case, rollout):
    x, u, status, unrounded = closed_loop(libs["double"], "double", case)
    assert (status == OK).all() and len(x) == len(rollout.x)  # upright for the duration
    n = round(EXACT / case.simulation.Ts)
    # 1e-9: the same generated functions, printed by cprint rather than CasADi's codegen
    # (the full-state export's tolerance against the rollout, test_export.assert_reproduces)
    assert np.abs(x[:n + 1] - rollout.x[:n + 1]).max() <= 1e-9
    assert np.abs(u[:n] - rollout.u[:n]).max() <= 1e-9
    enc = np.array([k == "encoder" for k in sensor_set(SET).kinds])
    assert np.array_equal(np.rint(unrounded[:n]), rollout.z[:n, enc])  # the same counts


def test_float_export_balances_the_robot_on_its_sensors(libs, case, rollout):
    x, u, status, _ = closed_loop(libs["float"], "float", case)
    assert (status == OK).all() and len(x) == len(rollout.x)  # upright for the duration
    assert np.isfinite(u).all()
    # the pitch settles as the double's does: within its largest deviation after 5 s
    after = len(x) // 2
    assert np.abs(x[after:, 0]).max() <= 2 * np.abs(rollout.x[after:, 0]).max()


@pytest.mark.parametrize("precision", ["double", "float"])
def test_a_dropped_channel_is_skipped_with_its_status_and_finite_voltages(libs, case,
                                                                         precision):
    lost = case.with_changes(drop_kind="accelerometer", drop_start=0.5, drop_duration=1.0)
    x, u, status, _ = closed_loop(libs[precision], precision, lost)
    assert len(x) == lost.n_steps + 1 and np.isfinite(u).all()
    gone = np.isnan(sensing.offsets(lost, sensor_set(SET), lost.n_steps)[:lost.n_steps]
                    ).any(axis=1)
    assert gone.sum() == round(1.0 / lost.simulation.Ts)  # every period of the outage
    assert (status[gone] == SKIPPED).all() and (status[~gone] == OK).all()
    if precision == "double":  # the rollout skipped the same readings
        r = sim.simulate(lost, "ESMC")
        assert r.skipped == gone.sum() * 2  # both accelerometer channels
        n = round(EXACT / lost.simulation.Ts)  # after the outage (0.5-1.5 s)
        assert np.abs(u[:n] - r.u[:n]).max() <= 1e-9  # as above


def test_the_header_documents_every_channel(exports):
    _, files = exports["double"]
    head = files["sbr_esmc_sensors.h"]
    s = sensor_set(SET)
    for i, (name, unit, meaning) in enumerate(zip(s.channels, s.raw_units, s.meanings,
                                                  strict=True)):
        assert f"#define SBR_ESMC_Z_{name} {i}\n" in head
        line = next(t for t in head.splitlines() if t.startswith(f" *   raw[{i}]"))
        assert name in line and unit in line and meaning in line
    assert f"SBR_ESMC_SENSORS_M = {len(s.channels)}," in head
    assert "--sensors imu_encoders" in files["README.md"]
    assert "sbr_esmc_sensors.o" in files["Makefile"]



def test_the_readme_tables_the_raw_vector_in_the_headers_order(exports):
    """The README's sensors section: the sentence that introduces the raw vector, then its
    table, one row per channel in the order of the header's SBR_ESMC_Z_ defines."""
    _, files = exports["double"]
    s = sensor_set(SET)
    lines = files["README.md"].splitlines()
    at = lines.index("The raw vector, one reading per period:")
    assert lines[at + 1] == "" and lines[at + 2] == "| array | name | unit | meaning |"
    rows = [ln.strip("|").split("|") for ln in lines[at + 4:at + 4 + len(s.channels)]]
    assert [tuple(c.strip() for c in r[:3]) for r in rows] == [
        (f"`raw[{i}]`", f"`{name}`", unit)
        for i, (name, unit) in enumerate(zip(s.channels, s.raw_units, strict=True))]
    assert lines[at + 4 + len(s.channels)] == ""  # the table ends with the channels

def test_the_full_state_export_is_unchanged_by_the_option(exports, case):
    plain = E.render(B.controller_settings(load_case(1)), "double")
    full = E.render(B.controller_settings(load_case(1)), "double", sensors=None)
    assert plain == full and "sbr_esmc_sensors.h" not in plain


def test_cli_refuses_an_unknown_set_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "pkg"
    assert main(["export", "--out", str(out), "--sensors", "no_such_set"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "no_such_set" in err and not out.exists()
