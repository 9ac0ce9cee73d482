"""``twin compare MEASURED RUN [--channels ...] [--report DIR] [--json] [--fail-above CH=VALUE]``.

MEASURED is a field log (CSV, or MCAP written by ``twin import``; ``--mapping`` for other
loggers' CSV columns). RUN is a twin run log (MCAP; its channels are paired with the
field channels through ``twin/data/field_channels.toml``) or another field log. The two
are aligned in time (cross-correlation offset, ``--offset`` to give it), resampled on one
grid and compared channel by channel (:mod:`twin.analysis.compare`). ``--json`` prints
the figures as one JSON object (keys with units); ``--report DIR`` writes an HTML page
and one PNG per channel; ``--fail-above CH=VALUE`` (repeatable) exits 1 when the NRMSE
(%) of channel CH exceeds VALUE (``CH.KEY=VALUE`` for another figure, e.g.
``p_pump.rmse_bar=3`` or ``cycle.active_span_p_ls_s=0.5``). User errors exit 2. A twin run
log as MEASURED with a field log as RUN (swapped arguments) gets one warning line on stderr
once compared (a user error instead is its one line alone).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from twin.commands import jsonout
from twin.commands.aliases import add_with_alias, given_spelling
from twin.errors import TwinInputError
from twin.outputs import folder_name, input_name

MCAP_MAGIC = b"\x89MCAP0\r\n"


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("measured", type=input_name, metavar="MEASURED",
                        help="field log (CSV or MCAP)")
    parser.add_argument("run", type=input_name, metavar="RUN",
                        help="twin run log (MCAP) or another field log")
    parser.add_argument("--channels", action="append", metavar="CH[,CH...]",
                        help="channels to compare (canonical names; default: all shared); "
                             "CH=/topic/field pairs a channel with another run-log field")
    parser.add_argument("--mapping", type=input_name, metavar="MAP.toml",
                        help="column mapping for a MEASURED CSV from another logger")
    parser.add_argument("--report", type=folder_name, metavar="DIR",
                        help="write index.html and PNGs here")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    parser.add_argument("--fail-above", action="append", default=[], metavar="CH=VALUE",
                        help="exit 1 if NRMSE %% of CH (or CH.KEY) exceeds VALUE")
    parser.add_argument("--offset", default="auto", metavar="auto|SECONDS",
                        help="time offset of the run (s, positive: run late); default: "
                             "estimated by cross-correlation")
    parser.add_argument("--max-lag", type=float, default=None, metavar="S",
                        help="bound of the offset search (s, default 2)")
    add_with_alias(parser, "--dt-s", "--dt", dest="dt_s", type=float, metavar="S",
                   help="grid step (s, default: the measured median interval)")
    parser.add_argument("--recover", action="store_true",
                        help="read a truncated RUN log (its writer was killed) up to its "
                             "last complete chunk")


def execute(args: argparse.Namespace) -> int:
    from twin.analysis.compare import MAX_LAG_S, Gate, check_positive_seconds, compare
    from twin.analysis.report_folder import INDEX, check_report_dir

    gates = [Gate.parse(g) for g in args.fail_above]
    channels, overrides = _parse_channels(args.channels)
    offset = _parse_offset(args.offset)
    max_lag = MAX_LAG_S if args.max_lag is None else args.max_lag
    dt_flag = given_spelling(args, "dt_s", "--dt-s")
    # cheap checks before the logs are read (the per-channel PNGs are checked again later)
    check_positive_seconds(max_lag, "--max-lag")
    if args.dt_s is not None:
        check_positive_seconds(args.dt_s, dt_flag)
    if args.report:
        check_report_dir(Path(args.report), [Path(args.report) / INDEX])
    measured, import_lines, measured_simulated = _load_field(Path(args.measured), args.mapping)
    twin, run_notes, run_simulated = _load_run(Path(args.run), overrides, args.recover)
    result = compare(measured, twin, channels=channels, offset_s=offset, max_lag_s=max_lag,
                     dt_s=args.dt_s, dt_flag=dt_flag, labels=(args.measured, args.run))
    result.notes.extend(run_notes)
    outcomes = [(g, *g.check(result)) for g in gates]
    report_path = None
    if args.report:
        from twin.analysis.report import write_report

        report_path = write_report(result, args.report, measured_label=args.measured,
                                   twin_label=args.run, import_lines=import_lines)
    if measured_simulated and not run_simulated:  # after the last user error: one line each
        _warn_swapped(args.measured, args.run)
    if args.json:
        data = {"measured": args.measured, "run": args.run, **result.to_json()}
        data["gates"] = [{"channel": g.channel, "key": g.key, "limit": g.limit,
                          "value": v, "passed": ok} for g, ok, v in outcomes]
        if report_path is not None:
            data["report"] = str(report_path)
        print(jsonout.dumps(data, indent=1))
    else:
        _print_text(args, result, outcomes, report_path)
    return 0 if all(ok for _, ok, _ in outcomes) else 1


def _parse_channels(items: list[str] | None) -> tuple[list[str] | None, dict[str, str]]:
    if not items:
        return None, {}
    names, overrides = [], {}
    for item in ",".join(items).split(","):
        name, sep, path = item.strip().partition("=")
        if not name:
            continue
        if sep:
            if not path.startswith("/") or path.count("/") < 2:
                raise TwinInputError(f"channel {item!r}", field="--channels",
                                     expected="CH or CH=/topic/field")
            overrides[name] = path
        names.append(name)
    return names, overrides


def _parse_offset(text: str) -> float | None:
    if text == "auto":
        return None
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise TwinInputError(f"offset {text!r}", field="--offset",
                             expected="auto or a number of seconds")
    return value


def _is_mcap(path: Path) -> bool:
    try:
        with path.open("rb") as fh:
            return fh.read(len(MCAP_MAGIC)) == MCAP_MAGIC
    except OSError:
        return False


def _warn_swapped(measured: str, run: str) -> None:
    """Still compared (two logs of one cycle compare either way, and a twin run may be the
    reference on purpose), but every figure is relative to MEASURED: NRMSE is normalised by
    its range, the grid is its sampling, the offset and error signs are reversed."""
    print(f"twin compare: warning: MEASURED {measured} is a twin run log and RUN {run} a "
          "field log: swapped? (NRMSE is normalised by MEASURED; the offset and error signs "
          "are reversed); compared as given", file=sys.stderr)


def _load_field(path: Path, mapping: str | None) -> tuple[dict[str, Any], list[str], bool]:
    """Traces of a field log, its import report lines, and whether it is a twin run log
    (simulated channels, :attr:`twin.io.field.FieldLog.simulated`)."""
    from twin.analysis.compare import traces_from_field
    from twin.io.field import read_field_log

    log = read_field_log(path, mapping)
    return traces_from_field(log), log.report.lines(), log.simulated


def _load_run(path: Path, overrides: dict[str, str],
              recover: bool = False) -> tuple[dict[str, Any], list[str], bool]:
    """A twin run log paired through the channel table, or another field log; notes (a
    recovered log); and whether it is a twin run log (or one imported).
    ``recover``: read a truncated run log up to its last chunk."""
    from twin.analysis.compare import traces_from_run
    from twin.io.field import FIELD_TOPIC_PREFIX

    if _is_mcap(path):
        from twin.io.reader import RunLog

        log = RunLog.open(path, recover=recover)
        if not any(t.startswith(FIELD_TOPIC_PREFIX) for t in log.topics):
            traces = traces_from_run(log, overrides)
            if not traces:
                raise TwinInputError("no channel of the run log pairs with a field channel",
                                     file=path, expected="topics of twin.io.topics, see "
                                                         "twin/data/field_channels.toml")
            notes = [f"{path} is truncated: compared up to its last complete chunk "
                     f"(t = {log.t_end_s:g} s, --recover)"] if log.recovered else []
            return traces, notes, True
    if overrides:  # a field log's channels have their canonical names already
        name, where = next(iter(overrides.items()))
        raise TwinInputError(f"{name}={where}: RUN is a field log, not a twin run log",
                             file=path, field="--channels",
                             expected="CH=/topic/field with a twin run log as RUN, or CH")
    traces, _, simulated = _load_field(path, None)
    return traces, [], simulated


def _print_text(args: argparse.Namespace, result: Any, outcomes: list[Any],
                report_path: Path | None) -> None:
    from twin.results import edge_name

    data = result.to_json()
    how = ("estimated by cross-correlation" if data["offset_estimated"] else "given/none")
    print(f"measured: {args.measured}   twin: {args.run}")
    print(f"offset: {data['offset_ms']:+.2f} ms ({how}, search ±"
          f"{data['offset_search_window_ms']:.0f} ms; {data['lag_sign']})")
    print(f"grid: {data['grid_dt_ms']:.4g} ms, t = {data['window_s'][0]:.3f} .. "
          f"{data['window_s'][1]:.3f} s; NRMSE: RMSE / {data['nrmse_normalisation']}")
    cols = ("unit", "n", "RMSE", "NRMSE %", "max err", "bias", "R2", "lag ms")
    print(f"{'channel':<16}" + "".join(f" {c:>10}" for c in cols))
    for name, figs in data["channels"].items():
        si = result.channels[name].unit
        rmse, max_err, bias = (figs[edge_name(k, si)[0]] for k in ("rmse", "max_error", "bias"))
        cells = (figs["unit"], str(figs["n"]), _f(rmse), _f(figs["nrmse_pct"]), _f(max_err),
                 _f(bias), _f(figs["r2"]), _f(figs["lag_ms"]))
        print(f"{name:<16}" + "".join(f" {c:>10}" for c in cells))
    if data["cycle"]:
        print(f"{'cycle figure':<24}" + "".join(f" {c:>10}" for c in
                                                ("measured", "twin", "error", "error %")))
        for key, fig in data["cycle"].items():
            cells = (_f(fig["measured"]), _f(fig["twin"]), _f(fig["error"]),
                     _f(fig["error_pct"]))
            print(f"{key:<24}" + "".join(f" {c:>10}" for c in cells))
    for name, why in data["skipped"].items():
        print(f"not compared: {name} ({why})")
    for note in data["notes"]:
        print(f"note: {note}")
    for gate, ok, value in outcomes:
        print(f"gate {gate.channel}.{gate.key} <= {gate.limit:g}: "
              f"{'pass' if ok else 'FAIL'} ({_f(value)})")
    if report_path is not None:
        print(f"report: {report_path}")


def _f(value: Any) -> str:
    return "n/a" if value is None else f"{value:.4g}"
