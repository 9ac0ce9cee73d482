"""Reading a run log: channels as named numpy arrays with units.

>>> log = RunLog.open("run.mcap")
>>> log.topics["/pump"].units["p_s_pa"]          # 'Pa'
>>> t, p, unit = log.channel("/pump", "p_s_pa")  # s, Pa, 'Pa'
>>> series = log.channels("/pump")               # twin.results.TimeSeries (SI)
>>> df = log.to_pandas("/pump")                  # index time_s, columns in SI
>>> log.attachments["scenario.toml"].data, log.metadata["twin_version"]

A finished log is opened through its summary (read with ``mcap``'s seeking reader); its
chunks are then read through the chunk index, decompressed and CRC-checked, and their
message records walked directly. A log whose writer was killed has no summary:
``RunLog.open(path)`` then refuses it with one line, and ``RunLog.open(path, recover=True)``
reads it linearly with ``mcap``'s non-seeking ``StreamReader`` (CRCs checked) up to the
last complete chunk; ``log.recovered`` is then True and ``log.t_end_s`` is the last time
recovered. (The Go ``mcap`` CLI's ``recover`` command does the same for other tools; it is
not used here.)

Decoding: twin's scalar topics are proto2 messages with every field present, so all
messages of a topic share one byte layout; they are decoded with numpy, a batch of a few
thousand at a time (memory: the decoded arrays plus one batch of payloads). Messages
that do not match the layout (another writer, a missing field) are decoded one by one with
protobuf (a missing field reads as NaN). Array fields come back as 2-D arrays (one row per
message, NaN-padded if lengths vary).
"""

from __future__ import annotations

import json
import struct
import zlib
from collections import defaultdict
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import lz4.frame
import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Attachment as McapAttachment
from mcap.records import Channel, Chunk, ChunkIndex, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from twin.errors import TwinInputError
from twin.io.log import METADATA_NAME, RUN_END_NAME
from twin.io.schemas import field_names, message_class_from_schema, scalar_layout
from twin.io.topics import TF
from twin.results import TimeSeries

MCAP_MAGIC = b"\x89MCAP0\r\n"

__all__ = ["Attachment", "ChannelData", "FieldInfo", "FrameTrack", "RunLog", "TopicInfo"]


@dataclass(frozen=True)
class FieldInfo:
    name: str
    unit: str
    doc: str
    repeated: bool


@dataclass(frozen=True)
class TopicInfo:
    """A twin topic in a log: schema, fields with units and docs, message count."""

    topic: str
    schema: str
    doc: str
    fields: tuple[FieldInfo, ...]
    message_count: int

    @property
    def units(self) -> dict[str, str]:
        return {f.name: f.unit for f in self.fields}

    @property
    def names(self) -> list[str]:
        return [f.name for f in self.fields]


@dataclass(frozen=True)
class Attachment:
    name: str
    media_type: str
    data: bytes


class ChannelData(NamedTuple):
    """One channel: time (s), values (SI), SI unit."""

    time_s: np.ndarray
    values: np.ndarray
    unit: str


@dataclass
class FrameTrack:
    """Poses of one child frame from ``/tf``: time (s), parent frame per sample,
    translation (n, 3) in m, rotation quaternion (n, 4) as xyzw."""

    child: str
    time_s: np.ndarray
    parents: list[str]
    translation: np.ndarray
    rotation_xyzw: np.ndarray


