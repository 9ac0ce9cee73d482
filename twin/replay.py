"""Replay of a field log: the twin driven by the measured pilot pressures and engine speed.

Two modes (``twin replay FIELD --mode ...``):

``hydraulics`` (thesis §7.4.1, Fig. 7.33)
    The pump (MVP 60) and the DPX 100 sections run alone. Every working port is an ideal
    pressure source (:class:`twin.hydraulics.circuit.PortSpec` ``source:<name>``) that
    plays the measured cylinder chamber pressure (port A = ``p_<function>_ext``, the cap
    side; port B = ``p_<function>_ret``, the rod side; the swing motor's ``p_swing_a`` and
    ``p_swing_b``), so the measured loads act on the valve and the pump without a model of
    the machine. The spools follow the measured
    pilot pressures, the shaft the measured engine speed. A port whose pressure the log
    lacks gets :data:`FALLBACK_PORT_PRESSURE` (assumed: a light constant load); the result
    lists every such port in ``notes``.
``full``
    The coupled machine (:mod:`twin.cosim`): mechanics, circuit, soil chosen on the command
    line. :class:`PilotReplayOperator` plays the measured pilot pressures as signed stroke
    fractions; the shaft turns at the measured engine speed (the prime mover is replaced by
    the measurement).

Sections: boom, arm and bucket always, and the swing when the log carries a swing pilot
(``pilot_swing_a``/``_b``): its section joins the hydraulic replay, and a full replay runs
with the swing drive (:func:`replay_functions`).

Pilot convention: ``pilot_<function>_a`` is the pilot line that shifts the spool towards
P -> A (port A feeds the cap side: the cylinder extends), ``pilot_<function>_b`` the one
towards P -> B, so the signed pilot pressure on the spool is ``p_a - p_b``
(:func:`twin.hydraulics.valve.section_flows`: positive drives P -> A). A missing line is 0.

Time: the replay runs on the field log's own clock, from its first to its last sample
(the run log's log time = field time, shifted to start at zero only when the log starts
before zero; ``replay.time_origin_s`` in the metadata), so ``twin compare FIELD RUN`` and
``twin view RUN --field FIELD`` line the two up without an offset. Inputs are linear
between valid samples and held at the ends; across a gap of the log they are interpolated
linearly too (nothing else is known there): the result marks the gaps (``gaps``) and
:data:`GAP_SETTLE_S` after each is left out of calibration residuals.

The hydraulic model of ``hydraulics`` mode is one CasADi function with the calibration
parameters of :data:`REPLAY_PARAMETERS` as extra inputs (compiled once, reused for every
parameter value: :class:`HydraulicReplayModel`), integrated with the circuit's fixed-step
Rosenbrock method (:class:`twin.hydraulics.circuit.FixedStepIntegrator`) at 1 ms.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from twin.errors import TwinInputError
from twin.fluid import Oil, load_oil
from twin.hydraulics import circuit as ci
from twin.hydraulics.pump import PumpParams, load_pump
from twin.hydraulics.valve import ValveParams, load_dpx100
from twin.io import topics as tp
from twin.io.field import FieldLog
from twin.scenario import (
    ENGINE_RPM_RANGE,
    FUNCTIONS,
    MAX_DURATION_S,
    has_swing_drive,
    parameter_overrides_of,
    pump_and_valve,
)

#: Port pressure (Pa) given to a working port whose pressure the field log does not carry.
#: Assumed: a light constant load (a few bar of return back pressure plus a light tool).
FALLBACK_PORT_PRESSURE = 10e5
#: Stand-by settling before the first sample (s), inputs held at their first values: the
#: replay starts from the pump's equilibrium, as a run does (twin.cosim._settle).
SETTLE_S = 0.5
#: Samples this long after a gap are left out of calibration residuals (s): the inputs
#: inside a gap are guessed, and the pump needs this long to forget them.
GAP_SETTLE_S = 0.5
#: Macro step of the replay (s), as the co-simulation's default.
REPLAY_DT = 1e-3
#: Longest log a replay runs (s of log time), as a scenario's run.duration_s: one time
#: stamp out of place (1e300 s) asked for more steps than memory holds.
MAX_REPLAY_S = MAX_DURATION_S
MODES = ("hydraulics", "full")


# ============================================================================================
# parameters that a replay can vary (calibration)


@dataclass(frozen=True)
class ReplayParameter:
    """A grey-box parameter the hydraulic replay takes as an input.

    ``key``: the parameter-file key (``set`` = ``"pump"``: mvp60.toml, ``"valve"``:
    dpx100.toml); an ``area_scale`` is a factor on the named area table. ``unit``: the
    unit shown to users; ``typical`` (SI): the scale of the least-squares variable;
    ``lower``/``upper`` (SI): the bounds of a fit.
    """

    name: str
    set: str
    unit: str
    typical: float
    lower: float
    upper: float
    doc: str

    @property
    def is_scale(self) -> bool:
        return self.name.endswith(".area_scale")

    @property
    def table_key(self) -> str:
        """For an area scale: the table it multiplies (``meter_in.area``)."""
        return self.name.removesuffix("_scale")


REPLAY_PARAMETERS: dict[str, ReplayParameter] = {p.name: p for p in (
    ReplayParameter("swash.hold_factor", "pump", "1", 0.1, 0.05, 1.0,
                    "eq. 2.16 gain: hold pressure = factor x breakaway pressure + offset"),
    ReplayParameter("swash.hold_offset", "pump", "bar", 1e5, -50e5, 50e5,
                    "eq. 2.16 offset (the 'different constant force' of §2.5.2)"),
    ReplayParameter("swash.damping", "pump", "N*m*s/rad", 1.0, 0.05, 100.0,
                    "viscous friction of the swash plate"),
    ReplayParameter("pump.leak_diameter", "pump", "mm", 1e-4, 0.0, 3e-3,
                    "fixed leakage orifice of the pump (eq. 2.10, orifice 13 of Fig. 2.21)"),
    ReplayParameter("fc.viscous_friction", "pump", "N/(m/s)", 5.0, 0.0, 500.0,
                    "viscous friction of the flow-compensator spool"),
    ReplayParameter("fc.preload_shift", "pump", "mm", 5e-5, -1e-3, 1e-3,
                    "flow-compensator spring adjustment: sets the LS margin (21.4 bar/mm)"),
    ReplayParameter("meter_in.area_scale", "valve", "1", 0.1, 0.2, 5.0,
                    "factor on the meter-in area table of the main spool (Fig. 3.17)"),
)}


def nominal_values(pump: PumpParams, valve: ValveParams) -> dict[str, float]:
    """SI value of every replay parameter in the given parameter sets (scales: 1)."""
    out = {}
    for name, p in REPLAY_PARAMETERS.items():
        out[name] = 1.0 if p.is_scale else float(pump.source[name])
    return out


class _ScaledCurve:
    """An area curve times a factor (numpy or CasADi): ``scale * curve(x)``."""

    def __init__(self, curve: Any, scale: Any) -> None:
        self.curve, self.scale = curve, scale

    def __call__(self, x):
        return self.scale * self.curve(x)


# ============================================================================================
# the hydraulic replay model (pump + valve, ports on measured pressures)


def replay_circuit_spec(functions: Sequence[str] = FUNCTIONS,
                        ls_bleed_diameter: float | None = None) -> ci.CircuitSpec:
    """MVP 60 + one DPX 100 section per function, port A/B on sources ``<f>_ext``/``<f>_ret``
    (for the swing too: its motor ports A and B).

    The LS line drains through ``ls_bleed_diameter`` (m; None: the machine's bleed
    :data:`twin.cosim.MACHINE_LS_BLEED`), as :func:`twin.cosim.machine_circuit` builds the
    machine, so the hydraulics are those of a full run."""
    sections = tuple(ci.SectionSpec(f, ci.PortSpec("source", f"{f}_ext"),
                                    ci.PortSpec("source", f"{f}_ret")) for f in functions)
    from twin.cosim import MACHINE_LS_BLEED  # noqa: PLC0415

    bleed = MACHINE_LS_BLEED if ls_bleed_diameter is None else ls_bleed_diameter
    return ci.CircuitSpec("es850zt-replay", sections, (), "pump", bleed)


def ls_bleed_of(scenario: Any) -> float | None:
    """The LS drain (m) of a scenario's ``[circuit] ls_bleed_mm``; None without a scenario."""
    return None if scenario is None else scenario.circuit.ls_bleed_mm * 1e-3


