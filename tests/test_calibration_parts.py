"""Parts of the calibration on their own: the tolerance rule and finite differences
(evaluate.py), what the rows cannot determine (flat.py: the least-squares inverse, a flat
direction's extent, the walks, on a stand-in problem where that is clearer), and the
catalog's claims (their run horizons, Fig 29's SMC claim, two measures found again from the
runs)."""

import numpy as np
import pytest

from sbr_codegen.runtime.scenario import load_case
from sbr_codegen.studies.calibration import calibrate as C
from sbr_codegen.studies.calibration import open_settings as O
from sbr_codegen.studies.calibration.evaluate import Evaluator
from sbr_codegen.studies.claims.catalog import Claim, Measure, claims_of

DURATION = 2.0  # s: short runs keep each evaluation at a few milliseconds


@pytest.fixture(scope="module")
def short():
    return {n: load_case(n).with_changes(duration=DURATION) for n in C.CASES}


def test_the_tolerance_is_half_the_last_printed_digit_and_half_the_scale_of_a_zero():
    """How far a row may move and fit equally well (evaluate.tolerance): half a unit of
    the paper's last printed digit as a log-ratio, at least 1 %; for a reported 0 (whose
    residual is ours / scale), half the scale: 0.5e-5 rad fits a Table 7 zero, 0.6e-5 not."""
    from sbr_codegen.studies.calibration.evaluate import tolerance

    def ratio(paper):
        return Claim("9.x", paper, (), lambda R, s: Measure(None))

    assert tolerance(ratio(0.012)) == pytest.approx(np.log1p(0.0005 / 0.012), rel=1e-12)
    assert tolerance(ratio(2.0)) == pytest.approx(np.log1p(0.25), rel=1e-12)
    assert tolerance(ratio(123.456)) == pytest.approx(np.log1p(0.01), rel=1e-12)  # the floor
    z = Claim("9.z", 0.0, (), lambda R, s: Measure(None), kind="zero", scale=1e-5)
    assert abs(z.residual(Measure(0.5e-5))) <= tolerance(z) < abs(z.residual(Measure(0.6e-5)))


def test_finite_differences_step_backwards_at_the_top_of_a_box(short):
    """fd_points steps each setting forward in z, except one at the top of its box, which
    steps backward (a forward step would be clipped back onto the point itself)."""
    from sbr_codegen.studies.calibration.evaluate import fd_points, z_of

    at = dict(O.setting_values(short[1]), Ts=O.SETTINGS["Ts"].hi)
    pts, h = fd_points(at, ["Ts", "delta_amplitude"], 0.02)
    assert list(h) == [-0.02, 0.02]
    assert z_of(pts[0], ["Ts"])[0] == pytest.approx(1 - 0.02)
    assert pts[0]["delta_amplitude"] == at["delta_amplitude"] and pts[1]["Ts"] == at["Ts"]
    assert z_of(pts[1], ["delta_amplitude"])[0] == pytest.approx(
        z_of(at, ["delta_amplitude"])[0] + 0.02)


def test_the_least_squares_inverse_keeps_the_directions_moved_by_one_rounding():
    """flat._pinv inverts A over the directions it moves by at least one rounding
    (singular values >= 1) and drops the others: a singular value of 1.5 is kept, 0.5 not."""
    from sbr_codegen.studies.calibration.flat import _pinv

    np.testing.assert_allclose(_pinv(np.diag([1.5, 0.5, 1.0])), np.diag([1 / 1.5, 0.0, 1.0]),
                               atol=1e-15)


def test_a_flat_directions_extent_is_the_line_through_the_point_inside_the_box():
    """flat.extent: each setting's values at the two ends of the straight line through the
    point along a flat direction, as far as the line runs inside the box: both ends on the
    line (their z displacements keep the direction's ratio), each on the box's boundary."""
    from sbr_codegen.studies.calibration.flat import Flat, extent

    names = ["delta_amplitude", "delta_frequency"]
    d = np.array([0.6, -0.8])
    at = {n: O.SETTINGS[n].from_z(z) for n, z in zip(names, (0.3, 0.9), strict=True)}
    ends = extent(Flat(dict(zip(names, d, strict=True)), 0.0), at)
    z0 = np.array([0.3, 0.9])
    lo, hi = (np.array([O.SETTINGS[n].to_z(ends[n][k]) for n in names]) for k in (0, 1))
    # amplitude rises along d, frequency falls: the line's ends pair low with high
    for a, b in ((lo[0], hi[1]), (hi[0], lo[1])):
        step = np.array([a, b]) - z0
        assert step[0] * d[1] == pytest.approx(step[1] * d[0], abs=1e-12)  # on the line
        assert min(a, b) == pytest.approx(0.0, abs=1e-12) or max(a, b) == pytest.approx(1.0)


