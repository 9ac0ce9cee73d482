"""Sweeps: many runs of one scenario over a grid of field values, serial, in worker processes
or on a Dask cluster.

A sweep axis is a dotted scenario field path with its values (``circuit.ls_bleed_mm`` = 0.3,
0.5, 0.75); the cases are the cartesian product of the axes, or the axes paired element-wise.
Every case is validated as ``twin run`` validates a scenario (:func:`twin.scenario.
parse_scenario` and :func:`twin.cosim.check_scenario`, the machine-dependent checks) before
any run starts, then runs through :meth:`twin.cosim.TwinModel.from_scenario` and
:func:`twin.cosim.simulate`. A case's result is its summary (:meth:`RunSummary.to_json`), the
swept values and a status: ``complete``, ``diverged: ...``, ``error: ...`` or ``interrupted``.

The model is deterministic, so a case's figures do not depend on where it ran (only the wall
time and the real-time factor do). Each worker thread keeps the machine, circuits and
operator plans it built (:data:`_WORKER_PARTS`): a case whose circuit and operator fields
are those of an earlier case skips most of its model build (~0.25 s of ~0.3 s for Table
7.10, ~2.5 s of ~2.6 s for a dig cycle's tip-space plan).
"""

from __future__ import annotations

import copy
import dataclasses
import itertools
import logging
import math
import re
import signal
import threading
import tomllib
import uuid
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from twin.commands.interrupts import held_until_done, held_while_building
from twin.errors import SimulationDiverged, TwinInputError
from twin.params import quantity_problem

#: most cases a sweep may have: 10 000 cases of a 13 s duty cycle are ~12 CPU hours here;
#: a larger grid is more likely a typo (an extra --set) than a plan
MAX_CASES = 10_000

#: what a status starts with, by how a case ended
COMPLETE, DIVERGED, ERROR, INTERRUPTED = "complete", "diverged", "error", "interrupted"

_SEGMENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[([1-9][0-9]*)\])?$")
#: a bare word (a string without quotes): letters of any script (``Grüße``), digits, _ and -
_BARE_WORD = re.compile(r"^[^\W\d][\w\-]*$")
#: a number with its unit, as a parameter override takes it (``fc.preload_shift=-0.2 mm``);
#: any unit text (``17 °``, ``40 °C``, ``2 1/s``): the override names a unit it does not know
_QUANTITY = re.compile(r"^[-+]?[0-9.]+(?:[eE][-+]?[0-9]+)?\s+[^\s,\"'\[\]{}=#][^\s,]*$")
#: a parameter file a scenario field names (``circuit.swing_drive=my_drive.toml``,
#: ``../sets/mvp60.toml``): a path without spaces or quotes that ends in .toml
_TOML_FILE = re.compile(r"^[\w\-./~]+\.toml$")
#: any other path with a slash (``/some/dir``, ``sets/mvp60``), not beginning with a digit
#: (``1/2`` is no path): a string, which the field's file reader then checks ("is a
#: directory", "file not found"), not "cannot read the value"
_PATH = re.compile(r"^(?!\d)[\w\-.~]*/[\w\-./~]*$")


@dataclass(frozen=True)
class Axis:
    """One ``--set KEY=V1,V2,...``: the field path and its values (parsed, and as typed)."""

    key: str
    values: tuple[Any, ...]
    texts: tuple[str, ...]


@dataclass(frozen=True)
class Case:
    """One run of a sweep: its swept values, its scenario document, how long it runs,
    where its log goes (None: no log) and whether a log already there is replaced
    (``--force``; else a log that appeared meanwhile is kept and the case is an error)."""

    index: int
    values: dict[str, Any]
    texts: dict[str, str]
    doc: dict[str, Any]
    duration_s: float
    log: Path | None = None
    replace_log: bool = False
    #: compile the case's circuit to C (None: the default of twin run); see compile_plan
    compile: bool | None = None

    def label(self) -> str:
        """``engine.speed_rpm=1500, soil.type=clay``: the case as the user's --set named it."""
        return ", ".join(f"{k}={v}" for k, v in self.texts.items())


