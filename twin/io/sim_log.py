"""Recording a co-simulation into the run log (:mod:`twin.io.log`, topics of :mod:`twin.io.topics`).

:class:`RunRecorder` maps a :class:`twin.cosim.TwinState` onto the standard topics at the
log rate; link poses (``/tf``) at up to 100 Hz and the terrain profile at 10 Hz when it
changed (both enough for the 3D view, and far cheaper). Attachments make the file
self-contained: the scenario, the URDF, the machine data and every parameter set, with a
metadata record (twin version, git revision, parameter hash, solver settings) so that
``twin run`` on the extracted scenario reproduces the log.

It runs once per simulated millisecond, so it is written for cost: a sample is one writer
call (a topic group; three calls when the terrain is due), its row filled by one numpy
gather from the state vectors and one frame-placement pass for the cylinder pins, the
bucket tip and ``/tf``. The values are bit for bit those of gathering them one by one
(``tests/io/test_log_encoding.py`` against the former recorder).
"""

from __future__ import annotations

import hashlib
import shlex
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from twin.cosim import SwingPlan, plane_tip_error, tip_plan_of, trajectory_plan
from twin.hydraulics.circuit import SWING
from twin.io import topics as tp
from twin.io.log import RunLogWriter
from twin.mechanics.machine import plane_reach
from twin.resources import data_path
from twin.scenario import parameter_overrides_of

TF_RATE_HZ = 100.0
TERRAIN_RATE_HZ = 10.0
TERRAIN_POINTS = 200

#: circuit outputs of a cylinder topic after length and speed, in field order
_CYLINDER_OUTPUTS = ("force", "p_head", "p_rod", "q_head", "q_rod")
_VALVE_OUTPUTS = ("x_spool", "x_comp", "f_piston", "p_int", "p_bridge", "p_a", "p_b",
                  "q_port_a", "q_port_b")
#: circuit outputs of the swing drive topic (after "swing."), in field order
SWING_OUTPUTS = ("torque", "p_a", "p_b", "q_a", "q_b", "q_relief", "t_friction")
#: pump topic fields from circuit outputs, from circuit states, and the shaft speed input
_PUMP_OUTPUTS, _PUMP_OUTPUTS_AT = ("p_supply", "p_ls", "pump.q_out", "pump.torque"), [0, 1, 4, 8]
_PUMP_STATES, _PUMP_STATES_AT = ("pump.alpha", "pump.p_c", "pump.x_fc", "pump.x_pc"), [2, 3, 5, 6]
_PUMP_SHAFT_AT = 7


def _row_of(topics: dict[str, Any], names: list[str]) -> tuple[np.ndarray, dict[str, slice]]:
    """A row for the values of topics written one after the other, and each one's slice."""
    sizes = [len(topics[n].fields) for n in names]
    ends = np.cumsum(sizes).tolist()
    return np.empty(ends[-1]), {n: slice(e - k, e) for n, k, e in zip(names, sizes, ends,
                                                                       strict=True)}


def _operator(pilots: np.ndarray, engine_speed: float) -> list[float]:
    """Operator topic values: pilot pressure per section and port (A from a positive
    command, B from a negative one), then the engine speed command (rad/s)."""
    row = []
    for p in pilots.tolist():  # Python floats: max() is 4x cheaper than on numpy scalars
        row += [max(p, 0.0), max(-p, 0.0)]
    row.append(engine_speed)
    return row


def _planned_lengths(plan: Any) -> Callable[[float], list[float]]:
    """``t -> planned lengths (m), then the swing angle (rad)`` as a Python float list, the
    values of ``plan(t)[0]`` to the bit: the swing quintic's angle evaluated in floats
    (:meth:`QuinticTrajectory.position`), the lengths from the plan's own float lists where
    it has them (TipPlan: no arrays), else from its arrays."""
    if isinstance(plan, SwingPlan):
        lengths, swing = _planned_lengths(plan.cylinders), plan.swing.position
        return lambda t: lengths(t) + swing(t, 1)
    lists = getattr(plan, "lists", None)
    if lists is not None:
        return lambda t: lists(t)[0]
    return lambda t: np.asarray(plan(t)[0], float).tolist()


