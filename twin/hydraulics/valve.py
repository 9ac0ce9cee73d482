"""Walvoil DPX 100 load-sensing flow-sharing valve: working sections and the inlet section.

One working section (thesis §3.3-3.5, Fig. 3.26) is modelled as

* **main spool** (Table 3.2), driven by the signed pilot pressure on the 14 mm pilot pistons
  against the centring spring. Its rate follows from the coil-spring formula
  ``k = G d^4 / (8 D^3 n)`` with the Table 3.2 coil (5 active coils, D = 16 mm mean,
  d = 2.91 mm wire) and spring steel G = 79 GPa: k = 34.6 N/mm, so the 6.6 mm stroke is
  reached at 14.8 bar of pilot pressure (if "16 mm" were the outer diameter the rate would be
  63 N/mm and full stroke 27 bar; the table's wording "spring diameter" is read as the mean).
  State: spool position. The spool's 121 g on 34.6 N/mm is an 85 Hz mode that no thesis
  figure resolves, so the spool is massless with the viscous damping ``c = 2 zeta sqrt(k m)``
  of a zeta = 0.7 oscillator: ``c dx/dt = p_pilot A_pilot - k x - F_flow + F_stop``
  (a 2.6 ms lag). Flow forces of the meter-in and meter-out edges follow eq. 2.13.
* **meter-in** area (central orifice, Fig. 3.17), **meter-out** areas (Fig. 3.18) and the
  **bridge-to-port** annulus (Table 3.2 element 4: 14 mm bore, 1.4 mm overlap, capped at the
  14/8 annulus), each through eq. 2.10 (``components.orifice_flow``).
* **chambers**: intermediate chamber I (between meter-in and compensator, 9 cm3) and bridge B
  (17 cm3), pressure states by eq. 2.9; the inlet gallery (15 cm3 per section) joins the pump
  outlet node.
* **post-compensator** (Table 3.3, Fig. 3.23). State: compensator position x_c (0 closed on
  its plug, 3.85 mm fully open). Its opening chamber is fed from I through the 0.5 mm
  sensing orifice (element 14); the LS pressure acts on the same 14 mm diameter from the
  other side through the 1 mm orifice 24. The compensator's 36 g would give a mode far above
  what Figs. 7.31-7.32 resolve, so it is massless and its speed is set by the oil those two
  orifices (in series) let through: ``A_c dx_c/dt = Q(p_I - p_LS - F/A_c)`` with ``F`` the
  piston-check push, the stop forces and nothing else. This is the physical damping of the
  real part and one well-damped state instead of a stiff mass-spring pair.
* **piston check** (elements 18-20, §3.3.4): quasi-static. Bridge pressure in its spring
  chamber against LS pressure on its rod end; when the bridge wins, it pushes the compensator
  closed with ``A_p (p_B - p_LS) - F_spring20`` (an 18 g piston with millimetres of travel
  follows within milliseconds). With equal 14 mm diameters the group closes as soon as the
  bridge pressure exceeds the intermediate pressure, so a port pressure above the inlet
  (the 250 bar peak of §6.5.1) cannot flow back to the pump once the group is seated.
  While it seats, the reverse flow through the notches and the oil leaving the opening
  chamber through the sensing orifices share the same ``p_B - p_I``, so the volume let
  back is fixed by geometry, ``(A_c / a_o) * integral a_c dx`` (:func:`check_seating_volume`,
  ~49 cm3 from full stroke; measured 45 cm3 in ``dpx-single --test peak`` for 230-300 bar
  peaks), not by the 0.59 cm3 the group sweeps.
* **LS ball-valve test** (§6.5.1 test 3): with the LS line blocked the LS pressure rises to
  the intermediate pressure, the piston check goes home, and the compensator's opening
  force ``A_c (p_I - p_LS)`` falls to zero: it stays where it was (full stroke), where the
  thesis says it closes. No Table 3.3 element closes it. The steady flow force of eq. 2.13
  on the notches (69 deg, as for the main spool) would (measured over the closed window:
  3.83 -> 1.19 mm, port flow 37.1 -> 3.8 l/min, LS 203 bar), but it also closes a dominant section
  whose LS drain is small: on the 0.38 mm machine drain the sphere's drop (0.13 % of p_LS,
  ~2 N on the compensator at 100 bar) is below the ~4 N flow force of the open notches and
  the pump latches at its cut-off (margin 0.4 bar); with the 0.75 mm bench bleed the
  dominant section still throttles (load independence 19 % instead of < 5 %). The real
  valve's notches are presumably flow-force compensated; without their geometry the flow
  force is left out (test_ls_ball_valve_closes_the_compensator is a strict xfail);
  ``ValveParams.comp_jet_angle`` switches it on for what-if studies, and
  test_notch_flow_force_would_close_the_compensator reproduces the figures above.
* **LS selector sphere** (element 16, 2 mm restriction): quasi-static check from I to the LS
  gallery; the highest intermediate pressure reaches the pump (the 1.15 g sphere moves in
  well under a millisecond).
* **leakage** spool A/B -> T from the data sheet (Table 3.1, 9 cm3/min at 100 bar, laminar);
  the same coefficient is used for I and B to tank (assumed).
* **inlet section**: main relief (300 bar) on the pump outlet; **port reliefs** (320 bar,
  assumed) with make-up checks on every working port; the LS line volume with its 0.75 mm
  bleed to tank (§6.5.2).

Flow sharing (§3.3.3): every dependent compensator throttles until its intermediate pressure
equals the LS pressure, so every meter-in edge sees the same ``p_pump - p_LS``; when the pump
saturates that difference falls for all sections alike and all flows fall in proportion.
The LS signal flow (what the LS line drains to tank) passes the dominant section's meter-in
and its selector sphere; the sphere's drop ``(A_drain / A_sphere)^2 p_LS`` is lost from that
section's metering drop. With the 0.75 mm bench bleed of §6.5.2 that is 2 % of the LS
pressure (3 bar at 150 bar, as large as a saturated margin); with the machine's LS drain
(``circuit.MACHINE_LS_DRAIN``, 0.38 mm) 0.13 %.

Port convention: positive pilot pressure moves the spool to +x and connects P -> A, B -> T.
All functions are written with :mod:`twin.hydraulics.mathops` and work on floats, numpy arrays
and CasADi SX (the circuit builds its state derivative from them). SI units throughout.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from twin.fluid import Oil
from twin.hydraulics import components as comp
from twin.hydraulics import mathops as m
from twin.hydraulics import ranges as r
from twin.hydraulics.geometry import AreaCurve, soft_ramp
from twin.params import ParamSet, Spec, load_params
from twin.resources import data_path

_AREA = dict(dim="area", kind="table", x_dim="length", monotone="nondecreasing", min=0.0,
             max=0.01, why="an opening at a spool edge (85 mm2 the largest here; 100 cm2)",
             x_min=r.SPOOL_POSITION["min"], x_max=r.SPOOL_POSITION["max"],
             x_why=r.SPOOL_POSITION["why"])
_L = "length"

VALVE_SCHEMA: dict[str, Spec] = {
    "main_spool.pilot_diameter": Spec(_L, **r.PART),
    "main_spool.mass": Spec("mass", **r.SPOOL_MASS),
    "main_spool.stroke": Spec(_L, **r.PART),
    "main_spool.spring_active_coils": Spec("1", **r.COILS),
    "main_spool.spring_mean_diameter": Spec(_L, **r.PART),
    "main_spool.spring_wire_diameter": Spec(_L, **r.PART),
    "main_spool.spring_shear_modulus": Spec("pressure", **r.SHEAR_MODULUS),
    "main_spool.spring_preload": Spec("force", **r.or_zero(r.SPRING_FORCE)),
    "main_spool.damping_ratio": Spec("1", positive=True, max=10.0,
                                     why="a damping ratio (0.7 here; above 1 overdamped)"),
    "main_spool.jet_angle": Spec("angle", **r.JET_ANGLE),
    "main_spool.cd_max": Spec("1", **r.CD),
    "main_spool.stop_stiffness": Spec("stiffness", **r.STOP_STIFFNESS),
    "meter_in.area": Spec(**_AREA),
    "meter_in.hydraulic_diameter": Spec(_L, **r.PART),
    "meter_out.area": Spec(**_AREA),
    "meter_out.hydraulic_diameter": Spec(_L, **r.PART),
    "bridge_port.bore_diameter": Spec(_L, **r.PART),
    "bridge_port.rod_diameter": Spec(_L, **r.PART),
    "bridge_port.overlap": Spec(_L, **r.or_zero(r.SPOOL_POSITION)),
    "compensator.area": Spec(**_AREA),
    "compensator.diameter": Spec(_L, **r.PART),
    "compensator.stroke": Spec(_L, **r.PART),
    "compensator.sensing_orifice": Spec(_L, **r.PART),
    "compensator.ls_chamber_orifice": Spec(_L, **r.PART),
    "compensator.hydraulic_diameter": Spec(_L, **r.PART),
    "compensator.stop_stiffness": Spec("stiffness", **r.STOP_STIFFNESS),
    "piston_check.diameter": Spec(_L, **r.PART),
    "piston_check.spring_rate": Spec("stiffness", **r.or_zero(r.SPRING_RATE)),
    "piston_check.spring_compression": Spec(_L, **r.or_zero(r.SPOOL_POSITION)),
    "ls_selector.sphere_orifice": Spec(_L, **r.PART),
    "ls_selector.dp_full_open": Spec("pressure", **r.PRESSURE),
    "chambers.intermediate": Spec("volume", **r.CHAMBER),
    "chambers.bridge": Spec("volume", **r.CHAMBER),
    "chambers.inlet": Spec("volume", **r.CHAMBER),
    "leakage.spool_flow": Spec("flow", **r.or_zero(r.FLOW)),
    "leakage.spool_dp": Spec("pressure", **r.PRESSURE),
    "relief.main_setting": Spec("pressure", **r.PRESSURE),
    "relief.main_override": Spec("pressure", **r.PRESSURE),
    "relief.main_full_flow": Spec("flow", **r.FLOW),
    "relief.port_setting": Spec("pressure", **r.PRESSURE),
    "relief.port_override": Spec("pressure", **r.PRESSURE),
    "relief.port_full_flow": Spec("flow", **r.FLOW),
    "relief.anticavitation_crack": Spec("pressure", **r.or_zero(r.PRESSURE)),
    "relief.anticavitation_override": Spec("pressure", **r.PRESSURE),
    "relief.anticavitation_full_flow": Spec("flow", **r.FLOW),
    "ls_line.bleed_diameter": Spec(_L, **r.PART),
    "ls_line.volume": Spec("volume", **r.CHAMBER),
    "numerics.area_rounding": Spec(_L, positive=True, max=1e-3,
                                   why="rounds an area curve's corners: a bit of a stroke"),
    "numerics.force_rounding": Spec("force", positive=True, max=1e3,
                                    why="rounds a spool force's corners (0.5 N here)"),
}

#: rounding of pressure kinks (reliefs, checks): 5 mbar; the exponential tail of soft_ramp
#: leaves a closed relief exactly closed
DP_ROUNDING = 5e2


def coil_spring_rate(shear_modulus: float, wire_d: float, mean_d: float, coils: float) -> float:
    """Rate (N/m) of a helical compression spring: ``k = G d^4 / (8 D^3 n)``."""
    return shear_modulus * wire_d**4 / (8.0 * mean_d**3 * coils)


def circle_area(d: float) -> float:
    return math.pi * d * d / 4.0


@dataclass(frozen=True)
class ValveParams:
    """Fixed description of one DPX 100 section plus the inlet section (SI units)."""

    pilot_area: float
    spool_stroke: float
    spring_rate: float
    spring_preload: float
    spool_damping: float
    jet_angle: float
    cd_max: float
    spool_stop_stiffness: float
    meter_in: AreaCurve
    meter_in_dh: float
    meter_out: AreaCurve
    meter_out_dh: float
    bridge_bore: float
    bridge_max_area: float
    bridge_overlap: float
    comp_curve: AreaCurve
    comp_area: float
    comp_stroke: float
    comp_orifice_area: float
    comp_orifice_dh: float
    comp_dh: float
    comp_stop_stiffness: float
    piston_area: float
    piston_spring_force: float
    sphere_area: float
    sphere_dp_full: float
    v_intermediate: float
    v_bridge: float
    v_inlet: float
    leak_coeff: float
    main_setting: float
    main_gain: float
    port_setting: float
    port_gain: float
    ac_crack: float
    ac_gain: float
    ls_bleed_area: float
    ls_bleed_dh: float
    ls_volume: float
    area_eps: float
    force_eps: float
    params: ParamSet = field(repr=False, compare=False)
    #: jet angle (rad) of a steady flow force on the compensator notches (eq. 2.13), or None
    #: (the default): the thesis gives no notch geometry, and the real notches are taken as
    #: flow-force compensated (module docstring, LS ball-valve test). For what-if studies.
    comp_jet_angle: float | None = None

    @property
    def spool_full_stroke_pilot(self) -> float:
        """Pilot pressure (Pa) that holds the spool at full stroke against its spring."""
        return (self.spring_rate * self.spool_stroke + self.spring_preload) / self.pilot_area


def valve_params_from(ps: ParamSet) -> ValveParams:
    """Derived quantities (areas, spring rate, damping) from a checked parameter set."""
    eps = ps["numerics.area_rounding"]
    k = coil_spring_rate(ps["main_spool.spring_shear_modulus"],
                         ps["main_spool.spring_wire_diameter"],
                         ps["main_spool.spring_mean_diameter"],
                         ps["main_spool.spring_active_coils"])
    damping = 2.0 * ps["main_spool.damping_ratio"] * math.sqrt(k * ps["main_spool.mass"])
    a_sense = circle_area(ps["compensator.sensing_orifice"])
    a_24 = circle_area(ps["compensator.ls_chamber_orifice"])
    bore, rod = ps["bridge_port.bore_diameter"], ps["bridge_port.rod_diameter"]
    return ValveParams(
        pilot_area=circle_area(ps["main_spool.pilot_diameter"]),
        spool_stroke=ps["main_spool.stroke"],
        spring_rate=k,
        spring_preload=ps["main_spool.spring_preload"],
        spool_damping=damping,
        jet_angle=ps["main_spool.jet_angle"],
        cd_max=ps["main_spool.cd_max"],
        spool_stop_stiffness=ps["main_spool.stop_stiffness"],
        meter_in=AreaCurve(*ps.table("meter_in.area"), eps),
        meter_in_dh=ps["meter_in.hydraulic_diameter"],
        meter_out=AreaCurve(*ps.table("meter_out.area"), eps),
        meter_out_dh=ps["meter_out.hydraulic_diameter"],
        bridge_bore=bore,
        bridge_max_area=circle_area(bore) - circle_area(rod),
        bridge_overlap=ps["bridge_port.overlap"],
        comp_curve=AreaCurve(*ps.table("compensator.area"), eps),
        comp_area=circle_area(ps["compensator.diameter"]),
        comp_stroke=ps["compensator.stroke"],
        # two sharp orifices in series pass the same flow: 1/A^2 = 1/A1^2 + 1/A2^2
        comp_orifice_area=(a_sense**-2 + a_24**-2) ** -0.5,
        comp_orifice_dh=ps["compensator.sensing_orifice"],
        comp_dh=ps["compensator.hydraulic_diameter"],
        comp_stop_stiffness=ps["compensator.stop_stiffness"],
        piston_area=circle_area(ps["piston_check.diameter"]),
        piston_spring_force=ps["piston_check.spring_rate"] * ps["piston_check.spring_compression"],
        sphere_area=circle_area(ps["ls_selector.sphere_orifice"]),
        sphere_dp_full=ps["ls_selector.dp_full_open"],
        v_intermediate=ps["chambers.intermediate"],
        v_bridge=ps["chambers.bridge"],
        v_inlet=ps["chambers.inlet"],
        leak_coeff=ps["leakage.spool_flow"] / ps["leakage.spool_dp"],
        main_setting=ps["relief.main_setting"],
        main_gain=ps["relief.main_full_flow"] / ps["relief.main_override"],
        port_setting=ps["relief.port_setting"],
        port_gain=ps["relief.port_full_flow"] / ps["relief.port_override"],
        ac_crack=ps["relief.anticavitation_crack"],
        ac_gain=ps["relief.anticavitation_full_flow"] / ps["relief.anticavitation_override"],
        ls_bleed_area=circle_area(ps["ls_line.bleed_diameter"]),
        ls_bleed_dh=ps["ls_line.bleed_diameter"],
        ls_volume=ps["ls_line.volume"],
        area_eps=eps,
        force_eps=ps["numerics.force_rounding"],
        params=ps,
    )


def load_dpx100(path: str | Path | None = None,
                values: Mapping[str, tuple[Any, str]] | None = None,
                **overrides: Any) -> ValveParams:
    """Read ``dpx100.toml`` (or ``path``), check it, return :class:`ValveParams`.

    ``values``: key -> (SI value, source) replacing the file's (``params.parse_overrides``);
    ``overrides`` replace SI values by key (``relief__port_setting=330e5``).
    """
    ps = load_params(path or data_path("dpx100.toml"), VALVE_SCHEMA, name="dpx100")
    ps = ps.with_values(values)
    if overrides:
        ps = ps.replace(**overrides)
    return valve_params_from(ps)


# --------------------------------------------------------------------------------------------
# elementary laws (one equation each)


def relief_flow(p_up, p_down, setting: float, gain: float):
    """Direct relief valve (m^3/s): ``gain * max(p_up - p_down - setting, 0)``, rounded."""
    return gain * soft_ramp(p_up - p_down - setting, DP_ROUNDING)


def laminar_leak(dp, coeff: float):
    """Laminar leakage (m^3/s) ``coeff * dp`` (data-sheet coefficient, Table 3.1)."""
    return coeff * dp


def unit_ramp(z):
    """0 for z <= 0, 1 for z >= 1, smooth in between (rounded over 5 % of the span)."""
    return soft_ramp(z, 0.05) - soft_ramp(z - 1.0, 0.05)


def bridge_port_area(x, vp: ValveParams):
    """Bridge -> port annulus (m^2) for spool travel ``x`` toward that port (Table 3.2 el. 4)."""
    opening = math.pi * vp.bridge_bore * soft_ramp(x - vp.bridge_overlap, vp.area_eps)
    # min(opening, cap) rounded so that a closed annulus stays exactly zero (never negative)
    return opening - soft_ramp(opening - vp.bridge_max_area, vp.area_eps * vp.bridge_bore)


def spool_flow_force(area, dp, vp: ValveParams):
    """Steady flow force magnitude (N) on a metering edge, eq. 2.13; always closing."""
    return comp.flow_force(area, dp, cd=vp.cd_max, jet_angle=vp.jet_angle)


def penalty_stop(x, x_min: float, x_max: float, k: float, eps: float):
    """Elastic end stops (N, pushes back into [x_min, x_max]); the bodies are massless, so
    the stops need no damper. The contact is rounded with :func:`soft_ramp` rather than the
    algebraic rounding of ``components.end_stop_force``: the compensator's hydraulic forces
    are a few newtons when it regulates, and an algebraic tail of a 1e8 N/m stop still pushes
    ~8 N at 1.3 mm from the stop; the exponential tail pushes nothing there."""
    return k * (soft_ramp(x_min - x, eps) - soft_ramp(x - x_max, eps))


# --------------------------------------------------------------------------------------------
# one working section


@dataclass
class SectionState:
    """The four states of a working section (SI)."""

    x_spool: Any
    x_comp: Any
    p_int: Any
    p_bridge: Any


@dataclass
class SectionBoundary:
    """Pressures around a section (Pa): inlet (pump node), LS gallery, tank, ports A/B."""

    p_in: Any
    p_ls: Any
    p_tank: Any
    p_a: Any
    p_b: Any


@dataclass
class SectionFlows:
    """Everything a section computes: rates of its states, the flows it exchanges with the
    circuit (m^3/s, positive into the named node) and its power losses (W)."""

    dx_spool: Any
    dx_comp: Any
    q_int: Any  # net inflow to the intermediate chamber
    q_bridge: Any  # net inflow to the bridge
    q_from_inlet: Any
    q_to_ls: Any
    q_to_a: Any
    q_to_b: Any
    q_to_tank: Any
    a_meter_in: Any
    a_comp: Any
    losses: dict[str, Any]
    internals: dict[str, Any]


def section_flows(s: SectionState, bc: SectionBoundary, pilot, vp: ValveParams,
                  oil: Oil) -> SectionFlows:
    """State rates, exchanged flows and losses of one DPX 100 working section.

    ``pilot`` is the signed pilot pressure (Pa): > 0 drives the spool toward P -> A.
    """
    x = s.x_spool
    # --- metering areas: each edge opens on one side of the spool only
    a_in = vp.meter_in(x) + vp.meter_in(-x)
    a_out_a = vp.meter_out(-x)  # A -> T opens for x < 0
    a_out_b = vp.meter_out(x)  # B -> T opens for x > 0
    a_ba = bridge_port_area(x, vp)
    a_bb = bridge_port_area(-x, vp)
    a_c = vp.comp_curve(s.x_comp)

    def orifice(area, dp, dh):
        return comp.orifice_flow(area, dp, oil, cd_max=vp.cd_max, d_hyd=dh)

    q_mi = orifice(a_in, bc.p_in - s.p_int, vp.meter_in_dh)
    q_c = orifice(a_c, s.p_int - s.p_bridge, vp.comp_dh)
    q_ba = orifice(a_ba, s.p_bridge - bc.p_a, vp.meter_out_dh)
    q_bb = orifice(a_bb, s.p_bridge - bc.p_b, vp.meter_out_dh)
    q_at = orifice(a_out_a, bc.p_a - bc.p_tank, vp.meter_out_dh)
    q_bt = orifice(a_out_b, bc.p_b - bc.p_tank, vp.meter_out_dh)

    # --- LS selector sphere: I -> LS gallery only, opening over dp_full_open
    dp_sph = s.p_int - bc.p_ls
    q_sph = orifice(vp.sphere_area * unit_ramp(dp_sph / vp.sphere_dp_full), dp_sph,
                    math.sqrt(4 * vp.sphere_area / math.pi))

    # --- compensator group (quasi-static piston check, massless compensator)
    f_piston = soft_ramp(vp.piston_area * (s.p_bridge - bc.p_ls) - vp.piston_spring_force,
                         vp.force_eps)
    f_stop_c = penalty_stop(s.x_comp, 0.0, vp.comp_stroke, vp.comp_stop_stiffness,
                            vp.area_eps)
    f_notch = 0.0 if vp.comp_jet_angle is None else comp.flow_force(
        a_c, s.p_int - s.p_bridge, cd=vp.cd_max, jet_angle=vp.comp_jet_angle)  # closes it
    dp_drive = s.p_int - bc.p_ls - (f_piston + f_notch - f_stop_c) / vp.comp_area
    q_cd = orifice(vp.comp_orifice_area, dp_drive, vp.comp_orifice_dh)
    dx_comp = q_cd / vp.comp_area

    # --- main spool (massless, viscous): pilot - spring - flow forces + stops
    f_flow = (spool_flow_force(vp.meter_in(x), bc.p_in - s.p_int, vp)
              - spool_flow_force(vp.meter_in(-x), bc.p_in - s.p_int, vp)
              + spool_flow_force(a_out_b, bc.p_b - bc.p_tank, vp)
              - spool_flow_force(a_out_a, bc.p_a - bc.p_tank, vp))
    # bidirectional centring spring: preload acts away from the centre on either side
    f_spring = comp.spring_force(x, vp.spring_rate) + vp.spring_preload * m.smooth_sign(
        x, vp.area_eps)
    f_stop_s = penalty_stop(x, -vp.spool_stroke, vp.spool_stroke, vp.spool_stop_stiffness,
                            vp.area_eps)
    dx_spool = (pilot * vp.pilot_area - f_spring - f_flow + f_stop_s) / vp.spool_damping

    # --- leakage, port reliefs and make-up checks
    q_leak_a = laminar_leak(bc.p_a - bc.p_tank, vp.leak_coeff)
    q_leak_b = laminar_leak(bc.p_b - bc.p_tank, vp.leak_coeff)
    q_leak_i = laminar_leak(s.p_int - bc.p_tank, vp.leak_coeff)
    q_leak_br = laminar_leak(s.p_bridge - bc.p_tank, vp.leak_coeff)
    q_rel_a = relief_flow(bc.p_a, bc.p_tank, vp.port_setting, vp.port_gain)
    q_rel_b = relief_flow(bc.p_b, bc.p_tank, vp.port_setting, vp.port_gain)
    q_ac_a = relief_flow(bc.p_tank, bc.p_a, vp.ac_crack, vp.ac_gain)
    q_ac_b = relief_flow(bc.p_tank, bc.p_b, vp.ac_crack, vp.ac_gain)

    q_to_a = q_ba - q_at - q_leak_a - q_rel_a + q_ac_a
    q_to_b = q_bb - q_bt - q_leak_b - q_rel_b + q_ac_b
    q_to_tank = (q_at + q_bt + q_leak_a + q_leak_b + q_leak_i + q_leak_br + q_rel_a + q_rel_b
                 - q_ac_a - q_ac_b)

    pt = bc.p_tank
    losses = {
        "meter_in": (bc.p_in - s.p_int) * q_mi,
        "compensator": (s.p_int - s.p_bridge) * q_c,
        "bridge_port": (s.p_bridge - bc.p_a) * q_ba + (s.p_bridge - bc.p_b) * q_bb,
        "meter_out": (bc.p_a - pt) * q_at + (bc.p_b - pt) * q_bt,
        "ls_selector": dp_sph * q_sph,
        # orifices 14 + 24 plus the work on stops/piston of the massless compensator
        "compensator_actuation": (s.p_int - bc.p_ls) * q_cd,
        "leakage": ((bc.p_a - pt) * q_leak_a + (bc.p_b - pt) * q_leak_b
                    + (s.p_int - pt) * q_leak_i + (s.p_bridge - pt) * q_leak_br),
        "port_relief": ((bc.p_a - pt) * (q_rel_a - q_ac_a) + (bc.p_b - pt) * (q_rel_b - q_ac_b)),
    }
    internals = {
        "q_meter_in": q_mi, "q_comp": q_c, "q_ls": q_sph + q_cd, "q_port_a": q_to_a,
        "q_port_b": q_to_b, "a_meter_in": a_in, "a_comp": a_c, "f_piston": f_piston,
        "f_flow": f_flow,
    }
    return SectionFlows(
        dx_spool=dx_spool,
        dx_comp=dx_comp,
        q_int=q_mi - q_c - q_sph - q_cd - q_leak_i,
        q_bridge=q_c - q_ba - q_bb - q_leak_br,
        q_from_inlet=q_mi,
        q_to_ls=q_sph + q_cd,
        q_to_a=q_to_a,
        q_to_b=q_to_b,
        q_to_tank=q_to_tank,
        a_meter_in=a_in,
        a_comp=a_c,
        losses=losses,
        internals=internals,
    )


def check_seating_volume(vp: ValveParams, x_open: float) -> float:
    """Volume (m^3) that flows back through the compensator notches while the piston check
    seats the group from ``x_open`` (m), port above inlet (§3.3.4, Fig. 3.8).

    The group is quasi-static: the piston pushes with ``A (p_B - p_LS)``, the opening chamber
    with ``A (p_oc - p_LS)``, so ``p_oc - p_I = p_B - p_I = dp``. The group moves only as
    fast as its opening chamber empties through the sensing orifices (elements 14 + 24),
    ``v = Cd a_o sqrt(2 dp / rho) / A``, while the reverse flow passes the notches,
    ``Q = Cd a_c(x) sqrt(2 dp / rho)`` (eq. 2.10). Both scale with ``sqrt(dp)``, so
    ``dV/dx = A a_c(x) / a_o`` and ``V = (A / a_o) * integral_0^x_open a_c dx`` whatever the
    rise of the port pressure (turbulent limit, equal Cd). With Fig. 3.23 from full stroke
    that is ~50 cm3, ~84 times the 0.59 cm3 the group sweeps: the 0.5 mm orifice that damps
    the compensator (§3.4.2) also sets how much oil the check lets back while it seats.
    """
    xs = [x_open * i / 2000 for i in range(2001)]
    areas = [float(vp.comp_curve(x)) for x in xs]
    integral = sum(0.5 * (a0 + a1) * (x1 - x0)
                   for a0, a1, x0, x1 in zip(areas, areas[1:], xs, xs[1:], strict=False))
    return vp.comp_area / vp.comp_orifice_area * integral


def main_relief_flow(p_in, p_tank, vp: ValveParams):
    """Main relief of the inlet section (m^3/s), pump outlet -> tank."""
    return relief_flow(p_in, p_tank, vp.main_setting, vp.main_gain)


def ls_bleed_flow(p_ls, p_tank, vp: ValveParams, oil: Oil, open_fraction=1.0):
    """LS line bleed to tank (m^3/s) through the 0.75 mm orifice (§6.5.2); ``open_fraction``
    scales its area (the ball valve of the §6.5.1 LS test closes it)."""
    return comp.orifice_flow(vp.ls_bleed_area * open_fraction, p_ls - p_tank, oil,
                             cd_max=vp.cd_max, d_hyd=vp.ls_bleed_dh)
