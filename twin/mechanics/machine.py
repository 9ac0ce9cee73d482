"""The machine: a fixed description built once, and the mechanics of a changing state.

:class:`Machine` holds the Pinocchio model of the URDF (a tree), the bucket-linkage loop
closure and the hydraulic cylinders of the machine data file; it never changes after
:meth:`Machine.load`. The state that changes in a run is a :class:`MechState` (q, v, t).

Mechanics (thesis Part 1 ch. 1 and 4 assumptions: rigid links, frictionless pins,
massless cylinders that transmit axial force only):

    M(q) q'' + h(q, q') = tau + J_c^T lambda,   J_c q'' = -J_c' q' - Kd J_c q' - Kp e(q)

solved by Pinocchio's ``constraintDynamics`` (proximal solver, mu > 0 because the planar
loop's out-of-plane row is redundant), with tau from the cylinder forces
(``cylinder.py``), an external force at the bucket tip and a swing torque. Baumgarte gains
Kp, Kd hold the loop at the acceleration level.

Integrator (:meth:`Machine.step`, fixed step): the explicit midpoint rule (second order,
two dynamics evaluations) by default, or classical Runge-Kutta 4 (four), or semi-implicit
Euler (one: v+ = v + dt q'', q+ = q + dt v+). Each step ends with a projection of
(q+, v+) onto the constraint manifold: a minimum-norm Gauss-Newton step on the loop
joints, then the velocity made tangent (``loop.py``). Baumgarte alone leaves an O(dt)
drift (NOTES §1: 1e-4 m on a four-bar after 5 s; here 8e-6 m with the midpoint rule); the
projection keeps the closure error at round-off level (1e-12 m).

Why not semi-implicit Euler by default: with a configuration-dependent mass matrix its
velocity form is not symplectic, and its energy error is first order in dt. On the
passive fall of ``passive.py`` (frictionless, cylinders free, dt = 1 ms, 10 s) its energy
drifted by 2.9 % of the potential energy exchanged (11-16 % from a higher start), the
midpoint rule's by 0.02 %, RK4's by 4e-6 %. The midpoint rule meets the 0.5 % target at
the co-simulation step for half the cost of RK4; over 20 s of that chaotic fall (the arm
whirling at up to ~10 rad/s) its drift grew to 0.4 %, RK4's to 2e-5 %: choose RK4 for
long energy studies.

Units: SI (m, rad, N, N*m, kg, J). Cylinder force positive = extending. Joint angles: see
``urdf/README.md`` (planar joints turn about -y: boom up, arm out, bucket open positive).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from math import cos, sin, sqrt
from pathlib import Path
from types import MappingProxyType
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from twin.errors import TwinInputError
from twin.mechanics.cylinder import OneJointCylinder, two_point_kinematics
from twin.mechanics.loop import (
    LoopClosure,
    NotPlanar,
    PlanarLoop,
    closure_error_and_jacobian,
    min_norm_correction,
)
from twin.mechanics.machine_data import CylinderParams, MachineData, load_machine_data
from twin.mechanics.urdf import load_urdf
from twin.resources import bundled_path

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_CLOSED = 1e-10  # m: loop closure error accepted as closed by the solvers
METHODS = ("midpoint", "rk4", "semi_implicit")


def default_urdf() -> Path:
    return bundled_path("urdf", "es850zt.urdf")


def default_machine_toml() -> Path:
    return bundled_path("urdf", "es850zt.machine.toml")


@dataclass(frozen=True, slots=True)
class MechState:
    """Joint positions q (rad), velocities v (rad/s) in ``Machine.joint_names`` order, time t (s).

    Treat as immutable: :meth:`Machine.step` returns a new state.
    """

    q: np.ndarray
    v: np.ndarray
    t: float = 0.0


class CylinderKinematics(NamedTuple):
    lengths: np.ndarray  # m, pin to pin, in Machine.cylinder_names order
    speeds: np.ndarray  # m/s, positive extending


class TipPose(NamedTuple):
    position: np.ndarray  # m, world frame, middle of the cutting edge
    bucket_angle: float  # rad: pin->tip line from the forward horizontal, CCW seen from the right
    #: m: the tip's distance forward of the swing axis, in the working plane (its x there)
    reach: float = 0.0
    #: the working plane's forward horizontal (world unit vector; turns with the swing)
    forward: np.ndarray | None = None


def plane_reach(tip: Sequence[float], axis: Sequence[float], forward: Sequence[float]
                ) -> float:
    """The distance (m) of the world point ``tip`` forward of the swing axis (through the
    world point ``axis``) along the working plane's forward horizontal ``forward`` (a unit
    vector): its x in that plane (:attr:`TipPose.reach`). In Python floats: numpy's dot on
    3-vectors costs ~3 us, and this runs at every macro step in the soil."""
    (tx, ty, _), (ax, ay, _), (fx, fy, _) = tip, axis, forward
    return (tx - ax) * fx + (ty - ay) * fy


class Energy(NamedTuple):
    kinetic: float  # J
    potential: float  # J, gravity, zero at z = 0

    @property
    def total(self) -> float:
        return self.kinetic + self.potential


@dataclass(frozen=True)
class IntegratorSettings:
    """Numerical settings of the constrained dynamics (not part of the machine).

    kp (1/s^2), kd (1/s): Baumgarte gains of the loop closure (NOTES §1 values). With the
    projection they only act inside a step; stiffer gains did harm: Kp = 1e4, Kd = 200
    raised the 20 s free-fall energy drift from 0.4 % to 14 % and, without projection,
    still left 1.2e-4 m of loop error. mu: proximal regularisation of the constraint
    solve, needed because the planar loop's out-of-plane row is redundant (NOTES §1: mu = 0
    gives NaN); the solution does not depend on it (closure acceleration 1e-14 m/s^2).
    ``project=False`` leaves the loop to Baumgarte alone (midpoint: 8e-6 m in 10 s).
    """

    kp: float = 100.0
    kd: float = 20.0
    mu: float = 1e-6
    accuracy: float = 1e-10
    max_iter: int = 20
    project: bool = True
    method: str = "midpoint"  # "midpoint" | "rk4" | "semi_implicit"

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise TwinInputError(f"unknown integration method {self.method!r}",
                                 field="method", expected=" or ".join(METHODS))


class Machine:
    """Fixed description of the machine and the functions of its state (module docstring).

    Build with :meth:`Machine.load`. Pinocchio ``Data`` work areas are reused between
    calls, so one Machine must not be used from two threads at once (processes are fine).
    """

    __slots__ = ("_model", "_masses", "_data", "_urdf", "_settings", "_names", "_loop",
                 "_planar", "_cms", "_cds", "_prox", "_dyn", "_kin", "_cyl", "_fast",
                 "_cyl_fids", "_tip_fid", "_tip_joint", "_swing_iq", "_swing_joint",
                 "_passive_q", "_q_ref", "_limits", "_tip_views", "_frozen")

    # ---- building -------------------------------------------------------------------------
    @classmethod
    def load(cls, urdf_path: str | Path | None = None, machine_toml: str | Path | None = None,
             settings: IntegratorSettings | None = None, *,
             values: Mapping[str, tuple[Any, str]] | None = None,
             values_at: tuple[str, str] | None = None) -> Machine:
        """The machine of a URDF and its machine data file (default: the bundled ES 850 ZT);
        ``values``/``values_at`` replace values of the data file (:func:`load_machine_data`)."""
        urdf = Path(urdf_path) if urdf_path is not None else default_urdf()
        toml = Path(machine_toml) if machine_toml is not None else default_machine_toml()
        model, masses = load_urdf(urdf)
        return cls(model, masses, load_machine_data(toml, values, values_at), str(urdf),
                   settings or IntegratorSettings())

    def __init__(self, model: pin.Model, masses: Mapping[str, float], data: MachineData,
                 urdf_file: str, settings: IntegratorSettings) -> None:
        self._model, self._data, self._urdf, self._settings = model, data, urdf_file, settings
        self._masses = MappingProxyType(dict(masses))
        order = sorted(range(1, model.njoints), key=lambda j: model.idx_qs[j])
        self._names = tuple(model.names[j] for j in order)
        self._check_names()
        self._kin = model.createData()
        self._loop = LoopClosure.from_frames(model, *data.loop_frames)
        self._planar = self._planar_loop()
        self._cyl = tuple(data.cylinders)
        self._cyl_fids = tuple((model.getFrameId(c.barrel_frame), model.getFrameId(c.rod_frame))
                               for c in self._cyl)
        fast = self._one_joint_cylinders()
        self._fast = None if fast is None else tuple((c.iq, c.c0, c.c1, c.c2) for c in fast)
        self._tip_fid = model.getFrameId(data.tip_frame)
        self._tip_joint = model.frames[self._tip_fid].parentJoint
        self._swing_joint = model.getJointId(data.swing_joint)
        self._swing_iq = int(model.idx_qs[self._swing_joint])
        self._passive_q = tuple(int(model.idx_qs[model.getJointId(n)])
                                for n in data.passive_joints)
        self._limits = MappingProxyType({
            n: (float(model.lowerPositionLimit[i]), float(model.upperPositionLimit[i]))
            for i, n in enumerate(self._names)})
        cm = self._loop.constraint_model(model, settings.kp, settings.kd)
        self._cms = pin.StdVec_RigidConstraintModel([cm])
        self._cds = pin.StdVec_RigidConstraintData([cm.createData()])
        self._dyn = model.createData()
        pin.initConstraintDynamics(model, self._dyn, self._cms, self._cds)
        self._prox = pin.ProximalSettings(settings.accuracy, settings.mu, settings.max_iter)
        self._q_ref = self._closed_reference()
        # numpy views into the kinematics work area (they follow every placement pass):
        # tip_pose reads the tip, its joint's origin and the swing axes without a Python
        # proxy per read (~1 us each; tip_pose runs at every macro step in the soil)
        self._tip_views = (self._kin.oMf[self._tip_fid].translation,
                           self._kin.oMi[self._tip_joint].translation,
                           self._kin.oMi[self._swing_joint].rotation[:, 0],
                           self._kin.oMi[self._swing_joint].translation)
        self._frozen = True

    def __setattr__(self, name: str, value) -> None:
        if getattr(self, "_frozen", False):
            raise AttributeError("a Machine is immutable after it is built")
        object.__setattr__(self, name, value)

    def _bad_name(self, field: str, kind: str, name: str, known: Sequence[str]) -> TwinInputError:
        return TwinInputError(f"{kind} {name!r} is not in {self._urdf}", file=self._data.file,
                              field=field, expected=f"one of {', '.join(list(known)[:8])}, ...")

    def _check_names(self) -> None:
        m, d = self._model, self._data
        frames = [f.name for f in m.frames]
        checks = [("loop.frame_a", d.loop_frames[0]), ("loop.frame_b", d.loop_frames[1]),
                  ("frames.tip", d.tip_frame)]
        for c in d.cylinders:
            checks += [(f"cylinders.{c.name}.barrel_frame", c.barrel_frame),
                       (f"cylinders.{c.name}.rod_frame", c.rod_frame)]
        for field, name in checks:
            if not m.existFrame(name):
                raise self._bad_name(field, "frame", name, frames)
        for field, name in [("frames.swing_joint", d.swing_joint)] + [
                ("loop.passive_joints", n) for n in d.passive_joints]:
            if name not in self._names:
                raise self._bad_name(field, "joint", name, self._names)
        for c in d.cylinders:
            if m.frames[m.getFrameId(c.barrel_frame)].parentJoint == \
                    m.frames[m.getFrameId(c.rod_frame)].parentJoint:
                raise TwinInputError("barrel and rod pins are on the same body: the length "
                                     "could never change", file=d.file,
                                     field=f"cylinders.{c.name}")

    def _planar_loop(self) -> PlanarLoop | None:
        try:
            planar = PlanarLoop(self._model, self._loop)
        except NotPlanar:
            return None
        if abs(planar.out_of_plane_gap) > _CLOSED:
            raise TwinInputError(
                f"the linkage loop cannot close: {self._loop.frame_a} and {self._loop.frame_b} "
                f"are {abs(planar.out_of_plane_gap) * 1e3:.1f} mm apart across the plane of "
                "the loop", file=self._urdf)
        return planar

    def _one_joint_cylinders(self) -> tuple[OneJointCylinder, ...] | None:
        """Law-of-cosines form of every cylinder, or None if one spans several joints."""
        m, out = self._model, []
        data = m.createData()
        q0 = pin.neutral(m)
        for fb, fr in self._cyl_fids:
            jb, jr = m.frames[fb].parentJoint, m.frames[fr].parentJoint
            if m.parents[jr] == jb:
                child, parent_frame, child_frame = jr, fb, fr
            elif m.parents[jb] == jr:
                child, parent_frame, child_frame = jb, fr, fb
            else:
                return None
            col = pin.computeJointJacobian(m, data, q0, child)[:, m.idx_vs[child]]
            if m.nvs[child] != 1 or np.linalg.norm(col[:3]) > 1e-12:
                return None
            p_parent = m.jointPlacements[child].actInv(m.frames[parent_frame].placement.translation)
            out.append(OneJointCylinder.from_points(int(m.idx_qs[child]), p_parent,
                                                    m.frames[child_frame].placement.translation,
                                                    col[3:]))
        return tuple(out)

    def _closed_reference(self) -> np.ndarray:
        """q = 0 with the passive joints solved; the loop must also close at the limits of
        the other loop joints (the bucket's range), else the geometry is rejected."""
        q = pin.neutral(self._model)
        q, err = self._close_loop(q, self._passive_q)
        loop = self._loop
        if err > _CLOSED:
            raise TwinInputError(f"the linkage loop cannot close: {loop.frame_a} stays "
                                 f"{err * 1e3:.1f} mm from {loop.frame_b} at the reference pose "
                                 "(all joints 0)", file=self._urdf)
        for iq in loop.loop_joints_q:
            if iq in self._passive_q:
                continue
            for bound in (self._model.lowerPositionLimit[iq], self._model.upperPositionLimit[iq]):
                trial = q.copy()
                trial[iq] = bound
                _, err = self._close_loop(trial, self._passive_q, steps=12)
                if err > 1e-8:
                    raise TwinInputError(
                        f"the linkage loop cannot close at {self._names[iq]} = "
                        f"{math.degrees(bound):.1f} deg (its URDF limit): {loop.frame_a} stays "
                        f"{err * 1e3:.1f} mm from {loop.frame_b}", file=self._urdf)
        return q

    def _close_loop(self, q: np.ndarray, free: Sequence[int], steps: int = 1,
                    max_iter: int = 50) -> tuple[np.ndarray, float]:
        """Gauss-Newton on the ``free`` coordinates until the loop closes.

        With steps > 1 the other coordinates move from their current values (already
        closed) to the requested ones in that many increments (continuation), so that
        the solution stays on the same assembly branch.
        """
        free = list(free)
        target = np.array(q, dtype=float)
        start = target.copy() if steps == 1 else self._closed_start()
        x = start.copy()
        err = math.inf
        for s in range(1, steps + 1):
            x_fixed = start + (target - start) * (s / steps)
            x_fixed[free] = x[free]
            x = x_fixed
            for _ in range(max_iter):
                e, jac = closure_error_and_jacobian(self._model, self._kin, self._loop, x)
                err = float(np.linalg.norm(e))
                if err < 1e-13:
                    break
                dx = min_norm_correction(jac[:, free], e)
                x[free] += np.clip(dx, -0.3, 0.3)
        return x, err

    def _closed_start(self) -> np.ndarray:
        """Start of a continuation: the closed design pose."""
        try:
            return self._q_ref.copy()
        except AttributeError:  # while building, before _q_ref exists
            closed, _ = self._close_loop(pin.neutral(self._model), self._passive_q)
            return closed

    # ---- fixed description --------------------------------------------------------------
    @property
    def model(self) -> pin.Model:
        """The Pinocchio model (a tree). Read it, do not modify it."""
        return self._model

    @property
    def urdf_file(self) -> str:
        return self._urdf

    @property
    def machine_file(self) -> str:
        return self._data.file

    @property
    def overridden(self) -> Mapping[str, tuple[str, str]]:
        """Machine data keys an override set, each with the (file, field) it came from."""
        return MappingProxyType(dict(self._data.overridden))

    @property
    def data_digest(self) -> str:
        """Digest of the machine data file (identifies it in logs)."""
        return self._data.digest

    @property
    def settings(self) -> IntegratorSettings:
        return self._settings

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint of each coordinate of q and v."""
        return self._names

    @property
    def passive_joints(self) -> tuple[str, ...]:
        return tuple(self._names[i] for i in self._passive_q)

    @property
    def cylinder_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self._cyl)

    @property
    def cylinder_params(self) -> Mapping[str, CylinderParams]:
        return MappingProxyType({c.name: c for c in self._cyl})

    @property
    def joint_limits(self) -> Mapping[str, tuple[float, float]]:
        """URDF limits (rad) by joint name. Not enforced by the dynamics: the cylinders'
        end stops are (hydraulics); they match the cylinder strokes."""
        return self._limits

    @property
    def link_masses(self) -> Mapping[str, float]:
        """Mass of every URDF link (kg), the fixed undercarriage included."""
        return self._masses

    @property
    def total_mass(self) -> float:
        return float(sum(self._masses.values()))

    @property
    def loop_frames(self) -> tuple[str, str]:
        return self._data.loop_frames

    @property
    def tip_frame(self) -> str:
        return self._data.tip_frame

    @property
    def swing_joint(self) -> str:
        return self._data.swing_joint

    def q_index(self, joint: str) -> int:
        return self._names.index(joint)

    @property
    def reference_q(self) -> np.ndarray:
        """The design pose (all independent joints 0), loop closed."""
        return self._q_ref.copy()

    # ---- kinematics ------------------------------------------------------------------------
    def cylinder_kinematics(self, q: ArrayLike, v: ArrayLike) -> CylinderKinematics:
        """Cylinder lengths (m) and extension speeds (m/s) at (q, v)."""
        if self._fast is None:
            lengths, _, g = self._cylinder_geometry(np.asarray(q, float))
            return CylinderKinematics(lengths, g @ np.asarray(v, float))
        # Python floats in one conversion each (q and v are read once per cylinder; a numpy
        # scalar read costs ~0.15 us, the conversion of the whole vector about as much)
        ql = q.tolist() if isinstance(q, np.ndarray) else [float(x) for x in q]
        vl = v.tolist() if isinstance(v, np.ndarray) else [float(x) for x in v]
        lengths, speeds = [], []
        for iq, c0, c1, c2 in self._fast:
            x = float(ql[iq])
            cq, sq = cos(x), sin(x)
            length = sqrt(c0 - 2.0 * (c1 * cq + c2 * sq))
            lengths.append(length)
            speeds.append((c1 * sq - c2 * cq) / length * float(vl[iq]))
        return CylinderKinematics(np.array(lengths), np.array(speeds))

    def cylinder_lengths(self, q: ArrayLike) -> np.ndarray:
        return self.cylinder_kinematics(q, np.zeros(self._model.nv)).lengths

    def cylinder_jacobian(self, q: ArrayLike) -> np.ndarray:
        """dL/dq (n_cylinders, nv) from frame Jacobians: u^T (J_rod - J_barrel)."""
        return self._cylinder_geometry(np.asarray(q, float))[2]

    def _cylinder_geometry(self, q: np.ndarray):
        m, d = self._model, self._kin
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        pb = np.array([d.oMf[fb].translation for fb, _ in self._cyl_fids])
        pr = np.array([d.oMf[fr].translation for _, fr in self._cyl_fids])
        jb = np.array([pin.getFrameJacobian(m, d, fb, _LWA)[:3] for fb, _ in self._cyl_fids])
        jr = np.array([pin.getFrameJacobian(m, d, fr, _LWA)[:3] for _, fr in self._cyl_fids])
        return two_point_kinematics(pb, pr, jb, jr)

    def cylinder_anchors(self, q: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """World positions (n, 3) of the barrel pins and of the rod pins."""
        m, d = self._model, self._kin
        pin.framesForwardKinematics(m, d, np.asarray(q, float))
        return (np.array([d.oMf[fb].translation for fb, _ in self._cyl_fids]),
                np.array([d.oMf[fr].translation for _, fr in self._cyl_fids]))

    def frame_position(self, q: ArrayLike, frame: str) -> np.ndarray:
        """World position (m) of a URDF frame (link) at q."""
        if not self._model.existFrame(frame):
            raise KeyError(frame)
        pin.forwardKinematics(self._model, self._kin, np.asarray(q, float))
        return pin.updateFramePlacement(self._model, self._kin,
                                        self._model.getFrameId(frame)).translation.copy()

    def joint_position(self, q: ArrayLike, joint: str) -> np.ndarray:
        """World position (m) of a joint's origin (its pin) at q."""
        pin.forwardKinematics(self._model, self._kin, np.asarray(q, float))
        return self._kin.oMi[self._model.getJointId(joint)].translation.copy()

    def tip_pose(self, q: ArrayLike) -> TipPose:
        """Bucket-tip position (world, m) and bucket angle (rad): the pin->tip line measured
        from the forward horizontal of the working plane, counter-clockwise seen from the
        machine's right (0 = tip pointing forward, -pi/2 = tip straight down)."""
        m, d = self._model, self._kin
        pin.forwardKinematics(m, d, np.asarray(q, float))
        pin.updateFramePlacement(m, d, self._tip_fid)
        tip_view, joint_view, forward, axis_view = self._tip_views
        tip = tip_view.copy()
        along = tip - joint_view
        return TipPose(tip, math.atan2(float(along[2]), float(along @ forward)),
                       plane_reach(tip.tolist(), axis_view.tolist(), forward.tolist()),
                       forward.copy())

    def loop_residual(self, q: ArrayLike) -> float:
        """Distance (m) between the two loop-closure frames, from frame kinematics."""
        e, _ = closure_error_and_jacobian(self._model, self._kin, self._loop,
                                          np.asarray(q, float), jacobian=False)
        return float(np.linalg.norm(e))

    def close_loop(self, q: ArrayLike) -> np.ndarray:
        """q with the passive joints solved so that the loop closes, every other joint as
        given (continuation from the design pose keeps the linkage's assembly branch)."""
        q1, err = self._close_loop(np.array(q, dtype=float), self._passive_q, steps=12)
        if err > 1e-9:
            raise TwinInputError(f"the linkage loop cannot close at this pose (error "
                                 f"{err * 1e3:.2f} mm)", field="q")
        return q1

    def project(self, q: ArrayLike, v: ArrayLike | None = None, t: float = 0.0) -> MechState:
        """A consistent state: the loop closed and v tangent to the constraint.

        The independent joints (swing, boom, arm, bucket) keep their given angles and rates;
        the passive joints are solved (positions by continuation from the design pose, on
        its assembly branch; rates from J_passive v_passive = -J_other v_other). Where the
        bucket angle cannot be kept (outside what the linkage allows, or at a dead point),
        every loop joint moves by the least amount (minimum-norm Gauss-Newton) instead.
        """
        q0 = np.array(q, dtype=float)
        q1, err = self._close_loop(q0, self._passive_q, steps=12)
        keep = err <= 1e-9
        if not keep:
            q1, err = self._close_loop(q0, self._loop.loop_joints_q)
        if err > 1e-8:
            raise TwinInputError(f"the linkage loop cannot close from this pose (error "
                                 f"{err * 1e3:.2f} mm)", field="q")
        v1 = np.zeros(self._model.nv) if v is None else np.array(v, dtype=float)
        _, jac = closure_error_and_jacobian(self._model, self._kin, self._loop, q1)
        passive = list(self._passive_q)
        if keep and np.linalg.matrix_rank(jac[:, passive], tol=1e-6) == len(passive):
            v1[passive] = 0.0
            v1[passive] = min_norm_correction(jac[:, passive], jac @ v1)
        else:
            cols = list(self._loop.loop_joints_q)
            v1[cols] += min_norm_correction(jac[:, cols], jac @ v1)
        return MechState(q1, v1, t)

    def joint_angles_from_cylinders(self, lengths: ArrayLike, swing: float = 0.0,
                                    start: ArrayLike | None = None) -> np.ndarray:
        """Joint angles q (rad, loop closed) giving these cylinder lengths (m).

        Gauss-Newton on every joint but the swing, for the lengths and the closure
        together, continued from the design pose (or from ``start``, a pose on the same
        assembly branch, e.g. the previous sample of a path: a few iterations instead of
        a continuation) in steps of at most 2 cm of cylinder length so that the linkage
        stays on its assembly branch.
        """
        target = self._check_lengths(lengths)
        free = [i for i in range(self._model.nv) if i != self._swing_iq]
        q = self._q_ref.copy() if start is None else np.array(start, dtype=float)
        q[self._swing_iq] = swing
        l0 = self.cylinder_lengths(q)
        steps = max(1, math.ceil(float(np.max(np.abs(target - l0))) / 0.02))
        res = math.inf
        for s in range(1, steps + 1):
            goal = l0 + (target - l0) * (s / steps)
            for _ in range(30):
                lengths_now, _, g = self._cylinder_geometry(q)
                e, jc = closure_error_and_jacobian(self._model, self._kin, self._loop, q)
                r = np.concatenate([lengths_now - goal, e])
                res = float(np.linalg.norm(r))
                if res < 1e-13:
                    break
                dx = min_norm_correction(np.vstack([g, jc])[:, free], r)
                q[free] += np.clip(dx, -0.3, 0.3)
        if res > 1e-9:
            raise TwinInputError("the linkage cannot take these cylinder lengths "
                                 f"(residual {res * 1e3:.3f} mm)", field="cylinder lengths")
        return q

    def _check_lengths(self, lengths: ArrayLike) -> np.ndarray:
        arr = np.asarray(lengths, dtype=float)
        if arr.shape != (len(self._cyl),) or not np.all(np.isfinite(arr)):
            raise TwinInputError(f"{arr.shape} values", field="cylinder lengths",
                                 expected=f"{len(self._cyl)} finite lengths in m "
                                          f"({', '.join(self.cylinder_names)})")
        for c, length in zip(self._cyl, arr, strict=True):
            if not c.min_length - 1e-6 <= length <= c.max_length + 1e-6:
                raise TwinInputError(
                    f"{length * 1e3:.1f} mm is outside the stroke", field=f"{c.name} length",
                    expected=f"{c.min_length * 1e3:.0f} to {c.max_length * 1e3:.0f} mm")
        return arr

    def state_from_cylinders(self, lengths: ArrayLike, swing: float = 0.0) -> MechState:
        """A consistent state at rest for these cylinder lengths (m) and swing angle (rad)."""
        return MechState(self.joint_angles_from_cylinders(lengths, swing),
                         np.zeros(self._model.nv))

    def tip_inverse_kinematics(self, x: float, z: float, bucket_angle: float,
                               swing: float = 0.0) -> np.ndarray:
        """Joint angles q (rad, loop closed) putting the tip at (x, z) in the working plane
        (x forward from the swing axis, z up from the ground, m) with the given bucket
        angle (rad, as :meth:`tip_pose`). Within the joint limits, or TwinInputError."""
        from scipy.optimize import least_squares

        m = self._model
        chain = [int(m.idx_qs[j]) for j in m.supports[self._tip_joint]
                 if j != 0 and int(m.idx_qs[j]) != self._swing_iq]
        q = self._q_ref.copy()
        q[self._swing_iq] = 0.0
        goal = np.array([x, z, bucket_angle])

        def residual(xs: np.ndarray) -> np.ndarray:
            q[chain] = xs
            tip = self.tip_pose(q)
            da = (tip.bucket_angle - bucket_angle + math.pi) % (2 * math.pi) - math.pi
            return np.array([tip.position[0] - goal[0], tip.position[2] - goal[1], da])

        lo = m.lowerPositionLimit[chain]
        hi = m.upperPositionLimit[chain]
        sol = least_squares(residual, np.clip(q[chain], lo, hi), bounds=(lo, hi),
                            xtol=1e-14, ftol=1e-14, gtol=1e-14)
        if np.max(np.abs(sol.fun)) > 1e-7:
            raise TwinInputError(f"tip pose x = {x:.3f} m, z = {z:.3f} m, bucket "
                                 f"{math.degrees(bucket_angle):.1f} deg is out of reach within "
                                 "the joint limits", field="tip pose")
        q[chain] = sol.x
        q, err = self._close_loop(q, self._passive_q, steps=12)
        if err > 1e-9:
            raise TwinInputError("the linkage cannot take this bucket angle", field="tip pose")
        q[self._swing_iq] = swing
        return q

    # ---- dynamics ---------------------------------------------------------------------------
    def generalized_forces(self, q: ArrayLike, cylinder_forces: ArrayLike,
                           tip_force_world: ArrayLike | None = None,
                           swing_torque: float = 0.0) -> np.ndarray:
        """tau (nv) of the cylinder forces (N, positive extending), a force at the bucket tip
        (world frame, N) and the swing torque (N*m)."""
        q = np.asarray(q, float)
        forces = [float(f) for f in cylinder_forces]
        if len(forces) != len(self._cyl):
            raise ValueError(f"{len(forces)} cylinder forces for {len(self._cyl)} cylinders")
        tip = None if tip_force_world is None else np.asarray(tip_force_world, float)
        return self._tau(q, forces, tip, float(swing_torque))

    def _tau(self, q: np.ndarray, forces: list[float], tip: np.ndarray | None,
             swing_torque: float) -> np.ndarray:
        if self._fast is None:
            tau = self.cylinder_jacobian(q).T @ np.array(forces)
        else:
            ql = q.tolist()
            t = [0.0] * len(ql)
            for (iq, c0, c1, c2), f in zip(self._fast, forces, strict=True):
                x = ql[iq]
                cq = cos(x)
                sq = sin(x)
                t[iq] += f * (c1 * sq - c2 * cq) / sqrt(c0 - 2.0 * (c1 * cq + c2 * sq))
            if swing_torque:
                t[self._swing_iq] += swing_torque
                swing_torque = 0.0
            tau = np.array(t)
        if tip is not None:
            jac = pin.computeFrameJacobian(self._model, self._kin, q, self._tip_fid, _LWA)
            tau += jac[:3].T @ tip
        if swing_torque:
            tau[self._swing_iq] += swing_torque
        return tau

    def forward_dynamics(self, q: ArrayLike, v: ArrayLike, cylinder_forces: ArrayLike,
                         tip_force: ArrayLike | None = None, swing_torque: float = 0.0
                         ) -> np.ndarray:
        """Constrained joint accelerations q'' (rad/s^2)."""
        q = np.asarray(q, float)
        tau = self.generalized_forces(q, cylinder_forces, tip_force, swing_torque)
        return pin.constraintDynamics(self._model, self._dyn, q, np.asarray(v, float), tau,
                                      self._cms, self._cds, self._prox).copy()

    def step(self, state: MechState, cylinder_forces_N: ArrayLike, dt: float,
             tip_force_world_N: ArrayLike | None = None, swing_torque: float = 0.0
             ) -> MechState:
        """Advance the mechanics alone by dt (s), forces held constant over the step, then
        project onto the loop closure (module docstring)."""
        q, v = state.q, state.v
        forces = (cylinder_forces_N.tolist() if isinstance(cylinder_forces_N, np.ndarray)
                  else [float(f) for f in cylinder_forces_N])
        tip = None if tip_force_world_N is None else np.asarray(tip_force_world_N, float)
        swing_torque = float(swing_torque)
        model, data, cms, cds, prox = self._model, self._dyn, self._cms, self._cds, self._prox
        dyn, tau = pin.constraintDynamics, self._tau
        # dyn() returns Pinocchio's ddq buffer, overwritten by the next call: use it at once
        method = self._settings.method
        if method == "rk4":
            h2 = 0.5 * dt
            a = dyn(model, data, q, v, tau(q, forces, tip, swing_torque), cms, cds, prox)
            v2 = v + h2 * a
            acc_sum = a.copy()
            q2 = q + h2 * v
            a = dyn(model, data, q2, v2, tau(q2, forces, tip, swing_torque), cms, cds, prox)
            v3 = v + h2 * a
            acc_sum += 2.0 * a
            q3 = q + h2 * v2
            a = dyn(model, data, q3, v3, tau(q3, forces, tip, swing_torque), cms, cds, prox)
            v4 = v + dt * a
            acc_sum += 2.0 * a
            q4 = q + dt * v3
            a = dyn(model, data, q4, v4, tau(q4, forces, tip, swing_torque), cms, cds, prox)
            acc_sum += a
            q1 = q + (dt / 6.0) * (v + 2.0 * (v2 + v3) + v4)
            v1 = v + (dt / 6.0) * acc_sum
        elif method == "midpoint":
            a = dyn(model, data, q, v, tau(q, forces, tip, swing_torque), cms, cds, prox)
            vm = v + (0.5 * dt) * a
            qm = q + (0.5 * dt) * v
            a = dyn(model, data, qm, vm, tau(qm, forces, tip, swing_torque), cms, cds, prox)
            v1 = v + dt * a
            q1 = q + dt * vm
        else:  # semi-implicit Euler
            a = dyn(model, data, q, v, tau(q, forces, tip, swing_torque), cms, cds, prox)
            v1 = v + dt * a
            q1 = q + dt * v1
        if self._settings.project:
            if self._planar is not None:
                ql, vl = q1.tolist(), v1.tolist()
                self._planar.project(ql, vl)
                q1, v1 = np.array(ql), np.array(vl)
            else:
                q1, v1 = self._project_general(q1, v1)
        return MechState(q1, v1, state.t + dt)

    def _project_general(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        cols = list(self._loop.loop_joints_q)
        e, jac = closure_error_and_jacobian(self._model, self._kin, self._loop, q)
        q[cols] += min_norm_correction(jac[:, cols], e)
        _, jac = closure_error_and_jacobian(self._model, self._kin, self._loop, q)
        v[cols] += min_norm_correction(jac[:, cols], jac @ v)
        return q, v

    def holding_forces(self, q: ArrayLike, tip_force_world: ArrayLike | None = None
                       ) -> np.ndarray:
        """Cylinder forces (N, positive extending) that hold the machine still at q against
        gravity and an optional force on the bucket tip (world frame, N).

        Static balance G^T F + J_c^T lambda = g(q) - J_tip^T F_tip, solved for F and the
        loop force lambda together (least squares: the loop's out-of-plane row is
        redundant). The swing row balances by itself (gravity has no moment about the
        vertical swing axis); a tip force with a moment about it needs a swing torque,
        which is not returned.
        """
        q = np.asarray(q, float)
        rhs = pin.computeGeneralizedGravity(self._model, self._kin, q).copy()
        if tip_force_world is not None:
            jac = pin.computeFrameJacobian(self._model, self._kin, q, self._tip_fid, _LWA)
            rhs -= jac[:3].T @ np.asarray(tip_force_world, float)
        rhs[self._swing_iq] = 0.0
        dl_dq = self.cylinder_jacobian(q)
        _, jc = closure_error_and_jacobian(self._model, self._kin, self._loop, q)
        a = np.hstack([dl_dq.T, jc.T])
        sol = np.linalg.lstsq(a, rhs, rcond=1e-12)[0]
        if np.linalg.norm(a @ sol - rhs) > 1e-8 * max(1.0, float(np.linalg.norm(rhs))):
            raise ValueError("the cylinders cannot hold this pose (singular linkage)")
        return sol[: len(self._cyl)]

    def energy(self, q: ArrayLike, v: ArrayLike) -> Energy:
        """Kinetic and gravitational potential energy (J)."""
        q, v = np.asarray(q, float), np.asarray(v, float)
        return Energy(float(pin.computeKineticEnergy(self._model, self._kin, q, v)),
                      float(pin.computePotentialEnergy(self._model, self._kin, q)))
