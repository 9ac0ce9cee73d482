"""A scenario's ``[circuit] pump_overrides`` / ``valve_overrides``: values replacing those of
the pump and valve files, checked as the files are, reaching the circuit, and sweepable."""

import csv
import math
import tomllib

import pytest

from twin.cli import main
from twin.errors import TwinInputError
from twin.hydraulics.compensators import crack_margin
from twin.hydraulics.pump import PUMP_SCHEMA, load_pump
from twin.hydraulics.valve import VALVE_SCHEMA, load_dpx100
from twin.params import parse_overrides
from twin.resources import bundled_path
from twin.scenario import parameter_overrides, parse_scenario

TABLE = bundled_path("scenarios", "table-7-10-duty-cycle.toml")


def _pump(entries):
    return parse_overrides(entries, PUMP_SCHEMA, file="s.toml", field="circuit.pump_overrides")


# -- the forms a value may take -------------------------------------------------------------

def test_a_value_with_its_unit_is_read_in_si_with_a_source_naming_the_scenario():
    (key, (value, source)), = _pump({"fc": {"preload_shift": "-0.2 mm"}}).items()
    assert key == "fc.preload_shift"
    assert value == pytest.approx(-0.2e-3, rel=1e-15)
    assert source == "override: circuit.pump_overrides.fc.preload_shift of s.toml"


def test_nested_dotted_and_inline_table_forms_are_the_same_value():
    nested = _pump({"fc": {"preload_shift": "-200 um"}})
    dotted = _pump({"fc.preload_shift": "-0.02 cm"})
    table = _pump({"fc": {"preload_shift": {"value": -0.2, "unit": "mm"}}})
    assert {k: v for k, (v, _) in nested.items()} == pytest.approx(
        {k: v for k, (v, _) in dotted.items()}, rel=1e-12)
    assert table["fc.preload_shift"][0] == pytest.approx(-0.2e-3, rel=1e-15)


def test_a_source_given_with_the_value_is_kept_beside_the_scenario():
    got = _pump({"fc": {"preload_shift": {"value": -0.2, "unit": "mm",
                                          "source": "bench setting of 2027-01-05"}}})
    assert got["fc.preload_shift"][1].startswith("bench setting of 2027-01-05 (override: ")


def test_a_dimensionless_value_needs_no_unit():
    got = parse_overrides({"main_spool": {"cd_max": 0.65}}, VALVE_SCHEMA, file="s.toml",
                          field="circuit.valve_overrides")
    assert got["main_spool.cd_max"][0] == 0.65


def test_a_table_is_replaced_by_an_inline_table_and_checked_like_the_file():
    area = {"x": [0.0, 2.0, 6.6], "x_unit": "mm", "y": [0.0, 5.0, 20.0], "y_unit": "mm2"}
    got = parse_overrides({"meter_in": {"area": area}}, VALVE_SCHEMA, file="s.toml",
                          field="circuit.valve_overrides")
    x, y = got["meter_in.area"][0]
    assert list(x) == pytest.approx([0.0, 2e-3, 6.6e-3], rel=1e-15)
    assert list(y) == pytest.approx([0.0, 5e-6, 20e-6], rel=1e-15)
    with pytest.raises(TwinInputError) as err:
        parse_overrides({"meter_in": {"area": {**area, "y": [0.0, 5.0, 4.0]}}}, VALVE_SCHEMA,
                        file="s.toml", field="circuit.valve_overrides")
    assert err.value.field == "circuit.valve_overrides.meter_in.area.y"
    assert "decreases at point 2" in err.value.problem


# -- refused, one line naming the scenario and the field ------------------------------------

