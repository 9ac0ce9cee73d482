"""``twin sweep``: the table, the refusals (one line, exit 2, nothing written), the backends
giving the same figures, a diverged case, Ctrl-C. Every case is 0.05 s of Table 7.10."""

import csv
import json
import multiprocessing
import threading

import pytest

import twin.sweep
from twin.cli import main
from twin.resources import bundled_path

TABLE = bundled_path("scenarios", "table-7-10-duty-cycle.toml")
SHORT = ["--duration-s", "0.05", "--quiet"]
#: figures that measure the computer, not the machine
WALL_TIME = ("wall_time_s", "realtime_factor")


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _figures(rows):
    return [{k: v for k, v in r.items() if k not in WALL_TIME} for r in rows]


def _sweep(*args):
    return main(["sweep", str(TABLE), *SHORT, *args])  # a later --duration-s wins


def test_a_grid_gives_one_row_per_case_with_the_swept_keys_first(tmp_path, capsys):
    out = tmp_path / "sweep.csv"
    assert _sweep("--set", "engine.speed_rpm=1000,1500", "--set", "soil.type=none,clay",
                  "-o", str(out), "--workers", "1") == 0
    rows = _rows(out)
    assert [(r["engine.speed_rpm"], r["soil.type"]) for r in rows] == [
        ("1000", "none"), ("1000", "clay"), ("1500", "none"), ("1500", "clay")]
    columns = list(rows[0])
    assert columns[:2] == ["engine.speed_rpm", "soil.type"] and columns[-1] == "status"
    assert {"t_end_s", "e_engine_kj", "p_peak_bar", "realtime_factor"} <= set(columns)
    assert all(r["status"] == "complete" and float(r["t_end_s"]) == 0.05 for r in rows)
    # the engine speed reaches the run: more energy per time at 1500 r/min? at least different
    assert rows[0]["e_engine_kj"] != rows[2]["e_engine_kj"]
    assert "4 cases, 4 complete (serial" in capsys.readouterr().out
    assert not list(tmp_path.glob("*.part"))


def test_zip_pairs_and_json_is_one_strict_object(tmp_path, capsys):
    out = tmp_path / "sweep.csv"
    assert _sweep("--set", "engine.speed_rpm=1000,1500", "--set", "run.macro_step_ms=1,0.5",
                  "--zip", "-o", str(out), "--workers", "1", "--json") == 0
    data = json.loads(capsys.readouterr().out)  # fc_dp_mean_bar is NaN here: null in JSON
    assert data["cases"] == 2 and data["complete"] == 2 and data["output"] == str(out)
    assert [(r["engine.speed_rpm"], r["run.macro_step_ms"]) for r in data["rows"]] == [
        (1000, 1), (1500, 0.5)]
    assert data["rows"][0]["fc_dp_mean_bar"] is None
    assert [r["engine.speed_rpm"] for r in _rows(out)] == ["1000", "1500"]


def test_a_cached_machine_and_circuit_give_the_figures_of_a_fresh_build(tmp_path):
    from twin.cosim import TwinModel, simulate
    from twin.scenario import load_scenario

    out = tmp_path / "sweep.csv"
    assert _sweep("--set", "engine.speed_rpm=1200,1000", "-o", str(out), "--workers", "1") == 0
    model = TwinModel.from_scenario(load_scenario(TABLE), str(TABLE))  # no memo
    _, summary = simulate(model, duration=0.05)
    fresh = {k: repr(float(v)) for k, v in summary.to_json().items()
             if k not in (*WALL_TIME, "status")}
    row = _rows(out)[1]  # 1000 r/min: the scenario's own speed, built second
    assert {k: row[k] for k in fresh} == fresh


