"""``twin replay FIELD [-o RUN.mcap] [--mode hydraulics|full] [--soil TYPE] [--scenario S]``.

Drives the twin with a field log's pilot pressures and engine speed (:mod:`twin.replay`):
``hydraulics`` (default) runs the pump and the valve on the measured cylinder pressures,
as thesis Fig. 7.33 did; ``full`` runs the coupled machine with the soil of ``--soil``.
The output is a twin run log with the field log attached, on the field log's clock:
``twin compare FIELD RUN`` and ``twin view RUN --field FIELD`` work on it. The input is
only read; an existing output (``-o``, or the default ``<FIELD stem>.replay.mcap``) is
kept unless ``--force``; the log is written to a temporary file and renamed when complete.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from twin.commands import jsonout
from twin.commands.interrupts import held_while_building
from twin.errors import TwinInputError
from twin.outputs import check_output, file_name, input_name, written_atomically


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("field", type=input_name, metavar="FIELD", help="field log: CSV or MCAP")
    parser.add_argument("-o", "--output", type=file_name, metavar="RUN.mcap",
                        help="run log to write (default: <FIELD stem>.replay.mcap here)")
    parser.add_argument("--mode", choices=("hydraulics", "full"), default="hydraulics",
                        help="hydraulics: pump + valve on the measured cylinder pressures "
                             "(default); full: the coupled machine")
    parser.add_argument("--soil", metavar="TYPE",
                        help="soil of a full replay (twin/data/soils.toml, or none)")
    add_replay_inputs(parser,
                      scenario="machine, parameter files and initial pose (default: bundled)",
                      pump="pump parameter set (MVP 60 format)",
                      valve="valve parameter set (DPX 100 format)")
    parser.add_argument("--log-rate", type=float, default=1000.0, metavar="HZ",
                        help="samples per simulated second in the run log (default 1000)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--force", action="store_true", help="replace an existing RUN.mcap")


def add_replay_inputs(parser: argparse.ArgumentParser, *, scenario: str, pump: str,
                      valve: str) -> None:
    """What a replay reads besides the log, as ``twin replay`` and ``twin calibrate`` (which
    fits on replays) both take it: ``--scenario``, ``--pump``, ``--valve`` (each command's
    help text), ``--mapping`` and ``--engine-rpm``."""
    parser.add_argument("--scenario", type=input_name, metavar="S.toml", help=scenario)
    parser.add_argument("--pump", type=input_name, metavar="PUMP.toml", help=pump)
    parser.add_argument("--valve", type=input_name, metavar="VALVE.toml", help=valve)
    parser.add_argument("--mapping", type=input_name, metavar="MAP.toml",
                        help="column mapping for another logger's CSV")
    parser.add_argument("--engine-rpm", type=float, metavar="RPM",
                        help="engine speed for a log without an engine_speed channel")


def default_output(field: Path) -> Path:
    return Path.cwd() / f"{field.stem}.replay.mcap"


def execute(args: argparse.Namespace) -> int:
    from twin import replay as rp
    from twin.io.field import read_field_log
    from twin.scenario import MIN_LOG_RATE_HZ, load_scenario

    field = Path(args.field)
    out = Path(args.output) if args.output else default_output(field)
    check_output(out, field="-o" if args.output else None, force=args.force, suffix=".mcap",
                 inputs={"field log": field, "mapping file": args.mapping,
                         "scenario": args.scenario, "pump file": args.pump,
                         "valve file": args.valve})
    step_rate = 1.0 / rp.REPLAY_DT
    if not MIN_LOG_RATE_HZ <= args.log_rate <= step_rate:  # as a scenario's (NaN fails too)
        raise TwinInputError(f"{args.log_rate:g} Hz", field="--log-rate",
                             expected=f"{MIN_LOG_RATE_HZ:g} to {step_rate:g} Hz (the "
                                      "replay's step rate)")
    rp.check_engine_rpm(args.engine_rpm)
    if args.mode == "full" and (args.pump or args.valve):
        raise TwinInputError("a full replay takes its parameter files from the scenario",
                             field="--pump/--valve", expected="[circuit] pump/valve in --scenario")
    if args.mode == "hydraulics" and args.soil is not None:
        print("twin replay: note: --soil is used by --mode full only", file=sys.stderr)
    if args.mode == "full" and args.soil is not None:
        _check_soil(args.soil)
    scenario = load_scenario(args.scenario) if args.scenario else None
    base = Path(args.scenario).parent if args.scenario else None
    pump, valve = rp.pump_and_valve(scenario, base, args.pump, args.valve,
                                    scenario_file=args.scenario)
    log = read_field_log(field, args.mapping)
    with written_atomically(out, replace=args.force) as tmp:
        if args.mode == "full":
            result = rp.replay_full(log, scenario=scenario, scenario_file=args.scenario,
                                    soil=args.soil, log_rate_hz=args.log_rate,
                                    engine_rpm=args.engine_rpm, out=tmp, field_path=field,
                                    build_guard=held_while_building)
        else:
            with held_while_building():  # a Ctrl-C here could be lost inside CasADi
                model = rp.HydraulicReplayModel(pump, valve,
                                                functions=rp.replay_functions(log),
                                                ls_bleed_diameter=rp.ls_bleed_of(scenario))
            result = rp.replay(log, model=model, log_rate_hz=args.log_rate,
                               engine_rpm=args.engine_rpm)
            rp.write_replay_log(result, tmp, field_path=field, pump=pump, valve=valve,
                                scenario=scenario)
    from twin.io.reader import RunLog

    counts = {t: info.message_count for t, info in RunLog.open(out).topics.items()}
    t0, t1 = result.span_s
    summary = {"field": str(field), "run": str(out), "mode": result.mode,
               "t_start_s": t0, "t_end_s": t1, "wall_s": result.wall_s,
               "messages": sum(counts.values()), "topics": sorted(counts),
               "gaps": result.gaps, "notes": result.notes}
    if args.json:
        print(jsonout.dumps(summary, indent=1))
        return 0
    print(f"twin replay: {field} -> {out} ({result.mode} mode): t = {t0:.3f} .. {t1:.3f} s "
          f"replayed in {result.wall_s:.2f} s, {summary['messages']} messages on "
          f"{len(counts)} topics")
    for a, b in result.gaps:
        print(f"twin replay: gap in the log {a:.3f} .. {b:.3f} s: inputs interpolated across")
    for note in result.notes:
        print(f"twin replay: note: {note}")
    print(f"twin replay: figures: twin compare {field} {out}")
    return 0


def _check_soil(soil: str) -> None:
    """``--soil`` before the log is read and the machine built; the model's own check named
    the scenario field ``soil.type``, which the user did not write."""
    from twin.soil import soil_type  # noqa: PLC0415

    soil_type(soil, file=None, field="--soil")
