"""The hydraulic circuit: supply (MVP 60 pump or an ideal bench flow source), any number of
DPX 100 sections, cylinders, the LS line -- assembled from a description into ONE CasADi
function for the state derivative and its Jacobian.

Description (:class:`CircuitSpec`, also read from TOML by :func:`load_circuit_spec`)::

    [circuit]
    name = "es850zt"
    supply = "pump"                 # or "flow": ideal flow source + bench relief (Fig. 7.30)
    [[circuit.cylinder]]
    name = "boom"                   # geometry from the machine data, hydraulics cylinders.toml
    [[circuit.section]]
    name = "boom"
    a = "boom.head"                 # port A -> head chamber of cylinder "boom"
    b = "boom.rod"                  # "<cyl>.head" | "<cyl>.rod" | "tank" | "source:<name>"
    [[circuit.motor]]
    name = "swing"                  # a swing drive (twin.hydraulics.motor), ports
                                    # "swing.a" and "swing.b"

``ls_bleed_mm`` (optional, in ``[circuit]``) replaces the LS line drain of dpx100.toml (the
0.75 mm bleed the §6.5.2 bench added).

A ``source:<name>`` port is an ideal external pressure (the bench's loading circuit of
§6.5 and Fig. 7.30) given as input ``<name>.p``; ``tank`` ties the port to the return line.

Nodes owned by the circuit (pressure states, eq. 2.9): the supply node (pump outlet, supply
line and the valve's inlet galleries), the LS line, and per section the intermediate chamber
and the bridge (plus spool and compensator positions, see :mod:`twin.hydraulics.valve`), and
per cylinder its two chambers, per motor its two port volumes. A cylinder either takes
``<cyl>.length`` and ``<cyl>.speed`` as inputs (the co-simulation port of DESIGN §2) or,
with ``load_mass``, carries its rod as a mass with an external force input ``<cyl>.f_ext``
(bench rigs). A motor takes the joint rate ``<motor>.speed`` (rad/s) and gives
``<motor>.torque`` (N m).

Outputs are named: cylinder forces, pump and valve internals, and every power flow so that
an energy balance can be made: ``power.input`` (shaft or source power) = sum of ``loss.*``
+ sum of ``out.*`` (work delivered to rods and external sources) + ``power.stored``
(compression of the oil, ``p (q_net - dV/dt)`` summed over every chamber, plus whatever the
supply stores). The identity holds at every state by construction; integrated along a run it
checks the integrator.

Integration: :class:`FixedStepIntegrator` (two-stage Rosenbrock ROS2, L-stable, order 2 for any
matrix W in place of the Jacobian -- Verwer et al. 1999 -- one W and one sparse QR per step,
no Newton iteration; W drops the destabilising part of the entrained-air bulk modulus, see
:meth:`Circuit.integration_matrix`; a step whose embedded error estimate shows it went wrong
is split in halves) for the co-simulation, compiled to C through CasADi when a C compiler is
present (CasADi's virtual machine otherwise; ``TWIN_NO_CODEGEN=1`` forces it; compiled
libraries are cached by content hash in ``$TWIN_CACHE_DIR`` or ``~/.cache/twin/casadi``);
:func:`simulate_reference` solves the same equations with scipy ``solve_ivp`` (Radau, exact
CasADi Jacobian) as the reference.

Typical use (co-simulation)::

    c = Circuit(machine_circuit_spec(), cylinders=machine_cylinders())
    integ = FixedStepIntegrator(c, dt=1e-3)
    x = c.x0()
    u = c.u(boom__pilot=12e5, shaft_speed=157.0, boom__length=1.5, boom__speed=0.05)
    x = integ.step(x, u)                      # every 1 ms
    forces = c.outputs(x, u)["boom.force"]    # N, positive extends
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import subprocess
import tempfile
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import casadi as ca
import numpy as np

from twin.errors import SimulationDiverged, TwinInputError
from twin.fluid import Oil, load_oil
from twin.hydraulics import components as comp
from twin.hydraulics.cylinder import Cylinder, cylinder_flows, stroke_position
from twin.hydraulics.motor import SwingDrive, swing_drive_flows
from twin.hydraulics.valve import (
    SectionBoundary,
    SectionState,
    ValveParams,
    load_dpx100,
    ls_bleed_flow,
    main_relief_flow,
    relief_flow,
    section_flows,
    valve_params_from,
)

P_TANK = 0.0  # return line at atmospheric (gauge 0); back pressure neglected

# ============================================================================================
# description


@dataclass(frozen=True)
class PortSpec:
    """Where a working port goes: a cylinder chamber, a motor port, the tank, or an external
    source."""

    kind: str  # "cylinder" | "motor" | "tank" | "source"
    target: str = ""  # cylinder, motor or source name
    chamber: str = ""  # "head" | "rod" for cylinders, "a" | "b" for motors

    @staticmethod
    def parse(text: str, *, file: str = "<circuit>", field_name: str = "port") -> PortSpec:
        t = str(text).strip()
        if t == "tank":
            return PortSpec("tank")
        if t.startswith("source:") and len(t) > 7:
            return PortSpec("source", t[7:])
        name, _, chamber = t.rpartition(".")
        if name and chamber in ("head", "rod"):
            return PortSpec("cylinder", name, chamber)
        if name and chamber in ("a", "b"):
            return PortSpec("motor", name, chamber)
        raise TwinInputError(f"port {t!r} not understood", file=file, field=field_name,
                             expected='"<cylinder>.head", "<cylinder>.rod", "<motor>.a", '
                                      '"<motor>.b", "tank" or "source:<name>"')

    @property
    def is_chamber(self) -> bool:
        """A cylinder chamber or a motor port: a pressure state of the circuit."""
        return self.kind in ("cylinder", "motor")

    def text(self) -> str:
        if self.is_chamber:
            return f"{self.target}.{self.chamber}"
        return "tank" if self.kind == "tank" else f"source:{self.target}"


@dataclass(frozen=True)
class SectionSpec:
    name: str
    port_a: PortSpec
    port_b: PortSpec


@dataclass(frozen=True)
class CylinderSpec:
    name: str
    load_mass: float | None = None  # kg; None: length and speed are inputs (co-simulation)


@dataclass(frozen=True)
class MotorSpec:
    """A rotary actuator (the swing drive): its parameters come with the circuit."""

    name: str


@dataclass(frozen=True)
class CircuitSpec:
    """Which sections drive which ports; which cylinders exist; which supply."""

    name: str
    sections: tuple[SectionSpec, ...]
    cylinders: tuple[CylinderSpec, ...] = ()
    supply: str = "pump"  # "pump" | "flow"
    #: LS line drain to tank (m); None: the 0.75 mm bleed of the §6.5.2 rigs (dpx100.toml)
    ls_bleed_diameter: float | None = None
    motors: tuple[MotorSpec, ...] = ()

    def sources(self) -> tuple[str, ...]:
        out: list[str] = []
        for s in self.sections:
            for p in (s.port_a, s.port_b):
                if p.kind == "source" and p.target not in out:
                    out.append(p.target)
        return tuple(out)


def circuit_spec_from_dict(doc: Mapping[str, Any], file: str = "<circuit>") -> CircuitSpec:
    """Check a parsed description (the ``[circuit]`` table of a TOML file)."""
    c = doc.get("circuit", doc)
    known = {"name", "supply", "section", "cylinder", "motor", "ls_bleed_mm"}
    for key in c:
        if key not in known:
            raise TwinInputError(f"unknown key {key!r}", file=file, field=f"circuit.{key}",
                                 expected=f"one of {sorted(known)}")
    supply = str(c.get("supply", "pump"))
    if supply not in ("pump", "flow"):
        raise TwinInputError(f"supply {supply!r}", file=file, field="circuit.supply",
                             expected='"pump" or "flow"')
    cyls = []
    for i, cy in enumerate(c.get("cylinder", [])):
        if "name" not in cy:
            raise TwinInputError("cylinder without name", file=file,
                                 field=f"circuit.cylinder[{i}]", expected="name = ...")
        mass = cy.get("load_mass_kg")
        if mass is not None and not float(mass) > 0:
            raise TwinInputError(f"load mass {mass}", file=file,
                                 field=f"circuit.cylinder[{i}].load_mass_kg", expected="> 0")
        cyls.append(CylinderSpec(str(cy["name"]), None if mass is None else float(mass)))
    motors = []
    for i, mo in enumerate(c.get("motor", [])):
        if set(mo) != {"name"}:
            raise TwinInputError("a motor takes only its name", file=file,
                                 field=f"circuit.motor[{i}]", expected='name = "..."')
        motors.append(MotorSpec(str(mo["name"])))
    names = {cy.name for cy in cyls}
    motor_names = {mo.name for mo in motors}
    if names & motor_names:
        raise TwinInputError(f"{sorted(names & motor_names)[0]!r} is both a cylinder and a "
                             "motor", file=file, field="circuit.motor", expected="unique names")
    declared = {"cylinder": names, "motor": motor_names}  # what a section's port may name
    sections = []
    for i, se in enumerate(c.get("section", [])):
        where = f"circuit.section[{i}]"
        for key in ("name", "a", "b"):
            if key not in se:
                raise TwinInputError(f"section without {key}", file=file, field=where,
                                     expected="name, a, b")
        pa = PortSpec.parse(se["a"], file=file, field_name=f"{where}.a")
        pb = PortSpec.parse(se["b"], file=file, field_name=f"{where}.b")
        for key, p in (("a", pa), ("b", pb)):
            if p.kind in declared and p.target not in declared[p.kind]:
                raise TwinInputError(f"{p.kind} {p.target!r} is not declared", file=file,
                                     field=f"{where}.{key}",
                                     expected=f"one of {sorted(declared[p.kind])} "
                                              f"([[circuit.{p.kind}]])")
        sections.append(SectionSpec(str(se["name"]), pa, pb))
    if not sections:
        raise TwinInputError("no valve section", file=file, field="circuit.section",
                             expected="at least one [[circuit.section]]")
    bleed = c.get("ls_bleed_mm")
    if bleed is not None and not (isinstance(bleed, int | float) and bleed > 0):
        raise TwinInputError(f"ls_bleed_mm = {bleed!r}", file=file, field="circuit.ls_bleed_mm",
                             expected="a diameter > 0 in mm")
    return CircuitSpec(str(c.get("name", "circuit")), tuple(sections), tuple(cyls), supply,
                       None if bleed is None else float(bleed) * 1e-3, tuple(motors))


#: LS line drain of the machine: the thesis's machine has no bench bleed; §6.5.2 says its LS
#: line otherwise drains "out of the orifice within the flow compensator" (S2, 0.38 mm,
#: Table 2.1). The pump model feeds its spring chamber through S2 but drains it only by
#: leakage, so the circuit gives the LS line a drain of that diameter.
MACHINE_LS_DRAIN = 0.38e-3


#: name of the swing drive's motor and valve section in the machine circuit
SWING = "swing"


def machine_circuit_spec(names: Sequence[str] = ("boom", "arm", "bucket"), *,
                         swing: bool = False) -> CircuitSpec:
    """The ES 850 ZT circuit: MVP 60, one DPX 100 section per cylinder; port A to the head
    (positive pilot extends), port B to the rod side. ``swing``: with the swing drive, a
    fourth section whose port A turns the upper carriage counter-clockwise (seen from above)."""
    sections = tuple(SectionSpec(n, PortSpec("cylinder", n, "head"), PortSpec("cylinder", n, "rod"))
                     for n in names)
    motors: tuple[MotorSpec, ...] = ()
    if swing:
        sections += (SectionSpec(SWING, PortSpec("motor", SWING, "a"),
                                 PortSpec("motor", SWING, "b")),)
        motors = (MotorSpec(SWING),)
    return CircuitSpec("es850zt", sections, tuple(CylinderSpec(n) for n in names), "pump",
                       MACHINE_LS_DRAIN, motors)


def load_circuit_spec(path: str | Path) -> CircuitSpec:
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise TwinInputError("file not found", file=path) from None
    except tomllib.TOMLDecodeError as exc:
        raise TwinInputError(f"not valid TOML ({exc})", file=path) from None
    return circuit_spec_from_dict(doc, str(path))


# ============================================================================================
# supplies


@dataclass
class SupplyOut:
    """What a supply computes: rates of its own states, the flow it delivers into the supply
    node, the flow it draws from the LS line, its input power and its losses (SI)."""

    dx: list[Any]
    q_out: Any
    q_ls_draw: Any
    power_input: Any
    losses: dict[str, Any]
    stored: Any
    internals: dict[str, Any]


class Supply(Protocol):
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    outlet_volume: float

    def x0(self) -> np.ndarray: ...

    def input_defaults(self) -> dict[str, float]: ...

    def equations(self, xs: Sequence[Any], p_s: Any, p_ls: Any, u: Mapping[str, Any],
                  oil: Oil) -> SupplyOut: ...


class FlowSupply:
    """Ideal flow source with the bench relief valve that sets the inlet pressure: the
    AMESim validation set-up of thesis Fig. 7.30 (fixed-displacement supply of §6.5.1).

    Inputs: ``q_supply`` (m^3/s) and ``p_supply_relief`` (Pa, relief setting).
    """

    state_names: tuple[str, ...] = ()
    input_names: tuple[str, ...] = ("q_supply", "p_supply_relief")

    def __init__(self, relief_gain: float, outlet_volume: float = 0.0):
        self.relief_gain = relief_gain
        self.outlet_volume = outlet_volume

    def x0(self) -> np.ndarray:
        return np.zeros(0)

    def input_defaults(self) -> dict[str, float]:
        return {"q_supply": 0.0, "p_supply_relief": 200e5}

    def equations(self, xs, p_s, p_ls, u, oil) -> SupplyOut:
        q_rel = relief_flow(p_s, P_TANK, u["p_supply_relief"], self.relief_gain)
        q = u["q_supply"]
        return SupplyOut(dx=[], q_out=q - q_rel, q_ls_draw=0.0, power_input=p_s * q,
                         losses={"supply_relief": (p_s - P_TANK) * q_rel}, stored=0.0,
                         internals={"q_supply_relief": q_rel})


class PumpSupply:
    """The Casappa MVP 60 (:class:`twin.hydraulics.pump.MVP60`) as the circuit's supply.

    The pump's outlet volume and the LS line are circuit nodes (the pump's contract): the
    pump delivers ``q_out`` into the supply node and draws ``q_ls`` (through its orifice S2)
    from the LS line. Input: ``shaft_speed`` (rad/s). Case pressure = tank (0 gauge).
    Input power is the shaft power; the pump's own chambers, spools and swash plate store
    ``P_store_fluid + P_store_swash + dE_mech/dt`` (the pump's energy identity).
    """

    input_names: tuple[str, ...] = ("shaft_speed",)

    def __init__(self, params: Any = None, oil: Oil | None = None, regulator: str = "fc+pc"):
        from twin.hydraulics.pump import MVP60, load_pump  # noqa: PLC0415

        self.model = MVP60(params or load_pump(), oil or load_oil(), regulator)
        self.state_names: tuple[str, ...] = tuple(self.model.state_names)
        self.outlet_volume = self.model.params.outlet_volume

    def x0(self) -> np.ndarray:
        return self.model.x0()

    def input_defaults(self) -> dict[str, float]:
        return {"shaft_speed": 1000.0 * 2 * math.pi / 60}

    def _mech_power(self, xs: Sequence[Any], dx: Sequence[Any]):
        """d/dt of the pump's mechanical energy along the state rate (W)."""
        if any(isinstance(v, ca.SX) for v in xs):
            x = ca.vertcat(*xs)
            grad = ca.jacobian(self.model.mechanical_energy(x), x)
            return ca.mtimes(grad, ca.vertcat(*dx))
        x = np.array([float(v) for v in xs])
        d = np.array([float(v) for v in dx])
        scale = 1e-7 / max(np.max(np.abs(d) / (np.abs(x) + 1e-3)), 1e-300)
        return (self.model.mechanical_energy(x + scale * d)
                - self.model.mechanical_energy(x - scale * d)) / (2 * scale)

    def equations(self, xs, p_s, p_ls, u, oil) -> SupplyOut:
        dx, o = self.model.derivatives(list(xs), [p_s, p_ls, u["shaft_speed"], P_TANK, 0.0])
        dx_list = list(ca.vertsplit(dx)) if isinstance(dx, ca.SX) else [float(v) for v in dx]
        stored = o["P_store_fluid"] + o["P_store_swash"] + self._mech_power(xs, dx_list)
        losses = {
            "leakage": o["P_loss_leak"],
            "flow_compensator": o["P_loss_fc"],
            "pressure_compensator": o["P_loss_pc"],
            # viscous/stop losses of spools and swash plate net of the flow-force work
            "mechanical": o["P_loss_mech"] - o["P_jet_work"],
        }
        keys = ("q_out", "q_ls", "q_leak", "torque", "displacement", "swash_fraction", "dp_fc",
                "p_balance", "q_fc_meter", "q_pc_meter")
        internals = {k: o[k] for k in keys}
        return SupplyOut(dx=dx_list, q_out=o["q_out"], q_ls_draw=o["q_ls"],
                         power_input=o["P_shaft"], losses=losses, stored=stored,
                         internals=internals)


# ============================================================================================
# the circuit


@dataclass
class _Layout:
    states: list[str] = field(default_factory=list)
    inputs: list[str] = field(default_factory=list)

    def add_state(self, name: str) -> None:
        self.states.append(name)

    def add_input(self, name: str) -> None:
        if name not in self.inputs:
            self.inputs.append(name)


class Circuit:
    """A hydraulic circuit as one CasADi function ``xdot = f(x, u)`` with its Jacobian.

    Parameters are fixed at construction (a model description); the state ``x`` and inputs
    ``u`` are plain vectors whose entries are named by :attr:`state_names` and
    :attr:`input_names` (SI units).
    """

    def __init__(self, spec: CircuitSpec, *, cylinders: Mapping[str, Cylinder] | None = None,
                 valve: ValveParams | None = None, oil: Oil | None = None,
                 supply: Supply | None = None, supply_line_volume: float = 0.4e-3,
                 compile: bool | None = None, motors: Mapping[str, SwingDrive] | None = None):
        self.spec = spec
        self.oil = oil or load_oil()
        self.valve = valve or load_dpx100()
        if spec.ls_bleed_diameter is not None:
            self.valve = valve_params_from(self.valve.params.replace(
                ls_line__bleed_diameter=spec.ls_bleed_diameter))
        self.cylinders = dict(cylinders or {})
        for cs in spec.cylinders:
            if cs.name not in self.cylinders:
                raise TwinInputError(f"no geometry for cylinder {cs.name!r}",
                                     field=f"circuit.cylinder.{cs.name}",
                                     expected="a Cylinder from the machine data or bench")
        self.motors = dict(motors or {})
        for ms in spec.motors:
            if ms.name not in self.motors:
                raise TwinInputError(f"no parameters for motor {ms.name!r}",
                                     field=f"circuit.motor.{ms.name}",
                                     expected="a SwingDrive (twin.hydraulics.motor)")
        if supply is None:
            supply = self._default_supply(spec)
        self.supply = supply
        self.supply_line_volume = supply_line_volume
        self._layout = self._make_layout()
        self.state_names: tuple[str, ...] = tuple(self._layout.states)
        self.input_names: tuple[str, ...] = tuple(self._layout.inputs)
        self._sx = ca.SX.sym("x", len(self.state_names))
        self._su = ca.SX.sym("u", len(self.input_names))
        xdot, outs = self.equations(list(ca.vertsplit(self._sx)), list(ca.vertsplit(self._su)))
        self.output_names: tuple[str, ...] = tuple(outs)
        self._xdot_sx = ca.vertcat(*xdot)
        self._jac_sx = ca.jacobian(self._xdot_sx, self._sx)
        self._out_sx = ca.vertcat(*outs.values())
        self.fj_function = ca.Function("twin_circuit_fj", [self._sx, self._su],
                                       [self._xdot_sx, ca.densify(self._jac_sx)], ["x", "u"],
                                       ["xdot", "jac"])
        self.pressure_states = tuple(i for i, n in enumerate(self.state_names)
                                     if is_pressure_state(n))
        # the integrator's matrix W (sparse): see integration_matrix
        self.fj_sparse = ca.Function("twin_circuit_fjs", [self._sx, self._su],
                                     [self._xdot_sx, self.integration_matrix()], ["x", "u"],
                                     ["xdot", "w"])
        self.f_function = ca.Function("twin_circuit_f", [self._sx, self._su], [self._xdot_sx],
                                      ["x", "u"], ["xdot"])
        self.out_function = ca.Function("twin_circuit_out", [self._sx, self._su],
                                        [self._out_sx], ["x", "u"], ["y"])
        want = compile if compile is not None else os.environ.get("TWIN_NO_CODEGEN") != "1"
        self._fj = maybe_compile(self.fj_function) if want else self.fj_function
        self.compiled = self._fj is not self.fj_function
        self._fj_call = FastCall(self._fj)
        self._index = {n: i for i, n in enumerate(self.state_names)}
        self._uindex = {n: i for i, n in enumerate(self.input_names)}
        self._oindex = {n: i for i, n in enumerate(self.output_names)}
        self._lin: ca.Function | None = None  # built on first use (linear analysis only)

    def integration_matrix(self) -> ca.SX:
        """The matrix the Rosenbrock integrator uses in place of the Jacobian.

        A chamber's rate ``beta(p) q_net / V`` grows with ``p`` through the entrained-air bulk
        modulus: filling a chamber near atmospheric pressure has a local growth rate
        ``q_net beta'/(V)`` of hundreds per second, which a linearly implicit step turns into
        a sign error (the step overshoots to below vacuum). ROS2 keeps order 2 with any
        matrix (W-method), so W is the exact Jacobian minus that destabilising diagonal term
        where it is positive: ``W_ii = J_ii - max(xdot_i d ln(beta)/dp_i, 0)``. The
        stabilising part (a chamber emptying towards vacuum) is kept.
        """
        w = self._jac_sx
        x = self._sx
        corr = ca.SX.zeros(len(self.state_names))
        for i in self.pressure_states:
            dlnb = ca.jacobian(ca.log(self.oil.bulk_modulus(x[i])), x[i])
            corr[i] = ca.fmax(self._xdot_sx[i] * dlnb, 0.0)
        return w - ca.diag(corr)

    # ---------------------------------------------------------------- construction helpers
    def _default_supply(self, spec: CircuitSpec) -> Supply:
        if spec.supply == "flow":
            return FlowSupply(self.valve.main_gain)
        return PumpSupply()

    def _make_layout(self) -> _Layout:
        lay = _Layout()
        for n in self.supply.state_names:
            lay.add_state(f"pump.{n}")
        lay.add_state("p_supply")
        lay.add_state("p_ls")
        for s in self.spec.sections:
            for n in ("x_spool", "x_comp", "p_int", "p_bridge"):
                lay.add_state(f"{s.name}.{n}")
        for c in self.spec.cylinders:
            lay.add_state(f"{c.name}.p_head")
            lay.add_state(f"{c.name}.p_rod")
            if c.load_mass is not None:
                lay.add_state(f"{c.name}.s")
                lay.add_state(f"{c.name}.v")
        for mo in self.spec.motors:
            lay.add_state(f"{mo.name}.p_a")
            lay.add_state(f"{mo.name}.p_b")
        for s in self.spec.sections:
            lay.add_input(f"{s.name}.pilot")
        for n in self.supply.input_names:
            lay.add_input(n)
        lay.add_input("ls_drain_open")
        for c in self.spec.cylinders:
            if c.load_mass is None:
                lay.add_input(f"{c.name}.length")
                lay.add_input(f"{c.name}.speed")
            else:
                lay.add_input(f"{c.name}.f_ext")
        for mo in self.spec.motors:
            lay.add_input(f"{mo.name}.speed")
        for src in self.spec.sources():
            lay.add_input(f"{src}.p")
        return lay

    # ---------------------------------------------------------------- the equations
    @property
    def supply_node_volume(self) -> float:
        return (self.supply.outlet_volume + self.supply_line_volume
                + len(self.spec.sections) * self.valve.v_inlet)

    def equations(self, xs: Sequence[Any], us: Sequence[Any]) -> tuple[list[Any], dict]:
        """State rates and named outputs for state list ``xs`` and input list ``us``.

        Works on CasADi SX scalars (to build the function) and on floats (numpy path).
        """
        vp, oil = self.valve, self.oil
        X = dict(zip(self.state_names, xs, strict=True))
        # Every circuit node enters its flows, forces and bulk modulus with its pressure
        # floored smoothly at vacuum (twin.fluid.Oil.absolute_pressure): below vacuum the
        # state only counts the void that a cavitating node must refill (at the constant
        # compliance of the floor), and no sub-vacuum pressure can drive a flow or pull on
        # a piston. Without it a node in the air law's exponential tail absorbed any flow.
        X = {n: (oil.absolute_pressure(v) - oil.p_atm
                 if is_pressure_state(n) and not n.startswith("pump.") else v)
             for n, v in X.items()}
        U = dict(zip(self.input_names, us, strict=True))
        rate: dict[str, Any] = {}
        out: dict[str, Any] = {}
        losses: dict[str, Any] = {}
        stored: list[Any] = []  # variable-volume chambers, pump internals
        stored_fixed: list[Any] = []  # the circuit's constant-volume nodes
        work_out: dict[str, Any] = {}

        p_s, p_ls = X["p_supply"], X["p_ls"]
        sup = self.supply.equations([X[f"pump.{n}"] for n in self.supply.state_names],
                                    p_s, p_ls, U, oil)
        for n, d in zip(self.supply.state_names, sup.dx, strict=True):
            rate[f"pump.{n}"] = d
        losses.update({f"loss.pump.{k}": v for k, v in sup.losses.items()})
        stored.append(sup.stored)
        out.update({f"pump.{k}": v for k, v in sup.internals.items()})
        q_supply_node = sup.q_out
        q_ls_node = -sup.q_ls_draw

        # cylinders: kinematics and chamber pressures
        kin: dict[str, tuple[Any, Any]] = {}
        q_chamber: dict[str, Any] = {}
        for c in self.spec.cylinders:
            cyl = self.cylinders[c.name]
            if c.load_mass is None:
                kin[c.name] = (U[f"{c.name}.length"], U[f"{c.name}.speed"])
            else:
                kin[c.name] = (cyl.geometry.min_length + X[f"{c.name}.s"], X[f"{c.name}.v"])
            q_chamber[f"{c.name}.head"] = 0.0
            q_chamber[f"{c.name}.rod"] = 0.0
        for mo in self.spec.motors:
            q_chamber[f"{mo.name}.a"] = 0.0
            q_chamber[f"{mo.name}.b"] = 0.0

        def port_pressure(p: PortSpec):
            if p.is_chamber:
                return X[f"{p.target}.p_{p.chamber}"]
            if p.kind == "source":
                return U[f"{p.target}.p"]
            return P_TANK

        def deliver(p: PortSpec, q, pressure, sec: str, port: str) -> None:
            if p.is_chamber:
                q_chamber[p.text()] = q_chamber[p.text()] + q
            elif p.kind == "source":
                work_out[f"out.{sec}.{port}"] = pressure * q

        for s in self.spec.sections:
            st = SectionState(*(X[f"{s.name}.{n}"] for n in
                                ("x_spool", "x_comp", "p_int", "p_bridge")))
            pa, pb = port_pressure(s.port_a), port_pressure(s.port_b)
            bc = SectionBoundary(p_in=p_s, p_ls=p_ls, p_tank=P_TANK, p_a=pa, p_b=pb)
            r = section_flows(st, bc, U[f"{s.name}.pilot"], vp, oil)
            rate[f"{s.name}.x_spool"] = r.dx_spool
            rate[f"{s.name}.x_comp"] = r.dx_comp
            rate[f"{s.name}.p_int"] = comp.chamber_pressure_rate(r.q_int, vp.v_intermediate,
                                                                 0.0, st.p_int, oil)
            rate[f"{s.name}.p_bridge"] = comp.chamber_pressure_rate(r.q_bridge, vp.v_bridge,
                                                                    0.0, st.p_bridge, oil)
            stored_fixed.append(comp.compression_power(r.q_int, 0.0, st.p_int))
            stored_fixed.append(comp.compression_power(r.q_bridge, 0.0, st.p_bridge))
            q_supply_node = q_supply_node - r.q_from_inlet
            q_ls_node = q_ls_node + r.q_to_ls
            deliver(s.port_a, r.q_to_a, pa, s.name, "a")
            deliver(s.port_b, r.q_to_b, pb, s.name, "b")
            losses.update({f"loss.{s.name}.{k}": v for k, v in r.losses.items()})
            out[f"{s.name}.x_spool"] = st.x_spool
            out[f"{s.name}.x_comp"] = st.x_comp
            out[f"{s.name}.p_int"] = st.p_int
            out[f"{s.name}.p_bridge"] = st.p_bridge
            out[f"{s.name}.p_a"] = pa
            out[f"{s.name}.p_b"] = pb
            out.update({f"{s.name}.{k}": v for k, v in r.internals.items()})

        # inlet section: main relief; LS line bleed (ball valve of §6.5.1 scales it)
        q_main = main_relief_flow(p_s, P_TANK, vp)
        q_bleed = ls_bleed_flow(p_ls, P_TANK, vp, oil, U["ls_drain_open"])
        losses["loss.main_relief"] = (p_s - P_TANK) * q_main
        losses["loss.ls_bleed"] = (p_ls - P_TANK) * q_bleed
        q_supply_node = q_supply_node - q_main
        q_ls_node = q_ls_node - q_bleed
        rate["p_supply"] = comp.chamber_pressure_rate(q_supply_node, self.supply_node_volume,
                                                      0.0, p_s, oil)
        rate["p_ls"] = comp.chamber_pressure_rate(q_ls_node, vp.ls_volume, 0.0, p_ls, oil)
        stored_fixed.append(comp.compression_power(q_supply_node, 0.0, p_s))
        stored_fixed.append(comp.compression_power(q_ls_node, 0.0, p_ls))
        out["p_supply"] = p_s
        out["p_ls"] = p_ls
        out["dp_margin"] = p_s - p_ls
        out["q_main_relief"] = q_main
        out["q_ls_bleed"] = q_bleed

        for c in self.spec.cylinders:
            cyl = self.cylinders[c.name]
            length, speed = kin[c.name]
            ph, pr = X[f"{c.name}.p_head"], X[f"{c.name}.p_rod"]
            qh, qr = q_chamber[f"{c.name}.head"], q_chamber[f"{c.name}.rod"]
            cf = cylinder_flows(cyl, ph, pr, length, speed, qh, qr, oil)
            rate[f"{c.name}.p_head"] = cf.dp_head
            rate[f"{c.name}.p_rod"] = cf.dp_rod
            g = cyl.geometry
            q_leak_net_h = cf.internals["q_leak"]
            stored.append(comp.compression_power(qh - q_leak_net_h, g.area_head * speed, ph))
            stored.append(comp.compression_power(qr + q_leak_net_h, -g.area_rod * speed, pr))
            losses[f"loss.{c.name}.cylinder_friction"] = cf.losses["friction"]
            losses[f"loss.{c.name}.cylinder_leakage"] = cf.losses["leakage"]
            work_out[f"out.{c.name}.rod"] = cf.internals["p_rod_work"] - cf.losses["friction"]
            if c.load_mass is not None:
                rate[f"{c.name}.s"] = speed
                rate[f"{c.name}.v"] = (cf.force + U[f"{c.name}.f_ext"]) / c.load_mass
            out[f"{c.name}.force"] = cf.force
            out[f"{c.name}.p_head"] = ph
            out[f"{c.name}.p_rod"] = pr
            out[f"{c.name}.q_head"] = qh
            out[f"{c.name}.q_rod"] = qr
            out[f"{c.name}.f_friction"] = cf.internals["f_friction"]
            out[f"{c.name}.f_stop"] = cf.internals["f_stop"]
            out[f"{c.name}.stroke"] = stroke_position(cyl, length)
            out[f"{c.name}.speed"] = speed

        for mo in self.spec.motors:
            self._motor_equations(mo.name, X, U, q_chamber, rate, out, losses, work_out,
                                  stored_fixed)

        for key in (*losses, *work_out):
            if key in out:
                raise ValueError(f"output {key!r} defined twice (name clash in the circuit)")
        if len(set(losses) | set(work_out)) != len(losses) + len(work_out):
            raise ValueError("a loss and an output share a name")
        out.update(losses)
        out.update(work_out)
        out["power.input"] = sup.power_input
        out["power.stored_fixed"] = sum_all(stored_fixed)
        out["power.stored_other"] = sum_all(stored)
        out["power.stored"] = out["power.stored_fixed"] + out["power.stored_other"]
        out["power.loss"] = sum_all(list(losses.values()))
        out["power.out"] = sum_all(list(work_out.values()))
        out["power.residual"] = (out["power.input"] - out["power.loss"] - out["power.out"]
                                 - out["power.stored"])
        xdot = [rate[n] for n in self.state_names]
        return xdot, out

    def _motor_equations(self, name: str, X: Mapping[str, Any], U: Mapping[str, Any],
                         q_chamber: Mapping[str, Any], rate: dict, out: dict, losses: dict,
                         work_out: dict, stored_fixed: list) -> None:
        """A motor's port pressures, torque, losses and work (twin.hydraulics.motor)."""
        d = self.motors[name]
        pa, pb, omega = X[f"{name}.p_a"], X[f"{name}.p_b"], U[f"{name}.speed"]
        qa, qb = q_chamber[f"{name}.a"], q_chamber[f"{name}.b"]
        mf = swing_drive_flows(d, pa, pb, omega, qa, qb, self.oil)
        rate[f"{name}.p_a"] = mf.dp_a
        rate[f"{name}.p_b"] = mf.dp_b
        stored_fixed.append(comp.compression_power(mf.internals["q_net_a"], 0.0, pa))
        stored_fixed.append(comp.compression_power(mf.internals["q_net_b"], 0.0, pb))
        losses.update({f"loss.{name}.{k}": v for k, v in mf.losses.items()})
        work_out[f"out.{name}.shaft"] = mf.internals["p_shaft_work"] - mf.losses["motor_friction"]
        out[f"{name}.torque"] = mf.torque
        out[f"{name}.p_a"] = pa
        out[f"{name}.p_b"] = pb
        out[f"{name}.q_a"] = qa
        out[f"{name}.q_b"] = qb
        out[f"{name}.speed"] = omega
        for k in ("t_friction", "q_relief", "q_leak"):
            out[f"{name}.{k}"] = mf.internals[k]

    def fixed_volumes(self) -> dict[str, float]:
        """Constant-volume pressure nodes of the circuit: state name -> volume (m^3)."""
        vp = self.valve
        out = {"p_supply": self.supply_node_volume, "p_ls": vp.ls_volume}
        for s in self.spec.sections:
            out[f"{s.name}.p_int"] = vp.v_intermediate
            out[f"{s.name}.p_bridge"] = vp.v_bridge
        for mo in self.spec.motors:
            d = self.motors[mo.name]
            out[f"{mo.name}.p_a"] = d.volume_a
            out[f"{mo.name}.p_b"] = d.volume_b
        return out

    # ---------------------------------------------------------------- numeric interface
    def x0(self, **overrides: float) -> np.ndarray:
        """Rest state: supply states from the supply, pressures 0 (gauge), spools centred,
        compensators closed; ``overrides`` by state name."""
        x = np.zeros(len(self.state_names))
        ps = self.supply.x0()
        x[: ps.size] = ps
        for k, v in overrides.items():
            x[self.state_index(k)] = v
        return x

    def state_index(self, name: str) -> int:
        try:
            return self._index[name]
        except KeyError:
            raise KeyError(f"no state {name!r}; states: {', '.join(self.state_names)}") from None

    def input_index(self, name: str) -> int:
        try:
            return self._uindex[name]
        except KeyError:
            raise KeyError(f"no input {name!r}; inputs: {', '.join(self.input_names)}") from None

    def input_defaults(self) -> dict[str, float]:
        d = {n: 0.0 for n in self.input_names}
        d.update(self.supply.input_defaults())
        d["ls_drain_open"] = 1.0
        for c in self.spec.cylinders:
            if c.load_mass is None:
                d[f"{c.name}.length"] = self.cylinders[c.name].geometry.min_length
        return d

    def u(self, **named: float) -> np.ndarray:
        """Input vector from named values (SI); unnamed inputs take their defaults."""
        d = self.input_defaults()
        for k, v in named.items():
            key = k.replace("__", ".")
            if key not in d:
                raise KeyError(f"no input {key!r}; inputs: {', '.join(self.input_names)}")
            d[key] = v
        return np.array([d[n] for n in self.input_names], dtype=float)

    def f(self, x, u) -> np.ndarray:
        """State derivative (numpy in, numpy out; compiled when available)."""
        xdot, _ = self._fj_call(x, u)
        return xdot.copy()

    def jac(self, x, u) -> np.ndarray:
        """Jacobian d xdot / d x (dense numpy)."""
        _, jac = self._fj_call(x, u)
        return jac.copy()

    def linearisation(self, x, u) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Exact first derivatives at (x, u): ``A = d xdot/dx``, ``B = d xdot/du``,
        ``C = dy/dx``, ``D = dy/du`` (dense, SI; rows and columns named by
        :attr:`state_names`, :attr:`input_names` and :attr:`output_names`). CasADi's own
        symbolic derivatives, so no finite-difference step has to be chosen for states
        whose scales differ by ten orders (Pa against m)."""
        if self._lin is None:
            sx, su, f, y = self._sx, self._su, self._xdot_sx, self._out_sx
            self._lin = ca.Function("twin_circuit_lin", [sx, su], [
                ca.densify(ca.jacobian(f, sx)), ca.densify(ca.jacobian(f, su)),
                ca.densify(ca.jacobian(y, sx)), ca.densify(ca.jacobian(y, su))])
        a, b, c, d = self._lin(np.asarray(x, float), np.asarray(u, float))
        return tuple(np.array(m, dtype=float) for m in (a, b, c, d))  # type: ignore[return-value]

    def f_numpy(self, x, u) -> np.ndarray:
        """The same equations evaluated in plain Python/numpy floats (no CasADi)."""
        xdot, _ = self.equations([float(v) for v in x], [float(v) for v in u])
        return np.array([float(v) for v in xdot])

    def outputs(self, x, u) -> dict[str, float]:
        """Named outputs at one point."""
        y = np.asarray(self.out_function(x, u)).ravel()
        return dict(zip(self.output_names, y.tolist(), strict=True))

    def outputs_along(self, X: np.ndarray, U: np.ndarray) -> dict[str, np.ndarray]:
        """Named outputs along a trajectory: ``X`` (n, nx), ``U`` (n, nu)."""
        n = X.shape[0]
        y = np.asarray(self.out_function.map(n)(X.T, U.T))
        return {name: y[i] for i, name in enumerate(self.output_names)}


def is_pressure_state(name: str) -> bool:
    """Pressure states are named ``p_*`` (last dotted component)."""
    return name.rsplit(".", 1)[-1].startswith("p_")


def sum_all(values: list[Any]):
    total = 0.0
    for v in values:
        total = total + v
    return total


def compression_energy_table(oil: Oil, p_min: float = -0.99e5, p_max: float = 1000e5,
                             n: int = 20001) -> tuple[np.ndarray, np.ndarray]:
    """``w(p) = int_0^p p'/beta(p') dp'`` (J/m^3) on a grid: the compression energy per unit
    volume of a constant-volume chamber (eq. 2.9 gives ``p q = V dw/dt``)."""
    p = np.linspace(p_min, p_max, n)
    integrand = p / oil.bulk_modulus(p)
    w = np.concatenate(([0.0], np.cumsum(0.5 * (integrand[1:] + integrand[:-1]) * np.diff(p))))
    return p, w - np.interp(0.0, p, w)


def energy_balance(circuit: Circuit, traj: Trajectory) -> dict[str, float]:
    """Energies (J) over a run, by component, and the closure of the balance.

    ``closure`` = (input - losses - outputs - stored) / input, with the storage of the
    circuit's constant-volume nodes taken from the *states* (``V w(p)`` at the end minus at
    the start) and the rest (cylinders, pump internals) integrated from the storage power.
    It therefore checks that the integrated pressures are consistent with the integrated
    flows, not only the bookkeeping (which ``power.residual`` checks pointwise).
    """
    Y = circuit.outputs_along(traj.x, traj.u)
    t = traj.t

    def integral(name: str) -> float:
        return float(np.trapezoid(Y[name], t))

    out = {name: integral(name) for name in circuit.output_names
           if name.startswith(("loss.", "out."))}
    e_in = integral("power.input")
    grid, w = compression_energy_table(circuit.oil)
    stored_states = 0.0
    for name, vol in circuit.fixed_volumes().items():
        i = circuit.state_index(name)
        stored_states += vol * (np.interp(traj.x[-1, i], grid, w)
                                - np.interp(traj.x[0, i], grid, w))
    e_loss = sum(v for k, v in out.items() if k.startswith("loss."))
    e_out = sum(v for k, v in out.items() if k.startswith("out."))
    e_other = integral("power.stored_other")
    out.update({
        "input": e_in, "losses": e_loss, "outputs": e_out,
        "stored_fixed_states": float(stored_states),
        "stored_fixed_integrated": integral("power.stored_fixed"),
        "stored_other": e_other,
        "closure": (e_in - e_loss - e_out - stored_states - e_other) / e_in if e_in else 0.0,
    })
    return out


# ============================================================================================
# compiled evaluation


def _cache_dir() -> Path:
    base = os.environ.get("TWIN_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "twin", "casadi")
    path = Path(base)
    try:
        path.mkdir(parents=True, exist_ok=True)
        # one probe per process: with a shared name, sweep workers starting together removed
        # each other's probe, and the loser fell back to an empty cache (~20 s of C compiling)
        probe = path / f".probe.{os.getpid()}"
        probe.write_text("")
        probe.unlink()
        return path
    except OSError:
        path = Path(tempfile.gettempdir()) / "twin-casadi"
        path.mkdir(parents=True, exist_ok=True)
        return path


def compiler() -> str | None:
    """A C compiler on PATH (``CC`` first), or None."""
    for cc in (os.environ.get("CC"), "gcc", "cc", "clang"):
        if cc and shutil.which(cc):
            return cc
    return None


def maybe_compile(fun: ca.Function) -> ca.Function:
    """``fun`` generated to C, compiled with -O2 and loaded (cached by content hash); ``fun``
    itself (CasADi's virtual machine) when no compiler is found or compilation fails."""
    cc = compiler()
    if cc is None:
        return fun
    key = hashlib.sha256(fun.serialize().encode()).hexdigest()[:20]
    name = fun.name()
    so = _cache_dir() / f"{name}_{key}.so"
    if not so.exists():
        with tempfile.TemporaryDirectory() as tmp:
            src = Path(tmp) / f"{name}.c"
            cwd = os.getcwd()
            try:
                os.chdir(tmp)
                fun.generate(src.name, {"with_header": False})
            finally:
                os.chdir(cwd)
            part = so.with_suffix(f".{os.getpid()}.tmp")
            try:
                subprocess.run([cc, "-O2", "-fPIC", "-shared", str(src), "-o", str(part), "-lm"],
                               check=True, capture_output=True, timeout=600)
                part.replace(so)
            except (subprocess.SubprocessError, OSError):
                part.unlink(missing_ok=True)
                return fun
    try:
        return ca.external(name, str(so))
    except RuntimeError:
        return fun


class FastCall:
    """Call a CasADi function on numpy arrays through its zero-copy buffer (a few µs per
    call instead of tens for DM conversion). Results are views: copy them to keep."""

    def __init__(self, fun: ca.Function):
        self.fun = fun
        self._args = [np.zeros(fun.size1_in(i) * fun.size2_in(i)) for i in range(fun.n_in())]
        self._res = [np.zeros(fun.size1_out(i) * fun.size2_out(i)) for i in range(fun.n_out())]
        try:
            self._buf, self._eval = fun.buffer()
            for i, a in enumerate(self._args):
                self._buf.set_arg(i, memoryview(a))
            for i, r in enumerate(self._res):
                self._buf.set_res(i, memoryview(r))
        except (AttributeError, RuntimeError, NotImplementedError):
            self._eval = None
        self._shapes = [(fun.size1_out(i), fun.size2_out(i)) for i in range(fun.n_out())]
        # dense outputs come back column-major; reshape with Fortran order (views)
        self._dense = [fun.sparsity_out(i).is_dense() for i in range(fun.n_out())]
        self._views = self._make_views()

    def __call__(self, *args) -> list[np.ndarray]:
        if self._eval is None:
            res = self.fun(*args)
            res = res if isinstance(res, tuple | list) else [res]
            return [np.asarray(r).reshape(s) if s[1] > 1 else np.asarray(r).ravel()
                    for r, s in zip(res, self._shapes, strict=True)]
        for a, v in zip(self._args, args, strict=True):
            if getattr(v, "ndim", 1) > 1:
                a[:] = np.ravel(v, order="F")  # CasADi stores dense matrices column-major
            else:
                a[:] = v
        self._eval()
        return self._views

    @property
    def buffered(self) -> bool:
        """True when the zero-copy buffer is used: :meth:`inputs` and :meth:`evaluate` work."""
        return self._eval is not None

    def inputs(self) -> list[np.ndarray]:
        """The flat input buffers (column-major for matrices). A caller that calls the
        function at every step with some inputs unchanged writes only the changed ones here
        and calls :meth:`evaluate`, which skips the ~5 us of argument handling of a call."""
        return self._args

    def evaluate(self) -> list[np.ndarray]:
        """Evaluate on the current contents of :meth:`inputs` (buffered only); result views
        as from a call."""
        self._eval()
        return self._views

    def _make_views(self) -> list[np.ndarray]:
        out = []
        for r, s, dense in zip(self._res, self._shapes, self._dense, strict=True):
            out.append(r.reshape(s, order="F") if s[1] > 1 and dense else r)
        return out


# ============================================================================================
# integration

#: ROS2 parameter: gamma = 1 + 1/sqrt(2) makes the method L-stable (Verwer et al. 1999)
ROS2_GAMMA = 1.0 + 1.0 / math.sqrt(2.0)


def ros2_step_function(fj_sparse: ca.Function, f_only: ca.Function,
                       pressure_states: Sequence[int] = (), p_floor: float = -0.99e5,
                       name: str = "twin_circuit_ros2") -> ca.Function:
    """One step of the two-stage Rosenbrock method ROS2 as a CasADi function
    ``(x, u, h, scale) -> (x_next, err)``:

        (I - g h W) k1 = f(x)
        (I - g h W) k2 = f(x + h k1) - 2 k1
        x_next = x + h (3/2 k1 + 1/2 k2)

    with one sparse QR factorisation of ``I - g h W`` shared by both stages (``W``: the
    Jacobian or an approximation, see :meth:`Circuit.integration_matrix`). ``err`` is the
    largest scaled difference to the embedded first-order solution ``x + h k1``,
    ``max_i |h (k1 + k2)_i / 2| / scale_i``. Pressure states are floored at ``p_floor``
    (gauge) after the step.
    """
    nx = fj_sparse.size1_in(0)
    X = ca.MX.sym("x", nx)
    U = ca.MX.sym("u", fj_sparse.size1_in(1))
    H = ca.MX.sym("h")
    S = ca.MX.sym("scale", nx)
    f0, W = fj_sparse(X, U)
    M = ca.MX.eye(nx) - ROS2_GAMMA * H * W
    k1 = ca.solve(M, f0, "qr")
    f1 = f_only(X + H * k1, U)
    k2 = ca.solve(M, f1 - 2.0 * k1, "qr")
    x_next = X + H * (1.5 * k1 + 0.5 * k2)
    err = ca.mmax(ca.fabs(0.5 * H * (k1 + k2)) / S)
    # absolute pressure cannot be negative: project a step that undershoots vacuum back
    floor = np.full(nx, -1e300)
    floor[list(pressure_states)] = p_floor
    x_next = ca.fmax(x_next, ca.DM(floor))
    return ca.Function(name, [X, U, H, S], [x_next, err], ["x", "u", "h", "scale"],
                       ["x_next", "err"])


def error_scale(circuit: Circuit) -> np.ndarray:
    """Per-state size of an acceptable local error of one step (loose: the fixed-step
    integrator only splits a step whose error shows it went wrong): 2 bar, 0.05 mm,
    0.05 m/s, 0.3 deg, 1 rad/s."""
    out = []
    for n in circuit.state_names:
        leaf = n.rsplit(".", 1)[-1]
        if is_pressure_state(n):
            out.append(2e5)
        elif leaf == "alpha":
            out.append(5e-3)
        elif leaf.startswith("omega"):
            out.append(1.0)
        elif leaf.startswith("v"):
            out.append(0.05)
        else:
            out.append(5e-5)
    return np.array(out)


@dataclass
class Trajectory:
    """States and inputs on a time grid (SI); ``wall_s`` is the wall time of the solve."""

    t: np.ndarray
    x: np.ndarray  # (n, nx)
    u: np.ndarray  # (n, nu)
    wall_s: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)


