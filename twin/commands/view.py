"""``twin view RUN.mcap``: the run as a Rerun recording, saved or shown in the viewer.

Without ``--rrd`` or ``--spawn`` it opens the viewer when there is a display, and otherwise
(no display, or ``CI`` set) writes ``RUN.rrd`` beside the log. An existing ``.rrd`` is never
overwritten without ``--force``.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

from twin.errors import TwinInputError
from twin.outputs import check_output, file_name, input_path


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("log", type=input_path, metavar="RUN.mcap", help="run log (MCAP)")
    parser.add_argument("--rrd", type=file_name, metavar="OUT.rrd",
                        help="write the recording to this file, without a viewer")
    parser.add_argument("--spawn", action="store_true", help="open the Rerun viewer")
    parser.add_argument("--field", type=input_path, metavar="FIELD",
                        help="measured log (twin MCAP or CSV) drawn beside the run")
    parser.add_argument("--force", action="store_true", help="overwrite an existing .rrd")
    parser.add_argument("--recover", action="store_true",
                        help="read a truncated log (killed run) up to its last complete chunk")
    parser.add_argument("--rate-3d", type=float, default=50.0, metavar="HZ",
                        help="frames per simulated second of the 3D scene (default 50)")


def has_display() -> bool:
    if os.environ.get("CI"):
        return False
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def output_path(args: argparse.Namespace, spawn: bool) -> Path:
    """Where the .rrd goes: --rrd, a temporary file for the viewer, or beside the log."""
    if args.rrd is not None:
        return args.rrd
    if spawn:
        handle, name = tempfile.mkstemp(prefix=f"twin-{args.log.stem}-", suffix=".rrd")
        os.close(handle)
        os.unlink(name)
        return Path(name)
    return args.log.with_suffix(".rrd")


def execute(args: argparse.Namespace) -> int:
    from twin.io.reader import RunLog
    from twin.viz.convert import open_viewer, write_rrd
    from twin.viz.field import load_field

    if not (math.isfinite(args.rate_3d) and args.rate_3d > 0):  # nan and inf break the slots
        raise TwinInputError(f"{args.rate_3d:g} is not a positive rate", field="--rate-3d",
                             expected="frames per second > 0")
    spawn = args.spawn or (args.rrd is None and has_display())
    out = output_path(args, spawn)
    check_output(out, field="--rrd" if args.rrd is not None else None, force=args.force,
                 suffix=".rrd", inputs={"input log": args.log, "--field log": args.field})
    log = RunLog.open(args.log, recover=args.recover)  # after the cheap checks: it may scan
    field = load_field(args.field) if args.field is not None else None
    start = time.perf_counter()
    try:
        contents = write_rrd(log, out, field=field, rate_3d_hz=args.rate_3d,
                             replace=args.force)
    except BaseException:
        if spawn and args.rrd is None:  # our temporary file: no half-written leftovers
            out.unlink(missing_ok=True)
        raise
    elapsed = time.perf_counter() - start
    recovered = " (recovered)" if log.recovered else ""
    print(f"twin view: wrote {out}: {len(contents.entities_3d)} 3D entities, "
          f"{len(contents.series_samples)} plotted channels, {log.duration_s:.3f} s of "
          f"simulation{recovered}, in {elapsed:.2f} s")
    if field is not None:
        print(f"twin view: {contents.field_beside} measured channels beside the simulated "
              f"ones, {contents.field_alone} in the field tab")
    for note in contents.notes:
        print(f"twin view: note: {note}", file=sys.stderr)
    if spawn:
        open_viewer(out, delete_after=args.rrd is None)
    return 0
