"""Input signals of a run (``runtime/signals.py``) on known answers, and the yaw tracking
they drive in a real closed loop."""

import warnings

import numpy as np
import pytest

from sbr_codegen.runtime import signals, sim
from sbr_codegen.runtime.scenario import load_case

THETA_D, THETA_D_DOT, THETA_D_DDOT, DELTA_D, DELTA_D_DOT, DELTA_D_DDOT = range(6)


@pytest.fixture(scope="module")
def sc():
    return load_case(1).with_changes(Ts=1e-4, delta_amplitude=0.3, delta_frequency=0.7)


def test_yaw_reference_is_the_sinusoid(sc):
    ref = signals.reference_signal(sc, 20_000)
    a, f, ts = sc.reference.delta_amplitude, sc.reference.delta_frequency, sc.simulation.Ts
    assert ref.shape == (20_000, 6)
    assert not ref[:, :3].any()  # theta_Pd = 0 with its rates
    quarter = round(1 / (4 * f) / ts)  # t = 1/(4 f): the first crest
    assert ref[0, DELTA_D] == 0.0
    assert ref[quarter, DELTA_D] == pytest.approx(a * np.sin(2 * np.pi * f * quarter * ts),
                                                  rel=1e-15)
    assert np.abs(ref[:, DELTA_D]).max() == pytest.approx(a, rel=1e-6)


def test_yaw_reference_rates_are_its_finite_differences(sc):
    """delta_d_dot and delta_d_ddot against central differences of delta_d itself."""
    ts = sc.simulation.Ts
    ref = signals.reference_signal(sc, 20_000)
    d = ref[:, DELTA_D]
    rate = (d[2:] - d[:-2]) / (2 * ts)
    accel = (d[2:] - 2 * d[1:-1] + d[:-2]) / ts**2
    w = 2 * np.pi * sc.reference.delta_frequency
    a = sc.reference.delta_amplitude
    # central differences are exact to (w ts)^2 / 6 and / 12 relative (here ~3e-6)
    np.testing.assert_allclose(ref[1:-1, DELTA_D_DOT], rate, rtol=0, atol=1e-5 * a * w)
    np.testing.assert_allclose(ref[1:-1, DELTA_D_DDOT], accel, rtol=0, atol=1e-5 * a * w**2)
    assert np.abs(ref[:, DELTA_D_DDOT]).max() == pytest.approx(a * w**2, rel=1e-6)


def test_disturbance_pulse_window_and_columns():
    sc = load_case(1).with_changes(disturbance_f_dp=3.0, disturbance_f_dl=-2.0,
                                   disturbance_f_dr=5.0, disturbance_start=0.25,
                                   disturbance_duration=0.1)
    d = signals.disturbance_signal(sc, 1000)
    on = np.zeros(1000, bool)
    on[250:350] = True  # [0.25 s, 0.35 s) at 1 kHz
    assert d.shape == (1000, 3)
    np.testing.assert_array_equal(d[on], np.tile([3.0, -2.0, 5.0], (100, 1)))
    assert not d[~on].any()


@pytest.mark.parametrize("changes", [{}, {"disturbance_f_dp": 3.0},
                                     {"disturbance_duration": 0.1}])
def test_no_disturbance_without_a_force_and_a_duration(changes):
    sc = load_case(1).with_changes(**changes)
    assert signals.disturbance_signal(sc, 100) is None


def test_noise_is_seeded_and_scaled_per_state():
    std = [1e-3, 0.0, 2e-3, 0.0, 0.0, 5e-4]
    sc = load_case(1).with_changes(noise_std=std, seed=7)
    n = signals.noise_signal(sc, 40_000)
    assert n.shape == (40_001, 6)  # one sample per measurement, x_0 .. x_n
    np.testing.assert_array_equal(n, signals.noise_signal(sc, 40_000))
    assert not np.array_equal(n, signals.noise_signal(sc.with_changes(seed=8), 40_000))
    np.testing.assert_allclose(n.std(axis=0), std, rtol=0.02)
    assert not n[:, [1, 3, 4]].any()
    assert abs(n[:, 0].mean()) < 4 * 1e-3 / np.sqrt(40_001)  # zero mean
    assert signals.noise_signal(load_case(1), 10) is None  # off by default


def test_an_absurd_noise_std_gives_infinite_samples_without_a_warning():
    """std = 1e308: most samples overflow to +-inf (the rollout then reports a fall at the
    first step), and NumPy's overflow warning does not reach the user."""
    sc = load_case(1).with_changes(noise_std=[1e308] * 6, seed=1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        n = signals.noise_signal(sc, 10)
    assert np.isinf(n).any() and not np.isnan(n).any()


def _yaw_error_bound(sc, ctrl: str, t: np.ndarray) -> np.ndarray:
    """|delta - delta_d| for the exact model, from the design (Eqs 62, 64): the reaching law
    S_dot = -K tanh S starting at S0 = e_dot(0) + a e(0) keeps |S(t)| <= |S0| exp(-K c t),
    c = tanh|S0| / |S0|, and e_dot = -a e + S with e(0) = 0 then gives
    |e(t)| <= |S0| (exp(-K c t) - exp(-a t)) / (a - K c)."""
    K, a = sc.gains[ctrl][2], sc.gains[ctrl][3]
    amp, w = sc.reference.delta_amplitude, 2 * np.pi * sc.reference.delta_frequency
    s0 = abs(sc.x0[5] - amp * w)  # delta(0) = delta_d(0) = 0, delta_d_dot(0) = amp w
    c = np.tanh(s0) / s0
    return s0 * (np.exp(-K * c * t) - np.exp(-a * t)) / (a - K * c)


def test_yaw_tracking_error_of_a_real_run_is_within_the_design_bound():
    """The true rider is the nominal one (the controller's model is exact) and Ts = 0.1 ms
    (near the continuous limit the bound is derived in): the error stays under the bound
    and, after the first second, above 95 % of it (the bound is attained)."""
    sc = load_case(3).with_changes(duration=8.0, Ts=1e-4, M_R=80.0, L_r=1.8)
    assert sc.x0[4] == 0 and sc.x0[5] == 0
    run = sim.simulate(sc, "SMC")
    assert run.fell_at is None
    t = run.t[1:-1]
    err = np.abs(run.x[1:-1, 4] - run.ref[1:, DELTA_D])
    ratio = err / _yaw_error_bound(sc, "SMC", t)
    assert ratio.max() <= 1 + 1e-6
    assert ratio[t >= 1.0].min() >= 0.95


def test_disturbance_window_is_closed_at_its_start_and_open_at_its_end():
    """Start 0.5 s, 0.25 s long at 1 kHz: samples 500-749; t = 0.75 s (exactly the end,
    in floating point too) is already off."""
    sc = load_case(1).with_changes(disturbance_f_dp=1.0, disturbance_start=0.5,
                                   disturbance_duration=0.25)
    d = signals.disturbance_signal(sc, 1000)[:, 0]
    assert np.arange(1000)[750] * sc.simulation.Ts == 0.5 + 0.25
    np.testing.assert_array_equal(np.flatnonzero(d), np.arange(500, 750))
