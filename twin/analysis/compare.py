"""Measured against twin: time alignment, resampling and error figures per channel.

Procedure (``compare``):

1. **Offset.** The clocks of a logger and of a run need not agree. The offset is the lag
   that maximises the cross-correlation of measured and twin, summed over the compared
   channels (each channel's curve is a correlation coefficient per lag: means removed,
   divided by the standard deviations and by the number of overlapping samples), searched
   within ``±max_lag_s`` (and at most a quarter of the overlap), refined below one sample
   by a parabola through the peak and its two neighbours (then rounded to whole
   nanoseconds, the resolution of log times). A peak on the edge of the
   window is no maximum: the offset is then not applied and a note says so.
   Sign: a positive lag means the twin is *late* (twin(t) ~ measured(t - lag)).
2. **Grid.** Both are resampled linearly onto one uniform grid (step: the measured
   median interval unless given) over the time both cover, after shifting the twin by
   the offset. A grid point counts only when, on both sides, it lies between two valid
   samples no further apart than the trace's ``max_interval`` (so gaps, NaN runs and
   clipped runs of the measurement are left out, not bridged).
3. **Figures** per channel, over the counted grid points, e = twin - measured:
   RMSE = sqrt(mean(e²)); NRMSE = RMSE / (max - min of the *measured* channel over the
   counted points); maximum error = max |e|; bias = mean(e);
   R² = 1 - Σe² / Σ(measured - mean(measured))²; lag = residual lag of that channel after
   the common offset (same estimator).
4. **Cycle figures**, where the channels allow: the active span ``active_span_p_ls`` (from
   the first rise to the last fall of the load-sensing pressure - the pump pressure if
   there is none: ``active_span_p_pump`` - through 25 % of the measured range above its
   minimum, crossings interpolated linearly; the same absolute threshold on both sides),
   the peak of every pressure channel, and the hydraulic energy delivered by the pump,
   ∫ p_pump·q_pump dt. The active span is no cycle time: a pressure peak (a cut-off, an end
   stop) makes 25 % of the range a high threshold (0.25 s on the 15 s sample log); it was
   called ``cycle_time`` until that was found.

Everything is SI inside; ``to_json`` gives edge units with the unit in every key.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import fft as sp_fft

from twin import units
from twin.errors import TwinInputError
from twin.results import edge_name

#: Fraction of the measured range above its minimum that marks an active machine.
CYCLE_THRESHOLD_FRACTION = 0.25
#: Default bound of the offset search (s).
MAX_LAG_S = 2.0
#: Channels whose activity defines the cycle, in order of preference.
ACTIVITY_CHANNELS = ("p_ls", "p_pump")
#: Most grid points a comparison resamples onto (a 1 h log at 1 kHz is 3.6 million): about
#: 30 bytes per point and channel are held at once; --dt 1e-9 asked for 112 GiB.
MAX_GRID_POINTS = 5_000_000
NRMSE_NORMALISATION = "range (max - min) of the measured channel over the compared points"
LAG_SIGN = "positive: the twin is late (twin(t) ~ measured(t - lag))"


@dataclass(frozen=True)
class Trace:
    """One channel: sample times (s), SI values, SI unit, and which samples count.

    ``max_interval`` (s): values are not interpolated between valid samples further apart.
    """

    t: np.ndarray
    y: np.ndarray
    unit: str
    valid: np.ndarray | None = None
    max_interval: float = math.inf

    def ok(self) -> np.ndarray:
        finite = np.isfinite(self.y) & np.isfinite(self.t)
        return finite if self.valid is None else finite & self.valid

    def shifted(self, dt: float) -> Trace:
        """The same trace with its times moved by ``dt`` (s)."""
        return Trace(self.t + dt, self.y, self.unit, self.valid, self.max_interval)


def traces_from_series(series: Any, max_interval: float | None = None) -> dict[str, Trace]:
    """Traces of every channel of a :class:`twin.results.TimeSeries`.

    ``max_interval`` defaults to 5 median sample intervals.
    """
    t = np.asarray(series.time, dtype=float)
    if max_interval is None:
        max_interval = 5.0 * float(np.median(np.diff(t))) if t.size > 1 else math.inf
    return {name: Trace(t, np.asarray(series[name], float), series.unit(name),
                        None, max_interval) for name in series}


def traces_from_field(log: Any) -> dict[str, Trace]:
    """Traces of a :class:`twin.io.field.FieldLog` (clipped samples not valid)."""
    return {name: Trace(log.time, log.values(name), log.unit(name), log.valid(name),
                        log.max_interval) for name in log.names}


def resample(trace: Trace, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Values of ``trace`` on ``grid`` (linear) and the mask of grid points that count.

    A point counts when it falls on a valid sample, or lies between two valid samples at
    most ``trace.max_interval`` apart.
    """
    ok = trace.ok()
    t, y = trace.t[ok], trace.y[ok]
    if t.size < 2:
        return np.full(grid.shape, math.nan), np.zeros(grid.shape, bool)
    values = np.interp(grid, t, y)
    right = np.clip(np.searchsorted(t, grid, side="right"), 1, t.size - 1)
    span = t[right] - t[right - 1]
    on_sample = (t[right - 1] == grid) | (t[right] == grid)
    inside = (grid >= t[0]) & (grid <= t[-1])
    return values, inside & ((span <= trace.max_interval * (1 + 1e-9)) | on_sample)


