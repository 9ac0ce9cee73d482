"""The Rerun recording of a run, built headless and read back with Rerun's own reader."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import McapReader, RrdReader

from twin.io.reader import RunLog
from twin.io.synthetic import demo_topics, expected_count, write_synthetic_run
from twin.io.topics import TF
from twin.resources import bundled_path
from twin.viz.blueprint import plan_series
from twin.viz.convert import viewer_command, write_rrd
from twin.viz.recording import decimation, pressure_rgb

URDF = Path(__file__).parent / "data" / "tiny_excavator.urdf"
DURATION_S, RATE_HZ, RATE_3D_HZ = 2.0, 1000.0, 50.0
N = expected_count(DURATION_S, RATE_HZ)          # 2001 samples per topic
N_3D = expected_count(DURATION_S, RATE_3D_HZ)    # 101 frames of the 3D scene
N_TERRAIN = expected_count(DURATION_S, 10.0)     # 21 terrain profiles


@pytest.fixture(scope="module")
def run_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("view") / "run.mcap"
    write_synthetic_run(path, duration_s=DURATION_S, rate_hz=RATE_HZ, attachments={
        "urdf/tiny_excavator.urdf": ("application/xml", URDF.read_bytes())})
    return path


@pytest.fixture(scope="module")
def rrd(run_log: Path) -> tuple[Path, object]:
    out = run_log.with_suffix(".rrd")
    contents = write_rrd(RunLog.open(run_log), out, rate_3d_hz=RATE_3D_HZ)
    return out, contents


def _rows(path: Path) -> tuple[dict[str, int], dict[str, set[str]]]:
    """Temporal rows and all component columns per entity, from Rerun's RRD reader."""
    rows: dict[str, int] = defaultdict(int)
    columns: dict[str, set[str]] = defaultdict(set)
    for chunk in RrdReader(path).stream():
        names = set(chunk.to_record_batch().schema.names)
        columns[chunk.entity_path] |= {n for n in names if ":" in n}
        if not chunk.is_static:
            rows[chunk.entity_path] += chunk.num_rows
    return rows, columns


def _static_row(path: Path, entity: str) -> dict:
    chunk = next(c for c in RrdReader(path).stream() if c.entity_path == entity and c.is_static)
    return chunk.to_record_batch().to_pylist()[0]


def test_recording_has_the_machine_in_3d(rrd: tuple[Path, object]) -> None:
    path, contents = rrd
    rows, columns = _rows(path)
    for link in ("base_link", "cab", "boom", "arm", "bucket"):
        geometry = f"/urdf/tiny_excavator/visual_geometries/{link}/visual_0"
        assert "CoordinateFrame:frame" in columns[geometry], link
    assert "Boxes3D:half_sizes" in columns["/urdf/tiny_excavator/visual_geometries/boom/visual_0"]
    for link in ("base_link", "boom", "arm", "bucket"):  # moved by /tf, decimated to 50 Hz
        assert rows[f"/world/frames/{link}"] == N_3D
        assert "Transform3D:parent_frame" in columns[f"/world/frames/{link}"]
    world = _static_row(path, "/world/frames/world")
    assert (world["Transform3D:parent_frame"], world["Transform3D:child_frame"]) == \
        (["tf#/"], ["world"])
    # the cab is not on /tf: it keeps its URDF joint transform
    assert "Transform3D:child_frame" in columns["/world/urdf_joints/j_cab"]
    for cylinder in ("boom", "arm", "bucket"):
        entity = f"/world/cylinders/{cylinder}"
        assert rows[entity] == N_3D and "LineStrips3D:colors" in columns[entity]
    assert rows["/world/soil/tip_force"] == N_3D
    assert rows["/world/soil/tip_path"] == N_3D
    assert rows["/world/terrain/profile"] == N_TERRAIN
    assert rows["/world/terrain/section"] == N_TERRAIN
    assert "Mesh3D:vertex_positions" in columns["/world/terrain/section"]
    assert "LineStrips3D:strips" in columns["/world/terrain/initial"]
    assert not contents.notes


def _strips_per_row(path: Path, entity: str) -> set[int]:
    counts = set()
    for chunk in RrdReader(path).stream():
        if chunk.entity_path == entity and not chunk.is_static:
            strips = chunk.to_record_batch().column("LineStrips3D:strips").to_pylist()
            counts |= {len(row) for row in strips}
    return counts


def test_cylinders_without_sizes_are_two_halves(rrd: tuple[Path, object]) -> None:
    path, _ = rrd
    assert _strips_per_row(path, "/world/cylinders/boom") == {2}


