"""Reece's fundamental earthmoving equation on a flat wedge (thesis Part 1 §4.3).

The thesis prints only the symbols of eqs. 4.1-4.7; the equations used here are the standard
published forms:

* eq. 4.1, force of the blade on the soil wedge (Reece 1964, Proc. IMechE 179(3F);
  McKyes 1985, "Soil Cutting and Tillage", ch. 4)::

      P = w (gamma d^2 N_gamma + c d N_c + c_a d N_a + q d N_q)

  with ``gamma`` the unit weight (the thesis' gamma g, N/m^3), ``d`` the depth perpendicular
  to the soil surface, ``w`` the width and ``q`` a surcharge pressure on the soil surface
  above the wedge.
* eqs. 4.2-4.4, the N-factors for rake angle rho and failure-plane angle beta (both from the
  soil surface), in McKyes' form (McKyes 1985 ch. 4)::

      D       = cos(rho + delta) + sin(rho + delta) cot(beta + phi)
      N_gamma = (cot rho + cot beta) / (2 D)
      N_c     = (1 + cot beta cot(beta + phi)) / D
      N_a     = (1 - cot rho cot(beta + phi)) / D
      N_q     = (cot rho + cot beta) / D

  A terrain slope alpha (surface rising in the direction of travel) tilts gravity in the
  wedge's frame; solving the same force balance with tilted gravity multiplies the weight
  and surcharge terms by ``S = cos alpha + sin alpha cot(beta + phi)``, the factor of
  Luengo, Singh & Cannon (IROS 1998) in their N_w and N_q. S = 1 on level ground.
* the failure angle beta is the one that minimises P (McKyes' trial wedges) on the
  admissible interval. P / (w d) is a ratio of a quadratic to a linear polynomial in
  u = cot beta, so the minimum is in closed form (one square root, :class:`WedgeSolver`).
  Until revision 53fcee2 it was searched numerically (9 trial wedges, then Brent's method to
  1e-8 rad); with McKyes' unbounded blade (below) the forces of the two agree to 1.5e-15 of
  the largest force over the recorded dig cycles and to 3e-13 relative at worst over 20 000
  random wedges (tests/soil).
  Eq. 4.5 ("the critical value of the cutting angle", formula not printed) is read as the
  classical Rankine failure angle beta = 45 deg - phi/2, which the minimum is for a smooth
  vertical blade in cohesionless soil.
* eqs. 4.6-4.7, the components of the blade force in the terrain frame (McKyes 1985
  ch. 4, force balance of the wedge): P acts at delta from the blade normal; the adhesion
  force ``C_a = c_a w d / sin rho`` acts along the blade::

      H = P sin(rho + delta) + C_a cos rho       (along the direction of travel)
      V = P cos(rho + delta) - C_a sin rho       (along the outward surface normal)

  H and V are the forces of the blade ON the soil; the soil pushes the bucket with -H, -V.
* a finite blade (this project's addition): McKyes' blade is as long as the wedge's face,
  d / sin rho, which grows without bound as the blade lies flat. A bucket's blade is L long
  (``BucketGeometry.blade_length``), so the adhesion acts over min(d / sin rho, L):
  ``C_a = c_a w min(d / sin rho, L)``, entered in eqs. 4.1-4.7 and in the minimisation as
  the equivalent c_a' = c_a min(1, L sin rho / d) (:meth:`WedgeSolver.effective_adhesion`).
  Only the adhesion is bounded: the wedge, and with it the normal force P and its friction,
  keeps McKyes' geometry (at 0.5 m and 5 deg a 5.7 m face), which the rake clamp limits.

Everything here is a pure function of floats (no arrays per call; :class:`WedgeSolver` only
holds a soil's constants), cheap enough to run at every 1 ms step of the co-simulation.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

from twin.soil.properties import SoilProperties

DEG = math.pi / 180.0
#: failure-plane search interval:
#: beta in [BETA_MIN, min(BETA_MAX, pi - rho - delta - phi - BETA_MARGIN)]
BETA_MIN = 1.0 * DEG
BETA_MAX = 89.0 * DEG
BETA_MARGIN = 1.0 * DEG
#: narrowest search interval kept; it bounds the largest admissible rake (see max_rake)
BETA_SPAN_MIN = 3.0 * DEG
#: smallest rake angle used: cot(rho) grows without bound as the blade lies flat
RAKE_MIN = 5.0 * DEG
#: terrain slopes beyond this are clamped (steeper faces are not stable in any soil here)
SLOPE_MAX = 45.0 * DEG


class NFactors(NamedTuple):
    """McKyes' N-factors (-) at one (rake, beta) and the slope factor S (-)."""

    n_gamma: float
    n_c: float
    n_a: float
    n_q: float
    slope_factor: float


