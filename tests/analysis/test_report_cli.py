"""`twin report RUN.mcap -o DIR`: files, figures computed from the channels, refusals."""

import io
import json

import numpy as np
import pytest

from twin.analysis.run_report import margin_figures
from twin.cli import main
from twin.io import topics
from twin.io.log import RunLogWriter
from twin.io.reader import RunLog
from twin.io.synthetic import write_foreign_mcap, write_synthetic_run
from twin.resources import bundled_path

TABLE_7_10 = bundled_path("scenarios", "table-7-10-duty-cycle.toml")
PNG = b"\x89PNG\r\n\x1a\n"
FOUR = ["hydraulics.png", "motion.png", "flows.png", "energy.png"]


@pytest.fixture(scope="module")
def table_run(tmp_path_factory):
    """2 s of Table 7.10 (the boom lowers from 1 s: moving samples, pressures, losses),
    its log and the run summary (computed while it ran, apart from the log)."""
    log = tmp_path_factory.mktemp("run") / "t710.mcap"
    with pytest.MonkeyPatch.context() as mp:  # the summary JSON is read from stdout
        out = io.StringIO()
        mp.setattr("sys.stdout", out)
        argv = ["run", str(TABLE_7_10), "--set", "run.duration_s=2", "-o", str(log), "--json"]
        assert main(argv) == 0
    return log, json.loads(out.getvalue())


@pytest.fixture(scope="module")
def table_report(table_run, tmp_path_factory):
    """The report of the Table 7.10 run (drawing it costs ~3 s: made once), its --json."""
    log, summary = table_run
    out = tmp_path_factory.mktemp("report") / "rep"
    with pytest.MonkeyPatch.context() as mp:
        text = io.StringIO()
        mp.setattr("sys.stdout", text)
        assert main(["report", str(log), "-o", str(out), "--json"]) == 0
    return out, json.loads(text.getvalue())


def _report_json(argv, capsys):
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def _refused(argv, capsys):
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in captured.err, captured.err
    return lines[0]


def test_the_files_and_the_page(table_run, table_report):
    log, _ = table_run
    out, data = table_report
    assert data["report"] == str(out / "index.html")
    assert data["files"] == [str(out / n) for n in [*FOUR, "index.html"]]
    assert sorted(p.name for p in out.iterdir()) == sorted([*FOUR, "index.html"])
    assert not (out / "soil.png").exists()  # Table 7.10 digs no soil
    page = (out / "index.html").read_text()
    for name in FOUR:
        assert (out / name).read_bytes()[:8] == PNG
        assert f'src="{name}"' in page
    meta = RunLog.open(log).metadata
    for key in ("scenario", "overrides", "created_utc", "git_revision", "solver", "log_rate_hz"):
        assert meta[key] in page
    assert "Missing topics" not in page


