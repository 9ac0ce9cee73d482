"""Stand-by pressure of the MVP 60 (issue #3): what the model's own equations allow.

At stand-by every spool is centred, the LS line is vented (p_LS ~ 0) and the outlet is
closed, so the flow compensator sees dp = p_s. The plate must be held a fraction of a
degree off zero (it still feeds the leakage orifice 13 and the FC's own flow to the
case), which takes p_c = H(p_s, n) (eq. 2.16 on the Table 7.6 map) in the control piston,
fed from p_s only through the FC metering edge 8 and drained through edge 9.

Two bounds follow, both from the model's equations (``regulated_point``,
``standby_floor``), not from any table tested here:

* the swash-map floor: p_c <= p_s, so p_s >= the root of H(p_s) = p_s (13.35 bar at
  1000 r/min, 15.0 bar at 1500 r/min and above);
* the flow compensator: p_s >= its crack margin (17 bar, §6.4.1) plus the travel that
  makes p_i / p_s = H / p_s. H(p)/p falls with p (0.82 at stand-by, ~0.3 at 100 bar of
  LS), so the spool opens further at stand-by than at load: stand-by > margin at load.

The 14 bar of Table 3.1 is the DPX 100 data sheet's rating condition (its nominal flow
"with compensator set at stand-by pressure of 14 bar"), not a property of this pump set
to 17 bar. The tests below show that 14 bar is out of reach at 1500 r/min for any FC
setting and at 1000 r/min needs an FC setting whose margin at load is below 15 bar,
outside the 17 +- 2 bar of the pump tests.
"""

from __future__ import annotations

import pytest
from scipy.optimize import brentq

from twin.bench.pump_rigs import pump_standby, standby_run
from twin.bench.registry import run_rig
from twin.fluid import load_oil
from twin.hydraulics.compensators import crack_margin
from twin.hydraulics.pump import load_pump, regulated_point, standby_floor
from twin.units import BAR, DEG, MM, RPM

OIL = load_oil()
PARAMS = load_pump()
DATA_SHEET_BAR = 14.0  # Table 3.1 (DPX 100 data sheet)
MARGIN_TARGET_BAR = (15.0, 19.0)  # 17 +- 2 bar while regulating (§6.4.1, §7.5.1)


def standby_bar(params, rpm: float) -> float:
    return regulated_point(params, OIL, rpm * RPM).p_s / BAR


def margin_at_load_bar(params, rpm: float, p_ls_bar: float = 100.0) -> float:
    return regulated_point(params, OIL, rpm * RPM, p_ls_bar * BAR).dp_fc / BAR


@pytest.fixture(scope="module", params=[1000.0, 1500.0])
def settled(request):
    return pump_standby(speed_rpm=request.param)


def test_dynamic_standby_settles_on_the_static_equilibrium(settled):
    """The full pump, dead-headed from rest at 21 deg with the LS vented, ends where the
    equations with every rate zero put it: same p_s, spool travel and swash angle."""
    s = settled.scalars
    assert s["standby_bar"] == pytest.approx(s["standby_static_bar"], abs=0.02)
    assert s["x_fc_mm"] == pytest.approx(s["x_fc_static_mm"], abs=0.002)
    assert s["swash_deg"] == pytest.approx(s["swash_static_deg"], rel=0.02)
    assert s["standby_ptp_bar"] < 0.5  # settled (a decaying 25 Hz swing is left)
    assert s["swash_deg"] < 0.5  # "near zero displacement": it feeds ~1.1 l/min only
    assert s["energy_residual_pct"] < 0.01


def test_standby_sits_above_both_bounds(settled):
    s = settled.scalars
    assert s["floor_bar"] < s["crack_margin_bar"] < s["standby_bar"]
    assert s["standby_bar"] > s["margin_at_load_bar"]


def test_standby_at_2000_rpm_hunts_but_stays_above_the_crack_margin():
    """At 2000 r/min (the map is held at its 1500 r/min column) the doubled flow gain of
    the dead-headed pump sustains a ~25 Hz limit cycle around the static point; even its
    troughs stay above the FC crack margin."""
    s = pump_standby(speed_rpm=2000.0).scalars
    assert s["standby_ptp_bar"] > 1.0  # it does hunt (measured 2.27 bar peak to peak)
    assert s["standby_bar"] == pytest.approx(s["standby_static_bar"], abs=0.2)
    assert s["standby_min_bar"] > s["crack_margin_bar"]


def test_circuit_standby_is_the_pump_equilibrium():
    """The 18.5 bar of ``pump-valve-margin`` (strict xfail against Table 3.1) is this
    equilibrium: the circuit's stand-by equals the static stand-by of the pump alone."""
    circuit = run_rig("pump-valve-margin", points=1, hold_s=1.0)
    assert circuit.scalars["standby_bar"] == pytest.approx(standby_bar(PARAMS, 1000.0),
                                                           abs=0.05)


@pytest.fixture(scope="module")
def base_run():
    return standby_run(PARAMS, OIL, 1000 * RPM, 8.0)


