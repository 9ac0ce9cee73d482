"""Record the bucket-tip states of a whole dig cycle and the soil outputs the contact gave.

    /work/venv/bin/python tests/soil/record_dig_tip_states.py [SCENARIO.toml ...]

Writes ``tests/soil/data/<scenario stem>.npz`` for each scenario (default: the clay and sand
dig cycles at 1500 r/min), the reference of ``test_soil_equivalence.py``:

* ``tip``: (n, 5) float32, the arguments (x m, z m, vx m/s, vz m/s, lip angle rad) of every
  :meth:`twin.soil.SoilContact.step` call of the run from the step before the bucket first
  touches the soil to a step after it leaves it for the last time. Before that window the
  terrain is uncut and the bucket empty (checked), so a fresh contact replaying the window
  starts in the state the run had. The states are stored as float32: they only need to be
  realistic, the reference outputs below are computed from the stored values;
* ``out``: (ceil(n / OUT_EVERY), 8) float64, every OUT_EVERY-th row of what the reference
  contact (``soil_reference``: the code of revision 53fcee2, before the closed-form failure
  angle) returns for the stored states replayed in order: fx, fz (N), wedge force P, H, V
  (N) and beta (rad; NaN out of the soil), depth (m), fill volume (bank m^3). The test
  checks that the reference still reproduces them bit for bit;
* ``soil``: the soil type name, ``git``: the revision the tip states were recorded at.

The files were written at revision 3fd8406, where ``twin/soil`` was still the code of
53fcee2, the same as ``soil_reference`` (checked then: both gave the same outputs bit for bit).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
from soil_reference.contact import SoilContact as ReferenceContact
from soil_reference.terrain import Terrain as ReferenceTerrain

from twin.cosim import TwinModel, make_soil, simulate
from twin.resources import bundled_path
from twin.scenario import load_scenario
from twin.soil import SoilContact

HERE = Path(__file__).resolve().parent
DEFAULT = ("dig-clay-1500rpm.toml", "dig-sand-1500rpm.toml")
OUT_EVERY = 10
OUT_COLUMNS = ("fx_n", "fz_n", "p_n", "h_n", "v_n", "beta_rad", "depth_m", "fill_m3")


def record_run(name: str) -> tuple[TwinModel, np.ndarray]:
    """All SoilContact.step arguments of the scenario's run, in order, shape (n, 5)."""
    path = bundled_path("scenarios", name)
    model = TwinModel.from_scenario(load_scenario(path), str(path))
    calls: list[tuple[float, ...]] = []
    original = SoilContact.step

    def spy(self, x, z, vx, vz, lip):
        calls.append((x, z, vx, vz, lip))
        return original(self, x, z, vx, vz, lip)

    SoilContact.step = spy
    try:
        simulate(model)
    finally:
        SoilContact.step = original
    return model, np.array(calls, dtype=float)


def soil_case(name: str) -> tuple[Any, Any, Any]:
    """(soil, terrain, (bucket, contact parameters)) of a bundled scenario, as a run has them."""
    path = bundled_path("scenarios", name)
    return make_soil(load_scenario(path), str(path))


def replay(case: tuple[Any, Any, Any], tip: np.ndarray, contact_cls=ReferenceContact,
           terrain_cls=ReferenceTerrain) -> np.ndarray:
    """Outputs (OUT_COLUMNS) of a fresh contact (default: the reference) stepped through ``tip``.

    ``case`` is (soil, terrain, (bucket, contact parameters)); the contact gets a fresh copy
    of the terrain.
    """
    soil, terrain0, (bucket, params) = case
    terrain = terrain_cls(terrain0.x0, terrain0.dx, terrain0.heights)
    contact = contact_cls(soil, terrain, bucket, params)
    rows = []
    for x, z, vx, vz, lip in tip.tolist():
        tf = contact.step(x, z, vx, vz, lip)
        w = tf.wedge
        wedge = (w.force, w.horizontal, w.vertical, w.beta) if w is not None else (0.0,) * 3 + (
            float("nan"),)
        rows.append((tf.fx, tf.fz, *wedge, tf.geometry.depth, contact.fill.volume))
    return np.array(rows)


def window(case: tuple[Any, Any, Any], calls: np.ndarray) -> slice:
    """From the step before the first contact to 50 steps after the last one."""
    depth = replay(case, calls)[:, OUT_COLUMNS.index("depth_m")]
    inside = np.flatnonzero(depth > 0.0)
    return slice(max(int(inside[0]) - 1, 0), min(int(inside[-1]) + 50, len(calls)))


def main(names: list[str]) -> None:
    rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                         text=True, cwd=Path(__file__).resolve().parent).stdout.strip()
    for name in names:
        model, calls = record_run(name)
        case = soil_case(name)
        win = window(case, calls)
        # nothing was cut and nothing taken before the window: a fresh contact starts right
        before = replay(case, calls[:win.start])
        assert not np.any(before[:, OUT_COLUMNS.index("depth_m")] > 0.0)
        tip = calls[win].astype(np.float32)
        out = replay(case, tip.astype(float))
        dest = HERE / "data" / (Path(name).stem + ".npz")
        dest.parent.mkdir(exist_ok=True)
        np.savez_compressed(dest, tip=tip, out=out[::OUT_EVERY], soil=model.soil.name, git=rev,
                            columns=np.array(OUT_COLUMNS))
        n_in = int(np.sum(out[:, OUT_COLUMNS.index("depth_m")] > 0.0))
        print(f"{name}: {len(tip)} steps ({n_in} in the soil) -> {dest} "
              f"({dest.stat().st_size / 1024:.0f} KiB)")


if __name__ == "__main__":
    main(sys.argv[1:] or list(DEFAULT))