# ============================================================================================
# the grid


def parse_axis(text: str) -> Axis:
    """``KEY=V1,V2,...`` -> :class:`Axis`; each value a TOML scalar (a bare word is a string)."""
    key, eq, rhs = text.partition("=")
    key = key.strip()
    where = f"--set {text}"
    if not eq or not key:
        raise TwinInputError("needs KEY=V1,V2,...", field=where,
                             expected="a field path, '=' and values: engine.speed_rpm=1000,1500")
    field_path(key, where)
    texts = _split_values(rhs, where)
    return Axis(key, tuple(_scalar(t, where) for t in texts), tuple(texts))


def field_path(key: str, where: str) -> list[tuple[str, int | None]]:
    """``operator.via[2].t_s`` -> ``[("operator", None), ("via", 2), ("t_s", None)]``."""
    parts = []
    for segment in key.split("."):
        m = _SEGMENT.match(segment)
        if m is None:
            if (zero := _ZERO_INDEX.match(segment)) is not None:
                _refuse_index_zero(key, segment, zero[1], where)
            raise TwinInputError(f"bad field path {key!r}", field=where,
                                 expected="a dotted scenario field such as circuit.ls_bleed_mm "
                                          "or operator.via[2].t_s")
        parts.append((m[1], int(m[2]) if m[2] else None))
    return parts


#: a list entry given from 0 (``operator.via[0]``): the paths count from 1, as the errors do
_ZERO_INDEX = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\[0+\]$")
#: how the scenario's lists are called in "... are numbered from 1"
_LIST_NAMES = {"via": "via points", "valve": "valve tables"}


def _refuse_index_zero(key: str, segment: str, name: str, where: str) -> None:
    first = key.replace(segment, f"{name}[1]", 1)
    what = _LIST_NAMES.get(name, f"{name} entries")
    raise TwinInputError(f"bad field path {key!r}: {what} are numbered from 1", field=where,
                         expected=f"{first} for the first")


def _split_values(rhs: str, where: str) -> list[str]:
    """The comma-separated values of ``rhs`` (a comma inside quotes belongs to the value)."""
    values, current, quote = [], "", None
    for ch in rhs:
        if quote is None and ch == ",":
            values.append(current.strip())
            current = ""
            continue
        if ch in "\"'" and quote in (None, ch):
            quote = ch if quote is None else None
        current += ch
    values.append(current.strip())
    if any(not v for v in values):
        raise TwinInputError("empty value" if len(values) > 1 else "no values", field=where,
                             expected="one or more comma-separated values")
    return values


def _bare_string(text: str) -> bool:
    """Whether ``text`` is a string without quotes: a bare word, a quantity, a .toml file,
    a path."""
    return any(p.match(text) for p in (_BARE_WORD, _QUANTITY, _TOML_FILE, _PATH))


def _scalar(text: str, where: str) -> Any:
    """A TOML scalar (number, quoted string, boolean); a bare word such as clay, a number
    with a unit such as -0.2 mm, or a file name such as my_drive.toml, is a string."""
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        if _bare_string(text):
            return text
        problem, expected = quantity_problem(text) or (f"cannot read the value {text!r}",
                                                       "a number or a string")
        raise TwinInputError(problem, field=where, expected=expected) from None
    if isinstance(value, dict | list):
        raise TwinInputError(f"{text!r} is not a single value", field=where,
                             expected="a number or a string")
    return value