def test_the_figures_are_the_channels(table_run, table_report):
    """Each figure against numpy on the log's channels, and against the run summary (its
    own accumulation while the run ran)."""
    log, summary = table_run
    figs = table_report[1]["figures"]
    runlog = RunLog.open(log)
    pump = runlog.channels("/pump")
    for cyl in ("boom", "arm", "bucket"):
        c = runlog.channels(f"/cylinder/{cyl}")
        assert figs[f"peak_p_{cyl}_head_bar"] == np.max(c["p_a_pa"]) / 1e5
        assert figs[f"peak_p_{cyl}_rod_bar"] == np.max(c["p_b_pa"]) / 1e5
        assert figs[f"peak_p_{cyl}_head_bar"] == pytest.approx(
            summary[f"p_peak_{cyl}_p_head_bar"], rel=1e-12)
    assert figs["peak_p_pump_bar"] == np.max(pump["p_s_pa"]) / 1e5
    assert figs["duration_s"] == pytest.approx(2.0)
    speeds = np.stack([runlog.channels(f"/cylinder/{c}")["speed_m_s"]
                       for c in ("boom", "arm", "bucket")])
    moving = np.max(np.abs(speeds), axis=0) > 5e-3
    dp_bar = (pump["p_s_pa"] - pump["p_ls_pa"])[moving] / 1e5
    assert figs["moving_samples"] == moving.sum() > 500
    assert figs["fc_dp_mean_moving_bar"] == pytest.approx(np.mean(dp_bar), rel=1e-12)
    assert figs["fc_dp_mean_moving_bar"] == pytest.approx(summary["fc_dp_mean_bar"], rel=1e-9)
    margin = table_report[1]["settings"]["margin_bar"]
    assert margin == pytest.approx(17.0, abs=0.05)  # mvp60.toml's crack margin
    inside = np.mean(np.abs(dp_bar - margin) <= 3.0) * 100
    assert figs["fc_dp_in_band_pct"] == pytest.approx(inside, rel=1e-12)
    energy = runlog.channels("/energy")
    for group in ("compensators", "metering", "pump", "friction", "leakage", "relief"):
        e = energy[f"e_loss_{group}_j"]
        assert figs[f"e_loss_{group}_kj"] == pytest.approx((e[-1] - e[0]) / 1e3, rel=1e-12)
        assert figs[f"e_loss_{group}_kj"] == pytest.approx(summary[f"e_loss_{group}_kj"],
                                                           rel=1e-9, abs=1e-12)
    assert figs["e_engine_kj"] == pytest.approx(summary["e_engine_kj"], rel=1e-9)
    # the fuel: its energy over the log, in litres by the attached engine file's [fuel]
    assert figs["e_fuel_kj"] == pytest.approx(summary["e_fuel_kj"], rel=1e-9)
    assert figs["fuel_l"] == pytest.approx(summary["fuel_l"], rel=1e-9)
    assert figs["fill_final_m3"] == 0.0


#: the swing alone, opened at 0.1 s: from ~0.22 s it turns faster than 1e-3 rad/s, the
#: cylinders held (slower than 5 mm/s throughout)
SWING_ALONE = """
[engine]
speed_rpm = 1500
model = "ideal"

[initial]
boom_deg = 20.0
arm_deg = 20.0
bucket_deg = 20.0

[operator]
kind = "valve-table"

[[operator.valve]]
function = "swing"
time_s = [0.0, 0.1, 0.1, 10.0]
opening_pct = [0.0, 0.0, 100.0, 100.0]

[run]
duration_s = 0.4
"""


def test_a_swing_runs_moving_samples_are_the_summarys(tmp_path, monkeypatch):
    """The report counted cylinder motion only, the run summary a moving swing too: on a
    swing run the margin figures took other samples. One rule (twin.results.machine_moving)
    now: the report's mask on the log is the summary's step by step."""
    import twin.cosim
    from twin.analysis.run_report import figures, moving_mask, pump_marks, read_channels
    from twin.api import run
    from twin.results import machine_moving

    summary_says = []  # the summary's verdict at each step (the log's samples after t = 0)

    def recorded(*args):
        summary_says.append(bool(machine_moving(*args)))
        return summary_says[-1]

    monkeypatch.setattr(twin.cosim, "machine_moving", recorded)
    scenario = tmp_path / "swing.toml"
    scenario.write_text(SWING_ALONE)
    r = run(scenario, log=tmp_path / "swing.mcap")
    ch = read_channels(r.log)
    moving = moving_mask(ch, ch.pump.time)
    assert len(summary_says) == moving.size - 1 == 400
    assert not moving[0] and moving[1:].tolist() == summary_says
    cylinders = [np.abs(c["speed_m_s"]) > 5e-3 for c in ch.cylinders.values()]
    assert not np.any(cylinders) and moving.sum() > 100  # the swing alone moves
    figs = figures(ch, pump_marks(r.log))
    assert figs["moving_samples"] == moving.sum()
    assert figs["fc_dp_mean_moving_bar"] == pytest.approx(r.summary["fc_dp_mean_bar"],
                                                          rel=1e-12)
    t_moving = ch.pump.time[moving]
    assert t_moving[-1] - t_moving[0] == pytest.approx(r.summary["cycle_time_s"], abs=1e-12)


def test_settings_come_from_the_pump_parameter_set(table_report):
    settings = table_report[1]["settings"]
    assert settings["fc_open_mm"] == pytest.approx(3.87)  # -fc.meter_underlap, Table 7.1
    assert settings["pc_open_mm"] == pytest.approx(2.08)  # -pc.meter_underlap, Table 2.2
    assert settings["margin_band_bar"] == 3.0 and settings["moving_speed_mm_s"] == 5.0
    assert settings["pump_parameters"] == "mvp60.toml attached to the log"