class WedgeForce(NamedTuple):
    """The wedge solution at one depth and rake (SI units).

    force: P (N), resultant of normal pressure and friction of the blade on the soil
    (eq. 4.1); adhesion_force: C_a = c_a w min(d / sin rho, L) (N) along the blade;
    horizontal, vertical: H and V (N) of eqs. 4.6-4.7, force of the blade on the soil in the
    terrain frame (along the travel direction, along the outward normal). beta: failure
    angle (rad); depth (m); rake (rad, the value used after clamping); width (m); surcharge
    q (Pa); slope alpha (rad).

    Immutable; a named tuple rather than a frozen dataclass because one is built at every
    1 ms step in the soil (built positionally: 0.4 us, a 15-field frozen dataclass 2.1 us).
    """

    force: float
    adhesion_force: float
    horizontal: float
    vertical: float
    beta: float
    n_gamma: float
    n_c: float
    n_a: float
    n_q: float
    slope_factor: float
    depth: float
    rake: float
    width: float
    surcharge: float
    slope: float

    @property
    def magnitude(self) -> float:
        """|(H, V)| (N): the total soil-tool force, adhesion included."""
        return math.hypot(self.horizontal, self.vertical)


def n_factors(rake: float, beta: float, phi: float, delta: float,
              slope: float = 0.0) -> NFactors:
    """Eqs. 4.2-4.4 (McKyes' form) at rake ``rake`` and failure angle ``beta`` (rad)."""
    return NFactors(*_n_factor_values(rake, beta, phi, delta, slope))


def _n_factor_values(rake: float, beta: float, phi: float, delta: float,
                     slope: float) -> tuple[float, float, float, float, float]:
    """(N_gamma, N_c, N_a, N_q, S) of :func:`n_factors` as a plain tuple (no object per call)."""
    cot_bp = 1.0 / math.tan(beta + phi)
    cot_r = 1.0 / math.tan(rake)
    cot_b = 1.0 / math.tan(beta)
    d = math.cos(rake + delta) + math.sin(rake + delta) * cot_bp
    return ((cot_r + cot_b) / (2.0 * d), (1.0 + cot_b * cot_bp) / d, (1.0 - cot_r * cot_bp) / d,
            (cot_r + cot_b) / d, math.cos(slope) + math.sin(slope) * cot_bp)


def rankine_failure_angle(phi: float) -> float:
    """Eq. 4.5 as read here: the failure-plane angle pi/4 - phi/2 (rad) of Rankine's passive case.

    It is the exact minimiser of the wedge force for a smooth (delta = 0) vertical blade in
    cohesionless soil; the wedge search reproduces it (tests).
    """
    return 0.25 * math.pi - 0.5 * phi


def max_rake(phi: float, delta: float) -> float:
    """Largest rake (rad) for which a failure wedge exists (rho + delta + beta + phi < pi)."""
    return math.pi - phi - delta - BETA_MARGIN - BETA_MIN - BETA_SPAN_MIN


def clamp_rake(rake: float, phi: float, delta: float) -> float:
    """Rake limited to [RAKE_MIN, max_rake]: the wedge theory's domain (saturation outside)."""
    return min(max(rake, RAKE_MIN), max_rake(phi, delta))


