"""Benchmark: real-time factor of the coupled twin, and where the time goes.

    python tools/bench_cosim.py [--duration-s S] [--profile]

For the Table 7.10 cycle, the clay dig cycle (1500 r/min) and the clay dig-swing-dump cycle
(the swing drive's fourth section in the circuit) it runs, in the same process:
the co-simulation alone, and with the 1 kHz MCAP log; it reports the real-time factor
(simulated time / wall time) of each and the cost ratio of logging (from CPU time: a wall-time
ratio said 0.71, the log saving time, on a noisy run). ``--profile`` adds a
cProfile breakdown of one logged run grouped by subsystem (hydraulic step, mechanics, soil,
logging, operator, bookkeeping). Timings on a shared 2-core machine vary by ~20 %; the CPU
time per simulated second (time.process_time) is steadier than the wall time.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import tempfile
import time
from pathlib import Path

from twin.cosim import TwinModel, simulate
from twin.io.sim_log import RunRecorder
from twin.resources import bundled_path
from twin.scenario import load_scenario

SCENARIOS = ("table-7-10-duty-cycle.toml", "dig-clay-1500rpm.toml",
             "dig-swing-dump-clay-1500rpm.toml")
GROUPS = (
    ("hydraulics (ROS2 step + outputs)", ("circuit.py", "FastCall")),
    ("mechanics (constrained dynamics, projection)", ("mechanics/",)),
    ("soil (wedge, trench, fill)", ("soil/",)),
    ("logging (protobuf + MCAP)", ("io/log.py", "io/sim_log.py", "mcap", "protobuf")),
    ("operator / anti-stall", ("motion/", "prime_mover.py")),
)


def run(name: str, duration: float | None, log: bool,
        prof: cProfile.Profile | None = None) -> tuple[float, float, float]:
    """Simulated time, wall time and CPU time (s) of one run (model building excluded, and
    left out of ``prof`` too: the tip plan's inverse kinematics would dominate a short run)."""
    path = bundled_path("scenarios", name)
    model = TwinModel.from_scenario(load_scenario(path), str(path))
    rec = None
    with tempfile.TemporaryDirectory() as tmp:
        if log:
            rec = RunRecorder(Path(tmp) / "run.mcap", model)
        if prof is not None:
            prof.enable()
        t0, c0 = time.perf_counter(), time.process_time()
        state, _ = simulate(model, on_sample=rec, duration=duration)
        if rec is not None:
            rec.close()
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        if prof is not None:
            prof.disable()
    return state.t, wall, cpu


def profile(name: str, duration: float | None) -> None:
    prof = cProfile.Profile()
    run(name, duration, log=True, prof=prof)
    stats = pstats.Stats(prof)
    total = sum(v[2] for v in stats.stats.values())  # own time of every function
    shares = {g: 0.0 for g, _ in GROUPS}
    for (file, _, func), v in stats.stats.items():
        for g, keys in GROUPS:
            if any(k in file or k in func for k in keys):
                shares[g] += v[2]
                break
    print(f"  profile of {name} (own time, cProfile overhead included):")
    for g, s in shares.items():
        print(f"    {g:<46} {100 * s / total:5.1f} %")
    print(f"    {'everything else (cosim loop, numpy glue)':<46} "
          f"{100 * (total - sum(shares.values())) / total:5.1f} %")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration-s", type=float, default=None)
    ap.add_argument("--profile", action="store_true")
    args = ap.parse_args()
    for name in SCENARIOS:
        t_sim, wall_plain, cpu_plain = run(name, args.duration_s, log=False)
        _, wall_log, cpu_log = run(name, args.duration_s, log=True)
        for line in report(name, t_sim, (wall_plain, cpu_plain), (wall_log, cpu_log)):
            print(line)
        if args.profile:
            profile(name, args.duration_s)


def report(name: str, t_sim: float, plain: tuple[float, float],
           logged: tuple[float, float]) -> list[str]:
    """The lines of one scenario; ``plain`` and ``logged``: (wall, CPU) seconds of the runs
    without and with the log."""
    (wall_plain, cpu_plain), (wall_log, cpu_log) = plain, logged
    return [
        f"{name}: {t_sim:.1f} s simulated",
        f"  real-time factor, no log      {t_sim / wall_plain:6.2f}x  ({wall_plain:.2f} s)",
        f"  real-time factor, 1 kHz log   {t_sim / wall_log:6.2f}x  ({wall_log:.2f} s)",
        # CPU time is steadier than wall time on a shared machine
        f"  CPU s per simulated s, no log {cpu_plain / t_sim:7.3f}",
        f"  CPU s per simulated s, log    {cpu_log / t_sim:7.3f}",
        # from CPU time: the wall-time ratio went below 1 when the machine was busier
        # during the run without the log
        f"  logging cost ratio (CPU time) {cpu_log / cpu_plain:6.2f}",
        f"  goal 50x: reached {100 * (t_sim / wall_log) / 50:.0f} % of it (with log)",
    ]


if __name__ == "__main__":
    main()
