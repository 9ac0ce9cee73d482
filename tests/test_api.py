"""twin.api.run: the notebook entry point (a scenario in, a result with named channels out)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.api import run
from twin.errors import TwinInputError
from twin.resources import bundled_path

TABLE_7_10 = bundled_path("scenarios", "table-7-10-duty-cycle.toml")


@pytest.fixture(scope="module")
def short_run():
    return run(TABLE_7_10, duration_s=0.2, overrides={"engine.speed_rpm": 1500})


def test_the_result_has_the_summary_and_named_channels(short_run):
    r = short_run
    assert r.summary["status"] == "complete"
    assert {"cycle_time_s", "fc_dp_mean_bar", "energy_balance_rel_error"} <= set(r.summary)
    pump = r.channels("/pump")
    assert pump.time[-1] == pytest.approx(0.2)
    assert pump.time.size == 201  # 1 kHz log, both ends
    # the override reached the run: the shaft turns at 1500 r/min (ideal engine of Table 7.10)
    assert pump["shaft_speed_rad_s"][-1] == pytest.approx(1500 * 2 * math.pi / 60)
    assert "/cylinder/boom" in r.topics and np.all(np.isfinite(pump["p_s_pa"]))


def test_the_summary_holds_plain_values_and_none_where_json_has_null(short_run):
    """The summary held numpy floats and NaN where ``twin run --json`` prints null: it is
    now the JSON's values (one conversion, twin.jsonvalues)."""
    import json

    from twin.commands import jsonout

    summary = short_run.summary
    assert {type(v) for v in summary.values()} <= {float, int, str, bool, type(None)}
    # no cylinder reaches 5 mm/s in 0.2 s: no samples "while moving", null in the JSON
    assert summary["fc_dp_mean_bar"] is None
    assert type(summary["p_peak_bar"]) is float and summary["p_peak_bar"] > 0.0
    assert json.loads(jsonout.dumps(summary)) == summary  # NaN would differ from itself


def test_the_result_linearises_at_its_end(short_run):
    lin = short_run.linearise()
    assert lin.t_s == pytest.approx(0.2)
    assert any(m.oscillatory for m in lin.modes())


def test_the_log_goes_where_asked_and_is_not_replaced_without_overwrite(tmp_path):
    out = tmp_path / "r.mcap"
    out.write_bytes(b"an earlier log")
    with pytest.raises(TwinInputError, match="exists"):
        run(TABLE_7_10, duration_s=0.01, log=out)
    assert out.read_bytes() == b"an earlier log"
    r = run(TABLE_7_10, duration_s=0.01, log=out, overwrite=True)
    assert r.log.path == out and r.log.complete
    assert not list(tmp_path.glob("*.part"))


def test_the_messages_name_the_apis_switch_not_the_command_lines(tmp_path, monkeypatch):
    """run(log=existing) said "(expected a new file name, or --force)": the API has no
    --force, its switch is overwrite=True (user audit)."""
    out = tmp_path / "keep.mcap"
    out.write_bytes(b"an earlier log")
    with pytest.raises(TwinInputError) as err:
        run(TABLE_7_10, duration_s=0.01, log=out)
    assert str(err.value) == (f"{out}: log: output exists (expected a new file name, or "
                              f"overwrite=True)")
    from twin import cosim  # noqa: PLC0415

    real_step, appeared = cosim.step, tmp_path / "appeared.mcap"

    def step_while_another_process_writes(model, s):
        appeared.write_bytes(b"KNOWN-CONTENT")
        return real_step(model, s)

    monkeypatch.setattr(cosim, "step", step_while_another_process_writes)
    with pytest.raises(TwinInputError, match=r"expected overwrite=True to replace it"):
        run(TABLE_7_10, duration_s=0.01, log=appeared)
    assert appeared.read_bytes() == b"KNOWN-CONTENT"


def test_a_runs_report_names_the_apis_switch(tmp_path):
    r = run(TABLE_7_10, duration_s=0.01, log=tmp_path / "r.mcap")
    r.report(tmp_path / "rep")
    with pytest.raises(TwinInputError) as err:
        r.report(tmp_path / "rep")
    assert str(err.value).endswith(": out_dir: a report is already here (expected an empty "
                                   "or new directory, or force=True to replace its files)")


@pytest.mark.parametrize("kwargs, field", [
    ({"overrides": {"engine.speed_rpm": "fast"}}, "engine.speed_rpm"),
    ({"overrides": {"engine.nope": 1}}, "engine.nope"),
    ({"duration_s": float("nan")}, "duration_s"),
    ({"duration_s": 0.0}, "duration_s"),
    ({"duration_s": "abc"}, "duration_s"),
    ({"overrides": {"engine..speed_rpm": 1}}, "overrides engine..speed_rpm"),
    ({"log": "run.txt"}, "log"),
])
def test_bad_inputs_are_refused_before_the_run(kwargs, field):
    with pytest.raises(TwinInputError) as err:
        run(TABLE_7_10, **kwargs)
    assert field in str(err.value)


