"""`twin compare` through twin.cli.main: JSON keys with units, gates, report, run logs."""

import json
import math
import os

import numpy as np
import pytest

from twin.cli import main
from twin.errors import TwinInputError
from twin.io import topics
from twin.io.log import RunLogWriter

DT = 0.01
T = np.arange(1000) * DT


def p_pump_bar(t):
    return 100 + 50 * np.sin(2 * np.pi * t / 2.0)


def swash_deg(t):
    return 10 + 5 * np.sin(2 * np.pi * t / 3.0 + 0.5)


def write_field_csv(path, t, scale=1.0):
    rows = "".join(f"{a:.3f},{scale * p_pump_bar(a):.9f},{swash_deg(a):.9f}\n" for a in t)
    path.write_text("time_s,p_pump_bar,swash_deg\n" + rows)
    return path


def write_run_log(path, shift_s=0.0, dt=0.001, duration=10.5):
    """A run log with the /pump topic of twin.io.topics (SI), the twin late by shift_s."""
    t = np.arange(0, duration, dt)
    names = topics.PUMP_STATE.names
    with RunLogWriter(path, topics={topics.PUMP: topics.PUMP_STATE}) as log:
        for ti in t:
            values = dict.fromkeys(names, 0.0)
            values["p_s_pa"] = p_pump_bar(ti - shift_s) * 1e5
            values["swash_rad"] = math.radians(swash_deg(ti - shift_s))
            values["shaft_speed_rad_s"] = 1000 * math.pi / 30
            log.write(topics.PUMP, float(ti), [values[n] for n in names])
    return path


def test_json_figures_with_units_and_scaled_copy(tmp_path, capsys):
    measured = write_field_csv(tmp_path / "m.csv", T)
    twin = write_field_csv(tmp_path / "s.csv", T, scale=1.05)
    assert main(["compare", str(measured), str(twin), "--json", "--offset", "0"]) == 0
    data = json.loads(capsys.readouterr().out)
    p = data["channels"]["p_pump"]
    # hand computation in tests/analysis/test_compare.py::test_scaled_copy_figures_by_hand
    assert p["rmse_bar"] == pytest.approx(0.05 * math.sqrt(11250), rel=1e-6)
    assert p["nrmse_pct"] == pytest.approx(5.303301, rel=1e-6)
    assert p["max_error_bar"] == pytest.approx(7.5, rel=1e-6)
    assert p["unit"] == "bar" and data["channels"]["swash"]["unit"] == "deg"
    assert data["channels"]["swash"]["rmse_deg"] == pytest.approx(0.0, abs=1e-8)
    assert data["nrmse_normalisation"].startswith("range (max - min) of the measured")
    assert set(data) >= {"offset_ms", "grid_dt_ms", "window_s", "cycle", "lag_sign"}
    assert data["cycle"]["peak_p_pump_bar"]["error"] == pytest.approx(7.5, rel=1e-6)


def test_fail_above_exits_1_and_passes_with_0(tmp_path, capsys):
    measured = write_field_csv(tmp_path / "m.csv", T)
    twin = write_field_csv(tmp_path / "s.csv", T, scale=1.05)
    argv = ["compare", str(measured), str(twin), "--offset", "0"]
    assert main([*argv, "--fail-above", "p_pump=5"]) == 1  # NRMSE 5.30 % > 5 %
    assert "gate p_pump.nrmse_pct <= 5: FAIL (5.303)" in capsys.readouterr().out
    assert main([*argv, "--fail-above", "p_pump=5.4", "--fail-above", "swash.rmse_deg=0.01"]) == 0
    assert main([*argv, "--fail-above", "p_pump.max_error_bar=7"]) == 1
    capsys.readouterr()
    assert main([*argv, "--fail-above", "q_pump=5"]) == 2  # not a compared channel
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no compared channel 'q_pump'" in err[0]


