"""Trajectories through via points: quintic segments in joint, cylinder or bucket-tip space.

:class:`QuinticTrajectory` joins quintic segments (eq. 4.8) through via points at given
times. Position, velocity and acceleration are continuous at the via points: velocities
there are given, or chosen by the usual heuristic (zero where the motion reverses, else the
mean of the two adjacent mean slopes; Biagiotti & Melchiorri 2008, ch. 4), accelerations are
given or zero. With two points and no velocities it is the thesis' rest-to-rest quintic
(eqs. 4.9-4.11).

Tip-space motion needs the machine's inverse kinematics; it is passed in as a callable
``ik(x, z, bucket_angle) -> joint or cylinder values`` so that this package does not depend
on the mechanics. :class:`TipSpaceTrajectory` follows the quintic in tip space exactly and
maps it through the IK at every evaluation; :func:`joint_trajectory_via_ik` maps only the via
points and interpolates in joint space.
"""

from __future__ import annotations

import bisect
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from twin.errors import TwinInputError
from twin.motion.quintic import evaluate_coefficients, quintic_coefficients

#: ik(x [m], z [m], bucket_angle [rad]) -> joint angles [rad] or cylinder lengths [m]
IKFunction = Callable[[float, float, float], Sequence[float]]


def _as_points(values: ArrayLike, name: str, n_points: int | None = None) -> np.ndarray:
    try:
        arr = np.array(values, dtype=float)
    except (TypeError, ValueError):
        raise TwinInputError("not numbers", field=name, expected="a list of numbers") from None
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise TwinInputError(f"shape {arr.shape}", field=name,
                             expected="one value or one list of values per via point")
    if n_points is not None and arr.shape[0] != n_points:
        raise TwinInputError(f"{arr.shape[0]} rows for {n_points} via points", field=name,
                             expected="one row per via point")
    if not np.all(np.isfinite(arr)):
        raise TwinInputError("not finite", field=name, expected="finite values")
    return arr


