"""``twin modes [SCENARIO] --at-s T [--hold STATE] [--response IN:OUT] [--json]``: modes.

Runs the scenario to ``T`` seconds, linearises machine and circuit together at the state
reached (:mod:`twin.analysis.linear`: pilots, engine speed and soil force frozen) and lists
the modes below ``--max-hz``: natural frequency, damping ratio and the states that take part
(participation factors). It tells which oscillation of a run is which: the boom's oil column,
the pump's regulation, a spool.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from twin.commands import jsonout
from twin.errors import SimulationDiverged, TwinInputError
from twin.outputs import input_name
from twin.resources import bundled_path

DEFAULT_SCENARIO = "table-7-10-duty-cycle.toml"
DEFAULT_FREQS_HZ = "0.1,0.2,0.5,1,2,5,10,20,50"


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", nargs="?", type=input_name, help=f"scenario TOML (default: bundled "
                                               f"scenarios/{DEFAULT_SCENARIO})")
    p.add_argument("--at-s", type=float, required=True,
                   help="time of the run (s) at which to linearise")
    p.add_argument("--max-hz", type=float, default=100.0,
                   help="list modes up to this natural frequency (Hz, default 100)")
    p.add_argument("--share", type=float, default=0.1,
                   help="name the states with at least this participation (0-1, default 0.1)")
    p.add_argument("--hold", action="append", default=[], metavar="STATE",
                   help="hold this state at its value (e.g. boom.x_spool: what if the spool "
                        "did not move?); repeatable")
    p.add_argument("--response", action="append", default=[], metavar="INPUT:OUTPUT",
                   help="also the frequency response from an input (boom.pilot, ..., "
                        "shaft_speed) to a circuit output or state (boom.speed, p_ls, ...), "
                        "SI units; repeatable")
    p.add_argument("--freqs-hz", default=None,
                   help=f"frequencies of --response (Hz, comma-separated; default "
                        f"{DEFAULT_FREQS_HZ})")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario field by its dotted path (as twin run --set)")
    p.add_argument("--json", action="store_true", help="print the modes as one JSON object")


def execute(args: argparse.Namespace) -> int:
    from twin.analysis.linear import linearise  # noqa: PLC0415 (CLI start-up stays fast)
    from twin.commands.run import built_model, scenario_and_overrides  # noqa: PLC0415
    from twin.cosim import simulate  # noqa: PLC0415
    from twin.scenario import checked_duration  # noqa: PLC0415

    path = Path(args.scenario) if args.scenario else bundled_path("scenarios",
                                                                   DEFAULT_SCENARIO)
    _check_positive(args.max_hz, "--max-hz", "a frequency > 0 Hz")
    if not (math.isfinite(args.share) and 0.0 < args.share <= 1.0):
        raise TwinInputError(f"share {args.share:g}", field="--share", expected="0 < share <= 1")
    pairs = [_pair(text) for text in args.response]
    # not ``or``: an empty --freqs-hz is given, and refused, not the default
    freqs = _freqs(DEFAULT_FREQS_HZ if args.freqs_hz is None else args.freqs_hz)
    if args.freqs_hz is not None and not pairs:  # else silently ignored
        raise TwinInputError("frequencies without a --response", field="--freqs-hz",
                             expected="--response INPUT:OUTPUT as well")
    sc, overrides = scenario_and_overrides(path, args.set)
    # past the scenario's end too: the machine at rest after its cycle is a state to study
    # (the table's title says it)
    checked_duration(args.at_s, sc.run.macro_step_ms, field="--at-s", file=path, what="time")
    model = built_model(sc, path, overrides)
    _check_names(model, args.hold, pairs)
    try:
        state, summary = simulate(model, duration=args.at_s)
    except KeyboardInterrupt:
        return 130
    except SimulationDiverged as exc:  # named by its scenario, as twin run names it
        raise exc.in_scenario(path) from None
    if summary.status != "complete":
        return 130
    lin = linearise(model, state).holding(args.hold)
    listed = [md for md in lin.modes() if md.natural_frequency_hz <= args.max_hz]
    responses = {f"{inp}:{outp}": lin.frequency_response(inp, outp, freqs)
                 for inp, outp in pairs}
    if args.json:
        print(jsonout.dumps({"scenario": str(path), "t_s": lin.t_s,
                             "scenario_duration_s": sc.run.duration_s, "max_hz": args.max_hz,
                             "held_states": list(args.hold),
                             "n_states": len(lin.state_names),
                             "modes": [_mode_json(md, args.share) for md in listed],
                             "responses": {k: _response_json(freqs, h)
                                           for k, h in responses.items()}}))
    else:
        past_end = sc.run.duration_s if args.at_s > sc.run.duration_s else None
        _print_table(sc.meta.name or path.name, lin.t_s, past_end, listed, args.share)
        for key, h in responses.items():
            _print_response(key, freqs, h)
    return 0


def _pair(text: str) -> tuple[str, str]:
    inp, sep, outp = text.partition(":")
    if not (sep and inp and outp):
        raise TwinInputError(f"{text!r}", field="--response",
                             expected="INPUT:OUTPUT, e.g. boom.pilot:boom.speed")
    return inp, outp


#: what --freqs-hz takes, for its errors
FREQS_EXPECTED = "a comma-separated list of frequencies in Hz > 0, e.g. 0.5,1,2"


def _freqs(text: str) -> list[float]:
    if not text.strip():
        raise TwinInputError("an empty list", field="--freqs-hz", expected=FREQS_EXPECTED)
    try:
        freqs = [float(f) for f in text.split(",")]
    except ValueError:
        freqs = []
    if not freqs or not all(math.isfinite(f) and f > 0.0 for f in freqs):
        raise TwinInputError(f"{text!r}", field="--freqs-hz", expected=FREQS_EXPECTED)
    return freqs


def _response_json(freqs: list[float], h) -> dict:
    return {"freq_hz": freqs, "gain_si": [abs(v) for v in h],
            "phase_deg": [math.degrees(math.atan2(v.imag, v.real)) for v in h]}


def _print_response(key: str, freqs: list[float], h) -> None:
    inp, outp = key.split(":")
    print(f"frequency response {outp} / {inp} (SI units: output unit per input unit)")
    print(f"  {'f [Hz]':>8}  {'gain':>11}  {'phase [deg]':>11}")
    for f, v in zip(freqs, h, strict=True):
        print(f"  {f:8.3g}  {abs(v):11.4g}  {math.degrees(math.atan2(v.imag, v.real)):11.1f}")


def _check_names(model, hold: list[str], pairs: list[tuple[str, str]]) -> None:
    """--hold and --response names against the model's, before the run."""
    from twin.analysis.linear import model_names  # noqa: PLC0415

    states, inputs, outputs = model_names(model)
    for name in hold:
        if name not in states:
            raise TwinInputError(f"no state {name!r}", field="--hold",
                                 expected="a state of the model (e.g. boom.x_spool, p_ls, "
                                          "pump.alpha, boom.rate)")
    if hold and set(hold) >= set(states):
        raise TwinInputError("every state is held: nothing is left to move", field="--hold",
                             expected="some of the states")
    for inp, outp in pairs:
        if outp in hold:
            raise TwinInputError(f"{outp!r} is held: its response is 0 at every frequency",
                                 field="--response", expected="an output that is not held")
        if inp not in inputs:
            raise TwinInputError(f"no input {inp!r}", field="--response",
                                 expected=f"an input: {', '.join(inputs)}")
        if outp not in outputs and (outp not in states or outp in hold):
            raise TwinInputError(f"no output {outp!r}", field="--response",
                                 expected="a circuit output or a state that is not held "
                                          "(e.g. boom.speed, p_ls, boom.p_head)")