def test_report_writes_html_and_pngs(tmp_path, capsys):
    measured = write_field_csv(tmp_path / "m.csv", T)
    twin = write_field_csv(tmp_path / "s.csv", T, scale=1.05)
    out = tmp_path / "report"
    assert main(["compare", str(measured), str(twin), "--report", str(out)]) == 0
    printed = capsys.readouterr().out
    assert f"report: {out / 'index.html'}" in printed
    page = (out / "index.html").read_text()
    # the span of high pump pressure (no p_ls here), called cycle_time_s until the audit
    assert "<tr><th>active_span_p_pump_s</th>" in page and "cycle_time" not in page
    assert "\nactive_span_p_pump_s " in printed and "cycle_time" not in printed
    for name in ("p_pump", "swash"):
        png = out / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
        assert f'src="{name}.png"' in page
    assert "NRMSE normalisation" in page and "5.303" in page


def _report_refused(argv, capsys):
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in captured.err, captured.err
    return lines[0]


@pytest.mark.parametrize("kept", ["index.html", "p_pump.png"])
def test_report_never_overwrites_an_earlier_report(tmp_path, capsys, kept):
    """Audit #6: index.html and the PNGs already in DIR were silently replaced."""
    measured = write_field_csv(tmp_path / "m.csv", T[:300])
    out = tmp_path / "report"
    out.mkdir()
    (out / kept).write_text("mine, from 2020")
    line = _report_refused(["compare", str(measured), str(measured), "--report", str(out)],
                           capsys)
    assert f"{out / kept}: --report: a report is already here (expected an empty or new " \
           "directory, or remove it)" in line
    assert [(p.name, p.read_text()) for p in out.iterdir()] == [(kept, "mine, from 2020")]


def test_a_report_folder_whose_parent_is_missing_is_refused(tmp_path, capsys):
    """--report nodir/sub made both folders, exit 0 (user audit): the parent must exist."""
    measured = write_field_csv(tmp_path / "m.csv", T[:300])
    line = _report_refused(["compare", str(measured), str(measured), "--report",
                            str(tmp_path / "nodir" / "sub")], capsys)
    assert line == f"twin compare: {tmp_path / 'nodir'}: --report: folder does not exist"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.csv"]


def test_report_onto_a_file(tmp_path, capsys):
    """Audit #29: ``--report keep.mcap`` (an existing file) gave a FileExistsError traceback."""
    measured = write_field_csv(tmp_path / "m.csv", T[:300])
    keep = tmp_path / "keep.mcap"
    keep.write_bytes(b"precious")
    for out in (keep, keep / "inside"):
        line = _report_refused(["compare", str(measured), str(measured), "--report", str(out)],
                               capsys)
        assert f"{keep}: --report: is a file (expected a directory for the report)" in line
    assert keep.read_bytes() == b"precious"


def test_a_failed_report_leaves_nothing_behind(tmp_path, capsys, monkeypatch):
    """Ctrl-C after the PNGs: no half report, which would block the next --report DIR."""
    measured = write_field_csv(tmp_path / "m.csv", T[:300])

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("twin.analysis.report._page", interrupted)
    out = tmp_path / "report"
    assert main(["compare", str(measured), str(measured), "--report", str(out)]) == 130
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "notes.txt").write_text("mine")
    assert main(["compare", str(measured), str(measured), "--report",
                 str(tmp_path / "old")]) == 130
    assert sorted(str(p.relative_to(tmp_path)) for p in tmp_path.rglob("*")) == [
        "m.csv", "old", "old/notes.txt"]  # the folder it made is gone too


