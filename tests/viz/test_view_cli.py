"""``twin view``: errors in one line with exit status 2, outputs never overwritten."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from rerun.chunk import RrdReader

from twin.cli import main
from twin.io.synthetic import write_foreign_mcap, write_synthetic_run

URDF = Path(__file__).parent / "data" / "tiny_excavator.urdf"


@pytest.fixture(scope="module")
def run_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("cli") / "run.mcap"
    write_synthetic_run(path, duration_s=0.5, chunk_size=32 * 1024, attachments={
        "urdf/tiny_excavator.urdf": ("application/xml", URDF.read_bytes())})
    return path


@pytest.fixture(autouse=True)
def headless(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CI", "1")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)




def _entities(path: Path) -> set[str]:
    return {chunk.entity_path for chunk in RrdReader(path).stream()}


@pytest.mark.parametrize(("make", "message"), [
    (lambda p, log: None, "no such file"),
    (lambda p, log: p.write_bytes(b""), "empty file"),
    (lambda p, log: p.write_text("time_s,p_pump_bar\n0,1\n"), "not an MCAP file"),
    (lambda p, log: p.write_bytes(log.read_bytes()[: len(log.read_bytes()) // 2]), "truncated"),
    (lambda p, log: write_foreign_mcap(p), "without twin topics"),
])
def test_bad_input_says_so_in_one_line(tmp_path: Path, run_log: Path, make, message: str,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "bad.mcap"
    make(path, run_log)
    assert main(["view", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("twin view: ") and message in err
    assert not (tmp_path / "bad.rrd").exists()


def test_truncated_log_with_recover(tmp_path: Path, run_log: Path,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    cut = tmp_path / "cut.mcap"
    data = run_log.read_bytes()
    cut.write_bytes(data[: int(len(data) * 0.7)])
    assert main(["view", str(cut), "--recover"]) == 0
    assert "(recovered)" in capsys.readouterr().out
    assert "/plots/pump/p_s_bar" in _entities(tmp_path / "cut.rrd")


def test_never_overwrites_without_force(tmp_path: Path, run_log: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out.rrd"
    out.write_bytes(b"precious")
    assert main(["view", str(run_log), "--rrd", str(out)]) == 2
    assert "exists" in capsys.readouterr().err and out.read_bytes() == b"precious"
    assert main(["view", str(run_log), "--rrd", str(out), "--force"]) == 0
    assert "/world/cylinders/boom" in _entities(out)
    assert not list(tmp_path.glob("*.part*"))  # .part or .partial


def _one_line_error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err.count("\n") == 1 and "Traceback" not in captured.err, captured.err
    return captured.err


def test_rrd_into_a_missing_folder_or_onto_a_directory(tmp_path: Path, run_log: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    """Audit #21: a RuntimeError traceback from rerun, or IsADirectoryError after the whole
    conversion with a 2 MB ``.partial`` left behind."""
    err = _one_line_error(["view", str(run_log), "--rrd", str(tmp_path / "nodir" / "x.rrd")],
                          capsys)
    assert f"{tmp_path / 'nodir'}: --rrd: folder does not exist" in err
    (tmp_path / "sc").mkdir()
    err = _one_line_error(["view", str(run_log), "--rrd", str(tmp_path / "sc"), "--force"], capsys)
    assert f"{tmp_path / 'sc'}: --rrd: is a directory" in err
    err = _one_line_error(["view", str(run_log), "--rrd", str(tmp_path / "r.csv")], capsys)
    assert "r.csv: --rrd: must be a .rrd file" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sc"]


def test_write_rrd_onto_a_directory_leaves_nothing_behind(tmp_path: Path, run_log: Path) -> None:
    from twin.errors import TwinInputError
    from twin.io.reader import RunLog
    from twin.viz.convert import write_rrd

    (tmp_path / "sc").mkdir()
    with pytest.raises(TwinInputError, match="cannot write"):
        write_rrd(RunLog.open(run_log), tmp_path / "sc")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sc"]


@pytest.mark.parametrize("rate", ["nan", "inf", "0"])
def test_rate_3d_must_be_a_positive_number(tmp_path: Path, run_log: Path, rate: str,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    """Audit #22: ``nan`` and ``inf`` wrote a recording with broken 3D frame slots."""
    out = tmp_path / "r.rrd"
    err = _one_line_error(["view", str(run_log), "--rrd", str(out), "--rate-3d", rate], capsys)
    assert f"--rate-3d: {rate} is not a positive rate (expected frames per second > 0)" in err
    assert not out.exists()


def test_output_is_not_the_input(tmp_path: Path, run_log: Path,
                                 capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["view", str(run_log), "--rrd", str(run_log), "--force"]) == 2
    assert "is the input log" in capsys.readouterr().err