def expand(axes: Sequence[Axis], *, paired: bool = False) -> list[tuple[dict, dict]]:
    """The cases' (values, texts) by key: the cartesian product of the axes (the last
    varies fastest), or with ``paired`` the axes element-wise (equal lengths)."""
    _refuse_a_field_twice(axes, "swept", "each field in one --set, its values comma-separated")
    if paired:
        lengths = {len(a.values) for a in axes}
        if len(lengths) > 1:
            counts = ", ".join(f"{a.key}: {len(a.values)}" for a in axes)
            raise TwinInputError(f"the lists differ in length ({counts})", field="--zip",
                                 expected="the same number of values in every --set")
        combos: Iterable = zip(*(range(len(a.values)) for a in axes), strict=True)
        n = lengths.pop() if lengths else 0
    else:
        n = math.prod(len(a.values) for a in axes)
        combos = itertools.product(*(range(len(a.values)) for a in axes))
    if n > MAX_CASES:
        raise TwinInputError(f"{n} cases", field="--set",
                             expected=f"at most {MAX_CASES} cases (split the sweep)")
    return [({a.key: a.values[i] for a, i in zip(axes, combo, strict=True)},
             {a.key: a.texts[i] for a, i in zip(axes, combo, strict=True)}) for combo in combos]


def _refuse_a_field_twice(axes: Sequence[Axis], verb: str, expected: str) -> None:
    keys = [a.key for a in axes]
    dup = next((k for i, k in enumerate(keys) if k in keys[:i]), None)
    if dup is not None:
        raise TwinInputError(f"the same field is {verb} twice", field=f"--set {dup}",
                             expected=expected)


def with_values(doc: Mapping[str, Any], values: Mapping[str, Any], *,
                where: str = "--set") -> dict[str, Any]:
    """A copy of the scenario document ``doc`` with ``values`` (field path -> value) set;
    a path the document cannot hold is a TwinInputError whose field is the path (``where``:
    how the caller named the values, ``--set`` or ``overrides``)."""
    out = copy.deepcopy(dict(doc))
    for key, value in values.items():
        _set(out, key, value, where)
    return out


def _one_parameter(node: Any) -> bool:
    """A parameter override written as an inline table (``{ value = 230, unit = "bar" }``):
    one value, which a ``"VALUE UNIT"`` may replace (twin.params.parse_overrides)."""
    return isinstance(node, dict) and "value" in node and "unit" in node


def _quoted_key(node: dict, rest: Sequence[tuple[str, int | None]]) -> str | None:
    """The key of ``node`` that is the rest of a field path written as one quoted TOML key
    (``"fc.preload_shift"``, an override's dotted name), if ``node`` has one."""
    if len(rest) < 2 or any(index is not None for _, index in rest):
        return None
    dotted = ".".join(name for name, _ in rest)
    return dotted if dotted in node else None


def _set(doc: dict, key: str, value: Any, where: str) -> None:
    node: Any = doc
    path = field_path(key, f"{where} {key}")
    for depth, (name, index) in enumerate(path):
        last = depth == len(path) - 1
        if not isinstance(node, dict):
            raise TwinInputError("a part of the path is not a table", field=key,
                                 expected="a path through tables to one value")
        quoted = _quoted_key(node, path[depth:])
        if quoted is not None:  # the file wrote the rest as one key: "fc.preload_shift" = ...
            node[quoted] = value
            return
        if index is None and last:
            if isinstance(node.get(name), dict | list) and not _one_parameter(node[name]):
                raise TwinInputError("is a table or a list, not a single value", field=key,
                                     expected="a field holding one value")
            node[name] = value
            return
        if index is None:
            node = node.setdefault(name, {})
            continue
        items = node.get(name)
        if not isinstance(items, list) or index > len(items):
            count = len(items) if isinstance(items, list) else 0
            table = ".".join(n for n, _ in path[:depth + 1])
            raise TwinInputError(f"the scenario has {count} [[{table}]] entries", field=key,
                                 expected=f"an index from 1 to {count}")
        if last:
            items[index - 1] = value
            return
        node = items[index - 1]


# ============================================================================================
# validating every case before any run


