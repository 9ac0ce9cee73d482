"""Kinematics: cylinder lengths and speeds, force mapping, loop closure, strokes vs limits."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from mech_helpers import random_state

from twin.mechanics.loop import PlanarLoop

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def frame_point_and_jacobian(machine, q, frame):
    """World position and linear Jacobian of a frame, straight from Pinocchio."""
    model = machine.model
    data = model.createData()
    fid = model.getFrameId(frame)
    jac = pin.computeFrameJacobian(model, data, q, fid, LWA)[:3]
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[fid].translation.copy(), jac


@pytest.mark.parametrize("seed", range(5))
def test_cylinder_kinematics_match_frame_jacobians(machine, seed):
    """Law-of-cosines lengths/speeds/forces == two-point element from frame Jacobians:
    L = |p_rod - p_barrel|, L' = u.(J_rod - J_barrel) v, tau = (J_rod - J_barrel)^T F u."""
    state = random_state(machine, seed)
    kin = machine.cylinder_kinematics(state.q, state.v)
    forces = np.array([50e3, -20e3, 10e3])
    tau = np.zeros(machine.model.nv)
    for k, c in enumerate(machine.cylinder_params.values()):
        pa, ja = frame_point_and_jacobian(machine, state.q, c.barrel_frame)
        pb, jb = frame_point_and_jacobian(machine, state.q, c.rod_frame)
        length = np.linalg.norm(pb - pa)
        u = (pb - pa) / length
        assert kin.lengths[k] == pytest.approx(length, abs=1e-12)
        assert kin.speeds[k] == pytest.approx(u @ (jb - ja) @ state.v, abs=1e-12)
        tau += (jb - ja).T @ (forces[k] * u)
    np.testing.assert_allclose(machine.generalized_forces(state.q, forces), tau, atol=1e-7)
    np.testing.assert_allclose(machine.cylinder_jacobian(state.q) @ state.v, kin.speeds,
                               atol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_cylinder_speed_is_the_derivative_of_length(machine, seed):
    """Brief: speed from kinematics equals the finite difference of length, rel. err < 1e-6."""
    state = random_state(machine, seed)
    h = 1e-6
    fd = (machine.cylinder_lengths(state.q + h * state.v)
          - machine.cylinder_lengths(state.q - h * state.v)) / (2 * h)
    speeds = machine.cylinder_kinematics(state.q, state.v).speeds
    rel = np.abs(fd - speeds) / np.maximum(np.abs(speeds), 1e-3)
    assert np.all(rel < 1e-6), rel


def test_tip_force_maps_by_virtual_work(machine):
    state = random_state(machine, 11)
    force = np.array([3e3, 500.0, -8e3])
    tau = machine.generalized_forces(state.q, np.zeros(3), tip_force_world=force)
    h = 1e-6
    dp = (machine.tip_pose(state.q + h * state.v).position
          - machine.tip_pose(state.q - h * state.v).position) / (2 * h)
    assert tau @ state.v == pytest.approx(force @ dp, rel=1e-7)


@pytest.mark.parametrize("seed", range(4))
def test_planar_loop_equals_frame_kinematics(machine, seed):
    state = random_state(machine, seed)
    planar = PlanarLoop(machine.model, machine._loop)
    q = state.q.copy()
    q[machine.q_index("connecting_link")] += 0.01  # open the loop a little
    assert planar.error(q.tolist()) == pytest.approx(machine.loop_residual(q), rel=1e-9)
    assert machine.loop_residual(state.q) < 1e-12


def test_lengths_to_angles_and_back(machine):
    for seed in range(4):
        state = random_state(machine, seed)
        lengths = machine.cylinder_lengths(state.q)
        back = machine.state_from_cylinders(lengths, swing=state.q[0])
        np.testing.assert_allclose(back.q, state.q, atol=1e-9)
        np.testing.assert_allclose(machine.cylinder_lengths(back.q), lengths, atol=1e-12)
        assert machine.loop_residual(back.q) < 1e-12
        assert np.all(back.v == 0)


def test_tip_inverse_kinematics(machine):
    state = random_state(machine, 3)
    q = state.q.copy()
    q[0] = 0.0
    pose = machine.tip_pose(q)
    q_ik = machine.tip_inverse_kinematics(pose.position[0], pose.position[2], pose.bucket_angle)
    again = machine.tip_pose(q_ik)
    np.testing.assert_allclose(again.position, pose.position, atol=1e-7)
    assert again.bucket_angle == pytest.approx(pose.bucket_angle, abs=1e-7)
    assert machine.loop_residual(q_ik) < 1e-10


def test_design_pose(machine):
    """q = 0: boom line horizontal, arm hanging, bucket tip line pointing back (urdf/README)."""
    q = machine.reference_q
    assert machine.loop_residual(q) < 1e-12
    pose = machine.tip_pose(q)
    np.testing.assert_allclose(pose.position, [0.55 + 3.70 - 1.00, 0, 0.70 + 0.45 - 1.90],
                               atol=1e-12)
    assert abs(pose.bucket_angle) == pytest.approx(math.pi)


# cylinder -> the joint it moves; extension raises the boom, pulls the arm in and curls
# the bucket (urdf/README.md), so the stroke end at each joint limit is known.
DRIVES = {"boom": ("boom", "min", "max"), "arm": ("arm", "max", "min"),
          "bucket": ("bucket", "max", "min")}


@pytest.mark.parametrize("name", ["boom", "arm", "bucket"])
def test_stroke_matches_joint_range(machine, name):
    """Brief: at each joint limit the cylinder is within its stroke, and the end of stroke is
    reached at the limits (URDF limits are the stroke-end angles rounded inwards to 0.1 deg,
    so within 1 deg, i.e. a few mm of stroke)."""
    joint, at_lower, at_upper = DRIVES[name]
    c = machine.cylinder_params[name]
    k = machine.cylinder_names.index(name)
    lo, hi = machine.joint_limits[joint]
    lengths = []
    for angle in np.linspace(lo, hi, 61):
        q = machine.reference_q
        q[machine.q_index(joint)] = angle
        lengths.append(machine.cylinder_lengths(machine.close_loop(q))[k])
    lengths = np.array(lengths)
    tol = 1e-9
    assert np.all(lengths >= c.min_length - tol) and np.all(lengths <= c.max_length + tol)
    assert np.all(np.diff(lengths) > 0) or np.all(np.diff(lengths) < 0)  # monotonic
    ends = {"min": c.min_length, "max": c.max_length}
    for length_at_limit, end in ((lengths[0], at_lower), (lengths[-1], at_upper)):
        assert abs(length_at_limit - ends[end]) < 5e-3
    # one degree beyond either limit the cylinder would be past its stroke end
    for angle in (lo - math.radians(1.0), hi + math.radians(1.0)):
        q = machine.reference_q
        q[machine.q_index(joint)] = angle
        length = machine.cylinder_lengths(machine.close_loop(q))[k]
        assert not (c.min_length <= length <= c.max_length)


def test_project_keeps_the_independent_joints(machine):
    """Setting boom/arm/bucket angles and projecting keeps them; only the passive joints
    (and their rates) are solved."""
    q = machine.reference_q
    idx = [machine.q_index(n) for n in ("swing", "boom", "arm", "bucket")]
    q[idx] = [0.4, 0.3, -0.2, 1.5]
    v = np.array([0.1, 0.2, -0.3, 0.5, 0.0, 0.0])
    state = machine.project(q, v)
    np.testing.assert_array_equal(state.q[idx], q[idx])
    np.testing.assert_array_equal(state.v[idx], v[idx])
    assert machine.loop_residual(state.q) < 1e-12
    h = 1e-6  # v tangent: the closure error stays second order along v
    assert machine.loop_residual(state.q + h * state.v) < 1e-10


def test_tip_pose_from_its_kept_views_is_pinocchios_and_a_new_array_each_call(machine):
    """tip_pose reads the placements through views taken once: the values must be those of
    a fresh Pinocchio pass at every q (the views follow the data), and the position it
    returns must not change when it is called again."""
    model = machine.model
    data = model.createData()
    fid = model.getFrameId(machine.tip_frame)
    tip_joint = model.frames[fid].parentJoint
    swing = model.getJointId(machine.swing_joint)
    first = machine.tip_pose(random_state(machine, 0).q)
    kept = first.position.copy()
    for seed in range(1, 6):
        q = random_state(machine, seed).q
        pose = machine.tip_pose(q)
        pin.framesForwardKinematics(model, data, q)
        tip = data.oMf[fid].translation
        along = tip - data.oMi[tip_joint].translation
        angle = math.atan2(float(along[2]), float(along @ data.oMi[swing].rotation[:, 0]))
        assert pose.position.tolist() == tip.tolist()
        assert pose.bucket_angle == angle
    assert first.position.tolist() == kept.tolist()