def test_default_output_beside_the_log_when_headless(tmp_path: Path, run_log: Path) -> None:
    log = tmp_path / "run.mcap"
    log.write_bytes(run_log.read_bytes())
    assert main(["view", str(log)]) == 0
    assert (tmp_path / "run.rrd").is_file()
    assert main(["view", str(log)]) == 2  # a second time: the .rrd exists


def test_spawn_writes_a_file_and_opens_it(tmp_path: Path, run_log: Path,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    opened: list[Path] = []
    temporary: list[bool] = []

    def fake_viewer(rrd: Path, *, delete_after: bool = False) -> None:
        opened.append(rrd)
        temporary.append(delete_after)

    monkeypatch.setattr("twin.viz.convert.open_viewer", fake_viewer)
    assert main(["view", str(run_log), "--spawn"]) == 0
    assert len(opened) == 1 and opened[0].suffix == ".rrd" and opened[0].is_file()
    assert opened[0].parent != run_log.parent  # a temporary file, not beside the log
    assert temporary == [True]  # removed when the viewer closes
    opened[0].unlink()
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.delenv("CI")
    out = tmp_path / "shown.rrd"
    assert main(["view", str(run_log), "--rrd", str(out)]) == 0  # --rrd: no viewer
    assert len(opened) == 1 and out.is_file()
    assert main(["view", str(run_log), "--rrd", str(out), "--force", "--spawn"]) == 0
    assert opened[-1] == out and temporary[-1] is False  # the user's file stays


def test_a_failed_conversion_leaves_no_temporary_recording(
        tmp_path: Path, run_log: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    made: list[Path] = []

    def failing_write(log, out, **kwargs):
        out.write_bytes(b"half")
        made.append(out)
        raise KeyboardInterrupt

    monkeypatch.setattr("twin.viz.convert.write_rrd", failing_write)
    assert main(["view", str(run_log), "--spawn"]) == 130  # Ctrl-C while converting
    assert len(made) == 1 and not made[0].exists()


def test_a_temporary_recording_is_removed_when_the_viewer_closes(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from twin.viz import convert

    rrd = tmp_path / "temporary.rrd"
    rrd.write_bytes(b"x")
    seen = tmp_path / "seen"  # the stand-in viewer proves the file existed while it ran
    monkeypatch.setattr(convert, "viewer_command", lambda: [
        sys.executable, "-c",
        f"import pathlib; pathlib.Path({str(seen)!r}).write_bytes("
        f"pathlib.Path({str(rrd)!r}).read_bytes())", "--"])
    convert.open_viewer(rrd, delete_after=True).wait(timeout=60)
    assert seen.read_bytes() == b"x" and not rrd.exists()
    kept = tmp_path / "kept.rrd"
    kept.write_bytes(b"y")
    convert.open_viewer(kept).wait(timeout=60)
    assert kept.exists()


def test_field_channels_beside_the_simulated_ones(tmp_path: Path, run_log: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    field = tmp_path / "field.csv"
    field.write_text("time_s,p_pump_bar,swash_deg,strain_gauge_bar\n"
                     "0.0,100,5,1\n0.1,110,6,2\n0.2,120,7,3\n0.3,130,8,4\n")
    out = tmp_path / "with_field.rrd"
    assert main(["view", str(run_log), "--rrd", str(out), "--field", str(field)]) == 0
    entities = _entities(out)
    assert {"/plots/pump/p_s_bar/field", "/plots/pump/swash_deg/field"} <= entities
    assert any(e.startswith("/plots/field/") for e in entities)
    assert "2 measured channels beside" in capsys.readouterr().out


def test_bad_field_log_is_one_line(tmp_path: Path, run_log: Path,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["view", str(run_log), "--rrd", str(tmp_path / "x.rrd"),
                 "--field", str(tmp_path / "missing.csv")]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert not (tmp_path / "x.rrd").exists()


def test_a_field_time_beyond_the_time_line_is_one_line(tmp_path: Path, run_log: Path,
                                                       capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    """1e300 s gave the recording null time stamps, two RuntimeWarnings and exit 0."""
    field = tmp_path / "field.csv"
    field.write_text("time_s,p_pump_bar\n0,1\n1e300,2\n")
    assert main(["view", str(run_log), "--rrd", str(tmp_path / "x.rrd"),
                 "--field", str(field)]) == 2
    err = capsys.readouterr().err
    assert err == (f"twin view: {field}: time: time 1e+300 s at row 3 (expected times within "
                   "±9e+09 s (a time in ms or ns read as seconds?))\n")
    assert not (tmp_path / "x.rrd").exists()