# --------------------------------------------------------------------------- lag

@dataclass(frozen=True)
class LagEstimate:
    lag_s: float
    correlation: float  # peak value of the (mean) correlation coefficient
    at_bound: bool
    window_s: float


def _grid(t0: float, t1: float, dt: float) -> np.ndarray:
    n = int(math.floor((t1 - t0) / dt + 1e-9)) + 1
    return t0 + dt * np.arange(max(n, 0))


def _correlation_curve(measured: Trace, twin: Trace, dt: float,
                       max_lag_n: int) -> np.ndarray | None:
    """r[k], k = -K..K: Pearson correlation of twin[i + k] with measured[i].

    Computed over the pairs where both are valid at that lag (means and deviations of
    the overlapping parts, so r <= 1 with equality for a shifted, scaled copy).
    """
    t0 = max(measured.t[0], twin.t[0])
    t1 = min(measured.t[-1], twin.t[-1])
    grid = _grid(t0, t1, dt)
    if grid.size < 4 * max_lag_n + 2 or max_lag_n < 1:
        return None
    a, ma = resample(measured, grid)
    b, mb = resample(twin, grid)
    if ma.sum() < 3 or mb.sum() < 3:
        return None
    # centre on the whole-series means first: keeps the sums below well conditioned
    a = np.where(ma, a - a[ma].mean(), 0.0)
    b = np.where(mb, b - b[mb].mean(), 0.0)
    wa, wb = ma.astype(float), mb.astype(float)
    # zero padding to n + K: the circular correlation equals the linear one for |k| <= K
    size = sp_fft.next_fast_len(grid.size + max_lag_n, real=True)
    spectra = {k: sp_fft.rfft(v, size) for k, v in
               {"a": a, "b": b, "wa": wa, "wb": wb, "aa": a * a, "bb": b * b}.items()}

    def lagged(x: str, y: str) -> np.ndarray:  # sum_i x[i + k] y[i], k = -K..K
        c = sp_fft.irfft(spectra[x] * np.conj(spectra[y]), size)
        return np.concatenate([c[size - max_lag_n:], c[:max_lag_n + 1]])

    count = np.rint(lagged("wb", "wa"))
    sum_a, sum_b = lagged("wb", "a"), lagged("b", "wa")
    sum_ab = lagged("b", "a")
    sum_aa, sum_bb = lagged("wb", "aa"), lagged("bb", "wa")
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.maximum(count, 1.0)
        cov = sum_ab - sum_a * sum_b / c
        var_a = sum_aa - sum_a ** 2 / c
        var_b = sum_bb - sum_b ** 2 / c
        r = cov / np.sqrt(var_a * var_b)
    r = np.where((count >= 3) & (var_a > 0) & (var_b > 0), r, -1.0)
    if not np.any(r > -1.0):
        return None  # a flat channel says nothing about time
    return r


