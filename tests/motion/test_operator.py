"""Tracking operator (twin.motion.operator): hand lag on the lever, anticipation of the plan."""

import math

import numpy as np
import pytest

from twin.motion.operator import FlowGain, TrackingOperator, plan_excesses

DT = 1e-3  # s: the co-simulation's macro step
# a linear valve: Cd = 1, margin = rho / 2 (1 m/s through the edge), 1e-3 m^2 at full stroke,
# so with a 1e-3 m^2 piston the stroke fraction equals the commanded speed in m/s
UNIT_GAIN = FlowGain(np.array([0.0, 0.01]), np.array([0.0, 1e-3]), 0.01, 435.0, 1.0, 870.0)


def _operator(plan, k=0.0, hand=0.0, anticipation=0.0):
    return TrackingOperator(["boom"], plan, [UNIT_GAIN], [1e-3], [1e-3], k, v_deadband=0.0,
                            integral_gain_1_s2=0.0, hand_time_constant=hand,
                            anticipation_s=anticipation)


def _speed_plan(speed):
    """A plan with lengths 0 and the planned speed ``speed(t)`` (m/s)."""
    return lambda t: (np.zeros(1), np.array([speed(t)]))


def _run(op, times, lengths=None):
    state = op.new_state()
    out = []
    for i, t in enumerate(times):
        meas = np.zeros(1) if lengths is None else np.array([lengths[i]])
        out.append(op.command(t, meas, np.zeros(1), state)[0])
    return np.array(out)


def test_the_unit_valve_meters_the_commanded_speed():
    op = _operator(_speed_plan(lambda t: 0.3))
    assert op.command(0.0, np.zeros(1), np.zeros(1)) == pytest.approx([0.3], rel=1e-12)


def test_hand_lag_step_response_is_the_discrete_first_order_law():
    """Lever x_n = x_(n-1) + dt / T_N (u - x_(n-1)): a 0.5 step reaches 0.5 (1 - (1 - dt/T)^n)."""
    tau = 0.12
    times = np.arange(0, 400) * DT
    lever = _run(_operator(_speed_plan(lambda t: 0.5 if t > 0.5 * DT else 0.0), hand=tau),
                 times)
    n = np.arange(0, 400)
    expected = 0.5 * (1.0 - (1.0 - DT / tau) ** n)
    assert lever == pytest.approx(expected, abs=1e-14)
    # the Euler step's lag is 0.2 % slower than the continuous one after one T_N
    assert lever[120] == pytest.approx(0.5 * (1 - math.exp(-1.0)), rel=3e-3)


def test_hand_lag_gain_at_the_boom_mode():
    """A 2.5 Hz lever command comes out with the lag's gain there: exactly the discrete
    |a / (1 - (1 - a) e^(-j w dt))| (a = dt / T_N) = 0.470 for T_N = 0.12 s, 0.33 % above
    the continuous lag's 1 / sqrt(1 + (w T_N)^2) = 0.469 (the Euler step's error)."""
    tau, f, amp = 0.12, 2.5, 0.2
    w = 2 * math.pi * f
    times = np.arange(0, 4000) * DT
    lever = _run(_operator(_speed_plan(lambda t: amp * math.sin(w * t)), hand=tau), times)
    keep = times >= 2.0  # 17 time constants: the start transient is gone (e^-17)
    basis = np.column_stack([np.sin(w * times[keep]), np.cos(w * times[keep])])
    coef, *_ = np.linalg.lstsq(basis, lever[keep], rcond=None)
    gain = float(np.hypot(*coef)) / amp
    a = DT / tau
    assert gain == pytest.approx(a / abs(1 - (1 - a) * np.exp(-1j * w * DT)), rel=1e-6)
    assert gain == pytest.approx(1 / math.sqrt(1 + (w * tau) ** 2), rel=4e-3)
    assert gain == pytest.approx(0.470, abs=5e-4)


