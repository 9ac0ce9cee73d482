"""The ``twin`` argument parser: a usage error is one line on stderr and exit status 2."""

from __future__ import annotations

import pytest

from twin import cli


def exit_status(argv: list[str]) -> int:
    """What ``twin ARGV`` exits with (argparse stops by SystemExit, commands return)."""
    try:
        return cli.main(argv)
    except SystemExit as stop:
        return int(stop.code or 0)


@pytest.mark.parametrize("argv, words", [
    (["run", "scenario.toml", "--duration-s", "abc"],
     ["twin run: ", "--duration-s", "invalid float value: 'abc'"]),
    (["run", "scenario.toml", "--no-such-flag"], ["twin run: ", "--no-such-flag"]),
    (["replay", "f.csv", "--mode", "fast"], ["twin replay: ", "--mode", "'fast'"]),
    (["replay"], ["twin replay: ", "FIELD"]),
    (["no-such-command"], ["twin: ", "'no-such-command'"]),
    (["bench", "fc-steady", "--x-cm", "4"], ["twin bench fc-steady: ", "--x-cm 4"]),
    (["bench", "fc-steady", "--x-mm", "four"], ["twin bench fc-steady: ", "--x-mm",
                                                  "'four'"]),
])
def test_usage_errors_are_one_line_exit_2(argv, words, capsys):
    assert exit_status(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1, captured.err
    assert "usage:" not in captured.err and captured.out == ""
    for word in words:
        assert word in lines[0]


def test_help_still_prints_the_usage(capsys):
    assert exit_status(["replay", "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: twin replay") and "--engine-rpm" in out


def test_no_command_is_one_line_on_stderr(capsys):
    """``twin`` alone printed the whole help on stdout with exit 2 (re-audit N8)."""
    assert cli.main([]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "no command given" in lines[0] and "run" in lines[0]


@pytest.mark.parametrize("argv, option, expected", [
    (["replay", "f.csv", "-o", ""], "-o/--output", "a file name"),
    (["import", "f.csv", "-o", ""], "-o/--output", "a file name"),
    (["calibrate", "f.csv", "--output", ""], "-o/--output", "a file name"),
    (["run", "-o", ""], "-o/--output", "a file name"),
    (["sweep", "s.toml", "--set", "a=1", "-o", ""], "-o/--output", "a file name"),
    (["sweep", "s.toml", "--set", "a=1", "-o", "t.csv", "--logs", ""], "--logs",
     "a folder name"),
    (["view", "run.mcap", "--rrd", ""], "--rrd", "a file name"),
    (["machine", "--demo-fall", ""], "--demo-fall", "a file name"),
    (["compare", "f.csv", "run.mcap", "--report", ""], "--report", "a folder name"),
    (["report", "run.mcap", "-o", ""], "-o/--out", "a folder name"),
])
def test_an_empty_output_path_is_refused_before_any_work(argv, option, expected, capsys,
                                                         tmp_path, monkeypatch):
    """Audit: ``-o ""`` (an unset shell variable) fell back to the default output, to no
    output, or to the current folder, without a word."""
    monkeypatch.chdir(tmp_path)
    assert exit_status(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == (f"twin {argv[0]}: argument {option}: an empty path "
                            f"(expected {expected})\n")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv, argument", [
    (["run", ""], "scenario"),
    (["modes", "", "--at-s", "1"], "scenario"),
    (["sweep", "", "--set", "a=1", "-o", "t.csv"], "scenario"),
    (["replay", ""], "FIELD"),
    (["replay", "f.csv", "--scenario", ""], "--scenario"),
    (["replay", "f.csv", "--pump", ""], "--pump"),
    (["replay", "f.csv", "--valve", ""], "--valve"),
    (["replay", "f.csv", "--mapping", ""], "--mapping"),
    (["calibrate", "", "--params", "fc.preload_shift"], "FIELD"),
    (["calibrate", "f.csv", "--scenario", ""], "--scenario"),
    (["calibrate", "f.csv", "--pump", ""], "--pump"),
    (["calibrate", "f.csv", "--valve", ""], "--valve"),
    (["calibrate", "f.csv", "--mapping", ""], "--mapping"),
    (["compare", "", "run.mcap"], "MEASURED"),
    (["compare", "f.csv", ""], "RUN"),
    (["compare", "f.csv", "run.mcap", "--mapping", ""], "--mapping"),
    (["import", "", "-o", "f.mcap"], "FIELD"),
    (["import", "f.csv", "-o", "f.mcap", "--mapping", ""], "--mapping"),
    (["report", "", "-o", "rep"], "RUN.mcap"),
    (["view", ""], "RUN.mcap"),
    (["view", "run.mcap", "--field", ""], "--field"),
    (["machine", "--urdf", ""], "--urdf"),
    (["machine", "--machine", ""], "--machine"),
    (["bench", "fc-steady", "--params", ""], "--params"),
])
def test_an_empty_input_path_is_refused_before_any_work(argv, argument, capsys, tmp_path,
                                                        monkeypatch):
    """Audit: an empty input (``--pump "$PUMP"`` with PUMP unset) fell back to the bundled
    file (``twin modes ""``, ``bench --params ""``), read the current folder ("." is a
    directory) or ended in a traceback (``twin view ""``)."""
    monkeypatch.chdir(tmp_path)
    assert exit_status(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    prog = "twin bench fc-steady" if argv[0] == "bench" else f"twin {argv[0]}"
    assert captured.err == (f"{prog}: argument {argument}: an empty path "
                            "(expected a file name)\n")
    assert list(tmp_path.iterdir()) == []


def test_an_empty_rig_name_is_refused_not_read_as_no_name(capsys):
    """Review: ``twin bench "$RIG"`` with RIG unset listed the rigs and exited 0."""
    assert exit_status(["bench", ""]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1 and "unknown rig ''" in captured.err
