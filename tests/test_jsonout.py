"""Strict JSON for --json (twin.commands.jsonout) and its values (twin.jsonvalues)."""

import json
import math

import numpy as np

from twin.commands import jsonout
from twin.jsonvalues import json_values


def test_non_finite_numbers_become_null_at_any_depth():
    obj = {"a": math.nan, "b": [1.0, math.inf, (-math.inf, 2)], "c": {"d": np.float64("nan")},
           "e": np.array([1.0, np.nan]), "f": "NaN", "g": 3, "h": None, "i": True}
    text = jsonout.dumps(obj)
    assert "NaN" not in text.replace('"NaN"', "") and "Infinity" not in text
    assert json.loads(text) == {"a": None, "b": [1.0, None, [None, 2]], "c": {"d": None},
                                "e": [1.0, None], "f": "NaN", "g": 3, "h": None, "i": True}


def test_finite_values_are_unchanged():
    obj = {"x_mm": 4.7, "n": [0, 1e-300, -2.5e300]}
    assert jsonout.dumps(obj, indent=1) == json.dumps(obj, indent=1)


def test_numpy_values_become_plain_python_values():
    """np.float64 is a float subclass: it stayed an np.float64 (the API's summary held them)."""
    got = json_values({"a": np.float64(2.5), "b": np.int64(3), "c": np.bool_(True),
                       "d": (np.float32(0.5), np.float64("inf")), "e": np.arange(2)})
    assert got == {"a": 2.5, "b": 3, "c": True, "d": [0.5, None], "e": [0, 1]}
    assert [type(got[k]) for k in "abc"] == [float, int, bool]
    assert type(got["d"][0]) is float and [type(v) for v in got["e"]] == [int, int]


def test_edge_dict_of_log_channels_drops_their_si_suffix():
    """A log's channels carry their SI suffix (p_s_pa): at the edge they are p_s_bar, as a
    bench series' p_s is (was p_s_pa_bar)."""
    import numpy as np

    from twin.results import TimeSeries

    log_style, bench_style = TimeSeries(np.array([0.0, 1.0])), TimeSeries(np.array([0.0, 1.0]))
    log_style.add("p_s_pa", [1e5, 2e5], "Pa")
    log_style.add("x_spool_m", [1e-3, 2e-3], "m")
    bench_style.add("p_s", [1e5, 2e5], "Pa")
    assert log_style.edge_dict() == {"time_s": [0.0, 1.0], "p_s_bar": [1.0, 2.0],
                                     "x_spool_mm": [1.0, 2.0]}
    assert bench_style.edge_dict()["p_s_bar"] == [1.0, 2.0]