def test_band_fraction_counted_by_hand():
    """margin 17 bar ± 3: 17, 20 (on the edge) and 14 (on the edge) inside; 20.5 and 13.9
    outside; the sample that does not move and the NaN are not counted: 3 of 5 = 60 %."""
    dp = np.array([17.0, 20.0, 20.5, 14.0, 13.9, 30.0, np.nan]) * 1e5
    moving = np.array([True, True, True, True, True, False, True])
    figs = margin_figures(dp, moving, margin_pa=17e5, band_pa=3e5)
    assert figs == {"fc_dp_mean_moving_bar": pytest.approx((17 + 20 + 20.5 + 14 + 13.9) / 5),
                    "fc_dp_in_band_pct": pytest.approx(60.0), "moving_samples": 5}
    assert margin_figures(dp, np.zeros(7, dtype=bool), 17e5)["fc_dp_mean_moving_bar"] is None


def write_pump_and_boom(path, dp_bar, speed_m_s):
    """A log with only /pump and /cylinder/boom (as a replay of the pump might have):
    p_ls 50 bar, p_s = p_ls + dp, the boom at the given speeds, 10 ms apart."""
    specs = {topics.PUMP: topics.PUMP_STATE, "/cylinder/boom": topics.CYLINDER}
    with RunLogWriter(path, topics=specs) as log:
        for k, (dp, v) in enumerate(zip(dp_bar, speed_m_s, strict=True)):
            pump = dict.fromkeys(topics.PUMP_STATE.names, 0.0)
            pump |= {"p_s_pa": (50 + dp) * 1e5, "p_ls_pa": 50e5}
            cyl = dict.fromkeys(topics.CYLINDER.names, 0.0) | {"speed_m_s": v}
            log.write(topics.PUMP, k * 0.01, [pump[n] for n in topics.PUMP_STATE.names])
            log.write("/cylinder/boom", k * 0.01, [cyl[n] for n in topics.CYLINDER.names])
    return path


def test_a_log_with_missing_topics(tmp_path, capsys):
    """Drawn from what it has; the page and the text name what is missing. Moving: faster
    than 5 mm/s either way (0.005 itself is not); 2 of the 4 moving samples are in
    17 ± 3 bar (the margin of the packaged mvp60.toml: this log attaches none)."""
    log = write_pump_and_boom(tmp_path / "pump.mcap",
                              dp_bar=[17.0, 18.0, 25.0, 10.0, 40.0, 16.0],
                              speed_m_s=[0.0, 0.006, -0.02, 0.01, 0.005, -0.0051])
    out = tmp_path / "rep"
    data = _report_json(["report", str(log), "-o", str(out)], capsys)
    assert data["missing_topics"] == ["/valve/*", "/operator", "/energy", "/soil"]
    assert [p.rsplit("/", 1)[1] for p in data["files"]] == [
        "hydraulics.png", "motion.png", "flows.png", "index.html"]
    figs = data["figures"]
    assert figs["moving_samples"] == 4
    assert figs["fc_dp_in_band_pct"] == pytest.approx(50.0)
    assert figs["fc_dp_mean_moving_bar"] == pytest.approx((18 + 25 + 10 + 16) / 4)
    assert "e_engine_kj" not in figs
    assert data["settings"]["pump_parameters"].startswith("twin/data/mvp60.toml")
    page = (out / "index.html").read_text()
    assert "Missing topics" in page and "<code>/energy</code>" in page
    assert main(["report", str(log), "-o", str(tmp_path / "text")]) == 0
    assert "twin report: note: the log has no /energy: not drawn" in capsys.readouterr().out


def test_soil_png_when_the_bucket_touched_soil(tmp_path, capsys):
    log = tmp_path / "synthetic.mcap"
    write_synthetic_run(log, duration_s=0.2, rate_hz=100.0)  # depth 0.05 m ± 0.05 m
    data = _report_json(["report", str(log), "-o", str(tmp_path / "rep")], capsys)
    assert (tmp_path / "rep" / "soil.png").read_bytes()[:8] == PNG
    assert data["figures"]["fill_final_m3"] == RunLog.open(log).channels("/soil")["fill_m3"][-1]


