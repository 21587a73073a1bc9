"""The MuJoCo twin (runtime/plants/mujoco.py) against the generated models: its
linearisation, the signs of its input responses, its energy, its measurements.

MuJoCo's contacts are soft: the floor gives way by ``pen`` (3e-5 m under these robots) and
MuJoCo puts the contact point half-way into it, so the wheel rolls on R - pen/2 while the
encoders count R per radian (the plant places its states rolling on that radius). Every
lever through the contact (traction force = torque / (R - pen/2), the travel per wheel
turn) is off by pen / (2R) relative (8e-5 to 1.6e-4 here): twice that is the tolerance of
the linearisation. Without noslip the friction constraint is soft too and lets the wheel
creep (1e-3 to 2e-2 relative in the damping entries); the defaults switch noslip on.
"""

import os

import numpy as np
import pytest

from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import sim
from sbr_codegen.runtime.plants import mjcf
from sbr_codegen.runtime.scenario import load_case

mj = pytest.importorskip("sbr_codegen.runtime.plants.mujoco")
if mj.missing():
    pytest.skip(mj.missing(), allow_module_level=True)

RIDERS = [(0.0, 0.0), (80.0, 1.8), (200.0, 3.0)]
ZERO6, ZERO2, ZERO3 = np.zeros(6), np.zeros(2), np.zeros(3)


@pytest.fixture(scope="module")
def sc():
    return load_case(1).with_changes(model="mujoco")


def _lever(sc, p) -> float:
    """pen / (2R): the contact's relative lever error."""
    R = p[g.PARAM_NAMES.index("R")]
    return (R - mj.model(mjcf.mjcf(p, sc.mujoco), 1).rest_height) / (2 * R)


@pytest.mark.parametrize("rider", RIDERS)
def test_linearisation_matches_the_lagrangian_relative_model(sc, rider):
    p = g.params(M_R=rider[0], L_r=rider[1])
    A, B = mj.linearize(sc, p)
    Al, Bl, _ = g.model("lagrangian_relative").dynamics_jacobians(ZERO6, ZERO2, p, ZERO3)
    lever = _lever(sc, p)
    assert 0 < lever < 2e-4  # the contact is as stiff as stated
    # Kinematic rows are exact; zero entries stay zero (central differences: ~1e-8).
    for i in (0, 2, 4):
        np.testing.assert_allclose(A[i], Al[i], atol=1e-9)
    np.testing.assert_allclose(A[Al == 0], 0, atol=1e-6)
    np.testing.assert_allclose(B[Bl == 0], 0, atol=1e-6)
    # Pitch and travel (rows 1, 3): every lever through the contact is off by pen/(2R).
    np.testing.assert_allclose(A[[1, 3]], Al[[1, 3]], rtol=2 * lever, atol=1e-6)
    np.testing.assert_allclose(B[[1, 3], 0], Bl[[1, 3], 0], rtol=2 * lever)
    # Yaw: MuJoCo's wheels are discs with a diametral inertia M_W R^2 / 4 each, which the
    # planar model lacks; with it the yaw inertia scales by J / (J + M_W R^2 / 2).
    J = mjcf.bodies(p, sc.mujoco)["I_yaw"] + _wheel_yaw_share(p)
    ratio = J / (J + p[g.PARAM_NAMES.index("M_W")] * p[0] ** 2 / 2)
    np.testing.assert_allclose(B[5, 1], ratio * Bl[5, 1], rtol=2 * lever)
    np.testing.assert_allclose(A[5, 5], ratio * Al[5, 5], rtol=2 * lever)
    # The unstable pole moves by no more than the entries do.
    pole, pole_l = (np.linalg.eigvals(a).real.max() for a in (A, Al))
    assert abs(pole - pole_l) <= 2 * lever * pole_l, (pole, pole_l)