@pytest.mark.parametrize(("entries", "field", "says"), [
    ({"fc": {"preload_shif": "-0.2 mm"}}, "fc.preload_shif", "unknown parameter"),
    ({"fc": {"preload_shift": "-0.2 bar"}}, "fc.preload_shift", "unit 'bar' is a pressure"),
    ({"fc": {"preload_shift": -0.2}}, "fc.preload_shift", "-0.2 has no unit"),
    ({"fc": {"preload_shift": "-0.2"}}, "fc.preload_shift", "has no unit"),
    ({"fc": {"preload_shift": "abc mm"}}, "fc.preload_shift", "is not a number and a unit"),
    ({"fc": {"preload_shift": "-0.2 parsec"}}, "fc.preload_shift", "unknown unit 'parsec'"),
    ({"fc": {"preload_shift": "nan mm"}}, "fc.preload_shift", "not finite"),
    ({"fc": {"preload_shift": "-0.2mm"}}, "fc.preload_shift",
     "'-0.2mm' has no space between the number and its unit"),
    ({"fc": {"preload_shift": "\u22120.2 mm"}}, "fc.preload_shift", "a typographic minus"),
    ({"fc": {"mass": "-3 g"}}, "fc.mass", "value -3 g is not positive"),
    ({"fc": 3}, "fc", "unknown parameter 'fc'"),
    ({"fc": {"mass": {"value": 20, "unit": "g", "sorce": "typo"}}}, "fc.mass.sorce",
     "unknown key 'sorce' in the entry"),
])
def test_a_bad_pump_override_is_one_line_naming_the_field(entries, field, says):
    with pytest.raises(TwinInputError) as err:
        _pump(entries)
    assert err.value.file == "s.toml"
    assert err.value.field == f"circuit.pump_overrides.{field}"
    assert says in err.value.problem
    assert "\n" not in err.value.one_line()


@pytest.mark.parametrize(("section", "key", "own_field"), [
    ("pump_overrides", "pump.displacement", "circuit.pump_displacement_cm3_r"),
    ("valve_overrides", "ls_line.bleed_diameter", "circuit.ls_bleed_mm"),
])
def test_a_value_with_its_own_scenario_field_is_pointed_there(section, key, own_field):
    """The circuit sets these from their scenario fields: an override would be lost."""
    doc = tomllib.loads(TABLE.read_text())
    group, name = key.split(".")
    doc["circuit"] = {section: {group: {name: "60 cm3/r"}}}
    with pytest.raises(TwinInputError) as err:
        parse_scenario(doc, "mine.toml")
    assert err.value.field == f"circuit.{section}.{key}"
    assert err.value.problem == "is set elsewhere"
    assert err.value.expected == own_field


def test_a_table_cannot_be_given_as_one_value():
    with pytest.raises(TwinInputError) as err:
        parse_overrides({"meter_in": {"area": "3 mm2"}}, VALVE_SCHEMA, file="s.toml",
                        field="circuit.valve_overrides")
    assert err.value.field == "circuit.valve_overrides.meter_in.area"
    assert err.value.expected == "an inline table as in the parameter file"


def test_a_scenario_is_refused_when_it_is_read_not_when_the_model_is_built():
    doc = tomllib.loads(TABLE.read_text())
    doc["circuit"] = {"valve_overrides": {"relief": {"main_setting": "300 l/min"}}}
    with pytest.raises(TwinInputError) as err:
        parse_scenario(doc, "mine.toml")
    assert (err.value.file, err.value.field) == (
        "mine.toml", "circuit.valve_overrides.relief.main_setting")


def test_an_override_given_by_set_names_the_set(capsys, tmp_path):
    rc = main(["run", str(TABLE), "--set", "circuit.pump_overrides.fc.preload_shift=-0.2 bar",
               "-o", str(tmp_path / "r.mcap")])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert "--set circuit.pump_overrides.fc.preload_shift=-0.2 bar" in err
    assert "unit 'bar' is a pressure" in err
    assert len(err.splitlines()) == 1
    assert not (tmp_path / "r.mcap").exists()


# -- the values reach the parameter sets and the physics follows ----------------------------