def test_the_report_of_a_dig_shows_what_was_dumped(tmp_path, capsys):
    """The summary had bucket_dumped_kg but /soil did not log it: a report could not show
    it (audit). /soil's dumped_kg is the ledger's dumped mass, the report's figure its
    change over the log, which is the summary's. The ledger set by hand as in
    tests/cosim/test_fuel.py (a real dump takes a whole cycle)."""
    from twin.cosim import TwinModel, simulate
    from twin.io.sim_log import RunRecorder
    from twin.scenario import load_scenario

    dig = bundled_path("scenarios", "dig-clay-1500rpm.toml")
    model = TwinModel.from_scenario(load_scenario(dig), str(dig), compile=False)
    log = tmp_path / "dig.mcap"
    recorder = RunRecorder(log, model)

    def dump_then_record(s):
        if s.t > 0.05:
            s.contact.fill.volume, s.contact.fill.dumped = 0.1, 0.05
        recorder(s)

    _, summary = simulate(model, on_sample=dump_then_record, duration=0.1)
    recorder.close()
    dumped = RunLog.open(log).channels("/soil")["dumped_kg"]
    assert dumped[0] == 0.0 and dumped[-1] == summary.figures["bucket_dumped_kg"] > 0
    figs = _report_json(["report", str(log), "-o", str(tmp_path / "rep")], capsys)["figures"]
    assert figs["dumped_kg"] == summary.figures["bucket_dumped_kg"]
    assert list(figs).index("dumped_kg") == list(figs).index("fill_final_pct") + 1
    assert "<th>dumped_kg</th>" in (tmp_path / "rep" / "index.html").read_text()


def test_a_log_from_before_the_dumped_mass_was_logged_has_no_dumped_figure(tmp_path, capsys):
    """Old logs' /soil has no dumped_kg: the report shows the fill and no dumped figure."""
    old_soil = topics.TopicSpec("twin.SoilState", [f for f in topics.SOIL_STATE.fields
                                                   if f.name != "dumped_kg"])
    log = tmp_path / "old.mcap"
    with RunLogWriter(log, topics={topics.SOIL: old_soil}) as w:
        for k in range(3):
            w.write(topics.SOIL, k * 0.01, [0.02 * k] * len(old_soil.fields))
    figs = _report_json(["report", str(log), "-o", str(tmp_path / "rep")], capsys)["figures"]
    assert figs["fill_final_m3"] == pytest.approx(0.04) and "dumped_kg" not in figs


def test_the_report_of_a_dig_gives_the_tip_error_of_its_summary(tmp_path, capsys):
    """A tip-space plan's log has /operator tip_error_m: the report's RMS and largest tip
    error from it (every 1 ms sample) are the run summary's (every 10 ms) within 2 mm,
    and the motion plot draws it."""
    from twin.cosim import TwinModel, simulate
    from twin.io.sim_log import RunRecorder
    from twin.scenario import load_scenario

    dig = bundled_path("scenarios", "dig-clay-1500rpm.toml")
    model = TwinModel.from_scenario(load_scenario(dig), str(dig), compile=False)
    log = tmp_path / "dig.mcap"
    recorder = RunRecorder(log, model)
    _, summary = simulate(model, on_sample=recorder, duration=2.0)
    recorder.close()
    report = _report_json(["report", str(log), "-o", str(tmp_path / "rep")], capsys)
    figs = report["figures"]
    for key in ("tip_error_rms_m", "tip_error_max_m"):
        assert figs[key] == pytest.approx(summary.figures[key], abs=2e-3), key
        assert 0.0 < figs[key] < 0.2  # m: the first 2 s, the tip entering the soil
    assert "<th>tip_error_rms_m</th>" in (tmp_path / "rep" / "index.html").read_text()
    assert str(tmp_path / "rep" / "motion.png") in report["files"]


def test_a_log_without_a_plan_has_no_tip_error_figure(table_report):
    """A valve table (or a log from before the plan was logged) has no tip_error_m."""
    _, data = table_report
    assert not any(k.startswith("tip_error") for k in data["figures"])


