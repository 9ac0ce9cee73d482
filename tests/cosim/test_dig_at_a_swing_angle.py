"""The soil works in the working plane at any swing angle: a dig cycle started at 35 deg of
swing cuts the same trench with the same wedge as at 0 deg, its force turned with the swing
(twin.cosim._soil_force). Gravity is along the swing axis, so the whole run is the same in
the turned frame up to round-off, which the run amplifies: measured, the boom angles of the
two runs differ by 6.6e-12 rad at 0.1 s and 4.9e-7 rad at 1 s, before the bucket reaches the
soil (2 s), and 3.3e-6 rad (0.0002 deg) by 3.5 s. Measured at 3.5 s: depth 1.6e-5 m, tip
2.0e-5 m, horizontal and vertical force 1.0e-4 and 2.9e-4 of the peak force apart; hence
the tolerances 1e-4 m and 1e-3 of the peak (3.5-6x those)."""

import math

import numpy as np
import pytest

from twin import api
from twin.resources import bundled_path

DIG = bundled_path("scenarios", "dig-clay-1500rpm.toml")
SWING_DEG = 35.0
#: the first 3.5 s: penetration (from 2 s) and the start of the drag, in the soil
SECONDS = 3.5


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("swing")
    out = {}
    for swing in (0.0, SWING_DEG):
        result = api.run(DIG, duration_s=SECONDS, overrides={"initial.swing_deg": swing},
                         log=folder / f"swing{swing:g}.mcap")
        out[swing] = result.log
    return out


def _soil(log, name):
    return np.asarray(log.channel("/soil", name).values)


def test_the_same_wedge_at_any_swing(runs):
    straight, turned = runs[0.0], runs[SWING_DEG]
    depth = _soil(straight, "depth_m")
    assert depth.max() > 0.1  # the bucket is in the soil
    assert np.max(np.abs(_soil(turned, "depth_m") - depth)) < 1e-4
    f0 = np.hypot(_soil(straight, "f_x_n"), _soil(straight, "f_y_n"))
    f1 = np.hypot(_soil(turned, "f_x_n"), _soil(turned, "f_y_n"))
    assert np.max(np.abs(f1 - f0)) < 1e-3 * np.max(f0)
    assert np.max(np.abs(_soil(turned, "f_z_n") - _soil(straight, "f_z_n"))) < 1e-3 * np.max(f0)


def test_the_force_turns_with_the_swing(runs):
    """At 0 deg the wedge's horizontal force lies along world x; at 35 deg along the heading
    (cos 35, sin 35): f_y / f_x = tan 35 = 0.7002 wherever the force is not negligible."""
    straight, turned = runs[0.0], runs[SWING_DEG]
    assert np.max(np.abs(_soil(straight, "f_y_n"))) == 0.0
    fx, fy = _soil(turned, "f_x_n"), _soil(turned, "f_y_n")
    big = np.hypot(fx, fy) > 100.0
    assert big.sum() > 100
    assert fy[big] / fx[big] == pytest.approx(math.tan(math.radians(SWING_DEG)), rel=1e-9)


def test_the_tip_moves_on_the_turned_plane(runs):
    """Tip positions: the 0 deg track turned by 35 deg about the vertical swing axis."""
    straight, turned = runs[0.0], runs[SWING_DEG]
    x0, y0 = _soil(straight, "tip_x_m"), _soil(straight, "tip_y_m")
    c, s = math.cos(math.radians(SWING_DEG)), math.sin(math.radians(SWING_DEG))
    assert np.max(np.abs(_soil(turned, "tip_x_m") - (c * x0 - s * y0))) < 1e-4
    assert np.max(np.abs(_soil(turned, "tip_y_m") - (s * x0 + c * y0))) < 1e-4
