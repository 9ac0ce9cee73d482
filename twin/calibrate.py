"""Calibration: grey-box parameters fitted to a field (or bench) log by least squares.

The model is the hydraulic replay (:mod:`twin.replay`, ``hydraulics`` mode: pump and valve
on the measured port pressures, driven by the measured pilots and engine speed); the
parameters are those of :data:`twin.replay.REPLAY_PARAMETERS` (the eq. 2.16 gain and offset
of the swash balance, the pump's leakage orifice, swash and compensator friction, the
margin adjustment, factors on the valve's area tables).

Residuals: for each fitted channel c (swash angle and pump pressure, the two outputs of
the pump that the ES 850 ZT logged, thesis Table 6.9), at every valid sample of the log
(finite, not flagged, not in a gap nor within ``GAP_SETTLE_S`` after one),
``r = (twin - measured) / (range_c sqrt(N_c))`` with ``range_c`` = max - min of the
measured channel: the sum of squares is the sum of the channels' squared NRMSE (the
normalisation of :mod:`twin.analysis.compare`), so no channel wins by its unit.

Solver: scipy ``least_squares`` (trust-region reflective, bounds from the parameter table)
on scaled variables ``z = value / typical``, Jacobian by forward differences (one replay
per parameter; NOTES-libraries.md §2: Gauss-Newton converged where ipopt crawled).

Uncertainty: residuals of a dynamic model are correlated in time, so the plain
``s^2 (J^T J)^-1`` (independent residuals) is optimistic. The covariance is the sandwich
``(J^T J)^-1 M (J^T J)^-1 m / (m - n)`` with the "meat" ``M`` from batch means of the
scores ``g_t = J_t r_t`` (:func:`robust_covariance`; Newey & West 1987 with a rectangular
kernel over blocks): each channel is cut into blocks ``BLOCK_FACTOR`` times the lags over
which its residuals stay correlated (at least one sample, at most a tenth of the channel), so the
correlation inside a block is counted and blocks are nearly independent. It cannot see a
bias: errors in the replay's inputs (the measured pilots and port pressures are noisy) and
a model that differs from the machine shift the estimate without showing in the spread.

Figures: NRMSE (%) of swash angle and pump pressure by :func:`twin.analysis.compare.compare`
before (the given parameter sets) and after (the estimates), offset 0 (the replay runs on
the log's own clock), from the replays the fit already ran.

Budget: ``max_replays`` bounds every replay the calibration runs - the start, the probes
around it, the solver's steps and its difference Jacobians (scipy's ``max_nfev`` counts
the steps only: ``--max-replays 1`` ran 7). When the budget is spent the fit stops at the
best point the solver had accepted, says so in ``status`` and a note, and gives a
standard deviation only if the last Jacobian was taken there.
"""

from __future__ import annotations

import datetime as _dt
import math
import re
import time
from collections.abc import Callable, Mapping, Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from twin import units
from twin.errors import TwinInputError
from twin.hydraulics.pump import PumpParams, load_pump
from twin.hydraulics.valve import ValveParams, load_dpx100
from twin.io.field import FieldLog
from twin.outputs import check_output, written_atomically
from twin.replay import (
    REPLAY_PARAMETERS,
    HydraulicReplayModel,
    HydraulicRun,
    ReplayInputs,
    hydraulic_result,
    inputs_from_field,
)

#: channels the residuals are made of (canonical field names, pump state names)
FIT_CHANNELS = {"swash": "pump.alpha", "p_pump": "p_supply"}
#: relative forward-difference step on the scaled variables (least_squares diff_step)
DIFF_STEP = 1e-3
#: stopping tolerances of least_squares: relative step of the scaled variables, relative
#: decrease of the sum of squares
XTOL, FTOL = 1e-3, 1e-5
#: probe distance around the start (in units of each parameter's ``typical``) and the
#: improvement a probe must bring to replace the start (see _best_start)
START_OFFSET = 0.5
START_GAIN = 0.5
#: a difference step whose sum of squares exceeds this many times the base point's is
#: taken as a branch switch (see _Problem.jacobian)
SWITCH_FACTOR = 4.0
#: block length of the batch-means covariance, in residual correlation lengths (a block
#: must hold the correlated run of residuals; ten lengths leave < 10 % of its pairs cut)
BLOCK_FACTOR = 10