def test_cylinders_to_scale_with_the_machine_file(tmp_path: Path) -> None:
    """With the machine file attached (as twin run does), each cylinder is drawn as cap
    chamber, annulus and rod, the rod with its real radius."""
    log = tmp_path / "sized.mcap"
    machine = bundled_path("urdf", "es850zt.machine.toml").read_bytes()
    write_synthetic_run(log, duration_s=0.1, attachments={
        "urdf/tiny_excavator.urdf": ("application/xml", URDF.read_bytes()),
        "es850zt.machine.toml": ("application/toml", machine)})
    out = tmp_path / "sized.rrd"
    contents = write_rrd(RunLog.open(log), out)
    assert not contents.notes
    assert _strips_per_row(out, "/world/cylinders/boom") == {3}
    radii = next(c.to_record_batch().column("LineStrips3D:radii").to_pylist()[0]
                 for c in RrdReader(out).stream()
                 if c.entity_path == "/world/cylinders/boom" and not c.is_static)
    assert radii == pytest.approx([0.6 * 0.110, 0.6 * 0.110, 0.030])  # 110/60 mm boom


def _blueprint_values(path: Path) -> dict[str, list]:
    """Every component of the saved default blueprint, by column name."""
    reader = RrdReader(path)
    values: dict[str, list] = defaultdict(list)
    for chunk in reader.stream(store=reader.blueprints()[0]):
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if ":" in name:
                values[name] += batch.column(name).to_pylist()
    return values


def test_blueprint_places_the_eye_and_fills_the_boxes(rrd: tuple[Path, object]) -> None:
    values = _blueprint_values(rrd[0])
    [[position]], [[target]] = values["EyeControls3D:position"], values["EyeControls3D:look_target"]
    assert position[1] < -5.0 < target[1]  # on the machine's right side, metres away
    assert values["EyeControls3D:eye_up"] == [[[0.0, 0.0, 1.0]]]
    assert values["Boxes3D:fill_mode"] == [[3]]  # FillMode.Solid for the URDF boxes
    names = {n for row in values["ViewBlueprint:display_name"] for n in row}
    assert {"pump [bar]", "cylinders [bar]", "energy losses [kJ]"} <= names
    assert any(n.startswith("machine (cylinder pressure: blue 0 to red ") for n in names)
    # every plotted entity of every view has its colour
    assert len(values["SeriesLines:colors"]) > 100


def test_recording_has_every_time_series_with_all_samples(rrd: tuple[Path, object],
                                                          run_log: Path) -> None:
    path, contents = rrd
    rows, _ = _rows(path)
    plan = plan_series(RunLog.open(run_log).topics)
    entities = [c.entity for c in plan.channels()]
    assert len(entities) > 80 and set(contents.series_samples) == set(entities)
    for entity in entities:
        assert rows["/" + entity] == N, entity
    assert "plots/pump/p_s_bar" in entities and "plots/valve/boom/x_main_mm" in entities
    assert not any("anchor" in e for e in entities)
    assert [t.name for t in plan.tabs][:4] == ["overview", "pump", "valve boom", "valve arm"]
    assert "plots/cylinder/boom/force_kN" in entities and "plots/joints/qd_boom_deg_s" in entities


def test_plotted_values_are_in_edge_units(rrd: tuple[Path, object], run_log: Path) -> None:
    path, _ = rrd
    batch = next(c.to_record_batch() for c in RrdReader(path).stream()
                 if c.entity_path == "/plots/pump/p_s_bar" and not c.is_static)
    plotted = np.array(batch.column("Scalars:scalars").to_pylist(), dtype=float).reshape(-1)
    times_ns = batch.column("sim_time").cast("int64").to_numpy()
    _, p_pa, _ = RunLog.open(run_log).channel("/pump", "p_s_pa")
    assert np.array_equal(times_ns, np.arange(N) * 1_000_000)  # the log's 1 kHz in ns
    assert np.allclose(plotted, p_pa / 1e5, rtol=1e-12)
    batch = next(c.to_record_batch() for c in RrdReader(path).stream()
                 if c.entity_path == "/plots/cylinder/boom/force_kN" and not c.is_static)
    plotted = np.array(batch.column("Scalars:scalars").to_pylist(), dtype=float).reshape(-1)
    _, force_n, _ = RunLog.open(run_log).channel("/cylinder/boom", "force_n")
    assert np.allclose(plotted, force_n / 1e3, rtol=1e-12)


def test_blueprint_is_saved_with_the_recording(rrd: tuple[Path, object]) -> None:
    path, _ = rrd
    assert RrdReader(path).blueprints(), "the default blueprint is in the file"


def test_rerun_cli_verifies_the_file(rrd: tuple[Path, object]) -> None:
    path, _ = rrd
    env = {**os.environ, "CI": "1"}  # the Rerun CLI sends no usage data on CI
    result = subprocess.run([*viewer_command(), "rrd", "verify", str(path)],
                            capture_output=True, text=True, env=env, timeout=120)
    assert result.returncode == 0, result.stderr


