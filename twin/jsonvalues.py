"""Figures as the plain values strict JSON holds, for ``--json`` and the Python API alike.

A run's figures come out of numpy (``np.float64``, ``np.bool_``, arrays) and some cannot
be computed (no regulating samples, a hold window the run did not reach: NaN). Strict JSON
has no NaN (``json.dumps`` writes ``NaN``, which ``JSON.parse`` and ``jq`` refuse), so such a
figure is null there; :func:`json_values` gives the same values to Python callers, so that
``twin.api.run(...).summary`` is what ``twin run --json`` prints. No numpy import: the CLI's
start-up stays fast.
"""

from __future__ import annotations

import math
from typing import Any


def json_values(obj: Any) -> Any:
    """``obj`` with plain Python values at any depth of dicts/lists/tuples: numpy scalars and
    arrays as Python numbers and lists, tuples as lists, a non-finite float as None."""
    if isinstance(obj, float):  # np.float64 too: float() makes it a Python float
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_values(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_values(v) for v in obj]
    if hasattr(obj, "tolist") and hasattr(obj, "dtype"):  # other numpy scalars and arrays
        return json_values(obj.tolist())
    return obj
