"""Co-simulation master: machine (Pinocchio) + hydraulic circuit (CasADi) + soil + operator.

One macro step ``h`` (1 ms by default) advances everything, in this order (a Gauss–Seidel,
"staggered" coupling):

1. the operator turns the plan into signed spool strokes, hence pilot pressures;
2. the hydraulic circuit advances over ``h`` (linearly implicit Rosenbrock ROS2, stiff-safe,
   :class:`twin.hydraulics.circuit.FixedStepIntegrator`) with each cylinder's length and
   speed from the mechanics at the start of the step; it returns the cylinder forces;
3. the soil gives the force on the bucket tip (Reece wedge, :mod:`twin.soil`);
4. the mechanics advance over ``h`` with those forces (semi-implicit Euler on the
   constrained dynamics plus projection onto the loop, :class:`twin.mechanics.Machine`);
5. the prime mover advances with the pump's shaft torque.

Why this coupling: the stiff part (small oil volumes, bulk modulus 17 000 bar, orifices)
is integrated implicitly inside the circuit; what crosses the port is the cylinder
length/speed and force, whose coupling frequency (the oil-column resonance of each cylinder
with the linkage inertia, 10–50 Hz here) is far below 1/h, and the staggered update of a
mass on an oil spring is the symplectic Euler scheme, stable for ω h < 2. A monolithic
reference (:func:`simulate_monolithic`: one scipy Radau solve of the mechanics and the
circuit together) checks it.

Energy bookkeeping (J, from t = 0): engine (shaft) work = hydraulic losses + hydraulic
storage + mechanical energy change (kinetic + potential) + work on the soil and payload.
``energy_balance_rel_error`` in the summary is the residual over the engine work.
"""

from __future__ import annotations

import bisect
import copy
import dataclasses
import json
import math
import time
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from twin import prime_mover as pm
from twin.errors import SimulationDiverged, TwinInputError
from twin.hydraulics.circuit import (
    MACHINE_LS_DRAIN,
    SWING,
    Circuit,
    FastCall,
    FixedStepIntegrator,
    PumpSupply,
    compression_energy_table,
    machine_circuit_spec,
    maybe_compile,
)
from twin.hydraulics.cylinder import geometry_from_machine, machine_cylinder
from twin.hydraulics.motor import SwingDrive, load_swing_drive_params, swing_drive_from
from twin.mechanics.machine import Machine, MechState, default_machine_toml
from twin.mechanics.machine_data import machine_data_schema
from twin.motion.operator import (
    FlowGain,
    PlanExcess,
    TrackingOperator,
    ValveTableOperator,
    plan_excesses,
)
from twin.motion.trajectory import (
    QuinticTrajectory,
    TipSpaceTrajectory,
    heuristic_via_velocities,
)
from twin.params import parse_overrides
from twin.results import machine_moving
from twin.scenario import (
    FUNCTIONS,
    ParameterOverrides,
    Scenario,
    has_swing_drive,
    named_file,
    parameter_overrides,
    pump_and_valve,
    swing_drive_file,
)

DEG = math.pi / 180.0
RPM = math.pi / 30.0

#: loss groups of the run summary: (group, predicate on the circuit's loss output name)
#: LS line drain of the machine circuit (m): the 0.38 mm drain of twin.hydraulics.circuit,
#: with which the flow-sharing rig targets hold (3-5 %; 20-37 % off with the thesis's 0.75 mm
#: bench bleed of §6.5.2). Open question (issue #3/#4): the 0.75 mm bleed damps the LS loop
#: of the dig cycles far better (p_s std 3-12 bar in the lift against 30-70 bar).
MACHINE_LS_BLEED = MACHINE_LS_DRAIN

LOSS_GROUPS: tuple[tuple[str, Callable[[str], bool]], ...] = (
    ("pump", lambda n: n.startswith("loss.pump.")),
    ("relief", lambda n: "relief" in n),
    ("friction", lambda n: n.endswith("friction")),
    ("metering", lambda n: "meter" in n or "bridge_port" in n),
    ("compensators", lambda n: "compensator" in n or "ls_selector" in n or "ls_bleed" in n),
    ("leakage", lambda n: n.endswith("leakage")),
)


def loss_group(name: str) -> str:
    for group, match in LOSS_GROUPS:
        if match(name):
            return group
    return "other"


# ============================================================================================
# the fixed description of a run


@dataclass(frozen=True)
class CosimSettings:
    dt: float = 1e-3  # macro step (s)
    duration: float = 10.0  # s
    log_rate_hz: float = 1000.0
    hyd_substeps: int = 1
    max_pressure: float = 600e5  # Pa: beyond this the run is stopped as diverged


