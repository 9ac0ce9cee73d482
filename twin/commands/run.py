"""``twin run [SCENARIO] [-o RUN.mcap] [--json]``: run a scenario, log it, print a summary.

Without a scenario it runs the bundled default dig cycle. The log is written to
``RUN.mcap.part`` and renamed when the run ends, so an existing log is replaced only by a
finished (or stopped) one; a diverged run keeps what it logged, marked ``failed``.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
from pathlib import Path

from twin.commands import jsonout
from twin.errors import SimulationDiverged, TwinInputError
from twin.resources import bundled_path

DEFAULT_SCENARIO = "dig-clay-1500rpm.toml"

#: summary lines: (key, label, format)
_LINES = (
    ("cycle_time_s", "cycle time", "{:.2f} s"),
    ("bucket_fill_m3", "bucket fill", "{:.3f} m3"),
    ("bucket_fill_kg", "bucket fill mass", "{:.0f} kg"),
    ("e_engine_kj", "energy from the engine", "{:.1f} kJ"),
    ("e_losses_kj", "hydraulic losses", "{:.1f} kJ"),
    ("e_mechanical_kj", "mechanical energy change", "{:.1f} kJ"),
    ("e_soil_kj", "work on soil and payload", "{:.1f} kJ"),
    ("energy_balance_rel_error", "energy balance error", "{:.2%}"),
    ("p_peak_bar", "peak pressure", "{:.0f} bar"),
    ("fc_dp_mean_bar", "mean flow-compensator dp while moving", "{:.1f} bar"),
    ("loop_residual_max_m", "bucket loop residual (max)", "{:.1e} m"),
    ("realtime_factor", "real-time factor", "{:.1f}x"),
)


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", help=f"scenario TOML (default: bundled "
                                               f"scenarios/{DEFAULT_SCENARIO})")
    p.add_argument("-o", "--output", default="run.mcap", help="run log (MCAP), default run.mcap")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--no-log", action="store_true", help="do not write a log")
    p.add_argument("--duration-s", type=float, default=None,
                   help="stop after this simulated time (default: the scenario's)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _scenario_path(arg: str | None) -> Path:
    if arg is None:
        return bundled_path("scenarios", DEFAULT_SCENARIO)
    return Path(arg)


def execute(args: argparse.Namespace) -> int:
    from twin.cosim import TwinModel, simulate  # noqa: PLC0415 (CLI start-up stays fast)
    from twin.scenario import load_scenario  # noqa: PLC0415

    path = _scenario_path(args.scenario)
    sc = load_scenario(path)
    if args.duration_s is not None and not (args.duration_s > 0 and math.isfinite(args.duration_s)):
        raise TwinInputError("not a positive duration", field="--duration-s", expected="> 0 s")
    out = Path(args.output)
    if not args.no_log and out.suffix != ".mcap":
        raise TwinInputError("the log must be an .mcap file", field="-o",
                             expected="a path ending in .mcap")
    if not args.no_log and not out.parent.exists():
        raise TwinInputError("folder does not exist", file=out.parent, field="-o")
    model = TwinModel.from_scenario(sc, str(path))
    duration = args.duration_s or model.settings.duration

    recorder = None
    part = out.with_name(out.name + ".part")
    if not args.no_log:
        from twin.io.sim_log import RunRecorder  # noqa: PLC0415
        recorder = RunRecorder(part, model)
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    status = "complete"
    try:
        with _Progress(duration, quiet=args.quiet or args.json) as advance:
            try:
                _, summary = simulate(model, on_sample=recorder, progress=advance,
                                      duration=duration)
                status = summary.status
            except SimulationDiverged as exc:
                status = f"failed: {exc}"
                raise
    finally:
        signal.signal(signal.SIGTERM, previous)
        if recorder is not None:
            recorder.close("complete" if status == "complete" else status)
            os.replace(part, out)
    figures = summary.to_json()
    if not args.no_log:
        figures["log"] = str(out)
    if args.json:
        print(jsonout.dumps(figures))
    else:
        _print_summary(sc.meta.name or path.name, figures, None if args.no_log else out)
    return 0 if status == "complete" else 130


def _raise_interrupt(signum, frame):  # pragma: no cover - signal handler
    raise KeyboardInterrupt


class _Progress:
    """A rich progress bar on stderr over simulated time (nothing when quiet or not a tty)."""

    def __init__(self, duration: float, quiet: bool) -> None:
        self.duration, self.quiet = duration, quiet or not sys.stderr.isatty()
        self._bar = None

    def __enter__(self):
        if self.quiet:
            return lambda t: None
        from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn  # noqa: PLC0415
        self._bar = Progress(TextColumn("simulating"), BarColumn(),
                             TextColumn("{task.completed:.1f}/{task.total:.1f} s"),
                             TimeRemainingColumn(), transient=True)
        self._bar.__enter__()
        task = self._bar.add_task("run", total=self.duration)
        return lambda t: self._bar.update(task, completed=t)

    def __exit__(self, *exc):
        if self._bar is not None:
            self._bar.__exit__(*exc)
        return False


def _print_summary(name: str, figures: dict, log: Path | None) -> None:
    print(f"{name}: {figures['status']} at t = {figures['t_end_s']:.2f} s")
    for key, label, fmt in _LINES:
        if key in figures and isinstance(figures[key], float) and math.isfinite(figures[key]):
            print(f"  {label:<40} {fmt.format(figures[key])}")
    losses = {k[7:-3]: v for k, v in figures.items() if k.startswith("e_loss_")}
    if losses:
        print("  losses by component:")
        for k, v in sorted(losses.items(), key=lambda kv: -kv[1]):
            print(f"    {k:<38} {v:.2f} kJ")
    if log is not None:
        print(f"  log: {log}")
