"""twin replay of a log that carries the swing: a twin run of the swing drive, read back as a
field log (its swing pilots and motor port pressures through the channel table), replayed
in hydraulics mode (the swing section on the logged port pressures) and in full mode (the
machine with the swing drive, driven by the logged pilots)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin import replay as rp
from twin.cli import main
from twin.cosim import TwinModel, simulate
from twin.errors import TwinInputError
from twin.hydraulics.circuit import SWING
from twin.io.field import read_field_log
from twin.io.reader import RunLog
from twin.io.sim_log import RunRecorder
from twin.scenario import FUNCTIONS, parse_scenario

DURATION_S = 2.5


def _swing_scenario() -> dict:
    """The swing alone, a valve table: half stroke from 0.2 s, centred at 1.6 s (braked on
    the crossover reliefs); the boom lifts a little at the same time (two sections
    share the pump); ideal engine, no soil."""
    return {
        "engine": {"speed_rpm": 1500, "model": "ideal"},
        "initial": {"boom_deg": 20.0, "arm_deg": 20.0, "bucket_deg": 20.0},
        "operator": {"kind": "valve-table", "valve": [
            {"function": "swing", "time_s": [0.0, 0.2, 0.5, 1.3, 1.6, 10.0],
             "opening_pct": [0.0, 0.0, 60.0, 60.0, 0.0, 0.0]},
            {"function": "boom", "time_s": [0.0, 0.4, 0.7, 1.2, 1.5, 10.0],
             "opening_pct": [0.0, 0.0, 40.0, 40.0, 0.0, 0.0]}]},
        "run": {"duration_s": DURATION_S, "log_rate_hz": 200.0},
    }


@pytest.fixture(scope="module")
def swing_log(tmp_path_factory) -> tuple:
    """A twin run of the swing scenario at 200 Hz (a field logger's rate), and its path."""
    path = tmp_path_factory.mktemp("swing") / "swing.mcap"
    model = TwinModel.from_scenario(parse_scenario(_swing_scenario(), "swing.toml"), None,
                                    compile=False)
    rec = RunRecorder(path, model)
    simulate(model, on_sample=rec)
    rec.close()
    return path, RunLog.open(path)


def _on(t_ref, t, y):
    return np.interp(t_ref, t, y)


def test_a_swing_log_reads_with_its_swing_channels_and_replays_the_swing(swing_log):
    path, _ = swing_log
    log = read_field_log(path)
    assert {"pilot_swing_a", "pilot_swing_b", "p_swing_a", "p_swing_b", "swing"} <= set(log.names)
    assert rp.replay_functions(log) == (*FUNCTIONS, SWING)
    inputs = rp.inputs_from_field(log)
    assert inputs.functions == (*FUNCTIONS, SWING)
    assert not any("ignored" in n for n in inputs.notes)  # the swing pilots are used
    assert not any("p_swing" in n for n in inputs.notes)  # its ports are measured


def test_hydraulic_replay_of_a_swing_log_replays_the_pump(swing_log):
    # The swing section on the logged port pressures: the pump is replayed (measured here:
    # p_s 1.0 bar RMS, swash 0.05 deg RMS over the log). The section's own flow is only
    # where the port pressure moves slowly (1.1-1.3 s, running on ~29 l/min: 4.1 l/min RMS): on a
    # pressure source a wide-open port's flow follows tiny pressure errors, so through the
    # start on the crossover relief and the overrun (port A cavitating) it is ~50 l/min off
    # (a limitation of replaying ports as pressures, README "Field logs").
    path, run = swing_log
    log = read_field_log(path)
    model = rp.HydraulicReplayModel(functions=rp.replay_functions(log), compile=False)
    result = rp.replay(log, model=model, log_rate_hz=200.0)
    pump = run.channels("/pump")
    for name, tol in (("p_s_pa", 2e5), ("swash_rad", math.radians(0.1))):
        t, y = result.channel("/pump", name)
        assert np.sqrt(np.mean((_on(pump.time, t, y) - pump[name]) ** 2)) < tol, name
    t, q_a = result.channel("/valve/swing", "q_a_m3s")
    sd = run.channels("/swing_drive")
    running = (sd.time >= 1.1) & (sd.time < 1.3)
    q_ref = sd["q_a_m3s"][running]
    assert q_ref.min() > 20 / 6e4  # m3/s: the swing runs on ~29 l/min
    err = _on(sd.time[running], t, q_a) - q_ref
    assert np.sqrt(np.mean(err ** 2)) < 0.2 * q_ref.max()  # measured: 4.1 of 29.7 l/min


def test_a_model_without_the_swing_section_refuses_a_swing_log(swing_log):
    log = read_field_log(swing_log[0])
    with pytest.raises(ValueError, match="replay_functions"):
        rp.HydraulicReplayModel(compile=False).run(rp.inputs_from_field(log))


def test_full_replay_turns_the_machine_as_the_logged_run(swing_log, monkeypatch):
    monkeypatch.setenv("TWIN_NO_CODEGEN", "1")
    path, run = swing_log
    result = rp.replay(read_field_log(path), mode="full", log_rate_hz=200.0)
    assert SWING in result.topics[rp.tp.OPERATOR][0].names[-3]  # p_pilot_swing_b_pa
    t, swing = result.channel("/joints", "q_swing_rad")
    ref = run.channels("/joints")
    # the same machine, driven by the logged (200 Hz, interpolated) pilots
    err = np.degrees(_on(ref.time, t, swing) - ref["q_swing_rad"])
    assert math.degrees(ref["q_swing_rad"][-1]) > 20.0
    assert np.abs(err).max() < 0.2  # deg (measured 0.08)
    t, p_a = result.channel("/swing_drive", "p_a_pa")
    sd = run.channels("/swing_drive")
    e = _on(sd.time, t, p_a) - sd["p_a_pa"]
    # measured: 3.2 bar RMS of the 207 bar peak (17 bar at most, on the relief at the start)
    assert np.sqrt(np.mean(e ** 2)) < 0.03 * sd["p_a_pa"].max()


def test_twin_replay_of_a_swing_log_from_the_command_line(swing_log, tmp_path, monkeypatch):
    monkeypatch.setenv("TWIN_NO_CODEGEN", "1")
    out = tmp_path / "replay.mcap"
    assert main(["replay", str(swing_log[0]), "-o", str(out), "--log-rate", "100"]) == 0
    topics = RunLog.open(out).topics
    assert "/valve/swing" in topics
    assert "p_pilot_swing_a_pa" in topics["/operator"].names


def _csv(tmp_path, columns: dict) -> object:
    """A short field log (CSV, 10 ms rows) of the given columns, read back; "" is empty."""
    path = tmp_path / "field.csv"
    names = ["time_s", "engine_speed_rpm", *columns]
    rows = [[f"{0.01 * i:g}", f"{1500 + i}", *(c[i] for c in columns.values())]
            for i in range(5)]
    path.write_text("\n".join(",".join(r) for r in [names, *rows]) + "\n")
    return read_field_log(path)


def test_a_swing_pilot_without_values_is_named_as_such(tmp_path):
    # it was "pilot channels of no modelled function ignored": the swing is one
    log = _csv(tmp_path, {"pilot_boom_a_bar": ["0", "1", "2", "1", "0"],
                          "pilot_swing_a_bar": [""] * 5, "pilot_swing_b_bar": [""] * 5})
    inputs = rp.inputs_from_field(log)
    assert inputs.functions == FUNCTIONS
    assert inputs.notes[0] == ("pilot channels without a valid value ignored: pilot_swing_a, "
                               "pilot_swing_b")
    assert not any("no modelled function" in n for n in inputs.notes)


def test_no_usable_pilot_lists_only_the_pilots_with_values(tmp_path):
    log = _csv(tmp_path, {"pilot_swing_a_bar": [""] * 5})
    with pytest.raises(TwinInputError) as err:
        rp.inputs_from_field(log)
    assert "(pilot channels with values: none)" in str(err.value)


def test_swing_pressures_without_a_swing_pilot_say_the_swing_is_not_driven(tmp_path):
    # p_swing_a/_b were left out without a word: a logger (or mapping) that lacks the swing
    # pilot replays a machine whose swing did not move
    ramp = ["0", "1", "2", "1", "0"]
    log = _csv(tmp_path, {"pilot_boom_a_bar": ramp, "p_swing_a_bar": ["5", "80", "120", "60",
                                                                       "5"]})
    inputs = rp.inputs_from_field(log)
    assert inputs.functions == FUNCTIONS
    assert ("the swing is not driven: the log has swing motor pressures (p_swing_a) but no "
            "swing pilot with values (pilot_swing_a/_b)") in inputs.notes
    with_pilot = _csv(tmp_path, {"pilot_swing_a_bar": ramp, "p_swing_a_bar": ramp})
    assert not any("not driven" in n for n in rp.inputs_from_field(with_pilot).notes)


def test_a_full_replay_starts_the_swing_where_the_log_does(tmp_path, monkeypatch):
    # it started at 0 deg: a log that starts at 30 deg compared at 30 deg RMS error
    monkeypatch.setenv("TWIN_NO_CODEGEN", "1")
    log = _csv(tmp_path, {"pilot_swing_a_bar": ["0", "0.5", "1", "0.5", "0"],
                          "swing_deg": ["30", "30.01", "30.03", "30.02", "30"]})
    result = rp.replay(log, mode="full", log_rate_hz=1000.0)
    t, swing = result.channel("/joints", "q_swing_rad")
    assert math.degrees(swing[0]) == pytest.approx(30.0, abs=1e-9)


def test_full_replay_without_a_scenario_starts_at_the_logged_cylinder_lengths(swing_log,
                                                                              monkeypatch):
    # a twin run log carries x_boom/x_arm/x_bucket: the replay's machine starts there (it
    # started at mid-stroke, 110 mm off the boom's logged length)
    monkeypatch.setenv("TWIN_NO_CODEGEN", "1")
    path, run = swing_log
    result = rp.replay(read_field_log(path), mode="full", log_rate_hz=200.0)
    assert any("logged cylinder lengths" in n for n in result.notes)
    for f in FUNCTIONS:
        t, length = result.channel(f"/cylinder/{f}", "length_m")
        ref = run.channels(f"/cylinder/{f}")
        assert abs(length[0] - ref["length_m"][0]) < 1e-4, f  # m


def test_a_scenario_without_the_drive_gets_it_for_a_swing_log_and_says_so(swing_log,
                                                                          monkeypatch):
    monkeypatch.setenv("TWIN_NO_CODEGEN", "1")
    sc = parse_scenario({"engine": {"speed_rpm": 1500, "model": "ideal"},
                         "operator": {"kind": "valve-table", "valve": [
                             {"function": "boom", "time_s": [0, 1], "opening_pct": [0, 0]}]},
                         "run": {"duration_s": 1.0}}, "plain.toml")
    result = rp.replay(read_field_log(swing_log[0]), mode="full", scenario=sc,
                       log_rate_hz=100.0)
    assert any("swing drive (bundled) is added" in n for n in result.notes)
    assert "/swing_drive" in result.topics
