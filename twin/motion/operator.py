"""Operators: what turns a plan into valve commands, every macro step.

Two kinds (scenario ``operator.kind``):

* :class:`ValveTableOperator` plays open-loop valve-opening tables (thesis Table 7.10):
  the signed spool opening of each function, piecewise linear in time.
* :class:`TrackingOperator` follows a trajectory of cylinder lengths (planned in joint,
  cylinder or bucket-tip space and mapped to cylinder lengths): a feedforward from the
  valve's flow gain — the spool opening whose meter-in area passes the flow the planned
  speed needs at the load-sensing margin, Q = Cd A(x) sqrt(2 Δp_margin / ρ) (eq. 2.10) —
  plus proportional feedback on the length error, like an operator correcting by eye.

Both return signed spool strokes as fractions of the full stroke in [-1, 1] (+ extends the
cylinder). The pilot pressure follows from the valve: :func:`twin.cosim.pilot_pressures`.
The pilot limit (0–50 bar on the DPX 100, thesis §3.4.1) caps the stroke an operator can ask.
"""

from __future__ import annotations

import bisect
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

#: trajectory(t) -> (lengths m, speeds m/s), one entry per function
LengthPlan = Callable[[float], tuple[np.ndarray, np.ndarray]]


class ValveTableOperator:
    """Signed spool openings from tables of (time s, opening fraction) per function."""

    def __init__(self, functions: Sequence[str],
                 tables: Mapping[str, tuple[Sequence[float], Sequence[float]]]) -> None:
        self.functions = tuple(functions)
        self._tables = []
        for name in self.functions:
            t, o = tables.get(name, ([0.0, 1.0], [0.0, 0.0]))
            # plain float lists: bisect on a short list is ~3x cheaper than numpy per step
            self._tables.append(([float(v) for v in t], [float(v) for v in o]))

    def new_state(self) -> None:
        return None

    def command(self, t: float, lengths: np.ndarray, speeds: np.ndarray,
                state: None = None) -> np.ndarray:
        out = np.empty(len(self._tables))
        for i, (tt, oo) in enumerate(self._tables):
            out[i] = _table_value(t, tt, oo)
        return out


def _table_value(t: float, tt: Sequence[float], oo: Sequence[float]) -> float:
    """Piecewise linear; at a repeated time (a step) the later value holds from then on."""
    if t <= tt[0]:
        return oo[0]
    if t >= tt[-1]:
        return oo[-1]
    i = bisect.bisect_right(tt, t)
    t0, t1 = tt[i - 1], tt[i]
    if t1 <= t0:
        return oo[i]
    return oo[i - 1] + (oo[i] - oo[i - 1]) * (t - t0) / (t1 - t0)


@dataclass(frozen=True)
class FlowGain:
    """The valve's flow gain: stroke fraction that meters a flow at the LS margin.

    ``area_x`` (m, increasing) and ``area`` (m², non-decreasing) are the meter-in area curve
    of the main spool (thesis Fig. 3.17), ``stroke`` the full stroke (m), ``margin`` the
    pressure drop the compensators hold across the meter-in edge (Pa), ``cd`` the discharge
    coefficient and ``rho`` the oil density.
    """

    area_x: np.ndarray
    area: np.ndarray
    stroke: float
    margin: float
    cd: float
    rho: float

    def __post_init__(self) -> None:
        # the increasing part of the table, inverted once (called every step)
        keep = np.concatenate(([True], np.diff(self.area) > 0))
        object.__setattr__(self, "_a_inc", np.asarray(self.area, float)[keep])
        object.__setattr__(self, "_x_inc", np.asarray(self.area_x, float)[keep])
        object.__setattr__(self, "_q_per_area", self.cd * float(np.sqrt(2.0 * self.margin
                                                                         / self.rho)))

        # the same tables as Python float lists: the operator calls this at every macro
        # step for every function, and a scalar np.interp costs ~5 us of call overhead
        object.__setattr__(self, "_a_list", self._a_inc.tolist())
        object.__setattr__(self, "_x_list", self._x_inc.tolist())

    def flow_at(self, fraction: float) -> float:
        """Flow (m³/s) the meter-in edge passes at the LS margin with the spool at
        ``fraction`` of its full stroke (eq. 2.10 on the area curve)."""
        return float(np.interp(fraction * self.stroke, self.area_x, self.area)) * self._q_per_area

    @property
    def max_fraction(self) -> float:
        """The largest stroke fraction :meth:`stroke_fraction` gives: where the meter-in area
        stops growing (0.879 of the DPX 100's 6.6 mm), or the full stroke."""
        return min(max(self._x_list[-1] / self.stroke, 0.0), 1.0)

    def stroke_fraction(self, q: float) -> float:
        """|stroke| / full stroke for a flow |q| (m³/s), clamped to [0, 1]."""
        a_needed = abs(q) / self._q_per_area
        a_inc, x_inc = self._a_list, self._x_list
        if a_needed <= a_inc[0]:
            x = x_inc[0]
        elif a_needed >= a_inc[-1]:
            x = x_inc[-1]
        else:
            x = interp_inside(a_needed, a_inc, x_inc)
        return min(max(x / self.stroke, 0.0), 1.0)