@dataclass
class _ParametricCircuit:
    """What :class:`FixedStepIntegrator` needs of a circuit, for the parametric function."""

    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    fj_sparse: ca.Function
    f_function: ca.Function
    pressure_states: tuple[int, ...]
    oil: Oil
    compiled: bool


#: outputs of the replay model (circuit output names) kept along a run
_PUMP_OUTPUTS = ("pump.q_out", "pump.torque")
_SECTION_OUTPUTS = ("p_int", "p_bridge", "p_a", "p_b", "q_port_a", "q_port_b")


class HydraulicReplayModel:
    """Pump and valve sections on measured port pressures, parameters as inputs.

    ``pump``/``valve``: the fixed parameter sets; every name of :data:`REPLAY_PARAMETERS`
    is an extra input after the circuit's inputs, so one compiled function serves any
    value (``run(..., params={name: SI value})``; absent names keep the sets' values).
    """

    def __init__(self, pump: PumpParams | None = None, valve: ValveParams | None = None,
                 oil: Oil | None = None, functions: Sequence[str] = FUNCTIONS,
                 dt: float = REPLAY_DT, compile: bool | None = None,
                 ls_bleed_diameter: float | None = None) -> None:
        self.pump = pump or load_pump()
        self.valve = valve or load_dpx100()
        self.oil = oil or load_oil()
        self.functions = tuple(functions)
        self.dt = float(dt)
        self.param_names = tuple(REPLAY_PARAMETERS)
        self.nominal = nominal_values(self.pump, self.valve)
        base = ci.Circuit(replay_circuit_spec(self.functions, ls_bleed_diameter),
                          valve=self.valve, oil=self.oil,
                          supply=ci.PumpSupply(self.pump, self.oil), compile=False)
        self.circuit = base
        self.state_names = base.state_names
        self.circuit_inputs = base.input_names
        x = ca.SX.sym("x", len(base.state_names))
        u = ca.SX.sym("u", len(base.input_names))
        theta = ca.SX.sym("theta", len(self.param_names))
        xdot, outs = self._symbolic_copy(base, theta).equations(list(ca.vertsplit(x)),
                                                                 list(ca.vertsplit(u)))
        xdot = ca.vertcat(*xdot)
        uext = ca.vertcat(u, theta)
        w = ca.jacobian(xdot, x) - ca.diag(self._bulk_growth(base, x, xdot))
        self.output_names = (*_PUMP_OUTPUTS, *(f"{f}.{n}" for f in self.functions
                                              for n in _SECTION_OUTPUTS))
        self.out_function = ca.Function("twin_replay_out", [x, uext],
                                        [ca.vertcat(*[outs[n] for n in self.output_names])])
        want = compile if compile is not None else ci.compiler() is not None
        duck = _ParametricCircuit(
            base.state_names, (*base.input_names, *self.param_names),
            ca.Function("twin_replay_fjs", [x, uext], [xdot, w], ["x", "u"], ["xdot", "w"]),
            ca.Function("twin_replay_f", [x, uext], [xdot], ["x", "u"], ["xdot"]),
            base.pressure_states, self.oil, want)
        self.integrator = ci.FixedStepIntegrator(duck, dt=self.dt, compile=want)
        self.compiled = self.integrator.compiled

    def _symbolic_copy(self, base: ci.Circuit, theta: ca.SX) -> ci.Circuit:
        """The circuit with the replay parameters replaced by the symbols ``theta``."""
        sym = dict(zip(self.param_names, ca.vertsplit(theta), strict=True))
        pump_keys = {n.replace(".", "__"): sym[n] for n, p in REPLAY_PARAMETERS.items()
                     if p.set == "pump"}
        pump = PumpParams.from_paramset(self.pump.source.replace(**pump_keys))
        vp = base.valve  # with the circuit's LS drain
        valve = dataclasses.replace(
            vp, meter_in=_ScaledCurve(vp.meter_in, sym["meter_in.area_scale"]))
        out = copy.copy(base)  # equations() reads spec, supply, valve, oil, cylinders
        out.supply = ci.PumpSupply(pump, self.oil)
        out.valve = valve
        return out

    @staticmethod
    def _bulk_growth(base: ci.Circuit, x: ca.SX, xdot: ca.SX) -> ca.SX:
        """The destabilising diagonal term the circuit's integrator leaves out of its matrix
        (:meth:`twin.hydraulics.circuit.Circuit.integration_matrix`, same formula)."""
        corr = ca.SX.zeros(x.numel())
        for i in base.pressure_states:
            dlnb = ca.jacobian(ca.log(base.oil.bulk_modulus(x[i])), x[i])
            corr[i] = ca.fmax(xdot[i] * dlnb, 0.0)
        return corr

    # ---------------------------------------------------------------- running
    def theta(self, params: Mapping[str, float] | None = None) -> np.ndarray:
        """Parameter input vector (SI) from named values; the rest nominal."""
        values = dict(self.nominal)
        for k, v in (params or {}).items():
            if k not in values:
                raise KeyError(k)
            values[k] = float(v)
        return np.array([values[n] for n in self.param_names])

    def input_matrix(self, inputs: ReplayInputs, params: Mapping[str, float] | None = None
                     ) -> np.ndarray:
        """Circuit inputs plus parameters at the middle of every step, (n_steps, nu)."""
        c = self.circuit
        n = inputs.n_steps
        u = np.tile(c.u(), (n, 1))
        # Commands (pilots, shaft speed) are held from the start of a step, as the
        # co-simulation's operator gives them; the port pressures, which in a machine
        # change with the flow the step delivers, at the middle of the step.
        start = inputs.t_steps[:-1]
        mid = start + 0.5 * self.dt
        for f in self.functions:
            u[:, c.input_index(f"{f}.pilot")] = inputs.pilot(f, start)
            u[:, c.input_index(f"{f}_ext.p")] = inputs.port(f, "ext", mid)
            u[:, c.input_index(f"{f}_ret.p")] = inputs.port(f, "ret", mid)
        u[:, c.input_index("shaft_speed")] = inputs.engine_speed(start)
        return np.hstack([u, np.tile(self.theta(params), (n, 1))])

    def run(self, inputs: ReplayInputs, params: Mapping[str, float] | None = None
            ) -> HydraulicRun:
        """Replay ``inputs`` (states at every step); the model must have their sections."""
        if inputs.functions != self.functions:
            raise ValueError(f"the log drives the sections {', '.join(inputs.functions)}, the "
                             f"model has {', '.join(self.functions)}: build it with "
                             f"functions=replay_functions(log)")
        start = time.perf_counter()
        U = self.input_matrix(inputs, params)
        x = self.circuit.x0()
        for _ in range(int(round(SETTLE_S / self.dt))):
            x = self.integrator.step(x, U[0])
        X = np.empty((inputs.n_steps + 1, x.size))
        X[0] = x
        step = self.integrator.step
        for k in range(inputs.n_steps):
            x = step(x, U[k])
            X[k + 1] = x
        U = np.vstack([U, U[-1:]])
        return HydraulicRun(self, inputs, X, U, time.perf_counter() - start)


