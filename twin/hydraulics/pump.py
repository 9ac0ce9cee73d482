"""Casappa MVP 60 load-sensing pump: the thesis's grey-box model (Part 1 ch. 2).

White box: flow compensator and pressure compensator (:mod:`twin.hydraulics.compensators`).
Black box: the swash plate angle from the balance between the control-piston pressure and
the system pressure (eqs. 2.15/2.16, Table 7.6). Ideal pump flow from displacement and shaft
speed (eq. 2.7), a fixed leakage orifice (eq. 2.10), end stops at 0 and 21 deg.

Interface for the circuit (the contract with ``twin.hydraulics.circuit``)
-------------------------------------------------------------------------
``pump = MVP60(load_pump(), load_oil())``

* ``pump.state_names`` (10): ``x_fc, v_fc`` flow-compensator spool (m, m/s); ``x_pc, v_pc``
  pressure-compensator spool; ``p_pcs`` PC sensing chamber behind S1 (Pa); ``p_lsc`` FC
  spring chamber behind S2 (Pa); ``p_i`` intermediate chamber (Pa); ``p_c`` control-piston
  chamber (Pa); ``alpha`` swash angle (rad); ``omega_sw`` swash angular rate (rad/s).
  ``pump.x0()`` = at rest, full stroke; ``pump.state_scale`` typical magnitudes (for
  scaling tolerances).
* ``pump.input_names`` (5): ``p_s`` pump outlet pressure (Pa), ``p_ls`` pressure at the LS
  port (Pa), ``speed`` shaft speed (rad/s), ``p_t`` case/tank pressure (Pa, usually 0),
  ``q_c_ext`` external flow into the control chamber (m³/s, 0 except on test rigs).
* ``xdot, out = pump.derivatives(x, u)`` with ``x``, ``u`` numpy arrays, lists or CasADi
  vectors (``u`` may also be a dict by input name); ``out`` is a dict of named SI outputs
  (``pump.output_names``), among them ``q_out`` (m³/s delivered INTO the outlet node),
  ``q_ls`` (m³/s drawn FROM the LS line), ``q_t`` (to tank), ``torque`` (N m),
  ``displacement`` (m³/rad), the internal pressures and positions, and the power terms
  ``P_shaft``, ``P_ports`` and ``P_loss_*`` / ``P_store_*`` for an energy balance.
* ``pump.casadi_function()`` -> ``ca.Function('mvp60', [x, u], [xdot, y])`` (SX), ``y``
  stacked in ``output_names`` order.

**The outlet volume (eq. 2.8) belongs to the circuit**: ``p_s`` is an input, and the
circuit integrates ``dp_s/dt = beta(p_s) / V (q_out - q_load)`` over its own node, adding
``params.outlet_volume`` (the pump's internal delivery volume) to its hose volume.
:func:`outlet_pressure_rate` is that equation. Likewise the LS line node is the circuit's:
subtract ``q_ls`` from it.

Energy balance (all W): ``P_shaft = P_ports + P_loss_total + P_store_fluid
+ P_store_swash + d(mechanical_energy(x))/dt`` where ``P_ports`` is the net hydraulic power
the pump delivers to its ports (outlet, LS, tank, external) and ``P_store_fluid`` the
compression power of the internal chambers. Flow forces do work on the spools that the
orifice losses already contain; it is booked in ``P_loss_total`` with a minus sign.

Swash plate grey box (§2.5.2)
-----------------------------
Forces are written as pressures on the control piston (area ``A_cp``, lever ``r``):

* on the 21 deg stop the pumping pistons and the return spring hold the plate with the
  breakaway pressure ``B(p_s, n) = K(p_s, n) p_s + C(n)``: a map of Table 7.6 (the
  control pressure that starts to destroke the pump, measured at 500/1000/1500 r/min) with
  the p_s = 0 value taken from the table's linear fits (eq. 2.15 at 1000 r/min);
* once displaced, the balance is eq. 2.16: ``H = 0.644 B + 4.63 bar`` (at 1000 r/min
  0.644 (0.3625 p_s + 6.02) + 4.63 = 0.233 p_s + 8.50 bar, eq. 2.16);
* between the two a smooth switch over ``breakaway_band`` (the thesis's "constant value
  ... used to switch between the two equations when the swash plate is displaced").

``J alpha'' = r A_cp (S - p_c) - c alpha' + T_stops`` with ``S = w B + (1 - w) H``. The
pressure-proportional part of S is a "barrel force piston" (Fig. 2.21, element 11) fed by
the system pressure: when the plate moves it displaces ``q_barrel`` into the outlet, which
keeps the energy balance exact. The balance being neutral in alpha (the same H at every
intermediate angle, §7.2), the angle is set by the flow-compensator loop, as in the pump.

Displacement (eq. 2.7): piston stroke ∝ tan(alpha), ``D = D_max tan(alpha)/tan(alpha_max)``.

Steady regulation (issue #3)
----------------------------
:func:`regulated_point` solves the same equations with every rate zero (stand-by with
the LS vented, or regulation at an LS pressure); :func:`standby_floor` is the lowest
outlet pressure at which the control piston, fed from the outlet only, can hold the
plate (p_c = H(p_s, n) <= p_s). At stand-by the FC must open further than at load
(H/p_s is ~0.82 at 18 bar, ~0.3 at 118 bar), so stand-by > margin at load > crack margin.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from twin.fluid import Oil
from twin.hydraulics import components as c
from twin.hydraulics import mathops as m
from twin.hydraulics import ranges as r
from twin.hydraulics.compensators import (
    FlowCompensator,
    PressureCompensator,
    internal_chamber_rate,
)
from twin.params import ParamSet, Spec, load_params
from twin.resources import data_path

_L = "length"
_FC_SCHEMA = {
    "fc.spool_diameter": Spec(_L, **r.PART),
    "fc.mass": Spec("mass", **r.SPOOL_MASS),
    "fc.viscous_friction": Spec("damping", **r.SPOOL_DAMPING),
    "fc.stroke": Spec(_L, **r.PART),
    "fc.meter_hole_diameter": Spec(_L, **r.PART),
    "fc.meter_underlap": Spec(_L, **r.SPOOL_POSITION),
    "fc.drain_hole_diameter": Spec(_L, **r.PART),
    "fc.drain_underlap": Spec(_L, **r.SPOOL_POSITION),
    "fc.spring_inner_rate": Spec("stiffness", **r.SPRING_RATE),
    "fc.spring_inner_engage": Spec(_L, **r.SPOOL_POSITION),
    "fc.spring_outer_rate": Spec("stiffness", **r.SPRING_RATE),
    "fc.spring_outer_engage": Spec(_L, **r.SPOOL_POSITION),
    "fc.preload_shift": Spec(_L, **r.SPOOL_POSITION),
    "fc.ls_orifice_diameter": Spec(_L, **r.PART),
    "fc.ls_chamber_volume": Spec("volume", **r.CHAMBER),
    "fc.intermediate_volume": Spec("volume", **r.CHAMBER),
    "fc.leak_clearance": Spec(_L, positive=True, max=1e-3,
                              why="a spool's radial clearance, um (1 mm seals nothing)"),
    "fc.leak_length_meter": Spec(_L, **r.PART),
    "fc.leak_length_ls": Spec(_L, **r.PART),
    "fc.cd_max": Spec("1", **r.CD),
    "fc.lambda_crit": Spec("1", positive=True, max=1e5,
                           why="flow number where an orifice turns turbulent, 10-1e4"),
    "fc.jet_angle": Spec("angle", **r.JET_ANGLE),
    "fc.stop_stiffness": Spec("stiffness", **r.STOP_STIFFNESS),
    "fc.stop_damping": Spec("damping", **r.SPOOL_DAMPING),
}
_PC_SCHEMA = {
    "pc.mass": Spec("mass", **r.SPOOL_MASS),
    "pc.stroke": Spec(_L, **r.PART),
    "pc.setting": Spec("pressure", **r.PRESSURE),
    "pc.spring_force_at_setting": Spec("force", **r.SPRING_FORCE),
    "pc.spring_wire_diameter": Spec(_L, **r.PART),
    "pc.spring_coil_diameter": Spec(_L, **r.PART),
    "pc.spring_active_coils": Spec("1", **r.COILS),
    "pc.spring_shear_modulus": Spec("pressure", **r.SHEAR_MODULUS),
    "pc.meter_hole_diameter": Spec(_L, **r.PART),
    "pc.meter_underlap": Spec(_L, **r.SPOOL_POSITION),
    "pc.drain_hole_diameter": Spec(_L, **r.PART),
    "pc.drain_underlap": Spec(_L, **r.SPOOL_POSITION),
    "pc.sense_orifice_diameter": Spec(_L, **r.PART),
    "pc.sense_volume": Spec("volume", **r.CHAMBER),
    "pc.viscous_friction": Spec("damping", **r.SPOOL_DAMPING),
    "pc.stop_stiffness": Spec("stiffness", **r.STOP_STIFFNESS),
    "pc.stop_damping": Spec("damping", **r.SPOOL_DAMPING),
}
_BREAKAWAY = ("rpm_500", "rpm_1000", "rpm_1500")
_SWASH_DAMPING = dict(max=1e4, why="viscous torque on the swash pivot (5 N m s/rad here)")
_SWASH_PRESSURE_OFFSET = dict(min=-1e7, max=1e7,
                              why="an offset of the swash balance, bar of control pressure")
_SWASH_SCHEMA = {
    "pump.displacement": Spec("displacement", positive=True, max=1000e-6 / (2 * np.pi),
                              why="axial piston pumps stop near 500 cm3/r"),
    "pump.swash_max": Spec("angle", positive=True, max=np.radians(30.0),
                           why="swash plates tilt up to about 21 deg, 30 at most"),
    "pump.outlet_volume": Spec("volume", **r.CHAMBER),
    # 3 mm leaks ~64 l/min at 250 bar, half the pump's flow at 1500 r/min (0.7 mm: ~3.5);
    # a wider orifice is no longer a pump's internal leakage (also the bound of a fit)
    "pump.leak_diameter": Spec(_L, min=0.0, max=3e-3,
                               why="a wider orifice is no longer internal leakage"),
    "pump.cavity_pressure": Spec("pressure", positive=True, max=101325.0,
                                 why="an ABSOLUTE pressure of a cavity, below atmospheric"),
    "control.piston_diameter": Spec(_L, **r.PART),
    "control.lever_arm": Spec(_L, positive=True, max=1.0,
                              why="a lever inside a pump housing, well under 1 m"),
    "control.dead_volume": Spec("volume", **r.CHAMBER),
    "swash.inertia": Spec("inertia", positive=True, max=1.0,
                          why="swash plate and yoke of a pump (0.005 kg m2 here)"),
    "swash.damping": Spec("rot_damping", positive=True, **_SWASH_DAMPING),
    "swash.stop_stiffness": Spec("torque_per_rad", positive=True, max=1e9,
                                 why="an end stop; a stiffer stop only slows the integrator"),
    "swash.stop_damping": Spec("rot_damping", min=0.0, **_SWASH_DAMPING),
    "swash.breakaway_band": Spec("angle", positive=True, max=np.radians(10.0),
                                 why="a part of the 21 deg swash range"),
    "swash.hold_factor": Spec("1", positive=True, max=1.0,
                              why="a correction factor of eq. 2.16, at most 1"),
    "swash.hold_offset": Spec("pressure", **_SWASH_PRESSURE_OFFSET),
    "swash.breakaway_speeds": Spec("angular_speed", kind="list", positive=True,
                                   max=20000 * np.pi / 30,
                                   why="shaft speeds (pumps run below 4000 r/min)"),
    "swash.breakaway_intercepts": Spec("pressure", kind="list", **_SWASH_PRESSURE_OFFSET),
    **{f"swash.breakaway.{k}": Spec("pressure", kind="table", x_dim="pressure",
                                    monotone="increasing", **r.PRESSURE, x_min=0.0,
                                    x_max=r.PRESSURE["max"], x_why=r.PRESSURE["why"])
       for k in _BREAKAWAY},
}
#: every key of a pump parameter file (``twin/data/mvp60.toml``)
PUMP_SCHEMA: dict[str, Spec] = {**_SWASH_SCHEMA, **_FC_SCHEMA, **_PC_SCHEMA}


def _interp_speed(n, speeds: np.ndarray, values: list):
    """Piecewise-linear interpolation over shaft speed, clamped (numpy or CasADi)."""
    out = values[0]
    for i in range(len(speeds) - 1):
        t = m.fmin(m.fmax((n - speeds[i]) / (speeds[i + 1] - speeds[i]), 0.0), 1.0)
        out = out + (values[i + 1] - values[i]) * t
    return out


@dataclass(frozen=True)
class SwashPlate:
    """Swash plate, control piston and the black-box balance (SI)."""

    d_max: float  # m³/rad at alpha_max
    alpha_max: float
    a_cp: float
    arm: float
    dead_volume: float
    inertia: float
    damping: float
    stop_k: float
    stop_c: float
    band: float
    hold_factor: float
    hold_offset: float
    speeds: tuple[float, ...]
    intercepts: tuple[float, ...]
    gain_nodes: tuple[tuple[float, ...], ...]  # p_s nodes per speed (Pa)
    gains: tuple[tuple[float, ...], ...]  # K = (B - C)/p_s at the nodes (1)
    eps_alpha: float = 1e-5

    @classmethod
    def from_params(cls, ps: ParamSet) -> SwashPlate:
        speeds = np.asarray(ps["swash.breakaway_speeds"], dtype=float)
        icpt = np.asarray(ps["swash.breakaway_intercepts"], dtype=float)
        nodes, gains = [], []
        for key, c0 in zip(_BREAKAWAY, icpt, strict=True):
            p, b = ps.table(f"swash.breakaway.{key}")
            k = (b - c0) / p
            nodes.append(tuple(np.r_[0.0, p]))
            gains.append(tuple(np.r_[k[0], k]))
        d_cp = ps["control.piston_diameter"]
        return cls(
            d_max=ps["pump.displacement"], alpha_max=ps["pump.swash_max"],
            a_cp=c.orifice_area_circle(d_cp), arm=ps["control.lever_arm"],
            dead_volume=ps["control.dead_volume"], inertia=ps["swash.inertia"],
            damping=ps["swash.damping"], stop_k=ps["swash.stop_stiffness"],
            stop_c=ps["swash.stop_damping"], band=ps["swash.breakaway_band"],
            hold_factor=ps["swash.hold_factor"], hold_offset=ps["swash.hold_offset"],
            speeds=tuple(speeds), intercepts=tuple(icpt), gain_nodes=tuple(nodes),
            gains=tuple(gains))

    # -- black box ----------------------------------------------------------------------
    def barrel_gain(self, p_s, speed):
        """K(p_s, n) (1): pressure-proportional part of the breakaway balance."""
        per_speed = [m.interp1(p_s, np.asarray(x), np.asarray(k))
                     for x, k in zip(self.gain_nodes, self.gains, strict=True)]
        return _interp_speed(speed, np.asarray(self.speeds), per_speed)

    def breakaway_offset(self, speed):
        return _interp_speed(speed, np.asarray(self.speeds), list(self.intercepts))

    def breakaway_pressure(self, p_s, speed):
        """Control pressure (Pa) that starts to destroke from 21 deg (eq. 2.15 / Table 7.6)."""
        return self.barrel_gain(p_s, speed) * p_s + self.breakaway_offset(speed)

    def hold_pressure(self, p_s, speed):
        """Control pressure (Pa) balancing the plate at intermediate angles (eq. 2.16)."""
        return self.hold_factor * self.breakaway_pressure(p_s, speed) + self.hold_offset

    def on_stop_weight(self, alpha):
        """1 on the full-stroke stop, 0 once displaced by more than ``band`` (smooth)."""
        return 0.5 * (1.0 + m.tanh((alpha - (self.alpha_max - 0.5 * self.band))
                                   / (self.band / 6.0)))

    # -- kinematics ---------------------------------------------------------------------
    def displacement(self, alpha):
        """Displacement (m³/rad), eq. 2.7: ∝ tan(alpha)."""
        return self.d_max * m.tan(alpha) / np.tan(self.alpha_max)

    def piston_travel(self, alpha):
        """Control-piston travel from full stroke (m): r (alpha_max - alpha)."""
        return self.arm * (self.alpha_max - alpha)

    def control_volume(self, alpha):
        return self.dead_volume + self.a_cp * self.piston_travel(alpha)

    def mechanical_energy(self, alpha, omega):
        return (0.5 * self.inertia * omega * omega
                + c.end_stop_energy(alpha, 0.0, self.alpha_max, self.stop_k, self.eps_alpha))

    def evaluate(self, alpha, omega, p_c, p_s, speed) -> dict:
        w = self.on_stop_weight(alpha)
        g = w + self.hold_factor * (1.0 - w)
        k = self.barrel_gain(p_s, speed)
        e = g * self.breakaway_offset(speed) + (1.0 - w) * self.hold_offset
        s_bal = g * k * p_s + e  # pressure the plate opposes to the control piston
        t_stop = c.end_stop_force(alpha, 0.0, self.alpha_max, self.stop_k, self.stop_c,
                                  self.eps_alpha, omega)
        torque = self.arm * self.a_cp * (s_bal - p_c) - self.damping * omega + t_stop
        y_dot = -self.arm * omega
        return {
            "domega": torque / self.inertia,
            "balance_pressure": s_bal,
            "q_barrel": self.a_cp * g * k * y_dot,
            "dvol_c": self.a_cp * y_dot,
            "P_loss_mech": self.damping * omega * omega + c.end_stop_damping_power(
                alpha, 0.0, self.alpha_max, self.stop_c, self.eps_alpha, omega),
            "P_store_swash": self.a_cp * e * y_dot,
        }


@dataclass(frozen=True)
class PumpParams:
    """The fixed model description of an MVP 60 (SI), from a parameter file."""

    source: ParamSet
    fc: FlowCompensator
    pc: PressureCompensator
    swash: SwashPlate
    leak_area: float
    outlet_volume: float
    cd_max: float
    cavity_pressure: float  # Pa ABSOLUTE: cavity floor of the internal chambers

    @classmethod
    def from_paramset(cls, ps: ParamSet) -> PumpParams:
        return cls(source=ps, fc=FlowCompensator.from_params(ps),
                   pc=PressureCompensator.from_params(ps), swash=SwashPlate.from_params(ps),
                   leak_area=c.orifice_area_circle(ps["pump.leak_diameter"]),
                   outlet_volume=ps["pump.outlet_volume"], cd_max=ps["fc.cd_max"],
                   cavity_pressure=ps["pump.cavity_pressure"])

    def replace(self, **overrides: Any) -> PumpParams:
        """A copy with SI values replaced, e.g. ``replace(fc__preload_shift=0.0)``."""
        return PumpParams.from_paramset(self.source.replace(**overrides))


def load_pump(path: str | Path | None = None,
              values: Mapping[str, tuple[Any, str]] | None = None) -> PumpParams:
    """Pump parameters (default ``twin/data/mvp60.toml``); TwinInputError if the file is bad.
    ``values``: key -> (SI value, source) replacing the file's (``params.parse_overrides``)."""
    ps = load_params(path or data_path("mvp60.toml"), PUMP_SCHEMA, name="mvp60")
    return PumpParams.from_paramset(ps.with_values(values))


