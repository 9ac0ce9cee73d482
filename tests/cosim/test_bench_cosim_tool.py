"""tools/bench_cosim.py: what it reports (no simulation here)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

TOOL = Path(__file__).resolve().parents[2] / "tools" / "bench_cosim.py"


def _tool():
    spec = importlib.util.spec_from_file_location("bench_cosim", TOOL)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_logging_cost_ratio_is_from_cpu_time():
    """It was the wall-time ratio: 0.71 on a noisy run while CPU said the log costs more."""
    # wall 10 s without, 7.1 s with the log (the machine was busier first); CPU 4 s, 5 s
    lines = _tool().report("x.toml", 13.0, plain=(10.0, 4.0), logged=(7.1, 5.0))
    assert "  logging cost ratio (CPU time)   1.25" in lines
    assert not any("0.71" in line for line in lines)