def _peak(curve: np.ndarray, dt: float, max_lag_n: int, window_s: float) -> LagEstimate:
    k = int(np.argmax(curve))
    at_bound = k in (0, curve.size - 1)
    delta = 0.0
    if not at_bound:
        left, mid, right = curve[k - 1], curve[k], curve[k + 1]
        denom = left - 2.0 * mid + right
        if denom < 0.0:
            delta = float(np.clip(0.5 * (left - right) / denom, -0.5, 0.5))
    # to whole nanoseconds (the resolution of log times); drops FFT round-off such as
    # 2e-15 s for a series against itself
    lag_s = round((k - max_lag_n + delta) * dt * 1e9) / 1e9 + 0.0
    return LagEstimate(lag_s, float(curve[k]), at_bound, window_s)


def _lag_curves(measured: Mapping[str, Trace], twin: Mapping[str, Trace], dt: float,
                max_lag_s: float) -> tuple[dict[str, np.ndarray], int]:
    """Correlation curve of every channel that varies, and the half-width K (samples)."""
    names = [n for n in measured if n in twin]
    if not names:
        return {}, 0
    overlap = min(min(measured[n].t[-1], twin[n].t[-1]) - max(measured[n].t[0], twin[n].t[0])
                  for n in names)
    max_lag_n = int(min(round(max_lag_s / dt), math.floor(overlap / dt / 4)))
    curves = {n: c for n in names
              if (c := _correlation_curve(measured[n], twin[n], dt, max_lag_n)) is not None}
    return curves, max_lag_n


def estimate_lag(measured: Mapping[str, Trace], twin: Mapping[str, Trace], dt: float,
                 max_lag_s: float = MAX_LAG_S) -> LagEstimate | None:
    """Lag of the twin behind the measurement (s), from the channels both have.

    None when no channel varies enough to tell (or the overlap is too short).
    """
    curves, max_lag_n = _lag_curves(measured, twin, dt, max_lag_s)
    if not curves:
        return None
    return _peak(np.mean(list(curves.values()), axis=0), dt, max_lag_n, max_lag_n * dt)


# --------------------------------------------------------------------------- figures

@dataclass
class ChannelFigures:
    """Error figures of one channel, SI (``to_json`` converts to edge units)."""

    name: str
    unit: str  # SI
    n: int
    rmse: float
    nrmse: float  # fraction of the measured range
    max_error: float
    bias: float
    r2: float
    measured_range: float
    lag_s: float = math.nan

    def to_json(self) -> dict[str, Any]:
        def edge(key: str, value: float) -> tuple[str, float]:
            name, unit = edge_name(key, self.unit)
            return name, _num(_edge_value(value, self.unit, unit, difference=True))

        out: dict[str, Any] = {"unit": edge_name("x", self.unit)[1], "n": self.n}
        for key in ("rmse", "max_error", "bias", "measured_range"):
            k, v = edge(key, getattr(self, key))
            out[k] = v
        out["nrmse_pct"] = _num(100.0 * self.nrmse)
        out["r2"] = _num(self.r2)
        out["lag_ms"] = _num(1e3 * self.lag_s)
        return out


def channel_figures(name: str, unit: str, measured: np.ndarray, twin: np.ndarray,
                    mask: np.ndarray) -> ChannelFigures:
    """Figures over the points where ``mask`` is True (see the module docstring)."""
    m, s = measured[mask], twin[mask]
    if m.size == 0:
        nan = math.nan
        return ChannelFigures(name, unit, 0, nan, nan, nan, nan, nan, nan)
    e = s - m
    rmse = math.sqrt(float(np.mean(e * e)))
    span = float(m.max() - m.min())
    ss_tot = float(np.sum((m - m.mean()) ** 2))
    return ChannelFigures(
        name, unit, int(m.size), rmse,
        nrmse=rmse / span if span > 0 else math.nan,
        max_error=float(np.max(np.abs(e))), bias=float(np.mean(e)),
        r2=1.0 - float(np.sum(e * e)) / ss_tot if ss_tot > 0 else math.nan,
        measured_range=span)


@dataclass
class CycleFigure:
    """One cycle-level figure, measured and twin, SI."""

    name: str  # e.g. "active_span_p_ls", "peak_p_pump", "energy_pump"
    unit: str
    measured: float
    twin: float

    @property
    def error(self) -> float:
        return self.twin - self.measured

    def to_json(self) -> tuple[str, dict[str, Any]]:
        key, unit = edge_name(self.name, self.unit)
        out = {side: _num(_edge_value(getattr(self, side), self.unit, unit))
               for side in ("measured", "twin")}
        out["error"] = _num(_edge_value(self.error, self.unit, unit, difference=True))
        out["error_pct"] = _num(100.0 * self.error / self.measured
                                if self.measured else math.nan)
        return key, out


