"""Parameter-set files: every value with its unit and its source.

A parameter file is TOML. Each parameter is an inline table::

    spool_mass = { value = 23.14, unit = "g", source = "thesis Table 2.1 (spool with LVDT)" }
    meter_in_area = { x = [0, 1, 2], x_unit = "mm", y = [0, 2, 5], y_unit = "mm2",
                      source = "thesis Fig. 3.17, digitised" }

TOML tables group parameters (``[main_spool]`` gives names such as ``main_spool.mass``).
In TOML every key after a ``[table]`` header belongs to that table: put loose parameters
before the first header and ``[meta]`` (title, notes) last.
A component declares a *schema* (name -> :class:`Spec`); :func:`load_params` checks the
file against it (unknown key, missing key, missing or wrong unit, sign, monotone tables)
and returns a :class:`ParamSet` in SI units. Any problem is a :class:`TwinInputError`
naming the file, the key and what was expected.
"""

from __future__ import annotations

import hashlib
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from twin import units
from twin.errors import TwinInputError


@dataclass(frozen=True)
class Spec:
    """What a parameter must be.

    ``dim`` is a dimension of :mod:`twin.units` (``"pressure"``, ``"volume"``...). For a
    table, ``dim`` is the dimension of y and ``x_dim`` that of x. ``monotone`` is
    ``"increasing"`` (strict) or ``"nondecreasing"`` for y; x must always increase.
    ``min``/``positive`` and ``max`` are the plausible range of the value (of y for a table),
    ``why`` says in a line what bounds it: generous (a sweep ten times either way passes
    where physics allows), they catch typos and unit slips (mm for m, 1e30), which otherwise
    diverged at t = 0 instead of being refused.
    """

    dim: str
    kind: str = "scalar"  # "scalar" | "table" | "text" | "list"
    x_dim: str | None = None
    min: float | None = None  # SI, inclusive
    max: float | None = None  # SI, inclusive
    positive: bool = False
    monotone: str | None = None
    required: bool = True
    doc: str = ""
    why: str = ""
    #: a table's range of x (SI, inclusive) and its reason, as ``min``/``max``/``why`` of y
    x_min: float | None = None
    x_max: float | None = None
    x_why: str = ""

    def range_text(self, unit: str) -> str:
        """The range in ``unit``: ``a value > 0 mm and <= 200 mm``."""
        low = f">= {quantity_text(self.min, unit)}" if self.min is not None else (
            f"> {quantity_text(0.0, unit)}" if self.positive else "")
        high = f"<= {quantity_text(self.max, unit)}" if self.max is not None else ""
        text = "a value " + " and ".join(b for b in (low, high) if b)
        return f"{text}: {self.why}" if self.why else text


@dataclass
class ParamSet:
    """Parameters in SI units, with their sources and the text they came from."""

    name: str
    values: dict[str, Any]
    sources: dict[str, str]
    file: str | None = None
    text: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, key: str) -> Any:
        return self.values[key]

    def __contains__(self, key: str) -> bool:
        return key in self.values

    def get(self, key: str, default: Any = None) -> Any:
        return self.values.get(key, default)

    def table(self, key: str) -> tuple[np.ndarray, np.ndarray]:
        x, y = self.values[key]
        return x, y

    def group(self, prefix: str) -> dict[str, Any]:
        """Parameters below ``prefix.`` with the prefix removed."""
        p = prefix + "."
        return {k[len(p):]: v for k, v in self.values.items() if k.startswith(p)}

    def digest(self) -> str:
        """SHA-256 of the source text: identifies the parameter set in logs."""
        return hashlib.sha256(self.text.encode()).hexdigest()[:16]

    def with_values(self, values: Mapping[str, tuple[Any, str]] | None) -> ParamSet:
        """A copy with some SI values replaced, each with its new source (key -> (value,
        source), as :func:`parse_overrides` gives them); the text stays the file's. No
        values (None or empty): this set itself, so loaders pass their optional values on."""
        if not values:
            return self
        vals, sources = dict(self.values), dict(self.sources)
        for key, (value, source) in values.items():
            if key not in vals:
                raise KeyError(key)
            vals[key], sources[key] = value, source
        return ParamSet(self.name, vals, sources, self.file, self.text, dict(self.meta))

    def replace(self, **overrides: Any) -> ParamSet:
        """A copy with some SI values replaced, their sources kept (for sweeps and
        calibration); ``section__key`` names ``section.key``."""
        keys = {k: k.replace("__", ".") for k in overrides}
        return self.with_values({key: (overrides[k], self.sources.get(key, ""))
                                 for k, key in keys.items()})