def test_without_noslip_the_wheels_creep(sc):
    """The reason for noslip (defaults.toml): without it the damping entries are off by far
    more than the lever error."""
    p = g.params()
    A, _ = mj.linearize(sc.with_changes(noslip_iterations=0), p)
    Al, _, _ = g.model("lagrangian_relative").dynamics_jacobians(ZERO6, ZERO2, p, ZERO3)
    assert np.abs(A[3, 3] / Al[3, 3] - 1) > 20 * _lever(sc, p)


def _wheel_yaw_share(p) -> float:
    """The wheels' share of the planar yaw inertia at delta = 0 (lagrange.py): each at
    D/2 off the axis, M_W (D/2)^2, spinning D/(2R) per unit yaw rate, J_w (D/(2R))^2."""
    v = dict(zip(g.PARAM_NAMES, p, strict=True))
    J_w = v["M_W"] * v["R"] ** 2 / 2
    return 2 * (v["M_W"] * (v["D"] / 2) ** 2 + J_w * (v["D"] / (2 * v["R"])) ** 2)


def _open_loop(step, x0, u, n):
    x = x0
    for _ in range(n):
        x = step(x, u)
    return x


@pytest.mark.parametrize("u", [(1.0, 0.0), (0.0, 1.0), (-2.0, 0.5)])
def test_voltage_steps_move_both_plants_the_same_way(sc, u):
    """0.1 s of a held voltage from rest: the same sign of every state change, and the
    same change to within 5 % (the models differ only in the yaw inertia (< 2.5 %) and the
    contact (< 1e-3) over so short a step)."""
    p, n = g.params(M_R=80.0, L_r=1.8), 100
    run = mj.plant(sc, p)
    run.reset(ZERO6)
    x_mj = _open_loop(lambda x, v: run.step(v)[0], ZERO6, np.array(u), n)
    rk4 = g.model("lagrangian_relative").rk4_step
    x_gen = _open_loop(lambda x, v: rk4(x, v, p, ZERO3, 1e-3), ZERO6, np.array(u), n)
    moved = np.abs(x_gen) > 1e-9
    assert moved.any()
    np.testing.assert_array_equal(np.sign(x_mj[moved]), np.sign(x_gen[moved]))
    np.testing.assert_allclose(x_mj[moved], x_gen[moved], rtol=0.05)
    assert (np.abs(x_mj[~moved]) < 1e-9).all()


def test_positive_inputs_accelerate_the_paper_model_the_same_way(sc):
    """A positive v_theta pitches back (theta_p_ddot < 0) and drives forward; a positive
    v_delta turns (delta_ddot > 0), in the paper's model and in MuJoCo."""
    p = g.params()
    _, B = mj.linearize(sc, p)
    _, Bp, _ = g.dynamics_jacobians(ZERO6, ZERO2, p, ZERO3)
    for b in (B, Bp):
        assert b[1, 0] < 0 and b[3, 0] > 0 and b[5, 1] > 0


def _energy_change(sc, p, x0, seconds=1.0):
    run = mj.plant(sc, p)
    run.reset(x0)
    E0 = run.energy()
    for _ in range(round(seconds / sc.simulation.Ts)):
        _, bad = run.step(ZERO2)
        assert not bad
    return run.energy() - E0


@pytest.mark.parametrize("integrator", ["implicitfast", "RK4"])
def test_energy_is_conserved_without_motors_up_to_the_integrator_and_the_contact(sc, integrator):
    """u = 0 with the back-EMF and friction off (K_e = K_f = 0) and no slip (noslip, point
    contacts): the robot falls from 2 mrad, 4 J move from potential to kinetic energy in
    1 s. The energy changes by the integrator's error, estimated by Richardson
    extrapolation (first order for implicitfast: err(h) = 2 (dE(h) - dE(h/2)); RK4's is
    below 1e-9 J), plus at most the energy the soft floor stores, M g pen / 2 (0.02 J;
    MuJoCo's energy does not count it)."""
    p = g.params(M_R=80.0, L_r=1.8, K_e=0.0, K_f=0.0)
    x0 = np.array([2e-3, 0, 0, 0, 0, 0])
    s = sc.with_changes(integrator=integrator)
    dE = _energy_change(s, p, x0)
    dE_half = _energy_change(s.with_changes(timestep=s.mujoco.timestep / 2), p, x0)
    order = 1 if integrator == "implicitfast" else 4
    integrator_error = abs(dE - dE_half) * 2**order / (2**order - 1)
    weight = (p[g.PARAM_NAMES.index("M_V")] + 80.0 + 2 * p[g.PARAM_NAMES.index("M_W")]) * \
        p[g.PARAM_NAMES.index("g")]
    floor = weight * _lever(s, p) * p[0]  # M g pen / 2
    assert abs(dE) <= integrator_error + floor, (dE, integrator_error, floor)
    # and a motor with back-EMF only takes energy out (a passive, relative-speed EMF)
    assert _energy_change(s, g.params(M_R=80.0, L_r=1.8), x0) < dE - floor


