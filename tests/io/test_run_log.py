"""Run log: written by twin, read back by the plain ``mcap`` reader and by ``RunLog``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from google.protobuf import descriptor_pb2
from mcap.reader import make_reader
from mcap.writer import Writer
from mcap_protobuf.decoder import DecoderFactory

from twin.errors import TwinInputError
from twin.io.log import RunLogWriter, channel_metadata, git_revision
from twin.io.reader import RunLog
from twin.io.schemas import Field, TopicSpec, compile_topic, proto_source
from twin.io.synthetic import (
    TERRAIN_POINTS,
    demo_topics,
    expected_count,
    sample_values,
    terrain_profile,
    transforms,
    write_foreign_mcap,
    write_synthetic_run,
)
from twin.io.topics import TERRAIN, TF

URDF = Path(__file__).parents[1] / "viz" / "data" / "tiny_excavator.urdf"
DURATION_S, RATE_HZ, TERRAIN_HZ = 2.0, 1000.0, 10.0


def _attachments() -> dict[str, tuple[str, bytes]]:
    return {"scenario.toml": ("application/toml", b'name = "synthetic"\nduration = 2.0\n'),
            "urdf/tiny_excavator.urdf": ("application/xml", URDF.read_bytes()),
            "params/pump.toml": ("application/toml", b"[pump]\n")}


@pytest.fixture(scope="module")
def run_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("log") / "run.mcap"
    write_synthetic_run(path, duration_s=DURATION_S, rate_hz=RATE_HZ,
                        terrain_rate_hz=TERRAIN_HZ, attachments=_attachments(),
                        metadata={"param_hash": "abc123", "solver.macro_step_s": "0.001"})
    return path


# -- the plain mcap reader (not twin's code) ------------------------------------------------
def test_plain_mcap_reader_finds_every_topic_schema_and_count(run_log: Path) -> None:
    with run_log.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    topics = {ch.topic: ch for ch in summary.channels.values()}
    specs = demo_topics()
    assert set(topics) == set(specs) | {TF}
    counts = summary.statistics.channel_message_counts
    n = expected_count(DURATION_S, RATE_HZ)  # 2001 samples: 0 .. 2 s at 1 kHz
    for topic, spec in specs.items():
        ch = topics[topic]
        schema = summary.schemas[ch.schema_id]
        assert (ch.message_encoding, schema.encoding, schema.name) == \
            ("protobuf", "protobuf", spec.schema)
        fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
        message = fds.file[0].message_type[0]
        assert [f.name for f in message.field] == spec.names
        assert json.loads(ch.metadata["units"]) == spec.units
        expected = expected_count(DURATION_S, TERRAIN_HZ) if topic == TERRAIN else n
        assert counts[ch.id] == expected, topic
    tf = topics[TF]
    assert summary.schemas[tf.schema_id].name == "foxglove.FrameTransforms"
    assert counts[tf.id] == n
    assert summary.statistics.message_start_time == 0
    assert summary.statistics.message_end_time == int(DURATION_S * 1e9)
    assert summary.chunk_indexes, "the log is chunked and indexed"


def test_plain_mcap_reader_decodes_messages_at_sim_time(run_log: Path) -> None:
    specs = demo_topics()
    index = list(specs).index("/pump")
    with run_log.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        decoded = list(reader.iter_decoded_messages(topics=["/pump"]))
    times = np.array([m.log_time for _, _, m, _ in decoded])
    assert np.array_equal(times, np.arange(expected_count(DURATION_S, RATE_HZ)) * 1_000_000)
    _, _, message, pump = decoded[1234]
    t = message.log_time / 1e9
    assert [getattr(pump, n) for n in specs["/pump"].names] == \
        pytest.approx(sample_values("/pump", specs["/pump"], index, t), rel=1e-13)
    # twin's reader gives exactly what the plain reader decodes
    series = RunLog.open(run_log).channels("/pump")
    for name in specs["/pump"].names:
        assert np.array_equal(series[name], [getattr(d, name) for _, _, _, d in decoded])


def test_plain_mcap_reader_finds_attachments_and_metadata(run_log: Path) -> None:
    with run_log.open("rb") as fh:
        reader = make_reader(fh)
        attachments = {a.name: (a.media_type, a.data) for a in reader.iter_attachments()}
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    assert attachments == _attachments()
    meta = metadata["twin"]
    assert meta["twin_version"] and meta["log_format"] == "1"
    assert meta["param_hash"] == "abc123" and meta["solver.macro_step_s"] == "0.001"
    assert meta.get("git_revision") == git_revision()
    assert metadata["twin.run_end"]["status"] == "complete"
    assert float(metadata["twin.run_end"]["t_end_s"]) == DURATION_S


def test_frame_transforms_in_foxglove_schema(run_log: Path) -> None:
    with run_log.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        _, _, message, tf = next(iter(reader.iter_decoded_messages(topics=[TF])))
    expected = transforms(0.0)
    assert [(ft.parent_frame_id, ft.child_frame_id) for ft in tf.transforms] == \
        [(p, c) for p, c, _, _ in expected]
    boom = tf.transforms[1]
    assert (boom.rotation.y, boom.rotation.w) == pytest.approx(expected[1][3][1::2])
    assert boom.timestamp.ToNanoseconds() == message.log_time == 0


def test_schema_is_documented_with_units() -> None:
    spec = demo_topics()["/pump"]
    fds = descriptor_pb2.FileDescriptorSet.FromString(compile_topic(spec).descriptor_set)
    locations = fds.file[0].source_code_info.location
    comments = {tuple(loc.path): loc.leading_comments for loc in locations}
    assert "pump" in comments[(4, 0)]
    for i, f in enumerate(spec.fields):
        assert f"[{f.unit}]" in comments[(4, 0, 2, i)] and f.doc in comments[(4, 0, 2, i)]
    text = proto_source(spec)
    assert "optional double p_s_pa = 1;" in text
    assert "// pump delivery (supply) pressure [Pa]" in text


# -- RunLog ---------------------------------------------------------------------------------
def test_runlog_channels_with_units(run_log: Path) -> None:
    log = RunLog.open(run_log)
    assert log.complete and not log.recovered
    assert log.topics["/pump"].units["p_s_pa"] == "Pa"
    assert log.topics["/cylinder/boom"].message_count == expected_count(DURATION_S, RATE_HZ)
    t, p, unit = log.channel("/pump", "p_s_pa")
    specs = demo_topics()
    index = list(specs).index("/pump")
    assert unit == "Pa" and t[0] == 0.0 and t[-1] == DURATION_S
    assert np.allclose(np.diff(t), 1e-3, rtol=0, atol=1e-12)
    assert p[500] == pytest.approx(sample_values("/pump", specs["/pump"], index, t[500])[0],
                                   rel=1e-13)
    series = log.channels("/cylinder/arm")
    assert series.unit("q_a_m3s") == "m3/s" and series["length_m"].shape == t.shape
    df = log.to_pandas("/pump")
    assert list(df.columns) == specs["/pump"].names and df.index.name == "time_s"
    assert df.attrs["units"]["shaft_torque_nm"] == "N*m"
    assert log.attachments["scenario.toml"].media_type == "application/toml"
    assert log.metadata["param_hash"] == "abc123"


def test_runlog_terrain_arrays_and_transforms(run_log: Path) -> None:
    log = RunLog.open(run_log)
    terrain = log.channels(TERRAIN)
    assert terrain["z_m"].shape == (expected_count(DURATION_S, TERRAIN_HZ), TERRAIN_POINTS)
    k = 7
    assert np.array_equal(terrain["z_m"][k], terrain_profile(terrain.time[k], terrain["x_m"][k]))
    tracks = log.transforms()
    assert set(tracks) == {"base_link", "boom", "arm", "bucket"}
    arm = tracks["arm"]
    assert arm.translation.shape == (expected_count(DURATION_S, RATE_HZ), 3)
    assert set(arm.parents) == {"boom"}
    expected = transforms(arm.time_s[321])[2]
    assert np.allclose(arm.rotation_xyzw[321], expected[3])


def test_special_values_round_trip(tmp_path: Path) -> None:
    spec = TopicSpec("twin.Test", [("a_pa", "Pa"), ("b_m", "m"), ("c", "1")])
    rows = [[0.0, 0.0, 0.0], [-0.0, math.inf, -math.inf], [math.nan, 1e300, -5e-324]]
    path = tmp_path / "special.mcap"
    with RunLogWriter(path, topics={"/t": spec}) as log:
        for k, row in enumerate(rows):
            log.write("/t", k * 0.5, row)
    series = RunLog.open(path).channels("/t")
    got = np.stack([series[n] for n in spec.names], axis=1)
    assert np.array_equal(got, np.array(rows), equal_nan=True)
    assert np.signbit(got[1, 0])


def test_messages_from_another_writer_with_missing_fields(tmp_path: Path) -> None:
    """A message without some field (not twin's fixed layout) reads with NaN there."""
    spec = TopicSpec("twin.Test", [("a_pa", "Pa"), ("b_m", "m")])
    compiled = compile_topic(spec)
    path = tmp_path / "other_writer.mcap"
    with path.open("wb") as fh:
        w = Writer(fh)
        w.start()
        sid = w.register_schema(spec.schema, "protobuf", compiled.descriptor_set)
        cid = w.register_channel("/t", "protobuf", sid, metadata=channel_metadata(spec))
        for k, kwargs in enumerate([{"a_pa": 1.0, "b_m": 2.0}, {"b_m": 3.0}]):
            data = compiled.message_class(**kwargs).SerializeToString()
            w.add_message(cid, log_time=k * 1000, data=data, publish_time=k * 1000)
        w.finish()
    series = RunLog.open(path).channels("/t")
    assert np.array_equal(series["a_pa"], [1.0, np.nan], equal_nan=True)
    assert np.array_equal(series["b_m"], [2.0, 3.0])


def test_unchunked_mcap_is_read_linearly(tmp_path: Path) -> None:
    spec = TopicSpec("twin.Test", [("a_pa", "Pa")])
    compiled = compile_topic(spec)
    path = tmp_path / "unchunked.mcap"
    with path.open("wb") as fh:
        w = Writer(fh, use_chunking=False)
        w.start()
        sid = w.register_schema(spec.schema, "protobuf", compiled.descriptor_set)
        cid = w.register_channel("/t", "protobuf", sid, metadata=channel_metadata(spec))
        for k in range(5):
            data = compiled.message_class(a_pa=float(k)).SerializeToString()
            w.add_message(cid, log_time=k * 1000, data=data, publish_time=k * 1000)
        w.finish()
    log = RunLog.open(path)
    assert not log.recovered
    assert np.array_equal(log.channels("/t")["a_pa"], np.arange(5.0))


# -- writer status and misuse ---------------------------------------------------------------
SMALL = {"/t": TopicSpec("twin.Small", [("x_m", "m", "position")])}


@pytest.mark.parametrize(("error", "status"), [(KeyboardInterrupt, "interrupted"),
                                               (RuntimeError, "failed: RuntimeError: boom")])
def test_an_exception_still_finishes_the_file(tmp_path: Path, error: type, status: str) -> None:
    path = tmp_path / "stopped.mcap"
    with pytest.raises(error), RunLogWriter(path, topics=SMALL) as log:
        for k in range(100):
            log.write("/t", k * 1e-3, [k])
        raise error("boom")
    log = RunLog.open(path)
    assert log.run_end is not None
    assert (log.run_end["status"], log.run_end["messages"]) == (status, "100")
    assert float(log.run_end["t_end_s"]) == pytest.approx(0.099, abs=1e-12)
    assert not log.complete and log.channels("/t")["x_m"][-1] == 99


def test_ctrl_c_while_a_chunk_is_written_still_finishes_the_file(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """An interrupt inside the batch flush (here: as the third chunk goes out) loses that
    chunk's messages, but close() must still write the run-end record and the summary."""
    from twin.io import mcap_stream

    real = mcap_stream.McapStream._write_chunk
    calls = []

    def interrupted_third(self, parts, index):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(self, parts, index)

    monkeypatch.setattr(mcap_stream.McapStream, "_write_chunk", interrupted_third)
    path = tmp_path / "ctrl_c.mcap"
    with pytest.raises(KeyboardInterrupt), RunLogWriter(path, topics=SMALL,
                                                        chunk_size=1024) as log:
        for k in range(10_000):
            log.write("/t", k * 1e-3, [k])
    log = RunLog.open(path)
    assert log.run_end is not None and log.run_end["status"] == "interrupted"
    x = log.channels("/t")["x_m"]
    assert x[0] == 0 and np.all(np.diff(x) > 0)  # what was written reads back in order
    assert 0 < x.size < 10_000  # the interrupted chunk is missing


def test_writer_rejects_misuse(tmp_path: Path) -> None:
    with RunLogWriter(tmp_path / "x.mcap", topics={
            "/t": TopicSpec("twin.Arr", [("x_m", "m"), Field("p_m", "m", size=3)])}) as log:
        with pytest.raises(KeyError, match="not declared"):
            log.write("/nope", 0.0, [1.0])
        with pytest.raises(ValueError, match="1 values for 2 fields"):
            log.write("/t", 0.0, [1.0])
        with pytest.raises(ValueError, match="the spec says 3"):
            log.write("/t", 0.0, [1.0, [1.0, 2.0]])
        with pytest.raises(ValueError, match=">= 0 s"):
            log.write("/t", -1.0, [1.0, [1.0, 2.0, 3.0]])
    with pytest.raises(ValueError, match="topic"):
        RunLogWriter(tmp_path / "y.mcap", topics={"pump": SMALL["/t"]})
    with pytest.raises(TwinInputError, match="cannot write the log"):
        RunLogWriter(tmp_path / "no" / "dir.mcap", topics=SMALL)
    with pytest.raises(ValueError, match="written by write_transforms"):
        RunLogWriter(tmp_path / "z.mcap", topics={TF: SMALL["/t"]})


@pytest.mark.parametrize(("fields", "message"), [
    ([("p_bar", "bar")], "not an SI unit"),
    ([("p_s", "Pa")], "must end with '_pa'"),
    ([("q_m3s", "m3/s"), ("q_m3s", "m3/s")], "duplicate"),
    ([("Speed_rad_s", "rad/s")], "lower_snake_case"),
    ([], "at least one field"),
])
def test_topic_spec_checks_the_convention(fields: list, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        TopicSpec("twin.Bad", fields)


def test_topic_spec_needs_a_package() -> None:
    with pytest.raises(ValueError, match="package.Message"):
        TopicSpec("PumpState", [("p_s_pa", "Pa")])


# -- errors when opening ----------------------------------------------------------------------


@pytest.mark.parametrize(("make", "message"), [
    (lambda p: None, "no such file"),
    (lambda p: p.write_bytes(b""), "empty file"),
    (lambda p: p.write_text("time_s,p_bar\n0,1\n"), "not an MCAP file"),
    (lambda p: p.mkdir(), "not a file"),
    (write_foreign_mcap, "without twin topics"),
])
def test_open_errors_are_one_line(tmp_path: Path, make, message: str) -> None:
    path = tmp_path / "bad.mcap"
    make(path)
    with pytest.raises(TwinInputError, match=message) as info:
        RunLog.open(path)
    assert "\n" not in str(info.value) and str(path) in str(info.value)


def test_a_damaged_attachment_is_refused_not_used(run_log: Path, tmp_path: Path) -> None:
    """The mcap reader skips attachment CRCs: a scenario with one digit changed was read as
    if it were the one the run used."""
    data = bytearray(run_log.read_bytes())
    at = data.index(b"duration = 2.0")
    data[at + len("duration = ")] = ord("3")  # still valid TOML
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(TwinInputError) as info:
        RunLog.open(bad)
    assert info.value.one_line() == (f"{bad}: corrupt MCAP attachment 'scenario.toml' (CRC "
                                     "mismatch) (expected an undamaged log)")
    assert RunLog.open(run_log).attachments["scenario.toml"].data.endswith(b"2.0\n")


def test_unknown_topic_and_field(run_log: Path) -> None:
    log = RunLog.open(run_log)
    with pytest.raises(TwinInputError, match="no topic '/nope'"):
        log.channels("/nope")
    with pytest.raises(TwinInputError, match="no field 'p_x_pa'"):
        log.channel("/pump", "p_x_pa")


# -- git revision ---------------------------------------------------------------------------
def test_git_revision_from_ref_packed_refs_and_detached_head(tmp_path: Path) -> None:
    git = tmp_path / "repo" / ".git"
    (git / "refs" / "heads").mkdir(parents=True)
    inner = tmp_path / "repo" / "pkg" / "mod.py"
    inner.parent.mkdir()
    inner.write_text("")
    (git / "HEAD").write_text("ref: refs/heads/main\n")
    (git / "refs" / "heads" / "main").write_text("a" * 40 + "\n")
    assert git_revision(inner) == "a" * 40
    (git / "refs" / "heads" / "main").unlink()
    (git / "packed-refs").write_text(f"# pack-refs\n{'b' * 40} refs/heads/main\n")
    assert git_revision(inner) == "b" * 40
    (git / "HEAD").write_text("c" * 40 + "\n")
    assert git_revision(inner) == "c" * 40
    assert git_revision(tmp_path / "elsewhere" / "x.py") is None


# -- the standard topics ---------------------------------------------------------------------
def test_standard_topics_carry_what_issue_5_lists() -> None:
    from twin.io.topics import CYLINDER, PUMP_STATE, SOIL_STATE, VALVE_SECTION, energy_topic

    assert {"length_m", "speed_m_s", "force_n", "p_a_pa", "p_b_pa", "q_a_m3s", "q_b_m3s",
            "anchor_a_x_m", "anchor_b_z_m"} <= set(CYLINDER.names)
    assert {"p_s_pa", "p_ls_pa", "swash_rad", "p_ctrl_pa", "q_out_m3s", "x_ls_spool_m",
            "x_pc_spool_m", "shaft_speed_rad_s", "shaft_torque_nm"} <= set(PUMP_STATE.names)
    assert {"x_main_m", "x_comp_m", "f_check_n", "p_bridge_pa", "p_int_pa", "q_a_m3s",
            "q_b_m3s"} <= set(VALVE_SECTION.names)
    assert {"depth_m", "rake_rad", "failure_angle_rad", "f_x_n", "f_z_n", "fill_ratio",
            "tip_x_m"} <= set(SOIL_STATE.names)
    assert "e_loss_pump_j" in energy_topic(["pump"]).names
    topics = demo_topics()
    assert {"/joints", "/pump", "/soil", "/soil/terrain", "/operator", "/energy",
            "/cylinder/boom", "/valve/swing"} <= set(topics)
    for spec in topics.values():  # every field documented
        assert spec.doc and all(f.doc for f in spec.fields), spec.schema
