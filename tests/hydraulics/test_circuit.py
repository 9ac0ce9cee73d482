"""The assembled circuit: description, CasADi == numpy, Jacobian, energy bookkeeping, the
fixed-step integrator against the Radau reference, and a cylinder driving a mass."""

from __future__ import annotations

import numpy as np
import pytest

from twin.errors import TwinInputError
from twin.hydraulics import circuit as ci
from twin.hydraulics.cylinder import bench_cylinder, machine_cylinders
from twin.units import BAR, LPM, MM, RPM

RNG = np.random.default_rng(3)


@pytest.fixture(scope="module")
def machine():
    """Pump + 3 sections + 3 cylinders, geometry from the machine data file."""
    return ci.Circuit(ci.machine_circuit_spec(), cylinders=machine_cylinders())


def busy_state(c: ci.Circuit) -> tuple[np.ndarray, np.ndarray]:
    """A state with every part working: spools open both ways, pressures spread."""
    x = c.x0()
    vals = {"p_supply": 160 * BAR, "p_ls": 140 * BAR,
            "boom.x_spool": 4 * MM, "boom.x_comp": 3.0 * MM, "boom.p_int": 141 * BAR,
            "boom.p_bridge": 139 * BAR, "boom.p_head": 138 * BAR, "boom.p_rod": 12 * BAR,
            "arm.x_spool": -3 * MM, "arm.x_comp": 2.0 * MM, "arm.p_int": 140 * BAR,
            "arm.p_bridge": 80 * BAR, "arm.p_head": 6 * BAR, "arm.p_rod": 79 * BAR,
            "bucket.x_spool": 0.5 * MM, "bucket.x_comp": 1.0 * MM, "bucket.p_int": 30 * BAR,
            "bucket.p_bridge": 25 * BAR, "bucket.p_head": 60 * BAR, "bucket.p_rod": 40 * BAR,
            "pump.alpha": 0.2, "pump.x_fc": 3.95 * MM, "pump.p_i": 60 * BAR,
            "pump.p_c": 60 * BAR, "pump.p_lsc": 140 * BAR}
    for k, v in vals.items():
        x[c.state_index(k)] = v
    cyl = c.cylinders
    u = c.u(boom__pilot=12 * BAR, arm__pilot=-9 * BAR, bucket__pilot=2 * BAR,
            shaft_speed=1500 * RPM,
            boom__length=cyl["boom"].geometry.min_length + 0.3, boom__speed=0.05,
            arm__length=cyl["arm"].geometry.min_length + 0.5, arm__speed=-0.08,
            bucket__length=cyl["bucket"].geometry.min_length + 0.2, bucket__speed=0.0)
    return x, u


def test_state_and_input_names(machine):
    names = machine.state_names
    assert names[:len(machine.supply.state_names)] == tuple(
        f"pump.{n}" for n in machine.supply.state_names)
    for sec in ("boom", "arm", "bucket"):
        assert f"{sec}.x_spool" in names and f"{sec}.p_bridge" in names
        assert f"{sec}.p_head" in names and f"{sec}.pilot" in machine.input_names
        assert f"{sec}.length" in machine.input_names
    assert "boom.force" in machine.output_names and "loss.boom.meter_in" in machine.output_names


def test_casadi_equals_numpy(machine):
    x, u = busy_state(machine)
    f_ca = machine.f(x, u)
    f_np = machine.f_numpy(x, u)
    assert np.all(np.abs(f_ca - f_np) <= 1e-9 * np.abs(f_np) + 1e-12)


def test_jacobian_matches_finite_differences(machine):
    x, u = busy_state(machine)
    jac = machine.jac(x, u)
    scale = ci.error_scale(machine)
    for j in range(len(x)):
        h = 1e-6 * scale[j]
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        fd = (machine.f_numpy(xp, u) - machine.f_numpy(xm, u)) / (2 * h)
        col = jac[:, j]
        tol = 1e-4 * np.abs(col) + 1e-6 * np.max(np.abs(col)) + 1e-9
        assert np.all(np.abs(col - fd) <= tol), machine.state_names[j]


def test_energy_bookkeeping_closes_at_every_state(machine):
    x, u = busy_state(machine)
    for _ in range(20):
        xr = x * (1 + 0.05 * RNG.standard_normal(x.size))
        y = machine.outputs(xr, u)
        assert abs(y["power.residual"]) <= 1e-9 * max(abs(y["power.input"]), 1.0)
        loss = sum(v for k, v in y.items() if k.startswith("loss."))
        assert loss == pytest.approx(y["power.loss"], rel=1e-12)


def test_description_from_dict_and_refusals(tmp_path):
    spec = ci.circuit_spec_from_dict({"circuit": {
        "supply": "flow", "ls_bleed_mm": 0.5, "cylinder": [{"name": "c1", "load_mass_kg": 50}],
        "section": [{"name": "s", "a": "c1.head", "b": "c1.rod"}]}})
    assert spec.sections[0].port_a == ci.PortSpec("cylinder", "c1", "head")
    assert spec.ls_bleed_diameter == pytest.approx(0.5e-3)
    assert spec.cylinders[0].load_mass == 50
    bad = {"bad port": {"section": [{"name": "s", "a": "c1.cap", "b": "tank"}]},
           "undeclared cylinder": {"section": [{"name": "s", "a": "c9.head", "b": "tank"}]},
           "unknown key": {"sections": []},
           "bad supply": {"supply": "engine", "section": [{"name": "s", "a": "tank",
                                                           "b": "tank"}]}}
    for name, doc in bad.items():
        with pytest.raises(TwinInputError) as err:
            ci.circuit_spec_from_dict({"circuit": doc}, file="c.toml")
        assert "c.toml" in err.value.one_line(), name
    path = tmp_path / "c.toml"
    path.write_text('[circuit]\nsupply = "flow"\n[[circuit.section]]\nname = "s"\n'
                    'a = "source:A"\nb = "tank"\n')
    assert ci.load_circuit_spec(path).sources() == ("A",)


