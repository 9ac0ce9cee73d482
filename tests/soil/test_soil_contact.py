"""Bucket-soil contact (twin.soil.contact, twin.soil.fill): force, trench, fill, invariants."""

import math
from dataclasses import replace

import numpy as np
import pytest

from twin.errors import TwinInputError
from twin.resources import data_path
from twin.soil import (
    BucketFill,
    SoilContact,
    Terrain,
    depth_ramp,
    load_contact_setup,
    load_soil,
    load_soils,
    penetration_force,
    wedge_force,
)

DT = 1e-3
BUCKET, PARAMS = load_contact_setup()
LIP_60 = math.radians(60.0)  # backhoe pulling toward -x: lip angle 60 deg -> rake 60 deg


def drag(contact, x0, x1, z, speed=0.3, lip=LIP_60):
    """Place the tip at (x0, z), pull it horizontally to x1; return the forces of each step."""
    n = int(round(abs(x1 - x0) / (speed * DT)))
    vx = math.copysign(speed, x1 - x0)
    contact.step(x0, z, 0.0, 0.0, lip)
    return [contact.step(x0 + (x1 - x0) * (k + 1) / n, z, vx, 0.0, lip) for k in range(n)]


def test_bundled_files_load_in_si():
    soils = load_soils()
    assert set(soils) == {"loose_sand", "dense_sand", "gravel", "loam", "clay"}
    loam = soils["loam"]
    assert loam.unit_weight == pytest.approx(16.5e3)
    assert loam.cohesion == pytest.approx(10e3)
    assert loam.friction_angle == pytest.approx(math.radians(30.0))
    assert loam.density == pytest.approx(16.5e3 / 9.80665)
    assert BUCKET.width == pytest.approx(0.75)
    assert BUCKET.heaped_capacity == pytest.approx(0.30)
    assert BUCKET.edge_thickness == pytest.approx(0.025)
    assert BUCKET.blade_length == pytest.approx(0.40)
    assert PARAMS.ramp_depth == pytest.approx(0.005)
    assert PARAMS.speed_scale == pytest.approx(0.005)


def test_bad_soil_files_are_refused(tmp_path):
    good = (tmp_path / "s.toml")
    text = """[mud]
unit_weight = { value = 16, unit = "kN/m3", source = "test" }
cohesion = { value = 5, unit = "kPa", source = "test" }
adhesion = { value = 1, unit = "kPa", source = "test" }
friction_angle = { value = 20, unit = "deg", source = "test" }
interface_friction_angle = { value = 15, unit = "deg", source = "test" }
swell_factor = { value = 1.2, unit = "1", source = "test" }
"""
    good.write_text(text)
    assert load_soils(good)["mud"].cohesion == pytest.approx(5e3)
    for bad, words in ((text.replace('unit = "kPa", source = "test" }\nadhesion',
                                     'unit = "kPa" }\nadhesion'), "source"),
                       (text.replace('"kN/m3"', '"kg"'), "unit"),
                       (text + 'colour = { value = 1, unit = "1", source = "x" }\n', "unknown"),
                       (text.replace('value = 20, unit = "deg"', 'value = 80, unit = "deg"'),
                        "maximum")):
        good.write_text(bad)
        with pytest.raises(TwinInputError, match=words):
            load_soils(good)
    with pytest.raises(TwinInputError) as err:  # the words of soil_type ("unknown soil type")
        load_soil("peat")
    assert str(err.value) == (f"{data_path('soils.toml')}: soil: unknown soil type 'peat' "
                              "(expected one of clay, dense_sand, gravel, loam, loose_sand)")


def test_no_force_out_of_the_soil():
    soil = load_soil("clay")
    contact = SoilContact(soil, Terrain.flat(-1.0, 4.0))
    for z in (0.5, 0.01, 0.0):
        for vx, vz in ((-0.3, 0.0), (0.0, -0.5), (0.4, 0.2)):
            f = contact.step(2.0, z, vx, vz, LIP_60)
            assert f.fx == 0.0 and f.fz == 0.0
    assert contact.fill.volume == 0.0 and contact.fill.swept == 0.0


