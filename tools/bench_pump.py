"""Benchmark of the MVP 60 model and its rigs (not a test; prints a table).

    python tools/bench_pump.py [--quick]

* cost of one pump state derivative, and derivative + Jacobian, as a CasADi SX function
  called with DM arguments (VM), and JIT-compiled if a C compiler is available;
* wall time of each rig with CVODES, as a real-time factor (simulated s per wall s);
* the same fc-step and pump-frequency equations integrated by scipy Radau (CasADi
  Jacobian): wall-time ratio Radau / CVODES and the largest pressure difference.

Timings are relative: every figure is compared with a baseline measured in the same run.
"""

from __future__ import annotations

import argparse
import time

import casadi as ca
import numpy as np

from twin.bench import pump_rigs
from twin.bench.integrate import integrate
from twin.fluid import load_oil
from twin.hydraulics.pump import MVP60, load_pump
from twin.units import BAR, RPM


def per_call(fn, n: int) -> float:
    fn()
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n


def bench_pump_function(n: int) -> None:
    pump = MVP60(load_pump(), load_oil())
    x = ca.SX.sym("x", pump.nx)
    u = ca.SX.sym("u", 5)
    dx, _ = pump.derivatives(x, u)
    f = ca.Function("f", [x, u], [dx])
    fj = ca.Function("fj", [x, u], [dx, ca.jacobian(dx, x)])
    x0 = ca.DM(pump.x0())
    u0 = ca.DM([150 * BAR, 130 * BAR, 1500 * RPM, 0.0, 0.0])
    t_f = per_call(lambda: f(x0, u0), n)
    t_fj = per_call(lambda: fj(x0, u0), n)
    print(f"pump xdot            (VM, DM args): {t_f * 1e6:8.1f} us")
    print(f"pump xdot + Jacobian (VM, DM args): {t_fj * 1e6:8.1f} us  "
          f"({t_fj / t_f:.2f} x xdot)")
    try:
        fjc = ca.Function("fjc", [x, u], [dx, ca.jacobian(dx, x)],
                          {"jit": True, "compiler": "shell", "jit_temp_suffix": True,
                           "jit_options": {"flags": ["-O2"]}})
        t_c = per_call(lambda: fjc(x0, u0), n)
        print(f"pump xdot + Jacobian (JIT -O2)    : {t_c * 1e6:8.1f} us  "
              f"({t_fj / t_c:.1f} x faster than VM)")
    except RuntimeError as exc:  # no compiler
        print(f"JIT not available: {str(exc).splitlines()[0]}")


def timed(fn, *args, **kw):
    t0 = time.perf_counter()
    res = fn(*args, **kw)
    return res, time.perf_counter() - t0


def bench_rigs(quick: bool) -> None:
    print("\nrig                                   sim s   wall s   x real time  energy res %")
    cases = [
        ("fc-steady 10 l/min 4.4 mm", pump_rigs.fc_steady, {"x_mm": 4.4}, 3.0),
        ("fc-step 120 bar", pump_rigs.fc_step, {"load_bar": 120.0}, 9.0),
        ("pump-destroke 1000 r/min 135 bar", pump_rigs.pump_destroke, {}, None),
        ("pump-frequency destroke 1 Hz", pump_rigs.pump_frequency, {"freq_hz": 1.0}, 4.0),
        ("pump-frequency destroke 5 Hz", pump_rigs.pump_frequency, {"freq_hz": 5.0}, 0.8),
    ]
    if quick:
        cases = cases[:3]
    for name, fn, kw, t_sim in cases:
        res, wall = timed(fn, **kw)
        if t_sim is None:
            t_sim = float(res.series.time[-1])
        print(f"{name:<36} {t_sim:6.2f} {wall:8.3f} {t_sim / wall:12.1f} "
              f"{res.scalars['energy_residual_pct']:12.2e}")


def bench_radau_vs_cvodes() -> None:
    params = pump_rigs._pump_params(None).replace(fc__preload_shift=0.0)
    fc, oil = params.fc, pump_rigs.load_oil()
    q_in = 10 * 1e-3 / 60
    model = pump_rigs._fc_manifold_model(fc, oil, q_in, pump_rigs.BENCH, 4.3e-3)
    x0 = pump_rigs._fc_initial(fc, oil, q_in, 4.3e-3, 5e5)
    grid = np.linspace(0, 1.0, 201)
    a, t_cv = timed(integrate, model, x0, grid)
    b, t_ra = timed(integrate, model, x0, grid, method="radau")
    dp = np.max(np.abs(a.x["p_p"] - b.x["p_p"])) / BAR
    print(f"\nfc manifold, 1 s: CVODES {t_cv:.3f} s, Radau {t_ra:.3f} s "
          f"(Radau / CVODES = {t_ra / t_cv:.1f}), max |dp| = {dp:.2e} bar")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    bench_pump_function(2000 if args.quick else 20000)
    bench_rigs(args.quick)
    bench_radau_vs_cvodes()


if __name__ == "__main__":
    main()