def test_serial_and_two_worker_processes_give_identical_figures(tmp_path):
    serial, pool = tmp_path / "serial.csv", tmp_path / "pool.csv"
    grid = ["--set", "engine.speed_rpm=1000,1400,1800", "--set", "soil.type=none"]
    assert _sweep(*grid, "-o", str(serial), "--workers", "1") == 0
    assert _sweep(*grid, "-o", str(pool), "--workers", "2") == 0
    assert _figures(_rows(serial)) == _figures(_rows(pool))
    assert not multiprocessing.active_children()  # the pool's workers are gone


def test_a_dask_local_cluster_gives_the_same_figures(tmp_path, capsys):
    pytest.importorskip("distributed")
    serial, dask = tmp_path / "serial.csv", tmp_path / "dask.csv"
    grid = ["--set", "engine.speed_rpm=1000,1500"]
    assert _sweep(*grid, "-o", str(serial), "--workers", "1") == 0
    assert _sweep(*grid, "-o", str(dask), "--dask", "local", "--workers", "2") == 0
    assert "dask local cluster (2 workers)" in capsys.readouterr().out
    assert _figures(_rows(serial)) == _figures(_rows(dask))


def test_without_dask_installed_dask_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(__import__("sys").modules, "distributed", None)  # import fails
    out = tmp_path / "sweep.csv"
    assert _sweep("--set", "engine.speed_rpm=1000", "-o", str(out), "--dask", "local") == 2
    err = capsys.readouterr().err.strip()
    assert err == ("twin sweep: --dask: needs the optional package dask[distributed] "
                   "(expected pip install 'twin[sweep]')")
    assert not out.exists()


def test_a_diverged_case_is_recorded_and_the_sweep_goes_on(tmp_path, capsys):
    out, logs = tmp_path / "sweep.csv", tmp_path / "logs"
    # 50 bar is below the boom's holding pressure: that case stops as diverged at once
    assert _sweep("--set", "run.divergence_pressure_bar=50,600", "-o", str(out),
                  "--workers", "1", "--logs", str(logs)) == 0
    rows = _rows(out)
    assert rows[0]["status"].startswith("diverged: hydraulic state not finite or above 50 bar")
    # the figures so far (it diverged at its first step); they were empty before
    assert float(rows[0]["t_end_s"]) == 0.0 and rows[0]["p_peak_bar"] != ""
    assert rows[1]["status"] == "complete"
    assert "1 complete, 1 diverged" in capsys.readouterr().out
    from twin.io.reader import RunLog
    for row in rows:
        log = RunLog.open(row["log"])
        assert log.run_end["status"] == row["status"]
        assert "overrides.txt" in log.attachments and "scenario.toml" in log.attachments
    assert sorted(p.name for p in logs.iterdir()) == [
        "case-0_run.divergence_pressure_bar=50.mcap",
        "case-1_run.divergence_pressure_bar=600.mcap"]
    # recorded as twin run --set records its overrides
    case_1 = RunLog.open(rows[1]["log"])
    assert case_1.attachments["overrides.txt"].data == b"--set run.divergence_pressure_bar=600\n"
    assert case_1.metadata["overrides"] == "run.divergence_pressure_bar=600"
    assert case_1.metadata["sweep_case"] == "1"


