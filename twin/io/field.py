"""Field logs: measured machine logs (CSV or MCAP) turned into SI channels with canonical names.

The documented format (DESIGN.md section 4) is one row per sample, ``time_s`` first and the
unit in every column name::

    time_s,engine_speed_rpm,p_pump_bar,p_ls_bar,swash_deg,q_pump_lpm,pilot_bucket_a_bar

A column name is ``<canonical>_<unit>`` (``q_pump_lpm``, ``q_pump_l_min``) or
``<name> [<unit>]`` / ``<name> (<unit>)`` (``p_pump [MPa]``). Units understood in the
``_<unit>`` suffix (any case): bar, Pa, kPa, MPa, psi, lpm, l_min, deg, rad, rpm, r_min,
pct/percent, s, ms, mm, m, mm_s, m_s, rad_s, deg_s, N, kN, Nm, degC, Hz, m3_s/m3s, m3, J, kJ,
W, kW (the run log's SI names such as ``p_s_pa`` parse too); in brackets, any unit of
:mod:`twin.units` (``l/min``, ``r/min``, ``%``...) plus ``1/min`` and ``U/min`` (= r/min).

Other loggers' column names go through a *mapping file* (TOML)::

    [columns]
    "Zeit [ms]" = "time"                 # unit from the header's brackets
    "Pump P [MPa]" = "p_pump"            # idem
    "Pumpe LS" = "p_ls_bar"              # unit in the canonical name
    "Swash" = { channel = "swash", unit = "deg" }
    "P boom ext" = { channel = "p_boom_ext", unit = "bar", range = [0, 400] }

    [format]                             # optional
    delimiter = ";"                      # default: guessed from the header line
    decimal = ","                        # default: "." (guessed "," for ';' / tab files)

With a mapping, columns it does not name are not imported, and the report lists them.
``range`` gives the sensor's full scale (in the column's unit): flat runs at either end
are reported as clipped. Without it, flat runs at the channel's largest value, or at its
smallest value when that is not zero (zero is a pressure sensor at rest), are.

Nothing is dropped silently: every row without a time stamp, out-of-order or duplicated
time stamp, gap, irregular interval, missing or non-numeric value, clipped run and missing
expected channel is counted in the :class:`ImportReport`, with the row numbers
(1-based line numbers of the CSV file, header = line 1; for MCAP, 1-based sample index).
Handling: rows without a time are left out; rows out of time order are sorted (stably);
of samples sharing one time stamp the first is kept; NaN and non-numeric values stay NaN;
clipped samples stay in the data but are flagged (:meth:`FieldLog.valid` is False for
them), so that comparisons leave them out. Gaps stay gaps: :attr:`FieldLog.max_interval`
tells consumers not to interpolate across them.

A twin run log (MCAP without ``/field/`` topics) is read through the channel table: each
canonical channel from its ``run`` field, in the log's own unit, the other fields left out,
and no clipping check (simulated channels have no sensor rails; ``FieldLog.simulated``).

Channels are stored in SI (:class:`twin.results.TimeSeries`), under canonical names
(``p_pump``, ``swash``, ``engine_speed``, ``pilot_bucket_a``...; the table is
``twin/data/field_channels.toml``). The raw column names and units are kept.
Replay pulls a channel by canonical name: ``log.interpolator("pilot_bucket_a")(t)``.

The input file is only ever opened for reading.
"""

from __future__ import annotations

import csv
import functools
import io
import math
import re
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from twin import units
from twin.errors import TwinInputError
from twin.params import read_toml
from twin.resources import data_path
from twin.results import TimeSeries

MCAP_MAGIC = b"\x89MCAP0\r\n"

#: Largest time stamp (s, either sign) of a field log: ~285 years, what a time in nanoseconds
#: holds in MCAP (uint64 from the log's start) and in the viewer (int64); Unix time in s fits.
#: 1e300 s stopped twin import -o with a traceback and gave the viewer null time stamps.
MAX_TIME_S = 9e9
#: An interval longer than this many median intervals is a gap (not interpolated across).
GAP_FACTOR = 5.0
#: An interval differing from the median by more than this fraction is irregular.
IRREGULAR_FRACTION = 0.01
#: A flat run at a rail must last at least this many samples to count as clipping.
CLIP_MIN_SAMPLES = 5
#: At most this many row numbers per issue in text and JSON output (the count is exact).
ROWS_SHOWN = 20

#: Unit suffixes after "_" in a column name -> unit of twin.units (case-insensitive).
SUFFIX_UNITS = {
    "bar": "bar", "pa": "Pa", "kpa": "kPa", "mpa": "MPa", "psi": "psi",
    "lpm": "l/min", "l_min": "l/min", "deg": "deg", "rad": "rad",
    "rpm": "rpm", "r_min": "r/min", "pct": "%", "percent": "%",
    "s": "s", "ms": "ms", "mm": "mm", "m": "m",
    "mm_s": "mm/s", "m_s": "m/s", "rad_s": "rad/s", "deg_s": "deg/s",
    "n": "N", "kn": "kN", "nm": "N*m", "degc": "degC", "hz": "Hz", "m3_s": "m3/s",
    "m3s": "m3/s", "m3": "m3", "j": "J", "kj": "kJ", "w": "W", "kw": "kW",
}
#: Extra spellings accepted inside brackets.
BRACKET_ALIASES = {"1/min": "r/min", "U/min": "r/min", "l/m": "l/min", "°": "deg",
                   "-": "1", "": "1"}
#: SI unit stored for each dimension.
SI_UNIT = {"pressure": "Pa", "angle": "rad", "angular_speed": "rad/s", "flow": "m3/s",
           "length": "m", "time": "s", "1": "1", "force": "N", "torque": "N*m",
           "speed": "m/s", "temperature": "K", "frequency": "Hz", "power": "W",
           "energy": "J", "mass": "kg", "volume": "m3", "area": "m2"}

TIME = "time"


# --------------------------------------------------------------------------- channel table

@dataclass(frozen=True)
class ChannelInfo:
    """One canonical field channel (``twin/data/field_channels.toml``)."""

    name: str
    dimension: str
    group: str
    expected: bool
    run: str | None  # "<topic>/<field>" in a twin run log
    doc: str

    @property
    def run_topic(self) -> str | None:
        return self.run.rsplit("/", 1)[0] if self.run else None

    @property
    def run_field(self) -> str | None:
        return self.run.rsplit("/", 1)[1] if self.run else None


