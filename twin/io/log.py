"""The run log: one self-contained MCAP file per run, written while the run goes.

Layout of a twin log (what Foxglove, the ``mcap`` CLI, Rerun and :mod:`twin.io.reader`
find in it):

* one channel per topic (:mod:`twin.io.topics`), protobuf encoding, schema
  ``twin.<Message>`` built at run time (:mod:`twin.io.schemas`); every value SI, every
  field name ending with its unit (``p_s_pa``, ``q_out_m3s``). The channel metadata repeats
  the units (``units``: JSON ``{field: unit}``), the field docs (``docs``), the topic doc
  (``doc``) and marks the channel as twin's (``twin_log``: format version);
* ``/tf``: ``foxglove.FrameTransforms``, the pose of every link (parent -> child), so the
  machine moves in Foxglove's 3D panel and Rerun's MCAP loader shows it;
* log time = publish time = simulation time in ns from the start of the run;
* attachments: the scenario, the URDF, the parameter sets (name, media type, bytes);
* metadata record ``twin``: twin version, git revision when known, start time, log format,
  plus what the caller gives (parameter hash, solver settings...); metadata record
  ``twin.run_end`` written on close: ``status`` (``complete``, ``interrupted`` or
  ``failed: <error>``), ``t_end_s``, ``messages``. A log without it was killed.

Cost: at 1 kHz the log is written for every simulated millisecond, so messages are not
protobuf objects: every twin topic is a fixed list of doubles (:func:`twin.io.schemas.
wire_format`), its messages are queued as rows of numbers and encoded a batch at a time
with numpy into MCAP records (:mod:`twin.io.mcap_stream`); :meth:`RunLogWriter.group`
writes several topics per call. The bytes are those that protobuf's ``SerializeToString``
and ``mcap.writer.Writer.add_message`` gave (``tests/io/test_log_encoding.py``).
``tools/bench_log_speed.py`` measured, CPU per simulated millisecond, the recorder and this
writer at 47 us against 213 us for the protobuf-object path on the Table 7.10 cycle (53
against 224 us on the clay dig cycle); this writer alone on the demo topics, one topic per
call, 31 us against 101 us (zstd takes ~7 us of either). ``/tf`` (strings, nested messages)
still goes through protobuf: a fresh message only when its frame names change, since
strings assigned to a protobuf (upb) message stay in its arena until the message dies.

Bounded memory and crash safety: messages go into zstd-compressed, indexed chunks of
``chunk_size`` bytes (256 KiB uncompressed by default, 0.15 s of the demo machine topics at
1 kHz); a chunk is handed to the operating system as soon as it is full (the file is
unbuffered; the queued rows go into the chunk as soon as they would fill it), so a killed
process (SIGKILL, a crash) loses at most the chunk being filled;
:func:`twin.io.reader.RunLog.open` with ``recover=True`` reads such a file up to its last
complete chunk (the Go ``mcap`` CLI's ``recover`` command is meant for the same; not tried
here). Only the chunk index kept for the summary grows with the run:
``tools/bench_log_memory.py`` measured a peak RSS of 50 MB for 60 s and 56 MB for 600 s at 1
kHz (50 and 55 MB with the protobuf-object writer). Leaving the ``with`` block by an
exception (Ctrl-C included) still finishes the file, with ``status`` telling why.
"""

from __future__ import annotations

import io
import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms

from twin import __version__
from twin.errors import TwinInputError
from twin.io.mcap_stream import FixedRecords, McapStream, message_record
from twin.io.schemas import (
    Field,
    TopicSpec,
    WireFormat,
    compile_topic,
    descriptor_set_of,
    wire_format,
)
from twin.io.topics import TF

__all__ = ["LOG_FORMAT", "Field", "RunLogWriter", "TopicGroup", "TopicSpec", "Transform",
           "git_revision"]

#: value of the ``twin_log`` channel metadata and of ``log_format`` in the metadata record
LOG_FORMAT = "1"
METADATA_NAME = "twin"
RUN_END_NAME = "twin.run_end"
DEFAULT_CHUNK_SIZE = 256 * 1024

#: (parent frame, child frame, translation xyz in m, rotation quaternion xyzw)
Transform = tuple[str, str, Sequence[float], Sequence[float]]

