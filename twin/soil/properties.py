"""Soil descriptions (fixed during a run) and the file they are read from.

A soil is the set of Mohr-Coulomb properties the wedge theory needs (McKyes 1985, ch. 2 and
4). The bundled file ``twin/data/soils.toml`` holds five soil types; a user's file with the
same fields per section may add others. Values are SI inside.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from twin.errors import TwinInputError
from twin.params import ParamSet, Spec, load_params
from twin.resources import data_path

GRAVITY = 9.80665  # m/s^2, standard gravity: turns unit weight into density

#: field of a soil section -> what it must be (SI after loading)
_STRENGTH = {"min": 0.0, "max": 1e6,
             "why": "soil strength: 35 kPa for clay here, 1 MPa is a soft rock"}
SOIL_FIELDS: dict[str, Spec] = {
    "unit_weight": Spec("unit_weight", positive=True, max=5e4,
                        why="soils weigh 12-23 kN/m3", doc="gamma, weight per bank volume"),
    "cohesion": Spec("pressure", **_STRENGTH, doc="c, soil-soil cohesion"),
    "adhesion": Spec("pressure", **_STRENGTH, doc="c_a, soil-tool adhesion"),
    "friction_angle": Spec("angle", min=0.0, max=math.radians(60.0),
                           why="soils' friction angles are 0-50 deg", doc="phi"),
    "interface_friction_angle": Spec("angle", min=0.0, max=math.radians(50.0),
                                     why="steel on soil, below phi", doc="delta"),
    "swell_factor": Spec("1", min=1.0, max=2.0, why="soils swell 5-60 % when dug",
                         doc="loose volume / bank volume"),
}


@dataclass(frozen=True, slots=True)
class SoilProperties:
    """One soil, SI units.

    unit_weight: gamma (N/m^3), the weight of one bank (in-place) cubic metre, i.e. the
    "gamma g" of Reece's equation. cohesion c and adhesion c_a in Pa; friction_angle phi and
    interface_friction_angle delta in rad; swell_factor loose/bank volume (-).
    """

    name: str
    unit_weight: float
    cohesion: float
    adhesion: float
    friction_angle: float
    interface_friction_angle: float
    swell_factor: float = 1.0

    @property
    def density(self) -> float:
        """Bank density (kg/m^3)."""
        return self.unit_weight / GRAVITY


def _soil_names(path: Path) -> list[str]:
    try:
        doc = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise TwinInputError("file not found", file=path) from None
    except tomllib.TOMLDecodeError as exc:
        raise TwinInputError(f"not valid TOML ({exc})", file=path) from None
    names = [k for k, v in doc.items() if k != "meta" and isinstance(v, dict)]
    if not names:
        raise TwinInputError("no soil section", file=path,
                             expected="[name] tables with " + ", ".join(SOIL_FIELDS))
    return names


def soils_from_params(ps: ParamSet, names: list[str]) -> dict[str, SoilProperties]:
    """Build :class:`SoilProperties` from a checked parameter set (SI values)."""
    return {n: SoilProperties(n, **{f: float(ps[f"{n}.{f}"]) for f in SOIL_FIELDS})
            for n in names}


def load_soils(path: str | Path | None = None) -> dict[str, SoilProperties]:
    """All soils of a soil file (default: the bundled ``twin/data/soils.toml``).

    Every section must carry every field of :data:`SOIL_FIELDS` with a unit and a source;
    anything else is a :class:`TwinInputError` naming the file and the field.
    """
    path = Path(path) if path is not None else data_path("soils.toml")
    names = _soil_names(path)
    schema = {f"{n}.{f}": spec for n in names for f, spec in SOIL_FIELDS.items()}
    return soils_from_params(load_params(path, schema, name="soils"), names)


def soil_type(name: str, *, file: str | None, field: str) -> SoilProperties | None:
    """The bundled soil a scenario or an option names (None for ``"none"``, no soil); an
    unknown one is refused naming ``file`` and ``field`` (the scenario's ``soil.type``,
    ``twin replay --soil``)."""
    if name == "none":
        return None
    return _named_soil(load_soils(), name, file=file, field=field, or_else="none")


def load_soil(name: str, path: str | Path | None = None) -> SoilProperties:
    """One soil by name: ``loose_sand``, ``dense_sand``, ``gravel``, ``loam``, ``clay``, ..."""
    return _named_soil(load_soils(path), name, file=path or data_path("soils.toml"),
                       field="soil")


def _named_soil(soils: dict[str, SoilProperties], name: str, *, file: str | Path | None,
                field: str, or_else: str = "") -> SoilProperties:
    """``soils[name]``; an unknown name is refused naming ``file``, ``field`` and the known
    soils (and ``or_else``, another name the caller accepts)."""
    if name not in soils:
        known = ", ".join(sorted(soils)) + (f", or {or_else}" if or_else else "")
        raise TwinInputError(f"unknown soil type {name!r}", file=file, field=field,
                             expected=f"one of {known}")
    return soils[name]
