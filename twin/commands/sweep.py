"""``twin sweep SCENARIO --set KEY=V1,V2,... [--set ...] [--zip] -o SWEEP.csv``: many runs.

The cases are the grid of the ``--set`` values (``--zip``: paired element-wise), each checked
as ``twin run`` checks a scenario before any run starts. They run in worker processes
(``--workers N``; 1: in this process) or on Dask (``--dask local`` or ``tcp://HOST:PORT``).
The table has one row per case: the swept values, the summary figures (units in the names),
the status (``complete``, ``diverged: ...``, ``error: ...``, ``interrupted``) and, with
``--logs DIR``, the case's log. Exit 0 when every case completed or diverged, 1 when a case
ended in an error, 130 when stopped (Ctrl-C: the finished cases are kept).
"""

from __future__ import annotations

import argparse
import csv
import os
import signal
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from twin.commands import jsonout
from twin.errors import TwinInputError
from twin.outputs import (
    check_folder,
    check_output,
    file_name,
    folder_name,
    input_name,
    make_folder,
    remove_stale_parts,
    written_atomically,
)

if TYPE_CHECKING:  # pragma: no cover
    from twin.sweep import Case


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", type=input_name, help="scenario TOML, the base of every case")
    p.add_argument("--set", action="append", dest="sets", required=True,
                   metavar="KEY=V1,V2,...",
                   help="a scenario field (dotted path, e.g. circuit.ls_bleed_mm, or "
                        "circuit.pump_overrides.fc.preload_shift with values such as -0.2 mm) "
                        "and its values (TOML numbers or strings); repeat for more fields")
    p.add_argument("--zip", action="store_true",
                   help="pair the --set lists element-wise instead of the full grid")
    p.add_argument("-o", "--output", type=file_name, required=True,
                   help="the table of the cases (CSV)")
    p.add_argument("--workers", type=int, default=None,
                   help="worker processes (default: one per core; at most one per case; "
                        "1: run in this process)")
    p.add_argument("--dask", metavar="local|tcp://HOST:PORT", default=None,
                   help="run on Dask: a local cluster on 127.0.0.1, or a running scheduler "
                        "(needs twin[sweep])")
    p.add_argument("--logs", type=folder_name, metavar="DIR", default=None,
                   help="write each case's MCAP log here")
    p.add_argument("--duration-s", type=float, default=None,
                   help="stop every case after this simulated time (default: the scenario's)")
    p.add_argument("--compile", choices=("auto", "always", "never"), default="auto",
                   help="compile each circuit to C: auto (when its cases simulate at least "
                        "120 s in all; a first compilation costs ~25 s), always, never")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object")
    p.add_argument("--force", action="store_true", help="replace an existing table and logs")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def execute(args: argparse.Namespace) -> int:
    from twin import sweep  # noqa: PLC0415 (CLI start-up stays fast)
    from twin.commands.run import _checked_duration  # noqa: PLC0415
    from twin.scenario import scenario_document  # noqa: PLC0415

    path = Path(args.scenario)
    doc = scenario_document(path)
    axes = [sweep.parse_axis(text) for text in args.sets]
    address = sweep.check_dask_address(args.dask) if args.dask is not None else None
    _check_workers(args.workers, address)
    out = Path(args.output)
    check_output(out, field="-o", force=args.force, suffix=".csv", inputs={"scenario": path})
    log_dir = _checked_log_dir(Path(args.logs), out) if args.logs else None
    cases = sweep.prepare_cases(
        path, doc, axes, paired=args.zip, log_dir=log_dir, replace_logs=args.force,
        compile=args.compile,
        duration=lambda sc: _checked_duration(args.duration_s, sc.run.duration_s,
                                              sc.run.macro_step_ms))
    _check_logs(cases, path, out, force=args.force)
    if log_dir is not None:
        make_folder(log_dir, field="--logs")
    # a worker per case at most, on every backend: a LocalCluster starts all of its workers
    # at once (~1 s of imports each and the memory of CasADi and Pinocchio)
    wanted = args.workers if args.workers is not None else os.cpu_count() or 1
    workers = min(wanted, len(cases))
    backend = _backend_name(address, workers)
    start = time.perf_counter()
    rows, interrupted = _run(cases, str(path), address, workers,
                             quiet=args.quiet or args.json)
    _write_table(out, cases, rows, force=args.force)
    _report(args, path, out, cases, rows, backend, time.perf_counter() - start)
    if interrupted:
        return 130
    return 1 if any(r["status"].startswith(sweep.ERROR) for r in rows) else 0


def _check_workers(workers: int | None, address: str | None) -> None:
    if workers is not None and workers < 1:
        raise TwinInputError(f"{workers}", field="--workers", expected="1 or more")
    if workers is not None and address not in (None, "local"):
        raise TwinInputError("a running Dask cluster has its own workers", field="--workers",
                             expected="--workers only with --dask local or without --dask")


def _checked_log_dir(folder: Path, table: Path) -> Path:
    """The --logs folder: an existing folder, or one that can be made (made after the checks),
    not at the table's path (making it would take the table's place). Resolved: ``x/../a.csv``
    and a link to the table's path are the table's path too."""
    where = folder.resolve(strict=False)
    if table.resolve(strict=False) in (where, *where.parents):
        raise TwinInputError("is where the sweep table goes", file=folder, field="--logs",
                             expected="a folder apart from -o")
    check_folder(folder, field="--logs", expected="a folder for the logs")
    return folder


