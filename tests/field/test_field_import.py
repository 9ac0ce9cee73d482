"""Field-log import: units from headers, every edge case handled AND reported (exact tests)."""

import json
import math

import numpy as np
import pytest

from twin import units
from twin.errors import TwinInputError
from twin.io.field import (
    ImportReport,
    clipped_mask,
    load_mapping,
    parse_column,
    read_field_log,
    write_field_mcap,
)

HEADER = "time_s,engine_speed_rpm,p_pump_bar,p_ls_bar,swash_deg,q_pump_lpm,pilot_bucket_a_bar," \
         "p_boom_ext_bar,p_boom_ret_bar"


def write(tmp_path, text, name="log.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def clean_rows(n=20, dt=0.01):
    """n rows of the documented ES 850 column set, all channels varying."""
    rows = []
    for i in range(n):
        rows.append(f"{i * dt:.3f},{1000 + i},{100 + i},{80 + i},{10 + 0.1 * i},{60 + i},"
                    f"{5 + 0.5 * i},{50 + i},{20 + i}")
    return rows


def test_clean_log_has_no_issues_and_is_si(tmp_path):
    log = read_field_log(write(tmp_path, "\n".join([HEADER, *clean_rows()]) + "\n"))
    assert log.report.issues == []
    assert log.report.samples == 20 and log.report.rows_read == 20
    assert log.names == ["engine_speed", "p_pump", "p_ls", "swash", "q_pump", "pilot_bucket_a",
                         "p_boom_ext", "p_boom_ret"]
    # first row by hand: 1000 r/min = 104.7198 rad/s, 100 bar = 1e7 Pa, 10 deg = 0.174533 rad,
    # 60 l/min = 1e-3 m3/s
    assert log.values("engine_speed")[0] == pytest.approx(1000 * 2 * math.pi / 60, rel=1e-12)
    assert log.values("p_pump")[0] == pytest.approx(1e7, rel=1e-12)
    assert log.values("swash")[0] == pytest.approx(math.radians(10), rel=1e-12)
    assert log.values("q_pump")[0] == pytest.approx(1e-3, rel=1e-12)
    assert log.unit("p_pump") == "Pa" and log.unit("engine_speed") == "rad/s"
    assert log.raw_columns["q_pump"] == "q_pump_lpm" and log.raw_units["q_pump"] == "l/min"
    assert log.report.dt_median_s == pytest.approx(0.01)


@pytest.mark.parametrize(("header", "name", "unit", "value_si"), [
    ("p_x_bar", "p_x", "bar", 1e5),
    ("p_x_MPa", "p_x", "MPa", 1e6),
    ("p_x_psi", "p_x", "psi", 6894.757293168),
    ("p_x_kPa", "p_x", "kPa", 1e3),
    ("q_x_lpm", "q_x", "l/min", 1e-3 / 60),
    ("q_x_l_min", "q_x", "l/min", 1e-3 / 60),
    ("q_x [l/min]", "q_x", "l/min", 1e-3 / 60),
    ("a_x_deg", "a_x", "deg", math.pi / 180),
    ("a_x_rad", "a_x", "rad", 1.0),
    ("n_x_rpm", "n_x", "rpm", 2 * math.pi / 60),
    ("n_x_r_min", "n_x", "r/min", 2 * math.pi / 60),
    ("n_x [r/min]", "n_x", "r/min", 2 * math.pi / 60),
    ("n_x (1/min)", "n_x", "r/min", 2 * math.pi / 60),
    ("u_x_pct", "u_x", "%", 0.01),
    ("u_x [%]", "u_x", "%", 0.01),
    ("t_x_s", "t_x", "s", 1.0),
    ("t_x_ms", "t_x", "ms", 1e-3),
    ("x_x_mm", "x_x", "mm", 1e-3),
    ("x_x_m", "x_x", "m", 1.0),
    ("Pump P [MPa]", "pump_p", "MPa", 1e6),
    ("fill_m3", "fill", "m3", 1.0),  # a twin run log's field: import failed on it
])
def test_units_parsed_from_headers(header, name, unit, value_si):
    got_name, got_unit = parse_column(header)
    assert (got_name, got_unit) == (name, unit)
    assert units.to_si(1.0, got_unit) == pytest.approx(value_si, rel=1e-12)


def test_time_in_milliseconds(tmp_path):
    log = read_field_log(write(tmp_path, "time_ms,p_pump_bar\n0,1\n10,2\n20,3\n"))
    assert log.time.tolist() == pytest.approx([0.0, 0.01, 0.02])


def test_non_uniform_sampling_is_reported_and_kept(tmp_path):
    # intervals 10, 10, 13, 10, 7 ms: rows (file lines) 5 and 7 end irregular intervals
    text = "time_s,p_pump_bar\n0,1\n0.010,2\n0.020,3\n0.033,4\n0.043,5\n0.050,6\n"
    log = read_field_log(write(tmp_path, text))
    (issue,) = log.report.of("irregular")
    assert issue.count == 2 and issue.rows == [5, 7]
    assert log.time.size == 6 and log.report.dt_min_s == pytest.approx(0.007)
    assert log.gaps == []


def test_gap_is_reported_and_not_bridged(tmp_path):
    rows = [f"{i * 0.01:.2f},{i}" for i in range(10)] + [f"{1 + i * 0.01:.2f},{i}"
                                                          for i in range(10)]
    log = read_field_log(write(tmp_path, "time_s,p_pump_bar\n" + "\n".join(rows) + "\n"))
    (issue,) = log.report.of("gap")
    assert issue.rows == [12]  # line of the first sample after the gap (header = line 1)
    assert log.gaps == [(pytest.approx(0.09), pytest.approx(1.0))]
    assert log.max_interval == pytest.approx(0.05)  # 5 median intervals
    assert log.time.size == 20


def test_nan_and_empty_values_are_reported_and_kept_as_nan(tmp_path):
    text = "time_s,p_pump_bar,swash_deg\n0,1,1\n0.01,,2\n0.02,NaN,3\n0.03,4,nan\n0.04,5,5\n"
    log = read_field_log(write(tmp_path, text))
    assert log.report.of("nan", "p_pump")[0].rows == [3, 4]
    assert log.report.of("nan", "swash")[0].rows == [5]
    assert np.isnan(log.values("p_pump")[1:3]).all()
    assert log.valid("p_pump").tolist() == [True, False, False, True, True]
    t, y = log.signal("p_pump")
    assert t.tolist() == pytest.approx([0, 0.03, 0.04])


def test_non_numeric_values_are_reported(tmp_path):
    text = "time_s,p_pump_bar\n0,1\n0.01,ERR\n0.02,3\n"
    log = read_field_log(write(tmp_path, text))
    (issue,) = log.report.of("non_numeric")
    assert issue.channel == "p_pump" and issue.rows == [3]
    assert log.report.of("nan") == []  # counted once, as non-numeric
    assert math.isnan(log.values("p_pump")[1])


def test_duplicated_time_stamps_first_kept_and_reported(tmp_path):
    text = "time_s,p_pump_bar\n0,1\n0.01,2\n0.01,99\n0.02,3\n"
    log = read_field_log(write(tmp_path, text))
    (issue,) = log.report.of("duplicate_time")
    assert issue.rows == [4]
    assert log.time.tolist() == pytest.approx([0, 0.01, 0.02])
    assert log.values("p_pump").tolist() == pytest.approx([1e5, 2e5, 3e5])
    assert log.report.samples == 3 and log.report.rows_read == 4


def test_non_monotonic_time_stamps_sorted_and_reported(tmp_path):
    text = "time_s,p_pump_bar\n0,1\n0.02,3\n0.01,2\n0.03,4\n"
    log = read_field_log(write(tmp_path, text))
    (issue,) = log.report.of("non_monotonic")
    assert issue.rows == [4]
    assert log.time.tolist() == pytest.approx([0, 0.01, 0.02, 0.03])
    assert log.values("p_pump").tolist() == pytest.approx([1e5, 2e5, 3e5, 4e5])


def test_rows_without_time_reported(tmp_path):
    text = "time_s,p_pump_bar\n0,1\n,2\n0.02,3\n"
    log = read_field_log(write(tmp_path, text))
    assert log.report.of("no_time")[0].rows == [3]
    assert log.time.size == 2


def test_short_and_long_rows_reported(tmp_path):
    text = "time_s,p_pump_bar,swash_deg\n0,1,1\n0.01,2\n0.02,3,3,7\n0.03,4,4\n"
    log = read_field_log(write(tmp_path, text))
    assert log.report.of("short_row")[0].rows == [3]
    assert log.report.of("long_row")[0].rows == [4]
    assert math.isnan(log.values("swash")[1])
    assert log.values("swash")[2] == pytest.approx(math.radians(3))


def test_clipped_sensor_flagged_not_dropped(tmp_path):
    values = [100, 150, 200, 250, 250, 250, 250, 250, 250, 200, 150, 0, 0, 0, 0, 0, 0, 100]
    rows = [f"{i * 0.01:.2f},{v}" for i, v in enumerate(values)]
    log = read_field_log(write(tmp_path, "time_s,p_pump_bar\n" + "\n".join(rows) + "\n"))
    (issue,) = log.report.of("clipped", "p_pump")
    assert issue.rows == [5, 6, 7, 8, 9, 10]  # the six samples at 250 bar
    assert "250 bar" in issue.detail
    # zeros are a sensor at rest, not a rail: not flagged
    assert log.valid("p_pump").tolist() == [True] * 3 + [False] * 6 + [True] * 9
    assert log.values("p_pump").size == len(values)  # kept


def test_clipped_mask_short_runs_and_declared_rail():
    y = np.array([1.0, 5, 5, 5, 5, 2, 5, 5, 1])
    assert not clipped_mask(y).any()  # longest run at the top is 4 < 5 samples
    y = np.array([1.0, 2, 3.999, 4, 4.001, 4, 4, 3, 2])
    assert clipped_mask(y, rail=(0.0, 4.0)).tolist() == [False] * 2 + [True] * 5 + [False] * 2
    assert not clipped_mask(np.full(10, 7.0)).any()  # constant channel: no rail


def test_missing_expected_channels_reported(tmp_path):
    log = read_field_log(write(tmp_path, "time_s,p_pump_bar\n0,1\n0.01,2\n"))
    (issue,) = log.report.of("missing_channel")
    assert issue.count == 7
    for name in ("engine_speed", "p_ls", "swash", "q_pump", "pilot_bucket_a", "p_boom_ext",
                 "p_boom_ret"):
        assert name in issue.detail
    with pytest.raises(TwinInputError, match="no channel 'swash'"):
        log.values("swash")


def test_empty_and_unknown_channels_reported(tmp_path):
    text = "time_s,p_pump_bar,oil_temp_degC\n0,1,\n0.01,2,\n"
    log = read_field_log(write(tmp_path, text))
    assert log.report.of("empty_channel", "oil_temp")[0].count == 1
    assert log.report.of("unknown_channel", "oil_temp")[0].count == 1


def test_report_lists_every_issue_kind(tmp_path):
    """One log with every edge case: the report counts each, with rows, in text and JSON."""
    text = ("# logger export\n"
            "time_s,p_pump_bar,swash_deg,junk_bar\n"
            "0.00,20,5,1\n"          # line 3
            "0.01,,5,1\n"            # 4: nan
            "0.02,25,abc,1\n"        # 5: non-numeric
            "0.02,25,5,1\n"          # 6: duplicate time
            "0.015,25,5,1\n"         # 7: out of order
            + "".join(f"0.0{3 + i},250,5,1\n" for i in range(5))  # 8-12: clipped at 250
            + "0.20,30,5,1\n"        # 13: after a gap
            ",30,5,1\n"              # 14: no time
            "0.21,30\n")             # 15: short row
    log = read_field_log(write(tmp_path, text))
    counts = log.report.counts()
    assert counts == {"short_row": 1, "non_numeric": 1, "no_time": 1, "non_monotonic": 1,
                      "duplicate_time": 1, "gap": 1, "irregular": 2, "nan": 3, "clipped": 5,
                      "missing_channel": 6, "unknown_channel": 1}
    text_lines = "\n".join(log.report.lines())
    for kind in counts:
        assert kind in text_lines
    assert "rows 8, 9, 10, 11, 12" in text_lines
    as_json = json.loads(json.dumps(log.report.to_dict()))
    assert as_json["counts"] == counts
    assert set(ImportReport.KINDS) >= set(counts)


MAPPING = """
[columns]
"Zeit [ms]" = "time"
"Pump P [MPa]" = "p_pump"
"LS" = "p_ls_bar"
"Swash" = { channel = "swash", unit = "deg" }
"Drehzahl (1/min)" = "engine_speed"
"P Boom A" = { channel = "p_boom_ext", unit = "bar", range = [0, 400] }

[format]
delimiter = ";"
decimal = ","
"""


def test_mapping_file_for_another_logger(tmp_path):
    mapping = write(tmp_path, MAPPING, "map.toml")
    text = ("Zeit [ms];Pump P [MPa];LS;Swash;Drehzahl (1/min);P Boom A;Kommentar\n"
            + "".join(f"{i * 10};{10 + i},5;{80 + i};12,5;1500;{min(100 * i, 400)};ok\n"
                      for i in range(12)))
    log = read_field_log(write(tmp_path, text), mapping)
    assert log.time[1] == pytest.approx(0.01)
    assert log.values("p_pump")[0] == pytest.approx(10.5e6)  # 10,5 MPa
    assert log.values("p_ls")[0] == pytest.approx(80e5)
    assert log.values("swash")[0] == pytest.approx(math.radians(12.5))
    assert log.values("engine_speed")[0] == pytest.approx(1500 * math.pi / 30)
    assert log.raw_columns["p_pump"] == "Pump P [MPa]"
    (ignored,) = log.report.of("ignored_column")
    assert "'Kommentar'" in ignored.detail
    # declared full scale 400 bar: rows 6..13 (i = 4..11) sit at the rail
    assert log.report.of("clipped", "p_boom_ext")[0].rows == list(range(6, 14))


def test_mapping_errors_name_file_and_entry(tmp_path):
    bad = write(tmp_path, '[columns]\n"A" = { channel = "p_pump", unit = "furlong" }\n', "m.toml")
    with pytest.raises(TwinInputError, match=r"m\.toml: columns\.'A': unit 'furlong'"):
        load_mapping(bad)
    with pytest.raises(TwinInputError, match="no \\[columns\\]"):
        load_mapping(write(tmp_path, "[format]\ndecimal = ','\n", "e.toml"))


def test_mapping_that_is_a_directory_is_one_line(tmp_path):
    """IsADirectoryError traceback in import, compare and replay."""
    with pytest.raises(TwinInputError, match=r"is a directory \(expected a TOML file\)"):
        load_mapping(tmp_path)


@pytest.mark.parametrize("rail", ["[0, inf]", "[0, nan]", "[-inf, 400]", "[0, true]"])
def test_mapping_range_must_be_finite(tmp_path, rail):
    """[0, inf] flagged every sample as clipped; [0, nan] none."""
    path = write(tmp_path, f'[columns]\n"P" = {{ channel = "p_pump", unit = "bar", '
                           f'range = {rail} }}\n', "m.toml")
    with pytest.raises(TwinInputError, match=r"columns\.'P': range .*finite numbers"):
        load_mapping(path)


def test_mapping_unit_must_agree_with_the_column_brackets(tmp_path):
    """``"Zeit [ms]" = "time_s"`` read milliseconds as seconds: t 1000 times too long."""
    text = "Zeit [ms];Q [l/min]\n" + "".join(f"{i * 10};{i}\n" for i in range(5))
    log = write(tmp_path, text)
    bad = write(tmp_path, '[columns]\n"Zeit [ms]" = "time_s"\n"Q [l/min]" = "q_pump"\n',
                "bad.toml")
    with pytest.raises(TwinInputError) as err:
        read_field_log(log, bad)
    assert err.value.one_line() == (
        f"{log}: column 'Zeit [ms]': the column name says 'ms', the mapping {bad} says 's' "
        "(expected the unit of the column's brackets, or no unit in the mapping entry)")
    # the same scale spelt differently is no disagreement; brackets without a unit neither
    good = write(tmp_path, '[columns]\n"Zeit [ms]" = { channel = "time", unit = "ms" }\n'
                           '"Q [l/min]" = "q_pump_lpm"\n', "good.toml")
    assert read_field_log(log, good).time[1] == pytest.approx(0.01)
    log2 = write(tmp_path, "t [s];P (front)\n0;1\n0.1;2\n", "log2.csv")
    mapping2 = write(tmp_path, '[columns]\n"t [s]" = "time"\n"P (front)" = "p_pump_bar"\n',
                     "m2.toml")
    assert read_field_log(log2, mapping2).values("p_pump")[1] == pytest.approx(2e5)


def test_log_with_only_a_time_column_is_refused(tmp_path):
    """It imported with exit 0 and wrote an MCAP without topics."""
    with pytest.raises(TwinInputError, match="no data column, only the time"):
        read_field_log(write(tmp_path, "time_s\n0\n0.01\n0.02\n"))
    log = write(tmp_path, "t [s];P [bar]\n0;1\n0.1;2\n", "log2.csv")
    only_time = write(tmp_path, '[columns]\n"t [s]" = "time"\n', "m.toml")
    with pytest.raises(TwinInputError, match="no data column mapped in .*m.toml"):
        read_field_log(log, only_time)


def test_wrong_dimension_for_canonical_channel_refused(tmp_path):
    with pytest.raises(TwinInputError, match="p_pump_deg.*angle, p_pump is a pressure"):
        read_field_log(write(tmp_path, "time_s,p_pump_deg\n0,1\n0.01,2\n"))


def test_interpolator_for_replay(tmp_path):
    text = "time_s,pilot_bucket_a_bar,engine_speed_rpm\n0,0,1000\n1,10,1000\n2,,1000\n3,30,1000\n"
    log = read_field_log(write(tmp_path, text))
    pilot = log.interpolator("pilot_bucket_a")
    assert pilot(0.5) == pytest.approx(5e5)
    assert pilot(2.0) == pytest.approx(20e5)  # NaN sample skipped, neighbours interpolated
    assert pilot(9.0) == pytest.approx(30e5)  # end value held
    assert log.interpolator("engine_speed")(np.array([0.2, 2.5])).tolist() == pytest.approx(
        [1000 * math.pi / 30] * 2)


def test_mcap_round_trip_keeps_everything(tmp_path):
    text = "\n".join([HEADER, *clean_rows(30)]) + "\n"
    log = read_field_log(write(tmp_path, text.replace("0.120,1012,112", "0.120,1012,")))
    assert log.report.of("nan", "p_pump")[0].count == 1
    out = tmp_path / "field.mcap"
    counts = write_field_mcap(log, out)
    assert counts == {"/field/pump": 30, "/field/pilot": 30, "/field/cylinders": 30}
    back = read_field_log(out)
    assert back.names == log.names
    for name in log.names:
        np.testing.assert_array_equal(back.values(name), log.values(name))
        assert back.raw_columns[name] == log.raw_columns[name]
        assert back.unit(name) == log.unit(name)
    np.testing.assert_allclose(back.time, log.time, atol=1e-9)
    assert back.report.of("nan", "p_pump")[0].count == 1


def test_mcap_with_json_messages_in_column_format(tmp_path):
    from mcap.writer import Writer

    path = tmp_path / "other.mcap"
    with path.open("wb") as fh:
        w = Writer(fh)
        w.start()
        cid = w.register_channel(topic="/machine", message_encoding="json", schema_id=0)
        for i in range(5):
            msg = {"p_pump_bar": 100 + i, "swash_deg": 10.0}
            w.add_message(cid, log_time=i * 10_000_000, data=json.dumps(msg).encode(),
                          publish_time=i * 10_000_000)
        w.finish()
    log = read_field_log(path)
    assert log.time.tolist() == pytest.approx([0, 0.01, 0.02, 0.03, 0.04])
    assert log.values("p_pump").tolist() == pytest.approx([1e7 + 1e5 * i for i in range(5)])


def test_mcap_round_trip_keeps_flags_from_a_declared_rail(tmp_path):
    mapping = write(tmp_path, '[columns]\n"t [s]" = "time"\n'
                              '"P" = { channel = "p_pump", unit = "bar", range = [0, 100] }\n',
                    "map.toml")
    values = [10, 50, 99.95, 99.97, 99.96, 99.98, 99.99, 60, 20]  # within 0.1 % of 100 bar
    text = "t [s],P\n" + "".join(f"{i * 0.01:.2f},{v}\n" for i, v in enumerate(values))
    log = read_field_log(write(tmp_path, text), mapping)
    assert log.valid("p_pump").tolist() == [True, True] + [False] * 5 + [True, True]
    write_field_mcap(log, tmp_path / "f.mcap")
    back = read_field_log(tmp_path / "f.mcap")
    assert back.valid("p_pump").tolist() == log.valid("p_pump").tolist()
    assert back.report.of("clipped", "p_pump")[0].rows == [3, 4, 5, 6, 7]  # sample indices


def test_infinite_values_become_nan_and_odd_names_are_identifiers(tmp_path):
    log = read_field_log(write(tmp_path, "time_s,p_pump_bar,2nd_sensor_bar\n0,inf,1\n0.01,2,1\n"))
    assert math.isnan(log.values("p_pump")[0])
    assert log.report.of("nan", "p_pump")[0].rows == [2]
    assert "c_2nd_sensor" in log.names
    write_field_mcap(log, tmp_path / "o.mcap")  # a valid protobuf field name
    assert read_field_log(tmp_path / "o.mcap").names == log.names
