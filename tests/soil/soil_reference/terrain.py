"""The soil surface along the digging plane, and the trench the bucket leaves in it.

A :class:`Terrain` is a height profile z(x) (m) on a uniform grid, linear between grid
nodes. x runs along the digging plane (away from the machine), z is up. Cutting lowers the
profile under the path of the bucket tip and it stays lowered for the rest of the run (soil
is only taken away here: what the bucket spills is accounted for by the fill, not put back).
Areas are integrated with the trapezoidal rule on the same grid, so the area a cut removes is
exactly the change of :meth:`Terrain.area`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from twin.errors import TwinInputError


class Terrain:
    """Piecewise-linear height profile on the grid x_i = x0 + i dx (state: it is cut in a run)."""

    def __init__(self, x0: float, dx: float, heights: ArrayLike) -> None:
        z = np.array(heights, dtype=float)
        if z.ndim != 1 or z.size < 2:
            raise TwinInputError("terrain needs at least two heights", field="terrain.heights",
                                 expected="a list of >= 2 heights")
        if not (math.isfinite(dx) and dx > 0.0):
            raise TwinInputError(f"grid step {dx!r}", field="terrain.dx", expected="a step > 0")
        if not (math.isfinite(x0) and np.all(np.isfinite(z))):
            raise TwinInputError("not finite", field="terrain", expected="finite x0 and heights")
        self.x0 = float(x0)
        self.dx = float(dx)
        self._z = z
        self._weights = np.full(z.size, self.dx)
        self._weights[[0, -1]] = 0.5 * self.dx
        self._last: tuple[float, float] | None = None
        self.removed_area = 0.0  # m^2 taken out by cuts so far

    @classmethod
    def flat(cls, x_min: float, x_max: float, dx: float = 0.01, z: float = 0.0) -> Terrain:
        """Level ground at height ``z`` (m) from ``x_min`` to ``x_max`` (m)."""
        if not x_max > x_min:
            raise TwinInputError("x_max <= x_min", field="terrain", expected="x_max > x_min")
        n = int(round((x_max - x_min) / dx)) + 1
        return cls(x_min, dx, np.full(n, float(z)))

    @classmethod
    def from_points(cls, x: ArrayLike, z: ArrayLike, dx: float = 0.01) -> Terrain:
        """A profile through the points (x, z) (m, x increasing), resampled on a grid of ``dx``."""
        xp = np.asarray(x, dtype=float)
        zp = np.asarray(z, dtype=float)
        if xp.ndim != 1 or xp.shape != zp.shape or xp.size < 2 or np.any(np.diff(xp) <= 0):
            raise TwinInputError("bad terrain points", field="terrain",
                                 expected="x strictly increasing, same length as z, >= 2 points")
        n = int(round((xp[-1] - xp[0]) / dx)) + 1
        grid = xp[0] + dx * np.arange(n)
        return cls(float(xp[0]), dx, np.interp(grid, xp, zp))

    @property
    def x(self) -> np.ndarray:
        """Grid abscissae (m), a new array."""
        return self.x0 + self.dx * np.arange(self._z.size)

    @property
    def heights(self) -> np.ndarray:
        """Grid heights (m), a copy."""
        return self._z.copy()

    def _cell(self, x: float) -> tuple[int, float]:
        s = (x - self.x0) / self.dx
        i = min(max(int(math.floor(s)), 0), self._z.size - 2)
        t = min(max(s - i, 0.0), 1.0)  # beyond the ends the end height is held
        return i, t

    def height(self, x: float) -> float:
        """Surface height (m) at ``x`` (m)."""
        i, t = self._cell(x)
        z0 = float(self._z[i])
        return z0 + t * (float(self._z[i + 1]) - z0)

    def slope(self, x: float) -> float:
        """Surface angle (rad, rising with x positive) of the segment under ``x``."""
        s = (x - self.x0) / self.dx
        if s < 0.0 or s > self._z.size - 1:
            return 0.0
        i, _ = self._cell(x)
        return math.atan((float(self._z[i + 1]) - float(self._z[i])) / self.dx)

    def surface_ahead(self, x: float, direction: float) -> tuple[float, float]:
        """Height (m) and angle (rad, rising with x) of the surface one grid step ahead of ``x``.

        The blade meets the soil in front of it, while the nodes at and behind the tip have
        already been cut down to the tip path: interpolating there would make the depth
        saw-tooth at the grid frequency, and a vertical plunge would look like a pit with
        vertical walls. So the height is read at x + dx (or x - dx) on the grid segment whose
        two nodes both lie strictly ahead of the tip. The height is continuous in x (when the
        tip crosses a node the segment changes where both give the same node height).
        Beyond the ends of the grid the end height is held, level.
        """
        n = self._z.size
        s = (x - self.x0) / self.dx
        if direction >= 0.0:
            j = int(math.floor(s + 1e-9)) + 1  # first node strictly ahead
            xa = s + 1.0
            i = j
        else:
            j = int(math.ceil(s - 1e-9)) - 1  # first node strictly ahead (lower x)
            xa = s - 1.0
            i = j - 1
        if i < 0 or i + 1 > n - 1:
            return self.height(self.x0 + xa * self.dx), 0.0
        z0, z1 = float(self._z[i]), float(self._z[i + 1])
        t = min(max(xa - i, 0.0), 1.0)
        return z0 + t * (z1 - z0), math.atan((z1 - z0) / self.dx)

    def area(self, z_ref: float = 0.0) -> float:
        """Integral of (z - z_ref) over the grid (m^2, trapezoidal rule)."""
        return float(np.dot(self._weights, self._z - z_ref))

    def break_path(self) -> None:
        """Forget the last tip position: the next cut starts a new path (no segment joined)."""
        self._last = None

    def cut(self, tip_x: float, tip_z: float) -> float:
        """Lower the profile to the tip path from the previous cut point to (tip_x, tip_z) (m).

        Every grid node the path passes over (ends included) is lowered to the path height
        there if the path is below it. Returns the cross-section area removed (m^2); times the
        bucket width it is the bank volume removed.
        """
        xa, za = self._last if self._last is not None else (tip_x, tip_z)
        self._last = (tip_x, tip_z)
        lo, hi = (xa, tip_x) if xa <= tip_x else (tip_x, xa)
        n = self._z.size
        i0 = max(int(math.ceil((lo - self.x0) / self.dx - 1e-9)), 0)
        i1 = min(int(math.floor((hi - self.x0) / self.dx + 1e-9)), n - 1)
        removed = 0.0
        span = tip_x - xa
        for i in range(i0, i1 + 1):
            xi = self.x0 + i * self.dx
            # a vertical move over a node: the lowest point of it counts
            zp = min(za, tip_z) if abs(span) < 1e-12 else za + (tip_z - za) * (xi - xa) / span
            zi = float(self._z[i])
            if zp < zi:
                removed += (zi - zp) * float(self._weights[i])
                self._z[i] = zp
        self.removed_area += removed
        return removed