def beta_interval(rake: float, phi: float, delta: float) -> tuple[float, float]:
    """Search interval of the failure angle (rad) for an admissible rake."""
    hi = min(BETA_MAX, math.pi - rake - delta - phi - BETA_MARGIN)
    return BETA_MIN, hi


class WedgeSolver:
    """Reece's wedge (eqs. 4.1-4.7) for one soil: what depends on the soil alone computed once.

    A fixed description (no run state). :func:`wedge_force` and :func:`failure_angle` use one
    per soil (cached); a caller solving many wedges in one soil may hold its own.

    The failure angle in closed form. With u = cot beta and
    cot(beta + phi) = (u cos phi - sin phi) / (u sin phi + cos phi), multiplying the
    numerator and D of McKyes' form (eqs. 4.1-4.4) by u sin phi + cos phi (> 0 on the
    admissible interval, beta + phi < pi) makes the force a quadratic over a linear
    polynomial in u::

        P / (w d) = (A u^2 + B u + C) / (D u + E)
        A = K sin(phi + alpha) + c cos phi
        B = K (cos(phi + alpha) + cot rho sin(phi + alpha)) + c_a (sin phi - cot rho cos phi)
        C = K cot rho cos(phi + alpha) + c cos phi + c_a (cos phi + cot rho sin phi)
        D = sin(rho + delta + phi),  E = cos(rho + delta + phi)

    with c_a the blade's adhesion of :meth:`effective_adhesion` and K = gamma d / 2 + q (the
    two terms sharing N_q; the weight term
    K (cot rho + u)(sin(phi + alpha) u + cos(phi + alpha)) carries the slope factor S, the
    cohesion term is c cos phi (1 + u^2) = c cos phi / sin^2 beta as in the sine form of the
    force balance). With y = D u + E (> 0: sin(rho + delta + beta + phi) / sin beta),
    polynomial division gives P / (w d) = (A / D^2) y + const + R / y with
    R = (A E^2 - B E D + C D^2) / D^2. For A > 0 and R > 0 it is convex in y, least at
    y* = sqrt(R D^2 / A); u is monotone in y, so u* = (y* - E) / D clamped to the admissible
    interval is the constrained minimum. Otherwise it is monotone or concave in y > 0 and the
    minimum is at the end of the interval with the lower force.
    """

    __slots__ = ("soil", "_phi", "_delta", "_cos_phi", "_sin_phi", "_rake_max", "_u_max",
                 "_half_gamma", "_c_cos", "_adhesion")

    def __init__(self, soil: SoilProperties) -> None:
        self.soil = soil
        self._phi, self._delta = soil.friction_angle, soil.interface_friction_angle
        self._cos_phi, self._sin_phi = math.cos(self._phi), math.sin(self._phi)
        self._rake_max = max_rake(self._phi, self._delta)
        self._u_max = 1.0 / math.tan(BETA_MIN)  # cot of the smallest failure angle
        self._half_gamma = 0.5 * soil.unit_weight
        self._c_cos = soil.cohesion * self._cos_phi
        self._adhesion = soil.adhesion

    def cot_failure_angle(self, depth: float, rake: float, surcharge: float = 0.0,
                          slope: float = 0.0, blade_length: float = math.inf) -> float:
        """cot beta (-) of the minimum-force wedge; ``rake`` (rad) must be admissible."""
        ca = self.effective_adhesion(depth, math.sin(rake), blade_length)
        return self._cot_beta(depth, rake, 1.0 / math.tan(rake), surcharge, slope, ca)

    def effective_adhesion(self, depth: float, sin_rake: float, blade_length: float) -> float:
        """Soil-tool adhesion (Pa) to put in eq. 4.1 for a blade of ``blade_length`` (m).

        McKyes' N_a spreads c_a over the wedge's whole blade face, d / sin(rho) long, which
        grows without bound as the blade lies flat (2.3 m at 0.2 m depth and 5 deg). A real
        blade is only ``blade_length`` long: the adhesion force c_a w min(d / sin rho, L) is
        written as an equivalent c_a' = c_a min(1, L sin(rho) / d) over d / sin(rho).
        """
        if depth <= 0.0 or blade_length * sin_rake >= depth:
            return self._adhesion
        return self._adhesion * blade_length * sin_rake / depth

    def _cot_beta(self, depth: float, rake: float, cot_r: float, surcharge: float,
                  slope: float, ca: float) -> float:
        """cot beta of the minimum (class docstring); cot_r = cot rake, passed to share it;
        ca: the adhesion (Pa) of :meth:`effective_adhesion`."""
        k = self._half_gamma * max(depth, 1e-6) + surcharge  # defined in the limit d -> 0 too
        cos_phi, sin_phi, c_cos = self._cos_phi, self._sin_phi, self._c_cos
        cos_pa, sin_pa = math.cos(self._phi + slope), math.sin(self._phi + slope)
        A = k * sin_pa + c_cos
        B = k * (cos_pa + cot_r * sin_pa) + ca * (sin_phi - cot_r * cos_phi)
        C = k * cot_r * cos_pa + c_cos + ca * (cos_phi + cot_r * sin_phi)
        rdp = rake + self._delta + self._phi
        D, E = math.sin(rdp), math.cos(rdp)
        # the admissible interval (beta_interval) in u = cot beta, which falls as beta rises
        u_lo = 1.0 / math.tan(min(BETA_MAX, math.pi - rdp - BETA_MARGIN))
        u_hi = self._u_max
        r_d2 = (A * E - B * D) * E + C * D * D  # R D^2
        if A > 0.0 and r_d2 > 0.0:
            return min(max((math.sqrt(r_d2 / A) - E) / D, u_lo), u_hi)
        f_lo = ((A * u_lo + B) * u_lo + C) / (D * u_lo + E)
        f_hi = ((A * u_hi + B) * u_hi + C) / (D * u_hi + E)
        return u_lo if f_lo <= f_hi else u_hi

    def solve(self, width: float, depth: float, rake: float, surcharge: float = 0.0,
              slope: float = 0.0, blade_length: float = math.inf) -> WedgeForce:
        """:func:`wedge_force` in this soil (same arguments and units)."""
        rho = min(max(rake, RAKE_MIN), self._rake_max)
        alpha = min(max(slope, -SLOPE_MAX), SLOPE_MAX)
        q = max(surcharge, 0.0)
        cot_r = 1.0 / math.tan(rho)
        sin_r = math.sin(rho)
        ca = self.effective_adhesion(depth, sin_r, blade_length)
        u = self._cot_beta(depth, rho, cot_r, q, alpha, ca)
        # eqs. 4.2-4.4 with cot beta = u itself and cot(beta + phi) from it
        cot_bp = (u * self._cos_phi - self._sin_phi) / (u * self._sin_phi + self._cos_phi)
        sin_rd, cos_rd = math.sin(rho + self._delta), math.cos(rho + self._delta)
        dd = cos_rd + sin_rd * cot_bp
        n_gamma = (cot_r + u) / (2.0 * dd)
        n_c = (1.0 + u * cot_bp) / dd
        n_a = (1.0 - cot_r * cot_bp) / dd
        n_q = (cot_r + u) / dd
        s = math.cos(alpha) + math.sin(alpha) * cot_bp
        soil = self.soil
        d = max(depth, 0.0)
        p = width * d * (soil.unit_weight * d * n_gamma * s + soil.cohesion * n_c
                         + ca * n_a + q * n_q * s)
        c_a = ca * width * d / sin_r  # = c_a w min(d / sin rho, L)
        return WedgeForce(p, c_a, p * sin_rd + c_a * math.cos(rho), p * cos_rd - c_a * sin_r,
                          math.atan2(1.0, u), n_gamma, n_c, n_a, n_q, s, d, rho, width, q,
                          alpha)


