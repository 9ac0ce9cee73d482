"""The swing drive: a fixed-displacement hydraulic motor turning the upper carriage through a
reduction gear, with its crossover (shock) reliefs.

Port to the mechanics (DESIGN §2), as a cylinder's but rotary: the swing joint's rate
``omega`` (rad/s) in, the torque on the swing joint (N m) out, positive = the direction port
A drives (counter-clockwise seen from above, about the swing axis +z).

Everything is referred to the swing joint: ``displacement`` is the oil volume one radian of
swing takes (m^3/rad) = motor displacement x gear ratio / 2 pi, so the motor's flow is
``D omega`` and its ideal torque ``D (p_a - p_b)`` (the motor law of Merritt 1967 §5.3 and
Jelali & Kroll 2003 §4.2, with the gear folded in). Lumped into each port's constant volume
are the motor's own chamber and the hose from the valve section. Losses:

* leakage, laminar (the low-pressure limit of thesis eq. 2.11): across the ports,
  ``k_cross (p_a - p_b)``, and from each port to the case (tank), ``k_ext p``;
* friction of motor, gear and slewing ring at the joint, the Stribeck/Coulomb/viscous law
  of :func:`twin.hydraulics.components.friction_force` (the thesis's §2.3 law, rotary);
* the crossover reliefs, A to B and B to A (a direct relief each,
  :func:`twin.hydraulics.valve.relief_flow`), which cap the accelerating and braking torque.

The anti-cavitation make-up of the ports is the valve section's (its port reliefs' checks).
No ES 850 ZT swing drive data are public: twin/data/swing_drive.toml gives class-typical
values, each with its reason.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from twin.fluid import Oil
from twin.hydraulics import components as comp
from twin.hydraulics import ranges as r
from twin.hydraulics.valve import laminar_leak, relief_flow
from twin.params import ParamSet, Spec, load_params
from twin.resources import data_path

#: the slewing drive's own ranges (the hydraulic ones: twin.hydraulics.ranges)
_SWING_TORQUE = {"min": 0.0, "max": 1e6,
                 "why": "a friction torque at the swing joint (the 200 bar relief gives 21 kN m)"}
_SWING_LINE = {"positive": True, "max": 0.05,
               "why": "the oil between valve and motor (hoses, centre joint) is litres"}
_SWING_SPEED = {"positive": True, "max": 10.0,
                "why": "a swing rate (a mini excavator's top speed is ~1 rad/s)"}

SWING_DRIVE_SCHEMA: dict[str, Spec] = {
    "motor.displacement": Spec("displacement", positive=True, max=1e-3,
                               why="a swing motor of 6.3 l/r is ten times the largest made"),
    "motor.gear_ratio": Spec("1", positive=True, max=2000.0,
                             why="a slewing drive's planetary and pinion reduction is ~100-200"),
    "motor.line_volume_a": Spec("volume", **_SWING_LINE),
    "motor.line_volume_b": Spec("volume", **_SWING_LINE),
    "motor.leakage_cross_flow": Spec("flow", **r.or_zero(r.FLOW)),
    "motor.leakage_external_flow": Spec("flow", **r.or_zero(r.FLOW)),
    "motor.leakage_dp": Spec("pressure", **r.PRESSURE),
    "friction.coulomb": Spec("torque", **_SWING_TORQUE),
    "friction.static": Spec("torque", **_SWING_TORQUE),
    "friction.stribeck_speed": Spec("angular_speed", **_SWING_SPEED),
    "friction.viscous": Spec("rot_damping", min=0.0, max=1e6,
                             why="a viscous torque at the swing joint of N m per rad/s"),
    "friction.speed_rounding": Spec("angular_speed", **_SWING_SPEED),
    "relief.setting": Spec("pressure", **r.PRESSURE),
    "relief.override": Spec("pressure", **r.PRESSURE),
    "relief.full_flow": Spec("flow", **r.FLOW),
}


@dataclass(frozen=True)
class SwingDrive:
    """A swing drive referred to the swing joint (SI)."""

    name: str
    displacement: float  # m^3/rad of swing: motor displacement x gear ratio
    volume_a: float  # m^3: port A's oil (motor chamber + hose)
    volume_b: float
    leak_cross: float  # m^3/(s Pa), A to B
    leak_external: float  # m^3/(s Pa), each port to the case
    friction_coulomb: float  # N m at the swing joint
    friction_static: float
    stribeck_speed: float  # rad/s
    viscous: float  # N m s/rad
    speed_rounding: float  # rad/s
    relief_setting: float  # Pa, each crossover relief
    relief_gain: float  # m^3/(s Pa) above the setting
    #: the parameter set it came from (a run log attaches its file)
    params: ParamSet | None = field(default=None, compare=False, repr=False)


def load_swing_drive_params(path: str | Path | None = None,
                            values: Mapping[str, tuple[Any, str]] | None = None) -> ParamSet:
    """Read and check ``swing_drive.toml`` (or ``path``). ``values``: key -> (SI value,
    source) replacing the file's (``params.parse_overrides``), as :func:`load_pump`."""
    ps = load_params(path or data_path("swing_drive.toml"), SWING_DRIVE_SCHEMA,
                     name="swing_drive")
    return ps.with_values(values)


