"""Parameter values a rig runs with instead of its parameter files' (``twin bench NAME --set
KEY=VALUE``): what-if studies on the thesis rigs without copying a file.

A key is a key of the pump file (``twin/data/mvp60.toml``: ``pump.``, ``fc.``, ``pc.``,
``control.``, ``swash.``) or of the valve file (``twin/data/dpx100.toml``: ``main_spool.``,
``meter_in.``, ...); the two files share no group, so the key says which. A value is a number
with its unit (``fc.preload_shift=-0.2 mm``), checked as the file's own value
(:func:`twin.params.parse_overrides`). A rig refuses a key it does not read or sets itself.
Rigs take the values as :data:`SetPairs`, the (key, text) pairs as typed: hashable, so a rig's
circuit cache keys on them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from functools import lru_cache
from typing import Any

from twin.errors import TwinInputError
from twin.hydraulics.pump import PUMP_SCHEMA, PumpParams, load_pump
from twin.hydraulics.valve import VALVE_SCHEMA, ValveParams, load_dpx100
from twin.params import Spec, parse_overrides
from twin.scenario import ParameterOverrides

#: (key, value text) pairs of ``--set``, in the order given
SetPairs = tuple[tuple[str, str], ...]

_SCHEMAS: dict[str, Mapping[str, Spec]] = {"pump": PUMP_SCHEMA, "valve": VALVE_SCHEMA}


def parse_rig_sets(texts: Sequence[str], fixed: Mapping[str, str] | None = None,
                   reads: Sequence[str] = ()) -> SetPairs:
    """``["fc.preload_shift=-0.2 mm", ...]`` -> :data:`SetPairs`, each checked now (one line
    naming the ``--set``). ``fixed``: keys the rig sets itself, with what sets them;
    ``reads``: the files (``pump``, ``valve``), groups (``fc.``) or keys the rig reads
    (empty: all), so that a value the rig would not use is refused, not ignored."""
    if isinstance(texts, str):  # one --set given as a string, not a list of them
        texts = [texts]
    sets: list[tuple[str, str]] = []
    for text in texts:
        key, eq, value = (part.strip() for part in text.partition("="))
        where = f"--set {text}"
        if not eq or not key or not value:
            raise TwinInputError("needs KEY=VALUE", field=where,
                                 expected="a pump or valve file key and a value with its "
                                          "unit, e.g. fc.preload_shift=-0.2 mm")
        if any(k == key for k, _ in sets):
            raise TwinInputError("the same key is set twice", field=f"--set {key}",
                                 expected="each key in one --set")
        kind = _file_of(key, where)
        if reads and not any(_reads(r, kind, key) for r in reads):
            raise TwinInputError(f"{key}: this rig does not use it", field=where,
                                 expected=f"a key it reads ({', '.join(reads)})")
        _one(key, value, kind, fixed or {})
        sets.append((key, value))
    return tuple(sets)


def _reads(entry: str, kind: str, key: str) -> bool:
    return entry == kind or key == entry or (entry.endswith(".") and key.startswith(entry))


def rig_values(sets: SetPairs) -> ParameterOverrides:
    """The SI values of checked :data:`SetPairs` (:func:`parse_rig_sets`), by file."""
    return _parsed(tuple(sets))


@lru_cache(maxsize=64)
def _parsed(sets: SetPairs) -> ParameterOverrides:
    out: dict[str, dict[str, tuple[Any, str]]] = {"pump": {}, "valve": {}}
    for key, value in sets:
        kind = _file_of(key, f"--set {key}={value}")
        out[kind].update(_one(key, value, kind, {}))
    return ParameterOverrides(out["pump"], out["valve"])


def _file_of(key: str, where: str) -> str:
    group = key.split(".", 1)[0]
    for name, schema in _SCHEMAS.items():
        if any(k.split(".", 1)[0] == group for k in schema):
            return name
    groups = sorted({k.split(".", 1)[0] for s in _SCHEMAS.values() for k in s})
    raise TwinInputError(f"no parameter file has a group {group!r}", field=where,
                         expected=f"a key of the pump or valve file ({', '.join(groups)})")


def _one(key: str, value: str, kind: str, fixed: Mapping[str, str]
         ) -> dict[str, tuple[Any, str]]:
    try:
        return parse_overrides({key: value}, _SCHEMAS[kind], file=None, field="",
                               refused=fixed)
    except TwinInputError as exc:  # named by the --set as the user typed it
        raise TwinInputError(f"{exc.field}: {exc.problem}", field=f"--set {key}={value}",
                             expected=exc.expected) from None


def rig_pump(params_file: str | None, sets: SetPairs = ()) -> PumpParams:
    """The pump of a rig: its file (None: bundled) with the ``--set`` values of the pump."""
    return load_pump(params_file, rig_values(sets).pump)


def rig_valve(params_file: str | None, sets: SetPairs = ()) -> ValveParams:
    """The valve of a rig: its file (None: bundled) with the ``--set`` values of the valve."""
    return load_dpx100(params_file, rig_values(sets).valve)
