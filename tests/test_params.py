"""Parameter files: unit conversion and refusal of bad files (exact code tests)."""

import math

import pytest

from twin import units
from twin.errors import TwinInputError
from twin.params import Spec, load_params

SCHEMA = {
    "chamber.volume": Spec("volume", positive=True),
    "spool.mass": Spec("mass", positive=True),
    "area": Spec("area", kind="table", x_dim="length", monotone="nondecreasing", min=0.0),
}

GOOD = """
[meta]
title = "test"
[chamber]
volume = { value = 2, unit = "cm3", source = "thesis Table 2.1" }
[spool]
mass = { value = 11.67, unit = "g", source = "thesis Table 2.1" }
[area]
x = [0, 1, 2]
x_unit = "mm"
y = [0, 1, 3]
y_unit = "mm2"
source = "assumed: test"
"""


def write(tmp_path, text):
    p = tmp_path / "p.toml"
    p.write_text(text)
    return p


def test_units_round_trip():
    assert units.to_si(1.0, "bar") == 1e5
    assert math.isclose(units.to_si(60.0, "l/min"), 1e-3)
    assert math.isclose(units.from_si(units.to_si(17.0, "deg"), "deg"), 17.0)
    assert math.isclose(units.to_si(84.0, "cm3/r"), 84e-6 / (2 * math.pi))
    assert units.to_si(40.0, "degC") == pytest.approx(313.15)


def test_good_file_in_si(tmp_path):
    ps = load_params(write(tmp_path, GOOD), SCHEMA)
    assert ps["chamber.volume"] == pytest.approx(2e-6)
    assert ps["spool.mass"] == pytest.approx(11.67e-3)
    x, y = ps.table("area")
    assert x[-1] == pytest.approx(2e-3) and y[-1] == pytest.approx(3e-6)
    assert ps.sources["spool.mass"] == "thesis Table 2.1"
    assert len(ps.digest()) == 16


def test_with_values_replaces_values_and_sources_and_no_values_is_the_set_itself(tmp_path):
    """The loaders pass their optional values straight on (they each tested for None)."""
    ps = load_params(write(tmp_path, GOOD), SCHEMA)
    assert ps.with_values(None) is ps and ps.with_values({}) is ps
    moved = ps.with_values({"spool.mass": (0.02, "override: test")})
    assert moved["spool.mass"] == 0.02 and moved.sources["spool.mass"] == "override: test"
    assert ps["spool.mass"] == pytest.approx(11.67e-3)  # the original is unchanged
    assert moved["chamber.volume"] == ps["chamber.volume"] and moved.text == ps.text
    with pytest.raises(KeyError):
        ps.with_values({"spool.colour": (1.0, "x")})


@pytest.mark.parametrize(
    "old,new,field,words",
    [
        ('value = 2, unit = "cm3"', 'value = -2, unit = "cm3"', "chamber.volume", "not positive"),
        ('y = [0, 1, 3]', 'y = [0, 3, 1]', "area.y", "decreases"),
        ('mass = { value = 11.67, unit = "g", ', 'mass = { value = 11.67, ', "spool.mass.unit",
         "missing unit"),
        ('[spool]', '[spool]\nmas = { value = 1, unit = "g", source = "x" }', "spool.mas",
         "unknown key"),
        ('unit = "cm3"', 'unit = "bar"', "chamber.volume.unit", "is a pressure"),
        # numpy read a quoted number and a boolean as numbers (audit #10)
        ('value = 2, unit = "cm3"', 'value = "2", unit = "cm3"', "chamber.volume",
         "'2' is not a number"),
        ('value = 2, unit = "cm3"', 'value = true, unit = "cm3"', "chamber.volume",
         "True is not a number"),
        ('y = [0, 1, 3]', 'y = [0, "1", 3]', "area.y", "not a number"),
        ('y = [0, 1, 3]', 'y = [0, false, 3]', "area.y", "not a number"),
        # a key the entry does not have was ignored without a word
        ('unit = "cm3", ', 'unit = "cm3", min = 1, ', "chamber.volume.min",
         "unknown key 'min' in the entry"),
        ('y_unit = "mm2"', 'y_unit = "mm2"\nsorce = "typo"', "area.sorce", "unknown key"),
    ],
)
def test_bad_files_are_refused_with_file_field_and_expectation(tmp_path, old, new, field,
                                                                words):
    path = write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(TwinInputError) as err:
        load_params(path, SCHEMA)
    line = err.value.one_line()
    assert str(path) in line and field in line and words in line
    assert "\n" not in line
    assert err.value.expected


