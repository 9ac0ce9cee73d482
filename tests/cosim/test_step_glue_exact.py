"""The macro step's small helpers, rewritten in Python floats, against their numpy forms."""

import numpy as np
import pytest

from twin.cosim import TwinModel, _check_diverged, initial_state, pilot_pressures
from twin.errors import SimulationDiverged
from twin.hydraulics.valve import load_dpx100
from twin.resources import bundled_path
from twin.scenario import load_scenario


def _numpy_pilot_pressures(strokes, vp):
    """pilot_pressures as it was in numpy (revision 68b648a)."""
    moving = strokes != 0.0
    return np.sign(strokes) * (vp.spring_rate * np.abs(strokes) * vp.spool_stroke
                               + vp.spring_preload * moving) / vp.pilot_area


def test_pilot_pressures_equal_the_numpy_form_to_the_bit():
    vp = load_dpx100(None)
    rng = np.random.default_rng(5)
    for _ in range(5000):
        strokes = rng.uniform(-1.0, 1.0, 3)
        strokes[rng.random(3) < 0.3] = 0.0
        assert pilot_pressures(strokes, vp).tolist() == \
            _numpy_pilot_pressures(strokes, vp).tolist()
    odd = np.array([np.nan, -0.0, 0.0])
    got, want = pilot_pressures(odd, vp), _numpy_pilot_pressures(odd, vp)
    assert np.isnan(got[0]) and got[1:].tolist() == want[1:].tolist()
    assert np.signbit(got[1:]).tolist() == np.signbit(want[1:]).tolist()  # -0.0 gives +0


@pytest.fixture(scope="module")
def table_state():
    path = bundled_path("scenarios", "table-7-10-duty-cycle.toml")
    model = TwinModel.from_scenario(load_scenario(path), str(path))
    return model, initial_state(model)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_pressure_beyond_the_limit_either_way_stops_the_run(table_state, sign):
    model, s = table_state
    i = int(model.pressure_idx[0])
    limit = model.settings.max_pressure
    x = s.x.copy()
    x[i] = sign * limit  # at the limit: still running
    _check_diverged(model, 0.0, x, s.y, s.mech, 150.0)
    x[i] = sign * np.nextafter(limit, np.inf)
    with pytest.raises(SimulationDiverged, match="above"):
        _check_diverged(model, 0.0, x, s.y, s.mech, 150.0)


def test_outputs_through_the_buffers_equal_the_call_and_are_kept(table_state):
    model, s = table_state
    y = model.outputs(s.x, s.u)
    assert y.tolist() == np.array(model._out(s.x, s.u)[0], copy=True).tolist()
    x2 = s.x * 1.01
    y2 = model.outputs(x2, s.u)
    assert y.tolist() != y2.tolist()  # the first result is a copy, not the buffer
    assert y2.tolist() == np.array(model._out(x2, s.u)[0], copy=True).tolist()