def outlet_pressure_rate(q_out, q_load, p_s, volume, oil: Oil, dvolume_dt=0.0):
    """Eq. 2.8: dp_s/dt = beta(p_s) / V (q_pump - q_load) for the outlet node (circuit's)."""
    return c.chamber_pressure_rate(q_out - q_load, volume, dvolume_dt, p_s, oil)


REGULATORS = ("fc+pc", "fc", "none")


class MVP60:
    """The pump model; see the module docstring for the interface."""

    state_names = ("x_fc", "v_fc", "x_pc", "v_pc", "p_pcs", "p_lsc", "p_i", "p_c", "alpha",
                   "omega_sw")
    state_units = ("m", "m/s", "m", "m/s", "Pa", "Pa", "Pa", "Pa", "rad", "rad/s")
    state_scale = (1e-3, 1e-2, 1e-3, 1e-2, 1e6, 1e6, 1e6, 1e6, 0.1, 1.0)
    input_names = ("p_s", "p_ls", "speed", "p_t", "q_c_ext")
    output_names = (
        "q_out", "q_ls", "q_t", "q_ideal", "q_leak", "q_barrel", "q_fc_meter", "q_pc_meter",
        "torque", "displacement", "swash_fraction", "dp_fc", "p_balance",
        "P_shaft", "P_ports", "P_hyd_out", "P_loss_leak", "P_loss_fc", "P_loss_pc",
        "P_loss_mech", "P_jet_work", "P_loss_total", "P_store_fluid", "P_store_swash",
    )
    output_units = (
        "m3/s", "m3/s", "m3/s", "m3/s", "m3/s", "m3/s", "m3/s", "m3/s",
        "N*m", "m3/rad", "1", "Pa", "Pa",
        "W", "W", "W", "W", "W", "W", "W", "W", "W", "W", "W",
    )

    def __init__(self, params: PumpParams, oil: Oil, regulator: str = "fc+pc") -> None:
        """``regulator``: ``"fc+pc"`` the pump as built; ``"fc"`` without the pressure cut-off
        (PC spool held at rest); ``"none"`` both compensators removed (the manifold block
        of the third test configuration, §6.4.1): the control chamber is fed by
        ``q_c_ext`` only."""
        if regulator not in REGULATORS:
            raise ValueError(f"regulator must be one of {REGULATORS}")
        self.params = params
        self.oil = oil
        self.regulator = regulator
        # the internal chambers' cavity floor in the model's gauge pressure
        self.p_cavity = params.cavity_pressure - oil.p_atm
        self._fn: ca.Function | None = None

    # -- helpers ------------------------------------------------------------------------
    @property
    def nx(self) -> int:
        return len(self.state_names)

    def index(self, name: str) -> int:
        return self.state_names.index(name)

    def x0(self, alpha: float | None = None) -> np.ndarray:
        """At rest: spools on their stops, chambers at 0 bar, swash at ``alpha`` (full)."""
        x = np.zeros(self.nx)
        x[self.index("alpha")] = self.params.swash.alpha_max if alpha is None else alpha
        return x

    def _inputs(self, u) -> list:
        """Inputs as a list; p_t and q_c_ext default to 0 when omitted."""
        defaults = {"p_t": 0.0, "q_c_ext": 0.0}
        if isinstance(u, dict):
            return [u[k] if k in u else defaults[k] for k in self.input_names]
        n = u.numel() if isinstance(u, (ca.SX, ca.MX, ca.DM)) else len(u)
        return [u[i] if i < n else defaults[k] for i, k in enumerate(self.input_names)]

    def mechanical_energy(self, x):
        """Kinetic + elastic energy (J) of spools and swash plate in state ``x``."""
        p = self.params
        return (p.fc.mechanical_energy(x[0], x[1]) + p.pc.mechanical_energy(x[2], x[3])
                + p.swash.mechanical_energy(x[8], x[9]))

    # -- the model ----------------------------------------------------------------------
    def derivatives(self, x, u):
        """State derivative and named outputs (see module docstring)."""
        p, oil = self.params, self.oil
        x_fc, v_fc, x_pc, v_pc, p_pcs, p_lsc, p_i, p_c, alpha, omega = (x[i] for i in range(10))
        p_s, p_ls, speed, p_t, q_c_ext = self._inputs(u)
        zero = 0.0 * p_s

        p_cav = self.p_cavity
        fc = p.fc.evaluate(x_fc, v_fc, p_s, p_ls, p_lsc, p_i, p_t, oil, p_cav)
        pc = p.pc.evaluate(x_pc, v_pc, p_s, p_pcs, p_i, p_c, p_t, oil, p_cav)
        if self.regulator == "none":
            fc = {k: zero for k in fc}
            pc = {k: zero for k in pc}
        elif self.regulator == "fc":
            pc = {**pc, "a": zero, "dp_pcs": zero, "q_p": pc["q_meter"], "P_jet_work": zero,
                  "P_loss_mech": zero, "P_store_compression": zero,
                  "P_loss_orifices": pc["P_loss_orifices"] - pc["P_loss_s1"]}
        sw = p.swash.evaluate(alpha, omega, p_c, p_s, speed)

        disp = p.swash.displacement(alpha)
        q_ideal = disp * speed
        q_leak = c.orifice_flow(p.leak_area, p_s - p_t, oil, p.cd_max)
        q_out = q_ideal - q_leak - fc["q_p"] - pc["q_p"] + sw["q_barrel"]
        q_i_net = fc["q_i"] - pc["q_i"]
        q_c_net = pc["q_c"] + q_c_ext
        q_t = q_leak + fc["q_t"] + pc["q_t"]
        q_ls = fc["q_ls"]

        dp_i = internal_chamber_rate(q_i_net, p.fc.intermediate_volume, 0.0, p_i, oil, p_cav)
        dp_c = internal_chamber_rate(q_c_net, p.swash.control_volume(alpha), sw["dvol_c"],
                                     p_c, oil, p_cav)
        dx = [v_fc, fc["a"], v_pc, pc["a"], pc["dp_pcs"], fc["dp_lsc"], dp_i, dp_c, omega,
              sw["domega"]]
        if self.regulator != "fc+pc":
            dx[2] = dx[3] = dx[4] = zero
        if self.regulator == "none":
            dx[0] = dx[1] = dx[5] = dx[6] = zero

        torque = disp * (p_s - p_t)
        p_ports = (p_s * q_out - p_ls * q_ls + p_t * q_t - p_c * q_c_ext - p_t * q_ideal)
        loss_fc = fc["P_loss_orifices"] + fc["P_loss_leakage"]
        loss_pc = pc["P_loss_orifices"]
        loss_leak = q_leak * (p_s - p_t)
        loss_mech = fc["P_loss_mech"] + pc["P_loss_mech"] + sw["P_loss_mech"]
        jet = fc["P_jet_work"] + pc["P_jet_work"]
        store_fluid = (fc["P_store_compression"] + pc["P_store_compression"]
                       + c.compression_power(q_i_net, 0.0, p_i)
                       + c.compression_power(q_c_net, sw["dvol_c"], p_c))
        out = {
            "q_out": q_out, "q_ls": q_ls, "q_t": q_t, "q_ideal": q_ideal, "q_leak": q_leak,
            "q_barrel": sw["q_barrel"], "q_fc_meter": fc["q_meter"],
            "q_pc_meter": pc["q_meter"], "torque": torque, "displacement": disp,
            "swash_fraction": alpha / p.swash.alpha_max, "dp_fc": p_s - p_lsc,
            "p_balance": sw["balance_pressure"],
            "P_shaft": torque * speed, "P_ports": p_ports, "P_hyd_out": p_s * q_out,
            "P_loss_leak": loss_leak, "P_loss_fc": loss_fc, "P_loss_pc": loss_pc,
            "P_loss_mech": loss_mech, "P_jet_work": jet,
            "P_loss_total": loss_leak + loss_fc + loss_pc + loss_mech - jet,
            "P_store_fluid": store_fluid, "P_store_swash": sw["P_store_swash"],
        }
        if m.is_symbolic(*dx, *out.values()):
            return ca.vertcat(*dx), out
        return np.array([np.asarray(v, dtype=float) for v in dx]), out

    def casadi_function(self) -> ca.Function:
        """``ca.Function('mvp60', [x, u], [xdot, y])`` with y in ``output_names`` order."""
        if self._fn is None:
            x = ca.SX.sym("x", self.nx)
            u = ca.SX.sym("u", len(self.input_names))
            dx, out = self.derivatives(x, u)
            y = ca.vertcat(*[out[k] for k in self.output_names])
            self._fn = ca.Function("mvp60", [x, u], [dx, y], ["x", "u"], ["xdot", "y"])
        return self._fn


