"""``twin.sweep``: the --set values, the grid and the paired lists, the case documents."""

import pytest

from twin.errors import TwinInputError
from twin.sweep import (
    MAX_CASES,
    Axis,
    expand,
    log_name,
    override_texts,
    parse_axis,
    with_values,
)


def test_values_are_toml_scalars_and_a_bare_word_is_a_string():
    axis = parse_axis("soil.type=clay, 'dense_sand' ,\"a,b\"")
    assert axis.key == "soil.type" and axis.values == ("clay", "dense_sand", "a,b")
    assert parse_axis("engine.speed_rpm=1000,1500.5,2e3").values == (1000, 1500.5, 2000.0)
    assert parse_axis("x=true").values == (True,)
    # a word in another script was "cannot read the value" without quotes
    assert parse_axis("meta.name=Grüße,ёлка").values == ("Grüße", "ёлка")


def test_a_number_with_any_unit_is_a_quantity_for_the_override_to_check():
    """``17 °`` (a unit of twin.units) was refused as "cannot read the value", and so was
    ``-0.2 µm``, whose problem is the unit (the override says so)."""
    axis = parse_axis("circuit.pump_overrides.pump.swash_max=17 °,40 °C,-0.2 µm,2 1/s")
    assert axis.values == ("17 °", "40 °C", "-0.2 µm", "2 1/s")


def test_a_parameter_file_name_is_a_string_without_quotes():
    """``--set circuit.swing_drive=my_drive.toml`` was "cannot read the value" (the dot): a
    file a scenario field names needed TOML quotes on the command line."""
    axis = parse_axis("circuit.swing_drive=my_drive.toml,../sets/swing-2.toml,bundled")
    assert axis.values == ("my_drive.toml", "../sets/swing-2.toml", "bundled")
    assert override_texts({"circuit.pump": "sets/mvp60.toml"}) == {
        "circuit.pump": "sets/mvp60.toml"}


def test_a_path_is_a_string_without_quotes():
    """``--set engine.params=/some/dir`` was "cannot read the value": a path that does not
    end in .toml is a string too, for the field's file reader to check."""
    axis = parse_axis("engine.params=/some/dir,sets/mvp60,~/x,./y/")
    assert axis.values == ("/some/dir", "sets/mvp60", "~/x", "./y/")
    with pytest.raises(TwinInputError, match="cannot read the value '1/2'"):
        parse_axis("engine.speed_rpm=1/2")  # a fraction, not a path


@pytest.mark.parametrize("text,says", [
    ("engine.speed_rpm", "needs KEY=V1,V2"),
    ("=1,2", "needs KEY=V1,V2"),
    ("engine.speed_rpm=", "no values"),
    ("engine.speed_rpm=1,,2", "empty value"),
    ("engine.speed_rpm=1e", "cannot read the value '1e'"),
    ("engine..speed_rpm=1", "bad field path"),
    ("operator.via[0].t_s=1", "bad field path 'operator.via[0].t_s': via points are numbered "
                              "from 1 (expected operator.via[1].t_s for the first)"),
    ("operator.valve[00].time_s=1", "valve tables are numbered from 1 (expected "
                                    "operator.valve[1].time_s for the first)"),
    ("x=[1, 2]", "cannot read"),  # the comma splits it: not one value
    ("x={a = 1}", "not a single value"),
    # both were "cannot read the value": say what is wrong
    ("circuit.pump_overrides.fc.preload_shift=nan mm", "'nan mm': nan is not finite"),
    ("circuit.pump_overrides.fc.preload_shift=-0.2mm",
     "'-0.2mm' has no space between the number and its unit (expected \"-0.2 mm\""),
    ("circuit.pump_overrides.fc.preload_shift=\u22120.2 mm",
     "starts with a typographic minus (U+2212) (expected the ASCII minus: -0.2 mm)"),
])
def test_bad_set_texts_are_one_line_naming_the_set(text, says):
    with pytest.raises(TwinInputError) as err:
        parse_axis(text)
    assert says in str(err.value) and f"--set {text}" in str(err.value)