def prepare_cases(scenario_file: Path, doc: Mapping[str, Any], axes: Sequence[Axis], *,
                  paired: bool, duration: Callable[[Any], float],
                  log_dir: Path | None = None, replace_logs: bool = False,
                  compile: str = "auto") -> list[Case]:
    """The sweep's cases, each validated as ``twin run`` validates a scenario.

    ``duration(scenario) -> s``: how long a case runs (the CLI's --duration-s check). An
    invalid case is a :class:`TwinInputError` naming the scenario, the --set values of the
    case that caused it and the field. ``replace_logs`` (``--force``): see :class:`Case`.
    ``compile``: ``auto`` (:func:`compile_plan`), ``always`` or ``never``."""
    from twin.cosim import check_scenario, circuit_key  # noqa: PLC0415 (pinocchio, casadi)
    from twin.scenario import parse_scenario  # noqa: PLC0415

    file = str(scenario_file)
    _check_base(doc, file, [a.key for a in axes])
    grid = expand(axes, paired=paired)
    width = len(str(max(len(grid) - 1, 0)))
    cases, keys = [], []
    for index, (values, texts) in enumerate(grid):
        try:
            case_doc = with_values(doc, values)
            sc = parse_scenario(case_doc, file)
            # the memo: equal machine, operator, soil fields are checked once, and a serial
            # sweep (this process) then runs with the machine and plans made here
            check_scenario(sc, file, parts=_worker_parts())
        except TwinInputError as exc:
            raise _blamed(exc, file, texts) from None
        seconds = _case_duration(duration, sc, file, texts)
        log = None if log_dir is None else log_dir / log_name(index, width, texts)
        cases.append(Case(index, values, texts, case_doc, seconds, log, replace_logs))
        keys.append(circuit_key(sc, file))
    flags = compile_plan(keys, [c.duration_s for c in cases], compile)
    return [dataclasses.replace(c, compile=f) for c, f in zip(cases, flags, strict=True)]


#: simulated seconds a circuit must run in a sweep before compiling it to C pays: a first
#: compilation costs ~25 s, and saves ~0.2 s per simulated second (Table 7.10 at 1000 r/min:
#: 3.3x real time compiled, 2.0x on CasADi's virtual machine; measured, wall time)
COMPILE_FROM_SIMULATED_S = 120.0


def compile_plan(circuit_keys: Sequence[tuple], durations_s: Sequence[float],
                 mode: str = "auto") -> list[bool | None]:
    """Per case, whether its circuit is compiled to C: ``always`` (twin run's default),
    ``never``, or ``auto``: a circuit is compiled when the cases that share it simulate at
    least COMPILE_FROM_SIMULATED_S in all. The rule reads the sweep only (not the disk
    cache), so the same sweep always runs the same way; compiled and virtual-machine runs
    agree to round-off."""
    if mode == "always":
        return [None] * len(circuit_keys)
    if mode == "never":
        return [False] * len(circuit_keys)
    total: dict[tuple, float] = {}
    for key, seconds in zip(circuit_keys, durations_s, strict=True):
        total[key] = total.get(key, 0.0) + seconds
    return [None if total[k] >= COMPILE_FROM_SIMULATED_S else False for k in circuit_keys]


#: the scenario fields the CLI's --duration-s check reads (the scenario's duration, and its
#: macro step as the shortest run)
DURATION_FIELDS = ("run.duration_s", "run.macro_step_ms")


def _case_duration(duration: Callable[[Any], float], sc: Any, file: str,
                   texts: Mapping[str, str]) -> float:
    """``duration(sc)``; its error is the case's --set values' only when one of them is a
    field it reads (else it is the option's, reported as ``twin run`` reports it)."""
    try:
        return duration(sc)
    except TwinInputError as exc:
        if any(_caused_by(field, texts) for field in DURATION_FIELDS):
            raise _blamed(exc, file, texts) from None
        raise