def pump_rhs(x_pump, p_s, p_ls, speed_rad_s, params: PumpParams, oil: Oil):
    """Functional form: ``(dx_pump, q_out)`` of :class:`MVP60` (full regulator, p_t = 0)."""
    dx, out = MVP60(params, oil).derivatives(x_pump, [p_s, p_ls, speed_rad_s, 0.0, 0.0])
    return dx, out["q_out"]


# ---------------------------------------------------------------------------------------
# steady regulation: the model's own equations with every rate set to zero
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RegulatedPoint:
    """Steady state of the regulating pump (SI; pressures gauge, Pa)."""

    p_s: float  # outlet pressure
    p_ls: float  # pressure at the LS port
    p_lsc: float  # FC spring chamber behind S2
    x_fc: float  # FC spool travel (m)
    p_c: float  # control-piston pressure (= p_i: no flow into the chamber at rest)
    alpha: float  # swash angle delivering the pump's own consumption, no load flow (rad)
    q_consumed: float  # leakage orifice 13 + FC metering/leak flow to the case (m³/s)
    on_floor: bool  # True: the FC is set below the floor; p_s = the stand-by floor, the
    #                 spool past its drain edge, p_c = p_s

    @property
    def dp_fc(self) -> float:
        """P - LS across the flow compensator (Pa), as the ``dp_fc`` output."""
        return self.p_s - self.p_lsc


