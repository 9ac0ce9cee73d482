"""Layout and drawing of the Rerun recording, checked on the pure functions: which view
shows what, in which unit and colour; where the eye is; how cylinders, soil section and
force arrow are drawn."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.io.synthetic import demo_topics
from twin.io.topics import TERRAIN
from twin.resources import bundled_path
from twin.viz.blueprint import (
    EYE_DIRECTION,
    EYE_FOV_Y_DEG,
    FAMILY_RGB,
    OVERVIEW_TAB,
    PALETTE,
    SeriesView,
    line_colors,
    plan_series,
    plot_name,
    side_eye,
)
from twin.viz.convert import machine_title
from twin.viz.recording import (
    GLAND_M,
    ROD_EYE_M,
    CylinderGeometry,
    arrow_force,
    cylinder_geometry,
    cylinder_segments,
    nice_ceil,
    scene_bounds,
    section_triangles,
    swing_at,
    swing_turn,
)


class _Info:
    """A TopicInfo stand-in: plan_series reads only ``fields``."""

    def __init__(self, spec) -> None:
        self.fields = [_Field(f.name, f.unit) for f in spec.fields]


class _Field:
    def __init__(self, name: str, unit: str) -> None:
        self.name, self.unit, self.repeated = name, unit, False


@pytest.fixture(scope="module")
def plan():
    return plan_series({t: _Info(s) for t, s in demo_topics().items() if t != TERRAIN})


def _tab(plan, name):
    return next(t for t in plan.tabs if t.name == name)


def test_plotted_units_read_like_an_engineer_writes_them() -> None:
    assert plot_name("/cylinder/boom", "force", "N") == ("force_kN", "kN")
    assert plot_name("/soil", "f_x", "N") == ("f_x_kN", "kN")
    assert plot_name("/soil", "fill", "m3") == ("fill_l", "l")
    assert plot_name("/joints", "qd_boom", "rad/s") == ("qd_boom_deg_s", "deg/s")
    # elsewhere the edge units of twin.results
    assert plot_name("/pump", "p_s", "Pa") == ("p_s_bar", "bar")
    assert plot_name("/pump", "shaft_speed", "rad/s") == ("shaft_speed_rpm", "rpm")
    assert plot_name("/valve/boom", "f_check", "N") == ("f_check_N", "N")


def test_overview_tab_comes_first_with_the_channels_of_a_glance(plan) -> None:
    assert plan.tabs[0].name == OVERVIEW_TAB
    views = {v.title: [c.entity for c in v.channels] for v in plan.tabs[0].views}
    assert views["pump [bar]"] == ["plots/pump/p_s_bar", "plots/pump/p_ls_bar"]
    assert views["cylinders [bar]"] == [f"plots/cylinder/{c}/{p}_bar" for p in ("p_a", "p_b")
                                        for c in ("boom", "arm", "bucket")]
    assert views["flows [l/min]"] == ["plots/pump/q_out_lpm"] + [
        f"plots/cylinder/{c}/q_a_lpm" for c in ("boom", "arm", "bucket")]
    assert views["main spools [mm]"] == [f"plots/valve/{s}/x_main_mm"
                                         for s in ("boom", "arm", "bucket", "swing")]
    assert len(views["cylinder lengths [mm]"]) == 3
    assert views["soil force on the bucket [kN]"] == ["plots/soil/f_x_kN", "plots/soil/f_z_kN"]
    # the overview shows channels of the subsystem tabs again; each is logged once
    entities = [c.entity for c in plan.channels()]
    assert len(entities) == len(set(entities))
    assert len(plan.views_of("plots/pump/p_s_bar")) == 2


def test_energy_losses_have_a_view_of_their_own(plan) -> None:
    views = {v.title: v for v in _tab(plan, "energy").views}
    assert set(views) == {"energy [kJ]", "energy losses [kJ]"}
    assert all(c.base.startswith("e_loss_") for c in views["energy losses [kJ]"].channels)
    assert not any(c.base.startswith("e_loss_") for c in views["energy [kJ]"].channels)


def test_legend_names_say_which_instance(plan) -> None:
    legends = {c.legend for v in plan.tabs[0].views for c in v.channels}
    assert {"pump p_s", "boom p_a", "bucket p_b", "swing x_main"} <= legends


def test_every_view_draws_its_lines_in_distinct_colours(plan) -> None:
    for tab in plan.tabs:
        for view in tab.views:
            colors = line_colors(view)
            assert set(colors) == {c.entity for c in view.channels}
            assert len(set(colors.values())) == len(colors), view.title


def test_overview_colours_by_instance_and_lighter_for_the_rod_side(plan) -> None:
    view = next(v for v in plan.tabs[0].views if v.title == "cylinders [bar]")
    colors = line_colors(view)
    assert colors["plots/cylinder/boom/p_a_bar"] == FAMILY_RGB["boom"]
    # (240, 140, 30) mixed with white by 45 %
    assert colors["plots/cylinder/boom/p_b_bar"] == (247, 192, 131)
    subsystem = next(v for v in _tab(plan, "pump").views if v.unit == "bar")
    assert list(line_colors(subsystem).values()) == list(PALETTE[:len(subsystem.channels)])


def test_measured_overlay_takes_the_colour_of_its_channel(plan) -> None:
    pump = next(v for v in _tab(plan, "pump").views if v.unit == "bar")
    view = SeriesView(pump.title, pump.unit, pump.channels,
                      ["plots/pump/p_s_bar/field", "plots/field/other_bar"])
    colors = line_colors(view)
    assert colors["plots/pump/p_s_bar/field"] == colors["plots/pump/p_s_bar"]
    assert colors["plots/field/other_bar"] not in [colors[c.entity] for c in pump.channels]


def _camera(eye):
    position, target = np.array(eye.position), np.array(eye.look_target)
    forward = (target - position) / np.linalg.norm(target - position)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    return position, forward, right, np.cross(right, forward)


def test_side_eye_sees_the_whole_box_from_the_right_side() -> None:
    lo, hi, aspect = np.array([-1.6, -1.4, -1.0]), np.array([7.0, 1.4, 5.0]), 0.85
    eye = side_eye(lo, hi, aspect)
    position, forward, right, up = _camera(eye)
    assert np.allclose(eye.look_target, 0.5 * (lo + hi))
    direction = np.asarray(EYE_DIRECTION) / np.linalg.norm(EYE_DIRECTION)
    assert np.allclose(-forward, direction)
    assert position[1] < lo[1]  # on the machine's right (-y), outside the box
    tan_y = math.tan(math.radians(EYE_FOV_Y_DEG) / 2)
    slack = []
    for corner in [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                   for z in (lo[2], hi[2])]:
        o = np.asarray(corner) - position
        depth = o @ forward
        assert abs(o @ right) <= tan_y * aspect * depth + 1e-9
        assert abs(o @ up) <= tan_y * depth + 1e-9
        slack.append(min(tan_y * aspect * depth - abs(o @ right), tan_y * depth - abs(o @ up)))
    assert min(slack) == pytest.approx(0.0, abs=1e-9)  # as close as it can be


def test_scene_bounds_hold_anchors_tip_frames_and_the_trench() -> None:
    from twin.io.reader import FrameTrack
    from twin.results import TimeSeries

    t = np.array([0.0, 1.0])
    cylinder = TimeSeries(t)
    for name, values in {"anchor_a_x_m": [0.7, 0.7], "anchor_a_y_m": [0.0, 0.0],
                         "anchor_a_z_m": [0.6, 0.6], "anchor_b_x_m": [2.0, 2.5],
                         "anchor_b_y_m": [0.0, 0.0], "anchor_b_z_m": [2.0, 3.5]}.items():
        cylinder.add(name, values, "m")
    soil = TimeSeries(t)
    for name, values in {"tip_x_m": [5.5, 4.0], "tip_y_m": [0.0, 0.0],
                         "tip_z_m": [0.5, -0.4]}.items():
        soil.add(name, values, "m")
    terrain = TimeSeries(np.array([0.0]))
    terrain.add("x_m", np.array([[1.0, 4.5, 20.0]]), "m")
    terrain.add("z_m", np.array([[0.0, -0.6, -3.0]]), "m")  # -3 m lies outside x: ignored
    track = FrameTrack("arm", t, ["world", "boom"], np.array([[3.7, 0, 3.0], [9.0, 0, 9.0]]),
                       np.tile([0.0, 0.0, 0.0, 1.0], (2, 1)))
    lo, hi = scene_bounds({"/cylinder/boom": cylinder, "/soil": soil, TERRAIN: terrain},
                          {"arm": track})
    # x from the origin to the tip's 5.5 m, y 0, z from the trench's -0.6 m to 3.5 m; the
    # arm pose relative to its parent "boom" (9, 0, 9) is not a world position
    assert np.allclose(lo, np.array([0.0, 0.0, -0.6]) - [1.6, 1.4, 0.5])
    assert np.allclose(hi, np.array([5.5, 0.0, 3.5]) + [0.6, 1.4, 0.5])


BOOM = CylinderGeometry(bore=0.110, rod=0.060, stroke=0.850, min_length=1.280)


def test_cylinder_to_scale_piston_where_the_stroke_puts_it() -> None:
    a = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 1.0]])
    axis = np.array([0.6, 0.0, 0.8])
    lengths = np.array([1.280 + 0.400, 1.280 + 0.850])   # 400 mm out; full stroke
    b = a + axis * lengths[:, None]
    seg = cylinder_segments(a, b, BOOM)
    assert seg.shape == (2, 3, 2, 3)
    barrel = 1.280 - ROD_EYE_M                          # pin to gland 1.18 m
    offset = barrel - 0.850 - GLAND_M                   # piston 0.25 m from the pin retracted
    assert np.allclose(seg[:, 0, 0], a) and np.allclose(seg[:, 2, 1], b)
    assert np.allclose(seg[:, 0, 1], seg[:, 1, 0]) and np.allclose(seg[:, 1, 1], seg[:, 2, 0])
    assert np.allclose(np.linalg.norm(seg[:, 0, 1] - a, axis=1), [offset + 0.4, barrel - GLAND_M])
    assert np.allclose(np.linalg.norm(seg[:, 1, 1] - a, axis=1), barrel)   # gland fixed
    # the rod shows its eye plus the stroke: 0.1 + 0.4 m, 0.1 + 0.85 m
    assert np.allclose(np.linalg.norm(b - seg[:, 2, 0], axis=1), ROD_EYE_M + np.array([0.4, 0.85]))


def test_cylinder_without_sizes_is_two_halves() -> None:
    seg = cylinder_segments(np.zeros((1, 3)), np.array([[2.0, 0.0, 0.0]]), None)
    assert seg.shape == (1, 2, 2, 3) and np.allclose(seg[0, 0, 1], [1.0, 0.0, 0.0])


def test_cylinder_sizes_from_the_machine_file() -> None:
    sizes = cylinder_geometry(bundled_path("urdf", "es850zt.machine.toml").read_bytes())
    assert set(sizes) == {"boom", "arm", "bucket"}
    boom = sizes["boom"]  # 110/60 mm, 850 mm stroke, 1280 mm closed
    assert (boom.bore, boom.rod, boom.stroke, boom.min_length) == \
        pytest.approx((BOOM.bore, BOOM.rod, BOOM.stroke, BOOM.min_length))
    assert sizes["bucket"].stroke == pytest.approx(0.680)
    assert all(s.piston_offset > 0 for s in sizes.values())


def test_the_runs_machine_overrides_resize_the_drawn_cylinders() -> None:
    """parameter_overrides.json's machine entries on top of the attached file's sizes."""
    text = bundled_path("urdf", "es850zt.machine.toml").read_bytes()
    sizes = cylinder_geometry(text, {"cylinders": {"boom": {"bore": "120 mm"}}})
    assert sizes["boom"].bore == pytest.approx(0.120, rel=1e-15)
    assert sizes["boom"].rod == pytest.approx(BOOM.rod)
    assert sizes["arm"] == cylinder_geometry(text)["arm"]


def test_the_soil_section_turns_with_the_swing() -> None:
    """The profile runs forward from the swing axis in the working plane: at 90 deg of
    swing a point 5 m forward, 0.45 m to the side is drawn at (-0.45, 5)."""
    from twin.results import TimeSeries  # noqa: PLC0415

    joints = TimeSeries(np.array([0.0, 2.0]))
    joints.add("q_swing_rad", [0.0, np.pi], "rad")
    assert swing_at({"/joints": joints}, np.array([1.0]))[0] == pytest.approx(np.pi / 2)
    assert list(swing_at({}, np.array([1.0, 2.0]))) == [0.0, 0.0]
    point = np.array([5.0, 0.45, -0.2]) @ swing_turn(np.pi / 2).T
    assert point == pytest.approx([-0.45, 5.0, -0.2], abs=1e-15)


def test_soil_section_fills_the_area_under_the_profile() -> None:
    x = np.linspace(0.5, 9.0, 200)
    z = np.where((x > 4.5) & (x < 5.5), -0.5, 0.0)
    profile = np.stack([x, np.zeros_like(x), z], axis=1)
    tri = section_triangles(profile, -1.5, 0.45)
    assert tri.shape == (6 * 199, 3) and np.all(tri[:, 1] == 0.45)
    a, b, c = tri[0::3], tri[1::3], tri[2::3]
    area = 0.5 * np.abs(np.cross(b - a, c - a)[:, 1]).sum()
    assert area == pytest.approx(np.trapezoid(z + 1.5, x), rel=1e-12)


def test_force_arrow_scale_is_round_and_ignores_spikes() -> None:
    assert [nice_ceil(v) for v in (1.0, 1.5, 2.0, 2.01, 7.0, 0.0009, 31.4e3)] == \
        pytest.approx([1.0, 2.0, 2.0, 5.0, 10.0, 0.001, 50e3])
    with pytest.raises(ValueError):
        nice_ceil(0.0)
    forces = np.concatenate([np.zeros(50), np.full(99, 30e3), [190e3]])
    # 95th percentile of the non-zero forces 30 kN / 2.5 = 12 kN -> 1 m = 20 kN: the
    # typical force is drawn 1.5 m long, the one-sample spike 9.5 m
    assert arrow_force(forces) == pytest.approx(20e3)
    assert arrow_force(np.zeros(10)) == 0.0


def test_machine_view_title_gives_the_colour_scale() -> None:
    assert machine_title(339.4e5) == "machine (cylinder pressure: blue 0 to red 339 bar)"
    assert machine_title(0.0) == "machine"


def test_measured_pump_pressure_joins_both_views_of_the_simulated_one(tmp_path) -> None:
    from twin.viz.field import load_field, match_field

    plan = plan_series({t: _Info(s) for t, s in demo_topics().items() if t != TERRAIN})
    csv = tmp_path / "field.csv"
    csv.write_text("time_s,p_pump_bar\n0.0,100\n0.1,110\n")
    overlays = match_field(plan, load_field(csv))
    assert [(o.entity, o.beside) for o in overlays] == [("plots/pump/p_s_bar/field", True)]
    shown_in = [v.title for tab in plan.tabs for v in tab.views
                if "plots/pump/p_s_bar/field" in v.extra_entities]
    assert shown_in == ["pump [bar]", "pump [bar]"]  # the overview's and the pump tab's


def test_the_plan_on_operator_has_views_of_its_own() -> None:
    """Planned lengths, planned tip and tip error each in a view (a tip error of
    centimetres would be flat beside lengths of metres); the pilot pressures as before."""
    from twin.io import topics as tp

    spec = tp.operator_topic(["boom", "arm", "bucket", "swing"], planned=["boom", "arm"],
                             swing_planned=True, tip_planned=True)
    plan = plan_series({tp.OPERATOR: _Info(spec)})
    views = {v.title: [c.label for c in v.channels] for v in _tab(plan, "operator").views}
    assert views == {
        "operator [bar]": [f"p_pilot_{s}_{p}_bar" for s in ("boom", "arm", "bucket", "swing")
                           for p in "ab"],
        "operator [rpm]": ["engine_speed_cmd_rpm"],
        "operator planned lengths [mm]": ["l_plan_boom_mm", "l_plan_arm_mm"],
        "operator [deg]": ["swing_plan_deg"],
        "operator planned tip [mm]": ["tip_plan_x_mm", "tip_plan_z_mm"],
        "operator tip error [mm]": ["tip_error_mm"]}
