"""Results with named channels and units (never bare tuples).

Channels are stored in SI. ``edge_dict`` converts to the units engineers read
(bar, l/min, mm, deg) and puts the unit in the key (``p_pump_bar``).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from twin import units

#: SI unit -> the unit shown at the edges
EDGE_UNIT = {"Pa": "bar", "m3/s": "l/min", "m": "mm", "rad": "deg", "rad/s": "rpm",
             "m/s": "mm/s", "J": "kJ", "W": "kW"}
_SUFFIX = {"bar": "bar", "l/min": "lpm", "mm": "mm", "deg": "deg", "rpm": "rpm",
           "mm/s": "mm_s", "kJ": "kJ", "kW": "kW", "N": "N", "s": "s", "1": "",
           "kg": "kg", "N*m": "Nm", "m3": "m3", "Hz": "hz", "ms": "ms"}
#: m/s: a cylinder faster than this is moving. The figures "while moving" (the run
#: summary's mean flow-compensator dp, twin report's margin figures) take these samples.
MOVING_SPEED_M_S = 5e-3
#: rad/s: the swing counts as moving above this rate (5 mm/s at 5 m reach)
MOVING_SWING_RAD_S = 1e-3


def machine_moving(cylinder_speeds_m_s: Iterable[Any], swing_rate_rad_s: Any = None) -> Any:
    """Whether the machine moves: a cylinder faster than MOVING_SPEED_M_S, or the swing
    (``swing_rate_rad_s``; None: not driven) faster than MOVING_SWING_RAD_S. The one rule of
    the figures "while moving", for the run summary (one sample, floats: a bool, cheap
    enough for every step) and twin report (arrays of samples: a mask)."""
    moving = False  # | and not or: element-wise on arrays
    for speed in cylinder_speeds_m_s:
        moving = moving | (abs(speed) > MOVING_SPEED_M_S)
    if swing_rate_rad_s is not None:
        moving = moving | (abs(swing_rate_rad_s) > MOVING_SWING_RAD_S)
    return moving


def base_name(field_name: str, si_unit: str) -> str:
    """Field name without its SI suffix: ``("p_s_pa", "Pa") -> "p_s"``."""
    suffix = units.unit_suffix(si_unit)
    return field_name[: -len(suffix) - 1] if suffix and field_name.endswith("_" + suffix) \
        else field_name


def edge_name(name: str, si_unit: str) -> tuple[str, str]:
    """Name and unit at the edge, e.g. ``("p_pump", "Pa") -> ("p_pump_bar", "bar")``."""
    unit = EDGE_UNIT.get(si_unit, si_unit)
    suffix = _SUFFIX.get(unit, unit.replace("/", "_").replace("*", ""))
    return (f"{name}_{suffix}" if suffix else name), unit


@dataclass
class Channel:
    values: np.ndarray
    unit: str  # SI unit string of twin.units, or "1"
    doc: str = ""


@dataclass
class TimeSeries:
    """Time series sharing one time base (s): ``ts["p_s_pa"]`` is the values (numpy, in the
    unit the name ends with), ``ts.unit("p_s_pa")`` that unit ("Pa"), ``ts.channels[name]``
    values, unit and description together; ``edge_dict()`` the edge units (bar, l/min)."""

    time: np.ndarray
    channels: dict[str, Channel] = field(default_factory=dict)

    def add(self, name: str, values: Any, unit: str, doc: str = "") -> None:
        arr = np.asarray(values, dtype=float)
        if arr.shape[0] != self.time.shape[0]:
            raise ValueError(f"channel {name}: {arr.shape[0]} samples, time has "
                             f"{self.time.shape[0]}")
        self.channels[name] = Channel(arr, unit, doc)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.channels[name].values

    def __contains__(self, name: str) -> bool:
        return name in self.channels

    def __iter__(self) -> Iterator[str]:
        return iter(self.channels)

    def unit(self, name: str) -> str:
        """The SI unit of channel ``name`` (e.g. "Pa", "m3/s", "rad")."""
        return self.channels[name].unit

    def edge_dict(self) -> dict[str, list[float]]:
        """All channels in edge units, keys with unit suffix, plus ``time_s``."""
        out: dict[str, list[float]] = {"time_s": self.time.tolist()}
        for name, ch in self.channels.items():
            # a log's channels carry their SI suffix (p_s_pa): p_s_bar, not p_s_pa_bar
            key, unit = edge_name(base_name(name, ch.unit), ch.unit)
            vals = ch.values if unit == ch.unit else _to_edge(ch.values, ch.unit, unit)
            out[key] = np.asarray(vals).tolist()
        return out


def _to_edge(values: np.ndarray, si_unit: str, unit: str) -> np.ndarray:
    return units.from_si(units.to_si(values, si_unit), unit)


@dataclass
class RigResult:
    """Outcome of a test rig: scalar figures (edge units in the key) and time series."""

    name: str
    scalars: dict[str, float] = field(default_factory=dict)
    series: TimeSeries | None = None
    notes: list[str] = field(default_factory=list)

    def to_json(self, with_series: bool = True) -> dict[str, Any]:
        out: dict[str, Any] = {"rig": self.name, **self.scalars}
        if with_series and self.series is not None:
            out["series"] = self.series.edge_dict()
        if self.notes:
            out["notes"] = self.notes
        return out