def _is_param(node: Mapping[str, Any]) -> bool:
    return "value" in node or "x" in node or "values" in node or "text" in node


def _flatten(doc: Mapping[str, Any], prefix: str = "", *, file: str | None = None,
             field: str = "") -> dict[str, Any]:
    """Parameters by dotted name. A quoted key holding a dot (``"fc.mass" = ...``) and the
    same name by nesting (``fc.mass = ...`` or ``[fc]``) are two TOML keys but one parameter:
    refused (``field``: what names the document in the message), not one silently lost."""
    out: dict[str, Any] = {}
    for key, node in doc.items():
        name = f"{prefix}{key}"
        if isinstance(node, Mapping) and not _is_param(node):
            inner = _flatten(node, name + ".", file=file, field=field)
        else:
            inner = {name: node}
        for twice in inner.keys() & out.keys():
            raise TwinInputError("given twice (a quoted dotted key and the same key nested)",
                                 file=file, field=f"{field}.{twice}" if field else twice,
                                 expected="each parameter once")
        out.update(inner)
    return out


def _expect_unit(spec_dim: str) -> str:
    examples = units.known_units(spec_dim)[:4]
    return f"a unit of {spec_dim} such as {', '.join(examples)}" if examples else spec_dim


def _unit(node: Mapping[str, Any], key: str, dim: str, where: str, file: str) -> str:
    unit = node.get(key)
    if unit is None:
        raise TwinInputError("missing unit", file=file, field=f"{where}.{key}",
                             expected=_expect_unit(dim))
    if not units.is_unit(str(unit)):
        raise TwinInputError(f"unknown unit {unit!r}", file=file, field=f"{where}.{key}",
                             expected=_expect_unit(dim))
    if units.dimension_of(str(unit)) != dim:
        raise TwinInputError(
            f"unit {unit!r} is a {units.dimension_of(str(unit))}", file=file,
            field=f"{where}.{key}", expected=_expect_unit(dim))
    return str(unit)


def quantity_text(value: float, unit: str) -> str:
    """An SI value in ``unit`` for a message: ``-0.2 mm``; a ratio (unit "1") bare, ``130``
    (``130 1`` read as a number followed by a stray 1)."""
    number = f"{units.from_si(value, unit):g}"
    return number if unit == "1" else f"{number} {unit}"


def _check_range(val: np.ndarray, spec: Spec, name: str, file: str, unit: str) -> None:
    def fmt(v: float) -> str:
        return quantity_text(v, unit)

    if spec.positive and np.any(val <= 0):
        problem = f"value {fmt(float(np.min(val)))} is not positive"
    elif spec.min is not None and np.any(val < spec.min):
        problem = f"value {fmt(float(np.min(val)))} is below the minimum"
    elif spec.max is not None and np.any(val > spec.max):
        problem = f"value {fmt(float(np.max(val)))} is above the maximum"
    else:
        return
    raise TwinInputError(problem, file=file, field=name, expected=spec.range_text(unit))


def _only_numbers(raw: Any) -> bool:
    """True for a TOML number or a (nested) list of them. numpy would read the string
    "0.7" and the boolean true as numbers: a quoted value or a flag is a typo, not data."""
    if isinstance(raw, list):
        return all(_only_numbers(v) for v in raw)
    return isinstance(raw, int | float) and not isinstance(raw, bool)


def _number_array(raw: Any, name: str, file: str) -> np.ndarray:
    if not _only_numbers(raw):
        raise TwinInputError(f"{raw!r} is not a number or list of numbers", file=file,
                             field=name, expected="numbers, without quotes")
    try:
        arr = np.asarray(raw, dtype=float)
    except (TypeError, ValueError):
        raise TwinInputError("not a number or list of numbers", file=file, field=name,
                             expected="numbers") from None
    if not np.all(np.isfinite(arr)):
        raise TwinInputError("not finite", file=file, field=name, expected="finite numbers")
    return arr