def _check_positive(value: float, field: str, expected: str) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise TwinInputError(f"{value:g}", field=field, expected=expected)


def _mode_json(md, share: float) -> dict:
    out = md.to_json()
    out["dominant_states"] = {n: round(p, 4) for n, p in md.dominant(share)}
    return out


def _print_table(name: str, t_s: float, past_end_s: float | None, modes: list,
                 share: float) -> None:
    """Oscillatory modes by natural frequency and damping ratio, real ones by their time
    constant (their |lambda| / 2 pi is a rate, not a frequency). ``past_end_s``: the
    scenario's end when the time asked is after it (allowed, but a 130 typed for 13.0 must
    not pass unseen), else None."""
    past = (f", after the scenario's end at {past_end_s:g} s (its operator holds the plan's "
            f"last command or pose)") if past_end_s is not None else ""
    print(f"{name}: modes at t = {t_s:.3f} s{past} (pilots, engine speed and soil force "
          f"frozen)")
    print(f"  {'f_n [Hz]':>9}  {'zeta':>7}  {'tau [s]':>9}  {'kind':<11}  "
          f"states taking part (>= {share:.0%})")
    for md in modes:
        states = ", ".join(f"{n} {p:.0%}" for n, p in md.dominant(share))
        if md.oscillatory and not md.neutral:
            figures = f"{md.natural_frequency_hz:9.3f}  {md.damping_ratio:7.3f}  {'':>9}"
        else:
            tau = "inf" if md.neutral else f"{md.time_constant_s:9.3g}"
            figures = f"{'':>9}  {'':>7}  {tau:>9}"
        print(f"  {figures}  {md.kind:<11}  {states}")
    if any(md.kind == "growing" and not md.oscillatory for md in modes):
        print("  (a growing real mode of a state in transit is often the transient's own growth,"
              " e.g. a chamber's bulk modulus rising with its pressure: not an instability"
              " by itself; see twin.analysis.linear)")