def test_the_grid_is_the_cartesian_product_last_key_fastest():
    cases = expand([Axis("a", (1, 2), ("1", "2")), Axis("b", ("x", "y", "z"), ("x", "y", "z"))])
    assert [v for v, _ in cases] == [{"a": 1, "b": "x"}, {"a": 1, "b": "y"}, {"a": 1, "b": "z"},
                                     {"a": 2, "b": "x"}, {"a": 2, "b": "y"}, {"a": 2, "b": "z"}]


def test_zip_pairs_the_lists_and_needs_equal_lengths():
    a, b = Axis("a", (1, 2), ("1", "2")), Axis("b", (3, 4), ("3", "4"))
    assert [v for v, _ in expand([a, b], paired=True)] == [{"a": 1, "b": 3}, {"a": 2, "b": 4}]
    with pytest.raises(TwinInputError, match=r"--zip: the lists differ in length \(a: 2, c: 1\)"):
        expand([a, Axis("c", (5,), ("5",))], paired=True)


def test_a_field_swept_twice_and_too_many_cases_are_refused():
    with pytest.raises(TwinInputError, match="--set a: the same field is swept twice"):
        expand([Axis("a", (1,), ("1",)), Axis("a", (2,), ("2",))])
    values = tuple(range(101))
    a, b = Axis("a", values, tuple(map(str, values))), Axis("b", values, tuple(map(str, values)))
    with pytest.raises(TwinInputError, match=f"10201 cases .expected at most {MAX_CASES}"):
        expand([a, b])


def test_a_case_document_is_a_copy_with_the_values_set():
    doc = {"engine": {"speed_rpm": 1000}, "operator": {"valve": [{"function": "boom"}]}}
    out = with_values(doc, {"engine.speed_rpm": 1500, "circuit.ls_bleed_mm": 0.5,
                            "operator.valve[1].function": "arm"})
    assert out == {"engine": {"speed_rpm": 1500}, "circuit": {"ls_bleed_mm": 0.5},
                   "operator": {"valve": [{"function": "arm"}]}}
    assert doc["engine"]["speed_rpm"] == 1000 and doc["operator"]["valve"][0]["function"] == "boom"


@pytest.mark.parametrize("key,says", [
    ("engine", "is a table or a list, not a single value"),
    ("operator.valve", "is a table or a list, not a single value"),
    ("operator.valve[2].function", "the scenario has 1 [[operator.valve]] entries"),
    ("engine.speed_rpm.x", "a part of the path is not a table"),
])
def test_a_path_the_document_cannot_hold_names_the_path(key, says):
    doc = {"engine": {"speed_rpm": 1000}, "operator": {"valve": [{"function": "boom"}]}}
    with pytest.raises(TwinInputError) as err:
        with_values(doc, {key: 1})
    assert err.value.field == key and says in err.value.problem


def test_log_names_carry_the_index_and_the_values():
    assert log_name(7, 3, {"engine.speed_rpm": "1500", "soil.type": "clay"}) == \
        "case-007_engine.speed_rpm=1500_soil.type=clay.mcap"
    assert log_name(0, 1, {"meta.name": "\"a b/c\""}) == "case-0_meta.name=-a-b-c-.mcap"


def test_override_values_are_typed_as_a_set_that_reads_back_as_them():
    import numpy as np

    from twin.sweep import override_texts

    values = {"a": 1500, "b": 0.75, "c": "clay", "d": "true", "e": True, "f": "dense sand",
              "g": np.float64(2.5), "h": "inf"}
    texts = override_texts(values)
    assert texts == {"a": "1500", "b": "0.75", "c": "clay", "d": '"true"', "e": "true",
                     "f": '"dense sand"', "g": "2.5", "h": '"inf"'}
    for key, text in texts.items():
        (value,) = parse_axis(f"{key}={text}").values
        assert value == values[key] and type(value) is type(values[key]) or key == "g"