def test_a_parameter_given_twice_by_a_quoted_dotted_key_is_refused(tmp_path):
    """TOML holds "spool.mass" and [spool] mass as two keys: one of them was silently lost."""
    path = write(tmp_path, '"spool.mass" = { value = 5, unit = "g", source = "x" }\n' + GOOD)
    with pytest.raises(TwinInputError) as err:
        load_params(path, SCHEMA)
    assert (err.value.file, err.value.field) == (str(path), "spool.mass")
    assert err.value.problem.startswith("given twice")


def test_missing_file_and_bad_toml(tmp_path):
    with pytest.raises(TwinInputError, match="file not found"):
        load_params(tmp_path / "nope.toml", SCHEMA)
    with pytest.raises(TwinInputError, match="not valid TOML"):
        load_params(write(tmp_path, "x = = 1"), SCHEMA)


def test_a_directory_is_named_as_one(tmp_path):
    """A folder where a parameter file goes was "cannot read (Is a directory)"."""
    with pytest.raises(TwinInputError) as err:
        load_params(tmp_path, SCHEMA)
    assert str(err.value) == f"{tmp_path}: is a directory (expected a TOML file)"


def test_pump_leak_diameter_has_a_maximum(tmp_path):
    """A 700 mm leakage orifice was accepted: there was no maximum."""
    from twin.hydraulics.pump import load_pump
    from twin.resources import data_path

    text = data_path("mvp60.toml").read_text()
    old = "leak_diameter = { value = 0.7,"
    assert old in text
    path = write(tmp_path, text.replace(old, "leak_diameter = { value = 700,"))
    with pytest.raises(TwinInputError, match=r"pump.leak_diameter: value 700 mm is above the "
                                             r"maximum \(expected a value >= 0 mm and <= 3 mm"):
        load_pump(path)
    load_pump(write(tmp_path, text.replace(old, "leak_diameter = { value = 3,")))


# -- every numeric parameter of the bundled files has a plausible range ----------------------

def _bundled_schemas():
    """(file name, schema) of every bundled parameter file."""
    import tomllib

    from twin.fluid import OIL_SCHEMA
    from twin.hydraulics.cylinder import CYLINDER_SCHEMA
    from twin.hydraulics.motor import SWING_DRIVE_SCHEMA
    from twin.hydraulics.pump import PUMP_SCHEMA
    from twin.hydraulics.valve import VALVE_SCHEMA
    from twin.mechanics.machine_data import machine_data_schema
    from twin.prime_mover import SCHEMA as ENGINE_SCHEMA
    from twin.resources import bundled_path, data_path
    from twin.soil.contact import CONTACT_SCHEMA
    from twin.soil.properties import SOIL_FIELDS

    soils = [k for k in tomllib.loads(data_path("soils.toml").read_text()) if k != "meta"]
    machine = bundled_path("urdf", "es850zt.machine.toml")
    return [(data_path("mvp60.toml"), PUMP_SCHEMA), (data_path("dpx100.toml"), VALVE_SCHEMA),
            (data_path("cylinders.toml"), CYLINDER_SCHEMA), (data_path("oil.toml"), OIL_SCHEMA),
            (data_path("engine.toml"), ENGINE_SCHEMA),
            (data_path("swing_drive.toml"), SWING_DRIVE_SCHEMA),
            (data_path("soil_contact.toml"), CONTACT_SCHEMA),
            (data_path("soils.toml"), {f"{n}.{f}": spec for n in soils
                                       for f, spec in SOIL_FIELDS.items()}),
            (machine, machine_data_schema(machine))]


