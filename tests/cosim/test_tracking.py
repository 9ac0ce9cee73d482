"""A quintic tip trajectory tracked in free air at 1500 r/min (issue #4: < 5 cm RMS)."""

import tomllib

import numpy as np

from twin.cosim import TwinModel, simulate
from twin.resources import bundled_path
from twin.scenario import parse_scenario


def test_tip_follows_the_quintic_in_free_air_within_5_cm_rms():
    path = bundled_path("scenarios", "dig-clay-1500rpm.toml")
    doc = tomllib.loads(path.read_text())
    doc["soil"]["type"] = "none"  # free air: the same dig-lift-dump path without soil
    model = TwinModel.from_scenario(parse_scenario(doc, str(path)), str(path))
    errors = []

    def sample(s):
        ref = model.operator.plan.tip_reference(s.t)  # planned (x, z, bucket angle)
        tip = model.machine.tip_pose(s.mech.q).position
        errors.append(np.hypot(tip[0] - ref[0], tip[2] - ref[1]))

    _, summary = simulate(model, on_sample=sample)
    rms = float(np.sqrt(np.mean(np.square(errors))))
    assert summary.figures["t_end_s"] > 18.4
    assert rms < 0.05  # m RMS (measured 0.0459 m with the 0.12 s hand lag and anticipation)