def heuristic_via_velocities(times: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Velocities at the via points (first and last zero).

    At an inner point: zero if the mean slopes of the two adjacent segments differ in sign
    (the motion reverses there), else their mean (Biagiotti & Melchiorri 2008, ch. 4).
    """
    slopes = np.diff(points, axis=0) / np.diff(times)[:, None]
    vel = np.zeros_like(points)
    left, right = slopes[:-1], slopes[1:]
    same = np.sign(left) == np.sign(right)
    vel[1:-1] = np.where(same, 0.5 * (left + right), 0.0)
    return vel


class QuinticTrajectory:
    """Vector-valued quintic spline through via points (fixed once built).

    times (s), strictly increasing, one per via point; points shape (n_points, n_dims) or
    (n_points,); velocities / accelerations optional, same shape (units per s, per s^2).
    ``via_velocities``: "heuristic" (default) or "zero" for the inner points when
    ``velocities`` is not given (end velocities are then zero). Outside [t_start, t_end] the
    end point is held at rest.
    """

    def __init__(self, times: ArrayLike, points: ArrayLike, velocities: ArrayLike | None = None,
                 accelerations: ArrayLike | None = None, via_velocities: str = "heuristic",
                 ) -> None:
        t = _as_points(times, "trajectory.times")[:, 0]
        if t.size < 2:
            raise TwinInputError(f"{t.size} via point", field="trajectory.times",
                                 expected="at least two via points")
        if np.any(np.diff(t) <= 0.0):
            i = int(np.argmax(np.diff(t) <= 0.0))
            raise TwinInputError(f"time {t[i + 1]:g} s does not follow {t[i]:g} s",
                                 field="trajectory.times", expected="strictly increasing times")
        p = _as_points(points, "trajectory.points", t.size)
        if velocities is not None:
            v = _as_points(velocities, "trajectory.velocities", t.size)
        elif via_velocities == "heuristic":
            v = heuristic_via_velocities(t, p)
        elif via_velocities == "zero":
            v = np.zeros_like(p)
        else:
            raise TwinInputError(f"via_velocities {via_velocities!r}",
                                 field="trajectory.via_velocities",
                                 expected="'heuristic' or 'zero'")
        a = (np.zeros_like(p) if accelerations is None
             else _as_points(accelerations, "trajectory.accelerations", t.size))
        for arr, name in ((v, "velocities"), (a, "accelerations")):
            if arr.shape != p.shape:
                raise TwinInputError(f"shape {arr.shape}, points {p.shape}",
                                     field=f"trajectory.{name}", expected="the shape of points")
        self.times = t
        self.points = p
        self.velocities = v
        self.accelerations = a
        self._t_list = t.tolist()
        self._coeffs = [quintic_coefficients(p[k], p[k + 1], t[k + 1] - t[k], v[k], v[k + 1],
                                             a[k], a[k + 1]) for k in range(t.size - 1)]
        self._rest = np.zeros(p.shape[1])
        # per segment, per coordinate: a0..a5 as Python floats (position())
        self._coeff_lists = [c.T.tolist() for c in self._coeffs]

    @property
    def n_dims(self) -> int:
        return self.points.shape[1]

    @property
    def t_start(self) -> float:
        return self._t_list[0]

    @property
    def t_end(self) -> float:
        return self._t_list[-1]

    @property
    def duration(self) -> float:
        return self._t_list[-1] - self._t_list[0]

    @property
    def segment_durations(self) -> np.ndarray:
        """Duration of each segment (s)."""
        return np.diff(self.times)

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(position, velocity, acceleration) at time ``t`` (s), each of shape (n_dims,)."""
        tl = self._t_list
        if t <= tl[0]:
            return self.points[0].copy(), self._rest.copy(), self._rest.copy()
        if t >= tl[-1]:
            return self.points[-1].copy(), self._rest.copy(), self._rest.copy()
        k = bisect.bisect_right(tl, t) - 1
        return evaluate_coefficients(self._coeffs[k], t - tl[k])

    def position(self, t: float, dims: int | None = None) -> list[float]:
        """``evaluate(t)[0][:dims]`` to the bit, as Python floats: eq. 4.8 in Horner form with
        the operations of :func:`twin.motion.quintic.evaluate_coefficients`, position alone
        (~1.5 us a call where ``evaluate`` takes ~20: the run's recorder calls it at every
        1 ms sample). Held at the end points outside [t_start, t_end]."""
        tl = self._t_list
        if t <= tl[0]:
            return self.points[0, :dims].tolist()
        if t >= tl[-1]:
            return self.points[-1, :dims].tolist()
        k = bisect.bisect_right(tl, t) - 1
        h = t - tl[k]
        return [c0 + h * (c1 + h * (c2 + h * (c3 + h * (c4 + h * c5))))
                for c0, c1, c2, c3, c4, c5 in self._coeff_lists[k][:dims]]

    def sample(self, ts: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Arrays (len(ts), n_dims) of position, velocity and acceleration at times ``ts``."""
        rows = [self.evaluate(float(t)) for t in np.asarray(ts, dtype=float).ravel()]
        return tuple(np.array([r[i] for r in rows]) for i in range(3))  # type: ignore[return-value]


class TipSpaceTrajectory:
    """A bucket-tip quintic (x [m], z [m], bucket angle [rad]) mapped through the IK.

    The tip follows ``tip`` exactly. Joint (or cylinder) velocity and acceleration follow by
    the chain rule with directional finite differences of the IK along the tip motion::

        q'  = D_v ik                          (v = tip velocity)
        q'' = D_a ik + D_vv ik                (a = tip acceleration)

    with central differences of step ``h`` (s) along v and a: error O(h^2), exact zero where
    the tip is at rest. The IK may raise for unreachable points; the error propagates.
    """

    def __init__(self, tip: QuinticTrajectory, ik: IKFunction, h: float = 1e-3) -> None:
        if tip.n_dims != 3:
            raise TwinInputError(f"{tip.n_dims} values per tip point", field="trajectory.points",
                                 expected="x, z and bucket angle per via point")
        self.tip = tip
        self.ik = ik
        self.h = float(h)

    def _q(self, p: np.ndarray) -> np.ndarray:
        return np.asarray(self.ik(float(p[0]), float(p[1]), float(p[2])), dtype=float)

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, q', q'') at time ``t`` (s) in the IK's output space."""
        p, v, a = self.tip.evaluate(t)
        h = self.h
        q = self._q(p)
        q_vp, q_vm = self._q(p + h * v), self._q(p - h * v)
        q_ap, q_am = self._q(p + h * a), self._q(p - h * a)
        qd = (q_vp - q_vm) / (2.0 * h)
        qdd = (q_ap - q_am) / (2.0 * h) + (q_vp - 2.0 * q + q_vm) / (h * h)
        return q, qd, qdd

    def evaluate_tip(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The tip-space (position, velocity, acceleration) at ``t``."""
        return self.tip.evaluate(t)


def joint_trajectory_via_ik(times: ArrayLike, tip_points: ArrayLike, ik: IKFunction,
                            via_velocities: str = "heuristic") -> QuinticTrajectory:
    """A joint-space (or cylinder-space) quintic through the IK of tip via points.

    Only the via points are mapped (tip_points rows: x [m], z [m], bucket angle [rad]); the
    tip moves on a curve between them, not a straight line.
    """
    tips = _as_points(tip_points, "trajectory.points")
    if tips.shape[1] != 3:
        raise TwinInputError(f"{tips.shape[1]} values per tip point", field="trajectory.points",
                             expected="x, z and bucket angle per via point")
    q = np.array([np.asarray(ik(*map(float, row)), dtype=float) for row in tips])
    return QuinticTrajectory(times, q, via_velocities=via_velocities)
