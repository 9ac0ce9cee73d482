"""Benchmark: cost of the soil contact per 1 ms step, old path against the new one (issue #4).

    python tools/bench_soil.py [--repeat 5] [--sim-s 8] [--cosim-repeat 3] [--no-cosim]

The old path is the soil contact as it was at revision 53fcee2 (``tests/soil/soil_reference``:
the failure angle by 9 trial wedges and Brent's method to 1e-8 rad, frozen dataclasses per
result); the new one is :mod:`twin.soil` (failure angle in closed form, named tuples, the
mobilisation computed once per step, bearing factors cached, a vectorised terrain profile).
Both run in the same process on the same input, interleaved, each ``--repeat`` times, best
kept (timings on the shared 2-core machine vary by ~20 %):

* ``wedge_force``: every wedge the clay and sand dig cycles solve (the tip states recorded in
  ``tests/soil/data``), microseconds per call;
* ``SoilContact.step``: the recorded tip states of each dig cycle replayed through a fresh
  contact, microseconds per call, and the largest force difference (relative to the largest
  force of the cycle);
* the recorder's terrain profile: 200 stations by scalar ``Terrain.height`` against
  ``Terrain.heights_at``;
* in the co-simulation: the first ``--sim-s`` of the clay dig cycle (the bucket is in the
  soil from 1.4 s to 7 s), ``--cosim-repeat`` times, the old contact stepped alongside the
  new one at every step on the same tip states (:class:`PairedContact`: the machine's other
  load hits both alike, which separate runs on the shared machine do not give): the median
  CPU time per step in the soil of each, and of the whole step with the new contact (the
  old one's share taken out); the whole step with the old contact is that plus the saving.

Numbers are measured in the same run on this machine; nothing here is a test.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "soil"))  # the reference (old) soil contact

from record_dig_tip_states import soil_case  # noqa: E402
from soil_reference import contact as old_contact  # noqa: E402
from soil_reference import reece as old_reece  # noqa: E402
from soil_reference import terrain as old_terrain  # noqa: E402

import twin.soil  # noqa: E402
from twin.cosim import TwinModel, simulate  # noqa: E402
from twin.resources import bundled_path  # noqa: E402
from twin.scenario import load_scenario  # noqa: E402
from twin.soil import contact as new_contact  # noqa: E402
from twin.soil import reece as new_reece  # noqa: E402
from twin.soil import terrain as new_terrain  # noqa: E402

DATA = ROOT / "tests" / "soil" / "data"
SCENARIOS = ("dig-clay-1500rpm", "dig-sand-1500rpm")
PATHS = {"old": (old_reece, old_contact, old_terrain),
         "new": (new_reece, new_contact, new_terrain)}


Case = tuple[Any, Any, Any]  # soil, terrain, (bucket, contact parameters) of a scenario


def load_case(name: str) -> tuple[Case, list[list[float]]]:
    """The scenario's soil case and its recorded tip states (x, z, vx, vz, lip) per step."""
    tip = np.load(DATA / (name + ".npz"))["tip"].astype(float).tolist()
    return soil_case(name + ".toml"), tip


def fresh_contact(case: Case, path: str) -> Any:
    _, contact, terrain = PATHS[path]
    soil, t, (bucket, params) = case
    return contact.SoilContact(soil, terrain.Terrain(t.x0, t.dx, t.heights), bucket, params)


def replay(case: Case, tip: list[list[float]], path: str) -> tuple[float, list[Any]]:
    """CPU time (s) of stepping a fresh contact through ``tip``, and the forces returned."""
    contact = fresh_contact(case, path)
    step = contact.step
    t0 = time.thread_time()
    forces = [step(x, z, vx, vz, lip) for x, z, vx, vz, lip in tip]
    return time.thread_time() - t0, forces


