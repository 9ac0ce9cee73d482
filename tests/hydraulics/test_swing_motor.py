"""The swing drive (twin.hydraulics.motor) alone and in the machine circuit.

The motor law is checked by hand; the circuit with the swing section against its own numpy
form and its energy identity; the drive on a pure inertia (the upper carriage, an assumed
15 000 kg m^2) against the class's swing speed (REFERENCE.md: 9-11 r/min) and its crossover
relief setting (swing_drive.toml)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.errors import TwinInputError
from twin.fluid import load_oil
from twin.hydraulics.circuit import (
    SWING,
    Circuit,
    FixedStepIntegrator,
    circuit_spec_from_dict,
    machine_circuit_spec,
)
from twin.hydraulics.cylinder import machine_cylinders
from twin.hydraulics.motor import swing_drive_flows, swing_drive_from

DRIVE = swing_drive_from()
RPM = 2 * math.pi / 60


def test_displacement_is_the_motor_through_the_gear():
    # 50 cm3/r x 130 = 6.5 l a swing revolution (swing_drive.toml)
    assert DRIVE.displacement * 2 * math.pi == pytest.approx(6.5e-3, rel=1e-12)


def test_motor_law_by_hand():
    oil = load_oil()
    p_a, p_b, omega = 100e5, 0.0, 0.5
    f = swing_drive_flows(DRIVE, p_a, p_b, omega, 0.0, 0.0, oil)
    d = 6.5e-3 / (2 * math.pi)
    # friction at 0.5 rad/s: Coulomb 800 (the Stribeck bump exp(-(0.5/0.01)^2) is 0) and
    # viscous 1500 x 0.5, with tanh(0.5 / 0.001) = 1
    t_friction = 800.0 + 1500.0 * 0.5
    assert f.torque == pytest.approx(d * 100e5 - t_friction, rel=1e-12)
    q_cross = 0.5e-3 / 60  # 0.5 l/min at 100 bar
    q_ext_a = 0.25e-3 / 60
    assert f.internals["q_leak"] == pytest.approx(q_cross + q_ext_a, rel=1e-12)
    assert f.losses["motor_leakage"] == pytest.approx(100e5 * (q_cross + q_ext_a), rel=1e-12)
    assert f.losses["motor_friction"] == pytest.approx(t_friction * omega, rel=1e-12)
    assert f.losses["crossover_relief"] == pytest.approx(0.0, abs=1e-9)
    # port A gives the motor D omega and the leakage; port B gets D omega and the cross flow
    q_a = -(d * omega + q_cross + q_ext_a)
    assert f.dp_a == pytest.approx(oil.bulk_modulus(p_a) * q_a / DRIVE.volume_a, rel=1e-9)
    assert f.dp_b == pytest.approx(oil.bulk_modulus(p_b) * (d * omega + q_cross)
                                   / DRIVE.volume_b, rel=1e-9)


def test_crossover_relief_opens_above_its_setting():
    oil = load_oil()
    shut = swing_drive_flows(DRIVE, 190e5, 0.0, 0.0, 0.0, 0.0, oil)
    open_ = swing_drive_flows(DRIVE, 210e5, 0.0, 0.0, 0.0, 0.0, oil)
    assert abs(shut.internals["q_relief"]) < 1e-7
    # full flow 60 l/min at 10 bar over the 200 bar setting
    assert open_.internals["q_relief"] == pytest.approx(60e-3 / 60, rel=0.02)
    back = swing_drive_flows(DRIVE, 0.0, 210e5, 0.0, 0.0, 0.0, oil)
    assert back.internals["q_relief"] == pytest.approx(-60e-3 / 60, rel=0.02)


@pytest.fixture(scope="module")
def circuit():
    return Circuit(machine_circuit_spec(swing=True), cylinders=machine_cylinders(),
                   motors={SWING: DRIVE}, compile=False)


def test_the_machine_circuit_has_a_swing_section_only_when_asked():
    plain = machine_circuit_spec()
    assert [s.name for s in plain.sections] == ["boom", "arm", "bucket"] and not plain.motors
    swung = machine_circuit_spec(swing=True)
    assert swung.sections[-1].port_a.text() == "swing.a"
    assert [m.name for m in swung.motors] == [SWING]


def test_numpy_and_casadi_agree_and_the_power_identity_holds(circuit):
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = circuit.x0()
        for i in circuit.pressure_states:
            x[i] = rng.uniform(0.0, 250e5)
        u = circuit.u(swing__pilot=rng.uniform(-20e5, 20e5), swing__speed=rng.uniform(-1, 1),
                      shaft_speed=1500 * RPM)
        f_ca, f_np = circuit.f(x, u), circuit.f_numpy(x, u)
        assert np.allclose(f_np, f_ca, rtol=1e-9, atol=1e-9 * np.max(np.abs(f_ca)))
        y = circuit.outputs(x, u)
        assert abs(y["power.residual"]) <= 1e-9 * max(abs(y["power.input"]), 1.0)


def test_circuit_description_with_a_motor():
    doc = {"circuit": {"section": [{"name": "s", "a": "m.a", "b": "m.b"}],
                       "motor": [{"name": "m"}]}}
    spec = circuit_spec_from_dict(doc, "c.toml")
    assert spec.motors[0].name == "m" and spec.sections[0].port_b.kind == "motor"
    undeclared = {"circuit": {"section": [{"name": "s", "a": "n.a", "b": "tank"}],
                              "motor": [{"name": "m"}]}}
    with pytest.raises(TwinInputError) as info:
        circuit_spec_from_dict(undeclared, "c.toml")
    assert info.value.one_line() == ("c.toml: circuit.section[0].a: motor 'n' is not declared "
                                     "(expected one of ['m'] ([[circuit.motor]]))")


INERTIA = 15000.0  # kg m^2: assumed upper carriage and front about the swing axis


@pytest.fixture(scope="module")
def swing_on_an_inertia(circuit):
    """Full stroke 0.5-2.5 s at 1500 r/min, then the lever centred: the swing's speed,
    port A's flow and pressures, and the work the drive put into the inertia."""
    c, dt = circuit, 1e-3
    integ = FixedStepIntegrator(c, dt=dt)
    x = c.x0()
    u = c.u(shaft_speed=1500 * RPM)
    i_pilot, i_speed = c.input_index("swing.pilot"), c.input_index("swing.speed")
    omega, work, rows = 0.0, 0.0, []
    for k in range(4000):
        t = k * dt
        u[i_pilot] = 1.2 * c.valve.spool_full_stroke_pilot if 0.5 <= t < 2.5 else 0.0
        u[i_speed] = omega
        x = integ.step(x, u)
        y = c.outputs(x, u)
        work += dt * y["out.swing.shaft"]
        omega += dt * y["swing.torque"] / INERTIA
        rows.append((t, omega, y["swing.q_a"], y["swing.p_a"], y["swing.p_b"], work))
    return np.array(rows)