@pytest.mark.parametrize("sets,field", [
    (["engine.speed_rpm=1000,5000"], "--set engine.speed_rpm=5000: engine.speed_rpm:"),
    (["engine.speed_rmp=1000"], "--set engine.speed_rmp=1000: engine.speed_rmp: unknown key"),
    (["soil.type=clay,peat"], "--set soil.type=peat: soil.type: unknown soil type"),
    (["initial.boom_mm=1900,2900"], "--set initial.boom_mm=2900: initial.boom_mm:"),  # stroke
    (["engine=3"], "--set engine=3: engine: is a table"),
    (["engine.speed_rpm=1000,1500 rpm"],  # was "Input should be a valid number"
     "--set engine.speed_rpm=1500 rpm: engine.speed_rpm: '1500 rpm' is not a number (expected "
     "a number in r/min; the unit is in the key's name)"),
    (["operator.valve[4].time_s=1"], "--set operator.valve[4].time_s=1: operator.valve[4]"),
    (["run.macro_step_ms=5", "engine.speed_rpm=1000"],  # log rate above the step rate
     "--set run.macro_step_ms=5, engine.speed_rpm=1000: run.log_rate_hz above"),
    (["run.macro_step_ms=1,10", "run.log_rate_hz=100", "--duration-s=0.005"],  # < 1 step
     "--set run.macro_step_ms=10, run.log_rate_hz=100: --duration-s: duration 0.005 s"),
])
def test_a_bad_case_is_one_line_naming_the_scenario_the_set_and_the_field(
        tmp_path, capsys, sets, field):
    out, logs = tmp_path / "sweep.csv", tmp_path / "logs"
    out.write_text("an older table")
    args = [a for s in sets for a in ((s,) if s.startswith("--") else ("--set", s))]
    assert _sweep(*args, "-o", str(out), "--force", "--logs", str(logs)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert err.startswith(f"twin sweep: {TABLE}: {field}")
    assert out.read_text() == "an older table" and not logs.exists()  # nothing written


@pytest.mark.parametrize("args,says", [
    (["--set", "engine.speed_rpm=", ], "--set engine.speed_rpm=: no values"),
    (["--set", "a=1", "--set", "a=2"], "--set a: the same field is swept twice"),
    (["--set", "a=1,2", "--set", "b=1", "--zip"], "--zip: the lists differ in length"),
    (["--set", "engine.speed_rpm=1000", "--workers", "0"], "--workers: 0 (expected 1 or more"),
    (["--set", "engine.speed_rpm=1000", "--dask", "tcp://nowhere"], "--dask: 'tcp://nowhere'"),
    (["--set", "engine.speed_rpm=1000", "--dask", "tcp://h:1", "--workers", "2"],
     "--workers: a running Dask cluster has its own workers"),
    (["--set", "engine.speed_rpm=1000", "--logs", "{out}/logs"], "{out}/logs: --logs: is where"),
    (["--set", "engine.speed_rpm=1500", "--duration-s", "0"],  # not the engine speed's fault
     "--duration-s: duration 0 s (expected 0.001 (one macro step) to 3600 s)"),
    (["--set", "engine.speed_rpm=1000", "--logs", "{dir}/x/../sweep.csv"],
     "{dir}/x/../sweep.csv: --logs: is where"),
])
def test_bad_options_are_one_line(tmp_path, capsys, args, says):
    out = tmp_path / "sweep.csv"
    assert _sweep(*[a.format(out=out, dir=tmp_path) for a in args], "-o", str(out)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.startswith(f"twin sweep: {says.format(out=out, dir=tmp_path)}")
    assert not out.exists()


def test_a_log_folder_whose_parent_is_missing_is_refused(tmp_path, capsys):
    """--logs nodir/sub made both folders, exit 0 (user audit): the parent must exist."""
    out = tmp_path / "sweep.csv"
    assert _sweep("--set", "engine.speed_rpm=1000", "-o", str(out), "--logs",
                  str(tmp_path / "nodir" / "sub")) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"twin sweep: {tmp_path / 'nodir'}: --logs: folder does not exist"
    assert list(tmp_path.iterdir()) == []


def test_an_existing_table_or_log_needs_force(tmp_path, capsys):
    out, logs = tmp_path / "sweep.csv", tmp_path / "logs"
    out.write_text("an older table")
    grid = ["--set", "engine.speed_rpm=1000", "--workers", "1"]
    assert _sweep(*grid, "-o", str(out)) == 2
    assert "output exists (expected a new file name, or --force)" in capsys.readouterr().err
    assert out.read_text() == "an older table"
    assert _sweep(*grid, "-o", str(tmp_path / "sweep.txt")) == 2
    assert "must be a .csv file" in capsys.readouterr().err
    logs.mkdir()
    (logs / "case-0_engine.speed_rpm=1000.mcap").write_text("an older log")
    new = tmp_path / "new.csv"
    assert _sweep(*grid, "-o", str(new), "--logs", str(logs)) == 2
    assert "case-0_engine.speed_rpm=1000.mcap: --logs: output exists" in capsys.readouterr().err
    assert not new.exists()
    assert _sweep(*grid, "-o", str(out), "--force", "--logs", str(logs)) == 0
    assert _rows(out)[0]["status"] == "complete"
    from twin.io.reader import RunLog
    assert RunLog.open(logs / "case-0_engine.speed_rpm=1000.mcap").complete


def test_ctrl_c_keeps_the_finished_cases_and_marks_the_rest(tmp_path, capsys, monkeypatch):
    real = twin.sweep.run_case

    def stopped_at_the_second(case, scenario_file, deliver=None):
        if case.index == 1:
            raise KeyboardInterrupt  # what Ctrl-C does in the middle of a case
        return real(case, scenario_file, deliver)

    monkeypatch.setattr(twin.sweep, "run_case", stopped_at_the_second)
    out = tmp_path / "sweep.csv"
    assert _sweep("--set", "engine.speed_rpm=1000,1200,1400", "-o", str(out),
                  "--workers", "1") == 130
    assert [r["status"] for r in _rows(out)] == ["complete", "interrupted", "interrupted"]
    assert _rows(out)[0]["t_end_s"] == "0.05"
    assert "1 complete, 2 interrupted" in capsys.readouterr().out


def test_an_interrupted_pool_stops_its_workers(tmp_path):
    from twin.scenario import scenario_document
    from twin.sweep import parse_axis, prepare_cases, run_process_pool

    axes = [parse_axis("engine.speed_rpm=1000,1100,1200,1300,1400,1500")]
    cases = prepare_cases(TABLE, scenario_document(TABLE), axes, paired=False,
                          duration=lambda sc: 0.5)
    seen = []

    def ctrl_c_after_the_first(index, row):
        seen.append(row["status"])
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_process_pool(cases, str(TABLE), ctrl_c_after_the_first, workers=2)
    assert seen == ["complete"]
    left = [(p.name, p.pid, p.exitcode) for p in multiprocessing.active_children()]
    assert not left  # terminated, not left running the rest


def test_a_shared_tip_space_plan_gives_the_figures_of_a_fresh_build(tmp_path):
    # the dig cycle's plan (an IK solve every 50 ms) is made once for both engine speeds
    from twin.cosim import TwinModel, simulate
    from twin.scenario import parse_scenario, scenario_document

    dig = bundled_path("scenarios", "dig-clay-1500rpm.toml")
    out = tmp_path / "sweep.csv"
    assert main(["sweep", str(dig), *SHORT, "--set", "engine.speed_rpm=1500,1700",
                 "-o", str(out), "--workers", "1"]) == 0
    doc = scenario_document(dig)
    doc["engine"]["speed_rpm"] = 1700
    model = TwinModel.from_scenario(parse_scenario(doc, str(dig)), str(dig))  # no memo
    _, summary = simulate(model, duration=0.05)
    fresh = {k: repr(float(v)) for k, v in summary.to_json().items()
             if k not in (*WALL_TIME, "status")}
    row = _rows(out)[1]
    assert {k: row[k] for k in fresh} == fresh


def test_a_running_dask_scheduler_is_used_by_its_address(tmp_path, capsys):
    distributed = pytest.importorskip("distributed")
    out = tmp_path / "sweep.csv"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None,
                                  worker_dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        assert _sweep("--set", "engine.speed_rpm=1000,1300", "-o", str(out),
                      "--dask", address) == 0
    assert f"(dask {address}" in capsys.readouterr().out
    assert [r["status"] for r in _rows(out)] == ["complete", "complete"]


def test_a_stopped_workers_partial_log_is_removed_but_a_live_processs_is_kept(tmp_path):
    """A pool worker writes LOG.<its pid>.part; the parent, with another pid, still finds it
    after Ctrl-C (the worker has ended by then). A live process's .part is another
    command's writing into the same folder (a second sweep), and anything else of that name
    is the user's: both stay."""
    import os
    import subprocess
    import sys

    from twin.commands.sweep import _remove_partial_log

    ended = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                           capture_output=True, text=True, check=True)
    log = tmp_path / "case-1.mcap"
    worker_part = tmp_path / f"case-1.mcap.{int(ended.stdout)}.part"
    worker_part.write_bytes(b"partial")
    own_part = tmp_path / f"case-1.mcap.{os.getpid()}.part"  # a serial sweep's stopped case
    own_part.write_bytes(b"partial")
    live_part = tmp_path / f"case-1.mcap.{os.getppid()}.part"
    live_part.write_bytes(b"another sweep's, being written")
    other = tmp_path / "case-1.mcap.notes.part"
    other.write_text("user's")
    folder = tmp_path / "case-1.mcap.77.part"
    folder.mkdir()
    _remove_partial_log(log)
    assert not worker_part.exists() and not own_part.exists()
    assert live_part.exists() and other.exists() and folder.is_dir()


def test_each_thread_has_its_own_memo():
    """A Machine holds Pinocchio work areas: cases in threads of one Dask worker
    (nthreads > 1) must not share it. One thread keeps its memo between cases."""
    import threading

    here = twin.sweep._worker_parts()
    here["mark"] = "this thread's"
    assert twin.sweep._worker_parts() is here
    there = []
    thread = threading.Thread(target=lambda: there.append(twin.sweep._worker_parts()))
    thread.start()
    thread.join()
    assert there[0] is not here and "mark" not in there[0]
    del here["mark"]


def test_a_named_file_edited_between_two_cases_is_read_anew(tmp_path):
    """A long-lived worker's memo is keyed on the files' (mtime, size), not their paths."""
    import shutil

    from twin.cosim import check_scenario
    from twin.errors import TwinInputError
    from twin.resources import data_path
    from twin.scenario import parse_scenario, scenario_document

    valve, machine = tmp_path / "valve.toml", tmp_path / "machine.toml"
    shutil.copy(data_path("dpx100.toml"), valve)
    shutil.copy(bundled_path("urdf", "es850zt.machine.toml"), machine)
    doc = scenario_document(TABLE)
    doc["circuit"] = {**doc.get("circuit", {}), "valve": str(valve)}
    doc["machine"] = {**doc.get("machine", {}), "machine": str(machine)}
    sc, memo = parse_scenario(doc, str(TABLE)), {}
    check_scenario(sc, str(TABLE), parts=memo)
    for edited, field in ((valve, "circuit.valve"), (machine, "machine.machine")):
        good = edited.read_text()
        edited.write_text(good + "\nnot toml at all\n")
        with pytest.raises(TwinInputError, match=field.replace(".", r"\.")):
            check_scenario(sc, str(TABLE), parts=memo)
        edited.write_text(good)


@pytest.mark.parametrize("force", [False, True])
def test_a_case_log_that_appeared_meanwhile_is_replaced_only_with_force(tmp_path, force):
    from twin.scenario import scenario_document
    from twin.sweep import parse_axis, prepare_cases, run_case

    logs = tmp_path / "logs"
    logs.mkdir()
    (case,) = prepare_cases(TABLE, scenario_document(TABLE),
                            [parse_axis("engine.speed_rpm=1000")], paired=False,
                            duration=lambda sc: 0.01, log_dir=logs, replace_logs=force)
    case.log.write_bytes(b"another sweep's log")  # after the checks, before the case ends
    row = run_case(case, str(TABLE))
    kept = logs / f"{case.log.stem}.new.mcap"
    if force:
        assert row["status"] == "complete" and row["log"] == str(case.log)
        assert case.log.read_bytes() != b"another sweep's log" and not kept.exists()
    else:
        assert row["status"].startswith(f"error: log {case.log}: a file appeared here")
        assert str(kept) in row["status"] and row["log"] == str(kept)
        assert case.log.read_bytes() == b"another sweep's log" and kept.stat().st_size > 100
    assert not list(logs.glob("*.part"))


@pytest.mark.parametrize("backend,runner,told", [
    (["--dask", "local"], "run_dask", "(dask local cluster (2 workers)"),
    ([], "run_process_pool", "(2 processes"),
])
def test_there_are_never_more_workers_than_cases(tmp_path, capsys, monkeypatch, backend,
                                                 runner, told):
    asked = []

    def in_this_process(cases, scenario, on_result, *, workers, **_):
        asked.append(workers)  # how many workers the backend would start
        twin.sweep.run_serial(cases, scenario, on_result)

    monkeypatch.setattr(twin.sweep, runner, in_this_process)
    out = tmp_path / "sweep.csv"
    assert _sweep("--set", "engine.speed_rpm=1000,1500", "-o", str(out), *backend,
                  "--workers", "4") == 0
    assert asked == [2] and told in capsys.readouterr().out


def test_the_compile_plan_compiles_a_circuit_only_for_enough_simulated_time():
    """A first C compilation of a circuit costs ~25 s and saves ~0.2 s per simulated
    second: under --compile auto, the circuit shared by cases simulating 120 s in all is
    compiled, one used for less runs on CasADi's virtual machine (measured: two new LS drains
    on Table 7.10, 13 s each, 16.2 s of wall time against 49.1 s compiled, the same figures)."""
    from twin.sweep import COMPILE_FROM_SIMULATED_S, compile_plan

    keys = ["a", "a", "b", "c"]
    long = COMPILE_FROM_SIMULATED_S / 2
    assert compile_plan(keys, [long, long, long, 1.0]) == [None, None, False, False]
    assert compile_plan(keys, [1.0] * 4, "always") == [None] * 4
    assert compile_plan(keys, [1e6] * 4, "never") == [False] * 4


def test_a_case_that_does_not_compile_never_calls_the_compiler(tmp_path, monkeypatch):
    """--compile never (or auto for a short case): the new circuit runs on the virtual
    machine, and its figures are a complete case's."""
    import twin.cosim
    import twin.hydraulics.circuit

    def no_compiler(fun):
        raise AssertionError(f"compiled {fun.name()}")

    monkeypatch.setattr(twin.hydraulics.circuit, "maybe_compile", no_compiler)
    monkeypatch.setattr(twin.cosim, "maybe_compile", no_compiler)
    out = tmp_path / "s.csv"
    assert _sweep("--set", "circuit.ls_bleed_mm=0.44", "-o", str(out), "--workers", "1",
                  "--duration-s", "0.02") == 0  # auto: 0.02 s is far below 120 s
    assert _rows(out)[0]["status"] == "complete"
    assert _sweep("--set", "circuit.ls_bleed_mm=0.44", "-o", str(out), "--workers", "1",
                  "--duration-s", "0.02", "--compile", "never", "--force") == 0


#: the cases after the first wait here until the test ends: still running or queued when the
#: first result is in, whatever the machine's speed
_HOLD_THE_REST = threading.Event()


def _first_returns_the_rest_wait(case, scenario_file):
    if case.index > 0:
        _HOLD_THE_REST.wait(timeout=60)
    return dict(case.values) | {"status": "complete"}


def test_ctrl_c_on_dask_cancels_the_outstanding_futures(monkeypatch):
    """Remote tasks went on after Ctrl-C: the futures not finished are cancelled before the
    client closes, and the interrupt goes on (the CLI keeps the finished rows)."""
    distributed = pytest.importorskip("distributed")
    from twin.scenario import scenario_document
    from twin.sweep import parse_axis, prepare_cases, run_dask

    cases = prepare_cases(TABLE, scenario_document(TABLE),
                          [parse_axis("engine.speed_rpm=1000,1100,1200,1300")], paired=False,
                          duration=lambda sc: 0.05)
    monkeypatch.setattr(twin.sweep, "run_case", _first_returns_the_rest_wait)
    submitted, seen, at_close = [], [], []
    # in this process (the patched run_case and the event are this test's); tcp on 127.0.0.1
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  protocol="tcp",
                                  host="127.0.0.1", dashboard_address=None,
                                  worker_dashboard_address=None) as cluster:
        def client_recording_its_futures(address, workers):
            client = distributed.Client(address)
            real_submit, real_close = client.submit, client.close

            def submit(*args, **kwargs):
                submitted.append(real_submit(*args, **kwargs))
                return submitted[-1]

            def close():  # closing releases every future: read them just before
                at_close.extend(f.status for f in submitted)
                real_close()
            client.submit, client.close = submit, close
            return client, None

        def ctrl_c_after_the_first(index, row):
            seen.append(index)
            raise KeyboardInterrupt

        monkeypatch.setattr(twin.sweep, "dask_client", client_recording_its_futures)
        try:
            with pytest.raises(KeyboardInterrupt):
                run_dask(cases, str(TABLE), ctrl_c_after_the_first,
                         address=cluster.scheduler_address, workers=1)
        finally:
            _HOLD_THE_REST.set()
    assert seen == [0]
    # the finished case's result is left alone (the CLI has its row); the rest, running or
    # queued, are cancelled before the client closes
    assert at_close == ["finished", "cancelled", "cancelled", "cancelled"]