def scenario_with(scenario_file: Path, sets: Sequence[str]) -> tuple[Any, dict[str, str]]:
    """The scenario of a file with ``--set KEY=VALUE`` overrides (one value each: ``twin
    run``, ``twin modes``), validated as the file itself; an error in an overridden field
    names the --set. Returns the scenario and the overrides as typed (key -> text)."""
    from twin.scenario import parse_scenario, scenario_document  # noqa: PLC0415

    axes = [parse_axis(text) for text in sets]
    for a in axes:
        if len(a.values) != 1:
            raise TwinInputError("one value per --set here", field=f"--set {a.key}",
                                 expected="KEY=VALUE (several values: twin sweep)")
    _refuse_a_field_twice(axes, "set", "each field in one --set")
    file = str(scenario_file)
    doc = scenario_document(scenario_file)
    ((values, texts),) = expand(axes)
    _check_base(doc, file, list(values))
    try:
        return parse_scenario(with_values(doc, values), file), texts
    except TwinInputError as exc:
        raise _blamed(exc, file, texts) from None


def _check_base(doc: Mapping[str, Any], file: str, keys: Sequence[str]) -> None:
    """A fault of the scenario itself (in a field no --set changes) is reported as such."""
    from twin.scenario import parse_scenario  # noqa: PLC0415

    try:
        parse_scenario(dict(doc), file)
    except TwinInputError as exc:
        if not _caused_by(exc.field, keys) and exc.field is not None:
            raise


def _caused_by(field: str | None, keys: Iterable[str]) -> list[str]:
    """The swept keys an error in ``field`` lies on (the key or a table holding it)."""
    if field is None:
        return []
    return [k for k in keys if k == field or k.startswith((field + ".", field + "["))
            or field.startswith((k + ".", k + "["))]


def blamed_on_sets(exc: TwinInputError, file: str, texts: Mapping[str, str]
                   ) -> TwinInputError:
    """``exc`` laid to the ``--set`` that caused it, if one did (an error found when the
    model is built, such as a ``[machine.overrides]`` key, names the --set as the scenario
    checks do); else ``exc`` itself."""
    if exc.file == file and _caused_by(exc.field, texts):
        return _blamed(exc, file, texts)
    return exc


def _blamed(exc: TwinInputError, file: str, texts: Mapping[str, str]) -> TwinInputError:
    """``exc`` of one case, laid to the scenario and the --set values that caused it (all of
    the case's values when the field is none of them)."""
    keys = _caused_by(exc.field, texts) or list(texts)
    where = "--set " + ", ".join(f"{k}={texts[k]}" for k in keys)
    inner = exc.one_line() if exc.file not in (None, file) else \
        (f"{exc.field}: {exc.problem}" if exc.field else exc.problem)
    expected = exc.expected if exc.file in (None, file) else None
    return TwinInputError(inner, file=file, field=where, expected=expected)


def log_name(index: int, width: int, texts: Mapping[str, str]) -> str:
    """``case-007_engine.speed_rpm=1500_soil.type=clay.mcap``: unique by the index, readable
    by the values (characters a file name should not hold become '-'; at most ~150)."""
    values = "_".join(f"{k}={v}" for k, v in texts.items())
    safe = re.sub(r"[^A-Za-z0-9._=+\-]", "-", values)[:140]
    return f"case-{index:0{width}d}_{safe}.mcap"


# ============================================================================================
# one case (in a worker process, a Dask worker, or in this process)

#: each thread's memo of machines, circuits, operator plans and checks made (see
#: TwinModel.from_scenario and check_scenario), in ``.parts``. Per thread, not per process:
#: a Machine holds Pinocchio work areas that a step writes and reads back, so two cases
#: running in threads of one Dask worker (nthreads > 1) must not share it
_WORKER_PARTS = threading.local()
#: entries kept at most (then it starts anew): a circuit holds its CasADi functions (MBs)
_MAX_WORKER_PARTS = 64


