"""Reece / McKyes wedge (twin.soil.reece) against hand calculations and classical results.

The hand values below were computed outside twin.soil with the force balance of the wedge in
its sine form (McKyes 1985 ch. 4, the same physics written without N-factors)::

    W  = gamma w d^2 (cot rho + cot beta) / 2      weight of the wedge
    C  = c w d / sin beta                          cohesion on the failure plane
    Ca = c_a w d / sin rho                         adhesion on the blade
    P  = [W sin(beta + phi) + C cos phi - Ca cos(rho + beta + phi)] / sin(rho + delta + beta + phi)

minimised by brute force over beta on a 0.001 deg grid; then the N-factors were evaluated by
hand at that beta, H = P sin(rho + delta) + Ca cos rho, V = P cos(rho + delta) - Ca sin rho.
Soil data are those of twin/data/soils.toml; w = 0.75 m, q = 0, level ground.
"""

import math

import pytest

from twin.soil import SoilProperties, load_soils, n_factors, wedge_force
from twin.soil.reece import (
    bearing_factors,
    failure_angle,
    penetration_force,
    rankine_failure_angle,
)

W = 0.75  # m, bucket width of the reference magnitudes (REFERENCE.md, Soil)
SOILS = load_soils()


def p_equilibrium(soil: SoilProperties, beta: float, rho: float, d: float,
                  q: float = 0.0) -> float:
    """The sine-form force balance (module docstring), independent of twin.soil.reece."""
    phi, dl = soil.friction_angle, soil.interface_friction_angle
    weight = (0.5 * soil.unit_weight * d + q) * W * d * (1 / math.tan(rho) + 1 / math.tan(beta))
    coh = soil.cohesion * W * d / math.sin(beta)
    adh = soil.adhesion * W * d / math.sin(rho)
    return ((weight * math.sin(beta + phi) + coh * math.cos(phi)
             - adh * math.cos(rho + beta + phi)) / math.sin(rho + dl + beta + phi))


