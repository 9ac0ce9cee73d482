"""Strict JSON for --json (twin.commands.jsonout)."""

import json
import math

import numpy as np

from twin.commands import jsonout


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
