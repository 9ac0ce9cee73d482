"""Soil: Reece's wedge, the terrain and its trench, the bucket's fill (thesis Part 1 §4.3)."""

from twin.soil.contact import (
    ContactParams,
    SoilContact,
    TipForce,
    TipGeometry,
    depth_ramp,
    load_contact_setup,
    tip_force,
    tip_geometry,
)
from twin.soil.fill import BucketFill, BucketGeometry, lip_frame
from twin.soil.properties import GRAVITY, SoilProperties, load_soil, load_soils, soil_type
from twin.soil.reece import (
    NFactors,
    WedgeForce,
    WedgeSolver,
    bearing_factors,
    failure_angle,
    n_factors,
    penetration_force,
    rankine_failure_angle,
    wedge_force,
)
from twin.soil.terrain import Terrain

__all__ = [
    "GRAVITY", "BucketFill", "BucketGeometry", "ContactParams", "NFactors", "SoilContact",
    "SoilProperties", "Terrain", "TipForce", "TipGeometry", "WedgeForce", "WedgeSolver",
    "bearing_factors", "depth_ramp", "failure_angle", "lip_frame", "load_contact_setup",
    "load_soil", "load_soils", "n_factors", "penetration_force", "rankine_failure_angle",
    "soil_type", "tip_force", "tip_geometry", "wedge_force",
]
