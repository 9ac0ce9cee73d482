"""The thesis duty cycle (§7.5.1, Table 7.10, Fig. 7.34 a-j) run on the coupled twin.

What Fig. 7.34 shows and the text of §7.5.1 states, checked on the run:
- the flow-compensator Δp sits at the pump margin (about 17 bar) while functions move;
- the flow-compensator spool passes 3.90 mm whenever the pump destrokes through it;
- the pressure cut-off opens only near its setting (Table 2.2: 250 bar);
- the LS pressure is the highest actuator load.
Between 2.5 and 7.5 s Table 7.10 opens the arm (100 -> 50 %) and the bucket (100 %)
together; with the DPX 100 meter-in areas (Fig. 3.17) the two sections ask ~120 l/min of a
pump giving 84 l/min at 1000 r/min, so the pump saturates and the margin falls as flow
sharing makes it (§3.3.3). When the bucket reaches its end of stroke with its spool open,
its load rises to the cut-off and the LS with it: the pressure compensator then holds the
pump at 250 bar and the FC's Δp collapses (7.0-7.5 s). The FC regulates the margin only while
the open spools ask no more than the pump can deliver and the cut-off is closed: the margin
test takes those samples; the saturated window is checked for flow sharing, the cut-off on its own.
"""

import numpy as np
import pytest

BAR = 1e5
MARGIN_BAR = 17.0  # thesis §6.4.1 / §7.5.1
SWASH_MAX = np.radians(21.0)


def moving(run, threshold=5e-3):
    return np.max(np.abs(run["speeds"]), axis=1) > threshold


def spool_demand(run) -> np.ndarray:
    """Flow (m³/s) the open spools ask at the 17 bar margin: sum of Cd A_in(x) sqrt(2 dp / rho)
    over the sections (eq. 2.10, meter-in areas of Fig. 3.17)."""
    vp, oil = run.model.circuit.valve, run.model.circuit.oil
    area = vp.meter_in.linear(np.abs(run["x_spool"]))
    return np.sum(vp.cd_max * area, axis=1) * np.sqrt(2.0 * MARGIN_BAR * BAR / oil.rho)


def pump_capacity(run) -> float:
    """Geometric flow (m³/s) of the pump at full displacement (eq. 2.7) and the set speed."""
    return run.model.circuit.supply.model.params.swash.d_max * run.model.engine_speed


def test_margin_17_bar_while_functions_move_and_the_pump_regulates(table_7_10_run):
    """Issue #4: the FC's Δp at the 17 +- 3 bar margin while functions move. Taken where the
    open spools ask no more than the pump can give (within 2 %) and the cut-off is closed, the
    state in which the FC regulates the margin (module docstring). Measured: 4223 samples,
    mean 18.9 bar, median 18.2 bar, 91.3 % within the band; outside it an ~18 Hz swing of
    the pump's regulation (20-24 bar) during the boom's lowering ramp at 1.83-2.29 s, and the
    destroke after the boom's valve closes at 10.0 s (up to 85 bar, then the same swing to
    10.37 s). Of all moving samples below full displacement (the former selection) 76.7 % are
    in the band; of the 1193 outside it 785 are the cut-off and 40 the saturated window."""
    run = table_7_10_run
    dp = (run["p_s"] - run["p_ls"]) / BAR
    cut_off = (run["x_pc"] > 0.1e-3) | (run["p_ls"] > 240 * BAR)
    within_capacity = spool_demand(run) <= 1.02 * pump_capacity(run)
    sel = moving(run) & within_capacity & ~cut_off
    assert sel.sum() > 3000  # more than 3 s of such motion in the 13 s cycle
    assert abs(np.mean(dp[sel]) - MARGIN_BAR) <= 3.0
    assert np.mean(np.abs(dp[sel] - MARGIN_BAR) <= 3.0) > 0.9


def test_the_spools_ask_more_than_the_pump_gives_in_the_saturated_window(table_7_10_run):
    """Table 7.10's arm (100 -> 50 %) and bucket (100 %) from 2.5 s: the meter-in areas ask
    more than the 84 l/min of the pump at 1000 r/min at the margin (measured: 107-121 l/min
    over 3-5.5 s as the arm closes toward 50 %, 127 l/min at the step)."""
    run = table_7_10_run
    t = run["t"]
    win = (t > 3.0) & (t < 5.5)
    capacity = pump_capacity(run)
    assert capacity * 6e4 == pytest.approx(84.0)  # l/min: 84 cm³/r at 1000 r/min
    assert np.all(spool_demand(run)[win] > 1.2 * capacity)


def test_saturated_window_reduces_the_margin_for_every_section(table_7_10_run):
    run = table_7_10_run
    t = run["t"]
    win = (t > 3.0) & (t < 7.0) & (run["swash"] > SWASH_MAX - np.radians(0.5))
    assert win.sum() > 1000, "Table 7.10's arm + bucket at 100 % saturate the 84 l/min pump"
    dp = (run["p_s"] - run["p_ls"]) / BAR
    assert np.median(dp[win]) < MARGIN_BAR - 3.0  # §3.3.3: the margin falls under saturation


def test_flow_compensator_spool_passes_3_9_mm_when_the_pump_destrokes(table_7_10_run):
    run = table_7_10_run
    dswash = np.gradient(run["swash"], run["t"])
    by_fc = (dswash < -np.radians(5.0)) & (run["x_pc"] < 0.5e-3)  # cut-off closed
    assert by_fc.sum() > 100
    assert np.all(run["x_fc"][by_fc] > 3.90e-3)  # §7.5.1: "flow path ... greater than 3.90 mm"


def test_cut_off_opens_only_near_its_setting(table_7_10_run):
    run = table_7_10_run
    open_ = run["x_pc"] > 2.10e-3  # §7.5.1: the PC gives a flow path above 2.10 mm
    assert open_.any(), "the bucket reaches its end of stroke in the cycle: the cut-off acts"
    assert np.min(run["p_s"][open_]) / BAR > 240.0  # setting 250 bar (Table 2.2)


def test_ls_pressure_is_the_highest_actuator_load(table_7_10_run):
    run = table_7_10_run
    xs, pa, pb = run["x_spool"], run["p_a"], run["p_b"]
    load = np.where(xs > 1.6e-3, pa, np.where(xs < -1.6e-3, pb, -np.inf))
    highest = np.max(load, axis=1)
    # a load above the supply (a cylinder on its end stop above the cut-off) is cut off by its
    # piston check (§3.3.4) and rightly no longer signalled: compare where the pump feeds it
    active = np.isfinite(highest) & (highest < run["p_s"] - 5 * BAR)
    p_ls, top = run["p_ls"][active] / BAR, highest[active] / BAR
    assert active.sum() > 3000
    # the LS signal is the highest working load less the drop across the selector sphere that
    # carries the LS drain flow (0.13 % of the load on the 0.38 mm machine drain, 2 % with the
    # 0.75 mm bench bleed of §6.5.2): never lower than the 2 % bound
    # (>= 99 % of the samples: the rest are the ~20 ms the LS line takes to fill when a spool
    # opens, measured 0.4 %)
    assert np.mean(p_ls > 0.97 * top - 5.0) > 0.99
    assert abs(np.median(p_ls - top)) < 3.0


def test_loop_residual_and_energy_balance_over_the_cycle(table_7_10_run):
    fig = table_7_10_run.summary.figures
    assert fig["loop_residual_max_m"] < 1e-6
    assert abs(fig["energy_balance_rel_error"]) < 0.02  # issue #4: closes within 2 %
    assert fig["t_end_s"] > 12.99