@pytest.mark.parametrize("key, value, settles", [
    ("pump__leak_diameter", 1.4 * MM, True),  # assumed 0.7 mm
    ("pump__leak_diameter", 0.35 * MM, False),
    ("control__piston_diameter", 24 * MM, True),  # assumed 18 mm
    ("control__piston_diameter", 14 * MM, False),
    ("control__lever_arm", 70 * MM, True),  # assumed 55 mm
    ("control__lever_arm", 40 * MM, False),
])
def test_assumed_leak_and_control_piston_move_the_angle_not_the_pressure(
        base_run, key, value, settles):
    """The balance p_c = H(p_s, n) is written in pressures and is neutral in the angle
    (§7.2): the leak orifice and the control piston set the stand-by angle and the loop
    gain, not the equilibrium pressure. A smaller leak (less damping: dq/dp of orifice 13)
    or a smaller swept volume A_cp r per degree (more loop gain) turns the settling into
    a 25 Hz hunt around the same point (2-7.5 bar peak to peak), whose mean is higher,
    never lower, and whose troughs stay above the 14 bar of the data sheet."""
    static = standby_bar(PARAMS, 1000.0)
    base_alpha = base_run.x["alpha"][base_run.t >= 7.0].mean()
    traj = standby_run(PARAMS.replace(**{key: value}), OIL, 1000 * RPM, 8.0)
    last = traj.t >= 7.0
    p_s = traj.x["p_s"][last] / BAR
    if settles:
        assert p_s.max() - p_s.min() < 0.05
        assert p_s.mean() == pytest.approx(static, abs=0.01)
    else:
        assert p_s.max() - p_s.min() > 1.0
        assert p_s.mean() > static - 0.02
        assert p_s.min() > DATA_SHEET_BAR
    if key == "pump__leak_diameter":  # the angle feeds the leak: it does move
        ratio = traj.x["alpha"][last].mean() / base_alpha
        assert ratio > 2.0 if value > PARAMS.source["pump.leak_diameter"] else ratio < 0.5


@pytest.mark.parametrize("rpm", [500.0, 1000.0, 1500.0])
@pytest.mark.parametrize("shift_mm", [-0.3, -0.2, -0.114, 0.0])
def test_standby_is_never_below_the_margin_at_load(rpm, shift_mm):
    """Whatever the FC setting (adjusting screw R), stand-by >= margin at load >= crack:
    the stand-by needs p_i / p_s = H(p_s)/p_s ~ 0.8, the loaded pump ~0.3 (eq. 2.16)."""
    p = PARAMS.replace(fc__preload_shift=shift_mm * MM)
    sb = standby_bar(p, rpm)
    assert sb > margin_at_load_bar(p, rpm) > crack_margin(p.fc) / BAR
    assert sb > standby_floor(p.swash, rpm * RPM) / BAR


def test_data_sheet_standby_is_incompatible_with_the_17_bar_margin():
    """14 bar stand-by (Table 3.1) against the pump's own equations:

    * 1500 r/min: the swash-map floor is above 14 bar, so no FC setting reaches it;
    * 1000 r/min: the FC setting that gives 14 bar stand-by gives a margin at load below
      the 15 bar lower end of the 17 +- 2 bar target and a crack margin of ~12 bar,
      against the 17 bar set on the pump (§6.4.1).
    """
    assert standby_floor(PARAMS.swash, 1500 * RPM) / BAR > DATA_SHEET_BAR
    assert standby_floor(PARAMS.swash, 1000 * RPM) / BAR < DATA_SHEET_BAR

    def excess(shift: float) -> float:
        return standby_bar(PARAMS.replace(fc__preload_shift=shift), 1000.0) - DATA_SHEET_BAR

    shift = brentq(excess, -0.4 * MM, 0.0, xtol=1e-9)
    p14 = PARAMS.replace(fc__preload_shift=shift)
    assert margin_at_load_bar(p14, 1000.0) < MARGIN_TARGET_BAR[0]
    assert crack_margin(p14.fc) / BAR < 13.0
    # and the pump as set (17 bar crack) stands by inside 17-19 bar at every speed
    for rpm in (500.0, 1000.0, 1500.0, 2000.0):
        assert 17.0 < standby_bar(PARAMS, rpm) < 19.0


def test_standby_on_the_floor_when_the_fc_is_set_too_low():
    """With the FC backed off 0.6 mm (crack 7.2 bar) the spool passes its drain edge,
    p_c = p_s, and the stand-by is the swash-map floor itself, not lower; the dynamic
    pump settles there too."""
    p = PARAMS.replace(fc__preload_shift=-0.6 * MM)
    pt = regulated_point(p, OIL, 1000 * RPM)
    assert pt.on_floor
    assert pt.p_s == pytest.approx(standby_floor(p.swash, 1000 * RPM))
    assert pt.p_c == pytest.approx(pt.p_s)
    assert p.fc.drain_underlap < pt.x_fc < p.fc.stroke
    traj = standby_run(p, OIL, 1000 * RPM, 8.0)
    last = traj.t >= 7.0
    assert traj.x["p_s"][last].mean() == pytest.approx(pt.p_s, abs=0.02 * BAR)
    assert traj.x["x_fc"][last].mean() == pytest.approx(pt.x_fc, abs=0.002 * MM)
    assert 0.0 < pt.alpha < 1.0 * DEG
