"""Terrain profile and trench (twin.soil.terrain): exact code tests."""

import math

import numpy as np
import pytest

from twin.errors import TwinInputError
from twin.soil import Terrain


def test_height_is_piecewise_linear_and_held_beyond_the_ends():
    t = Terrain(0.0, 0.5, [0.0, 1.0, 0.0])
    assert t.height(0.25) == pytest.approx(0.5)
    assert t.height(0.75) == pytest.approx(0.5)
    assert t.height(-3.0) == 0.0 and t.height(9.0) == 0.0
    assert t.slope(0.2) == pytest.approx(math.atan(2.0))
    assert t.slope(0.7) == pytest.approx(-math.atan(2.0))


def test_heights_at_gives_height_bit_for_bit():
    """The recorder's vectorised profile: the same values as height() at every station, on
    nodes, between them and beyond both ends, on a cut trench."""
    t = Terrain.from_points([0.5, 3.0, 5.0, 9.0], [0.0, -0.3, 0.1, 0.2], dx=0.01)
    for k in range(300):
        t.cut(3.0 + 0.003 * k, -0.2 - 0.0005 * k)
    rng = np.random.default_rng(3)
    xs = np.concatenate([np.linspace(t.x0, t.x[-1], 200), t.x, rng.uniform(-1.0, 11.0, 2000),
                         [t.x0 - 1e-12, t.x[-1] + 1e-12]])
    expected = np.array([t.height(float(x)) for x in xs])
    assert np.array_equal(t.heights_at(xs), expected)
    assert t.heights_at([1.0]).shape == (1,)


def test_from_points_resamples():
    t = Terrain.from_points([0.0, 1.0, 2.0], [0.0, 0.5, 0.5], dx=0.1)
    assert t.x.size == 21
    assert t.height(0.5) == pytest.approx(0.25)
    assert t.height(1.5) == pytest.approx(0.5)


@pytest.mark.parametrize("args", [(0.0, 0.1, [1.0]), (0.0, 0.0, [0, 1]), (0.0, 0.1, [0, np.nan])])
def test_bad_profiles_are_refused(args):
    with pytest.raises(TwinInputError):
        Terrain(*args)


def test_cut_removes_exactly_the_area_it_reports():
    t = Terrain.flat(0.0, 2.0, dx=0.01)
    a0 = t.area()
    removed = t.cut(1.5, 0.1)  # first point above ground: nothing
    assert removed == 0.0
    removed += t.cut(1.5, -0.2)  # plunge over the node at x = 1.5
    for x in np.linspace(1.5, 0.5, 201)[1:]:
        removed += t.cut(float(x), -0.2)
    assert removed == pytest.approx(a0 - t.area(), abs=1e-14)
    assert t.removed_area == pytest.approx(removed, abs=1e-14)
    # nodes from 0.5 to 1.5 m are at the tip depth: 101 nodes, 1.0 m of trench 0.2 m deep
    assert np.all(np.isclose(t.heights[50:151], -0.2))
    assert removed == pytest.approx(0.2 * 1.0 + 0.2 * 0.01, rel=1e-9)


def test_trench_stays_cut():
    t = Terrain.flat(0.0, 2.0, dx=0.02)
    for x in np.linspace(1.8, 0.2, 81):
        t.cut(float(x), -0.3)
    cut = t.heights
    t.break_path()
    # a shallower pass and a pass in the air change nothing
    for x in np.linspace(1.8, 0.2, 81):
        assert t.cut(float(x), -0.1) == 0.0
    for x in np.linspace(0.2, 1.8, 81):
        assert t.cut(float(x), 0.5) == 0.0
    np.testing.assert_array_equal(t.heights, cut)


def test_surface_ahead_is_uncut_and_continuous_during_a_pass():
    """While the tip cuts a level trench, the surface ahead stays the original ground, so the
    depth seen by the blade is constant (no saw-tooth at the grid frequency)."""
    t = Terrain.flat(0.0, 2.0, dx=0.01)
    heights_ahead = []
    for x in np.linspace(1.5, 0.5, 777):  # steps that do not divide the grid
        heights_ahead.append(t.surface_ahead(float(x), -1.0)[0])
        t.cut(float(x), -0.25)
    assert max(abs(h) for h in heights_ahead) == 0.0
    # behind the tip, the trench
    assert t.surface_ahead(1.0, +1.0)[0] == pytest.approx(-0.25)


def test_surface_ahead_on_a_slope():
    t = Terrain.from_points([0.0, 2.0], [0.0, 1.0], dx=0.05)
    z, ang = t.surface_ahead(1.0, +1.0)
    assert z == pytest.approx(0.525)
    assert ang == pytest.approx(math.atan(0.5))
    z, ang = t.surface_ahead(1.0, -1.0)
    assert z == pytest.approx(0.475)
