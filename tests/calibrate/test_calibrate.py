"""twin calibrate: the hidden perturbation of the synthetic sample log comes back.

The sample log (twin/data/sample/SYNTHETIC_es850_bucket_1500rpm.csv) was made by
tools/make_synthetic_field_log.py from the coupled machine with the pump and valve
parameters below in place of the bundled ones; the log itself does not say so.
"""

from __future__ import annotations

import hashlib
import json
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
import sample_logs

from twin import calibrate as cal
from twin.cli import main
from twin.errors import TwinInputError
from twin.hydraulics.pump import load_pump
from twin.hydraulics.valve import load_dpx100
from twin.io.field import read_field_log
from twin.replay import REPLAY_PARAMETERS, HydraulicReplayModel
from twin.resources import data_path

SAMPLE = sample_logs.SAMPLE
TOOLS = Path(__file__).resolve().parents[2] / "tools"

#: The hidden perturbation of the sample log (SI; bundled values: 0.7 mm, 1, 5 N m s/rad).
HIDDEN = {"pump.leak_diameter": 0.84e-3, "meter_in.area_scale": 0.90, "swash.damping": 7.0}


def generator():
    sys.path.insert(0, str(TOOLS))
    try:
        import make_synthetic_field_log as mk
    finally:
        sys.path.remove(str(TOOLS))
    return mk


def test_the_hidden_perturbation_is_the_generators_and_not_in_the_log():
    assert generator().PERTURBATION == HIDDEN
    text = SAMPLE.read_text() + (SAMPLE.parent / "README.md").read_text()
    for value in ("0.84", "0.90", "7.0"):
        assert value not in text.split("time_s", 1)[0]  # not in the header comments
    assert "leak" not in text and "damping" not in text


@pytest.fixture(scope="module")
def log():
    return read_field_log(SAMPLE)


@pytest.fixture(scope="module")
def model():
    return HydraulicReplayModel()


def test_one_parameter_comes_back_when_the_others_are_right(log):
    """Fast check of the machinery: the other two hidden values given, the area scale of
    the meter-in table is fitted from the bundled 1.0."""
    pump = load_pump().replace(pump__leak_diameter=HIDDEN["pump.leak_diameter"],
                               swash__damping=HIDDEN["swash.damping"])
    model = HydraulicReplayModel(pump=pump)
    result = cal.calibrate(log, ["meter_in.area_scale"], model=model)
    est = result.estimates["meter_in.area_scale"]
    assert est.value == pytest.approx(0.90, rel=0.01)  # measured: 0.8997 in 12 replays
    assert 0 < est.sigma < 0.01
    assert result.after["swash"] < 0.5 * result.before["swash"]
    assert result.evaluations < 40


@pytest.mark.slow
def test_calibrate_recovers_the_hidden_perturbation(log, model, tmp_path):
    """Must-show: from the bundled parameters, the three perturbed values come back within
    5 % and the NRMSE of swash angle and pump pressure falls by at least half.
    Measured: 0.8401 mm (+0.01 %), 0.8996 (-0.04 %), 6.79 N m s/rad (-3.0 %); NRMSE
    swash 3.35 % -> 0.50 %, p_pump 0.55 % -> 0.20 %."""
    result = cal.calibrate(log, list(HIDDEN), model=model)
    for name, true in HIDDEN.items():
        est = result.estimates[name]
        assert abs(est.value - true) <= 0.05 * abs(true), (name, est.value, true)
    for ch in ("swash", "p_pump"):
        assert result.after[ch] <= 0.5 * result.before[ch], (ch, result.before, result.after)
    files = cal.write_parameter_sets(result, load_pump(), load_dpx100(), tmp_path / "new.toml",
                                     date="2026-01-01")
    assert [f.name for f in files] == ["new.toml", "new-dpx100.toml"]
    pump = load_pump(files[0])
    assert pump.source["pump.leak_diameter"] == pytest.approx(
        result.estimates["pump.leak_diameter"].value, rel=1e-5)
    assert pump.source.sources["pump.leak_diameter"].startswith(
        f"calibrated: {SAMPLE.name}, 2026-01-01, ± ")
    valve = load_dpx100(files[1])
    x, y = valve.params.table("meter_in.area")
    _, y0 = load_dpx100().params.table("meter_in.area")
    np.testing.assert_allclose(y, y0 * result.estimates["meter_in.area_scale"].value,
                               rtol=1e-5)