#: what physics bounds closer than ten times the bundled value (a factor, a fraction, an
#: angle, a property of oil or soil, the speed of a diesel)
CAPPED = {"mvp60.toml": {"pump.swash_max", "pump.leak_diameter", "swash.hold_factor",
                         "fc.cd_max", "fc.jet_angle", "pc.spring_shear_modulus"},
          "dpx100.toml": {"main_spool.cd_max", "main_spool.jet_angle",
                          "main_spool.spring_shear_modulus"},
          "oil.toml": {"oil.temperature", "oil.density", "oil.polytropic_index", "oil.p_atm"},
          "engine.toml": {"rated_speed", "droop", "anti_stall_start", "anti_stall_floor",
                          "anti_stall_min", "fuel.indicated_efficiency"},
          "soil_contact.toml": {"bucket.hold_empty_tilt", "contact.heap_angle"},
          "soils.toml": {f"{n}.{f}" for n in ("loose_sand", "dense_sand", "gravel", "loam",
                                              "clay")
                         for f in ("unit_weight", "friction_angle", "interface_friction_angle",
                                   "swell_factor")}}


def _inside(spec: Spec, v) -> bool:
    import numpy as np

    v = np.asarray(v, dtype=float)
    low = np.all(v > 0) if spec.positive else np.all(v >= spec.min)
    return bool(low and np.all(v <= spec.max))


@pytest.mark.parametrize("file, schema", _bundled_schemas(), ids=lambda v: getattr(v, "name", ""))
def test_every_bundled_parameter_has_a_range_ten_times_either_way(file, schema):
    """Parameters had a lower bound and no upper one: preload_shift = 1e30 mm diverged at
    t = 0 (exit 3) instead of being refused. Each has one now, with its reason, and a sweep
    ten times either way of the bundled value stays inside unless physics caps it."""
    ps = load_params(file, schema)
    numeric = {k: s for k, s in schema.items() if s.kind != "text" and k in ps}
    for key, spec in numeric.items():
        assert spec.max is not None and (spec.positive or spec.min is not None), key
        assert spec.why and "\n" not in spec.why, key
    y = {k: ps[k][1] if s.kind == "table" else ps[k] for k, s in numeric.items()}
    capped = {k for k, v in y.items()
              if not (_inside(numeric[k], v * 10) and _inside(numeric[k], v / 10))}
    assert capped == CAPPED.get(file.name, set())


def test_a_value_outside_its_range_names_the_range_and_why(tmp_path):
    from twin.hydraulics.pump import load_pump
    from twin.resources import data_path

    text = data_path("mvp60.toml").read_text()
    old = "preload_shift = { value = -0.114,"
    path = write(tmp_path, text.replace(old, "preload_shift = { value = 1e30,"))
    with pytest.raises(TwinInputError) as err:
        load_pump(path)
    assert err.value.one_line() == (
        f"{path}: fc.preload_shift: value 1e+30 mm is above the maximum (expected a value "
        ">= -50 mm and <= 50 mm: a position along a spool's travel of a few mm)")


def test_a_ratio_out_of_range_reads_without_a_stray_unit():
    """A ratio (unit "1") out of range read "value 1e+09 1 is above the maximum (expected a
    value > 0 1 and <= 2000 1: ...)"."""
    from twin.hydraulics.motor import SWING_DRIVE_SCHEMA
    from twin.params import parse_overrides

    with pytest.raises(TwinInputError) as err:
        parse_overrides({"motor.gear_ratio": "1e9"}, SWING_DRIVE_SCHEMA, file="s.toml",
                        field="circuit.swing_overrides")
    assert err.value.one_line().startswith(
        "s.toml: circuit.swing_overrides.motor.gear_ratio: value 1e+09 is above the maximum "
        "(expected a value > 0 and <= 2000: ")


def test_a_table_whose_x_is_in_the_wrong_unit_is_refused(tmp_path):
    # an area table's x written in m with the mm numbers (6.6 m of spool travel) passed the
    # checks of y alone; x has its range now (a spool's travel), named as the x of the key
    from twin.hydraulics.valve import load_dpx100
    from twin.resources import data_path

    text = data_path("dpx100.toml").read_text()
    start = text.index("[meter_in]")
    i = text.index('x_unit = "mm"', start)
    path = write(tmp_path, text[:i] + 'x_unit = "m"' + text[i + len('x_unit = "mm"'):])
    with pytest.raises(TwinInputError) as err:
        load_dpx100(path)
    assert err.value.field == "meter_in.area.x"
    assert "6.6 m is above the maximum" in err.value.one_line()
    assert "a position along a spool's travel" in err.value.one_line()
