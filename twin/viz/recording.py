"""A run log as a Rerun recording, on the simulation-time timeline ``sim_time``.

3D (``world/...``, frame ``world``):

* the machine from the URDF attachment: Rerun's URDF loader logs the visual geometry of
  every link in that link's frame; the ``/tf`` poses of the log move the frames (so the
  closed linkage moves as the mechanics computed it, no kinematics here). URDF joints
  whose child is not on ``/tf`` stay at their zero position; the roots of the frame tree
  are attached to ``world``, and ``world`` to the recording's root frame ``tf#/``;
* each cylinder between its logged anchors, to scale when the log carries the machine
  file (``*.machine.toml``: bore, rod, stroke, retracted length): cap chamber and annulus
  coloured by their pressures, the rod steel grey, the piston where the length puts it;
  otherwise as two halves coloured by cap and rod pressure. Colours run from blue at 0
  to red at the highest cylinder pressure of the run (in the 3D view's title);
* the soil force on the bucket as an arrow from the cutting edge (1 m for a round force
  near the largest cutting forces of the run, written in the ``run`` panel), the tip path
  as points shown from the start up to the time cursor, the soil as a section just behind
  the bucket: the terrain profile as it is cut (the trench), filled below, with the
  initial profile in grey.

:func:`scene_bounds` gives the box of all that over the run, for the 3D eye.

3D data are decimated to ``rate_3d_hz`` (the viewer draws one frame per screen refresh
anyway); plots keep every sample. All data go through ``send_columns``.
"""

from __future__ import annotations

import math
import tempfile
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr

from twin import units
from twin.errors import TwinInputError
from twin.io.reader import FrameTrack, RunLog
from twin.io.topics import (
    ANCHOR_A,
    ANCHOR_B,
    CYLINDER_PREFIX,
    JOINTS,
    OPERATOR,
    PARAMETER_OVERRIDES,
    SOIL,
    TERRAIN,
    TIP,
    TIP_FORCE,
    recorded_overrides,
)
from twin.mechanics.machine_data import schema_for
from twin.params import parse_overrides
from twin.results import TimeSeries
from twin.viz.blueprint import TIMELINE, WORLD, SeriesPlan

#: colour ramp for pressures: blue, cyan, green, yellow, red
_RAMP = np.array([[40, 60, 230], [0, 200, 230], [40, 200, 60], [240, 220, 0], [230, 30, 30]],
                 dtype=float)
BARREL_RADIUS_M = 0.06   # cylinders without sizes in the log
ROD_RADIUS_M = 0.035
#: outer radius of a barrel per unit bore (a wall of 10 % of the bore)
BARREL_RADIUS_FACTOR = 0.6
#: rod eye and rod showing at full retraction, and gland plus half the piston at full
#: stroke (assumed: class-typical build of a 85-110 mm bore cylinder)
ROD_EYE_M = 0.10
GLAND_M = 0.08
ROD_RGB = np.array([200, 200, 210], dtype=np.uint8)
ARROW_LENGTH_M = 1.0
#: largest ratio of consecutive round forces 1, 2, 5, 10 (see :func:`arrow_force`)
ARROW_SPREAD = 2.5
#: the force arrow starts at the near end of the cutting edge (the tip is its middle; the
#: bucket is 0.75 m wide), on the eye's side: drawn at the tip it would run inside the
#: bucket's box
ARROW_Y_M = -0.4
#: margins (x, y, z; m) of the scene box of :func:`scene_bounds` below its lowest and
#: above its highest point, for the link geometry around the frame origins: tracks and
#: counterweight reach ~1.5 m behind the swing axis and ~1.35 m to each side, the bucket
#: a few decimetres beyond its tip
SCENE_MARGIN_LO_M = (1.6, 1.4, 0.5)
SCENE_MARGIN_HI_M = (0.6, 1.4, 0.5)
#: depth of the drawn soil section below the lowest ground point of the run
SECTION_DEPTH_M = 1.0
#: the soil section stands this far behind the digging plane (y > 0, away from the eye
#: of :func:`twin.viz.blueprint.side_eye`), just behind the bucket (0.75 m wide): the
#: bucket, tip path and force arrow in the plane stay in front of it
SECTION_Y_M = 0.45