def test_rewrite_keeps_the_format_and_every_other_line():
    pump = load_pump()
    text = cal.rewrite_parameters(pump.source.text, {"swash.hold_offset": (5.0e5, 0.25e5),
                                                     "meter_in.area_scale": (0.5, 0.01)},
                                  "field.csv", "2026-01-02", "pump")
    old, new = pump.source.text.splitlines(), text.splitlines()
    changed = [(a, b) for a, b in zip(old, new, strict=True) if a != b]
    assert len(changed) == 1
    assert changed[0][1] == ('hold_offset = { value = 5, unit = "bar", source = '
                             '"calibrated: field.csv, 2026-01-02, ± 0.25 bar" }')
    doc = tomllib.loads(text)
    assert doc["swash"]["hold_offset"]["value"] == 5.0


def test_a_fit_without_sigma_writes_no_nan_into_the_source():
    """A fit stopped by --max-replays before a Jacobian wrote 'source = "..., ± nan mm"'."""
    pump = load_pump()
    nan = float("nan")
    text = cal.rewrite_parameters(pump.source.text, {"fc.preload_shift": (-0.1e-3, nan),
                                                     "meter_in.area_scale": (0.5, nan)},
                                  "field.csv", "2026-01-02", "pump")
    entry = tomllib.loads(text)["fc"]["preload_shift"]
    assert entry["source"] == ("calibrated: field.csv, 2026-01-02, no standard deviation "
                               "(no Jacobian at the estimate)")
    valve = load_dpx100()
    text = cal.rewrite_parameters(valve.params.text, {"meter_in.area_scale": (0.5, nan)},
                                  "field.csv", "2026-01-02", "valve")
    assert "± nan" not in text
    assert "2026-01-02, no standard deviation (no Jacobian at the estimate) (area scale 0.5" \
        in text


