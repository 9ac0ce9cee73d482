"""The swing drive in the co-simulation: a scenario drives it by moving the swing (via
points with swing_deg, or a valve table for it); the torque turns the upper carriage
through the swing joint; the energy balance, the coupling reference and the linear model
take it in. The dig-swing-dump cycle's tracking is a slow test."""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pinocchio as pin
import pytest

from twin.analysis.linear import linearise
from twin.cli import main
from twin.cosim import TwinModel, operator_plan, simulate, simulate_monolithic
from twin.errors import TwinInputError
from twin.hydraulics.circuit import SWING
from twin.resources import bundled_path
from twin.scenario import has_swing_drive, load_scenario, parse_scenario

SWING_DUMP = bundled_path("scenarios", "dig-swing-dump-clay-1500rpm.toml")
DIG = bundled_path("scenarios", "dig-clay-1500rpm.toml")


def _swing_table(duration_s: float = 4.5) -> dict:
    """Swing alone: full stroke 0.2-3.0 s (top speed from ~1.3 s, the overrun that follows
    settled by ~2.2 s), then centred; ideal engine, no soil."""
    return {
        "engine": {"speed_rpm": 1500, "model": "ideal"},
        "initial": {"boom_deg": 20.0, "arm_deg": 20.0, "bucket_deg": 20.0},
        "operator": {"kind": "valve-table", "valve": [
            {"function": "swing", "time_s": [0.0, 0.2, 0.2, 3.0, 3.0, 10.0],
             "opening_pct": [0.0, 0.0, 100.0, 100.0, 0.0, 0.0]}]},
        "run": {"duration_s": duration_s},
    }


def _dig_with_circuit(circuit: dict, **run):
    """The clay dig (no swing in its via points) with ``[circuit]`` entries added."""
    doc = tomllib.loads(DIG.read_text())
    doc.setdefault("circuit", {}).update(circuit)
    doc["run"] = {**doc.get("run", {}), **run}
    return parse_scenario(doc, str(DIG))


@pytest.fixture(scope="module")
def swing_model():
    sc = parse_scenario(_swing_table(), "swing.toml")
    return TwinModel.from_scenario(sc, None, compile=False)


@pytest.fixture(scope="module")
def swing_run(swing_model):
    rows = []

    def sample(s):
        rows.append((s.t, s.mech.q[swing_model.swing_iv], s.mech.v[swing_model.swing_iv]))

    state, summary = simulate(swing_model, on_sample=sample)
    return state, summary, np.array(rows)


def test_a_scenario_that_moves_the_swing_or_names_the_drive_has_it(swing_model):
    assert has_swing_drive(parse_scenario(_swing_table(), "s.toml"))
    assert not has_swing_drive(load_scenario(DIG))
    assert has_swing_drive(load_scenario(SWING_DUMP))
    assert has_swing_drive(_dig_with_circuit({"swing_drive": "bundled"}))
    assert has_swing_drive(_dig_with_circuit(
        {"swing_overrides": {"relief.setting": "150 bar"}}))
    assert swing_model.swing_drive and swing_model.sections[-1] == SWING
    assert SWING in swing_model.circuit.motors
    plain = TwinModel.from_scenario(load_scenario(DIG), str(DIG), compile=False)
    assert not plain.swing_drive and "swing.p_a" not in plain.circuit.state_names


def test_the_drive_turns_the_upper_carriage_and_the_energy_closes(swing_run):
    state, summary, rows = swing_run
    f = summary.figures
    # a positive (port A) opening turns the swing counter-clockwise, then it is braked
    assert rows[-1, 1] > 0.3  # rad
    assert abs(rows[-1, 2]) < 0.02  # rad/s: stopped by the end
    assert rows[:, 2].max() > 0.5  # rad/s
    assert abs(f["energy_balance_rel_error"]) < 0.02
    assert f["loop_residual_max_m"] < 1e-6
    assert 195 < max(f["p_peak_swing_p_a_bar"], f["p_peak_swing_p_b_bar"]) < 212
    assert f["e_mechanical_kj"] == pytest.approx(0.0, abs=0.05)  # at rest again, level


def test_staggered_swing_agrees_with_the_tightly_coupled_reference(swing_model):
    """As issue #4's coupling target: swing angle within 0.2 deg, port pressures within 2 %
    of their peak, over the start, the run and the braking (1.6 s)."""
    t_end = 1.6
    ref = simulate_monolithic(swing_model, t_end, np.linspace(0.0, t_end, 161))
    rows = []

    def sample(s):
        rows.append(np.concatenate([s.mech.q, s.x]))

    simulate(swing_model, on_sample=sample, duration=t_end)
    stag = np.array(rows)[::10]
    iq = swing_model.swing_iv
    assert np.max(np.abs(stag[:, iq] - ref.q[:, iq])) < 0.2 * math.pi / 180
    nq = ref.q.shape[1]
    for name in ("swing.p_a", "swing.p_b"):
        i = swing_model.circuit.state_index(name)
        peak = np.max(np.abs(ref.x[:, i]))
        assert np.max(np.abs(stag[:, nq + i] - ref.x[:, i])) < 0.02 * peak, name