@dataclass
class RecordingContents:
    """What was logged: 3D entities and plotted channels with their sample counts."""

    entities_3d: list[str] = field(default_factory=list)
    series_samples: dict[str, int] = field(default_factory=dict)
    field_beside: int = 0   # measured channels drawn beside a simulated one
    field_alone: int = 0    # measured channels in the field tab
    notes: list[str] = field(default_factory=list)


def pressure_rgb(p_pa: np.ndarray, p_max_pa: float) -> np.ndarray:
    """RGB (uint8, shape (..., 3)) for pressures on the 0..p_max ramp."""
    x = np.clip(np.asarray(p_pa, dtype=float) / max(p_max_pa, 1.0), 0.0, 1.0)
    pos = x * (len(_RAMP) - 1)
    lo = np.minimum(pos.astype(int), len(_RAMP) - 2)
    frac = (pos - lo)[..., None]
    return np.round(_RAMP[lo] * (1 - frac) + _RAMP[lo + 1] * frac).astype(np.uint8)


def decimation(time_s: np.ndarray, rate_hz: float) -> np.ndarray:
    """Indices of samples at most ``rate_hz`` apart in time (first one always kept)."""
    if time_s.size == 0:
        return np.zeros(0, dtype=int)
    slot = np.floor((time_s - time_s[0]) * rate_hz + 1e-9).astype(np.int64)
    keep = np.ones(time_s.size, dtype=bool)
    keep[1:] = slot[1:] != slot[:-1]
    return np.flatnonzero(keep)


def sim_time(t_s: np.ndarray) -> list[rr.TimeColumn]:
    """The ``sim_time`` index of ``send_columns``, rounded to the log's nanoseconds (Rerun
    truncates float seconds, which would shift samples by 1 ns)."""
    ns = np.round(np.asarray(t_s, dtype=float) * 1e9).astype("timedelta64[ns]")
    return [rr.TimeColumn(TIMELINE, duration=ns)]


# -- plots ------------------------------------------------------------------------------
def log_series(rec: rr.RecordingStream, plan: SeriesPlan, series: dict[str, TimeSeries],
               contents: RecordingContents) -> None:
    """Every planned channel as Scalars in its edge unit, one ``send_columns`` each."""
    for ch in plan.channels():
        ts = series[ch.topic]
        values = units.from_si(units.to_si(ts[ch.field], ch.si_unit), ch.unit) \
            if ch.unit != ch.si_unit else ts[ch.field]
        rec.log(ch.entity, rr.SeriesLines(names=ch.legend), static=True)
        rec.send_columns(ch.entity, indexes=sim_time(ts.time),
                         columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)))
        contents.series_samples[ch.entity] = int(ts.time.size)


# -- 3D ---------------------------------------------------------------------------------
def log_world_frame(rec: rr.RecordingStream) -> None:
    """Attach the named frame ``world`` to the recording's root frame ``tf#/`` (the frame
    of the 3D view's origin ``/``), so that everything placed in ``world`` is shown."""
    rec.log(f"{WORLD}/frames/{WORLD}", rr.Transform3D(parent_frame="tf#/", child_frame=WORLD),
            static=True)


def has_3d(log: RunLog) -> bool:
    """Something to draw in 3D: link poses, a URDF, cylinder anchors, the tip or terrain."""
    return (log.has_transforms or any(a.endswith(".urdf") for a in log.attachments)
            or any(t.startswith(CYLINDER_PREFIX) or t in (SOIL, TERRAIN) for t in log.topics))


