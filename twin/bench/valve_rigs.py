"""Test rigs of the Walvoil DPX 100 (thesis §6.5, §7.3) as reproducible experiments.

* ``dpx-single`` (§6.5.1, Fig. 6.35, the AMESim set-up of Fig. 7.30): one section fed by
  the bench flow (ideal flow source) with the bench relief setting the inlet pressure; work
  ports on the bench's loading circuit (ideal pressure sources). Three tests: ``ramp``
  (spool ramp to the port and back, then to the other port), ``peak`` (at full spool a
  250 bar peak on the work port, which must close the piston check), ``ls`` (at full spool
  the ball valve on the LS line closes and reopens).
* ``dpx-dual`` (§6.5.3, Fig. 6.39): MVP 60 with two sections and LS feedback through the
  0.75 mm bleed; port A of the first and port B of the second section opened together.
* ``pump-valve-margin`` (§6.5.2, Fig. 6.37): MVP 60 with one section; the steady pressure
  difference across the pump's flow compensator and the port flow versus spool position,
  and the stand-by pressure with the spool centred.

The spool is driven through its pilot pressure; "full stroke" is a pilot pressure 35 %
above the one that balances the centring spring at 6.6 mm (the bench's solenoid current
ramp to 1.2 A drove the spool to its stop, §6.5.1).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from twin.bench.parameters import SetPairs, rig_pump, rig_values
from twin.bench.registry import rig
from twin.errors import TwinInputError
from twin.hydraulics.circuit import (
    Circuit,
    CircuitSpec,
    FixedStepIntegrator,
    PortSpec,
    PumpSupply,
    Schedule,
    SectionSpec,
    Trajectory,
    energy_balance,
    simulate_reference,
)
from twin.hydraulics.valve import check_seating_volume, load_dpx100
from twin.results import RigResult, TimeSeries
from twin.units import BAR, LPM, MM, RPM

SETTLE_S = 1.0  # rest at the start of every rig (pump to stand-by)


@lru_cache(maxsize=16)
def _circuit(spec: CircuitSpec, params_file: str | None, param_sets: SetPairs = ()
             ) -> Circuit:
    """The rig's circuit: the valve of ``params_file`` (None: bundled) and, on a pump supply,
    the bundled pump, each with the values of ``param_sets`` (``--set``)."""
    values = rig_values(param_sets)
    supply = PumpSupply(rig_pump(None, param_sets)) if spec.supply == "pump" and values.pump \
        else None
    return Circuit(spec, valve=load_dpx100(params_file, values.valve), supply=supply)


#: the rigs with a --ls-bleed-mm flag set the LS drain from it
LS_BLEED_FLAG = {"ls_line.bleed_diameter": "--ls-bleed-mm"}


def _full_pilot(circuit: Circuit) -> float:
    return 1.35 * circuit.valve.spool_full_stroke_pilot


def _spec(name: str, supply: str, ports: list[tuple[str, str]],
          ls_bleed_mm: float | None = None) -> CircuitSpec:
    sections = tuple(SectionSpec(f"s{i + 1}", PortSpec.parse(a), PortSpec.parse(b))
                     for i, (a, b) in enumerate(ports))
    bleed = None if ls_bleed_mm is None else ls_bleed_mm * MM
    return CircuitSpec(name, sections, (), supply, bleed)


def _run(circuit: Circuit, schedule: Schedule, t_end: float, dt: float) -> Trajectory:
    integ = FixedStepIntegrator(circuit, dt)
    return integ.run(circuit.x0(), t_end, schedule)


def _series(circuit: Circuit, traj: Trajectory, names: dict[str, str]) -> TimeSeries:
    y = circuit.outputs_along(traj.x, traj.u)
    ts = TimeSeries(traj.t)
    for key, unit in names.items():
        ts.add(key.replace(".", "_"), y[key], unit)
    return ts


def _energy_scalars(circuit: Circuit, traj: Trajectory) -> dict[str, float]:
    eb = energy_balance(circuit, traj)
    out = {"energy_input_kJ": eb["input"] / 1e3, "energy_losses_kJ": eb["losses"] / 1e3,
           "energy_outputs_kJ": eb["outputs"] / 1e3, "energy_closure_rel_error": eb["closure"]}
    by_kind: dict[str, float] = {}
    for key, val in eb.items():
        if key.startswith("loss."):
            kind = key.split(".")[-1] if not key.startswith("loss.pump.") else key[5:]
            by_kind[kind] = by_kind.get(kind, 0.0) + val
    out.update({f"loss_{k.replace('.', '_')}_kJ": v / 1e3 for k, v in sorted(by_kind.items())})
    return out


# ============================================================================================
# dpx-single


@rig("dpx-single", "one DPX 100 section on the bench of §6.5.1 (flow source + relief): "
     "--test ramp | peak (250 bar on the port closes the piston check) | ls (LS ball valve)",
     params={"test": (str, "ramp", "ramp, peak or ls"),
             "port": (str, "A", "work port driven first: A or B"),
             "q-in-lpm": (float, 40.0, "bench flow into the valve inlet, l/min", (0.1, 150.0)),
             "p-load-bar": (float, 100.0, "pressure of the loaded work port, bar", (0.0, 300.0)),
             "p-relief-bar": (float, 200.0, "bench relief on the inlet, bar", (5.0, 320.0)),
             "p-peak-bar": (float, 250.0, "pressure peak on the work port (test peak), bar",
                            (0.0, 320.0)),
             "dt-ms": (float, 1.0, "fixed integration step, ms", (0.01, 5.0))},
     reads=("valve",))
def dpx_single(test: str = "ramp", port: str = "A", q_in_lpm: float = 40.0,
               p_load_bar: float = 100.0, p_relief_bar: float = 200.0,
               p_peak_bar: float = 250.0, dt_ms: float = 1.0,
               params_file: str | None = None, param_sets: SetPairs = ()) -> RigResult:
    if test not in ("ramp", "peak", "ls"):
        raise TwinInputError(f"unknown test {test!r}", field="--test",
                             expected="ramp, peak or ls")
    port = port.upper()
    if port not in ("A", "B"):
        raise TwinInputError(f"unknown port {port!r}", field="--port", expected="A or B")
    c = _circuit(_spec("dpx-single", "flow", [("source:A", "source:B")]), params_file,
                 param_sets)
    sign = 1.0 if port == "A" else -1.0
    other = "B" if port == "A" else "A"
    full = sign * _full_pilot(c)
    load = p_load_bar * BAR
    t0 = SETTLE_S
    pts: dict[str, list[tuple[float, float]]] = {}
    if test == "ramp":
        # to the port and back (t0+0 .. t0+5), then to the other port and back
        pts["s1.pilot"] = [(0, 0), (t0, 0), (t0 + 2, full), (t0 + 3, full), (t0 + 5, 0),
                           (t0 + 7, -full), (t0 + 8, -full), (t0 + 10, 0)]
        pts[f"{port}.p"] = [(0, load), (t0 + 5.2, load), (t0 + 5.4, 0.0)]
        pts[f"{other}.p"] = [(0, 0.0), (t0 + 5.2, 0.0), (t0 + 5.4, load)]
        t_end = t0 + 11.0
    else:
        pts["s1.pilot"] = [(0, 0), (t0, 0), (t0 + 2, full), (t0 + 6, full), (t0 + 8, 0)]
        pts[f"{port}.p"] = [(0, load)]
        t_end = t0 + 9.0
        if test == "peak":
            pts[f"{port}.p"] = [(0, load), (t0 + 3.0, load), (t0 + 3.2, p_peak_bar * BAR),
                                (t0 + 3.8, p_peak_bar * BAR), (t0 + 4.0, load)]
        else:
            pts["ls_drain_open"] = [(0, 1.0), (t0 + 3.0, 1.0), (t0 + 3.02, 0.0),
                                    (t0 + 3.5, 0.0), (t0 + 3.52, 1.0)]
    sched = Schedule(c, pts, q_supply=q_in_lpm * LPM, p_supply_relief=p_relief_bar * BAR)
    traj = _run(c, sched, t_end, dt_ms * 1e-3)
    ts = _series(c, traj, {
        "s1.x_spool": "m", "s1.x_comp": "m", "p_supply": "Pa", "s1.p_int": "Pa",
        "s1.p_bridge": "Pa", "p_ls": "Pa", "s1.p_a": "Pa", "s1.p_b": "Pa",
        "s1.q_port_a": "m3/s", "s1.q_port_b": "m3/s", "s1.q_meter_in": "m3/s",
        "s1.f_piston": "N"})
    y = {k: ts[k] for k in ts}
    t = traj.t
    q_port = y[f"s1_q_port_{port.lower()}"]
    scalars = {"q_port_max_lpm": float(np.max(q_port)) / LPM,
               "p_supply_max_bar": float(np.max(y["p_supply"])) / BAR}
    if test == "ramp":
        q_other = y[f"s1_q_port_{other.lower()}"]
        scalars["q_other_port_max_lpm"] = float(np.max(q_other)) / LPM
    elif test == "peak":
        plateau = (t > t0 + 3.3) & (t < t0 + 3.8)
        window = (t > t0 + 2.9) & (t < t0 + 4.5)
        back = np.clip(-y["s1_q_meter_in"][window], 0.0, None)
        scalars.update({
            "p_bridge_peak_bar": float(np.max(y["s1_p_bridge"][window])) / BAR,
            "p_supply_at_peak_bar": float(np.mean(y["p_supply"][plateau])) / BAR,
            "x_comp_at_peak_mm": float(np.max(y["s1_x_comp"][plateau])) / MM,
            # while the group travels to its seat (its opening chamber empties through the
            # 0.5 + 1 mm orifices) oil flows back from the bridge to the inlet; once seated,
            # none. valve.check_seating_volume is the same volume from the orifice laws
            "backflow_while_closing_cm3": float(np.trapezoid(back, t[window])) * 1e6,
            "backflow_damped_check_cm3": check_seating_volume(
                c.valve, float(np.mean(y["s1_x_comp"][(t > t0 + 2.5) & (t < t0 + 3.0)])))
            * 1e6,
            "backflow_at_peak_lpm": float(np.mean(np.clip(-y["s1_q_meter_in"][plateau], 0.0,
                                                          None))) / LPM,
            "q_port_at_peak_lpm": float(np.mean(q_port[plateau])) / LPM,
            "q_port_before_peak_lpm": float(np.mean(q_port[(t > t0 + 2.5) & (t < t0 + 3.0)]))
            / LPM,
        })
    else:
        closed = (t > t0 + 3.3) & (t < t0 + 3.5)
        scalars.update({
            "p_ls_closed_bar": float(np.mean(y["p_ls"][closed])) / BAR,
            "x_comp_closed_mm": float(np.mean(y["s1_x_comp"][closed])) / MM,
            "f_piston_before_N": float(np.mean(y["s1_f_piston"][(t > t0 + 2.5)
                                                                 & (t < t0 + 3.0)])),
            "f_piston_closed_N": float(np.mean(y["s1_f_piston"][closed])),
            "q_port_closed_lpm": float(np.mean(q_port[closed])) / LPM,
            "q_port_before_lpm": float(np.mean(q_port[(t > t0 + 2.5) & (t < t0 + 3.0)])) / LPM,
            "q_port_after_lpm": float(np.mean(q_port[(t > t0 + 5.0) & (t < t0 + 6.0)])) / LPM,
        })
    scalars.update(_energy_scalars(c, traj))
    return RigResult("dpx-single", scalars, ts,
                     notes=[f"test {test}, port {port}; splits {traj.info['splits']}"])


# ============================================================================================
# dpx-dual


def dual_schedule(c: Circuit, speed_rpm: float, p_load1_bar: float, p_load2_bar: float,
                  peak: bool = False, p_peak_bar: float = 250.0) -> Schedule:
    """§6.5.3: port A of section 1 and port B of section 2 opened together (1-3 s ramp,
    hold to 6 s, close by 8 s after the 1 s settle), optional 250 bar peak on s1 A."""
    t0 = SETTLE_S
    full = _full_pilot(c)
    pts = {"s1.pilot": [(0, 0), (t0, 0), (t0 + 2, full), (t0 + 5, full), (t0 + 7, 0)],
           "s2.pilot": [(0, 0), (t0, 0), (t0 + 2, -full), (t0 + 5, -full), (t0 + 7, 0)]}
    if peak:
        pts["A1.p"] = [(0, p_load1_bar * BAR), (t0 + 3.0, p_load1_bar * BAR),
                       (t0 + 3.2, p_peak_bar * BAR), (t0 + 3.8, p_peak_bar * BAR),
                       (t0 + 4.0, p_load1_bar * BAR)]
    return Schedule(c, pts, shaft_speed=speed_rpm * RPM, A1__p=p_load1_bar * BAR,
                    B2__p=p_load2_bar * BAR)


#: window of the dpx-dual hold figures after the settle (s): both spools at full stroke
DUAL_HOLD_S = (2.5, 3.0)


def dual_circuit(ls_bleed_mm: float | None = None, params_file: str | None = None,
                 param_sets: SetPairs = ()) -> Circuit:
    return _circuit(_spec("dpx-dual", "pump", [("source:A1", "tank"), ("tank", "source:B2")],
                          ls_bleed_mm), params_file, param_sets)


@rig("dpx-dual", "MVP 60 + two DPX 100 sections with LS feedback (§6.5.3): A of section 1 "
     "and B of section 2 opened together; --reference also solves with Radau",
     params={"speed-rpm": (float, 1000.0, "pump shaft speed, r/min", (100.0, 3000.0)),
             "p-load1-bar": (float, 100.0, "load on port A of section 1, bar", (0.0, 300.0)),
             "p-load2-bar": (float, 50.0, "load on port B of section 2, bar", (0.0, 300.0)),
             "peak": (bool, False, "250 bar peak on port A of section 1 at full spool"),
             "ls-bleed-mm": (float, 0.75, "LS line bleed to tank (§6.5.2), mm", (0.05, 3.0)),
             # the hold figures average the run from 3.5 to 4 s: a shorter run has none
             "t-end-s": (float, 10.0, "run length, s", (SETTLE_S + DUAL_HOLD_S[1], 600.0)),
             "dt-ms": (float, 1.0, "fixed integration step, ms", (0.01, 5.0)),
             "reference": (bool, False, "also solve with scipy Radau; report the difference")},
     fixed=LS_BLEED_FLAG)
def dpx_dual(speed_rpm: float = 1000.0, p_load1_bar: float = 100.0, p_load2_bar: float = 50.0,
             peak: bool = False, ls_bleed_mm: float = 0.75, t_end_s: float = 10.0,
             dt_ms: float = 1.0, reference: bool = False,
             params_file: str | None = None, param_sets: SetPairs = ()) -> RigResult:
    c = dual_circuit(ls_bleed_mm, params_file, param_sets)
    sched = dual_schedule(c, speed_rpm, p_load1_bar, p_load2_bar, peak)
    traj = _run(c, sched, t_end_s, dt_ms * 1e-3)
    ts = _series(c, traj, {
        "s1.x_spool": "m", "s2.x_spool": "m", "s1.x_comp": "m", "s2.x_comp": "m",
        "p_supply": "Pa", "p_ls": "Pa", "s1.p_bridge": "Pa", "s2.p_bridge": "Pa",
        "s1.q_port_a": "m3/s", "s2.q_port_b": "m3/s", "pump.swash_fraction": "1",
        "pump.dp_fc": "Pa"})
    t = traj.t
    hold = (t > SETTLE_S + DUAL_HOLD_S[0]) & (t < SETTLE_S + DUAL_HOLD_S[1])
    scalars = {
        "q1_hold_lpm": float(np.mean(ts["s1_q_port_a"][hold])) / LPM,
        "q2_hold_lpm": float(np.mean(ts["s2_q_port_b"][hold])) / LPM,
        "p_supply_hold_bar": float(np.mean(ts["p_supply"][hold])) / BAR,
        "swash_hold_fraction": float(np.mean(ts["pump_swash_fraction"][hold])),
        "wall_s": traj.wall_s,
        "realtime_factor": t_end_s / traj.wall_s,
    }
    scalars.update(_energy_scalars(c, traj))
    notes = [f"ROS2 {dt_ms:g} ms, compiled={traj.info['compiled']}, "
             f"splits={traj.info['splits']}"]
    if reference:
        ref = simulate_reference(c, c.x0(), t_end_s, sched, t_eval=t)
        idx = list(c.pressure_states)
        scalars["reference_wall_s"] = ref.wall_s
        scalars["max_dp_vs_reference_bar"] = float(np.max(np.abs(ref.x[:, idx]
                                                                 - traj.x[:, idx]))) / BAR
        scalars["speedup_vs_reference"] = ref.wall_s / traj.wall_s
    return RigResult("dpx-dual", scalars, ts, notes=notes)


# ============================================================================================
# pump-valve-margin


@rig("pump-valve-margin", "MVP 60 + one DPX 100 section (§6.5.2): steady dp across the "
     "pump's flow compensator and port flow versus spool position; stand-by pressure",
     params={"speed-rpm": (float, 1000.0, "pump shaft speed, r/min", (100.0, 3000.0)),
             "p-load-bar": (float, 100.0, "load on port A, bar", (0.0, 300.0)),
             "points": (int, 8, "number of spool positions", (1, 100)),
             "hold-s": (float, 1.5, "time at each position, s", (0.2, 60.0)),
             "ls-bleed-mm": (float, 0.75, "LS line bleed to tank (§6.5.2), mm", (0.05, 3.0)),
             "dt-ms": (float, 1.0, "fixed integration step, ms", (0.01, 5.0))},
     fixed=LS_BLEED_FLAG)
def pump_valve_margin(speed_rpm: float = 1000.0, p_load_bar: float = 100.0, points: int = 8,
                      hold_s: float = 1.5, ls_bleed_mm: float = 0.75, dt_ms: float = 1.0,
                      params_file: str | None = None,
                      param_sets: SetPairs = ()) -> RigResult:
    c = _circuit(_spec("pump-valve-margin", "pump", [("source:A", "tank")], ls_bleed_mm),
                 params_file, param_sets)
    full = _full_pilot(c)
    t0 = SETTLE_S + hold_s  # stand-by measured with the spool centred
    levels = np.linspace(full / points, full, points)
    track = [(0.0, 0.0), (t0, 0.0)]
    ends = []
    for i, lev in enumerate(levels):
        start = t0 + i * hold_s
        track += [(start + 0.1, lev), (start + hold_s, lev)]
        ends.append(start + hold_s)
    sched = Schedule(c, {"s1.pilot": track}, shaft_speed=speed_rpm * RPM,
                     A__p=p_load_bar * BAR)
    traj = _run(c, sched, ends[-1] + dt_ms * 1e-3, dt_ms * 1e-3)
    y = c.outputs_along(traj.x, traj.u)
    t = traj.t

    def at(name: str, when: float) -> float:
        sel = (t > when - 0.2) & (t <= when)
        return float(np.mean(y[name][sel]))

    table = TimeSeries(np.array(ends))
    cols = {"x_spool": ("s1.x_spool", "m"), "q_port_a": ("s1.q_port_a", "m3/s"),
            "dp_fc": ("pump.dp_fc", "Pa"), "dp_valve": ("dp_margin", "Pa"),
            "p_supply": ("p_supply", "Pa"), "swash_fraction": ("pump.swash_fraction", "1")}
    for key, (name, unit) in cols.items():
        table.add(key, [at(name, e) for e in ends], unit)
    swash = table["swash_fraction"]
    q = table["q_port_a"]
    regulating = (swash < 0.98) & (q > 1.0 * LPM)
    dp_reg = table["dp_fc"][regulating]
    scalars = {
        "standby_bar": at("p_supply", t0) / BAR,
        "standby_dp_fc_bar": at("pump.dp_fc", t0) / BAR,
        "dp_fc_regulating_mean_bar": float(np.mean(dp_reg)) / BAR if dp_reg.size else math.nan,
        "dp_fc_regulating_min_bar": float(np.min(dp_reg)) / BAR if dp_reg.size else math.nan,
        "dp_fc_regulating_max_bar": float(np.max(dp_reg)) / BAR if dp_reg.size else math.nan,
        "regulating_points": int(np.sum(regulating)),
        "q_port_max_lpm": float(np.max(q)) / LPM,
    }
    scalars.update(_energy_scalars(c, traj))
    notes = [f"x_spool_mm={np.round(table['x_spool'] / MM, 3).tolist()}",
             f"q_port_lpm={np.round(q / LPM, 2).tolist()}",
             f"dp_fc_bar={np.round(table['dp_fc'] / BAR, 2).tolist()}"]
    return RigResult("pump-valve-margin", scalars, table, notes=notes)
