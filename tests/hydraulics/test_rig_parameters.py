"""``twin bench NAME --set KEY=VALUE``: a pump or valve parameter changed for one rig run,
checked as the file's own, refused where the rig sets it itself."""

import json

import pytest

from twin.bench import registry
from twin.bench.parameters import parse_rig_sets, rig_pump, rig_values, rig_valve
from twin.cli import main
from twin.errors import TwinInputError
from twin.hydraulics.compensators import crack_margin
from twin.hydraulics.pump import load_pump

#: 0.1 mm of the FC spring screw with both springs engaged: (9950 + 72450) N/m * 0.1 mm over
#: the 7 mm spool (Table 2.1, 7.1) = 2.1412 bar (tests/test_parameter_overrides.py)
BAR_PER_0_1_MM = (9950.0 + 72450.0) * 1e-4 / (3.141592653589793 / 4 * 7e-3 ** 2) / 1e5


def test_each_key_goes_to_its_file():
    sets = parse_rig_sets(["fc.preload_shift=-0.2 mm", "relief.port_setting=330 bar"])
    assert sets == (("fc.preload_shift", "-0.2 mm"), ("relief.port_setting", "330 bar"))
    values = rig_values(sets)
    assert set(values.pump) == {"fc.preload_shift"}
    assert set(values.valve) == {"relief.port_setting"}
    assert rig_pump(None, sets).source["fc.preload_shift"] == pytest.approx(-0.2e-3)
    assert rig_valve(None, sets).params["relief.port_setting"] == pytest.approx(330e5)


@pytest.mark.parametrize(("text", "says"), [
    ("fc.preload_shift", "needs KEY=VALUE"),
    ("fc.preload_shift=", "needs KEY=VALUE"),
    ("fc.preload_shift=-0.2 bar", "fc.preload_shift: unit 'bar' is a pressure"),
    ("fc.preload_shft=-0.2 mm", "fc.preload_shft: unknown parameter"),
    ("foo.bar=1 mm", "no parameter file has a group 'foo'"),
    ("fc.mass=0 g", "fc.mass: value 0 g is not positive"),
])
def test_a_bad_set_is_one_line_naming_it(text, says):
    with pytest.raises(TwinInputError) as err:
        parse_rig_sets([text])
    assert err.value.field == f"--set {text}"
    assert says in err.value.problem
    assert "\n" not in err.value.one_line()


def test_a_key_set_twice_is_refused():
    with pytest.raises(TwinInputError, match="the same key is set twice"):
        parse_rig_sets(["fc.mass=20 g", "fc.mass=21 g"])


@pytest.mark.parametrize(("rig", "text", "expected"), [
    ("fc-steady", "fc.preload_shift=-0.2 mm", "bench setting R"),
    ("fc-step", "fc.preload_shift=-0.2 mm", "bench setting R"),
    ("dpx-dual", "ls_line.bleed_diameter=0.5 mm", "--ls-bleed-mm"),
    ("pump-valve-margin", "ls_line.bleed_diameter=0.5 mm", "--ls-bleed-mm"),
])
def test_a_value_the_rig_sets_itself_is_refused_with_where(rig, text, expected):
    with pytest.raises(TwinInputError) as err:
        registry.run_rig(rig, sets=[text])
    assert err.value.problem == f"{text.split('=')[0]}: is set elsewhere"
    assert expected in err.value.expected


@pytest.mark.parametrize(("rig", "text"), [
    ("fc-steady", "relief.port_setting=100 bar"),   # a valve key on the FC manifold
    ("fc-steady", "pc.setting=200 bar"),            # the manifold holds the FC alone
    ("dpx-single", "fc.preload_shift=-0.5 mm"),     # a flow source feeds this valve rig
    ("pump-destroke", "fc.preload_shift=-0.5 mm"),  # the MC10T drives the control piston
    ("pump-standby", "main_spool.cd_max=0.6"),      # no valve on the pump bench
])
def test_a_value_the_rig_would_not_use_is_refused(rig, text):
    """Measured before this check: these gave the default figures to the digit, exit 0."""
    with pytest.raises(TwinInputError) as err:
        registry.run_rig(rig, sets=[text])
    assert "this rig does not use it" in err.value.problem
    assert err.value.field == f"--set {text}"


def test_what_a_rig_ran_with_is_in_its_notes():
    result = registry.run_rig("pump-standby", t_end_s=2.0, sets=["fc.preload_shift=-0.2 mm"])
    assert "--set fc.preload_shift=-0.2 mm" in result.notes