def test_an_earlier_report_is_kept_without_force(tmp_path, capsys):
    log = write_pump_and_boom(tmp_path / "pump.mcap", [17.0, 18.0], [0.0, 0.01])
    out = tmp_path / "rep"
    out.mkdir()
    (out / "flows.png").write_bytes(b"mine")
    line = _refused(["report", str(log), "-o", str(out)], capsys)
    assert line == (f"twin report: {out / 'flows.png'}: -o: a report is already here "
                    "(expected an empty or new directory, or --force to replace its files)")
    assert [(p.name, p.read_bytes()) for p in out.iterdir()] == [("flows.png", b"mine")]
    assert main(["report", str(log), "-o", str(out), "--force"]) == 0
    assert (out / "flows.png").read_bytes()[:8] == PNG
    line = _refused(["report", str(log), "-o", str(out)], capsys)  # the index checked first
    assert f"{out / 'index.html'}: -o: a report is already here" in line


def test_a_failed_report_leaves_the_folder_as_it_was(tmp_path, capsys, monkeypatch):
    """Ctrl-C once the PNGs are drawn (at the page), replacing an earlier report with
    --force: the earlier files are untouched, no temporary file is left; into a new folder:
    the folder it made is gone."""
    log = write_pump_and_boom(tmp_path / "pump.mcap", [17.0, 18.0], [0.0, 0.01])
    out = tmp_path / "rep"
    out.mkdir()
    (out / "hydraulics.png").write_bytes(b"earlier")
    (out / "index.html").write_bytes(b"earlier page")

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("twin.analysis.run_report.page_html", interrupted)
    assert main(["report", str(log), "-o", str(out), "--force"]) == 130
    assert sorted((p.name, p.read_bytes()) for p in out.iterdir()) == [
        ("hydraulics.png", b"earlier"), ("index.html", b"earlier page")]
    assert main(["report", str(log), "-o", str(tmp_path / "new")]) == 130
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pump.mcap", "rep"]


def test_a_report_folder_whose_parent_is_missing_is_refused(tmp_path, capsys):
    """-o nodir/sub made both folders, exit 0; every other output refuses a missing folder
    (user audit). The report's own folder may be new, its parent must exist."""
    log = write_pump_and_boom(tmp_path / "pump.mcap", [17.0], [0.0])
    line = _refused(["report", str(log), "-o", str(tmp_path / "nodir" / "sub")], capsys)
    assert line == f"twin report: {tmp_path / 'nodir'}: -o: folder does not exist"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["pump.mcap"]


@pytest.mark.parametrize("case", ["missing", "text", "foreign", "field", "out_is_a_file"])
def test_refusals_are_one_line(tmp_path, capsys, case):
    log = tmp_path / "run.mcap"
    out = tmp_path / "rep"
    expected = {"missing": f"{log}: no such file",
                "text": f"{log}: not an MCAP file",
                "foreign": f"{log}: MCAP file without twin topics",
                "field": f"{log}: a field log (twin import) has no twin topics to report",
                "out_is_a_file": f"{out}: -o: is a file (expected a directory for the report)"}
    if case == "text":
        log.write_text("time_s,p\n0,1\n")
    elif case == "foreign":
        write_foreign_mcap(log)
    elif case == "field":
        specs = {"/field/pump": topics.PUMP_STATE}
        with RunLogWriter(log, topics=specs) as w:
            w.write("/field/pump", 0.0, [0.0] * len(topics.PUMP_STATE.names))
    elif case == "out_is_a_file":
        write_pump_and_boom(log, [17.0], [0.0])
        out.write_bytes(b"precious")
    line = _refused(["report", str(log), "-o", str(out)], capsys)
    assert line.startswith(f"twin report: {expected[case]}"), line
    assert out.is_file() if case == "out_is_a_file" else not out.exists()


@pytest.mark.parametrize("name", ["motion.png", "index.html", "soil.png"])
def test_a_log_named_as_a_report_file_in_dir_is_never_replaced(tmp_path, capsys, name):
    """``twin report DIR/motion.png -o DIR --force`` replaced the log by its own plot (and a
    log called soil.png was removed, as an earlier report's plot)."""
    out = tmp_path / "rep"
    out.mkdir()
    log = write_pump_and_boom(out / name, [17.0, 18.0], [0.0, 0.01])
    before = log.read_bytes()
    line = _refused(["report", str(log), "-o", str(out), "--force"], capsys)
    assert line == (f"twin report: {log}: -o: is the input log: the report would overwrite "
                    "it (expected another directory for the report)")
    assert [p.name for p in out.iterdir()] == [name] and log.read_bytes() == before