@dataclass
class HydraulicRun:
    """States (n_steps + 1, nx) and inputs of a hydraulic replay on ``inputs.t_steps``."""

    model: HydraulicReplayModel
    inputs: ReplayInputs
    x: np.ndarray
    u: np.ndarray
    wall_s: float

    def state(self, name: str) -> np.ndarray:
        return self.x[:, self.model.circuit.state_index(name)]

    def outputs(self, every: int = 1) -> dict[str, np.ndarray]:
        """Named outputs at every ``every``-th step."""
        xs, us = self.x[::every], self.u[::every]
        y = np.asarray(self.model.out_function.map(xs.shape[0])(xs.T, us.T))
        return {n: y[i] for i, n in enumerate(self.model.output_names)}

    def swash(self) -> tuple[np.ndarray, np.ndarray]:
        """(time s, swash angle rad)."""
        return self.inputs.t_steps, self.state("pump.alpha")

    def p_pump(self) -> tuple[np.ndarray, np.ndarray]:
        """(time s, pump outlet pressure Pa)."""
        return self.inputs.t_steps, self.state("p_supply")


# ============================================================================================
# inputs from a field log


@dataclass
class ReplayInputs:
    """What drives a replay, taken from a field log: time base and input signals (SI)."""

    source: str
    t_steps: np.ndarray  # s, field-log clock, step boundaries
    pilots: dict[str, tuple[Callable | None, Callable | None]]  # function -> (a, b)
    ports: dict[tuple[str, str], Callable | None]  # (function, "ext"|"ret": A|B) -> p(t)
    speed: Callable
    gaps: list[tuple[float, float]]
    notes: list[str] = field(default_factory=list)
    #: the valve sections replayed (:func:`replay_functions`)
    functions: tuple[str, ...] = FUNCTIONS

    @property
    def n_steps(self) -> int:
        return self.t_steps.size - 1

    @property
    def t_start(self) -> float:
        return float(self.t_steps[0])

    def pilot(self, function: str, t: Any) -> Any:
        """Signed pilot pressure (Pa) on the spool of ``function``: p_a - p_b."""
        a, b = self.pilots.get(function, (None, None))
        zero = np.zeros_like(np.asarray(t, dtype=float))
        return (a(t) if a else zero) - (b(t) if b else zero)

    def pilot_line(self, function: str, side: str, t: Any) -> Any:
        a, b = self.pilots.get(function, (None, None))
        fn = a if side == "a" else b
        return fn(t) if fn else np.zeros_like(np.asarray(t, dtype=float))

    def port(self, function: str, side: str, t: Any) -> Any:
        fn = self.ports.get((function, side))
        if fn is None:
            return np.full(np.shape(t), FALLBACK_PORT_PRESSURE)
        return fn(t)

    def engine_speed(self, t: Any) -> Any:
        return self.speed(t)

    def settled(self, t: np.ndarray) -> np.ndarray:
        """False within :data:`GAP_SETTLE_S` after the end of a gap (and inside it)."""
        ok = np.ones(np.shape(t), bool)
        for a, b in self.gaps:
            ok &= ~((t > a) & (t < b + GAP_SETTLE_S))
        return ok


