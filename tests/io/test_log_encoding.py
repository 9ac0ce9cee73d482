"""The fast run-log writer writes what the protobuf-object writer wrote.

The reference is the writer as it was (``reference_writer.py``: a protobuf message per
topic, ``SerializeToString``, ``mcap.writer.Writer.add_message``). The same calls go to
both; the messages must decode equal field by field, and the files must be byte-identical,
also on disk after every single call (what a killed writer leaves).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from reference_writer import ReferenceRunLogWriter

from twin.io.log import BATCH_ROWS, RunLogWriter
from twin.io.schemas import Field, TopicSpec, compile_topic, wire_format
from twin.io.synthetic import TERRAIN_POINTS, block_values, demo_topics, transforms
from twin.io.topics import TERRAIN

SPECIAL = [0.0, -0.0, math.inf, -math.inf, math.nan, 1e300, -5e-324, 2.0**-1074, 1.0]
#: 20 fields: numbers 16.. have two-byte tags
WIDE = TopicSpec("twin.Wide", [(f"v{i}_m", "m", f"value {i}") for i in range(20)])
ARRAYS = TopicSpec("twin.Arrays", [Field("a_m", "m", "fixed size", size=3),
                                   Field("k_pa", "Pa", "scalar between arrays"),
                                   Field("b_m", "m", "any length", size=0)])


@pytest.fixture(autouse=True)
def fixed_clock(monkeypatch: pytest.MonkeyPatch) -> None:
    """Attachment and metadata times are wall-clock: the same in both writers."""
    monkeypatch.setattr(time, "time_ns", lambda: 1_700_000_000_123_456_789)
    monkeypatch.setattr(time, "gmtime", lambda *_: time.struct_time((2024, 5, 6, 7, 8, 9, 0,
                                                                     127, 0)))


# -- one message ----------------------------------------------------------------------------
def _protobuf_bytes(spec: TopicSpec, values: list[Any]) -> bytes:
    """The old encoder: a protobuf message object filled field by field."""
    msg = compile_topic(spec).message_class()
    for f, value in zip(spec.fields, values, strict=True):
        if f.repeated:
            getattr(msg, f.name).extend(float(v) for v in value)
        else:
            setattr(msg, f.name, value)
    return msg.SerializeToString()


@pytest.mark.parametrize("spec", [WIDE, demo_topics()["/pump"], ARRAYS,
                                  demo_topics()[TERRAIN]], ids=lambda s: s.schema)
def test_wire_format_is_what_protobuf_serializes(spec: TopicSpec) -> None:
    rng = np.random.default_rng(4)
    wire = wire_format(spec)
    for k in range(50):
        values: list[Any] = []
        for i, f in enumerate(spec.fields):
            if f.repeated:
                n = f.size or int(rng.integers(0, 5))  # 0: an empty packed field
                values.append(rng.normal(size=n) * 10.0 ** rng.integers(-8, 8))
            else:
                values.append(SPECIAL[(i + k) % len(SPECIAL)] if k % 3 == 0
                              else float(rng.normal()) * 10.0 ** rng.integers(-300, 300))
        data = wire.encode(values)
        assert data == _protobuf_bytes(spec, values)
        if wire.fixed:
            assert len(data) == len(wire.template)
            decoded = compile_topic(spec).message_class.FromString(data)
            assert np.array_equal([getattr(decoded, n) for n in spec.names], values,
                                  equal_nan=True)


# -- whole logs -------------------------------------------------------------------------------
def _topics() -> dict[str, TopicSpec]:
    return {**demo_topics(), "/wide": WIDE, "/arrays": ARRAYS}


def _calls(samples: int, rate_hz: float = 1000.0) -> list[tuple[Any, ...]]:
    """Writer calls of a run: every kind of value a caller passes (numpy arrays, tuples of
    numpy scalars, lists of floats, ints), topics at different rates, special values."""
    topics = _topics()
    t = np.arange(samples) / rate_hz
    blocks = {name: block_values(name, spec, i, t) for i, (name, spec) in enumerate(topics.items())
              if name not in (TERRAIN, "/wide", "/arrays")}
    x = np.linspace(0.0, 6.0, TERRAIN_POINTS)
    calls: list[tuple[Any, ...]] = []
    for k, tk in enumerate(t.tolist()):
        for j, (name, block) in enumerate(blocks.items()):
            row = block[k]
            value: Any = (row, tuple(row), row.tolist(), [int(v) for v in row])[(j + k) % 4]
            calls.append(("write", name, tk, value))
        if k % 10 == 0:
            calls.append(("write", TERRAIN, tk, [x, np.cos(x + tk)]))
            calls.append(("tf", tk, transforms(tk)))
        if k % 7 == 0:
            calls.append(("write", "/wide", tk, [SPECIAL[(k + i) % len(SPECIAL)]
                                                 for i in range(20)]))
        if k % 25 == 0:
            calls.append(("write", "/arrays", tk, [[1.0, 2.0, tk], -tk, np.arange(k % 4)]))
    return calls


def _write(writer_class: type, path: Path, calls: list[tuple[Any, ...]],
           sizes: list[int] | None = None, **options: Any) -> None:
    """Make the calls; ``sizes`` collects the file size on disk after each call."""
    attachments = {"scenario.toml": ("application/toml", b"x = 1\n")}
    with writer_class(path, topics=_topics(), attachments=attachments,
                      metadata={"param_hash": "abc"}, **options) as log:
        for call in calls:
            if call[0] == "write":
                log.write(*call[1:])
            else:
                log.write_transforms(*call[1:])
            if sizes is not None:
                sizes.append(path.stat().st_size)


def _decoded(path: Path) -> list[tuple[Any, ...]]:
    """Every message in file order: topic, times, sequence, then its fields."""
    out = []
    with path.open("rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            fields = [(f.name, v if not hasattr(v, "__len__") or isinstance(v, str) else list(v))
                      for f, v in decoded.ListFields()] if channel.topic != "/tf" else \
                [str(decoded)]
            out.append((channel.topic, message.log_time, message.publish_time,
                        message.sequence, fields))
    return out


@pytest.mark.parametrize(("chunk_size", "compression"), [
    (256 * 1024, "zstd"), (4096, "zstd"), (1500, "lz4"), (100, "none"), (10**9, "zstd")])
def test_fast_writer_writes_the_same_file(tmp_path: Path, chunk_size: int,
                                          compression: str) -> None:
    calls = _calls(3 * BATCH_ROWS // 2 if chunk_size > 10**6 else 300)  # > BATCH_ROWS
    old, new = tmp_path / "old.mcap", tmp_path / "new.mcap"
    _write(ReferenceRunLogWriter, old, calls, chunk_size=chunk_size, compression=compression)
    _write(RunLogWriter, new, calls, chunk_size=chunk_size, compression=compression)
    a, b = _decoded(old), _decoded(new)
    assert len(a) == len(b) == len(calls)
    for x, y in zip(a, b, strict=True):  # field by field, NaN equal to NaN
        assert x[:4] == y[:4]
        assert str(x[4]) == str(y[4]), x[0]
    assert new.read_bytes() == old.read_bytes()


def test_chunks_reach_the_disk_after_the_same_calls(tmp_path: Path) -> None:
    """A killed fast writer leaves the same file as a killed reference writer."""
    calls = _calls(400)
    old_sizes: list[int] = []
    new_sizes: list[int] = []
    _write(ReferenceRunLogWriter, tmp_path / "old.mcap", calls, old_sizes, chunk_size=8192)
    _write(RunLogWriter, tmp_path / "new.mcap", calls, new_sizes, chunk_size=8192)
    assert len(set(old_sizes)) > 20, "many chunks were written during the run"
    assert new_sizes == old_sizes


def test_values_are_copied_when_written(tmp_path: Path) -> None:
    spec = TopicSpec("twin.Two", [("a_m", "m"), ("b_m", "m")])
    buffer = np.zeros(2)
    with RunLogWriter(tmp_path / "reuse.mcap", topics={"/two": spec}) as log:
        for k in range(5):
            buffer[:] = k, -k  # a caller refilling one buffer
            log.write("/two", k * 1e-3, buffer)
    decoded = _decoded(tmp_path / "reuse.mcap")
    assert [d[4] for d in decoded] == [[("a_m", float(k)), ("b_m", float(-k))]
                                       for k in range(5)]


def test_bad_values_are_refused_at_write(tmp_path: Path) -> None:
    spec = TopicSpec("twin.Two", [("a_m", "m"), ("b_m", "m")])
    with RunLogWriter(tmp_path / "bad.mcap", topics={"/two": spec, "/arr": ARRAYS}) as log:
        with pytest.raises(ValueError):
            log.write("/two", 0.0, [1.0, "x"])
        with pytest.raises(ValueError, match="1-D"):
            log.write("/arr", 0.0, [np.zeros((3, 1)), 1.0, []])
        log.write("/two", 0.0, [1.0, 2.0])
    assert [d[4] for d in _decoded(tmp_path / "bad.mcap")] == [[("a_m", 1.0), ("b_m", 2.0)]]


def test_an_empty_log_is_the_same_file(tmp_path: Path) -> None:
    _write(ReferenceRunLogWriter, tmp_path / "old.mcap", [])
    _write(RunLogWriter, tmp_path / "new.mcap", [])
    assert (tmp_path / "new.mcap").read_bytes() == (tmp_path / "old.mcap").read_bytes()


# -- the recorder ----------------------------------------------------------------------------
def _raw_messages(path: Path) -> list[tuple[str, int, int, bytes]]:
    with path.open("rb") as fh:
        return [(channel.topic, m.log_time, m.publish_time, m.data)
                for _, channel, m in make_reader(fh).iter_messages(log_time_order=False)]


@pytest.mark.parametrize(("scenario", "duration_s"), [
    ("dig-clay-1500rpm.toml", 0.3),
    pytest.param("dig-clay-1500rpm.toml", 1.6, marks=pytest.mark.slow),  # soil from 1.38 s
    ("table-7-10-duty-cycle.toml", 0.3)])  # a valve table: /operator without a plan
def test_fast_recorder_logs_what_the_reference_did(tmp_path: Path, scenario: str,
                                                   duration_s: float) -> None:
    """The same co-simulation states through the fast recorder and writer and through the
    reference ones: the same messages, to the byte (every value bit-identical)."""
    from reference_writer import ReferenceRecorder

    from twin.cosim import TwinModel, simulate
    from twin.io.sim_log import TERRAIN_POINTS, RunRecorder
    from twin.resources import bundled_path
    from twin.scenario import load_scenario

    path = bundled_path("scenarios", scenario)
    model = TwinModel.from_scenario(load_scenario(path), str(path))
    fast = RunRecorder(tmp_path / "new.mcap", model)
    writer = ReferenceRunLogWriter(tmp_path / "old.mcap", topics=fast.topics)
    reference = ReferenceRecorder(writer, model, fast._every_tf, fast._every_terrain,
                                  TERRAIN_POINTS)

    def on_sample(state: Any) -> None:
        fast(state)
        reference(state)

    simulate(model, on_sample=on_sample, duration=duration_s)
    fast.close()
    writer.close()
    new, old = _raw_messages(tmp_path / "new.mcap"), _raw_messages(tmp_path / "old.mcap")
    assert len(new) == len(old) > 10 * duration_s * model.settings.log_rate_hz
    topics = {m[0] for m in new}
    terrain = {"/soil/terrain"} if model.soil is not None else set()  # Table 7.10: no soil
    assert {"/tf", "/soil", "/energy", "/operator"} | terrain <= topics
    for a, b in zip(new, old, strict=True):
        assert a == b, a[:2]


# -- topic groups ----------------------------------------------------------------------------
def test_a_group_writes_what_its_topics_written_one_by_one_write(tmp_path: Path) -> None:
    """Every other sample through a group: the file of one-by-one writes."""
    topics = _topics()
    grouped = ["/joints", "/pump", "/cylinder/boom", "/cylinder/arm"]  # written in a row
    calls = _calls(300)
    old, new = tmp_path / "old.mcap", tmp_path / "new.mcap"
    _write(ReferenceRunLogWriter, old, calls, chunk_size=4096)
    attachments = {"scenario.toml": ("application/toml", b"x = 1\n")}
    with RunLogWriter(new, topics=topics, attachments=attachments,
                      metadata={"param_hash": "abc"}, chunk_size=4096) as log:
        group = log.group(grouped)
        assert log.group(list(grouped)) is group
        row: list[Any] = []
        for call in calls:
            if call[0] == "tf":
                log.write_transforms(*call[1:])
            elif call[1] not in grouped or round(call[2] * 1000) % 2:
                log.write(*call[1:])
            else:
                row += list(call[3])
                if call[1] == grouped[-1]:
                    log.write(group, call[2], row)
                    row = []
        counts = log.message_counts()
    assert counts == {t: sum(1 for c in calls if c[0] == "write" and c[1] == t) for t in topics}
    assert new.read_bytes() == old.read_bytes()


def test_groups_take_declared_scalar_topics_once(tmp_path: Path) -> None:
    with RunLogWriter(tmp_path / "g.mcap", topics=_topics()) as log:
        with pytest.raises(KeyError, match="not declared"):
            log.group(["/pump", "/nope"])
        with pytest.raises(ValueError, match="scalar topics only"):
            log.group(["/pump", TERRAIN])
        with pytest.raises(ValueError, match="distinct topics"):
            log.group(["/pump", "/pump"])
        group = log.group(["/pump", "/wide"])
        with pytest.raises(ValueError, match="values for 29 fields"):
            log.write(group, 0.0, [1.0] * 9)