class TwinModel:
    """Everything fixed about a run: machine, circuit, engine, soil description, operator.

    Build it from a scenario with :meth:`from_scenario`. The changing state lives in
    :class:`TwinState`, so one model can run many times (sweeps) and be shared read-only.
    """

    def __init__(self, machine: Machine, circuit: Circuit, settings: CosimSettings, *,
                 engine_speed: float, engine: pm.PrimeMoverParams | None,
                 operator: Any, q0: np.ndarray, soil: Any = None, terrain: Any = None,
                 contact_setup: Any = None, scenario: Scenario | None = None,
                 scenario_file: str | None = None,
                 fuel_engine: pm.PrimeMoverParams | None = None) -> None:
        self.machine = machine
        self.circuit = circuit
        self.settings = settings
        self.engine_speed = engine_speed
        self.engine = engine
        self.operator = operator
        self.q0 = q0
        self.soil = soil
        self.terrain = terrain
        self.contact_setup = contact_setup
        self.scenario = scenario
        self.scenario_file = scenario_file
        #: the engine file whose Willans line gives the fuel (the scenario's engine.params,
        #: read for an ideal engine too: it burns the fuel of the torque it delivers)
        self.fuel_engine = fuel_engine or engine or pm.load_prime_mover()
        # an engine built in Python may have no fuel line (PrimeMoverParams' default): the
        # bundled one's, not a crash at the first step
        self.fuel = self.fuel_engine.fuel or pm.load_prime_mover().fuel
        #: the cylinders' functions; ``sections`` adds the swing when the circuit drives it
        self.functions = tuple(machine.cylinder_names)
        self.swing_drive = SWING in circuit.motors
        self.sections = self.functions + ((SWING,) if self.swing_drive else ())
        self.integrator = FixedStepIntegrator(circuit, dt=settings.dt,
                                              substeps=settings.hyd_substeps)
        # compiled with the circuit's own functions, or not at all (TWIN_NO_CODEGEN, a
        # sweep's short cases): a C compilation is ~25 s the first time
        self._out = FastCall(maybe_compile(circuit.out_function) if circuit.compiled
                             else circuit.out_function)
        names = circuit.output_names
        self.out_index = {n: i for i, n in enumerate(names)}
        self.force_idx = np.array([self.out_index[f"{c}.force"] for c in self.functions])
        self.loss_names = tuple(n for n in names if n.startswith("loss."))
        self.loss_idx = np.array([self.out_index[n] for n in self.loss_names])
        # outputs the macro step reads by name, looked up once (not per step)
        self.i_power_input = self.out_index["power.input"]
        self.i_stored_other = self.out_index["power.stored_other"]
        self.i_pump_torque = self.out_index["pump.torque"]
        self.i_dp_margin = self.out_index["dp_margin"]
        self.loss_groups = tuple(sorted({loss_group(n) for n in self.loss_names}))
        self._group_of = np.array([self.loss_groups.index(loss_group(n))
                                   for n in self.loss_names])
        self.u_pilot = np.array([circuit.input_index(f"{c}.pilot") for c in self.sections])
        self.u_len = np.array([circuit.input_index(f"{c}.length") for c in self.functions])
        self.u_speed_cyl = np.array([circuit.input_index(f"{c}.speed") for c in self.functions])
        self.u_shaft = circuit.input_index("shaft_speed")
        self.u_swing_speed = circuit.input_index(f"{SWING}.speed") if self.swing_drive else -1
        self.i_swing_torque = self.out_index[f"{SWING}.torque"] if self.swing_drive else -1
        # the swing joint's place in q and in v (the same: every joint is a 1-dof revolute)
        self.swing_iv = machine.q_index(machine.swing_joint)
        #: outputs that act on the mechanics: the cylinder forces, then the swing torque
        self.actuator_idx = np.append(self.force_idx, self.i_swing_torque) \
            if self.swing_drive else self.force_idx
        self.pressure_idx = np.array(circuit.pressure_states, dtype=int)
        vp = circuit.valve
        self.pilot_full = vp.spool_full_stroke_pilot
        self.valve = vp
        self._energy_grid = compression_energy_table(circuit.oil)
        self._fixed_vols = [(circuit.state_index(n), v)
                            for n, v in circuit.fixed_volumes().items()]

    # ---------------------------------------------------------------- building
    @classmethod
    def from_scenario(cls, sc: Scenario, scenario_file: str | None = None,
                      base_dir: Path | None = None, *, parts: dict | None = None,
                      compile: bool | None = None) -> TwinModel:
        """The model of a scenario (every machine-dependent check on the way: files, joint
        limits, reach, strokes, soil type).

        ``parts``: a memo the caller keeps between builds (a sweep's worker does). The
        machine, the circuit and the operator's plan are reused, so scenarios with the same
        machine, circuit or operator fields (and unchanged files) share them; a memo is
        for one thread (a Machine's Pinocchio work areas are written by every step). The
        circuit is ~80 % of a valve-table build (~0.3 s CPU, ~20 s more on a first C
        compilation), the tip-space plan of a dig cycle ~2.5 s (an inverse kinematics
        solve every 50 ms of the trajectory).

        ``compile``: generate and compile the circuit's functions to C (None: when a
        compiler exists and ``TWIN_NO_CODEGEN`` is not 1). A first compilation of a circuit
        costs ~25 s, later ones load from the disk cache; CasADi's virtual machine runs a
        step ~1.6x slower but gives the same figures to round-off."""
        base = _base_dir(scenario_file, base_dir)
        machine = _scenario_machine(sc, scenario_file, base, parts)
        circuit = _memo(parts, ("circuit", compile, *circuit_key(sc, scenario_file, base)),
                        lambda: _scenario_circuit(machine, sc, scenario_file, base, compile))
        settings = CosimSettings(dt=sc.run.macro_step_ms * 1e-3, duration=sc.run.duration_s,
                                 log_rate_hz=sc.run.log_rate_hz,
                                 max_pressure=sc.run.divergence_pressure_bar * 1e5)
        engine_file = _scenario_engine_file(sc, scenario_file, base)
        engine = engine_file if sc.engine.model == "diesel" else None
        plan = _memo(parts, _plan_key(sc, base), lambda: operator_plan(machine, sc, scenario_file))
        operator = make_operator(machine, circuit, sc, scenario_file, plan=plan)
        q0 = initial_pose(machine, sc, scenario_file, plan)
        soil, terrain, setup = make_soil(sc, scenario_file)
        return cls(machine, circuit, settings, engine_speed=sc.engine.speed_rpm * RPM,
                   engine=engine, operator=operator, q0=q0, soil=soil, terrain=terrain,
                   contact_setup=setup, scenario=sc, scenario_file=scenario_file,
                   fuel_engine=engine_file)

    def outputs(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Circuit outputs y(x, u), a new array. Through the compiled function's own input
        buffers when it has them (the macro step calls this every 1 ms: ~2 us saved)."""
        if not self._out.buffered:
            return np.array(self._out(x, u)[0], copy=True)
        x_in, u_in = self._out.inputs()
        x_in[:] = x
        u_in[:] = u
        return self._out.evaluate()[0].copy()

    def actuator_state(self, q: np.ndarray, v: np.ndarray, kin: Any
                       ) -> tuple[np.ndarray, np.ndarray]:
        """What the operator reads of each section's actuator: the cylinder lengths (m) and
        speeds (m/s), then with the swing drive the swing angle (rad) and rate (rad/s)."""
        if not self.swing_drive:
            return kin.lengths, kin.speeds
        i = self.swing_iv
        return np.append(kin.lengths, q[i]), np.append(kin.speeds, v[i])

    def set_mechanics_inputs(self, u: np.ndarray, v: np.ndarray, kin: Any) -> None:
        """Write into the circuit inputs ``u`` what the mechanics gives the circuit: each
        cylinder's length (m) and speed (m/s), and with the swing drive the swing rate
        (rad/s) from the joint rates ``v``."""
        u[self.u_len] = kin.lengths
        u[self.u_speed_cyl] = kin.speeds
        if self.swing_drive:
            u[self.u_swing_speed] = v[self.swing_iv]

    def swing_torque(self, y: np.ndarray) -> float:
        """Torque of the swing drive on the swing joint (N m; 0 without the drive)."""
        return float(y[self.i_swing_torque]) if self.swing_drive else 0.0

    def plan_excesses(self) -> list[PlanExcess]:
        """Where a trajectory operator's plan asks more oil of a section (its lever at the
        limit) or of the pump (full displacement at the set speed) than they give
        (:func:`twin.motion.operator.plan_excesses`); [] for a valve table."""
        if not isinstance(self.operator, TrackingOperator) or self.scenario is None:
            return []
        via = self.scenario.operator.via
        pump = getattr(self.circuit.supply, "model", None)
        q_pump = pump.params.swash.d_max * self.engine_speed if pump is not None else None
        return plan_excesses(self.operator, via[0].t_s, via[-1].t_s, q_pump)

    def stored_fixed_energy(self, x: np.ndarray) -> float:
        """Compression energy of the circuit's constant-volume nodes (J)."""
        grid, w = self._energy_grid
        return float(sum(v * np.interp(x[i], grid, w) for i, v in self._fixed_vols))


def check_scenario(sc: Scenario, scenario_file: str | None = None,
                   base_dir: Path | None = None, *, parts: dict | None = None) -> None:
    """Every check :meth:`TwinModel.from_scenario` makes, without building the circuit
    (its CasADi equations and C code are most of a build): a sweep checks all its cases
    before any run starts. ``parts`` as there; it also keeps what each check found, so
    cases that differ only in other fields are checked once."""
    base = _base_dir(scenario_file, base_dir)
    machine = _scenario_machine(sc, scenario_file, base, parts)
    _memo(parts, ("circuit files", _circuit_key(sc, base)),
          lambda: _circuit_parameters(sc, scenario_file, base))
    _memo(parts, ("engine", _file_key(named_file(sc.engine.params, base))),
          lambda: _scenario_engine_file(sc, scenario_file, base))
    plan = _memo(parts, _plan_key(sc, base), lambda: operator_plan(machine, sc, scenario_file))
    _memo(parts, ("pose", *_plan_key(sc, base), sc.initial.model_dump_json()),
          lambda: initial_pose(machine, sc, scenario_file, plan))
    _memo(parts, ("soil", sc.soil.model_dump_json(), sc.terrain.model_dump_json()),
          lambda: make_soil(sc, scenario_file))


def _memo(parts: dict | None, key: tuple, build: Callable[[], Any]) -> Any:
    """``build()``, kept in ``parts`` under ``key`` (always built anew without a memo)."""
    if parts is None:
        return build()
    if key not in parts:
        parts[key] = build()
    return parts[key]


def _base_dir(scenario_file: str | None, base_dir: Path | None) -> Path:
    """The folder a scenario's relative file names are read from."""
    return base_dir or (Path(scenario_file).parent if scenario_file else Path.cwd())


def _file_key(path: Path | None) -> tuple | None:
    """A named file in a memo key: its path and (st_mtime_ns, st_size), so that a file
    edited between two builds (a long-lived Dask worker, the next sweep) is read anew."""
    if path is None:
        return None
    try:
        stat = path.stat()
    except OSError:  # not kept: the build that follows reports the file
        return (path,)
    return (path, stat.st_mtime_ns, stat.st_size)


def _machine_files(sc: Scenario, base: Path) -> tuple[Path | None, Path | None]:
    return named_file(sc.machine.urdf, base), named_file(sc.machine.machine, base)


def _machine_key(sc: Scenario, base: Path) -> tuple:
    return (*(_file_key(p) for p in _machine_files(sc, base)),
            json.dumps(sc.machine.overrides, sort_keys=True, default=repr))


def _plan_key(sc: Scenario, base: Path) -> tuple:
    # the swing's part of a plan: its via angles, or the initial angle a drive holds
    swing = (has_swing_drive(sc), sc.initial.swing_deg)
    return ("plan", _machine_key(sc, base), sc.operator.model_dump_json(), swing)


def _circuit_key(sc: Scenario, base: Path) -> tuple:
    c = sc.circuit
    return (_file_key(named_file(c.pump, base)), _file_key(named_file(c.valve, base)),
            _file_key(swing_drive_file(sc, base)) if has_swing_drive(sc) else None,
            c.pump_displacement_cm3_r, c.ls_bleed_mm,
            json.dumps([c.pump_overrides, c.valve_overrides, c.swing_overrides],
                       sort_keys=True, default=repr))


def _scenario_machine(sc: Scenario, scenario_file: str | None, base: Path,
                      parts: dict | None) -> Machine:
    urdf, data = _machine_files(sc, base)

    def load() -> Machine:
        with _named_by(scenario_file, {"machine.urdf": urdf, "machine.machine": data}):
            values, at = machine_overrides(sc, scenario_file, data)
            return Machine.load(urdf, data, values=values, values_at=at)
    return _memo(parts, ("machine", *_machine_key(sc, base)), load)