def test_full_stroke_swings_at_the_class_speed(swing_on_an_inertia):
    r = swing_on_an_inertia
    steady = r[(r[:, 0] > 2.2) & (r[:, 0] < 2.5)]
    rpm = steady[:, 1].mean() / RPM
    assert 9.0 <= rpm <= 11.0  # REFERENCE.md's class range; measured 9.99 r/min at 65.0 l/min
    # the speed is port A's flow through the displacement, less the leakage (< 2 %)
    q_a = steady[:, 2].mean()
    assert steady[:, 1].mean() * DRIVE.displacement == pytest.approx(q_a, rel=0.02)


def test_starting_and_braking_torque_is_capped_by_the_crossover_relief(swing_on_an_inertia):
    r = swing_on_an_inertia
    assert 195e5 < r[r[:, 0] < 2.5, 3].max() < 212e5  # accelerating: port A at the relief
    braking = r[r[:, 0] >= 2.5]
    assert 195e5 < braking[:, 4].max() < 212e5  # braking: port B at the relief
    assert abs(braking[-1, 1]) < 0.02  # stopped (rad/s) within 1.5 s of centring


def test_drive_work_is_the_kinetic_energy_of_the_inertia(swing_on_an_inertia):
    r = swing_on_an_inertia
    at_speed = r[np.searchsorted(r[:, 0], 2.4)]
    kinetic = 0.5 * INERTIA * at_speed[1] ** 2
    assert at_speed[5] == pytest.approx(kinetic, rel=0.01)