def _worker_parts() -> dict:
    """This thread's memo, emptied first when it holds more than its bound."""
    parts = getattr(_WORKER_PARTS, "parts", None)
    if parts is None or len(parts) > _MAX_WORKER_PARTS:
        parts = _WORKER_PARTS.parts = {}
    return parts


def run_case(case: Case, scenario_file: str,
             deliver: Callable[[dict[str, Any]], None] | None = None) -> dict[str, Any]:
    """Run one case: its row (the swept values, the summary's figures, ``status`` and
    ``log``). A divergence or an error ends the case, not the sweep.

    The log is put in place and the row handed to ``deliver`` with a stop held meanwhile
    (:func:`held_until_done`): a stop cannot leave a finished log beside a row it lost. An
    interrupted case keeps no log (its temporary file is removed)."""
    from twin.cosim import TwinModel, simulate  # noqa: PLC0415
    from twin.scenario import parse_scenario  # noqa: PLC0415

    row: dict[str, Any] = dict(case.values)
    recorder = None
    try:
        sc = parse_scenario(case.doc, scenario_file)
        with _interruptible(held_while_building):
            model = TwinModel.from_scenario(sc, scenario_file, parts=_worker_parts(),
                                            compile=case.compile)
        recorder = _recorder(case, model)
        _, summary = simulate(model, on_sample=recorder, duration=case.duration_s)
        row |= {k: _plain(v) for k, v in summary.to_json().items()}
    except SimulationDiverged as exc:  # the figures so far: where and how it went wrong
        if exc.summary is not None:
            row |= {k: _plain(v) for k, v in exc.summary.to_json().items()}
        row["status"] = f"{DIVERGED}: {exc}"
    except Exception as exc:  # noqa: BLE001 - a case's failure is its row, not the sweep's
        row["status"] = f"{ERROR}: {_problem(exc)}"
    except BaseException:  # a stop outside the simulation's steps: no row, so no log
        if recorder is not None:
            _discard_log(recorder, case)
        raise
    with _interruptible(held_until_done):
        if recorder is not None:
            _put_log(recorder, case, row)
        if deliver is not None:
            deliver(row)
    return row


def _plain(value: Any) -> Any:
    """A numpy scalar as the Python number it holds (the table and JSON show numbers)."""
    return value.item() if hasattr(value, "item") and hasattr(value, "dtype") else value


def _problem(exc: Exception) -> str:
    return exc.one_line() if isinstance(exc, TwinInputError) else f"{type(exc).__name__}: {exc}"


def _recorder(case: Case, model: Any) -> Any:
    """The case's log writer (None without --logs), writing under the temporary name; its
    values are recorded as ``twin run --set`` records its overrides."""
    if case.log is None:
        return None
    from twin.io.sim_log import RunRecorder  # noqa: PLC0415
    from twin.outputs import fresh_part_path  # noqa: PLC0415

    return RunRecorder(fresh_part_path(case.log), model, extra_metadata={"sweep_case": case.index},
                       overrides=case.texts)


def override_texts(values: Mapping[str, Any]) -> dict[str, str]:
    """Override values (field path -> value, as ``twin.api.run`` takes them) as a ``--set``
    would type them: each text reads back as its value (:func:`parse_axis`)."""
    return {key: _typed(value) for key, value in values.items()}


def _typed(value: Any) -> str:
    """The text of a value as ``--set`` takes it: a string bare when it reads back as itself
    (clay, -0.33 mm; not "clay"), else TOML; so that the API and the command line record
    one run alike."""
    value = _plain(value)
    if isinstance(value, str) and _bare_string(value) and _scalar(value, "") == value:
        return value
    return _toml(value)


def _toml(value: Any) -> str:
    """A scalar as TOML."""
    import json  # noqa: PLC0415

    if isinstance(value, bool):
        return "true" if value else "false"
    return json.dumps(value) if isinstance(value, str) else repr(value)