def _attachments(model: Any) -> dict[str, tuple[str, bytes]]:
    out: dict[str, tuple[str, bytes]] = {}
    if model.scenario_file:
        out["scenario.toml"] = ("application/toml", Path(model.scenario_file).read_bytes())
    m = model.machine
    out[Path(m.urdf_file).name] = ("application/xml", Path(m.urdf_file).read_bytes())
    out[Path(m.machine_file).name] = ("application/toml", Path(m.machine_file).read_bytes())
    for ps in _param_sets(model):
        if ps is not None and ps.file:
            out[Path(ps.file).name] = ("application/toml", Path(ps.file).read_bytes())
    out |= tp.override_attachment(parameter_overrides_of(model.scenario))
    for name in ("cylinders.toml", "oil.toml", "soils.toml", "soil_contact.toml"):
        p = data_path(name)
        if p.is_file() and name not in out:
            out[name] = ("application/toml", p.read_bytes())
    return out


def _param_sets(model: Any) -> list[Any]:
    c = model.circuit
    sets = [getattr(c.valve, "params", None)]
    supply = getattr(c.supply, "model", None)
    if supply is not None:
        sets.append(getattr(supply.params, "source", None))
    # the engine file: the diesel's dynamics, and the fuel of every run
    sets.append(model.fuel_engine.params)
    sets += [getattr(m, "params", None) for m in getattr(c, "motors", {}).values()]
    return sets


def parameter_hash(attachments: dict[str, tuple[str, bytes]]) -> str:
    h = hashlib.sha256()
    for name in sorted(attachments):
        h.update(name.encode())
        h.update(attachments[name][1])
    return h.hexdigest()[:16]


def override_record(overrides: Mapping[str, str]
                    ) -> tuple[dict[str, str], dict[str, tuple[str, bytes]]]:
    """The scenario overrides of a run (field path -> value as ``--set`` types it) as its log
    keeps them: the metadata ``overrides`` (``k=v, k=v``) and the attachment
    ``overrides.txt`` (a ``--set k=v`` a line), which with the attached ``scenario.toml``
    reproduce the run (``twin run scenario.toml --set ...``). Nothing without overrides."""
    if not overrides:
        return {}, {}
    pairs = [f"{k}={v}" for k, v in overrides.items()]
    text = "".join(f"--set {shlex.quote(pair)}\n" for pair in pairs)  # shell-pasteable
    return {"overrides": ", ".join(pairs)}, {"overrides.txt": ("text/plain", text.encode())}