def machine_overrides(sc: Scenario, scenario_file: str | None, data_file: Path | None
                      ) -> tuple[dict[str, tuple[Any, str]], tuple[str, str]]:
    """A scenario's ``[machine.overrides]`` in SI (key -> (value, source)), checked against
    the keys of its machine data file, and where they came from (file, field)."""
    at = (scenario_file or "scenario", "machine.overrides")
    if not sc.machine.overrides:
        return {}, at
    schema = machine_data_schema(data_file or default_machine_toml())
    return parse_overrides(sc.machine.overrides, schema, file=at[0], field=at[1]), at


def _circuit_files(sc: Scenario, base: Path) -> dict[str, Path | None]:
    files = {"circuit.pump": named_file(sc.circuit.pump, base),
             "circuit.valve": named_file(sc.circuit.valve, base)}
    if has_swing_drive(sc):
        files["circuit.swing_drive"] = swing_drive_file(sc, base)
    return files


def _swing_drives(sc: Scenario | None, base: Path | None,
                  overrides: ParameterOverrides | None = None) -> dict[str, SwingDrive]:
    """The scenario's swing drive by motor name when its circuit has one (its ``[circuit]
    swing_drive`` file, else the bundled one, with its ``swing_overrides``: ``overrides``
    if already parsed); empty otherwise."""
    if sc is None or not has_swing_drive(sc):
        return {}
    values = (overrides or parameter_overrides(sc)).swing
    params = load_swing_drive_params(swing_drive_file(sc, base or Path.cwd()), values)
    return {SWING: swing_drive_from(params, SWING)}


def circuit_key(sc: Scenario, scenario_file: str | None = None,
                base_dir: Path | None = None) -> tuple:
    """What a scenario's circuit is made of (machine and circuit files with their mtime and
    size, displacement, LS drain): scenarios with equal keys have the same circuit."""
    base = _base_dir(scenario_file, base_dir)
    return _machine_key(sc, base), _circuit_key(sc, base)


def _scenario_circuit(machine: Machine, sc: Scenario, scenario_file: str | None,
                      base: Path, compile: bool | None = None) -> Circuit:
    overrides = parameter_overrides(sc, scenario_file)  # errors name the scenario itself
    with _named_by(scenario_file, _circuit_files(sc, base)):
        return machine_circuit(machine, sc, base, compile=compile, overrides=overrides)


def _circuit_parameters(sc: Scenario, scenario_file: str | None, base: Path) -> None:
    """Read the pump and valve files, and the swing drive's, as :func:`machine_circuit`
    does (errors only)."""
    files = _circuit_files(sc, base)
    overrides = parameter_overrides(sc, scenario_file)
    with _named_by(scenario_file, files):
        pump_and_valve(sc, base, overrides=overrides)
        _swing_drives(sc, base, overrides)


def _scenario_engine_file(sc: Scenario, scenario_file: str | None,
                          base: Path) -> pm.PrimeMoverParams:
    """The scenario's engine file: the diesel's dynamics, and every run's fuel."""
    params = named_file(sc.engine.params, base)
    with _named_by(scenario_file, {"engine.params": params}):
        return pm.load_prime_mover(params)


@contextmanager
def _named_by(scenario_file: str | None, fields: Mapping[str, Path | None]) -> Iterator[None]:
    """Put the scenario and its field in front of an error in a file the scenario names.

    ``fields``: scenario field -> the file it names (None: bundled). The error is laid to the
    field whose file it names, else to the only user file among them; an error in bundled
    files only is not the user's and passes unchanged."""
    try:
        yield
    except TwinInputError as exc:
        if scenario_file is not None and exc.file == scenario_file:
            raise  # already about the scenario (an override in it)
        named = {f: p for f, p in fields.items() if p is not None}
        field = next((f for f, p in named.items()
                      if exc.file is not None and Path(exc.file) == p), None)
        if field is None and len(named) == 1:
            field = next(iter(named))
        if field is None or scenario_file is None:
            raise
        raise TwinInputError(exc.one_line(), file=scenario_file, field=field) from None


def machine_circuit(machine: Machine, sc: Scenario | None = None,
                    base: Path | None = None, *, compile: bool | None = None,
                    overrides: ParameterOverrides | None = None) -> Circuit:
    """The ES 850 ZT circuit: MVP 60 + one DPX 100 section per cylinder (A = head side);
    ``compile`` as :class:`twin.hydraulics.circuit.Circuit`; ``overrides``: the scenario's
    parameter overrides (None: read from ``sc``)."""
    overrides = overrides or parameter_overrides(sc)
    cyls = {}
    for name in machine.cylinder_names:
        geom = geometry_from_machine(machine.cylinder_params[name])
        cyls[name] = machine_cylinder(name, geom)
    motors = _swing_drives(sc, base, overrides)
    spec = dataclasses.replace(
        machine_circuit_spec(machine.cylinder_names, swing=bool(motors)),
        # see MACHINE_LS_BLEED; a scenario may choose another drain ([circuit] ls_bleed_mm)
        ls_bleed_diameter=MACHINE_LS_BLEED if sc is None else sc.circuit.ls_bleed_mm * 1e-3)
    pump, valve = pump_and_valve(sc, base, overrides=overrides)
    return Circuit(spec, cylinders=cyls, valve=valve, supply=PumpSupply(pump),
                   compile=compile, motors=motors)


def initial_pose(machine: Machine, sc: Scenario, file: str | None,
                 plan: Callable[[float], tuple[np.ndarray, np.ndarray]] | None = None
                 ) -> np.ndarray:
    """Joint vector of the scenario's initial pose, closed and checked against the limits.

    Without ``[initial]``: the start of the operator's ``plan`` (cylinder lengths and speeds
    against time), else every cylinder at mid-stroke.
    """
    ini = sc.initial
    if isinstance(plan, SwingPlan):
        if "swing_deg" not in ini.model_fields_set:
            # the swing starts where its plan does, unless [initial] says otherwise
            ini = ini.model_copy(update={"swing_deg": plan.swing_at(0.0)[0] / DEG})
        plan = plan.cylinders
    if ini.boom_mm is not None:
        lengths = np.array([ini.boom_mm, ini.arm_mm, ini.bucket_mm]) * 1e-3
        _check_strokes(machine, lengths, file, "initial")
        return machine.state_from_cylinders(lengths, ini.swing_deg * DEG).q
    if ini.boom_deg is not None:
        return _q_from_joint_deg(machine, [ini.boom_deg, ini.arm_deg, ini.bucket_deg],
                                 ini.swing_deg, file, "initial")
    if plan is not None:
        return machine.state_from_cylinders(plan(0.0)[0], ini.swing_deg * DEG).q
    lengths = np.array([machine.cylinder_params[c].min_length
                        + 0.5 * machine.cylinder_params[c].stroke
                        for c in machine.cylinder_names])
    return machine.state_from_cylinders(lengths, ini.swing_deg * DEG).q


def _check_strokes(machine: Machine, lengths: np.ndarray, file: str | None, where: str) -> None:
    for c, length in zip(machine.cylinder_names, lengths, strict=True):
        p = machine.cylinder_params[c]
        if p.min_length - 1e-9 <= length <= p.max_length + 1e-9:
            continue
        span = f"{p.min_length * 1e3:.0f}-{p.max_length * 1e3:.0f} mm"
        cause = next((machine.overridden[k] for k in (f"cylinders.{c}.stroke",
                                                      f"cylinders.{c}.min_length")
                      if k in machine.overridden), None)
        if cause is not None:  # the override moved the stroke, not the point out of it
            raise TwinInputError(
                f"leaves the {c} cylinder {span} long, and {where} needs {length * 1e3:.0f} mm",
                file=cause[0], field=cause[1],
                expected=f"a {c} stroke holding every length the scenario plans")
        raise TwinInputError(f"{c} cylinder length {length * 1e3:.0f} mm is outside its stroke",
                             file=file, field=f"{where}.{c}_mm", expected=span)


def _q_from_joint_deg(machine: Machine, angles_deg: Sequence[float], swing_deg: float,
                      file: str | None, where: str) -> np.ndarray:
    lengths = joint_to_cylinders(machine, np.asarray(angles_deg) * DEG, file, where)
    return machine.state_from_cylinders(lengths, swing_deg * DEG).q


def joint_to_cylinders(machine: Machine, angles: np.ndarray, file: str | None,
                       where: str) -> np.ndarray:
    """Cylinder lengths for boom, arm, bucket joint angles (rad), limits checked."""
    q = machine.reference_q.copy()
    for name, a in zip(FUNCTIONS, angles, strict=True):
        lo, hi = machine.joint_limits[name]
        if not lo - 1e-9 <= a <= hi + 1e-9:
            raise TwinInputError(
                f"{name} angle {a / DEG:.1f} deg is outside the joint limits", file=file,
                field=f"{where}.{name}_deg", expected=f"{lo / DEG:.1f}..{hi / DEG:.1f} deg")
        q[machine.q_index(name)] = a
    q = machine.project(q).q
    return machine.cylinder_lengths(q)