def wedge_calls(case: Case, tip: list[list[float]]) -> list[tuple[float, ...]]:
    """(width, depth, rake, surcharge, slope) of every wedge the replayed cycle solves."""
    width = case[2][0].width
    _, forces = replay(case, tip, "new")
    return [(width, f.geometry.depth, f.geometry.rake, f.surcharge, f.geometry.slope)
            for f in forces if f.wedge is not None]


def time_wedges(case: Case, calls: list[tuple[float, ...]], path: str) -> float:
    """CPU time (s) of solving every wedge of ``calls``."""
    wedge_force, soil = PATHS[path][0].wedge_force, case[0]
    t0 = time.thread_time()
    for w, d, rake, q, slope in calls:
        wedge_force(soil, w, d, rake, q, slope)
    return time.thread_time() - t0


def bench_soil_alone(name: str, repeat: int) -> None:
    case, tip = load_case(name)
    calls = wedge_calls(case, tip)
    best_w = {p: np.inf for p in PATHS}
    best_s = {p: np.inf for p in PATHS}
    forces: dict[str, list[Any]] = {}
    for _ in range(repeat):  # interleaved, so that machine load hits both alike
        for p in PATHS:
            best_w[p] = min(best_w[p], time_wedges(case, calls, p))
            cpu, forces[p] = replay(case, tip, p)
            best_s[p] = min(best_s[p], cpu)
    scale = max(abs(f.fx) + abs(f.fz) for f in forces["old"])
    diff = max(max(abs(a.fx - b.fx), abs(a.fz - b.fz))
               for a, b in zip(forces["old"], forces["new"], strict=True))
    print(f"{name}: {len(calls)} wedges in {len(tip)} steps, best of {repeat}")
    for label, best, n in (("wedge_force", best_w, len(calls)),
                           ("SoilContact.step", best_s, len(tip))):
        old, new = best["old"] / n * 1e6, best["new"] / n * 1e6
        print(f"  {label:<18} old {old:6.2f} us/call  new {new:6.2f} us/call  "
              f"ratio {old / new:.2f}x")
    print(f"  largest tip-force difference new - old: {diff / scale:.1e} of the largest force")


def bench_terrain(repeat: int) -> None:
    """The recorder's 10 Hz terrain profile on the clay dig's cut trench."""
    case, tip = load_case(SCENARIOS[0])
    terrain = fresh_contact(case, "new").terrain
    for row in tip:  # cut the trench
        terrain.cut(row[0], row[1])
    xs = np.linspace(terrain.x0, terrain.x[-1], 200)
    n = 200
    best = {"scalar": np.inf, "vector": np.inf}
    for _ in range(repeat):
        t0 = time.thread_time()
        for _ in range(n):
            scalar = np.array([terrain.height(float(x)) for x in xs])
        best["scalar"] = min(best["scalar"], time.thread_time() - t0)
        t0 = time.thread_time()
        for _ in range(n):
            vector = terrain.heights_at(xs)
        best["vector"] = min(best["vector"], time.thread_time() - t0)
    same = np.array_equal(scalar, vector)
    old, new = best["scalar"] / n * 1e6, best["vector"] / n * 1e6
    print(f"terrain profile, 200 stations: scalar height {old:6.1f} us  heights_at {new:5.1f} us"
          f"  ratio {old / new:.1f}x  (same values bit for bit: {same})")


class PairedContact:
    """The new contact driving the run, the old one stepped alongside on the same tip states.

    Each step times both (CPU), in alternating order so that neither always runs on the
    caches the other warmed; the co-simulation sees only the new one (its force, its fill).
    """

    def __init__(self, soil: Any, terrain: Any, bucket: Any, params: Any) -> None:
        self.new = new_contact.SoilContact(soil, terrain, bucket, params)
        old_terrain_copy = old_terrain.Terrain(terrain.x0, terrain.dx, terrain.heights)
        self.old = old_contact.SoilContact(soil, old_terrain_copy, bucket, params)
        self.fill, self.terrain = self.new.fill, self.new.terrain
        self.times = (0.0, 0.0)  # (old, new) CPU s of the last step
        self._k = 0

    def step(self, *args: float) -> Any:
        clock = time.thread_time
        self._k += 1
        if self._k % 2:
            t0 = clock()
            self.old.step(*args)
            t1 = clock()
            out = self.new.step(*args)
            t2 = clock()
            self.times = (t1 - t0, t2 - t1)
        else:
            t0 = clock()
            out = self.new.step(*args)
            t1 = clock()
            self.old.step(*args)
            t2 = clock()
            self.times = (t2 - t1, t1 - t0)
        return out


