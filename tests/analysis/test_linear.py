"""Linear analysis (twin.analysis.linear, ``twin modes``): modes of the coupled twin.

Code tests are exact on small known systems; the physics test checks the boom's oil-column
mode against the textbook single-degree-of-freedom estimate (Merritt 1967 §5.2: hydraulic
spring ``k = beta A_h^2 / V_h + beta A_r^2 / V_r`` against the boom's inertia).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pinocchio as pin
import pytest
from dig_paths import DIG, former_clay_dig

from twin.analysis.linear import CoupledRates, linearise, modes_of
from twin.cli import main
from twin.cosim import TwinModel, simulate
from twin.hydraulics.cylinder import chamber_volumes, stroke_position
from twin.resources import bundled_path
from twin.scenario import load_scenario, parse_scenario

T_LOWERING_S = 1.5  # Table 7.10: the boom lowers on its 0-30 % ramp (0-2 s), nothing else moves


def _spring_mass_lag(wn: float, zeta: float, tau: float) -> np.ndarray:
    """States (position, velocity, lag): x'' + 2 zeta wn x' + wn^2 x = 0, y' = -y / tau + x."""
    return np.array([[0.0, 1.0, 0.0],
                     [-wn * wn, -2.0 * zeta * wn, 0.0],
                     [1.0, 0.0, -1.0 / tau]])


def test_modes_of_a_spring_mass_damper_and_a_lag():
    wn, zeta, tau = 2 * math.pi * 3.0, 0.05, 0.2
    modes = modes_of(_spring_mass_lag(wn, zeta, tau), ("x", "v", "y"))
    assert len(modes) == 2  # the complex pair counted once
    lag, osc = modes  # slowest first: 0.8 Hz lag, then the 3 Hz pair
    assert not lag.oscillatory and lag.time_constant_s == pytest.approx(tau, rel=1e-12)
    assert lag.damping_ratio == pytest.approx(1.0)
    assert lag.dominant(0.5)[0][0] == "y"
    assert osc.oscillatory
    assert osc.natural_frequency_hz == pytest.approx(3.0, rel=1e-12)
    assert osc.damping_ratio == pytest.approx(zeta, rel=1e-12)
    assert osc.damped_frequency_hz == pytest.approx(3.0 * math.sqrt(1 - zeta ** 2), rel=1e-12)
    # the pair lives in x and v only; its participation sums to one
    assert sum(p for _, p in osc.participation) == pytest.approx(1.0)
    assert dict(osc.participation)["y"] < 1e-12


def test_participation_does_not_depend_on_state_units():
    """p_ki = |l_ki r_ki| is invariant under w -> S w (Pa against bar, m against mm)."""
    a = _spring_mass_lag(2 * math.pi * 3.0, 0.05, 0.2)
    s = np.diag([1e5, 1e-3, 17.0])
    scaled = modes_of(s @ a @ np.linalg.inv(s), ("x", "v", "y"))
    for m1, m2 in zip(modes_of(a, ("x", "v", "y")), scaled, strict=True):
        assert m1.eigenvalue == pytest.approx(m2.eigenvalue, rel=1e-9)
        assert dict(m1.participation) == pytest.approx(dict(m2.participation), abs=1e-9)


def test_a_growing_mode_has_negative_damping():
    (mode,) = [m for m in modes_of(_spring_mass_lag(10.0, -0.1, 1.0), "xvy") if m.oscillatory]
    assert mode.damping_ratio == pytest.approx(-0.1) and mode.eigenvalue.real > 0


@pytest.fixture(scope="module")
def lowering():
    path = bundled_path("scenarios", "table-7-10-duty-cycle.toml")
    model = TwinModel.from_scenario(load_scenario(path), str(path))
    state, _ = simulate(model, duration=T_LOWERING_S)
    return model, state, linearise(model, state)


def test_the_jacobian_predicts_the_coupled_equations(lowering):
    """A dw along a mixed direction (joint angles and rates, pressures, spools) against a
    central difference of the nonlinear coupled equations: the CasADi blocks, the
    finite-difference mechanics and the chain rule through the cylinder forces agree."""
    model, state, lin = lowering
    rates = CoupledRates(model, state)
    rng = np.random.default_rng(7)
    # small steps: the smoothed orifices near zero flow (pump.p_i against p_c) bend within
    # a few hundred Pa, so 1 kPa steps measure curvature, not the derivative
    scale = np.array([1e-5 if n.endswith((".angle", ".rate")) else
                      10.0 if n.rsplit(".", 1)[-1].startswith("p_") else 1e-9
                      for n in lin.state_names])
    for _ in range(3):
        d = rng.standard_normal(scale.size) * scale
        fd = (rates(lin.w0 + d) - rates(lin.w0 - d)) / 2.0
        lin_d = lin.a @ d
        assert np.linalg.norm(lin_d - fd) <= 1e-4 * np.linalg.norm(fd)


def test_boom_oil_column_mode_against_the_hand_calculation(lowering):
    """The boom's lightly damped mode in lowering (the 2.2-2.6 Hz of issue #4's runs) is its
    oil column: f = sqrt(k G^2 / J) / 2 pi with the chambers' hydraulic spring k (N/m), the
    lever G = dL/d theta (m/rad) and the boom's inertia J with the other joints held
    (Pinocchio CRBA). Measured: hand 2.79 Hz, mode 2.71 Hz (the rest is gravity's stiffness
    and the arm's and bucket's own oil columns); damping ratio 0.031."""
    model, state, lin = lowering
    m, c = model.machine, model.circuit
    x = dict(zip(c.state_names, state.x, strict=True))
    cyl, i = c.cylinders["boom"], m.cylinder_names.index("boom")
    length = m.cylinder_kinematics(state.mech.q, state.mech.v).lengths[i]
    v_head, v_rod = chamber_volumes(cyl, stroke_position(cyl, length))
    g = cyl.geometry
    k = (c.oil.bulk_modulus(x["boom.p_head"]) * g.area_head ** 2 / v_head
         + c.oil.bulk_modulus(x["boom.p_rod"]) * g.area_rod ** 2 / v_rod)
    ib = m.q_index("boom")
    lever = m.cylinder_jacobian(state.mech.q)[i, ib]
    inertia = pin.crba(m.model, m.model.createData(), state.mech.q)[ib, ib]
    f_hand = math.sqrt(k * lever ** 2 / inertia) / (2 * math.pi)
    (boom,) = [md for md in lin.modes() if md.oscillatory
               and dict(md.dominant(0.3)).keys() >= {"boom.rate", "boom.p_head"}]
    assert boom.natural_frequency_hz == pytest.approx(f_hand, rel=0.05)
    assert 0.0 < boom.damping_ratio < 0.1


def test_twin_modes_json(capsys):
    assert main(["modes", "--at-s", str(T_LOWERING_S), "--max-hz", "30", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["t_s"] == pytest.approx(T_LOWERING_S)
    assert all(md["natural_frequency_hz"] <= 30 for md in out["modes"])
    boom = [md for md in out["modes"] if md["kind"] == "oscillatory"
            and "boom.p_head" in md["dominant_states"]]
    assert len(boom) == 1 and 2.0 < boom[0]["natural_frequency_hz"] < 3.5


@pytest.mark.parametrize("argv, field", [
    (["--at-s", "1e6"], "--at-s"),
    (["--at-s", "0"], "--at-s"),
    (["--at-s", "nan"], "--at-s"),
    (["--at-s", "1", "--max-hz", "0"], "--max-hz"),
    (["--at-s", "1", "--share", "1.5"], "--share"),
])
def test_twin_modes_bad_options_are_one_line(capsys, argv, field):
    assert main(["modes", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and field in err


def test_holding_a_state_removes_its_row_and_column():
    from twin.analysis.linear import LinearModel

    lin = LinearModel(_spring_mass_lag(10.0, 0.1, 0.5), ("x", "v", "y"), 0.0, np.zeros(3))
    held = lin.holding(["y"])
    assert held.state_names == ("x", "v") and held.a.shape == (2, 2)
    assert [m.oscillatory for m in held.modes()] == [True]
    with pytest.raises(KeyError, match="no state 'z'"):
        lin.holding(["z"])


def test_twin_modes_unknown_held_state_is_one_line(capsys):
    assert main(["modes", "--at-s", "0.01", "--hold", "boom.nope"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--hold" in err and "boom.nope" in err


def test_lowering_in_clay_is_a_growing_boom_mode_through_the_main_spool():
    """Clay cycle with the former dump (tests/dig_paths.py: the bucket kept 62 % of its load),
    t = 16 s (back to the start, the boom lowering the loaded bucket): the boom's oil column
    is negatively damped (measured 2.82 Hz, zeta -0.068), and only with its main spool free:
    held, the same mode is damped (zeta +0.21). The spool meters 5 l/min in at -2.00 mm while
    the head meters 60 l/min out at 158 bar and the rod side sits at -0.95 bar. (The bundled
    cycle, which empties the bucket, lowers it with the mode damped over 16.5-18 s, zeta +0.05
    to +0.13 at 2.1-3.0 Hz, and growing at 18.5 s, zeta -0.027 at 3.03 Hz, as it comes to
    rest.)"""
    model = TwinModel.from_scenario(parse_scenario(former_clay_dig(), str(DIG)), str(DIG))
    state, _ = simulate(model, duration=16.0)
    lin = linearise(model, state)

    def boom_mode(lm):
        (md,) = [m for m in lm.modes() if m.oscillatory
                 and dict(m.dominant(0.3)).keys() >= {"boom.rate", "boom.p_head"}]
        return md

    free, held = boom_mode(lin), boom_mode(lin.holding(["boom.x_spool"]))
    assert 2.0 < free.natural_frequency_hz < 3.5
    assert free.damping_ratio < -0.03
    assert held.damping_ratio > 0.1


def test_frequency_response_of_a_spring_mass_damper():
    from twin.analysis.linear import LinearModel

    wn, zeta = 2 * math.pi * 3.0, 0.05
    lin = LinearModel(_spring_mass_lag(wn, zeta, 0.2), ("x", "v", "y"), 0.0, np.zeros(3),
                      b=np.array([[0.0], [1.0], [0.0]]), input_names=("force",),
                      c=np.zeros((0, 3)), d=np.zeros((0, 1)))
    (h,) = lin.frequency_response("force", "x", [3.0])
    assert abs(h) == pytest.approx(1.0 / (2 * zeta * wn * wn), rel=1e-12)  # at resonance
    assert math.degrees(math.atan2(h.imag, h.real)) == pytest.approx(-90.0, abs=1e-9)
    with pytest.raises(KeyError, match="no input 'pilot'"):
        lin.frequency_response("pilot", "x", [1.0])


def test_pilot_to_speed_gain_of_the_lowering_boom_against_the_hand_calculation(lowering):
    """Below the boom's 2.7 Hz mode the head pressure holds the load (63 bar) and the boom's
    speed follows the meter-out edge: v = Cd A_out(x) sqrt(2 p_h / rho) / A_head (eq. 2.10),
    with the spool at pilot A_p = (k + k_ff) x: centring spring k (Table 3.2) stiffened by the
    steady flow force of the metering edge, k_ff = 2 Cd A_out' p_h cos 69 deg (eq. 2.13).
    Measured: 1.724e-7 (hand) against 1.726e-7 (m/s)/Pa at 0.05 Hz; k_ff = 22.5 kN/m, 65 %
    of the 34.6 kN/m spring, so the flow force takes a third of the spool's travel."""
    model, state, lin = lowering
    c = model.circuit
    vp, x = c.valve, dict(zip(c.state_names, state.x, strict=True))
    xs, p_head = abs(x["boom.x_spool"]), x["boom.p_head"]
    h = 1e-5
    slope = (vp.meter_out(xs + h) - vp.meter_out(xs - h)) / (2 * h)
    flow_gain = vp.cd_max * slope * math.sqrt(2 * p_head / c.oil.rho)
    k_ff = 2 * vp.cd_max * slope * p_head * math.cos(vp.jet_angle)
    hand = flow_gain / c.cylinders["boom"].geometry.area_head * vp.pilot_area / (
        vp.spring_rate + k_ff)
    (gain,) = lin.frequency_response("boom.pilot", "boom.speed", [0.05])
    assert abs(gain) == pytest.approx(hand, rel=0.02)
    assert abs(math.degrees(math.atan2(gain.imag, gain.real))) < 2.0  # quasi-static