def test_ramp_in_is_smooth():
    assert depth_ramp(0.0, 0.005) == 0.0
    assert depth_ramp(-0.01, 0.005) == 0.0
    assert depth_ramp(0.0025, 0.005) == pytest.approx(0.5)
    assert depth_ramp(0.005, 0.005) == 1.0
    # Entering clay at 0.3 m/s horizontally while descending at 0.1 m/s. A continuous force
    # changes between steps in proportion to the step; a step in the force would not.
    jumps = []
    for dt in (DT, DT / 2):
        contact = SoilContact(load_soil("clay"), Terrain.flat(-1.0, 4.0))
        mags = []
        x, z = 3.0, 0.01
        for _ in range(int(round(0.3 / dt))):
            x -= 0.3 * dt
            z -= 0.1 * dt
            mags.append(contact.step(x, z, -0.3, -0.1, LIP_60).magnitude)
        assert mags[0] == 0.0 and mags[-1] > 2e3
        jumps.append(np.abs(np.diff(mags)).max())
    assert jumps[0] / jumps[1] == pytest.approx(2.0, rel=0.1)


def test_steady_drag_force_is_the_wedge_reaction():
    """Pulling toward -x at 0.3 m/s, 0.3 m deep, rake 60 deg in loam: the force on the bucket
    is -(H u + V n) with u = -x, i.e. fx = +H, fz = -V, scaled by tanh(0.3 / 0.005) = 1."""
    soil = load_soil("loam")
    contact = SoilContact(soil, Terrain.flat(-1.0, 4.0))
    forces = drag(contact, 3.0, 2.5, -0.3)
    f = forces[-1]
    ref = wedge_force(soil, BUCKET.width, 0.3, LIP_60)
    assert f.geometry.depth == pytest.approx(0.3)
    assert f.geometry.rake == pytest.approx(LIP_60)
    assert f.fx == pytest.approx(ref.horizontal, rel=1e-9)
    assert f.fz == pytest.approx(-ref.vertical, rel=1e-9)
    assert f.fx == pytest.approx(9071.6, rel=1e-4)  # hand value, test_soil_reece (loam)
    # moving back along its own trench the wedge stays on the face's side for the first
    # 0.5 mm (side_hysteresis, soil_contact.toml; the side was taken from the motion at
    # once: a one-step force dropout whenever a blade pushing down into the face moved a
    # hair backwards, 13 in the bundled clay dig, none now), then nothing is ahead of it
    x = 2.5 + 0.3 * DT
    back = contact.step(x, -0.3, 0.3, 0.0, LIP_60)
    assert back.geometry.travel == -1.0
    x += 0.3 * DT
    back = contact.step(x, -0.3, 0.3, 0.0, LIP_60)
    assert back.geometry.travel == 1.0
    assert back.fx == 0.0 and back.fz == 0.0


def test_shallow_drag_in_clay_has_the_adhesion_of_the_bucket_blade():
    """At 10 deg rake and 0.2 m the wedge's face is 1.15 m long, the bucket's blade 0.4 m: the
    contact's force is the wedge reaction with the adhesion over the blade (c_a w L = 4.2 kN),
    not over the face (12.1 kN)."""
    soil = load_soil("clay")
    lip = math.radians(10.0)
    f = drag(SoilContact(soil, Terrain.flat(-1.0, 4.0)), 3.0, 2.5, -0.2, lip=lip)[-1]
    assert f.geometry.rake == pytest.approx(lip)
    ref = wedge_force(soil, BUCKET.width, 0.2, lip, blade_length=BUCKET.blade_length)
    assert f.wedge.adhesion_force == pytest.approx(14e3 * 0.75 * 0.4, rel=1e-12)
    assert wedge_force(soil, BUCKET.width, 0.2, lip).adhesion_force == pytest.approx(12094,
                                                                                    rel=1e-3)
    assert f.fx == pytest.approx(ref.horizontal, rel=1e-9)
    assert f.fz == pytest.approx(-ref.vertical, rel=1e-9)


