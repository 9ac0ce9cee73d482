"""Protobuf message descriptors for the run log, built at run time.

A topic of the run log is described by a :class:`TopicSpec`: a schema name such as
``twin.PumpState`` and an ordered list of :class:`Field` (name, SI unit, doc, optional array
size). :func:`compile_topic` turns it into a protobuf message class plus the serialized
``google.protobuf.FileDescriptorSet`` that MCAP stores as the channel's schema (encoding
``"protobuf"``), which is what Foxglove, the ``mcap`` CLI and Rerun's MCAP loader expect.

Conventions (checked when a :class:`TopicSpec` is built):

* every value is in SI (Pa, m, m/s, m3/s, rad, rad/s, N, N*m, J, W, s, kg);
* the field name ends with the unit: ``p_s_pa``, ``q_out_m3s``, ``speed_m_s``,
  ``shaft_speed_rad_s``, ``force_n``, ``torque_nm``, ``e_loss_j``; dimensionless fields
  (unit ``"1"``) carry no suffix (see :data:`twin.units.SI_SUFFIX`);
* scalar fields are ``optional double`` in a ``proto2`` file, so the serializer writes every
  field that was set, zeros included: all messages of a topic have one byte layout, which
  the reader decodes with numpy (:mod:`twin.io.reader`);
* array fields (``Field(..., size=N)``, e.g. a terrain profile) are ``repeated double``,
  packed; ``size=0`` means any length;
* :func:`wire_format` encodes messages without protobuf objects (the writer's fast path),
  byte for byte what the compiled class's ``SerializeToString`` gives for the same values;
* the schema is documented inside the file: the topic and field docs (with units) are
  comments in the descriptor's ``SourceCodeInfo``, and :func:`proto_source` prints the
  equivalent ``.proto`` text.
"""

from __future__ import annotations

import re
import struct
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.descriptor import Descriptor, FileDescriptor

from twin import units
from twin.units import unit_suffix

_FIELD_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
_SCHEMA_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)+$")
_FDP = descriptor_pb2.FieldDescriptorProto


def is_si(unit: str) -> bool:
    """True for a unit of :mod:`twin.units` whose SI factor is 1 and offset 0."""
    return units.is_unit(unit) and units.to_si(1.0, unit) == 1.0 and units.to_si(0.0, unit) == 0.0


@dataclass(frozen=True)
class Field:
    """One field of a topic: ``size=None`` is a scalar, ``size=N`` an array of N values
    (``size=0``: any length)."""

    name: str
    unit: str
    doc: str = ""
    size: int | None = None

    @property
    def repeated(self) -> bool:
        return self.size is not None


FieldLike = Field | tuple[Any, ...]


@dataclass(frozen=True, init=False)
class TopicSpec:
    """What one topic carries: ``TopicSpec("twin.PumpState", [("p_s_pa", "Pa", "supply"),
    ...], doc="...")``. Fields are given in the order :meth:`RunLogWriter.write` expects
    their values."""

    schema: str
    fields: tuple[Field, ...]
    doc: str

    def __init__(self, schema: str, fields: Iterable[FieldLike], doc: str = "") -> None:
        object.__setattr__(self, "schema", schema)
        object.__setattr__(self, "fields", tuple(_as_field(f) for f in fields))
        object.__setattr__(self, "doc", doc)
        _check_spec(self)

    @property
    def names(self) -> list[str]:
        return [f.name for f in self.fields]

    @property
    def units(self) -> dict[str, str]:
        return {f.name: f.unit for f in self.fields}

    def index(self, name: str) -> int:
        """Position of field ``name`` in the values passed to ``write``."""
        return self.names.index(name)


def _as_field(f: FieldLike) -> Field:
    if isinstance(f, Field):
        return f
    return Field(*f)


def _check_spec(spec: TopicSpec) -> None:
    if not _SCHEMA_NAME.match(spec.schema):
        raise ValueError(f"schema name {spec.schema!r}: expected 'package.Message'")
    if not spec.fields:
        raise ValueError(f"{spec.schema}: a topic needs at least one field")
    seen: set[str] = set()
    for f in spec.fields:
        where = f"{spec.schema}.{f.name}"
        if not _FIELD_NAME.match(f.name):
            raise ValueError(f"{where}: field names are lower_snake_case")
        if f.name in seen:
            raise ValueError(f"{where}: duplicate field")
        seen.add(f.name)
        if not is_si(f.unit):
            raise ValueError(f"{where}: unit {f.unit!r} is not an SI unit of twin.units")
        suffix = unit_suffix(f.unit)
        if suffix and not f.name.endswith("_" + suffix):
            raise ValueError(f"{where}: a field in {f.unit} must end with '_{suffix}'")
        if f.size is not None and f.size < 0:
            raise ValueError(f"{where}: size must be >= 0 (0: any length)")