@dataclass
class _Contents:
    """Everything but the messages: what a first look at a log gives."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    attachments: list[McapAttachment] = field(default_factory=list)
    metadata: list[Metadata] = field(default_factory=list)
    counts: dict[int, int] = field(default_factory=lambda: defaultdict(int))
    chunk_indexes: list[ChunkIndex] = field(default_factory=list)
    t_start_ns: int | None = None
    t_end_ns: int = 0


class RunLog:
    """A twin run log opened for reading (see the module docstring)."""

    def __init__(self, path: Path, contents: _Contents, *, recovered: bool) -> None:
        self.path = path
        self.recovered = recovered
        self._contents = contents
        self._topic_of = {cid: ch.topic for cid, ch in contents.channels.items()}
        self.topics: dict[str, TopicInfo] = {}
        for cid, ch in contents.channels.items():
            if ch.metadata.get("units") is not None:
                self.topics[ch.topic] = _topic_info(ch, contents.schemas.get(ch.schema_id),
                                                    contents.counts.get(cid, 0))
        self.attachments = {a.name: Attachment(a.name, a.media_type, bytes(a.data))
                            for a in contents.attachments}
        records = {m.name: dict(m.metadata) for m in contents.metadata}
        self.metadata: dict[str, str] = records.get(METADATA_NAME, {})
        self.run_end: dict[str, str] | None = records.get(RUN_END_NAME)
        self.metadata_records = records
        self.t_end_s = contents.t_end_ns / 1e9
        #: time of the first message (s): 0 for a run, the log's start for a replay
        self.t_start_s = (contents.t_start_ns or 0) / 1e9
        #: what it covers (s): a replay's span, not its end time on the field log's clock
        self.duration_s = self.t_end_s - self.t_start_s
        self._series: dict[str, TimeSeries] = {}
        self._tracks: dict[str, FrameTrack] | None = None

    # -- opening -----------------------------------------------------------------------
    @classmethod
    def open(cls, path: str | Path, *, recover: bool = False) -> RunLog:
        """Open a log; :class:`TwinInputError` (one line) for a missing, empty, non-MCAP or
        truncated file (unless ``recover``), or one without twin topics."""
        path = Path(path)
        _check_file(path)
        contents = _read_index(path)
        recovered = False
        if contents is None:
            if not recover:
                raise TwinInputError(
                    "truncated MCAP log, no footer (its writer was killed or crashed)",
                    file=path, expected="a finished log, or --recover (twin view, twin "
                                        "compare, twin report) / "
                                        "recover=True (RunLog.open) to read it up to its "
                                        "last complete chunk")
            contents = _scan(path, wanted=set(), sink=None)
            recovered = True
            if not contents.channels:
                raise TwinInputError("truncated MCAP log with no complete chunk: "
                                     "nothing to recover", file=path)
        log = cls(path, contents, recovered=recovered)
        if not log.topics and not log.has_transforms:
            raise TwinInputError("MCAP file without twin topics", file=path,
                                 expected="a log written by twin (channels with twin units)")
        return log

    @property
    def has_transforms(self) -> bool:
        """True if the log has link poses (``/tf`` as ``foxglove.FrameTransforms``)."""
        schemas = self._contents.schemas
        return any(ch.topic == TF and ch.schema_id in schemas
                   and schemas[ch.schema_id].name == "foxglove.FrameTransforms"
                   for ch in self._contents.channels.values())

    @property
    def complete(self) -> bool:
        """True if the writer closed the log normally (``run_end`` status ``complete``)."""
        return not self.recovered and (self.run_end or {}).get("status") == "complete"

    @property
    def machine_attachment(self) -> Attachment | None:
        """The attached machine file (``*.machine.toml``), None without one."""
        return next((a for a in self.attachments.values()
                     if a.name.endswith(".machine.toml")), None)

    # -- channels ----------------------------------------------------------------------
    def channel(self, topic: str, name: str) -> ChannelData:
        """Time (s), values (SI) and SI unit of one field."""
        series = self.channels(topic)
        if name not in series:
            raise TwinInputError(f"no field {name!r} in {topic}", file=self.path,
                                 field=topic, expected=f"one of {list(series)}")
        return ChannelData(series.time, series[name], series.unit(name))

    def channels(self, topic: str) -> TimeSeries:
        """All fields of ``topic`` as a :class:`twin.results.TimeSeries` in SI."""
        if topic not in self._series:
            self._need(topic)
            # without a chunk index (a recovered log) the file is read linearly: one pass
            # costs the same for all topics
            self.load(None if not self._contents.chunk_indexes else [topic])
        return self._series[topic]

    def to_pandas(self, topic: str) -> Any:
        """``pandas.DataFrame`` of a topic's scalar fields, index ``time_s``, SI values
        (unit in the column name); ``df.attrs["units"]`` maps columns to units."""
        import pandas as pd

        series = self.channels(topic)
        scalar = [n for n in series if series[n].ndim == 1]
        df = pd.DataFrame({n: series[n] for n in scalar},
                          index=pd.Index(series.time, name="time_s"))
        df.attrs["units"] = {n: series.unit(n) for n in scalar}
        return df

    def load(self, topics: Iterable[str] | None = None, *,
             transforms: bool = False) -> dict[str, TimeSeries]:
        """Decode several topics (all twin topics by default), and ``/tf`` if
        ``transforms``, in one pass over the file; results are cached."""
        wanted = set(self.topics) if topics is None else set(topics)
        for t in wanted:
            self._need(t)
        missing = wanted - set(self._series)
        read_tf = transforms and self._tracks is None and self.has_transforms
        if missing or read_tf:
            sinks = {t: _Batches(self._message_class(t), _decode_fields, _combine_fields)
                     for t in missing}
            if read_tf:
                sinks[TF] = _Batches(self._message_class(TF), _decode_frames, _combine_frames)
            for topic, log_time, data in self._iter_raw(set(sinks)):
                sinks[topic].add(log_time, data)
            for topic in missing:
                self._series[topic] = self._series_of(topic, *sinks[topic].result())
            if read_tf:
                self._tracks = sinks[TF].result()
        return {t: self._series[t] for t in wanted}

    def transforms(self) -> dict[str, FrameTrack]:
        """Poses from ``/tf`` per child frame (empty if the log has none)."""
        if self._tracks is None:
            if not self.has_transforms:
                return {}
            self.load([], transforms=True)
        assert self._tracks is not None
        return self._tracks

    def schema_of(self, topic: str) -> tuple[str, bytes]:
        """Schema name and serialized FileDescriptorSet of a topic."""
        for ch in self._contents.channels.values():
            if ch.topic == topic:
                schema = self._contents.schemas[ch.schema_id]
                return schema.name, bytes(schema.data)
        raise KeyError(topic)

    # -- internals -----------------------------------------------------------------------
    def _need(self, topic: str) -> None:
        if topic not in self.topics:
            raise TwinInputError(f"no topic {topic!r} in the log", file=self.path,
                                 expected=f"one of {sorted(self.topics)}")

    def _iter_raw(self, topics: set[str]) -> Iterator[tuple[str, int, bytes]]:
        """(topic, log time ns, payload) of the messages of ``topics``, in file order."""
        if self.recovered or not self._contents.chunk_indexes:  # no index: read linearly
            found: list[tuple[str, int, bytes]] = []
            _scan(self.path, wanted=topics, sink=found.append)
            yield from found
            return
        ids = {cid for cid, topic in self._topic_of.items() if topic in topics}
        with self.path.open("rb") as fh:
            for index in self._contents.chunk_indexes:
                if not ids.intersection(index.message_index_offsets):
                    continue
                fh.seek(index.chunk_start_offset + 1 + 8)  # skip opcode and length
                data = _chunk_data(Chunk.read(ReadDataStream(fh)), self.path)
                for cid, log_time, payload in _messages_in_chunk(data, ids):
                    yield self._topic_of[cid], log_time, payload

    def _message_class(self, topic: str) -> type:
        name, data = self.schema_of(topic)
        return message_class_from_schema(name, data)

    def _series_of(self, topic: str, time_ns: np.ndarray,
                   columns: dict[str, np.ndarray]) -> TimeSeries:
        series = TimeSeries(time_ns / 1e9)
        for f in self.topics[topic].fields:
            values = columns.get(f.name)
            if values is None:
                values = np.full(time_ns.size, np.nan)
            series.add(f.name, values, f.unit, f.doc)
        return series


class _Batches:
    """Messages of one topic decoded a batch at a time, so that reading holds the decoded
    arrays plus one batch of payloads, never every payload of a long run at once."""

    SIZE = 4096

    def __init__(self, cls: type, decode: Any, combine: Any) -> None:
        self.cls, self.decode, self.combine = cls, decode, combine
        self.times: list[int] = []
        self.data: list[bytes] = []
        self.parts: list[Any] = []

    def add(self, log_time: int, data: bytes) -> None:
        self.times.append(log_time)
        self.data.append(data)
        if len(self.data) >= self.SIZE:
            self.flush()

    def flush(self) -> None:
        if self.data:
            self.parts.append(self.decode(self.cls, np.array(self.times, dtype=np.int64),
                                          self.data))
            self.times, self.data = [], []

    def result(self) -> Any:
        self.flush()
        parts, self.parts = self.parts, []
        return self.combine(parts)


_Fields = tuple[np.ndarray, dict[str, np.ndarray]]  # times (ns), columns
_Frames = dict[str, tuple[np.ndarray, list[str], np.ndarray]]  # child -> times, parents, poses


def _decode_fields(cls: type, times: np.ndarray, messages: list[bytes]) -> _Fields:
    columns = _decode_fast(cls.DESCRIPTOR, messages)
    return times, columns if columns is not None else _decode_slow(cls, messages)


def _combine_fields(parts: list[_Fields]) -> _Fields:
    """Batches joined in time order; array fields padded to the widest batch."""
    if not parts:
        return np.zeros(0, dtype=np.int64), {}
    times = np.concatenate([t for t, _ in parts])
    columns = {}
    for name in parts[0][1]:
        blocks = [c[name] for _, c in parts]
        if blocks[0].ndim == 2:
            width = max(b.shape[1] for b in blocks)
            blocks = [np.pad(b, ((0, 0), (0, width - b.shape[1])), constant_values=np.nan)
                      for b in blocks]
        columns[name] = np.concatenate(blocks)
    if np.any(np.diff(times) < 0):
        order = np.argsort(times, kind="stable")
        times, columns = times[order], {k: v[order] for k, v in columns.items()}
    return times, columns


def _decode_frames(cls: type, times: np.ndarray, messages: list[bytes]) -> _Frames:
    """FrameTransforms messages -> per child frame: times, parents, poses (n, 7: xyz, xyzw)."""
    rows: dict[str, tuple[list[int], list[str], list[tuple[float, ...]]]] = {}
    for log_time, payload in zip(times.tolist(), messages, strict=True):
        for ft in cls.FromString(payload).transforms:
            tr, q = ft.translation, ft.rotation
            t_list, parents, poses = rows.setdefault(ft.child_frame_id, ([], [], []))
            t_list.append(log_time)
            parents.append(ft.parent_frame_id)
            poses.append((tr.x, tr.y, tr.z, q.x, q.y, q.z, q.w))
    return {child: (np.array(t, dtype=np.int64), parents, np.array(p, dtype=float).reshape(-1, 7))
            for child, (t, parents, p) in rows.items()}


def _combine_frames(parts: list[_Frames]) -> dict[str, FrameTrack]:
    tracks = {}
    for child in dict.fromkeys(c for part in parts for c in part):
        pieces = [part[child] for part in parts if child in part]
        times = np.concatenate([t for t, _, _ in pieces])
        parents = [p for _, ps, _ in pieces for p in ps]
        poses = np.concatenate([p for _, _, p in pieces])
        order = np.argsort(times, kind="stable")
        tracks[child] = FrameTrack(child, times[order] / 1e9, [parents[i] for i in order],
                                   poses[order, :3], poses[order, 3:])
    return tracks


_RECORD_HEAD = struct.Struct("<BQ")  # opcode, record length
_MESSAGE_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time


def _chunk_data(chunk: Chunk, path: Path) -> bytes:
    """Decompressed records of a chunk, CRC checked (as mcap's reader does)."""
    if chunk.compression == "zstd":
        data = zstandard.decompress(chunk.data, chunk.uncompressed_size)
    elif chunk.compression == "lz4":
        data = lz4.frame.decompress(chunk.data)
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise TwinInputError(f"unsupported chunk compression {chunk.compression!r}", file=path)
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise TwinInputError("corrupt MCAP chunk (CRC mismatch)", file=path)
    return data


def _messages_in_chunk(data: bytes, ids: set[int]) -> Iterator[tuple[int, int, bytes]]:
    """(channel id, log time, payload) of the Message records of a chunk's records.

    A direct walk over the record framing of the MCAP spec (opcode u8, length u64, then
    for a Message: channel u16, sequence u32, log time u64, publish time u64, data); it is
    several times faster than building mcap record objects, which dominated read time."""
    pos, end = 0, len(data)
    while pos < end:
        opcode, length = _RECORD_HEAD.unpack_from(data, pos)
        pos += _RECORD_HEAD.size
        if opcode == Opcode.MESSAGE:
            cid, _, log_time, _ = _MESSAGE_HEAD.unpack_from(data, pos)
            if cid in ids:
                yield cid, log_time, data[pos + _MESSAGE_HEAD.size:pos + length]
        pos += length


def _decode_fast(descriptor: Any, messages: list[bytes]) -> dict[str, np.ndarray] | None:
    """All-scalar messages that share the full layout, decoded with numpy; else None."""
    layout = scalar_layout(descriptor)
    if layout is None:
        return None
    template, offsets = layout
    size = len(template)
    if any(len(m) != size for m in messages):
        return None
    raw = np.frombuffer(b"".join(messages), dtype=np.uint8).reshape(len(messages), size)
    tag_columns = np.ones(size, dtype=bool)
    for off in offsets:
        tag_columns[off:off + 8] = False
    expected = np.frombuffer(template, dtype=np.uint8)[tag_columns]
    if raw.size and not np.array_equal(raw[:, tag_columns],
                                       np.broadcast_to(expected, (len(messages), expected.size))):
        return None
    names = field_names(descriptor)
    out = {}
    for name, off in zip(names, offsets, strict=True):
        column = np.ascontiguousarray(raw[:, off:off + 8]).view("<f8").reshape(-1)
        out[name] = column.astype(float)
    return out


def _decode_slow(cls: type, messages: list[bytes]) -> dict[str, np.ndarray]:
    """One message at a time with protobuf; a missing scalar is NaN."""
    fields = sorted(cls.DESCRIPTOR.fields, key=lambda f: f.number)
    scalars = [f.name for f in fields if not _repeated(f)]
    arrays = [f.name for f in fields if _repeated(f)]
    values: dict[str, list[Any]] = {n: [] for n in scalars + arrays}
    for payload in messages:
        msg = cls.FromString(payload)
        for n in scalars:
            values[n].append(getattr(msg, n) if msg.HasField(n) else np.nan)
        for n in arrays:
            values[n].append(np.array(getattr(msg, n), dtype=float))
    out = {n: np.array(values[n], dtype=float) for n in scalars}
    for n in arrays:
        out[n] = _stack_padded(values[n])
    return out


def _repeated(f: Any) -> bool:
    flag = getattr(f, "is_repeated", None)
    return bool(flag) if flag is not None else f.label == f.LABEL_REPEATED


def _stack_padded(rows: list[np.ndarray]) -> np.ndarray:
    width = max((r.size for r in rows), default=0)
    out = np.full((len(rows), width), np.nan)
    for i, r in enumerate(rows):
        out[i, :r.size] = r
    return out


def _topic_info(channel: Channel, schema: Schema | None, count: int) -> TopicInfo:
    units = json.loads(channel.metadata["units"])
    docs = json.loads(channel.metadata.get("docs", "{}"))
    repeated: set[str] = set()
    if schema is not None:
        cls = message_class_from_schema(schema.name, bytes(schema.data))
        repeated = {f.name for f in cls.DESCRIPTOR.fields if _repeated(f)}
    fields = tuple(FieldInfo(n, u, docs.get(n, ""), n in repeated) for n, u in units.items())
    return TopicInfo(channel.topic, schema.name if schema else "", channel.metadata.get("doc", ""),
                     fields, count)


def _check_file(path: Path) -> None:
    if not path.exists():
        raise TwinInputError("no such file", file=path, expected="an MCAP run log")
    if not path.is_file():
        raise TwinInputError("not a file", file=path, expected="an MCAP run log")
    size = path.stat().st_size
    if size == 0:
        raise TwinInputError("empty file", file=path, expected="an MCAP run log")
    with path.open("rb") as fh:
        head = fh.read(len(MCAP_MAGIC))
    if head != MCAP_MAGIC:
        raise TwinInputError("not an MCAP file (no MCAP magic at the start)", file=path,
                             expected="an MCAP run log")


def _read_index(path: Path) -> _Contents | None:
    """Schemas, channels, counts, attachments and metadata from the summary (from a
    linear read if the file has none); None if the file has no valid footer (truncated)."""
    from mcap.reader import SeekingReader

    with path.open("rb") as fh:
        if path.stat().st_size < 2 * len(MCAP_MAGIC):
            return None
        fh.seek(-len(MCAP_MAGIC), 2)
        if fh.read() != MCAP_MAGIC:
            return None
        fh.seek(0)
        reader = SeekingReader(fh, validate_crcs=True)
        try:
            summary = reader.get_summary()
            contents = None if summary is None else _summary_contents(reader, summary)
        except Exception as exc:  # any damage to the summary section
            raise TwinInputError(f"corrupt MCAP summary ({type(exc).__name__}: {exc})",
                                 file=path) from None
        if summary is None:  # finished, but written without a summary: read linearly
            return _scan(path, wanted=set(), sink=None)
        _check_attachment_crcs(fh, summary.attachment_indexes, path)
    return contents


def _summary_contents(reader: Any, summary: Any) -> _Contents:
    """Schemas, channels, chunk indexes, counts, attachments and metadata of a log's
    summary section (``reader``: an mcap SeekingReader)."""
    contents = _Contents(schemas=dict(summary.schemas), channels=dict(summary.channels),
                         chunk_indexes=sorted(summary.chunk_indexes,
                                              key=lambda c: c.chunk_start_offset))
    if summary.statistics is not None:
        contents.counts.update(summary.statistics.channel_message_counts)
        contents.t_start_ns = summary.statistics.message_start_time
        contents.t_end_ns = summary.statistics.message_end_time
    contents.attachments = list(reader.iter_attachments())
    contents.metadata = list(reader.iter_metadata())
    return contents


def _check_attachment_crcs(fh: Any, indexes: Iterable[Any], path: Path) -> None:
    """Refuse an attachment whose bytes do not match its CRC. The mcap reader skips that
    check: a damaged scenario or parameter file attached to a log was used as it read
    (a flipped digit still parses). The CRC covers the record from its log time to its
    data (the bytes after the opcode and length, before the CRC); 0 means none written."""
    for index in indexes:
        fh.seek(index.offset)
        record = fh.read(index.length)
        stored = int.from_bytes(record[-4:], "little") if len(record) == index.length else -1
        if stored != 0 and zlib.crc32(record[9:-4]) != stored:
            raise TwinInputError(f"corrupt MCAP attachment {index.name!r} (CRC mismatch)",
                                 file=path, expected="an undamaged log")


def _scan(path: Path, *, wanted: set[str], sink: Any) -> _Contents:
    """Read a log linearly up to the first damaged or missing record.

    Collects schemas, channels, attachments, metadata and per-channel counts; messages of
    ``wanted`` topics go to ``sink((topic, log_time_ns, data))``. A truncated file ends
    with a partial record: reading it fails (short read, failed decompression or CRC),
    and everything before it is kept.
    """
    contents = _Contents()
    topic_of: dict[int, str] = {}
    attachment_places: list[_Place] = []
    with path.open("rb") as fh:
        records = StreamReader(fh, validate_crcs=True).records
        while True:
            # an attachment is a top-level record (never in a chunk), read from here on
            start = fh.tell()
            try:
                record = next(records)
            except StopIteration:
                break
            except Exception:  # the damaged tail: whatever fails here ends the good part
                break
            if isinstance(record, Message):
                contents.counts[record.channel_id] += 1
                contents.t_end_ns = max(contents.t_end_ns, record.log_time)
                if contents.t_start_ns is None or record.log_time < contents.t_start_ns:
                    contents.t_start_ns = record.log_time
                topic = topic_of.get(record.channel_id)
                if sink is not None and topic in wanted:
                    sink((topic, record.log_time, record.data))
            elif isinstance(record, Schema):
                contents.schemas[record.id] = record
            elif isinstance(record, Channel):
                contents.channels[record.id] = record
                topic_of[record.id] = record.topic
            elif isinstance(record, McapAttachment):
                contents.attachments.append(record)
                attachment_places.append(_Place(start, fh.tell() - start, record.name))
            elif isinstance(record, Metadata):
                contents.metadata.append(record)
        _check_attachment_crcs(fh, attachment_places, path)
    return contents


class _Place(NamedTuple):
    """Where a record lies in the file (the fields of an attachment index that
    :func:`_check_attachment_crcs` reads), for a log read without its summary."""

    offset: int
    length: int
    name: str