def check_engine_rpm(engine_rpm: float | None) -> None:
    """``--engine-rpm``: None (the log's engine speed) or a finite speed in
    :data:`ENGINE_RPM_RANGE` (NaN gave a swash of 1e300 rad, 0 and negatives ran)."""
    low, high = ENGINE_RPM_RANGE
    if engine_rpm is not None and not low <= engine_rpm <= high:  # False for NaN
        raise TwinInputError(f"{engine_rpm:g} r/min", field="--engine-rpm",
                             expected=f"an engine speed from {low:g} to {high:g} r/min")


def _check_span(log: FieldLog, dt: float) -> None:
    """At most :data:`MAX_REPLAY_S` of log time; the error names the row that stretches it."""
    t0, t1 = float(log.time[0]), float(log.time[-1])
    if t1 - t0 <= MAX_REPLAY_S:
        return
    i = int(np.argmax(np.diff(log.time)))  # the interval that stretches the log
    row = int(log.rows[i + 1]) if log.rows is not None else i + 2
    raise TwinInputError(
        f"the log spans t = {t0:g} .. {t1:g} s ({(t1 - t0) / dt:.3g} replay steps of "
        f"{dt * 1e3:g} ms); its longest interval, {log.time[i + 1] - log.time[i]:.3g} s, "
        f"ends at row {row} (t = {log.time[i + 1]:g} s)", file=log.source, field="time",
        expected=f"at most {MAX_REPLAY_S:g} s of log time (a time stamp out of place?)")


def _usable(log: FieldLog, name: str) -> bool:
    return name in log and bool(log.valid(name).any())


def replay_functions(log: FieldLog) -> tuple[str, ...]:
    """The valve sections a replay of ``log`` drives: boom, arm and bucket, and the swing
    when the log carries a swing pilot with values."""
    swing = any(_usable(log, f"pilot_{ci.SWING}_{s}") for s in "ab")
    return (*FUNCTIONS, ci.SWING) if swing else FUNCTIONS


def port_channel(function: str, side: str) -> str:
    """The field channel of a section's work port A (``side`` "ext") or B ("ret"): the
    cylinder's cap or rod side (``p_boom_ext``), the swing motor's port (``p_swing_a``)."""
    if function == ci.SWING:
        return f"p_{ci.SWING}_{'a' if side == 'ext' else 'b'}"
    return f"p_{function}_{side}"


def _unused_channel_notes(log: FieldLog, functions: Sequence[str]) -> list[str]:
    """Why channels that could drive a replay of ``functions`` do not: pilots without a
    valid value or of no replayed section, swing motor pressures without a swing pilot."""
    notes = []
    empty = [p for p in log.pilots if not _usable(log, p)]
    if empty:
        notes.append(f"pilot channels without a valid value ignored: {', '.join(empty)}")
    ignored = [p for p in log.pilots if p not in empty
               and not any(p.startswith(f"pilot_{f}_") for f in functions)]
    if ignored:
        notes.append(f"pilot channels of no modelled function ignored: {', '.join(ignored)}")
    swing_ports = [port_channel(ci.SWING, s) for s in ("ext", "ret")]
    measured = [p for p in swing_ports if _usable(log, p)]
    if measured and ci.SWING not in functions:  # a swing pilot the logger or mapping lacks
        notes.append(f"the swing is not driven: the log has swing motor pressures "
                     f"({', '.join(measured)}) but no swing pilot with values "
                     f"(pilot_{ci.SWING}_a/_b)")
    return notes


def inputs_from_field(log: FieldLog, *, dt: float = REPLAY_DT,
                      functions: Sequence[str] | None = None,
                      engine_rpm: float | None = None) -> ReplayInputs:
    """The replay inputs of a field log for ``functions`` (None: :func:`replay_functions`);
    TwinInputError naming the file and the channel when the log cannot drive a replay (no
    pilot pressure, no engine speed, longer than :data:`MAX_REPLAY_S`), or for an
    ``engine_rpm`` out of :data:`ENGINE_RPM_RANGE`."""
    check_engine_rpm(engine_rpm)
    _check_span(log, dt)
    functions = replay_functions(log) if functions is None else tuple(functions)
    pilots, notes = {}, []
    for f in functions:
        a, b = (log.interpolator(f"pilot_{f}_{s}") if _usable(log, f"pilot_{f}_{s}") else None
                for s in "ab")
        if a or b:
            pilots[f] = (a, b)
    if not pilots:
        present = ", ".join(p for p in log.pilots if _usable(log, p)) or "none"
        raise TwinInputError(f"no pilot pressure channel to drive the valve (pilot channels "
                             f"with values: {present})", file=log.source,
                             field="pilot_<function>_<a|b>",
                             expected="a column such as pilot_bucket_a_bar for boom, arm, "
                                      "bucket or swing")
    notes += _unused_channel_notes(log, functions)
    ports: dict[tuple[str, str], Callable | None] = {}
    fallback = []
    for f in functions:
        for side in ("ext", "ret"):
            name = port_channel(f, side)
            ports[(f, side)] = log.interpolator(name) if _usable(log, name) else None
            if ports[(f, side)] is None:
                fallback.append(name)
    if fallback:
        notes.append(f"no measured pressure for {', '.join(fallback)}: those ports are held "
                     f"at {FALLBACK_PORT_PRESSURE / 1e5:g} bar (assumed light constant load)")
    if _usable(log, "engine_speed"):
        speed = log.interpolator("engine_speed")
    elif engine_rpm is not None:
        w = engine_rpm * math.pi / 30.0
        speed = (lambda t: np.full(np.shape(t), w) if np.ndim(t) else w)  # noqa: E731
        notes.append(f"no engine_speed channel: constant {engine_rpm:g} r/min (--engine-rpm)")
    else:
        raise TwinInputError("no engine speed channel", file=log.source, field="engine_speed",
                             expected="a column engine_speed_rpm (or give --engine-rpm)")
    t0, t1 = float(log.time[0]), float(log.time[-1])
    n = int(math.floor((t1 - t0) / dt + 1e-9))
    if n < 1:
        raise TwinInputError(f"the log spans {t1 - t0:g} s", file=log.source, field="time",
                             expected=f"at least one replay step ({dt * 1e3:g} ms)")
    return ReplayInputs(log.source, t0 + dt * np.arange(n + 1), pilots, ports, speed,
                        list(log.gaps), notes, functions)


