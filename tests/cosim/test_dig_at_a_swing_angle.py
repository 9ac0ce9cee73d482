"""The soil works in the working plane at any swing angle: a dig cycle started at 35 deg (and
10 deg) of swing cuts the same trench with the same wedge as at 0 deg, its force turned with
the swing (twin.cosim._soil_force). Gravity is along the swing axis, so the whole run is the
same in the turned frame up to round-off, which the run amplifies: the boom angles of two
runs differ by 6.6e-12 rad at 0.1 s and 4.9e-7 rad at 1 s, before the bucket reaches the
soil (the tip ~3 um apart at 1.4 s), and the wedge's change of side at entry (it turns from
pushing away to pulling in) can then fall one 1 ms step apart. Measured at 3.5 s over
10-70 deg of swing: tip 2.1e-4 m, horizontal force 2.5e-3 of the peak apart, depth
< 1e-4 m; hence the tolerances 5e-4 m, 5e-3 of the peak and 2e-4 m. (With the wedge's side
taken from the instantaneous motion, a step's hair of backward motion while the blade
pushed down into the face dropped the force for that step; at 10 and 70 deg that fell on
different steps of the two runs: 0.94 of the peak apart. SoilContact._travel.)"""

import math

import numpy as np
import pytest

from twin import api
from twin.resources import bundled_path

DIG = bundled_path("scenarios", "dig-clay-1500rpm.toml")
SWING_DEG = 35.0
#: the turned runs compared with the straight one (10 deg: where the old side rule failed)
TURNED = (SWING_DEG, 10.0)
#: the first 3.5 s: penetration (from 2 s) and the start of the drag, in the soil
SECONDS = 3.5


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("swing")
    out = {}
    for swing in (0.0, *TURNED):
        result = api.run(DIG, duration_s=SECONDS, overrides={"initial.swing_deg": swing},
                         log=folder / f"swing{swing:g}.mcap")
        out[swing] = result.log
    return out


def _soil(log, name):
    return np.asarray(log.channel("/soil", name).values)


@pytest.mark.parametrize("swing", TURNED)
def test_the_same_wedge_at_any_swing(runs, swing):
    straight, turned = runs[0.0], runs[swing]
    depth = _soil(straight, "depth_m")
    assert depth.max() > 0.1  # the bucket is in the soil
    assert np.max(np.abs(_soil(turned, "depth_m") - depth)) < 2e-4
    f0 = np.hypot(_soil(straight, "f_x_n"), _soil(straight, "f_y_n"))
    f1 = np.hypot(_soil(turned, "f_x_n"), _soil(turned, "f_y_n"))
    assert np.max(np.abs(f1 - f0)) < 5e-3 * np.max(f0)
    assert np.max(np.abs(_soil(turned, "f_z_n") - _soil(straight, "f_z_n"))) < 5e-3 * np.max(f0)


def test_the_force_turns_with_the_swing(runs):
    """At 0 deg the wedge's horizontal force lies along world x; at 35 deg along the heading
    (cos 35, sin 35): f_y / f_x = tan 35 = 0.7002 wherever the force is not negligible."""
    straight, turned = runs[0.0], runs[SWING_DEG]
    assert np.max(np.abs(_soil(straight, "f_y_n"))) == 0.0
    fx, fy = _soil(turned, "f_x_n"), _soil(turned, "f_y_n")
    big = np.hypot(fx, fy) > 100.0
    assert big.sum() > 100
    assert fy[big] / fx[big] == pytest.approx(math.tan(math.radians(SWING_DEG)), rel=1e-9)


@pytest.mark.parametrize("swing", TURNED)
def test_the_tip_moves_on_the_turned_plane(runs, swing):
    """Tip positions: the 0 deg track turned by the swing about the vertical swing axis."""
    straight, turned = runs[0.0], runs[swing]
    x0, y0 = _soil(straight, "tip_x_m"), _soil(straight, "tip_y_m")
    c, s = math.cos(math.radians(swing)), math.sin(math.radians(swing))
    assert np.max(np.abs(_soil(turned, "tip_x_m") - (c * x0 - s * y0))) < 5e-4
    assert np.max(np.abs(_soil(turned, "tip_y_m") - (s * x0 + c * y0))) < 5e-4
