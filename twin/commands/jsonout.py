"""JSON on stdout for ``--json``: strict JSON, where a figure that is not a number is null.

Python's ``json.dumps`` writes ``NaN`` and ``Infinity``, which are not JSON: JavaScript's
``JSON.parse``, ``jq`` and other strict readers refuse the whole object. A figure a run
could not compute (no regulating samples, a hold window the run did not reach) becomes
``null`` instead, by :func:`twin.jsonvalues.json_values`, which the Python API uses too.
"""

from __future__ import annotations

import json
from typing import Any

from twin.jsonvalues import json_values


def dumps(obj: Any, **kwargs: Any) -> str:
    """Strict JSON text of ``obj`` (non-finite numbers as null; ``kwargs`` as json.dumps)."""
    return json.dumps(json_values(obj), allow_nan=False, **kwargs)
