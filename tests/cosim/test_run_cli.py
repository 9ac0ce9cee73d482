"""``twin run``: the log, the summary, and refusals of bad scenarios (one line, exit 2)."""

import json
import math
import warnings
from pathlib import Path

import pytest

from twin.cli import main
from twin.errors import SimulationDiverged
from twin.resources import bundled_path

TABLE = bundled_path("scenarios", "table-7-10-duty-cycle.toml")
DIG = bundled_path("scenarios", "dig-clay-1500rpm.toml")


def test_run_writes_a_log_and_a_json_summary(tmp_path, capsys):
    out = tmp_path / "run.mcap"
    assert main(["run", str(DIG), "-o", str(out), "--duration-s", "0.3", "--json"]) == 0
    fig = json.loads(capsys.readouterr().out)
    for key in ("cycle_time_s", "bucket_fill_kg", "fc_dp_mean_bar", "p_peak_bar",
                "loop_residual_max_m", "energy_balance_rel_error", "realtime_factor"):
        assert key in fig
    assert fig["status"] == "complete"
    # the bundled plan asks no section and not the pump more than they give
    assert fig["plan_excess"] == []
    # a tip-space plan: the summary says how far the tip is from it (0.3 s: starting)
    assert 0.0 < fig["tip_error_rms_m"] <= fig["tip_error_max_m"] < 0.1
    from twin.io.reader import RunLog
    log = RunLog.open(out)
    assert log.complete
    t, _, unit = log.channel("/pump", "p_s_pa")
    assert unit == "Pa" and len(t) == 301  # 1 kHz log over 0.3 s, t = 0 included
    assert "scenario.toml" in log.attachments
    assert not list(tmp_path.glob("*.part"))


def test_the_plan_check_names_where_a_tip_space_lift_and_dump_asks_too_much(tmp_path, capsys):
    """The bundled clay dig planned as a tip-space quintic throughout: turning the bucket
    through 150 deg while the tip rises, the arm reverses inside the lift-to-dump segment
    and the plan asks the pump 175 l/min of its 126 at 1500 r/min (12.6-14.1 s)."""
    tip_only = _tip_space_throughout(tmp_path)
    assert main(["run", str(tip_only), "-o", str(tmp_path / "r.mcap"), "--duration-s",
                 "0.05", "--json"]) == 0
    fig = json.loads(capsys.readouterr().out)
    pump = [e for e in fig["plan_excess"] if e["function"] == "pump"]
    assert len(pump) == 1 and pump[0]["reach_lpm"] == pytest.approx(84 * 1500 / 1000)
    assert 12.0 < pump[0]["t_peak_s"] < 14.5 and pump[0]["asked_lpm"] > 150


def _tip_space_throughout(tmp_path):
    """The bundled clay dig with every segment a tip-space quintic (no ``interpolate``)."""
    text = DIG.read_text()
    assert 'interpolate = "cylinder"\n' in text
    path = tmp_path / "tip-only.toml"
    path.write_text(text.replace('interpolate = "cylinder"\n', ""))
    return path


def _bad(tmp_path, text_from, old, new):
    text = Path(text_from).read_text()
    assert old in text
    p = tmp_path / "bad.toml"
    p.write_text(text.replace(old, new, 1))
    return p


