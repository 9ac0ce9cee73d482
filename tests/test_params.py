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


def test_pump_leak_diameter_has_a_maximum(tmp_path):
    """A 700 mm leakage orifice was accepted: there was no maximum."""
    from twin.hydraulics.pump import load_pump
    from twin.resources import data_path

    text = data_path("mvp60.toml").read_text()
    old = "leak_diameter = { value = 0.7,"
    assert old in text
    path = write(tmp_path, text.replace(old, "leak_diameter = { value = 700,"))
    with pytest.raises(TwinInputError, match=r"pump.leak_diameter: value 700 mm is above the "
                                             r"maximum \(expected <= 3 mm\)"):
        load_pump(path)
    load_pump(write(tmp_path, text.replace(old, "leak_diameter = { value = 3,")))