class _Valley:
    """A stand-in for evaluate.Problem (what flat's walks read: rows, residuals, history):
    row "a" is 0 where the yaw amplitude's z is in [0.3, 0.6) or [0.7, 1], else 10 (a
    valley with a gap); row "b" is the frequency's z."""

    rows = ("a", "b")
    names = ["delta_amplitude", "delta_frequency"]

    def __init__(self):
        self.history: list = []

    def residuals(self, points, rows=None):
        from sbr_codegen.studies.calibration.evaluate import z_of

        out = []
        for v in points:
            za, zf = z_of(v, self.names)
            r = {"a": 0.0 if 0.3 <= za < 0.6 or za >= 0.7 else 10.0, "b": zf}
            out.append(np.array([r[k] for k in (rows or self.rows)]))
        return out


def test_a_walk_bisects_once_after_a_failed_step_then_goes_on_by_itself():
    """flat._walk along the amplitude from z = 0.5 (room 0.5 each way), in steps of 1/8,
    1/4, 1/2 and all of the room: upwards the step to 0.625 fails (the gap), so it retries
    once halfway back (0.59375), then goes on past the gap (0.75, 1.0); downwards the step
    to 0.25 fails and its retry reaches 0.3125. The upward walk's earlier retry does not
    make it join the downward one's (which would stop it in the gap at 0.6875)."""
    from sbr_codegen.studies.calibration.evaluate import z_of
    from sbr_codegen.studies.calibration.flat import _walk

    p = _Valley()
    at = {n: O.SETTINGS[n].from_z(0.5) for n in p.names}
    Jw, tau = np.eye(2), np.ones(2)
    (r0,) = p.residuals([at])
    _walk(p, at, p.names, np.array([1.0, 0.0]), np.zeros((2, 2)), Jw, r0, tau)
    accepted = sorted(round(float(z_of(v, p.names)[0]), 6) for v, _, _ in p.history)
    assert accepted == [0.3125, 0.375, 0.4375, 0.5625, 0.59375, 0.75, 1.0]


class _Tilted:
    """A stand-in with one row, k (z_a - 0.5) - h(z_f): h is ``top`` at and above z_f =
    0.99 (the top of the frequency's box), 0 from ``middle`` up, ``low`` below. Walking
    the amplitude up needs the frequency moved, which the walk's Gauss-Newton corrections
    do (past the top of the box, then back down)."""

    rows = ("b",)
    names = ["delta_amplitude", "delta_frequency"]

    def __init__(self, k: float, top: float, middle: float, low: float):
        self.history: list = []
        self.k, self.top, self.middle, self.low = k, top, middle, low

    def residuals(self, points, rows=None):
        from sbr_codegen.studies.calibration.evaluate import z_of

        def h(zf: float) -> float:
            return self.top if zf >= 0.99 else (0.0 if zf >= self.middle else self.low)

        return [np.array([self.k * (za - 0.5) - h(zf)])
                for za, zf in (z_of(v, self.names) for v in points)]


def _tilted_walk(p: _Tilted, v: list[float], gain: float, zf0: float) -> list[tuple]:
    """flat._walk on ``p`` along ``v`` from z = (0.5, zf0), the frequency corrected by
    ``gain`` times the row's deviation: the accepted points' z, rounded to 1e-9."""
    from sbr_codegen.studies.calibration.evaluate import z_of
    from sbr_codegen.studies.calibration.flat import _walk

    at = {"delta_amplitude": O.SETTINGS["delta_amplitude"].from_z(0.5),
          "delta_frequency": O.SETTINGS["delta_frequency"].from_z(zf0)}
    (r0,) = p.residuals([at])
    _walk(p, at, p.names, np.array(v), np.array([[0.0], [-gain]]), np.array([[1.0, 0.0]]),
          r0, np.ones(1))
    return [tuple(round(float(z), 9) for z in z_of(a, p.names)) for a, _, _ in p.history]


def test_a_walks_correction_is_clipped_to_the_box():
    """flat._walk's Gauss-Newton corrections stay in the box: the first step up (the
    amplitude's z 0.5 -> 0.5625, the row 2.5 roundings off) corrects the frequency's z
    from 0.9 by +0.25, clipped to 1.0 (the row -1.5 there), then by -0.15 to 0.85, where
    the row is 0: accepted; the next step (0.625) is accepted at the top, its correction
    clipped to 1.0 (the row 1.0 off). Unclipped, the first correction would reach 1.15
    (evaluated at the box's top all the same) and the second only 1.0, still 1.5 off: the
    walk would accept no point."""
    p = _Tilted(k=40.0, top=4.0, middle=0.88, low=2.5)
    assert _tilted_walk(p, [1.0, 0.0], 0.1, 0.9) == [(0.5625, 0.85), (0.625, 1.0)]


