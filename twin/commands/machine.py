"""``twin machine``: the machine model's facts, or a passive fall of its mechanics.

    twin machine [--urdf U] [--machine M] [--json]
    twin machine --demo-fall OUT.json [--duration-s S] [--dt-s S] [--method midpoint] [--force]

Facts: reach at ground, dig depth, dump and cutting height, link lengths and masses,
joint ranges, cylinder sizes and strokes, total mass (computed from the URDF within the
joint limits). The demo fall integrates the mechanics alone with the cylinders free, from
all cylinders at mid-stroke, and writes its channels and invariants (loop closure error,
energy drift) as JSON. OUT.json is never one of the inputs, an existing one is kept
unless ``--force``, and it appears only when complete. ``--duration`` and ``--dt``, the
first spellings, still work (hidden from ``--help``); an error names the spelling given.
"""

from __future__ import annotations

import argparse
import math

from twin.commands import jsonout
from twin.commands.aliases import add_with_alias, given_spelling
from twin.errors import TwinInputError
from twin.outputs import check_output, file_name, input_path, written_atomically

#: smallest demo-fall time step (s): 100 x below the default, far below what the fall needs
MIN_DT_S = 1e-5
#: most steps of a demo fall: about two minutes of computing (60 us a step), 20 s at MIN_DT_S
MAX_STEPS = 2_000_000
#: the demo fall's options when not given (None in the parser: given without --demo-fall,
#: they are refused, not ignored)
FALL_DEFAULTS = {"duration": 20.0, "dt": 1e-3, "method": "midpoint"}
#: the demo fall's times: dest -> (documented flag, first spelling kept as a hidden alias so
#: that no script breaks; every other command spells its times with the unit, --duration-s)
TIME_FLAGS = {"duration": ("--duration-s", "--duration"), "dt": ("--dt-s", "--dt")}


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--urdf", type=input_path, metavar="U",
                        help="URDF (default: bundled ES 850 ZT)")
    parser.add_argument("--machine", type=input_path, metavar="M",
                        help="machine data TOML (default: bundled es850zt.machine.toml)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--demo-fall", type=file_name, metavar="OUT.json",
                        help="run the passive fall and write it to OUT.json")
    helps = {"duration": f"demo fall: simulated time (s, default {FALL_DEFAULTS['duration']:g})",
             "dt": f"demo fall: time step (s, default {FALL_DEFAULTS['dt']:g})"}
    for dest, (flag, alias) in TIME_FLAGS.items():
        add_with_alias(parser, flag, alias, dest=dest, type=float, metavar="S",
                       help=helps[dest])
    parser.add_argument("--method", default=None,
                        choices=("midpoint", "rk4", "semi_implicit"),
                        help=f"demo fall: integrator (default {FALL_DEFAULTS['method']})")
    parser.add_argument("--force", action="store_true",
                        help="demo fall: overwrite an existing OUT.json")


def _print_facts(facts: dict) -> None:
    rows = [("reach at ground", facts["reach_at_ground_mm"], "mm"),
            ("dig depth", facts["dig_depth_mm"], "mm"),
            ("dump height", facts["dump_height_mm"], "mm"),
            ("cutting height", facts["cutting_height_mm"], "mm"),
            ("max reach", facts["max_reach_mm"], "mm"),
            ("total mass", facts["total_mass_kg"], "kg")]
    for name, value, unit in rows:
        print(f"{name:24s} {value:10.1f} {unit}")
    for name, length in facts["link_length_mm"].items():
        print(f"{name + ' length (pin-pin)':24s} {length:10.1f} mm")
    for name, mass in facts["link_mass_kg"].items():
        print(f"{name + ' mass':24s} {mass:10.1f} kg")
    for name, (lo, hi) in facts["joint_limits_deg"].items():
        print(f"{name + ' range':24s} {lo:8.2f} .. {hi:.2f} deg")
    for name, c in facts["cylinders"].items():
        print(f"{name + ' cylinder':24s} {c['bore_mm']:.0f}/{c['rod_mm']:.0f} mm, stroke "
              f"{c['stroke_mm']:.0f} mm, {c['min_length_mm']:.0f}-{c['max_length_mm']:.0f} mm")


