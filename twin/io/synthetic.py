"""Synthetic run logs: made-up smooth signals with the shape of a machine run.

They exercise the log writer, the reader and ``twin view`` without the co-simulation
(tests, benchmarks, demos). Nothing here is physics: each scalar field is a sine of its own
frequency and phase around a level typical of its unit, and a planar boom-arm-bucket chain
swings so that the 3D view has something to show.

The chain matches ``tests/viz/data/tiny_excavator.urdf``: base_link -> boom (pivot 0.5 m
forward, 0.6 m up), boom -> arm (2.0 m along the boom), arm -> bucket (1.2 m along the arm),
all revolute about y; the bucket tip is 0.5 m along the bucket. Signals are computed with
numpy for blocks of samples, so that writing a long synthetic run measures the writer.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from twin.io.log import RunLogWriter, Transform
from twin.io.schemas import TopicSpec
from twin.io.topics import CYLINDER_PREFIX, JOINTS, SOIL, TERRAIN, excavator_topics

JOINTS_DEMO = ("boom", "arm", "bucket")
CYLINDERS_DEMO = ("boom", "arm", "bucket")
SECTIONS_DEMO = ("boom", "arm", "bucket", "swing")
LOSSES_DEMO = ("pump", "compensators", "metering", "lines")
TERRAIN_POINTS = 81
BLOCK = 1000  # samples computed at once

#: typical level (SI) of a signal in each unit, used as amplitude and offset
_LEVEL = {"Pa": 1.5e7, "m": 0.05, "m/s": 0.1, "m3/s": 5e-4, "rad": 0.3, "rad/s": 0.5,
          "N": 5e4, "N*m": 200.0, "J": 1e4, "m3": 0.1, "1": 0.5}

_BOOM_PIVOT = np.array([0.5, 0.0, 0.6])
_BOOM_LENGTH, _ARM_LENGTH, _BUCKET_LENGTH = 2.0, 1.2, 0.5
#: cylinder -> (link of the cap end, link of the rod end, distances along those links)
_CYLINDER_LINKS = {"boom": ("base_link", "boom", 0.6, 0.9), "arm": ("boom", "arm", 0.5, -0.3),
                   "bucket": ("arm", "bucket", 0.3, 0.15)}


def demo_topics() -> dict[str, TopicSpec]:
    return excavator_topics(joints=JOINTS_DEMO, cylinders=CYLINDERS_DEMO,
                            sections=SECTIONS_DEMO, losses=LOSSES_DEMO,
                            terrain_points=TERRAIN_POINTS)


def scalar_values(topic_index: int, field_index: int, unit: str, t: np.ndarray) -> np.ndarray:
    """A synthetic scalar signal: a sine with its own frequency and phase."""
    level = _LEVEL.get(unit, 1.0)
    freq = 0.05 + 0.013 * field_index + 0.007 * topic_index
    phase = 0.7 * field_index + 1.3 * topic_index
    if unit == "J":  # accumulators only grow
        return level * (t + 0.1 * np.sin(freq * t))
    return level * (1.0 + 0.5 * np.sin(2 * np.pi * freq * t + phase))


def joint_angles(t: np.ndarray) -> np.ndarray:
    """Boom, arm and bucket angles (rad, about y; positive lowers the tip), shape (n, 3)."""
    w = 2 * np.pi / 8.0
    t = np.asarray(t, dtype=float)
    return np.stack([-0.6 + 0.35 * np.sin(w * t), 1.3 + 0.4 * np.sin(w * t + 1.0),
                     0.8 + 0.6 * np.sin(w * t + 2.0)], axis=-1)


def _direction(pitch: np.ndarray) -> np.ndarray:
    """Unit x axis of frames pitched by ``pitch`` about y (x forward, z up), (n, 3)."""
    return np.stack([np.cos(pitch), np.zeros_like(pitch), -np.sin(pitch)], axis=-1)


def chain_frames(t: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """World position (n, 3) and pitch (n,) of each link frame."""
    q = joint_angles(t)
    n = q.shape[0]
    frames = {"base_link": (np.zeros((n, 3)), np.zeros(n))}
    pitch = q[:, 0]
    frames["boom"] = (np.tile(_BOOM_PIVOT, (n, 1)), pitch)
    arm_origin = _BOOM_PIVOT + _BOOM_LENGTH * _direction(pitch)
    pitch = pitch + q[:, 1]
    frames["arm"] = (arm_origin, pitch)
    bucket_origin = arm_origin + _ARM_LENGTH * _direction(pitch)
    pitch = pitch + q[:, 2]
    frames["bucket"] = (bucket_origin, pitch)
    return frames


def tip_position(t: np.ndarray) -> np.ndarray:
    origin, pitch = chain_frames(t)["bucket"]
    return origin + _BUCKET_LENGTH * _direction(pitch)


def cylinder_anchors(name: str, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cap-end and rod-end anchors (world frame, (n, 3)) on the links a cylinder joins."""
    frames = chain_frames(t)
    cap_link, rod_link, along_cap, along_rod = _CYLINDER_LINKS[name]
    (pa, pitch_a), (pb, pitch_b) = frames[cap_link], frames[rod_link]
    up = np.array([0.0, 0.0, 0.25])
    return pa + along_cap * _direction(pitch_a) + up, pb + along_rod * _direction(pitch_b) + up