def test_rerun_mcap_loader_reads_the_log_itself(run_log: Path) -> None:
    """Rerun's own MCAP loader decodes every twin topic and maps /tf to transforms."""
    rows: dict[str, int] = defaultdict(int)
    columns: dict[str, set[str]] = defaultdict(set)
    for chunk in McapReader(run_log, timeline_type="duration_ns").stream():
        columns[chunk.entity_path] |= set(chunk.to_record_batch().schema.names)
        if not chunk.is_static:
            rows[chunk.entity_path] += chunk.num_rows
    for topic, spec in demo_topics().items():
        assert f"{spec.schema}:message" in columns[topic], topic
        assert rows[topic] == (N_TERRAIN if topic.endswith("terrain") else N)
    assert "Transform3D:child_frame" in columns[TF]
    assert rows[TF] == 4 * N  # one row per link and sample


def test_log_without_urdf_or_transforms_gives_plots_only(tmp_path: Path) -> None:
    from twin.io.log import RunLogWriter
    from twin.io.schemas import TopicSpec

    log_path = tmp_path / "plain.mcap"
    spec = TopicSpec("twin.Pump", [("p_s_pa", "Pa", "supply")])
    with RunLogWriter(log_path, topics={"/pump": spec}) as log:
        for k in range(10):
            log.write("/pump", k * 0.1, [1e5 * k])
    out = tmp_path / "plain.rrd"
    contents = write_rrd(RunLog.open(log_path), out)
    rows, _ = _rows(out)
    assert rows["/plots/pump/p_s_bar"] == 10 and not contents.entities_3d


def test_pressure_ramp_and_decimation() -> None:
    rgb = pressure_rgb(np.array([0.0, 100e5, 200e5, 400e5, -1.0]), 200e5)
    assert rgb.dtype == np.uint8
    assert rgb[0].tolist() == [40, 60, 230] and rgb[2].tolist() == [230, 30, 30]
    assert rgb[3].tolist() == rgb[2].tolist() and rgb[4].tolist() == rgb[0].tolist()
    assert rgb[1].tolist() == [40, 200, 60]
    t = np.arange(0, 1.0005, 0.001)
    keep = decimation(t, 50.0)
    assert keep.size == 51 and np.allclose(np.diff(t[keep]), 0.02)
    assert decimation(np.zeros(0), 50.0).size == 0


def test_recording_from_a_subprocess_without_display(run_log: Path, tmp_path: Path) -> None:
    """Headless: no DISPLAY, CI set; nothing is spawned, the file is written."""
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["CI"] = "1"
    log = tmp_path / "run.mcap"
    log.write_bytes(run_log.read_bytes())
    result = subprocess.run([sys.executable, "-m", "twin.cli", "view", str(log)],
                            capture_output=True, text=True, env=env, timeout=300)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "run.rrd").is_file() and "wrote" in result.stdout


def test_the_planned_tip_is_drawn_beside_the_tip_in_the_turned_plane(tmp_path: Path) -> None:
    """A tip-space plan's tip (/operator tip_plan_x_m, tip_plan_z_m: the working plane) is
    a trail in the 3D view, in the plane the swing turned to, as far from the tip as the
    logged tip error; the synthetic log of the other tests (no plan) has none."""
    from twin.io import topics as tp
    from twin.io.log import RunLogWriter

    swing = math.radians(30.0)
    forward = np.array([math.cos(swing), math.sin(swing), 0.0])
    op = tp.operator_topic(["boom"], planned=["boom"], tip_planned=True)
    joints = tp.joint_states_topic(["swing"])
    log = tmp_path / "plan.mcap"
    with RunLogWriter(log, topics={tp.SOIL: tp.SOIL_STATE, tp.OPERATOR: op,
                                   tp.JOINTS: joints}) as w:
        for k in range(5):
            t, tip = 0.1 * k, 5.0 * forward + np.array([0.0, 0.0, -0.2])
            soil = [0.0] * len(tp.SOIL_STATE.fields)
            at = tp.SOIL_STATE.names.index("tip_x_m")
            soil[at:at + 3] = tip.tolist()
            w.write(tp.SOIL, t, soil)
            w.write(tp.JOINTS, t, [swing, 0.0])
            # planned: 3 cm further out and 4 cm higher, so 5 cm away
            w.write(tp.OPERATOR, t, [0.0, 0.0, 157.0, 1.2, 5.03, -0.16, 0.05])
    out = tmp_path / "plan.rrd"
    contents = write_rrd(RunLog.open(log), out)
    assert "world/soil/tip_plan" in contents.entities_3d
    positions = [row for chunk in RrdReader(out).stream()
                 if chunk.entity_path == "/world/soil/tip_plan" and not chunk.is_static
                 for row in chunk.to_record_batch().column("Points3D:positions").to_pylist()]
    assert len(positions) == 5
    for (point,) in positions:
        assert point == pytest.approx((5.03 * forward + [0.0, 0.0, -0.16]).tolist(), abs=1e-6)
        assert np.linalg.norm(np.array(point) - tip) == pytest.approx(0.05, abs=1e-6)


def test_a_log_without_a_plan_draws_no_planned_tip(rrd: tuple[Path, object]) -> None:
    path, contents = rrd
    assert "/world/soil/tip_plan" not in _rows(path)[0]
    assert not any(e.endswith("tip_plan") for e in contents.entities_3d)
