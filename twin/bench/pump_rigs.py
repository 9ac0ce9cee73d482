"""Test rigs of the MVP 60 pump and its flow compensator (thesis §6.3, §6.4, ch. 7).

Each rig assembles the pump components with the bench's own elements (flow source,
relief valves, throttles, on-off valve) into one CasADi model, integrates it with CVODES
(:mod:`twin.bench.integrate`) and returns a :class:`RigResult` with scalars in edge units,
time series, and the energy balance of the run (``energy_residual_pct`` = |input - delivered
- losses - stored| / input, in %).

Bench elements the thesis does not size are stated here (``BENCH``) with a reason.

Rigs: ``fc-steady``, ``fc-step``, ``pump-destroke``, ``pump-frequency``, ``pump-standby``
(see their help).
For ``pump-valve-margin`` (valve engineer) use :func:`pump_with_outlet_node`, which returns
the pump's states, derivatives, outlet-node equation and energy channels to embed in a
circuit rig.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from twin.bench.integrate import OdeModel, Trajectory, integrate
from twin.bench.parameters import SetPairs, rig_pump
from twin.bench.registry import rig
from twin.errors import TwinInputError
from twin.fluid import Oil, load_oil
from twin.hydraulics import components as c
from twin.hydraulics.compensators import FlowCompensator, crack_margin
from twin.hydraulics.pump import (
    MVP60,
    PumpParams,
    regulated_point,
    standby_floor,
)
from twin.results import RigResult, TimeSeries
from twin.units import BAR, DEG, LPM, MM, RPM


@dataclass(frozen=True)
class Bench:
    """Bench elements not sized in the thesis (assumed, SI)."""

    manifold_volume: float = 200e-6  # P line of the FC manifold + bench hose (§6.3, Fig. 6.18)
    ls_line_volume: float = 50e-6  # LS tap hose downstream of the load throttle
    intermediate_exit_d: float = 6e-3  # line I left open to a measuring jar (§6.3.3)
    vl1_setting: float = 5 * BAR  # Table 7.1: relief VL1 downstream of the load throttle
    vl2_setting: float = 300 * BAR  # Table 7.1: relief VL2 on the P line
    relief_gain: float = 1e-9  # m²/Pa: near-ideal reliefs (0.2 bar override at 30 l/min)
    relief_max_area: float = 5e-5  # m²
    experimenter_gain: float = 10.0 # 1/(s mm): how fast the "operator" trims the throttle
    pump_hose_volume: float = 0.5e-3  # pump outlet to the bench load (§6.4.3)
    dcv_diameter: float = 4e-3  # on-off valve (Bosch Rexroth, §6.4.3) port
    dcv_switch_time: float = 20e-3  # §6.4.3: "the response of the valve was ~20 ms"
    ls_hose_volume: float = 20e-6  # LS line between the on-off valve and the FC
    mc10_feed_d: float = 1.5e-3  # MC10T / manifold supply into the control chamber
    mc10_bleed_d: float = 1.0e-3  # §6.4.1: calibrated 1 mm restrictor on the exhaust


BENCH = Bench()


# ---------------------------------------------------------------------------------------
# energy bookkeeping
# ---------------------------------------------------------------------------------------
def energy_balance(traj: Trajectory) -> dict[str, float]:
    """Close ``in = out + loss + stored`` over the run from the ``in_/out_/loss_/store_``
    power channels (J) and the ``E_mech`` output (kinetic + elastic energy, J)."""
    def total(prefix: str) -> float:
        return float(sum(v[-1] - v[0] for k, v in traj.energy.items() if k.startswith(prefix)))

    e_in, e_out, e_loss = total("in_"), total("out_"), total("loss_")
    e_store = total("store_") + float(traj.y["E_mech"][-1] - traj.y["E_mech"][0])
    resid = e_in - e_out - e_loss - e_store
    return {"energy_in_J": e_in, "energy_out_J": e_out, "energy_loss_J": e_loss,
            "energy_stored_J": e_store, "energy_residual_pct": 100.0 * abs(resid) / abs(e_in)}


def _series(traj: Trajectory, channels: dict[str, tuple[np.ndarray, str]]) -> TimeSeries:
    ts = TimeSeries(traj.t)
    for name, (values, unit) in channels.items():
        ts.add(name, values, unit)
    return ts


# ---------------------------------------------------------------------------------------
# flow compensator on its manifold (§6.3, Fig. 6.18 / 7.1)
# ---------------------------------------------------------------------------------------
def _fc_manifold_model(fc: FlowCompensator, oil: Oil, q_in, bench: Bench,
                       x_target: float | None, load_relief=None) -> OdeModel:
    """FC on the bench manifold: flow source -> P; load throttle P -> U (= LS tap);
    U -> tank through VL1 (or a time-varying load relief); I open to atmosphere.

    With ``x_target`` the throttle area is trimmed by an integral "experimenter" until the
    spool sits at ``x_target`` (the steady tests); otherwise it keeps its initial value.
    ``q_in`` and ``load_relief`` may be CasADi functions of time.
    """
    names = ["p_p", "p_u", "x", "v", "p_lsc", "p_i", "log_a"]
    x = ca.SX.sym("x", len(names))
    t = ca.SX.sym("t")
    p_p, p_u, xs, vs, p_lsc, p_i, log_a = (x[i] for i in range(len(names)))
    q_src = q_in(t) if callable(q_in) else q_in
    a_load = ca.exp(log_a)
    q_load = c.orifice_flow(a_load, p_p - p_u, oil)
    u_set = load_relief(t) if load_relief is not None else bench.vl1_setting
    q_vl1 = c.relief_flow(p_u, u_set, bench.relief_gain, oil, max_area=bench.relief_max_area)
    q_vl2 = c.relief_flow(p_p, bench.vl2_setting, bench.relief_gain, oil,
                          max_area=bench.relief_max_area)
    a_exit = c.orifice_area_circle(bench.intermediate_exit_d)
    q_exit = c.orifice_flow(a_exit, p_i, oil)
    r = fc.evaluate(xs, vs, p_p, p_u, p_lsc, p_i, 0.0, oil)
    q_p_net = q_src - q_load - q_vl2 - r["q_p"]
    q_u_net = q_load - q_vl1 - r["q_ls"]
    q_i_net = r["q_i"] - q_exit
    dlog_a = (bench.experimenter_gain * (xs - x_target) / MM if x_target is not None
              else 0.0 * xs)
    ode = ca.vertcat(
        c.chamber_pressure_rate(q_p_net, bench.manifold_volume, 0.0, p_p, oil),
        c.chamber_pressure_rate(q_u_net, bench.ls_line_volume, 0.0, p_u, oil),
        vs, r["a"], r["dp_lsc"],
        c.chamber_pressure_rate(q_i_net, fc.intermediate_volume, 0.0, p_i, oil),
        dlog_a)
    powers = {
        "in_source": p_p * q_src,
        "loss_load": q_load * (p_p - p_u), "loss_vl1": q_vl1 * p_u, "loss_vl2": q_vl2 * p_p,
        "loss_exit": q_exit * p_i, "loss_fc": (r["P_loss_orifices"] + r["P_loss_leakage"]
                                               + r["P_loss_mech"] - r["P_jet_work"]),
        "store_fluid": (c.compression_power(q_p_net, 0.0, p_p)
                        + c.compression_power(q_u_net, 0.0, p_u)
                        + c.compression_power(q_i_net, 0.0, p_i) + r["P_store_compression"]),
    }
    outputs = {"E_mech": fc.mechanical_energy(xs, vs), "q_exit": q_exit, "q_load": q_load,
               "q_src": q_src, "dp": p_p - p_u, "area_meter": r["area_meter"],
               "f_jet": r["f_jet_meter"]}
    scale = np.array([10 * BAR, 10 * BAR, MM, 0.01, 10 * BAR, BAR, 1.0])
    return OdeModel(names, x, t, ode, scale, powers, outputs)


def _fc_initial(fc: FlowCompensator, oil: Oil, q_in: float, x0: float, p_u: float
                ) -> np.ndarray:
    """Quasi-static guess: spring balance for dp, turbulent flow to line I, rest to the
    throttle (at least 5 % of the inlet flow)."""
    dp = fc.static_dp(x0)
    q_i = c.turbulent_orifice_flow(fc.meter_area(x0), p_u + dp, oil, fc.cd_max)
    q_load = max(q_in - q_i, 0.05 * q_in)
    area = q_load / (fc.cd_max * math.sqrt(2 * dp / oil.rho))
    return np.array([p_u + dp, p_u, x0, 0.0, p_u, 0.0, math.log(area)])


#: the FC manifold rigs (§6.3) hold the flow compensator alone: they read its parameters only
FC_MANIFOLD = ("fc.",)
#: the FC manifold rigs set the spring screw R as on the bench of §6.3.2 (20 bar crack)
BENCH_SETTING_R = {"fc.preload_shift": "the bench setting R of §6.3.2, which this rig sets "
                                       "(0 mm); another spring: --params FILE"}


@rig("fc-steady", "flow compensator on the manifold of §6.3 held at a spool position "
     "(Tables 7.2/7.3): pressure drop and intermediate flow",
     params={"q-in-lpm": (float, 10.0, "inlet flow, l/min", (0.1, 100.0)),
             "x-mm": (float, 4.2, "spool position to hold, mm (3.9-4.7)", (0.0, 4.8)),
             "t-end-s": (float, 3.0, "simulated time, s", (0.5, 600.0))},
     fixed=BENCH_SETTING_R, reads=FC_MANIFOLD)
def fc_steady(q_in_lpm: float = 10.0, x_mm: float = 4.2, t_end_s: float = 3.0,
              params_file: str | None = None,
              param_sets: SetPairs = ()) -> RigResult:
    """Steady test of the FC (§6.3.3, Fig. 7.1): the load throttle is trimmed until the
    spool rests at ``x_mm``; returns ``dp_bar`` (P - LS) and ``q_out_lpm`` (line I)."""
    params = rig_pump(params_file, param_sets).replace(fc__preload_shift=0.0)  # bench setting R
    fc, oil, bench = params.fc, load_oil(), BENCH
    q_in = q_in_lpm * LPM
    model = _fc_manifold_model(fc, oil, q_in, bench, x_mm * MM)
    x0 = _fc_initial(fc, oil, q_in, x_mm * MM, bench.vl1_setting)
    grid = np.linspace(0.0, t_end_s, 301)
    traj = integrate(model, x0, grid)
    tail = traj.t > 0.8 * t_end_s
    x_end = traj.x["x"][tail]
    scalars = {
        "dp_bar": float(np.mean(traj.y["dp"][tail])) / BAR,
        "q_out_lpm": float(np.mean(traj.y["q_exit"][tail])) / LPM,
        "x_mm": float(np.mean(x_end)) / MM,
        "x_drift_mm": float(np.ptp(x_end)) / MM,
        "p_p_bar": traj.final("p_p") / BAR,
        "p_ls_bar": traj.final("p_u") / BAR,
        "q_in_lpm": q_in_lpm,
        "load_area_mm2": math.exp(traj.final("log_a")) * 1e6,
        "dp_spring_only_bar": fc.static_dp(x_mm * MM) / BAR,
        "jet_force_N": traj.final("f_jet"),
        **energy_balance(traj),
    }
    series = _series(traj, {"p_p": (traj.x["p_p"], "Pa"), "p_ls": (traj.x["p_u"], "Pa"),
                            "x_fc": (traj.x["x"], "m"), "q_out": (traj.y["q_exit"], "m3/s")})
    return RigResult("fc-steady", scalars, series)


def _smooth_step(t, t0, rise):
    return 0.5 * (1 + ca.tanh((t - t0 - 0.5 * rise) / (0.25 * rise)))


def _check_step_fits(t_step: float, t_hold: float, rise: float, t_end: float) -> None:
    """The figures of fc-step are read before, during and after the load pulse: all three
    must lie in the run (a pulse ending after --t-end-s left an empty array to average)."""
    if not t_step + t_hold + rise < t_end:
        raise TwinInputError(
            f"the load step ends at {t_step + t_hold + rise:g} s (--t-step-s {t_step:g} + "
            f"--t-hold-s {t_hold:g} + --rise-ms {rise * 1e3:g}), after --t-end-s {t_end:g}",
            field="rig fc-step", expected="t-step + t-hold + rise < t-end")


@rig("fc-step", "flow compensator load step of §6.3.4 / Figs. 7.7-7.9: line U from 30 bar "
     "to LOAD and back; spool position and pressures",
     params={"load-bar": (float, 120.0, "load step height, bar (110/120/150 in the thesis)",
                          (0.0, 300.0)),
             "q-in-lpm": (float, 10.0, "bench pump flow, l/min", (0.1, 100.0)),
             "base-bar": (float, 30.0, "load before and after the step, bar", (0.0, 300.0)),
             "t-step-s": (float, 2.0, "start of the step, s", (0.1, 600.0)),
             "t-hold-s": (float, 4.0, "duration of the high load, s", (0.01, 600.0)),
             "rise-ms": (float, 200.0, "rise and fall time of the bench relief, ms",
                         (1.0, 10000.0)),
             "t-end-s": (float, 9.0, "simulated time, s", (0.5, 600.0))},
     fixed=BENCH_SETTING_R, reads=FC_MANIFOLD)
def fc_step(load_bar: float = 120.0, q_in_lpm: float = 10.0, base_bar: float = 30.0,
            t_step_s: float = 2.0, t_hold_s: float = 4.0, rise_ms: float = 200.0,
            t_end_s: float = 9.0, params_file: str | None = None,
            param_sets: SetPairs = ()) -> RigResult:
    """Load pulse on line U (the bench relief downstream of the load throttle, §6.3.4):
    the spool first closes the intermediate edge, then P catches up and the spool
    returns to the critical opening; on the way down it opens wider (Fig. 7.6)."""
    rise = rise_ms * 1e-3
    _check_step_fits(t_step_s, t_hold_s, rise, t_end_s)
    params = rig_pump(params_file, param_sets).replace(fc__preload_shift=0.0)
    fc, oil, bench = params.fc, load_oil(), BENCH
    q_in = q_in_lpm * LPM

    def load(t):
        up = _smooth_step(t, t_step_s, rise)
        down = _smooth_step(t, t_step_s + t_hold_s, rise)
        return (base_bar + (load_bar - base_bar) * (up - down)) * BAR

    x_crit = -fc.meter_underlap + 0.05 * MM
    dp0 = fc.static_dp(x_crit)
    area = q_in / (0.7 * math.sqrt(2 * dp0 / oil.rho))
    model = _fc_manifold_model(fc, oil, q_in, bench, None, load_relief=load)
    x0 = np.array([base_bar * BAR + dp0, base_bar * BAR, x_crit, 0.0, base_bar * BAR, 0.0,
                   math.log(area)])
    grid = np.linspace(0.0, t_end_s, int(t_end_s * 500) + 1)
    traj = integrate(model, x0, grid, max_step=5e-3)
    xs = traj.x["x"]
    i_step = np.searchsorted(grid, t_step_s)
    i_fall = np.searchsorted(grid, t_step_s + t_hold_s)
    before = xs[:i_step]
    during = xs[i_step:i_fall]
    after = xs[i_fall:]
    scalars = {
        "load_bar": load_bar,
        "x_before_mm": float(np.mean(before[len(before) // 2:])) / MM,
        "x_min_mm": float(np.min(during)) / MM,
        "x_max_after_mm": float(np.max(after)) / MM,
        "x_end_mm": float(xs[-1]) / MM,
        "dp_before_bar": float(np.mean(traj.y["dp"][i_step // 2:i_step])) / BAR,
        "p_p_max_bar": float(np.max(traj.x["p_p"])) / BAR,
        **energy_balance(traj),
    }
    series = _series(traj, {"x_fc": (xs, "m"), "p_p": (traj.x["p_p"], "Pa"),
                            "p_u": (traj.x["p_u"], "Pa"), "p_lsc": (traj.x["p_lsc"], "Pa"),
                            "p_i": (traj.x["p_i"], "Pa"), "q_i": (traj.y["q_exit"], "m3/s")})
    return RigResult("fc-step", scalars, series)


# ---------------------------------------------------------------------------------------
# the pump
# ---------------------------------------------------------------------------------------
def pump_power_channels(out: dict) -> dict[str, ca.SX]:
    """The pump's energy channels for a rig's ``powers`` (shaft in, ports out, losses...)."""
    return {"in_shaft": out["P_shaft"], "out_pump_ports": out["P_ports"],
            "loss_pump": out["P_loss_total"], "store_pump_fluid": out["P_store_fluid"],
            "store_pump_swash": out["P_store_swash"]}


def pump_with_outlet_node(pump: MVP60, x_pump: ca.SX, p_s: ca.SX, u_rest: list,
                          q_load, volume: float, oil: Oil):
    """Pump + outlet node for a circuit rig (eq. 2.8): returns (xdot_pump, dp_s, out,
    powers). ``u_rest`` = [p_ls, speed, p_t, q_c_ext]; ``q_load`` the flow leaving the
    node; ``volume`` = hose volume + ``params.outlet_volume``."""
    dx, out = pump.derivatives(x_pump, [p_s, *u_rest])
    q_net = out["q_out"] - q_load
    dp_s = c.chamber_pressure_rate(q_net, volume, 0.0, p_s, oil)
    powers = {**pump_power_channels(out), "store_outlet": c.compression_power(q_net, 0.0, p_s)}
    powers["out_outlet_node"] = p_s * q_load
    powers["out_pump_ports"] = out["P_ports"] - p_s * out["q_out"]  # outlet booked above
    return dx, dp_s, out, powers


#: pump-destroke runs the pump without its regulator (the MC10T drives the control piston):
#: it reads the swash plate, control piston and pump groups, and the FC's discharge
#: coefficient, which the pump's leakage orifice uses (PumpParams.cd_max)
DESTROKE_READS = ("pump.", "swash.", "control.", "fc.cd_max")


@rig("pump-destroke", "control-piston pressure that starts to destroke the MVP 60 from "
     "full displacement (MC10T ramp test, §6.4.1, Table 7.6, eqs. 2.15/2.16)",
     params={"speed-rpm": (float, 1000.0, "shaft speed, r/min", (100.0, 3000.0)),
             "p-s-bar": (float, 135.0, "system pressure held by the bench, bar", (1.0, 300.0)),
             "ramp-bar-s": (float, 40.0, "ramp of the supply pressure to the control "
                                         "chamber, bar/s", (0.1, 1000.0)),
             "threshold-deg": (float, 0.25, "swash drop that marks the start, deg",
                               (0.01, 10.0))},
     reads=DESTROKE_READS)
def pump_destroke(speed_rpm: float = 1000.0, p_s_bar: float = 135.0, ramp_bar_s: float = 40.0,
                  threshold_deg: float = 0.25, params_file: str | None = None,
                  param_sets: SetPairs = ()) -> RigResult:
    """Second/third test configuration of §6.4.1: both compensators replaced by a manifold,
    the control chamber supplied through a 1.5 mm feed from a ramped pressure and bled to
    tank by the 1 mm restrictor; the outlet held at ``p_s`` by the bench relief. The
    result is ``p_act_bar``: the peak control pressure reached before the swash has left
    21 deg by ``threshold_deg`` (the value read at the moment the plate starts to move)."""
    params, oil, bench = rig_pump(params_file, param_sets), load_oil(), BENCH
    pump = MVP60(params, oil, regulator="none")
    sw = params.swash
    p_s = p_s_bar * BAR
    speed = speed_rpm * RPM
    b_guess = float(sw.breakaway_pressure(p_s, speed))
    a_feed = c.orifice_area_circle(bench.mc10_feed_d)
    a_bleed = c.orifice_area_circle(bench.mc10_bleed_d)
    split = a_feed ** 2 / (a_feed ** 2 + a_bleed ** 2)  # turbulent divider p_c / p_src
    ramp = ramp_bar_s * BAR
    # start the ramp 8 bar (of control pressure) below the expected breakaway: saves time
    p_src0 = max(b_guess - 8 * BAR, 0.0) / split
    t_end = (b_guess + 8 * BAR) / split / ramp - p_src0 / ramp + 0.3

    x = ca.SX.sym("x", pump.nx)
    t = ca.SX.sym("t")
    p_src = p_src0 + ramp * ca.fmax(t - 0.1, 0.0)
    p_c = x[pump.index("p_c")]
    q_feed = c.orifice_flow(a_feed, p_src - p_c, oil)
    q_bleed = c.orifice_flow(a_bleed, p_c, oil)
    dx, out = pump.derivatives(x, [p_s, p_s, speed, 0.0, q_feed - q_bleed])
    powers = {**pump_power_channels(out), "in_control_supply": p_src * q_feed,
              "loss_feed": q_feed * (p_src - p_c), "loss_bleed": q_bleed * p_c}
    # the external port of the pump (control chamber) is fed by the rig: not an output
    powers["out_pump_ports"] = out["P_ports"] + p_c * (q_feed - q_bleed)
    outputs = {"E_mech": pump.mechanical_energy(x), "q_out": out["q_out"],
               "p_src": p_src, "torque": out["torque"]}
    scale = np.array(pump.state_scale)
    model = OdeModel(list(pump.state_names), x, t, dx, scale, powers, outputs)
    x0 = pump.x0()
    x0[pump.index("p_c")] = p_src0 * split
    grid = np.linspace(0.0, t_end, int(t_end * 1000) + 1)
    traj = integrate(model, x0, grid, max_step=2e-3)
    alpha = traj.x["alpha"]
    pc = traj.x["p_c"]
    # the plate leaving the stop expands the control chamber and pc dips: the breakaway
    # value is the peak control pressure before the plate has dropped by the threshold
    left = np.nonzero(alpha < sw.alpha_max - threshold_deg * DEG)[0]
    if left.size == 0:
        p_act = float("nan")
        t_act = float("nan")
    else:
        i = int(np.argmax(pc[: int(left[0]) + 1]))
        p_act = float(pc[i])
        t_act = float(traj.t[i])
    scalars = {
        "p_act_bar": p_act / BAR,
        "t_act_s": t_act,
        "speed_rpm": speed_rpm,
        "p_s_bar": p_s_bar,
        "p_breakaway_map_bar": b_guess / BAR,
        "alpha_end_deg": float(alpha[-1]) / DEG,
        **energy_balance(traj),
    }
    series = _series(traj, {"p_c": (pc, "Pa"), "alpha": (alpha, "rad"),
                            "p_src": (traj.y["p_src"], "Pa")})
    return RigResult("pump-destroke", scalars, series)


def _switching(t, freq: float, switch_time: float):
    """On-off valve position (1: LS port to the pump outlet, 0: to tank), a square wave
    at ``freq`` whose edges take ``switch_time`` (10-90 %)."""
    k = 2.2 / (2 * math.pi * freq * switch_time)
    return 0.5 * (1 + ca.tanh(k * ca.sin(2 * math.pi * freq * t)))


def _edge_delays(t, cmd, y, freq, rising: bool, n_last: int = 2) -> float:
    """Mean time from a command edge (crossing 0.5) to the response crossing the middle
    of its swing in the same direction, over the last ``n_last`` periods."""
    period = 1.0 / freq
    t0 = t[-1] - n_last * period
    sel = t >= t0 - 0.5 * period
    tt, cc, yy = t[sel], cmd[sel], y[sel]
    mid = 0.5 * (np.max(yy) + np.min(yy))
    c_s = np.sign(cc - 0.5)
    y_s = np.sign(yy - mid)
    want = 1 if rising else -1
    ce = np.nonzero(np.diff(c_s) == 2 * want)[0]
    ye = np.nonzero(np.diff(y_s) == 2 * want)[0]
    delays = []
    for i in ce:
        tc = np.interp(0.5, [cc[i], cc[i + 1]] if cc[i] < cc[i + 1] else [cc[i + 1], cc[i]],
                       [tt[i], tt[i + 1]] if cc[i] < cc[i + 1] else [tt[i + 1], tt[i]])
        later = ye[tt[ye] >= tc]
        if later.size == 0:
            continue
        j = int(later[0])
        lo, hi = (j, j + 1) if yy[j] < yy[j + 1] else (j + 1, j)
        ty = np.interp(mid, [yy[lo], yy[hi]], [tt[lo], tt[hi]])
        if ty - tc < period and tc >= t0:
            delays.append(ty - tc)
    return float(np.mean(delays)) if delays else float("nan")


@rig("pump-frequency", "frequency test of §6.4.3: LS port switched between outlet and tank "
     "by a ~20 ms on-off valve at FREQ; swash response (amplitude ratio, delay, phase)",
     params={"mode": (str, "destroke", "destroke (LS to tank) or stroke (LS to outlet)"),
             "freq-hz": (float, 1.0, "switching frequency, Hz (0.5-5 in the thesis)",
                         (0.05, 20.0)),
             "speed-rpm": (float, 1000.0, "shaft speed, r/min (assumed, not stated)",
                           (100.0, 3000.0)),
             "load-bar": (float, 100.0, "bench relief on the outlet, bar (assumed)",
                          (5.0, 300.0)),
             "periods": (int, 4, "switching periods simulated", (2, 200))},
     reads=("pump",))
def pump_frequency(mode: str = "destroke", freq_hz: float = 1.0, speed_rpm: float = 1000.0,
                   load_bar: float = 100.0, periods: int = 4,
                   params_file: str | None = None,
                   param_sets: SetPairs = ()) -> RigResult:
    """The frequency rig of §6.4.3 with the full pump (FC + PC): ``amplitude_ratio`` =
    swash swing / 21 deg over the last period; ``delay_ms`` from the command edge of
    ``mode`` to the swash crossing the middle of its swing; ``phase_deg = -360 F delay``."""
    if mode not in ("destroke", "stroke"):
        raise TwinInputError(f"unknown mode {mode!r}", field="--mode",
                             expected="destroke or stroke")
    params, oil, bench = rig_pump(params_file, param_sets), load_oil(), BENCH
    pump = MVP60(params, oil)
    speed = speed_rpm * RPM
    a_dcv = c.orifice_area_circle(bench.dcv_diameter)
    nxp = pump.nx
    x = ca.SX.sym("x", nxp + 2)
    t = ca.SX.sym("t")
    xp, p_s, p_l = x[:nxp], x[nxp], x[nxp + 1]
    s = _switching(t, freq_hz, bench.dcv_switch_time)
    q_pa = c.orifice_flow(s * a_dcv, p_s - p_l, oil)
    q_at = c.orifice_flow((1 - s) * a_dcv, p_l, oil)
    q_relief = c.relief_flow(p_s, load_bar * BAR, bench.relief_gain, oil,
                             max_area=bench.relief_max_area)
    vol = bench.pump_hose_volume + params.outlet_volume
    dxp, dp_s, out, powers = pump_with_outlet_node(
        pump, xp, p_s, [p_l, speed, 0.0, 0.0], q_relief + q_pa, vol, oil)
    q_l_net = q_pa - q_at - out["q_ls"]
    dp_l = c.chamber_pressure_rate(q_l_net, bench.ls_hose_volume, 0.0, p_l, oil)
    # the LS port is fed by the rig: its power is not delivered to the outside
    powers["out_pump_ports"] = powers["out_pump_ports"] + p_l * out["q_ls"]
    powers["out_outlet_node"] = p_s * q_relief
    powers.update({"loss_dcv": q_pa * (p_s - p_l) + q_at * p_l,
                   "store_ls_line": c.compression_power(q_l_net, 0.0, p_l)})
    outputs = {"E_mech": pump.mechanical_energy(xp), "cmd": s, "q_out": out["q_out"],
               "torque": out["torque"]}
    scale = np.r_[pump.state_scale, 10 * BAR, 10 * BAR]
    names = [*pump.state_names, "p_s", "p_ls"]
    model = OdeModel(names, x, t, ca.vertcat(dxp, dp_s, dp_l), scale, powers, outputs)
    x0 = np.r_[pump.x0(), 20 * BAR, 0.0]
    t_end = periods / freq_hz
    grid = np.linspace(0.0, t_end, int(t_end * 2000) + 1)
    traj = integrate(model, x0, grid, max_step=min(2e-3, 0.02 / freq_hz))
    alpha = traj.x["alpha"]
    cmd = traj.y["cmd"]
    period = 1.0 / freq_hz
    last = traj.t >= t_end - period
    swing = float(np.ptp(alpha[last]))
    delay = _edge_delays(traj.t, cmd, alpha, freq_hz, rising=(mode == "stroke"))
    notes = [f"mode {mode}"]
    if not math.isfinite(delay):
        notes.append("delay_ms and phase_deg not measured: in the last two periods the swash "
                     "did not cross the middle of its swing within a period of a command "
                     "edge (not yet a periodic swing: more --periods may help)")
    scalars = {
        "amplitude_ratio": swing / params.swash.alpha_max,
        "delay_ms": delay * 1e3 if math.isfinite(delay) else None,
        "phase_deg": -360.0 * freq_hz * delay if math.isfinite(delay) else None,
        "alpha_max_deg": float(np.max(alpha[last])) / DEG,
        "alpha_min_deg": float(np.min(alpha[last])) / DEG,
        "p_s_max_bar": float(np.max(traj.x["p_s"][last])) / BAR,
        "p_s_min_bar": float(np.min(traj.x["p_s"][last])) / BAR,
        "freq_hz": freq_hz,
        **energy_balance(traj),
    }
    series = _series(traj, {"alpha": (alpha, "rad"), "cmd": (cmd, "1"),
                            "p_s": (traj.x["p_s"], "Pa"), "p_ls": (traj.x["p_ls"], "Pa"),
                            "p_c": (traj.x["p_c"], "Pa"), "x_fc": (traj.x["x_fc"], "m"),
                            "q_out": (traj.y["q_out"], "m3/s")})
    return RigResult("pump-frequency", scalars, series, notes=notes)


# ---------------------------------------------------------------------------------------
# stand-by: outlet dead-headed, LS port vented (all spools centred)
# ---------------------------------------------------------------------------------------
def standby_run(params: PumpParams, oil: Oil, speed: float, t_end: float,
                bench: Bench = BENCH) -> Trajectory:
    """The full pump (FC + PC) from rest at full stroke, p_s = 0, its outlet closed by the
    bench (hose + internal volume, relief VL2 only), the LS port at tank pressure: the
    pump strokes down to the angle that feeds its own leakage and FC flow."""
    pump = MVP60(params, oil)
    nxp = pump.nx
    x = ca.SX.sym("x", nxp + 1)
    t = ca.SX.sym("t")
    xp, p_s = x[:nxp], x[nxp]
    q_relief = c.relief_flow(p_s, bench.vl2_setting, bench.relief_gain, oil,
                             max_area=bench.relief_max_area)
    vol = bench.pump_hose_volume + params.outlet_volume
    dxp, dp_s, out, powers = pump_with_outlet_node(pump, xp, p_s, [0.0, speed, 0.0, 0.0],
                                                   q_relief, vol, oil)
    outputs = {"E_mech": pump.mechanical_energy(xp), "q_out": out["q_out"],
               "dp_fc": out["dp_fc"]}
    model = OdeModel([*pump.state_names, "p_s"], x, t, ca.vertcat(dxp, dp_s),
                     np.r_[pump.state_scale, 10 * BAR], powers, outputs)
    grid = np.linspace(0.0, t_end, int(t_end * 1000) + 1)
    return integrate(model, np.r_[pump.x0(), 0.0], grid, max_step=2e-3)


@rig("pump-standby", "stand-by of the MVP 60 with the outlet dead-headed and the LS port "
     "vented (all spools centred): pressure, swash angle, and the bounds from the model's "
     "own equations (the swash-map floor, the FC crack margin, the margin at load)",
     params={"speed-rpm": (float, 1000.0, "shaft speed, r/min", (100.0, 3000.0)),
             "t-end-s": (float, 8.0, "simulated time, s (the last second is averaged)",
                         (2.0, 600.0)),
             "p-ls-bar": (float, 100.0, "LS pressure of the regulating point compared, bar",
                          (0.0, 230.0))},
     reads=("pump",))
def pump_standby(speed_rpm: float = 1000.0, t_end_s: float = 8.0, p_ls_bar: float = 100.0,
                 params_file: str | None = None,
                 param_sets: SetPairs = ()) -> RigResult:
    """``standby_bar``: mean outlet pressure over the last second of the run (``_ptp`` its
    swing); ``standby_static_bar``: the same from :func:`regulated_point` (rates zero);
    ``floor_bar``: :func:`standby_floor`, below which no FC setting can go;
    ``margin_at_load_bar``: P - LS while regulating at ``p_ls_bar``."""
    params, oil = rig_pump(params_file, param_sets), load_oil()
    speed = speed_rpm * RPM
    traj = standby_run(params, oil, speed, t_end_s)
    last = traj.t >= t_end_s - 1.0
    p_s = traj.x["p_s"][last]
    still = regulated_point(params, oil, speed)
    loaded = regulated_point(params, oil, speed, p_ls_bar * BAR)
    scalars = {
        "standby_bar": float(np.mean(p_s)) / BAR,
        "standby_ptp_bar": float(np.ptp(p_s)) / BAR,
        "standby_min_bar": float(np.min(p_s)) / BAR,
        "swash_deg": float(np.mean(traj.x["alpha"][last])) / DEG,
        "p_c_bar": float(np.mean(traj.x["p_c"][last])) / BAR,
        "x_fc_mm": float(np.mean(traj.x["x_fc"][last])) / MM,
        "standby_static_bar": still.p_s / BAR,
        "swash_static_deg": still.alpha / DEG,
        "x_fc_static_mm": still.x_fc / MM,
        "floor_bar": standby_floor(params.swash, speed) / BAR,
        "crack_margin_bar": crack_margin(params.fc) / BAR,
        "margin_at_load_bar": loaded.dp_fc / BAR,
        "speed_rpm": speed_rpm,
        **energy_balance(traj),
    }
    series = _series(traj, {"p_s": (traj.x["p_s"], "Pa"), "p_c": (traj.x["p_c"], "Pa"),
                            "alpha": (traj.x["alpha"], "rad"), "x_fc": (traj.x["x_fc"], "m")})
    return RigResult("pump-standby", scalars, series)