def test_against_a_run_log_with_offset(tmp_path, capsys):
    """Field CSV at 100 Hz vs a 1 kHz run log 80 ms late; channels paired through the table."""
    measured = write_field_csv(tmp_path / "m.csv", T)
    run = write_run_log(tmp_path / "run.mcap", shift_s=0.08)
    before = (measured.read_bytes(), os.stat(measured).st_mtime_ns,
              run.read_bytes(), os.stat(run).st_mtime_ns)
    assert main(["compare", str(measured), str(run), "--json", "--max-lag", "0.5"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert abs(data["offset_ms"] - 80.0) < 10.0  # within one measured sample
    assert set(data["channels"]) == {"p_pump", "swash"}  # p_s_pa, swash_rad of /pump
    assert data["channels"]["p_pump"]["nrmse_pct"] < 0.1
    assert (measured.read_bytes(), os.stat(measured).st_mtime_ns,
            run.read_bytes(), os.stat(run).st_mtime_ns) == before


def test_imported_mcap_as_measured(tmp_path, capsys):
    csv = write_field_csv(tmp_path / "m.csv", T)
    mcap = tmp_path / "m.mcap"
    assert main(["import", str(csv), "-o", str(mcap)]) == 0
    run = write_run_log(tmp_path / "run.mcap")
    capsys.readouterr()
    assert main(["compare", str(mcap), str(run), "--json", "--channels", "p_pump"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert list(data["channels"]) == ["p_pump"]
    assert data["channels"]["p_pump"]["rmse_bar"] < 1e-3


@pytest.mark.parametrize(("args", "words"), [
    (["nope.csv", "RUN"], ["nope.csv", "file not found"]),
    (["M", "empty.mcap"], ["empty.mcap", "empty file"]),
    (["M", "M", "--fail-above", "p_pump"], ["--fail-above", "not understood"]),
    (["M", "M", "--offset", "soon"], ["--offset", "auto or a number"]),
    (["M", "M", "--channels", "x_arm"], ["--channels", "no channel 'x_arm' in", "nor in"]),
    # a traceback each: 112 GiB asked for, TypeError while printing, OverflowError
    (["M", "M", "--dt", "1e-9"], ["--dt: a 1e-09 s grid", "4.9e+08 points", "at least 9.8e-08 s"]),
    (["M", "M", "--dt", "inf"], ["--dt: inf s", "finite"]),
    (["M", "M", "--dt", "-0.01"], ["--dt: -0.01 s", "> 0"]),
    (["M", "M", "--dt-s", "1e-9"], ["--dt-s: a 1e-09 s grid", "4.9e+08 points"]),
    (["M", "M", "--dt-s", "-0.01"], ["--dt-s: -0.01 s", "> 0"]),
    (["M", "M", "--max-lag", "inf"], ["--max-lag", "finite"]),
    (["M", "M", "--max-lag", "0"], ["--max-lag", "> 0"]),
])
def test_bad_inputs_one_line_exit_2(tmp_path, capsys, args, words):
    measured = write_field_csv(tmp_path / "m.csv", T[:50])
    (tmp_path / "empty.mcap").write_bytes(b"")
    subst = {"M": str(measured), "RUN": str(measured)}
    argv = ["compare"] + [subst.get(a, str(tmp_path / a) if a.endswith((".csv", ".mcap"))
                                    else a) for a in args]
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in captured.err
    for word in words:
        assert word in lines[0]


@pytest.mark.parametrize(("channels", "says"), [
    # a misspelling: "no channel in common (expected channels in both logs: ...)"
    ("p_pmp", "--channels: no channel 'p_pmp' in {m} nor in {r} (expected a channel of "
              "both logs: p_pump, swash)"),
    # next to a good one it was skipped as "not in the measured log" and exit 0
    ("p_pump,p_pmp", "--channels: no channel 'p_pmp' in {m} nor in {r} (expected a channel "
                     "of both logs: p_pump, swash)"),
    ("q_pump", "--channels: no requested channel is in both logs: 'q_pump' not in {m} "
               "(expected a channel of both logs: p_pump, swash)"),
])
def test_a_channel_the_logs_lack_is_named(tmp_path, capsys, channels, says):
    measured = write_field_csv(tmp_path / "m.csv", T[:200])
    run = write_run_log(tmp_path / "run.mcap", duration=2.0)
    assert main(["compare", str(measured), str(run), "--channels", channels]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == f"twin compare: {says.format(m=measured, r=run)}\n"


def test_channel_paired_with_another_run_field(tmp_path, capsys):
    measured = write_field_csv(tmp_path / "m.csv", T)
    run = write_run_log(tmp_path / "run.mcap")
    argv = ["compare", str(measured), str(run), "--json", "--offset", "0"]
    assert main([*argv, "--channels", "p_pump=/pump/p_ctrl_pa"]) == 0  # zero in this log
    data = json.loads(capsys.readouterr().out)
    assert list(data["channels"]) == ["p_pump"]
    # twin 0 bar against 100 + 50 sin: RMSE = sqrt(11250) bar (hand computation as above)
    assert data["channels"]["p_pump"]["rmse_bar"] == pytest.approx(math.sqrt(11250), rel=1e-6)
    assert main([*argv, "--channels", "p_pump=pump"]) == 2
    assert "CH=/topic/field" in capsys.readouterr().err


@pytest.mark.parametrize(("pairing", "run_kind", "says"), [
    ("p_pump=/pump/p_nope_pa", "run", "p_pump=/pump/p_nope_pa: /pump has no field 'p_nope_pa' "
                                      "(expected one of p_s_pa, "),
    ("p_pump=/nope/p_s_pa", "run", "p_pump=/nope/p_s_pa: the run log has no topic /nope "
                                   "(expected one of /pump)"),
    ("p_pump=/pump/p_s_pa", "field", "p_pump=/pump/p_s_pa: RUN is a field log, not a twin run "
                                     "log (expected CH=/topic/field with a twin run log as RUN, "
                                     "or CH)"),
])
def test_a_pairing_the_run_cannot_give_is_named(tmp_path, capsys, pairing, run_kind, says):
    """The pairing was dropped silently: "no channel in common", or the channel compared
    through the table instead (RUN a field log)."""
    measured = write_field_csv(tmp_path / "m.csv", T)
    run = (write_run_log(tmp_path / "run.mcap") if run_kind == "run"
           else write_field_csv(tmp_path / "r.csv", T))
    assert main(["compare", str(measured), str(run), "--channels", pairing]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"twin compare: {run}: --channels: {says}") and err.count("\n") == 1


def test_traces_from_run_refuses_a_pairing_the_log_lacks(tmp_path):
    """The library function itself refuses it (the command only checked before calling
    it; a caller of traces_from_run got the pairing dropped silently)."""
    from twin.analysis.compare import traces_from_run  # noqa: PLC0415
    from twin.io.reader import RunLog  # noqa: PLC0415

    log = RunLog.open(write_run_log(tmp_path / "run.mcap", duration=0.1))
    assert set(traces_from_run(log, {"p_pump": "/pump/p_ctrl_pa"})) >= {"p_pump", "swash"}
    with pytest.raises(TwinInputError) as err:
        traces_from_run(log, {"swash": "/pump/swash_rad", "p_pump": "/nope/p_s_pa"})
    assert str(err.value) == (f"{log.path}: --channels: p_pump=/nope/p_s_pa: the run log has "
                              "no topic /nope (expected one of /pump)")


def test_logs_that_do_not_overlap_are_named(tmp_path, capsys):
    measured = write_field_csv(tmp_path / "m.csv", T[:100])
    later = write_field_csv(tmp_path / "later.csv", T[:100] + 20.0)
    assert main(["compare", str(measured), str(later), "--offset", "0"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "do not overlap" in lines[0]
    assert f"{measured} t = 0 .. 0.99 s, {later} t = 20 .. 20.99 s" in lines[0]


def test_truncated_run_log_with_recover(tmp_path, capsys):
    """The truncated-log message pointed to --recover, which compare did not have."""
    measured = write_field_csv(tmp_path / "m.csv", T)
    run = write_run_log(tmp_path / "run.mcap")
    cut = tmp_path / "cut.mcap"
    data = run.read_bytes()
    cut.write_bytes(data[: int(len(data) * 0.7)])
    assert main(["compare", str(measured), str(cut), "--offset", "0"]) == 2
    assert "--recover (twin view, twin compare, twin report)" in capsys.readouterr().err
    assert main(["compare", str(measured), str(cut), "--offset", "0", "--json",
                 "--recover"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert any("truncated: compared up to its last complete chunk" in n
               for n in data["notes"])
    assert data["channels"]["p_pump"]["nrmse_pct"] < 0.1
    assert data["window_s"][1] < 9.0  # only the recovered part


@pytest.mark.parametrize("extra, words", [
    (["--report", "REPORT"], "a report is already here"),
    (["--dt", "nan"], "--dt: nan s"),
    (["--max-lag", "0"], "--max-lag"),
])
def test_cheap_checks_come_before_the_logs_are_read(tmp_path, capsys, monkeypatch, extra, words):
    """A refused --report DIR, --dt or --max-lag is found before either log is read (review:
    they came after loading and comparing both logs)."""
    measured = write_field_csv(tmp_path / "m.csv", T[:300])
    (tmp_path / "report").mkdir()
    (tmp_path / "report" / "index.html").write_text("mine")

    def must_not_load(*args, **kwargs):
        raise AssertionError("a log was read before the options were checked")

    monkeypatch.setattr("twin.commands.compare._load_field", must_not_load)
    argv = [a.replace("REPORT", str(tmp_path / "report")) for a in extra]
    line = _report_refused(["compare", str(measured), str(measured), *argv], capsys)
    assert words in line


def test_report_into_a_folder_that_is_not_writable(tmp_path, capsys, monkeypatch):
    """A read-only folder is one line before the work (as root os.access is faked here)."""
    measured = write_field_csv(tmp_path / "m.csv", T[:300])
    real_access = os.access
    monkeypatch.setattr("os.access", lambda path, mode: False if mode == os.W_OK
                        else real_access(path, mode))
    line = _report_refused(["compare", str(measured), str(measured), "--report",
                            str(tmp_path / "rep")], capsys)
    assert f"{tmp_path}: --report: folder is not writable" in line
    assert not (tmp_path / "rep").exists()


def test_swapped_arguments_warn_in_one_line_and_still_compare(tmp_path, capsys):
    """compare RUN FIELD (a twin run log as MEASURED) ran silently, every figure relative to
    the wrong log (re-audit S2): one warning line on stderr now, the comparison as given."""
    field = write_field_csv(tmp_path / "m.csv", T)
    run = write_run_log(tmp_path / "run.mcap", duration=10.0)
    assert main(["compare", str(field), str(run), "--json", "--offset", "0"]) == 0
    right_way = capsys.readouterr()
    assert right_way.err == ""
    assert main(["compare", str(run), str(field), "--json", "--offset", "0"]) == 0
    swapped = capsys.readouterr()
    assert swapped.err.splitlines() == [
        f"twin compare: warning: MEASURED {run} is a twin run log and RUN {field} a field "
        "log: swapped? (NRMSE is normalised by MEASURED; the offset and error signs are "
        "reversed); compared as given"]
    # the same signal both ways; swapped, the grid is the run's 1 ms (interpolated field log)
    assert json.loads(swapped.out)["channels"]["p_pump"]["rmse_bar"] < 0.01
    assert main(["compare", str(run), str(run), "--offset", "0"]) == 0  # twin vs twin
    assert capsys.readouterr().err == ""


def test_swapped_arguments_that_fail_to_compare_are_one_line_without_the_warning(
        tmp_path, capsys):
    """The warning came first, then the error: two lines on stderr for one user error."""
    field = write_field_csv(tmp_path / "m.csv", T)
    run = write_run_log(tmp_path / "run.mcap", duration=10.0)
    assert main(["compare", str(run), str(field), "--offset", "1000"]) == 2  # no overlap
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "warning" not in err, err


def test_the_grid_step_is_spelled_with_its_unit(tmp_path, capsys):
    """Audit: compare's --dt was the one time option without its unit; --dt-s is the
    documented name, --dt a hidden alias (as twin machine's --dt-s/--dt)."""
    measured = write_field_csv(tmp_path / "m.csv", T[:300])
    for flag in ("--dt-s", "--dt"):
        assert main(["compare", str(measured), str(measured), "--offset", "0", "--json",
                     flag, "0.02"]) == 0
        assert json.loads(capsys.readouterr().out)["grid_dt_ms"] == pytest.approx(20.0)
    with pytest.raises(SystemExit):
        main(["compare", "--help"])
    out = capsys.readouterr().out
    assert "--dt-s S" in out and "--dt " not in out
    with pytest.raises(SystemExit) as stop:  # argparse stops on its own errors
        main(["compare", str(measured), str(measured), "--dt-s", "0.02", "--dt", "0.01"])
    assert stop.value.code == 2
    assert capsys.readouterr().err == ("twin compare: argument --dt: given as --dt-s too "
                                       "(give one of them)\n")
