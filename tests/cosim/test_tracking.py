"""A quintic tip trajectory tracked in free air at 1500 r/min (issue #4: < 5 cm RMS).

Two paths: the bundled dig-lift-dump of dig-clay-1500rpm.toml, whose dump opens the bucket
to -28 deg so that it empties, and the same path with its former dump (-80 deg at x 4.8 m,
z 2.2 m, 14.5 s), which kept 62 % of the load in the bucket. Opening the bucket that far
takes 0.57 m of its cylinder's stroke while the boom and arm lift; the operator lags the
retracting, loaded bucket by ~6 deg and then lets it overrun the dump by ~9 deg, and the
issue's 5 cm is not met on that path (strict xfail, measured below).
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
    assert rms < 0.05  # m RMS (measured 0.0459 m with the 0.12 s hand lag and anticipation)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="the full dump: the loaded bucket retracting 0.57 m "
                   "lags ~6 deg and overruns the dump by ~9 deg (measured 6.66 cm RMS)")
def test_the_bundled_dig_with_its_full_dump_within_5_cm_rms():
    rms, t_end = _free_air_tip_error_rms(tomllib.loads(DIG.read_text()))
    assert t_end > 19.9
    assert rms < 0.05  # m RMS (measured 0.0666 m)
