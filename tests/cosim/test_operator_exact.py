"""The tracking operator in Python floats gives the commands of its former numpy form, to the bit.

The reference below is the numpy implementation the operator had before it was rewritten
for speed (it runs at every 1 ms step), with the conditional integration added since
(session 8: the integral holds while a lever is at its limit and the error pushes it
further); the run's results must not move by a rounding.
"""

import copy

import numpy as np
import pytest

from twin.cosim import TwinModel
from twin.motion.operator import interp_inside
from twin.resources import bundled_path
from twin.scenario import load_scenario


@pytest.fixture(scope="module")
def operator():
    path = bundled_path("scenarios", "dig-clay-1500rpm.toml")
    return TwinModel.from_scenario(load_scenario(path), str(path)).operator


def _numpy_stroke_fraction(gain, q):
    a_needed = abs(q) / gain._q_per_area
    a_inc, x_inc = gain._a_inc, gain._x_inc
    if a_needed <= a_inc[0]:
        x = x_inc[0]
    elif a_needed >= a_inc[-1]:
        x = x_inc[-1]
    else:
        x = float(np.interp(a_needed, a_inc, x_inc))
    return min(max(x / gain.stroke, 0.0), 1.0)


def _numpy_command(op, t, lengths, state):
    """TrackingOperator.command as it was in numpy (revision 68b648a)."""
    l_ref, v_ref = op.plan(t)
    if op.anticipation > 0.0:
        v_ref = op.plan(t + op.anticipation)[1]
    err = l_ref - lengths
    v_cmd = v_ref + op.k * err
    dt = max(t - state.t, 0.0)
    grown = np.clip(state.integral + err * dt, -op.integral_limit, op.integral_limit)
    state.t = t

    def stroke(i, v):
        if abs(v) < op.v_deadband:
            return 0.0
        q = v * (op.area_head[i] if v >= 0 else op.area_rod[i])
        return np.sign(v) * min(_numpy_stroke_fraction(op.gains[i], q), op.max_fraction)

    out = np.empty(len(op.functions))
    for i, v in enumerate(v_cmd):
        out[i] = stroke(i, v + op.ki * grown[i])
        limit = min(op.gains[i].max_fraction, op.max_fraction)
        if abs(out[i]) >= limit and err[i] * out[i] > 0.0:  # at its limit, pushed further
            grown[i] = state.integral[i]
            out[i] = stroke(i, v + op.ki * grown[i])
    state.integral = grown
    if state.lever is None:
        state.lever = out.copy()
    else:
        state.lever = state.lever + min(dt / op.hand_tau, 1.0) * (out - state.lever)
    return state.lever.copy()


def test_interp_inside_is_np_interp_to_the_bit_on_the_flow_gain_table(operator):
    gain = operator.gains[0]
    xp, fp = gain._a_inc, gain._x_inc
    rng = np.random.default_rng(7)
    xs = np.concatenate([rng.uniform(xp[0], xp[-1], 20000), xp[1:-1]])
    for x in xs[(xs > xp[0]) & (xs < xp[-1])].tolist():
        assert interp_inside(x, xp.tolist(), fp.tolist()) == float(np.interp(x, xp, fp))
    assert np.isnan(interp_inside(float("nan"), xp.tolist(), fp.tolist()))


@pytest.mark.parametrize("scatter_m", [0.01, 0.15])  # 0.15 m: levers at their limits
def test_float_command_equals_the_numpy_command_to_the_bit(operator, scatter_m):
    rng = np.random.default_rng(3)
    mine, ref = operator.new_state(), operator.new_state()
    t, held = 0.0, 0
    for _ in range(3000):  # 3 s of 1 ms steps, lengths scattered around the plan
        t += 1e-3
        lengths = operator.plan(t)[0] + rng.normal(0.0, scatter_m, 3)
        before = mine.integral.copy()
        got = operator.command(t, lengths, np.zeros(3), mine)
        want = _numpy_command(operator, t, lengths, ref)
        assert got.tolist() == want.tolist()
        assert mine.integral.tolist() == ref.integral.tolist()
        assert mine.lever.tolist() == ref.lever.tolist()
        # held inside its limits: the conditional integration, not the clip
        held += int(np.sum((mine.integral == before)
                           & (np.abs(before) < operator.integral_limit)))
    assert (held > 100) == (scatter_m > 0.1)  # the conditional integration was exercised


def test_a_nan_length_gives_a_nan_command_as_before(operator):
    state = operator.new_state()
    operator.command(0.5, operator.plan(0.5)[0], np.zeros(3), state)
    before = copy.deepcopy(state)
    lengths = operator.plan(0.501)[0]
    lengths[1] = np.nan
    got = operator.command(0.501, lengths, np.zeros(3), state)
    want = _numpy_command(operator, 0.501, lengths, before)
    assert np.isnan(got[1]) and np.isnan(want[1])


def test_a_plain_plan_callable_gives_the_commands_of_the_tip_plans_lists(operator):
    """Plans other than TipPlan (joint and cylinder space) are callables returning arrays:
    the operator converts them, with the same commands as from TipPlan.lists."""
    from twin.motion.operator import TrackingOperator  # noqa: PLC0415

    plain = TrackingOperator(operator.functions, lambda t: operator.plan(t), operator.gains,
                             operator.area_head, operator.area_rod, operator.k,
                             operator.max_fraction, hand_time_constant=operator.hand_tau,
                             anticipation_s=operator.anticipation)
    assert plain.ki == operator.ki
    a, b = operator.new_state(), plain.new_state()
    for i in range(1, 2000):
        t = 1e-3 * i
        lengths = operator.plan(t)[0] + 0.003 * np.sin(7.0 * t)
        got = plain.command(t, lengths, np.zeros(3), b)
        assert got.tolist() == operator.command(t, lengths, np.zeros(3), a).tolist()
