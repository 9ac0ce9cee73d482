"""Material in the bucket: volume, mass, where its weight acts, and what was spilled.

Volumes are kept as bank (in-place) volume, so that mass is conserved exactly:
mass = bank volume x bank density. The bucket's capacity is a loose (heaped) volume, as
makers rate it; bank volume x swell factor = loose volume.

The ledger always balances: swept = fill + spilled + dumped (bank m^3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from twin.soil.properties import GRAVITY, SoilProperties


@dataclass(frozen=True, slots=True)
class BucketGeometry:
    """What the soil model needs of the bucket (SI; fixed for a run).

    The bucket frame is set by the lip direction b (unit vector from the cutting edge along
    the lip plate into the bucket) and the face normal f = b rotated +90 deg in the (x, z)
    digging plane (x away from the machine, z up), which points out of the inner face of the
    lip into the soil being cut when the backhoe digs toward the machine. The cavity lies on
    the f side of the lip.

    width: cutting width (m); heaped_capacity: rated heaped volume (m^3, loose);
    edge_thickness: thickness of the cutting edge seen by the soil when it penetrates (m);
    centroid_along_lip, centroid_across_lip: centroid of the contents from the tip along b
    and along f (m); hold_full_tilt, hold_empty_tilt: elevation of f (rad) at or above which
    the heaped capacity is held, and at or below which nothing is held (linear between);
    blade_length: length of lip plate and flat bottom the cut soil slides along from the
    cutting edge (m), over which the soil-tool adhesion acts (infinite: McKyes' blade, as
    long as the wedge's face).
    """

    width: float
    heaped_capacity: float
    edge_thickness: float
    centroid_along_lip: float
    centroid_across_lip: float
    hold_full_tilt: float
    hold_empty_tilt: float
    blade_length: float = math.inf

    def capacity_at(self, face_elevation: float) -> float:
        """Loose volume (m^3) the bucket holds with its face normal at ``face_elevation`` (rad)."""
        span = self.hold_full_tilt - self.hold_empty_tilt
        frac = (face_elevation - self.hold_empty_tilt) / span
        return self.heaped_capacity * min(max(frac, 0.0), 1.0)


def lip_frame(lip_angle: float) -> tuple[float, float, float, float]:
    """(b_x, b_z, f_x, f_z): lip direction and face normal for a lip angle (rad from +x, CCW)."""
    bx, bz = math.cos(lip_angle), math.sin(lip_angle)
    return bx, bz, -bz, bx


class BucketFill:
    """The bucket's contents during a run (state), for one soil and one bucket."""

    def __init__(self, bucket: BucketGeometry, soil: SoilProperties) -> None:
        self.bucket = bucket
        self.soil = soil
        self.volume = 0.0  # bank m^3 in the bucket
        self.swept = 0.0  # bank m^3 the blade swept through
        self.spilled = 0.0  # bank m^3 swept but not kept (overflow, heel-first, tipped out in soil)
        self.dumped = 0.0  # bank m^3 poured out above ground
        self.heap = 0.0  # bank m^3 of the spill still heaped ahead of the blade in this pass

    @property
    def loose_volume(self) -> float:
        """Volume (m^3) the contents take in the bucket (bank volume x swell)."""
        return self.volume * self.soil.swell_factor

    @property
    def mass(self) -> float:
        """Mass of the contents (kg)."""
        return self.volume * self.soil.density

    @property
    def dumped_mass(self) -> float:
        """Mass (kg) of what was poured out above ground: the material the bucket moved."""
        return self.dumped * self.soil.density

    @property
    def weight(self) -> float:
        """Weight of the contents (N), acting downward at the centroid."""
        return self.mass * GRAVITY

    def com_offset(self, lip_angle: float) -> tuple[float, float]:
        """Centroid of the contents relative to the tip, world (x, z) (m)."""
        bx, bz, fx, fz = lip_frame(lip_angle)
        a, h = self.bucket.centroid_along_lip, self.bucket.centroid_across_lip
        return a * bx + h * fx, a * bz + h * fz

    def balance_error(self) -> float:
        """swept - (fill + spilled + dumped) (bank m^3): zero up to rounding."""
        return self.swept - (self.volume + self.spilled + self.dumped)

    def take(self, bank_volume: float, captured: bool) -> float:
        """Add swept material; keep what fits (if ``captured``), spill the rest. Returns spill."""
        dv = max(bank_volume, 0.0)
        self.swept += dv
        room = max(self.bucket.heaped_capacity / self.soil.swell_factor - self.volume, 0.0)
        kept = min(dv, room) if captured else 0.0
        self.volume += kept
        spill = dv - kept
        self.spilled += spill
        self.heap += spill
        return spill

    def hold(self, face_elevation: float, in_soil: bool) -> float:
        """Pour out what the tilted bucket no longer holds (bank m^3 returned).

        In the soil it joins the spill (and the heap ahead of the blade); above ground it is
        dumped.
        """
        keep = self.bucket.capacity_at(face_elevation) / self.soil.swell_factor
        out = max(self.volume - keep, 0.0)
        if out > 0.0:
            self.volume -= out
            if in_soil:
                self.spilled += out
                self.heap += out
            else:
                self.dumped += out
        return out

    def leave_heap(self) -> None:
        """The blade left the soil: its heap stays behind and no longer loads the wedge."""
        self.heap = 0.0

    def heap_surcharge(self, heap_angle: float) -> float:
        """Mean pressure (Pa) of the heap ahead of the blade on the soil surface.

        The heap is a triangular pile of loose soil at the angle of repose ``heap_angle``
        across the cutting width: area per width A = h^2 / tan(angle), height
        h = sqrt(A tan(angle)), mean pressure over its base gamma_loose h / 2.
        """
        if self.heap <= 0.0:
            return 0.0
        area = self.heap * self.soil.swell_factor / self.bucket.width
        h = math.sqrt(area * math.tan(heap_angle))
        return 0.5 * (self.soil.unit_weight / self.soil.swell_factor) * h
