"""The bucket tip in the soil: geometry, force, trench and fill, step by step.

Frames: the digging plane (x away from the machine, z up; world frame of this module).
Inputs per step: tip position (m), tip velocity (m/s) and the lip angle (rad, CCW from +x,
of the lip direction b of :class:`~twin.soil.fill.BucketGeometry`). Output: the force of the
soil on the bucket at the tip (N, world), eqs. 4.1-4.7 plus a penetration term.

Layers: :func:`tip_geometry` and :func:`tip_force` are pure functions; :class:`SoilContact`
keeps the state (terrain, fill, previous tip position) apart from the fixed description
(soil, bucket, contact parameters).

Smoothing, so the co-simulation never sees a step:
* the whole force is multiplied by a C1 ramp of depth, 0 at the surface, 1 at ``ramp_depth``;
* Reece's equation gives the force needed to fail the soil, which the soil only develops when
  the blade moves: the wedge force is multiplied by tanh(|v_t| / speed_scale) (v_t: tip speed
  along the surface) and points against the motion, like regularised Coulomb friction;
* the penetration force acts only while the tip moves deeper, times tanh(v_pen / speed_scale).

With ``mobilisation_length`` set (the bundled ``soil_contact.toml`` does), :class:`SoilContact`
mobilises both forces with the blade's displacement instead (elastic-perfectly plastic, see
:meth:`SoilContact._mobilisation`): the co-simulation exchanges forces explicitly with the
mechanics every 1 ms, and a velocity law regularised over 5 mm/s is a damper too stiff for
that (c dt / m of order 10: chatter and force spikes), while a mobilisation over 10 mm is a
spring the 1 ms step resolves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from twin.params import Spec, load_params
from twin.resources import data_path
from twin.soil.fill import BucketFill, BucketGeometry, lip_frame
from twin.soil.properties import SoilProperties
from twin.soil.reece import WedgeForce, penetration_force, wedge_force
from twin.soil.terrain import Terrain

_BUCKET = {"positive": True, "max": 10.0, "why": "a bucket of an excavator (0.75 m wide here)"}
_ALONG_BUCKET = {"min": -5.0, "max": 5.0, "why": "a point of the bucket, from its lip"}
_TILT = {"min": -math.pi / 2, "max": math.pi / 2, "why": "a tilt of the bucket, +-90 deg"}
_SMOOTHING = {"positive": True, "max": 1.0, "why": "a smoothing of the contact (mm here)"}
CONTACT_SCHEMA: dict[str, Spec] = {
    "bucket.width": Spec("length", **_BUCKET),
    "bucket.heaped_capacity": Spec("volume", positive=True, max=10.0,
                                   why="a bucket of an excavator (0.3 m3 here)"),
    "bucket.edge_thickness": Spec("length", positive=True, max=0.5,
                                  why="a cutting edge's thickness (25 mm here)"),
    "bucket.centroid_along_lip": Spec("length", **_ALONG_BUCKET),
    "bucket.centroid_across_lip": Spec("length", **_ALONG_BUCKET),
    "bucket.hold_full_tilt": Spec("angle", **_TILT),
    "bucket.hold_empty_tilt": Spec("angle", **_TILT),
    "bucket.blade_length": Spec("length", **_BUCKET, required=False),
    "contact.ramp_depth": Spec("length", **_SMOOTHING),
    "contact.speed_scale": Spec("speed", **_SMOOTHING),
    "contact.heap_angle": Spec("angle", positive=True, max=math.radians(60.0),
                               why="a heap's slope, at most a soil's friction angle"),
    "contact.mobilisation_length": Spec("length", **_SMOOTHING, required=False),
    "contact.side_hysteresis": Spec("length", **_SMOOTHING, required=False),
}


@dataclass(frozen=True, slots=True)
class ContactParams:
    """Smoothing of the contact (SI): ramp_depth (m), speed_scale (m/s), heap_angle (rad)."""

    ramp_depth: float
    speed_scale: float
    heap_angle: float
    #: displacement over which the soil force is mobilised (m); None: velocity law (tanh)
    mobilisation_length: float | None = None
    #: uniform surcharge on the soil surface (Pa: a stockpile, a compacted layer), added to
    #: that of the heap the bucket pushes ahead (scenario ``[soil] surcharge_kpa``)
    surface_surcharge: float = 0.0
    #: how far back the tip must move before the wedge changes side (m; None: at once, as
    #: the motion turns; SoilContact._travel)
    side_hysteresis: float | None = None


def load_contact_setup(path: str | Path | None = None) -> tuple[BucketGeometry, ContactParams]:
    """Bucket geometry and contact parameters (default: bundled ``soil_contact.toml``)."""
    ps = load_params(path or data_path("soil_contact.toml"), CONTACT_SCHEMA, name="soil_contact")
    bucket = BucketGeometry(**{k: float(v) for k, v in ps.group("bucket").items()})
    params = ContactParams(**{k: float(v) for k, v in ps.group("contact").items()})
    return bucket, params


class TipGeometry(NamedTuple):
    """The tip against the surface ahead of it (SI).

    depth: perpendicular depth below the surface ahead (m, <= 0 out of the soil);
    surface_angle: angle of that surface (rad, rising with x); travel: +1 or -1, the sense of
    motion along the surface tangent t = (cos, sin)(surface_angle); v_tangent: speed along t
    (m/s, signed); v_penetration: speed into the soil along the inward normal (m/s);
    rake: angle between the lip and the surface behind the tip (rad, before clamping);
    slope: surface angle rising in the travel direction (rad); face_leading: the lip face
    (cavity side) moves first, so swept soil enters the bucket; face_elevation: elevation
    of the face normal f (rad). Immutable (a named tuple: one is built at every step).
    """

    depth: float
    surface_angle: float
    travel: float
    v_tangent: float
    v_penetration: float
    rake: float
    slope: float
    face_leading: bool
    face_elevation: float


def tip_geometry(terrain: Terrain, x: float, z: float, vx: float, vz: float,
                 lip_angle: float, travel: float | None = None) -> TipGeometry:
    """Depth, rake and travel of the tip at (x, z) (m) moving at (vx, vz) (m/s).

    ``travel``: the side of the tip the soil fails on (+1: the surface ahead in +x, -1:
    towards the machine), when the caller knows it (:class:`SoilContact`: the side the
    mobilised wedge is on); None: from the sense of the motion along the surface."""
    fixed = travel is not None
    # Sense of travel along the surface ahead: guessed from vx, checked against the tangential
    # speed on the surface it selects (they differ only when the tip moves steeply into a slope).
    if travel is None:
        travel = 1.0 if vx >= 0.0 else -1.0
    z_s, sigma = terrain.surface_ahead(x, travel)
    cs, sn = math.cos(sigma), math.sin(sigma)
    v_t = vx * cs + vz * sn
    if v_t * travel < 0.0 and not fixed:
        travel = -travel
        z_s, sigma = terrain.surface_ahead(x, travel)
        cs, sn = math.cos(sigma), math.sin(sigma)
        v_t = vx * cs + vz * sn
    nx, nz = -sn, cs  # outward normal
    ux, uz = travel * cs, travel * sn  # direction of travel along the surface
    bx, bz, fx, fz = lip_frame(lip_angle)
    rake = math.atan2(bx * nx + bz * nz, -(bx * ux + bz * uz))
    return TipGeometry(
        depth=(z_s - z) * cs,
        surface_angle=sigma,
        travel=travel,
        v_tangent=v_t,
        v_penetration=-(vx * nx + vz * nz),
        rake=rake,
        slope=travel * sigma,
        face_leading=(fx * ux + fz * uz) > 0.0,
        face_elevation=math.asin(max(-1.0, min(1.0, fz))),
    )


def depth_ramp(depth: float, ramp_depth: float) -> float:
    """C1 smoothstep (-): 0 at or above the surface, 1 from ``ramp_depth`` (m) down."""
    s = min(max(depth / ramp_depth, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


class TipForce(NamedTuple):
    """Force of the soil on the bucket at the tip, world digging plane (N), and its parts.

    fx, fz: total (N). wedge: the Reece wedge (forces of the blade on the soil, terrain
    frame, before ramp and speed factors), None out of the soil. penetration: edge bearing
    force before factors (N). ramp, wedge_scale, penetration_scale: the smoothing factors
    (-). surcharge (Pa). Immutable (a named tuple: one is built at every step).
    """

    fx: float
    fz: float
    wedge: WedgeForce | None
    penetration: float
    ramp: float
    wedge_scale: float
    penetration_scale: float
    surcharge: float
    geometry: TipGeometry

    @property
    def magnitude(self) -> float:
        return math.hypot(self.fx, self.fz)


def tip_force(soil: SoilProperties, bucket: BucketGeometry, params: ContactParams,
              geom: TipGeometry, surcharge: float = 0.0,
              mobilisation: tuple[float, float] | None = None) -> TipForce:
    """Soil force on the bucket (N, world) for a tip geometry: eqs. 4.1-4.7 + penetration.

    The wedge reaction is -(H u + V n) (u: travel direction, n: outward normal), the edge
    bearing reaction pushes along +n. Both are faded in by :func:`depth_ramp` and mobilised by
    motion (module docstring). Out of the soil (depth <= 0) the force is exactly zero.
    """
    if geom.depth <= 0.0:  # no wedge: skip the failure-angle search
        return TipForce(0.0, 0.0, None, 0.0, 0.0, 0.0, 0.0, surcharge, geom)
    wedge = wedge_force(soil, bucket.width, geom.depth, geom.rake, surcharge, geom.slope,
                        bucket.blade_length)
    pen = penetration_force(soil, bucket.width, geom.depth, bucket.edge_thickness)
    ramp = depth_ramp(geom.depth, params.ramp_depth)
    cs, sn = math.cos(geom.surface_angle), math.sin(geom.surface_angle)
    nx, nz = -sn, cs
    if mobilisation is None:  # velocity law: regularised Coulomb, against the travel
        k_w = ramp * math.tanh(abs(geom.v_tangent) / params.speed_scale)
        k_p = ramp * math.tanh(max(geom.v_penetration, 0.0) / params.speed_scale)
        ux, uz = geom.travel * cs, geom.travel * sn
    else:  # displacement law: signed mobilisation along t, the force follows its sign
        m_t, m_n = mobilisation
        k_w = ramp * abs(m_t)
        k_p = ramp * m_n
        ux, uz = math.copysign(cs, m_t), math.copysign(sn, m_t)
    fx = -k_w * (wedge.horizontal * ux + wedge.vertical * nx) + k_p * pen * nx
    fz = -k_w * (wedge.horizontal * uz + wedge.vertical * nz) + k_p * pen * nz
    return TipForce(fx, fz, wedge, pen, ramp, k_w, k_p, surcharge, geom)


class SoilContact:
    """The bucket tip against one soil and one terrain during a run (stateful).

    Call :meth:`step` once per co-simulation step. It returns the tip force, cuts the trench
    under the tip path and moves the swept soil into the bucket (:attr:`fill`). The fill's
    weight is NOT in the tip force: the mechanics add ``fill.weight`` downward at
    ``tip + fill.com_offset(lip_angle)``.
    """

    def __init__(self, soil: SoilProperties, terrain: Terrain,
                 bucket: BucketGeometry | None = None, params: ContactParams | None = None,
                 ) -> None:
        if bucket is None or params is None:
            b0, p0 = load_contact_setup()
            bucket = bucket or b0
            params = params or p0
        self.soil = soil
        self.bucket = bucket
        self.params = params
        self.terrain = terrain
        self.fill = BucketFill(bucket, soil)
        self._last: tuple[float, float] | None = None
        self._mob = (0.0, 0.0)  # mobilisation along the surface (-1..1) and into it (0..1)
        #: the side the wedge is on (+1, -1; None out of the soil) and the farthest the tip
        #: got on it, as side * x (m): _travel
        self._side: float | None = None
        self._farthest = 0.0

    def _travel(self, x: float) -> float | None:
        """The side of the tip the wedge is on (+1, -1; None: from the motion, as
        :func:`tip_geometry` guesses it): the side a wedge is mobilised on, until the tip has
        moved back from its farthest point on that side by ``side_hysteresis`` along x.

        A blade pushing down into the cut face can move a hair away from it for a step (3
        mm/s backwards while penetrating at 0.1 m/s, in the bundled clay dig): the side taken
        from that motion was the trench behind the tip, 0.2 m of depth read ~0 and the wedge's
        force vanished for the step (13 times in that cycle)."""
        if self._side is None or self.params.side_hysteresis is None:
            return None
        if self._mob[0] * self._side <= 0.0:  # no wedge loaded on that side to keep
            return None
        backed_off = self._farthest - self._side * x
        if backed_off < self.params.side_hysteresis:
            return self._side
        return None

    def _next_side(self, x: float, geom: TipGeometry) -> None:
        """Keep the side the wedge was on at this step and how far the tip got on it."""
        if geom.depth <= 0.0:
            self._side = None
            return
        if geom.travel != self._side:
            self._side, self._farthest = geom.travel, geom.travel * x
        else:
            self._farthest = max(self._farthest, geom.travel * x)

    def _mobilisation(self, x: float, z: float, geom: TipGeometry) -> tuple[float, float] | None:
        """Mobilisation after moving from the last tip position to (x, z).

        Elastic-perfectly plastic (Dahl-like): the soil force grows with the blade's
        displacement over ``mobilisation_length`` and saturates at Reece's failure force;
        reversing the blade unloads it over the same distance. A displacement law keeps the
        explicit exchange with the mechanics stable (a stiffness, not a stiff damper as the
        velocity law is) and never flips the force on a velocity sign change.
        """
        length = self.params.mobilisation_length
        if length is None:
            return None
        if self._last is None or geom.depth <= 0.0:
            return (0.0, 0.0)
        cs, sn = math.cos(geom.surface_angle), math.sin(geom.surface_angle)
        dx, dz = x - self._last[0], z - self._last[1]
        d_t = dx * cs + dz * sn  # along the surface tangent t
        d_n = -(-dx * sn + dz * cs)  # into the soil (against the outward normal)
        m_t = min(max(self._mob[0] + d_t / length, -1.0), 1.0)
        m_n = min(max(self._mob[1] + d_n / length, 0.0), 1.0)
        return (m_t, m_n)

    def force(self, x: float, z: float, vx: float, vz: float, lip_angle: float) -> TipForce:
        """The tip force for a trial tip state, without changing any state.

        For iterations within one co-simulation step (or finite-difference Jacobians);
        :meth:`step` gives the same force and then commits the state.
        """
        geom = tip_geometry(self.terrain, x, z, vx, vz, lip_angle, self._travel(x))
        return tip_force(self.soil, self.bucket, self.params, geom,
                         self._surcharge(),
                         self._mobilisation(x, z, geom))

    def _surcharge(self) -> float:
        """Surcharge (Pa) on the surface above the wedge: the heap ahead plus the surface's."""
        return self.fill.heap_surcharge(self.params.heap_angle) + self.params.surface_surcharge

    def step(self, x: float, z: float, vx: float, vz: float, lip_angle: float) -> TipForce:
        """Advance the contact to the tip state (x, z) (m), (vx, vz) (m/s), lip angle (rad)."""
        geom = tip_geometry(self.terrain, x, z, vx, vz, lip_angle, self._travel(x))
        mob = self._mobilisation(x, z, geom)  # what force() computes; needed below too
        force = tip_force(self.soil, self.bucket, self.params, geom,
                          self._surcharge(), mob)
        in_soil = geom.depth > 0.0
        if in_soil and self._last is not None:
            cs, sn = math.cos(geom.surface_angle), math.sin(geom.surface_angle)
            advance = abs((x - self._last[0]) * cs + (z - self._last[1]) * sn)
            self.fill.take(self.bucket.width * geom.depth * advance, geom.face_leading)
        self.fill.hold(geom.face_elevation, in_soil)
        if not in_soil:
            self.fill.leave_heap()
        self.terrain.cut(x, z)
        if mob is not None:
            self._mob = mob
        self._next_side(x, geom)
        self._last = (x, z)
        return force
