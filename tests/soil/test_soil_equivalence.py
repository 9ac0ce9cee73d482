"""The soil contact after the speed-up (closed-form failure angle, issue #4) against the old path.

The old path is ``soil_reference`` (the code of revision 53fcee2: 9 trial wedges refined by
Brent's method to 1e-8 rad). The tip states are those of whole dig cycles (clay and dense
sand at 1500 r/min, every 1 ms step from just before the bucket enters the soil to after it
leaves), recorded once from runs by ``record_dig_tip_states.py``. The old path had McKyes'
unbounded blade, so the new one is compared with ``blade_length`` infinite; what the bucket's
finite blade changes is tested in test_soil_reece.py.

Tolerances, and what was measured when they were set:
* tip force fx, fz and wedge forces P, H, V: within 1e-12 of the cycle's largest value
  (measured 1.3e-15); P within 1e-9 relative at every step in the soil (measured 6.3e-15):
  the force is stationary in beta at the minimum, so the search's 1e-8 rad moves it by
  ~1e-16 and what is left is rounding;
* beta: within 1e-7 rad (measured 1.75e-8: the search's tolerance);
* depth, fill and the trench: identical (they do not depend on the force), with the old
  path's rule for the side of the wedge (:class:`MotionSideContact`).
"""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from record_dig_tip_states import OUT_COLUMNS, replay, soil_case
from soil_reference import reece as old_reece

from twin.soil import SoilContact, SoilProperties, Terrain, WedgeSolver, failure_angle, wedge_force
from twin.soil.reece import beta_interval, clamp_rake

DATA = {"clay": "dig-clay-1500rpm", "dense_sand": "dig-sand-1500rpm"}
COL = {name: k for k, name in enumerate(OUT_COLUMNS)}
FORCES = ("fx_n", "fz_n", "p_n", "h_n", "v_n")


@pytest.fixture(scope="module", params=sorted(DATA))
def cycle(request):
    """(recorded data, reference outputs, new outputs) of one dig cycle's tip states."""
    name = DATA[request.param]
    data = np.load(Path(__file__).parent / "data" / f"{name}.npz")
    case = soil_case(name + ".toml")
    assert case[0].name == request.param == str(data["soil"])
    tip = data["tip"].astype(float)
    soil, terrain, (bucket, params) = case
    unbounded = (soil, terrain, (dataclasses.replace(bucket, blade_length=math.inf), params))
    return data, replay(case, tip), replay(unbounded, tip, MotionSideContact, Terrain)


class MotionSideContact(SoilContact):
    """The contact with the old path's rule for the wedge's side: the sense of the motion at
    every step (the new rule, the side of the mobilised wedge, is tested in
    test_soil_contact.py; here the failure-angle search is compared, on the same geometry)."""

    def _travel(self, x):
        return None


def test_reference_still_gives_the_recorded_outputs(cycle):
    """soil_reference is the code the outputs were recorded with (every 10th step, bit for bit)."""
    data, old, _ = cycle
    assert np.array_equal(old[::10], data["out"], equal_nan=True)


def test_forces_equal_the_old_path_over_a_dig_cycle(cycle):
    _, old, new = cycle
    inside = old[:, COL["depth_m"]] > 0.0
    assert inside.sum() > 5000  # a whole dig pass
    for name in FORCES:
        k = COL[name]
        scale = np.max(np.abs(old[:, k]))
        assert scale > 1e3, name
        np.testing.assert_allclose(new[:, k], old[:, k], rtol=0.0, atol=1e-12 * scale,
                                   err_msg=name)
    p = COL["p_n"]
    np.testing.assert_allclose(new[inside, p], old[inside, p], rtol=1e-9, atol=0.0)
    b = COL["beta_rad"]
    np.testing.assert_allclose(new[:, b], old[:, b], rtol=0.0, atol=1e-7, equal_nan=True)
    for name in ("depth_m", "fill_m3"):
        assert np.array_equal(new[:, COL[name]], old[:, COL[name]]), name


def test_closed_form_equals_the_trial_wedge_search_for_random_wedges():
    """2000 random soils, rakes (clamped ones too), depths, surcharges and slopes: the closed
    form never needs more force than the old search and agrees with it to 1e-9 relative
    (measured 3e-13 over 20 000); the minimum lies at an end of the interval in about a sixth
    of them (steep rakes and slopes), where the search stops within 1e-8 rad of it."""
    rng = np.random.default_rng(2024)
    at_end = 0
    for _ in range(2000):
        phi, dl = math.radians(rng.uniform(0, 45)), math.radians(rng.uniform(0, 35))
        c = float(rng.choice([0.0, rng.uniform(0, 50e3)]))
        soil = SoilProperties("r", rng.uniform(14e3, 21e3), c, rng.uniform(0, 0.6) * c, phi, dl)
        rake, slope = math.radians(rng.uniform(-10, 175)), math.radians(rng.uniform(-50, 50))
        d, q = rng.uniform(0.001, 1.0), float(rng.choice([0.0, rng.uniform(0, 5e3)]))
        old = old_reece.wedge_force(soil, 0.75, d, rake, q, slope)
        new = wedge_force(soil, 0.75, d, rake, q, slope)
        assert new.force <= old.force + 1e-12 * abs(old.force)
        assert new.force == pytest.approx(old.force, rel=1e-9)
        assert new.beta == pytest.approx(old.beta, abs=1e-6)
        assert (new.horizontal, new.vertical) == pytest.approx(
            (old.horizontal, old.vertical), rel=1e-9, abs=1e-9 * abs(old.force))
        lo, hi = beta_interval(new.rake, phi, dl)
        assert lo <= new.beta <= hi * (1 + 1e-15)
        at_end += min(new.beta - lo, hi - new.beta) < 1e-12
        rho = clamp_rake(rake, phi, dl)
        assert failure_angle(soil, d, rho, q, new.slope) == new.beta
    assert 100 < at_end < 1000


