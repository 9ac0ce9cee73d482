"""A chunked MCAP writer that takes messages a batch at a time, as ready-made records.

``mcap.writer.Writer.add_message`` costs about 7 us of Python per message (a ``Message``
record object, five ``struct.pack`` into a ``BytesIO``, statistics and index bookkeeping):
at 1 kHz and a dozen topics, more than the rest of the simulation step. :class:`McapStream`
does that work once per batch with numpy: the caller hands over the batch's message records
already encoded (:class:`FixedRecords` builds the records of fixed-layout topics for many
samples at once, :func:`message_record` one record) with their channel ids and log times.

The file is laid out like mcap-python 1.6's ``Writer`` with its default options (chunked,
every index, schemas and channels repeated in the summary, statistics, summary offsets,
chunk CRCs, no data-section CRC): the same records in the same order, schemas and channels
at the head of the first chunk, a chunk closed right after the message that takes its
records past ``chunk_size`` bytes, then its message indexes. ``tests/io/test_log_encoding.py``
checks that a log comes out byte-identical to one written through ``Writer.add_message``.
Records other than messages are few and use ``mcap.records``' own classes.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
#: Message record head: opcode, record length, channel id, sequence, log time, publish time
MESSAGE_HEAD = struct.Struct("<BQHIQQ")
_LOG_TIME_AT = 1 + 8 + 2 + 4  # byte offset of the log time in a message record
_MESSAGE_INDEX_HEAD = struct.Struct("<BQHI")  # opcode, length, channel id, entries length
_FOOTER_HEAD = struct.Struct("<BQQQ")


class _Output(Protocol):
    def write(self, data: bytes) -> int: ...

    def tell(self) -> int: ...


def message_record(channel_id: int, log_time_ns: int, payload: bytes) -> bytes:
    """One MCAP Message record (sequence 0, publish time = log time)."""
    head = MESSAGE_HEAD.pack(Opcode.MESSAGE, 22 + len(payload), channel_id, 0, log_time_ns,
                             log_time_ns)
    return head + payload


class FixedRecords:
    """Rows of message records, each row one record per channel of ``layouts``, all at the
    row's log time. A layout is ``(channel_id, template, value_offsets)``: a payload whose
    bytes are constant but for 8-byte values at ``value_offsets`` (see
    :class:`twin.io.schemas.WireFormat`). Row values are the channels' values one after the
    other."""

    def __init__(self, layouts: Sequence[tuple[int, bytes, Sequence[int]]]) -> None:
        templates, value_columns, time_columns = [], [], []
        at = 0
        for channel_id, template, value_offsets in layouts:
            record = message_record(channel_id, 0, template)
            offsets = at + MESSAGE_HEAD.size + np.asarray(value_offsets, dtype=np.intp)
            value_columns.append((offsets[:, None] + np.arange(8)).ravel())
            time_columns.append(at + _LOG_TIME_AT + np.arange(16))  # log and publish time
            templates.append(record)
            at += len(record)
        self.template = np.frombuffer(b"".join(templates), dtype=np.uint8)
        self.size = self.template.size  # bytes of a row
        self.channel_ids = np.array([c for c, _, _ in layouts], dtype=np.uint16)
        self.sizes = np.array([len(t) for t in templates], dtype=np.int64)  # record sizes
        self.fields = sum(len(v) for _, _, v in layouts)
        self._values = np.concatenate(value_columns)
        self._times = np.concatenate(time_columns)

    def encode(self, times_ns: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Rows for ``times_ns`` (n,) and ``values`` (n, fields), little-endian doubles: an
        (n, size) byte array."""
        n = times_ns.size
        out = np.empty((n, self.size), dtype=np.uint8)
        out[:] = self.template
        out[:, self._values] = np.ascontiguousarray(values, dtype="<f8").view(np.uint8)
        stamp = times_ns.astype("<u8").view(np.uint8).reshape(n, 8)
        out[:, self._times] = np.tile(stamp, 2 * self.channel_ids.size)
        return out


def _compressor(name: str) -> Callable[[bytes], bytes]:
    """The compression mcap's Writer applies to a chunk (library defaults)."""
    if name == "zstd":
        import zstandard

        return zstandard.compress
    if name == "lz4":
        import lz4.frame

        return lz4.frame.compress
    if name == "":
        return bytes
    raise ValueError(f"chunk compression {name!r}: one of 'zstd', 'lz4', ''")


