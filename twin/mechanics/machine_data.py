"""The machine data file: what the URDF cannot hold (``urdf/es850zt.machine.toml``).

* ``[loop]``: the two frames that must coincide to close the bucket linkage, and the
  passive joints the closure determines;
* ``[frames]``: the bucket-tip frame and the swing joint;
* ``[cylinders.<name>]``: anchor frames and sizes of each hydraulic cylinder, in the order
  of the file (the co-simulation's cylinder order).

Every value carries its unit and source (:mod:`twin.params`); errors are
:class:`TwinInputError` naming the file and the key.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from twin.errors import TwinInputError
from twin.hydraulics.ranges import CYLINDER_GEOMETRY
from twin.params import Spec, parse_params, read_toml

_TEXT = Spec("1", kind="text")
#: the geometry's plausible ranges are the hydraulic cylinder's (the bench cylinder's too)
_CYLINDER_FIELDS: dict[str, Spec] = {"barrel_frame": _TEXT, "rod_frame": _TEXT,
                                     **CYLINDER_GEOMETRY}


@dataclass(frozen=True)
class CylinderParams:
    """Fixed description of one hydraulic cylinder (SI: m, m^3).

    A massless two-point force element between ``barrel_frame`` and ``rod_frame``; a
    positive force extends it. Its pin-to-pin length runs from ``min_length`` (fully
    retracted) to ``max_length = min_length + stroke``.
    """

    name: str
    barrel_frame: str
    rod_frame: str
    bore: float
    rod: float
    stroke: float
    min_length: float
    dead_volume_head: float
    dead_volume_rod: float

    @property
    def max_length(self) -> float:
        return self.min_length + self.stroke

    @property
    def area_head(self) -> float:
        """Piston area on the head (cap) side, m^2."""
        return math.pi / 4.0 * self.bore**2

    @property
    def area_rod(self) -> float:
        """Annulus area on the rod side, m^2."""
        return math.pi / 4.0 * (self.bore**2 - self.rod**2)


@dataclass(frozen=True)
class MachineData:
    """Contents of a machine data file, checked and in SI units."""

    file: str
    loop_frames: tuple[str, str]
    passive_joints: tuple[str, ...]
    tip_frame: str
    swing_joint: str
    cylinders: tuple[CylinderParams, ...]
    sources: Mapping[str, str]
    digest: str
    #: key -> (file, field) of the override that set it (``load_machine_data``'s
    #: ``values_at``): what an error a value causes is laid to
    overridden: Mapping[str, tuple[str, str]] = field(default_factory=dict)


def schema_for(cylinder_names: list[str]) -> dict[str, Spec]:
    """The keys of a machine data file with these cylinders."""
    schema = {"loop.frame_a": _TEXT, "loop.frame_b": _TEXT, "loop.passive_joints": _TEXT,
              "frames.tip": _TEXT, "frames.swing_joint": _TEXT}
    for name in cylinder_names:
        schema.update({f"cylinders.{name}.{k}": spec for k, spec in _CYLINDER_FIELDS.items()})
    return schema


def _text(ps, key: str, file: str) -> str:
    value = str(ps[key]).strip()
    if not value:
        raise TwinInputError("empty name", file=file, field=key, expected="a frame or joint name")
    return value


def machine_data_schema(path: str | Path) -> dict[str, Spec]:
    """The keys a machine data file may hold (its cylinders' fields follow its own
    ``[cylinders.<name>]`` tables); TwinInputError if the file has none."""
    path = Path(path)
    return schema_for(_cylinder_names(read_toml(path)[1], path))


def _cylinder_names(doc: Mapping[str, Any], path: Path) -> list[str]:
    cylinders = doc.get("cylinders")
    if not isinstance(cylinders, Mapping) or not cylinders:
        raise TwinInputError("no [cylinders.<name>] section", file=path, field="cylinders",
                             expected="one table per cylinder, e.g. [cylinders.boom]")
    return list(cylinders)


def load_machine_data(path: str | Path,
                      values: Mapping[str, tuple[Any, str]] | None = None,
                      values_at: tuple[str, str] | None = None) -> MachineData:
    """Read and check a machine data file (see module docstring). ``values``: key -> (SI
    value, source) replacing the file's (``twin.params.parse_overrides``); ``values_at``:
    the (file, field) they came from, which an error in one of them names."""
    path = Path(path)
    text, doc = read_toml(path)
    names = _cylinder_names(doc, path)
    ps = parse_params(doc, schema_for(names), file=str(path), text=text)
    ps = ps.with_values(values)
    file = str(path)
    overridden = {k: (values_at[0], f"{values_at[1]}.{k}") for k in values or {}} \
        if values_at else {}
    cyls = []
    for name in names:
        g = ps.group(f"cylinders.{name}")
        if g["rod"] >= g["bore"]:
            key = next((f"cylinders.{name}.{k}" for k in ("rod", "bore")
                        if f"cylinders.{name}.{k}" in overridden), None)
            where = overridden[key] if key else (file, f"cylinders.{name}.rod")
            raise TwinInputError(f"rod {g['rod'] * 1e3:g} mm is not thinner than the bore "
                                 f"{g['bore'] * 1e3:g} mm", file=where[0], field=where[1],
                                 expected="rod < bore")
        cyls.append(CylinderParams(
            name=name, barrel_frame=_text(ps, f"cylinders.{name}.barrel_frame", file),
            rod_frame=_text(ps, f"cylinders.{name}.rod_frame", file), bore=g["bore"],
            rod=g["rod"], stroke=g["stroke"], min_length=g["min_length"],
            dead_volume_head=g["dead_volume_head"], dead_volume_rod=g["dead_volume_rod"]))
    passive = tuple(_text(ps, "loop.passive_joints", file).replace(",", " ").split())
    return MachineData(
        file=file,
        loop_frames=(_text(ps, "loop.frame_a", file), _text(ps, "loop.frame_b", file)),
        passive_joints=passive,
        tip_frame=_text(ps, "frames.tip", file),
        swing_joint=_text(ps, "frames.swing_joint", file),
        cylinders=tuple(cyls), sources=dict(ps.sources), digest=ps.digest(),
        overridden=overridden)