# Worked example, loam at d = 0.3 m, rho = 45 deg (gamma 16.5 kN/m3, c 10 kPa, c_a 3 kPa,
# phi 30 deg, delta 22 deg), at the minimising beta = 36.179 deg:
#   cot rho = 1.0, cot beta = 1.36738, cot(beta + phi) = cot 66.179 deg = 0.44149
#   rho + delta = 67 deg: cos = 0.39073, sin = 0.92050
#   D       = 0.39073 + 0.92050 * 0.44149           = 0.79713
#   N_gamma = (1 + 1.36738) / (2 * 0.79713)         = 1.48495
#   N_c     = (1 + 1.36738 * 0.44149) / 0.79713     = 2.01183
#   N_a     = (1 - 1.0 * 0.44149) / 0.79713         = 0.70065
#   P = w d (gamma d N_gamma + c N_c + c_a N_a)
#     = 0.75 * 0.3 * (16500 * 0.3 * 1.48495 + 10000 * 2.01183 + 3000 * 0.70065)
#     = 0.225 * (7350.5 + 20118.3 + 2102.0)          = 6653.4 N
#   Ca = 3000 * 0.75 * 0.3 / sin 45 deg             = 954.59 N
#   H  = 6653.43 * 0.92050 + 954.59 * 0.70711       = 6124.5 + 675.0 = 6799.5 N
#   V  = 6653.43 * 0.39073 - 954.59 * 0.70711       = 2599.7 - 675.0 = 1924.7 N
# Every row below was computed the same way; the comment above each row gives D, cot beta,
# cot(beta + phi), cot rho and the three terms of P (N) and Ca (N).
# (soil, d m, rho deg, beta deg, N_gamma, N_c, N_a, P N, H N, V N)
HAND = [
    # D=0.86863 cotb=1.56588 cot(b+phi)=0.51917 cotr=1.00000
    #   terms gamma=373.86 c=0.00 ca=0.00 Ca=0.00 (N)
    ("loose_sand", 0.15, 45, 32.563, 1.47697, 2.08715, 0.55355, 373.86, 344.14, 146.08),
    # D=0.74913 cotb=1.85186 cot(b+phi)=0.61595 cotr=0.57735
    #   terms gamma=410.41 c=0.00 ca=0.00 Ca=0.00 (N)
    ("loose_sand", 0.15, 60, 28.369, 1.62135, 2.85752, 0.86017, 410.41, 406.41, 57.12),
    # D=0.86863 cotb=1.56588 cot(b+phi)=0.51917 cotr=1.00000
    #   terms gamma=1495.43 c=0.00 ca=0.00 Ca=0.00 (N)
    ("loose_sand", 0.3, 45, 32.563, 1.47697, 2.08715, 0.55355, 1495.43, 1376.55, 584.31),
    # D=0.74913 cotb=1.85186 cot(b+phi)=0.61595 cotr=0.57735
    #   terms gamma=1641.62 c=0.00 ca=0.00 Ca=0.00 (N)
    ("loose_sand", 0.3, 60, 28.369, 1.62135, 2.85752, 0.86017, 1641.62, 1625.64, 228.47),
    # D=0.72757 cotb=1.86140 cot(b+phi)=0.44009 cotr=1.00000
    #   terms gamma=597.30 c=0.00 ca=0.00 Ca=0.00 (N)
    ("dense_sand", 0.15, 45, 28.246, 1.96641, 2.50036, 0.76956, 597.30, 568.06, 184.57),
    # D=0.59268 cotb=2.29076 cot(b+phi)=0.54108 cotr=0.57735
    #   terms gamma=734.96 c=0.00 ca=0.00 Ca=0.00 (N)
    ("dense_sand", 0.15, 60, 23.583, 2.41963, 3.77861, 1.16017, 734.96, 733.96, 38.46),
    # D=0.72757 cotb=1.86140 cot(b+phi)=0.44009 cotr=1.00000
    #   terms gamma=2389.18 c=0.00 ca=0.00 Ca=0.00 (N)
    ("dense_sand", 0.3, 45, 28.246, 1.96641, 2.50036, 0.76956, 2389.18, 2272.25, 738.30),
    # D=0.59268 cotb=2.29076 cot(b+phi)=0.54108 cotr=0.57735
    #   terms gamma=2939.85 c=0.00 ca=0.00 Ca=0.00 (N)
    ("dense_sand", 0.3, 60, 23.583, 2.41963, 3.77861, 1.16017, 2939.85, 2935.82, 153.86),
    # D=0.68333 cotb=2.02557 cot(b+phi)=0.43949 cotr=1.00000
    #   terms gamma=728.49 c=0.00 ca=0.00 Ca=0.00 (N)
    ("gravel", 0.15, 45, 26.275, 2.21383, 2.76617, 0.82026, 728.49, 703.67, 188.55),
    # D=0.54235 cotb=2.53514 cot(b+phi)=0.54235 cotr=0.57735
    #   terms gamma=944.24 c=0.00 ca=0.00 Ca=0.00 (N)
    ("gravel", 0.15, 60, 21.527, 2.86947, 4.37899, 1.26649, 944.24, 944.24, 0.00),
    # D=0.68333 cotb=2.02557 cot(b+phi)=0.43949 cotr=1.00000
    #   terms gamma=2913.96 c=0.00 ca=0.00 Ca=0.00 (N)
    ("gravel", 0.3, 45, 26.275, 2.21383, 2.76617, 0.82026, 2913.96, 2814.66, 754.19),
    # D=0.54235 cotb=2.53514 cot(b+phi)=0.54235 cotr=0.57735
    #   terms gamma=3776.95 c=0.00 ca=0.00 Ca=0.00 (N)
    ("gravel", 0.3, 60, 21.527, 2.86947, 4.37899, 1.26649, 3776.95, 3776.95, 0.00),
    # D=0.79159 cotb=1.35300 cot(b+phi)=0.43548 cotr=1.00000
    #   terms gamma=413.83 c=2258.56 ca=240.69 Ca=477.30 (N)
    ("loam", 0.15, 45, 36.468, 1.48625, 2.00761, 0.71315, 2913.08, 3019.00, 800.73),
    # D=0.68951 cotb=1.66843 cot(b+phi)=0.55575 cotr=0.57735
    #   terms gamma=453.44 c=3144.44 ca=332.42 Ca=389.71 (N)
    ("loam", 0.15, 60, 30.937, 1.62853, 2.79506, 0.98496, 3930.31, 4086.91, 209.49),
    # D=0.79713 cotb=1.36738 cot(b+phi)=0.44149 cotr=1.00000
    #   terms gamma=1653.86 c=4526.63 ca=472.94 Ca=954.59 (N)
    ("loam", 0.3, 45, 36.179, 1.48495, 2.01183, 0.70065, 6653.43, 6799.52, 1924.70),
    # D=0.69370 cotb=1.68072 cot(b+phi)=0.55998 cotr=0.57735
    #   terms gamma=1812.67 c=6296.10 ca=658.45 Ca=779.42 (N)
    ("loam", 0.3, 60, 30.752, 1.62754, 2.79826, 0.97548, 8767.22, 9071.61, 545.16),
    # D=1.07584 cotb=0.95299 cot(b+phi)=0.66493 cotr=1.00000
    #   terms gamma=283.36 c=5979.09 ca=490.54 Ca=2227.39 (N)
    ("clay", 0.15, 45, 46.379, 0.90765, 1.51850, 0.31145, 6752.98, 7423.25, 1801.49),
    # D=1.02380 cotb=1.12546 cot(b+phi)=0.79197 cotr=0.57735
    #   terms gamma=259.62 c=7273.97 ca=834.97 Ca=1818.65 (N)
    ("clay", 0.15, 60, 41.622, 0.83161, 1.84736, 0.53014, 8368.56, 8992.74, 590.94),
    # D=1.07866 cotb=0.95729 cot(b+phi)=0.66818 cotr=1.00000
    #   terms gamma=1132.97 c=11970.58 ca=969.01 Ca=4454.77 (N)
    ("clay", 0.3, 45, 46.250, 0.90728, 1.52007, 0.30762, 14072.56, 15337.19, 3886.28),
    # D=1.02630 cotb=1.12906 cot(b+phi)=0.79455 cotr=0.57735
    #   terms gamma=1038.14 c=14556.84 ca=1661.29 Ca=3637.31 (N)
    ("clay", 0.3, 60, 41.531, 0.83134, 1.84849, 0.52740, 17256.28, 18486.94, 1316.25),
]