def _edge_value(value: float, si_unit: str, unit: str, difference: bool = False) -> float:
    if unit == si_unit or not math.isfinite(value):
        return value
    if difference:  # a difference carries no offset (temperatures)
        if not units.is_unit(unit):
            return value
        return value / (units.to_si(1.0, unit) - units.to_si(0.0, unit))
    return units.from_si(value, unit) if units.is_unit(unit) else value


def _num(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def active_span(grid: np.ndarray, y: np.ndarray, mask: np.ndarray,
                threshold: float) -> float:
    """Time (s) from the first rise to the last fall of ``y`` through ``threshold``.

    Crossings are interpolated linearly between grid points; a series already above the
    threshold at the first counted point (or still above at the last) starts (ends)
    there. NaN if it never rises above.
    """
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return math.nan
    g, v = grid[idx], y[idx]
    above = v > threshold
    if not above.any():
        return math.nan
    first, last = int(np.argmax(above)), int(len(above) - 1 - np.argmax(above[::-1]))
    start = g[first] if first == 0 else _crossing(g, v, first - 1, threshold)
    end = g[last] if last == len(v) - 1 else _crossing(g, v, last, threshold)
    return float(end - start)


def _crossing(g: np.ndarray, v: np.ndarray, i: int, threshold: float) -> float:
    """Time at which v crosses ``threshold`` between samples i and i + 1."""
    dv = v[i + 1] - v[i]
    frac = (threshold - v[i]) / dv if dv != 0 else 0.5
    return float(g[i] + frac * (g[i + 1] - g[i]))


def cycle_figures(grid: np.ndarray, aligned: Mapping[str, tuple[np.ndarray, np.ndarray,
                                                                np.ndarray]],
                  units_of: Mapping[str, str]) -> list[CycleFigure]:
    """Active span of the LS (or pump) pressure, peak pressures and pump energy, where the
    channels allow."""
    out: list[CycleFigure] = []
    activity = next((c for c in ACTIVITY_CHANNELS if c in aligned), None)
    if activity is not None:
        m, s, mask = aligned[activity]
        if mask.any():
            lo, hi = float(m[mask].min()), float(m[mask].max())
            threshold = lo + CYCLE_THRESHOLD_FRACTION * (hi - lo)
            if hi > lo:
                out.append(CycleFigure(f"active_span_{activity}", "s",
                                       active_span(grid, m, mask, threshold),
                                       active_span(grid, s, mask, threshold)))
    for name, (m, s, mask) in aligned.items():
        if units_of[name] == "Pa" and mask.any():
            out.append(CycleFigure(f"peak_{name}", "Pa", float(m[mask].max()),
                                   float(s[mask].max())))
    if "p_pump" in aligned and "q_pump" in aligned:
        mp, sp, kp = aligned["p_pump"]
        mq, sq, kq = aligned["q_pump"]
        both = kp & kq
        if both.any():
            dt = float(grid[1] - grid[0]) if grid.size > 1 else 0.0
            out.append(CycleFigure("energy_pump", "J", float(np.sum(mp[both] * mq[both]) * dt),
                                   float(np.sum(sp[both] * sq[both]) * dt)))
    return out


# --------------------------------------------------------------------------- comparison

@dataclass
class Comparison:
    """Result of :func:`compare` (SI inside, ``to_json`` in edge units)."""

    offset_s: float
    offset_estimated: bool
    lag_window_s: float
    dt_s: float
    window_s: tuple[float, float]
    grid: np.ndarray
    channels: dict[str, ChannelFigures]
    cycle: list[CycleFigure]
    aligned: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]  # measured, twin, mask
    skipped: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)

    def figure(self, channel: str, key: str) -> float | None:
        """A figure by its JSON key: ``("p_pump", "nrmse_pct")``; ``("cycle", ...)``
        gives the error of a cycle figure."""
        if channel == "cycle":
            for fig in self.cycle:
                name, data = fig.to_json()
                if name == key:
                    return data["error"]
            raise KeyError(key)
        return self.channels[channel].to_json()[key]

    def to_json(self) -> dict[str, Any]:
        return {
            "offset_ms": _num(1e3 * self.offset_s),
            "offset_estimated": self.offset_estimated,
            "offset_search_window_ms": _num(1e3 * self.lag_window_s),
            "lag_sign": LAG_SIGN,
            "grid_dt_ms": _num(1e3 * self.dt_s),
            "window_s": [_num(self.window_s[0]), _num(self.window_s[1])],
            "nrmse_normalisation": NRMSE_NORMALISATION,
            "channels": {k: v.to_json() for k, v in self.channels.items()},
            "cycle": dict(f.to_json() for f in self.cycle),
            "skipped": self.skipped,
            "notes": self.notes,
        }


