"""Prime mover: droop and torque limit (exact checks of the documented model)."""

import math

import pytest

from twin.prime_mover import (
    PrimeMoverState,
    fuel_power,
    governor_torque,
    holding_torque,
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


def _bsfc_g_kwh(torque_nm: float, rpm: float) -> float:
    w = rpm * math.pi / 30
    fuel_kg_s = fuel_power(torque_nm, w, P.fuel) / P.fuel.lower_heating_value_j_kg
    return fuel_kg_s / (torque_nm * w) * 3.6e9


def test_willans_fuel_by_hand_at_the_rated_point_and_half_load():
    # engine.toml [fuel]: e = 0.42, T_loss = 30 N m, H_l = 42.8 MJ/kg. By hand, at 46 kW and
    # 2350 r/min: T_e = 46 kW / 246.1 rad/s = 186.9 N m, fuel power (186.9 + 30) / 0.42 x
    # 246.1 = 127.1 kW, 2.970 g/s, over 46 kW: 232.4 g/kWh (the 220-260 g/kWh of the class)
    assert _bsfc_g_kwh(46e3 / (2350 * math.pi / 30), 2350) == pytest.approx(232.4, abs=0.05)
    # half of that torque at 1500 r/min: (93.5 + 30) / 93.5 / 0.42 / 42.8 MJ/kg = 264.6 g/kWh
    assert _bsfc_g_kwh(0.5 * 46e3 / (2350 * math.pi / 30), 1500) == pytest.approx(264.6, abs=0.05)


def test_no_fuel_on_overrun_and_the_ideal_engine_holds_with_its_friction():
    assert fuel_power(0.0, W1000, P.fuel) == 0.0
    assert fuel_power(-50.0, W1000, P.fuel) == 0.0  # the pump motors the engine: fuel cut
    # an ideal-speed engine delivers the pump's torque and its auxiliaries' (12 N m at speed)
    assert holding_torque(100.0, W1000, P) == pytest.approx(112.0, abs=1e-9)


def _engine_without_fuel(tmp_path):
    """The bundled engine.toml without its [fuel] table (its comment block and keys)."""
    from twin.resources import data_path

    text = data_path("engine.toml").read_text()
    head, _, rest = text.partition("\n# Fuel: a Willans line")
    path = tmp_path / "old-engine.toml"
    path.write_text(head + "\n" + rest[rest.index("[meta]"):])
    return path


def test_an_engine_file_without_its_fuel_table_says_so(tmp_path):
    """A file without [fuel] (written before the Willans line) got "fuel.indicated_efficiency:
    missing parameter", as if one key had been forgotten."""
    from twin.errors import TwinInputError

    path = _engine_without_fuel(tmp_path)
    with pytest.raises(TwinInputError) as err:
        load_prime_mover(path)
    assert str(err.value) == (
        f"{path}: [fuel]: missing table (expected its parameters indicated_efficiency, "
        "loss_torque, lower_heating_value, density)")


def test_a_fuel_table_with_a_key_missing_names_the_key(tmp_path):
    from twin.errors import TwinInputError
    from twin.resources import data_path

    text = data_path("engine.toml").read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith("density = "))
    path = tmp_path / "e.toml"
    path.write_text(text.replace(line + "\n", ""))
    with pytest.raises(TwinInputError, match=r"e\.toml: fuel\.density: missing parameter"):
        load_prime_mover(path)
