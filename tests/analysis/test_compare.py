"""Alignment and error figures (exact code tests, hand computations written next to them)."""

import math

import numpy as np
import pytest

from twin.analysis.compare import (
    Gate,
    Trace,
    active_span,
    compare,
    estimate_lag,
    resample,
    traces_from_series,
)
from twin.errors import TwinInputError
from twin.results import TimeSeries

BAR = 1e5
DT = 0.01  # measured sample interval, s


def smooth_signal(t, seed=3):
    """A smooth, non-periodic pressure-like signal (Pa): filtered noise, fixed seed."""
    rng = np.random.default_rng(seed)
    knots = np.arange(-1.0, t.max() + 2.0, 0.25)
    return 100 * BAR + 40 * BAR * np.interp(t, knots, rng.standard_normal(knots.size))


def series(t, **channels):
    ts = TimeSeries(np.asarray(t, float))
    for name, values in channels.items():
        ts.add(name, values, "Pa")
    return traces_from_series(ts)


def test_series_with_itself_has_zero_errors():
    t = np.arange(0, 20, DT)
    y = smooth_signal(t)
    result = compare(series(t, p_pump=y), series(t, p_pump=y))
    figs = result.channels["p_pump"]
    assert result.offset_s == 0.0
    assert (figs.rmse, figs.max_error, figs.bias, figs.nrmse) == (0.0, 0.0, 0.0, 0.0)
    assert figs.r2 == 1.0 and figs.lag_s == 0.0
    assert figs.n == t.size


@pytest.mark.parametrize("shift", [0.08, -0.08, 0.0833])
def test_shifted_copy_lag_found_within_one_sample(shift):
    t = np.arange(0, 20, DT)
    y = smooth_signal(t)
    result = compare(series(t, p_pump=y), series(t + shift, p_pump=y))
    assert abs(result.offset_s - shift) < DT  # the brief: within one sample
    # measured: |error| < 1e-5 s, i.e. the parabolic refinement gets well below a sample
    assert abs(result.offset_s - shift) < 0.1 * DT
    assert result.offset_estimated
    assert result.channels["p_pump"].rmse < 0.01 * BAR  # aligned: left-over error tiny


def test_residual_lag_per_channel_after_the_common_offset():
    """Clock offset 80 ms on both channels, and the twin's swash 50 ms later still."""
    t = np.arange(0, 20, DT)
    p, s = smooth_signal(t, seed=3), smooth_signal(t, seed=4)
    measured = series(t, p_pump=p, p_ls=s)
    twin = {**series(t + 0.08, p_pump=p), **series(t + 0.13, p_ls=s)}
    result = compare(measured, twin)
    lag_p, lag_s = result.channels["p_pump"].lag_s, result.channels["p_ls"].lag_s
    assert abs((lag_s - lag_p) - 0.05) < 0.1 * DT
    assert abs(result.offset_s + lag_p - 0.08) < 0.1 * DT  # offset + own lag = 80 ms


def test_shifted_copy_at_a_higher_rate():
    """Twin logged at 1 kHz, measured at 100 Hz, twin 80 ms late."""
    t_meas = np.arange(0, 20, DT)
    t_twin = np.arange(0, 20.1, 0.001)
    y = smooth_signal
    result = compare(series(t_meas, p_pump=y(t_meas)), series(t_twin, p_pump=y(t_twin - 0.08)))
    assert abs(result.offset_s - 0.08) < DT
    assert result.dt_s == pytest.approx(DT)


def test_no_alignment_reports_the_lag_per_channel():
    t = np.arange(0, 20, DT)
    y = smooth_signal(t)
    result = compare(series(t, p_pump=y), series(t + 0.08, p_pump=y), offset_s=0.0)
    assert not result.offset_estimated and result.offset_s == 0.0
    assert abs(result.channels["p_pump"].lag_s - 0.08) < DT


def test_scaled_copy_figures_by_hand():
    """measured y = 100 + 50 sin(2 pi t / 2 s) bar, 10 s at 10 ms (5 whole periods,
    1000 samples, the peaks 150 and 50 bar sampled exactly); twin = 1.05 y.

    error e = 0.05 y:
      mean(y^2) = 100^2 + 50^2 / 2 = 11250 bar^2
      RMSE = 0.05 * sqrt(11250) = 5.303301 bar
      range of measured = 150 - 50 = 100 bar  ->  NRMSE = 5.303301 %
      max |e| = 0.05 * 150 = 7.5 bar;  bias = 0.05 * mean(y) = 5 bar
      R^2 = 1 - sum(e^2) / sum((y - 100)^2) = 1 - 0.0025 * 11250 / 1250 = 0.9775
    """
    t = np.arange(1000) * DT
    y = (100 + 50 * np.sin(2 * np.pi * t / 2.0)) * BAR
    result = compare(series(t, p_pump=y), series(t, p_pump=1.05 * y), offset_s=0.0)
    figs = result.channels["p_pump"]
    assert figs.n == 1000
    assert figs.rmse / BAR == pytest.approx(0.05 * math.sqrt(11250), rel=1e-9)
    assert figs.measured_range / BAR == pytest.approx(100.0, rel=1e-12)
    assert figs.nrmse == pytest.approx(0.05 * math.sqrt(11250) / 100, rel=1e-9)
    assert figs.max_error / BAR == pytest.approx(7.5, rel=1e-9)
    assert figs.bias / BAR == pytest.approx(5.0, rel=1e-9)
    assert figs.r2 == pytest.approx(0.9775, rel=1e-9)
    out = figs.to_json()
    assert out["rmse_bar"] == pytest.approx(5.303301, rel=1e-6)
    assert out["nrmse_pct"] == pytest.approx(5.303301, rel=1e-6)
    assert out["max_error_bar"] == pytest.approx(7.5)
    # the estimated offset of a scaled copy is zero (search bounded below the 2 s period)
    auto = compare(series(t, p_pump=y), series(t, p_pump=1.05 * y), max_lag_s=0.5)
    assert abs(auto.offset_s) < 1e-9