def test_twin_modes_response_options(capsys):
    argv = ["modes", "--at-s", "0.5", "--max-hz", "1", "--json",
            "--response", "boom.pilot:boom.speed", "--freqs-hz", "0.1,1"]
    assert main(argv) == 0
    resp = json.loads(capsys.readouterr().out)["responses"]["boom.pilot:boom.speed"]
    assert resp["freq_hz"] == [0.1, 1.0] and len(resp["gain_si"]) == 2
    for bad, field in ((["--response", "boom.pilot"], "--response"),
                       (["--response", "nope:boom.speed"], "--response"),
                       (["--freqs-hz", "1,-2"], "--freqs-hz")):
        assert main(["modes", "--at-s", "0.5", *bad]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and field in err


def test_twin_modes_freqs_without_a_response_is_one_line(capsys):
    """--freqs-hz without --response was ignored: exit 0 and no response printed."""
    assert main(["modes", "--at-s", "0.5", "--freqs-hz", "1,2"]) == 2
    assert capsys.readouterr().err == ("twin modes: --freqs-hz: frequencies without a "
                                       "--response (expected --response INPUT:OUTPUT as "
                                       "well)\n")


@pytest.mark.parametrize("text", ["", " "])
def test_twin_modes_an_empty_freqs_list_is_one_line(capsys, text):
    """--freqs-hz "" fell back to the default frequencies without a word."""
    argv = ["modes", "--at-s", "0.5", "--response", "boom.pilot:boom.speed", "--freqs-hz", text]
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == ("twin modes: --freqs-hz: an empty list (expected a comma-separated "
                            "list of frequencies in Hz > 0, e.g. 0.5,1,2)\n")


def test_twin_modes_a_run_that_diverges_names_the_scenario(capsys, monkeypatch):
    """twin run names the scenario of a diverged run; twin modes did not."""
    import twin.cosim
    from twin.errors import SimulationDiverged

    def diverged(*a, **k):
        raise SimulationDiverged("hydraulic state not finite at t = 0.000 s")

    monkeypatch.setattr(twin.cosim, "simulate", diverged)
    assert main(["modes", "--at-s", "0.5"]) == 3
    table = bundled_path("scenarios", "table-7-10-duty-cycle.toml")
    assert capsys.readouterr().err == (f"twin modes: simulation diverged: {table}: hydraulic "
                                       "state not finite at t = 0.000 s\n")


def test_twin_modes_checks_names_before_the_run(capsys, monkeypatch):
    import twin.cosim

    def no_run(*a, **k):
        raise AssertionError("the run started before the names were checked")

    monkeypatch.setattr(twin.cosim, "simulate", no_run)
    for bad in (["--hold", "boom.nope"], ["--response", "boom.pilot:nope"],
                ["--hold", "boom.rate", "--response", "boom.pilot:boom.rate"]):
        assert main(["modes", "--at-s", "0.5", *bad]) == 2
        assert capsys.readouterr().err.count("\n") == 1


def test_the_frozen_soil_force_turns_with_the_swing():
    """Digging in sand at 4 s: the frozen tip force acts in the boom's working plane, so a
    swing of the machine does not meet a spring the soil does not have (held fixed in the
    world it made a 0.2 Hz swing oscillation, from r F_x)."""
    path = bundled_path("scenarios", "dig-sand-2000rpm.toml")
    model = TwinModel.from_scenario(load_scenario(path), str(path))
    state, _ = simulate(model, duration=4.0)
    assert state.tip_force is not None and abs(state.tip_force.fx) > 1e3  # it digs
    rates = CoupledRates(model, state)
    q = state.mech.q.copy()
    q[rates.swing_iq] += 0.1
    turned = rates._tip_at(q)
    assert np.linalg.norm(turned) == pytest.approx(np.linalg.norm(rates.tip))
    assert math.atan2(turned[1], turned[0]) - math.atan2(rates.tip[1], rates.tip[0]) \
        == pytest.approx(0.1)
    swing = [md for md in linearise(model, state).modes() if md.oscillatory
             and dict(md.dominant(0.3)).keys() & {"swing.angle", "swing.rate"}]
    assert swing == []


def test_the_margin_swing_of_table_7_10_is_the_pumps_regulation_mode(lowering):
    """Table 7.10's margin swings at ~18 Hz (20-24 bar) in the boom's lowering ramp (issue
    #4, tests/cosim/test_table_7_10.py). Linearised there, the pump's regulation - swash angle
    against the supply volume - is a mode near 20 Hz with almost no damping (measured 20.2 Hz,
    zeta 0.009 at 1.5 s; -0.006 at 0.5 s, +0.17 at 1.9 s). Its damping rests on assumed
    values (swash inertia and damping, outlet volume: twin/data/mvp60.toml)."""
    _, _, lin = lowering
    (pump,) = [md for md in lin.modes() if md.oscillatory
               and dict(md.dominant(0.3)).keys() >= {"pump.alpha", "p_supply"}]
    assert 17.0 < pump.natural_frequency_hz < 23.0
    assert abs(pump.damping_ratio) < 0.05


def test_twin_modes_set_overrides_the_scenario(capsys):
    assert main(["modes", "--at-s", "0.2", "--max-hz", "1", "--json",
                 "--set", "engine.speed_rpm=1500"]) == 0
    assert json.loads(capsys.readouterr().out)["t_s"] == pytest.approx(0.2)
    assert main(["modes", "--at-s", "0.2", "--set", "engine.speed_rpm=slow"]) == 2
    assert "--set engine.speed_rpm=slow" in capsys.readouterr().err


def test_an_integrator_is_neutral_whatever_the_sign_of_its_round_off():
    """A free coordinate (the swing angle with nothing acting on it) has the eigenvalue 0;
    numerically +-1e-14, which must not read as growing or as a decaying real mode."""
    from twin.analysis.linear import LinearModel, Mode

    for tiny in (1e-14, -1e-14, 0.0):
        md = Mode(complex(tiny, 0.0), (("swing.angle", 1.0),))
        assert md.kind == "neutral" and md.neutral
        assert math.isnan(md.damping_ratio) and md.time_constant_s == math.inf
    grow = Mode(complex(0.5, 0.0), (("x", 1.0),))
    assert grow.kind == "growing" and grow.time_constant_s == pytest.approx(-2.0)
    lin = LinearModel(np.zeros((1, 1)), ("swing.angle",), 0.0, np.zeros(1))
    assert [m.kind for m in lin.modes()] == ["neutral"]


def test_twin_modes_json_writes_a_neutral_modes_damping_as_null(capsys):
    assert main(["modes", "--at-s", "0.5", "--max-hz", "0.001", "--json"]) == 0
    modes = json.loads(capsys.readouterr().out)["modes"]
    neutral = [m for m in modes if m["kind"] == "neutral"]
    assert neutral and all(m["damping_ratio"] is None for m in neutral)
    assert any("swing.angle" in m["dominant_states"] for m in neutral)


def test_twin_modes_after_the_scenarios_end(capsys):
    """The machine at rest after its cycle is a state to study: --at-s may pass the
    scenario's run.duration_s (13 s for Table 7.10), up to twin run's 3600 s."""
    assert main(["modes", "--at-s", "13.2", "--max-hz", "0.001", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["t_s"] == pytest.approx(13.2)


def test_twin_modes_says_when_its_time_is_past_the_scenarios_end(capsys):
    """--at-s past run.duration_s went on without a word (audit): allowed (the test above),
    the table's title now says it; the JSON has the scenario's duration to tell."""
    short = ["--set", "run.duration_s=0.2", "--max-hz", "0.001"]
    assert main(["modes", "--at-s", "0.3", *short]) == 0
    title = capsys.readouterr().out.splitlines()[0]
    assert "modes at t = 0.300 s, after the scenario's end at 0.2 s (its operator holds " \
           "the plan's last command or pose)" in title
    assert main(["modes", "--at-s", "0.1", *short]) == 0
    assert "after the scenario's end" not in capsys.readouterr().out
    assert main(["modes", "--at-s", "0.3", *short, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["scenario_duration_s"] == 0.2


def test_twin_modes_refuses_a_held_output_and_holding_everything(capsys, monkeypatch):
    import twin.cosim

    monkeypatch.setattr(twin.cosim, "simulate", lambda *a, **k: pytest.fail("ran"))
    assert main(["modes", "--at-s", "0.5", "--hold", "boom.x_spool",
                 "--response", "boom.pilot:boom.x_spool"]) == 2
    assert "is held" in capsys.readouterr().err
    from twin.analysis.linear import model_names
    from twin.cosim import TwinModel

    model = TwinModel.from_scenario(load_scenario(bundled_path(
        "scenarios", "table-7-10-duty-cycle.toml")))
    every = [a for n in model_names(model)[0] for a in ("--hold", n)]
    assert main(["modes", "--at-s", "0.5", *every]) == 2
    assert "every state is held" in capsys.readouterr().err


@pytest.mark.parametrize("eigenvalue, shown", [
    (2 * math.pi * 10 * complex(-0.6, 0.8),
     "Mode(oscillatory, 10 Hz, damping ratio 0.6, eigenvalue -37.7+50.27j 1/s)"),
    (complex(-3.0, 0.0), "Mode(real, 0.4775 Hz, damping ratio 1, eigenvalue -3+0j 1/s)"),
    (0j, "Mode(neutral, 0 Hz, damping ratio n/a, eigenvalue 0+0j 1/s)"),
])
def test_a_mode_shows_its_kind_frequency_and_damping(eigenvalue, shown):
    """repr was Mode(eigenvalue=(-37.69...+50.26...j)): the eigenvalue alone."""
    from twin.analysis.linear import Mode  # noqa: PLC0415

    mode = Mode(eigenvalue, (("boom.p_head", 1.0),))
    assert repr(mode) == shown and str(mode) == shown