def test_the_stand_by_follows_the_spring_screw(capsys):
    """pump-standby with the FC screw 0.1 mm further out: the FC crack margin falls by the
    spring-rate figure, and the simulated stand-by with it (within 5 %: at stand-by the
    spool sits past the crack point)."""
    args = ["bench", "pump-standby", "--t-end-s", "3", "--json"]
    assert main(args) == 0
    base = json.loads(capsys.readouterr().out)
    assert main([*args, "--set", "fc.preload_shift=-0.214 mm"]) == 0
    moved = json.loads(capsys.readouterr().out)
    assert base["standby_bar"] - moved["standby_bar"] == pytest.approx(BAR_PER_0_1_MM, rel=0.05)
    static = crack_margin(load_pump().fc) - crack_margin(
        rig_pump(None, (("fc.preload_shift", "-0.214 mm"),)).fc)
    assert static / 1e5 == pytest.approx(BAR_PER_0_1_MM, rel=1e-5)


def test_a_pump_value_reaches_the_pump_of_a_valve_rig():
    """pump-valve-margin builds the bundled pump: --set on it must reach that pump."""
    from twin.bench.valve_rigs import _circuit, _spec  # noqa: PLC0415

    sets = (("fc.preload_shift", "-0.33 mm"),)
    c = _circuit(_spec("pump-valve-margin", "pump", [("source:A", "tank")], 0.75), None, sets)
    assert c.supply.model.params.source["fc.preload_shift"] == pytest.approx(-0.33e-3)
    plain = _circuit(_spec("pump-valve-margin", "pump", [("source:A", "tank")], 0.75), None)
    assert plain.supply.model.params.source["fc.preload_shift"] == pytest.approx(-0.114e-3)


def test_a_bad_set_through_twin_bench_is_exit_2(capsys):
    assert main(["bench", "pump-standby", "--set", "fc.preload_shift=-0.2 bar"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("twin bench: --set fc.preload_shift=-0.2 bar: ")
    assert len(err.splitlines()) == 1


# -- the valve data sheet's rating condition (Table 3.1), as --set makes it reachable -------
#: FC screw at which the stand-by of pump-valve-margin is the data sheet's 14 bar: measured
#: 14.19 bar (0.75 mm bleed, 1000 r/min); the bundled -0.114 mm gives 18.47 bar
RATING_SCREW = "fc.preload_shift=-0.33 mm"


@pytest.fixture(scope="module")
def at_rating():
    return registry.run_rig("pump-valve-margin", sets=[RATING_SCREW], points=1).scalars


def test_the_rating_screw_gives_the_data_sheet_stand_by(at_rating):
    """Table 3.1: "with compensator set at stand-by pressure of 14 bar" (tolerance 0.5 bar)."""
    assert at_rating["standby_bar"] == pytest.approx(14.0, abs=0.5)


def test_at_the_rating_condition_the_section_passes_what_fig_3_17_gives(at_rating):
    """At that setting the pump regulates 13.3 bar across the section at full stroke and the
    port flow is 49.3 l/min: Cd 0.7 x the 24 mm2 of Fig. 3.17 at full stroke (the meter-in
    edge) x sqrt(2 dp / rho). Hand: 0.7 * 24e-6 * sqrt(2 * 13.3e5 / 850) = 56.5 l/min before
    the compensator's and bridge's own drops (tolerance 15 %)."""
    hand_lpm = 0.7 * 24e-6 * (2 * at_rating["dp_fc_regulating_mean_bar"] * 1e5 / 850) ** 0.5 * 6e4
    assert at_rating["q_port_max_lpm"] == pytest.approx(hand_lpm, rel=0.15)
    assert at_rating["q_port_max_lpm"] == pytest.approx(49.3, abs=1.0)


@pytest.mark.xfail(strict=True, reason="Fig. 3.17's meter-in area (24 mm2 at full stroke) "
                   "passes 49 l/min at the data sheet's 14 bar rating; Table 3.1 says 90 "
                   "l/min regulated (120 l/min nominal). The model keeps the thesis geometry.")
def test_at_the_rating_condition_the_section_passes_the_data_sheet_flow(at_rating):
    """Table 3.1 (garbled row, read as: nominal 120 l/min; with the compensator set at a
    14 bar stand-by, 90 l/min regulated by the load); the lower figure, 10 % tolerance."""
    assert at_rating["q_port_max_lpm"] == pytest.approx(90.0, rel=0.10)