def _parse_one(name: str, node: Any, spec: Spec, file: str) -> tuple[Any, str]:
    if not isinstance(node, Mapping):
        raise TwinInputError("a bare value has no unit or source", file=file, field=name,
                             expected='{ value = ..., unit = "...", source = "..." }')
    source = str(node.get("source", "")).strip()
    if not source:
        raise TwinInputError("missing source", file=file, field=f"{name}.source",
                             expected="where the value comes from (thesis table, data sheet, "
                                      "or 'assumed: <reason>')")
    if spec.kind == "text":
        _refuse_other_keys(node, ("text", "value", "source"), name, file)
        return str(node.get("text", node.get("value", ""))), source
    if spec.kind == "table":
        for k in ("x", "y"):
            if k not in node:
                raise TwinInputError(f"table without {k}", file=file, field=name,
                                     expected="x, x_unit, y, y_unit")
        _refuse_other_keys(node, ("x", "x_unit", "y", "y_unit", "source"), name, file)
        xu = _unit(node, "x_unit", spec.x_dim or "1", name, file)
        yu = _unit(node, "y_unit", spec.dim, name, file)
        x = units.to_si(_number_array(node["x"], f"{name}.x", file), xu)
        y = units.to_si(_number_array(node["y"], f"{name}.y", file), yu)
        if x.ndim != 1 or x.shape != y.shape or x.size < 2:
            raise TwinInputError(f"x has {x.size} points and y {y.size}", file=file,
                                 field=name, expected="two lists of equal length >= 2")
        if np.any(np.diff(x) <= 0):
            i = int(np.argmax(np.diff(x) <= 0))
            raise TwinInputError(f"x is not increasing at point {i + 1}", file=file,
                                 field=f"{name}.x", expected="strictly increasing x")
        if spec.monotone == "increasing" and np.any(np.diff(y) <= 0):
            i = int(np.argmax(np.diff(y) <= 0))
            raise TwinInputError(f"y is not increasing at point {i + 1}", file=file,
                                 field=f"{name}.y", expected="strictly increasing y")
        if spec.monotone == "nondecreasing" and np.any(np.diff(y) < 0):
            i = int(np.argmax(np.diff(y) < 0))
            raise TwinInputError(f"y decreases at point {i + 1}", file=file,
                                 field=f"{name}.y", expected="a non-decreasing table")
        if spec.x_min is not None or spec.x_max is not None:
            x_spec = Spec(spec.x_dim or "1", min=spec.x_min, max=spec.x_max, why=spec.x_why)
            _check_range(x, x_spec, f"{name}.x", file, xu)
        _check_range(y, spec, f"{name}.y", file, yu)
        return (x, y), source
    key = "values" if spec.kind == "list" else "value"
    if key not in node:
        raise TwinInputError(f"missing {key}", file=file, field=name,
                             expected=f"{key} = ... with unit")
    _refuse_other_keys(node, (key, "unit", "source"), name, file)
    unit = _unit(node, "unit", spec.dim, name, file)
    arr = units.to_si(_number_array(node[key], name, file), unit)
    if spec.kind == "scalar" and arr.ndim != 0:
        raise TwinInputError("a list where one number is needed", file=file, field=name,
                             expected="one number")
    _check_range(arr, spec, name, file, unit)
    return (float(arr) if arr.ndim == 0 else arr), source


def _refuse_other_keys(node: Mapping[str, Any], allowed: tuple[str, ...], name: str,
                       file: str) -> None:
    """A key an entry does not have is a typo or a misplaced setting (``{ value = 1,
    unit = "mm", min = 0 }``): it was ignored without a word."""
    other = [k for k in node if k not in allowed]
    if other:
        raise TwinInputError(f"unknown key {other[0]!r} in the entry", file=file,
                             field=f"{name}.{other[0]}", expected=", ".join(allowed))


