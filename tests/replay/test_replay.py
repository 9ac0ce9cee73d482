"""twin replay: hydraulics and full mode on the synthetic sample log, bad logs, the operator."""

from __future__ import annotations

import hashlib
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
import sample_logs

from twin import replay as rp
from twin.analysis.compare import compare, traces_from_field, traces_from_run
from twin.cli import main
from twin.io.field import read_field_log
from twin.io.reader import RunLog
from twin.resources import data_path

SAMPLE = sample_logs.SAMPLE
SCENARIO = data_path("sample/SYNTHETIC_es850_bucket_1500rpm.scenario.toml")
TOOLS = Path(__file__).resolve().parents[2] / "tools"


@pytest.fixture(scope="module")
def model() -> rp.HydraulicReplayModel:
    return rp.HydraulicReplayModel()


@pytest.fixture(scope="module")
def sample_run(tmp_path_factory, model) -> Path:
    """The sample log replayed in hydraulics mode through the CLI."""
    out = tmp_path_factory.mktemp("replay") / "run.mcap"
    assert main(["replay", str(SAMPLE), "-o", str(out)]) == 0
    return out


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_sample_log_is_small_marked_synthetic_and_imports_with_its_flaws():
    text = SAMPLE.read_text()
    assert SAMPLE.stat().st_size < 1_000_000
    assert SAMPLE.name.startswith("SYNTHETIC_")
    assert text.startswith("# SYNTHETIC")
    log = read_field_log(SAMPLE)
    counts = log.report.counts()
    assert counts["missing_channel"] == 1  # q_pump: the flow meter "failed"
    assert counts["gap"] == 1 and len(log.gaps) == 1
    assert log.report.dt_median_s == pytest.approx(5e-3, rel=1e-6)  # 200 Hz, not the twin's 1 kHz
    assert log.time[0] > 30.0  # logger clock offset
    assert "q_pump" not in log and {"pilot_bucket_a", "swash", "p_pump"} <= set(log.names)


def test_hydraulic_replay_writes_a_readable_run_log_with_the_field_log(sample_run):
    log = RunLog.open(sample_run)
    assert log.complete
    assert {"/pump", "/valve/bucket", "/operator"} <= set(log.topics)
    t, swash, unit = log.channel("/pump", "swash_rad")
    field = read_field_log(SAMPLE)
    # on the field log's clock, from its first to its last sample, 1 kHz
    assert t[0] == pytest.approx(field.time[0], abs=1e-9)
    assert t[-1] == pytest.approx(field.time[-1], abs=1.1e-3)
    assert log.t_start_s == pytest.approx(t[0], abs=1e-9)  # a replay starts on the log's clock
    assert np.median(np.diff(t)) == pytest.approx(1e-3, rel=1e-6)
    assert unit == "rad" and np.all(np.isfinite(swash))
    assert log.metadata["replay.mode"] == "hydraulics"
    carried = rp.field_log_from_run(sample_run)
    assert carried is not None and carried.names == field.names
    np.testing.assert_array_equal(carried.values("swash"), field.values("swash"))


