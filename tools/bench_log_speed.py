"""Benchmark: cost of the 1 kHz run log, old writer path against the new one (issue #4).

    python tools/bench_log_speed.py [--samples 5000] [--sim-s 4] [--scenario NAME.toml]
                                    [--repeat 3] [--no-cosim]

Both paths run in the same process on the same input, each ``--repeat`` times, best kept
(timings on the shared 2-core machine vary by ~20 %):

* writer alone: the demo machine topics (``twin.io.synthetic``: 12 scalar topics per
  sample, the terrain at 10 Hz, ``/tf`` at 100 Hz, the recorder's rates), values computed
  beforehand, written through the reference writer (protobuf message objects and
  ``mcap.writer.Writer.add_message``, ``tests/io/reference_writer.py``) and through
  :class:`twin.io.log.RunLogWriter`: microseconds per message and per sample, and the ratio;
* in the co-simulation: the first ``--sim-s`` of the Table 7.10 cycle and of the clay dig
  cycle (the bucket cuts from 1.4 s: soil force, terrain profile) recorded by the recorder and
  writer as they were (``ReferenceRecorder`` of ``tests/io/reference_writer.py``) and by
  :class:`twin.io.sim_log.RunRecorder` (recorder work included: gathering the state,
  kinematics for anchors, tip and ``/tf``); the logging CPU time per sample, timed around
  each ``on_sample`` call (plus ``close``), and the real-time factor with and without the
  log (best wall time).

Numbers are ratios measured in the same run on this machine; nothing here is a test.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "io"))  # the reference (old) writer

from reference_writer import ReferenceRunLogWriter  # noqa: E402

from twin.io import sim_log  # noqa: E402
from twin.io.log import RunLogWriter  # noqa: E402
from twin.io.synthetic import (  # noqa: E402
    TERRAIN_POINTS,
    block_transforms,
    block_values,
    demo_topics,
    terrain_profile,
)
from twin.io.topics import TERRAIN  # noqa: E402

SCENARIOS = ("table-7-10-duty-cycle.toml", "dig-clay-1500rpm.toml")
WRITERS = {"old (protobuf objects + Writer.add_message)": ReferenceRunLogWriter,
           "new (batched records)": RunLogWriter}


def synthetic_calls(samples: int, rate_hz: float = 1000.0) -> tuple[list[tuple[Any, ...]], int]:
    """The writer calls of ``samples`` samples of the demo topics at the recorder's rates,
    and how many samples they hold."""
    topics = demo_topics()
    t = np.arange(samples) / rate_hz
    rows = {name: block_values(name, spec, i, t).tolist()
            for i, (name, spec) in enumerate(topics.items()) if name != TERRAIN}
    poses = block_transforms(t[::10])
    x = np.linspace(0.0, 6.0, TERRAIN_POINTS)
    calls: list[tuple[Any, ...]] = []
    for k, tk in enumerate(t.tolist()):
        calls += [(name, tk, values[k]) for name, values in rows.items()]
        if k % 100 == 0:
            calls.append((TERRAIN, tk, [x, terrain_profile(tk, x)]))
        if k % 10 == 0:
            calls.append((None, tk, poses[k // 10]))
    return calls, samples


def time_writer(writer_class: type, calls: list[tuple[Any, ...]], path: Path) -> float:
    """Wall time (s) of writing ``calls`` into a log at ``path``, close included."""
    start = time.perf_counter()
    with writer_class(path, topics=demo_topics()) as log:
        write, write_tf = log.write, log.write_transforms
        for topic, t, values in calls:
            if topic is None:
                write_tf(t, values)
            else:
                write(topic, t, values)
    return time.perf_counter() - start


def bench_writers(samples: int, repeat: int) -> None:
    calls, n = synthetic_calls(samples)
    print(f"writer alone: {n} samples, {len(calls)} messages ({len(calls) / n:.2f} per sample),"
          f" best of {repeat}")
    best: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="twin-bench-") as tmp:
        for _ in range(repeat):  # interleaved, so that machine load hits both alike
            for label, cls in WRITERS.items():
                wall = time_writer(cls, calls, Path(tmp) / "log.mcap")
                best[label] = min(best.get(label, np.inf), wall)
    for label, wall in best.items():
        print(f"  {label:<46} {wall / len(calls) * 1e6:6.2f} us/message  "
              f"{wall / n * 1e6:7.1f} us/sample")
    old, new = best.values()
    print(f"  speed-up {old / new:.1f}x")


def bench_cosim(scenario: str, sim_s: float, repeat: int) -> None:
    from twin.cosim import TwinModel, simulate
    from twin.resources import bundled_path
    from twin.scenario import load_scenario

    path = bundled_path("scenarios", scenario)
    model = TwinModel.from_scenario(load_scenario(path), str(path))
    paths = {"no log": None, "old recorder + old writer": _old_recorder,
             "new recorder + new writer": _new_recorder}
    best: dict[str, tuple[float, float]] = {}  # label -> (wall of the run, time in on_sample)
    samples = 0
    with tempfile.TemporaryDirectory(prefix="twin-bench-") as tmp:
        for _ in range(repeat):  # interleaved, so that machine load hits all alike
            for label, make in paths.items():
                wall, logging, samples = _logged_run(model, simulate, make, Path(tmp), sim_s)
                old_wall, old_logging = best.get(label, (np.inf, np.inf))
                best[label] = (min(wall, old_wall), min(logging, old_logging))
    plain = best.pop("no log")[0]
    print(f"co-simulation, {scenario}, {sim_s:g} s simulated ({samples} samples at "
          f"{model.settings.log_rate_hz:g} Hz), best of {repeat}")
    print(f"  {'no log':<46} step {plain / samples * 1e6:7.1f} us/sample, "
          f"real-time factor {sim_s / plain:5.2f}x")
    costs = []
    for label, (wall, logging) in best.items():
        costs.append(logging / samples)
        print(f"  {label:<46} log {logging / samples * 1e6:7.1f} us/sample (CPU), "
              f"real-time factor {sim_s / wall:5.2f}x")
    print(f"  logging cost old/new {costs[0] / costs[1]:.1f}x")


def _new_recorder(model: Any, tmp: Path) -> tuple[Any, Any]:
    recorder = sim_log.RunRecorder(tmp / "new.mcap", model)
    return recorder, recorder.close


def _old_recorder(model: Any, tmp: Path) -> tuple[Any, Any]:
    """The recorder and writer as they were (``tests/io/reference_writer.py``)."""
    from reference_writer import ReferenceRecorder

    layout = sim_log.RunRecorder(tmp / "layout.mcap", model)  # topics and rates only
    layout.close()
    writer = ReferenceRunLogWriter(tmp / "old.mcap", topics=layout.topics)
    recorder = ReferenceRecorder(writer, model, layout._every_tf, layout._every_terrain,
                                 sim_log.TERRAIN_POINTS)
    return recorder, writer.close


def _logged_run(model: Any, simulate: Any, make: Any, tmp: Path,
                sim_s: float) -> tuple[float, float, int]:
    """Wall time of a run, CPU time spent recording (calls and close; CPU time is steadier
    than wall time on a shared machine) and samples recorded."""
    spent = [0.0, 0]
    on_sample = None
    if make is not None:
        recorder, close = make(model, tmp)

        def on_sample(state: Any) -> None:
            t0 = time.thread_time()
            recorder(state)
            spent[0] += time.thread_time() - t0
            spent[1] += 1

    start = time.perf_counter()
    simulate(model, on_sample=on_sample, duration=sim_s)
    if make is not None:
        t0 = time.thread_time()
        close()
        spent[0] += time.thread_time() - t0
    wall = time.perf_counter() - start
    return wall, spent[0], spent[1] or round(sim_s * model.settings.log_rate_hz) + 1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=5000, help="writer-alone samples")
    parser.add_argument("--sim-s", type=float, default=4.0, help="co-simulated seconds")
    parser.add_argument("--scenario", action="append",
                        help="bundled scenario (repeatable; default: the Table 7.10 cycle and "
                             "the clay dig cycle)")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--no-cosim", action="store_true", help="writer alone only")
    args = parser.parse_args()
    bench_writers(args.samples, args.repeat)
    if not args.no_cosim:
        for scenario in args.scenario or SCENARIOS:
            bench_cosim(scenario, args.sim_s, args.repeat)
    return 0


if __name__ == "__main__":
    sys.exit(main())