@pytest.mark.parametrize("name,d,rho_deg,beta_deg,n_g,n_c,n_a,p,h,v", HAND)
def test_wedge_force_matches_hand_calculation(name, d, rho_deg, beta_deg, n_g, n_c, n_a, p, h, v):
    soil = SOILS[name]
    rho = math.radians(rho_deg)
    res = wedge_force(soil, W, d, rho)
    # beta: the hand search has a 0.001 deg grid
    assert math.degrees(res.beta) == pytest.approx(beta_deg, abs=2e-3)
    assert res.n_gamma == pytest.approx(n_g, rel=2e-4)
    assert res.n_c == pytest.approx(n_c, rel=2e-4)
    assert res.n_a == pytest.approx(n_a, rel=2e-4)
    assert res.force == pytest.approx(p, rel=5e-5, abs=0.02)
    assert res.horizontal == pytest.approx(h, rel=5e-5, abs=0.02)
    assert res.vertical == pytest.approx(v, rel=5e-4, abs=0.05)
    # the literal hand value is itself the force balance at the hand beta
    assert p_equilibrium(soil, math.radians(beta_deg), rho, d) == pytest.approx(p, abs=0.01)


@pytest.mark.parametrize("name,d,rho_deg", [(r[0], r[1], r[2]) for r in HAND])
def test_returned_beta_is_a_minimum(name, d, rho_deg):
    soil = SOILS[name]
    rho = math.radians(rho_deg)
    beta = wedge_force(soil, W, d, rho).beta
    p0 = p_equilibrium(soil, beta, rho, d)
    for step_deg in (0.05, 0.5, 2.0):
        s = math.radians(step_deg)
        assert p_equilibrium(soil, beta - s, rho, d) > p0
        assert p_equilibrium(soil, beta + s, rho, d) > p0


