"""The tip-space plan's hand-evaluated spline (twin.cosim.TipPlan) against scipy's own."""

import numpy as np
from scipy.interpolate import CubicSpline

from twin.cosim import TwinModel
from twin.resources import bundled_path
from twin.scenario import load_scenario


def test_hand_evaluation_equals_scipy_everywhere_including_the_knots_and_outside():
    path = bundled_path("scenarios", "dig-clay-1500rpm.toml")
    plan = TwinModel.from_scenario(load_scenario(path), str(path)).operator.plan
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
