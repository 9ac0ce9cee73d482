"""A quintic tip trajectory tracked in free air at 1500 r/min (issue #4: < 5 cm RMS).

Two paths: the bundled dig-lift-dump of dig-clay-1500rpm.toml, whose dump opens the bucket
to -28 deg so that it empties, and the same path with its former dump (-80 deg at x 4.8 m,
z 2.2 m, 14.5 s), which kept 62 % of the load in the bucket. Opening the bucket that far
takes 0.57 m of its cylinder's stroke while the boom and arm lift: the plan asks the pump
175 l/min of the 126 it gives at 1500 r/min (12.6-14.1 s, TwinModel.plan_excesses), the
sections share what it gives and the retracting bucket gets ~214 of the 239 mm/s planned;
and near the open end of its stroke a millimetre of the bucket cylinder turns the bucket
most. The issue's 5 cm is not met on that path (strict xfail, measured below); the
operator's conditional integration (twin.motion.operator) took it from 6.66 to 5.72 cm, the
former path from 4.59 to 4.43 cm.
"""

import tomllib

import numpy as np
import pytest
from dig_paths import DIG, former_clay_dig

from twin.cosim import TwinModel, simulate
from twin.scenario import parse_scenario


def _free_air_tip_error_rms(doc: dict) -> tuple[float, float]:
    """RMS tip position error (m) against the plan in free air, and the run's end time (s)."""
    doc["soil"]["type"] = "none"  # free air: the same dig-lift-dump path without soil
    model = TwinModel.from_scenario(parse_scenario(doc, str(DIG)), str(DIG))
    errors = []

    def sample(s):
        ref = model.operator.plan.tip_reference(s.t)  # planned (x, z, bucket angle)
        tip = model.machine.tip_pose(s.mech.q).position
        errors.append(np.hypot(tip[0] - ref[0], tip[2] - ref[1]))

    _, summary = simulate(model, on_sample=sample)
    return float(np.sqrt(np.mean(np.square(errors)))), summary.figures["t_end_s"]


def test_tip_follows_the_quintic_in_free_air_within_5_cm_rms():
    rms, t_end = _free_air_tip_error_rms(former_clay_dig())
    assert t_end > 18.4
    assert rms < 0.05  # m RMS (measured 0.0443 m with the 0.12 s hand lag and anticipation)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="the full dump asks the pump 175 of its 126 l/min: "
                   "the bucket gets ~214 of 239 mm/s (measured 5.72 cm RMS)")
def test_the_bundled_dig_with_its_full_dump_within_5_cm_rms():
    rms, t_end = _free_air_tip_error_rms(tomllib.loads(DIG.read_text()))
    assert t_end > 19.9
    assert rms < 0.05  # m RMS (measured 0.0572 m)
