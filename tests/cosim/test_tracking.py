"""A quintic trajectory tracked in free air at 1500 r/min (issue #4: < 5 cm RMS).

The bundled dig-lift-dump of dig-clay-1500rpm.toml: the penetration and the drag are
quintics of the tip, the segments from the curl on quintics of the cylinder lengths between
the via points' poses (``interpolate = "cylinder"``), so that the plan asks no section and
not the pump more than they give (TwinModel.plan_excesses, checked here). Planned as a
tip-space quintic throughout, the same poses asked the pump 175 of its 126 l/min while the
bucket turned through 150 deg (the arm reversed inside the lift-to-dump segment), and the
error was 5.72 cm RMS. The former path (tests/dig_paths.py: a tip-space lift to a half-open
dump) is tracked too.
"""

import tomllib

import numpy as np
import pytest
from dig_paths import DIG, former_clay_dig

from twin.cosim import TwinModel, simulate
from twin.scenario import parse_scenario


def _free_air_tip_error_rms(doc: dict) -> tuple[float, dict, TwinModel]:
    """RMS tip position error (m) against the plan in free air, measured at every step, the
    run's summary figures and the model."""
    doc["soil"]["type"] = "none"  # free air: the same dig-lift-dump path without soil
    model = TwinModel.from_scenario(parse_scenario(doc, str(DIG)), str(DIG))
    errors = []

    def sample(s):
        ref = model.operator.plan.tip_reference(s.t)  # planned (x, z, bucket angle)
        tip = model.machine.tip_pose(s.mech.q).position
        errors.append(np.hypot(tip[0] - ref[0], tip[2] - ref[1]))

    _, summary = simulate(model, on_sample=sample)
    return float(np.sqrt(np.mean(np.square(errors)))), summary.figures, model


def test_the_bundled_dig_path_is_followed_in_free_air_within_5_cm_rms():
    rms, figures, model = _free_air_tip_error_rms(tomllib.loads(DIG.read_text()))
    assert model.plan_excesses() == []  # the plan stays within the valves' and pump's flow
    assert figures["t_end_s"] > 19.9
    assert rms < 0.05  # m RMS (measured 0.0470 m; 0.0572 m planned in tip space throughout)
    # the summary's own figure (twin run), sampled every 10th step, says the same
    assert figures["tip_error_rms_m"] == pytest.approx(rms, abs=1e-3)
    assert 0.10 < figures["tip_error_max_m"] < 0.13  # m (measured 0.119 m at 18.7 s)


@pytest.mark.slow
def test_the_former_tip_space_path_is_followed_in_free_air_within_5_cm_rms():
    rms, figures, _ = _free_air_tip_error_rms(former_clay_dig())
    assert figures["t_end_s"] > 18.4
    assert rms < 0.05  # m RMS (measured 0.0443 m with the 0.12 s hand lag and anticipation)