# ============================================================================================
# results as run-log topics


@dataclass
class ReplayResult:
    """A replay as run-log topics: topic -> (TopicSpec, times s, values (n, fields))."""

    mode: str
    source: str
    topics: dict[str, tuple[Any, np.ndarray, np.ndarray]]
    notes: list[str]
    gaps: list[tuple[float, float]]
    metadata: dict[str, str]
    wall_s: float
    time_origin_s: float = 0.0
    span_s: tuple[float, float] = (math.nan, math.nan)  # first and last time (field clock)

    def channel(self, topic: str, name: str) -> tuple[np.ndarray, np.ndarray]:
        spec, t, values = self.topics[topic]
        return t, values[:, spec.names.index(name)]

    def traces(self) -> dict[str, Any]:
        """Traces under canonical field names (as ``traces_from_run`` of the written log)."""
        from twin.analysis.compare import Trace
        from twin.io.field import channel_table

        out = {}
        for info in channel_table().values():
            if info.run and info.run_topic in self.topics:
                spec = self.topics[info.run_topic][0]
                if info.run_field in spec.names:
                    t, y = self.channel(info.run_topic, info.run_field)
                    gap = 5.0 * float(np.median(np.diff(t)))
                    out[info.name] = Trace(t, y, spec.units[info.run_field], None, gap)
        return out


def _log_steps(n_steps: int, dt: float, rate_hz: float) -> int:
    """Macro steps between two logged samples (at least 1: at most one per step)."""
    return max(1, int(round(1.0 / (rate_hz * dt))))


def hydraulic_result(run: HydraulicRun, log_rate_hz: float = 1000.0) -> ReplayResult:
    """The run-log topics of a hydraulic replay: /pump, /valve/<function>, /operator."""
    model, inputs = run.model, run.inputs
    every = _log_steps(inputs.n_steps, model.dt, log_rate_hz)
    t = inputs.t_steps[::every]
    x = run.x[::every]
    y = run.outputs(every)
    c = model.circuit
    speed = run.u[::every, c.input_index("shaft_speed")]

    def st(name: str) -> np.ndarray:
        return x[:, c.state_index(name)]

    pump = np.column_stack([st("p_supply"), st("p_ls"), st("pump.alpha"), st("pump.p_c"),
                            y["pump.q_out"], st("pump.x_fc"), st("pump.x_pc"), speed,
                            y["pump.torque"]])
    topics = {tp.PUMP: (tp.PUMP_STATE, t, pump)}
    nan = np.full(t.shape, math.nan)  # the piston check is quasi-static: no position state
    for f in model.functions:
        topics[tp.VALVE_PREFIX + f] = (tp.VALVE_SECTION, t, np.column_stack([
            st(f"{f}.x_spool"), st(f"{f}.x_comp"), nan, st(f"{f}.p_int"), st(f"{f}.p_bridge"),
            y[f"{f}.p_a"], y[f"{f}.p_b"], y[f"{f}.q_port_a"], y[f"{f}.q_port_b"]]))
    topics[tp.OPERATOR] = _operator_topic(model.functions, inputs, t, speed)
    meta = {"replay.mode": "hydraulics", "replay.fallback_port_pressure_bar":
            repr(FALLBACK_PORT_PRESSURE / 1e5),
            "replay.parameters": json.dumps(dict(zip(model.param_names,
                                                     run.u[0, len(c.input_names):].tolist(),
                                                     strict=True)))}
    return ReplayResult("hydraulics", inputs.source, topics, list(inputs.notes),
                        list(inputs.gaps), meta, run.wall_s, min(0.0, inputs.t_start),
                        (float(t[0]), float(t[-1])))


def _operator_topic(functions: Sequence[str], inputs: ReplayInputs, t: np.ndarray,
                    speed: np.ndarray) -> tuple[Any, np.ndarray, np.ndarray]:
    cols = []
    for f in functions:
        cols += [inputs.pilot_line(f, "a", t), inputs.pilot_line(f, "b", t)]
    cols.append(speed)
    return tp.operator_topic(functions), t, np.column_stack(cols)


# ============================================================================================
# full mode: the coupled machine


class PilotReplayOperator:
    """An operator that plays measured pilot pressures (the cosim operator interface).

    ``command(t, lengths, speeds, state)`` returns the signed stroke fractions of the functions
    (``+`` extends): the signed pilot pressure at field time ``t_start + t`` over the pilot
    pressure that holds the spool at full stroke
    (:attr:`twin.hydraulics.valve.ValveParams.spool_full_stroke_pilot`), clipped to
    [-1, 1] (the spool is on its stop beyond). The co-simulation multiplies back by the same
    pressure, so below full stroke the valve sees the measured pilot pressure.
    """

    def __init__(self, functions: Sequence[str], inputs: ReplayInputs,
                 full_stroke_pilot: float) -> None:
        self.functions = tuple(functions)
        self.inputs = inputs
        self.full_stroke_pilot = float(full_stroke_pilot)

    def new_state(self) -> None:
        return None  # no memory: the log says everything

    def command(self, t: float, lengths: np.ndarray, speeds: np.ndarray,
                state: None = None) -> np.ndarray:
        tf = self.inputs.t_start + t
        p = np.array([float(self.inputs.pilot(f, tf)) for f in self.functions])
        return np.clip(p / self.full_stroke_pilot, -1.0, 1.0)