def test_fixed_step_agrees_with_radau_reference():
    """Same equations, two integrators: 1 ms ROS2 vs scipy Radau (rtol 1e-6)."""
    spec = ci.circuit_spec_from_dict({"circuit": {
        "supply": "flow", "section": [{"name": "s1", "a": "source:A", "b": "tank"}]}})
    c = ci.Circuit(spec)
    full = 1.35 * c.valve.spool_full_stroke_pilot
    sched = ci.Schedule(c, {"s1.pilot": [(0, 0), (0.3, 0), (0.8, full), (1.2, full),
                                         (1.6, 0.3 * full)]},
                        q_supply=30 * LPM, p_supply_relief=180 * BAR, A__p=90 * BAR)
    x0 = ci.FixedStepIntegrator(c, 1e-3).run(c.x0(), 0.3, ci.Schedule(
        c, {}, q_supply=30 * LPM, p_supply_relief=180 * BAR, A__p=90 * BAR)).x[-1]
    fixed = ci.FixedStepIntegrator(c, 1e-3).run(x0, 2.0, sched)
    ref = ci.simulate_reference(c, x0, 2.0, sched, t_eval=fixed.t)
    idx = list(c.pressure_states)
    dp = np.abs(fixed.x[:, idx] - ref.x[:, idx])
    # away from the millisecond transients (bridge and port connecting through the 1.4 mm
    # overlap, relief opening): within 0.1 bar; inside them the 1 ms step cannot follow a
    # 0.1 ms pressure rise and differs by up to ~15 bar for a few steps
    calm = ((fixed.t > 0.7) & (fixed.t < 1.2)) | (fixed.t > 1.8)
    assert np.max(dp[calm]) < 0.1 * BAR
    assert np.max(dp) < 20.0 * BAR
    y = c.outputs_along(fixed.x, fixed.u)
    yr = c.outputs_along(ref.x, ref.u)
    assert np.max(np.abs(y["s1.q_port_a"] - yr["s1.q_port_a"])[calm]) < 0.1 * LPM


def test_fixed_step_buffered_call_equals_the_plain_call_splits_included(machine):
    """The integrator writes x, u, h into the compiled function's buffers itself (the error
    scale once); the plain CasADi call must give the same steps to the bit."""
    x, u = busy_state(machine)
    fast = ci.FixedStepIntegrator(machine, 1e-3)
    plain = ci.FixedStepIntegrator(machine, 1e-3)
    plain._call._eval = None  # the generic path: fun(*args) on DM
    assert fast._call.buffered and not plain._call.buffered
    xa = xb = machine.x0()  # an empty circuit with the pump running: the first steps split
    for _ in range(40):
        xa, xb = fast.step(xa, u), plain.step(xb, u)
        assert xa.tolist() == xb.tolist()
    xa = xb = x
    for _ in range(40):
        xa, xb = fast.step(xa, u), plain.step(xb, u)
        assert xa.tolist() == xb.tolist()
    assert fast.stats == plain.stats and fast.stats["splits"] > 0


def test_cylinder_extends_at_the_rate_the_valve_delivers():
    """Bench cylinder with a 500 kg load against 20 kN: on average over the last second
    v A_head = q_head and the rod force balances the load. (The load-sensing loop with this
    single undamped mass oscillates at ~21 Hz, the pump-load interaction of §3.2; the same
    oscillation appears with 0.1 ms steps, so it is not the integrator's.)"""
    spec = ci.circuit_spec_from_dict({"circuit": {
        "supply": "pump", "cylinder": [{"name": "bench", "load_mass_kg": 500.0}],
        "section": [{"name": "s1", "a": "bench.head", "b": "bench.rod"}]}})
    cyl = bench_cylinder()
    c = ci.Circuit(spec, cylinders={"bench": cyl})
    x0 = c.x0(**{"bench.s": 0.05})
    sched = ci.Schedule(c, {"s1.pilot": [(0, 0), (0.5, 0), (1.0, 10 * BAR)]},
                        shaft_speed=1500 * RPM, bench__f_ext=-20e3)
    tr = ci.FixedStepIntegrator(c, 1e-3).run(x0, 3.0, sched)
    y = c.outputs_along(tr.x, tr.u)
    last = tr.t > 2.0
    v = np.mean(y["bench.speed"][last])
    assert v > 0.05  # extending
    assert v * cyl.geometry.area_head == pytest.approx(np.mean(y["bench.q_head"][last]),
                                                       rel=0.01)
    # momentum over the window: mean rod force - load = m (v_end - v_start) / T
    dv = y["bench.speed"][-1] - y["bench.speed"][last][0]
    assert np.mean(y["bench.force"][last]) - 20e3 == pytest.approx(500.0 * dv / 1.0, abs=100.0)
    eb = ci.energy_balance(c, tr)
    assert abs(eb["closure"]) < 0.01


def test_the_compiled_code_cache_is_kept_while_another_process_probes_it(tmp_path, monkeypatch):
    # sweep workers start together: a probe file of a shared name, made or removed by
    # another process at the same moment, sent one of them to an empty cache in /tmp
    monkeypatch.setenv("TWIN_CACHE_DIR", str(tmp_path))
    (tmp_path / ".probe").mkdir()  # another process's probe in the way, at its worst
    assert ci._cache_dir() == tmp_path
