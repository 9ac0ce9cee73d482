"""Staggered co-simulation against a tightly coupled reference (issue #4).

The reference (twin.cosim.simulate_monolithic) solves the mechanics and the circuit as one
stiff ODE with scipy's Radau (rtol 1e-6), no macro step. Over the whole Table 7.10 cycle:

Targets (issue #4): cylinder pressures within 2 % of their peak and joint angles within
0.2 deg of the reference everywhere, and halving the macro step changes them by less.

Measured (1 ms macro step): joints within 0.055 deg, pressures within 1.76 % of peak (worst
at 10.27 s on the arm's rod side, after its -50 -> 0 % valve step at 10 s), 0.67 % at that
channel's 99th percentile.
1 ms against 0.5 ms: 0.036 deg and 0.91 %. (At 2 ms the pressures are 4.1 % off: the
scheme is first order in the exchange.) Until the step count fixed the clock, summed time
(2500 x 1 ms = 2.4999999999998 s) applied Table 7.10's 2.5 s valve step one step late and
gave 5.0 % there.
"""

import dataclasses

import numpy as np
import pytest

from twin.cosim import TwinModel, simulate, simulate_monolithic
from twin.hydraulics.circuit import FixedStepIntegrator
from twin.resources import bundled_path
from twin.scenario import load_scenario

T_END = 13.0
GRID = np.round(np.arange(0.0, T_END + 1e-9, 0.01), 6)


def _model(dt=None):
    path = bundled_path("scenarios", "table-7-10-duty-cycle.toml")
    model = TwinModel.from_scenario(load_scenario(path), str(path))
    if dt is not None:
        model.settings = dataclasses.replace(model.settings, dt=dt)
        model.integrator = FixedStepIntegrator(model.circuit, dt=dt)
    return model


def _channels(model):
    ip = [model.out_index[f"{f}.p_{ch}"] for f in model.functions for ch in ("head", "rod")]
    jq = [model.machine.q_index(n) for n in ("boom", "arm", "bucket")]
    return ip, jq


def _staggered(dt):
    model = _model(dt)
    ip, jq = _channels(model)
    p, q = [], []

    def sample(s):
        if abs(s.t / 0.01 - round(s.t / 0.01)) < 1e-6:
            p.append(s.y[ip].copy())
            q.append(s.mech.q[jq].copy())

    simulate(model, on_sample=sample, duration=T_END)
    return np.array(p), np.array(q)


@pytest.fixture(scope="module")
def reference():
    model = _model()
    ip, jq = _channels(model)
    ref = simulate_monolithic(model, T_END, GRID)
    return ref.y[:, ip], ref.q[:, jq]


def _errors(p, q, p_ref, q_ref):
    n = min(len(p), len(p_ref))
    peak = np.max(np.abs(p_ref), axis=0)
    ep = np.abs(p[:n] - p_ref[:n]) / peak
    eq = np.degrees(np.abs(q[:n] - q_ref[:n]))
    return ep, eq


@pytest.mark.slow
def test_staggered_matches_the_monolithic_reference(reference):
    p_ref, q_ref = reference
    p, q = _staggered(1e-3)
    ep, eq = _errors(p, q, p_ref, q_ref)
    assert np.max(eq) < 0.2  # deg, issue #4 (measured 0.055)
    assert np.max(ep) < 0.02  # 2 % of each channel's peak, issue #4 (measured 1.76 %)


@pytest.mark.slow
def test_halving_the_macro_step_changes_less_than_the_tolerance(reference):
    p1, q1 = _staggered(1e-3)
    p2, q2 = _staggered(5e-4)
    ep, eq = _errors(p1, q1, p2, q2)
    assert np.max(eq) < 0.2  # deg (measured 0.036)
    assert np.max(ep) < 0.02  # of peak (measured 0.91 %)
    p_ref, q_ref = reference
    e_half, _ = _errors(p2, q2, p_ref, q_ref)
    assert np.max(e_half) < np.max(_errors(p1, q1, p_ref, q_ref)[0])  # it converges (0.85 %)


def test_a_table_step_on_the_grid_is_applied_by_the_step_it_opens():
    """The command is sampled just after each step's start time k * dt: a valve step at
    0.9 s with 0.3 ms steps (3000 * 0.0003 = 0.8999999999999999) acts from step 3000."""
    from twin.cosim import COMMAND_TIME_EPS
    from twin.motion.operator import ValveTableOperator

    op = ValveTableOperator(["arm"], {"arm": ([0.0, 0.9, 0.9, 2.0], [0.0, 0.0, 1.0, 1.0])})
    dt = 0.0003
    t_k = 3000 * dt
    assert t_k < 0.9  # the grid instant rounds below the table time
    z = np.zeros(1)
    assert op.command(t_k, z, z)[0] == 0.0  # sampled exactly at k dt it would miss the step
    assert op.command(t_k + COMMAND_TIME_EPS * dt, z, z)[0] == 1.0
    assert op.command(2999 * dt + COMMAND_TIME_EPS * dt, z, z)[0] == 0.0  # not a step early