def interp_inside(x: float, xp: Sequence[float], fp: Sequence[float]) -> float:
    """``np.interp(x, xp, fp)`` for one x with xp[0] < x < xp[-1] (xp strictly increasing),
    with numpy's own operations (slope (fp[j+1] - fp[j]) / (xp[j+1] - xp[j]) times
    (x - xp[j]) plus fp[j]; fp[j] itself on a node), so the same value to the bit, in Python
    floats (tests/cosim/test_tracking.py compares the two)."""
    if x != x:  # NaN (np.interp gives NaN)
        return x
    j = bisect.bisect_right(xp, x) - 1
    if xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    return slope * (x - xp[j]) + fp[j]


@dataclass
class TrackingState:
    """What the operator remembers: the integral of the length error (m s), the time and the
    lever positions."""

    integral: np.ndarray
    t: float = 0.0
    lever: np.ndarray | None = None  # the filtered lever positions (stroke fractions)


class TrackingOperator:
    """Follows planned cylinder lengths: flow-gain feedforward + PI feedback on the length.

    The integral term removes the steady lag that the feedforward leaves where the valve's
    real flow differs from its nominal flow gain (overrunning loads metered out, flow
    sharing under saturation), as an operator's eye-hand loop does. It stops growing while
    a lever is at its limit and the error would push it further (conditional integration):
    the spool cannot open more, and an integral that grew on regardless made the bucket
    overrun the dump of the dig cycles by ~9 deg once the plan slowed.

    The lever follows the command through the hand (neuromuscular) lag ``hand_time_constant``
    (s), T_N of McRuer's operator Y_p = K e^(-tau s) / (T_N s + 1): the correction is
    attenuated at the boom's 2-3 Hz oil-column mode (|1 / (j w T_N + 1)| = 0.47 at 2.5 Hz
    for 0.12 s). The feedforward is the planned speed read ``anticipation_s`` (s) ahead: the
    operator knows the motion he wants and leads it by his own hand lag (precognitive
    control), so the lag does not make the planned motion late.

    ``rate_gains`` (one per function, None: none): feedback on the speed error, the lead an
    operator adds on a function that behaves as an inertia (McRuer's crossover model: lead
    for a K/s^2 plant). The swing is one: braking it, the meter-out edge and not the
    meter-in sets its speed, so a lever placed from the meter-in flow gain lets it overrun.
    """

    def __init__(self, functions: Sequence[str], plan: LengthPlan, gains: Sequence[FlowGain],
                 area_head: Sequence[float], area_rod: Sequence[float],
                 feedback_gain_1_s: float, max_fraction: float = 1.0,
                 v_deadband: float = 2e-3, integral_gain_1_s2: float | None = None,
                 integral_limit: float = 0.05, hand_time_constant: float = 0.08,
                 anticipation_s: float = 0.0, rate_gains: Sequence[float] | None = None
                 ) -> None:
        self.functions = tuple(functions)
        self.plan = plan
        self.gains = tuple(gains)
        self.area_head = np.asarray(area_head, float)
        self.area_rod = np.asarray(area_rod, float)
        self.k = float(feedback_gain_1_s)
        self.max_fraction = float(max_fraction)
        self.v_deadband = float(v_deadband)  # m/s: below it the operator holds the lever centred
        # default integral gain k^2/4: the PI loop critically damped on a pure integrator
        self.ki = 0.25 * self.k ** 2 if integral_gain_1_s2 is None else float(integral_gain_1_s2)
        self.integral_limit = float(integral_limit)  # m s: anti wind-up
        # s: the operator's hand moves the lever with a lag; without it the correction
        # flips the spool faster than the boom's oil column can follow
        self.hand_tau = float(hand_time_constant)
        self.anticipation = float(anticipation_s)  # s: feedforward read ahead on the plan
        self.rate_gains = None if rate_gains is None else [float(g) for g in rate_gains]
        self._area_head, self._area_rod = self.area_head.tolist(), self.area_rod.tolist()
        #: the largest |stroke fraction| of each lever: the pilot limit or the flow gain's
        self.lever_limits = [min(g.max_fraction, self.max_fraction) for g in self.gains]
        # a plan that gives float lists itself (twin.cosim.TipPlan: lists, speeds) saves
        # the arrays and their conversion back at every step; any other plan is converted
        self._plan_lists = getattr(plan, "lists", None) or self._lists_of_plan
        self._plan_speeds = getattr(plan, "speeds", None) or (lambda t: self._lists_of_plan(t)[1])

    def _lists_of_plan(self, t: float) -> tuple[list[float], list[float]]:
        pos, vel = self.plan(t)
        return np.asarray(pos, float).tolist(), np.asarray(vel, float).tolist()

    def new_state(self) -> TrackingState:
        return TrackingState(np.zeros(len(self.functions)))

    def command(self, t: float, lengths: np.ndarray, speeds: np.ndarray,
                state: TrackingState | None = None) -> np.ndarray:
        # Python floats throughout (three functions: numpy's per-call overhead on 3-vectors
        # was most of this method's ~50 us); every operation is the one numpy did element
        # by element, so the command is the same to the bit
        l_ref, v_ref = self._plan_lists(t)
        if self.anticipation > 0.0:  # the planned speed a moment ahead, the lengths now
            v_ref = self._plan_speeds(t + self.anticipation)
        err = [r - x for r, x in zip(l_ref, lengths.tolist(), strict=True)]
        k = self.k
        v_cmd = [v + k * e for v, e in zip(v_ref, err, strict=True)]
        if self.rate_gains is not None:  # the lead: less lever when running ahead
            v_cmd = [c - g * (v - r) for c, g, v, r in
                     zip(v_cmd, self.rate_gains, speeds.tolist(), v_ref, strict=True)]
        if state is None:
            out = [self._stroke(i, v) for i, v in enumerate(v_cmd)]
        else:
            dt = max(t - state.t, 0.0)
            out, integral = self._with_integral(v_cmd, err, state.integral.tolist(), dt)
            state.integral = np.array(integral)
            state.t = t
        if state is not None and self.hand_tau > 0.0:
            # forward Euler of T_N dx/dt = u - x (dt << T_N at the 1 ms macro step)
            if state.lever is not None:
                gain = min(dt / self.hand_tau, 1.0)
                out = [x + gain * (o - x) for x, o in zip(state.lever.tolist(), out, strict=True)]
            state.lever = np.array(out)
        return np.array(out)

    def _with_integral(self, v_cmd: list[float], err: list[float], before: list[float],
                       dt: float) -> tuple[list[float], list[float]]:
        """Strokes with the integral term, and the integral (m s) after ``dt`` (s): it grows
        by err dt within +-integral_limit, unless that lever is then at its limit with the
        error pushing it further (conditional integration: it keeps its value)."""
        lim, ki = self.integral_limit, self.ki
        out, integral = [], []
        for i, (v, e, i0) in enumerate(zip(v_cmd, err, before, strict=True)):
            # np.clip(a, lo, hi) is min(max(a, lo), hi), NaN passed on as by max(nan, lo)
            i1 = min(max(i0 + e * dt, -lim), lim)
            stroke = self._stroke(i, v + ki * i1)
            if abs(stroke) >= self.lever_limits[i] and e * stroke > 0.0:
                i1 = i0
                stroke = self._stroke(i, v + ki * i1)
            out.append(stroke)
            integral.append(i1)
        return out, integral

    def _stroke(self, i: int, v: float) -> float:
        """Signed stroke fraction of function ``i`` for a commanded speed ``v`` (m/s)."""
        if abs(v) < self.v_deadband:  # hold still: no chatter through the spool overlap
            return 0.0
        # extending fills the head side, retracting fills the rod side
        q = v * (self._area_head[i] if v >= 0 else self._area_rod[i])
        frac = self.gains[i].stroke_fraction(q)
        sign = 1.0 if v > 0.0 else -1.0 if v < 0.0 else v  # np.sign: NaN stays NaN
        return sign * min(frac, self.max_fraction)