def check_positive_seconds(value: float, flag: str) -> None:
    """Refuse a time flag (``--dt-s``, ``--max-lag``) that is not a finite number > 0 (s)."""
    if not (math.isfinite(value) and value > 0):
        raise TwinInputError(f"{value:g} s", field=flag, expected="a finite number of "
                                                                  "seconds > 0")


def _check_grid_size(measured: Mapping[str, Trace], dt: float, dt_flag: str) -> None:
    """At most :data:`MAX_GRID_POINTS` on the measured span (every grid lies inside it)."""
    t0 = min(float(tr.t[0]) for tr in measured.values())
    t1 = max(float(tr.t[-1]) for tr in measured.values())
    points = (t1 - t0) / dt
    if points > MAX_GRID_POINTS:
        raise TwinInputError(
            f"a {dt:g} s grid on the measured t = {t0:g} .. {t1:g} s has {points:.3g} points",
            field=dt_flag, expected=f"at most {MAX_GRID_POINTS:g} points: a step of at least "
                                   f"{(t1 - t0) / MAX_GRID_POINTS:.3g} s")


def compare(measured: Mapping[str, Trace], twin: Mapping[str, Trace], *,
            channels: Iterable[str] | None = None, offset_s: float | None = None,
            max_lag_s: float = MAX_LAG_S, dt_s: float | None = None,
            labels: tuple[str, str] = ("measured", "twin"), dt_flag: str = "--dt-s"
            ) -> Comparison:
    """Align, resample and compute figures for the channels both sides have.

    ``offset_s`` None: estimate it (module docstring, step 1); a number: use it.
    ``labels`` name the two sides in errors (the CLI gives the file names), ``dt_flag``
    the option that gave ``dt_s`` (the spelling the user typed).
    Raises :class:`TwinInputError` when no channel is shared, units disagree, the two do
    not overlap in time, ``max_lag_s`` or ``dt_s`` is not a finite positive number, or the
    grid would have more than :data:`MAX_GRID_POINTS` points.
    """
    check_positive_seconds(max_lag_s, "--max-lag")
    if dt_s is not None:
        check_positive_seconds(dt_s, dt_flag)
    wanted = list(channels) if channels is not None else list(measured)
    if channels is not None:
        _check_requested(wanted, measured, twin, labels)
    skipped: dict[str, str] = {}
    names = []
    for name in wanted:
        if name not in measured:
            skipped[name] = "not in the measured log"
        elif name not in twin:
            skipped[name] = "not in the run"
        elif measured[name].unit != twin[name].unit:
            raise TwinInputError(f"units differ: measured {measured[name].unit}, "
                                 f"twin {twin[name].unit}", field=name)
        elif measured[name].ok().sum() < 2:
            skipped[name] = "no valid measured samples"
        else:
            names.append(name)
    if not names and channels is not None:
        lacking = "; ".join(f"{n!r} {_why_not(n, why, measured, labels)}"
                            for n, why in skipped.items())
        raise TwinInputError(f"no requested channel is in both logs: {lacking}",
                             field="--channels", expected=_channels_of(measured, twin, labels))
    if not names:
        raise TwinInputError("no channel in common",
                             expected="channels in both logs: measured "
                                      f"{sorted(measured)}, run {sorted(twin)}")
    meas = {n: measured[n] for n in names}
    sim = {n: twin[n] for n in names}
    if dt_s is None:  # 9 significant digits: 0.009999999999999787 (from np.diff) -> 0.01
        dt_s = float(f"{float(np.median(np.diff(meas[names[0]].t))):.9g}")
    _check_grid_size(meas, dt_s, dt_flag)
    notes: list[str] = []
    estimated, window = offset_s is None, 0.0
    curves, max_lag_n = _lag_curves(meas, sim, dt_s, max_lag_s)
    lags = {n: _peak(c, dt_s, max_lag_n, max_lag_n * dt_s) for n, c in curves.items()}
    if offset_s is None:
        estimate = (_peak(np.mean(list(curves.values()), axis=0), dt_s, max_lag_n,
                          max_lag_n * dt_s) if curves else None)
        offset_s = 0.0
        if estimate is None:
            notes.append("offset not estimated (no varying channel or overlap too short): 0")
            estimated = False
        elif estimate.at_bound:
            window = estimate.window_s
            notes.append(f"correlation peak at the edge of the ±{window:g} s search window: "
                         "no offset applied (widen --max-lag or give --offset)")
        else:
            offset_s, window = estimate.lag_s, estimate.window_s
    sim = {n: tr.shifted(-offset_s) for n, tr in sim.items()}
    t0 = max(max(meas[n].t[0], sim[n].t[0]) for n in names)
    t1 = min(min(meas[n].t[-1], sim[n].t[-1]) for n in names)
    if not t1 > t0:
        spans = [(min(tr.t[0] for tr in side.values()), max(tr.t[-1] for tr in side.values()))
                 for side in (meas, sim)]
        raise TwinInputError(
            f"the logs do not overlap in time: {labels[0]} t = {spans[0][0]:g} .. "
            f"{spans[0][1]:g} s, {labels[1]} t = {spans[1][0]:g} .. {spans[1][1]:g} s "
            f"(offset {offset_s:g} s applied)", expected="a run covering the measured time span")
    grid = _grid(t0, t1, dt_s)
    aligned, figures = {}, {}
    for name in names:
        m, mm = resample(meas[name], grid)
        s, ms = resample(sim[name], grid)
        aligned[name] = (m, s, mm & ms)
        figures[name] = channel_figures(name, meas[name].unit, m, s, mm & ms)
        if name in lags and not lags[name].at_bound:  # residual lag after the offset
            figures[name].lag_s = lags[name].lag_s - offset_s
    cycle = cycle_figures(grid, aligned, {n: meas[n].unit for n in names})
    return Comparison(offset_s, estimated, window, dt_s, (float(grid[0]), float(grid[-1])),
                      grid, figures, cycle, aligned, skipped, notes)