def test_trench_stays_cut_and_second_pass_is_free():
    soil = load_soil("loam")
    contact = SoilContact(soil, Terrain.flat(-1.0, 4.0))
    drag(contact, 3.0, 2.0, -0.3)
    swept = contact.fill.swept
    contact.terrain.break_path()
    contact2 = SoilContact(soil, contact.terrain)  # same terrain, new bucket
    forces = drag(contact2, 2.9, 2.1, -0.3)
    assert max(f.magnitude for f in forces) == 0.0
    assert contact2.fill.swept == 0.0 and swept > 0.2


@pytest.mark.parametrize("name", ["loose_sand", "loam", "clay"])
def test_fill_capacity_and_conservation(name):
    """A long drag overfills the bucket: the loose volume never exceeds the heaped capacity,
    and swept = fill + spilled + dumped (bank volume) at every step. The volume the terrain
    lost equals the swept volume within one grid cell (0.75 m x 0.3 m x 0.01 m)."""
    soil = load_soil(name)
    terrain = Terrain.flat(-1.0, 4.0, dx=0.01)
    contact = SoilContact(soil, terrain)
    n = int(round(2.5 / (0.3 * DT)))
    contact.step(3.5, -0.3, 0.0, 0.0, LIP_60)
    for k in range(n):
        contact.step(3.5 - 2.5 * (k + 1) / n, -0.3, -0.3, 0.0, LIP_60)
        assert contact.fill.loose_volume <= BUCKET.heaped_capacity * (1 + 1e-12)
        assert abs(contact.fill.balance_error()) < 1e-12
    fill = contact.fill
    assert fill.loose_volume == pytest.approx(BUCKET.heaped_capacity)
    assert fill.spilled > 0.1
    assert fill.swept == pytest.approx(0.75 * 0.3 * 2.5, rel=1e-9)
    assert abs(terrain.removed_area * 0.75 - fill.swept) <= 0.75 * 0.3 * 0.01 * 1.0001
    assert fill.mass == pytest.approx(fill.volume * soil.unit_weight / 9.80665)


def test_heap_ahead_loads_the_wedge_once_the_bucket_is_full():
    soil = load_soil("loam")
    contact = SoilContact(soil, Terrain.flat(-1.0, 4.0))
    forces = drag(contact, 3.5, 1.0, -0.3)
    before = [f for f in forces if f.surcharge == 0.0]
    after = [f for f in forces if f.surcharge > 0.0]
    assert before and after
    assert after[-1].fx > 1.1 * before[-1].fx
    # the surcharge of a step is that of the heap before the step
    assert after[-1].surcharge == pytest.approx(contact.fill.heap_surcharge(PARAMS.heap_angle),
                                                rel=1e-3)
    # leaving the soil leaves the heap behind
    contact.step(1.0, 0.2, 0.0, 0.5, LIP_60)
    assert contact.fill.heap == 0.0


def test_heap_surcharge_hand_value():
    """0.1 m3 bank loam heaped: loose area 0.1 * 1.25 / 0.75 = 0.16667 m2, h = sqrt(0.16667 *
    tan 35 deg) = 0.34161 m, q = 0.5 * (16500 / 1.25) * 0.34161 = 2254.6 Pa."""
    fill = BucketFill(BUCKET, load_soil("loam"))
    fill.heap = 0.1
    assert fill.heap_surcharge(math.radians(35)) == pytest.approx(2254.6, rel=1e-4)


def test_penetration_pushes_out_only_while_going_deeper():
    soil = load_soil("clay")
    velocity_law = replace(PARAMS, mobilisation_length=None)
    contact = SoilContact(soil, Terrain.flat(-1.0, 4.0), BUCKET, velocity_law)
    z = 0.0
    for _ in range(600):  # straight down 0.3 m at 0.5 m/s
        z -= 0.5 * DT
        f = contact.step(2.0, z, 0.0, -0.5, LIP_60)
    assert f.fx == pytest.approx(0.0, abs=1e-9)
    expected = penetration_force(soil, BUCKET.width, 0.3, BUCKET.edge_thickness)
    assert f.fz == pytest.approx(expected * math.tanh(0.5 / 0.005), rel=1e-9)
    up = contact.step(2.0, z + 0.5 * DT, 0.0, 0.5, LIP_60)
    assert up.fz == 0.0


