"""Physics of the DPX 100 rigs against the thesis (§3.3, §6.5, Table 3.1) and the brief.

Flow sharing and load independence are measured on the machine's LS line (drained through
a 0.38 mm orifice, see circuit.MACHINE_LS_DRAIN); with the 0.75 mm bench bleed of §6.5.2
the LS signal flow through the dominant section's selector sphere costs it part of its
metering pressure drop (numbers in the module docstring of twin.bench.valve_rigs' report).
"""

from __future__ import annotations

import numpy as np
import pytest

from twin.bench.registry import run_rig
from twin.cli import main
from twin.hydraulics import circuit as ci
from twin.resources import data_path
from twin.units import BAR, LPM, MM, RPM


def steady(c: ci.Circuit, x0, points, t_end: float, **constants) -> dict[str, float]:
    """Run a schedule and return the outputs averaged over its last 0.3 s."""
    tr = ci.FixedStepIntegrator(c, 1e-3).run(x0, t_end, ci.Schedule(c, points, **constants))
    y = c.outputs_along(tr.x, tr.u)
    last = tr.t > t_end - 0.3
    return {k: float(np.mean(v[last])) for k, v in y.items()}


@pytest.fixture(scope="module")
def two_sections():
    spec = ci.CircuitSpec("share", (
        ci.SectionSpec("s1", ci.PortSpec("source", "A1"), ci.PortSpec("tank")),
        ci.SectionSpec("s2", ci.PortSpec("source", "A2"), ci.PortSpec("tank"))),
        supply="pump", ls_bleed_diameter=ci.MACHINE_LS_DRAIN)
    return ci.Circuit(spec)


@pytest.fixture(scope="module")
def one_section():
    spec = ci.CircuitSpec("one", (ci.SectionSpec("s1", ci.PortSpec("source", "A1"),
                                                 ci.PortSpec("tank")),),
                          supply="pump", ls_bleed_diameter=ci.MACHINE_LS_DRAIN)
    return ci.Circuit(spec)


@pytest.mark.parametrize("pilot1_bar", [9.0, 12.0])
def test_flow_sharing_under_saturation(two_sections, pilot1_bar):
    """§3.3.3: pump saturated (1000 r/min, 84 l/min < demand), loads 60 and 150 bar:
    flow ratio = meter-in area ratio within 5 % (brief)."""
    c = two_sections
    full = 1.35 * c.valve.spool_full_stroke_pilot
    y = steady(c, c.x0(), {"s1.pilot": [(0, 0), (1.0, 0), (1.5, pilot1_bar * BAR)],
                           "s2.pilot": [(0, 0), (1.0, 0), (1.5, full)]}, 5.0,
               shaft_speed=1000 * RPM, A1__p=60 * BAR, A2__p=150 * BAR)
    assert y["pump.swash_fraction"] > 0.99  # saturated: full displacement
    assert y["dp_margin"] < 15 * BAR  # the margin has collapsed below the FC setting
    q_ratio = y["s1.q_port_a"] / y["s2.q_port_a"]
    a_ratio = y["s1.a_meter_in"] / y["s2.a_meter_in"]
    assert q_ratio == pytest.approx(a_ratio, rel=0.05)


@pytest.mark.parametrize("pilot_bar", [9.0, 20.0])
def test_flow_independent_of_load_below_saturation(one_section, pilot_bar):
    """§3.3: below saturation (1500 r/min) the port flow depends on the spool only:
    within 5 % over 20-200 bar (brief)."""
    c = one_section
    flows = []
    for load in (20.0, 110.0, 200.0):
        y = steady(c, c.x0(), {"s1.pilot": [(0, 0), (1.0, 0), (1.5, pilot_bar * BAR)]}, 5.0,
                   shaft_speed=1500 * RPM, A1__p=load * BAR)
        assert y["pump.swash_fraction"] < 0.97  # the pump regulates
        flows.append(y["s1.q_port_a"])
    flows = np.array(flows)
    assert flows.min() > 5 * LPM
    assert (flows.max() - flows.min()) / flows.mean() < 0.05


@pytest.fixture(scope="module")
def margin():
    return run_rig("pump-valve-margin", points=4, hold_s=1.0)


def test_pump_valve_margin_while_regulating(margin):
    """§6.5.2 / §7.5: flow-compensator dp 17 +- 2 bar while the pump regulates."""
    s = margin.scalars
    assert s["regulating_points"] >= 2
    assert 15.0 <= s["dp_fc_regulating_min_bar"] <= s["dp_fc_regulating_max_bar"] <= 19.0
    q = margin.series["q_port_a"]
    assert np.all(np.diff(q) >= -0.05 * LPM)  # port flow grows with spool travel
    assert abs(s["energy_closure_rel_error"]) < 0.01