def test_a_diverged_run_names_its_scenario(tmp_path):
    """The CLI's message named the scenario file, the API's did not."""
    from twin.errors import SimulationDiverged  # noqa: PLC0415

    with pytest.raises(SimulationDiverged) as err:
        run(TABLE_7_10, duration_s=0.05, log=tmp_path / "run.mcap",
            overrides={"run.divergence_pressure_bar": 25})  # below the standby pressure
    assert str(err.value).startswith(f"{TABLE_7_10}: hydraulic state not finite or above 25 bar")
    assert err.value.summary.status == "diverged"
    assert list(tmp_path.iterdir()) == []  # no log, no .part left


def test_a_value_of_the_wrong_type_reads_as_on_the_command_line():
    with pytest.raises(TwinInputError) as err:
        run(TABLE_7_10, overrides={"engine.speed_rpm": "1500 r/min"})
    assert str(err.value).endswith("engine.speed_rpm: '1500 r/min' is not a number (expected a "
                                   "number in r/min; the unit is in the key's name)")


def test_the_log_records_the_overrides_as_twin_run_set_does(tmp_path):
    """The API's log and a ``twin run --set`` log of the same override carry the same
    overrides.txt and metadata (one recorder helper for run, sweep and the API)."""
    from twin.cli import main
    from twin.io.reader import RunLog

    api_log, cli_log = tmp_path / "api.mcap", tmp_path / "cli.mcap"
    run(TABLE_7_10, duration_s=0.01, overrides={"engine.speed_rpm": 1500, "soil.type": "clay"},
        log=api_log)
    assert main(["run", str(TABLE_7_10), "-o", str(cli_log), "--duration-s", "0.01", "--quiet",
                 "--set", "engine.speed_rpm=1500", "--set", "soil.type=clay"]) == 0
    api, cli = RunLog.open(api_log), RunLog.open(cli_log)
    assert api.attachments["overrides.txt"].data == cli.attachments["overrides.txt"].data == \
        b"--set engine.speed_rpm=1500\n--set soil.type=clay\n"
    assert api.metadata["overrides"] == cli.metadata["overrides"] == \
        "engine.speed_rpm=1500, soil.type=clay"
    assert api.metadata["param_hash"] == cli.metadata["param_hash"]


def test_a_value_with_a_unit_is_recorded_alike_and_ready_for_a_shell(tmp_path):
    """"-0.33 mm" (a parameter override) is typed bare on the command line: the API records
    it so too (same param_hash), and overrides.txt quotes it for a shell."""
    import shlex

    from twin.cli import main
    from twin.io.reader import RunLog

    key = "circuit.pump_overrides.fc.preload_shift"
    api_log, cli_log = tmp_path / "api.mcap", tmp_path / "cli.mcap"
    run(TABLE_7_10, duration_s=0.01, overrides={key: "-0.33 mm"}, log=api_log)
    assert main(["run", str(TABLE_7_10), "-o", str(cli_log), "--duration-s", "0.01", "--quiet",
                 "--set", f"{key}=-0.33 mm"]) == 0
    api, cli = RunLog.open(api_log), RunLog.open(cli_log)
    line = api.attachments["overrides.txt"].data.decode()
    assert line == cli.attachments["overrides.txt"].data.decode() == f"--set '{key}=-0.33 mm'\n"
    assert shlex.split(line) == ["--set", f"{key}=-0.33 mm"]
    assert api.metadata["param_hash"] == cli.metadata["param_hash"]


def test_a_run_without_overrides_records_none(tmp_path):
    from twin.io.reader import RunLog

    log = RunLog.open(run(TABLE_7_10, duration_s=0.01, log=tmp_path / "r.mcap").log.path)
    assert "overrides.txt" not in log.attachments and "overrides" not in log.metadata


def test_bench_is_twin_bench_as_one_call():
    """api.bench gives the figures of ``twin bench`` for the same flags and --set."""
    from twin.api import bench  # noqa: PLC0415
    from twin.bench.registry import run_rig  # noqa: PLC0415

    got = bench("pump-standby", t_end_s=2.0, sets=["fc.preload_shift=-0.2 mm"])
    want = run_rig("pump-standby", t_end_s=2.0, sets=["fc.preload_shift=-0.2 mm"])
    assert got.scalars["standby_bar"] == want.scalars["standby_bar"]
    assert np.array_equal(got.series.time, want.series.time)
    with pytest.raises(TwinInputError, match="--set fc.preload_shift=-0.2 bar"):
        bench("pump-standby", sets=["fc.preload_shift=-0.2 bar"])


def test_a_runs_report(tmp_path):
    """RunResult.report writes twin report's files and returns its figures."""
    r = run(TABLE_7_10, duration_s=0.2, log=tmp_path / "r.mcap")
    rep = r.report(tmp_path / "rep")
    assert rep.index == tmp_path / "rep" / "index.html" and rep.index.is_file()
    assert rep.figures["peak_p_pump_bar"] == pytest.approx(
        float(np.max(r.channels("/pump")["p_s_pa"])) / 1e5, rel=1e-12)
    with pytest.raises(TwinInputError, match="out_dir"):
        r.report(tmp_path / "rep")  # an earlier report is kept without force