def test_the_loaders_apply_the_values_and_keep_everything_else():
    values = _pump({"fc": {"preload_shift": "-0.214 mm"}})
    base, moved = load_pump(), load_pump(values=values)
    assert moved.source["fc.preload_shift"] == pytest.approx(-0.214e-3, rel=1e-15)
    assert moved.source.sources["fc.preload_shift"].startswith("override: ")
    others = [k for k in base.source.values if k != "fc.preload_shift"]
    assert all(str(moved.source.values[k]) == str(base.source.values[k]) for k in others)
    assert all(moved.source.sources[k] == base.source.sources[k] for k in others)
    valve = load_dpx100(values=parse_overrides(
        {"relief": {"port_setting": "330 bar"}}, VALVE_SCHEMA, file="s", field="v"))
    assert valve.params["relief.port_setting"] == pytest.approx(330e5, rel=1e-15)


def test_backing_the_margin_screw_off_lowers_the_crack_margin_by_the_spring_rate():
    """Both FC springs are engaged where the P -> I edge cracks open (3.87 mm > 3.3 mm,
    Table 7.1), so 0.1 mm less preload lowers the margin by (k11 + k12) * 0.1 mm / A:
    (9950 + 72450) N/m * 1e-4 m / (pi/4 * 7 mm)^2 = 2.1412 bar; the springs' rounded
    engagement (eps_x) leaves 1.4e-6 of it (tolerance 1e-5)."""
    hand = (9950.0 + 72450.0) * 1e-4 / (math.pi / 4 * 7e-3 ** 2)
    base = crack_margin(load_pump().fc)
    backed_off = crack_margin(load_pump(values=_pump({"fc": {"preload_shift": "-0.214 mm"}})).fc)
    assert base - backed_off == pytest.approx(hand, rel=1e-5)


def test_the_scenario_overrides_reach_the_machine_circuit():
    from twin.cosim import machine_circuit  # noqa: PLC0415
    from twin.mechanics.machine import Machine  # noqa: PLC0415

    doc = tomllib.loads(TABLE.read_text())
    doc["circuit"] = {"pump_overrides": {"fc": {"preload_shift": "-0.214 mm"}},
                      "valve_overrides": {"relief": {"port_setting": "330 bar"}}}
    sc = parse_scenario(doc, str(TABLE))
    circuit = machine_circuit(Machine.load(), sc, compile=False)
    assert circuit.supply.model.params.source["fc.preload_shift"] == pytest.approx(-0.214e-3)
    assert circuit.valve.params["relief.port_setting"] == pytest.approx(330e5)
    assert parameter_overrides(sc).pump["fc.preload_shift"][0] == pytest.approx(-0.214e-3)


def test_a_sweep_of_the_margin_screw_moves_the_running_margin(tmp_path, capsys):
    """Table 7.10's first 2 s (the boom lowering, pump regulating): the mean FC dp follows the
    preload, by 2.06 bar per 0.1 mm measured against the 2.14 bar static estimate above
    (the regulating spool sits a little past the crack point; 10 % tolerance)."""
    out = tmp_path / "sweep.csv"
    rc = main(["sweep", str(TABLE), "--set",
               "circuit.pump_overrides.fc.preload_shift=-0.114 mm,-0.214 mm",
               "--duration-s", "2", "--workers", "1", "--compile", "never", "-o", str(out)])
    assert rc == 0, capsys.readouterr().err
    rows = list(csv.DictReader(out.open()))
    assert [r["circuit.pump_overrides.fc.preload_shift"] for r in rows] == [
        "-0.114 mm", "-0.214 mm"]
    assert all(r["status"] == "complete" for r in rows)
    shift = float(rows[0]["fc_dp_mean_bar"]) - float(rows[1]["fc_dp_mean_bar"])
    hand = (9950.0 + 72450.0) * 1e-4 / (math.pi / 4 * 7e-3 ** 2) / 1e5
    assert shift == pytest.approx(hand, rel=0.10)


