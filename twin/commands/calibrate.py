"""``twin calibrate FIELD|BENCH-LOG --params NAME[,NAME...] [-o NEW.toml] [--json]``.

Fits grey-box parameters of the pump and the valve by least squares on a hydraulic replay
of the log (:mod:`twin.calibrate`) and reports each estimate with its standard deviation
(from the Jacobian at the solution) and the NRMSE of swash angle and pump pressure before
and after. With ``-o`` the fitted values are written as a new parameter set in the format
of ``twin/data/mvp60.toml`` (valve parameters: ``dpx100.toml``, beside it as
``<stem>-dpx100.toml`` when pump parameters are fitted too), each fitted value with
``source = "calibrated: <log>, <date>, ± <sigma>"``. The inputs are only read; an
existing output is kept unless ``--force``, and the outputs are checked before the fit
and written via temporary files renamed when complete. ``--max-replays`` bounds every
replay the fit runs. Parameters: ``twin calibrate --list``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from twin.commands import jsonout
from twin.commands.interrupts import held_while_building
from twin.commands.replay import add_replay_inputs
from twin.errors import TwinInputError
from twin.outputs import file_name, input_name


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("field", type=input_name, metavar="FIELD", nargs="?",
                        help="field or bench log (CSV or MCAP, field-log columns)")
    parser.add_argument("--params", action="append", metavar="NAME[,NAME...]",
                        help="parameters to fit (see --list)")
    parser.add_argument("-o", "--output", type=file_name, metavar="NEW.toml",
                        help="write the calibrated parameter set here")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.add_argument("--list", action="store_true", help="list the parameters and exit")
    add_replay_inputs(parser, scenario="parameter files from a scenario",
                      pump="starting pump parameter set", valve="starting valve parameter set")
    parser.add_argument("--max-replays", type=int, default=80, metavar="N",
                        help="bound on the replays of the whole fit (default 80)")
    parser.add_argument("--force", action="store_true",
                        help="replace existing output files (-o and its -dpx100 sibling)")


def execute(args: argparse.Namespace) -> int:
    from twin.replay import REPLAY_PARAMETERS

    if args.list:
        for p in REPLAY_PARAMETERS.values():
            print(f"{p.name:<22} {p.set:<6} [{p.unit}]  {p.doc}")
        return 0
    from twin import calibrate as cal
    from twin.io.field import read_field_log
    from twin.replay import (
        HydraulicReplayModel,
        check_engine_rpm,
        ls_bleed_of,
        pump_and_valve,
        replay_functions,
    )
    from twin.scenario import load_scenario, parameter_overrides

    names = cal.parse_names(args.params or [])
    if args.field is None:
        raise TwinInputError("no log given", field="FIELD", expected="a field or bench log")
    if args.max_replays < 1:
        raise TwinInputError(f"{args.max_replays}", field="--max-replays", expected=">= 1")
    check_engine_rpm(args.engine_rpm)
    scenario = load_scenario(args.scenario) if args.scenario else None
    base = Path(args.scenario).parent if args.scenario else None
    overrides = parameter_overrides(scenario, args.scenario)
    pump, valve = pump_and_valve(scenario, base, args.pump, args.valve,
                                 scenario_file=args.scenario, overrides=overrides)
    protect = [args.field, args.mapping, args.scenario, pump.source.file, valve.params.file]
    if args.output:
        cal.check_outputs(names, args.output, protect=protect, force=args.force)
    log = read_field_log(args.field, args.mapping)
    with held_while_building():  # a Ctrl-C here could be lost inside CasADi
        model = HydraulicReplayModel(pump, valve, functions=replay_functions(log),
                                     ls_bleed_diameter=ls_bleed_of(scenario))
    result = cal.calibrate(log, names, model=model, engine_rpm=args.engine_rpm,
                           max_replays=args.max_replays)
    if args.output:
        try:
            cal.write_parameter_sets(result, pump, valve, args.output, protect=protect,
                                     force=args.force,
                                     overrides=overrides)
        except TwinInputError:
            _report(result, args.json)  # a fit that took minutes is shown even so
            raise
    _report(result, args.json)
    return 0


def _report(result, as_json: bool) -> None:  # noqa: ANN001
    if as_json:
        print(jsonout.dumps(result.to_json(), indent=1))
    else:
        _print_text(result)


def _print_text(result) -> None:  # noqa: ANN001
    print(f"twin calibrate: {result.source}: {len(result.estimates)} parameter(s), "
          f"{result.evaluations} replays, {result.wall_s:.1f} s ({result.status})")
    print(f"{'parameter':<22} {'start':>12} {'estimate':>12} {'sigma':>10}  unit")
    for name, est in result.estimates.items():
        j = est.to_json()
        sigma = "n/a" if j["sigma"] is None else f"{j['sigma']:.3g}"
        print(f"{name:<22} {j['start']:>12.5g} {j['estimate']:>12.5g} {sigma:>10}  {j['unit']}")
    for ch in result.before:
        print(f"NRMSE {ch:<8} before {result.before[ch]:8.3f} %   after {result.after[ch]:8.3f} %")
    for note in result.notes:
        print(f"note: {note}")
    for f in result.files:
        print(f"wrote {f}")
    if not result.files:
        print("no file written (give -o NEW.toml)")