def swing_drive_from(ps: ParamSet | None = None, name: str = "swing") -> SwingDrive:
    """The drive of a parameter set (default: the bundled file)."""
    ps = ps or load_swing_drive_params()
    g = ps.values
    dp_leak = g["motor.leakage_dp"]
    return SwingDrive(
        name=name,
        displacement=g["motor.displacement"] * g["motor.gear_ratio"],
        volume_a=g["motor.line_volume_a"], volume_b=g["motor.line_volume_b"],
        leak_cross=g["motor.leakage_cross_flow"] / dp_leak,
        leak_external=g["motor.leakage_external_flow"] / dp_leak,
        friction_coulomb=g["friction.coulomb"], friction_static=g["friction.static"],
        stribeck_speed=g["friction.stribeck_speed"], viscous=g["friction.viscous"],
        speed_rounding=g["friction.speed_rounding"],
        relief_setting=g["relief.setting"],
        relief_gain=g["relief.full_flow"] / g["relief.override"], params=ps)


@dataclass
class MotorFlows:
    """Rates and outputs of a swing drive: pressure rates (Pa/s), joint torque (N m),
    losses (W) and internals (SI)."""

    dp_a: Any
    dp_b: Any
    torque: Any
    losses: dict[str, Any]
    internals: dict[str, Any]


def swing_drive_flows(d: SwingDrive, p_a, p_b, omega, q_a, q_b, oil: Oil) -> MotorFlows:
    """Pressure rates of the two ports (eq. 2.9 on constant volumes), the torque on the swing
    joint and the losses, for port pressures ``p_a``, ``p_b`` (Pa), the swing rate ``omega``
    (rad/s) and the flows ``q_a``, ``q_b`` (m^3/s) the valve section delivers into the ports.

    Torque: ``T = D (p_a - p_b) - T_friction(omega)``; the motor swallows ``D omega`` from A
    and gives it to B."""
    dp = p_a - p_b
    q_motor = d.displacement * omega
    q_cross = laminar_leak(dp, d.leak_cross)
    q_ext_a = laminar_leak(p_a, d.leak_external)
    q_ext_b = laminar_leak(p_b, d.leak_external)
    q_relief_ab = relief_flow(p_a, p_b, d.relief_setting, d.relief_gain)
    q_relief_ba = relief_flow(p_b, p_a, d.relief_setting, d.relief_gain)
    q_across = q_cross + q_relief_ab - q_relief_ba  # A to B, not through the motor
    q_net_a = q_a - q_motor - q_across - q_ext_a
    q_net_b = q_b + q_motor + q_across - q_ext_b
    dp_a = comp.chamber_pressure_rate(q_net_a, d.volume_a, 0.0, p_a, oil)
    dp_b = comp.chamber_pressure_rate(q_net_b, d.volume_b, 0.0, p_b, oil)
    t_fric = comp.friction_force(omega, d.friction_coulomb, d.friction_static,
                                 d.stribeck_speed, d.viscous, d.speed_rounding)
    t_pressure = d.displacement * dp
    losses = {
        "motor_leakage": dp * q_cross + p_a * q_ext_a + p_b * q_ext_b,
        "motor_friction": t_fric * omega,
        "crossover_relief": dp * (q_relief_ab - q_relief_ba),
    }
    internals = {"q_motor": q_motor, "q_leak": q_cross + q_ext_a + q_ext_b,
                 "q_relief": q_relief_ab - q_relief_ba, "t_pressure": t_pressure,
                 "t_friction": t_fric, "q_net_a": q_net_a, "q_net_b": q_net_b,
                 # hydraulic power turned into joint work (W)
                 "p_shaft_work": t_pressure * omega}
    return MotorFlows(dp_a, dp_b, t_pressure - t_fric, losses, internals)