def parse_params(doc: Mapping[str, Any], schema: Mapping[str, Spec], *, file: str,
                 name: str = "", text: str = "") -> ParamSet:
    """Check a parsed TOML document against ``schema``; values to SI. A file without any
    key of a table (``[fuel]`` for ``fuel.*``) is told the table is missing, with its keys,
    not only that its first key is."""
    meta = dict(doc.get("meta", {})) if isinstance(doc.get("meta", {}), Mapping) else {}
    flat = _flatten({k: v for k, v in doc.items() if k != "meta"}, file=file)
    unknown = sorted(set(flat) - set(schema))
    if unknown:
        close = ", ".join(sorted(schema)[:6])
        raise TwinInputError(f"unknown key {unknown[0]!r}", file=file, field=unknown[0],
                             expected=f"one of the known keys ({close}, ...)")
    values: dict[str, Any] = {}
    sources: dict[str, str] = {}
    for key, spec in schema.items():
        if key not in flat:
            if spec.required:
                _check_table_present(key, flat, schema, file)
                raise TwinInputError("missing parameter", file=file, field=key,
                                     expected=f"{spec.kind} of {spec.dim}")
            continue
        values[key], sources[key] = _parse_one(key, flat[key], spec, file)
    return ParamSet(name or meta.get("title", Path(file).stem), values, sources, file, text, meta)


def _check_table_present(key: str, flat: Mapping[str, Any], schema: Mapping[str, Spec],
                         file: str) -> None:
    """The missing ``key``'s table, if the file has none of its keys: named as missing with
    the keys it holds (an engine file written before ``[fuel]`` was added)."""
    table = key.rpartition(".")[0]
    if table and not any(k.startswith(f"{table}.") for k in flat):
        keys = ", ".join(k[len(table) + 1:] for k in schema if k.startswith(f"{table}."))
        raise TwinInputError("missing table", file=file, field=f"[{table}]",
                             expected=f"its parameters {keys}")


def read_input_text(path: str | Path, *, expected: str = "a file") -> str:
    """The text of an input file, or a TwinInputError naming it (missing, a directory,
    unreadable); ``expected``: what kind of file the path should name ("a TOML file")."""
    path = Path(path)
    try:
        return path.read_text()
    except FileNotFoundError:
        raise TwinInputError("file not found", file=path) from None
    except UnicodeDecodeError:
        raise TwinInputError("not a text file", file=path) from None
    except OSError as exc:
        # a folder (IsADirectoryError here, PermissionError on Windows): say so, not the
        # operating system's "cannot read (Is a directory)"
        if path.is_dir():
            raise TwinInputError("is a directory", file=path, expected=expected) from None
        raise TwinInputError(f"cannot read ({exc.strerror})", file=path) from None


def read_toml(path: str | Path) -> tuple[str, dict[str, Any]]:
    """Text and parsed document of a TOML input file (TwinInputError if it is not TOML)."""
    text = read_input_text(path, expected="a TOML file")
    try:
        return text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise TwinInputError(f"not valid TOML ({exc})", file=path) from None


def load_params(path: str | Path, schema: Mapping[str, Spec], name: str = "") -> ParamSet:
    """Read and check a parameter file (see module docstring)."""
    text, doc = read_toml(path)
    return parse_params(doc, schema, file=str(path), name=name, text=text)


#: how an override is written (see :func:`parse_overrides`)
OVERRIDE_FORM = '"VALUE UNIT" such as "-0.2 mm", or { value = ..., unit = "..." }'
_LEADING_NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def quantity_problem(text: str) -> tuple[str, str] | None:
    """What is wrong with a ``"VALUE UNIT"`` text that does not read as one, as (problem,
    expected); None if it is not one of the mistakes named here. A number glued to its unit
    (``-0.2mm``) is refused, not split: units such as ``1/s`` and ``1`` begin with a digit,
    so ``21/s`` could be 21 s^-1 or 2 of "1/s"; the space says where the number ends."""
    number = text.strip().partition(" ")[0]
    if number.startswith("\u2212"):  # copied from typeset text (the README's tables)
        return (f"{text!r} starts with a typographic minus (U+2212)",
                f"the ASCII minus: {'-' + text.strip()[1:]}")
    if number.lower().lstrip("+-") in ("nan", "inf", "infinity"):
        return (f"{text!r}: {number} is not finite",
                "a finite number and its unit, such as -0.2 mm")
    glued = _LEADING_NUMBER.match(number)
    if glued and units.is_unit(number[glued.end():]):
        spaced = f"{glued.group()} {number[glued.end():]}"
        return (f"{text!r} has no space between the number and its unit",
                f'"{spaced}": units such as 1/s begin with a digit, the space ends the number')
    return None


