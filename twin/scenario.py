"""Scenarios: what to run, in a validated TOML file where every field carries its unit.

A scenario names the machine, the circuit parameters, the soil and terrain, the engine
speed, the operator (valve-opening tables or quintic trajectories), the duration and the
log rate. It is checked completely before a run starts: an unknown key, a wrong or missing
unit suffix, a negative depth, a soil type that does not exist or a trajectory outside the
joint limits ends in one :class:`TwinInputError` line naming the file and the field.

Validation is done with pydantic (``extra="forbid"`` catches unknown keys and misspelt unit
suffixes such as ``speed_rmp``; ``strict`` refuses ``"1000"`` and ``true`` for a number but
takes an integer for a float; ``allow_inf_nan=False`` refuses nan and inf, which TOML
allows); cross-checks that need the machine (joint limits, reach, strokes) are done when the
model is built (:meth:`twin.cosim.TwinModel.from_scenario`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from twin.errors import TwinInputError
from twin.hydraulics.circuit import MACHINE_LS_DRAIN
from twin.hydraulics.motor import SWING_DRIVE_SCHEMA
from twin.hydraulics.pump import PUMP_SCHEMA, PumpParams, load_pump
from twin.hydraulics.valve import VALVE_SCHEMA, ValveParams, load_dpx100
from twin.params import parse_overrides, read_toml

FUNCTIONS = ("boom", "arm", "bucket")

#: longest run (s) a scenario or ``twin run --duration-s`` may ask for
MAX_DURATION_S = 3600.0
#: engine speed set-points (r/min) a scenario, a replay or a calibration accepts
ENGINE_RPM_RANGE = (600.0, 3000.0)
#: shortest macro step (ms): the hydraulics are integrated implicitly, so a step below
#: ~0.1 ms buys no accuracy, and at 0.01 ms a run is already ~100x slower than at the default
#: 1 ms (about 10x slower than real time); below it a run in effect never ends
MIN_MACRO_STEP_MS = 0.01
#: slowest log (Hz): the machine's fastest motions (oil-column resonances) are at 10-50 Hz;
#: a log slower than one sample a second shows nothing of a dig cycle (1e-6 Hz gave one sample)
MIN_LOG_RATE_HZ = 1.0
#: largest distance (m) of a tip via point or the terrain from the swing axis, and largest
#: height: the machine reaches ~5 m, so anything beyond this is a typo (the reach itself is
#: checked against the machine; these bounds keep the terrain grid and the IK finite)
MAX_DISTANCE_M = 100.0
MAX_HEIGHT_M = 20.0

_Distance = Annotated[float, Field(ge=-MAX_DISTANCE_M, le=MAX_DISTANCE_M)]
_Height = Annotated[float, Field(ge=-MAX_HEIGHT_M, le=MAX_HEIGHT_M)]
#: a parameter file path, relative to the scenario, or "bundled"
_FileRef = Annotated[str, Field(min_length=1)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class Meta(_Strict):
    name: str = ""
    description: str = ""
    source: str = ""


class MachineSpec(_Strict):
    urdf: _FileRef = "bundled"
    machine: _FileRef = "bundled"
    #: values replacing those of the machine data file, keyed as in it, with their units:
    #: ``[machine.overrides]`` ``cylinders.boom.bore = "95 mm"``. Its keys follow the file's
    #: cylinders, so they are checked when the model is built (twin.cosim).
    overrides: dict[str, Any] = Field(default_factory=dict)


class CircuitSpec(_Strict):
    """Hydraulic parameter sets (``bundled`` = the files shipped in twin/data)."""

    pump: _FileRef = "bundled"
    valve: _FileRef = "bundled"
    pump_displacement_cm3_r: Annotated[float, Field(gt=0, le=200)] = 84.0
    #: LS line drain to tank (mm). Default: the machine's 0.38 mm drain
    #: (twin.hydraulics.circuit.MACHINE_LS_DRAIN); the thesis's §6.5.2 bench had a 0.75 mm
    #: bleed. The range brackets both with margin (chosen, not from a data sheet): below
    #: 0.1 mm the LS line hardly drains, above 3 mm the drain is wider than the LS passages.
    ls_bleed_mm: Annotated[float, Field(ge=0.1, le=3.0)] = MACHINE_LS_DRAIN * 1e3
    #: values replacing those of the pump / valve file, keyed as in the file, each with its
    #: unit: ``[circuit.pump_overrides]`` ``fc.preload_shift = "-0.2 mm"`` (or an inline
    #: table as in the file). Checked against the file's schema when the model is built
    #: (twin.params.parse_overrides), so that a sweep can vary any parameter of the circuit.
    pump_overrides: dict[str, Any] = Field(default_factory=dict)
    valve_overrides: dict[str, Any] = Field(default_factory=dict)
    #: the swing drive's parameter file ("bundled": twin/data/swing_drive.toml). The drive
    #: and its valve section are in the circuit when the operator moves the swing, or when
    #: this field or ``swing_overrides`` is given: a scenario that names a drive has it, and
    #: with its section centred the blocked motor ports hold the swing (has_swing_drive)
    swing_drive: _FileRef | None = None
    #: values replacing those of the swing drive file, as ``pump_overrides``
    swing_overrides: dict[str, Any] = Field(default_factory=dict)


class EngineSpec(_Strict):
    """Prime mover: speed set-point of the governor (thesis ran 1000–2350 r/min)."""

    speed_rpm: Annotated[float, Field(ge=ENGINE_RPM_RANGE[0], le=ENGINE_RPM_RANGE[1])]
    #: "ideal": the shaft turns at speed_rpm whatever the load (the thesis's AMESim set-up);
    #: "diesel": droop governor with a torque/power limit (twin.prime_mover).
    model: Literal["ideal", "diesel"] = "diesel"
    params: _FileRef = "bundled"


class TerrainSpec(_Strict):
    """Ground height profile along the digging plane (x forward from the swing axis)."""

    ground_z_m: _Height = 0.0
    x_m: list[_Distance] | None = None
    z_m: list[_Height] | None = None

    @model_validator(mode="after")
    def _profile(self) -> TerrainSpec:
        if (self.x_m is None) != (self.z_m is None):
            raise ValueError("x_m and z_m go together")
        if self.x_m is not None:
            if len(self.x_m) != len(self.z_m or []) or len(self.x_m) < 2:
                raise ValueError("x_m and z_m need the same length >= 2")
            if any(b <= a for a, b in zip(self.x_m, self.x_m[1:], strict=False)):
                raise ValueError("x_m must increase")
        return self


class SoilSpec(_Strict):
    type: str = "none"
    #: cutting width of the bucket (m); the rest of the bucket is in soil_contact.toml
    bucket_width_m: Annotated[float, Field(gt=0, le=3)] = 0.75
    #: uniform surcharge on the soil surface (kPa), on top of the heap ahead of the bucket;
    #: 100 kPa is ~5 m of soil
    surcharge_kpa: Annotated[float, Field(ge=0, le=100)] = 0.0


class ValveTable(_Strict):
    """Open-loop valve opening for one function: + extends the cylinder, - retracts."""

    function: Literal["boom", "arm", "bucket", "swing"]
    time_s: list[float]
    opening_pct: list[Annotated[float, Field(ge=-100, le=100)]]

    @model_validator(mode="after")
    def _same_length(self) -> ValveTable:
        if len(self.time_s) != len(self.opening_pct) or len(self.time_s) < 2:
            raise ValueError("time_s and opening_pct need the same length >= 2")
        if any(b < a for a, b in zip(self.time_s, self.time_s[1:], strict=False)):
            raise ValueError("time_s must not decrease")
        return self


class ViaPoint(_Strict):
    """A via point. Tip space: x_m, z_m, bucket_deg; joint space: *_deg; cylinder: *_mm.
    ``swing_deg`` (any space, all via points or none): the swing drive follows it."""

    t_s: Annotated[float, Field(ge=0, le=MAX_DURATION_S)]
    x_m: _Distance | None = None
    z_m: _Height | None = None
    bucket_angle_deg: float | None = None
    boom_deg: float | None = None
    arm_deg: float | None = None
    bucket_deg: float | None = None
    boom_mm: Annotated[float, Field(gt=0)] | None = None
    arm_mm: Annotated[float, Field(gt=0)] | None = None
    bucket_mm: Annotated[float, Field(gt=0)] | None = None
    # one turn either way, as the initial swing
    swing_deg: Annotated[float, Field(ge=-360, le=360)] | None = None
    # tip space only: how the segment from the previous via point to this one is planned,
    # a quintic of the tip (x, z, bucket angle; default) or of the cylinder lengths through
    # the inverse kinematics of its two ends (twin.cosim.TipPlan)
    interpolate: Literal["tip", "cylinder"] | None = None


#: operator fields only a trajectory operator reads
_TRAJECTORY_ONLY = ("space", "via", "feedback_gain_1_s", "pilot_max_bar",
                    "hand_time_constant_s", "anticipation_s")


class OperatorSpec(_Strict):
    kind: Literal["valve-table", "trajectory"]
    valve: list[ValveTable] = []
    space: Literal["tip", "joint", "cylinder"] | None = None
    via: list[ViaPoint] = []
    feedback_gain_1_s: Annotated[float, Field(ge=0, le=100)] = 4.0  # 100 1/s: a 10 ms loop
    pilot_max_bar: Annotated[float, Field(gt=0, le=60)] = 50.0
    # the operator's hand (neuromuscular) lag on the lever and how far ahead he reads the
    # planned speed (twin.motion.operator.TrackingOperator); trajectory operators only.
    # Defaults: McRuer's neuromuscular lag T_N ~ 0.1-0.2 s (McRuer & Jex 1967, "A review of
    # quasi-linear pilot models"), 0.12 s chosen, and read ahead by the same time; measured
    # on the bundled dig cycles: p_s oscillation in dump and lowering ~3x below 0.08 s
    # without anticipation, free-air tracking 4.6 cm RMS instead of 4.9 (scenarios/dig-*.toml)
    hand_time_constant_s: Annotated[float, Field(ge=0, le=1)] = 0.12
    anticipation_s: Annotated[float, Field(ge=0, le=1)] = 0.12

    @model_validator(mode="after")
    def _consistent(self) -> OperatorSpec:
        if self.kind == "valve-table":
            return self._valve_table_consistent()
        if self.valve:
            raise ValueError("a trajectory operator takes no [[operator.valve]] tables")
        if self.space is None or len(self.via) < 2:
            raise ValueError("a trajectory operator needs space and at least two [[operator.via]]")
        needed = {"tip": ("x_m", "z_m", "bucket_angle_deg"),
                  "joint": ("boom_deg", "arm_deg", "bucket_deg"),
                  "cylinder": ("boom_mm", "arm_mm", "bucket_mm")}[self.space]
        for i, via in enumerate(self.via):
            missing = [k for k in needed if getattr(via, k) is None]
            if missing:
                raise ValueError(f"via point {i + 1} lacks {', '.join(missing)}")
        self._interpolation_consistent()
        swung = [v.swing_deg is not None for v in self.via]
        if any(swung) and not all(swung):
            raise ValueError(f"via point {swung.index(False) + 1} lacks swing_deg "
                             "(give it at every via point or at none)")
        times = [v.t_s for v in self.via]
        if any(b <= a for a, b in zip(times, times[1:], strict=False)):
            raise ValueError("via point times t_s must increase")
        return self

    def _interpolation_consistent(self) -> None:
        given = [i for i, v in enumerate(self.via) if v.interpolate is not None]
        if given and self.space != "tip":
            raise ValueError(f"via point {given[0] + 1} has interpolate: only for space = "
                             "\"tip\" (a joint or cylinder path is a quintic in its own space)")
        if given and given[0] == 0:
            raise ValueError("via point 1 has interpolate: it starts the path; interpolate "
                             "says how the segment that ends at a via point is planned")

    def _valve_table_consistent(self) -> OperatorSpec:
        if not self.valve:
            raise ValueError("a valve-table operator needs [[operator.valve]] tables")
        # a field the valve-table operator does not read would be silently ignored
        ignored = sorted(self.model_fields_set & set(_TRAJECTORY_ONLY))
        if ignored:
            raise ValueError(f"{', '.join(ignored)}: only for kind = \"trajectory\"")
        seen: set[str] = set()
        for table in self.valve:
            if table.function in seen:  # the second table would replace the first
                raise ValueError(f"two [[operator.valve]] tables for {table.function}")
            seen.add(table.function)
        return self


class InitialSpec(_Strict):
    """Initial pose, as joint angles (deg) or cylinder lengths (mm); swing in deg."""

    # one turn either way: the upper carriage turns endlessly, a larger angle is a typo
    swing_deg: Annotated[float, Field(ge=-360, le=360)] = 0.0
    boom_deg: float | None = None
    arm_deg: float | None = None
    bucket_deg: float | None = None
    boom_mm: Annotated[float, Field(gt=0)] | None = None
    arm_mm: Annotated[float, Field(gt=0)] | None = None
    bucket_mm: Annotated[float, Field(gt=0)] | None = None

    @model_validator(mode="after")
    def _one_kind(self) -> InitialSpec:
        joints = [self.boom_deg, self.arm_deg, self.bucket_deg]
        cyls = [self.boom_mm, self.arm_mm, self.bucket_mm]
        if any(v is not None for v in joints) and any(v is not None for v in cyls):
            raise ValueError("give the initial pose as joint angles or cylinder lengths, not both")
        for group in (joints, cyls):
            if any(v is not None for v in group) and any(v is None for v in group):
                raise ValueError("give all three of boom, arm and bucket")
        return self


class RunSpec(_Strict):
    duration_s: Annotated[float, Field(gt=0, le=MAX_DURATION_S)]
    macro_step_ms: Annotated[float, Field(ge=MIN_MACRO_STEP_MS, le=10)] = 1.0
    log_rate_hz: Annotated[float, Field(ge=MIN_LOG_RATE_HZ, le=10000)] = 1000.0
    #: a pressure state above this stops the run as diverged (physical limit of the parts)
    divergence_pressure_bar: Annotated[float, Field(gt=0, le=2000)] = 600.0

    @model_validator(mode="after")
    def _at_least_one_step(self) -> RunSpec:
        if self.duration_s < self.macro_step_ms * 1e-3:
            raise ValueError("duration_s is shorter than one macro step (macro_step_ms)")
        return self


class Scenario(_Strict):
    meta: Meta = Meta()
    machine: MachineSpec = MachineSpec()
    circuit: CircuitSpec = CircuitSpec()
    engine: EngineSpec
    terrain: TerrainSpec = TerrainSpec()
    soil: SoilSpec = SoilSpec()
    initial: InitialSpec = InitialSpec()
    operator: OperatorSpec
    run: RunSpec

    @model_validator(mode="after")
    def _log_rate(self) -> Scenario:
        step_hz = 1000.0 / self.run.macro_step_ms
        if self.run.log_rate_hz > step_hz + 1e-9:
            raise ValueError(f"run.log_rate_hz above the macro step rate {step_hz:g} Hz")
        return self


def _loc(err: dict[str, Any]) -> str:
    """``("operator", "valve", 0, "function")`` -> ``operator.valve[1].function``."""
    name = ""
    for part in err.get("loc", ()):
        if isinstance(part, int):
            name += f"[{part + 1}]"
        else:
            name += f".{part}" if name else str(part)
    return name


#: a scenario key's unit suffix -> the unit it names, the longer suffix first (``_1_s`` before
#: ``_s``); every number of a scenario has one (tests/test_scenario_validation.py checks it)
KEY_UNITS = {"_cm3_r": "cm3/r", "_1_s": "1/s", "_rpm": "r/min", "_kpa": "kPa", "_bar": "bar",
             "_pct": "%", "_deg": "deg", "_mm": "mm", "_ms": "ms", "_hz": "Hz", "_m": "m",
             "_s": "s"}

#: pydantic's type errors -> what the field holds, for "'x' is not <a number>"
_TYPE_ERRORS = {"float_type": "a number", "float_parsing": "a number", "int_type": "a number",
                "finite_number": "a finite number", "string_type": "a string",
                "bool_type": "true or false", "list_type": "a list", "model_type": "a table",
                "dict_type": "a table"}


def key_unit(key: str) -> str | None:
    """The unit a scenario key names by its suffix: ``speed_rpm`` -> ``r/min``."""
    return next((u for suffix, u in KEY_UNITS.items() if key.endswith(suffix)), None)


def _toml_text(value: Any) -> str:
    """A value as the user wrote it: ``'1500 rpm'``, ``true``, ``3``, ``a list``."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, dict | list):
        return "a table" if isinstance(value, dict) else "a list"
    return repr(value)