class McapStream:
    """Writes an MCAP file to ``output`` (``write``, ``tell``): :meth:`start`, the schemas and
    channels, attachments and metadata, batches of messages (:meth:`add_messages`), then
    :meth:`finish`. ``compression``: ``"zstd"``, ``"lz4"`` or ``""``.

    A full chunk is compressed and written at once, in the caller's thread: handing it to a
    worker thread was measured slower (the writer alone on the demo topics, 2 cores: 38 us
    instead of 30 us wall per sample, 45 us instead of 29 us CPU), the worker's Python and
    numpy work contending for the GIL with the caller.
    """

    def __init__(self, output: _Output, *, chunk_size: int, compression: str) -> None:
        self._out = output
        self._chunk_size = chunk_size
        self._compression = compression
        self._compress = _compressor(compression)
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._counts: dict[int, int] = {}  # messages per channel, in order of the first one
        self._messages = 0
        self._t_min = self._t_max = 0
        self._parts: list[bytes | memoryview] = []  # the chunk's records so far
        self._length = 0  # bytes in the chunk so far
        self._index: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # channel, t, offset

    # -- records outside messages --------------------------------------------------------
    def start(self, library: str, profile: str = "") -> None:
        builder = RecordBuilder()
        Header(profile=profile, library=library).write(builder)
        self._out.write(MAGIC + builder.end())

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self._add_to_chunk(schema)
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict[str, str]) -> int:
        channel = Channel(id=len(self._channels) + 1, topic=topic,
                          message_encoding=message_encoding, schema_id=schema_id,
                          metadata=metadata)
        self._channels.append(channel)
        self._add_to_chunk(channel)
        return channel.id

    def _add_to_chunk(self, record: Any) -> None:
        builder = RecordBuilder()
        record.write(builder)
        data = builder.end()
        self._parts.append(data)
        self._length += len(data)

    def add_attachment(self, *, create_time: int, log_time: int, name: str, media_type: str,
                       data: bytes) -> None:
        record = Attachment(create_time=create_time, log_time=log_time, name=name,
                            media_type=media_type, data=data)
        offset, length = self._write_record(record)
        self._attachment_indexes.append(AttachmentIndex(
            offset=offset, length=length, create_time=create_time, log_time=log_time,
            data_size=len(data), name=name, media_type=media_type))

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        offset, length = self._write_record(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=length, name=name))

    def _write_record(self, record: Any) -> tuple[int, int]:
        """Write a record at once (outside any chunk); its offset and length."""
        builder = RecordBuilder()
        record.write(builder)
        data = builder.end()
        offset = self._out.tell()
        self._out.write(data)
        return offset, len(data)

    # -- messages ------------------------------------------------------------------------
    @property
    def room(self) -> int:
        """Bytes of records the chunk being filled takes before it is written out."""
        return self._chunk_size - self._length

    def add_messages(self, channel_ids: np.ndarray, log_times_ns: np.ndarray,
                     sizes: np.ndarray, records: bytes) -> None:
        """A batch of message records (``records``: concatenated, in file order; ``sizes``
        the length of each), their channel ids and log times (ns). A chunk is written out as
        soon as the message that takes it past ``chunk_size`` bytes is in."""
        ends = np.cumsum(sizes, dtype=np.int64)  # end of each record within ``records``
        view = memoryview(records)
        n, first = ends.size, 0
        while first < n:
            base = int(ends[first - 1]) if first else 0
            # the chunk is full after the first record whose end passes this limit
            limit = self._chunk_size - self._length + base
            full = max(int(np.searchsorted(ends, limit, side="right")), first)
            stop = min(full + 1, n)
            starts = ends[first:stop] - sizes[first:stop] - base + self._length
            self._append(channel_ids[first:stop], log_times_ns[first:stop], starts,
                         view[base:int(ends[stop - 1])])
            if full < n:
                self._finish_chunk()
            first = stop

    def _append(self, channel_ids: np.ndarray, times: np.ndarray, offsets: np.ndarray,
                data: memoryview) -> None:
        self._parts.append(data)  # a view of the batch: joined when the chunk is written
        self._length += len(data)
        self._index.append((channel_ids, times, offsets))
        ids, first, counts = np.unique(channel_ids, return_index=True, return_counts=True)
        for k in np.argsort(first, kind="stable"):  # new channels in order of appearance
            cid = int(ids[k])
            self._counts[cid] = self._counts.get(cid, 0) + int(counts[k])
        t_min, t_max = int(times.min()), int(times.max())
        self._t_min = t_min if self._messages == 0 else min(self._t_min, t_min)
        self._t_max = max(self._t_max, t_max)
        self._messages += times.size

    def _finish_chunk(self) -> None:
        """Write the chunk being filled, if it holds messages."""
        if not self._index:  # only schemas and channels so far: kept for the next chunk
            return
        parts, index = self._parts, self._index
        self._parts, self._length, self._index = [], 0, []
        self._write_chunk(parts, index)

    def _write_chunk(self, parts: list[bytes | memoryview],
                     index: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> None:
        """Compress and write a chunk, then its message indexes."""
        channels = np.concatenate([c for c, _, _ in index])
        times = np.concatenate([t for _, t, _ in index])
        offsets = np.concatenate([o for _, _, o in index])
        data = b"".join(parts)
        compressed = self._compress(data)
        chunk = Chunk(compression=self._compression, data=compressed,
                      message_start_time=int(times.min()),
                      message_end_time=max(0, int(times.max())),
                      uncompressed_crc=zlib.crc32(data), uncompressed_size=len(data))
        builder = RecordBuilder()
        chunk.write(builder)
        record = builder.end()
        chunk_start = self._out.tell()
        self._out.write(record)
        index_start = chunk_start + len(record)
        index_records, index_offsets = _message_indexes(channels, times, offsets, index_start)
        self._out.write(index_records)
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=chunk.message_start_time,
            message_end_time=chunk.message_end_time, chunk_start_offset=chunk_start,
            chunk_length=len(record), message_index_offsets=index_offsets,
            message_index_length=len(index_records), compression=self._compression,
            compressed_size=len(compressed), uncompressed_size=len(data)))

    # -- end -----------------------------------------------------------------------------
    def finish(self) -> None:
        """Last chunk, data end, summary (schemas, channels, statistics, chunk, attachment
        and metadata indexes, summary offsets), footer, magic."""
        self._finish_chunk()
        builder = RecordBuilder()
        DataEnd(0).write(builder)
        self._out.write(builder.end())
        summary_start = self._out.tell()
        summary = RecordBuilder()
        offsets = [
            _group(summary, summary_start, Opcode.SCHEMA, self._schemas),
            _group(summary, summary_start, Opcode.CHANNEL, self._channels),
            _group(summary, summary_start, Opcode.STATISTICS, [self._statistics()]),
            _group(summary, summary_start, Opcode.CHUNK_INDEX, self._chunk_indexes),
            _group(summary, summary_start, Opcode.ATTACHMENT_INDEX, self._attachment_indexes),
            _group(summary, summary_start, Opcode.METADATA_INDEX, self._metadata_indexes),
        ]
        offset_start = summary_start + summary.count
        for offset in offsets:
            offset.write(summary)
        data = summary.end()
        crc = zlib.crc32(_FOOTER_HEAD.pack(Opcode.FOOTER, 20, summary_start, offset_start),
                         zlib.crc32(data))
        tail = RecordBuilder()
        Footer(summary_start=summary_start, summary_offset_start=offset_start,
               summary_crc=crc).write(tail)
        self._out.write(data)
        self._out.write(tail.end() + MAGIC)

    def _statistics(self) -> Statistics:
        return Statistics(
            message_count=self._messages, schema_count=len(self._schemas),
            channel_count=len(self._channels), attachment_count=len(self._attachment_indexes),
            metadata_count=len(self._metadata_indexes), chunk_count=len(self._chunk_indexes),
            message_start_time=self._t_min, message_end_time=self._t_max,
            channel_message_counts=self._counts)


def _group(summary: RecordBuilder, summary_start: int, opcode: Opcode,
           records: list[Any]) -> SummaryOffset:
    start = summary.count
    for record in records:
        record.write(summary)
    return SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                         group_length=summary.count - start)


def _message_indexes(channels: np.ndarray, times: np.ndarray, offsets: np.ndarray,
                     file_offset: int) -> tuple[bytes, dict[int, int]]:
    """MessageIndex records of a chunk (one per channel, in order of each channel's first
    message, entries (log time, offset in the chunk) in file order) and the file offset of
    each, given that they start at ``file_offset``."""
    ids, first = np.unique(channels, return_index=True)
    parts: list[bytes] = []
    where: dict[int, int] = {}
    at = file_offset
    for cid in ids[np.argsort(first, kind="stable")].tolist():
        mine = channels == cid
        entries = np.empty((int(mine.sum()), 2), dtype="<u8")
        entries[:, 0] = times[mine]
        entries[:, 1] = offsets[mine]
        body = entries.tobytes()
        record = _MESSAGE_INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 6 + len(body), cid,
                                          len(body)) + body
        where[cid] = at
        at += len(record)
        parts.append(record)
    return b"".join(parts), where