def parse_overrides(entries: Mapping[str, Any], schema: Mapping[str, Spec], *,
                    file: str | None, field: str, refused: Mapping[str, str] | None = None
                    ) -> dict[str, tuple[Any, str]]:
    """Parameter values that replace those of a parameter file, as a scenario gives them.

    ``entries`` are keyed as in the file (TOML nesting or dotted keys: ``fc.preload_shift``);
    each value is ``"VALUE UNIT"`` (a bare number for a dimensionless parameter), or an
    inline table as in a parameter file (``value``/``unit``, or ``x``/``x_unit``/``y``/
    ``y_unit`` for a table; ``source`` optional). Checked against ``schema`` like the file
    itself (unit, sign, range, monotone table). ``refused``: keys that must be set elsewhere,
    with where. Returns key -> (SI value, source); the source names ``file`` and ``field``.
    Errors are one :class:`TwinInputError` naming ``file`` and ``field.<key>`` (``file``
    None and ``field`` "": values from a command line, named by their key alone)."""
    out: dict[str, tuple[Any, str]] = {}
    for key, node in _flatten(entries, file=file, field=field).items():
        name = f"{field}.{key}" if field else key
        spec = schema.get(key)
        if spec is None:
            raise TwinInputError(f"unknown parameter {key!r}", file=file, field=name,
                                 expected=f"a key of the parameter file ({_some_keys(schema)})")
        if refused and key in refused:
            raise TwinInputError("is set elsewhere", file=file, field=name,
                                 expected=refused[key])
        if spec.kind == "text":  # frame and joint names: checked against the URDF there
            raise TwinInputError("is a name, not a value an override can change", file=file,
                                 field=name, expected="a number with its unit (change names "
                                                      "in the file itself)")
        source = f"override: {name}" + (f" of {Path(file).name}" if file else "")
        value, given = _parse_one(name, _override_node(node, spec, name, file or "", source),
                                  spec, file or "")
        out[key] = (value, source if given == source else f"{given} ({source})")
    return out


def _some_keys(schema: Mapping[str, Spec]) -> str:
    keys = sorted(k for k, s in schema.items() if s.kind == "scalar")
    return ", ".join(keys[:4]) + ", ..."


def _override_node(node: Any, spec: Spec, name: str, file: str, source: str
                   ) -> dict[str, Any]:
    """An override as the inline table of a parameter file (``_parse_one``'s input)."""
    if isinstance(node, Mapping):
        return {"source": source, **node}
    if spec.kind != "scalar":
        raise TwinInputError(f"{node!r} for a {spec.kind}", file=file, field=name,
                             expected="an inline table as in the parameter file")
    if _only_numbers(node) and spec.dim == "1":
        return {"value": node, "unit": "1", "source": source}
    if not isinstance(node, str):
        raise TwinInputError(f"{node!r} has no unit", file=file, field=name,
                             expected=OVERRIDE_FORM)
    problem = quantity_problem(node)
    if problem:
        raise TwinInputError(problem[0], file=file, field=name, expected=problem[1])
    number, _, unit = node.strip().partition(" ")
    try:
        value = float(number)
    except ValueError:
        raise TwinInputError(f"{node!r} is not a number and a unit", file=file, field=name,
                             expected=OVERRIDE_FORM) from None
    unit = unit.strip() or ("1" if spec.dim == "1" else "")
    if not unit:
        raise TwinInputError(f"{node!r} has no unit", file=file, field=name,
                             expected=_expect_unit(spec.dim))
    try:
        _unit({"unit": unit}, "unit", spec.dim, name, file)
    except TwinInputError as exc:  # the unit is part of the value here, not a .unit key
        raise TwinInputError(exc.problem, file=file, field=name, expected=exc.expected) from None
    return {"value": value, "unit": unit, "source": source}