def _put_log(recorder: Any, case: Case, row: dict[str, Any]) -> None:
    """Close the log with the case's status and give it its name (``row["log"]``); a log
    that cannot be written, or one that appeared at its name meanwhile (without --force:
    kept, the case's log beside it), makes the case an error. An interrupted case's log is
    removed: its row has no figures, and an earlier log at its name (--force) stays."""
    from twin.outputs import OutputAppeared, part_path, put_in_place  # noqa: PLC0415

    if row.get("status") == INTERRUPTED:
        _discard_log(recorder, case)
        return
    log = case.log
    try:
        recorder.close(row["status"])
        put_in_place(part_path(log), log, replace=case.replace_log)
        row["log"] = str(log)
    except OutputAppeared as exc:
        row["status"] = f"{ERROR}: log {exc.one_line()}"
        row["log"] = str(exc.kept)
    except TwinInputError as exc:
        row["status"] = f"{ERROR}: log {exc.one_line()}"
    except OSError as exc:
        row["status"] = f"{ERROR}: log {log}: {exc.strerror or exc}"


def _discard_log(recorder: Any, case: Case) -> None:
    """Close an unfinished case's log and remove it (a stop: its row is ``interrupted``)."""
    from twin.outputs import part_path  # noqa: PLC0415

    part = part_path(case.log)
    try:
        recorder.close(INTERRUPTED)
    finally:
        if part.is_file() and not part.is_symlink():
            part.unlink(missing_ok=True)


def _interruptible(guard: Callable[[], AbstractContextManager]) -> AbstractContextManager:
    """``guard()`` where Ctrl-C reaches this process as KeyboardInterrupt; nothing in a pool
    worker (:func:`_worker_ignores_sigint`; the parent stops it): a handler set there would
    turn the terminal's Ctrl-C into an interrupt of the worker's case."""
    if signal.getsignal(signal.SIGINT) in (signal.SIG_IGN, _sigint_in_worker):
        return nullcontext()
    return guard()


def _sigint_in_worker(signum: int, frame: Any) -> None:  # pragma: no cover - in workers
    """A pool worker's SIGINT handler: nothing (the parent ends the worker). A handler, not
    SIG_IGN, because an ignored signal stays ignored in what the worker starts: a C compiler
    started by the worker went on for ~20 s after Ctrl-C."""


def _worker_ignores_sigint() -> None:  # pragma: no cover - runs in the pool's workers
    signal.signal(signal.SIGINT, _sigint_in_worker)


# ============================================================================================
# backends

#: called with (case index, row) as each case ends
OnResult = Callable[[int, dict[str, Any]], None]


def run_serial(cases: Sequence[Case], scenario_file: str, on_result: OnResult) -> None:
    """Every case in this process, one after the other (KeyboardInterrupt stops it)."""
    for case in cases:
        row = run_case(case, scenario_file, deliver=lambda row, case=case: on_result(
            case.index, _delivered(case, row)))
        if row.get("status") == INTERRUPTED:  # simulate() ends a run at Ctrl-C: stop here
            raise KeyboardInterrupt


def _delivered(case: Case, row: dict[str, Any]) -> dict[str, Any]:
    """The row as the table has it: the figures of a part of a run are not the case's."""
    if row.get("status") == INTERRUPTED:
        return dict(case.values) | {"status": INTERRUPTED}
    return row


def run_process_pool(cases: Sequence[Case], scenario_file: str, on_result: OnResult, *,
                     workers: int) -> None:
    """The cases in ``workers`` processes (spawned: a fresh interpreter, no forked threads).
    At KeyboardInterrupt the workers are stopped and the interrupt goes on."""
    import multiprocessing  # noqa: PLC0415

    pool = ProcessPoolExecutor(max_workers=workers, initializer=_worker_ignores_sigint,
                               mp_context=multiprocessing.get_context("spawn"))
    try:
        futures = {pool.submit(run_case, case, scenario_file): case for case in cases}
        for future in as_completed(futures):
            on_result(futures[future].index, _row_of(future, futures[future]))
    except BaseException:
        _stop_pool(pool)
        raise
    pool.shutdown(wait=True)