def default_scenario(engine_rpm: float, soil: str, duration_s: float,
                     swing_drive: bool = False, swing_deg: float = 0.0,
                     cylinders_mm: Sequence[float] | None = None) -> Any:
    """The scenario of a replay without ``--scenario``: bundled machine and parameters,
    the cylinders at ``cylinders_mm`` (boom, arm, bucket; None: mid-stroke), the swing at
    ``swing_deg``, flat ground at z = 0, ideal engine; with the bundled swing drive when
    ``swing_drive``."""
    from twin.scenario import parse_scenario

    initial: dict[str, float] = {"swing_deg": swing_deg}
    if cylinders_mm is not None:
        initial |= {f"{f}_mm": float(v) for f, v in zip(FUNCTIONS, cylinders_mm, strict=True)}
    return parse_scenario({
        "circuit": {"swing_drive": "bundled"} if swing_drive else {},
        "initial": initial,
        "meta": {"name": "replay", "description": "field-log replay (default scenario)"},
        "engine": {"speed_rpm": min(max(engine_rpm, ENGINE_RPM_RANGE[0]), ENGINE_RPM_RANGE[1]),
                   "model": "ideal"},
        "soil": {"type": soil},
        "operator": {"kind": "valve-table",
                     "valve": [{"function": "bucket", "time_s": [0.0, 1.0],
                                "opening_pct": [0.0, 0.0]}]},
        "run": {"duration_s": max(duration_s, 1e-3)},
    }, "<replay default scenario>")


def _logged_swing_deg(log: FieldLog, t: float) -> float:
    """The swing angle (deg) of the log at ``t`` (0 without a ``swing`` channel), within
    the one turn either way a scenario takes: a full replay starts there, so that its swing
    lines up with the log's (on flat ground the angle changes nothing else)."""
    if not _usable(log, ci.SWING):
        return 0.0
    angle = math.degrees(float(log.interpolator(ci.SWING)(t)))
    return angle if abs(angle) <= 360.0 else math.remainder(angle, 360.0)


def _logged_cylinders_mm(log: FieldLog, t: float) -> list[float] | None:
    """The cylinder lengths (mm: boom, arm, bucket) of the log at ``t``, when it carries all
    three (``x_boom``...); None otherwise."""
    names = [f"x_{f}" for f in FUNCTIONS]
    if not all(_usable(log, n) for n in names):
        return None
    return [float(log.interpolator(n)(t)) * 1e3 for n in names]


def _default_model(log: FieldLog, inputs: ReplayInputs, soil: str | None, duration: float,
                   notes: list[str], build_guard: Callable[[], AbstractContextManager[Any]]
                   ) -> Any:
    """The model of a full replay without ``--scenario``: the machine starts at the log's
    cylinder lengths and swing angle where it has them (else at mid-stroke and 0)."""
    from twin import cosim
    from twin.errors import TwinInputError

    speed0 = float(inputs.engine_speed(inputs.t_start))
    swing = ci.SWING in inputs.functions

    def build(cylinders_mm: list[float] | None) -> Any:
        sc = default_scenario(speed0 * 30 / math.pi, soil or "none", duration, swing,
                              _logged_swing_deg(log, inputs.t_start), cylinders_mm)
        with build_guard():
            return cosim.TwinModel.from_scenario(sc, None)

    lengths = _logged_cylinders_mm(log, inputs.t_start)
    if lengths is None:
        return build(None)
    try:
        model = build(lengths)
    except TwinInputError as exc:
        if not (exc.field or "").startswith("initial"):
            raise
        shown = ", ".join(f"{f} {v:.0f} mm" for f, v in zip(FUNCTIONS, lengths, strict=True))
        notes.append(f"the logged cylinder lengths at the start ({shown}) are outside the "
                     f"machine's strokes: the machine starts at mid-stroke")
        return build(None)
    notes.append("the machine starts at the logged cylinder lengths (x_boom, x_arm, x_bucket)")
    return model