# ============================================================================================
# operator and soil from the scenario


def flow_gains(circuit: Circuit) -> FlowGain:
    vp = circuit.valve
    x = np.linspace(0.0, vp.spool_stroke, 67)
    area = np.maximum.accumulate(np.asarray(vp.meter_in(x), dtype=float).ravel())
    margin = 17e5  # Pa: the pump's LS margin (thesis §6.4.1, 17 bar)
    return FlowGain(x, area, vp.spool_stroke, margin, vp.cd_max, circuit.oil.rho)


#: the operator's feedback on the swing's speed error (dimensionless: rad/s of command per
#: rad/s of error). Assumed, 1.0: the lead that, on dig-swing-dump-clay-1500rpm.toml, took
#: the swing's overshoot at the end of the return from 10 deg (no lead) to the figure of
#: tests/cosim/test_swing_drive.py.
SWING_RATE_GAIN = 1.0


def make_operator(machine: Machine, circuit: Circuit, sc: Scenario, file: str | None, *,
                  plan: Callable[[float], tuple[np.ndarray, np.ndarray]] | None = None) -> Any:
    """The scenario's operator; ``plan``: its :func:`operator_plan` if already made."""
    op = sc.operator
    funcs = tuple(machine.cylinder_names)
    swing = circuit.motors.get(SWING)
    if swing is not None:
        funcs += (SWING,)
    if op.kind == "valve-table":
        tables = {v.function: (v.time_s, [o / 100.0 for o in v.opening_pct]) for v in op.valve}
        return ValveTableOperator(funcs, tables)
    plan = plan if plan is not None else operator_plan(machine, sc, file)
    gain = flow_gains(circuit)
    cp = machine.cylinder_params
    # the oil a unit of motion takes on each side: m^2 for a cylinder, m^3/rad for the swing
    fill_a = [cp[c].area_head for c in machine.cylinder_names]
    fill_b = [cp[c].area_rod for c in machine.cylinder_names]
    if swing is not None:
        fill_a.append(swing.displacement)
        fill_b.append(swing.displacement)
    frac_max = min(1.0, op.pilot_max_bar * 1e5 / circuit.valve.spool_full_stroke_pilot)
    rate_gains = None
    if swing is not None:  # the lead on the swing's inertia (TrackingOperator)
        rate_gains = [0.0] * len(machine.cylinder_names) + [SWING_RATE_GAIN]
    return TrackingOperator(funcs, plan, [gain] * len(funcs), fill_a, fill_b,
                            op.feedback_gain_1_s, frac_max, rate_gains=rate_gains,
                            hand_time_constant=op.hand_time_constant_s,
                            anticipation_s=op.anticipation_s)


def operator_plan(machine: Machine, sc: Scenario, file: str | None
                  ) -> Callable[[float], tuple[np.ndarray, np.ndarray]] | None:
    """A trajectory operator's plan (cylinder lengths and speeds against time, then the swing
    angle and rate when the via points give it: :class:`SwingPlan`), its via points checked
    against the machine (reach, joint limits, strokes); None for valve tables."""
    op = sc.operator
    if op.kind == "valve-table":
        return None
    plan = _cylinder_plan(machine, op, file)
    if not has_swing_drive(sc):
        return plan
    # a drive the via points do not move holds the swing where it starts
    angles = [sc.initial.swing_deg if v.swing_deg is None else v.swing_deg for v in op.via]
    return SwingPlan(plan, QuinticTrajectory([v.t_s for v in op.via],
                                             [a * DEG for a in angles]))


def _cylinder_plan(machine: Machine, op: Any, file: str | None
                   ) -> Callable[[float], tuple[np.ndarray, np.ndarray]]:
    times = [v.t_s for v in op.via]
    if op.space == "tip":
        return tip_space_plan(machine, op, file)
    if op.space == "cylinder":
        pts = np.array([[v.boom_mm, v.arm_mm, v.bucket_mm] for v in op.via]) * 1e-3
        for i, row in enumerate(pts):
            _check_strokes(machine, row, file, f"operator.via[{i + 1}]")
    else:
        pts = np.array([joint_to_cylinders(
            machine, np.array([v.boom_deg, v.arm_deg, v.bucket_deg]) * DEG, file,
            f"operator.via[{i + 1}]") for i, v in enumerate(op.via)])
    return _clamped_plan(QuinticTrajectory(times, pts))


def _clamped_plan(traj: QuinticTrajectory) -> Callable[[float], tuple[np.ndarray, np.ndarray]]:
    """Lengths and speeds of a cylinder-space trajectory, held at its ends outside its span."""
    t0, t1 = traj.t_start, traj.t_end

    def plan(t: float) -> tuple[np.ndarray, np.ndarray]:
        pos, vel, _ = traj.evaluate(min(max(t, t0), t1))
        return pos, (vel if t0 <= t <= t1 else np.zeros_like(vel))

    return plan


class SwingPlan:
    """A plan of the cylinders with the swing's own quintic (rad; eqs. 4.8-4.11 through the
    via points' ``swing_deg``) after them: lengths (m) and speeds (m/s), then the swing angle
    and rate (rad/s). The swing is an independent joint, so it needs no inverse kinematics
    and the tip-space path stays the same in the working plane, whatever the swing does."""

    def __init__(self, cylinders: Callable[[float], tuple[np.ndarray, np.ndarray]],
                 swing: QuinticTrajectory) -> None:
        self.cylinders = cylinders
        self.swing = swing
        self._swing = _clamped_plan(swing)
        self._lists = getattr(cylinders, "lists", None)
        self._speeds = getattr(cylinders, "speeds", None)

    def swing_at(self, t: float) -> tuple[float, float]:
        """Planned swing angle (rad) and rate (rad/s), held at the ends outside the span."""
        pos, vel = self._swing(t)
        return float(pos[0]), float(vel[0])

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        pos, vel = self.cylinders(t)
        angle, rate = self.swing_at(t)
        return np.append(pos, angle), np.append(vel, rate)

    def lists(self, t: float) -> tuple[list[float], list[float]]:
        """``self(t)`` as Python float lists (the tracking operator's form)."""
        if self._lists is None:
            pos, vel = self(t)
            return pos.tolist(), vel.tolist()
        lengths, speeds = self._lists(t)
        angle, rate = self.swing_at(t)
        return [*lengths, angle], [*speeds, rate]

    def speeds(self, t: float) -> list[float]:
        if self._speeds is None:
            return self(t)[1].tolist()
        return [*self._speeds(t), self.swing_at(t)[1]]


#: rate (Hz) at which a tip-space plan is mapped through the inverse kinematics
TIP_PLAN_RATE_HZ = 20.0


