"""Plausible ranges of hydraulic parameters, shared by the pump, valve and cylinder files.

Each is the keyword arguments of a :class:`twin.params.Spec`: a lower bound (``positive`` or
``min``), ``max`` and ``why``, the reason in a line. They are generous: ten times the largest
bundled value of their kind or more, unless physics caps them first. They catch typos and
unit slips (mm for m, 1e30), which otherwise diverged at t = 0 instead of being refused.

:data:`CYLINDER_GEOMETRY` is the schema of a cylinder's geometry, shared by the machine
data's cylinders (:mod:`twin.mechanics.machine_data`) and the bench cylinder of
``cylinders.toml``: both become a :class:`twin.hydraulics.cylinder.CylinderGeometry`.
"""

from __future__ import annotations

import math
from typing import Any

from twin.params import Spec


def _above_zero(high: float, why: str) -> dict[str, Any]:
    return {"positive": True, "max": high, "why": why}


def or_zero(bounds: dict[str, Any]) -> dict[str, Any]:
    """The same range with zero allowed (a spring that may be left out, no leakage...)."""
    return {**bounds, "positive": False, "min": 0.0}


PART = _above_zero(0.2, "a dimension inside a pump or valve body (the largest bundled: 55 mm)")
SPOOL_POSITION = {"min": -0.05, "max": 0.05,
                  "why": "a position along a spool's travel of a few mm"}
SPOOL_MASS = _above_zero(5.0, "a spool of a pump or valve weighs grams")
SPOOL_DAMPING = {"min": 0.0, "max": 1e5, "why": "a viscous force on a spool of grams"}
SPRING_RATE = _above_zero(1e7, "a spool's spring (10 kN/mm is a die spring)")
SPRING_FORCE = _above_zero(1e5, "a spool's spring force (100 kN is a press)")
SHEAR_MODULUS = _above_zero(2e11, "no spring material is stiffer (steel 79 GPa)")
COILS = _above_zero(100.0, "active coils of a spool's spring")
STOP_STIFFNESS = _above_zero(1e10, "a steel contact; a stiffer stop only slows the integrator")
CHAMBER = _above_zero(5e-3, "a chamber or passage inside a pump or valve (a hose is litres)")
PRESSURE = _above_zero(4e8, "ten times the 400 bar of mobile hydraulics")
FLOW = _above_zero(2000e-3 / 60, "ten times a mini excavator's 120 l/min of relief flow")
CD = _above_zero(1.0, "a discharge coefficient is at most 1")
JET_ANGLE = {"min": 0.0, "max": math.pi / 2, "why": "a jet angle to the spool axis, 0-90 deg"}

CYLINDER_DIAMETER = _above_zero(2.0, "a cylinder's bore or rod (50-110 mm on the ES 850 ZT)")
CYLINDER_LENGTH = _above_zero(20.0, "a cylinder's stroke or pin-to-pin length (0.68-1.28 m on "
                                    "the ES 850 ZT)")
#: above zero: none would make the chamber's pressure equation singular at the stroke end
DEAD_VOLUME = _above_zero(0.05, "oil left in a cylinder chamber at its stroke end (99-215 cm3 "
                                "on the ES 850 ZT), never none")
CYLINDER_GEOMETRY: dict[str, Spec] = {
    "bore": Spec("length", **CYLINDER_DIAMETER, doc="piston diameter"),
    "rod": Spec("length", **CYLINDER_DIAMETER, doc="rod diameter"),
    "stroke": Spec("length", **CYLINDER_LENGTH),
    "min_length": Spec("length", **CYLINDER_LENGTH, doc="pin-to-pin length fully retracted"),
    "dead_volume_head": Spec("volume", **DEAD_VOLUME, doc="head (cap) chamber at full retraction"),
    "dead_volume_rod": Spec("volume", **DEAD_VOLUME, doc="rod chamber at full extension"),
}