def terrain_profile(t: float, x: np.ndarray) -> np.ndarray:
    """Ground height: flat at 0 m with a trench that deepens with time near x = 3 m."""
    depth = min(0.6, 0.02 * t)
    return -depth * np.exp(-(((x - 3.0) / 0.6) ** 2))


def block_values(topic: str, spec: TopicSpec, topic_index: int, t: np.ndarray) -> np.ndarray:
    """Samples of a scalar topic at times ``t``: shape (len(t), fields)."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    columns = {f.name: scalar_values(topic_index, i, f.unit, t) for i, f in enumerate(spec.fields)}
    if topic.startswith(CYLINDER_PREFIX):
        a, b = cylinder_anchors(topic.removeprefix(CYLINDER_PREFIX), t)
        for axis, name in enumerate("xyz"):
            columns[f"anchor_a_{name}_m"] = a[:, axis]
            columns[f"anchor_b_{name}_m"] = b[:, axis]
        columns["length_m"] = np.linalg.norm(b - a, axis=1)
    elif topic == SOIL:
        tip = tip_position(t)
        for axis, name in enumerate("xyz"):
            columns[f"tip_{name}_m"] = tip[:, axis]
    elif topic == JOINTS:
        q = joint_angles(t)
        for i, j in enumerate(JOINTS_DEMO):
            columns[f"q_{j}_rad"] = q[:, i]
    return np.stack([columns[n] for n in spec.names], axis=1)


def sample_values(topic: str, spec: TopicSpec, topic_index: int, t: float) -> list[float]:
    """Values of one sample of ``topic`` at ``t`` (s), as written by the synthetic run."""
    return block_values(topic, spec, topic_index, np.array([t]))[0].tolist()


def _y_quaternion(angle: np.ndarray) -> np.ndarray:
    return np.stack([np.zeros_like(angle), np.sin(angle / 2), np.zeros_like(angle),
                     np.cos(angle / 2)], axis=-1)


def block_transforms(t: np.ndarray) -> list[list[Transform]]:
    """Poses of the chain for each time: each link relative to its URDF parent."""
    q = joint_angles(t)
    rotations = [_y_quaternion(q[:, i]).tolist() for i in range(3)]
    boom_at = tuple(_BOOM_PIVOT.tolist())
    identity = (0.0, 0.0, 0.0, 1.0)
    return [[("world", "base_link", (0.0, 0.0, 0.0), identity),
             ("base_link", "boom", boom_at, rotations[0][k]),
             ("boom", "arm", (_BOOM_LENGTH, 0.0, 0.0), rotations[1][k]),
             ("arm", "bucket", (_ARM_LENGTH, 0.0, 0.0), rotations[2][k])]
            for k in range(q.shape[0])]


def transforms(t: float) -> list[Transform]:
    return block_transforms(np.array([t]))[0]


def write_synthetic_run(path: str | Path, *, duration_s: float, rate_hz: float = 1000.0,
                        terrain_rate_hz: float = 10.0,
                        attachments: dict[str, tuple[str, bytes]] | None = None,
                        metadata: dict[str, str] | None = None,
                        chunk_size: int | None = None,
                        topics: dict[str, TopicSpec] | None = None) -> dict[str, int]:
    """Write a synthetic run of ``duration_s`` at ``rate_hz``; returns messages per topic.

    Samples are at ``k / rate_hz`` for ``k = 0 .. round(duration_s * rate_hz)`` inclusive;
    the terrain is written at ``terrain_rate_hz`` and ``/tf`` with every sample."""
    topics = demo_topics() if topics is None else topics
    kwargs = {} if chunk_size is None else {"chunk_size": chunk_size}
    steps = round(duration_s * rate_hz) + 1
    terrain_every = max(1, round(rate_hz / terrain_rate_hz))
    x_terrain = np.linspace(0.0, 6.0, TERRAIN_POINTS)
    scalar_topics = [(i, topic, spec) for i, (topic, spec) in enumerate(topics.items())
                     if topic != TERRAIN]
    meta = {"scenario": "synthetic", **(metadata or {})}
    with RunLogWriter(path, topics=topics, attachments=attachments, metadata=meta,
                      **kwargs) as log:
        for start in range(0, steps, BLOCK):
            k = np.arange(start, min(start + BLOCK, steps))
            t = k / rate_hz
            rows = {topic: block_values(topic, spec, i, t).tolist()
                    for i, topic, spec in scalar_topics}
            poses = block_transforms(t)
            for j, tj in enumerate(t.tolist()):
                for topic, values in rows.items():
                    log.write(topic, tj, values[j])
                log.write_transforms(tj, poses[j])
                if TERRAIN in topics and k[j] % terrain_every == 0:
                    log.write(TERRAIN, tj, [x_terrain, terrain_profile(tj, x_terrain)])
        return log.message_counts()


def expected_count(duration_s: float, rate_hz: float) -> int:
    """Samples of a synthetic run: both ends included."""
    return round(duration_s * rate_hz) + 1


def write_foreign_mcap(path: str | Path) -> None:
    """A valid MCAP file that is not a twin log (one JSON message on ``/a``): what a reader
    must refuse with "without twin topics"."""
    from mcap.writer import Writer  # noqa: PLC0415

    with Path(path).open("wb") as fh:
        w = Writer(fh)
        w.start()
        sid = w.register_schema("x", "jsonschema", b"{}")
        cid = w.register_channel("/a", "json", sid)
        w.add_message(cid, log_time=0, data=b"{}", publish_time=0)
        w.finish()
