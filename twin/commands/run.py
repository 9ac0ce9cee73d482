"""``twin run [SCENARIO] [-o RUN.mcap] [--json]``: run a scenario, log it, print a summary.

Without a scenario it runs the bundled default dig cycle. The log is written to
``RUN.mcap.<pid>.part`` and renamed when the run ends: to ``RUN.mcap`` only if the run completed,
so an existing log is never replaced by a run that did not. A run that diverged or crashed
keeps what it logged in ``RUN.failed.mcap`` (status ``failed: ...``), a stopped one (Ctrl-C,
SIGTERM) in ``RUN.interrupted.mcap`` (status ``interrupted``, exit 130). Each of these names
is replaced only if a file was there when the run started: one that appeared while it ran
(another process wrote it) is kept, and the log goes beside it (``RUN.new.mcap``; for a
complete run, one line and exit 2).
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from twin.commands import jsonout
from twin.commands.interrupts import held_while_building, ignored_while_closing
from twin.errors import SimulationDiverged, TwinInputError
from twin.outputs import (
    OutputAppeared,
    check_output,
    file_name,
    fresh_part_path,
    input_name,
    part_path,
    put_in_place,
)
from twin.resources import bundled_path
from twin.units import LPM

if TYPE_CHECKING:  # pragma: no cover
    from twin.cosim import RunSummary, TwinModel
    from twin.io.sim_log import RunRecorder
    from twin.motion.operator import PlanExcess
    from twin.scenario import Scenario

DEFAULT_SCENARIO = "dig-clay-1500rpm.toml"


def _millilitres(litres: float) -> str:
    """Fuel to four digits in ml: a short run burns microlitres (0.0000 l with four decimals)."""
    return f"{litres * 1e3:.4g} ml"


def _centimetres(metres: float) -> str:
    return f"{metres * 100:.1f} cm"


#: summary lines: (key, label, format string or function)
_LINES = (
    ("cycle_time_s", "cycle time", "{:.2f} s"),
    ("bucket_fill_m3", "bucket fill", "{:.3f} m3"),
    ("bucket_fill_kg", "bucket fill mass", "{:.0f} kg"),
    ("bucket_dumped_m3", "dumped (bank volume)", "{:.3f} m3"),
    ("bucket_dumped_kg", "dumped mass", "{:.0f} kg"),
    ("e_engine_kj", "energy from the engine", "{:.1f} kJ"),
    ("e_losses_kj", "hydraulic losses", "{:.1f} kJ"),
    ("e_mechanical_kj", "mechanical energy change", "{:.1f} kJ"),
    ("e_soil_kj", "work on soil and payload", "{:.1f} kJ"),
    ("fuel_l", "fuel burnt (Willans line)", _millilitres),
    ("fuel_rate_l_h", "mean fuel rate", "{:.2f} l/h"),
    ("fuel_per_shaft_kwh_g", "fuel per kWh into the pump shaft", "{:.0f} g/kWh"),
    ("productivity_m3_h", "productivity (dumped per cycle time)", "{:.1f} m3/h"),
    ("fuel_per_t_g", "fuel per tonne moved", "{:.0f} g/t"),
    ("energy_balance_rel_error", "energy balance error", "{:.2%}"),
    ("p_peak_bar", "peak pressure", "{:.0f} bar"),
    ("fc_dp_mean_bar", "mean flow-compensator dp while moving", "{:.1f} bar"),
    ("loop_residual_max_m", "bucket loop residual (max)", "{:.1e} m"),
    ("tip_error_rms_m", "tip error against the plan (RMS)", _centimetres),
    ("tip_error_max_m", "tip error against the plan (max)", _centimetres),
    ("realtime_factor", "real-time factor", "{:.1f}x"),
)


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", type=input_name, help=f"scenario TOML (default: bundled "
                                               f"scenarios/{DEFAULT_SCENARIO})")
    p.add_argument("-o", "--output", type=file_name, default="run.mcap",
                   help="run log (MCAP), default run.mcap")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--no-log", action="store_true", help="do not write a log")
    p.add_argument("--duration-s", type=float, default=None,
                   help="stop after this simulated time (default: the scenario's)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario field by its dotted path, e.g. "
                        "engine.speed_rpm=2000, circuit.ls_bleed_mm=0.75 or a parameter "
                        "with its unit, circuit.pump_overrides.fc.preload_shift='-0.2 mm'; "
                        "repeatable")


def _scenario_path(arg: str | None) -> Path:
    if arg is None:
        return bundled_path("scenarios", DEFAULT_SCENARIO)
    return Path(arg)


def execute(args: argparse.Namespace) -> int:
    path = _scenario_path(args.scenario)
    sc, overrides = scenario_and_overrides(path, args.set)
    duration = _checked_duration(args.duration_s, sc.run.duration_s, sc.run.macro_step_ms)
    out = None if args.no_log else _checked_output(Path(args.output), path)
    model = built_model(sc, path, overrides)
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        summary, log = _run(model, duration, out, str(path), quiet=args.quiet or args.json,
                            overrides=overrides)
    except SimulationDiverged as exc:  # --json: the figures so far, then the stderr line
        if args.json and exc.summary is not None:
            print(jsonout.dumps(_figures(exc.summary, exc.log, model)))
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)
    figures = _figures(summary, log, model)
    if args.json:
        print(jsonout.dumps(figures))
    else:
        _print_summary(_title(sc.meta.name or path.name, args.set), figures, log)
    return 0 if summary.status == "complete" else 130


def _excess_json(e: PlanExcess) -> dict:
    """A stretch where the plan asks more oil than given, in edge units."""
    return {"function": e.function, "t_start_s": e.t_start_s, "t_end_s": e.t_end_s,
            "t_peak_s": e.t_peak_s, "asked_lpm": e.asked_m3_s / LPM,
            "reach_lpm": e.reach_m3_s / LPM}


def _print_excesses(excesses: list[dict]) -> None:
    if not excesses:
        return
    print("  the plan asks more oil than the machine gives (the operator lags there):")
    for e in excesses:
        what = "the pump in all" if e["function"] == "pump" else f"{e['function']} section"
        print(f"    {e['t_start_s']:.2f}-{e['t_end_s']:.2f} s: {what} {e['asked_lpm']:.0f} l/min "
              f"at {e['t_peak_s']:.2f} s, {e['reach_lpm']:.0f} l/min given")


def _title(name: str, sets: list[str]) -> str:
    """The scenario's name, and the overrides that make the run another one (a name such
    as "..., 1500 r/min" would otherwise stand over a run at 2000 r/min)."""
    return f"{name} (with --set {', '.join(sets)})" if sets else name


def _figures(summary: RunSummary, log: Path | str | None, model: TwinModel) -> dict:
    """The summary's JSON figures, with where the log went and the plan check (a property
    of the plan, whether the run completed or not)."""
    figures = summary.to_json()
    if log is not None:
        figures["log"] = str(log)
    figures["plan_excess"] = [_excess_json(e) for e in model.plan_excesses()]
    return figures


def _checked_duration(arg: float | None, scenario_s: float, macro_step_ms: float) -> float:
    """The run's duration: ``--duration-s`` if given, held to the scenario's bounds."""
    from twin.scenario import checked_duration  # noqa: PLC0415

    if arg is None:
        return scenario_s
    return checked_duration(arg, macro_step_ms, field="--duration-s")


@dataclass(frozen=True)
class _LogTargets:
    """Where the log of a run goes, by how the run ends (:meth:`target`); of these files,
    only those in ``existed`` (there when the run started) may be replaced."""

    out: Path
    existed: frozenset[Path]

    def target(self, status: str) -> Path:
        return self.out if status == "complete" else _unfinished_log_path(self.out, status)


def _checked_output(out: Path, scenario: Path) -> _LogTargets:
    """The ``-o`` log path, refused before the run if the log could not be put there (nor
    the log of a run that does not complete). An existing log may be replaced by a run that
    completes (:func:`_put_log`)."""
    check_output(out, field="-o", force=True, suffix=".mcap", inputs={"scenario": scenario})
    unfinished = {s: _unfinished_log_path(out, s) for s in ("failed", "interrupted")}
    for status, kept in unfinished.items():
        if kept.is_dir():
            raise TwinInputError(f"is a directory where the log of a {status} run goes",
                                 file=kept, field="-o", expected="no such directory")
    existed = frozenset(p for p in (out, *unfinished.values()) if os.path.lexists(p))
    return _LogTargets(out, existed)


def _unfinished_log_path(out: Path, status: str) -> Path:
    """Where the log of a run that did not complete goes: never onto ``out`` itself."""
    kind = "interrupted" if status == "interrupted" else "failed"
    return out.with_name(f"{out.stem}.{kind}{out.suffix}")


def built_model(sc: Scenario, path: Path, overrides: dict[str, str]) -> TwinModel:
    """The :class:`twin.cosim.TwinModel` of a scenario, built with Ctrl-C held (it could be
    lost inside CasADi); an error a ``--set`` caused names that --set."""
    from twin.cosim import TwinModel  # noqa: PLC0415 (CLI start-up stays fast)
    from twin.sweep import blamed_on_sets  # noqa: PLC0415

    try:
        with held_while_building():
            return TwinModel.from_scenario(sc, str(path))
    except TwinInputError as exc:
        raise blamed_on_sets(exc, str(path), overrides) from None


def scenario_and_overrides(path: Path, sets: list[str]) -> tuple[Scenario, dict[str, str]]:
    """The scenario file, with its ``--set`` overrides if any (as typed, key -> text)."""
    from twin.scenario import load_scenario  # noqa: PLC0415

    if not sets:
        return load_scenario(path), {}
    from twin.sweep import scenario_with  # noqa: PLC0415

    return scenario_with(path, sets)


def _run(model: TwinModel, duration: float, out: _LogTargets | None, scenario: str, *,
         quiet: bool, overrides: dict[str, str] | None = None
         ) -> tuple[RunSummary, Path | None]:
    """Simulate, logging to ``out`` (None: no log); the summary and where the log went.

    The log is closed with the run's status whatever ends it, and put in place by
    :func:`_put_log`. A divergence is re-raised naming the scenario and the kept log."""
    from twin.cosim import simulate  # noqa: PLC0415

    recorder = None
    if out is not None:
        from twin.io.sim_log import RunRecorder  # noqa: PLC0415
        recorder = RunRecorder(fresh_part_path(out.out), model, overrides=overrides)
    try:
        with _Progress(duration, quiet=quiet) as advance:
            _, summary = simulate(model, on_sample=recorder, progress=advance,
                                  duration=duration)
    except BaseException as exc:
        log = _put_log(recorder, out, _status_of(exc))
        if isinstance(exc, SimulationDiverged):
            raise exc.in_scenario(scenario, log) from None
        raise
    return summary, _put_log(recorder, out, summary.status)


def _status_of(exc: BaseException) -> str:
    """The log's end status for a run ended by ``exc``."""
    if isinstance(exc, KeyboardInterrupt):
        return "interrupted"
    if isinstance(exc, SimulationDiverged):
        return f"failed: {exc}"
    return f"failed: {type(exc).__name__}: {exc}"  # a bug, not the user's: the traceback follows