def test_reference_magnitudes():
    """REFERENCE.md (Soil): McKyes form, w = 0.75 m, q = 0, rake 45-60 deg, depth 0.3 m:
    loose sand about 1.4 kN, loam 7-9 kN, firm clay 13-16 kN. These are class estimates for
    orientation; each soil must land within +-20 % of its band at both rakes.
    Measured: loose sand 1.50 / 1.64 kN, loam 6.65 / 8.77 kN, clay 14.07 / 17.26 kN
    (45 / 60 deg)."""
    bands = {"loose_sand": (1.4e3, 1.4e3), "loam": (7e3, 9e3), "clay": (13e3, 16e3)}
    for name, (lo, hi) in bands.items():
        for rho_deg in (45.0, 60.0):
            p = wedge_force(SOILS[name], W, 0.3, math.radians(rho_deg)).force
            assert 0.8 * lo <= p <= 1.2 * hi, (name, rho_deg, p)


def test_rankine_passive_smooth_vertical_wall():
    """Smooth (delta = 0) vertical blade: the wedge must reproduce Rankine's passive case,
    beta = 45 - phi/2 (eq. 4.5) and P = gamma d^2 w Kp / 2 with Kp = tan^2(45 + phi/2)
    (Holtz & Kovacs 1981 ch. 11; for phi = 30: Kp = 3)."""
    for phi_deg in (20.0, 30.0, 40.0):
        phi = math.radians(phi_deg)
        soil = SoilProperties("rankine", 18e3, 0.0, 0.0, phi, 0.0)
        res = wedge_force(soil, 1.0, 0.5, math.pi / 2)
        kp = math.tan(math.pi / 4 + phi / 2) ** 2
        assert res.beta == pytest.approx(rankine_failure_angle(phi), abs=1e-6)
        assert res.force == pytest.approx(0.5 * 18e3 * 0.25 * kp, rel=1e-9)
    # cohesive, frictionless: P = 2 c d w at beta = 45 deg
    clay = SoilProperties("undrained", 18e3, 30e3, 0.0, 0.0, 0.0)
    res = wedge_force(clay, 1.0, 0.4, math.pi / 2)
    assert res.beta == pytest.approx(math.pi / 4, abs=1e-6)
    assert res.force == pytest.approx(0.5 * 18e3 * 0.16 * 1.0 + 2 * 30e3 * 0.4, rel=1e-9)


def _equilibrium_by_linear_solve(soil, w, d, rho, beta, q, alpha):
    """Solve the wedge's two force equations for (P, R) numerically, gravity tilted by alpha."""
    import numpy as np

    phi, dl = soil.friction_angle, soil.interface_friction_angle
    weight = (0.5 * soil.unit_weight * d + q) * w * d * (1 / math.tan(rho) + 1 / math.tan(beta))
    coh = soil.cohesion * w * d / math.sin(beta)
    adh = soil.adhesion * w * d / math.sin(rho)
    # unknowns P (blade, at delta from its normal) and R (failure plane, at phi from its normal)
    a = np.array([[math.sin(rho + dl), -math.sin(beta + phi)],
                  [math.cos(rho + dl), math.cos(beta + phi)]])
    rhs = np.array([-adh * math.cos(rho) + coh * math.cos(beta) + weight * math.sin(alpha),
                    adh * math.sin(rho) + coh * math.sin(beta) + weight * math.cos(alpha)])
    return np.linalg.solve(a, rhs)[0]