def scene_bounds(series: dict[str, TimeSeries],
                 tracks: dict[str, FrameTrack]) -> tuple[np.ndarray, np.ndarray]:
    """Box (lo, hi; m, world frame) around what the 3D view shows over the run: cylinder
    anchors, bucket tip, origins of the frames posed in ``world``, the origin (swing axis
    on the ground) and the terrain below them, widened by the scene margins."""
    points = [np.zeros((1, 3))]
    for ts in _drawn_cylinders(series).values():
        points += [np.stack([ts[n] for n in names], axis=1) for names in (ANCHOR_A, ANCHOR_B)]
    soil = series.get(SOIL)
    if soil is not None and all(n in soil for n in TIP):
        points.append(np.stack([soil[n] for n in TIP], axis=1))
    points += [tr.translation[np.array([p == WORLD for p in tr.parents], dtype=bool)]
               for tr in tracks.values()]
    cloud = np.concatenate([p.reshape(-1, 3) for p in points])
    cloud = cloud[np.isfinite(cloud).all(axis=1)]
    lo, hi = cloud.min(axis=0), cloud.max(axis=0)
    terrain = series.get(TERRAIN)
    if terrain is not None and "x_m" in terrain and "z_m" in terrain and terrain.time.size:
        x, z = terrain["x_m"].reshape(-1), terrain["z_m"].reshape(-1)
        below = np.isfinite(x) & np.isfinite(z) & (x >= lo[0]) & (x <= hi[0])
        if below.any():
            lo[2], hi[2] = min(lo[2], z[below].min()), max(hi[2], z[below].max())
    return lo - np.asarray(SCENE_MARGIN_LO_M), hi + np.asarray(SCENE_MARGIN_HI_M)


def log_machine(rec: rr.RecordingStream, log: RunLog, rate_3d_hz: float,
                contents: RecordingContents) -> None:
    """URDF geometry, /tf poses and frame roots."""
    tracks = log.transforms()
    children = set(tracks)
    urdf = next((a for a in log.attachments.values() if a.name.endswith(".urdf")), None)
    roots = {p for tr in tracks.values() for p in tr.parents} - children
    if urdf is not None:
        root_link = _log_urdf(rec, urdf.data, children, contents)
        if root_link and root_link not in children:
            roots.add(root_link)
    for root in sorted(roots - {WORLD}):
        rec.log(f"{WORLD}/frames/{root}", rr.Transform3D(parent_frame=WORLD, child_frame=root),
                static=True)
    for child, tr in tracks.items():
        keep = decimation(tr.time_s, rate_3d_hz)
        entity = f"{WORLD}/frames/{child}"
        rec.send_columns(entity, indexes=sim_time(tr.time_s[keep]), columns=rr.Transform3D.columns(
            translation=tr.translation[keep], quaternion=tr.rotation_xyzw[keep],
            parent_frame=[tr.parents[i] for i in keep], child_frame=[child] * keep.size))
        contents.entities_3d.append(entity)