class FixedStepIntegrator:
    """Fixed-step ROS2 for the co-simulation: ``step(x, u) -> x_next`` costs one compiled
    call (two right-hand sides, the matrix W, one sparse QR of ``I - g h W``) and no Newton
    iteration.

    ``dt`` is the macro step; ``substeps`` splits it (inputs held constant over the step).
    A step whose embedded error estimate exceeds :func:`error_scale` (a step that went
    wrong, e.g. a pump started against a closed circuit) is split in halves, recursively up
    to ``max_split`` levels; ``stats`` counts the calls and splits. (Keeping W over several
    steps was tried: with the Python-side inverse it was no faster and less accurate.)
    """

    def __init__(self, circuit: Circuit, dt: float = 1e-3, substeps: int = 1,
                 compile: bool | None = None, max_split: int = 6):
        self.circuit = circuit
        self.dt = float(dt)
        self.substeps = int(substeps)
        self.h = self.dt / self.substeps
        self.max_split = int(max_split)
        # Below vacuum the mixture law (twin.fluid) keeps dp/dt ~ 0, and a chamber that
        # cavitates stores its void as a pressure a few floor widths below zero absolute:
        # clamping higher would forget the void (and refill the chamber too early).
        p_floor = -circuit.oil.p_atm - 10.0 * circuit.oil.p_floor_width
        self.step_function = ros2_step_function(circuit.fj_sparse, circuit.f_function,
                                                circuit.pressure_states, p_floor)
        want = compile if compile is not None else circuit.compiled
        fun = maybe_compile(self.step_function) if want else self.step_function
        self.compiled = fun is not self.step_function
        self._call = FastCall(fun)
        self._scale = error_scale(circuit)
        self._hbuf = np.zeros(1)
        self.stats = {"calls": 0, "splits": 0}
        if self._call.buffered:
            # the error scale never changes: written once; x, u, h per call (_call_buffered)
            self._x_in, self._u_in, self._h_in, scale_in = self._call.inputs()
            scale_in[:] = self._scale

    def _call_buffered(self, x: np.ndarray, u, h: float) -> list[np.ndarray]:
        self._x_in[:] = x
        self._u_in[:] = u
        self._h_in[0] = h
        return self._call.evaluate()

    def _advance(self, x: np.ndarray, u, h: float, depth: int) -> np.ndarray:
        if self._call.buffered:
            x1, err = self._call_buffered(x, u, h)
        else:
            self._hbuf[0] = h
            x1, err = self._call(x, u, self._hbuf, self._scale)
        self.stats["calls"] += 1
        # err is NaN (not <= 1) when the step produced non-finite values
        if err[0] <= 1.0 or depth >= self.max_split:
            return x1.copy()
        self.stats["splits"] += 1
        xm = self._advance(x, u, 0.5 * h, depth + 1)
        return self._advance(xm, u, 0.5 * h, depth + 1)

    def step(self, x, u) -> np.ndarray:
        """Advance ``x`` by ``dt`` with inputs ``u`` held (numpy arrays, SI)."""
        xn = x
        for _ in range(self.substeps):
            xn = self._advance(xn, u, self.h, 0)
        if not np.isfinite(xn).all():
            raise SimulationDiverged(f"non-finite state after a {self.dt * 1e3:g} ms step")
        return xn

    def run(self, x0, t_end: float, u_of_t: Callable[[float], np.ndarray]) -> Trajectory:
        """Integrate from 0 to ``t_end``; inputs sampled at mid-step, held over the step."""
        import time  # noqa: PLC0415

        n = int(round(t_end / self.dt))
        t = np.arange(n + 1) * self.dt
        X = np.empty((n + 1, len(x0)))
        U = np.empty((n + 1, len(self.circuit.input_names)))
        X[0] = x0
        start = time.perf_counter()
        x = np.asarray(x0, dtype=float)
        for k in range(n):
            u = u_of_t(t[k] + 0.5 * self.dt)
            U[k] = u
            x = self.step(x, u)
            X[k + 1] = x
        U[n] = u_of_t(t[n])
        wall = time.perf_counter() - start
        return Trajectory(t, X, U, wall, {"method": "ROS2", "dt": self.dt,
                                          "compiled": self.compiled, **self.stats})