def _check_requested(wanted: list[str], measured: Mapping[str, Trace],
                     twin: Mapping[str, Trace], labels: tuple[str, str]) -> None:
    """A requested channel neither log has is a misspelling (``--channels p_pmp``): it
    was skipped as "not in the measured log", or "no channel in common" without naming
    it. One that only one log lacks is skipped (and listed) as before."""
    unknown = [n for n in wanted if n not in measured and n not in twin]
    if unknown:
        names = ", ".join(repr(n) for n in unknown)
        raise TwinInputError(f"no channel {names} in {labels[0]} nor in {labels[1]}",
                             field="--channels", expected=_channels_of(measured, twin, labels))


def _why_not(name: str, why: str, measured: Mapping[str, Trace],
             labels: tuple[str, str]) -> str:
    """A skipped channel's reason with the log it is missing from named by its label."""
    if why.startswith("not in"):
        return f"not in {labels[0] if name not in measured else labels[1]}"
    return why


def _channels_of(measured: Mapping[str, Trace], twin: Mapping[str, Trace],
                 labels: tuple[str, str]) -> str:
    """The channels a --channels entry can name: the shared ones, or each log's."""
    shared = [n for n in measured if n in twin]
    if shared:
        return "a channel of both logs: " + ", ".join(shared)
    return (f"a channel of both logs; {labels[0]} has {', '.join(measured) or 'none'}, "
            f"{labels[1]} has {', '.join(twin) or 'none'}")


# --------------------------------------------------------------------------- gates