@functools.cache
def channel_table() -> dict[str, ChannelInfo]:
    """The canonical channel names, their dimensions, groups and run-log fields."""
    path = data_path("field_channels.toml")
    raw = tomllib.loads(path.read_text())
    out = {}
    for name, entry in raw["channels"].items():
        out[name] = ChannelInfo(name=name, dimension=entry["dimension"],
                                group=entry.get("group", "other"),
                                expected=bool(entry.get("expected", False)),
                                run=entry.get("run"), doc=entry.get("doc", ""))
    return out


def expected_channels() -> list[str]:
    """Channels the ES 850 ZT field test carried (thesis Table 6.9)."""
    return [c.name for c in channel_table().values() if c.expected]


# --------------------------------------------------------------------------- report

@dataclass
class Issue:
    """One kind of problem found in a log, on one channel (or on the time base)."""

    kind: str  # see ImportReport.KINDS
    channel: str | None
    count: int
    rows: list[int]
    detail: str = ""

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"kind": self.kind, "channel": self.channel,
                               "count": self.count, "rows": self.rows[:ROWS_SHOWN]}
        if len(self.rows) > ROWS_SHOWN:
            out["rows_truncated"] = True
        if self.detail:
            out["detail"] = self.detail
        return out


@dataclass
class ImportReport:
    """What an import found and did, issue by issue, with counts and row numbers."""

    KINDS = {
        "no_time": "rows without a time stamp (left out)",
        "non_monotonic": "rows whose time is earlier than a previous row's (sorted)",
        "duplicate_time": "rows repeating a time stamp (first kept, these left out)",
        "gap": "intervals longer than 5 median intervals (not interpolated across; "
               "row: the first after the gap)",
        "irregular": "intervals differing from the median by more than 1 % (row: the one "
                     "ending the interval)",
        "nan": "empty, NaN or infinite values (kept as NaN)",
        "non_numeric": "values that are not numbers (kept as NaN)",
        "short_row": "rows with fewer cells than the header (missing cells NaN)",
        "long_row": "rows with more cells than the header (extra cells ignored)",
        "clipped": "flat runs at a sensor rail (flagged, left out of comparisons)",
        "missing_channel": "expected channels (thesis Table 6.9) not in the log",
        "empty_channel": "channels without a single numeric value",
        "ignored_column": "columns not named in the mapping (not imported)",
        "unknown_channel": "channels not in the canonical table (imported as named)",
    }

    source: str
    rows_read: int = 0
    samples: int = 0
    t_start_s: float = math.nan
    t_end_s: float = math.nan
    dt_median_s: float = math.nan
    dt_min_s: float = math.nan
    dt_max_s: float = math.nan
    channels: dict[str, str] = field(default_factory=dict)  # canonical -> raw column
    issues: list[Issue] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def add(self, kind: str, rows: Sequence[int], channel: str | None = None,
            detail: str = "", count: int | None = None) -> None:
        rows = sorted(int(r) for r in rows)
        n = len(rows) if count is None else count
        if n:
            self.issues.append(Issue(kind, channel, n, rows, detail))

    def counts(self) -> dict[str, int]:
        """Issue kind -> total count over all channels."""
        out: dict[str, int] = {}
        for issue in self.issues:
            out[issue.kind] = out.get(issue.kind, 0) + issue.count
        return out

    def of(self, kind: str, channel: str | None = None) -> list[Issue]:
        return [i for i in self.issues if i.kind == kind and (channel is None
                                                               or i.channel == channel)]

    def to_dict(self) -> dict[str, Any]:
        return {"source": self.source, "rows_read": self.rows_read, "samples": self.samples,
                "t_start_s": self.t_start_s, "t_end_s": self.t_end_s,
                "dt_median_ms": self.dt_median_s * 1e3, "dt_min_ms": self.dt_min_s * 1e3,
                "dt_max_ms": self.dt_max_s * 1e3, "channels": self.channels,
                "counts": self.counts(), "issues": [i.to_dict() for i in self.issues],
                "notes": self.notes}

    def lines(self) -> list[str]:
        """The report as text lines, for the CLI."""
        out = [f"{self.source}: {self.rows_read} rows, {self.samples} samples, "
               f"t = {self.t_start_s:.3f} .. {self.t_end_s:.3f} s, "
               f"dt = {self.dt_median_s * 1e3:.3g} ms median "
               f"({self.dt_min_s * 1e3:.3g} .. {self.dt_max_s * 1e3:.3g} ms)"]
        out.append("channels: " + ", ".join(f"{k} <- {v!r}" for k, v in self.channels.items()))
        if not self.issues:
            out.append("issues: none")
        for issue in self.issues:
            rows = ", ".join(str(r) for r in issue.rows[:ROWS_SHOWN])
            more = ", ..." if len(issue.rows) > ROWS_SHOWN else ""
            rows = f"; rows {rows}{more}" if rows else ""
            where = f" [{issue.channel}]" if issue.channel else ""
            detail = f" ({issue.detail})" if issue.detail else ""
            out.append(f"  {issue.kind}{where}: {issue.count} - {self.KINDS[issue.kind]}"
                       f"{detail}{rows}")
        out.extend(f"note: {n}" for n in self.notes)
        return out


# --------------------------------------------------------------------------- the log