def _row_of(future: Any, case: Case) -> dict[str, Any]:
    """The row a worker returned; an error row when the worker itself failed (it died)."""
    try:
        return future.result()
    except Exception as exc:  # noqa: BLE001 - e.g. BrokenProcessPool: a worker was killed
        return dict(case.values) | {"status": f"{ERROR}: {type(exc).__name__}: {exc}"}


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Cancel what has not started and end the workers now (they ignore SIGINT)."""
    processes = list(getattr(pool, "_processes", {}).values())  # no public handle in 3.11
    for p in processes:
        p.terminate()
    # the pool's manager thread sees them end and reaps them: wait for it, as two threads
    # reaping one process at once can leave it listed as running
    pool.shutdown(wait=True, cancel_futures=True)


def run_dask(cases: Sequence[Case], scenario_file: str, on_result: OnResult, *,
             address: str, workers: int) -> None:
    """The cases on a Dask cluster: ``address`` ``local`` (a LocalCluster of ``workers``
    processes on 127.0.0.1, no dashboard) or a scheduler's ``tcp://host:port``."""
    client, cluster = dask_client(address, workers)
    futures: dict[Any, Case] = {}
    sweep_id = uuid.uuid4().hex[:12]  # task keys are the scheduler's: one sweep's are its own
    try:
        for case in cases:  # one by one: a Ctrl-C meanwhile cancels those already submitted
            futures[client.submit(run_case, case, scenario_file, pure=False,
                                  key=f"twin-sweep-{sweep_id}-case-{case.index}")] = case
        from distributed import as_completed as dask_completed  # noqa: PLC0415
        for future in dask_completed(futures):
            on_result(futures[future].index, _row_of(future, futures[future]))
    except BaseException:
        # before the client closes: on a running scheduler the queued cases would still run
        client.cancel([f for f in futures if not f.done()])
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def dask_client(address: str, workers: int) -> tuple[Any, Any]:
    """A distributed.Client (and the LocalCluster it runs on, or None for an address)."""
    try:
        from distributed import Client, LocalCluster  # noqa: PLC0415
    except ImportError:
        raise TwinInputError("needs the optional package dask[distributed]", field="--dask",
                             expected="pip install 'twin[sweep]'") from None
    if address == "local":
        # 127.0.0.1 and no dashboard: nothing listens beyond this machine (the default
        # dashboard binds all interfaces on :8787)
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None,
                               worker_dashboard_address=None,
                               silence_logs=logging.ERROR)  # not a warning per cancelled case
        client = Client(cluster)
        # the workers are in the terminal's process group: Ctrl-C is for this process to
        # handle (it closes the cluster), not a traceback from each worker
        client.run(_worker_ignores_sigint)
        return client, cluster
    try:
        return Client(address, timeout="10s"), None
    except (OSError, TimeoutError) as exc:
        raise TwinInputError(f"cannot reach the Dask scheduler ({exc})", field="--dask",
                             expected="the address of a running scheduler") from None


_DASK_ADDRESS = re.compile(r"^tcp://[^\s/:]+:[0-9]{1,5}$")


def check_dask_address(address: str) -> str:
    """``local`` or ``tcp://HOST:PORT``, else a TwinInputError naming --dask."""
    if address == "local" or (_DASK_ADDRESS.match(address)
                              and 0 < int(address.rsplit(":", 1)[1]) < 65536):
        return address
    raise TwinInputError(f"{address!r}", field="--dask",
                         expected="local, or a scheduler address tcp://HOST:PORT")
