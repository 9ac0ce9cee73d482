"""Scenario validation without building a model: a bad number, type or combination is
refused in one line naming the file and the field; what users write (integers for decimal
fields) is still taken."""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable
from pathlib import Path

import pytest

from twin.errors import TwinInputError
from twin.resources import bundled_path
from twin.scenario import Scenario, parse_scenario

TABLE = bundled_path("scenarios", "table-7-10-duty-cycle.toml")
DIG = bundled_path("scenarios", "dig-clay-1500rpm.toml")


def _doc(path: Path) -> dict:
    return tomllib.loads(Path(path).read_text())


def _set(section: str, key: str, value: object) -> Callable[[dict], None]:
    def edit(doc: dict) -> None:
        doc.setdefault(section, {})[key] = value
    return edit


def _boom_table(key: str, index: int, value: float) -> Callable[[dict], None]:
    def edit(doc: dict) -> None:
        doc["operator"]["valve"][0][key][index] = value
    return edit


def _second_via(key: str, value: float) -> Callable[[dict], None]:
    def edit(doc: dict) -> None:
        doc["operator"]["via"][1][key] = value
    return edit


def _arm_table_for_boom(doc: dict) -> None:
    doc["operator"]["valve"][1]["function"] = "boom"


def _via_in_valve_table(doc: dict) -> None:
    doc["operator"]["via"] = [{"t_s": 0.0, "boom_mm": 1900.0, "arm_mm": 1350.0,
                               "bucket_mm": 1150.0}]


def _valve_table_in_trajectory(doc: dict) -> None:
    doc["operator"]["valve"] = [{"function": "boom", "time_s": [0.0, 1.0],
                                 "opening_pct": [0.0, 10.0]}]


CASES = [  # (source, edit, field, words the message must hold)
    # non-finite numbers (TOML has nan and inf), audit #7, #8, #15, #18
    (TABLE, _boom_table("time_s", 1, math.nan), "operator.valve[1].time_s[2]", "finite"),
    (TABLE, _boom_table("time_s", 7, math.inf), "operator.valve[1].time_s[8]", "finite"),
    (DIG, _set("operator", "feedback_gain_1_s", math.inf), "operator.feedback_gain_1_s",
     "finite"),
    (DIG, _set("soil", "surcharge_kpa", math.inf), "soil.surcharge_kpa", "finite"),
    (DIG, _set("soil", "surcharge_kpa", 1e300), "soil.surcharge_kpa", "<= 100"),
    (DIG, _set("operator", "feedback_gain_1_s", 1e300), "operator.feedback_gain_1_s",
     "<= 100"),  # OverflowError traceback (re-audit N6)
    (TABLE, _set("initial", "swing_deg", math.nan), "initial.swing_deg", "finite"),
    (TABLE, _set("initial", "swing_deg", -math.inf), "initial.swing_deg", "finite"),
    (TABLE, _set("run", "duration_s", math.nan), "run.duration_s", "finite"),
    (DIG, _set("terrain", "ground_z_m", math.nan), "terrain.ground_z_m", "finite"),
    (DIG, _second_via("x_m", math.inf), "operator.via[2].x_m", "finite"),
    (DIG, _second_via("x_m", 1e300), "operator.via[2].x_m", "<= 100"),
    # strings and booleans for numbers (pydantic lax mode took them), audit #9
    (TABLE, _set("engine", "speed_rpm", "1000"), "engine.speed_rpm", "is not a number"),
    (TABLE, _set("engine", "speed_rpm", True), "engine.speed_rpm", "is not a number"),
    (TABLE, _set("run", "duration_s", True), "run.duration_s", "is not a number"),
    (TABLE, _set("run", "duration_s", "0.3"), "run.duration_s", "is not a number"),
    # a step so small the run never ends, a log rate that logs one sample (#11, minor)
    (TABLE, _set("run", "macro_step_ms", 1e-7), "run.macro_step_ms", ">= 0.01"),
    (TABLE, _set("run", "log_rate_hz", 1e-6), "run.log_rate_hz", ">= 1"),
    (TABLE, _set("run", "duration_s", 1e-4), "run", "shorter than one macro step"),
    # a second table for a function replaced the first; ignored via points (#13)
    (TABLE, _arm_table_for_boom, "operator", "two [[operator.valve]] tables for boom"),
    (TABLE, _via_in_valve_table, "operator", 'via: only for kind = "trajectory"'),
    (TABLE, _set("operator", "feedback_gain_1_s", 2.0), "operator", "feedback_gain_1_s"),
    (DIG, _valve_table_in_trajectory, "operator", "takes no [[operator.valve]]"),
    # the LS drain (#14) and file references
    (TABLE, _set("circuit", "ls_bleed_mm", 0.05), "circuit.ls_bleed_mm", ">= 0.1"),
    (TABLE, _set("circuit", "ls_bleed_mm", 5.0), "circuit.ls_bleed_mm", "<= 3"),
    (TABLE, _set("circuit", "pump", ""), "circuit.pump", "at least 1 character"),
]


@pytest.mark.parametrize("source,edit,field,words", CASES,
                         ids=[f"{c[2]}-{i}" for i, c in enumerate(CASES)])