class TipPlan:
    """A quintic in bucket-tip space (x, z, bucket angle; eqs. 4.8-4.11), mapped to cylinder
    lengths through the machine's inverse kinematics at ``TIP_PLAN_RATE_HZ`` and joined by a
    cubic spline (C2), so the tip follows the tip-space quintic between via points and each
    macro step costs a spline evaluation, not an IK solve. ``tip(t)`` gives the planned tip.

    ``cylinder_segments``: the indices k of the segments (via point k to k + 1) that are
    quintics in cylinder space instead, through the IK of their end points
    (:func:`cylinder_segments_trajectory`). A tip-space segment moves the tip on the
    quintic's curve, but the bucket pin then swings round the tip as the bucket turns, and
    the cylinders can reverse inside the segment and ask more oil than a straight
    cylinder-space move between the same poses."""

    def __init__(self, machine: Machine, tip: QuinticTrajectory, file: str | None,
                 cylinder_segments: Sequence[int] = (),
                 via_lengths: np.ndarray | None = None) -> None:
        from scipy.interpolate import CubicSpline  # noqa: PLC0415
        n = max(2, int(math.ceil((tip.t_end - tip.t_start) * TIP_PLAN_RATE_HZ)) + 1)
        ts = np.linspace(tip.t_start, tip.t_end, n)
        self.tip = tip
        self.t0, self.t1 = tip.t_start, tip.t_end
        self.machine = machine
        self.cylinder_segments = frozenset(int(k) for k in cylinder_segments)
        self.cylinders = (cylinder_segments_trajectory(machine, tip, self.cylinder_segments,
                                                       file, via_lengths)
                          if self.cylinder_segments else None)
        lengths = np.array([self._lengths_at(t, file) for t in ts])
        spline = CubicSpline(ts, lengths, axis=0, bc_type="clamped")
        # the planned tip of the cylinder-space segments (~0.2 s for the bundled dig's four):
        # built here, not inside a run, whose summary and log both need it
        self._tip_of_cylinders = self._tip_splines()
        # the pieces' polynomial coefficients, evaluated by hand every macro step (scipy's
        # PPoly call costs ~7 us of argument handling per evaluation), in Python floats:
        # per piece, per cylinder (c3, c2, c1, c0). The same operations as numpy's on the
        # (power, 3) rows, so the same values to the bit, at 3 us instead of 10 us a call.
        self._knots = [float(k) for k in spline.x]
        self._pieces = np.moveaxis(spline.c, 0, 2).tolist()  # (piece, cylinder, power)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        pos, vel = self.lists(t)
        return np.array(pos), np.array(vel)

    def lists(self, t: float) -> tuple[list[float], list[float]]:
        """``self(t)`` as Python float lists (the tracking operator's form: no arrays)."""
        piece, h = self._piece(t)
        return [((c3 * h + c2) * h + c1) * h + c0 for c3, c2, c1, c0 in piece], \
            self._speeds(piece, h, t)

    def speeds(self, t: float) -> list[float]:
        """The planned speeds of ``self(t)`` alone, as a list (the feedforward read ahead)."""
        piece, h = self._piece(t)
        return self._speeds(piece, h, t)

    def _piece(self, t: float) -> tuple[list[list[float]], float]:
        tc = min(max(t, self.t0), self.t1)
        i = min(max(bisect.bisect_right(self._knots, tc) - 1, 0), len(self._knots) - 2)
        return self._pieces[i], tc - self._knots[i]

    def _speeds(self, piece: list[list[float]], h: float, t: float) -> list[float]:
        if self.t0 <= t <= self.t1:
            return [(3.0 * c3 * h + 2.0 * c2) * h + c1 for c3, c2, c1, _ in piece]
        return [0.0] * len(piece)

    def segment(self, t: float) -> int:
        """Index k of the segment (via point k to k + 1) that holds ``t`` (clamped)."""
        times = self.tip._t_list
        return min(max(bisect.bisect_right(times, t) - 1, 0), len(times) - 2)

    def in_cylinder_space(self, t: float) -> bool:
        """Whether the plan at ``t`` is a cylinder-space quintic."""
        return self.segment(t) in self.cylinder_segments

    def _lengths_at(self, t: float, file: str | None) -> np.ndarray:
        if self.cylinders is not None and self.in_cylinder_space(t):
            lengths = self.cylinders.evaluate(t)[0]
            # between two reachable via points a cylinder quintic may still overshoot a stroke
            _check_strokes(self.machine, lengths, file,
                           f"operator (cylinder path at t = {t:.2f} s)")
            return lengths
        return tip_to_cylinders(self.machine, *self.tip.evaluate(t)[0], file,
                                f"operator (tip path at t = {t:.2f} s)")

    def tip_reference(self, t: float) -> np.ndarray:
        """Planned (x, z, bucket angle) at t: the tip quintic, or in a cylinder-space
        segment the tip where the planned cylinder lengths put it (forward kinematics at
        ``TIP_PLAN_RATE_HZ``, joined by a cubic spline)."""
        tc = min(max(t, self.t0), self.t1)
        if self.cylinders is None or not self.in_cylinder_space(tc):
            return self.tip.evaluate(tc)[0]
        return self._tip_of_cylinders[self.segment(tc)](tc)

    def tip_xz(self, t: float) -> list[float]:
        """``tip_reference(t)[:2]`` (the planned tip's x, z in m) to the bit, as Python
        floats: the run's summary and its log ask it every 10th step and every sample."""
        tc = min(max(t, self.t0), self.t1)
        if self.cylinders is None or not self.in_cylinder_space(tc):
            return self.tip.position(tc, 2)
        planned = self._tip_of_cylinders[self.segment(tc)](tc)
        return [float(planned[0]), float(planned[1])]

    def _tip_splines(self) -> dict[int, Any]:
        from scipy.interpolate import CubicSpline  # noqa: PLC0415
        times = self.tip.times
        out = {}
        for k in sorted(self.cylinder_segments):
            n = max(2, int(math.ceil((times[k + 1] - times[k]) * TIP_PLAN_RATE_HZ)) + 1)
            ts = np.linspace(times[k], times[k + 1], n)
            tips, q = [], None
            for t in ts:  # each pose continued from the one before: 1-2 cm of stroke apart
                q = self.machine.joint_angles_from_cylinders(self.cylinders.evaluate(t)[0],
                                                             start=q)
                pose = self.machine.tip_pose(q)
                tips.append([pose.position[0], pose.position[2], pose.bucket_angle])
            # the angle unwrapped from the tip quintic's at the segment's start (both rad)
            tips_a = np.array(tips)
            tips_a[:, 2] = np.unwrap(tips_a[:, 2])
            tips_a[:, 2] += 2 * np.pi * np.round((self.tip.points[k, 2] - tips_a[0, 2])
                                                 / (2 * np.pi))
            out[k] = CubicSpline(ts, tips_a, axis=0)
        return out


def cylinder_segments_trajectory(machine: Machine, tip: QuinticTrajectory,
                                 segments: frozenset[int], file: str | None,
                                 via_lengths: np.ndarray | None = None) -> QuinticTrajectory:
    """Cylinder-length quintics (eq. 4.8, m) through the IK of the tip via points, for the
    segments ``segments`` of ``tip``. Where such a segment meets a tip-space one, its end
    takes the tip quintic's cylinder speed and acceleration there (chain rule through the
    IK, :class:`twin.motion.trajectory.TipSpaceTrajectory`), so the plan stays C2; between
    two cylinder-space segments the via speed follows the usual heuristic (zero where the
    cylinder reverses, else the mean slope; Biagiotti & Melchiorri 2008, ch. 4), with zero
    acceleration; the path's ends are at rest. ``via_lengths``: the IK of the via points
    (m), when the caller has solved it already."""
    times, pts = tip.times, tip.points
    lengths = (via_point_lengths(machine, pts, file) if via_lengths is None
               else np.array(via_lengths, dtype=float))
    speeds = heuristic_via_velocities(times, lengths)
    accels = np.zeros_like(lengths)
    mapped = TipSpaceTrajectory(tip, lambda x, z, a: tip_to_cylinders(
        machine, x, z, a, file, "operator (tip path near a via point)"))
    for k in range(1, len(times) - 1):
        if (k - 1 in segments) != (k in segments):  # a tip-space segment on one side
            _, speeds[k], accels[k] = mapped.evaluate(float(times[k]))
    return QuinticTrajectory(times, lengths, velocities=speeds, accelerations=accels)


def tip_space_plan(machine: Machine, op: Any, file: str | None) -> TipPlan:
    times = [v.t_s for v in op.via]
    pts = np.array([[v.x_m, v.z_m, v.bucket_angle_deg * DEG] for v in op.via])
    lengths = via_point_lengths(machine, pts, file)  # every via point must be reachable
    # via point k + 1's `interpolate` says how segment k (from via point k) is planned
    cylinder_segments = [k for k, v in enumerate(op.via[1:]) if v.interpolate == "cylinder"]
    return TipPlan(machine, QuinticTrajectory(times, pts), file, cylinder_segments, lengths)


def via_point_lengths(machine: Machine, tips: np.ndarray, file: str | None) -> np.ndarray:
    """The cylinder lengths (m) of each tip via point (x, z, bucket angle rows), or the
    one-line error that names the via point out of reach."""
    return np.array([tip_to_cylinders(machine, *row, file, f"operator.via[{i + 1}]")
                     for i, row in enumerate(tips)])


def tip_to_cylinders(machine: Machine, x: float, z: float, bucket_angle: float,
                     file: str | None, where: str) -> np.ndarray:
    """Cylinder lengths that put the tip at (x, z) with the bucket at ``bucket_angle``."""
    try:
        # a target out of reach can make scipy's solver warn (on stderr) before it fails;
        # the failure itself is reported below, in one line
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            sol = machine.tip_inverse_kinematics(x, z, bucket_angle)
    except TwinInputError as exc:
        raise TwinInputError(exc.problem, file=file, field=where,
                             expected="a tip pose inside the working range") from None
    except (ValueError, RuntimeError) as exc:
        raise TwinInputError(f"the tip cannot reach x = {x} m, z = {z} m ({exc})", file=file,
                             field=where, expected="a point inside the working range") from None
    q = getattr(sol, "q", sol)
    lengths = machine.cylinder_lengths(q)
    _check_strokes(machine, lengths, file, where)
    return lengths


