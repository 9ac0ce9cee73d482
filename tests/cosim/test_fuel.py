"""Fuel of a run (Willans line, twin/prime_mover.py): the summary's figures against the
energy the run's shaft took, for an ideal-speed engine and for the diesel, and the log's
/energy e_fuel_j against the summary."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin import prime_mover as pm
from twin.cosim import TwinModel, fuel_figures, simulate
from twin.io.reader import RunLog
from twin.io.sim_log import RunRecorder
from twin.resources import bundled_path
from twin.scenario import load_scenario

TABLE = bundled_path("scenarios", "table-7-10-duty-cycle.toml")
DURATION_S = 3.0  # s: the boom and the arm move from ~1.5 s (6 kJ into the shaft by 3 s)


def _model(engine_model: str) -> TwinModel:
    sc = load_scenario(TABLE)
    sc = sc.model_copy(update={"engine": sc.engine.model_copy(update={"model": engine_model})})
    return TwinModel.from_scenario(sc, str(TABLE), compile=False)


def test_an_ideal_engine_burns_the_fuel_of_its_shaft_work_and_its_losses(tmp_path):
    # ideal speed: T_e = T_pump + T_f at a constant omega, so by hand the fuel's energy is
    # (shaft work + (T_f + T_loss) omega t) / e, to the trapezoid-vs-end-point sampling
    # of the shaft power (the shaft work is a trapezoid, the fuel uses each step's end)
    model = _model("ideal")
    log = tmp_path / "run.mcap"
    rec = RunRecorder(log, model)
    state, summary = simulate(model, on_sample=rec, duration=DURATION_S)
    rec.close()
    f = summary.figures
    fuel, w = model.fuel, model.engine_speed
    t_offset = pm.friction_torque(w, model.fuel_engine) + fuel.loss_torque_nm
    by_hand = (f["e_engine_kj"] * 1e3 + t_offset * w * state.t) / fuel.indicated_efficiency
    assert f["e_fuel_kj"] * 1e3 == pytest.approx(by_hand, rel=1e-3)  # measured 9e-5
    assert f["fuel_g"] == pytest.approx(f["e_fuel_kj"] * 1e6 / fuel.lower_heating_value_j_kg,
                                        rel=1e-12)
    assert f["fuel_l"] == pytest.approx(f["fuel_g"] / 835.0, rel=1e-12)  # EN 590, kg/m3
    assert f["fuel_rate_l_h"] == pytest.approx(f["fuel_l"] / state.t * 3600, rel=1e-12)
    energy = RunLog.open(log).channels("/energy")
    assert energy["e_fuel_j"][-1] == pytest.approx(f["e_fuel_kj"] * 1e3, rel=1e-12)
    assert np.all(np.diff(energy["e_fuel_j"]) >= 0)  # fuel is only ever burnt


def test_the_diesel_burns_more_than_its_shaft_work_over_its_efficiency():
    f = simulate(_model("diesel"), duration=DURATION_S)[1].figures
    fuel = pm.load_prime_mover().fuel
    assert f["e_fuel_kj"] > f["e_engine_kj"] / fuel.indicated_efficiency
    # and no more than all of it at the full-load torque: a sanity bracket
    w = 1000 * math.pi / 30 * 1.05
    t_max = pm.load_prime_mover().peak_torque_nm + fuel.loss_torque_nm
    assert f["e_fuel_kj"] * 1e3 < t_max * w * DURATION_S / fuel.indicated_efficiency


def test_productivity_and_fuel_per_tonne_need_a_fill():
    fuel = pm.load_prime_mover().fuel
    empty = fuel_figures(fuel, 1e6, 3.6e5, 10.0, 9.0, 0.0, 0.0)
    assert "productivity_m3_h" not in empty and "fuel_per_t_g" not in empty
    # 1 MJ of fuel is 23.36 g; 0.1 kWh into the shaft: 233.6 g/kWh
    assert empty["fuel_per_shaft_kwh_g"] == pytest.approx(1e6 / 42.8e6 * 1e3 / 0.1, rel=1e-12)
    full = fuel_figures(fuel, 1e6, 3.6e5, 20.0, 18.0, 0.25, 450.0)
    assert full["productivity_m3_h"] == pytest.approx(0.25 / 18.0 * 3600, rel=1e-12)  # 50 m3/h
    assert full["fuel_per_t_g"] == pytest.approx(1e6 / 42.8e6 * 1e3 / 0.45, rel=1e-12)


def test_the_summary_line_shows_the_fuel_of_a_short_run(capsys):
    # a 0.05 s run burns 15 ul: "{:.4f} l" printed it as 0.0000 l, as if none was burnt
    from twin.commands.run import _print_summary

    _print_summary("short", {"status": "complete", "t_end_s": 0.05, "fuel_l": 1.4766e-5,
                             "fuel_rate_l_h": 1.0632}, None)
    lines = {ln.split("  ")[1]: ln.split()[-2:] for ln in capsys.readouterr().out.splitlines()[1:]}
    assert lines["fuel burnt (Willans line)"] == ["0.01477", "ml"]
    _print_summary("clay dig", {"status": "complete", "t_end_s": 18.5, "fuel_l": 0.0193994}, None)
    assert capsys.readouterr().out.splitlines()[1].split()[-2:] == ["19.4", "ml"]


def test_an_engine_built_in_python_without_a_fuel_line_burns_the_bundled_one():
    # PrimeMoverParams(..., fuel=None) is its default: the run crashed at its first step
    # ('NoneType' object has no attribute 'loss_torque_nm')
    import dataclasses

    built = _model("diesel")
    engine = dataclasses.replace(built.engine, fuel=None)
    model = TwinModel(built.machine, built.circuit, built.settings,
                      engine_speed=built.engine_speed, engine=engine, operator=built.operator,
                      q0=built.q0)
    assert model.fuel == pm.load_prime_mover().fuel
    assert simulate(model, duration=0.01)[1].figures["e_fuel_kj"] > 0


def test_productivity_counts_what_the_bucket_dumped_not_its_largest_fill():
    """A bucket that fills to 0.1 m3 and dumps 0.05 m3 of it moved 0.05 m3: productivity and
    fuel per tonne come from the dumped material (the bundled dig's former dump kept 62 % of
    its load, and the largest fill counted it as moved)."""
    dig = bundled_path("scenarios", "dig-clay-1500rpm.toml")
    model = TwinModel.from_scenario(load_scenario(dig), str(dig), compile=False)

    def ledger(s):  # the bucket in the air: set the ledger by hand (0.1 m3 fits at its tilt)
        if s.t > 0.1:
            s.contact.fill.volume, s.contact.fill.dumped = 0.1, 0.05

    _, summary = simulate(model, on_sample=ledger, duration=0.3)
    f = summary.figures
    assert f["bucket_fill_m3"] == pytest.approx(0.1, rel=1e-12)
    assert f["bucket_dumped_m3"] == pytest.approx(0.05, rel=1e-12)
    assert f["cycle_time_s"] > 0.1
    assert f["productivity_m3_h"] == pytest.approx(0.05 / f["cycle_time_s"] * 3600, rel=1e-12)
    tonnes = f["bucket_dumped_kg"] / 1e3
    assert f["bucket_dumped_kg"] == pytest.approx(f["bucket_fill_kg"] / 2, rel=1e-12)
    assert f["fuel_per_t_g"] == pytest.approx(f["fuel_g"] / tonnes, rel=1e-12)