def parse_names(text: str | Sequence[str]) -> list[str]:
    """``"a,b"`` or ``["a", "b,c"]`` -> checked parameter names (order kept, no repeats)."""
    items = [text] if isinstance(text, str) else list(text)
    names: list[str] = []
    for item in items:
        for name in (n.strip() for n in item.split(",")):
            if not name:
                continue
            if name not in REPLAY_PARAMETERS:
                raise TwinInputError(f"unknown parameter {name!r}", field="--params",
                                     expected="one of " + ", ".join(REPLAY_PARAMETERS))
            if name not in names:
                names.append(name)
    if not names:
        raise TwinInputError("no parameter named", field="--params",
                             expected="NAME[,NAME...], e.g. pump.leak_diameter")
    return names


def edge_value(v: float, unit: str, difference: bool = False) -> float:
    """A parameter's SI value (or a difference of two) in its display unit."""
    if unit == "1":
        return v
    if difference:
        return v / (units.to_si(1.0, unit) - units.to_si(0.0, unit))
    return units.from_si(v, unit)


@dataclass
class Estimate:
    """One fitted parameter (SI inside; ``to_json`` in its display unit). ``start``: where
    the fit started, ``given``: the value of the given parameter sets (the same unless a
    probe around it fitted better, :func:`_best_start`; None: the same)."""

    name: str
    start: float
    value: float
    sigma: float
    unit: str
    given: float | None = None

    def __post_init__(self) -> None:
        if self.given is None:
            self.given = self.start

    def edge(self, v: float, difference: bool = False) -> float:
        return edge_value(v, self.unit, difference)

    def to_json(self) -> dict[str, Any]:
        return {"unit": self.unit, "given": self.edge(self.given), "start": self.edge(self.start),
                "estimate": self.edge(self.value),
                "sigma": self.edge(self.sigma, difference=True)
                if math.isfinite(self.sigma) else None,
                "set": REPLAY_PARAMETERS[self.name].set,
                "doc": REPLAY_PARAMETERS[self.name].doc}


@dataclass
class CalibrationResult:
    source: str
    estimates: dict[str, Estimate]
    before: dict[str, float]  # channel -> NRMSE %
    after: dict[str, float]
    cost_before: float
    cost_after: float
    evaluations: int
    status: str
    residuals: int
    correlation: np.ndarray
    wall_s: float
    notes: list[str] = field(default_factory=list)
    files: list[str] = field(default_factory=list)

    def values(self) -> dict[str, float]:
        return {n: e.value for n, e in self.estimates.items()}

    def to_json(self) -> dict[str, Any]:
        return {
            "log": self.source,
            "parameters": {n: e.to_json() for n, e in self.estimates.items()},
            "nrmse_pct": {"before": self.before, "after": self.after},
            "sum_squared_nrmse": {"before": self.cost_before, "after": self.cost_after},
            "replays": self.evaluations, "residuals": self.residuals, "status": self.status,
            "correlation": self.correlation.round(4).tolist(), "wall_s": self.wall_s,
            "files": self.files, "notes": self.notes,
        }


class _BudgetSpent(Exception):
    """The calibration has run ``max_replays`` replays (raised instead of the next one)."""