_SOLVERS: dict[int, WedgeSolver] = {}


def solver_for(soil: SoilProperties) -> WedgeSolver:
    """The :class:`WedgeSolver` of ``soil``, built once per soil object.

    Keyed by identity, not by value: hashing the soil's fields at every 1 ms step costs
    0.5 us, an eighth of the solution. The cache holds each soil, so no other object can take
    its id while it is cached.
    """
    solver = _SOLVERS.get(id(soil))
    if solver is None:
        if len(_SOLVERS) >= 64:  # bound the cache; a run uses one soil
            _SOLVERS.clear()
        solver = _SOLVERS[id(soil)] = WedgeSolver(soil)
    return solver


def failure_angle(soil: SoilProperties, depth: float, rake: float, surcharge: float = 0.0,
                  slope: float = 0.0, blade_length: float = math.inf) -> float:
    """The failure-plane angle beta (rad) that minimises P (McKyes' trial wedges).

    ``rake`` must be admissible (see :func:`clamp_rake`). The minimum over the admissible
    interval (:func:`beta_interval`) in closed form (:class:`WedgeSolver`). Deterministic:
    the same inputs give the same beta bit for bit.
    """
    return math.atan2(1.0, solver_for(soil).cot_failure_angle(depth, rake, surcharge, slope,
                                                              blade_length))


