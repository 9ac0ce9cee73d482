"""The tip-space plan (twin.cosim.TipPlan): its hand-evaluated spline against scipy's own, and
its segments planned in cylinder space."""

import tomllib

import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from twin.cosim import TipPlan, TwinModel, tip_to_cylinders
from twin.errors import TwinInputError
from twin.mechanics.machine import Machine
from twin.motion.trajectory import QuinticTrajectory
from twin.resources import bundled_path
from twin.scenario import load_scenario, parse_scenario

DIG = bundled_path("scenarios", "dig-clay-1500rpm.toml")


def test_hand_evaluation_equals_scipy_everywhere_including_the_knots_and_outside():
    plan = TwinModel.from_scenario(load_scenario(DIG), str(DIG)).operator.plan
    knots = np.array(plan._knots)
    lengths = np.array([plan(t)[0] for t in knots])
    reference = CubicSpline(knots, lengths, axis=0, bc_type="clamped")
    speed = reference.derivative()
    inside = np.concatenate([knots, np.linspace(knots[0], knots[-1], 2001)])
    for t in inside:
        pos, vel = plan(float(t))
        np.testing.assert_allclose(pos, reference(t), rtol=0, atol=1e-12)  # m
        np.testing.assert_allclose(vel, speed(t), rtol=0, atol=1e-12)  # m/s
    for t in (knots[0] - 1.0, knots[-1] + 1.0):  # held at the ends, at rest
        pos, vel = plan(float(t))
        np.testing.assert_allclose(pos, reference(np.clip(t, knots[0], knots[-1])), atol=1e-12)
        assert np.all(vel == 0.0)


# ---- segments planned in cylinder space (a via point's ``interpolate = "cylinder"``) --------

DEG = np.pi / 180.0


@pytest.fixture(scope="module")
def machine():
    return Machine.load()


def _plan(machine, times, tips_deg, cylinder_segments):
    pts = np.array([[x, z, a * DEG] for x, z, a in tips_deg])
    return TipPlan(machine, QuinticTrajectory(times, pts), None, cylinder_segments)


def test_a_cylinder_segment_between_two_rests_is_the_rest_to_rest_quintic_of_its_lengths(
        machine):
    # the tip goes out and comes back: every coordinate reverses at the middle via point,
    # so the heuristic puts it at rest there, and the second segment is eqs. 4.9-4.11 in
    # cylinder space between the IK of its two poses
    a, b = (5.0, 1.0, -100.0), (5.4, 1.4, -80.0)
    plan = _plan(machine, [0.0, 1.5, 3.0], [a, b, a], [1])
    la = tip_to_cylinders(machine, a[0], a[1], a[2] * DEG, None, "a")
    lb = tip_to_cylinders(machine, b[0], b[1], b[2] * DEG, None, "b")
    for t in (1.5, 1.8, 2.013, 2.25, 2.71, 3.0):
        tau = (t - 1.5) / 1.5
        expected = lb + (la - lb) * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)
        np.testing.assert_allclose(plan(t)[0], expected, rtol=0, atol=1e-6)  # m (spline)
    # the first segment stays a tip quintic: the lengths are the IK of the tip's path
    t = 0.613
    tip = plan.tip.evaluate(t)[0]
    np.testing.assert_allclose(plan(t)[0], tip_to_cylinders(machine, *tip, None, "t"),
                               rtol=0, atol=2e-5)


def test_speed_and_acceleration_are_continuous_where_a_tip_segment_meets_a_cylinder_one(
        machine):
    # the tip moves on through the middle via point, so its speed there is not zero
    tips = [(4.6, 0.8, -150.0), (5.0, 1.4, -110.0), (5.3, 2.0, -70.0)]
    h = 1e-3  # s
    for cylinder_segments in ([1], [0]):
        plan = _plan(machine, [0.0, 1.5, 3.0], tips, cylinder_segments)
        lengths = np.array([plan._lengths_at(1.5 + k * h, None) for k in (-2, -1, 0, 1, 2)])
        left, right = (lengths[2] - lengths[1]) / h, (lengths[3] - lengths[2]) / h
        assert np.max(np.abs(right)) > 0.05  # m/s: the cylinders move through the junction
        np.testing.assert_allclose(left, right, rtol=0, atol=2e-4)  # m/s, O(h) differences
        acc_left = (lengths[2] - 2 * lengths[1] + lengths[0]) / h**2
        acc_right = (lengths[4] - 2 * lengths[3] + lengths[2]) / h**2
        np.testing.assert_allclose(acc_left, acc_right, rtol=0, atol=5e-3)  # m/s^2


def test_the_planned_tip_of_a_cylinder_segment_is_where_its_lengths_put_the_tip(machine):
    tips = [(4.6, 0.8, -150.0), (5.0, 1.4, -110.0), (5.3, 2.0, -70.0)]
    plan = _plan(machine, [0.0, 1.5, 3.0], tips, [1])
    for t, via in ((1.5, tips[1]), (3.0, tips[2])):
        np.testing.assert_allclose(plan.tip_reference(t), [via[0], via[1], via[2] * DEG],
                                   rtol=0, atol=1e-9)
    for t in (1.77, 2.2, 2.9):
        pose = machine.tip_pose(machine.joint_angles_from_cylinders(plan(t)[0]))
        ref = plan.tip_reference(t)
        assert abs(ref[0] - pose.position[0]) < 1e-5 and abs(ref[1] - pose.position[2]) < 1e-5
        assert abs(ref[2] - pose.bucket_angle) < 1e-5  # rad
    assert np.allclose(plan.tip_reference(0.7), plan.tip.evaluate(0.7)[0], rtol=0, atol=0)


@pytest.mark.parametrize("space,via,message", [
    ("tip", 0, "via point 1 has interpolate: it starts the path"),
    ("joint", 1, 'via point 2 has interpolate: only for space = "tip"'),
])
def test_interpolate_where_it_means_nothing_is_refused(space, via, message):
    doc = tomllib.loads(DIG.read_text())
    op = doc["operator"]
    if space == "joint":
        op["space"] = "joint"
        for v in op["via"]:
            for k in ("x_m", "z_m", "bucket_angle_deg", "interpolate"):
                v.pop(k, None)
            v.update(boom_deg=10.0, arm_deg=-60.0, bucket_deg=-20.0)
    op["via"][via]["interpolate"] = "cylinder"
    with pytest.raises(TwinInputError) as info:
        parse_scenario(doc, str(DIG))
    assert message in str(info.value) and str(DIG) in str(info.value)
    assert "\n" not in str(info.value)
