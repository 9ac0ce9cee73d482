"""Wall time of one sweep on each backend, in the same run, as ratios to the serial sweep.

    python tools/bench_sweep.py [--cases 12] [--duration-s 0.5] [--repeats 1]

The cases are Table 7.10 at ``--cases`` engine speeds (the circuit is the same for all, so
each process builds it once: the ``serial, no memo`` line builds it for every case, which
is what the memo saves). Backends: serial (this process), a process pool of 2, a Dask
LocalCluster of 2 worker processes on 127.0.0.1 (skipped without dask). The pool and the
cluster include their start-up (spawning interpreters, importing twin) in their time.
"""

from __future__ import annotations

import argparse
import time

import twin.sweep as sweep
from twin.resources import bundled_path
from twin.scenario import scenario_document

TABLE = bundled_path("scenarios", "table-7-10-duty-cycle.toml")


def _cases(n: int, duration_s: float) -> list[sweep.Case]:
    speeds = ",".join(str(1000 + 50 * i) for i in range(n))
    return sweep.prepare_cases(TABLE, scenario_document(TABLE),
                               [sweep.parse_axis(f"engine.speed_rpm={speeds}")],
                               paired=False, duration=lambda sc: duration_s)


def _timed(run) -> tuple[float, list[dict]]:
    rows: dict[int, dict] = {}
    sweep._worker_parts().clear()  # each backend builds its circuit once, as a worker does
    t0 = time.perf_counter()
    run(lambda i, row: rows.__setitem__(i, row))
    return time.perf_counter() - t0, [rows[i] for i in sorted(rows)]


def _serial_without_memo(cases, file, on_result):
    kept = sweep._MAX_WORKER_PARTS
    sweep._MAX_WORKER_PARTS = -1  # the memo is emptied before every build
    try:
        sweep.run_serial(cases, file, on_result)
    finally:
        sweep._MAX_WORKER_PARTS = kept


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=12)
    ap.add_argument("--duration-s", type=float, default=0.5)
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    cases, file = _cases(args.cases, args.duration_s), str(TABLE)
    sweep.run_serial(cases[:1], file, lambda i, r: None)  # imports, C code in the cache
    backends = {
        "serial": lambda cb: sweep.run_serial(cases, file, cb),
        "serial, no memo": lambda cb: _serial_without_memo(cases, file, cb),
        "2 processes": lambda cb: sweep.run_process_pool(cases, file, cb, workers=2),
    }
    try:
        import distributed  # noqa: F401, PLC0415
        backends["dask LocalCluster (2)"] = lambda cb: sweep.run_dask(
            cases, file, cb, address="local", workers=2)
    except ImportError:
        print("dask not installed: its line is skipped")
    print(f"{args.cases} cases of {args.duration_s:g} s (Table 7.10), best of {args.repeats}")
    best: dict[str, float] = {}
    reference = None
    for name, run in backends.items():
        for _ in range(args.repeats):
            wall, rows = _timed(run)
            best[name] = min(best.get(name, wall), wall)
        figures = [{k: repr(v) for k, v in r.items() if k not in ("wall_time_s", "realtime_factor")}
                   for r in rows]
        reference = reference or figures
        same = "same figures" if figures == reference else "FIGURES DIFFER"
        print(f"  {name:<24} {best[name]:6.2f} s   {best[name] / best['serial']:5.2f}x serial"
              f"   ({same})")


if __name__ == "__main__":
    main()