def test_offset_at_the_search_bound_is_not_applied():
    t = np.arange(0, 20, DT)
    y = smooth_signal(t)
    result = compare(series(t, p_pump=y), series(t + 1.5, p_pump=y), max_lag_s=0.5)
    assert result.offset_s == 0.0
    assert any("edge of the" in n for n in result.notes)
    wide = compare(series(t, p_pump=y), series(t + 1.5, p_pump=y), max_lag_s=2.0)
    assert abs(wide.offset_s - 1.5) < DT


def test_gaps_are_not_bridged():
    """Measured has no samples in 3..5 s; the twin differs only there: figures stay 0."""
    t = np.arange(0, 10, DT)
    y = smooth_signal(t)
    keep = (t < 3.0) | (t > 5.0)
    twin_y = y + np.where((t > 3.05) & (t < 4.95), 50 * BAR, 0.0)
    measured = {"p_pump": Trace(t[keep], y[keep], "Pa", None, 5 * DT)}
    result = compare(measured, series(t, p_pump=twin_y), offset_s=0.0)
    figs = result.channels["p_pump"]
    assert figs.max_error == pytest.approx(0.0, abs=1e-6)
    assert figs.n == keep.sum()  # only grid points between close samples count


def test_resample_masks_invalid_and_far_apart_samples():
    trace = Trace(np.array([0.0, 1, 2, 3, 10, 11]), np.array([0.0, 1, np.nan, 3, 10, 11]),
                  "Pa", None, max_interval=2.5)
    values, mask = resample(trace, np.array([0.5, 2.0, 5.0, 10.5, 12.0]))
    assert values[:2].tolist() == [0.5, 2.0]  # the NaN sample is stepped over (1 -> 3)
    assert mask.tolist() == [True, True, False, True, False]


def test_clipped_samples_left_out(tmp_path):
    from twin.analysis.compare import traces_from_field
    from twin.io.field import read_field_log

    t = np.arange(0, 2, DT)
    true = 200 + 100 * np.sin(2 * np.pi * t / 2)  # bar; peaks at 300 bar
    logged = np.minimum(true, 250.0)  # the sensor clips at 250 bar
    path = tmp_path / "m.csv"
    path.write_text("time_s,p_pump_bar\n" + "".join(f"{a:.2f},{b:.6f}\n" for a, b in
                                                       zip(t, logged, strict=True)))
    log = read_field_log(path)
    assert log.report.of("clipped", "p_pump")[0].count == (true >= 250).sum()
    result = compare(traces_from_field(log), series(t, p_pump=true * BAR), offset_s=0.0)
    assert result.channels["p_pump"].max_error < 1.0  # Pa: the CSV's 1e-6 bar rounding
    assert result.channels["p_pump"].n == t.size - (true >= 250).sum()  # the unclipped ones


