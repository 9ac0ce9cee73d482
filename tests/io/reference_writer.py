"""The run-log writer as it was before the fast path: one protobuf message object per topic,
``SerializeToString`` and ``mcap.writer.Writer.add_message`` per message.

Kept, unchanged in what it writes, as the reference the fast :class:`twin.io.log.RunLogWriter`
is checked against (``tests/io/test_log_encoding.py``) and timed against
(``tools/bench_log_speed.py``). Same constructor and methods as the fast writer.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import pinocchio as pin
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from mcap.writer import CompressionType, Writer

from twin import __version__
from twin.io import topics as tp
from twin.io.log import (
    DEFAULT_CHUNK_SIZE,
    LOG_FORMAT,
    METADATA_NAME,
    RUN_END_NAME,
    Transform,
    _check_topics,
    _ns,
    _run_metadata,
    _status,
    _UnbufferedFile,
    channel_metadata,
)
from twin.io.schemas import TopicSpec, compile_topic, descriptor_set_of
from twin.io.topics import TF

_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE}


@dataclass
class _Slot:
    """A topic ready to write: channel, preallocated message, field names."""

    channel_id: int
    message_class: type
    message: Any
    names: tuple[str, ...]
    repeated: tuple[bool, ...]
    sizes: tuple[int | None, ...]
    any_repeated: bool
    count: int = 0


class ReferenceRunLogWriter:
    """The protobuf-object writer (see the module docstring)."""

    def __init__(self, path: str | Path, *, topics: Mapping[str, TopicSpec],
                 attachments: Mapping[str, tuple[str, bytes]] | None = None,
                 metadata: Mapping[str, Any] | None = None,
                 chunk_size: int = DEFAULT_CHUNK_SIZE, compression: str = "zstd") -> None:
        _check_topics(topics)
        run_metadata = _run_metadata(metadata or {})
        self.path = Path(path)
        self._file = _UnbufferedFile(self.path)
        self._mcap = Writer(self._file, chunk_size=chunk_size,
                            compression=_COMPRESSION[compression])
        self._mcap.start(profile="", library=f"twin {__version__}")
        self._slots = {topic: self._register(topic, spec) for topic, spec in topics.items()}
        self._tf_channel = self._register_transforms()
        self._tf_message = FrameTransforms()
        self._tf_frames: list[tuple[str, str]] = []
        self._t_end_ns = 0
        self._closed = False
        for name, (media_type, data) in (attachments or {}).items():
            self._mcap.add_attachment(create_time=time.time_ns(), log_time=0, name=name,
                                      media_type=media_type, data=bytes(data))
        self._mcap.add_metadata(METADATA_NAME, run_metadata)

    def _register(self, topic: str, spec: TopicSpec) -> _Slot:
        compiled = compile_topic(spec)
        schema_id = self._mcap.register_schema(name=spec.schema, encoding="protobuf",
                                               data=compiled.descriptor_set)
        channel_id = self._mcap.register_channel(topic=topic, message_encoding="protobuf",
                                                 schema_id=schema_id,
                                                 metadata=channel_metadata(spec))
        repeated = tuple(f.repeated for f in spec.fields)
        return _Slot(channel_id, compiled.message_class, compiled.message_class(),
                     tuple(spec.names), repeated,
                     tuple(f.size for f in spec.fields), any(repeated))

    def _register_transforms(self) -> int:
        schema_id = self._mcap.register_schema(
            name="foxglove.FrameTransforms", encoding="protobuf",
            data=descriptor_set_of(FrameTransforms.DESCRIPTOR))
        meta = {"twin_log": LOG_FORMAT, "doc": "pose of every link: parent -> child, m, xyzw"}
        return self._mcap.register_channel(topic=TF, message_encoding="protobuf",
                                           schema_id=schema_id, metadata=meta)

    def write(self, topic: str, t_s: float, values: Sequence[Any]) -> None:
        slot = self._slots.get(topic)
        if slot is None:
            raise KeyError(f"topic {topic!r} was not declared (declared: {sorted(self._slots)})")
        if len(values) != len(slot.names):
            raise ValueError(f"{topic}: {len(values)} values for {len(slot.names)} fields")
        msg = slot.message
        if slot.any_repeated:
            msg = slot.message = slot.message_class()
            _fill_with_arrays(topic, slot, values)
        else:
            for name, value in zip(slot.names, values, strict=True):
                setattr(msg, name, value)
        self._add(slot.channel_id, t_s, msg.SerializeToString())
        slot.count += 1

    def write_transforms(self, t_s: float, transforms: Sequence[Transform]) -> None:
        frames = [(parent, child) for parent, child, _, _ in transforms]
        if frames != self._tf_frames:
            self._tf_message = FrameTransforms()
            for parent, child in frames:
                self._tf_message.transforms.add(parent_frame_id=parent, child_frame_id=child)
            self._tf_frames = frames
        msg = self._tf_message
        ns = _ns(t_s)
        sec, nsec = divmod(ns, 1_000_000_000)
        for ft, (_, _, xyz, q) in zip(msg.transforms, transforms, strict=True):
            ft.timestamp.seconds, ft.timestamp.nanos = sec, nsec
            ft.translation.x, ft.translation.y, ft.translation.z = xyz
            ft.rotation.x, ft.rotation.y, ft.rotation.z, ft.rotation.w = q
        self._add(self._tf_channel, t_s, msg.SerializeToString())

    def _add(self, channel_id: int, t_s: float, data: bytes) -> None:
        ns = _ns(t_s)
        self._mcap.add_message(channel_id, log_time=ns, data=data, publish_time=ns)
        if ns > self._t_end_ns:
            self._t_end_ns = ns

    def message_counts(self) -> dict[str, int]:
        return {topic: slot.count for topic, slot in self._slots.items()}

    def close(self, status: str = "complete") -> None:
        if self._closed:
            return
        self._closed = True
        try:
            total = sum(s.count for s in self._slots.values())
            self._mcap.add_metadata(RUN_END_NAME, {
                "status": status, "t_end_s": repr(self._t_end_ns / 1e9),
                "messages": str(total)})
            self._mcap.finish()
        finally:
            self._file.close()

    def __enter__(self) -> ReferenceRunLogWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close(_status(exc_type, exc))


def _fill_with_arrays(topic: str, slot: _Slot, values: Sequence[Any]) -> None:
    msg = slot.message
    for name, is_array, size, value in zip(slot.names, slot.repeated, slot.sizes, values,
                                           strict=True):
        if not is_array:
            setattr(msg, name, value)
            continue
        if size and len(value) != size:
            raise ValueError(f"{topic}.{name}: {len(value)} values, the spec says {size}")
        getattr(msg, name).extend(float(v) for v in value)


class ReferenceRecorder:
    """The per-sample mapping of :class:`twin.io.sim_log.RunRecorder` as it was (numpy
    scalars gathered one by one, ``Machine.cylinder_anchors`` and ``Machine.tip_pose``),
    writing into any writer with the run-log API; the reference for the fast recorder."""

    def __init__(self, writer: Any, model: Any, tf_every: int, terrain_every: int,
                 terrain_points: int) -> None:
        self.writer, self.model = writer, model
        self.functions = model.functions
        m, c = model.machine, model.circuit
        o, xi = model.out_index, c.state_index
        self._cyl = [(f, o[f"{f}.force"], o[f"{f}.p_head"], o[f"{f}.p_rod"], o[f"{f}.q_head"],
                      o[f"{f}.q_rod"]) for f in self.functions]
        self._valve = [(f, o[f"{f}.x_spool"], o[f"{f}.x_comp"], o[f"{f}.f_piston"],
                        o[f"{f}.p_int"], o[f"{f}.p_bridge"], o[f"{f}.p_a"], o[f"{f}.p_b"],
                        o[f"{f}.q_port_a"], o[f"{f}.q_port_b"]) for f in self.functions]
        self._pump = (o["p_supply"], o["p_ls"], xi("pump.alpha"), xi("pump.p_c"),
                      o["pump.q_out"], xi("pump.x_fc"), xi("pump.x_pc"), o["pump.torque"])
        self._every_tf, self._every_terrain = tf_every, terrain_every
        self._terrain_points = terrain_points
        self._n = 0
        self._removed = -1.0
        self._pdata = m.model.createData()
        self._bodies = [(f.name, i) for i, f in enumerate(m.model.frames)
                        if f.type == pin.FrameType.BODY]
        self._out_work = [o[f"out.{f}.rod"] for f in self.functions]
        self.e_cylinders = 0.0
        self._t_prev: float | None = None
        self._p_work_prev = 0.0

    def __call__(self, s: Any) -> None:
        w, t = self.writer, s.t
        y, x, u = s.y, s.x, s.u
        q, v = s.mech.q, s.mech.v
        w.write(tp.JOINTS, t, np.column_stack([q, v]).ravel())
        kin_l, kin_v = u[self.model.u_len], u[self.model.u_speed_cyl]
        barrel, rod = self.model.machine.cylinder_anchors(q)
        for i, (f, fi, ph, pr, qh, qr) in enumerate(self._cyl):
            w.write(tp.CYLINDER_PREFIX + f, t, (kin_l[i], kin_v[i], y[fi], y[ph], y[pr], y[qh],
                                               y[qr], *barrel[i], *rod[i]))
        ps, pls, alpha, pc, qo, xfc, xpc, tq = self._pump
        w.write(tp.PUMP, t, (y[ps], y[pls], x[alpha], x[pc], y[qo], x[xfc], x[xpc],
                             u[self.model.u_shaft], y[tq]))
        for f, *idx in self._valve:
            w.write(tp.VALVE_PREFIX + f, t, tuple(y[i] for i in idx))
        self._soil(s)
        pilots = u[self.model.u_pilot]
        op = []
        for p in pilots:
            op += [max(p, 0.0), max(-p, 0.0)]
        w.write(tp.OPERATOR, t, (*op, self.model.engine_speed, *self._plan(s)))
        self._energy(s)
        if self._n % self._every_tf == 0:
            w.write_transforms(t, self._transforms(q))
        self._n += 1

    def _plan(self, s: Any) -> tuple[float, ...]:
        """A trajectory operator's plan at t: lengths (and swing), then a tip-space plan's
        tip and the tip's distance from it; nothing for a valve table."""
        from twin.cosim import plane_tip_error, tip_plan_of
        from twin.motion.operator import TrackingOperator

        operator = self.model.operator
        if not isinstance(operator, TrackingOperator):
            return ()
        lengths = tuple(operator.plan(s.t)[0])
        tip_plan = tip_plan_of(operator)
        if tip_plan is None:
            return lengths
        planned = tip_plan.tip_reference(s.t)
        pose = self.model.machine.tip_pose(s.mech.q)
        error = plane_tip_error(pose.reach, float(pose.position[2]), planned)
        return (*lengths, planned[0], planned[1], error)

    def _soil(self, s: Any) -> None:
        t, w = s.t, self.writer
        tip = self.model.machine.tip_pose(s.mech.q).position
        c = s.contact
        if c is None:
            w.write(tp.SOIL, t, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, *tip, 0.0, 0.0, 0.0))
            return
        tf = getattr(s, "tip_force", None)
        wedge = tf.wedge if tf is not None else None
        depth = tf.geometry.depth if tf is not None else 0.0
        rake = wedge.rake if wedge is not None else 0.0
        beta = wedge.beta if wedge is not None else 0.0
        fx = tf.fx if tf is not None else 0.0
        fz = tf.fz if tf is not None else 0.0
        fill = c.fill
        cap = fill.bucket.heaped_capacity
        w.write(tp.SOIL, t, (max(depth, 0.0), rake, beta, fx, 0.0, fz, *tip, fill.volume,
                             fill.loose_volume / cap if cap else 0.0, fill.dumped_mass))
        if self._n % self._every_terrain == 0 and c.terrain.removed_area != self._removed:
            self._removed = c.terrain.removed_area
            xs = np.linspace(c.terrain.x0, c.terrain.x[-1], self._terrain_points)
            zs = np.array([c.terrain.height(float(xx)) for xx in xs])
            w.write(tp.TERRAIN, t, (xs, zs))

    def _energy(self, s: Any) -> None:
        e = s.energy
        groups = np.zeros(len(self.model.loss_groups))
        np.add.at(groups, self.model._group_of, e.losses)
        p_work = float(sum(s.y[i] for i in self._out_work))
        if self._t_prev is not None:
            self.e_cylinders += 0.5 * (p_work + self._p_work_prev) * (s.t - self._t_prev)
        self._t_prev, self._p_work_prev = s.t, p_work
        self.writer.write(tp.ENERGY, s.t, (e.shaft, self.e_cylinders, e.soil, e.fuel, *groups))

    def _transforms(self, q: Any) -> list[tuple[str, str, Any, Any]]:
        model, data = self.model.machine.model, self._pdata
        pin.framesForwardKinematics(model, data, q)
        out = []
        for name, fid in self._bodies:
            if name == "universe":
                continue
            m = data.oMf[fid]
            quat = pin.Quaternion(m.rotation)
            out.append(("world", name, m.translation.tolist(),
                        [quat.x, quat.y, quat.z, quat.w]))
        return out