def _type_problem(err: dict[str, Any]) -> tuple[str, str] | None:
    """(problem, expected) of a pydantic type error ("Input should be a valid number",
    the one message without an expected part), or None for other errors."""
    wanted = _TYPE_ERRORS.get(err.get("type", ""))
    if wanted is None:
        return None
    problem = f"{_toml_text(err.get('input'))} is not {wanted}"
    if "number" not in wanted:
        quoted = ", quoted in TOML" if wanted == "a string" else ""
        return problem, wanted + quoted
    key = next((p for p in reversed(err.get("loc", ())) if isinstance(p, str)), "")
    unit = key_unit(key)
    if unit is None or wanted != "a number":  # inf is a number, only not a finite one
        return problem, wanted
    return problem, f"{wanted} in {unit}; the unit is in the key's name"


def _expected(err: dict[str, Any]) -> str:
    kind = err.get("type", "")
    if kind == "extra_forbidden":
        return "a known field (units are part of the name, e.g. speed_rpm, duration_s)"
    if kind == "missing":
        return "this field to be given"
    ctx = err.get("ctx") or {}
    for key, text in (("gt", "> {}"), ("ge", ">= {}"), ("lt", "< {}"), ("le", "<= {}")):
        if key in ctx:
            return text.format(ctx[key])
    if "expected" in ctx:
        return f"one of {ctx['expected']}"
    return ""