def test_cycle_figures_by_hand():
    """p_ls: 20 bar, ramp 1-2 s to 200 bar, hold, ramp down over 1 s; twin holds 0.5 s longer.

    threshold = 20 + 0.25 * 180 = 65 bar: up crossing at 1.25 s, down at 6.75 s (measured)
    and 7.25 s (twin): active spans 5.5 s and 6.0 s. p_pump = p_ls + 20 bar, q = 60 l/min:
    energy = q * integral(p dt) = 1e-3 m3/s * (40 bar * 10 s + 180 bar * 5 s) = 130 kJ,
    twin + 1e-3 * 180 bar * 0.5 s = 139 kJ.
    """
    t = np.arange(1000) * DT

    def trapezoid(t_down):
        return np.interp(t, [0, 1, 2, t_down, t_down + 1, 10], [20, 20, 200, 200, 20, 20]) * BAR

    q = np.full(t.size, 1e-3)
    meas, twin = TimeSeries(t), TimeSeries(t)
    for ts, p_ls in ((meas, trapezoid(6.0)), (twin, trapezoid(6.5))):
        ts.add("p_ls", p_ls, "Pa")
        ts.add("p_pump", p_ls + 20 * BAR, "Pa")
        ts.add("q_pump", q, "m3/s")
    result = compare(traces_from_series(meas), traces_from_series(twin), offset_s=0.0)
    cycle = dict(f.to_json() for f in result.cycle)
    assert "cycle_time_s" not in cycle  # it was the active span, not a cycle time
    assert cycle["active_span_p_ls_s"]["measured"] == pytest.approx(5.5, abs=1e-9)
    assert cycle["active_span_p_ls_s"]["twin"] == pytest.approx(6.0, abs=1e-9)
    assert cycle["active_span_p_ls_s"]["error"] == pytest.approx(0.5, abs=1e-9)
    assert cycle["peak_p_pump_bar"]["measured"] == pytest.approx(220.0)
    assert cycle["peak_p_pump_bar"]["error"] == pytest.approx(0.0)
    assert cycle["energy_pump_kJ"]["measured"] == pytest.approx(130.0, rel=1e-9)
    assert cycle["energy_pump_kJ"]["twin"] == pytest.approx(139.0, rel=1e-9)
    assert result.channels["q_pump"].to_json()["unit"] == "l/min"


def test_active_span_edges():
    g = np.arange(5.0)
    assert math.isnan(active_span(g, np.zeros(5), np.ones(5, bool), 1.0))
    assert active_span(g, np.array([2.0, 2, 0, 0, 0]), np.ones(5, bool), 1.0) == 1.5


def test_estimate_lag_none_for_flat_channels():
    t = np.arange(0, 10, DT)
    flat = series(t, p_pump=np.full(t.size, 1e6))
    assert estimate_lag(flat, flat, DT) is None
    result = compare(flat, flat)
    assert result.offset_s == 0.0 and "offset not estimated" in result.notes[0]
    assert math.isnan(result.channels["p_pump"].nrmse)  # no range to normalise by
    assert result.channels["p_pump"].to_json()["nrmse_pct"] is None


def test_user_errors():
    t = np.arange(0, 10, DT)
    y = smooth_signal(t)
    with pytest.raises(TwinInputError, match="no channel in common"):
        compare(series(t, p_pump=y), series(t, p_ls=y))
    with pytest.raises(TwinInputError, match="do not overlap"):
        compare(series(t, p_pump=y), series(t + 20, p_pump=y), offset_s=0.0)
    other = TimeSeries(t)
    other.add("p_pump", y, "rad")
    with pytest.raises(TwinInputError, match="units differ"):
        compare(series(t, p_pump=y), traces_from_series(other))
    result = compare(series(t, p_pump=y), series(t, p_pump=y, swash=y),
                     channels=["p_pump", "swash"])
    assert result.skipped == {"swash": "not in the measured log"}
    with pytest.raises(TwinInputError) as err:  # in neither: was skipped as the above
        compare(series(t, p_pump=y), series(t, p_pump=y), channels=["p_pump", "p_pmp"],
                labels=("m.csv", "run.mcap"))
    assert str(err.value) == ("--channels: no channel 'p_pmp' in m.csv nor in run.mcap "
                              "(expected a channel of both logs: p_pump)")


def test_gates():
    t = np.arange(1000) * DT
    y = (100 + 50 * np.sin(2 * np.pi * t / 2.0)) * BAR
    result = compare(series(t, p_pump=y), series(t, p_pump=1.05 * y), offset_s=0.0)
    assert Gate.parse("p_pump=6").check(result) == (True, pytest.approx(5.3033, rel=1e-4))
    assert Gate.parse("p_pump=5").check(result)[0] is False
    assert Gate.parse("p_pump.max_error_bar=7.4").check(result)[0] is False
    assert Gate.parse("cycle.peak_p_pump_bar=7.6").check(result)[0] is True  # error 7.5 bar
    for bad in ("p_pump", "p_pump=x", "=3", "p_pump.r2=0.9"):
        with pytest.raises(TwinInputError):
            Gate.parse(bad)
    with pytest.raises(TwinInputError, match="no compared channel"):
        Gate.parse("swash=1").check(result)
    with pytest.raises(TwinInputError, match="no figure"):
        Gate.parse("p_pump.rmse_psi=1").check(result)


def test_a_gate_on_the_former_cycle_time_lists_the_cycle_figures():
    """Audit: ``cycle_time_s`` was the span of high LS (here pump) pressure, not a cycle time
    (0.25 s on the 15 s sample log); a script gating it learns the figure's new name."""
    t = np.arange(1000) * DT
    y = (100 + 50 * np.sin(2 * np.pi * t / 2.0)) * BAR
    result = compare(series(t, p_pump=y), series(t, p_pump=1.05 * y), offset_s=0.0)
    with pytest.raises(TwinInputError) as err:
        Gate.parse("cycle.cycle_time_s=0.5").check(result)
    assert str(err.value) == ("--fail-above: no figure 'cycle_time_s' for cycle (expected one "
                              "of active_span_p_pump_s, peak_p_pump_bar)")