def test_unknown_parameter_is_named_and_exits_2(tmp_path, capsys):
    with pytest.raises(TwinInputError, match="pump.leak_dia"):
        cal.parse_names("swash.damping,pump.leak_dia")
    before = hashlib.sha256(SAMPLE.read_bytes()).hexdigest()
    out = tmp_path / "new.toml"
    assert main(["calibrate", str(SAMPLE), "--params", "swash.dampingg", "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "swash.dampingg" in err and "--params" in err
    assert not out.exists()
    assert hashlib.sha256(SAMPLE.read_bytes()).hexdigest() == before


@pytest.mark.parametrize("content, where", [
    ("", "empty file"),
    ("p_pump_bar,swash_deg\n1,2\n3,4\n", "no time column"),
    ("time_s,engine_speed_rpm,p_pump_bar,swash_deg\n0,1500,20,1\n0.01,1500,21,1\n", "pilot"),
])
def test_bad_logs_exit_2_with_one_line(tmp_path, capsys, content, where):
    bad = tmp_path / "bad.csv"
    bad.write_text(content)
    assert main(["calibrate", str(bad), "--params", "pump.leak_diameter"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(bad) in err and where in err
    assert bad.read_text() == content


def test_calibrate_refuses_to_overwrite_its_inputs(capsys):
    pump_file = str(data_path("mvp60.toml"))
    assert main(["calibrate", str(SAMPLE), "--params", "swash.damping", "-o", pump_file]) == 2
    assert "overwrite an input" in capsys.readouterr().err


def test_list_names_every_parameter(capsys):
    assert main(["calibrate", "--list"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in REPLAY_PARAMETERS)


def test_json_output_has_estimates_sigmas_and_figures(log, capsys, tmp_path):
    pump = tmp_path / "pump.toml"
    pump.write_text(load_pump().replace().source.text.replace(
        "leak_diameter = { value = 0.7,", "leak_diameter = { value = 0.84,").replace(
        "damping = { value = 5.0,", "damping = { value = 7.0,"))
    assert main(["calibrate", str(SAMPLE), "--params", "meter_in.area_scale", "--pump",
                 str(pump), "--json", "--max-replays", "12"]) == 0
    data = json.loads(capsys.readouterr().out)
    p = data["parameters"]["meter_in.area_scale"]
    assert p["given"] == 1.0 and p["estimate"] == pytest.approx(0.9, rel=0.01)
    # the fit starts at the probe 1 - 0.5 x 0.1 (its typical size), which fits better; the
    # start said 1 (the given value) until the audit
    assert p["start"] == pytest.approx(0.95, abs=1e-12)
    assert any(n.startswith("meter_in.area_scale started at 0.95, not at the given 1 (1 - 0.5 "
                            "x its typical size 0.1)") for n in data["notes"])
    assert p["sigma"] > 0
    assert set(data["nrmse_pct"]["before"]) == {"swash", "p_pump"}


def _split_csv(text: str) -> tuple[list[str], list[list[str]]]:
    """Comment and header lines, then the data cells as printed."""
    lines = text.splitlines()
    head = [ln for ln in lines if ln.startswith("#")] + [next(ln for ln in lines
                                                          if not ln.startswith("#"))]
    return head, [ln.split(",") for ln in lines[len(head):]]


def _last_digit(cell: str) -> float:
    """One unit in the last printed decimal place of ``cell`` ("19.24" -> 0.01)."""
    return 10.0 ** -(len(cell) - cell.index(".") - 1) if "." in cell else 1.0


@pytest.mark.slow
def test_the_shipped_sample_log_is_what_the_generator_makes():
    """The log must be remade (tools/make_synthetic_field_log.py) when the model changes.

    Byte identity holds only on the machine that wrote it: a fresh environment (other
    compiler flags for the CasADi C code, another NumPy build) moves a handful of values
    across a rounding boundary of their last printed digit (measured on a clean clone:
    34 of 32 450 cells, each by one unit). So the header must be identical, every cell
    within one unit of its last printed digit, and at most 0.5 % of the cells may differ.
    A model change smaller than that is one the sample cannot show at its printed
    precision, so the calibration tests that read it are not affected by it."""
    head_new, rows_new = _split_csv(generator().make_csv())
    head_old, rows_old = _split_csv(SAMPLE.read_text())
    assert head_new == head_old
    assert len(rows_new) == len(rows_old)
    differing = 0
    for i, (rn, ro) in enumerate(zip(rows_new, rows_old, strict=True)):
        assert len(rn) == len(ro), f"row {i}"
        assert rn[0] == ro[0], f"row {i}: time {rn[0]} vs {ro[0]}"  # same samples, same gap
        for a, b in zip(rn, ro, strict=True):
            if a == b:
                continue
            differing += 1
            assert abs(float(a) - float(b)) <= 1.0001 * _last_digit(b), f"row {i}: {a} vs {b}"
    cells = sum(len(r) for r in rows_old)
    assert differing <= 0.005 * cells, f"{differing} of {cells} cells differ"


def short_log(tmp_path: Path, rows: int = 300) -> Path:
    """The first ``rows`` samples of the sample log (1.5 s at 200 Hz)."""
    return sample_logs.short_log(tmp_path, rows)


class CountingModel(HydraulicReplayModel):
    """The replay model, counting the replays it runs."""

    runs = 0

    def run(self, inputs, params=None):  # noqa: ANN001, ANN201
        self.runs += 1
        return super().run(inputs, params)


@pytest.fixture(scope="module")
def counting_model():
    return CountingModel()


@pytest.mark.parametrize("budget", [1, 3])
def test_max_replays_bounds_every_replay(tmp_path, counting_model, budget):
    """--max-replays 1 ran 7 replays: scipy's max_nfev does not count the Jacobian's, the
    start probes or the before/after figures. Now every replay counts and the result says
    where it stopped."""
    log = read_field_log(short_log(tmp_path))
    counting_model.runs = 0
    result = cal.calibrate(log, ["pump.leak_diameter"], model=counting_model,
                           max_replays=budget)
    assert counting_model.runs == result.evaluations == budget
    assert result.status == f"stopped after {budget} replays (--max-replays)"
    assert any(f"--max-replays {budget}) ran out" in n for n in result.notes)
    est = result.estimates["pump.leak_diameter"]
    assert est.value == est.start == pytest.approx(0.7e-3)  # no step was taken
    if budget == 1:  # no Jacobian: no standard deviation, said so
        assert not np.isfinite(est.sigma) and est.to_json()["sigma"] is None
        assert any("no standard deviation" in n for n in result.notes)
    assert result.after == result.before


def test_replay_count_is_the_replays_run(tmp_path, counting_model):
    log = read_field_log(short_log(tmp_path))
    counting_model.runs = 0
    result = cal.calibrate(log, ["pump.leak_diameter"], model=counting_model, max_replays=40)
    assert counting_model.runs == result.evaluations < 40
    assert "--max-replays" not in result.status
    assert np.isfinite(result.estimates["pump.leak_diameter"].sigma)


@pytest.mark.parametrize("name, params, words", [
    ("other_log.csv", "swash.damping", ["other_log.csv", "-o", "ending in .toml"]),
    ("keep.toml", "swash.damping", ["keep.toml", "output exists", "--force"]),
    ("new.toml", "swash.damping,meter_in.area_scale",  # the sibling exists
     ["new-dpx100.toml", "output exists", "--force"]),
    ("d.toml", "swash.damping", ["d.toml", "is a directory"]),
])
def test_calibrate_outputs_are_checked_before_the_fit(tmp_path, capsys, name, params, words):
    """-o wrote any path in place: it turned another field log into TOML, and replaced
    the <stem>-dpx100.toml sibling silently (audit #4)."""
    log = short_log(tmp_path)
    for kept in ("other_log.csv", "keep.toml", "new-dpx100.toml"):
        (tmp_path / kept).write_text("precious")
    (tmp_path / "d.toml").mkdir()
    before = sorted((p.name, p.read_bytes() if p.is_file() else b"") for p in tmp_path.iterdir())
    assert main(["calibrate", str(log), "--params", params, "-o", str(tmp_path / name)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and all(w in err for w in words), err
    after = sorted((p.name, p.read_bytes() if p.is_file() else b"") for p in tmp_path.iterdir())
    assert after == before


def test_calibrate_force_replaces_both_files(tmp_path, capsys):
    log = short_log(tmp_path)
    out, sibling = tmp_path / "new.toml", tmp_path / "new-dpx100.toml"
    out.write_text("old pump")
    sibling.write_text("old valve")
    assert main(["calibrate", str(log), "--params", "swash.damping,meter_in.area_scale",
                 "-o", str(out), "--max-replays", "1", "--force"]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    assert load_pump(out).source["swash.damping"] == pytest.approx(5.0)
    load_dpx100(sibling)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "new-dpx100.toml", "new.toml", "short.csv"]  # no .part left


def test_a_fit_whose_file_cannot_be_written_is_still_shown(tmp_path, capsys, monkeypatch):
    """The output appears while the fit runs (it was free when checked): one error line and
    exit 2, the other file untouched, and the estimates printed anyway (review: they were
    lost)."""
    log = short_log(tmp_path)
    out = tmp_path / "new.toml"
    real = cal.calibrate

    def fit_then_someone_writes_out(*args, **kwargs):
        result = real(*args, **kwargs)
        out.write_text("written meanwhile")
        return result

    monkeypatch.setattr(cal, "calibrate", fit_then_someone_writes_out)
    assert main(["calibrate", str(log), "--params", "swash.damping", "-o", str(out),
                 "--max-replays", "1"]) == 2
    captured = capsys.readouterr()
    assert "output exists" in captured.err and len(captured.err.strip().splitlines()) == 1
    assert "swash.damping" in captured.out and "no file written" in captured.out
    assert out.read_text() == "written meanwhile"


@pytest.mark.parametrize("rpm", ["nan", "0", "-1500"])
def test_engine_rpm_out_of_range_is_one_line(tmp_path, capsys, rpm):
    """--engine-rpm nan was a TypeError traceback."""
    noengine = tmp_path / "noengine.csv"
    noengine.write_text("time_s,pilot_bucket_a_bar,p_pump_bar,swash_deg\n0,0,20,1\n"
                        "0.01,1,21,2\n0.02,2,22,3\n")
    assert main(["calibrate", str(noengine), "--params", "pump.leak_diameter",
                 "--engine-rpm", rpm]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--engine-rpm" in err and "600 to 3000" in err


def test_a_scenarios_overrides_are_written_into_the_calibrated_files():
    """rewrite_values puts the values a fit ran with (a scenario's overrides) into the
    file text in the file's own units, scalar, list and table alike; the file then loads
    to exactly those values, every other line unchanged."""
    from twin.hydraulics.pump import PUMP_SCHEMA  # noqa: PLC0415
    from twin.params import parse_overrides  # noqa: PLC0415

    pump = load_pump()
    entries = {"fc": {"preload_shift": "-0.33 mm"},
               "swash": {"breakaway_speeds": {"values": [500, 1000, 1600], "unit": "rpm"},
                         "breakaway": {"rpm_500": {
                             "x": [20, 250], "x_unit": "bar", "y": [16, 125],
                             "y_unit": "bar"}}}}
    values = parse_overrides(entries, PUMP_SCHEMA, file="s.toml", field="circuit.pump_overrides")
    text = cal.rewrite_values(pump.source.text, values)
    old, new = pump.source.text.splitlines(), text.splitlines()
    changed = [b for a, b in zip(old, new, strict=True) if a != b]
    assert len(changed) == 3
    assert 'preload_shift = { value = -0.33, unit = "mm", source = "override: ' in text
    import tomllib  # noqa: PLC0415

    from twin.params import parse_params  # noqa: PLC0415

    again = parse_params(tomllib.loads(text), PUMP_SCHEMA, file="new.toml")
    assert again["fc.preload_shift"] == pytest.approx(-0.33e-3, rel=1e-12)
    assert list(again["swash.breakaway_speeds"]) == pytest.approx(
        list(values["swash.breakaway_speeds"][0]), rel=1e-12)
    x, y = again.table("swash.breakaway.rpm_500")
    assert list(y) == pytest.approx([16e5, 125e5], rel=1e-12)


def test_calibrate_o_with_a_scenarios_overrides_writes_them(tmp_path, monkeypatch, capsys):
    """The fit runs with the scenario's pump_overrides; -o writes them into the file beside
    the fitted values (before, -o refused such a scenario). The fit itself is replaced by
    a fixed result here: it is tested above."""
    from twin.cli import main  # noqa: PLC0415
    from twin.resources import data_path  # noqa: PLC0415

    scenario = tmp_path / "s.toml"
    base = data_path("sample/SYNTHETIC_es850_bucket_1500rpm.scenario.toml").read_text()
    scenario.write_text(base + '\n[circuit.pump_overrides]\nfc.preload_shift = "-0.33 mm"\n')

    def fixed(log, names, *, model, **kwargs):
        est = cal.Estimate("pump.leak_diameter", 0.7e-3, 0.75e-3, 1e-5, "mm")
        return cal.CalibrationResult(str(SAMPLE), {"pump.leak_diameter": est}, {}, {}, 1.0,
                                     0.5, 1, "converged", 10, np.eye(1), 0.1)

    monkeypatch.setattr(cal, "calibrate", fixed)
    out = tmp_path / "fitted.toml"
    rc = main(["calibrate", str(SAMPLE), "--scenario", str(scenario), "--params",
               "pump.leak_diameter", "-o", str(out)])
    assert rc == 0, capsys.readouterr().err
    written = load_pump(out).source
    assert written["fc.preload_shift"] == pytest.approx(-0.33e-3, rel=1e-12)
    assert written["pump.leak_diameter"] == pytest.approx(0.75e-3, rel=1e-5)


class StartProbes:
    """What cal._best_start sees of a fit: a sum of squares over the scaled values."""

    def __init__(self, names, given, cost):
        self.names = names
        self.typical = np.array([REPLAY_PARAMETERS[n].typical for n in names])
        self.cost = cost
        z0 = np.array(given) / self.typical
        self.current = (z0, *self.evaluate(z0))

    def evaluate(self, z):
        return np.array([np.sqrt(self.cost(z))]), None


def _bounds(names):
    specs = [REPLAY_PARAMETERS[n] for n in names]
    typical = np.array([p.typical for p in specs])
    lower, upper = (np.array([getattr(p, side) for p in specs]) for side in ("lower", "upper"))
    return lower / typical, upper / typical


def test_the_start_note_says_where_the_fit_started_and_why():
    """Audit: "fit started from the given parameters with meter_in.area_scale -0.5 typical"
    while the table's start column said 1. The start probe is the given 1 minus half its
    typical size 0.1: 0.95."""
    names = ["meter_in.area_scale"]
    probes = StartProbes(names, [1.0], lambda z: float((z[0] - 9.5) ** 2) + 0.01)
    note = cal._best_start(probes, *_bounds(names))
    assert probes.current[0] == pytest.approx([9.5])
    assert note == ("meter_in.area_scale started at 0.95, not at the given 1 (1 - 0.5 x its "
                    "typical size 0.1): that point, one of those tried around the given values "
                    "before the search, fitted more than 2 times better (sum of squared NRMSE)")


def test_the_start_note_says_when_a_probe_was_held_at_a_bound():
    names = ["pump.leak_diameter"]  # lower bound 0 mm, typical 0.1 mm
    probes = StartProbes(names, [0.02e-3], lambda z: float(z[0] ** 2) + 1e-6)
    note = cal._best_start(probes, *_bounds(names))
    assert probes.current[0] == pytest.approx([0.0])
    assert note.startswith("pump.leak_diameter started at 0 mm, not at the given 0.02 mm "
                           "(0.02 mm - 0.5 x its typical size 0.1 mm, held at the bound of the "
                           "parameter table): ")


def test_the_tables_start_column_is_where_the_fit_started(tmp_path, counting_model, capsys,
                                                          monkeypatch):
    """The estimate's start is the probe the fit started from, the given value beside it."""
    from twin.commands.calibrate import _print_text  # noqa: PLC0415

    def start_at_a_probe(problem, lower, upper):  # what _best_start does when a probe wins
        z = problem.current[0] + 0.5
        problem.current = (z, *problem.evaluate(z))
        return "moved"

    monkeypatch.setattr(cal, "_best_start", start_at_a_probe)
    log = read_field_log(short_log(tmp_path))
    result = cal.calibrate(log, ["pump.leak_diameter"], model=counting_model, max_replays=2)
    est = result.estimates["pump.leak_diameter"]
    assert (est.given, est.start) == (pytest.approx(0.7e-3), pytest.approx(0.75e-3))
    assert est.to_json()["given"] == pytest.approx(0.7) and "moved" in result.notes
    _print_text(result)
    row = next(line for line in capsys.readouterr().out.splitlines()
               if line.startswith("pump.leak_diameter"))
    assert row.split()[1] == "0.75"