@dataclass(frozen=True)
class CompiledTopic:
    """A topic's protobuf class and the schema bytes MCAP stores for it."""

    spec: TopicSpec
    message_class: type
    descriptor_set: bytes


def _split_name(schema: str) -> tuple[str, str]:
    package, _, message = schema.rpartition(".")
    return package, message


def _field_comment(f: Field) -> str:
    size = "" if f.size is None else (f" ({f.size} values)" if f.size else " (array)")
    return f" {f.doc} [{f.unit}]{size}".rstrip() if f.doc else f" [{f.unit}]{size}"


def proto_source(spec: TopicSpec) -> str:
    """The ``.proto`` text equivalent to the compiled descriptor (for documentation)."""
    return "\n".join(_proto_lines(spec)[0]) + "\n"


def _proto_lines(spec: TopicSpec) -> tuple[list[str], list[int]]:
    """Lines of the .proto text and the line index of each field (for SourceCodeInfo)."""
    package, message = _split_name(spec.schema)
    lines = ['syntax = "proto2";', f"package {package};", ""]
    if spec.doc:
        lines.append(f"//{' ' + spec.doc}")
    lines.append(f"message {message} {{")
    field_lines = []
    for number, f in enumerate(spec.fields, start=1):
        lines.append(f"  //{_field_comment(f)}")
        field_lines.append(len(lines))
        if f.repeated:
            lines.append(f"  repeated double {f.name} = {number} [packed = true];")
        else:
            lines.append(f"  optional double {f.name} = {number};")
    lines.append("}")
    return lines, field_lines


def file_descriptor_proto(spec: TopicSpec) -> descriptor_pb2.FileDescriptorProto:
    """The ``FileDescriptorProto`` of a topic, with its docs as source comments."""
    package, message = _split_name(spec.schema)
    fdp = descriptor_pb2.FileDescriptorProto(
        name=f"{spec.schema.replace('.', '/')}.proto", package=package, syntax="proto2")
    mp = fdp.message_type.add(name=message)
    lines, field_lines = _proto_lines(spec)
    info = fdp.source_code_info
    message_line = next(i for i, s in enumerate(lines) if s.startswith("message "))
    loc = info.location.add(path=[4, 0], span=[message_line, 0, len(lines[message_line])])
    if spec.doc:
        loc.leading_comments = " " + spec.doc + "\n"
    for index, (f, line) in enumerate(zip(spec.fields, field_lines, strict=True)):
        fp = mp.field.add(name=f.name, number=index + 1, type=_FDP.TYPE_DOUBLE)
        if f.repeated:
            fp.label = _FDP.LABEL_REPEATED
            fp.options.packed = True
        else:
            fp.label = _FDP.LABEL_OPTIONAL
        info.location.add(path=[4, 0, 2, index], span=[line, 2, len(lines[line])],
                          leading_comments=_field_comment(f) + "\n")
    return fdp


def compile_topic(spec: TopicSpec) -> CompiledTopic:
    """Build the message class (in a private descriptor pool) and the schema bytes."""
    fdp = file_descriptor_proto(spec)
    pool = descriptor_pool.DescriptorPool()
    pool.Add(fdp)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(spec.schema))
    fds = descriptor_pb2.FileDescriptorSet()
    fds.file.append(fdp)
    return CompiledTopic(spec, cls, fds.SerializeToString())


_DOUBLE = struct.Struct("<d")
_WIRE_64BIT, _WIRE_LENGTH_DELIMITED = 1, 2