#: pump file keys a scenario sets through its own fields, not ``pump_overrides``
_PUMP_KEYS_SET_ELSEWHERE = {"pump.displacement": "circuit.pump_displacement_cm3_r"}
#: valve file keys a scenario sets through its own fields (the machine circuit always sets
#: the LS drain from circuit.ls_bleed_mm, so an override of it would be silently lost)
_VALVE_KEYS_SET_ELSEWHERE = {"ls_line.bleed_diameter": "circuit.ls_bleed_mm"}


@dataclass(frozen=True)
class ParameterOverrides:
    """A scenario's ``[circuit] pump_overrides``, ``valve_overrides`` and
    ``swing_overrides`` in SI: key -> (value, source), as
    :meth:`twin.params.ParamSet.with_values` takes them."""

    pump: Mapping[str, tuple[Any, str]]
    valve: Mapping[str, tuple[Any, str]]
    swing: Mapping[str, tuple[Any, str]] = dataclasses.field(default_factory=dict)


def parameter_overrides(sc: Scenario | None, scenario_file: str | None = None
                        ) -> ParameterOverrides:
    """The scenario's parameter overrides, checked against the pump and valve schemas;
    one-line errors name the scenario file and ``circuit.<pump|valve>_overrides.<key>``."""
    if sc is None:
        return ParameterOverrides({}, {})
    file = scenario_file or "scenario"
    c = sc.circuit
    return ParameterOverrides(
        parse_overrides(c.pump_overrides, PUMP_SCHEMA, file=file,
                        field="circuit.pump_overrides", refused=_PUMP_KEYS_SET_ELSEWHERE),
        parse_overrides(c.valve_overrides, VALVE_SCHEMA, file=file,
                        field="circuit.valve_overrides", refused=_VALVE_KEYS_SET_ELSEWHERE),
        parse_overrides(c.swing_overrides, SWING_DRIVE_SCHEMA, file=file,
                        field="circuit.swing_overrides"))