def test_a_held_solver_gives_what_wedge_force_gives():
    soil = SoilProperties("loam", 16.5e3, 10e3, 3e3, math.radians(30), math.radians(22))
    solver = WedgeSolver(soil)
    for rake_deg, d, q, slope_deg in ((45, 0.3, 0.0, 0.0), (100, 0.05, 800.0, -12.0)):
        args = (0.75, d, math.radians(rake_deg), q, math.radians(slope_deg))
        assert solver.solve(*args) == wedge_force(soil, *args)


@pytest.mark.parametrize("phi_deg,delta_deg", [(0.0, 0.0), (0.0, 20.0), (30.0, 0.0), (30.0, 20.0)])
def test_closed_form_at_the_edges_of_the_soil_domain(phi_deg, delta_deg):
    """No friction, no cohesion or adhesion, zero and tiny depths, the extreme rakes and
    slopes: the same force as the search (1e-9 relative, measured 1.3e-14). Where P does not
    depend on beta at all (phi = delta = c = c_a = 0 on level ground: the soil is a liquid
    pushing on the blade) any beta is the minimum and the two return different ones."""
    phi, delta = math.radians(phi_deg), math.radians(delta_deg)
    for c, ca in ((0.0, 0.0), (20e3, 0.0), (0.0, 5e3), (20e3, 5e3)):
        soil = SoilProperties("edge", 18e3, c, ca, phi, delta)
        for rake_deg in (5.0, 45.0, 90.0, 175.0):
            for slope in (-0.8, 0.0, 0.8):
                for d in (0.0, 1e-4, 0.3):
                    args = (0.75, d, math.radians(rake_deg), 0.0, slope)
                    old, new = old_reece.wedge_force(soil, *args), wedge_force(soil, *args)
                    assert new.force == pytest.approx(old.force, rel=1e-9, abs=1e-12)
                    assert (new.horizontal, new.vertical) == pytest.approx(
                        (old.horizontal, old.vertical), rel=1e-9, abs=1e-9 * abs(old.force))
                    liquid = phi == delta == c == ca == 0.0 and slope == 0.0
                    if not liquid:
                        assert new.beta == pytest.approx(old.beta, abs=1e-6)


def _adhesion_and_p(case, tip: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Adhesion force C_a and P (N) at every step in the soil of a fresh contact."""
    soil, terrain0, (bucket, params) = case
    contact = SoilContact(soil, Terrain(terrain0.x0, terrain0.dx, terrain0.heights), bucket,
                          params)
    ca, p = [], []
    for x, z, vx, vz, lip in tip.tolist():
        tf = contact.step(x, z, vx, vz, lip)
        if tf.wedge is not None and tf.geometry.depth > 0.0:
            ca.append(tf.wedge.adhesion_force)
            p.append(tf.wedge.force)
    return np.array(ca), np.array(p)


def test_the_bucket_blade_bounds_the_adhesion_over_the_clay_dig_cycle():
    """The figures of the README: over the recorded clay cycle the largest adhesion force is
    15.4 kN on McKyes' unbounded face and c_a w L = 4.2 kN on the bucket's 0.4 m blade; the
    steps with P < 0 (the blade pulling the wedge) fall from 4.7 % to 0.8 %."""
    data = np.load(Path(__file__).parent / "data" / "dig-clay-1500rpm.npz")
    case = soil_case("dig-clay-1500rpm.toml")
    soil, terrain, (bucket, params) = case
    assert bucket.blade_length == pytest.approx(0.40)
    tip = data["tip"].astype(float)
    unbounded = (soil, terrain, (dataclasses.replace(bucket, blade_length=math.inf), params))
    ca_inf, p_inf = _adhesion_and_p(unbounded, tip)
    ca_blade, p_blade = _adhesion_and_p(case, tip)
    assert np.max(ca_inf) == pytest.approx(15.4e3, rel=0.01)
    assert np.max(ca_blade) == pytest.approx(soil.adhesion * bucket.width * 0.40, rel=1e-12)
    assert np.mean(p_inf < 0.0) == pytest.approx(0.047, abs=0.002)
    assert np.mean(p_blade < 0.0) == pytest.approx(0.008, abs=0.002)
