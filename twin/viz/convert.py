"""Run log -> Rerun ``.rrd`` file (what ``twin view`` does)."""

from __future__ import annotations

import hashlib
import shutil
import subprocess
import sys
from pathlib import Path

import rerun as rr

from twin.errors import TwinInputError
from twin.io.reader import RunLog
from twin.outputs import written_atomically
from twin.viz.blueprint import build_blueprint, plan_series, side_eye
from twin.viz.field import FieldLog, log_field, match_field
from twin.viz.recording import (
    RecordingContents,
    cylinder_pressure_max,
    has_3d,
    log_cylinder_geometry,
    log_cylinders,
    log_machine,
    log_series,
    log_soil,
    log_terrain,
    log_tip_plan,
    log_world_frame,
    scene_bounds,
)

APPLICATION_ID = "twin"
DEFAULT_RATE_3D_HZ = 50.0
#: width / height of the 3D view in the default layout: 800 x 905 px in a 1600 x 1000
#: viewer (half the width; the height less the menu, title and collapsed time panel)
VIEW_ASPECT_3D = 0.88


def recording_id(log: RunLog) -> str:
    """Stable id of a log's recording (same log, same id: the viewer merges reloads)."""
    digest = hashlib.sha1(f"{log.path.resolve()}:{log.path.stat().st_mtime_ns}".encode())
    return digest.hexdigest()[:16]


def write_rrd(log: RunLog, out: Path, *, field: FieldLog | None = None,
              rate_3d_hz: float = DEFAULT_RATE_3D_HZ, replace: bool = True
              ) -> RecordingContents:
    """Write the recording of ``log`` (and of measured ``field`` channels) to ``out``.

    The file appears only when complete (written next to it, then renamed); an existing
    ``out`` is replaced unless ``replace`` is False (``twin view`` without --force: see
    :func:`twin.outputs.written_atomically`)."""
    series = log.load(transforms=True)
    plan = plan_series(log.topics)
    overlays = match_field(plan, field) if field is not None else []
    three_d = has_3d(log)
    tracks = log.transforms() if three_d and log.has_transforms else {}
    eye = side_eye(*scene_bounds(series, tracks), VIEW_ASPECT_3D) if three_d else None
    blueprint = build_blueprint(plan, has_3d=three_d, eye=eye,
                                machine_name=machine_title(cylinder_pressure_max(series)))
    contents = RecordingContents()
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id(log))
    with written_atomically(out, replace=replace) as part:
        try:
            rec.save(part, default_blueprint=blueprint)
            rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
            log_series(rec, plan, series, contents)
            log_field(rec, overlays)
            contents.field_beside = sum(o.beside for o in overlays)
            contents.field_alone = len(overlays) - contents.field_beside
            p_max = f_max = 0.0
            if three_d:
                log_world_frame(rec)
                log_machine(rec, log, rate_3d_hz, contents)
                p_max = log_cylinders(rec, series, rate_3d_hz, contents,
                                      log_cylinder_geometry(log, contents))
                f_max = log_soil(rec, series, rate_3d_hz, contents)
                log_tip_plan(rec, series, rate_3d_hz, contents)
                log_terrain(rec, series, contents)
            rec.log("run", rr.TextDocument(_run_text(log, p_max, f_max, contents),
                                           media_type=rr.MediaType.MARKDOWN), static=True)
            rec.flush()
        finally:
            rec.disconnect()  # closes the file before it is renamed, or removed on failure
    return contents


def machine_title(p_max_pa: float) -> str:
    """Name of the 3D view, with the colour scale of the cylinders when there is one."""
    return f"machine (cylinder pressure: blue 0 to red {p_max_pa / 1e5:.0f} bar)" \
        if p_max_pa > 0 else "machine"


def _run_text(log: RunLog, p_max: float, f_max: float, contents: RecordingContents) -> str:
    lines = [f"# {log.path.name}", ""]
    status = "recovered up to the last complete chunk" if log.recovered else \
        (log.run_end or {}).get("status", "no run_end record")
    since = f" ({log.t_start_s:.3f}-{log.t_end_s:.3f} s)" if log.t_start_s > 0 else ""
    lines.append(f"- status: {status}; {log.duration_s:.3f} s of simulation{since}")
    lines += [f"- {k}: {v}" for k, v in log.metadata.items()]
    if log.attachments:
        lines.append("- attachments: " + ", ".join(sorted(log.attachments)))
    if p_max:
        lines.append(f"- cylinder colour: blue 0 bar to red {p_max / 1e5:.0f} bar")
    if f_max:
        lines.append(f"- tip force arrow: 1 m = {f_max / 1e3:g} kN")
    if contents.field_beside or contents.field_alone:
        lines.append(f"- field log: {contents.field_beside} channels beside the simulated "
                     f"ones, {contents.field_alone} in the field tab")
    lines += [f"- note: {n}" for n in contents.notes]
    return "\n".join(lines) + "\n"


def viewer_command() -> list[str]:
    """The Rerun viewer of this environment (the ``rerun`` script next to python)."""
    beside = Path(sys.executable).parent / "rerun"
    if beside.is_file():
        return [str(beside)]
    found = shutil.which("rerun")
    if found:
        return [found]
    return [sys.executable, "-m", "rerun"]


#: run by a detached Python: the viewer, then the removal of its temporary recording
_VIEW_THEN_DELETE = ("import os, subprocess, sys\n"
                     "try:\n    subprocess.call(sys.argv[2:])\n"
                     "finally:\n    os.unlink(sys.argv[1])\n")


def open_viewer(rrd: Path, *, delete_after: bool = False) -> subprocess.Popen:
    """Open the Rerun viewer on a file, detached. The viewer also starts its own local
    server, bound here to 127.0.0.1 (its default is all interfaces) on a free port.

    ``delete_after``: the file is a temporary recording, removed when the viewer closes (it
    reads the file as it goes, so it cannot be removed earlier)."""
    command = [*viewer_command(), "--bind", "127.0.0.1", "--new", str(rrd)]
    if delete_after:
        command = [sys.executable, "-c", _VIEW_THEN_DELETE, str(rrd), *command]
    try:
        return subprocess.Popen(command, start_new_session=True,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except OSError as exc:
        raise TwinInputError(f"cannot start the Rerun viewer ({exc})", file=rrd) from None