def _put_log(recorder: RunRecorder | None, out: _LogTargets | None, status: str
             ) -> Path | None:
    """Close the log with ``status`` and rename it: onto ``out`` only if the run completed,
    else to :func:`_unfinished_log_path`; a file there that was not there when the run
    started is kept and the log goes beside it (:func:`_close_and_rename`). Returns where
    the log is."""
    if recorder is None or out is None:
        return None
    with ignored_while_closing():
        return _close_and_rename(recorder, out, status)


def _close_and_rename(recorder: RunRecorder, out: _LogTargets, status: str) -> Path:
    """A file that appeared at the target while the run went on is kept: a complete log
    then ends the command with :class:`OutputAppeared` (exit 2); an unfinished one goes
    beside it, named where the run's own failure or interruption is reported."""
    recorder.close(status)
    part, target = part_path(out.out), out.target(status)
    try:
        put_in_place(part, target, replace=target in out.existed, switch=None)
    except TwinInputError as exc:
        if status == "complete":
            raise
        return exc.kept if isinstance(exc, OutputAppeared) else part
    return target


def _raise_interrupt(signum, frame):  # pragma: no cover - signal handler
    raise KeyboardInterrupt


class _Progress:
    """A rich progress bar on stderr over simulated time (nothing when quiet or not a tty);
    ``label`` and ``count`` (a rich format of the task's completed and total) set the text."""

    def __init__(self, duration: float, quiet: bool, label: str = "simulating",
                 count: str = "{task.completed:.1f}/{task.total:.1f} s") -> None:
        self.duration, self.quiet = duration, quiet or not sys.stderr.isatty()
        self.label, self.count = label, count
        self._bar = None

    def __enter__(self):
        if self.quiet:
            return lambda t: None
        from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn  # noqa: PLC0415
        self._bar = Progress(TextColumn(self.label), BarColumn(), TextColumn(self.count),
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
            text = fmt(figures[key]) if callable(fmt) else fmt.format(figures[key])
            print(f"  {label:<40} {text}")
    losses = {k[7:-3]: v for k, v in figures.items() if k.startswith("e_loss_")}
    if losses:
        print("  losses by component:")
        for k, v in sorted(losses.items(), key=lambda kv: -kv[1]):
            print(f"    {k:<38} {v:.2f} kJ")
    _print_excesses(figures.get("plan_excess", []))
    if log is not None:
        print(f"  log: {log}")
