"""Units at the edges.

The core is SI. Parameter files, scenarios, field logs and CLI flags carry units; this
module turns a unit string into (dimension, factor to SI) and back.
"""

from __future__ import annotations

import math

# unit string -> (dimension, factor to SI, offset to SI).  SI value = factor * value + offset
_UNITS: dict[str, tuple[str, float, float]] = {}


def _add(dim: str, names: tuple[str, ...], factor: float, offset: float = 0.0) -> None:
    for name in names:
        _UNITS[name] = (dim, factor, offset)


_add("1", ("1", "-", "adim", "ratio"), 1.0)
_add("1", ("%", "percent"), 0.01)
_add("pressure", ("Pa",), 1.0)
_add("pressure", ("kPa",), 1e3)
_add("pressure", ("MPa",), 1e6)
_add("pressure", ("GPa",), 1e9)
_add("pressure", ("bar",), 1e5)
_add("pressure", ("psi",), 6894.757293168)
_add("length", ("m",), 1.0)
_add("length", ("cm",), 1e-2)
_add("length", ("mm",), 1e-3)
_add("length", ("um",), 1e-6)
_add("area", ("m2", "m^2"), 1.0)
_add("area", ("cm2", "cm^2"), 1e-4)
_add("area", ("mm2", "mm^2"), 1e-6)
_add("volume", ("m3", "m^3"), 1.0)
_add("volume", ("l", "L"), 1e-3)
_add("volume", ("cm3", "cm^3", "cc"), 1e-6)
_add("volume", ("mm3", "mm^3"), 1e-9)
_add("displacement", ("m3/rad",), 1.0)
_add("displacement", ("cm3/r", "cm3/rev", "cc/rev"), 1e-6 / (2 * math.pi))
_add("flow", ("m3/s",), 1.0)
_add("flow", ("l/min", "lpm", "L/min"), 1e-3 / 60.0)
_add("flow", ("cm3/min",), 1e-6 / 60.0)
_add("flow", ("cm3/s",), 1e-6)
_add("mass", ("kg",), 1.0)
_add("mass", ("g",), 1e-3)
_add("mass", ("t",), 1e3)
_add("force", ("N",), 1.0)
_add("force", ("kN",), 1e3)
_add("stiffness", ("N/m",), 1.0)
_add("stiffness", ("N/mm",), 1e3)
_add("damping", ("N/(m/s)", "N*s/m", "Ns/m"), 1.0)
_add("rot_damping", ("N*m*s/rad", "Nms/rad"), 1.0)
_add("angle", ("rad",), 1.0)
_add("angle", ("deg", "°"), math.pi / 180.0)
_add("angular_speed", ("rad/s",), 1.0)
_add("angular_speed", ("rpm", "r/min", "rev/min"), 2 * math.pi / 60.0)
_add("angular_speed", ("deg/s",), math.pi / 180.0)
_add("time", ("s",), 1.0)
_add("time", ("ms",), 1e-3)
_add("time", ("min",), 60.0)
_add("frequency", ("Hz", "1/s"), 1.0)
_add("temperature", ("K",), 1.0)
_add("temperature", ("degC", "°C", "C"), 1.0, 273.15)
_add("density", ("kg/m3", "kg/m^3"), 1.0)
_add("density", ("kg/l", "kg/L"), 1e3)
_add("specific_energy", ("J/kg",), 1.0)
_add("specific_energy", ("kJ/kg",), 1e3)
_add("specific_energy", ("MJ/kg",), 1e6)
_add("unit_weight", ("N/m3",), 1.0)
_add("unit_weight", ("kN/m3",), 1e3)
_add("inertia", ("kg*m2", "kg*m^2", "kgm2"), 1.0)
_add("torque", ("N*m", "Nm"), 1.0)
_add("power", ("W",), 1.0)
_add("power", ("kW",), 1e3)
_add("energy", ("J",), 1.0)
_add("energy", ("kJ",), 1e3)
_add("viscosity", ("m2/s",), 1.0)
_add("viscosity", ("mm2/s", "cSt"), 1e-6)
_add("dyn_viscosity", ("Pa*s",), 1.0)
_add("speed", ("m/s",), 1.0)
_add("speed", ("mm/s",), 1e-3)
_add("acceleration", ("m/s2", "m/s^2"), 1.0)
_add("gain_pressure", ("bar/bar", "Pa/Pa"), 1.0)
_add("torque_per_rad", ("N*m/rad", "Nm/rad"), 1.0)
_add("torque_per_pressure", ("N*m/Pa", "Nm/Pa"), 1.0)
_add("torque_per_pressure", ("N*m/bar", "Nm/bar"), 1e-5)
_add("power_per_speed", ("N*m/(rad/s)",), 1.0)


def known_units(dimension: str | None = None) -> list[str]:
    """All unit strings (of one dimension, if given)."""
    return sorted(u for u, (d, _, _) in _UNITS.items() if dimension is None or d == dimension)


def dimension_of(unit: str) -> str:
    """Dimension name of a unit string; KeyError if unknown."""
    return _UNITS[unit.strip()][0]


def is_unit(unit: str) -> bool:
    return unit.strip() in _UNITS


def to_si(value, unit: str):
    """Convert ``value`` (scalar or numpy array) given in ``unit`` to SI."""
    _, factor, offset = _UNITS[unit.strip()]
    return value * factor + offset


def from_si(value, unit: str):
    """Convert an SI ``value`` to ``unit``."""
    _, factor, offset = _UNITS[unit.strip()]
    return (value - offset) / factor


# Short helpers for the names used everywhere at the edges.
BAR = 1e5  # Pa per bar
LPM = 1e-3 / 60.0  # m^3/s per l/min
MM = 1e-3  # m per mm
DEG = math.pi / 180.0  # rad per degree
RPM = 2 * math.pi / 60.0  # rad/s per r/min


#: SI unit -> suffix a field name ends with. Units not listed get a derived suffix
#: (lower case, "/" -> "_", "*" and "^" dropped), dimensionless ("1") gets none.
SI_SUFFIX = {
    "Pa": "pa", "m": "m", "m2": "m2", "m3": "m3", "m/s": "m_s", "m/s2": "m_s2",
    "m3/s": "m3s", "m3/rad": "m3_rad", "rad": "rad", "rad/s": "rad_s", "N": "n",
    "N*m": "nm", "J": "j", "W": "w", "s": "s", "kg": "kg", "Hz": "hz", "K": "k",
    "kg/m3": "kg_m3", "N/m": "n_m",
}


def unit_suffix(si_unit: str) -> str:
    """Suffix a field in ``si_unit`` ends with (``"Pa" -> "pa"``, ``"1" -> ""``)."""
    if si_unit == "1":
        return ""
    if si_unit in SI_SUFFIX:
        return SI_SUFFIX[si_unit]
    return si_unit.lower().replace("/", "_").replace("*", "").replace("^", "")
