"""The channel table (twin/data/field_channels.toml) agrees with units and run-log topics."""

from twin import units
from twin.io import topics
from twin.io.field import SI_UNIT, channel_table, expected_channels

RUN_TOPICS = {
    topics.PUMP: topics.PUMP_STATE,
    **{topics.CYLINDER_PREFIX + c: topics.CYLINDER for c in ("boom", "arm", "bucket")},
    # a run with the swing drive: its operator topic carries the swing pilots
    topics.OPERATOR: topics.operator_topic(["boom", "arm", "bucket", "swing"]),
    topics.SWING_DRIVE: topics.SWING_DRIVE_STATE,
    topics.JOINTS: topics.joint_states_topic(["swing", "boom", "arm", "bucket"]),
}


def test_every_run_field_exists_with_the_same_dimension():
    for info in channel_table().values():
        assert info.dimension in SI_UNIT, info.name
        if info.run is None:
            continue
        spec = RUN_TOPICS[info.run_topic]
        assert info.run_field in spec.names, info.run
        assert units.dimension_of(spec.units[info.run_field]) == info.dimension, info.name


def test_expected_channels_are_the_documented_es850_set():
    # DESIGN.md section 4 / thesis Table 6.9
    assert sorted(expected_channels()) == sorted(
        ["engine_speed", "p_pump", "p_ls", "swash", "q_pump", "pilot_bucket_a", "p_boom_ext",
         "p_boom_ret"])