def make_soil(sc: Scenario, file: str | None) -> tuple[Any, Any, Any]:
    from twin.soil import Terrain, load_contact_setup, soil_type
    soil = soil_type(sc.soil.type, file=file, field="soil.type")
    if soil is None:
        return None, None, None
    t = sc.terrain
    field_name = "terrain.x_m" if t.x_m is not None else "terrain.ground_z_m"
    try:
        if t.x_m is not None:
            terrain = Terrain.from_points(np.asarray(t.x_m), np.asarray(t.z_m), 0.01)
        else:
            terrain = Terrain.flat(0.5, 9.0, dx=0.01, z=t.ground_z_m)
    except TwinInputError as exc:  # Terrain knows neither the scenario nor its field
        raise TwinInputError(exc.problem, file=file, field=field_name,
                             expected=exc.expected) from None
    bucket, params = load_contact_setup()
    # the scenario's bucket width and surface surcharge (the rest of the bucket: data file)
    bucket = dataclasses.replace(bucket, width=sc.soil.bucket_width_m)
    params = dataclasses.replace(params, surface_surcharge=sc.soil.surcharge_kpa * 1e3)
    return soil, terrain, (bucket, params)


# ============================================================================================
# the changing state, and the run


@dataclass
class EnergyAccount:
    """Energy since t = 0 (J)."""

    shaft: float = 0.0
    hyd_stored_other: float = 0.0
    cylinders: float = 0.0
    soil: float = 0.0
    #: chemical energy of the fuel burnt (J, Willans line: twin.prime_mover.fuel_power)
    fuel: float = 0.0
    losses: np.ndarray = field(default_factory=lambda: np.zeros(0))


@dataclass
class TwinState:
    t: float
    mech: MechState
    x: np.ndarray
    omega: pm.PrimeMoverState
    contact: Any
    energy: EnergyAccount
    tip_prev: np.ndarray
    u: np.ndarray
    y: np.ndarray
    tip_force: Any = None  # last twin.soil.TipForce (None out of the soil or without soil)
    #: the world force (N) soil and payload put on the tip in the last step, as applied
    tip_force_world: Any = None
    op_state: Any = None  # the operator's memory (e.g. integral of the tracking error)
    step_index: int = 0  # macro steps taken: t = step_index * dt, exact on the step grid


@dataclass
class RunSummary:
    """Figures of a run (edge units in the keys of :meth:`to_json`)."""

    figures: dict[str, float]
    losses_kj: dict[str, float]
    status: str = "complete"

    def to_json(self) -> dict[str, Any]:
        out = dict(self.figures)
        out.update({f"e_loss_{k}_kj": v for k, v in self.losses_kj.items()})
        out["status"] = self.status
        return out


def initial_state(model: TwinModel) -> TwinState:
    m, c = model.machine, model.circuit
    mech = m.project(model.q0)
    kin = m.cylinder_kinematics(mech.q, mech.v)
    u = c.u()
    model.set_mechanics_inputs(u, mech.v, kin)
    u[model.u_shaft] = _start_speed(model)
    x = _settle(model, _hydraulic_rest_state(model, mech), u)
    contact = None
    if model.soil is not None:
        from twin.soil import SoilContact
        bucket, params = model.contact_setup
        # the trench is state: every run cuts its own copy of the scenario's terrain
        contact = SoilContact(model.soil, copy.deepcopy(model.terrain), bucket, params)
    tip = m.tip_pose(mech.q).position
    y = np.array(model._out(x, u)[0], copy=True)
    energy = EnergyAccount(losses=np.zeros(len(model.loss_names)))
    return TwinState(0.0, mech, x, pm.PrimeMoverState(float(u[model.u_shaft])), contact, energy,
                     tip.copy(), u, y, op_state=model.operator.new_state())


def _start_speed(model: TwinModel) -> float:
    """The shaft speed a run starts at, and the pump stands by at (rad/s): the set speed of
    an ideal engine; a diesel's governor speed with the pump at stand-by, as an engine that
    idles before the cycle runs. (From the set speed, the governor spun the engine up 3 %
    over the first half second, and that spin-up's fuel was charged to the cycle.) The
    pump's stand-by torque is left out of it: 0.25 N m in the clay dig, 0.01 % of the
    speed."""
    if model.engine is None:
        return model.engine_speed
    return pm.steady_speed(model.engine_speed, 0.0, model.engine)


def _hydraulic_rest_state(model: TwinModel, mech: MechState) -> np.ndarray:
    """Circuit state holding the machine still: cylinder pressures that balance gravity."""
    m, c = model.machine, model.circuit
    x = c.x0()
    forces = m.holding_forces(mech.q)
    for name, f in zip(model.functions, forces, strict=True):
        cp = m.cylinder_params[name]
        p_low = 5e5  # Pa: a small back pressure on the unloaded side (assumed)
        if f >= 0:
            ph, pr = (f + p_low * cp.area_rod) / cp.area_head, p_low
        else:
            ph, pr = p_low, (-f + p_low * cp.area_head) / cp.area_rod
        x[c.state_index(f"{name}.p_head")] = ph
        x[c.state_index(f"{name}.p_rod")] = pr
    return x


def pilot_pressures(strokes: np.ndarray, vp: Any) -> np.ndarray:
    """Signed pilot pressures (Pa) holding the main spools at ``strokes`` (fractions of the
    stroke): p A_pilot = k x + F_preload (eq. 2.12 at rest; the spring preload only acts
    once the spool leaves centre).

    In Python floats, with the operations numpy did element by element (sign times
    (k |x| stroke + preload [x != 0]) over the area; NaN stays NaN): 1.5 us instead of 7."""
    k, stroke, preload, area = vp.spring_rate, vp.spool_stroke, vp.spring_preload, vp.pilot_area
    out = []
    for x in np.asarray(strokes, dtype=float).tolist():
        sign = 1.0 if x > 0.0 else -1.0 if x < 0.0 else 0.0 if x == 0.0 else x  # as np.sign
        out.append(sign * (k * abs(x) * stroke + preload * (1.0 if x != 0.0 else 0.0)) / area)
    return np.array(out)


def _settle(model: TwinModel, x: np.ndarray, u: np.ndarray, seconds: float = 0.5
            ) -> np.ndarray:
    """Stand-by: run the circuit alone, spools centred and the machine held, so a run starts
    from the pump's stand-by equilibrium rather than from an empty, unpressurised pump."""
    for _ in range(int(round(seconds / model.settings.dt))):
        x = model.integrator.step(x, u)
    return x


#: where in its step the operator's command is sampled, in steps after the step's start
COMMAND_TIME_EPS = 1e-6


def step(model: TwinModel, s: TwinState) -> TwinState:
    """One macro step (module docstring). Mutates and returns ``s``."""
    m, dt = model.machine, model.settings.dt
    kin = m.cylinder_kinematics(s.mech.q, s.mech.v)
    positions, speeds = model.actuator_state(s.mech.q, s.mech.v, kin)
    # the command holds over [t, t + dt): sample it a hair after t, so a table event at a
    # grid instant is seen by the step it opens even where k * dt rounds one ulp below it
    # (0.3 ms steps: 3000 * 0.0003 = 0.8999999999999999)
    strokes = model.operator.command(s.t + COMMAND_TIME_EPS * dt, positions, speeds,
                                     s.op_state)
    if model.engine is not None:
        strokes = strokes * pm.anti_stall_factor(s.omega.omega_rad_s, model.engine_speed,
                                                 model.engine)
    if not math.isfinite(strokes @ strokes):  # the circuit would clip a NaN pilot and run on
        raise SimulationDiverged(f"operator command not finite at t = {s.t:.3f} s")
    u = s.u
    u[model.u_pilot] = pilot_pressures(strokes, model.valve)
    model.set_mechanics_inputs(u, s.mech.v, kin)
    u[model.u_shaft] = s.omega.omega_rad_s
    y0 = s.y
    x = model.integrator.step(s.x, u)
    y = model.outputs(x, u)
    forces = y[model.force_idx]
    tip_force, soil_power = _soil_force(model, s)
    mech = m.step(s.mech, forces, dt, tip_force, model.swing_torque(y))
    e = s.energy
    # trapezoid over the step for the hydraulic powers (outputs at both ends)
    half_dt = 0.5 * dt
    ip, io = model.i_power_input, model.i_stored_other
    e.shaft += half_dt * (y0[ip] + y[ip])
    e.losses += half_dt * (y0[model.loss_idx] + y[model.loss_idx])
    e.hyd_stored_other += half_dt * (y0[io] + y[io])
    e.soil += soil_power * dt
    torque = y[model.i_pump_torque]
    if model.engine is not None:
        s.omega, t_engine = pm.step(s.omega, model.engine_speed, torque, dt, model.engine)
        if s.omega.omega_rad_s < 0.2 * model.engine_speed:
            raise SimulationDiverged(f"engine stalled at t = {s.t:.3f} s (pump torque "
                                     f"{torque:.0f} N m above the engine's limit)")
    else:
        t_engine = pm.holding_torque(torque, s.omega.omega_rad_s, model.fuel_engine)
    e.fuel += dt * pm.fuel_power(t_engine, s.omega.omega_rad_s, model.fuel)
    _check_diverged(model, s.t, x, y, mech, s.omega.omega_rad_s)
    # t from the step count, not by summing dt: the sum drifts (2500 x 1 ms = 2.4999999999998 s)
    # and a table's step at 2.5 s would then be applied one macro step late
    s.step_index += 1
    s.x, s.y, s.mech, s.t = x, y, mech, s.step_index * dt
    return s