def test_swing_oil_column_mode_against_the_hand_calculation(swing_model):
    """At top speed (2.8 s; while accelerating the open crossover relief damps the swing past
    oscillation, and the overrun after it is a transient) the swing's mode is the oil column
    of its inlet port on the upper carriage's inertia J (the swing joint's entry of
    Pinocchio's CRBA): f = sqrt(k / J) / 2 pi with k = D^2 beta / V (Merritt 1967 §5.3,
    rotary). The outlet port vents to tank through the open meter-out edge (4 bar) and adds
    no spring; the inlet is tied to the supply node through the open meter-in edge, partly
    at 2 Hz. So the mode lies between port A's volume alone (upper bound) and port A plus
    the supply node (lower bound). Measured: 1.91 Hz between 1.53 and 2.30 Hz, damping ratio
    0.43 (the metering edges' flow-pressure coefficients)."""
    state, _ = simulate(swing_model, duration=2.8)
    c, m = swing_model.circuit, swing_model.machine
    d = c.motors[SWING]
    x = dict(zip(c.state_names, state.x, strict=True))
    iq = swing_model.swing_iv
    inertia = pin.crba(m.model, m.model.createData(), state.mech.q)[iq, iq]
    spring_a = d.displacement ** 2 * c.oil.bulk_modulus(x["swing.p_a"]) / d.volume_a
    supply_volume = c.supply_node_volume * c.oil.bulk_modulus(x["swing.p_a"]) \
        / c.oil.bulk_modulus(x["p_supply"])  # as oil at port A's pressure
    spring_tied = spring_a * d.volume_a / (d.volume_a + supply_volume)
    f_hi = math.sqrt(spring_a / inertia) / (2 * math.pi)
    f_lo = math.sqrt(spring_tied / inertia) / (2 * math.pi)
    lin = linearise(swing_model, state)
    (mode,) = [md for md in lin.modes() if md.oscillatory
               and "swing.rate" in dict(md.dominant(0.2))]
    assert f_lo < mode.natural_frequency_hz < f_hi
    assert 0.1 < mode.damping_ratio < 1.0