def has_swing_drive(sc: Scenario | None) -> bool:
    """Whether the scenario's circuit has the swing drive and its section: its operator
    moves the swing (via points with ``swing_deg`` or a valve table for it), or its
    ``[circuit]`` names a ``swing_drive`` file or gives ``swing_overrides``."""
    if sc is None:
        return False
    if sc.circuit.swing_drive is not None or sc.circuit.swing_overrides:
        return True
    op = sc.operator
    if op.kind == "valve-table":
        return any(v.function == "swing" for v in op.valve)
    return bool(op.via) and op.via[0].swing_deg is not None


def swing_drive_file(sc: Scenario, base: Path) -> Path | None:
    """The swing drive file of a scenario's circuit (None: the bundled one)."""
    return named_file(sc.circuit.swing_drive or "bundled", base)


def named_file(text: str, base: Path) -> Path | None:
    """The file a scenario field names (relative to the scenario's folder ``base``); None
    for "bundled"."""
    if text == "bundled":
        return None
    p = Path(text)
    return p if p.is_absolute() else base / p


def pump_and_valve(scenario: Scenario | None = None, base: Path | None = None,
                   pump_file: str | Path | None = None,
                   valve_file: str | Path | None = None,
                   scenario_file: str | Path | None = None,
                   overrides: ParameterOverrides | None = None
                   ) -> tuple[PumpParams, ValveParams]:
    """The parameter sets a scenario runs with: explicit files first, then the scenario's
    ``[circuit]`` files, else the bundled ones; the scenario's ``pump_overrides``/
    ``valve_overrides`` on top (``overrides`` if already parsed, else parsed here, errors
    naming ``scenario_file``) and its displacement."""
    if overrides is None:
        overrides = parameter_overrides(scenario, None if scenario_file is None
                                        else str(scenario_file))
    if scenario is not None:
        base = base or Path.cwd()
        pump_file = pump_file or named_file(scenario.circuit.pump, base)
        valve_file = valve_file or named_file(scenario.circuit.valve, base)
    pump = load_pump(pump_file, overrides.pump)
    if scenario is not None:
        d_max = scenario.circuit.pump_displacement_cm3_r * 1e-6 / (2 * math.pi)
        pump = pump.replace(pump__displacement=d_max)
    return pump, load_dpx100(valve_file, overrides.valve)