def _log_urdf(rec: rr.RecordingStream, urdf_xml: bytes, animated: set[str],
              contents: RecordingContents) -> str | None:
    """Visual geometry of the URDF, static transforms of joints that /tf does not drive.
    Returns the root link, or None if Rerun could not read the URDF."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "machine.urdf"
        path.write_bytes(urdf_xml)
        try:
            tree = rr.urdf.UrdfTree.from_file_path(path, entity_path_prefix="urdf")
            rec.send_chunks(tree.stream(include_joint_transforms=False))
        except Exception as exc:  # a URDF Rerun cannot load (e.g. missing meshes)
            contents.notes.append(f"URDF not shown: {type(exc).__name__}: {exc}")
            return None
        for joint in tree.joints():
            if joint.child_link not in animated:
                rec.log(f"{WORLD}/urdf_joints/{joint.name}", joint.compute_transform(0.0),
                        static=True)
        contents.entities_3d += [p for link in _links(tree)
                                 for p in tree.get_visual_geometry_paths(link)]
        return tree.root_link().name


def _links(tree: rr.urdf.UrdfTree) -> list[str]:
    return [tree.root_link().name] + [j.child_link for j in tree.joints()]


def _drawn_cylinders(series: dict[str, TimeSeries]) -> dict[str, TimeSeries]:
    return {t: series[t] for t in series if t.startswith(CYLINDER_PREFIX)
            and all(n in series[t] for n in ANCHOR_A + ANCHOR_B)}


def cylinder_pressure_max(series: dict[str, TimeSeries]) -> float:
    """Top of the colour ramp of the cylinders: the highest chamber pressure (Pa) of the
    cylinders drawn in 3D, 0 without any."""
    return max((float(np.nanmax(np.abs(ts[n]))) for ts in _drawn_cylinders(series).values()
                for n in ("p_a_pa", "p_b_pa") if n in ts and ts[n].size), default=0.0)


@dataclass(frozen=True)
class CylinderGeometry:
    """Sizes of a cylinder (m) for drawing it to scale: bore, rod diameter, stroke and
    pin-to-pin length fully retracted."""

    bore: float
    rod: float
    stroke: float
    min_length: float

    @property
    def barrel_length(self) -> float:
        """Barrel pin to gland: the retracted length less the rod eye."""
        return self.min_length - ROD_EYE_M

    @property
    def piston_offset(self) -> float:
        """Barrel pin to piston, fully retracted: at full stroke the piston meets the
        gland (:data:`GLAND_M` before the barrel's end)."""
        return max(self.barrel_length - self.stroke - GLAND_M, 0.0)


def cylinder_geometry(machine_toml: bytes, overrides: Mapping[str, Any] | None = None
                      ) -> dict[str, CylinderGeometry]:
    """``[cylinders.<name>]`` sizes (bore, rod, stroke, min_length with their units) of a
    machine file (``*.machine.toml``, attached to the log by the run), with the run's
    ``[machine.overrides]`` (as ``parameter_overrides.json`` keeps them) on top."""
    data = tomllib.loads(machine_toml.decode())
    names = list(data.get("cylinders", {}))
    changed = parse_overrides(overrides or {}, schema_for(names), file=PARAMETER_OVERRIDES,
                              field="machine")
    out = {}
    for name, table in data.get("cylinders", {}).items():
        si = {k: units.to_si(float(table[k]["value"]), table[k]["unit"])
              for k in ("bore", "rod", "stroke", "min_length")}
        si |= {k: changed[f"cylinders.{name}.{k}"][0] for k in si
               if f"cylinders.{name}.{k}" in changed}
        out[name] = CylinderGeometry(**si)
    return out


def log_cylinder_geometry(log: RunLog, contents: RecordingContents) -> dict[str, CylinderGeometry]:
    """Cylinder sizes from the log's machine file, {} (cylinders drawn as halves, with a
    note) when it is missing or unreadable."""
    machine = log.machine_attachment
    if machine is None:
        return {}
    try:
        return cylinder_geometry(machine.data, recorded_overrides(log.attachments, "machine"))
    except (ValueError, KeyError, TypeError, TwinInputError) as exc:
        # tomllib's errors are ValueErrors
        contents.notes.append(f"cylinders not to scale: {machine.name}: "
                              f"{type(exc).__name__}: {exc}")
        return {}


def cylinder_segments(a: np.ndarray, b: np.ndarray,
                      geometry: CylinderGeometry | None) -> np.ndarray:
    """Segments (n, k, 2, 3) between the pins ``a`` (barrel, n x 3) and ``b`` (rod, m).

    With the geometry, k = 3 to scale: cap chamber (pin to piston), annulus (piston to
    gland) and the rod out of the barrel (gland to rod pin); the piston stands at
    ``piston_offset + (length - min_length)`` from the barrel pin. Without it, k = 2:
    the two halves of the pin-to-pin line."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if geometry is None:
        mid = 0.5 * (a + b)
        return np.stack([np.stack([a, mid], 1), np.stack([mid, b], 1)], 1)
    length = np.linalg.norm(b - a, axis=1, keepdims=True)
    axis = (b - a) / np.maximum(length, 1e-9)
    stroke = np.clip(length - geometry.min_length, 0.0, geometry.stroke)
    gland = np.minimum(geometry.barrel_length, length)
    piston = np.minimum(geometry.piston_offset + stroke, gland)
    p, g = a + axis * piston, a + axis * gland
    return np.stack([np.stack([a, p], 1), np.stack([p, g], 1), np.stack([g, b], 1)], 1)


def log_cylinders(rec: rr.RecordingStream, series: dict[str, TimeSeries], rate_3d_hz: float,
                  contents: RecordingContents,
                  geometry: dict[str, CylinderGeometry] | None = None) -> float:
    """Cylinders as coloured strips (:func:`cylinder_segments`: chambers coloured by
    their pressure, rod steel grey; or barrel and rod halves coloured by cap and rod
    pressure); returns the pressure of the top of the ramp."""
    p_max = cylinder_pressure_max(series)
    for topic, ts in _drawn_cylinders(series).items():
        name = topic.removeprefix(CYLINDER_PREFIX)
        size = (geometry or {}).get(name)
        keep = decimation(ts.time, rate_3d_hz)
        a = np.stack([ts[n][keep] for n in ANCHOR_A], axis=1)
        b = np.stack([ts[n][keep] for n in ANCHOR_B], axis=1)
        segments = cylinder_segments(a, b, size)
        p_a = ts["p_a_pa"][keep] if "p_a_pa" in ts else np.zeros(keep.size)
        p_b = ts["p_b_pa"][keep] if "p_b_pa" in ts else np.zeros(keep.size)
        colors = pressure_rgb(np.stack([p_a, p_b], 1), p_max)
        if size is None:
            radii = [BARREL_RADIUS_M, ROD_RADIUS_M]
        else:
            colors = np.concatenate([colors, np.broadcast_to(ROD_RGB, (keep.size, 1, 3))], 1)
            radii = [BARREL_RADIUS_FACTOR * size.bore] * 2 + [0.5 * size.rod]
        k = segments.shape[1]
        entity = f"{WORLD}/cylinders/{name}"
        _in_world(rec, entity)
        rec.send_columns(entity, indexes=sim_time(ts.time[keep]), columns=rr.LineStrips3D.columns(
            strips=segments.reshape(-1, 2, 3), colors=colors.reshape(-1, 3),
            radii=np.tile(radii, keep.size)).partition([k] * keep.size))
        contents.entities_3d.append(entity)
    return p_max


def log_soil(rec: rr.RecordingStream, series: dict[str, TimeSeries], rate_3d_hz: float,
             contents: RecordingContents) -> float:
    """Tip force arrow and tip path; returns the force drawn 1 m long (N), 0 without
    a force."""
    ts = series.get(SOIL)
    if ts is None or not all(n in ts for n in TIP):
        return 0.0
    keep = decimation(ts.time, rate_3d_hz)
    tip = np.stack([ts[n][keep] for n in TIP], axis=1)
    t = ts.time[keep]
    _log_trail(rec, f"{WORLD}/soil/tip_path", t, tip, (250, 250, 250), contents)
    if not all(n in ts for n in TIP_FORCE):
        return 0.0
    force = np.stack([ts[n][keep] for n in TIP_FORCE], axis=1)
    f_ref = arrow_force(np.linalg.norm(force, axis=1))
    scale = ARROW_LENGTH_M / f_ref if f_ref > 0 else 0.0
    arrow = f"{WORLD}/soil/tip_force"
    _in_world(rec, arrow)
    rec.log(arrow, rr.Arrows3D.from_fields(colors=[255, 120, 0], radii=0.04), static=True)
    origins = tip + np.array([0.0, ARROW_Y_M, 0.0])
    rec.send_columns(arrow, indexes=sim_time(t), columns=rr.Arrows3D.columns(
        origins=origins, vectors=force * scale).partition([1] * keep.size))
    contents.entities_3d.append(arrow)
    return f_ref


#: colour of the planned tip's trail (the actual tip's is white)
TIP_PLAN_RGB = (80, 220, 120)


def planned_tip_world(tip: np.ndarray, swing: np.ndarray, plan_x: np.ndarray,
                      plan_z: np.ndarray) -> np.ndarray:
    """The planned tip (n x 3, world) in the working plane of the actual ``tip`` (n x 3):
    moved from the tip along the plane's forward horizontal (the swing angle ``swing``,
    rad) to the planned reach ``plan_x`` and vertically to ``plan_z`` (m). The tip's reach
    is measured from the swing axis, on the world's vertical through the origin; so the
    drawn distance is the logged ``tip_error_m``."""
    forward = np.stack([np.cos(swing), np.sin(swing), np.zeros_like(swing)], axis=1)
    reach = np.einsum("ij,ij->i", tip, forward)
    out = tip + (plan_x - reach)[:, None] * forward
    out[:, 2] = plan_z
    return out


def log_tip_plan(rec: rr.RecordingStream, series: dict[str, TimeSeries], rate_3d_hz: float,
                 contents: RecordingContents) -> None:
    """The planned tip of a tip-space plan (``/operator`` tip_plan_x_m, tip_plan_z_m) as a
    green trail beside the tip path, from the start up to the time cursor; nothing for a
    log without it (valve tables, other plans, logs from before it was logged)."""
    soil, op = series.get(SOIL), series.get(OPERATOR)
    if soil is None or op is None or op.time.size == 0 or not all(n in soil for n in TIP) \
            or not all(n in op for n in ("tip_plan_x_m", "tip_plan_z_m")):
        return
    keep = decimation(soil.time, rate_3d_hz)
    t = soil.time[keep]
    tip = np.stack([soil[n][keep] for n in TIP], axis=1)
    planned = planned_tip_world(tip, swing_at(series, t), np.interp(t, op.time, op["tip_plan_x_m"]),
                                np.interp(t, op.time, op["tip_plan_z_m"]))
    _log_trail(rec, f"{WORLD}/soil/tip_plan", t, planned, TIP_PLAN_RGB, contents)


def _log_trail(rec: rr.RecordingStream, path: str, t: np.ndarray, positions: np.ndarray,
               rgb: tuple[int, int, int], contents: RecordingContents) -> None:
    """Points (n x 3, world) that appear one per time in ``t`` (s) and stay: a trail."""
    _in_world(rec, path)
    rec.log(path, rr.Points3D.from_fields(radii=0.015, colors=[rgb]), static=True)
    rec.send_columns(path, indexes=sim_time(t),
                     columns=rr.Points3D.columns(positions=positions).partition([1] * t.size))
    contents.entities_3d.append(path)


def arrow_force(f_n: np.ndarray) -> float:
    """Force (N) drawn :data:`ARROW_LENGTH_M` long: a round force (1, 2 or 5 x 10^k) that
    draws the 95th percentile of the non-zero forces 1 to 2.5 times that long. The cutting
    forces of a run then read at a metre or two in a scene of ~10 m, and a one-sample
    spike (a tooth hitting the ground) does not shrink every other arrow."""
    f = np.asarray(f_n, dtype=float)
    f = f[np.isfinite(f) & (f > 0)]
    return nice_ceil(float(np.percentile(f, 95)) / ARROW_SPREAD) if f.size else 0.0


def nice_ceil(value: float) -> float:
    """Smallest 1, 2 or 5 x 10^k at least ``value`` (> 0)."""
    if value <= 0:
        raise ValueError(f"nice_ceil needs a positive value, got {value}")
    decade = 10.0 ** math.floor(math.log10(value))
    return next(m * decade for m in (1.0, 2.0, 5.0, 10.0) if m * decade >= value * (1 - 1e-12))


def log_terrain(rec: rr.RecordingStream, series: dict[str, TimeSeries],
                contents: RecordingContents) -> None:
    """The soil as a section in the plane ``y = SECTION_Y_M`` just behind the bucket:
    the terrain profile at every logged change, the initial profile in grey and the soil
    under the profile filled down to :data:`SECTION_DEPTH_M` below the lowest point."""
    ts = series.get(TERRAIN)
    if ts is None or "x_m" not in ts or "z_m" not in ts or ts.time.size == 0:
        return
    x, z = ts["x_m"], ts["z_m"]
    strips = np.stack([x, np.full_like(x, SECTION_Y_M), z], axis=2)  # (messages, points, 3)
    profiles = [s[np.isfinite(s).all(axis=1)] for s in strips]
    z_base = min(0.0, float(np.nanmin(z))) - SECTION_DEPTH_M
    # the profile runs forward from the swing axis in the working plane (twin.cosim
    # _soil_force): drawn turned with the swing at each profile's time, under the bucket
    turns = [swing_turn(a) for a in swing_at(series, ts.time)]
    profile = f"{WORLD}/terrain/profile"
    initial = f"{WORLD}/terrain/initial"
    section = f"{WORLD}/terrain/section"
    for entity in (profile, initial, section):
        _in_world(rec, entity)
    triangles = [section_triangles(p, z_base, SECTION_Y_M) @ r.T
                 for p, r in zip(profiles, turns, strict=True)]
    profiles = [p @ r.T for p, r in zip(profiles, turns, strict=True)]
    rec.log(initial, rr.LineStrips3D([profiles[0]], colors=[120, 120, 120], radii=0.01),
            static=True)
    rec.log(profile, rr.LineStrips3D.from_fields(colors=[200, 150, 90], radii=0.02), static=True)
    rec.send_columns(profile, indexes=sim_time(ts.time), columns=rr.LineStrips3D.columns(
        strips=profiles).partition([1] * len(profiles)))
    rec.log(section, rr.Mesh3D.from_fields(albedo_factor=[110, 78, 45],
                                           face_rendering="DoubleSided"), static=True)
    rec.send_columns(section, indexes=sim_time(ts.time), columns=rr.Mesh3D.columns(
        vertex_positions=np.concatenate(triangles)).partition([len(t) for t in triangles]))
    contents.entities_3d += [profile, initial, section]


def swing_at(series: dict[str, TimeSeries], times: np.ndarray) -> np.ndarray:
    """The swing angle (rad) at ``times`` (s) from ``/joints``; 0 without it."""
    joints = series.get(JOINTS)
    if joints is None or "q_swing_rad" not in joints or joints.time.size == 0:
        return np.zeros(len(times))
    return np.interp(times, joints.time, joints["q_swing_rad"])


def swing_turn(angle: float) -> np.ndarray:
    """Rotation (3 x 3) about the vertical swing axis by ``angle`` (rad)."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def section_triangles(profile: np.ndarray, z_base: float, y: float) -> np.ndarray:
    """Triangles (3 vertices each, shape (6 (n - 1), 3)) filling the vertical plane
    ``y`` (m) under a profile of n points (x, _, z) down to ``z_base`` (m)."""
    top = np.array(profile, dtype=float)
    top[:, 1] = y
    bottom = top.copy()
    bottom[:, 2] = z_base
    quads = np.stack([top[:-1], bottom[:-1], bottom[1:], top[:-1], bottom[1:], top[1:]], 1)
    return quads.reshape(-1, 3)


def _in_world(rec: rr.RecordingStream, entity: str) -> None:
    rec.log(entity, rr.CoordinateFrame(WORLD), static=True)
