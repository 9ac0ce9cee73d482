"""Double-acting hydraulic cylinders: two chambers, leakage, friction, end stops.

Port to the mechanics (DESIGN §2): ``(length m, speed m/s)`` in, axial force ``N`` out,
positive = extending. The cylinder is massless (thesis Part 1 ch. 1 assumptions); its rod
force is

    F = p_head A_head - p_rod A_rod - F_friction(v) + F_stop(s, v)

with ``s = length - min_length`` the stroke coordinate (0 fully retracted). Chambers follow
eq. 2.9 with volumes ``V_head = V0_head + A_head s`` and ``V_rod = V0_rod + A_rod (stroke - s)``
where ``V0`` is the cylinder's dead volume plus the hose between valve and cylinder.
Friction is the Stribeck/Coulomb/viscous law of ``components.friction_force``; leakage past the
piston is laminar (``coeff * (p_head - p_rod)``, the low-pressure limit of eq. 2.11 for a
sealed piston); the end stops are a penalty spring with a damper while engaged
(``components.end_stop_force``), rounded over ``stop_rounding``.

Geometry (bore, rod, stroke, min length, dead volumes) has ONE home: the machine data
(``urdf/es850zt.machine.toml``, read by :mod:`twin.mechanics`); :func:`geometry_from_machine`
adapts it. ``twin/data/cylinders.toml`` holds only the hydraulic parameters of the machine's
cylinders (friction, leakage, hoses, cushions) plus the geometry of a *bench* cylinder used by
stand-alone rigs and tests, which is not a part of the machine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from twin.errors import TwinInputError
from twin.fluid import Oil
from twin.hydraulics import components as comp
from twin.hydraulics import mathops as m
from twin.hydraulics import ranges as r
from twin.hydraulics.valve import laminar_leak
from twin.params import ParamSet, Spec, load_params
from twin.resources import data_path

#: cylinders of the machine whose hydraulic parameters cylinders.toml carries
MACHINE_CYLINDERS = ("boom", "arm", "bucket")
BENCH = "bench"

_FRICTION = r.or_zero({"max": 1e6, "why": "friction of a cylinder (a 110 mm bore pushes "
                                            "950 kN at 1000 bar)"})
_SPEED = {"positive": True, "max": 10.0, "why": "speeds of a cylinder, below 1 m/s"}
_DAMPING = r.or_zero({"max": 1e8, "why": "a viscous force on a cylinder (2e5 N s/m here)"})
_OIL_VOLUME = {"positive": True, "max": 0.05,
               "why": "oil of a hose or cylinder chamber (0.45 l here)"}
_HOSE = r.or_zero(_OIL_VOLUME)
_HYD_KEYS: dict[str, Spec] = {
    "friction_coulomb": Spec("force", **_FRICTION),
    "friction_static": Spec("force", **_FRICTION),
    "stribeck_speed": Spec("speed", **_SPEED),
    "viscous": Spec("damping", **_DAMPING),
    "friction_speed_rounding": Spec("speed", **_SPEED),
    "leakage_flow": Spec("flow", **r.or_zero(r.FLOW)),
    "leakage_dp": Spec("pressure", **r.PRESSURE),
    "hose_volume_head": Spec("volume", **_HOSE),
    "hose_volume_rod": Spec("volume", **_HOSE),
    "stop_rounding": Spec("length", positive=True, max=0.05,
                          why="rounds an end stop: a small part of a stroke"),
    "stop_stiffness": Spec("stiffness", **r.STOP_STIFFNESS),
    "stop_damping": Spec("damping", **_DAMPING),
}


def _schema() -> dict[str, Spec]:
    out = {f"{c}.{k}": s for c in (*MACHINE_CYLINDERS, BENCH) for k, s in _HYD_KEYS.items()}
    out.update({f"{BENCH}.{k}": s for k, s in r.CYLINDER_GEOMETRY.items()})
    return out


CYLINDER_SCHEMA = _schema()


@dataclass(frozen=True)
class CylinderGeometry:
    """Geometry of one cylinder (SI): bore and rod diameters, stroke, retracted pin-to-pin
    length and the dead volumes left in each chamber at the stroke ends."""

    bore: float
    rod: float
    stroke: float
    min_length: float
    dead_volume_head: float
    dead_volume_rod: float

    @property
    def area_head(self) -> float:
        return math.pi * self.bore**2 / 4.0

    @property
    def area_rod(self) -> float:
        return math.pi * (self.bore**2 - self.rod**2) / 4.0


@dataclass(frozen=True)
class CylinderHydraulics:
    """Hydraulic-only parameters of one cylinder (SI)."""

    friction_coulomb: float
    friction_static: float
    stribeck_speed: float
    viscous: float
    friction_speed_rounding: float
    leak_coeff: float
    hose_volume_head: float
    hose_volume_rod: float
    stop_rounding: float
    stop_stiffness: float
    stop_damping: float


@dataclass(frozen=True)
class Cylinder:
    """A named cylinder: geometry plus hydraulic parameters."""

    name: str
    geometry: CylinderGeometry
    hydraulics: CylinderHydraulics

    @property
    def v0_head(self) -> float:
        return self.geometry.dead_volume_head + self.hydraulics.hose_volume_head

    @property
    def v0_rod(self) -> float:
        return self.geometry.dead_volume_rod + self.hydraulics.hose_volume_rod


def load_cylinder_params(path: str | Path | None = None) -> ParamSet:
    """Read and check ``cylinders.toml`` (or ``path``)."""
    return load_params(path or data_path("cylinders.toml"), CYLINDER_SCHEMA, name="cylinders")


def hydraulics_of(ps: ParamSet, name: str) -> CylinderHydraulics:
    g = ps.group(name)
    if not g:
        raise TwinInputError(f"no hydraulic parameters for cylinder {name!r}", file=ps.file,
                             field=name, expected=f"one of {(*MACHINE_CYLINDERS, BENCH)}")
    return CylinderHydraulics(
        friction_coulomb=g["friction_coulomb"], friction_static=g["friction_static"],
        stribeck_speed=g["stribeck_speed"], viscous=g["viscous"],
        friction_speed_rounding=g["friction_speed_rounding"],
        leak_coeff=g["leakage_flow"] / g["leakage_dp"],
        hose_volume_head=g["hose_volume_head"], hose_volume_rod=g["hose_volume_rod"],
        stop_rounding=g["stop_rounding"], stop_stiffness=g["stop_stiffness"],
        stop_damping=g["stop_damping"])


def bench_cylinder(ps: ParamSet | None = None) -> Cylinder:
    """The stand-alone bench cylinder of ``cylinders.toml`` (geometry and hydraulics)."""
    ps = ps or load_cylinder_params()
    g = ps.group(BENCH)
    geom = CylinderGeometry(g["bore"], g["rod"], g["stroke"], g["min_length"],
                            g["dead_volume_head"], g["dead_volume_rod"])
    return Cylinder(BENCH, geom, hydraulics_of(ps, BENCH))


def geometry_from_machine(params: Any) -> CylinderGeometry:
    """Adapt one entry of ``Machine.cylinder_params`` (a mapping or an object with
    ``bore, rod, stroke, min_length, dead_volume_head, dead_volume_rod``) to SI geometry."""
    keys = ("bore", "rod", "stroke", "min_length", "dead_volume_head", "dead_volume_rod")

    def get(k: str) -> float:
        return float(params[k] if isinstance(params, dict) else getattr(params, k))

    return CylinderGeometry(*(get(k) for k in keys))


def machine_cylinder(name: str, geometry: CylinderGeometry, ps: ParamSet | None = None
                     ) -> Cylinder:
    """A machine cylinder: geometry from the machine data, hydraulics from cylinders.toml."""
    return Cylinder(name, geometry, hydraulics_of(ps or load_cylinder_params(), name))


@dataclass
class CylinderFlows:
    """Rates and outputs of one cylinder."""

    dp_head: Any
    dp_rod: Any
    force: Any  # N, positive = extending
    losses: dict[str, Any]
    internals: dict[str, Any]


def stroke_position(cyl: Cylinder, length):
    """Stroke coordinate s (m) from the pin-to-pin length."""
    return length - cyl.geometry.min_length


def chamber_volumes(cyl: Cylinder, s):
    """Oil volumes (m^3) of head and rod chambers including hoses; never below the dead
    volumes (the piston cannot leave the barrel: the stops hold it there)."""
    g = cyl.geometry
    s_in = m.smooth_min(m.smooth_max(s, 0.0, 1e-4), g.stroke, 1e-4)
    return cyl.v0_head + g.area_head * s_in, cyl.v0_rod + g.area_rod * (g.stroke - s_in)


def end_stop_force(cyl: Cylinder, s, v):
    """End-of-stroke stops (N, pushes back into the stroke): penalty spring plus a damper
    while engaged (``components.end_stop_force``)."""
    h = cyl.hydraulics
    return comp.end_stop_force(s, 0.0, cyl.geometry.stroke, h.stop_stiffness, h.stop_damping,
                               h.stop_rounding, v)


def end_stop_damping_power(cyl: Cylinder, s, v):
    """Power (W) dissipated by the stop dampers."""
    h = cyl.hydraulics
    return comp.end_stop_damping_power(s, 0.0, cyl.geometry.stroke, h.stop_damping,
                                       h.stop_rounding, v)


def cylinder_flows(cyl: Cylinder, p_head, p_rod, length, speed, q_head, q_rod,
                   oil: Oil) -> CylinderFlows:
    """Pressure rates (Pa/s), rod force (N) and losses (W) of one cylinder.

    ``q_head``/``q_rod``: flows into the chambers from the valve (m^3/s).
    """
    g = cyl.geometry
    h = cyl.hydraulics
    s = stroke_position(cyl, length)
    v_head, v_rod = chamber_volumes(cyl, s)
    q_leak = laminar_leak(p_head - p_rod, h.leak_coeff)
    dp_head = comp.chamber_pressure_rate(q_head - q_leak, v_head, g.area_head * speed, p_head,
                                         oil)
    dp_rod = comp.chamber_pressure_rate(q_rod + q_leak, v_rod, -g.area_rod * speed, p_rod, oil)
    f_fric = comp.friction_force(speed, h.friction_coulomb, h.friction_static,
                                 h.stribeck_speed, h.viscous, h.friction_speed_rounding)
    f_stop = end_stop_force(cyl, s, speed)
    f_pressure = p_head * g.area_head - p_rod * g.area_rod
    force = f_pressure - f_fric + f_stop
    losses = {
        "friction": f_fric * speed,
        "leakage": (p_head - p_rod) * q_leak,
    }
    # the stops are mechanical contact: their power is reported, not part of the hydraulics
    internals = {"q_leak": q_leak, "f_pressure": f_pressure, "f_friction": f_fric, "f_stop": f_stop,
                 "p_stop_damping": end_stop_damping_power(cyl, s, speed),
                 "v_head": v_head, "v_rod": v_rod,
                 # hydraulic power turned into rod work (W): pressure force times speed
                 "p_rod_work": f_pressure * speed}
    return CylinderFlows(dp_head, dp_rod, force, losses, internals)




def machine_cylinders(machine_toml: str | Path | None = None,
                      ps: ParamSet | None = None) -> dict[str, Cylinder]:
    """The machine's cylinders: geometry from the machine data file (default the bundled
    ``urdf/es850zt.machine.toml``, owned by the mechanics), hydraulics from cylinders.toml."""
    from twin.mechanics.machine_data import load_machine_data  # noqa: PLC0415
    from twin.resources import bundled_path  # noqa: PLC0415

    data = load_machine_data(machine_toml or bundled_path("urdf", "es850zt.machine.toml"))
    ps = ps or load_cylinder_params()
    return {c.name: machine_cylinder(c.name, geometry_from_machine(c), ps)
            for c in data.cylinders}
