"""JSON on stdout for ``--json``: strict JSON, where a figure that is not a number is null.

Python's ``json.dumps`` writes ``NaN`` and ``Infinity``, which are not JSON: JavaScript's
``JSON.parse``, ``jq`` and other strict readers refuse the whole object. A figure a run
could not compute (no regulating samples, a hold window the run did not reach) becomes
``null`` instead.
"""

from __future__ import annotations

import json
import math
from typing import Any


def finite_or_none(obj: Any) -> Any:
    """``obj`` with every non-finite float, at any depth of dicts/lists/tuples, set to None."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite_or_none(v) for v in obj]
    if hasattr(obj, "tolist") and hasattr(obj, "dtype"):  # numpy scalars and arrays
        return finite_or_none(obj.tolist())
    return obj


def dumps(obj: Any, **kwargs: Any) -> str:
    """Strict JSON text of ``obj`` (non-finite numbers as null; ``kwargs`` as json.dumps)."""
    return json.dumps(finite_or_none(obj), allow_nan=False, **kwargs)