@pytest.mark.parametrize("alpha_deg", [-20.0, 0.0, 15.0])
@pytest.mark.parametrize("name", sorted(SOILS))
def test_n_factor_form_equals_force_balance_with_slope(name, alpha_deg):
    soil = SOILS[name]
    alpha = math.radians(alpha_deg)
    for rho_deg, beta_deg, q in ((45.0, 30.0, 0.0), (70.0, 25.0, 2e3), (30.0, 40.0, 500.0)):
        rho, beta = math.radians(rho_deg), math.radians(beta_deg)
        nf = n_factors(rho, beta, soil.friction_angle, soil.interface_friction_angle, alpha)
        d = 0.25
        p = W * d * (soil.unit_weight * d * nf.n_gamma * nf.slope_factor + soil.cohesion * nf.n_c
                     + soil.adhesion * nf.n_a + q * nf.n_q * nf.slope_factor)
        assert p == pytest.approx(_equilibrium_by_linear_solve(soil, W, d, rho, beta, q, alpha),
                                  rel=1e-10)


def test_force_rises_with_depth_and_cohesion():
    for soil in SOILS.values():
        forces = [wedge_force(soil, W, d, math.radians(50)).force
                  for d in (0.02, 0.05, 0.1, 0.2, 0.3, 0.5)]
        assert all(b > a for a, b in zip(forces, forces[1:], strict=False)), soil.name
    loam = SOILS["loam"]
    by_c = [wedge_force(SoilProperties("l", loam.unit_weight, c, loam.adhesion,
                                       loam.friction_angle, loam.interface_friction_angle),
                        W, 0.3, math.radians(50)).force for c in (0.0, 5e3, 10e3, 20e3)]
    assert all(b > a for a, b in zip(by_c, by_c[1:], strict=False))


def test_surcharge_adds_the_nq_term():
    sand = SOILS["loose_sand"]
    rho = math.radians(50)
    base = wedge_force(sand, W, 0.3, rho)
    loaded = wedge_force(sand, W, 0.3, rho, surcharge=3e3)
    assert loaded.force > base.force
    # at its own beta the loaded force is the force balance with q
    assert loaded.force == pytest.approx(p_equilibrium(sand, loaded.beta, rho, 0.3, 3e3),
                                         rel=1e-10)


def test_zero_depth_gives_zero_force():
    for soil in SOILS.values():
        for d in (0.0, -0.1):
            res = wedge_force(soil, W, d, math.radians(50))
            assert res.force == 0.0 and res.horizontal == 0.0 and res.vertical == 0.0
            assert math.isfinite(res.beta)


def test_force_direction_without_adhesion():
    """No adhesion: the blade force leans delta from the blade normal, atan2(H, V) = rho + delta."""
    sand = SOILS["dense_sand"]
    for rho_deg in (30.0, 60.0, 90.0):
        res = wedge_force(sand, W, 0.3, math.radians(rho_deg))
        assert math.atan2(res.horizontal, res.vertical) == pytest.approx(
            math.radians(rho_deg) + sand.interface_friction_angle, abs=1e-12)
        assert res.magnitude == pytest.approx(res.force, rel=1e-12)


def test_rake_is_clamped_to_the_wedge_domain():
    gravel = SOILS["gravel"]
    steep = wedge_force(gravel, W, 0.3, math.radians(170))
    assert math.isfinite(steep.force) and steep.force > 0
    assert steep.rake < math.pi - gravel.friction_angle - gravel.interface_friction_angle
    flat = wedge_force(gravel, W, 0.3, -0.2)
    assert flat.rake == pytest.approx(math.radians(5.0))