def wedge_force(soil: SoilProperties, width: float, depth: float, rake: float,
                surcharge: float = 0.0, slope: float = 0.0,
                blade_length: float = math.inf) -> WedgeForce:
    """Reece's equation (eq. 4.1) at the minimum-force wedge, resolved by eqs. 4.6-4.7.

    width w (m), depth d (m, perpendicular to the surface; <= 0 gives zero force), rake rho
    (rad from the soil surface, clamped to the admissible range), surcharge q (Pa) on the
    surface above the wedge, slope alpha (rad, surface rising in the travel direction,
    clamped to +-45 deg), blade_length L (m): the length of blade the soil slides along,
    over which the adhesion acts (:meth:`WedgeSolver.effective_adhesion`; the default,
    infinite, is McKyes' blade as deep as the wedge).
    """
    return solver_for(soil).solve(width, depth, rake, surcharge, slope, blade_length)


@lru_cache(maxsize=64)  # a run has one soil: computed once instead of at every step
def bearing_factors(phi: float) -> tuple[float, float, float]:
    """Strip-footing bearing-capacity factors (N_c, N_q, N_gamma) (-).

    Prandtl (1921) and Reissner (1924) for N_c and N_q, Vesic (1973) for N_gamma::

        N_q = exp(pi tan phi) tan^2(pi/4 + phi/2),  N_c = (N_q - 1) cot phi (-> pi + 2 at phi = 0),
        N_gamma = 2 (N_q + 1) tan phi
    """
    if phi < 1e-9:
        return math.pi + 2.0, 1.0, 0.0
    t = math.tan(phi)
    n_q = math.exp(math.pi * t) * math.tan(0.25 * math.pi + 0.5 * phi) ** 2
    return (n_q - 1.0) / t, n_q, 2.0 * (n_q + 1.0) * t


def penetration_force(soil: SoilProperties, width: float, depth: float,
                      edge_thickness: float) -> float:
    """Resistance (N) of the cutting edge pushed into the soil along the surface normal.

    The edge, ``edge_thickness`` (m) by ``width`` (m), bears on the soil like a strip footing
    at depth ``depth`` (m): q_ult = c N_c + gamma d N_q + gamma e N_gamma / 2 (Terzaghi's
    form with the factors of :func:`bearing_factors`), so the resistance grows in proportion
    to the penetration depth in frictional soil. This is the twin's reading of the thesis'
    "impulse force which acts on the bucket during soil penetration" (§4.2); the caller
    applies it only while the tip moves deeper.
    """
    d = max(depth, 0.0)
    n_c, n_q, n_g = bearing_factors(soil.friction_angle)
    q_ult = (soil.cohesion * n_c + soil.unit_weight * d * n_q
             + 0.5 * soil.unit_weight * edge_thickness * n_g)
    return width * edge_thickness * q_ult