def test_a_walks_step_starts_inside_the_box():
    """flat._walk's steps start inside the box: along (1, 0.2), from the accepted point
    (0.625, 0.9875) the step to the amplitude's 0.75 would put the frequency at 1.0125;
    it starts at the top (1.0) instead, and its corrections (the row 3.5 roundings off
    there: -0.175 to 0.825; 2.5 off there: +0.125) end at 0.95, 0.5 off: accepted. Started
    beyond the box (evaluated at its top all the same), the same corrections would end at
    0.9625."""
    p = _Tilted(k=10.0, top=4.0, middle=0.95, low=-2.0)
    accepted = _tilted_walk(p, [1.0, 0.2], 0.05, 0.9)
    assert accepted == [(0.5625, 0.9125), (0.4375, 0.8875), (0.625, 0.9875),
                        (0.40625, 0.88125), (0.75, 0.95), (1.0, 1.0)]


def test_probe_walks_the_profile_of_a_loosely_determined_setting():
    """flat.probe: with no flat direction, a setting whose linearised range is wide (here
    the amplitude: one rounding per 1/1.5 of its box) has its profile walked, and the
    points that fit equally well join the history; the tightly determined frequency's
    (100 roundings across its box) is not walked."""
    from sbr_codegen.studies.calibration.evaluate import z_of
    from sbr_codegen.studies.calibration.flat import probe

    p = _Valley()
    at = {n: O.SETTINGS[n].from_z(0.5) for n in p.names}
    (r0,) = p.residuals([at])
    probe(p, (), p.names, np.diag([1.5, 100.0]), at, r0, np.ones(2))
    moved_z = [z_of(v, p.names) for v, _, _ in p.history]
    assert moved_z and all(z[1] == pytest.approx(0.5) for z in moved_z)  # only the amplitude
    assert {round(float(z[0]), 6) for z in moved_z} >= {0.4375, 0.5625}


def test_each_claim_carries_the_horizons_its_runs_need():
    """The catalog's claims know how long their runs must be: one sample for an initial
    voltage or tilt (horizon and ranking 0), whole runs for a delta row (neither), and for
    ranking search points the cheaper horizons of RANKING (20 s for the EKF's convergence,
    10 s for its other rows, 1 s for an oscillation)."""
    c = claims_of({n: load_case(n) for n in C.CASES})
    assert (c["4.table7_v_initial"].horizon, c["4.table7_v_initial"].ranking) == (0.0, 0.0)
    assert (c["3.max_delta_difference"].horizon, c["3.max_delta_difference"].ranking) == (
        None, None)
    assert c["1.ekf_convergence_time"].ranking == 20.0
    assert c["1.ekf_M_R_fraction_at_0_5s"].ranking == 10.0
    assert (c["6.smc_oscillation_end"].horizon, c["6.smc_oscillation_end"].ranking) == (
        None, 1.0)


def test_fig29s_smc_claim_along_l_r_runs_smc_at_the_papers_mass():
    """Fig 29's "SMC falls from L_r" claim runs SMC along the L_r axis at the paper's M_R
    (120 kg), not the ESMC runs of the other Fig 29 claim."""
    c = claims_of({1: load_case(1)})["1.fig29_smc_unstable_L_r"]
    assert c.label == "Fig 29: SMC falls from L_r [m], 120 kg"
    assert {rk[:3] for rk in c.runs} == {("fig29", "SMC", 120.0)}
    assert len({rk[3] for rk in c.runs}) == len(c.runs) > 2  # one run per L_r of the grid


def test_the_ekf_convergence_time_and_table7s_settling_time_are_the_runs_own(short):
    """1.ekf_convergence_time: when both estimates stay within 1 % of the truth (200 kg,
    3 m), found again here from the ESMC run itself; 4.table7_settling_time on a 10 s run
    that settles: the metric's time, also its fit number."""
    from sbr_codegen.runtime import sim

    claims = claims_of(short)
    ev = Evaluator(short, claims)
    (m,) = ev.measure([O.setting_values(short[1])], ["1.ekf_convergence_time"])
    ev.close()
    r = sim.simulate(short[1], "ESMC")
    times = []
    for k, truth in enumerate((short[1].rider.M_R, short[1].rider.L_r)):
        out = np.flatnonzero(np.abs(r.estimate[:, k] - truth) > 0.01 * truth)
        times.append(r.t[out[-1] + 1])
    # within one sample (1 ms): where the settling time is put within the last step
    assert m["1.ekf_convergence_time"].value == pytest.approx(max(times), abs=1.001e-3)
    ten = {n: load_case(n).with_changes(duration=10.0) for n in (4,)}
    ev = Evaluator(ten, claims_of(ten))
    (m,) = ev.measure([O.setting_values(ten[4])], ["4.table7_settling_time"])
    ev.close()
    settling = m["4.table7_settling_time"]
    assert settling.value is not None and 1.0 < settling.value < 10.0
    assert settling.fit == settling.value