def _check_diverged(model: TwinModel, t: float, x: np.ndarray, y: np.ndarray, mech: MechState,
                    omega: float) -> None:
    """SimulationDiverged if a state or output of the step is not finite or a pressure is
    beyond the limit (a NaN output, e.g. a loss, would otherwise end as a 'complete' run).

    One dot product per array carries any NaN or inf into one number (four calls instead of
    eight ``isfinite(...).all()``: this runs at every 1 ms step); only a failure looks for
    which part it was."""
    total = x @ x + y @ y + mech.q @ mech.q + mech.v @ mech.v + omega
    if math.isfinite(total):
        # max |p| <= limit, as the largest and the smallest pressure (no np.abs, no np.max:
        # 1.5 us instead of 5)
        p = x[model.pressure_idx].tolist()
        limit = model.settings.max_pressure
        if max(p) <= limit and min(p) >= -limit:
            return
    if not np.isfinite(x).all() or np.max(np.abs(x[model.pressure_idx])) \
            > model.settings.max_pressure:
        raise SimulationDiverged(f"hydraulic state not finite or above "
                                 f"{model.settings.max_pressure / 1e5:.0f} bar at t = {t:.3f} s")
    if not np.isfinite(y).all():
        raise SimulationDiverged(f"hydraulic outputs not finite at t = {t:.3f} s")
    if not (np.isfinite(mech.q).all() and np.isfinite(mech.v).all()):
        raise SimulationDiverged(f"mechanics not finite at t = {t:.3f} s")
    if not math.isfinite(omega):
        raise SimulationDiverged(f"engine speed not finite at t = {t:.3f} s")
    # finite but so large that the squares overflowed: the state has run away
    raise SimulationDiverged(f"state beyond any physical range at t = {t:.3f} s")


def _soil_force(model: TwinModel, s: TwinState) -> tuple[np.ndarray | None, float]:
    """World tip force (N) from soil and payload, and the power the machine puts into them.

    The soil works in the working plane, whatever the swing: the terrain profile runs forward
    from the swing axis (its x is the tip's reach) and the wedge's force lies in that plane,
    turned into the world with the swing. So the terrain is the same profile at every swing
    angle (a cut made at one angle is there at all), and swinging with the bucket in the soil
    meets no sideways resistance (the wedge has none): both stated in the README."""
    if s.contact is None:
        return None, 0.0
    m, dt = model.machine, model.settings.dt
    pose = m.tip_pose(s.mech.q)
    p = pose.position  # a new array of tip_pose's: kept as is, no copy
    v = (p - s.tip_prev) / dt
    s.tip_prev = p
    # lip plate: from the cutting edge back towards the pin, the bucket angle reversed
    lip = pose.bucket_angle + math.pi
    cx, cy, _ = pose.forward.tolist()  # floats: ~3 us less a step than numpy on 3-vectors
    vx, vy, vz = v.tolist()
    tf = s.contact.step(pose.reach, float(p[2]), vx * cx + vy * cy, vz, lip)
    s.tip_force = tf
    fz_payload = -s.contact.fill.weight
    f = np.array([tf.fx * cx, tf.fx * cy, tf.fz + fz_payload])
    s.tip_force_world = f
    return f, -float(f @ v)


def simulate(model: TwinModel, *, on_sample: Callable[[TwinState], None] | None = None,
             progress: Callable[[float], None] | None = None,
             duration: float | None = None) -> tuple[TwinState, RunSummary]:
    """Run the model; ``on_sample(state)`` is called at the log rate (logging, plots)."""
    settings = model.settings
    t_end = settings.duration if duration is None else duration
    n_steps = int(round(t_end / settings.dt))
    every = max(1, int(round(1.0 / (settings.log_rate_hz * settings.dt))))
    s = initial_state(model)
    stats = _Stats(model, s)
    wall0 = time.perf_counter()
    status = "complete"
    if on_sample:
        on_sample(s)
    try:
        # a state running away overflows numpy on its way to the divergence check, which
        # says so in one line: numpy's RuntimeWarning would print from the core
        with np.errstate(over="ignore", invalid="ignore"):
            for k in range(1, n_steps + 1):
                s = step(model, s)
                stats.update(model, s)
                if on_sample and k % every == 0:
                    on_sample(s)
                if progress and k % 100 == 0:
                    progress(s.t)
    except SimulationDiverged as exc:  # the figures so far go with it (twin run --json)
        exc.summary = stats.finish(model, s, time.perf_counter() - wall0, "diverged")
        raise
    except KeyboardInterrupt:
        status = "interrupted"
    wall = time.perf_counter() - wall0
    return s, stats.finish(model, s, wall, status)


class _Stats:
    """Running figures for the summary (peaks, means while moving, loop residual)."""

    def __init__(self, model: TwinModel, s: TwinState) -> None:
        m, o = model.machine, model.out_index
        self.e0 = m.energy(s.mech.q, s.mech.v)
        self.stored0 = model.stored_fixed_energy(s.x)
        self.p_idx = {f"{c}.p_head": o[f"{c}.p_head"] for c in model.functions}
        self.p_idx |= {f"{c}.p_rod": o[f"{c}.p_rod"] for c in model.functions}
        if model.swing_drive:
            self.p_idx |= {f"{SWING}.{p}": o[f"{SWING}.{p}"] for p in ("p_a", "p_b")}
        self.p_idx["p_supply"] = o["p_supply"]
        self.peaks = {k: s.y[i] for k, i in self.p_idx.items()}
        self._peak_keys = tuple(self.p_idx)
        self._peak_at = np.array(list(self.p_idx.values()), dtype=np.intp)
        self.dp_sum = 0.0
        self.dp_n = 0
        self.t_move = [math.inf, -math.inf]
        self.loop_max = m.loop_residual(s.mech.q)
        self.fill_max_m3 = 0.0
        self.fill_max_kg = 0.0
        self.n = 0
        self.tip_plan = tip_plan_of(model.operator)
        self.tip_sq_sum, self.tip_n, self.tip_max = 0.0, 0, 0.0

    def update(self, model: TwinModel, s: TwinState) -> None:
        y = s.y
        # one gather and Python floats: numpy scalars and np.max cost ~5 us a step here
        peaks = self.peaks
        for k, p in zip(self._peak_keys, y[self._peak_at].tolist(), strict=True):
            if p > peaks[k]:
                peaks[k] = p
        # the swing rate the log's /joints holds for this sample (u holds the step's start)
        swing = s.mech.v.item(model.swing_iv) if model.swing_drive else None
        if machine_moving(s.u[model.u_speed_cyl].tolist(), swing):  # twin report's rule too
            self.dp_sum += y[model.i_dp_margin]
            self.dp_n += 1
            self.t_move[0] = min(self.t_move[0], s.t)
            self.t_move[1] = s.t
        if s.contact is not None:
            f = s.contact.fill
            if f.volume > self.fill_max_m3:
                self.fill_max_m3, self.fill_max_kg = f.volume, f.mass
        self.n += 1
        if self.n % 10 == 0:  # the residual is smooth: every 10th step finds its maximum
            res = model.machine.loop_residual(s.mech.q)
            if res > self.loop_max:
                self.loop_max = res
            if self.tip_plan is not None:  # the tip error at 100 Hz (a 1 ms step)
                self._tip_error(model, s)

    def _tip_error(self, model: TwinModel, s: TwinState) -> None:
        """The distance (m) in the working plane between the tip and where the plan puts it."""
        pose = model.machine.tip_pose(s.mech.q)
        err = plane_tip_error(pose.reach, float(pose.position[2]), self.tip_plan.tip_xz(s.t))
        self.tip_sq_sum += err * err
        self.tip_n += 1
        self.tip_max = max(self.tip_max, err)

    def finish(self, model: TwinModel, s: TwinState, wall: float, status: str) -> RunSummary:
        m = model.machine
        e1 = m.energy(s.mech.q, s.mech.v)
        e = s.energy
        stored = model.stored_fixed_energy(s.x) - self.stored0 + e.hyd_stored_other
        mech = (e1.kinetic - self.e0.kinetic) + (e1.potential - self.e0.potential)
        losses = float(np.sum(e.losses))
        residual = e.shaft - losses - stored - mech - e.soil
        cycle = self.t_move[1] - self.t_move[0] if self.dp_n else 0.0
        groups = {g: 0.0 for g in model.loss_groups}
        for gi, val in zip(model._group_of, e.losses, strict=True):
            groups[model.loss_groups[gi]] += val / 1e3
        figures = {
            "t_end_s": s.t,
            "cycle_time_s": cycle,
            "bucket_fill_m3": self.fill_max_m3,
            "bucket_fill_kg": self.fill_max_kg,
            "e_engine_kj": e.shaft / 1e3,
            "e_losses_kj": losses / 1e3,
            "e_hyd_stored_kj": stored / 1e3,
            "e_mechanical_kj": mech / 1e3,
            "e_soil_kj": e.soil / 1e3,
            "energy_balance_rel_error": residual / e.shaft if e.shaft else 0.0,
            "p_peak_bar": max(self.peaks.values()) / 1e5,
            "fc_dp_mean_bar": (self.dp_sum / self.dp_n / 1e5) if self.dp_n else float("nan"),
            "loop_residual_max_m": self.loop_max,
            "wall_time_s": wall,
            "realtime_factor": s.t / wall if wall > 0 else float("inf"),
        }
        figures |= {f"p_peak_{k.replace('.', '_')}_bar": v / 1e5 for k, v in self.peaks.items()}
        if self.tip_plan is not None and self.tip_n:
            figures["tip_error_rms_m"] = math.sqrt(self.tip_sq_sum / self.tip_n)
            figures["tip_error_max_m"] = self.tip_max
        fill = s.contact.fill if s.contact is not None else None
        dumped, dumped_kg = (fill.dumped, fill.dumped_mass) if fill else (0.0, 0.0)
        figures |= {"bucket_dumped_m3": dumped, "bucket_dumped_kg": dumped_kg}
        figures |= fuel_figures(model.fuel, e.fuel, e.shaft, s.t, cycle, dumped, dumped_kg)
        return RunSummary(figures, groups, status)