def test_bad_values_are_refused_in_one_line_naming_file_and_field(source, edit, field, words):
    doc = _doc(source)
    edit(doc)
    with pytest.raises(TwinInputError) as info:
        parse_scenario(doc, "my.toml")
    line = info.value.one_line()
    assert line.startswith(f"my.toml: {field}: "), line
    assert words in line and "\n" not in line
    if words == "finite":  # nan used to be reported as 'less than or equal to 3600' (#15)
        assert "less than" not in line and "greater than" not in line


TYPE_CASES = [  # (source, edit, the line): pydantic's "Input should be a valid number" was
    # the one message without an "(expected ...)" part (user audit, round 8)
    (TABLE, _set("engine", "speed_rpm", "1500 rpm"),
     "engine.speed_rpm: '1500 rpm' is not a number (expected a number in r/min; the unit is "
     "in the key's name)"),
    (TABLE, _set("engine", "speed_rpm", True),
     "engine.speed_rpm: true is not a number (expected a number in r/min; the unit is in the "
     "key's name)"),
    (TABLE, _boom_table("time_s", 1, "1 s"),
     "operator.valve[1].time_s[2]: '1 s' is not a number (expected a number in s; the unit "
     "is in the key's name)"),
    (DIG, _set("operator", "feedback_gain_1_s", "4"),
     "operator.feedback_gain_1_s: '4' is not a number (expected a number in 1/s; the unit is "
     "in the key's name)"),
    (DIG, _set("circuit", "pump_displacement_cm3_r", "84 cc"),
     "circuit.pump_displacement_cm3_r: '84 cc' is not a number (expected a number in cm3/r; "
     "the unit is in the key's name)"),
    (TABLE, _set("run", "duration_s", math.inf),
     "run.duration_s: inf is not a finite number (expected a finite number)"),  # no unit hint
    (TABLE, _set("soil", "type", 5), "soil.type: 5 is not a string (expected a string, quoted "
                                     "in TOML)"),
]


@pytest.mark.parametrize("source,edit,line", TYPE_CASES)
def test_a_value_of_the_wrong_type_says_what_the_field_holds(source, edit, line):
    doc = _doc(source)
    edit(doc)
    with pytest.raises(TwinInputError) as info:
        parse_scenario(doc, "my.toml")
    assert info.value.one_line() == f"my.toml: {line}"


def _numbers(model: type, prefix: str = "") -> list[str]:
    """The dotted names of every number field of a scenario model, nested models too."""
    import typing  # noqa: PLC0415

    from pydantic import BaseModel  # noqa: PLC0415

    names = []
    for name, info in model.model_fields.items():
        args = [info.annotation, *typing.get_args(info.annotation)]
        args += [a for arg in args for a in typing.get_args(arg)]
        nested = [a for a in args if isinstance(a, type) and issubclass(a, BaseModel)]
        if nested:
            names += _numbers(nested[0], f"{prefix}{name}.")
        elif float in args:
            names.append(prefix + name)
    return names


def test_every_number_of_a_scenario_names_its_unit():
    from twin.scenario import key_unit  # noqa: PLC0415

    numbers = _numbers(Scenario)
    assert "engine.speed_rpm" in numbers and "operator.via.t_s" in numbers
    assert "operator.valve.opening_pct" in numbers
    assert [n for n in numbers if key_unit(n) is None] == []


def _parsed(source: Path, edit: Callable[[dict], None]) -> Scenario:
    doc = _doc(source)
    edit(doc)
    return parse_scenario(doc, "my.toml")


def test_integers_are_taken_for_decimal_fields():
    def ints(doc: dict) -> None:
        doc["run"]["duration_s"] = 13
        doc["run"]["log_rate_hz"] = 500
        doc["circuit"]["ls_bleed_mm"] = 1
        doc["operator"]["valve"][0]["time_s"] = [0, 2, 2, 7, 7, 10, 10, 13]
    sc = _parsed(TABLE, ints)
    assert sc.engine.speed_rpm == 1000.0  # written `speed_rpm = 1000` in the file
    assert (sc.run.duration_s, sc.run.log_rate_hz, sc.circuit.ls_bleed_mm) == (13.0, 500.0, 1.0)
    assert sc.operator.valve[0].time_s[1] == 2.0
    assert isinstance(sc.run.duration_s, float)


def test_ls_bleed_defaults_to_the_machine_drain():
    from twin.cosim import MACHINE_LS_BLEED  # noqa: PLC0415

    sc = _parsed(TABLE, lambda doc: None)
    assert sc.circuit.ls_bleed_mm * 1e-3 == pytest.approx(MACHINE_LS_BLEED, rel=1e-12)
    assert _parsed(TABLE, _set("circuit", "ls_bleed_mm", 0.75)).circuit.ls_bleed_mm == 0.75



def test_soil_width_and_surcharge_of_the_scenario_reach_the_contact():
    """[soil] bucket_width_m and surcharge_kpa were validated but never used (re-audit N4)."""
    import tomllib

    from twin.cosim import TwinModel
    from twin.resources import bundled_path
    from twin.scenario import parse_scenario

    path = bundled_path("scenarios", "dig-clay-1500rpm.toml")
    doc = tomllib.loads(path.read_text())
    doc["soil"]["bucket_width_m"] = 1.2
    doc["soil"]["surcharge_kpa"] = 15
    model = TwinModel.from_scenario(parse_scenario(doc, str(path)), str(path))
    bucket, params = model.contact_setup
    assert bucket.width == 1.2 and params.surface_surcharge == 15e3
    assert bucket.blade_length == 0.40  # the rest of the bucket from soil_contact.toml
