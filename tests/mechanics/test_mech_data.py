"""Machine data file and URDF: contents, the generated URDF, refusal of bad files (code tests)."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pinocchio as pin
import pytest

from twin.errors import TwinInputError
from twin.mechanics.machine import default_machine_toml, default_urdf
from twin.mechanics.machine_data import load_machine_data
from twin.mechanics.urdf import load_urdf

REPO = Path(__file__).resolve().parents[2]


def test_bundled_machine_data_in_si():
    data = load_machine_data(default_machine_toml())
    assert [c.name for c in data.cylinders] == ["boom", "arm", "bucket"]
    boom = data.cylinders[0]
    # REFERENCE.md (EST): boom 110/60 mm, stroke 850 mm
    assert (boom.bore, boom.rod, boom.stroke) == pytest.approx((0.110, 0.060, 0.850))
    assert boom.max_length == pytest.approx(boom.min_length + 0.850)
    assert boom.area_head == pytest.approx(math.pi / 4 * 0.11**2)
    assert boom.area_rod == pytest.approx(math.pi / 4 * (0.11**2 - 0.06**2))
    assert boom.dead_volume_head == pytest.approx(215e-6)
    assert data.loop_frames == ("connecting_link_bucket_pin", "bucket_link_pin")
    assert data.passive_joints == ("side_link", "connecting_link")
    assert all(data.sources[k] for k in data.sources)


def test_urdf_is_what_the_design_sheet_writes():
    spec = importlib.util.spec_from_file_location("es850zt_design",
                                                  REPO / "urdf" / "es850zt_design.py")
    sheet = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(sheet)
    assert (REPO / "urdf" / "es850zt.urdf").read_text() == sheet.urdf_text()


def test_urdf_tree_and_masses():
    model, masses = load_urdf(default_urdf())
    assert model.check(model.createData())
    assert [model.names[j] for j in range(1, model.njoints)] == [
        "swing", "boom", "arm", "bucket", "side_link", "connecting_link"]
    # REFERENCE.md (EST): boom 500, arm 220, bucket 200 kg; operating weight 8.5 t
    assert (masses["boom"], masses["arm"], masses["bucket"]) == (500.0, 220.0, 200.0)
    assert sum(masses.values()) == pytest.approx(8500.0)
    assert sum(i.mass for i in model.inertias) == pytest.approx(8500.0)
    for j in range(1, model.njoints):  # every inertia physically valid
        inertia = model.inertias[j]
        assert inertia.mass > 0
        assert pin.Inertia(inertia).isApprox(inertia)


GOOD = default_machine_toml().read_text()


@pytest.mark.parametrize(("edit", "message"), [
    (lambda t: t.replace('bore = { value = 110, unit = "mm"', 'bore = { value = 110'),
     "cylinders.boom.bore.unit: missing unit"),
    (lambda t: t.replace('rod = { value = 60,', 'rod = { value = 160,'),
     "not thinner than the bore"),
    (lambda t: t.replace('stroke = { value = 850, unit = "mm"',
                         'stroke = { value = 850, unit = "bar"'),
     "unit 'bar' is a pressure"),
    (lambda t: t.split("[cylinders.boom]")[0], "no [cylinders.<name>] section"),
    (lambda t: t.replace("[loop]", "[loop\n"), "not valid TOML"),
])
def test_bad_machine_data(tmp_path, edit, message):
    path = tmp_path / "m.toml"
    path.write_text(edit(GOOD))
    with pytest.raises(TwinInputError) as exc:
        load_machine_data(path)
    assert message in str(exc.value)
    assert str(path) in str(exc.value)


def test_a_dead_volume_of_zero_is_refused(tmp_path):
    """The machine data allowed 0 (the bench cylinder did not): the head chamber's volume at
    full retraction is the dead volume plus the hose's, which may be 0, and the chamber's
    pressure rate divides by it."""
    path = tmp_path / "m.toml"
    path.write_text(GOOD.replace('dead_volume_head = { value = 215,', 'dead_volume_head = { '
                                 'value = 0,'))
    with pytest.raises(TwinInputError) as exc:
        load_machine_data(path)
    assert str(exc.value).startswith(f"{path}: cylinders.boom.dead_volume_head: value 0 cm3 is "
                                     "not positive (expected a value > 0 cm3 and <= 50000 cm3")


def test_the_machine_and_the_bench_cylinder_share_one_geometry_schema():
    """The ranges were written twice, with different bounds (bore <= 1 m against 2 m)."""
    from twin.hydraulics.cylinder import CYLINDER_SCHEMA  # noqa: PLC0415
    from twin.mechanics.machine_data import schema_for  # noqa: PLC0415

    machine = schema_for(["boom"])
    for key in ("bore", "rod", "stroke", "min_length", "dead_volume_head", "dead_volume_rod"):
        assert machine[f"cylinders.boom.{key}"] == CYLINDER_SCHEMA[f"bench.{key}"], key