def test_the_readme_cut_off_example_keeps_the_piston_area_and_lowers_the_setting():
    """README: pc.setting 230 bar with spring_force_at_setting 560.3 N. The file's area is
    609 N / 250 bar = 24.36 mm2; 560.3 N / 230 bar = 24.36 mm2 (0.01 % apart), and the spool
    lifts (609 - 560.3) N / 24.36 mm2 = 19.99 bar earlier."""
    base = load_pump().pc
    lower = load_pump(values=_pump({"pc": {"setting": {"value": 230, "unit": "bar"},
                                           "spring_force_at_setting": "560.3 N"}})).pc
    assert lower.area == pytest.approx(base.area, rel=2e-4)
    assert (base.lift_pressure() - lower.lift_pressure()) / 1e5 == pytest.approx(
        (609.0 - 560.3) / base.area / 1e5, rel=2e-4)


# -- [machine.overrides]: the machine data file (cylinder sizes) ----------------------------

def _table_with(section, entries):
    doc = tomllib.loads(TABLE.read_text())
    doc[section] = entries
    return parse_scenario(doc, str(TABLE))


def test_a_cylinder_bore_override_reaches_the_mechanics_and_the_circuit():
    """Boom cylinder 110 -> 120 mm bore: head area pi/4 * 0.12^2 = 113.1 cm2 in the machine
    and in the circuit's cylinder alike (the rest of the file unchanged)."""
    from twin.cosim import TwinModel  # noqa: PLC0415

    sc = _table_with("machine", {"overrides": {"cylinders": {"boom": {"bore": "120 mm"}}}})
    model = TwinModel.from_scenario(sc, str(TABLE), compile=False)
    boom = model.machine.cylinder_params["boom"]
    assert boom.bore == pytest.approx(0.120, rel=1e-15)
    assert boom.area_head == pytest.approx(math.pi / 4 * 0.12 ** 2, rel=1e-12)
    assert model.machine.cylinder_params["arm"].bore == pytest.approx(0.095, rel=1e-15)
    hydraulic = model.circuit.cylinders["boom"].geometry
    assert hydraulic.area_head == pytest.approx(boom.area_head, rel=1e-12)


@pytest.mark.parametrize(("entries", "field", "says"), [
    ({"cylinders": {"boom": {"bore": "120 bar"}}}, "cylinders.boom.bore", "is a pressure"),
    ({"cylinders": {"boom": {"bore": "50 mm"}}}, "cylinders.boom.bore",
     "rod 60 mm is not thinner than the bore 50 mm"),
    ({"cylinders": {"stick": {"bore": "50 mm"}}}, "cylinders.stick.bore", "unknown parameter"),
])
def test_a_bad_machine_override_names_the_scenario_and_the_field(entries, field, says):
    from twin.cosim import TwinModel  # noqa: PLC0415

    sc = _table_with("machine", {"overrides": entries})
    with pytest.raises(TwinInputError) as err:
        TwinModel.from_scenario(sc, str(TABLE), compile=False)
    assert (err.value.file, err.value.field) == (str(TABLE), f"machine.overrides.{field}")
    assert says in err.value.problem


def test_an_override_written_as_a_table_can_be_set_by_value(tmp_path, capsys):
    """A scenario's { value = 230, unit = "bar" } override is one value: --set replaces it."""
    text = TABLE.read_text() + ('\n[circuit.pump_overrides]\n'
                                'pc.setting = { value = 230, unit = "bar", source = "ours" }\n'
                                'pc.spring_force_at_setting = "560.3 N"\n')
    scenario = tmp_path / "cut.toml"
    scenario.write_text(text)
    from twin.sweep import scenario_with  # noqa: PLC0415

    sc, _ = scenario_with(scenario, ["circuit.pump_overrides.pc.setting=220 bar"])
    assert parameter_overrides(sc).pump["pc.setting"][0] == pytest.approx(220e5)


