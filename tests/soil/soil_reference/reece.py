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
* the failure angle beta is the one that minimises P (McKyes' trial wedges): a bounded,
  deterministic grid search refined by Brent's method. Eq. 4.5 ("the critical value of the
  cutting angle", formula not printed) is read as the classical Rankine failure angle
  beta = 45 deg - phi/2, which the search returns for a smooth vertical blade in
  cohesionless soil.
* eqs. 4.6-4.7, the components of the blade force in the terrain frame (McKyes 1985
  ch. 4, force balance of the wedge): P acts at delta from the blade normal; the adhesion
  force ``C_a = c_a w d / sin rho`` acts along the blade::

      H = P sin(rho + delta) + C_a cos rho       (along the direction of travel)
      V = P cos(rho + delta) - C_a sin rho       (along the outward surface normal)

  H and V are the forces of the blade ON the soil; the soil pushes the bucket with -H, -V.

Everything here is a pure function of floats (no arrays per call), cheap enough to run at
every 1 ms step of the co-simulation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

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
#: trial wedges of the bracketing grid. P(beta) was found unimodal on the admissible interval
#: (20 000 random soils, rakes, depths, surcharges and slopes, 4001-point grids; the tests
#: repeat a smaller check), so a coarse grid brackets the minimum and Brent refines it.
GRID_POINTS = 9
_CGOLD = (3.0 - math.sqrt(5.0)) / 2.0  # golden-section fraction
_BETA_TOL = 1e-8  # rad


@dataclass(frozen=True, slots=True)
class NFactors:
    """McKyes' N-factors (-) at one (rake, beta) and the slope factor S (-)."""

    n_gamma: float
    n_c: float
    n_a: float
    n_q: float
    slope_factor: float


@dataclass(frozen=True, slots=True)
class WedgeForce:
    """The wedge solution at one depth and rake (SI units).

    force: P (N), resultant of normal pressure and friction of the blade on the soil
    (eq. 4.1); adhesion_force: C_a (N) along the blade; horizontal, vertical: H and V (N) of
    eqs. 4.6-4.7, force of the blade on the soil in the terrain frame (along the travel
    direction, along the outward normal). beta: failure angle (rad); depth (m); rake (rad,
    the value used after clamping); width (m); surcharge q (Pa); slope alpha (rad).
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
    cot_bp = 1.0 / math.tan(beta + phi)
    cot_r = 1.0 / math.tan(rake)
    cot_b = 1.0 / math.tan(beta)
    d = math.cos(rake + delta) + math.sin(rake + delta) * cot_bp
    return NFactors(
        n_gamma=(cot_r + cot_b) / (2.0 * d),
        n_c=(1.0 + cot_b * cot_bp) / d,
        n_a=(1.0 - cot_r * cot_bp) / d,
        n_q=(cot_r + cot_b) / d,
        slope_factor=math.cos(slope) + math.sin(slope) * cot_bp,
    )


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


def _per_width_per_depth(beta: float, k_weight: float, c: float, ca: float, rake: float,
                         phi: float, delta: float, slope: float) -> float:
    """P / (w d) (Pa) at one beta; k_weight = gamma d / 2 + q (the two terms sharing N_q)."""
    cot_bp = 1.0 / math.tan(beta + phi)
    cot_b = 1.0 / math.tan(beta)
    cot_r = 1.0 / math.tan(rake)
    d = math.cos(rake + delta) + math.sin(rake + delta) * cot_bp
    s = math.cos(slope) + math.sin(slope) * cot_bp
    return (k_weight * (cot_r + cot_b) * s + c * (1.0 + cot_b * cot_bp)
            + ca * (1.0 - cot_r * cot_bp)) / d


def failure_angle(soil: SoilProperties, depth: float, rake: float, surcharge: float = 0.0,
                  slope: float = 0.0) -> float:
    """The failure-plane angle beta (rad) that minimises P (McKyes' trial wedges).

    ``rake`` must be admissible (see :func:`clamp_rake`). A grid of GRID_POINTS trial
    wedges over the admissible interval brackets the minimum, then Brent's method narrows
    it to about 1e-8 rad. Deterministic: the same inputs give the same beta bit for bit.
    """
    phi, delta = soil.friction_angle, soil.interface_friction_angle
    d_eff = max(depth, 1e-6)  # the minimiser is defined in the limit d -> 0 too
    k_weight = 0.5 * soil.unit_weight * d_eff + surcharge
    args = (k_weight, soil.cohesion, soil.adhesion, rake, phi, delta, slope)
    lo, hi = beta_interval(rake, phi, delta)
    step = (hi - lo) / (GRID_POINTS - 1)
    k_best, f_best = 0, math.inf
    for k in range(GRID_POINTS):
        f = _per_width_per_depth(lo + k * step, *args)
        if f < f_best:
            k_best, f_best = k, f
    a = lo + max(k_best - 1, 0) * step
    b = lo + min(k_best + 1, GRID_POINTS - 1) * step
    return _brent(a, lo + k_best * step, b, f_best, args)


def _brent(a: float, x: float, b: float, fx: float, args: tuple) -> float:
    """Brent's minimisation (golden sections + parabolic steps) of P/(w d) on [a, b].

    Starts from the best grid point x (value fx); the standard algorithm of Brent (1973),
    "Algorithms for Minimization without Derivatives", ch. 5, with an absolute tolerance.
    """
    w = v = x
    fw = fv = fx
    d = e = 0.0
    tol1 = _BETA_TOL
    tol2 = 2.0 * tol1
    while True:
        m = 0.5 * (a + b)
        if abs(x - m) <= tol2 - 0.5 * (b - a):
            return x
        golden = True
        if abs(e) > tol1:  # try a parabola through x, w, v
            r = (x - w) * (fx - fv)
            q = (x - v) * (fx - fw)
            p = (x - v) * q - (x - w) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            e_old, e = e, d
            if abs(p) < abs(0.5 * q * e_old) and q * (a - x) < p < q * (b - x):
                d = p / q
                u = x + d
                if u - a < tol2 or b - u < tol2:
                    d = tol1 if x < m else -tol1
                golden = False
        if golden:
            e = (b - x) if x < m else (a - x)
            d = _CGOLD * e
        u = x + (d if abs(d) >= tol1 else (tol1 if d > 0.0 else -tol1))
        fu = _per_width_per_depth(u, *args)
        if fu <= fx:
            if u < x:
                b = x
            else:
                a = x
            v, fv, w, fw, x, fx = w, fw, x, fx, u, fu
        else:
            if u < x:
                a = u
            else:
                b = u
            if fu <= fw or w == x:
                v, fv, w, fw = w, fw, u, fu
            elif fu <= fv or v in (x, w):
                v, fv = u, fu


def wedge_force(soil: SoilProperties, width: float, depth: float, rake: float,
                surcharge: float = 0.0, slope: float = 0.0) -> WedgeForce:
    """Reece's equation (eq. 4.1) at the minimum-force wedge, resolved by eqs. 4.6-4.7.

    width w (m), depth d (m, perpendicular to the surface; <= 0 gives zero force), rake rho
    (rad from the soil surface, clamped to the admissible range), surcharge q (Pa) on the
    surface above the wedge, slope alpha (rad, surface rising in the travel direction,
    clamped to +-45 deg).
    """
    phi, delta = soil.friction_angle, soil.interface_friction_angle
    rho = clamp_rake(rake, phi, delta)
    alpha = min(max(slope, -SLOPE_MAX), SLOPE_MAX)
    q = max(surcharge, 0.0)
    beta = failure_angle(soil, depth, rho, q, alpha)
    nf = n_factors(rho, beta, phi, delta, alpha)
    d = max(depth, 0.0)
    p = width * d * (soil.unit_weight * d * nf.n_gamma * nf.slope_factor + soil.cohesion * nf.n_c
                     + soil.adhesion * nf.n_a + q * nf.n_q * nf.slope_factor)
    c_a = soil.adhesion * width * d / math.sin(rho)
    return WedgeForce(
        force=p,
        adhesion_force=c_a,
        horizontal=p * math.sin(rho + delta) + c_a * math.cos(rho),
        vertical=p * math.cos(rho + delta) - c_a * math.sin(rho),
        beta=beta, n_gamma=nf.n_gamma, n_c=nf.n_c, n_a=nf.n_a, n_q=nf.n_q,
        slope_factor=nf.slope_factor, depth=d, rake=rho, width=width, surcharge=q,
        slope=alpha,
    )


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