def test_compare_gives_finite_figures_on_the_replay(sample_run, capsys):
    assert main(["compare", str(SAMPLE), str(sample_run), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    for ch in ("swash", "p_pump", "p_ls", "engine_speed"):
        figs = data["channels"][ch]
        assert figs["n"] > 2500
        assert all(isinstance(figs[k], float) and math.isfinite(figs[k])
                   for k in ("nrmse_pct", "r2"))
    # the inputs come back as they went in (they are the log's, resampled)
    assert data["channels"]["pilot_bucket_a"]["nrmse_pct"] < 0.1
    assert data["channels"]["engine_speed"]["nrmse_pct"] < 0.5
    assert abs(data["offset_ms"]) < 5.0  # same clock: no offset to find


def test_the_viewers_run_text_gives_the_replays_span_not_its_end_time(sample_run):
    from twin.viz.convert import _run_text
    from twin.viz.recording import RecordingContents

    log = RunLog.open(sample_run)
    text = _run_text(log, 0.0, 0.0, RecordingContents())
    span = log.t_end_s - log.t_start_s
    assert log.duration_s == span
    assert f"; {span:.3f} s of simulation ({log.t_start_s:.3f}-{log.t_end_s:.3f} s)" in text
    assert log.t_start_s > 10.0  # the sample log's clock starts at 37.4 s


def test_view_with_field_overlay_works_on_the_replay(sample_run, tmp_path, capsys):
    rrd = tmp_path / "run.rrd"
    assert main(["view", str(sample_run), "--field", str(SAMPLE), "--rrd", str(rrd)]) == 0
    assert rrd.stat().st_size > 0
    assert "measured channels beside the simulated ones" in capsys.readouterr().out


def test_hydraulic_mode_reproduces_the_machine_it_replays(model):
    """Invariant: fed the chamber pressures of a full run (1 kHz, no noise), the hydraulic
    replay gives that run's swash angle and pump pressure back (same pump and valve)."""
    sys.path.insert(0, str(TOOLS))
    try:
        import make_synthetic_field_log as mk
    finally:
        sys.path.remove(str(TOOLS))
    duration, mk.DURATION_S = mk.DURATION_S, 2.5
    try:
        run = mk.simulate_machine(mk.PERTURBATION)
    finally:
        mk.DURATION_S = duration
    t_pump, pump = run["/pump"]
    names = mk.field_columns(run)
    cols = {n: np.interp(t_pump, run[topic][0], run[topic][1][:, i])
            for n, (topic, i) in names.items()}
    series = rp.ReplayInputs(
        "machine", t_pump,
        {"bucket": tuple((lambda t, y=cols[f"pilot_bucket_{s}_bar"]: np.interp(t, t_pump, y))
                         for s in "ab")},
        {(f, side): (lambda t, y=cols[f"p_{f}_{side}_bar"]: np.interp(t, t_pump, y))
         for f in ("boom", "bucket") for side in ("ext", "ret")},
        lambda t, y=cols["engine_speed_rpm"]: np.interp(t, t_pump, y), [])
    # arm ports: the machine's own arm chamber pressures
    arm = run["/cylinder/arm"][1]
    series.ports[("arm", "ext")] = lambda t: np.interp(t, t_pump, arm[:, 3])
    series.ports[("arm", "ret")] = lambda t: np.interp(t, t_pump, arm[:, 4])
    replayed = model.run(series, mk.PERTURBATION)
    for state, column in (("pump.alpha", "swash_deg"), ("p_supply", "p_pump_bar")):
        y_machine = cols[column]
        y_replay = replayed.state(state)
        span = y_machine.max() - y_machine.min()
        nrmse = np.sqrt(np.mean((y_replay - y_machine) ** 2)) / span
        assert span > 0 and nrmse < 1e-3, (state, nrmse)  # measured: ~1e-4


def test_missing_ports_get_the_documented_fallback():
    inputs = rp.inputs_from_field(read_field_log(SAMPLE))
    assert any("p_arm_ext" in n and "10 bar" in n for n in inputs.notes)
    t = np.array([40.0, 45.0])
    np.testing.assert_array_equal(inputs.port("arm", "ext", t), rp.FALLBACK_PORT_PRESSURE)
    assert inputs.port("bucket", "ext", t) == pytest.approx(
        read_field_log(SAMPLE).interpolator("p_bucket_ext")(t))


def test_pilot_operator_gives_signed_clipped_stroke_fractions():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    a = np.array([0.0, 7.0e5, 30e5, 0.0])
    b = np.array([0.0, 0.0, 0.0, 7.0e5])
    inputs = rp.ReplayInputs("x", t, {"bucket": (lambda s: np.interp(s, t, a),
                                                 lambda s: np.interp(s, t, b))},
                             {}, lambda s: 100.0, [])
    op = rp.PilotReplayOperator(("boom", "arm", "bucket"), inputs, 14e5)
    assert op.new_state() is None
    np.testing.assert_allclose(op.command(1.0, None, None), [0.0, 0.0, 0.5])
    np.testing.assert_allclose(op.command(2.0, None, None), [0.0, 0.0, 1.0])  # clipped
    np.testing.assert_allclose(op.command(3.0, None, None), [0.0, 0.0, -0.5])
    np.testing.assert_allclose(op.command(1.5, None, None), [0.0, 0.0, 1.0])


def _first_rows(tmp_path: Path, rows: int) -> Path:
    """The sample log's header and first ``rows`` rows (5 ms each) as a new CSV."""
    lines = SAMPLE.read_text().splitlines()
    header = [i for i, line in enumerate(lines) if not line.startswith("#")][0]
    short = tmp_path / "short.csv"
    short.write_text("\n".join(lines[: header + 1 + rows]) + "\n")
    return short


def test_full_mode_runs_the_machine_on_a_slice_of_the_log(tmp_path):
    short = _first_rows(tmp_path, 300)  # 1.5 s
    out = tmp_path / "full.mcap"
    assert main(["replay", str(short), "-o", str(out), "--mode", "full", "--scenario",
                 str(SCENARIO), "--soil", "none", "--log-rate", "200"]) == 0
    log = RunLog.open(out)
    assert {"/pump", "/cylinder/bucket", "/joints", "/operator"} <= set(log.topics)
    assert log.metadata["replay.mode"] == "full"
    traces = traces_from_run(log)
    result = compare(traces_from_field(read_field_log(short)), traces,
                     channels=["swash", "p_pump", "p_bucket_ext"], offset_s=0.0)
    assert all(math.isfinite(result.channels[c].rmse) for c in result.channels)


@pytest.mark.parametrize("content, where", [
    ("", "empty file"),
    ("p_pump_bar,swash_deg\n1,2\n3,4\n", "no time column"),
    ("time_s,engine_speed_rpm,p_pump_bar\n0,1500,20\n0.01,1500,21\n", "pilot"),
])
def test_bad_logs_end_in_one_line_and_exit_2(tmp_path, capsys, content, where):
    bad = tmp_path / "bad.csv"
    bad.write_text(content)
    before = digest(bad)
    assert main(["replay", str(bad), "-o", str(tmp_path / "out.mcap")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(bad) in err and where in err
    assert "Traceback" not in err
    assert digest(bad) == before and not (tmp_path / "out.mcap").exists()


def short_log(tmp_path: Path, rows: int = 100) -> Path:
    """The first ``rows`` samples of the sample log (0.5 s at 200 Hz)."""
    return sample_logs.short_log(tmp_path, rows)


def replay_exit(argv: list[str], capsys) -> tuple[int, str]:
    code = main(["replay", *argv])
    return code, capsys.readouterr().err.strip()


@pytest.mark.parametrize("name, words", [
    ("r.csv", ["r.csv", "-o", "ending in .mcap"]),
    ("keep.mcap", ["keep.mcap", "output exists", "--force"]),
    ("d.mcap", ["d.mcap", "is a directory"]),
    ("short.csv", ["short.csv", "would overwrite the input"]),
    ("nodir/x.mcap", ["nodir", "folder does not exist"]),
])
def test_replay_output_is_checked_before_the_run(tmp_path, capsys, name, words):
    """-o took any extension and replaced an existing file; a directory was a traceback
    after the whole replay (audit #5, #20)."""
    field = short_log(tmp_path)
    (tmp_path / "keep.mcap").write_bytes(b"precious")
    (tmp_path / "d.mcap").mkdir()
    kept = {p: digest(p) for p in (field, tmp_path / "keep.mcap")}
    code, err = replay_exit([str(field), "-o", str(tmp_path / name)], capsys)
    assert code == 2 and len(err.splitlines()) == 1, err
    assert all(w in err for w in words), err
    assert {p: digest(p) for p in kept} == kept
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.mcap", "keep.mcap", "short.csv"]


def test_default_output_is_not_replaced_without_force(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    field = short_log(tmp_path)
    default = tmp_path / "short.replay.mcap"
    default.write_bytes(b"an earlier replay")
    code, err = replay_exit([str(field)], capsys)
    assert code == 2 and "short.replay.mcap" in err and "--force" in err
    assert default.read_bytes() == b"an earlier replay"
    assert main(["replay", str(field), "--force"]) == 0
    assert RunLog.open(default).complete
    assert not list(tmp_path.glob("*.part"))


@pytest.mark.parametrize("rpm", ["nan", "0", "-1500", "inf", "599", "3001"])
def test_engine_rpm_out_of_range_is_refused(tmp_path, capsys, rpm):
    """NaN gave a log with a swash of 1e300 rad and exit 0; 0 and -1500 ran too."""
    text = "time_s,pilot_bucket_a_bar,p_pump_bar\n0,0,20\n0.01,1,21\n0.02,2,22\n"
    field = tmp_path / "noengine.csv"
    field.write_text(text)
    code, err = replay_exit([str(field), "-o", str(tmp_path / "n.mcap"), "--engine-rpm", rpm],
                            capsys)
    assert code == 2 and len(err.splitlines()) == 1
    assert "--engine-rpm" in err and "600 to 3000 r/min" in err
    assert not (tmp_path / "n.mcap").exists()


def test_an_unknown_soil_names_the_option_before_the_log_is_read(tmp_path, capsys,
                                                                  monkeypatch):
    """The model's check named the scenario field soil.type, which the user did not write."""
    def unread(*args, **kwargs):
        raise AssertionError("the log was read before --soil was checked")

    monkeypatch.setattr("twin.io.field.read_field_log", unread)
    code, err = replay_exit([str(short_log(tmp_path, rows=10)), "-o", str(tmp_path / "r.mcap"),
                             "--mode", "full", "--soil", "peat"], capsys)
    assert code == 2
    assert err == ("twin replay: --soil: unknown soil type 'peat' (expected one of clay, "
                   "dense_sand, gravel, loam, loose_sand, or none)")
    assert not (tmp_path / "r.mcap").exists()


def test_log_stretched_by_a_wrong_time_stamp_names_the_row(tmp_path, capsys):
    """One time stamp of 1e300 s imported with a warning, then replay asked numpy for
    1e303 steps: 'Maximum allowed size exceeded'."""
    field = short_log(tmp_path, rows=10)
    lines = field.read_text().splitlines()
    row = len(lines) - 4  # 1-based line number of the sixth-last line
    cells = lines[row - 1].split(",")
    lines[row - 1] = ",".join(["1e300", *cells[1:]])
    field.write_text("\n".join(lines) + "\n")
    code, err = replay_exit([str(field), "-o", str(tmp_path / "ht.mcap")], capsys)
    assert code == 2 and len(err.splitlines()) == 1, err
    assert f"ends at row {row} (t = 1e+300 s)" in err and "at most 3600 s" in err
    assert not (tmp_path / "ht.mcap").exists()


def test_output_is_written_whole_or_not_at_all(tmp_path):
    """The replay's output helper: the old file stays on an error, the .part goes; a
    directory made at the output meanwhile is one line, not IsADirectoryError."""
    from twin.errors import TwinInputError
    from twin.outputs import part_path
    from twin.outputs import written_atomically as replacing

    out = tmp_path / "run.mcap"
    out.write_bytes(b"old")
    with pytest.raises(RuntimeError), replacing(out, replace=True) as tmp:
        tmp.write_bytes(b"half")
        raise RuntimeError("the replay failed")
    assert out.read_bytes() == b"old" and not part_path(out).exists()
    with replacing(out, replace=True) as tmp:
        tmp.write_bytes(b"new")
    assert out.read_bytes() == b"new"
    later = tmp_path / "later.mcap"
    with pytest.raises(TwinInputError, match="later.mcap: cannot write"), \
            replacing(later, replace=True) as tmp:
        tmp.write_bytes(b"new")
        later.mkdir()
    assert not part_path(later).exists()


def test_the_scenarios_ls_bleed_reaches_the_hydraulic_replay(tmp_path, monkeypatch):
    """A scenario's [circuit] ls_bleed_mm is the LS drain of the hydraulic replay and the
    calibration too, as of a full run (review: they kept the machine's 0.38 mm)."""
    from twin import replay as rp
    from twin.hydraulics.circuit import MACHINE_LS_DRAIN
    from twin.scenario import load_scenario

    scenario_file = SAMPLE.with_name(SAMPLE.stem + ".scenario.toml")
    text = scenario_file.read_text()
    if "[circuit]" in text:
        text = text.replace("[circuit]", "[circuit]\nls_bleed_mm = 0.75", 1)
    else:
        text += "\n[circuit]\nls_bleed_mm = 0.75\n"
    sc = tmp_path / "bleed.toml"
    sc.write_text(text)
    scenario = load_scenario(sc)
    assert rp.ls_bleed_of(scenario) == pytest.approx(0.75e-3)
    assert rp.ls_bleed_of(None) is None
    assert rp.replay_circuit_spec(ls_bleed_diameter=0.75e-3).ls_bleed_diameter == 0.75e-3
    assert rp.replay_circuit_spec().ls_bleed_diameter == MACHINE_LS_DRAIN
    seen = []
    real = rp.HydraulicReplayModel.__init__

    def spy(self, *args, **kwargs):
        seen.append(kwargs.get("ls_bleed_diameter"))
        real(self, *args, **kwargs)

    monkeypatch.setattr(rp.HydraulicReplayModel, "__init__", spy)
    short = short_log(tmp_path, rows=40)
    assert main(["replay", str(short), "-o", str(tmp_path / "r.mcap"), "--scenario",
                 str(sc)]) == 0
    assert main(["calibrate", str(short), "--params", "swash.damping", "--max-replays", "1",
                 "--scenario", str(sc)]) == 0
    assert seen == [pytest.approx(0.75e-3)] * 2


def test_a_stopped_full_replay_replaces_nothing(tmp_path, monkeypatch, capsys):
    """Ctrl-C in a full replay: simulate() stops and returns, and the cut log replaced -o
    (with --force) under exit 0 (re-audit N2). Now exit 130 and -o as it was."""
    from twin import cosim

    real_step, calls = cosim.step, []

    def stopped_at_the_50th_step(model, s):
        calls.append(1)
        if len(calls) == 50:
            raise KeyboardInterrupt
        return real_step(model, s)

    monkeypatch.setattr(cosim, "step", stopped_at_the_50th_step)
    out = tmp_path / "full.mcap"
    out.write_bytes(b"an earlier replay")
    assert main(["replay", str(short_log(tmp_path, rows=100)), "-o", str(out), "--mode", "full",
                 "--scenario", str(SCENARIO), "--soil", "none", "--force"]) == 130
    assert out.read_bytes() == b"an earlier replay"
    assert not list(tmp_path.glob("*.part"))


@pytest.mark.parametrize("rate", ["1e-6", "0.5", "2000", "inf", "nan"])
def test_log_rate_outside_1_hz_to_the_step_rate_is_refused(tmp_path, capsys, rate):
    """--log-rate 1e-6 logged one sample, inf and 1e9 passed (re-audit N7)."""
    short = short_log(tmp_path, rows=40)
    assert main(["replay", str(short), "-o", str(tmp_path / "r.mcap"), "--log-rate", rate]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--log-rate" in err
    assert not (tmp_path / "r.mcap").exists()


def test_ctrl_c_during_the_full_model_build_stops_the_replay(tmp_path, capsys,
                                                            ctrl_c_inside_the_model_build):
    """The full replay built its CasADi model outside the Ctrl-C guard of run, the hydraulic
    replay and calibrate: a Ctrl-C swallowed in the build let the replay complete and
    replace -o. It is held and raised after the build: exit 130, -o as it was."""
    out = tmp_path / "full.mcap"
    out.write_bytes(b"an earlier replay")
    assert main(["replay", str(short_log(tmp_path, rows=20)), "-o", str(out), "--mode", "full",
                 "--scenario", str(SCENARIO), "--soil", "none", "--force"]) == 130
    assert out.read_bytes() == b"an earlier replay"
    assert "interrupted" in capsys.readouterr().err
    assert not list(tmp_path.glob("*.part"))


def test_a_hydraulic_replay_keeps_the_scenarios_parameter_overrides(tmp_path):
    """The replay log attaches the pump file's own text: the scenario's pump_overrides go
    in parameter_overrides.json beside it, so that twin report marks the replay's margin."""
    import json as _json  # noqa: PLC0415

    from twin.analysis.run_report import pump_marks  # noqa: PLC0415

    short = _first_rows(tmp_path, 100)  # 0.5 s
    scenario = tmp_path / "moved.toml"
    scenario.write_text(SCENARIO.read_text() + '\n[circuit.pump_overrides]\n'
                        'fc.preload_shift = "-0.33 mm"\n')
    out = tmp_path / "moved.mcap"
    assert main(["replay", str(short), "-o", str(out), "--scenario", str(scenario)]) == 0
    log = RunLog.open(out)
    record = _json.loads(log.attachments["parameter_overrides.json"].data)
    assert record == {"pump": {"fc": {"preload_shift": "-0.33 mm"}}}
    assert pump_marks(log).margin_pa / 1e5 == pytest.approx(12.4, abs=0.1)
