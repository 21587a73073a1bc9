"""What each sensor set can estimate (studies/identifiability.py, the audit's ``sensors``
section) against cases checked by hand: a coordinate seen only through a combination is
not observable on its own; without encoders the travel x_wm is not observable (neither the
IMU's h nor Eqs 52, 53, 58 depend on it), nor the heading delta at rest; in motion delta
is seen only through Eq 21's tan(delta) wheel kinematics (the yaw inertia then grows as
sec^2(delta), so Eq 58 depends on delta): with the yaw row at delta = 0 (a heading-
invariant robot) it is not; at rest no sensor set identifies the rider (the robot stays at
rest for every rider); moving, the full state identifies both (the audit's rank 8)."""

import numpy as np
import pytest

from sbr_codegen.derivation import observability as Ob
from sbr_codegen.derivation import sensors as Se
from sbr_codegen.derivation.sensors import SensorSet
from sbr_codegen.studies import identifiability as Id


def test_a_coordinate_seen_only_in_a_sum_is_not_observable():
    O = np.array([[2.0, 0.0, 0.0], [0.0, 1.0, 1.0], [0.0, 3.0, 3.0]])  # sees a, b + c
    rank, seen = Ob.observable_coordinates(O)
    assert rank == 2 and seen.tolist() == [True, False, False]
    rank, seen = Ob.observable_coordinates(np.eye(3))
    assert rank == 3 and seen.all()


def _imu_only() -> SensorSet:
    full = Se.sets()["imu_encoders"]
    return SensorSet(tuple(c for c in full.channels if c.kind != "encoder"), full.biases)


@pytest.fixture(scope="module")
def sets() -> dict[str, dict]:
    return {**Id.sensor_sets(), "imu_only": Id.identifiability(_imu_only())}


def test_every_set_is_reported_on_its_own_xa(sets):
    for name in Se.names():
        v = sets[name]
        assert v["xa"][:8] == ["theta_p", "theta_p_dot", "x_wm", "x_wm_dot", "delta",
                               "delta_dot", "M_R", "L_r"]
        assert v["xa"][8:] == [b.name for b in Se.sets()[name].bias_symbols]
        for point in Id.POINTS:
            p = v[point]
            assert p["of"] == len(v["xa"])
            assert sorted(p["observable"] + p["unobservable"]) == sorted(v["xa"])
            # a rank counts directions: at least the observable coordinates, at most all
            assert len(p["observable"]) <= p["rank"] <= p["of"] - (len(p["unobservable"]) > 0)
            # the rider's and the biases' flags say which of them are among the observable
            assert p["rider"] == {n: n in p["observable"] for n in ("M_R", "L_r")}
            assert p["biases"] == {n: n in p["observable"] for n in v["xa"][8:]}


def test_without_encoders_travel_and_heading_are_not_observable(sets):
    imu = sets["imu_only"]
    assert {"x_wm", "delta"} <= set(imu["rest"]["unobservable"])
    assert "x_wm" in imu["moving"]["unobservable"]
    assert "delta" in imu["moving"]["observable"]  # only through Eq 21 (next test)
    for point in Id.POINTS:  # the encoders read both
        assert {"x_wm", "delta"} <= set(sets["imu_encoders"][point]["observable"])


def test_the_heading_is_seen_only_through_eq_21s_yaw_inertia():
    f = Id.Nw.state_derivative()
    assert Id.S.delta in f[5].free_symbols and Id.S.delta not in set().union(
        *(e.free_symbols for e in f[:5]))
    invariant = [*f[:5], f[5].subs(Id.S.delta, 0)]  # the yaw row of a heading-invariant robot
    moving = Id.identifiability(_imu_only(), invariant)["moving"]
    assert {"x_wm", "delta"} <= set(moving["unobservable"])


def test_at_rest_no_set_identifies_the_rider(sets):
    for v in sets.values():
        assert v["rest"]["rider"] == {"M_R": False, "L_r": False}


def test_moving_the_full_state_identifies_both_as_the_audits_rank_says(sets):
    p = sets["full_state"]["moving"]
    assert p["rider"] == {"M_R": True, "L_r": True}
    assert p["rank"] == Ob.observability_rank(Id.Nw.state_derivative(),
                                              Ob.standard_points()["generic"])[0] == 8