def parameter_overrides_of(sc: Scenario | None) -> dict[str, Any]:
    """A scenario's ``[circuit] pump_overrides``/``valve_overrides``/``swing_overrides``
    and ``[machine] overrides`` as given (after any ``--set``), by file; empty without any
    (what a log records, twin.io.topics.override_attachment)."""
    if sc is None:
        return {}
    entries = {"pump": sc.circuit.pump_overrides, "valve": sc.circuit.valve_overrides,
               "swing": sc.circuit.swing_overrides, "machine": sc.machine.overrides}
    return {k: v for k, v in entries.items() if v}


def parse_scenario(doc: dict[str, Any], file: str = "<scenario>") -> Scenario:
    """The validated scenario of a TOML document, its parameter overrides checked too."""
    try:
        sc = Scenario.model_validate(doc)
    except ValidationError as exc:
        # An unknown key (often a misspelt unit suffix) explains the 'missing' that follows it.
        errors = sorted(exc.errors(), key=lambda e: e.get("type") != "extra_forbidden")
        err = errors[0]
        msg = err.get("msg", "invalid").removeprefix("Value error, ")
        expected = _expected(err)
        if err.get("type") == "extra_forbidden":
            msg = "unknown key"
        elif (typed := _type_problem(err)) is not None:
            msg, expected = typed
        raise TwinInputError(msg, file=file, field=_loc(err) or None,
                             expected=expected or None) from None
    parameter_overrides(sc, file)
    return sc


def checked_duration(value: Any, macro_step_ms: float, *, field: str,
                     file: str | Path | None = None, what: str = "duration") -> float:
    """A run time (s) a user gave (``--duration-s``, ``--at-s``, ``duration_s=``): a number
    from one macro step to MAX_DURATION_S, else a one-line TwinInputError naming ``field``."""
    step_s = macro_step_ms * 1e-3
    expected = f"{step_s:g} (one macro step) to {MAX_DURATION_S:g} s"
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise TwinInputError(f"{value!r} is not a number", file=file, field=field,
                             expected=expected)
    if not (math.isfinite(value) and step_s <= value <= MAX_DURATION_S):
        raise TwinInputError(f"{what} {value:g} s", file=file, field=field, expected=expected)
    return float(value)


def scenario_document(path: str | Path) -> dict[str, Any]:
    """The TOML document of a scenario file, not yet validated (a sweep changes it first)."""
    _, doc = read_toml(path)
    return doc


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file (the machine-dependent checks come later)."""
    return parse_scenario(scenario_document(path), str(path))