def cosim_run(model: TwinModel, sim_s: float) -> dict[str, np.ndarray]:
    """Per step of a run with :class:`PairedContact`: CPU (us) of the whole step without the
    old contact's share, of the old and of the new contact, and whether the tip was in the soil.
    """
    saved = twin.soil.SoilContact
    twin.soil.SoilContact = PairedContact  # cosim.initial_state imports it from twin.soil
    rows: list[tuple[float, float, float, bool]] = []
    last = [time.thread_time()]

    def on_sample(s: Any) -> None:  # the recorder hook runs once per 1 ms step here
        now = time.thread_time()
        t_old, t_new = s.contact.times
        inside = s.tip_force is not None and s.tip_force.wedge is not None
        rows.append((now - last[0] - t_old, t_old, t_new, inside))
        last[0] = time.thread_time()

    try:
        simulate(model, on_sample=on_sample, duration=sim_s)
    finally:
        twin.soil.SoilContact = saved
    a = np.array(rows)
    return {"whole": a[:, 0] * 1e6, "old": a[:, 1] * 1e6, "new": a[:, 2] * 1e6,
            "in": a[:, 3] > 0.5}


def bench_cosim(sim_s: float, repeat: int) -> None:
    name = SCENARIOS[0]
    path = bundled_path("scenarios", name + ".toml")
    model = TwinModel.from_scenario(load_scenario(path), str(path))
    best: dict[str, float] = {}
    for _ in range(repeat):
        r = cosim_run(model, sim_s)
        inside = r["in"]
        medians = {"old": np.median(r["old"][inside]), "new": np.median(r["new"][inside]),
                   "whole in": np.median(r["whole"][inside]),
                   "whole out": np.median(r["whole"][~inside]),
                   "saved": np.median(r["old"][inside] - r["new"][inside]),
                   "mean saved": np.mean(r["old"][inside] - r["new"][inside])}
        best = medians if not best else {k: min(v, best[k]) for k, v in medians.items()}
    n_in = int(r["in"].sum())
    print(f"co-simulation, {name}.toml, {sim_s:g} s simulated ({n_in} steps in the soil, "
          f"{len(r['in']) - n_in} out), the old contact stepped alongside the new one on the "
          f"same tip states; median CPU per step, best of {repeat}")
    print(f"  SoilContact.step, in the soil    old {best['old']:6.1f} us  new {best['new']:6.1f} us"
          f"  ratio {best['old'] / best['new']:.2f}x")
    saved, whole = best["saved"], best["whole in"]
    print(f"  whole step, in the soil          old {whole + saved:6.1f} us  new {whole:6.1f} us  "
          f"saved {saved:5.1f} us (mean {best['mean saved']:.1f} us)  ratio "
          f"{(whole + saved) / whole:.2f}x")
    print(f"  whole step, out of the soil      new {best['whole out']:6.1f} us")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--sim-s", type=float, default=8.0, help="co-simulated seconds")
    parser.add_argument("--cosim-repeat", type=int, default=3)
    parser.add_argument("--no-cosim", action="store_true", help="soil alone only")
    args = parser.parse_args()
    for name in SCENARIOS:
        bench_soil_alone(name, args.repeat)
    bench_terrain(args.repeat)
    if not args.no_cosim:
        bench_cosim(args.sim_s, args.cosim_repeat)
    return 0


if __name__ == "__main__":
    sys.exit(main())