@pytest.mark.xfail(strict=True, reason="stand-by is set by the MVP 60 flow compensator: the "
                   "pump model stands by at 18.5 bar, Table 3.1 says 14 bar; "
                   "tests/hydraulics/test_standby.py shows 14 bar is incompatible with the "
                   "17 bar margin of the pump tests")
def test_standby_pressure_as_data_sheet(margin):
    """Table 3.1: stand-by pressure 14 bar with all spools centred (within 1.5 bar).

    Kept as the issue states it. Table 3.1 is the DPX 100's data sheet: its 14 bar is the
    condition the valve's nominal flow is rated at. This pump set to a 17 bar margin stands
    by at 18.47 bar (1000 r/min), and its swash map puts a floor of 15.0 bar under any
    stand-by at 1500 r/min (test_standby.py)."""
    assert margin.scalars["standby_bar"] == pytest.approx(14.0, abs=1.5)


def test_pressure_peak_closes_the_piston_check():
    """§6.5.1 test 2 / §3.3.4: 250 bar on the work port with the inlet relieved at 200 bar:
    the compensator group seats and holds; no flow from the port back to the inlet."""
    r = run_rig("dpx-single", test="peak")
    s = r.scalars
    assert s["p_bridge_peak_bar"] == pytest.approx(250.0, abs=1.0)
    assert s["p_supply_at_peak_bar"] < 210.0
    assert s["x_comp_at_peak_mm"] < 0.05  # seated (stroke 0-3.85 mm)
    assert s["q_port_at_peak_lpm"] > -0.1  # only the spool leakage (Table 3.1)
    t = r.series.time
    plateau = (t > 4.3) & (t < 4.8)
    assert np.all(r.series["s1_q_meter_in"][plateau] > 0.0)  # inlet -> valve only
    assert s["backflow_at_peak_lpm"] == 0.0
    assert s["q_port_before_peak_lpm"] > 30.0
    assert abs(s["energy_closure_rel_error"]) < 0.01


@pytest.mark.parametrize("p_peak_bar", [230.0, 300.0])
def test_piston_check_backflow_volume_is_set_by_the_sensing_orifice(p_peak_bar):
    """§3.3.4: the volume that flows back from the port while the group seats, in cm3.

    Bound (valve.check_seating_volume): the quasi-static group moves only as fast as its
    opening chamber empties through the sensing orifices (a_o = 0.19 mm2, Table 3.3 el.
    14 + 24) under the same p_B - p_I that drives the reverse flow through the notches
    (Fig. 3.23, up to 85 mm2), so V = (A_c / a_o) * integral a_c dx = 49.1 cm3 from the
    3.83 mm the compensator holds before the peak, whatever the peak's rise rate. That is
    the turbulent upper limit (the notches' Cd falls below the orifice's at small dp): V
    must lie within [0.8, 1.02] of it, and the 230 and 300 bar peaks (650 and 1000 bar/s)
    must give the 250 bar volume within 5 %. A swept-volume-sized backflow (0.59 cm3) is
    not what this group does: it would need the opening chamber to empty unthrottled.
    """
    ref = run_rig("dpx-single", test="peak").scalars["backflow_while_closing_cm3"]
    s = run_rig("dpx-single", test="peak", p_peak_bar=p_peak_bar).scalars
    v, bound = s["backflow_while_closing_cm3"], s["backflow_damped_check_cm3"]
    assert bound == pytest.approx(49.1, abs=0.5)
    assert 0.8 * bound <= v <= 1.02 * bound
    assert v == pytest.approx(ref, rel=0.05)
    assert s["x_comp_at_peak_mm"] < 0.05 and s["backflow_at_peak_lpm"] == 0.0


def test_ls_ball_valve_raises_ls_to_the_intermediate_pressure():
    """§6.5.1 test 3: closing the LS line lifts the LS pressure to the section's
    intermediate pressure; the bleed flow then goes to the port; all returns after."""
    r = run_rig("dpx-single", test="ls")
    s = r.scalars
    t = r.series.time
    closed = (t > 4.3) & (t < 4.5)
    p_int = float(np.mean(r.series["s1_p_int"][closed])) / BAR
    assert s["p_ls_closed_bar"] == pytest.approx(p_int, abs=0.5)
    assert s["q_port_closed_lpm"] > s["q_port_before_lpm"]
    assert s["q_port_after_lpm"] == pytest.approx(s["q_port_before_lpm"], rel=1e-3)
    # "the piston check would return to its home position" (§6.5.1 test 3): with the LS
    # drained the bridge exceeds the LS pressure and the piston bears on the compensator;
    # with the LS at the intermediate pressure (above the bridge) it is home, no force
    assert s["f_piston_before_N"] > 10.0
    assert s["f_piston_closed_N"] == 0.0


