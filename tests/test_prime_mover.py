"""Prime mover: droop and torque limit (exact checks of the documented model)."""

import math

import pytest

from twin.prime_mover import (
    PrimeMoverState,
    governor_torque,
    load_prime_mover,
    steady_speed,
    step,
    torque_limit,
)

P = load_prime_mover()
W1000 = 1000 * math.pi / 30


def test_droop_is_the_documented_fraction_of_set_speed_at_rated_torque():
    # Droop δ = 8 % (engine.toml): from T = 0 to T = T_rated the steady speed falls by δ ω_set.
    w0 = steady_speed(W1000, 0.0, P)
    w1 = steady_speed(W1000, P.rated_torque_nm, P)
    assert (w0 - w1) / W1000 == pytest.approx(P.droop, rel=1e-3)


def test_torque_limited_by_peak_torque_and_rated_power():
    assert torque_limit(W1000, P) == pytest.approx(P.peak_torque_nm)
    w_high = 2350 * math.pi / 30
    assert torque_limit(w_high, P) == pytest.approx(min(P.peak_torque_nm, P.rated_power_w / w_high))
    assert governor_torque(0.5 * W1000, W1000, P) == pytest.approx(P.peak_torque_nm)


def test_step_settles_at_steady_speed_and_counts_work():
    s = PrimeMoverState(W1000)
    load = 100.0
    for _ in range(4000):
        s, _ = step(s, W1000, load, 1e-3, P)
    assert s.omega_rad_s == pytest.approx(steady_speed(W1000, load, P), rel=1e-6)
    # shaft work over the last stretch ≈ load torque × speed × time (energy bookkeeping)
    w_before = s.work_j
    for _ in range(1000):
        s, _ = step(s, W1000, load, 1e-3, P)
    assert s.work_j - w_before == pytest.approx(load * s.omega_rad_s * 1.0, rel=1e-6)


def test_overload_lugs_the_engine_down():
    s = PrimeMoverState(W1000)
    for _ in range(2000):
        s, t = step(s, W1000, P.peak_torque_nm + 50.0, 1e-3, P)
    assert s.omega_rad_s < 0.5 * W1000


def test_governor_torque_is_the_clipped_droop_line_nan_included():
    """min(max(...)) replaced np.clip (speed): the same value everywhere, NaN passed on."""
    import numpy as np  # noqa: PLC0415

    w_set = 1500 * math.pi / 30
    gain = P.rated_torque_nm / (P.droop * w_set)
    for w in np.linspace(0.0, 2.0 * w_set, 2001).tolist():
        clipped = float(np.clip(gain * (w_set * (1.0 + 0.5 * P.droop) - w), 0.0,
                                torque_limit(w, P)))
        assert governor_torque(w, w_set, P) == clipped
    assert math.isnan(governor_torque(math.nan, w_set, P))
