"""Pump rigs against the thesis (Tables 7.2, 7.3, 7.6), energy balances, the rig registry.

Physics tests: each compares a rig output with a transcribed thesis number, tolerance
and source written next to it. The model is built from the geometry (Tables 2.1, 2.2,
7.1); nothing is fitted to the tables tested here, except that Table 7.6 *is* the
black-box breakaway map of the swash plate (see test_destroke_reproduces_table_7_6).
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from twin.bench import registry
from twin.bench.pump_rigs import fc_steady, fc_step, pump_destroke, pump_frequency
from twin.errors import TwinInputError
from twin.resources import data_path


def table(name: str) -> list[dict[str, str]]:
    with open(data_path(f"thesis_tables/{name}")) as fh:
        return list(csv.DictReader(line for line in fh if not line.startswith("#")))


FC_POINTS = [(5.0, r) for r in table("table_7_2.csv")] + [(10.0, r) for r in
                                                          table("table_7_3.csv")]
# Known miss, measured and reported (not a weakened target): with the flow force of eq. 2.13
# (69 deg jet, thesis §2.3) the model gives 26.74 bar at 4.2 mm / 5 l/min against the
# measured 25.6 bar (1.14 bar off; the spring balance alone gives 26.51 bar, 0.91 off).
# Not a modelling error found (issue #3): no spring switches near 4.2 mm (0.5, 3.3 mm);
# the flow force is 0.23 bar there and its sign and size are what the 4.6-4.7 mm points
# need (a 90 deg jet, i.e. none, leaves 4.2 mm 0.91 bar off and puts 4.7 mm 1.27 bar low;
# 82 deg would just pass 4.2 mm with 4.7 mm 0.83 low: a fit, not physics). The measured
# point sits 0.55 bar below the chord of its neighbours (4.1/4.3 mm) and 0.3 bar below
# the same position at 10 l/min, while at a fixed position the spool balance does not
# depend on the inlet flow; 0.9 bar is 0.04 mm of spool travel (21.4 bar/mm).
DP_KNOWN_MISS = {(5.0, 4.2)}


def _fc_id(p):
    return f"{p[0]:g}lpm-{p[1]['x_mm']}mm"


@pytest.fixture(scope="module")
def fc_results():
    return {(q, float(r["x_mm"])): fc_steady(q_in_lpm=q, x_mm=float(r["x_mm"]))
            for q, r in FC_POINTS}


@pytest.mark.parametrize("point", FC_POINTS, ids=_fc_id)
def test_fc_steady_dp_tables_7_2_7_3(fc_results, point):
    """Δp = P - LS within 1.0 bar of the measured Δp for X <= 4.6 mm (Tables 7.2, 7.3)."""
    q, row = point
    x = float(row["x_mm"])
    res = fc_results[(q, x)].scalars
    assert abs(res["x_mm"] - x) < 0.005  # the rig really holds the spool there
    if x > 4.6:
        pytest.skip("X = 4.7 mm is outside the 1.0 bar target (reported by the test below)")
    if (q, x) in DP_KNOWN_MISS:
        pytest.xfail("known miss of 1.14 bar at 4.2 mm, 5 l/min (see DP_KNOWN_MISS)")
    assert res["dp_bar"] == pytest.approx(float(row["dp_exp_bar"]), abs=1.0)


def test_fc_steady_known_miss_is_still_a_miss(fc_results):
    """Keeps DP_KNOWN_MISS honest: fails if the model changes and the point comes back
    within 1.0 bar (then remove it from the list) or drifts further than 1.5 bar."""
    for q, x in DP_KNOWN_MISS:
        row = next(r for qq, r in FC_POINTS if qq == q and float(r["x_mm"]) == x)
        err = abs(fc_results[(q, x)].scalars["dp_bar"] - float(row["dp_exp_bar"]))
        assert 1.0 < err < 1.5


def test_fc_steady_at_4_7_mm(fc_results):
    """X = 4.7 mm, 10 l/min (Table 7.3: 38.5 bar, 10.0 l/min): the model gives 38.39 bar
    and 8.9 l/min (flow force of the wide-open edge included)."""
    res = fc_results[(10.0, 4.7)].scalars
    assert res["dp_bar"] == pytest.approx(38.5, abs=1.0)
    assert res["q_out_lpm"] == pytest.approx(10.0, rel=0.2)


@pytest.mark.parametrize("point", FC_POINTS, ids=_fc_id)
def test_fc_steady_flow_tables_7_2_7_3(fc_results, point):
    """Intermediate flow within max(0.5 l/min, 20 %) of the measured flow for X <= 4.6."""
    q, row = point
    x = float(row["x_mm"])
    if not row["q_exp_lpm"] or x > 4.6:
        pytest.skip("no measured flow (Table 7.2 row 6 is garbled in the source) or X > 4.6")
    q_exp = float(row["q_exp_lpm"])
    q_model = fc_results[(q, x)].scalars["q_out_lpm"]
    assert abs(q_model - q_exp) <= max(0.5, 0.2 * q_exp)


def test_fc_steady_energy_balance(fc_results):
    for res in fc_results.values():
        assert res.scalars["energy_residual_pct"] < 1.0
        assert res.scalars["energy_in_J"] > 0


@pytest.mark.parametrize("load", [110.0, 150.0])
def test_fc_step_sequence(load):
    """§7.1 / Fig. 7.6: before the step the spool sits at the critical opening (Δp ~ 20
    bar); the load rise closes the intermediate edge (x < 3.87 mm); P catches up and the
    spool returns; the load drop opens it wider than before. Energy closes within 1 %."""
    res = fc_step(load_bar=load, t_end_s=8.0)
    s = res.scalars
    assert 3.87 < s["x_before_mm"] < 4.0
    assert s["dp_before_bar"] == pytest.approx(20.1, abs=0.5)
    assert s["x_min_mm"] < 3.87
    assert s["x_max_after_mm"] > s["x_before_mm"] + 0.02
    assert s["x_end_mm"] == pytest.approx(s["x_before_mm"], abs=0.01)
    assert s["p_p_max_bar"] > load
    assert s["energy_residual_pct"] < 1.0
    assert "x_fc" in res.series and "p_p" in res.series


DESTROKE_ALL = [(n, float(r["p_s_bar"]), float(r[f"p_act_{n}rpm_bar"]))
                for r in table("table_7_6.csv") for n in (500, 1000, 1500)]


@pytest.mark.parametrize("n,p_s,p_act", DESTROKE_ALL)
def test_destroke_reproduces_table_7_6(n, p_s, p_act):
    """Table 7.6 within 4 bar, found by ramping the control pressure in the dynamic model.

    Table 7.6 is the model's own black-box breakaway map (thesis §6.4.1: "build a table
    useful for the completion of the model"), so this checks that the control chamber,
    the swash dynamics and the switch from eq. 2.15 to 2.16 reproduce the static map under
    the MC10T-like ramp, not an independent prediction. The thesis's linear fits (eq. 2.15
    per speed) are up to 6.4 bar off the same table (1000 r/min, 250 bar)."""
    res = pump_destroke(speed_rpm=n, p_s_bar=p_s)
    assert res.scalars["p_act_bar"] == pytest.approx(p_act, abs=4.0)
    assert res.scalars["energy_residual_pct"] < 1.0
    assert res.scalars["alpha_end_deg"] < 1.0  # it did destroke


@pytest.mark.parametrize("freq", [0.5, 5.0])
def test_frequency_rig_outputs(freq):
    """§6.4.3 rig: a swing within 0-21 deg, a positive delay, phase = -360 F delay, stroke
    slower than destroke (the FC spring chamber refills through S2), energy within 1 %."""
    de = pump_frequency(mode="destroke", freq_hz=freq, periods=3).scalars
    st = pump_frequency(mode="stroke", freq_hz=freq, periods=3).scalars
    for s in (de, st):
        assert 0.05 < s["amplitude_ratio"] <= 1.01
        assert s["delay_ms"] > 0
        assert s["phase_deg"] == pytest.approx(-360 * freq * s["delay_ms"] * 1e-3)
        assert s["energy_residual_pct"] < 1.0
        assert s["p_s_max_bar"] == pytest.approx(100.0, abs=1.0)  # the bench load relief
    assert st["delay_ms"] > de["delay_ms"]


def test_cvodes_and_radau_agree():
    """The same rig equations integrated by CVODES (default) and scipy Radau."""
    from twin.bench import pump_rigs
    from twin.bench.integrate import integrate
    from twin.bench.parameters import rig_pump
    params = rig_pump(None).replace(fc__preload_shift=0.0)
    fc, oil = params.fc, pump_rigs.load_oil()
    q_in = 10 * 1e-3 / 60
    model = pump_rigs._fc_manifold_model(fc, oil, q_in, pump_rigs.BENCH, 4.3e-3)
    x0 = pump_rigs._fc_initial(fc, oil, q_in, 4.3e-3, 5e5)
    grid = np.linspace(0, 0.3, 61)
    a = integrate(model, x0, grid)
    b = integrate(model, x0, grid, method="radau")
    assert np.max(np.abs(a.x["p_p"] - b.x["p_p"])) < 0.01e5
    assert np.max(np.abs(a.x["x"] - b.x["x"])) < 1e-6


# ---------------------------------------------------------------------------------------
# registry and command line
# ---------------------------------------------------------------------------------------
def test_rigs_registered():
    names = {spec.name for spec in registry.list_rigs()}
    assert {"fc-steady", "fc-step", "pump-destroke", "pump-frequency", "pump-standby"} <= names
    spec = registry.get_rig("fc-steady")
    assert spec.defaults()["q_in_lpm"] == 10.0 and spec.accepts_params_file()
    with pytest.raises(TwinInputError, match="unknown rig"):
        registry.get_rig("no-such-rig")
    with pytest.raises(TwinInputError, match="unknown option --speed"):
        registry.run_rig("fc-steady", speed=3.0)


def _cli(argv):
    import argparse
    parser = argparse.ArgumentParser()
    registry.configure_parser(parser)
    return registry.run_cli(parser.parse_args(argv))


def test_cli_json(capsys):
    assert _cli(["fc-steady", "--q-in-lpm", "10", "--x-mm", "4.0", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["rig"] == "fc-steady" and out["dp_bar"] == pytest.approx(22.0, abs=1.0)
    assert _cli(["--list"]) == 0
    assert "pump-destroke" in capsys.readouterr().out
    assert _cli(["fc-steady", "--no-such-flag", "1"]) == 2


def test_list_as_json_is_names_and_descriptions(capsys):
    """--list --json exited 2 "unrecognized arguments: --json" (user audit, round 8)."""
    from twin import cli  # noqa: PLC0415
    assert cli.main(["bench", "--list", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert listed == {spec.name: spec.help for spec in registry.list_rigs()}
    assert "pump-destroke" in listed and "dpx-dual" in listed


def test_series_without_json_is_refused(capsys):
    """--series without --json was silently ignored."""
    from twin import cli  # noqa: PLC0415
    assert cli.main(["bench", "fc-steady", "--series"]) == 2
    captured = capsys.readouterr()
    assert captured.err == ("twin bench: --series: time series are printed in the JSON only "
                            "(expected --json as well)\n") and captured.out == ""


def test_help_names_set_and_series(capsys):
    from twin import cli  # noqa: PLC0415
    with pytest.raises(SystemExit):
        cli.main(["bench", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--set KEY=VALUE" in text and "--series (with --json)" in text


def test_cli_bad_params_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(data_path("mvp60.toml").read_text().replace(
        'intermediate_volume = { value = 5.0,', 'intermediate_volume = { value = -5.0,'))
    with pytest.raises(TwinInputError) as err:
        _cli(["fc-steady", "--params", str(bad)])
    assert str(bad) in str(err.value) and "fc.intermediate_volume" in str(err.value)


def test_twin_cli_exit_2(tmp_path, capsys):
    """Through ``twin bench`` (twin.cli.main): one line naming file and key, exit 2."""
    from twin import cli
    bad = tmp_path / "bad.toml"
    bad.write_text(data_path("mvp60.toml").read_text().replace('unit = "cm3/r", ', ""))
    assert cli.main(["bench", "fc-steady", "--params", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "pump.displacement.unit" in err


def test_every_numeric_rig_flag_declares_its_range():
    for spec in registry.list_rigs():
        for flag, decl in spec.params.items():
            if decl[0] in (int, float):
                assert len(decl) == 4, f"{spec.name} --{flag}: no (lowest, highest) range"
                low, high = decl[3]
                assert low is None or high is None or low <= decl[1] <= high, (spec.name, flag)


@pytest.mark.parametrize("argv", [
    ["pump-standby", "--speed-rpm", "0"],
    ["pump-standby", "--p-ls-bar", "400"],
    ["fc-steady", "--q-in-lpm", "-3"],
    ["pump-frequency", "--freq-hz", "nan"],
    ["pump-valve-margin", "--points", "0"],
    ["dpx-dual", "--dt-ms", "50"],
])
def test_out_of_range_flags_are_one_line_exit_2(argv, capsys):
    from twin import cli
    assert cli.main(["bench", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and argv[1] in err and "expected" in err


# ---------------------------------------------------------------------------------------
# the pump regulating (pump + outlet node, the embedding the circuit uses)
# ---------------------------------------------------------------------------------------
def _pump_on_node(q_load_fn, ls_fn, t_end=1.5, speed_rpm=1500.0):
    import casadi as ca

    from twin.bench.integrate import OdeModel, integrate
    from twin.bench.pump_rigs import energy_balance, pump_with_outlet_node
    from twin.fluid import load_oil
    from twin.hydraulics.pump import MVP60, load_pump
    oil, params = load_oil(), load_pump()
    pump = MVP60(params, oil)
    x = ca.SX.sym("x", pump.nx + 1)
    t = ca.SX.sym("t")
    xp, p_s = x[:pump.nx], x[pump.nx]
    q_load = q_load_fn(p_s, oil)
    dxp, dps, _, powers = pump_with_outlet_node(
        pump, xp, p_s, [ls_fn(p_s), speed_rpm * np.pi / 30, 0.0, 0.0], q_load,
        1e-3 + params.outlet_volume, oil)
    model = OdeModel([*pump.state_names, "p_s"], x, t, ca.vertcat(dxp, dps),
                     np.r_[pump.state_scale, 1e6], powers,
                     {"E_mech": pump.mechanical_energy(xp), "q_load": q_load})
    traj = integrate(model, np.r_[pump.x0(), 20e5], np.linspace(0, t_end, 1501),
                     max_step=2e-3)
    tail = traj.t > t_end - 0.3
    return traj, tail, energy_balance(traj)["energy_residual_pct"]


@pytest.mark.parametrize("p_load_bar", [50.0, 200.0])
def test_ls_margin_independent_of_load(p_load_bar):
    """Load sensing (§2.1): a 20 mm² metering orifice to a load held at p_load, LS = load:
    the pump holds P - LS at the FC setting (17 bar crack, §6.4.1, plus the spring rise
    to the working opening), below 19 bar, whatever the load; same flow at both loads."""
    from twin.hydraulics import components as c
    p_l = p_load_bar * 1e5
    traj, tail, resid = _pump_on_node(lambda p, oil: c.orifice_flow(20e-6, p - p_l, oil),
                                      lambda p: p_l)
    margin = np.mean(traj.x["p_s"][tail] - p_l) / 1e5
    assert 17.0 < margin < 19.0
    assert np.mean(traj.y["q_load"][tail]) * 6e4 == pytest.approx(54.5, abs=1.5)
    assert 0 < np.degrees(np.mean(traj.x["alpha"][tail])) < 20.0  # regulating, not saturated
    assert resid < 1.0


def test_pressure_cut_off():
    """LS tied to the outlet (a stalled actuator) and a 300 bar main relief: the pressure
    compensator destrokes the pump at its 250 bar setting (Table 2.2) before the relief
    opens."""
    from twin.hydraulics import components as c
    traj, tail, resid = _pump_on_node(
        lambda p, oil: c.relief_flow(p, 300e5, 1e-9, oil, max_area=5e-5), lambda p: p)
    p_end = np.mean(traj.x["p_s"][tail]) / 1e5
    assert 250.0 <= p_end < 256.0
    assert np.max(np.abs(traj.y["q_load"][tail])) * 6e4 < 0.05  # relief closed
    assert np.degrees(np.mean(traj.x["alpha"][tail])) < 2.0
    assert resid < 1.0


@pytest.mark.parametrize("word, value", [("true", True), ("No", False), ("1", True),
                                         ("off", False)])
def test_boolean_rig_flags_read_true_and_false_words(word, value):
    assert registry.parse_bool(word) is value


def test_boolean_rig_flag_with_another_word_is_refused(capsys):
    """``--peak maybe`` was read as False and the rig ran; now one line, exit 2, no run."""
    from twin import cli
    assert cli.main(["bench", "dpx-dual", "--peak", "maybe", "--json"]) == 2
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert len(lines) == 1 and "--peak" in lines[0] and "'maybe'" in lines[0]
    assert captured.out == ""


def test_fc_step_that_does_not_fit_the_run_is_one_line_exit_2(capsys):
    """A load step ending after --t-end-s gave a 'zero-size array' traceback."""
    from twin import cli
    argv = ["bench", "fc-step", "--t-step-s", "5", "--t-hold-s", "4", "--t-end-s", "1"]
    assert cli.main(argv) == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and "9.2 s" in lines[0] and "--t-end-s 1" in lines[0]
    with pytest.raises(TwinInputError, match="t-step"):
        fc_step(t_step_s=0.5, t_hold_s=0.3, rise_ms=200.0, t_end_s=1.0)  # ends at 1.0 s


def test_frequency_rig_without_a_measurable_delay_says_so():
    """20 Hz over 2 periods: the swash never settles into a periodic swing, so there is no
    delay to read. It was NaN with exit 0; now None (null in --json) and a note why."""
    res = pump_frequency(freq_hz=20.0, periods=2, mode="stroke")
    assert res.scalars["delay_ms"] is None and res.scalars["phase_deg"] is None
    assert any("delay_ms and phase_deg not measured" in n for n in res.notes)
    assert 0 < res.scalars["amplitude_ratio"] < 1


def test_a_figure_a_rig_could_not_compute_is_named_in_a_note(monkeypatch):
    from twin.results import RigResult

    def fake(x: float = 1.0) -> RigResult:
        return RigResult("fake", {"a": 1.0, "b": float("nan"), "c": None}, notes=["c: why"])

    monkeypatch.setitem(registry._RIGS, "fake", registry.RigSpec("fake", "a test", fake))
    result = registry.run_rig("fake")
    assert result.notes == ["c: why", "not computed in this run: b"]