@pytest.mark.parametrize("stop", ["SIGINT", "SIGTERM"])
def test_a_stop_just_after_a_case_log_is_put_in_place_keeps_the_finished_row(
        tmp_path, capsys, monkeypatch, stop):
    """Ctrl-C (or SIGTERM) in the instant a case ends: its complete log stood beside an
    ``interrupted`` row (SIGTERM), or the Ctrl-C was lost and the sweep went on (SIGINT).
    Now the row and the log agree, and the sweep stops after that case."""
    import os
    import signal

    import twin.outputs
    from twin.io.reader import RunLog

    real = twin.outputs.put_in_place

    def put_then_stopped(part, out, **kwargs):
        real(part, out, **kwargs)
        if out.suffix == ".mcap":  # a case's log, not the table
            os.kill(os.getpid(), getattr(signal, stop))

    monkeypatch.setattr(twin.outputs, "put_in_place", put_then_stopped)
    out, logs = tmp_path / "sweep.csv", tmp_path / "logs"
    assert _sweep("--set", "engine.speed_rpm=1000,1200", "-o", str(out), "--workers", "1",
                  "--logs", str(logs)) == 130
    rows = _rows(out)
    assert [r["status"] for r in rows] == ["complete", "interrupted"]
    assert RunLog.open(rows[0]["log"]).run_end["status"] == "complete"
    assert rows[1]["log"] == ""
    assert sorted(p.name for p in logs.iterdir()) == ["case-0_engine.speed_rpm=1000.mcap"]


def test_a_case_interrupted_mid_run_keeps_no_log(tmp_path, monkeypatch):
    """Its row has no figures, so no final log either (its temporary file is removed)."""
    import twin.cosim

    real = twin.cosim.simulate

    def ctrl_c_at_the_tenth_sample(model, *, on_sample=None, **kwargs):
        samples = []

        def sample(state):
            samples.append(state.t)
            if len(samples) == 10:
                raise KeyboardInterrupt  # what Ctrl-C does inside a step
            on_sample(state)
        return real(model, on_sample=sample, **kwargs)

    monkeypatch.setattr(twin.cosim, "simulate", ctrl_c_at_the_tenth_sample)
    out, logs = tmp_path / "sweep.csv", tmp_path / "logs"
    assert _sweep("--set", "engine.speed_rpm=1000,1200", "-o", str(out), "--workers", "1",
                  "--logs", str(logs)) == 130
    assert [(r["status"], r["log"]) for r in _rows(out)] == [("interrupted", "")] * 2
    assert list(logs.iterdir()) == []