def test_anticipation_reads_the_planned_speed_ahead_and_the_lengths_now():
    """Feedforward v_ref(t + t_a), correction k (l_ref(t) - l(t)): exactly."""
    t_a, k = 0.12, 4.0
    plan = lambda t: (np.array([0.1 * t]), np.array([0.05 + 0.2 * t]))  # noqa: E731
    op = _operator(plan, k=k, anticipation=t_a)
    for t, measured in [(0.0, 0.0), (0.3, 0.02), (1.0, 0.11)]:
        out = op.command(t, np.array([measured]), np.zeros(1))
        assert out[0] == pytest.approx(0.05 + 0.2 * (t + t_a) + k * (0.1 * t - measured),
                                       rel=1e-12)


def test_anticipation_cancels_the_hand_lag_on_a_planned_ramp():
    """A planned speed ramping at 1 m/s^2: lagged by T_N it trails by T_N (x = u(t - T_N)
    on a ramp); read T_N ahead it is on time (to the Euler step's O(dt) error)."""
    tau = 0.12
    times = np.arange(0, 1500) * DT
    ramp = _speed_plan(lambda t: 0.5 * t)
    late = _run(_operator(ramp, hand=tau), times)
    on_time = _run(_operator(ramp, hand=tau, anticipation=tau), times)
    t_end = times[-1]
    assert late[-1] == pytest.approx(0.5 * (t_end - tau), abs=1e-3)
    assert on_time[-1] == pytest.approx(0.5 * t_end, abs=1e-3)


def test_dig_scenarios_give_the_operator_their_hand_lag_and_anticipation():
    """The scenario's values reach the operator the run uses (through make_operator)."""
    import tomllib  # noqa: PLC0415

    from twin.cosim import machine_circuit, make_operator  # noqa: PLC0415
    from twin.mechanics.machine import Machine  # noqa: PLC0415
    from twin.resources import bundled_path  # noqa: PLC0415
    from twin.scenario import load_scenario  # noqa: PLC0415

    machine = Machine.load()
    path = bundled_path("scenarios", "dig-clay-1500rpm.toml")
    sc = load_scenario(path)
    circuit = machine_circuit(machine, sc)
    doc = tomllib.loads(path.read_text())["operator"]
    op = make_operator(machine, circuit, sc, str(path))
    assert (op.hand_tau, op.anticipation) == (doc["hand_time_constant_s"],
                                              doc["anticipation_s"])
    # distinct values catch swapped or dropped arguments
    sc2 = sc.model_copy(update={"operator": sc.operator.model_copy(
        update={"hand_time_constant_s": 0.2, "anticipation_s": 0.05})})
    op2 = make_operator(machine, circuit, sc2, str(path))
    assert (op2.hand_tau, op2.anticipation) == (0.2, 0.05)


def test_plan_excesses_find_where_the_plan_asks_more_than_a_section_and_the_pump_give():
    """A triangle of speed peaking at 1.5 m/s at 1 s: the unit valve gives 1 m/s (1e-3 m3/s)
    at full stroke, so the section is short over |t - 1| < 1/3 s; a pump of 1.25e-3 m3/s over
    |t - 1| < 1/6 s. Retracting asks the rod side's area, as the operator's flow gain does."""
    op = _operator(_speed_plan(lambda t: 1.5 * max(1.0 - abs(t - 1.0), 0.0)))
    section, pump = plan_excesses(op, 0.0, 2.0, pump_flow_m3_s=1.25e-3)
    assert (section.function, pump.function) == ("boom", "pump")
    assert (section.t_start_s, section.t_end_s) == pytest.approx((0.67, 1.33), abs=1e-9)
    assert (pump.t_start_s, pump.t_end_s) == pytest.approx((0.84, 1.16), abs=1e-9)
    assert section.t_peak_s == pytest.approx(1.0, abs=1e-9)
    assert section.asked_m3_s == pytest.approx(1.5e-3, rel=1e-9)
    assert section.reach_m3_s == pytest.approx(1e-3, rel=1e-12)
    assert pump.reach_m3_s == 1.25e-3
    slow = _operator(_speed_plan(lambda t: -0.9))  # within reach, retracting
    assert plan_excesses(slow, 0.0, 2.0, pump_flow_m3_s=1.2e-3) == []