def replay_full(log: FieldLog, *, scenario: Any = None, scenario_file: str | None = None,
                soil: str | None = None, log_rate_hz: float = 1000.0,
                engine_rpm: float | None = None, out: str | Path | None = None,
                field_path: str | Path | None = None,
                build_guard: Callable[[], AbstractContextManager[Any]] = nullcontext
                ) -> ReplayResult:
    """The coupled machine driven by the log's pilot pressures and engine speed.

    With ``out`` the run is written there while it goes, by the co-simulation's recorder
    (:class:`twin.io.sim_log.RunRecorder`: every standard topic, ``/tf``, attachments),
    on the field log's clock, with the field log ``field_path`` attached; the result then
    holds no topics. Without, the main topics are kept in memory (``result.topics``).
    ``build_guard``: the context the CasADi model is built in (the CLI passes
    :func:`twin.commands.interrupts.held_while_building`: a Ctrl-C there could be lost).
    """
    from twin import cosim
    from twin.prime_mover import PrimeMoverState

    inputs = inputs_from_field(log, engine_rpm=engine_rpm)
    duration = inputs.n_steps * REPLAY_DT
    speed0 = float(inputs.engine_speed(inputs.t_start))
    swing = ci.SWING in inputs.functions  # a logged swing pilot: the machine has the drive
    notes = [n for n in inputs.notes if not n.startswith("no measured pressure")]
    notes.append("full mode: the measured cylinder pressures are not used (the machine "
                 "makes its own); the shaft follows the measured engine speed")
    if scenario is None:
        model = _default_model(log, inputs, soil, duration, notes, build_guard)
        scenario = model.scenario
    else:
        updates = {"run": scenario.run.model_copy(update={"duration_s": duration,
                                                           "macro_step_ms": REPLAY_DT * 1e3})}
        if soil is not None:
            updates["soil"] = scenario.soil.model_copy(update={"type": soil})
        if swing and not has_swing_drive(scenario):
            updates["circuit"] = scenario.circuit.model_copy(update={"swing_drive": "bundled"})
            notes.append("the swing drive (bundled) is added to the scenario's circuit: the "
                         "log carries a swing pilot")
        scenario = scenario.model_copy(update=updates)
        with build_guard():
            model = cosim.TwinModel.from_scenario(scenario, scenario_file)
    model.operator = PilotReplayOperator(model.sections, inputs, model.pilot_full)
    model.engine = None  # the measured speed drives the shaft
    model.engine_speed = speed0
    every = _log_steps(inputs.n_steps, REPLAY_DT, log_rate_hz)
    origin = min(0.0, inputs.t_start)
    meta = {"kind": "replay", "replay.mode": "full", "replay.soil": scenario.soil.type,
            "replay.time_origin_s": repr(origin), "replay.notes": json.dumps(notes),
            "replay.gaps": json.dumps(list(inputs.gaps))}
    model.settings = dataclasses.replace(model.settings, log_rate_hz=1.0 / (every * REPLAY_DT))
    if out is not None:
        from twin.io.sim_log import RunRecorder

        meta["replay.field_source"] = str(field_path)
        recorder: Any = RunRecorder(out, model, extra_metadata=meta,
                                    extra_attachments=_field_attachment(field_path))
        shift = inputs.t_start - origin

        def record(s: Any) -> None:
            recorder(dataclasses.replace(s, t=s.t + shift))  # on the field log's clock
    else:
        recorder = _FullRecorder(model, inputs, 1)
        record = recorder.sample
    count = [0]

    def on_sample(s: Any) -> None:
        if count[0] % every == 0:
            record(s)
        count[0] += 1
        # the shaft follows the measurement (set for the next step)
        s.omega = PrimeMoverState(float(inputs.engine_speed(inputs.t_start + s.t)),
                                  s.omega.work_j, s.omega.friction_j)

    start = time.perf_counter()
    model.settings = dataclasses.replace(model.settings, log_rate_hz=1.0 / REPLAY_DT)
    status = "complete"
    try:
        _, summary = cosim.simulate(model, on_sample=on_sample, duration=duration)
        status = summary.status
    except BaseException as exc:
        status = f"failed: {type(exc).__name__}: {exc}"
        raise
    finally:
        if out is not None:
            recorder.close(status)
    if status == "interrupted":  # simulate() stops on Ctrl-C and returns: not a replay result
        raise KeyboardInterrupt
    meta["replay.summary"] = json.dumps(summary.to_json())
    topics = recorder.topics() if out is None else {}
    return ReplayResult("full", inputs.source, topics, notes, list(inputs.gaps), meta,
                        time.perf_counter() - start, origin,
                        (inputs.t_start, inputs.t_start + duration))


def _field_attachment(field_path: str | Path | None) -> dict[str, tuple[str, bytes]]:
    """``field/<name>`` -> (media type, bytes) of the field log file (empty if None)."""
    if field_path is None:
        return {}
    path = Path(field_path)
    data = path.read_bytes()
    media = "application/x-mcap" if data.startswith(b"\x89MCAP") else "text/csv"
    return {FIELD_ATTACHMENT_PREFIX + path.name: (media, data)}


class _FullRecorder:
    """Collects the run-log topics of a full replay, every ``every``-th macro step."""

    def __init__(self, model: Any, inputs: ReplayInputs, every: int) -> None:
        self.model, self.inputs, self.every = model, inputs, every
        self.k = 0
        self.rows: dict[str, list[np.ndarray]] = {}
        self.t: list[float] = []
        c = model.circuit
        self.si = {n: c.state_index(n) for n in c.state_names}
        self.o = model.out_index
        from twin.io.sim_log import SWING_OUTPUTS  # the /swing_drive fields' outputs

        self._swing_out = [self.o[f"{ci.SWING}.{k}"] for k in SWING_OUTPUTS] \
            if model.swing_drive else []

    def sample(self, s: Any) -> None:
        k, self.k = self.k, self.k + 1
        if k % self.every:
            return
        m, x, y = self.model, s.x, s.y
        o, si = self.o, self.si
        self.t.append(self.inputs.t_start + s.t)
        pump = [x[si["p_supply"]], x[si["p_ls"]], x[si["pump.alpha"]], x[si["pump.p_c"]],
                y[o["pump.q_out"]], x[si["pump.x_fc"]], x[si["pump.x_pc"]],
                s.u[m.u_shaft], y[o["pump.torque"]]]
        self._add(tp.PUMP, pump)
        for f in m.sections:
            self._add(tp.VALVE_PREFIX + f, [
                x[si[f"{f}.x_spool"]], x[si[f"{f}.x_comp"]], math.nan, x[si[f"{f}.p_int"]],
                x[si[f"{f}.p_bridge"]], y[o[f"{f}.p_a"]], y[o[f"{f}.p_b"]],
                y[o[f"{f}.q_port_a"]], y[o[f"{f}.q_port_b"]]])
        anchors_a, anchors_b = m.machine.cylinder_anchors(s.mech.q)
        for i, f in enumerate(m.functions):
            self._add(tp.CYLINDER_PREFIX + f, [
                s.u[m.u_len[i]], s.u[m.u_speed_cyl[i]], y[o[f"{f}.force"]],
                y[o[f"{f}.p_head"]], y[o[f"{f}.p_rod"]], y[o[f"{f}.q_head"]],
                y[o[f"{f}.q_rod"]], *anchors_a[i], *anchors_b[i]])
        if self._swing_out:
            self._add(tp.SWING_DRIVE, [y[i] for i in self._swing_out])
        joints = m.machine.joint_names
        q, v = np.asarray(s.mech.q), np.asarray(s.mech.v)
        self._add(tp.JOINTS, [val for j in joints
                              for val in (q[m.machine.q_index(j)], v[_v_index(m.machine, j)])])
        tt = self.t[-1]
        ops = []
        for f in m.sections:
            ops += [float(self.inputs.pilot_line(f, "a", tt)),
                    float(self.inputs.pilot_line(f, "b", tt))]
        self._add(tp.OPERATOR, [*ops, s.u[m.u_shaft]])

    def _add(self, topic: str, values: Sequence[float]) -> None:
        self.rows.setdefault(topic, []).append(np.asarray(values, dtype=float))

    def topics(self) -> dict[str, tuple[Any, np.ndarray, np.ndarray]]:
        m = self.model
        specs = {tp.PUMP: tp.PUMP_STATE, tp.OPERATOR: tp.operator_topic(m.sections),
                 tp.JOINTS: tp.joint_states_topic(m.machine.joint_names),
                 tp.SWING_DRIVE: tp.SWING_DRIVE_STATE}
        specs |= {tp.VALVE_PREFIX + f: tp.VALVE_SECTION for f in m.sections}
        specs |= {tp.CYLINDER_PREFIX + f: tp.CYLINDER for f in m.functions}
        t = np.asarray(self.t)
        return {name: (specs[name], t, np.vstack(rows)) for name, rows in self.rows.items()}


