"""``twin machine``: facts, demo fall, and bad input (exit 2, one line, no traceback)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from twin.cli import main
from twin.mechanics.machine import default_machine_toml, default_urdf

URDF = default_urdf().read_text()
TOML = default_machine_toml().read_text()
CLOSURE_PIN = ('<child link="connecting_link_bucket_pin"/>\n    <origin xyz="0.409 0 0"')
BUCKET_LIMIT = 'lower="-1.036725576" upper="2.096140432"'


def test_facts_json(capsys):
    assert main(["machine", "--json"]) == 0
    facts = json.loads(capsys.readouterr().out)
    assert facts["reach_at_ground_mm"] == pytest.approx(6970.8, abs=1.0)
    assert facts["total_mass_kg"] == 8500.0
    assert facts["cylinders"]["boom"]["stroke_mm"] == 850.0
    assert facts["link_length_mm"]["arm"] == pytest.approx(1900.0)


def test_facts_text(capsys):
    assert main(["machine"]) == 0
    out = capsys.readouterr().out
    assert "dig depth" in out and "bucket cylinder" in out


def test_demo_fall(tmp_path, capsys):
    out = tmp_path / "fall.json"
    assert main(["machine", "--demo-fall", str(out), "--duration", "0.5"]) == 0
    doc = json.loads(out.read_text())
    assert doc["rig"] == "passive_fall"
    assert doc["loop_residual_max_m"] < 1e-9
    assert "q_boom_deg" in doc["series"] and len(doc["series"]["time_s"]) == 51
    assert "loop closure error" in capsys.readouterr().out


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def run_bad(argv, capsys):
    code = main(argv)
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert code == 2
    assert len(lines) == 1, captured.err
    assert "Traceback" not in captured.err
    assert captured.out == ""
    return lines[0]


def test_missing_urdf(tmp_path, capsys):
    line = run_bad(["machine", "--urdf", str(tmp_path / "none.urdf")], capsys)
    assert "none.urdf: file not found" in line


def test_malformed_urdf(tmp_path, capsys):
    path = write(tmp_path, "bad.urdf", URDF[: len(URDF) // 2])
    assert "not valid XML" in run_bad(["machine", "--urdf", path], capsys)


def test_urdfdom_messages_stay_in_the_one_line(tmp_path, capfd):
    """urdfdom writes to the C stderr; the CLI must still print exactly one line."""
    path = write(tmp_path, "bad.urdf", URDF.replace('xyz="3.7 0 0"', 'xyz="3.7 zero 0"'))
    code = main(["machine", "--urdf", path])
    err = capfd.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert "not a valid URDF" in err[0] and "bad.urdf" in err[0]


def test_urdf_link_with_two_parents(tmp_path, capsys):
    extra = ('<joint name="again" type="fixed"><parent link="connecting_link"/>'
             '<child link="bucket"/></joint></robot>')
    path = write(tmp_path, "loop.urdf", URDF.replace("</robot>", extra))
    line = run_bad(["machine", "--urdf", path], capsys)
    assert "link 'bucket' has two parent joints" in line


def test_missing_loop_frame(tmp_path, capsys):
    toml = write(tmp_path, "m.toml", TOML.replace('{ text = "bucket_link_pin"',
                                                  '{ text = "bucket_link_pn"'))
    line = run_bad(["machine", "--machine", toml], capsys)
    assert "loop.frame_b" in line and "'bucket_link_pn' is not in" in line


def test_missing_cylinder_anchor(tmp_path, capsys):
    toml = write(tmp_path, "m.toml", TOML.replace('{ text = "arm_cylinder_rod_pin"',
                                                  '{ text = "arm_rod_pin"'))
    line = run_bad(["machine", "--machine", toml], capsys)
    assert "cylinders.arm.rod_frame" in line and "m.toml" in line


def test_bad_machine_toml(tmp_path, capsys):
    toml = write(tmp_path, "m.toml", TOML.replace('bore = { value = 95, unit = "mm"',
                                                  'bore = { value = 95, unit = "mmm"'))
    line = run_bad(["machine", "--machine", toml], capsys)
    assert "cylinders.arm.bore.unit" in line and "unknown unit 'mmm'" in line


def test_loop_that_cannot_close(tmp_path, capsys):
    assert CLOSURE_PIN in URDF
    path = write(tmp_path, "long.urdf", URDF.replace(CLOSURE_PIN, CLOSURE_PIN.replace(
        "0.409", "1.5")))
    line = run_bad(["machine", "--urdf", path], capsys)
    assert "long.urdf" in line and "cannot close" in line and "reference pose" in line


def test_loop_that_cannot_close_at_a_limit(tmp_path, capsys):
    assert BUCKET_LIMIT in URDF
    path = write(tmp_path, "wide.urdf", URDF.replace(BUCKET_LIMIT,
                                                     'lower="-1.036725576" upper="3.1"'))
    line = run_bad(["machine", "--urdf", path], capsys)
    assert "cannot close at bucket = 177.6 deg" in line


def test_loop_out_of_its_plane(tmp_path, capsys):
    path = write(tmp_path, "skew.urdf", URDF.replace(CLOSURE_PIN, CLOSURE_PIN.replace(
        "0.409 0 0", "0.409 0.05 0")))
    line = run_bad(["machine", "--urdf", path], capsys)
    assert "50.0 mm apart across the plane" in line


def test_bad_time_step(tmp_path, capsys):
    line = run_bad(["machine", "--demo-fall", str(tmp_path / "f.json"), "--dt", "0"], capsys)
    assert "--dt" in line


def test_demo_fall_never_overwrites_an_input(tmp_path, capsys, monkeypatch):
    """Audit #3: ``--demo-fall`` onto ``--machine`` or ``--urdf`` (even with --force, and onto
    the default files too) is refused before the fall; the inputs keep their bytes."""
    toml, urdf = write(tmp_path, "m.toml", TOML), write(tmp_path, "m.urdf", URDF)
    # the defaults stand in for the bundled files, which a regression must not destroy
    default_toml, default_urdf_copy = write(tmp_path, "d.toml", TOML), write(tmp_path, "d.urdf",
                                                                             URDF)
    monkeypatch.setattr("twin.mechanics.machine.default_machine_toml", lambda: Path(default_toml))
    monkeypatch.setattr("twin.mechanics.machine.default_urdf", lambda: Path(default_urdf_copy))
    monkeypatch.setattr("twin.mechanics.passive.passive_fall", _no_fall)
    cases = [(["--machine", toml], toml, "--machine file"), (["--urdf", urdf], urdf, "--urdf file"),
             ([], default_toml, "--machine file"), ([], default_urdf_copy, "--urdf file")]
    for inputs, target, name in cases:
        line = run_bad(["machine", *inputs, "--demo-fall", target, "--force"], capsys)
        assert f"{target}: --demo-fall: is the {name}" in line
    assert {p.name: p.read_text() for p in tmp_path.iterdir()} == {
        "m.toml": TOML, "m.urdf": URDF, "d.toml": TOML, "d.urdf": URDF}


def test_demo_fall_keeps_an_existing_output_without_force(tmp_path, capsys):
    out = tmp_path / "fall.json"
    out.write_text("precious")
    line = run_bad(["machine", "--demo-fall", str(out), "--duration", "0.01"], capsys)
    assert f"{out}: --demo-fall: output exists (expected a new file name, or --force)" == \
        line.removeprefix("twin machine: ")
    assert out.read_text() == "precious"
    assert main(["machine", "--demo-fall", str(out), "--duration", "0.01", "--force"]) == 0
    assert json.loads(out.read_text())["rig"] == "passive_fall"
    assert [p.name for p in tmp_path.iterdir()] == ["fall.json"]  # no fall.json.part left


@pytest.mark.parametrize(("name", "words"), [
    ("fall.toml", "must be a .json file"),
    ("folder", "is a directory"),
    ("nodir/fall.json", "folder does not exist"),
])
def test_demo_fall_output_checked_before_the_fall(tmp_path, capsys, monkeypatch, name, words):
    (tmp_path / "folder").mkdir()
    monkeypatch.setattr("twin.mechanics.passive.passive_fall", _no_fall)
    line = run_bad(["machine", "--demo-fall", str(tmp_path / name), "--force"], capsys)
    assert "--demo-fall" in line and words in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder"]


def _no_fall(*args, **kwargs):
    raise AssertionError("the fall ran although its output was refused")


@pytest.mark.parametrize(("flags", "words"), [
    (["--dt", "1e-9"], "--dt: 1e-09 s is below the smallest time step"),
    (["--duration", "1e7"], "--duration: 1e+07 s at dt = 0.001 s is 1e+10 steps (expected at "
                            "most 2000000 steps"),
    (["--duration", "1e308", "--dt", "1e-5"], "is inf steps"),
])
def test_demo_fall_that_would_never_end_is_refused(tmp_path, capsys, monkeypatch, flags, words):
    """Audit #11: ``--dt 1e-9`` ran for ever (2e10 steps at the default 20 s)."""
    monkeypatch.setattr("twin.mechanics.passive.passive_fall", _no_fall)
    line = run_bad(["machine", "--demo-fall", str(tmp_path / "f.json"), *flags], capsys)
    assert words in line