@pytest.mark.parametrize("source,old,new,field", [
    (TABLE, "speed_rpm = 1000", "speed_rmp = 1000", "engine.speed_rmp"),       # unknown key
    (TABLE, "duration_s = 13.0", "duration_ms = 13.0", "run.duration_ms"),    # wrong unit
    (DIG, "bucket_width_m = 0.75", "bucket_width_m = -0.75", "soil.bucket_width_m"),
    (DIG, 'type = "clay"', 'type = "peat"', "soil.type"),                     # no such soil
    (DIG, "z_m = -0.22", "z_m = -9.0", "operator.via[3]"),                    # out of reach
    (TABLE, "boom_mm = 1900.0", "boom_mm = 2900.0", "initial.boom_mm"),       # past stroke
    (DIG, "t_s = 5.5", "t_s = 1.0", "operator"),                               # times decrease
])
def test_bad_scenarios_are_refused_before_the_run(tmp_path, capsys, source, old, new, field):
    bad = _bad(tmp_path, source, old, new)
    out = tmp_path / "run.mcap"
    out.write_bytes(b"an older log")
    assert main(["run", str(bad), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert str(bad) in err and field in err
    assert out.read_bytes() == b"an older log"  # nothing already written is lost


def test_missing_scenario_and_bad_output(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.toml")]) == 2
    assert "not found" in capsys.readouterr().err
    assert main(["run", str(TABLE), "-o", str(tmp_path / "run.txt")]) == 2
    assert ".mcap" in capsys.readouterr().err


def test_a_diverging_run_stops_with_a_message_and_keeps_its_log(tmp_path, capsys):
    # a divergence limit below the working pressures makes the run stop early
    bad = _bad(tmp_path, TABLE, "log_rate_hz = 1000.0",
               "log_rate_hz = 1000.0\ndivergence_pressure_bar = 150.0")
    out = tmp_path / "run.mcap"
    out.write_bytes(b"an older log")
    assert main(["run", str(bad), "-o", str(out)]) == 3
    err = capsys.readouterr().err.strip()
    failed = tmp_path / "run.failed.mcap"
    assert "diverged" in err and len(err.splitlines()) == 1
    assert str(bad) in err and str(failed) in err  # names the scenario and the kept log
    assert out.read_bytes() == b"an older log"  # a failed run never replaces the -o log (#1)
    from twin.io.reader import RunLog
    log = RunLog.open(failed)
    assert log.run_end["status"].startswith("failed")
    t, p, _ = log.channel("/pump", "p_s_pa")
    assert len(t) > 100 and t[-1] < 13.0
    assert not list(tmp_path.glob("*.part"))


def test_a_state_running_away_is_one_line_without_numpy_warnings(capsys, monkeypatch):
    """A state that runs away overflows numpy on its way to the divergence check: numpy's
    overflow RuntimeWarning printed two lines from the core before the one-line message.
    (A 1e30 mm spring preload did this; it is refused as out of range now, so the circuit's
    step is made to run away here.)"""
    from twin import cosim  # noqa: PLC0415
    from twin.hydraulics.circuit import FixedStepIntegrator  # noqa: PLC0415

    real_step, real_initial, calls = FixedStepIntegrator.step, cosim.initial_state, []

    def initial_state(model):
        s = real_initial(model)  # its settling steps are not the run's
        calls.append(0)
        return s

    def step(self, x, u):
        out = real_step(self, x, u)
        if calls:
            calls.append(1)
            if len(calls) > 3:  # the third step of the run runs away: x @ x overflows
                return out * 1e200
        return out

    monkeypatch.setattr(cosim, "initial_state", initial_state)
    monkeypatch.setattr(FixedStepIntegrator, "step", step)
    argv = ["run", str(DIG), "--no-log", "--set", "run.duration_s=0.05"]
    with warnings.catch_warnings():  # a warning would have been printed: make it fail
        warnings.simplefilter("error", RuntimeWarning)
        assert main(argv) == 3
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "diverged" in err and "Warning" not in err


def _at_steps(monkeypatch, actions: dict) -> None:
    """Call ``actions[n]()`` at the n-th macro step, before it (an action may raise, as a
    numerical failure or Ctrl-C would)."""
    from twin import cosim  # noqa: PLC0415

    real, calls = cosim.step, []

    def step(model, s):
        calls.append(1)
        if len(calls) in actions:
            actions[len(calls)]()
        return real(model, s)

    monkeypatch.setattr(cosim, "step", step)


def _stop_at_step(monkeypatch, n: int, error: BaseException) -> None:
    """Make the n-th macro step raise ``error`` (as a numerical failure or Ctrl-C would)."""
    _at_steps(monkeypatch, {n: _raising(error)})


def _raising(error: BaseException):
    def stop():
        raise error
    return stop


def _another_process_writes(path: Path):
    """What another process does while the run goes on: it writes ``path``."""
    return lambda: path.write_bytes(b"KNOWN-CONTENT")


def _status(path: Path) -> str:
    from twin.io.reader import RunLog  # noqa: PLC0415
    return RunLog.open(path).run_end["status"]


def test_a_crash_marks_the_log_failed_and_keeps_the_older_log(tmp_path, monkeypatch):
    """An exception other than a divergence was logged as 'complete' over the old log (#2)."""
    _stop_at_step(monkeypatch, 150, FloatingPointError("injected at step 150"))
    out = tmp_path / "run.mcap"
    out.write_bytes(b"an older log")
    with pytest.raises(FloatingPointError):  # a bug, not a user error: the traceback stays
        main(["run", str(TABLE), "-o", str(out), "--duration-s", "0.3"])
    assert out.read_bytes() == b"an older log"
    assert _status(tmp_path / "run.failed.mcap") == "failed: FloatingPointError: injected at " \
                                                    "step 150"
    assert not list(tmp_path.glob("*.part"))


def test_ctrl_c_keeps_the_older_log_and_the_stopped_one_beside_it(tmp_path, monkeypatch,
                                                                   capsys):
    _stop_at_step(monkeypatch, 100, KeyboardInterrupt())
    out = tmp_path / "run.mcap"
    out.write_bytes(b"an older log")
    assert main(["run", str(TABLE), "-o", str(out), "--duration-s", "0.3"]) == 130
    stopped = tmp_path / "run.interrupted.mcap"
    assert out.read_bytes() == b"an older log"
    assert _status(stopped) == "interrupted"
    assert f"log: {stopped}" in capsys.readouterr().out


def test_a_log_that_appeared_during_the_run_is_not_replaced(tmp_path, monkeypatch, capsys):
    """A file written at -o 2.5 s into a run (absent at its start) was replaced by the
    finished log, exit 0 (user audit). Now the log is kept beside it, in one line, exit 2."""
    out = tmp_path / "ap.mcap"
    _at_steps(monkeypatch, {20: _another_process_writes(out)})
    assert main(["run", str(TABLE), "-o", str(out), "--duration-s", "0.05"]) == 2
    err = capsys.readouterr().err.strip()
    kept = tmp_path / "ap.new.mcap"
    assert err == (f"twin run: {out}: a file appeared here while the command ran: not "
                   f"replaced; the result is in {kept} (expected another output name)")
    assert out.read_bytes() == b"KNOWN-CONTENT"
    assert _status(kept) == "complete"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ap.mcap", "ap.new.mcap"]


def test_a_log_there_before_the_run_is_replaced_by_a_complete_run(tmp_path, monkeypatch):
    """Documented: twin run replaces -o with a run that completed, also when the file there
    was rewritten while it ran."""
    out = tmp_path / "run.mcap"
    out.write_bytes(b"an older log")
    _at_steps(monkeypatch, {20: _another_process_writes(out)})
    assert main(["run", str(TABLE), "-o", str(out), "--duration-s", "0.05"]) == 0
    assert _status(out) == "complete"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"]


def test_an_interrupted_log_that_appeared_during_the_run_is_not_replaced(
        tmp_path, monkeypatch, capsys):
    stopped = tmp_path / "run.interrupted.mcap"
    _at_steps(monkeypatch, {10: _another_process_writes(stopped),
                            20: _raising(KeyboardInterrupt())})
    out = tmp_path / "run.mcap"
    assert main(["run", str(TABLE), "-o", str(out), "--duration-s", "0.05"]) == 130
    kept = tmp_path / "run.interrupted.new.mcap"
    assert stopped.read_bytes() == b"KNOWN-CONTENT" and _status(kept) == "interrupted"
    assert f"log: {kept}" in capsys.readouterr().out
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([kept.name, stopped.name])


def test_a_failed_log_that_appeared_during_the_run_is_not_replaced(
        tmp_path, monkeypatch, capsys):
    from twin.errors import SimulationDiverged  # noqa: PLC0415

    failed = tmp_path / "run.failed.mcap"
    _at_steps(monkeypatch, {10: _another_process_writes(failed),
                            20: _raising(SimulationDiverged("injected at step 20"))})
    out = tmp_path / "run.mcap"
    assert main(["run", str(TABLE), "-o", str(out), "--duration-s", "0.05"]) == 3
    kept = tmp_path / "run.failed.new.mcap"
    err = capsys.readouterr().err.strip()
    assert err.endswith(f"injected at step 20; the log so far is in {kept}")
    assert failed.read_bytes() == b"KNOWN-CONTENT"
    assert _status(kept) == "failed: injected at step 20"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([kept.name, failed.name])


def test_an_earlier_failed_log_is_replaced_by_the_next_failed_run(tmp_path, monkeypatch):
    """Documented: RUN.failed.mcap holds the last failed run's log."""
    failed = tmp_path / "run.failed.mcap"
    failed.write_bytes(b"an earlier failed log")
    _stop_at_step(monkeypatch, 20, FloatingPointError("injected at step 20"))
    with pytest.raises(FloatingPointError):
        main(["run", str(TABLE), "-o", str(tmp_path / "run.mcap"), "--duration-s", "0.05"])
    assert _status(failed) == "failed: FloatingPointError: injected at step 20"
    assert sorted(p.name for p in tmp_path.iterdir()) == [failed.name]


def test_ctrl_c_before_the_first_step_keeps_the_older_log(tmp_path, monkeypatch, capsys):
    from twin import cosim  # noqa: PLC0415

    def initial_state(model):  # Ctrl-C while the circuit settles, before the step loop
        raise KeyboardInterrupt
    monkeypatch.setattr(cosim, "initial_state", initial_state)
    out = tmp_path / "run.mcap"
    out.write_bytes(b"an older log")
    assert main(["run", str(TABLE), "-o", str(out), "--duration-s", "0.3"]) == 130
    assert capsys.readouterr().err.strip() == "twin run: interrupted"
    assert out.read_bytes() == b"an older log"
    assert _status(tmp_path / "run.interrupted.mcap") == "interrupted"


def test_a_nan_pilot_is_a_divergence_with_a_failed_log(tmp_path, monkeypatch, capsys):
    """A NaN operator command ran to a 'complete' run with NaN pilots (#7)."""
    from twin.motion.operator import ValveTableOperator  # noqa: PLC0415

    real = ValveTableOperator.command

    def command(self, t, *args, **kwargs):
        cmd = real(self, t, *args, **kwargs)
        return cmd * float("nan") if t > 0.05 else cmd
    monkeypatch.setattr(ValveTableOperator, "command", command)
    out = tmp_path / "run.mcap"
    assert main(["run", str(TABLE), "-o", str(out), "--duration-s", "0.3"]) == 3
    err = capsys.readouterr().err.strip()
    assert "operator command not finite at t = 0.050 s" in err and len(err.splitlines()) == 1
    assert not out.exists()
    assert _status(tmp_path / "run.failed.mcap").startswith("failed: operator command not")


def test_json_of_a_diverged_run_is_its_figures_so_far(tmp_path, capsys):
    """--json printed nothing on stdout for a run that diverged (user audit, round 8)."""
    out = tmp_path / "run.mcap"
    argv = ["run", str(TABLE), "-o", str(out), "--json", "--duration-s", "0.05",
            "--set", "run.divergence_pressure_bar=25"]  # below the standby pressure
    assert main(argv) == 3
    captured = capsys.readouterr()
    fig = json.loads(captured.out)  # strict JSON: one object, nothing else on stdout
    assert fig["status"] == "diverged" and fig["t_end_s"] == 0.0
    assert fig["log"] == str(tmp_path / "run.failed.mcap")
    assert fig["fc_dp_mean_bar"] is None  # never moved: undefined, null
    assert captured.err.count("\n") == 1 and "simulation diverged" in captured.err


def test_json_of_a_diverged_run_has_its_plan_excess(tmp_path, capsys):
    """The diverged run's JSON had its figures but not plan_excess, which the completed
    run's has (audit): the plan check does not depend on how far the run got."""
    tip_only = _tip_space_throughout(tmp_path)  # the plan with a pump excess (test above)
    argv = ["run", str(tip_only), "--no-log", "--json", "--duration-s", "0.05",
            "--set", "run.divergence_pressure_bar=25"]  # below the standby pressure
    assert main(argv) == 3
    fig = json.loads(capsys.readouterr().out)
    assert fig["status"] == "diverged"
    pump = [e for e in fig["plan_excess"] if e["function"] == "pump"]
    assert len(pump) == 1 and pump[0]["reach_lpm"] == pytest.approx(84 * 1500 / 1000)
    assert set(pump[0]) == {"function", "t_start_s", "t_end_s", "t_peak_s", "asked_lpm",
                            "reach_lpm"}


@pytest.mark.parametrize("error, status, code, says", [
    (SimulationDiverged("injected at step 150"), "diverged", 3, "simulation diverged: "),
    (KeyboardInterrupt(), "interrupted", 130, "interrupted"),
])
def test_json_of_a_run_stopped_midway_has_its_status(tmp_path, monkeypatch, capsys,
                                                     error, status, code, says):
    _stop_at_step(monkeypatch, 150, error)
    argv = ["run", str(TABLE), "--no-log", "--json", "--duration-s", "0.3"]
    assert main(argv) == code
    captured = capsys.readouterr()
    fig = json.loads(captured.out)
    assert fig["status"] == status and fig["t_end_s"] == pytest.approx(0.149)
    assert fig["e_engine_kj"] > 0 and "log" not in fig
    assert captured.err.startswith(f"twin run: {says}") and captured.err.count("\n") == 1


def _no_model_build(monkeypatch):
    """Fail if the model is built: the refusal must come before the run."""
    from twin.cosim import TwinModel  # noqa: PLC0415

    def refuse(*args, **kwargs):
        raise AssertionError("the model was built")
    monkeypatch.setattr(TwinModel, "from_scenario", refuse)


def test_output_onto_a_folder_is_refused_before_the_run(tmp_path, monkeypatch, capsys):
    """-o d.mcap (a folder) gave a traceback after the whole run and left d.mcap.part (#19)."""
    _no_model_build(monkeypatch)
    folder = tmp_path / "d.mcap"
    folder.mkdir()
    assert main(["run", str(TABLE), "-o", str(folder)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{folder}: -o: is a directory" in err
    assert folder.is_dir() and not any(folder.iterdir())
    assert not list(tmp_path.glob("*.part"))


@pytest.mark.parametrize("name", ["k.failed.mcap", "k.interrupted.mcap"])
def test_a_directory_where_an_unfinished_log_goes_is_refused_before_the_run(
        tmp_path, monkeypatch, capsys, name):
    """RUN.failed.mcap a directory: the failed log stayed at RUN.mcap.part, where the next
    run wrote over it (re-audit N9)."""
    _no_model_build(monkeypatch)
    (tmp_path / name).mkdir()
    assert main(["run", str(TABLE), "-o", str(tmp_path / "k.mcap")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{tmp_path / name}: -o: is a directory" in err


def test_the_log_may_not_overwrite_the_scenario(tmp_path, monkeypatch, capsys):
    """twin run scen.mcap -o scen.mcap turned the scenario into a log (re-audit N10)."""
    _no_model_build(monkeypatch)
    scenario = tmp_path / "scen.mcap"
    scenario.write_text(TABLE.read_text())
    assert main(["run", str(scenario), "-o", str(scenario)]) == 2
    assert "is the scenario" in capsys.readouterr().err
    assert scenario.read_text() == TABLE.read_text()


@pytest.mark.parametrize("value", ["1e7", "3600.001", "inf", "nan", "0", "-1", "1e-5"])
def test_duration_flag_is_held_to_the_scenario_bounds(tmp_path, monkeypatch, capsys, value):
    """--duration-s 1e7 skipped the scenario's 3600 s bound (#12); below one step nothing ran."""
    _no_model_build(monkeypatch)
    assert main(["run", str(TABLE), "--no-log", "--duration-s", value]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.startswith("twin run: --duration-s: duration ") and "to 3600 s" in err


@pytest.mark.parametrize("source,old,new,field,file", [
    (TABLE, "[circuit]\n", '[circuit]\npump = "nope.toml"\n', "circuit.pump", "nope.toml"),
    (TABLE, "[circuit]\n", '[circuit]\npump = "."\n', "circuit.pump",
     "is a directory (expected a TOML file)"),
    (TABLE, "[circuit]\n", '[circuit]\nvalve = "nope.toml"\n', "circuit.valve", "nope.toml"),
    (TABLE, "[circuit]\n", '[machine]\nurdf = "nope.urdf"\n\n[circuit]\n', "machine.urdf",
     "nope.urdf"),
    (TABLE, "[circuit]\n", '[machine]\nmachine = "nope.toml"\n\n[circuit]\n',
     "machine.machine", "nope.toml"),
    (DIG, 'model = "diesel"', 'model = "diesel"\nparams = "nope.toml"', "engine.params",
     "nope.toml"),
])
def test_a_bad_file_named_by_the_scenario_names_the_scenario_and_field(
        tmp_path, capsys, source, old, new, field, file):
    """'twin run: sc/nope.toml: file not found' did not say which scenario field (#17)."""
    bad = _bad(tmp_path, source, old, new)
    assert main(["run", str(bad), "--no-log"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert err.startswith(f"twin run: {bad}: {field}: ") and file in err


@pytest.mark.parametrize("source,old,new,field", [
    (TABLE, "duration_s = 13.0", "duration_s = nan", "run.duration_s"),          # #15
    (DIG, "ground_z_m = 0.0", "ground_z_m = nan", "terrain.ground_z_m"),        # #16
    (DIG, "x_m = 5.3", "x_m = inf", "operator.via[2].x_m"),                      # #18
    (TABLE, "duration_s = 13.0", "duration_s = true", "run.duration_s"),         # #9
    (TABLE, 'function = "arm"', 'function = "boom"', "operator"),               # #13
])
def test_non_numbers_and_conflicts_are_refused_in_one_line(tmp_path, capsys, source, old, new,
                                                           field):
    bad = _bad(tmp_path, source, old, new)
    assert main(["run", str(bad), "--no-log"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith(f"twin run: {bad}: {field}: ")


def test_ctrl_c_during_the_model_build_stops_the_run(tmp_path, capsys,
                                                    ctrl_c_inside_the_model_build):
    """A Ctrl-C while CasADi builds the model could be swallowed inside it and the run then
    completed and replaced -o (re-audit N1): it is held and raised after the build."""
    out = tmp_path / "run.mcap"
    out.write_bytes(b"an older log")
    assert main(["run", str(TABLE), "-o", str(out), "--duration-s", "0.05"]) == 130
    assert out.read_bytes() == b"an older log"
    assert "interrupted" in capsys.readouterr().err


def test_a_second_ctrl_c_while_the_log_closes_leaves_a_whole_log(tmp_path, monkeypatch, capsys):
    """Ctrl-C stops the run; a second one while the log is closed and renamed cut it short
    (no summary, left as .part; the process ended on the signal, re-audit S1). It is ignored
    there now: a whole RUN.interrupted.mcap and exit 130."""
    import os
    import signal

    from twin import cosim  # noqa: PLC0415
    from twin.io.sim_log import RunRecorder  # noqa: PLC0415

    real_step, real_close, steps = cosim.step, RunRecorder.close, []

    def first_ctrl_c(model, s):
        steps.append(1)
        if len(steps) == 30:
            raise KeyboardInterrupt
        return real_step(model, s)

    def second_ctrl_c(self, status="complete"):
        os.kill(os.getpid(), signal.SIGINT)
        real_close(self, status)

    monkeypatch.setattr(cosim, "step", first_ctrl_c)
    monkeypatch.setattr(RunRecorder, "close", second_ctrl_c)
    out = tmp_path / "run.mcap"
    assert main(["run", str(TABLE), "-o", str(out), "--duration-s", "0.1"]) == 130
    assert _status(tmp_path / "run.interrupted.mcap") == "interrupted"  # whole: no --recover
    assert not out.exists() and not list(tmp_path.glob("*.part"))


def test_a_run_leaves_another_runs_temporary_log_alone(tmp_path):
    """Two runs onto one -o wrote the same RUN.mcap.part and corrupted each other: the
    temporary name is per process now (RUN.mcap.<pid>.part)."""
    out = tmp_path / "run.mcap"
    others = [tmp_path / "run.mcap.part", tmp_path / "run.mcap.1.part"]  # old name, pid 1
    for other in others:
        other.write_bytes(b"another run, still writing")
    assert main(["run", str(TABLE), "-o", str(out), "--duration-s", "0.05", "--quiet"]) == 0
    assert _status(out) == "complete"
    assert all(o.read_bytes() == b"another run, still writing" for o in others)


def test_a_run_removes_the_temporary_log_of_a_killed_run(tmp_path):
    """A run killed by SIGKILL left RUN.mcap.<its pid>.part forever; the next run onto the same
    -o removes it (its writer has ended), and keeps a live process's (pid 1)."""
    with open("/proc/sys/kernel/pid_max") as f:
        killed = tmp_path / f"run.mcap.{int(f.read()) + 1}.part"
    killed.write_bytes(b"a killed run's")
    live = tmp_path / "run.mcap.1.part"
    live.write_bytes(b"another run, still writing")
    out = tmp_path / "run.mcap"
    assert main(["run", str(TABLE), "-o", str(out), "--duration-s", "0.01", "--quiet"]) == 0
    assert not killed.exists() and live.exists() and _status(out) == "complete"


def test_the_text_summary_gives_the_tip_error_of_a_tip_space_plan_only(capsys):
    assert main(["run", str(DIG), "--no-log", "--duration-s", "0.05", "--quiet"]) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if "tip error" in ln]
    assert len(lines) == 2 and "(RMS)" in lines[0] and "(max)" in lines[1]
    assert all(ln.endswith(" cm") and float(ln.split()[-2]) >= 0 for ln in lines)
    assert main(["run", str(TABLE), "--no-log", "--duration-s", "0.05", "--quiet"]) == 0
    assert "tip error" not in capsys.readouterr().out  # valve tables have no planned tip


def test_the_summary_title_names_the_overrides(tmp_path, capsys):
    """The scenario's name says 1000 r/min (Table 7.10); a run at 1500 says it was changed."""
    assert main(["run", str(TABLE), "--no-log", "--duration-s", "0.02", "--quiet",
                 "--set", "engine.speed_rpm=1500"]) == 0
    title = capsys.readouterr().out.splitlines()[0]
    assert title.endswith("(with --set engine.speed_rpm=1500): complete at t = 0.02 s")


def test_set_overrides_a_scenario_field_and_the_log_records_it(tmp_path):
    """twin run --set KEY=VALUE: the value reaches the run (the ideal engine turns the pump at
    1500 r/min instead of Table 7.10's 1000) and the log keeps the overrides beside the
    scenario it attaches, so that the two reproduce the run."""
    from twin.io.reader import RunLog

    out = tmp_path / "o.mcap"
    assert main(["run", str(TABLE), "-o", str(out), "--duration-s", "0.05", "--quiet",
                 "--set", "engine.speed_rpm=1500"]) == 0
    log = RunLog.open(out)
    assert log.channels("/pump")["shaft_speed_rad_s"][-1] == pytest.approx(1500 * math.pi / 30)
    assert log.metadata["overrides"] == "engine.speed_rpm=1500"
    assert log.attachments["overrides.txt"].data == b"--set engine.speed_rpm=1500\n"


@pytest.mark.parametrize("key, kind", [("engine.params", "TOML"), ("circuit.pump", "TOML"),
                                       ("circuit.valve", "TOML"), ("machine.urdf", "URDF")])
@pytest.mark.parametrize("quote", ["", '"'])
def test_set_naming_a_directory_says_so(tmp_path, capsys, key, kind, quote):
    """--set engine.params=/some/dir was "cannot read the value" (a bare path that does not
    end in .toml), quoted "cannot read (Is a directory)"."""
    folder = tmp_path / "sets"
    folder.mkdir()
    argv = ["run", str(TABLE), "-o", str(tmp_path / "o.mcap"), "--duration-s", "0.05",
            "--set", f"{key}={quote}{folder}{quote}"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.endswith(f": {key}: {folder}: is a directory (expected a {kind} file)\n")
    assert [p.name for p in tmp_path.iterdir()] == ["sets"]  # nothing written


@pytest.mark.parametrize("sets, words", [
    (["engine.speed_rpm=1500,2000"], "one value per --set"),
    (["engine.speed_rpm=fast"], "--set engine.speed_rpm=fast"),
    # "engine.speed_rpm: Input should be a valid number", without the unit (user audit)
    (["engine.speed_rpm=1500 rpm"], "engine.speed_rpm: '1500 rpm' is not a number (expected "
                                    "a number in r/min; the unit is in the key's name)"),
    (["engine.nope=1"], "unknown key"),
    (["engine.speed_rpm=1500", "engine.speed_rpm=2000"], "set twice"),
    (["speed"], "KEY="),
])
def test_bad_set_is_one_line_before_the_run(tmp_path, capsys, sets, words):
    out = tmp_path / "o.mcap"
    argv = ["run", str(TABLE), "-o", str(out), "--duration-s", "0.05"]
    for s in sets:
        argv += ["--set", s]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err
    assert not list(tmp_path.iterdir())  # nothing written