def _v_index(machine: Any, joint: str) -> int:
    """Velocity index of a one-dof joint (= its configuration index for revolute joints
    of a fixed-base model)."""
    return machine.q_index(joint)


# ============================================================================================
# the whole replay, and the run log


def replay(log: FieldLog, *, mode: str = "hydraulics", pump: PumpParams | None = None,
           valve: ValveParams | None = None, scenario: Any = None,
           scenario_file: str | None = None, soil: str | None = None,
           log_rate_hz: float = 1000.0, engine_rpm: float | None = None,
           model: HydraulicReplayModel | None = None, out: str | Path | None = None,
           field_path: str | Path | None = None) -> ReplayResult:
    """Replay a field log in ``mode`` (module docstring).

    ``out``/``field_path``: a full replay is written to ``out`` while it runs (see
    :func:`replay_full`); a hydraulic one is written by :func:`write_replay_log`."""
    if mode not in MODES:
        raise TwinInputError(f"mode {mode!r}", field="--mode", expected=" or ".join(MODES))
    if mode == "full":
        return replay_full(log, scenario=scenario, scenario_file=scenario_file, soil=soil,
                           log_rate_hz=log_rate_hz, engine_rpm=engine_rpm, out=out,
                           field_path=field_path)
    inputs = inputs_from_field(log, engine_rpm=engine_rpm)
    model = model or HydraulicReplayModel(pump, valve, functions=inputs.functions)
    return hydraulic_result(model.run(inputs), log_rate_hz)


FIELD_ATTACHMENT_PREFIX = "field/"


def write_replay_log(result: ReplayResult, path: str | Path, *, field_path: str | Path,
                     pump: PumpParams | None = None, valve: ValveParams | None = None,
                     scenario: Any = None
                     ) -> dict[str, int]:
    """Write ``result`` as a twin run log (MCAP) with the field log attached.

    The field log file travels as attachment ``field/<file name>`` (its bytes unchanged:
    :func:`field_log_from_run` reads it back); the metadata record says where it came from
    (``replay.field_source``), the mode and the notes. Returns messages per topic.
    """
    from twin.io.log import RunLogWriter

    if not result.topics:
        raise ValueError("a full replay is written while it runs (replay_full(out=...))")
    field_path = Path(field_path)
    origin = result.time_origin_s
    attachments = _field_attachment(field_path)
    if pump is not None:
        attachments["pump.toml"] = ("application/toml", pump.source.text.encode())
    if valve is not None:
        attachments["valve.toml"] = ("application/toml", valve.params.text.encode())
    # the files' text lacks the scenario's own values: those of the pump and the valve, the
    # files a hydraulic replay runs (its swing section is a valve section: no drive)
    used = {k: v for k, v in parameter_overrides_of(scenario).items() if k in ("pump", "valve")}
    attachments |= tp.override_attachment(used)
    meta = {"kind": "replay", "replay.field_source": str(field_path),
            "replay.time_origin_s": repr(origin), "replay.notes": json.dumps(result.notes),
            "replay.gaps": json.dumps(result.gaps), "replay.wall_s": repr(result.wall_s),
            **result.metadata}
    specs = {topic: spec for topic, (spec, _, _) in result.topics.items()}
    with RunLogWriter(path, topics=specs, attachments=attachments, metadata=meta) as writer:
        streams = [(topic, t - origin, v) for topic, (_, t, v) in result.topics.items()]
        n = max(t.size for _, t, _ in streams)
        for i in range(n):
            for topic, t, v in streams:
                if i < t.size:
                    writer.write(topic, float(t[i]), v[i].tolist())
        return writer.message_counts()


def field_log_from_run(path: str | Path) -> FieldLog | None:
    """The field log attached to a replay run log (None if it has none)."""
    import tempfile

    from twin.io.field import read_field_log
    from twin.io.reader import RunLog

    log = RunLog.open(path)
    for name, att in log.attachments.items():
        if name.startswith(FIELD_ATTACHMENT_PREFIX):
            with tempfile.TemporaryDirectory() as tmp:
                copy_path = Path(tmp) / Path(name).name
                copy_path.write_bytes(att.data)
                field_log = read_field_log(copy_path)
            field_log.source = name
            return field_log
    return None


__all__ = [
    "ENGINE_RPM_RANGE", "FALLBACK_PORT_PRESSURE", "GAP_SETTLE_S", "MAX_REPLAY_S", "MODES",
    "REPLAY_PARAMETERS", "check_engine_rpm",
    "HydraulicReplayModel", "HydraulicRun", "PilotReplayOperator", "ReplayInputs",
    "ReplayParameter", "ReplayResult", "field_log_from_run", "hydraulic_result",
    "inputs_from_field", "ls_bleed_of", "nominal_values", "port_channel", "pump_and_valve",
    "replay", "replay_circuit_spec", "replay_full", "replay_functions", "write_replay_log",
]