def test_heel_first_motion_resists_but_does_not_fill():
    soil = load_soil("loam")
    contact = SoilContact(soil, Terrain.flat(-1.0, 4.0))
    forces = drag(contact, 1.0, 1.5, -0.2)  # pulling toward +x: the lip leads, face behind
    assert forces[-1].fx < 0.0
    assert contact.fill.volume == 0.0
    assert contact.fill.spilled == pytest.approx(contact.fill.swept)


def test_dumping_empties_the_bucket_and_keeps_the_ledger():
    soil = load_soil("gravel")
    contact = SoilContact(soil, Terrain.flat(-1.0, 4.0))
    drag(contact, 3.0, 2.0, -0.3)
    full = contact.fill.volume
    assert full > 0.1
    # lift out, then open the bucket: the lip face turns from 30 deg up to 80 deg down
    for k in range(500):
        contact.step(2.0, -0.3 + 0.002 * (k + 1), 0.0, 0.6, LIP_60)
    kept = []
    for lip_deg in np.linspace(60.0, 170.0, 400):
        contact.step(2.0, 0.7, 0.0, 0.0, math.radians(lip_deg))
        kept.append(contact.fill.volume)
    assert all(b <= a for a, b in zip(kept, kept[1:], strict=False))
    assert contact.fill.volume == 0.0 and contact.fill.mass == 0.0
    assert contact.fill.dumped == pytest.approx(full)
    assert abs(contact.fill.balance_error()) < 1e-12


def test_fill_centroid_turns_with_the_bucket():
    fill = BucketFill(BUCKET, load_soil("loam"))
    dx, dz = fill.com_offset(0.0)  # lip along +x: face normal +z
    assert (dx, dz) == pytest.approx((BUCKET.centroid_along_lip, BUCKET.centroid_across_lip))
    dx, dz = fill.com_offset(math.pi / 2)  # lip up: face normal -x
    assert (dx, dz) == pytest.approx((-BUCKET.centroid_across_lip, BUCKET.centroid_along_lip))


def _arc_dig(dt):
    """Force magnitudes along a circular dig (entry, 0.4 m deep, exit) with steps of dt."""
    contact = SoilContact(load_soil("loam"), Terrain.flat(-1.0, 5.0))
    cx, cz, r = 2.0, 0.6, 1.0
    ts = np.arange(0.0, 4.0, dt)
    th = -math.pi / 2 + 1.1 * np.cos(np.pi * ts / 4.0)  # from right to left, smooth ends
    dth = -1.1 * np.pi / 4.0 * np.sin(np.pi * ts / 4.0)
    mags = []
    for a, da in zip(th, dth, strict=True):
        x, z = cx + r * math.cos(a), cz + r * math.sin(a)
        vx, vz = -r * math.sin(a) * da, r * math.cos(a) * da
        lip = math.radians(60.0) + 0.5 * (a + math.pi / 2)  # the bucket curls as it digs
        mags.append(contact.step(x, z, vx, vz, lip).magnitude)
    return np.array(mags)


def test_force_is_continuous_over_a_curved_dig():
    """Zero before entry and after exit; in between the largest change from one step to the
    next halves when the step halves (a continuous force: a step would not shrink)."""
    coarse, fine = _arc_dig(DT), _arc_dig(DT / 2)
    assert coarse[0] == 0.0 and coarse[-1] == 0.0 and coarse.max() > 5e3
    ratio = np.abs(np.diff(coarse)).max() / np.abs(np.diff(fine)).max()
    assert ratio == pytest.approx(2.0, rel=0.15)
    assert fine.max() == pytest.approx(coarse.max(), rel=0.02)


def test_contact_parameters_can_be_replaced():
    soil = load_soil("loam")
    slow = replace(PARAMS, speed_scale=0.3, mobilisation_length=None)
    contact = SoilContact(soil, Terrain.flat(-1.0, 4.0), BUCKET, slow)
    f = drag(contact, 3.0, 2.8, -0.3)[-1]
    assert f.wedge_scale == pytest.approx(math.tanh(1.0))