def test_reset_measures_the_initial_state(sc):
    rng = np.random.default_rng(3)
    run = mj.plant(sc, g.params())
    for _ in range(20):
        x0 = rng.uniform(-1, 1, 6) * [0.3, 1.0, 2.0, 1.0, 4.0, 1.0]
        np.testing.assert_allclose(run.reset(x0), x0, rtol=0, atol=1e-12)


def test_the_derivative_reads_integer_states_and_voltages_as_numbers(sc):
    """The C side reads doubles: an integer state or voltage is converted, not
    reinterpreted (int64 1 read as a double would be 5e-324)."""
    run = mj.plant(sc, g.params())
    x, u = [0, 1, 0, -2, 0, 1], [3, -1]
    want = run.derivative(np.array(x, float), np.array(u, float))
    assert np.abs(want).max() > 1.0  # the rates and voltages do move it
    np.testing.assert_array_equal(run.derivative(np.array(x), u), want)
    np.testing.assert_array_equal(run.derivative(x, np.array(u)), want)


def test_a_model_without_sensor_elements_refuses_to_read_a_sensor_set(sc):
    """A full-state run's MJCF has no sensor elements: attaching imu_encoders names the
    first channel it cannot read and the element it lacks."""
    from sbr_codegen.runtime.sensors import sensor_set

    run = mj.plant(sc, g.params())  # sc reads the full state
    with pytest.raises(ValueError) as err:
        run.attach(sensor_set("imu_encoders"))
    assert str(err.value) == "channel gyro_pitch: the MuJoCo model has no gyro element"


def _resident_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096


@pytest.mark.skipif(not os.path.exists("/proc/self/statm"), reason="Linux's /proc")
def test_a_model_no_longer_used_frees_its_memory(sc):
    """Compiling and dropping 2000 models leaves the resident memory within 10 MB: each
    compiled model holds about 20 kB (measured: 2000 never freed add 40 MB), while freed
    ones are reused by the allocator (measured: about 1 MB of growth)."""
    xml = mjcf.mjcf(g.params(), sc.mujoco)
    mj.Model(xml, 1)  # the library loaded, the allocator warm
    before = _resident_bytes()
    for _ in range(2000):
        mj.Model(xml, 1)
    assert _resident_bytes() - before < 10e6


def test_first_period_voltages_equal_the_generated_plants(sc):
    """The same controller through the generated plant and MuJoCo: the same first
    period's voltages (MuJoCo's measurement of the state it was put in is the state)."""
    rng = np.random.default_rng(4)
    for controller in ("ESMC", "SMC", "LQR", "ELQR"):
        x0 = rng.uniform(-1, 1, 6) * [1e-3, 1e-2, 0.1, 0.1, 0.1, 0.1]
        base = sc.with_changes(duration=sc.simulation.Ts, controllers=[controller], **dict(
            zip(g.STATE_NAMES, x0.tolist(), strict=True)))
        runs = {m: sim.simulate(base.with_changes(model=m), controller)
                for m in ("paper", "mujoco")}
        np.testing.assert_allclose(runs["mujoco"].u[0], runs["paper"].u[0], rtol=1e-10)
        np.testing.assert_allclose(runs["mujoco"].x[0], runs["paper"].x[0], atol=1e-12)


