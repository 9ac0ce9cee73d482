"""Every scenario in scenarios/ loads, builds and runs (a short stretch of each); building a
model says which scenario field is wrong."""

import math
import tomllib
import warnings
from pathlib import Path

import pytest

from twin.cosim import TwinModel, simulate
from twin.errors import TwinInputError
from twin.resources import bundled_path
from twin.scenario import load_scenario

SCENARIOS = sorted(Path(bundled_path("scenarios")).glob("*.toml"))


def test_there_are_scenarios():
    names = {p.name for p in SCENARIOS}
    assert "table-7-10-duty-cycle.toml" in names
    assert {"dig-clay-1500rpm.toml", "dig-clay-2000rpm.toml", "dig-sand-1500rpm.toml",
            "dig-sand-2000rpm.toml"} <= names


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_scenario_runs(path):
    sc = load_scenario(path)
    model = TwinModel.from_scenario(sc, str(path))
    state, summary = simulate(model, duration=min(0.5, sc.run.duration_s))
    assert summary.status == "complete"
    assert state.t == pytest.approx(min(0.5, sc.run.duration_s))
    assert summary.figures["loop_residual_max_m"] < 1e-6


# -- building a model: errors name the scenario and its field; the LS drain reaches the circuit

TABLE = bundled_path("scenarios", "table-7-10-duty-cycle.toml")
DIG = bundled_path("scenarios", "dig-clay-1500rpm.toml")


def test_ls_bleed_of_the_scenario_reaches_the_machine_circuit():
    from twin.cosim import MACHINE_LS_BLEED, machine_circuit  # noqa: PLC0415
    from twin.mechanics.machine import Machine  # noqa: PLC0415
    from twin.scenario import parse_scenario  # noqa: PLC0415

    machine = Machine.load()
    doc = tomllib.loads(TABLE.read_text())
    default = machine_circuit(machine, parse_scenario(doc, str(TABLE)))
    assert default.valve.ls_bleed_dh == pytest.approx(MACHINE_LS_BLEED, rel=1e-12)
    doc["circuit"]["ls_bleed_mm"] = 0.75  # the thesis's bench bleed (§6.5.2)
    bench = machine_circuit(machine, parse_scenario(doc, str(TABLE)))
    assert bench.valve.ls_bleed_dh == pytest.approx(0.75e-3, rel=1e-12)
    assert bench.valve.ls_bleed_area == pytest.approx(math.pi / 4 * 0.75e-3 ** 2, rel=1e-12)


def test_a_bad_terrain_is_reported_with_the_scenario_and_field():
    """Terrain's own check (it does not know the file) is re-raised naming both (#16)."""
    from twin.cosim import make_soil  # noqa: PLC0415
    from twin.scenario import TerrainSpec  # noqa: PLC0415

    sc = load_scenario(DIG)
    # past the schema (which refuses nan itself): the model-building check must still say where
    bad = sc.model_copy(update={"terrain": TerrainSpec.model_construct(
        ground_z_m=math.nan, x_m=None, z_m=None)})
    with pytest.raises(TwinInputError) as info:
        make_soil(bad, "my.toml")
    assert (info.value.file, info.value.field) == ("my.toml", "terrain.ground_z_m")
    assert info.value.one_line().startswith("my.toml: terrain.ground_z_m: not finite")


def test_an_unreachable_tip_target_gives_no_warning():
    """scipy's solver warned (RuntimeWarning on stderr) before the one-line error (#18)."""
    from twin.cosim import tip_to_cylinders  # noqa: PLC0415
    from twin.mechanics.machine import Machine  # noqa: PLC0415

    machine = Machine.load()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a warning fails the test
        with pytest.raises(TwinInputError) as info:
            tip_to_cylinders(machine, 1e300, -0.15, -80 * math.pi / 180, "my.toml",
                             "operator.via[2]")
    assert info.value.field == "operator.via[2]"


def test_a_non_finite_operator_command_is_a_divergence():
    """A NaN pilot used to run on to a 'complete' run with NaN in the log (#7)."""
    from twin.errors import SimulationDiverged  # noqa: PLC0415

    sc = load_scenario(TABLE)
    model = TwinModel.from_scenario(sc, str(TABLE))
    real = model.operator

    class NanAfter20ms:
        def new_state(self):
            return real.new_state()

        def command(self, t, lengths, speeds, state=None):
            cmd = real.command(t, lengths, speeds, state)
            return cmd * math.nan if t > 0.02 else cmd

    model.operator = NanAfter20ms()
    with pytest.raises(SimulationDiverged, match="operator command not finite at t = 0.020 s"):
        simulate(model, duration=0.1)