@dataclass(frozen=True)
class WireFormat:
    """How twin's messages of one topic look on the wire, for encoding without protobuf.

    Field ``k`` (1-based, the spec's order) is written as its tag, the varint
    ``(k << 3) | wire_type``, then: a scalar as an 8-byte little-endian double (wire type
    1); an array, packed, as its byte length (varint) and its doubles (wire type 2), or not
    at all when empty. Every scalar is present (proto2 ``optional``, always set), so the
    messages of an all-scalar topic have one layout: ``template`` (the tags in place, zero
    values) with the value of field ``i`` at byte ``value_offsets[i]``.
    """

    spec: TopicSpec
    tags: tuple[bytes, ...]
    template: bytes | None
    value_offsets: tuple[int, ...]

    @property
    def fixed(self) -> bool:
        """True when every field is a scalar: one message size, :attr:`template` valid."""
        return self.template is not None

    def encode(self, values: Sequence[Any], where: str = "") -> bytes:
        """One message from the values in field order (a 1-D array for each array field);
        ``where`` names the topic in errors."""
        out = bytearray()
        for f, tag, value in zip(self.spec.fields, self.tags, values, strict=True):
            if not f.repeated:
                out += tag
                out += _DOUBLE.pack(value)
                continue
            data = np.asarray(value, dtype="<f8")
            if data.ndim != 1:
                raise ValueError(f"{where}.{f.name}: expected a 1-D array, got {data.ndim}-D")
            if f.size and data.size != f.size:
                raise ValueError(f"{where}.{f.name}: {data.size} values, the spec says {f.size}")
            if data.size:  # protobuf leaves an empty packed field out
                out += tag
                out += _varint(data.nbytes)
                out += data.tobytes()
        return bytes(out)


def wire_format(spec: TopicSpec) -> WireFormat:
    """The :class:`WireFormat` of a topic (field numbers as in :func:`file_descriptor_proto`)."""
    tags = tuple(_varint((number << 3) | (_WIRE_LENGTH_DELIMITED if f.repeated else _WIRE_64BIT))
                 for number, f in enumerate(spec.fields, start=1))
    if any(f.repeated for f in spec.fields):
        return WireFormat(spec, tags, None, ())
    template = bytearray()
    offsets = []
    for tag in tags:
        template += tag
        offsets.append(len(template))
        template += bytes(8)
    return WireFormat(spec, tags, bytes(template), tuple(offsets))


def descriptor_set_of(descriptor: Descriptor) -> bytes:
    """Serialized ``FileDescriptorSet`` of a compiled message (e.g. a Foxglove schema),
    its dependencies first."""
    fds = descriptor_pb2.FileDescriptorSet()
    seen: set[str] = set()

    def add(fd: FileDescriptor) -> None:
        if fd.name in seen:
            return
        seen.add(fd.name)
        for dep in fd.dependencies:
            add(dep)
        fd.CopyToProto(fds.file.add())

    add(descriptor.file)
    return fds.SerializeToString()


def message_class_from_schema(schema_name: str, descriptor_set: bytes) -> type:
    """The message class for ``schema_name`` from a serialized ``FileDescriptorSet``
    (as stored in an MCAP schema record), in a fresh descriptor pool."""
    fds = descriptor_pb2.FileDescriptorSet.FromString(descriptor_set)
    pool = descriptor_pool.DescriptorPool()
    pending = list(fds.file)
    added: set[str] = set()
    while pending:  # add files once all their dependencies are in
        ready = [f for f in pending if all(d in added for d in f.dependency)]
        if not ready:
            missing = {d for f in pending for d in f.dependency if d not in added}
            raise ValueError(f"schema {schema_name}: missing proto files {sorted(missing)}")
        for f in ready:
            pool.Add(f)
            added.add(f.name)
            pending.remove(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


def scalar_layout(descriptor: Descriptor) -> tuple[bytes, list[int]] | None:
    """Byte layout of a message whose fields are all scalar doubles, every one present:
    (template with the tag bytes in place and zero values, offset of each value), in field
    number order. ``None`` if the message has other kinds of fields."""
    fields = sorted(descriptor.fields, key=lambda f: f.number)
    if any(f.type != f.TYPE_DOUBLE or _is_repeated(f) for f in fields):
        return None
    template = bytearray()
    offsets = []
    for f in fields:
        template += _varint((f.number << 3) | 1)  # wire type 1: 64-bit
        offsets.append(len(template))
        template += bytes(8)
    return bytes(template), offsets


def _is_repeated(field: Any) -> bool:
    # FieldDescriptor.label is deprecated in recent protobuf; is_repeated replaces it.
    flag = getattr(field, "is_repeated", None)
    return bool(flag) if flag is not None else field.label == field.LABEL_REPEATED


def _varint(value: int) -> bytes:
    out = bytearray()
    while True:
        byte = value & 0x7F
        value >>= 7
        if value:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def field_names(descriptor: Descriptor) -> Sequence[str]:
    """Field names in field-number order."""
    return [f.name for f in sorted(descriptor.fields, key=lambda f: f.number)]