def test_failure_angle_is_deterministic():
    loam = SOILS["loam"]
    a = [failure_angle(loam, 0.3, 0.9) for _ in range(3)]
    assert a[0] == a[1] == a[2]


def test_bearing_factors_against_published_table():
    """Vesic (1973) table of strip-footing factors: phi = 30 deg: Nc 30.14, Nq 18.40,
    N_gamma 22.40; phi = 0: Nc 5.14, Nq 1, N_gamma 0 (also Das, Principles of Foundation
    Engineering, bearing-capacity factor table)."""
    assert bearing_factors(math.radians(30)) == pytest.approx((30.14, 18.40, 22.40), abs=0.01)
    assert bearing_factors(0.0) == pytest.approx((5.14, 1.0, 0.0), abs=0.005)


def test_penetration_force_grows_with_depth():
    """Clay: e = 25 mm, w = 0.75 m, at d = 0.3 m (phi 10 deg: Nc 8.35, Nq 2.47, Ngamma 1.22):
    q = 35e3 * 8.345 + 18.5e3 * 0.3 * 2.471 + 0.5 * 18.5e3 * 0.025 * 1.224 = 306.1 kPa,
    F = 0.75 * 0.025 * 306.1e3 = 5.74 kN."""
    clay = SOILS["clay"]
    f = [penetration_force(clay, W, d, 0.025) for d in (0.0, 0.1, 0.3)]
    assert f[0] < f[1] < f[2]
    assert f[2] == pytest.approx(5.74e3, rel=2e-3)


def test_search_finds_the_global_minimum_for_random_soils():
    """300 random soils, rakes, depths and surcharges: no trial wedge on a 2001-point grid over
    the admissible interval needs less force than the wedge the search returns."""
    import numpy as np

    from twin.soil.reece import beta_interval, clamp_rake

    rng = np.random.default_rng(11)
    for _ in range(300):
        phi, dl = math.radians(rng.uniform(0, 45)), math.radians(rng.uniform(0, 35))
        c = float(rng.choice([0.0, rng.uniform(0, 50e3)]))
        soil = SoilProperties("r", rng.uniform(14e3, 21e3), c, rng.uniform(0, 0.6) * c, phi, dl)
        rho = clamp_rake(math.radians(rng.uniform(5, 150)), phi, dl)
        d, q = rng.uniform(0.01, 1.0), float(rng.choice([0.0, rng.uniform(0, 5e3)]))
        res = wedge_force(soil, W, d, rho, surcharge=q)
        lo, hi = beta_interval(rho, phi, dl)
        grid = np.linspace(lo, hi, 2001)
        trial = np.array([p_equilibrium(soil, b, rho, d, q) for b in grid])
        assert res.force <= trial.min() * (1 + 1e-12)


# Finite blade (bucket.blade_length): the adhesion acts on the blade length in contact,
# min(d / sin rho, L), not on McKyes' face d / sin rho. Hand calculation, clay (c_a 14 kPa)
# at d = 0.2 m, rho = 5 deg, L = 0.4 m:
#   d / sin rho = 0.2 / 0.087156 = 2.2947 m > L: the blade is 0.4 m long
#   Ca  = c_a w L = 14000 * 0.75 * 0.4                 = 4200.0 N  (unbounded: 24 094 N)
#   c_a' = c_a L sin rho / d = 14000 * 0.4 * 0.087156 / 0.2 = 2440.4 Pa over d / sin rho
# so P is the sine-form balance with Ca = 4200 N, minimised over beta.
BLADE = 0.40  # m, twin/data/soil_contact.toml