def execute(args: argparse.Namespace) -> int:
    from twin.mechanics.machine import IntegratorSettings, Machine

    _fall_options(args)
    if args.demo_fall is not None:  # the cheap checks before the machine is built
        _check_fall_times(args)
        _check_fall_output(args)
    settings = IntegratorSettings(method=args.method)
    machine = Machine.load(args.urdf, args.machine, settings=settings)
    if args.demo_fall is not None:
        return _demo_fall(machine, args)
    from twin.mechanics.workspace import machine_facts

    facts = machine_facts(machine).edge_dict()
    if args.json:
        print(jsonout.dumps(facts))
    else:
        _print_facts(facts)
    return 0


def _fall_options(args: argparse.Namespace) -> None:
    """The demo fall's options, defaults filled in; any of them without ``--demo-fall`` is
    refused (``twin machine --duration 2`` printed the facts as if it had not been given)."""
    # a value option is given when it is not None: 0.0 == False made ``--duration 0`` read
    # as absent; the flag is given when it is True
    given = [_time_flag(args, name) if name in TIME_FLAGS else f"--{name}"
             for name in FALL_DEFAULTS if getattr(args, name) is not None]
    if args.force:
        given.append("--force")
    if given and args.demo_fall is None:
        raise TwinInputError("is an option of the demo fall", field=given[0],
                             expected="--demo-fall OUT.json as well")
    for name, default in FALL_DEFAULTS.items():
        if getattr(args, name) is None:
            setattr(args, name, default)


def _time_flag(args: argparse.Namespace, dest: str) -> str:
    """The spelling of a demo-fall time the user gave (the documented one when not given)."""
    return given_spelling(args, dest, TIME_FLAGS[dest][0])


def _check_fall_times(args: argparse.Namespace) -> None:
    duration, dt = args.duration, args.dt
    duration_flag, dt_flag = _time_flag(args, "duration"), _time_flag(args, "dt")
    for name, value in ((duration_flag, duration), (dt_flag, dt)):
        if not (math.isfinite(value) and value > 0):
            raise TwinInputError(f"{value} is not a positive time", field=name,
                                 expected="seconds > 0")
    if dt > duration:
        raise TwinInputError("time step longer than the run", field=dt_flag)
    if dt < MIN_DT_S:
        raise TwinInputError(f"{dt:g} s is below the smallest time step", field=dt_flag,
                             expected=f">= {MIN_DT_S:g} s")
    steps = duration / dt  # a float: 1e308 / 1e-5 is inf, which an int cannot hold
    if steps > MAX_STEPS:
        raise TwinInputError(f"{duration:g} s at dt = {dt:g} s is {steps:.3g} steps",
                             field=duration_flag,
                             expected=f"at most {MAX_STEPS} steps: a shorter {duration_flag} "
                                      f"or a larger {dt_flag}")


def _check_fall_output(args: argparse.Namespace) -> None:
    from twin.mechanics import machine

    inputs = {"--urdf file": args.urdf or machine.default_urdf(),
              "--machine file": args.machine or machine.default_machine_toml()}
    check_output(args.demo_fall, field="--demo-fall", force=args.force, suffix=".json",
                 inputs=inputs)


def _demo_fall(machine, args: argparse.Namespace) -> int:
    from twin.mechanics.passive import passive_fall

    result = passive_fall(machine, duration=args.duration, dt=args.dt)
    with written_atomically(args.demo_fall, replace=args.force) as part:
        try:
            part.write_text(jsonout.dumps(result.to_json()))
        except OSError as exc:
            raise TwinInputError(f"cannot write ({exc.strerror})", file=args.demo_fall) from None
    s = result.scalars
    if args.json:
        print(jsonout.dumps(result.to_json(with_series=False)))
    else:
        print(f"passive fall, {s['duration_s']:g} s at dt = {s['dt_s'] * 1e3:g} ms "
              f"({s['method']}): loop closure error max {s['loop_residual_max_m']:.2e} m, "
              f"energy drift {s['energy_drift_max_J']:.3g} J = {s['energy_drift_pct']:.2g} % "
              f"of the {s['potential_range_J'] / 1e3:.1f} kJ potential range -> "
              f"{args.demo_fall}")
    return 0