def test_an_override_given_twice_by_a_quoted_dotted_key_is_refused():
    """{"fc.preload_shift": ..., "fc": {"preload_shift": ...}} (a quoted key and the same
    key nested): the first value was silently lost."""
    with pytest.raises(TwinInputError) as err:
        _pump({"fc.preload_shift": "-0.2 mm", "fc": {"preload_shift": "-0.3 mm"}})
    assert (err.value.file, err.value.field) == ("s.toml",
                                                 "circuit.pump_overrides.fc.preload_shift")
    assert err.value.problem.startswith("given twice")


def test_a_set_replaces_an_override_written_as_a_quoted_dotted_key(tmp_path):
    scenario = tmp_path / "q.toml"
    scenario.write_text(TABLE.read_text() + '\n[circuit.pump_overrides]\n'
                                            '"fc.preload_shift" = "-0.2 mm"\n')
    from twin.sweep import scenario_with  # noqa: PLC0415

    sc, _ = scenario_with(scenario, ["circuit.pump_overrides.fc.preload_shift=-0.1 mm"])
    assert parameter_overrides(sc).pump["fc.preload_shift"][0] == pytest.approx(-0.1e-3)


def test_a_machine_override_given_by_set_names_the_set(capsys, tmp_path):
    """Machine overrides are checked when the model is built (their keys follow the machine
    file): an error there names the --set too, as a scenario check's does."""
    rc = main(["run", str(TABLE), "--set", "machine.overrides.cylinders.boom.bore=50 mm",
               "-o", str(tmp_path / "r.mcap")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert "--set machine.overrides.cylinders.boom.bore=50 mm: " in err
    assert "rod 60 mm is not thinner than the bore 50 mm" in err


def test_a_stroke_override_that_leaves_out_a_planned_length_is_blamed_for_it(capsys,
                                                                              tmp_path):
    """A short boom stroke was reported as an error of operator.via[1].boom_mm, a field
    nobody changed: the override is the cause (the point is named as what it leaves out)."""
    rc = main(["run", str(bundled_path("scenarios", "dig-clay-1500rpm.toml")), "--set",
               "machine.overrides.cylinders.boom.stroke=300 mm", "-o", str(tmp_path / "r.mcap")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert "--set machine.overrides.cylinders.boom.stroke=300 mm: " in err
    assert "leaves the boom cylinder 1280-1580 mm long, and operator.via[1] needs 1871 mm" in err
    assert not (tmp_path / "r.mcap").exists()


def test_a_min_length_override_in_the_scenario_is_blamed_for_the_initial_pose():
    from twin.cosim import TwinModel  # noqa: PLC0415

    sc = _table_with("machine", {"overrides": {"cylinders": {"boom": {"min_length": "2 m"}}}})
    with pytest.raises(TwinInputError) as err:
        TwinModel.from_scenario(sc, str(TABLE), compile=False)
    assert (err.value.file, err.value.field) == (
        str(TABLE), "machine.overrides.cylinders.boom.min_length")
    assert "and initial needs 1900 mm" in err.value.problem


def test_a_value_far_out_of_range_is_refused_before_the_run(capsys, tmp_path):
    """preload_shift = 1e30 mm had a lower bound and no upper one: the run diverged at t = 0
    (exit 3). Refused now, naming the --set, the key and the range."""
    rc = main(["run", str(TABLE), "--set", "circuit.pump_overrides.fc.preload_shift=1e30 mm",
               "-o", str(tmp_path / "r.mcap")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert err.endswith(
        "--set circuit.pump_overrides.fc.preload_shift=1e30 mm: circuit.pump_overrides."
        "fc.preload_shift: value 1e+30 mm is above the maximum (expected a value >= -50 mm "
        "and <= 50 mm: a position along a spool's travel of a few mm)")
    assert not (tmp_path / "r.mcap").exists()