@dataclass(frozen=True)
class PlanExcess:
    """A stretch of a plan that asks more oil than the machine can give (SI): ``function``
    (a section, or "pump" for the sum of them), the stretch ``t_start_s``..``t_end_s``, and
    at its worst instant ``t_peak_s`` the flow asked and the flow within reach (m³/s)."""

    function: str
    t_start_s: float
    t_end_s: float
    t_peak_s: float
    asked_m3_s: float
    reach_m3_s: float


def plan_excesses(op: TrackingOperator, t_start_s: float, t_end_s: float,
                  pump_flow_m3_s: float | None = None, step_s: float = 0.01
                  ) -> list[PlanExcess]:
    """Where the planned speeds need more flow than a section gives with its lever at the
    limit (at the LS margin, eq. 2.10), or, with ``pump_flow_m3_s`` (the pump at full
    displacement), more than the pump gives in all (the sections then share it, §3.3.3, and
    every function falls behind). The operator cannot follow the plan there: it lags, and
    its feedback catches up afterwards. A load that overruns (the arm falling outwards)
    moves as fast as its meter-out edge lets it, on oil the pump need not give, so such a
    stretch may still be followed. Sampled every ``step_s`` (s) from ``t_start_s`` to
    ``t_end_s`` (the plan's via points)."""
    times = np.arange(t_start_s, t_end_s + 0.5 * step_s, step_s)
    speeds = np.array([np.asarray(op.plan(float(t))[1], float) for t in times])
    flows = np.abs(np.where(speeds >= 0, speeds * op.area_head, -speeds * op.area_rod))
    out = []
    for i, name in enumerate(op.functions):
        reach = op.gains[i].flow_at(op.lever_limits[i])
        out += _stretches(name, times, flows[:, i], reach)
    if pump_flow_m3_s is not None:
        out += _stretches("pump", times, flows.sum(axis=1), pump_flow_m3_s)
    return sorted(out, key=lambda e: e.t_start_s)


def _stretches(name: str, times: np.ndarray, asked: np.ndarray, reach: float
               ) -> list[PlanExcess]:
    """The stretches of ``times`` where ``asked`` exceeds ``reach`` (m³/s)."""
    over = asked > reach
    out = []
    k = 0
    while k < len(times):
        if not over[k]:
            k += 1
            continue
        j = k
        while j + 1 < len(times) and over[j + 1]:
            j += 1
        peak = k + int(np.argmax(asked[k:j + 1]))
        out.append(PlanExcess(name, float(times[k]), float(times[j]), float(times[peak]),
                              float(asked[peak]), float(reach)))
        k = j + 1
    return out