class _Problem:
    """Residuals of a replay at the log's valid samples, as a function of scaled values.

    Every replay goes through :meth:`evaluate`, which counts it against ``budget``.
    ``current`` is the least-squares search's point so far (scaled values, residuals and
    the replay): the solver accepts a step only when it lowers the sum of squares, so the
    lowest of its own evaluations is the point it stands on. Jacobian steps are not
    candidates."""

    def __init__(self, log: FieldLog, model: HydraulicReplayModel, inputs: ReplayInputs,
                 names: Sequence[str], budget: int) -> None:
        self.model, self.inputs, self.names = model, inputs, list(names)
        self.typical = np.array([REPLAY_PARAMETERS[n].typical for n in names])
        self.channels = {}
        for ch, state in FIT_CHANNELS.items():
            if ch not in log:
                continue
            t, y = log.signal(ch)
            keep = inputs.settled(t) & (t >= inputs.t_steps[0]) & (t <= inputs.t_steps[-1])
            t, y = t[keep], y[keep]
            span = float(y.max() - y.min()) if y.size > 1 else 0.0
            if y.size > 1 and span > 0:
                self.channels[ch] = (state, t, y, 1.0 / (span * math.sqrt(y.size)))
        if not self.channels:
            raise TwinInputError("no swash or p_pump channel with varying valid values",
                                 file=log.source, field="swash, p_pump",
                                 expected="columns swash_deg and/or p_pump_bar")
        self.budget = budget
        self.evaluations = 0
        self.switches = 0  # difference steps that landed on another branch
        self.current: tuple[np.ndarray, np.ndarray, HydraulicRun] | None = None
        self.last_jacobian: tuple[np.ndarray, np.ndarray] | None = None  # (z, J)

    def channel_sizes(self) -> list[int]:
        """Residuals per channel, in the order of the residual vector."""
        return [len(t) for _, t, _, _ in self.channels.values()]

    def params(self, z: np.ndarray) -> dict[str, float]:
        return dict(zip(self.names, (z * self.typical).tolist(), strict=True))

    def evaluate(self, z: np.ndarray) -> tuple[np.ndarray, HydraulicRun]:
        """One replay at ``z``: (residuals, run). :class:`_BudgetSpent` when none is left."""
        if self.evaluations >= self.budget:
            raise _BudgetSpent
        self.evaluations += 1
        run = self.model.run(self.inputs, self.params(z))
        parts = []
        for state, t, y, weight in self.channels.values():
            twin = np.interp(t, self.inputs.t_steps, run.state(state))
            parts.append((twin - y) * weight)
        return np.concatenate(parts), run

    def residuals(self, z: np.ndarray) -> np.ndarray:
        """The least-squares function: a point already replayed is not replayed again."""
        if self.current is not None and np.array_equal(self.current[0], z):
            return self.current[1]
        r, run = self.evaluate(z)
        if self.current is None or float(r @ r) < float(self.current[1] @ self.current[1]):
            self.current = (z.copy(), r, run)
        return r

    def jacobian(self, z: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        """Forward differences that step around branch switches.

        A difference whose replay fits more than :data:`SWITCH_FACTOR` times worse than the
        base point has crossed onto another branch of the replay (module docstring of
        :func:`_best_start`): it is redone backwards, then with twice the step."""
        r0 = self.residuals(z)  # the point the solver stands on: no new replay
        base = float(r0 @ r0)
        jac = np.empty((r0.size, z.size))
        for i in range(z.size):
            h0 = DIFF_STEP * max(1.0, abs(z[i]))
            for factor in (1.0, -1.0, 2.0, -2.0):
                h = factor * h0
                if not lower[i] <= z[i] + h <= upper[i]:
                    continue
                zi = z.copy()
                zi[i] += h
                ri, _ = self.evaluate(zi)
                if float(ri @ ri) <= SWITCH_FACTOR * base + 1e-300:
                    break
                self.switches += 1
            jac[:, i] = (ri - r0) / h
        self.last_jacobian = (z.copy(), jac)
        return jac


def correlation_length(r: np.ndarray, threshold: float = 0.05) -> int:
    """Samples until the autocorrelation of ``r`` first falls below ``threshold`` (>= 1)."""
    x = r - r.mean()
    c0 = float(x @ x)
    if c0 <= 0.0:
        return 1
    n = x.size
    spectrum = np.fft.rfft(x, 2 * n)  # autocorrelation by FFT: O(n log n) at every lag
    acf = np.fft.irfft(spectrum * np.conj(spectrum))[:n] / c0
    below = np.nonzero(acf < threshold)[0]
    return int(below[0]) if below.size else n


def robust_covariance(jac: np.ndarray, r: np.ndarray, sizes: Sequence[int]) -> np.ndarray:
    """Covariance of least-squares estimates with residuals correlated in time (module
    docstring): sandwich with a batch-means meat, channel by channel (``sizes``: the
    residuals of each channel, consecutive in ``r`` and the rows of ``jac``)."""
    m, n = jac.shape
    bread = np.linalg.pinv(jac.T @ jac)
    meat = np.zeros((n, n))
    start = 0
    for size in sizes:
        rows = slice(start, start + size)
        start += size
        scores = jac[rows] * r[rows, None]
        # lag 1 already uncorrelated (length 1): one-sample blocks, the classical estimate
        lags = correlation_length(r[rows]) - 1
        block = min(max(1, BLOCK_FACTOR * lags), max(1, size // 10))
        edges = np.arange(0, size, block)
        sums = np.add.reduceat(scores, edges, axis=0) if size else np.zeros((0, n))
        meat += sums.T @ sums
    return bread @ meat @ bread * m / max(m - n, 1)


def _best_start(problem: _Problem, lower: np.ndarray, upper: np.ndarray) -> str:
    """The start of the fit: the given parameters, or the best of the points
    ``START_OFFSET`` of a ``typical`` away along each parameter (held within the parameter
    table's bounds) when it fits better by more than a factor of ``1 / START_GAIN``.

    Why: the pump and valve models have transients whose outcome switches with small
    parameter changes: at a spool opening the closed post-compensator lets the LS line
    follow the pump pressure up to the 250 bar cut-off, and depending on the parameters
    the pump comes back to LS control or stays latched at the cut-off for the rest of
    the cycle (the bundled sets latch on the sample log). The given parameters can sit
    on such an isolated branch, where the local model (the Jacobian) says nothing about
    the rest; 2n extra replays look around before the local search starts.

    ``problem.current`` holds the given parameters' replay and becomes the chosen start;
    returns the note that says which start was taken ("" for the given parameters).
    """
    assert problem.current is not None
    z0 = problem.current[0]
    best, moved = problem.current, None
    for i in range(len(problem.names)):
        for sign in (-1.0, 1.0):
            z = z0.copy()
            z[i] = float(np.clip(z0[i] + sign * START_OFFSET, lower[i], upper[i]))
            r, run = problem.evaluate(z)
            if float(r @ r) < START_GAIN * float(best[1] @ best[1]):
                best, moved = (z, r, run), (i, sign)
    problem.current = best
    if moved is None:
        return ""
    i, sign = moved
    return _start_note(problem.names[i], z0[i] * problem.typical[i],
                       best[0][i] * problem.typical[i], sign)


def _start_note(name: str, given: float, start: float, sign: float) -> str:
    """What :func:`_best_start` did, in the parameter's display unit: ``meter_in.area_scale
    started at 0.95, not at the given 1 (1 - 0.5 x its typical size 0.1, ...)``."""
    spec = REPLAY_PARAMETERS[name]
    unit = "" if spec.unit == "1" else f" {spec.unit}"

    def shown(v: float, difference: bool = False) -> str:
        return f"{edge_value(v, spec.unit, difference):.4g}{unit}"

    shift = f"{shown(given)} {'+-'[sign < 0]} {START_OFFSET:g} x its typical size " \
            f"{shown(spec.typical, difference=True)}"
    if not math.isclose(start, given + sign * START_OFFSET * spec.typical):
        shift += ", held at the bound of the parameter table"
    return (f"{name} started at {shown(start)}, not at the given {shown(given)} ({shift}): "
            "that point, one of those tried around the given values before the search, "
            f"fitted more than {1 / START_GAIN:g} times better (sum of squared NRMSE)")


def calibrate(log: FieldLog, names: Sequence[str], *, pump: PumpParams | None = None,
              valve: ValveParams | None = None, model: HydraulicReplayModel | None = None,
              engine_rpm: float | None = None, max_replays: int = 60) -> CalibrationResult:
    """Fit ``names`` (see :data:`twin.replay.REPLAY_PARAMETERS`) to ``log``."""
    from twin.analysis.compare import compare, traces_from_field

    start_time = time.perf_counter()
    names = parse_names(list(names))
    if max_replays < 1:
        raise TwinInputError(f"{max_replays}", field="--max-replays", expected=">= 1")
    inputs = inputs_from_field(log, engine_rpm=engine_rpm)
    model = model or HydraulicReplayModel(pump or load_pump(), valve or load_dpx100(),
                                          functions=inputs.functions)
    problem = _Problem(log, model, inputs, names, max_replays)
    specs = [REPLAY_PARAMETERS[n] for n in names]
    given = np.array([model.nominal[n] for n in names])
    z0 = given / problem.typical
    lower = np.array([p.lower for p in specs]) / problem.typical
    upper = np.array([p.upper for p in specs]) / problem.typical
    r0, run0 = problem.evaluate(z0)
    problem.current = (z0, r0, run0)
    notes = list(inputs.notes)
    status, jac, z_start = _search(problem, lower, upper, notes)
    z, r, run = problem.current
    m = r.size
    if jac is not None:
        cov = robust_covariance(jac, r, problem.channel_sizes())
    else:
        cov = np.full((z.size, z.size), math.nan)
    sigma_z = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sigma_z, sigma_z)
    # the given values exactly where the search started from them (z0 * typical may differ
    # in the last bit)
    start = np.where(z_start == z0, given, z_start * problem.typical)
    estimates = {p.name: Estimate(p.name, float(s0), float(zi * t), float(sz * t), p.unit,
                                  given=float(g))
                 for p, s0, zi, t, sz, g in zip(specs, start, z, problem.typical, sigma_z, given,
                                                strict=True)}
    at_bound = [p.name for p, zi, lo, hi in zip(specs, z, lower, upper, strict=True)
                if np.isclose(zi, lo) or np.isclose(zi, hi)]
    if at_bound:
        notes.append(f"on a bound of the parameter table (no real optimum): "
                     f"{', '.join(at_bound)}")
    measured = traces_from_field(log)
    channels = list(problem.channels)

    def figures(replayed: HydraulicRun) -> dict[str, float]:
        comp = compare(measured, hydraulic_result(replayed).traces(), channels=channels,
                       offset_s=0.0)
        return {ch: comp.channels[ch].to_json()["nrmse_pct"] for ch in channels}

    return CalibrationResult(
        log.source, estimates, figures(run0), figures(run), float(r0 @ r0), float(r @ r),
        problem.evaluations, status, m, corr, time.perf_counter() - start_time, notes)


def _search(problem: _Problem, lower: np.ndarray, upper: np.ndarray,
            notes: list[str]) -> tuple[str, np.ndarray | None, np.ndarray]:
    """The start probes and the least-squares search from ``problem.current`` (left at
    the estimate); returns the status, the Jacobian at the estimate (None if there is
    none) and where the search started (scaled). Notes go to ``notes``."""
    z_start = problem.current[0].copy()
    try:
        start_note = _best_start(problem, lower, upper)
        z_start = problem.current[0].copy()
        if start_note:
            notes.append(start_note)
        sol = least_squares(problem.residuals, problem.current[0],
                            jac=lambda z: problem.jacobian(z, lower, upper),
                            bounds=(lower, upper), method="trf", x_scale=1.0,
                            max_nfev=problem.budget, xtol=XTOL, ftol=FTOL, gtol=1e-8)
        status = sol.message
        if not np.array_equal(sol.x, problem.current[0]):  # scipy moved a start off a bound
            r, run = problem.evaluate(sol.x)
            problem.current = (sol.x.copy(), r, run)
    except _BudgetSpent:
        status = f"stopped after {problem.evaluations} replays (--max-replays)"
        notes.append(f"the replay budget (--max-replays {problem.budget}) ran out before the "
                     "search converged: the estimate is the best point reached, not an "
                     "optimum")
    z = problem.current[0]
    if problem.last_jacobian is not None and np.array_equal(problem.last_jacobian[0], z):
        return status, problem.last_jacobian[1], z_start
    notes.append("no standard deviation: no Jacobian was taken at the estimate")
    return status, None, z_start


# ============================================================================================
# the new parameter-set file


#: the source's words for a fit that gave no standard deviation (NaN sigma)
NO_SIGMA = "no standard deviation (no Jacobian at the estimate)"


def calibrated_source(log_name: str, date: str, sigma: float, unit: str) -> str:
    """``calibrated: <field log name>, <date>, ± <sigma> <unit>`` (:data:`NO_SIGMA` in
    place of ``± nan`` when the fit gave none)."""
    shown = "" if unit == "1" else f" {unit}"
    return f"calibrated: {log_name}, {date}, {_plus_minus(sigma, shown)}"


def _plus_minus(sigma: float, unit: str) -> str:
    """``± 0.25 bar``, or :data:`NO_SIGMA` for a NaN sigma; ``unit`` with its space."""
    return f"± {sigma:.2g}{unit}" if math.isfinite(sigma) else NO_SIGMA


def _entry_span(text: str, section: str, key: str) -> tuple[int, int]:
    """Start and end offsets of the inline table of ``key`` in ``[section]`` of a TOML
    parameter file (braces matched outside strings)."""
    current, pos = "", 0
    for line in text.splitlines(keepends=True):
        stripped = line.strip()
        header = re.match(r"^\[([^\[\]]+)\]\s*(#.*)?$", stripped)
        if header:
            current = header.group(1).strip()
        elif current == section and re.match(rf"^{re.escape(key)}\s*=\s*\{{", stripped):
            begin = pos + line.index("{")
            return begin, _matching_brace(text, begin)
        pos += len(line)
    raise KeyError(f"{section}.{key}")


def _matching_brace(text: str, begin: int) -> int:
    depth, quote, i = 0, None, begin
    while i < len(text):
        ch = text[i]
        if quote:
            if ch == "\\" and quote == '"':
                i += 1
            elif ch == quote:
                quote = None
        elif ch in "\"'":
            quote = ch
        elif ch == "{":
            depth += 1
        elif ch == "}":
            depth -= 1
            if depth == 0:
                return i + 1
        i += 1
    raise ValueError("unbalanced braces")


def _toml_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _number(v: float) -> str:
    return f"{v:.6g}"


def rewrite_parameters(text: str, fitted: dict[str, tuple[float, float]], log_name: str,
                       date: str, set_name: str) -> str:
    """The parameter file ``text`` with the fitted entries rewritten.

    ``fitted``: replay parameter name -> (SI estimate, SI sigma). Scalars keep their unit;
    an area scale multiplies the table's y values (sigma given in % of the table).
    """
    for name, (value, sigma) in fitted.items():
        spec = REPLAY_PARAMETERS[name]
        if spec.set == set_name:
            key = spec.table_key if spec.is_scale else name
            text = _replace_entry(text, key, _fitted_entry, spec.is_scale, value, sigma,
                                  log_name, date)
    return text


def rewrite_values(text: str, values: Mapping[str, tuple[Any, str]]) -> str:
    """The parameter file ``text`` with ``values`` (key -> (SI value, source), as a
    scenario's overrides give them: twin.params.parse_overrides) written in, each in the
    units the file gives it, with its source: the file then holds what was run."""
    for key, (value, source) in values.items():
        text = _replace_entry(text, key, _inline_entry, value, source)
    return text


def _replace_entry(text: str, key: str, new_entry: Callable[..., str], *args: Any) -> str:
    """``text`` with the inline table of parameter ``key`` (dotted) replaced by
    ``new_entry(entry, *args)``, ``entry`` the table it holds now (read from ``text``, so
    an earlier replacement is seen); every other character stays."""
    import tomllib

    entry: Any = tomllib.loads(text)
    for part in key.split("."):
        entry = entry[part]
    section, _, leaf = key.rpartition(".")
    begin, end = _entry_span(text, section, leaf)
    return text[:begin] + new_entry(entry, *args) + text[end:]


def _fitted_entry(entry: Mapping[str, Any], is_scale: bool, value: float, sigma: float,
                  log_name: str, date: str) -> str:
    """The entry of a fitted parameter (SI ``value`` and ``sigma``): a scalar in its unit,
    or an area scale applied to the y values of the table (in its units)."""
    if is_scale:
        source = (f"calibrated: {log_name}, {date}, {_plus_minus(100 * sigma, ' %')} "
                  f"(area scale {value:.4g} on: {entry['source']})")
        return _entry_text(entry, (entry["x"], [v * value for v in entry["y"]]), source)
    unit = entry["unit"]
    sig = sigma / (units.to_si(1.0, unit) - units.to_si(0.0, unit)) if unit != "1" else sigma
    return _inline_entry(entry, value, calibrated_source(log_name, date, sig, unit))


def _inline_entry(entry: Mapping[str, Any], value: Any, source: str) -> str:
    """An inline table of a parameter file for ``value`` (SI) in the units of ``entry``."""
    def shown(v: Any, unit: str) -> Any:
        return v if unit == "1" else units.from_si(v, unit)

    if "x" in entry:  # a table: (x, y) in SI
        table = tuple(shown(np.asarray(a, float), entry[k]) for a, k in zip(
            value, ("x_unit", "y_unit"), strict=True))
        return _entry_text(entry, table, source)
    unit = entry["unit"]
    if "values" in entry:
        return _entry_text(entry, shown(np.asarray(value, float), unit), source)
    return _entry_text(entry, shown(value, unit), source)


def _entry_text(entry: Mapping[str, Any], shown: Any, source: str) -> str:
    """An inline table of the kind and units of ``entry`` (table, list or scalar) holding
    ``shown``, given in those units (``(x, y)`` for a table)."""
    def listed(values: Any) -> str:
        return ", ".join(_number(v) for v in values)

    src = _toml_string(source)
    if "x" in entry:
        x, y = shown
        return (f'{{ x = [{listed(x)}], x_unit = {_toml_string(entry["x_unit"])}, '
                f'y = [{listed(y)}], y_unit = {_toml_string(entry["y_unit"])}, '
                f'source = {src} }}')
    unit = _toml_string(entry["unit"])
    if "values" in entry:
        return f"{{ values = [{listed(shown)}], unit = {unit}, source = {src} }}"
    return f"{{ value = {_number(shown)}, unit = {unit}, source = {src} }}"


def output_targets(names: Sequence[str], out: str | Path) -> dict[str, Path]:
    """Parameter set -> file of a fit of ``names`` written with ``-o out``: the pump set
    to ``out`` when any pump parameter is fitted, the valve set to ``out`` when only valve
    parameters are, otherwise beside it as ``<stem>-dpx100.toml``."""
    out = Path(out)
    sets = {REPLAY_PARAMETERS[n].set for n in names}
    targets = {}
    if "pump" in sets:
        targets["pump"] = out
    if "valve" in sets:
        targets["valve"] = out if "pump" not in sets else out.with_name(out.stem + "-dpx100.toml")
    return targets


def check_outputs(names: Sequence[str], out: str | Path, *,
                  protect: Sequence[str | Path | None] = (), force: bool = False) -> None:
    """Refuse, before a fit, files ``-o out`` would write that are not ``.toml``, are
    inputs (``protect``), directories, or exist without ``force``."""
    for target in output_targets(names, out).values():
        check_output(target, field="-o", force=force, suffix=".toml", inputs=protect)


def write_parameter_sets(result: CalibrationResult, pump: PumpParams, valve: ValveParams,
                         out: str | Path, *, protect: Sequence[str | Path | None] = (),
                         force: bool = False, date: str | None = None,
                         overrides: Any = None) -> list[Path]:
    """Write the calibrated parameter sets (:func:`output_targets`); returns the files.

    Each file is written beside its target as ``<name>.<pid>.part`` and checked by loading it;
    only when all are written and loaded are they renamed, so an error while writing leaves
    every target as it was (a rename itself failing after the first one would not).
    ``protect``: paths that must not be overwritten (the inputs); an existing file is
    replaced only with ``force``. ``overrides``: the scenario's
    :class:`twin.scenario.ParameterOverrides` the fit ran with, written into the files too."""
    date = date or _dt.date.today().isoformat()
    log_name = Path(result.source).name
    fitted = {n: (e.value, e.sigma) for n, e in result.estimates.items()}
    targets = output_targets(list(fitted), out)
    check_outputs(list(fitted), out, protect=protect, force=force)
    texts = {"pump": pump.source.text, "valve": valve.params.text}
    if overrides is not None:  # the scenario's values the fit ran with, written in first
        texts = {"pump": rewrite_values(texts["pump"], overrides.pump),
                 "valve": rewrite_values(texts["valve"], overrides.valve)}
    loaders = {"pump": load_pump, "valve": load_dpx100}
    with ExitStack() as renames:  # all files renamed at the end, or none
        for set_name, target in targets.items():
            tmp = renames.enter_context(written_atomically(target, replace=force))
            try:
                tmp.write_text(rewrite_parameters(texts[set_name], fitted, log_name, date,
                                                  set_name))
            except OSError as exc:
                raise TwinInputError(f"cannot write ({exc.strerror})", file=target) from None
            loaders[set_name](tmp)  # same format and schema as the bundled file
    result.files = [str(p) for p in targets.values()]
    return list(targets.values())


__all__ = ["FIT_CHANNELS", "CalibrationResult", "Estimate", "calibrate", "calibrated_source",
           "check_outputs", "output_targets", "parse_names", "rewrite_parameters", "rewrite_values",
           "write_parameter_sets"]
