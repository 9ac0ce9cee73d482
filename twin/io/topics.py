"""The topics of a twin run log: one per subsystem, names and fields fixed here.

The co-simulation writes these; ``twin view`` and ``twin compare`` read them by name.
Every value is SI and every field name ends with its unit (:mod:`twin.io.schemas`).
Positions (cylinder anchors, bucket tip, terrain) are in the ``world`` frame: x forward
along the digging direction, z up, y to the left, origin on the ground under the swing
axis. Link poses go on ``/tf`` (:meth:`twin.io.log.RunLogWriter.write_transforms`).

==================  =======================  ===========================================
topic               schema                   content
==================  =======================  ===========================================
/joints             twin.JointStates         angle and rate of every joint
/cylinder/<name>    twin.CylinderState       length, speed, force, chambers, anchors
/pump               twin.PumpState           pressures, swash, flow, spools, shaft
/valve/<section>    twin.ValveSectionState   spools, checks, pressures, port flows
/soil               twin.SoilState           depth, angles, force, tip, fill, dumped
/soil/terrain       twin.TerrainProfile      ground profile along the digging plane
/operator           twin.OperatorCommand     pilot pressures, engine speed, the plan
/energy             twin.EnergyState         energy accumulators and losses
/tf                 foxglove.FrameTransforms pose of every link (Foxglove 3D, Rerun)
==================  =======================  ===========================================
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

from twin.io.schemas import Field, TopicSpec

JOINTS = "/joints"
PUMP = "/pump"
SOIL = "/soil"
TERRAIN = "/soil/terrain"
OPERATOR = "/operator"
ENERGY = "/energy"
TF = "/tf"
CYLINDER_PREFIX = "/cylinder/"
VALVE_PREFIX = "/valve/"
SWING_DRIVE = "/swing_drive"

#: cylinder anchor fields, world frame: A on the barrel (cap) end, B on the rod end
ANCHOR_A = ("anchor_a_x_m", "anchor_a_y_m", "anchor_a_z_m")
ANCHOR_B = ("anchor_b_x_m", "anchor_b_y_m", "anchor_b_z_m")
TIP = ("tip_x_m", "tip_y_m", "tip_z_m")
TIP_FORCE = ("f_x_n", "f_y_n", "f_z_n")


def _xyz(names: Sequence[str], unit: str, doc: str) -> list[Field]:
    """Three fields for the x, y, z components of a vector."""
    return [Field(n, unit, doc.format(axis)) for n, axis in zip(names, "xyz", strict=True)]


def joint_states_topic(joints: Sequence[str]) -> TopicSpec:
    """Angle (rad) and rate (rad/s) of each joint, in the order given."""
    fields = []
    for j in joints:
        fields += [Field(f"q_{j}_rad", "rad", f"joint {j} angle"),
                   Field(f"qd_{j}_rad_s", "rad/s", f"joint {j} rate")]
    return TopicSpec("twin.JointStates", fields, doc="joint angles and rates")


CYLINDER = TopicSpec("twin.CylinderState", [
    Field("length_m", "m", "pin-to-pin length"),
    Field("speed_m_s", "m/s", "extension speed (positive extending)"),
    Field("force_n", "N", "rod force on the linkage (positive pushing)"),
    Field("p_a_pa", "Pa", "cap (bore) chamber pressure"),
    Field("p_b_pa", "Pa", "rod (annulus) chamber pressure"),
    Field("q_a_m3s", "m3/s", "flow into the cap chamber"),
    Field("q_b_m3s", "m3/s", "flow into the rod chamber"),
    *_xyz(ANCHOR_A, "m", "cap-end anchor {}, world frame"),
    *_xyz(ANCHOR_B, "m", "rod-end anchor {}, world frame"),
], doc="hydraulic cylinder: kinematics from the mechanics, chambers from the hydraulics")

PUMP_STATE = TopicSpec("twin.PumpState", [
    Field("p_s_pa", "Pa", "pump delivery (supply) pressure"),
    Field("p_ls_pa", "Pa", "load-sensing signal pressure at the pump"),
    Field("swash_rad", "rad", "swash plate angle"),
    Field("p_ctrl_pa", "Pa", "control piston pressure"),
    Field("q_out_m3s", "m3/s", "delivered flow"),
    Field("x_ls_spool_m", "m", "load-sensing (flow) compensator spool position"),
    Field("x_pc_spool_m", "m", "pressure cut-off compensator spool position"),
    Field("shaft_speed_rad_s", "rad/s", "shaft (engine) speed"),
    Field("shaft_torque_nm", "N*m", "shaft torque"),
], doc="load-sensing variable displacement pump (Casappa MVP 60 LS)")

VALVE_SECTION = TopicSpec("twin.ValveSectionState", [
    Field("x_main_m", "m", "main spool position (positive towards port A)"),
    Field("x_comp_m", "m", "flow-sharing compensator spool position"),
    Field("f_check_n", "N", "piston-check force closing the compensator (0: check open)"),
    Field("p_int_pa", "Pa", "intermediate pressure, between metering edge and compensator"),
    Field("p_bridge_pa", "Pa", "bridge pressure, downstream of the compensator"),
    Field("p_a_pa", "Pa", "work port A pressure"),
    Field("p_b_pa", "Pa", "work port B pressure"),
    Field("q_a_m3s", "m3/s", "flow out of port A"),
    Field("q_b_m3s", "m3/s", "flow out of port B"),
], doc="flow-sharing valve section (Walvoil DPX 100)")

SWING_DRIVE_STATE = TopicSpec("twin.SwingDriveState", [
    Field("torque_nm", "N*m", "torque of the drive on the swing joint (positive: port A's "
                              "direction, counter-clockwise seen from above)"),
    Field("p_a_pa", "Pa", "motor port A pressure"),
    Field("p_b_pa", "Pa", "motor port B pressure"),
    Field("q_a_m3s", "m3/s", "flow into port A from the valve section"),
    Field("q_b_m3s", "m3/s", "flow into port B from the valve section"),
    Field("q_relief_m3s", "m3/s", "crossover relief flow, A to B"),
    Field("friction_torque_nm", "N*m", "friction of motor, gear and slewing ring"),
], doc="swing drive: motor and reduction gear on the swing joint (angle and rate: /joints)")

SOIL_STATE = TopicSpec("twin.SoilState", [
    Field("depth_m", "m", "cutting depth of the bucket tip below the terrain"),
    Field("rake_rad", "rad", "rake angle of the bucket teeth"),
    Field("failure_angle_rad", "rad", "failure plane angle (minimum-force wedge)"),
    *_xyz(TIP_FORCE, "N", "force of the soil on the bucket, {} component, world frame"),
    *_xyz(TIP, "m", "bucket tip {}, world frame"),
    Field("fill_m3", "m3", "soil volume retained in the bucket"),
    Field("fill_ratio", "1", "bucket fill as a fraction of the heaped capacity"),
    # last: a log from before it was logged reads the same up to here
    Field("dumped_kg", "kg", "mass poured out of the bucket above ground since the start"),
], doc="soil-tool interaction (Reece wedge) at the bucket tip")


def terrain_topic(points: int) -> TopicSpec:
    """Terrain profile of ``points`` samples; written whenever the profile changes."""
    return TopicSpec("twin.TerrainProfile", [
        Field("x_m", "m", "station along the digging direction, world frame", size=points),
        Field("z_m", "m", "ground height at each station, world frame", size=points),
    ], doc="ground profile in the digging plane (the trench as it is cut)")


def operator_topic(sections: Sequence[str], planned: Sequence[str] = (),
                   swing_planned: bool = False, tip_planned: bool = False) -> TopicSpec:
    """Pilot pressures per valve section and direction, plus the engine speed command; then
    for a trajectory operator the plan at the sample's time: the planned length of each
    cylinder in ``planned``, the planned swing angle (``swing_planned``), and for a plan in
    bucket-tip space (``tip_planned``) the planned tip in the working plane and the tip's
    distance from it (the run summary's ``tip_error_rms_m``/``tip_error_max_m`` figure)."""
    fields = []
    for s in sections:
        fields += [Field(f"p_pilot_{s}_a_pa", "Pa", f"pilot pressure, section {s}, port A"),
                   Field(f"p_pilot_{s}_b_pa", "Pa", f"pilot pressure, section {s}, port B")]
    fields.append(Field("engine_speed_cmd_rad_s", "rad/s", "engine speed command"))
    # after the commands: a valve-table log (no plan) and a log from before the plan was
    # logged read the same up to here
    fields += [Field(f"l_plan_{c}_m", "m", f"planned pin-to-pin length, cylinder {c}")
               for c in planned]
    if swing_planned:
        fields.append(Field("swing_plan_rad", "rad", "planned swing angle"))
    if tip_planned:
        fields += [Field("tip_plan_x_m", "m", "planned bucket tip, forward of the swing "
                                              "axis in the working plane"),
                   Field("tip_plan_z_m", "m", "planned bucket tip height, world frame"),
                   Field("tip_error_m", "m", "distance in the working plane between the "
                                             "bucket tip and the planned tip")]
    return TopicSpec("twin.OperatorCommand", fields, doc="operator commands")


def energy_topic(losses: Sequence[str], swing_drive: bool = False) -> TopicSpec:
    """Energy since the start: shaft input, hydraulic work on the cylinders (and, with the
    swing drive, the drive's work on the swing joint), soil work, the fuel burnt and one
    loss accumulator per named loss (e.g. ``"pump"``, ``"compensator_boom"``)."""
    fields = [Field("e_shaft_j", "J", "mechanical energy into the pump shaft"),
              Field("e_cylinders_j", "J", "hydraulic work delivered to the cylinders")]
    if swing_drive:
        fields.append(Field("e_swing_j", "J", "work of the swing drive on the swing joint "
                                              "(motor shaft work less friction)"))
    fields.append(Field("e_soil_j", "J", "work done on the soil"))
    fields.append(Field("e_fuel_j", "J", "chemical energy of the fuel burnt (lower heating "
                                         "value; the engine file's Willans line)"))
    fields += [Field(f"e_loss_{n}_j", "J", f"energy lost in {n.replace('_', ' ')}")
               for n in losses]
    return TopicSpec("twin.EnergyState", fields, doc="energy and loss accumulators")


def excavator_topics(*, joints: Sequence[str], cylinders: Sequence[str],
                     sections: Sequence[str], losses: Sequence[str],
                     terrain_points: int, swing_drive: bool = False,
                     planned: Sequence[str] = (), swing_planned: bool = False,
                     tip_planned: bool = False) -> dict[str, TopicSpec]:
    """All topics of a machine run (``/tf`` is added by the writer); ``swing_drive``: the
    run's circuit has the swing drive; ``planned``, ``swing_planned``, ``tip_planned``: what
    a trajectory operator's plan gives (:func:`operator_topic`)."""
    topics = {JOINTS: joint_states_topic(joints), PUMP: PUMP_STATE}
    topics |= {CYLINDER_PREFIX + c: CYLINDER for c in cylinders}
    topics |= {VALVE_PREFIX + s: VALVE_SECTION for s in sections}
    if swing_drive:
        topics[SWING_DRIVE] = SWING_DRIVE_STATE
    topics |= {SOIL: SOIL_STATE, TERRAIN: terrain_topic(terrain_points),
               OPERATOR: operator_topic(sections, planned, swing_planned, tip_planned),
               ENERGY: energy_topic(losses, swing_drive)}
    return topics

#: the log attachment with the values a run changed in its parameter files (by file: pump,
#: valve, swing, machine; entries as the scenario wrote them), beside the files' own text
PARAMETER_OVERRIDES = "parameter_overrides.json"


def override_attachment(entries: Mapping[str, Any]) -> dict[str, tuple[str, bytes]]:
    """:data:`PARAMETER_OVERRIDES` as a log attachment, for a run's overrides by file
    (twin.scenario.parameter_overrides_of); nothing without overrides."""
    if not entries:
        return {}
    return {PARAMETER_OVERRIDES: ("application/json", json.dumps(
        dict(entries), indent=1, sort_keys=True, default=str).encode())}


def recorded_overrides(attachments: Mapping[str, Any], file: str) -> dict[str, Any]:
    """The entries of one parameter file (``pump``, ``valve``, ``swing``, ``machine``) a log's
    :data:`PARAMETER_OVERRIDES` records (``attachments``: name -> an object with ``data``
    bytes); empty without the record or for one that cannot be read."""
    record = attachments.get(PARAMETER_OVERRIDES)
    if record is None:
        return {}
    try:
        entries = json.loads(record.data.decode()).get(file, {})
    except (UnicodeDecodeError, ValueError, AttributeError):
        return {}  # not this version's record
    return entries if isinstance(entries, dict) else {}