def test_force_query_changes_no_state():
    soil = load_soil("loam")
    contact = SoilContact(soil, Terrain.flat(-1.0, 4.0))
    drag(contact, 3.0, 2.7, -0.3)
    heights, fill = contact.terrain.heights, (contact.fill.volume, contact.fill.swept)
    trial = contact.force(2.6, -0.3, -0.3, 0.0, LIP_60)
    np.testing.assert_array_equal(contact.terrain.heights, heights)
    assert (contact.fill.volume, contact.fill.swept) == fill
    assert contact.step(2.6, -0.3, -0.3, 0.0, LIP_60) == trial


def test_displacement_law_mobilises_over_its_length_and_holds_when_still():
    """soil_contact.toml mobilises the soil with the blade's travel (10 mm), not its speed."""
    soil = load_soil("loam")
    length = PARAMS.mobilisation_length
    assert length == pytest.approx(0.010)
    contact = SoilContact(soil, Terrain.flat(-1.0, 4.0), BUCKET, PARAMS)
    x, z, v = 3.0, -0.3, -0.3  # drag toward the machine at 0.3 m/s, 0.3 m deep
    first = None
    for k in range(200):  # 60 mm
        x += v * DT
        f = contact.step(x, z, v, 0.0, LIP_60)
        if k == 10:  # 3.3 mm after entering: a third of the force
            first = f
    assert f.wedge_scale == pytest.approx(f.ramp)  # fully mobilised after 10 mm
    assert 0.2 < first.wedge_scale < 0.5
    assert f.fx > 0.0  # the soil resists the pull toward -x
    # the blade held (almost) still keeps the soil loaded; the velocity law would give
    # tanh(1 um/s / 5 mm/s) ~ 0 (the sign of vx still tells which side is ahead)
    held = contact.step(x, z, -1e-6, 0.0, LIP_60)
    assert held.fx == pytest.approx(f.fx, rel=0.05)


def test_surface_surcharge_adds_to_the_wedge():
    """ContactParams.surface_surcharge (scenario [soil] surcharge_kpa) loads the wedge as
    eq. 4.1's q: the drag force equals wedge_force with that surcharge."""
    import dataclasses

    soil = load_soil("loam")
    params = dataclasses.replace(PARAMS, surface_surcharge=20e3)
    f = drag(SoilContact(soil, Terrain.flat(-1.0, 4.0), BUCKET, params), 3.0, 2.5, -0.3)[-1]
    loaded = wedge_force(soil, BUCKET.width, 0.3, LIP_60, surcharge=20e3,
                         blade_length=BUCKET.blade_length)
    plain = wedge_force(soil, BUCKET.width, 0.3, LIP_60, blade_length=BUCKET.blade_length)
    assert f.fx == pytest.approx(loaded.horizontal, rel=1e-9)
    assert loaded.horizontal > plain.horizontal * 1.1


def test_a_blade_pushing_down_into_the_face_keeps_its_wedge_when_it_moves_back_a_hair():
    # the bundled clay dig's penetration: the tip goes down at ~0.1 m/s and, for a step,
    # 3 mm/s backwards. The side of the wedge was taken from that motion: the trench behind
    # the tip, so 0.3 m of depth read ~0 and the force vanished for the step. Now the wedge
    # stays on the mobilised side and unloads by the 3 um moved (0.03 % of 10 mm).
    soil = load_soil("clay")
    contact = SoilContact(soil, Terrain.flat(-1.0, 4.0))
    x = 2.5037  # between grid nodes, as the tip mostly is (one at its x reads the cut face)
    f = drag(contact, 3.0, x, -0.3)[-1]
    down = contact.step(x + 3e-3 * DT, -0.3 - 0.1 * DT, 3e-3, -0.1, LIP_60)
    assert down.geometry.travel == -1.0
    assert down.geometry.depth == pytest.approx(0.3 + 0.1 * DT, rel=1e-9)
    assert down.fx == pytest.approx(f.fx, rel=2e-3)