@pytest.mark.xfail(strict=True, reason="with the LS line blocked the compensator's opening "
                   "force A (p_I - p_LS) falls to zero and nothing in Table 3.3 closes it: it "
                   "stays at 3.83 mm. The notch flow force (eq. 2.13, 69 deg) would close it "
                   "(3.83 -> 1.19 mm, test_notch_flow_force_would_close_the_compensator) but "
                   "latches the pump at its cut-off on the 0.38 mm machine LS drain; see the "
                   "module docstring of twin.hydraulics.valve")
def test_ls_ball_valve_closes_the_compensator():
    """§6.5.1 test 3: the LS pressure rise "would cause the Pressure Compensator to close to
    adjust its pressure according to the pump pressure": while the ball valve is shut the
    compensator leaves its full stroke toward its seat (below 2.5 mm, where Fig. 3.23's
    area is under 10 % of full)."""
    s = run_rig("dpx-single", test="ls").scalars
    assert s["x_comp_closed_mm"] < 2.5


def test_notch_flow_force_would_close_the_compensator(monkeypatch):
    """What-if of the xfail above: with a steady flow force on the compensator notches
    (eq. 2.13 at the main spool's 69 deg, ``ValveParams.comp_jet_angle``) the blocked LS line
    closes the compensator as §6.5.1 describes (measured over the closed window: 3.83 ->
    1.19 mm, port flow 37.1 -> 3.8 l/min, LS 203 bar). The model leaves that force out only
    for want of the notch geometry (twin.hydraulics.valve docstring)."""
    import dataclasses
    import math

    from twin.bench import valve_rigs
    from twin.hydraulics.valve import load_dpx100

    def with_notch_force(params_file=None, values=None):
        return dataclasses.replace(load_dpx100(params_file, values),
                                   comp_jet_angle=math.radians(69))

    monkeypatch.setattr(valve_rigs, "load_dpx100", with_notch_force)
    valve_rigs._circuit.cache_clear()  # rigs keep their circuits: build this one anew
    try:
        s = run_rig("dpx-single", test="ls").scalars
    finally:
        valve_rigs._circuit.cache_clear()  # and none of the other tests may get it
    assert s["x_comp_closed_mm"] < 1.5
    assert s["q_port_closed_lpm"] < 0.15 * s["q_port_before_lpm"]
    assert s["q_port_after_lpm"] == pytest.approx(s["q_port_before_lpm"], rel=0.05)


@pytest.mark.parametrize("rig, kw", [("dpx-single", {"test": "ramp"}), ("dpx-dual", {})])
def test_rig_energy_balance_closes(rig, kw):
    """Input energy = losses + delivered work + stored energy (from the states) within 1 %."""
    r = run_rig(rig, **kw)
    assert abs(r.scalars["energy_closure_rel_error"]) < 0.01
    assert r.scalars["energy_losses_kJ"] > 0.1 * r.scalars["energy_input_kJ"]


def test_dual_ramp_drives_both_ports():
    r = run_rig("dpx-dual", t_end_s=5.0)
    assert r.scalars["q1_hold_lpm"] > 20 and r.scalars["q2_hold_lpm"] > 20
    # the units are in the names ("swash_hold", "energy_closure" had none)
    assert r.scalars["swash_hold_fraction"] > 0.5  # of the full swash angle: both open
    assert "swash_hold" not in r.scalars and "energy_closure" not in r.scalars
    x1, x2 = r.series["s1_x_spool"], r.series["s2_x_spool"]
    assert x1.max() > 6.0 * MM and x2.min() < -6.0 * MM


BAD = {
    "negative volume": ('intermediate = { value = 9,', 'intermediate = { value = -9,',
                        "chambers.intermediate", "> 0"),
    "non-monotone table": ("y = [0.0, 0.0, 0.517, 1.413", "y = [0.0, 0.0, 0.517, 0.413",
                           "meter_in.area.y", "non-decreasing"),
    "unknown key": ("[chambers]", '[chambers]\nvolumee = { value = 1, unit = "cm3", '
                    'source = "x" }', "chambers.volumee", "known keys"),
    "missing unit": ('bridge = { value = 17, unit = "cm3",', "bridge = { value = 17,",
                     "chambers.bridge.unit", "unit of volume"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_parameter_file_refused_by_the_cli(case, tmp_path, capsys):
    old, new, field, expected = BAD[case]
    text = data_path("dpx100.toml").read_text()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    code = main(["bench", "dpx-single", "--params", str(path)])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert str(path) in err and field in err and expected in err


def test_dual_run_too_short_for_the_hold_figures_is_refused(capsys):
    """--t-end-s 1 ended before the 3.5-4 s hold window: four NaN figures with exit 0."""
    assert main(["bench", "dpx-dual", "--t-end-s", "1", "--json"]) == 2
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1 and "--t-end-s = 1" in lines[0] and "between 4 and 600" in lines[0]
    assert captured.out == ""