def test_a_file_that_appears_while_the_report_is_drawn_is_not_replaced(tmp_path):
    """Another process writes DIR/b.png after the check: without --force the report is
    refused at the rename and what it had put in place is removed; the other file stays."""
    from twin.analysis.report_folder import write_report_files
    from twin.errors import TwinInputError

    out = tmp_path / "rep"

    def meanwhile(part):
        part.write_text("a")
        (out / "b.png").write_text("theirs")

    writers = {"a.png": meanwhile, "b.png": lambda part: part.write_text("b"),
               "index.html": lambda part: part.write_text("page")}
    with pytest.raises(TwinInputError, match="a file appeared here while the report"):
        write_report_files(out, writers)
    assert [(p.name, p.read_text()) for p in out.iterdir()] == [("b.png", "theirs")]


def test_without_o_is_a_one_line_usage_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["report", str(tmp_path / "run.mcap")])
    assert stop.value.code == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("twin report: ") and "-o/--out" in err[0]


def test_without_cylinders_the_margin_figures_are_null(tmp_path, capsys):
    """A hydraulics replay has /pump but no cylinder speeds: "while moving" cannot be told."""
    log = tmp_path / "pump_only.mcap"
    with RunLogWriter(log, topics={topics.PUMP: topics.PUMP_STATE}) as w:
        for k in range(3):
            w.write(topics.PUMP, k * 0.01, [17e5] + [0.0] * (len(topics.PUMP_STATE.names) - 1))
    data = _report_json(["report", str(log), "-o", str(tmp_path / "rep")], capsys)
    figs = data["figures"]
    assert figs["fc_dp_mean_moving_bar"] is None and figs["fc_dp_in_band_pct"] is None
    assert figs["peak_p_pump_bar"] == 17.0 and "/cylinder/*" in data["missing_topics"]


def test_the_margin_mark_follows_the_runs_pump_overrides(tmp_path, table_run):
    """A run with [circuit.pump_overrides] fc.preload_shift: its log attaches the packaged
    pump file's text, so the report must apply the run's override (parameter_overrides.json)
    to mark the run's own margin: 0.216 mm further out is 4.625 bar lower (2.1412 bar per
    0.1 mm, tests/test_parameter_overrides.py), 12.4 bar instead of 17.0."""
    from twin import api  # noqa: PLC0415
    from twin.analysis.run_report import pump_marks  # noqa: PLC0415

    log = tmp_path / "moved.mcap"
    api.run(TABLE_7_10, duration_s=0.05, log=log,
            overrides={"circuit.pump_overrides.fc.preload_shift": "-0.33 mm"})
    marks = pump_marks(RunLog.open(log))
    bundled = pump_marks(RunLog.open(table_run[0]))
    per_mm = (9950.0 + 72450.0) / (np.pi / 4 * 7e-3 ** 2)  # Pa per m of preload
    assert bundled.margin_pa - marks.margin_pa == pytest.approx(per_mm * 0.216e-3, rel=1e-5)
    assert "pump_overrides (fc.preload_shift)" in marks.source


def test_force_removes_an_earlier_reports_plot_this_log_has_none_of(tmp_path, capsys):
    """A soil run's report replaced by one of a run without soil: no stale soil.png."""
    soil_log = tmp_path / "synthetic.mcap"
    write_synthetic_run(soil_log, duration_s=0.2, rate_hz=100.0)
    out = tmp_path / "rep"
    assert main(["report", str(soil_log), "-o", str(out)]) == 0
    assert (out / "soil.png").is_file()
    (out / "notes.txt").write_text("mine")  # not a report file: kept
    plain = write_pump_and_boom(tmp_path / "pump.mcap", [17.0, 18.0], [0.0, 0.01])
    assert main(["report", str(plain), "-o", str(out), "--force"]) == 0
    capsys.readouterr()
    assert not (out / "soil.png").exists()
    assert (out / "notes.txt").read_text() == "mine"