#: compression option -> chunk compression name in the MCAP file
_COMPRESSION = {"zstd": "zstd", "lz4": "lz4", "none": ""}


class _UnbufferedFile:
    """Binary file whose every ``write`` reaches the operating system at once.

    The MCAP writer writes a whole chunk per call, so this costs nothing and means a
    killed process leaves every completed chunk on disk."""

    def __init__(self, path: Path) -> None:
        try:
            self._raw = io.FileIO(path, "wb")
        except OSError as exc:
            raise TwinInputError(f"cannot write the log ({exc.strerror})", file=path,
                                 expected="a writable file path") from None

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            n = self._raw.write(view)
            view = view[n:]
        return len(data)

    def tell(self) -> int:
        return self._raw.tell()

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self._raw.close()


#: pending rows of one topic (or group) at most before the batch goes into the chunk
BATCH_ROWS = 1024


@dataclass(frozen=True, eq=False)  # hashed by identity: a C-level dict lookup per write
class TopicGroup:
    """Topics written together, one message each per :meth:`RunLogWriter.write` call with
    the group as topic: the values are the topics' values one after the other, the messages
    follow each other in the log as if written one by one, in this order. One call instead
    of one per topic: cheaper when a sample fills many topics (from
    :meth:`RunLogWriter.group`; every topic a scalar one)."""

    topics: tuple[str, ...]


@dataclass(slots=True)
class _Slot:
    """A topic or group ready to write, and its rows not yet in the chunk.

    Scalar topics and groups keep their pending values in ``rows`` (one row per write,
    copied at ``write``: the caller may reuse its buffer) and become records a batch at a
    time (``fixed``); others (arrays, ``/tf``) are encoded at ``write`` into ``records``."""

    index: int
    topics: tuple[str, ...]
    n_fields: int
    channel_id: int = 0  # of the one topic of an encode-at-write slot
    wire: WireFormat | None = None  # for array topics
    fixed: FixedRecords | None = None
    rows: np.ndarray | None = None
    size: int = 0  # bytes of a row of records (fixed)
    records: list[bytes] = field(default_factory=list)
    pending: int = 0
    count: int = 0  # rows already in the chunk