def standby_floor(swash: SwashPlate, speed: float) -> float:
    """Lowest outlet pressure (Pa) at which the control piston can hold the plate off its
    stops: the smallest p_s with H(p_s, n) <= p_s (eq. 2.16 on the Table 7.6 map).

    Why it is a floor: the control chamber is fed only from the outlet, through the FC
    metering edge (and drained through its drain edge), so p_c <= p_s; the plate holds an
    intermediate angle only at p_c = H(p_s, n). With H = g K p_s + e (g K < 1, e > 0) the
    floor is e / (1 - g K) on the map segment that contains it. It depends on the swash
    map alone, not on the FC setting, the leakage or the control-piston size.
    """
    def excess(p_s: float) -> float:
        return float(swash.hold_pressure(p_s, speed)) - p_s

    hi = 1e5
    while excess(hi) > 0.0:  # H has slope < 1: the crossing is a few tens of bar up
        hi *= 2.0
    return _root(excess, 0.0, hi)


def _root(f, lo: float, hi: float) -> float:
    from scipy.optimize import brentq  # local: the dynamic model never needs SciPy

    return float(brentq(f, lo, hi, xtol=1e-9 * max(abs(hi), 1e-9), rtol=1e-12))


def _ls_chamber_pressure(fc: FlowCompensator, p_ls: float, p_t: float, oil: Oil) -> float:
    """p_lsc at rest: the flow in through S2 equals the annular leak of the LS land."""
    if p_ls <= p_t:
        return p_ls

    def net(p_lsc: float) -> float:
        r = fc.evaluate(0.0, 0.0, 0.0, p_ls, p_lsc, 0.0, p_t, oil)
        return float(r["q_ls"] - (r["q_t"] - r["q_drain"]))

    return _root(net, p_t, p_ls)