@dataclass(frozen=True)
class Gate:
    """``--fail-above CH=VALUE``: fail when |figure| > limit. The default figure is
    NRMSE in %; ``CH.KEY=VALUE`` names another JSON key (``p_pump.rmse_bar=3``,
    ``cycle.active_span_p_ls_s=0.5`` - the error of a cycle figure)."""

    channel: str
    key: str
    limit: float

    @classmethod
    def parse(cls, text: str) -> Gate:
        target, sep, value = text.partition("=")
        channel, _, key = target.strip().partition(".")
        try:
            limit = float(value)
        except ValueError:
            limit = math.nan
        if not sep or not channel or not math.isfinite(limit):
            raise TwinInputError(f"gate {text!r} not understood", field="--fail-above",
                                 expected="CH=VALUE (NRMSE %) or CH.KEY=VALUE, e.g. "
                                          "p_pump=5 or p_pump.rmse_bar=3")
        key = key or "nrmse_pct"
        if key == "r2":
            raise TwinInputError("R² is better when higher; gate NRMSE or RMSE instead",
                                 field="--fail-above")
        return cls(channel, key, limit)

    def check(self, comparison: Comparison) -> tuple[bool, float | None]:
        """(passed, value). Raises TwinInputError for an unknown channel or key."""
        if self.channel != "cycle" and self.channel not in comparison.channels:
            raise TwinInputError(f"no compared channel {self.channel!r}", field="--fail-above",
                                 expected="one of " + ", ".join(comparison.channels))
        try:
            value = comparison.figure(self.channel, self.key)
        except KeyError:  # e.g. cycle.cycle_time_s, the active span's former name
            data = comparison.to_json()
            keys = data["cycle"] if self.channel == "cycle" else data["channels"][self.channel]
            raise TwinInputError(f"no figure {self.key!r} for {self.channel}",
                                 field="--fail-above",
                                 expected="one of " + ", ".join(keys)) from None
        if not isinstance(value, int | float) or isinstance(value, bool):
            return False, None  # a figure that could not be computed does not pass
        return abs(value) <= self.limit, float(value)


# --------------------------------------------------------------------------- run logs

def traces_from_run(log: Any, overrides: Mapping[str, str] | None = None) -> dict[str, Trace]:
    """Traces of a run log (:class:`twin.io.reader.RunLog`) under canonical field names.

    Channels are paired through ``twin/data/field_channels.toml`` (``run = "/topic/field"``);
    ``overrides`` (``twin compare --channels CH=/topic/field``) maps a canonical name to
    another ``"/topic/field"``: one the log lacks is a :class:`TwinInputError` (it was left
    out silently, the message then was "no channel in common"). Channels of the table whose
    topic or field the log lacks are left out.
    """
    from twin.io.field import channel_table

    for name, where in (overrides or {}).items():
        missing = _missing_field(log, where)
        if missing:
            problem, expected = missing
            raise TwinInputError(f"{name}={where}: {problem}", file=log.path,
                                 field="--channels", expected=expected)
    wanted = {c.name: c.run for c in channel_table().values() if c.run}
    wanted.update(overrides or {})
    located = {name: _topic_and_field(path) for name, path in wanted.items()
               if not _missing_field(log, path)}
    series = log.load({topic for topic, _ in located.values()}) if located else {}
    out = {}
    for name, (topic, fname) in located.items():
        ts = series[topic]
        if ts.time.size < 2 or ts[fname].ndim != 1:
            continue
        gap = 5.0 * float(np.median(np.diff(ts.time)))
        out[name] = Trace(ts.time, ts[fname], ts.unit(fname), None, gap)
    return out


def _topic_and_field(path: str) -> tuple[str, str]:
    """``"/topic/field"`` -> (``"/topic"``, ``"field"``)."""
    topic, _, fname = path.rpartition("/")
    return topic, fname


def _missing_field(log: Any, path: str) -> tuple[str, str] | None:
    """What the run log lacks of ``"/topic/field"`` and what it has instead (problem,
    expected), or None when it has the field."""
    topic, fname = _topic_and_field(path)
    if topic not in log.topics:
        return f"the run log has no topic {topic}", "one of " + ", ".join(sorted(log.topics))
    if fname not in log.topics[topic].names:
        return f"{topic} has no field {fname!r}", "one of " + ", ".join(log.topics[topic].names)
    return None