def _check_logs(cases: list[Case], scenario: Path, out: Path, *, force: bool) -> None:
    for case in cases:
        if case.log is not None and case.log.parent.is_dir():
            check_output(case.log, field="--logs", force=force, suffix=".mcap",
                         inputs={"scenario": scenario, "sweep table": out})


def _backend_name(address: str | None, workers: int) -> str:
    if address == "local":
        return f"dask local cluster ({workers} workers)"
    if address is not None:
        return f"dask {address}"
    return "serial" if workers == 1 else f"{workers} processes"


def _run(cases: list[Case], scenario: str, address: str | None, workers: int, *,
         quiet: bool) -> tuple[list[dict[str, Any]], bool]:
    """Every case's row in case order, and whether the sweep was stopped (Ctrl-C, SIGTERM):
    then the unfinished cases are ``interrupted`` and their partial logs removed."""
    from twin import sweep  # noqa: PLC0415
    from twin.commands.run import _Progress, _raise_interrupt  # noqa: PLC0415

    done: dict[int, dict[str, Any]] = {}
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        with _Progress(len(cases), quiet=quiet, label="cases",
                       count="{task.completed:.0f}/{task.total:.0f}") as advance:
            def on_result(index: int, row: dict[str, Any]) -> None:
                done[index] = row
                advance(len(done))
            if address is not None:
                sweep.run_dask(cases, scenario, on_result, address=address, workers=workers)
            elif workers == 1:
                sweep.run_serial(cases, scenario, on_result)
            else:
                sweep.run_process_pool(cases, scenario, on_result, workers=workers)
        interrupted = False
    except KeyboardInterrupt:
        interrupted = True
    finally:
        signal.signal(signal.SIGTERM, previous)
    for case in cases:
        if case.index not in done:
            done[case.index] = dict(case.values) | {"status": sweep.INTERRUPTED}
            _remove_partial_log(case.log)
    return [done[c.index] for c in cases], interrupted


def _remove_partial_log(log: Path | None) -> None:
    """The unfinished log a stopped case left (never a folder the user made there).

    The temporary name carries the writer's process id (:func:`twin.outputs.part_path`),
    which is the worker's, not this process's. The stopped workers have ended by now, so a
    ``LOG.<pid>.part`` of a live process is another command's (a second sweep or a ``twin
    run`` writing into the same folder) and stays."""
    if log is not None:
        remove_stale_parts(log, mine_too=True)  # this process's: a serial sweep's stopped case


def _columns(cases: list[Case], rows: list[dict[str, Any]]) -> list[str]:
    """Swept keys, the summary figures (in the order the rows first have them), status, log."""
    swept = list(cases[0].values) if cases else []
    figures: dict[str, None] = {}
    for row in rows:
        figures |= {k: None for k in row if k not in swept and k not in ("status", "log")}
    tail = ["status"] + (["log"] if any(c.log is not None for c in cases) else [])
    return swept + list(figures) + tail


def _write_table(out: Path, cases: list[Case], rows: list[dict[str, Any]], *,
                 force: bool) -> None:
    columns = _columns(cases, rows)
    with written_atomically(out, replace=force) as part, part.open("w", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(columns)
        for row in rows:
            writer.writerow([_cell(row.get(c)) for c in columns])


def _cell(value: Any) -> str:
    """A CSV cell: floats to the last digit (repr), nothing for a figure a case lacks."""
    if value is None:
        return ""
    return repr(value) if isinstance(value, float) else str(value)


def _counts(rows: list[dict[str, Any]]) -> dict[str, int]:
    from twin import sweep  # noqa: PLC0415

    kinds = (sweep.COMPLETE, sweep.DIVERGED, sweep.ERROR, sweep.INTERRUPTED)
    return {k: sum(r["status"].split(":")[0] == k for r in rows) for k in kinds}


#: cases that did not complete listed on the terminal at most (all are in the table)
_LISTED = 20


def _report(args: argparse.Namespace, scenario: Path, out: Path, cases: list[Case],
            rows: list[dict[str, Any]], backend: str, wall_s: float) -> None:
    counts = _counts(rows)
    if args.json:
        print(jsonout.dumps({"scenario": str(scenario), "output": str(out), "backend": backend,
                             "cases": len(rows), "wall_time_s": wall_s, **counts,
                             "rows": rows}))
        return
    told = ", ".join(f"{n} {k}" for k, n in counts.items() if n)
    print(f"{scenario.name}: {len(rows)} cases, {told} ({backend}, {wall_s:.1f} s)")
    unfinished = [(c, r) for c, r in zip(cases, rows, strict=True) if r["status"] != "complete"]
    for case, row in unfinished[:_LISTED]:
        print(f"  case {case.index} ({case.label()}): {row['status']}")
    if len(unfinished) > _LISTED:
        print(f"  ... and {len(unfinished) - _LISTED} more cases not complete (see the table)")
    print(f"  table: {out}")
    if args.logs:
        print(f"  logs: {args.logs}")