class RunLogWriter:
    """Writes a run log; use as a context manager.

    ``topics`` maps topic names (``"/pump"``) to :class:`TopicSpec`; ``attachments`` maps
    names (``"scenario.toml"``) to ``(media_type, bytes)``; ``metadata`` holds strings
    (numbers and booleans are turned into strings). Then per sample
    ``write(topic, t_s, values)`` with the values in the order of the spec's fields, and
    ``write_transforms(t_s, [(parent, child, xyz, xyzw), ...])``; ``group(topics)`` makes a
    :class:`TopicGroup` to write several topics in one call.

    Messages are queued and encoded a batch at a time (:mod:`twin.io.mcap_stream`); the
    batch goes into the chunk when the chunk would be full (or a topic has
    :data:`BATCH_ROWS` rows pending), so a full chunk is on disk when the same ``write``
    call returns as with ``mcap.writer.Writer.add_message``: a killed writer leaves what the
    per-message writer left, and the finished file is the same byte for byte.
    """

    def __init__(self, path: str | Path, *, topics: Mapping[str, TopicSpec],
                 attachments: Mapping[str, tuple[str, bytes]] | None = None,
                 metadata: Mapping[str, Any] | None = None,
                 chunk_size: int = DEFAULT_CHUNK_SIZE, compression: str = "zstd") -> None:
        _check_topics(topics)
        run_metadata = _run_metadata(metadata or {})  # checked before the file is created
        if compression not in _COMPRESSION:
            raise ValueError(f"compression {compression!r}: one of {sorted(_COMPRESSION)}")
        self.path = Path(path)
        self._file = _UnbufferedFile(self.path)
        self._mcap = McapStream(self._file, chunk_size=chunk_size,
                                compression=_COMPRESSION[compression])
        self._mcap.start(library=f"twin {__version__}")
        self._specs = dict(topics)
        self._layouts: dict[str, tuple[int, bytes, tuple[int, ...]]] = {}
        self._all: list[_Slot] = []
        self._keys: dict[str | TopicGroup, _Slot] = {}  # topics and groups
        for topic, spec in topics.items():
            self._keys[topic] = self._register(topic, spec)
        self._tf = self._add_slot(_Slot(0, (TF,), 0, self._register_transforms()))
        self._tf_message = FrameTransforms()
        self._tf_frames: list[tuple[str, str]] = []
        self._tf_parts: list[tuple[Any, Any, Any]] = []
        self._order: list[int] = []  # slot of each pending row, in write order
        self._times: list[int] = []  # log time (ns) of each pending row
        self._pending_bytes = 0
        self._t_end_ns = 0
        self._closed = False
        for name, (media_type, data) in (attachments or {}).items():
            self._mcap.add_attachment(create_time=time.time_ns(), log_time=0, name=name,
                                      media_type=media_type, data=bytes(data))
        self._mcap.add_metadata(METADATA_NAME, run_metadata)
        self._room = self._mcap.room

    # -- setup -----------------------------------------------------------------------
    def _register(self, topic: str, spec: TopicSpec) -> _Slot:
        compiled = compile_topic(spec)
        schema_id = self._mcap.register_schema(name=spec.schema, encoding="protobuf",
                                               data=compiled.descriptor_set)
        channel_id = self._mcap.register_channel(topic=topic, message_encoding="protobuf",
                                                 schema_id=schema_id,
                                                 metadata=channel_metadata(spec))
        wire = wire_format(spec)
        if wire.template is None:  # arrays: encoded at write
            return self._add_slot(_Slot(0, (topic,), len(spec.fields), channel_id, wire))
        self._layouts[topic] = (channel_id, wire.template, wire.value_offsets)
        return self._fixed_slot((topic,))

    def _fixed_slot(self, topics: tuple[str, ...]) -> _Slot:
        fixed = FixedRecords([self._layouts[t] for t in topics])
        return self._add_slot(_Slot(0, topics, fixed.fields, fixed=fixed, size=fixed.size,
                                    rows=np.empty((BATCH_ROWS, fixed.fields), dtype="<f8")))

    def _add_slot(self, slot: _Slot) -> _Slot:
        slot.index = len(self._all)
        self._all.append(slot)
        # per slot: messages per row, and where its records' channels and sizes start in
        # the concatenation of every slot's (encode-at-write slots: one record, size 0)
        channels = [s.fixed.channel_ids if s.fixed else [s.channel_id] for s in self._all]
        sizes = [s.fixed.sizes if s.fixed else [0] for s in self._all]
        self._messages_of = np.array([len(c) for c in channels])
        self._first_of = np.cumsum(self._messages_of) - self._messages_of
        self._channels = np.concatenate(channels).astype(np.uint16)
        self._sizes = np.concatenate(sizes).astype(np.int64)
        return slot

    def _register_transforms(self) -> int:
        schema_id = self._mcap.register_schema(
            name="foxglove.FrameTransforms", encoding="protobuf",
            data=descriptor_set_of(FrameTransforms.DESCRIPTOR))
        meta = {"twin_log": LOG_FORMAT, "doc": "pose of every link: parent -> child, m, xyzw"}
        return self._mcap.register_channel(topic=TF, message_encoding="protobuf",
                                           schema_id=schema_id, metadata=meta)

    def group(self, topics: Sequence[str]) -> TopicGroup:
        """A :class:`TopicGroup` of declared scalar topics (each at most once), to pass to
        :meth:`write` as its topic."""
        key = TopicGroup(tuple(topics))
        for known in self._keys:
            if isinstance(known, TopicGroup) and known.topics == key.topics:
                return known
        for topic in key.topics:
            if topic not in self._specs:
                raise KeyError(f"topic {topic!r} was not declared")
            if topic not in self._layouts:
                raise ValueError(f"topic {topic}: a group takes scalar topics only")
        if len(set(key.topics)) != len(key.topics) or not key.topics:
            raise ValueError(f"a group takes distinct topics, got {list(key.topics)}")
        self._keys[key] = self._fixed_slot(key.topics)
        return key

    # -- per sample ------------------------------------------------------------------
    def write(self, topic: str | TopicGroup, t_s: float, values: Sequence[Any]) -> None:
        """One sample of ``topic`` (or of every topic of a group) at simulation time ``t_s``
        (s); values in SI, in the order of the topic's fields (an array for each array
        field)."""
        # called ~12 times per simulated millisecond: kept to a few list and array stores
        slot = self._keys.get(topic)
        if slot is None:
            raise KeyError(f"topic {topic!r} was not declared (declared: {sorted(self._specs)})")
        if len(values) != slot.n_fields:
            raise ValueError(f"{topic}: {len(values)} values for {slot.n_fields} fields")
        ns = round(t_s * 1e9)
        if ns < 0:
            raise ValueError(f"log time must be >= 0 s, got {t_s}")
        if slot.rows is None:
            record = message_record(slot.channel_id, ns, slot.wire.encode(values, topic))
            slot.records.append(record)
            self._queue(slot, ns, len(record))
            return
        slot.rows[slot.pending] = values  # copied now, checked to be numbers
        slot.pending += 1
        self._order.append(slot.index)
        self._times.append(ns)
        self._pending_bytes += slot.size
        if self._pending_bytes > self._room or slot.pending == BATCH_ROWS:
            self._flush()

    def write_transforms(self, t_s: float, transforms: Sequence[Transform]) -> None:
        """Poses of links at ``t_s`` as one ``foxglove.FrameTransforms`` on ``/tf``.

        Give every link, its parent being its parent in the URDF tree (the root link's
        parent is ``"world"``), so that Foxglove and Rerun place the URDF's geometry;
        links of the closed bucket linkage are listed like the others."""
        frames = [(parent, child) for parent, child, _, _ in transforms]
        if frames != self._tf_frames:
            # A fresh message when the frame names change: strings assigned to a protobuf
            # (upb) message live in its arena until the message dies, so re-assigning them
            # every sample would grow memory by ~100 B per sample.
            self._tf_message = FrameTransforms()
            for parent, child in frames:
                self._tf_message.transforms.add(parent_frame_id=parent, child_frame_id=child)
            self._tf_frames = frames
            # the sub-messages of each transform, looked up once per message
            self._tf_parts = [(ft.timestamp, ft.translation, ft.rotation)
                              for ft in self._tf_message.transforms]
        ns = _ns(t_s)
        sec, nsec = divmod(ns, 1_000_000_000)
        for (stamp, tr, rot), (_, _, xyz, q) in zip(self._tf_parts, transforms, strict=True):
            stamp.seconds, stamp.nanos = sec, nsec
            tr.x, tr.y, tr.z = xyz
            rot.x, rot.y, rot.z, rot.w = q
        payload = self._tf_message.SerializeToString()
        record = message_record(self._tf.channel_id, ns, payload)
        self._tf.records.append(record)
        self._queue(self._tf, ns, len(record))

    def _queue(self, slot: _Slot, ns: int, size: int) -> None:
        """Queue an encoded message (in ``slot.records``) of ``size`` bytes."""
        slot.pending += 1
        self._order.append(slot.index)
        self._times.append(ns)
        self._pending_bytes += size
        if self._pending_bytes > self._room or slot.pending == BATCH_ROWS:
            self._flush()

    def _flush(self) -> None:
        """The pending rows, encoded, into the chunk (which is written out if full)."""
        if not self._order:
            return
        # take the batch off the queue before encoding it: an interrupt (Ctrl-C) in the
        # middle must leave an empty queue, so that close() still finishes the file
        order, times_ns = self._order, self._times
        self._order, self._times, self._pending_bytes = [], [], 0
        batch = [slot.pending for slot in self._all]
        for slot in self._all:
            slot.count += slot.pending
            slot.pending = 0
        rows = np.array(order, dtype=np.intp)  # slot of each row
        times = np.array(times_ns, dtype=np.int64)
        # one entry per message: the rows' records one after the other
        per_row = self._messages_of[rows]
        first = np.cumsum(per_row) - per_row  # first message of each row
        which = np.repeat(self._first_of[rows] - first, per_row) + np.arange(int(per_row.sum()))
        sizes = self._sizes[which]
        next_bytes = []
        for slot, n_rows in zip(self._all, batch, strict=True):
            if not n_rows:
                next_bytes.append(None)
                continue
            mine = rows == slot.index
            if slot.fixed is not None:  # rows of records, handed out as views (no copies)
                encoded = slot.fixed.encode(times[mine], slot.rows[:n_rows])
                flat, step = memoryview(encoded.reshape(-1)), slot.size
                pieces = [flat[i:i + step] for i in range(0, len(flat), step)]
            else:
                pieces, slot.records = slot.records, []
                sizes[first[mine]] = [len(p) for p in pieces]
            next_bytes.append(iter(pieces).__next__)
        data = b"".join([next_bytes[k]() for k in order])
        self._mcap.add_messages(self._channels[which], np.repeat(times, per_row), sizes, data)
        self._t_end_ns = max(self._t_end_ns, int(times.max()))
        self._room = self._mcap.room

    # -- end -------------------------------------------------------------------------
    def message_counts(self) -> dict[str, int]:
        """Messages written so far per topic (without ``/tf``)."""
        counts = dict.fromkeys(self._specs, 0)
        for slot in self._all:  # /tf is not in the specs
            for topic in slot.topics:
                if topic in counts:
                    counts[topic] += slot.count + slot.pending
        return counts

    def close(self, status: str = "complete") -> None:
        """Write the pending messages, the ``twin.run_end`` record, the summary and the
        footer. Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            try:
                self._flush()
            finally:  # even if the last batch fails: the summary makes the file readable
                total = sum(self.message_counts().values())
                self._mcap.add_metadata(RUN_END_NAME, {
                    "status": status, "t_end_s": repr(self._t_end_ns / 1e9),
                    "messages": str(total)})
                self._mcap.finish()
        finally:
            self._file.close()

    def __enter__(self) -> RunLogWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close(_status(exc_type, exc))


def _ns(t_s: float) -> int:
    ns = round(t_s * 1e9)
    if ns < 0:
        raise ValueError(f"log time must be >= 0 s, got {t_s}")
    return ns


def _status(exc_type: type[BaseException] | None, exc: BaseException | None) -> str:
    if exc_type is None:
        return "complete"
    if issubclass(exc_type, KeyboardInterrupt):
        return "interrupted"
    return f"failed: {exc_type.__name__}: {exc}"[:500]


def _check_topics(topics: Mapping[str, TopicSpec]) -> None:
    for topic, spec in topics.items():
        if not topic.startswith("/") or topic.endswith("/") or " " in topic:
            raise ValueError(f"topic {topic!r}: expected a path like '/pump'")
        if topic == TF:
            raise ValueError(f"topic {TF} is written by write_transforms")
        if not isinstance(spec, TopicSpec):
            raise TypeError(f"topic {topic}: expected a TopicSpec, got {type(spec).__name__}")


def channel_metadata(spec: TopicSpec) -> dict[str, str]:
    """Channel metadata of a twin topic: format version, units, docs."""
    return {"twin_log": LOG_FORMAT, "units": json.dumps(spec.units),
            "docs": json.dumps({f.name: f.doc for f in spec.fields}), "doc": spec.doc}


def _run_metadata(extra: Mapping[str, Any]) -> dict[str, str]:
    meta = {"twin_version": __version__, "log_format": LOG_FORMAT,
            "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    revision = git_revision()
    if revision:
        meta["git_revision"] = revision
    for key, value in extra.items():
        if not isinstance(value, str | int | float | bool):
            raise TypeError(f"metadata {key!r}: expected a string or number, "
                            f"got {type(value).__name__}")
        meta[str(key)] = value if isinstance(value, str) else repr(value)
    return meta


def git_revision(start: Path | None = None) -> str | None:
    """Commit of the checkout twin runs from (read from ``.git``, no git process);
    ``None`` for an installed package or an unreadable repository."""
    here = (start or Path(__file__)).resolve()
    for folder in [here, *here.parents]:
        git = folder / ".git"
        if git.is_file():  # a worktree: "gitdir: <path>"
            text = git.read_text().strip()
            git = (folder / text.removeprefix("gitdir:").strip()).resolve()
        if git.is_dir():
            return _read_head(git)
    return None


def _read_head(git: Path) -> str | None:
    try:
        head = (git / "HEAD").read_text().strip()
        if not head.startswith("ref:"):
            return head or None
        ref = head.removeprefix("ref:").strip()
        common = git
        if (git / "commondir").is_file():
            common = (git / (git / "commondir").read_text().strip()).resolve()
        for base in (git, common):
            if (base / ref).is_file():
                return (base / ref).read_text().strip()
        packed = common / "packed-refs"
        if packed.is_file():
            for line in packed.read_text().splitlines():
                if line.endswith(" " + ref):
                    return line.split()[0]
    except OSError:
        return None
    return None