@pytest.mark.parametrize("flags", [["--duration", "2"], ["--dt", "0.002"], ["--method", "rk4"],
                                   ["--force"], ["--duration", "0"], ["--dt", "0"],
                                   ["--duration", "-0"], ["--duration-s", "2"],
                                   ["--dt-s", "0.002"]])
def test_a_demo_fall_option_without_demo_fall_is_one_line(capsys, flags):
    """twin machine --duration 2 printed the facts, the option ignored."""
    assert main(["machine", *flags]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == (f"twin machine: {flags[0]}: is an option of the demo fall "
                            "(expected --demo-fall OUT.json as well)\n")


def test_demo_fall_times_are_spelled_with_their_unit(tmp_path, capsys):
    """Audit: the demo fall took --duration S / --dt S where every other command takes
    --duration-s; the unit-spelled names are the documented ones."""
    out = tmp_path / "fall.json"
    assert main(["machine", "--demo-fall", str(out), "--duration-s", "0.1", "--dt-s", "0.002"]) == 0
    doc = json.loads(out.read_text())
    assert (doc["duration_s"], doc["dt_s"]) == (0.1, 0.002)
    assert "passive fall, 0.1 s at dt = 2 ms" in capsys.readouterr().out
    line = run_bad(["machine", "--demo-fall", str(tmp_path / "f.json"), "--dt-s", "0"], capsys)
    assert line == "twin machine: --dt-s: 0.0 is not a positive time (expected seconds > 0)"


def test_demo_fall_help_shows_only_the_unit_spelled_times(capsys):
    with pytest.raises(SystemExit):
        main(["machine", "--help"])
    out = capsys.readouterr().out
    assert "--duration-s S" in out and "--dt-s S" in out
    assert "--duration " not in out and "--dt " not in out


@pytest.mark.parametrize("flags", [["--duration", "0.1", "--duration-s", "0.2"],
                                   ["--dt-s", "0.001", "--dt", "0.002"]])
def test_demo_fall_time_under_both_spellings_is_one_line(tmp_path, capsys, flags):
    with pytest.raises(SystemExit) as stop:  # argparse stops on its own errors
        main(["machine", "--demo-fall", str(tmp_path / "f.json"), *flags])
    assert stop.value.code == 2
    assert capsys.readouterr().err == (f"twin machine: argument {flags[2]}: given as "
                                       f"{flags[0]} too (give one of them)\n")