@dataclass
class FieldLog:
    """A measured log: SI channels under canonical names, with the import report.

    ``series`` holds every channel on one time base (s); ``suspect`` flags samples that
    must not be trusted (clipped); ``raw_columns``/``raw_units`` keep what the file said;
    ``rows`` the row number of every sample (as in the report), to name a row in errors;
    ``simulated`` True for the channels of a twin run log (no sensors: no clipping check).
    """

    source: str
    series: TimeSeries
    raw_columns: dict[str, str]
    raw_units: dict[str, str]
    suspect: dict[str, np.ndarray]
    report: ImportReport
    gaps: list[tuple[float, float]] = field(default_factory=list)  # (t_before, t_after), s
    rows: np.ndarray | None = None
    simulated: bool = False

    @property
    def time(self) -> np.ndarray:
        return self.series.time

    @property
    def names(self) -> list[str]:
        return list(self.series.channels)

    def __contains__(self, name: str) -> bool:
        return name in self.series

    @property
    def max_interval(self) -> float:
        """Longest interval (s) across which values may be interpolated (shorter than a gap)."""
        return GAP_FACTOR * self.report.dt_median_s

    def values(self, name: str) -> np.ndarray:
        """Channel ``name`` in SI (NaN where the log had no value)."""
        self._require(name)
        return self.series[name]

    def unit(self, name: str) -> str:
        """SI unit of channel ``name``."""
        self._require(name)
        return self.series.unit(name)

    @property
    def pilots(self) -> list[str]:
        """The valve pilot-pressure channels (``pilot_<section>_<a|b>``), for replay."""
        return [n for n in self.names if n.startswith("pilot_")]

    def valid(self, name: str) -> np.ndarray:
        """True where channel ``name`` has a finite, unflagged value."""
        values = self.values(name)
        return np.isfinite(values) & ~self.suspect.get(name, np.zeros(values.shape, bool))

    def signal(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(time s, SI values) of the valid samples of ``name``."""
        ok = self.valid(name)
        return self.time[ok], self.values(name)[ok]

    def interpolator(self, name: str) -> Callable[[Any], Any]:
        """f(t) -> SI value of ``name``: linear between valid samples, end values held.

        Inside a gap the value is interpolated linearly too; check ``gaps`` where that
        matters. Meant for replay (pilot pressures, engine speed).
        """
        t, y = self.signal(name)
        if t.size == 0:
            raise TwinInputError("channel has no valid samples", file=self.source, field=name)

        def at(time: Any) -> Any:
            out = np.interp(time, t, y)
            return float(out) if np.ndim(out) == 0 else out

        return at

    def _require(self, name: str) -> None:
        if name not in self.series:
            raise TwinInputError(f"no channel {name!r} in the field log", file=self.source,
                                 expected="one of " + ", ".join(self.names))


# --------------------------------------------------------------------------- names, units

class _NameError(ValueError):
    """A column name that cannot be understood (turned into TwinInputError by callers)."""


_BRACKET = re.compile(r"^(?P<name>.*?)\s*[\[(]\s*(?P<unit>[^\])]*?)\s*[\])]\s*$")


def canonical(text: str) -> str:
    """A column name as an identifier: lower case, runs of other characters -> '_',
    ``c_`` before a leading digit."""
    name = re.sub(r"[^0-9a-z]+", "_", text.strip().lower()).strip("_")
    return f"c_{name}" if name[:1].isdigit() else name


def bracket_unit(header: str) -> str | None:
    """The unit in ``name [unit]`` / ``name (unit)``, as a unit of twin.units, or None."""
    match = _BRACKET.match(header.strip())
    if not match:
        return None
    return normalise_unit(match.group("unit"))


def normalise_unit(text: str) -> str:
    """A unit as written by a logger -> a unit string of :mod:`twin.units`."""
    text = text.strip()
    text = BRACKET_ALIASES.get(text, text)
    if units.is_unit(text):
        return text
    folded = [u for u in units.known_units() if u.lower() == text.lower()]
    if len(folded) == 1:
        return folded[0]
    raise _NameError(f"unit {text!r} not understood")


def parse_column(header: str) -> tuple[str, str]:
    """``"p_pump_bar" -> ("p_pump", "bar")``; ``"Pump P [MPa]" -> ("pump_p", "MPa")``.

    Raises ``_NameError`` when no unit can be read.
    """
    match = _BRACKET.match(header.strip())
    if match:
        name = canonical(match.group("name"))
        if not name:
            raise _NameError("no name before the unit")
        return name, normalise_unit(match.group("unit"))
    name = canonical(header)
    tokens = name.split("_")
    for n_tokens in (2, 1):
        if len(tokens) > n_tokens:
            suffix = "_".join(tokens[-n_tokens:])
            if suffix in SUFFIX_UNITS:
                return "_".join(tokens[:-n_tokens]), SUFFIX_UNITS[suffix]
    if tokens and tokens[-1] and len(tokens) > 1:
        raise _NameError(f"no unit in the column name ({tokens[-1]!r} is not a unit)")
    raise _NameError("no unit in the column name")


def _unit_help() -> str:
    return ("a column name like p_pump_bar or 'p_pump [bar]' with a unit among "
            + ", ".join(sorted(set(SUFFIX_UNITS))))


# --------------------------------------------------------------------------- mapping file

@dataclass(frozen=True)
class MappedColumn:
    channel: str  # canonical name, or "time"
    unit: str | None  # None: from the header's brackets
    rail: tuple[float, float] | None = None  # sensor full scale, in ``unit``


@dataclass
class Mapping:
    """A mapping file: other loggers' column names -> canonical names and units."""

    path: str
    columns: dict[str, MappedColumn]
    delimiter: str | None = None
    decimal: str | None = None


def load_mapping(path: str | Path) -> Mapping:
    """Read a mapping file (TOML, see the module docstring)."""
    path = Path(path)
    where = str(path)
    _, raw = read_toml(path)  # missing, a directory, unreadable, not TOML: one line
    unknown = set(raw) - {"columns", "format"}
    if unknown:
        raise TwinInputError(f"unknown section {sorted(unknown)[0]!r}", file=where,
                             expected="[columns] and [format]")
    if not isinstance(raw.get("columns"), dict) or not raw["columns"]:
        raise TwinInputError("no [columns] table", file=where,
                             expected='[columns] with entries like "Pump P [MPa]" = "p_pump"')
    columns = {col: _mapped_column(col, spec, where) for col, spec in raw["columns"].items()}
    fmt = raw.get("format", {})
    bad = set(fmt) - {"delimiter", "decimal"}
    if bad:
        raise TwinInputError(f"unknown key {sorted(bad)[0]!r}", file=where,
                             field="format", expected="delimiter, decimal")
    decimal = fmt.get("decimal")
    if decimal not in (None, ".", ","):
        raise TwinInputError(f"decimal {decimal!r}", file=where, field="format.decimal",
                             expected='"." or ","')
    delimiter = fmt.get("delimiter")
    if delimiter is not None and (not isinstance(delimiter, str) or len(delimiter) != 1):
        raise TwinInputError(f"delimiter {delimiter!r}", file=where, field="format.delimiter",
                             expected="one character")
    return Mapping(where, columns, delimiter, decimal)


def _mapped_column(col: str, spec: Any, where: str) -> MappedColumn:
    field_name = f"columns.{col!r}"
    if isinstance(spec, str):
        spec = {"channel": spec}
    if not isinstance(spec, dict) or "channel" not in spec:
        raise TwinInputError("entry not understood", file=where, field=field_name,
                             expected='"canonical" or { channel = "...", unit = "..." }')
    bad = set(spec) - {"channel", "unit", "range"}
    if bad:
        raise TwinInputError(f"unknown key {sorted(bad)[0]!r}", file=where, field=field_name,
                             expected="channel, unit, range")
    target, unit = str(spec["channel"]), spec.get("unit")
    try:
        if unit is not None:
            unit = normalise_unit(str(unit))
            name = canonical(target)
        elif canonical(target) == TIME:
            name = TIME
        else:
            try:
                name, unit = parse_column(target)
            except _NameError:
                name = canonical(target)  # unit comes from the header's brackets
    except _NameError as exc:
        raise TwinInputError(str(exc), file=where, field=field_name,
                             expected="a unit of twin.units") from None
    rail = spec.get("range")
    if rail is not None:
        # an infinite end put every sample "at the rail" (all flagged clipped), NaN none
        if (not isinstance(rail, list) or len(rail) != 2
                or not all(isinstance(v, int | float) and not isinstance(v, bool)
                           and math.isfinite(v) for v in rail) or rail[0] >= rail[1]):
            raise TwinInputError(f"range {rail!r}", file=where, field=field_name,
                                 expected="[low, high], finite numbers with low < high")
        rail = (float(rail[0]), float(rail[1]))
    return MappedColumn(name, unit, rail)


# --------------------------------------------------------------------------- reading

@dataclass
class _Table:
    """Columns as read, before the time base is cleaned: raw header -> values in file units."""

    headers: list[str]
    values: list[np.ndarray]
    rows: np.ndarray  # row number of each sample
    report: ImportReport
    #: True for a twin run log: simulated channels have no sensor rails (a plateau of a
    #: pilot pressure is not clipping)
    simulated: bool = False


@dataclass(frozen=True)
class _Column:
    header: str
    name: str  # canonical (or "time")
    unit: str  # as in the file
    rail: tuple[float, float] | None


def read_field_log(path: str | Path, mapping: str | Path | Mapping | None = None) -> FieldLog:
    """Import a field log (CSV or MCAP) into SI channels with canonical names.

    Raises :class:`TwinInputError` (one line naming the file, column or row) for an empty
    file, a file that is neither CSV nor MCAP, no time column, a unit that cannot be read,
    a unit of the wrong dimension for a canonical channel, a mapped column that is absent,
    or fewer than two samples with a time stamp. Everything else is reported.
    """
    path = Path(path)
    where = str(path)
    if isinstance(mapping, str | Path):
        mapping = load_mapping(mapping)
    if not path.exists():
        raise TwinInputError("file not found", file=where)
    if path.is_dir():
        raise TwinInputError("is a directory", file=where, expected="a CSV or MCAP file")
    data = path.read_bytes()
    if not data.strip():
        raise TwinInputError("empty file", file=where, expected="a CSV or MCAP field log")
    if not data.startswith(MCAP_MAGIC):
        _refuse_mcap_name_without_magic(path)
        return _build(where, _read_csv_table(where, _decode_text(where, data), mapping),
                      mapping)
    table, metadata = _read_mcap_table(where, data)
    if mapping is not None or FIELD_META + "channels" not in metadata:
        return _build(where, table, mapping)
    return _restore_field_log(where, table, metadata)


def _refuse_mcap_name_without_magic(path: Path) -> None:
    """A ``.mcap`` name on a file that is not MCAP (a CSV renamed, a broken copy): reading
    it as CSV would import whatever parses, or fail on a column, far from the cause."""
    if path.suffix.lower() == ".mcap":
        raise TwinInputError("not an MCAP file (no MCAP magic at the start)", file=path,
                             expected="an MCAP file, starting with the MCAP magic "
                                      "(\\x89MCAP0 and CR LF); a CSV log named .csv")


def _restore_field_log(where: str, table: _Table, metadata: dict[str, str]) -> FieldLog:
    """A field log written by :func:`write_field_mcap`: names, raw names, flags back."""
    import json

    try:
        channels = json.loads(metadata[FIELD_META + "channels"])
        suspect = json.loads(metadata.get(FIELD_META + "suspect", "{}"))
        origin = float(metadata.get(FIELD_META + "time_origin_s", "0"))
        columns = {c["field"]: MappedColumn(name, c["unit"]) for name, c in channels.items()}
    except (ValueError, KeyError, TypeError) as exc:
        raise TwinInputError(f"field-log metadata not understood ({exc})", file=where,
                             field=FIELD_META + "channels") from None
    order = [0] + [table.headers.index(c["field"]) for c in channels.values()
                   if c["field"] in table.headers]  # the original column order
    table.headers = [table.headers[i] for i in order]
    table.values = [table.values[i] for i in order]
    table.values[0] = table.values[0] + origin
    table.simulated = metadata.get(FIELD_META + "simulated") == "true"
    log = _build(where, table, Mapping(where, columns))
    for name, c in channels.items():
        log.raw_columns[name], log.raw_units[name] = c["raw_column"], c["raw_unit"]
        flagged = np.zeros(log.time.shape, bool)
        for first, last in suspect.get(name, []):
            flagged[first:last + 1] = True
        extra = flagged & ~log.suspect[name]
        if extra.any():
            log.report.add("clipped", table.rows[extra], channel=name,
                           detail="flagged when first imported")
            log.suspect[name] |= flagged
    log.report.channels = dict(log.raw_columns)
    log.report.notes.append(f"written by twin import from {metadata.get(FIELD_META + 'source')}"
                            "; row numbers here are sample indices")
    return log


def _decode_text(where: str, data: bytes) -> str:
    if b"\x00" in data[:65536]:
        raise TwinInputError("not a CSV or MCAP file (binary content)", file=where)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    controls = sum(1 for ch in text[:65536] if ord(ch) < 32 and ch not in "\t\r\n")
    if controls > 0.01 * min(len(text), 65536):
        raise TwinInputError("not a CSV or MCAP file (binary content)", file=where)
    return text


def _guess_delimiter(header_line: str) -> str:
    counts = {d: header_line.count(d) for d in (",", ";", "\t")}
    best = max(counts, key=lambda d: counts[d])
    return best if counts[best] else ","


def _read_csv_table(where: str, text: str, mapping: Mapping | None) -> _Table:
    lines = text.splitlines()
    header_index = next((i for i, line in enumerate(lines)
                         if line.strip() and not line.lstrip().startswith("#")), None)
    if header_index is None:
        raise TwinInputError("empty file (no header line)", file=where)
    delimiter = (mapping.delimiter if mapping and mapping.delimiter
                 else _guess_delimiter(lines[header_index]))
    decimal = mapping.decimal if mapping and mapping.decimal else None
    reader = csv.reader(io.StringIO("\n".join(lines[header_index:])), delimiter=delimiter)
    headers = [h.strip() for h in next(reader)]
    if len(set(headers)) != len(headers):
        dup = next(h for h in headers if headers.count(h) > 1)
        raise TwinInputError("column appears twice", file=where, field=f"column {dup!r}")
    report = ImportReport(source=where)
    cells: list[list[str]] = []
    rows: list[int] = []
    short, long_ = [], []
    for record in reader:
        line_no = header_index + reader.line_num
        if not record or not "".join(record).strip() or record[0].lstrip().startswith("#"):
            continue
        if len(record) < len(headers):
            short.append(line_no)
            record = record + [""] * (len(headers) - len(record))
        elif len(record) > len(headers):
            long_.append(line_no)
            record = record[: len(headers)]
        cells.append(record)
        rows.append(line_no)
    report.rows_read = len(rows)
    if not rows:
        raise TwinInputError("no data rows after the header", file=where)
    report.add("short_row", short)
    report.add("long_row", long_)
    if decimal is None:
        decimal = "," if delimiter != "," and _looks_decimal_comma(cells) else "."
        if decimal == ",":
            report.notes.append("decimal comma assumed (numbers like 1,5)")
    row_numbers = np.asarray(rows)
    columns = [_parse_cells([r[j] for r in cells], decimal, row_numbers, headers[j], report)
               for j in range(len(headers))]
    return _Table(headers, columns, row_numbers, report)


def _looks_decimal_comma(cells: list[list[str]]) -> bool:
    sample = [c for row in cells[:50] for c in row if c.strip()]
    return any(re.fullmatch(r"-?\d+,\d+", c.strip()) for c in sample)


def _parse_cells(texts: list[str], decimal: str, rows: np.ndarray, header: str,
                 report: ImportReport) -> np.ndarray:
    """Cells -> floats; empty -> NaN (reported later as nan), text -> NaN (reported now)."""
    if decimal == ",":
        texts = [t.replace(",", ".") for t in texts]
    stripped = [t.strip() for t in texts]
    try:
        return np.asarray([t if t else "nan" for t in stripped], dtype=float)
    except ValueError:
        pass
    out = np.empty(len(stripped))
    bad = []
    for i, t in enumerate(stripped):
        try:
            out[i] = float(t) if t else math.nan
        except ValueError:
            out[i] = math.nan
            bad.append(int(rows[i]))
    report.add("non_numeric", bad, channel=header)
    return out


def _read_mcap_table(where: str, data: bytes) -> tuple[_Table, dict[str, str]]:
    """An MCAP field log: every numeric field of every topic is a column (log time = time).

    Topics written by ``twin import`` (``/field/...``) are read alone when present; of a
    twin run log, the channels of the channel table (:func:`_run_log_topics`). Message
    fields follow the column-name rules (``p_pump_bar``, ``p_pump_pa``); a field name seen
    on two topics becomes ``<topic>/<field>``. Protobuf and JSON messages are read.
    Returns the table and the ``twin`` metadata record (empty if none).
    """
    run_log = False
    twin_log = _read_twin_log(where)
    if twin_log is not None:
        topics, metadata, run_log = twin_log
    else:
        try:
            topics, metadata = _read_mcap(data)
        except Exception as exc:  # the mcap library raises many types for a corrupt file
            raise TwinInputError(f"unreadable MCAP ({type(exc).__name__}: {exc})",
                                 file=where) from None
    field_topics = {k: v for k, v in topics.items() if k.startswith(FIELD_TOPIC_PREFIX)}
    topics = field_topics or topics
    if not topics:
        raise TwinInputError("MCAP file without numeric messages", file=where,
                             expected="topics whose messages carry fields like p_pump_bar")
    report = ImportReport(source=where)
    if run_log:
        report.notes.append("a twin run log: its channels taken from the run-log fields "
                            "named in twin/data/field_channels.toml (run = ...), other "
                            "fields left out, no clipping check (simulated: no sensor rails)")
    times = np.unique(np.concatenate([tt for tt, _ in topics.values()]))
    seen: dict[str, int] = {}
    for _, fields in topics.values():
        for name in fields:
            seen[name] = seen.get(name, 0) + 1
    headers, columns = ["time_s"], [times]
    for topic, (tt, fields) in topics.items():
        index = np.searchsorted(times, tt)
        for name, vals in fields.items():
            column = np.full(times.shape, math.nan)
            column[index] = vals
            headers.append(name if seen[name] == 1 else f"{topic}/{name}")
            columns.append(column)
    if any(tt.size != times.size for tt, _ in topics.values()):
        report.notes.append("topics with different sample times merged on the union of "
                            "their times (a topic without a sample at a time gives NaN)")
    report.rows_read = int(times.size)
    table = _Table(headers, columns, np.arange(1, times.size + 1), report,
                   simulated=run_log)
    return table, metadata.get("twin", {})


_Topics = dict[str, tuple[np.ndarray, dict[str, np.ndarray]]]


def _read_twin_log(where: str) -> tuple[_Topics, dict[str, dict[str, str]], bool] | None:
    """A log written by twin (run-log writer), read with :class:`twin.io.reader.RunLog`,
    and whether it was read as a run log (:func:`_run_log_topics`); None if it is not
    one (then the generic reader tries)."""
    from twin.io.reader import RunLog

    try:
        log = RunLog.open(where)
    except TwinInputError:
        return None
    field_topics = [t for t in log.topics if t.startswith(FIELD_TOPIC_PREFIX)]
    if not field_topics:  # a run log: its fields are named by topic, not by channel
        topics = _run_log_topics(log)
        if topics:
            return topics, log.metadata_records, True
    topics = {}
    for topic, series in log.load(field_topics or list(log.topics)).items():
        fields = {n: series[n] for n in series if series[n].ndim == 1}
        if fields and series.time.size:
            topics[topic] = (series.time, fields)
    return topics, log.metadata_records, False


def _run_log_topics(log: Any) -> _Topics:
    """The canonical channels of a twin run log (:class:`twin.io.reader.RunLog`), each
    column named ``"<channel> [<unit>]"`` in the log's own unit; read generically its
    fields would give other names (``p_s_pa``: ``p_s``) and clash (``fill_m3`` and
    ``fill_ratio``, one name ``fill``)."""
    located: dict[str, list[ChannelInfo]] = {}
    for info in channel_table().values():
        topic = log.topics.get(info.run_topic) if info.run else None
        if topic is not None and info.run_field in topic.names:
            located.setdefault(info.run_topic, []).append(info)
    topics = {}
    for topic, series in (log.load(list(located)) if located else {}).items():
        fields = {f"{i.name} [{series.unit(i.run_field)}]": series[i.run_field]
                  for i in located[topic] if series[i.run_field].ndim == 1}
        if fields and series.time.size:
            topics[topic] = (series.time, fields)
    return topics


def _read_mcap(data: bytes) -> tuple[dict[str, tuple[np.ndarray, dict[str, np.ndarray]]],
                                     dict[str, dict[str, str]]]:
    """(topic -> (log times s, {field: values}) for the scalar numeric fields of its
    messages, metadata record name -> its key/value pairs)."""
    import json

    from mcap.decoder import DecoderFactory as McapDecoderFactory
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory

    class JsonDecoderFactory(McapDecoderFactory):
        def decoder_for(self, message_encoding, schema):  # noqa: ANN001, ANN201
            return json.loads if message_encoding == "json" else None

    stream = io.BytesIO(data)
    reader = make_reader(stream,
                         decoder_factories=[ProtobufDecoderFactory(), JsonDecoderFactory()])
    times: dict[str, list[float]] = {}
    values: dict[str, dict[str, list[float]]] = {}
    for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
        scalars = _scalar_fields(decoded)
        if not scalars:
            continue
        topic = channel.topic
        n = len(times.setdefault(topic, []))
        times[topic].append(message.log_time * 1e-9)
        fields = values.setdefault(topic, {})
        for name, v in scalars.items():
            fields.setdefault(name, [math.nan] * n).append(v)
        for column in fields.values():
            if len(column) == n:
                column.append(math.nan)  # field absent from this message
    stream.seek(0)
    metadata = {m.name: dict(m.metadata) for m in make_reader(stream).iter_metadata()}
    topics = {topic: (np.asarray(times[topic]),
                      {k: np.asarray(v, dtype=float) for k, v in values[topic].items()})
              for topic in times}
    return topics, metadata


def _scalar_fields(decoded: Any) -> dict[str, float]:
    """Scalar numeric fields of a decoded protobuf message or JSON object."""
    if isinstance(decoded, dict):
        return {k: float(v) for k, v in decoded.items()
                if isinstance(v, int | float) and not isinstance(v, bool)}
    descriptor = getattr(decoded, "DESCRIPTOR", None)
    if descriptor is None:
        return {}
    numeric = {1, 2, 3, 4, 5, 6, 7, 13, 15, 16, 17, 18}  # FieldDescriptor.TYPE_* numbers
    out = {}
    for f in descriptor.fields:
        repeated = getattr(f, "is_repeated", None)
        repeated = repeated if repeated is not None else f.label == f.LABEL_REPEATED
        if f.type in numeric and not repeated:
            out[f.name] = float(getattr(decoded, f.name))
    return out


def _resolve_columns(where: str, table: _Table, mapping: Mapping | None) -> list[_Column]:
    """Which column is which canonical channel, in which unit (time column first)."""
    report = table.report
    columns: list[_Column] = []
    if mapping is not None:
        missing = [c for c in mapping.columns if c not in table.headers]
        if missing:
            raise TwinInputError("column named in the mapping is not in the log",
                                 file=where, field=f"column {missing[0]!r}",
                                 expected=f"one of {table.headers} (mapping {mapping.path})")
        for header in table.headers:
            if header in mapping.columns:
                columns.append(_column_from_mapping(where, header, mapping.columns[header],
                                                    mapping.path))
            elif _is_time_header(header):
                columns.append(_column_from_header(where, header))
        ignored = [h for h in table.headers if h not in {c.header for c in columns}]
        if ignored:
            report.add("ignored_column", [], count=len(ignored),
                       detail=", ".join(repr(h) for h in ignored))
    else:
        columns = [_column_from_header(where, h) for h in table.headers]
    times = [c for c in columns if c.name == TIME]
    if times and len(columns) == len(times):  # time stamps alone: nothing to replay
        source = f" mapped in {mapping.path}" if mapping is not None else ""
        raise TwinInputError(f"no data column{source}, only the time", file=where,
                             expected="at least one channel column, such as p_pump_bar")
    if not times:
        raise TwinInputError("no time column", file=where,
                             expected="a first column time_s (or time_ms), or one mapped "
                                      'to "time"')
    if len(times) > 1:
        raise TwinInputError("two time columns", file=where,
                             field=f"columns {times[0].header!r}, {times[1].header!r}")
    seen: dict[str, str] = {}
    for col in columns:
        if col.name in seen:
            raise TwinInputError(f"two columns give channel {col.name!r}", file=where,
                                 field=f"columns {seen[col.name]!r}, {col.header!r}")
        seen[col.name] = col.header
        _check_dimension(where, col)
    return [times[0]] + [c for c in columns if c.name != TIME]


def _is_time_header(header: str) -> bool:
    try:
        name, unit = parse_column(header)
    except _NameError:
        return False
    return name in (TIME, "t") and units.dimension_of(unit) == "time"


def _column_from_header(where: str, header: str) -> _Column:
    try:
        name, unit = parse_column(header)
    except _NameError as exc:
        raise TwinInputError(str(exc), file=where, field=f"column {header!r}",
                             expected=_unit_help()) from None
    if name == "t" and units.dimension_of(unit) == "time":
        name = TIME
    return _Column(header, name, unit, None)


def _column_from_mapping(where: str, header: str, mapped: MappedColumn,
                         mapping_file: str) -> _Column:
    unit = mapped.unit
    if unit is not None:
        _check_bracket_agrees(where, header, unit, mapping_file)
    else:
        try:
            unit = bracket_unit(header)
        except _NameError as exc:
            raise TwinInputError(str(exc), file=where, field=f"column {header!r}",
                                 expected="a unit in the mapping entry") from None
        if unit is None:
            raise TwinInputError("no unit in the column name or the mapping entry",
                                 file=where, field=f"column {header!r}",
                                 expected='{ channel = "...", unit = "..." }')
    return _Column(header, mapped.channel, unit, mapped.rail)


def _check_bracket_agrees(where: str, header: str, unit: str, mapping_file: str) -> None:
    """A unit in the mapping must not contradict the one in the column's brackets:
    ``"Zeit [ms]" = "time_s"`` read milliseconds as seconds (1000 times too long)."""
    try:
        said = bracket_unit(header)
    except _NameError:
        return  # brackets that hold no unit ("Pump (front)"): the mapping gives it
    if said is None or _same_unit(said, unit):
        return
    raise TwinInputError(f"the column name says {said!r}, the mapping {mapping_file} says "
                         f"{unit!r}", file=where, field=f"column {header!r}",
                         expected="the unit of the column's brackets, or no unit in the "
                                  "mapping entry")


def _same_unit(a: str, b: str) -> bool:
    """Two unit strings for the same scale (``l/min`` and ``lpm``)."""
    return units.dimension_of(a) == units.dimension_of(b) and all(
        math.isclose(units.to_si(v, a), units.to_si(v, b), rel_tol=1e-12, abs_tol=1e-12)
        for v in (0.0, 1.0))


def _check_dimension(where: str, col: _Column) -> None:
    dim = units.dimension_of(col.unit)
    if col.name == TIME:
        wanted = "time"
    elif col.name in channel_table():
        wanted = channel_table()[col.name].dimension
    else:
        return
    if dim != wanted:
        raise TwinInputError(f"unit {col.unit!r} is a {dim}, {col.name} is a {wanted}",
                             file=where, field=f"column {col.header!r}",
                             expected=f"a unit of {wanted}: "
                                      + ", ".join(units.known_units(wanted)))


def _build(where: str, table: _Table, mapping: Mapping | None) -> FieldLog:
    report = table.report
    columns = _resolve_columns(where, table, mapping)
    by_header = dict(zip(table.headers, table.values, strict=True))
    time_col = columns[0]
    t = np.asarray(units.to_si(by_header[time_col.header], time_col.unit), dtype=float)
    rows = table.rows
    order = _clean_time_base(t, rows, report)
    t, rows = t[order], rows[order]
    if t.size < 2:
        raise TwinInputError(f"{t.size} sample(s) with a time stamp", file=where,
                             field=f"column {time_col.header!r}", expected="at least 2")
    gaps = _check_intervals(t, rows, report)
    series = TimeSeries(t)
    raw_columns, raw_units, suspect = {}, {}, {}
    for col in columns[1:]:
        raw = by_header[col.header][order]
        si_values = np.where(np.isfinite(raw), units.to_si(raw, col.unit), math.nan)
        info = channel_table().get(col.name)
        series.add(col.name, si_values, si_unit(units.dimension_of(col.unit)),
                   doc=info.doc if info else "")
        raw_columns[col.name], raw_units[col.name] = col.header, col.unit
        suspect[col.name] = _check_channel(col, raw, rows, report,
                                           sensor_rails=not table.simulated)
        if info is None:
            report.add("unknown_channel", [], channel=col.name, count=1,
                       detail=f"column {col.header!r}")
    missing = [c for c in expected_channels() if c not in series]
    if missing:
        report.add("missing_channel", [], count=len(missing), detail=", ".join(missing))
    report.channels = dict(raw_columns)
    return FieldLog(where, series, raw_columns, raw_units, suspect, report, gaps, rows,
                    table.simulated)


def check_time_range(log: FieldLog) -> None:
    """Refuse a time stamp beyond :data:`MAX_TIME_S` (what a log in nanoseconds holds),
    naming its row; for the writers of such logs (``twin import -o``, the viewer)."""
    t = log.time
    beyond = np.flatnonzero(np.abs(t) > MAX_TIME_S)
    if beyond.size:
        i = int(beyond[0]) if t[beyond[0]] < 0 else int(beyond[-1])  # t is sorted
        row = int(log.rows[i]) if log.rows is not None else i + 2
        raise TwinInputError(f"time {t[i]:g} s at row {row}", file=log.source, field="time",
                             expected=f"times within ±{MAX_TIME_S:g} s (a time in ms or ns "
                                      "read as seconds?)")


def si_unit(dimension: str) -> str:
    """The SI unit a channel of ``dimension`` is stored in (``"pressure" -> "Pa"``)."""
    if dimension in SI_UNIT:
        return SI_UNIT[dimension]
    return next(u for u in units.known_units(dimension)
                if units.to_si(1.0, u) == 1.0 and units.to_si(0.0, u) == 0.0)


def _clean_time_base(t: np.ndarray, rows: np.ndarray, report: ImportReport) -> np.ndarray:
    """Indices of the samples kept, in time order; what was done goes in the report."""
    has_time = np.isfinite(t)
    report.add("no_time", rows[~has_time])
    kept = np.flatnonzero(has_time)
    tk = t[kept]
    if tk.size:
        running_max = np.maximum.accumulate(tk)
        back = np.flatnonzero(tk[1:] < running_max[:-1]) + 1
        report.add("non_monotonic", rows[kept[back]])
    kept = kept[np.argsort(tk, kind="stable")]
    tk = t[kept]
    dup = np.flatnonzero(tk[1:] == tk[:-1]) + 1
    report.add("duplicate_time", rows[kept[dup]])
    kept = np.delete(kept, dup)
    report.samples = int(kept.size)
    return kept


def _check_intervals(t: np.ndarray, rows: np.ndarray,
                     report: ImportReport) -> list[tuple[float, float]]:
    dt = np.diff(t)
    median = float(np.median(dt))
    report.t_start_s, report.t_end_s = float(t[0]), float(t[-1])
    report.dt_median_s, report.dt_min_s, report.dt_max_s = median, float(dt.min()), float(dt.max())
    is_gap = dt > GAP_FACTOR * median
    gaps = [(float(t[i]), float(t[i + 1])) for i in np.flatnonzero(is_gap)]
    if gaps:
        longest = max(b - a for a, b in gaps)
        report.add("gap", rows[1:][is_gap], detail=f"longest {longest:.3g} s, first at "
                                                   f"t = {gaps[0][0]:.3f} s")
    irregular = ~is_gap & (np.abs(dt - median) > IRREGULAR_FRACTION * median)
    if irregular.any():
        report.add("irregular", rows[1:][irregular],
                   detail=f"intervals {dt[~is_gap].min() * 1e3:.3g} .. "
                          f"{dt[~is_gap].max() * 1e3:.3g} ms, median {median * 1e3:.3g} ms")
    return gaps


def _check_channel(col: _Column, raw: np.ndarray, rows: np.ndarray,
                   report: ImportReport, *, sensor_rails: bool = True) -> np.ndarray:
    """Report NaN, empty and clipped values of one channel (clipped only where it has
    ``sensor_rails``); return the clipped mask."""
    missing = ~np.isfinite(raw)
    if missing.all():
        report.add("empty_channel", [], channel=col.name, count=1,
                   detail=f"column {col.header!r}")
        return np.zeros(raw.shape, bool)
    nonnumeric = {r for i in report.of("non_numeric", col.header) for r in i.rows}
    nan_rows = [r for r in rows[missing] if r not in nonnumeric]
    report.add("nan", nan_rows, channel=col.name)
    for issue in report.of("non_numeric", col.header):
        issue.channel = col.name
    clipped = clipped_mask(raw, col.rail) if sensor_rails else np.zeros(raw.shape, bool)
    if clipped.any():
        rails = sorted({f"{v:g} {col.unit}" for v in raw[clipped]})
        report.add("clipped", rows[clipped], channel=col.name,
                   detail=f"at {', '.join(rails)}")
    return clipped


def clipped_mask(values: np.ndarray, rail: tuple[float, float] | None = None,
                 min_samples: int = CLIP_MIN_SAMPLES) -> np.ndarray:
    """True for samples in flat runs (>= ``min_samples`` samples) at a sensor rail.

    With ``rail`` (the sensor's full scale, same unit as ``values``) a sample is at a rail
    when it lies within 0.1 % of the span of either end, or beyond it. Without, the rails
    are the channel's largest value and its smallest value unless that is zero (a
    pressure sensor at rest reads zero for long stretches), matched exactly: a clipped
    sensor repeats the same reading.
    """
    finite = np.isfinite(values)
    safe = np.where(finite, values, 0.0)
    if not finite.any():
        return np.zeros(values.shape, bool)
    if rail is not None:
        lo, hi = rail
        tol = 1e-3 * (hi - lo)
        at_rail = [finite & (safe >= hi - tol), finite & (safe <= lo + tol)]
    else:
        lo, hi = float(np.min(values[finite])), float(np.max(values[finite]))
        if hi == lo:
            return np.zeros(values.shape, bool)  # a constant channel shows no rail
        at_rail = [finite & (safe == hi)] + ([finite & (safe == lo)] if lo != 0.0 else [])
    out = np.zeros(values.shape, bool)
    for mask in at_rail:
        out |= _long_runs(mask, min_samples)
    return out


def _long_runs(mask: np.ndarray, min_samples: int) -> np.ndarray:
    """Keep only the runs of True of at least ``min_samples``."""
    padded = np.concatenate([[False], mask, [False]]).astype(np.int8)
    edges = np.diff(padded)
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    out = np.zeros(mask.shape, bool)
    for s, e in zip(starts, ends, strict=True):
        if e - s >= min_samples:
            out[s:e] = True
    return out


# --------------------------------------------------------------------------- MCAP out

FIELD_TOPIC_PREFIX = "/field/"
#: prefix of the keys a field log adds to the run log's ``twin`` metadata record
FIELD_META = "field."


def _field_groups(log: FieldLog) -> dict[str, list[tuple[str, Any]]]:
    """``/field/<group>`` -> [(channel, schemas.Field)] (SI, unit-suffixed field names)."""
    from twin.io.schemas import Field
    from twin.units import unit_suffix

    groups: dict[str, list[tuple[str, Any]]] = {}
    for name in log.names:
        info = channel_table().get(name)
        suffix = unit_suffix(log.unit(name))
        doc = (info.doc if info else "measured") + f"; logged as {log.raw_columns[name]!r}"
        field_ = Field(f"{name}_{suffix}" if suffix else name, log.unit(name), doc)
        groups.setdefault(FIELD_TOPIC_PREFIX + (info.group if info else "other"),
                          []).append((name, field_))
    return groups


def write_field_mcap(log: FieldLog, path: str | Path, *,
                     attachments: dict[str, tuple[str, bytes]] | None = None) -> dict[str, int]:
    """Write ``log`` as MCAP with the run-log writer; returns messages per topic.

    One topic per channel group (``/field/pump``, ``/field/pilot``, ``/field/cylinders``,
    ``/field/other``; schema ``twin.Field<Group>``), values SI, field names ending with
    the unit (``p_pump_pa``), NaN where the log had no value. Log time = the field log's
    time, shifted to start at zero when it starts earlier. The run log's ``twin``
    metadata record gets ``field.*`` keys: ``source``, ``time_origin_s`` (the shift),
    ``channels`` (JSON: channel -> topic, field, raw column, raw unit), ``suspect`` (JSON:
    channel -> [first, last] sample index of each flagged run) and ``report`` (JSON).
    :func:`read_field_log` restores the same :class:`FieldLog` from it.
    """
    import json

    from twin.io.log import RunLogWriter
    from twin.io.schemas import TopicSpec

    check_time_range(log)
    try:
        groups = _field_groups(log)
        topics = {topic: TopicSpec(f"twin.Field{topic.rsplit('/', 1)[1].capitalize()}",
                                   [f for _, f in pairs], doc=f"measured field log: {topic}")
                  for topic, pairs in groups.items()}
    except ValueError as exc:  # a unit whose SI name makes no protobuf field name
        raise TwinInputError(f"cannot be written as MCAP ({exc})", file=log.source) from None
    origin = min(0.0, float(log.time[0]))
    placed = {name: (topic, f) for topic, pairs in groups.items() for name, f in pairs}
    where = {name: {"topic": placed[name][0], "field": placed[name][1].name,
                    "unit": log.unit(name), "raw_column": log.raw_columns[name],
                    "raw_unit": log.raw_units[name]}
             for name in log.names}  # in the log's column order
    meta = {"kind": "field log", FIELD_META + "source": log.source,
            FIELD_META + "time_origin_s": repr(origin),
            FIELD_META + "channels": json.dumps(where),
            FIELD_META + "suspect": json.dumps({n: _runs(m) for n, m in log.suspect.items()
                                                if m.any()}),
            FIELD_META + "report": json.dumps(log.report.to_dict())}
    if log.simulated:  # read back as imported: no clipping check, and compare knows
        meta[FIELD_META + "simulated"] = "true"
    columns = {topic: np.column_stack([log.values(n) for n, _ in pairs])
               for topic, pairs in groups.items()}
    with RunLogWriter(path, topics=topics, attachments=attachments, metadata=meta) as writer:
        for i, t in enumerate(log.time - origin):
            for topic, block in columns.items():
                writer.write(topic, float(t), block[i].tolist())
        return writer.message_counts()


def _runs(mask: np.ndarray) -> list[list[int]]:
    """[first, last] index of each run of True."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return [[int(s), int(e) - 1] for s, e in zip(np.flatnonzero(edges == 1),
                                                 np.flatnonzero(edges == -1), strict=True)]