def _travel_past_drain(fc_eval, fc: FlowCompensator, p_s: float) -> float:
    """Spool travel (m) on the floor: drain edge closed (p_i = p_s), springs + flow force
    balance the pressure beyond it, or the spool rests on its stroke stop."""
    def force(x: float) -> float:
        return float(fc_eval(x, p_s)["a"])

    x_lo = fc.drain_underlap
    return fc.stroke if force(fc.stroke) > 0.0 else _root(force, x_lo, fc.stroke)


def regulated_point(params: PumpParams, oil: Oil, speed: float, p_ls: float = 0.0,
                    p_t: float = 0.0) -> RegulatedPoint:
    """Steady regulation at LS pressure ``p_ls`` (Pa; stand-by: 0, all spools centred and
    the LS line vented) and shaft speed ``speed`` (rad/s), from the equations of
    :class:`MVP60` with every rate zero:

    1. swash plate off its stops: p_c = H(p_s, n) (eq. 2.16), whatever the angle;
    2. PC at rest (p_s far below its 250 bar setting), no flow into the control chamber:
       p_c = p_i;
    3. Ch (I) (eq. 2.9 at rest): metering edge 8 + land leakage in = drain edge 9 out,
       which fixes the spool travel x for a given p_s;
    4. FC spool (eq. 2.12 at rest): A (p_s - p_lsc) = springs + flow forces (eq. 2.13),
       which fixes p_s.

    The angle then follows from q_ideal = leakage orifice 13 + FC consumption (eq. 2.7).
    Nothing here depends on the leak orifice, the control-piston area or the lever arm:
    they set the angle and the dynamics, not the pressures.
    """
    fc, sw = params.fc, params.swash
    if not speed > 0.0:
        raise ValueError(f"shaft speed must be > 0 rad/s, got {speed}")
    cut_off = params.source["pc.setting"]
    if not 0.0 <= p_ls < cut_off:
        raise ValueError(f"LS pressure must be in [0, {cut_off:g}) Pa (below the cut-off "
                         f"setting, which this equilibrium assumes at rest), got {p_ls}")
    p_lsc = _ls_chamber_pressure(fc, p_ls, p_t, oil)

    def fc_eval(x: float, p_s: float) -> dict:
        return fc.evaluate(x, 0.0, p_s, p_ls, p_lsc, float(sw.hold_pressure(p_s, speed)),
                           p_t, oil)

    def travel(p_s: float) -> float:
        return _root(lambda x: float(fc_eval(x, p_s)["q_i"]), 0.0, fc.stroke)

    floor = standby_floor(sw, speed)
    lo = max(floor, p_lsc) * (1.0 + 1e-7) + 1.0
    def force(p_s: float) -> float:
        return float(fc_eval(travel(p_s), p_s)["a"])

    on_floor = force(lo) > 0.0  # even at the floor the spool is pushed past its drain edge
    p_s = floor if on_floor else _root(force, lo, lo + 100e5)
    x = _travel_past_drain(fc_eval, fc, p_s) if on_floor else travel(p_s)
    p_c = float(sw.hold_pressure(p_s, speed))
    r = fc_eval(x, p_s)
    q_leak = float(c.orifice_flow(params.leak_area, p_s - p_t, oil, params.cd_max))
    q_used = q_leak + float(r["q_p"])
    disp = q_used / speed
    alpha = float(np.arctan(disp / sw.d_max * np.tan(sw.alpha_max)))
    return RegulatedPoint(p_s=p_s, p_ls=p_ls, p_lsc=p_lsc, x_fc=x, p_c=p_c, alpha=alpha,
                          q_consumed=q_used, on_floor=on_floor)