def plane_tip_error(reach: float, z: float, planned: Sequence[float]) -> float:
    """The distance (m) in the working plane between the tip, ``reach`` forward of the swing
    axis (:attr:`twin.mechanics.machine.TipPose.reach`) at height ``z``, and the planned
    tip ``planned`` (x forward of the swing axis, z up: :meth:`TipPlan.tip_reference`); the
    run summary's tip error and the log's ``/operator`` ``tip_error_m`` alike."""
    return math.hypot(reach - float(planned[0]), z - float(planned[1]))


def trajectory_plan(operator: Any) -> Any | None:
    """The plan a trajectory operator follows (``plan(t)``: cylinder lengths and speeds,
    then with the swing drive the swing angle and rate), None for a valve table."""
    return operator.plan if isinstance(operator, TrackingOperator) else None


def tip_plan_of(operator: Any) -> TipPlan | None:
    """The tip-space plan a tracking operator follows (also under a swing drive's
    :class:`SwingPlan`), or None: valve tables, joint- and cylinder-space plans."""
    plan = trajectory_plan(operator)
    plan = plan.cylinders if isinstance(plan, SwingPlan) else plan
    return plan if isinstance(plan, TipPlan) else None


def fuel_figures(fuel: pm.FuelParams, e_fuel: float, e_shaft: float, t_end: float,
                 cycle_time: float, moved_m3: float, moved_kg: float) -> dict[str, float]:
    """The summary's fuel and productivity figures from the fuel's chemical energy
    ``e_fuel`` and the pump shaft work ``e_shaft`` (J) over ``t_end`` (s): fuel burnt, its
    mean rate, fuel per kWh into the pump shaft, and with material moved (``moved_m3`` bank
    m^3, ``moved_kg``: what the bucket dumped above ground) the productivity (moved per
    cycle time, bank m^3/h) and the fuel per tonne moved. NaN where undefined.

    Material that stays in the bucket, or falls back into the trench, is not moved: the
    largest fill would count a bucket that never empties as a full one, and a run of several
    cycles as one."""
    nan = float("nan")
    kg = e_fuel / fuel.lower_heating_value_j_kg
    litres = fuel.litres(e_fuel)
    out = {
        "e_fuel_kj": e_fuel / 1e3,
        "fuel_g": kg * 1e3,
        "fuel_l": litres,
        "fuel_rate_l_h": litres / t_end * 3600.0 if t_end > 0 else nan,
        "fuel_per_shaft_kwh_g": kg * 1e3 / (e_shaft / 3.6e6) if e_shaft > 0 else nan,
    }
    if moved_kg > 0 and cycle_time > 0:
        out["productivity_m3_h"] = moved_m3 / cycle_time * 3600.0
        out["fuel_per_t_g"] = kg * 1e3 / (moved_kg / 1e3)
    return out


# ============================================================================================
# tightly coupled reference


@dataclass
class ReferenceRun:
    """A monolithic solve: times (s), joint angles q (rad), circuit states x and outputs y."""

    t: np.ndarray
    q: np.ndarray
    x: np.ndarray
    y: np.ndarray
    n_rhs: int


def simulate_monolithic(model: TwinModel, t_end: float, t_eval: np.ndarray, *,
                        rtol: float = 1e-6, max_step: float = 5e-3) -> ReferenceRun:
    """The same equations as :func:`simulate`, solved as ONE stiff ODE (scipy Radau) in
    z = (q, v, x): mechanics, circuit and their coupling advance together, with no macro
    step. The coupling check of the staggered scheme compares against it.

    Supports what is stateless in the coupling: an ideal-speed engine, no soil, and an
    operator without memory (valve tables). The mechanics' loop closure is held by its
    Baumgarte stabilisation (no projection); the Jacobian of the mechanics columns is
    taken by finite differences, the circuit's own block by CasADi.
    """
    from scipy.integrate import solve_ivp  # noqa: PLC0415

    if model.engine is not None or model.soil is not None or not isinstance(
            model.operator, ValveTableOperator):
        raise ValueError("the monolithic reference needs engine model 'ideal', no soil and "
                         "a valve-table operator")
    m, c = model.machine, model.circuit
    s0 = initial_state(model)
    nq, nx = s0.mech.q.size, s0.x.size
    u = s0.u.copy()
    counter = [0]

    def rhs(t: float, z: np.ndarray) -> np.ndarray:
        counter[0] += 1
        q, v, x = z[:nq], z[nq:2 * nq], z[2 * nq:]
        _inputs_at(model, t, q, v, u)
        xdot = np.asarray(c.f(x, u), dtype=float).ravel()
        y = np.asarray(model._out(x, u)[0], dtype=float)
        ddq = m.forward_dynamics(q, v, y[model.force_idx], swing_torque=model.swing_torque(y))
        return np.concatenate([v, ddq, xdot])

    z0 = np.concatenate([s0.mech.q, s0.mech.v, s0.x])
    sol = solve_ivp(rhs, (0.0, t_end), z0, method="Radau", t_eval=t_eval, rtol=rtol,
                    atol=_reference_atol(model, nq, nx), max_step=max_step)
    if not sol.success:
        raise SimulationDiverged(f"reference solve failed: {sol.message}")
    ys = np.array([_outputs_at(model, sol.t[k], sol.y[:, k], nq, u)
                   for k in range(sol.t.size)])
    return ReferenceRun(sol.t, sol.y[:nq].T, sol.y[2 * nq:].T, ys, counter[0])


def _reference_atol(model: TwinModel, nq: int, nx: int) -> np.ndarray:
    atol = np.concatenate([np.full(nq, 1e-7), np.full(nq, 1e-6), np.full(nx, 1e-6)])
    for i in model.circuit.pressure_states:
        atol[2 * nq + i] = 100.0  # Pa
    return atol


def _inputs_at(model: TwinModel, t: float, q: np.ndarray, v: np.ndarray, u: np.ndarray
               ) -> None:
    """Write the circuit inputs the mechanics and the operator give at (t, q, v) into u."""
    kin = model.machine.cylinder_kinematics(q, v)
    positions, speeds = model.actuator_state(q, v, kin)
    u[model.u_pilot] = pilot_pressures(model.operator.command(t, positions, speeds),
                                       model.valve)
    model.set_mechanics_inputs(u, v, kin)


def _u_at(model: TwinModel, t: float, z: np.ndarray, nq: int, u: np.ndarray) -> np.ndarray:
    u = u.copy()
    _inputs_at(model, t, z[:nq], z[nq:2 * nq], u)
    return u


def _outputs_at(model: TwinModel, t: float, z: np.ndarray, nq: int, u: np.ndarray
                ) -> np.ndarray:
    return np.array(model._out(z[2 * nq:], _u_at(model, t, z, nq, u))[0], copy=True)