def test_via_points_give_the_swing_at_all_or_none(tmp_path, capsys):
    doc = tomllib.loads(SWING_DUMP.read_text())
    del doc["operator"]["via"][2]["swing_deg"]
    with pytest.raises(TwinInputError) as info:
        parse_scenario(doc, "s.toml")
    assert "via point 3 lacks swing_deg" in info.value.one_line()
    bad = tmp_path / "bad.toml"
    bad.write_text(SWING_DUMP.read_text().replace("swing_deg = 90.0", "swing_deg = 400.0", 1))
    assert main(["run", str(bad), "-o", str(tmp_path / "x.mcap")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "swing_deg" in err and "bad.toml" in err
    assert not (tmp_path / "x.mcap").exists()


def test_the_swing_starts_where_its_plan_does():
    sc = load_scenario(SWING_DUMP)
    doc = tomllib.loads(SWING_DUMP.read_text())
    for via in doc["operator"]["via"]:
        via["swing_deg"] += 30.0
    turned = TwinModel.from_scenario(parse_scenario(doc, "t.toml"), None, compile=False)
    assert turned.q0[turned.swing_iv] == pytest.approx(math.radians(30.0), abs=1e-12)
    plan = operator_plan(turned.machine, sc, str(SWING_DUMP))
    t_dump = doc["operator"]["via"][-2]["t_s"]  # the dump, swung round to 90 deg
    assert plan.swing_at(t_dump)[0] == pytest.approx(math.radians(90.0), abs=1e-12)


@pytest.mark.slow
def test_dig_swing_dump_tracks_the_swing_and_closes_the_energy():
    """The bundled dig-swing-dump cycle: swing within 1.5 deg RMS and 6 deg of its plan,
    1 deg of it at the end; a full bucket, dumped; energy within 2 %. Measured: 1.17 / 5.41 /
    0.62 deg, 435 kg filled and dumped, -0.24 % (cylinder-space segments from the curl on)."""
    sc = load_scenario(SWING_DUMP)
    model = TwinModel.from_scenario(sc, str(SWING_DUMP))
    plan = model.operator.plan
    rows = []

    def sample(s):
        rows.append((s.t, s.mech.q[model.swing_iv]))

    _, summary = simulate(model, on_sample=sample)
    r = np.array(rows)
    err = np.degrees(r[:, 1] - np.array([plan.swing_at(t)[0] for t in r[:, 0]]))
    assert np.sqrt(np.mean(err ** 2)) < 1.5
    assert np.max(np.abs(err)) < 6.0
    assert abs(err[-1]) < 1.0
    f = summary.figures
    assert f["bucket_fill_kg"] > 400
    assert f["bucket_dumped_kg"] == pytest.approx(f["bucket_fill_kg"], rel=1e-9)  # emptied
    assert abs(f["energy_balance_rel_error"]) < 0.02
    assert f["loop_residual_max_m"] < 1e-6


def test_a_missing_swing_drive_file_names_the_scenario_field(tmp_path, capsys):
    text = SWING_DUMP.read_text().replace(
        "[engine]", '[circuit]\nswing_drive = "nothere.toml"\n\n[engine]', 1)
    scenario = tmp_path / "s.toml"
    scenario.write_text(text)
    assert main(["run", str(scenario), "-o", str(tmp_path / "x.mcap")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"twin run: {scenario}: circuit.swing_drive: {tmp_path / 'nothere.toml'}: "
                   "file not found")


def test_a_named_drive_that_the_operator_does_not_move_holds_the_swing():
    # [circuit] swing_drive given, via points without swing_deg: the drive is in the
    # circuit (it used to be left out without a word) and the operator holds the swing
    # where it starts, against the cut's and the lift's reactions
    sc = _dig_with_circuit({"swing_drive": "bundled"}, duration_s=1.5)
    sc = sc.model_copy(update={"initial": sc.initial.model_copy(update={"swing_deg": 10.0})})
    model = TwinModel.from_scenario(sc, str(DIG), compile=False)
    assert model.swing_drive and model.sections[-1] == SWING
    state, summary = simulate(model)
    assert math.degrees(state.mech.q[model.swing_iv]) == pytest.approx(10.0, abs=0.05)
    assert abs(summary.figures["energy_balance_rel_error"]) < 0.02


def test_swing_overrides_change_the_drive_and_unknown_keys_are_named():
    sc = _dig_with_circuit({"swing_overrides": {"motor.gear_ratio": "65"}})
    drive = TwinModel.from_scenario(sc, str(DIG), compile=False).circuit.motors[SWING]
    bundled = TwinModel.from_scenario(load_scenario(SWING_DUMP), str(SWING_DUMP),
                                      compile=False).circuit.motors[SWING]
    assert drive.displacement == pytest.approx(0.5 * bundled.displacement, rel=1e-12)
    with pytest.raises(TwinInputError) as err:
        _dig_with_circuit({"swing_overrides": {"motor.gear_ration": "65"}})
    assert err.value.file == str(DIG)
    assert err.value.field == "circuit.swing_overrides.motor.gear_ration"


def test_swing_overrides_from_the_command_line(capsys):
    args = ["run", str(SWING_DUMP), "--duration-s", "0.01", "--no-log", "--json", "--set"]
    assert main([*args, "circuit.swing_overrides.relief.setting=150 bar"]) == 0
    assert json.loads(capsys.readouterr().out)["cycle_time_s"] >= 0
    assert main([*args, "circuit.swing_overrides.relief.setting=150 m"]) == 2
    err = capsys.readouterr().err.strip()
    assert "circuit.swing_overrides.relief.setting" in err and "\n" not in err


def test_the_energy_topic_carries_the_swing_drives_work(swing_model, tmp_path):
    # 1.2 s of the swing table: the drive starts the swing and runs it (no braking yet);
    # what the drive and the cylinders deliver is the machine's mechanical energy gain
    from twin.io.reader import RunLog
    from twin.io.sim_log import RunRecorder

    log = tmp_path / "swing.mcap"
    rec = RunRecorder(log, swing_model)
    m = swing_model.machine
    start = []

    def sample(s):
        if not start:
            start.append(m.energy(s.mech.q, s.mech.v).total)
        rec(s)

    state, _ = simulate(swing_model, on_sample=sample, duration=1.2)
    rec.close()
    energy = RunLog.open(log).channels("/energy")
    e_swing = energy["e_swing_j"][-1] - energy["e_swing_j"][0]
    e_cyl = energy["e_cylinders_j"][-1] - energy["e_cylinders_j"][0]
    gain = m.energy(state.mech.q, state.mech.v).total - start[0]
    assert e_swing > 1e3  # J: the swing is at ~0.9 rad/s
    assert e_swing + e_cyl == pytest.approx(gain, rel=0.01)


def test_the_run_log_keeps_the_swing_drive_file_in_its_parameter_hash(tmp_path):
    # the drive's file was neither attached nor hashed: two runs with different drive files
    # had the same param_hash
    from twin.io.reader import RunLog
    from twin.io.sim_log import RunRecorder
    from twin.resources import data_path

    custom = tmp_path / "my_drive.toml"
    custom.write_text(data_path("swing_drive.toml").read_text().replace(
        "gear_ratio = { value = 130,", "gear_ratio = { value = 120,"))
    hashes = []
    for name, drive in (("bundled", "bundled"), ("custom", str(custom))):
        sc = _dig_with_circuit({"swing_drive": drive}, duration_s=0.002)
        log = tmp_path / f"{name}.mcap"
        rec = RunRecorder(log, TwinModel.from_scenario(sc, str(DIG), compile=False))
        rec.close()
        run = RunLog.open(log)
        drive_file = "swing_drive.toml" if name == "bundled" else "my_drive.toml"
        assert b"gear_ratio" in run.attachments[drive_file].data
        assert "engine.toml" in run.attachments  # its [fuel] line gives every run's fuel
        hashes.append(run.metadata["param_hash"])
    assert hashes[0] != hashes[1]