def test_runs_are_deterministic_and_thread_safe_in_batches(sc):
    short = sc.with_changes(duration=1.0, noise_std=[1e-6] * 6)
    first, again = (sim.simulate(short, "ESMC") for _ in range(2))
    for name in ("x", "u", "estimate"):
        np.testing.assert_array_equal(getattr(first, name), getattr(again, name))
    shared = sim.run_signals(short)
    riders = [(m, l) for m in (0.0, 120.0, 200.0) for l in (0.5, 3.0)]
    preps = [sim.prepare(short, c, p_plant=g.params(M_R=m, L_r=l), signals=shared)
             for m, l in riders for c in ("ESMC", "SMC")]
    one, two = sim.simulate_batch(preps, 1), sim.simulate_batch(preps, 2)
    assert one == two
    i = riders.index((200.0, 3.0)) * 2
    full = sim.simulate(short.with_changes(M_R=200.0, L_r=3.0), "ESMC")
    assert one[i]["M_R_hat"] == full.estimate[-1, 0]
    assert one[i]["steps_done"] == len(full.u)


def test_mjcf_is_deterministic_and_carries_the_table(sc):
    p = g.params(M_R=123.0, L_r=2.5)
    text = mjcf.mjcf(p, sc.mujoco)
    assert text == mjcf.mjcf(p.copy(), sc.mujoco)
    assert 'biastype="affine"' in text  # the back-EMF is not silently dropped
    b = mjcf.bodies(p, sc.mujoco)
    assert f'mass="{b["M"]!r}"' in text and b["M"] == 30.0 + 123.0


def test_body_numbers_are_the_lagrangian_models_inertias(sc):
    """The MJCF's inertias (runtime, from p) against derivation/lagrange.py's (SymPy): the
    body's pitch inertia moved to the axle is J_pitch, its yaw one J_delta (Eq 5), the
    wheel's spin J_w (Eq 23), at several riders."""
    from sbr_codegen.derivation import lagrange
    from sbr_codegen.derivation import symbols as S

    for M_R, L_r in [*RIDERS, (250.0, 0.0), (10.0, 3.0)]:
        p = g.params(M_R=M_R, L_r=L_r)
        subs = dict(zip(S.PARAMS, p.tolist(), strict=True))
        J = {k: float(e.subs(subs)) for k, (e, _) in lagrange.INERTIAS.items()}
        b = mjcf.bodies(p, sc.mujoco)
        assert b["I_pitch"] + b["M"] * b["L"] ** 2 == pytest.approx(J["J_pitch"], rel=1e-13)
        assert b["I_yaw"] == pytest.approx(J["J_delta"], rel=1e-13)
        assert b["I_wheel_spin"] == pytest.approx(J["J_w"], rel=1e-13)


@pytest.mark.parametrize("geom", ["sphere", "cylinder"])
def test_the_wheels_geometry_is_the_setting(sc, geom):
    """[mujoco] wheel_geom: a sphere of radius R (the default), or a cylinder of radius R and
    the set half width, its axis turned onto the axle (y); MuJoCo compiles either, with
    the wheel's contact radius R (the robot rests on it)."""
    import dataclasses

    p = g.params()
    R = float(p[g.PARAM_NAMES.index("R")])
    setting = dataclasses.replace(sc.mujoco, wheel_geom=geom)
    text = mjcf.mjcf(p, setting)
    wheels = [ln for ln in text.splitlines() if '<geom name="wheel_' in ln]
    assert len(wheels) == 2
    size = repr(R) if geom == "sphere" else f"{R!r} {float(setting.wheel_half_width)!r}"
    for ln in wheels:
        assert f'type="{geom}" size="{size}" ' in ln
        assert ('zaxis="0 1 0"' in ln) is (geom == "cylinder")
    # the soft contact sinks the wheel by 1.5e-4 R (sphere) or 7.7e-5 R (cylinder): 1e-3 R
    # tells resting on the radius from resting on anything else of the wheel
    assert mj.model(text, 1).rest_height == pytest.approx(R, rel=1e-3)
