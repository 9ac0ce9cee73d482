"""`twin import` through twin.cli.main: reports, MCAP output, bad logs end in one line, exit 2."""

import json
import os

import numpy as np
import pytest
from mcap.reader import make_reader

from twin.cli import main

GOOD = ("time_s,engine_speed_rpm,p_pump_bar,p_ls_bar,swash_deg,q_pump_lpm,pilot_bucket_a_bar,"
        "p_boom_ext_bar,p_boom_ret_bar\n"
        + "".join(f"{i * 0.01:.2f},1000,{100 + i},{80 + i},{10 + i * 0.1:.1f},60,{5 + i},50,20\n"
                  for i in range(10))
        + "0.50,1000,150,130,12,60,15,50,20\n")  # a gap: reported


def snapshot(path):
    st = os.stat(path)
    return path.read_bytes(), st.st_mtime_ns, st.st_size


def test_import_prints_report_and_writes_mcap(tmp_path, capsys):
    src = tmp_path / "field.csv"
    src.write_text(GOOD)
    before = snapshot(src)
    out = tmp_path / "field.mcap"
    assert main(["import", str(src), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "11 samples" in text and "gap: 1" in text and "rows 12" in text
    assert "wrote" in text and "/field/pump (11)" in text
    assert snapshot(src) == before
    with out.open("rb") as fh:  # the plain mcap reader, not twin's
        reader = make_reader(fh)
        summary = reader.get_summary()
        topics = {ch.topic for ch in summary.channels.values()}
        attachments = {a.name: a.data for a in reader.iter_attachments()}
    assert {"/field/pump", "/field/pilot", "/field/cylinders"} <= topics
    assert attachments["field.csv"] == GOOD.encode()


def test_import_json_report(tmp_path, capsys):
    src = tmp_path / "field.csv"
    src.write_text(GOOD)
    assert main(["import", str(src), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["counts"] == {"gap": 1}
    assert data["issues"][0]["rows"] == [12]
    assert data["channels"]["p_pump"] == "p_pump_bar"


def test_import_keeps_an_existing_output(tmp_path, capsys):
    src = tmp_path / "field.csv"
    src.write_text(GOOD)
    out = tmp_path / "old.mcap"
    out.write_bytes(b"precious")
    assert main(["import", str(src), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "output exists" in err[0]
    assert out.read_bytes() == b"precious"
    assert main(["import", str(src), "-o", str(src)]) == 2
    assert "overwrite the input" in capsys.readouterr().err
    assert src.read_text() == GOOD
    assert main(["import", str(src), "-o", str(out), "--force"]) == 0
    assert out.read_bytes().startswith(b"\x89MCAP0\r\n")


def test_import_onto_a_directory_or_into_a_missing_folder(tmp_path, capsys):
    """Audit #20: ``-o d.mcap --force`` onto a directory crashed in os.replace."""
    src = tmp_path / "field.csv"
    src.write_text(GOOD)
    (tmp_path / "d.mcap").mkdir()
    for out, force, words in [("d.mcap", "--force", "d.mcap: -o: is a directory"),
                              ("d.mcap", None, "d.mcap: -o: is a directory"),
                              ("nodir/f.mcap", None, "nodir: -o: folder does not exist")]:
        argv = ["import", str(src), "-o", str(tmp_path / out)] + ([force] if force else [])
        assert main(argv) == 2
        captured = capsys.readouterr()
        lines = captured.err.strip().splitlines()
        assert len(lines) == 1 and "Traceback" not in captured.err, captured.err
        assert words in lines[0] and captured.out == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.mcap", "field.csv"]
    assert not list((tmp_path / "d.mcap").iterdir())


BAD = {
    "empty": ("", [], ["empty file"]),
    "blank": ("\n\n  \n", [], ["empty file"]),
    "no_time": ("p_pump_bar,swash_deg\n1,2\n3,4\n", [], ["no time column"]),
    "bad_unit": ("time_s,p_pump_bar,q_pump_gallons\n0,1,2\n0.1,1,2\n", [],
                 ["column 'q_pump_gallons'", "'gallons' is not a unit"]),
    "bracket_unit": ("time_s,Pump [furlong]\n0,1\n0.1,2\n", [], ["column 'Pump [furlong]'",
                                                                 "unit 'furlong'"]),
    "header_only": ("time_s,p_pump_bar\n", [], ["no data rows"]),
    "one_sample": ("time_s,p_pump_bar\n0,1\n", [], ["1 sample(s)", "at least 2"]),
    "only_time": ("time_s\n0\n0.01\n", [], ["no data column"]),
    # beyond a time in ns: a traceback at the MCAP writer (OverflowError, struct.error)
    "time_beyond_ns": ("time_s,p_pump_bar\n0,1\n1e300,2\n", [],
                       ["time: time 1e+300 s at row 3", "within ±9e+09 s"]),
    "time_in_ns_read_as_s": ("time_s,p_pump_bar\n1700000000000000000,1\n"
                             "1700000000010000000,2\n", [], ["time 1.7e+18 s at row 3"]),
    "mapped_absent": ("t [s],Pump P [MPa]\n0,1\n0.1,2\n",
                      ['[columns]\n"t [s]" = "time"\n"Pump P [MPa]" = "p_pump"\n'
                       '"LS [bar]" = "p_ls"\n'],
                      ["column 'LS [bar]'", "mapping"]),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_logs_end_in_one_line_exit_2(tmp_path, capsys, case):
    text, mapping, words = BAD[case]
    src = tmp_path / f"{case}.csv"
    src.write_text(text)
    before = snapshot(src)
    argv = ["import", str(src), "-o", str(tmp_path / "out.mcap")]
    if mapping:
        (tmp_path / "map.toml").write_text(mapping[0])
        argv += ["--mapping", str(tmp_path / "map.toml")]
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert "Traceback" not in captured.err and captured.out == ""
    assert str(src) in lines[0]
    for word in words:
        assert word in lines[0]
    assert snapshot(src) == before
    assert not (tmp_path / "out.mcap").exists()


@pytest.mark.parametrize("payload", [b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR" + bytes(200),
                                     bytes(range(256)) * 4])
def test_file_that_is_not_csv_or_mcap(tmp_path, capsys, payload):
    src = tmp_path / "picture.csv"
    src.write_bytes(payload)
    before = snapshot(src)
    assert main(["import", str(src)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and str(src) in lines[0] and "not a CSV or MCAP file" in lines[0]
    assert snapshot(src) == before


def test_truncated_mcap_is_refused(tmp_path, capsys):
    src = tmp_path / "field.csv"
    src.write_text(GOOD)
    out = tmp_path / "field.mcap"
    assert main(["import", str(src), "-o", str(out)]) == 0
    capsys.readouterr()
    broken = tmp_path / "broken.mcap"
    broken.write_bytes(out.read_bytes()[:40])
    before = snapshot(broken)
    assert main(["import", str(broken)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and str(broken) in lines[0] and "MCAP" in lines[0]
    assert snapshot(broken) == before


def test_missing_file_and_bad_mapping(tmp_path, capsys):
    assert main(["import", str(tmp_path / "nope.csv")]) == 2
    assert "file not found" in capsys.readouterr().err
    src = tmp_path / "f.csv"
    src.write_text(GOOD)
    bad_map = tmp_path / "m.toml"
    bad_map.write_text("[columns\n")
    assert main(["import", str(src), "--mapping", str(bad_map)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "not valid TOML" in lines[0]


def test_an_output_written_by_another_process_meanwhile_is_kept(tmp_path, capsys, monkeypatch):
    """-o was checked absent, another process wrote it during the import: it was replaced
    without --force. Now exit 2, one line, and both files are kept."""
    from twin.io import field

    real_write = field.write_field_mcap
    src = tmp_path / "field.csv"
    src.write_text(GOOD)
    out = tmp_path / "f.mcap"

    def write_while_another_writes_out(log, path, **kwargs):
        out.write_bytes(b"another process's log")
        return real_write(log, path, **kwargs)

    monkeypatch.setattr(field, "write_field_mcap", write_while_another_writes_out)
    assert main(["import", str(src), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    kept = tmp_path / "f.new.mcap"
    assert len(err) == 1 and f"{out}: a file appeared here" in err[0] and str(kept) in err[0]
    assert out.read_bytes() == b"another process's log"
    assert main(["import", str(kept)]) == 0  # our result, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.mcap", "f.new.mcap", "field.csv"]


@pytest.mark.parametrize("command", [["import", "FAKE"], ["compare", "FAKE", "GOOD"],
                                     ["compare", "GOOD", "FAKE"], ["replay", "FAKE"]])
def test_a_file_named_mcap_that_is_not_mcap_is_refused(tmp_path, capsys, monkeypatch,
                                                      command):
    """A CSV saved as .mcap was read as CSV by compare, import and replay: it is refused,
    naming the file and the MCAP magic expected."""
    monkeypatch.chdir(tmp_path)  # where replay's default output would go
    fake = tmp_path / "field.mcap"
    fake.write_text(GOOD)
    good = tmp_path / "good.csv"
    good.write_text(GOOD)
    assert main([{"FAKE": str(fake), "GOOD": str(good)}.get(a, a) for a in command]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{fake}: not an MCAP file" in err[0], err
    assert "starting with the MCAP magic (\\x89MCAP0 and CR LF)" in err[0]  # not b'...'
    assert fake.read_text() == GOOD


def test_a_twin_run_log_imports_as_a_field_log(tmp_path, capsys):
    """twin import RUN.mcap failed on 'fill_ratio' (no unit), and fill_m3/fill_ratio were
    both channel 'fill'; its fields were read by name (p_s_pa: p_s). The canonical channels
    are now taken through the channel table's run fields, in SI, and round-trip."""
    from twin.io.field import read_field_log
    from twin.io.reader import RunLog
    from twin.io.synthetic import write_synthetic_run

    run = tmp_path / "run.mcap"
    write_synthetic_run(run, duration_s=0.5, rate_hz=100.0)
    out = tmp_path / "f.mcap"
    assert main(["import", str(run), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "note: a twin run log" in text and "issues: none" in text
    t, p_s, unit = RunLog.open(run).channel("/pump", "p_s_pa")
    for path in (run, out):  # the run log read directly, and its import read back
        log = read_field_log(path)
        assert log.simulated and "fill" not in log.names
        assert {"p_pump", "swash", "engine_speed", "pilot_bucket_a", "x_boom"} <= set(log.names)
        np.testing.assert_allclose(log.time, t, atol=1e-9)
        np.testing.assert_array_equal(log.values("p_pump"), p_s)
        assert log.unit("p_pump") == unit == "Pa"


def test_a_plateau_in_a_run_log_is_not_clipping(tmp_path):
    """Read as a field log, a simulated pilot pressure held at its top was flagged as a
    clipped sensor and left out of comparisons; a run log has no sensor rails."""
    from twin.io import topics
    from twin.io.field import read_field_log
    from twin.io.log import RunLogWriter

    spec = topics.operator_topic(["bucket"])
    path = tmp_path / "run.mcap"
    with RunLogWriter(path, topics={topics.OPERATOR: spec}) as log:
        for i in range(40):
            pilot = min(i, 10) * 1.5e5  # rises, then holds at 15 bar
            log.write(topics.OPERATOR, i * 0.01,
                      [pilot if n == "p_pilot_bucket_a_pa" else 0.0 for n in spec.names])
    field = read_field_log(path)
    assert field.values("pilot_bucket_a")[-1] == 1.5e6
    assert not field.suspect["pilot_bucket_a"].any() and not field.report.of("clipped")