def default_atol(circuit: Circuit) -> np.ndarray:
    """Absolute tolerances per state kind: 1 mbar, 0.1 µm, 1 µm/s."""
    tol = []
    for n in circuit.state_names:
        leaf = n.rsplit(".", 1)[-1]
        if leaf.startswith("p") or n.startswith("p_"):
            tol.append(100.0)
        elif leaf.startswith("v") or leaf.endswith("rate"):
            tol.append(1e-6)
        else:
            tol.append(1e-7)
    return np.array(tol)


def simulate_reference(circuit: Circuit, x0, t_end: float,
                       u_of_t: Callable[[float], np.ndarray], t_eval: np.ndarray | None = None,
                       rtol: float = 1e-6, atol: np.ndarray | None = None,
                       max_step: float = 5e-3) -> Trajectory:
    """Reference solve of the same equations: scipy ``solve_ivp`` Radau with the CasADi
    Jacobian, inputs evaluated continuously."""
    import time  # noqa: PLC0415

    from scipy.integrate import solve_ivp  # noqa: PLC0415

    def fun(t, x):
        return circuit.f(x, u_of_t(t))

    def jac(t, x):
        return circuit.jac(x, u_of_t(t))

    start = time.perf_counter()
    sol = solve_ivp(fun, (0.0, t_end), np.asarray(x0, dtype=float), method="Radau", jac=jac,
                    rtol=rtol, atol=default_atol(circuit) if atol is None else atol,
                    t_eval=t_eval, max_step=max_step)
    wall = time.perf_counter() - start
    if not sol.success:
        raise SimulationDiverged(f"Radau reference failed: {sol.message}")
    U = np.array([u_of_t(t) for t in sol.t])
    return Trajectory(sol.t, sol.y.T, U, wall, {"method": "Radau", "nfev": sol.nfev,
                                               "njev": sol.njev, "nlu": sol.nlu})


# ============================================================================================
# input schedules


class Schedule:
    """Piecewise-linear input schedule: ``{input name: [(t, value), ...]}`` over the
    circuit's defaults; ``__call__(t)`` returns the input vector (SI)."""

    def __init__(self, circuit: Circuit, points: Mapping[str, Sequence[tuple[float, float]]],
                 **constants: float):
        self.base = circuit.u(**constants)
        self._tracks = []
        for name, pts in points.items():
            arr = np.asarray(pts, dtype=float)
            self._tracks.append((circuit.input_index(name.replace("__", ".")), arr[:, 0],
                                 arr[:, 1]))

    def __call__(self, t: float) -> np.ndarray:
        u = self.base.copy()
        for i, tt, vv in self._tracks:
            u[i] = np.interp(t, tt, vv)
        return u