class RunRecorder:
    """Writes the states of a run (call it at the log rate; see :func:`twin.cosim.simulate`).

    ``overrides``: the scenario fields the run overrode, recorded by :func:`override_record`
    (``twin run --set``, a sweep case, ``twin.api.run(overrides=...)`` alike)."""

    def __init__(self, path: str | Path, model: Any, *, extra_metadata: dict | None = None,
                 extra_attachments: dict[str, tuple[str, bytes]] | None = None,
                 overrides: Mapping[str, str] | None = None) -> None:
        self.model = model
        m, c = model.machine, model.circuit
        self.functions = model.functions
        self.sections = model.sections  # the functions, and the swing with its drive
        self.joints = m.joint_names
        groups = list(model.loss_groups)
        plan = trajectory_plan(model.operator)
        #: the plan at a sample's time (/operator after the commands); None: a valve table
        self._plan_at = None if plan is None else _planned_lengths(plan)
        self._tip_plan = tip_plan_of(model.operator)
        self._planned_tip = None if self._tip_plan is None else self._tip_plan.tip_xz
        self.topics = tp.excavator_topics(joints=self.joints, cylinders=self.functions,
                                          sections=self.sections, losses=groups,
                                          terrain_points=TERRAIN_POINTS,
                                          swing_drive=model.swing_drive,
                                          planned=self.functions if plan is not None else (),
                                          swing_planned=isinstance(plan, SwingPlan),
                                          tip_planned=self._tip_plan is not None)
        override_meta, override_files = override_record(overrides or {})
        attachments = _attachments(model) | (extra_attachments or {}) | override_files
        s = model.settings
        meta = {"param_hash": parameter_hash(attachments),
                "solver": f"staggered macro step {s.dt * 1e3:g} ms; hydraulics ROS2 "
                          f"(Rosenbrock, {s.hyd_substeps} substep(s)), compiled="
                          f"{c.compiled}; mechanics midpoint + loop projection",
                "log_rate_hz": f"{s.log_rate_hz:g}", "tf_rate_hz": f"{self._tf_rate():g}",
                "scenario": model.scenario.meta.name if model.scenario else ""}
        meta |= {k: str(v) for k, v in (extra_metadata or {}).items()} | override_meta
        self.writer = RunLogWriter(path, topics=self.topics, attachments=attachments,
                                   metadata=meta)
        fs = self.functions
        self._layout_rows(fs)
        self._sources = self._state_sources(fs)
        self._gather: tuple[np.ndarray, np.ndarray] | None = None  # made at the first sample
        self._every_tf = max(1, int(round(s.log_rate_hz / self._tf_rate())))
        self._every_terrain = max(1, int(round(s.log_rate_hz / TERRAIN_RATE_HZ)))
        self._n = 0
        self._removed = -1.0
        # One frame-placement pass per sample serves the anchors, the tip and /tf, read
        # through element proxies of data.oMf taken once (they follow the data: ~0.3 us a
        # read instead of ~0.8 us for data.oMf[i]).
        pm = m.model
        self._pdata = pm.createData()
        placements = self._pdata.oMf
        self._bodies = [(f.name, placements[i].translation, placements[i].rotation)
                        for i, f in enumerate(pm.frames)
                        if f.type == pin.FrameType.BODY and f.name != "universe"]
        # the i-th function's cylinder is the machine's i-th (as Machine.cylinder_anchors)
        cylinders = list(m.cylinder_params.values())
        if len(cylinders) < len(fs):
            raise ValueError(f"{len(fs)} functions but {len(cylinders)} cylinders to log")
        # translations of the barrel and rod pins (and of the bodies above): numpy views into
        # the data, taken once (tests/io/test_log_encoding.py checks they follow every
        # placement pass)
        self._anchor_views = [placements[pm.getFrameId(frame)].translation
                              for cp in cylinders[:len(fs)]
                              for frame in (cp.barrel_frame, cp.rod_frame)]
        self._tip = placements[pm.getFrameId(m.tip_frame)]
        # the swing axis and the working plane's forward horizontal, for the tip's reach
        swing = self._pdata.oMi[pm.getJointId(m.swing_joint)]
        self._swing_axis, self._forward = swing.translation, swing.rotation[:, 0]
        self._out_work = np.array([model.out_index[f"out.{f}.rod"] for f in fs], dtype=np.intp)
        self.e_cylinders = 0.0
        self._t_prev: float | None = None
        self._p_work_prev = 0.0
        # the swing drive's work on its joint, integrated as the cylinders' (-1: no drive)
        self._out_swing = model.out_index[f"out.{SWING}.shaft"] if model.swing_drive else -1
        self.e_swing = 0.0
        self._p_swing_prev = 0.0

    def _layout_rows(self, fs: tuple[str, ...]) -> None:
        """A sample is one row of values, written as one topic group: the state (joints,
        cylinders, pump, valve sections, soil) then the commands (operator, energy); when
        the terrain is due, as two groups with the terrain between them (the log's message
        order). Views of the row per topic; the writer copies the row: it is reused."""
        cylinders = [tp.CYLINDER_PREFIX + f for f in fs]
        valves = [tp.VALVE_PREFIX + f for f in self.sections]
        swing = [tp.SWING_DRIVE] if self.model.swing_drive else []
        state = [tp.JOINTS, *cylinders, tp.PUMP, *valves, *swing, tp.SOIL]
        commands = [tp.OPERATOR, tp.ENERGY]
        self._sample_group = self.writer.group(state + commands)
        self._state_group = self.writer.group(state)
        self._commands_group = self.writer.group(commands)
        self._row, at = _row_of(self.topics, state + commands)
        self._state_at = at
        row = self._row
        self._state_end = at[tp.SOIL].stop
        self._soil_view = row[at[tp.SOIL]]
        # the cylinders follow each other: one (n, fields) view; columns 7:13 the anchors
        self._cylinder_block = slice(at[cylinders[0]].start, at[cylinders[-1]].stop)
        self._valve_block = slice(at[valves[0]].start, at[valves[-1]].stop)
        self._cylinder_anchors = row[self._cylinder_block].reshape(len(fs), -1)[:, 7:13]
        operator = row[at[tp.OPERATOR]]
        commands = len(tp.operator_topic(self.sections).fields)  # then the plan
        self._operator_view, self._plan_view = operator[:commands], operator[commands:]
        self._energy_view = row[at[tp.ENERGY]]

    def _state_sources(self, fs: tuple[str, ...]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Where the state row's values come from: per source vector of a TwinState
        (``y`` circuit outputs, ``x`` circuit states, ``u`` circuit inputs, ``q``, ``v``
        joints), the row positions and the indices in that vector."""
        model, at = self.model, self._state_at
        o, xi = model.out_index, model.circuit.state_index
        position = np.arange(self._row.size)
        joints = position[at[tp.JOINTS]]
        cylinders = position[self._cylinder_block].reshape(len(fs), -1)
        valves = position[self._valve_block].reshape(len(self.sections), -1)
        pump = position[at[tp.PUMP]]
        y_to = [cylinders[:, 2:7].ravel(), pump[_PUMP_OUTPUTS_AT], valves.ravel()]
        y_from = [[o[f"{f}.{k}"] for f in fs for k in _CYLINDER_OUTPUTS],
                  [o[k] for k in _PUMP_OUTPUTS],
                  [o[f"{f}.{k}"] for f in self.sections for k in _VALVE_OUTPUTS]]
        if model.swing_drive:
            y_to.append(position[at[tp.SWING_DRIVE]])
            y_from.append([o[f"{SWING}.{k}"] for k in SWING_OUTPUTS])
        u_to = [cylinders[:, 0], cylinders[:, 1], pump[[_PUMP_SHAFT_AT]]]
        u_from = [model.u_len, model.u_speed_cyl, [model.u_shaft]]
        nq = joints.size // 2
        return {"y": (np.concatenate(y_to), np.concatenate(y_from)),
                "x": (pump[_PUMP_STATES_AT], np.array([xi(k) for k in _PUMP_STATES])),
                "u": (np.concatenate(u_to), np.concatenate(u_from)),
                "q": (joints[0::2], np.arange(nq)), "v": (joints[1::2], np.arange(nq))}

    def _make_gather(self, s: Any) -> tuple[np.ndarray, np.ndarray]:
        """Row positions and indices into ``concatenate(y, x, u, q, v)`` (sizes from the
        first sample): the whole state row but anchors and soil in one numpy take."""
        to, src, base = [], [], 0
        for name, vector in zip("yxuqv", (s.y, s.x, s.u, s.mech.q, s.mech.v), strict=True):
            positions, indices = self._sources[name]
            to.append(positions)
            src.append(np.asarray(indices, dtype=np.intp) + base)
            base += len(vector)
        return np.concatenate(to), np.concatenate(src)

    def _tf_rate(self) -> float:
        return min(TF_RATE_HZ, self.model.settings.log_rate_hz)

    # ------------------------------------------------------------------ writing
    def __call__(self, s: Any) -> None:
        w, t, model = self.writer, s.t, self.model
        q = s.mech.q
        pin.framesForwardKinematics(model.machine.model, self._pdata, q)
        if self._gather is None:
            self._gather = self._make_gather(s)
        to, src = self._gather
        row = self._row
        row[to] = np.concatenate((s.y, s.x, s.u, q, s.mech.v))[src]
        # the cylinder pins from this sample's frame placements: barrel xyz, rod xyz
        self._cylinder_anchors[:] = np.array(self._anchor_views).reshape(-1, 6)
        self._soil_view[:] = self._soil(s, self._tip.translation)
        self._operator_view[:] = _operator(s.u[model.u_pilot], model.engine_speed)
        if self._plan_at is not None:
            self._plan_view[:] = self._plan(s)
        self._energy(s)
        terrain = self._terrain(s)
        if terrain is None:
            w.write(self._sample_group, t, row)
        else:
            w.write(self._state_group, t, row[:self._state_end])
            w.write(tp.TERRAIN, t, terrain)
            w.write(self._commands_group, t, row[self._state_end:])
        if self._n % self._every_tf == 0:
            w.write_transforms(t, self._transforms())
        self._n += 1

    def _soil(self, s: Any, tip_view: np.ndarray) -> tuple[float, ...]:
        """Soil topic values: wedge depth and angles, force on the bucket, tip, fill, the
        mass dumped so far."""
        c = s.contact
        tip = tip_view.tolist()  # Python floats unpack faster than numpy scalars
        if c is None:
            return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, *tip, 0.0, 0.0, 0.0)
        tf = getattr(s, "tip_force", None)
        wedge = tf.wedge if tf is not None else None
        depth = tf.geometry.depth if tf is not None else 0.0
        rake = wedge.rake if wedge is not None else 0.0
        beta = wedge.beta if wedge is not None else 0.0
        # the wedge's force in the world: its horizontal part turns with the swing
        # (twin.cosim._soil_force), the payload's weight is not soil force
        world = getattr(s, "tip_force_world", None)
        # (+ 0.0: at swing 0 a negative f_x gives f_y = -0.0, logged as the 0.0 it is)
        fx, fy = (float(world[0]), float(world[1]) + 0.0) \
            if tf is not None and world is not None else (0.0, 0.0)
        fz = tf.fz if tf is not None else 0.0
        fill = c.fill
        cap = fill.bucket.heaped_capacity
        return (max(depth, 0.0), rake, beta, fx, fy, fz, *tip, fill.volume,
                fill.loose_volume / cap if cap else 0.0, fill.dumped_mass)

    def _plan(self, s: Any) -> list[float]:
        """The plan at the sample's time: planned lengths (and swing angle), then for a
        tip-space plan the planned tip (x, z in the working plane) and the tip's distance
        from it, as the run summary's tip error (:func:`twin.cosim.plane_tip_error`)."""
        row = self._plan_at(s.t)
        if self._planned_tip is None:
            return row
        planned = self._planned_tip(s.t)
        # the tip from this sample's frame placements, as Machine.tip_pose has it
        tip = self._tip.translation.tolist()
        reach = plane_reach(tip, self._swing_axis.tolist(), self._forward.tolist())
        return row + [*planned, plane_tip_error(reach, tip[2], planned)]

    def _terrain(self, s: Any) -> tuple[np.ndarray, np.ndarray] | None:
        """The terrain profile (stations, heights; m) when due: at 10 Hz, if it changed."""
        c = s.contact
        if c is None or self._n % self._every_terrain or c.terrain.removed_area == self._removed:
            return None
        self._removed = c.terrain.removed_area
        xs = np.linspace(c.terrain.x0, c.terrain.x[-1], TERRAIN_POINTS)
        return xs, c.terrain.heights_at(xs)

    def _energy(self, s: Any) -> None:
        """Energy topic values (J): shaft, cylinder work (trapezoidal integral of the rod
        power), the swing drive's work (the same, of its shaft power) with the drive, soil,
        fuel, then the losses summed per group."""
        e = s.energy
        p_work = 0  # summed left to right from 0, as sum() did (not math.fsum)
        for power in s.y[self._out_work].tolist():
            p_work += power
        if self._t_prev is not None:
            self.e_cylinders += 0.5 * (p_work + self._p_work_prev) * (s.t - self._t_prev)
        row = self._energy_view
        if self._out_swing < 0:
            row[:4] = e.shaft, self.e_cylinders, e.soil, e.fuel
        else:
            p_swing = float(s.y[self._out_swing])
            if self._t_prev is not None:
                self.e_swing += 0.5 * (p_swing + self._p_swing_prev) * (s.t - self._t_prev)
            self._p_swing_prev = p_swing
            row[:5] = e.shaft, self.e_cylinders, self.e_swing, e.soil, e.fuel
        self._t_prev, self._p_work_prev = s.t, p_work
        # per-group sums, added in loss order like np.add.at (to the bit), ~1 us cheaper
        row[-len(self.model.loss_groups):] = np.bincount(
            self.model._group_of, weights=e.losses, minlength=len(self.model.loss_groups))

    def _transforms(self) -> list[tuple[str, str, Any, Any]]:
        """World pose of every link body from this sample's frame placements."""
        out = []
        for name, translation, rotation in self._bodies:
            quat = pin.Quaternion(rotation)
            out.append(("world", name, translation.tolist(), [quat.x, quat.y, quat.z, quat.w]))
        return out

    def close(self, status: str = "complete") -> None:
        self.writer.close(status)