def p_equilibrium_blade(soil: SoilProperties, beta: float, rho: float, d: float,
                        blade: float) -> float:
    """p_equilibrium with the adhesion over min(d / sin rho, blade) (independent code)."""
    phi, dl = soil.friction_angle, soil.interface_friction_angle
    weight = 0.5 * soil.unit_weight * d * W * d * (1 / math.tan(rho) + 1 / math.tan(beta))
    coh = soil.cohesion * W * d / math.sin(beta)
    adh = soil.adhesion * W * min(d / math.sin(rho), blade)
    return ((weight * math.sin(beta + phi) + coh * math.cos(phi)
             - adh * math.cos(rho + beta + phi)) / math.sin(rho + dl + beta + phi))


def test_finite_blade_hand_calculation():
    clay, rho, d = SOILS["clay"], math.radians(5.0), 0.2
    res = wedge_force(clay, W, d, rho, blade_length=BLADE)
    assert res.adhesion_force == pytest.approx(4200.0, rel=1e-12)
    unbounded = wedge_force(clay, W, d, rho)
    assert unbounded.adhesion_force == pytest.approx(24094.0, rel=1e-4)
    # brute force over beta (0.01 deg grid) of the independent balance
    grid = [math.radians(0.01 * k) for k in range(100, 8900)]
    p_min = min(p_equilibrium_blade(clay, b, rho, d, BLADE) for b in grid)
    assert res.force == pytest.approx(p_min, rel=1e-6)
    assert res.horizontal == pytest.approx(
        res.force * math.sin(rho + clay.interface_friction_angle) + 4200.0 * math.cos(rho),
        rel=1e-12)


@pytest.mark.parametrize("name", sorted(SOILS))
def test_finite_blade_changes_only_the_adhesion_of_long_faces(name):
    """Where the wedge's face is shorter than the blade the result is McKyes' bit for bit,
    where it is longer the adhesion force is c_a w L; the force is continuous at d = L sin rho."""
    soil = SOILS[name]
    for rho_deg in (5.0, 10.0, 20.0, 45.0, 90.0):
        rho = math.radians(rho_deg)
        for d in (0.02, 0.05, 0.1, 0.2, 0.3, 0.5):
            short = d / math.sin(rho) <= BLADE
            a, b = wedge_force(soil, W, d, rho, blade_length=BLADE), wedge_force(soil, W, d, rho)
            if short or soil.adhesion == 0.0:
                assert a == b
            else:
                assert a.adhesion_force == pytest.approx(soil.adhesion * W * BLADE, rel=1e-12)
        d_edge = BLADE * math.sin(rho)
        below = wedge_force(soil, W, d_edge * (1 - 1e-9), rho, blade_length=BLADE)
        above = wedge_force(soil, W, d_edge * (1 + 1e-9), rho, blade_length=BLADE)
        assert above.force == pytest.approx(below.force, rel=1e-6, abs=1e-6)


def test_finite_blade_force_rises_with_depth_at_every_rake():
    """With the blade's adhesion bounded, the resistance H rises with depth in clay at every
    rake, the 5 deg of the clamp included (measured over the recorded clay dig cycle: the
    largest adhesion force falls from 15.4 kN to the 4.2 kN of a 0.4 m blade, and P < 0
    from 4.7 % to 0.8 % of the steps in the soil)."""
    clay = SOILS["clay"]
    for rho_deg in (5.0, 10.0, 20.0, 45.0, 90.0, 120.0):
        h = [wedge_force(clay, W, d, math.radians(rho_deg), blade_length=BLADE).horizontal
             for d in (0.02, 0.05, 0.1, 0.2, 0.3, 0.5)]
        assert all(y > x for x, y in zip(h, h[1:], strict=False)), rho_deg
    # at the 5 deg clamp McKyes' unbounded blade pulls the soil with its adhesion (P < 0 at
    # every depth); the 0.4 m blade pushes it from 0.1 m down
    rake = math.radians(5.0)
    for d in (0.1, 0.2, 0.3, 0.5):
        assert wedge_force(clay, W, d, rake).force < 0.0
        assert wedge_force(clay, W, d, rake, blade_length=BLADE).force > 0.0
