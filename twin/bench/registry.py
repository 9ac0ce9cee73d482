"""Registry of the thesis test rigs: ``twin bench NAME [--flags] [--json]``.

A rig is a function returning a :class:`twin.results.RigResult`, registered with::

    @rig("fc-steady", "flow compensator held at a spool position (Tables 7.2/7.3)",
         params={"q-in-lpm": (float, 10.0, "inlet flow, l/min"),
                 "x-mm": (float, 4.2, "spool position, mm")})
    def fc_steady(q_in_lpm: float, x_mm: float, params_file: str | None = None) -> RigResult:
        ...

Flag names may use ``-`` or ``_``; the function receives them as Python identifiers. Every
rig also accepts ``--params FILE`` (an alternative parameter file, passed as ``params_file``
if the function has that argument) and ``--json``.

Rig modules are imported lazily (``RIG_MODULES``) the first time the registry is queried,
so a module registers its rigs simply by being listed there.

The command-line side (``configure_parser`` / ``run_cli``) is what ``twin/commands/bench.py``
exposes as ``configure`` / ``execute``.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from twin.commands import jsonout
from twin.errors import TwinInputError
from twin.outputs import input_name
from twin.results import RigResult

#: modules whose import registers rigs (missing ones are skipped)
RIG_MODULES = ("twin.bench.pump_rigs", "twin.bench.valve_rigs")

#: (type, default, help) or (type, default, help, (lowest, highest)): numbers outside the
#: closed range (a bound of None is open) are refused before the rig runs
ParamDecl = tuple[Any, ...]


@dataclass(frozen=True)
class RigSpec:
    name: str
    help: str
    func: Callable[..., RigResult]
    params: dict[str, ParamDecl] = field(default_factory=dict)
    #: parameter file keys the rig sets itself (``--set`` refuses them), with what sets them
    fixed: dict[str, str] = field(default_factory=dict)
    #: what of the parameter files the rig reads (files ``pump``/``valve``, groups ``fc.``,
    #: keys): ``--set`` refuses anything else, which the rig would ignore; empty: both files
    reads: tuple[str, ...] = ()

    def defaults(self) -> dict[str, Any]:
        return {_ident(k): v[1] for k, v in self.params.items()}

    def accepts_params_file(self) -> bool:
        return "params_file" in inspect.signature(self.func).parameters

    def accepts_param_sets(self) -> bool:
        """Whether the rig takes ``--set KEY=VALUE`` (``param_sets``, twin.bench.parameters)."""
        return "param_sets" in inspect.signature(self.func).parameters


_RIGS: dict[str, RigSpec] = {}
_loaded = False


def _ident(flag: str) -> str:
    return flag.lstrip("-").replace("-", "_")


def _flag(name: str) -> str:
    return "--" + _ident(name).replace("_", "-")


def rig(name: str, help: str, params: dict[str, ParamDecl] | None = None,
        fixed: dict[str, str] | None = None, reads: tuple[str, ...] = ()):
    """Decorator: register a rig ``name``; ``params`` = ``{flag: (type, default, help)}``,
    optionally with a fourth element ``(lowest, highest)`` (see :data:`ParamDecl`);
    ``fixed`` and ``reads``: what ``--set`` may change (see :class:`RigSpec`)."""

    def register(func: Callable[..., RigResult]) -> Callable[..., RigResult]:
        if name in _RIGS and _RIGS[name].func is not func:
            raise ValueError(f"rig {name!r} registered twice")
        _RIGS[name] = RigSpec(name, help, func, dict(params or {}), dict(fixed or {}),
                              tuple(reads))
        return func

    return register


def _load_modules() -> None:
    global _loaded
    if _loaded:
        return
    _loaded = True
    for mod in RIG_MODULES:
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as exc:
            if exc.name != mod:  # a missing dependency inside the module is a real error
                raise


def list_rigs() -> list[RigSpec]:
    """All registered rigs, sorted by name."""
    _load_modules()
    return [_RIGS[k] for k in sorted(_RIGS)]


def get_rig(name: str) -> RigSpec:
    """The rig called ``name``; TwinInputError naming the known rigs otherwise."""
    _load_modules()
    if name not in _RIGS:
        known = ", ".join(sorted(_RIGS)) or "none registered"
        raise TwinInputError(f"unknown rig {name!r}", field="rig", expected=f"one of: {known}")
    return _RIGS[name]


def run_rig(name: str, params_file: str | None = None, sets: Sequence[str] = (),
            **kwargs: Any) -> RigResult:
    """Run rig ``name`` with its defaults overridden by ``kwargs`` (Python names); ``sets``:
    parameter values as ``--set`` takes them (``"fc.preload_shift=-0.2 mm"``)."""
    spec = get_rig(name)
    args = spec.defaults()
    for key, value in kwargs.items():
        ident = _ident(key)
        if ident not in args:
            raise TwinInputError(f"unknown option {_flag(key)}", field=f"rig {name}",
                                 expected=", ".join(_flag(k) for k in spec.params) or "none")
        args[ident] = value
    for flag, decl in spec.params.items():
        _check_range(name, flag, decl, args[_ident(flag)])
    if params_file is not None:
        if not spec.accepts_params_file():
            raise TwinInputError("this rig takes no parameter file", field="--params")
        args["params_file"] = params_file
    if sets:
        if not spec.accepts_param_sets():
            raise TwinInputError("this rig takes no parameter values", field="--set")
        from twin.bench.parameters import parse_rig_sets  # noqa: PLC0415

        args["param_sets"] = parse_rig_sets(sets, spec.fixed, spec.reads)
    result = spec.func(**args)
    if sets:  # the figures say what they were computed with
        result.notes.append("--set " + ", ".join(f"{k}={v}" for k, v in args["param_sets"]))
    _note_missing_figures(result)
    return result


def _is_missing(value: Any) -> bool:
    return value is None or (isinstance(value, float) and not math.isfinite(value))


def _note_missing_figures(result: RigResult) -> None:
    """A figure a rig could not compute (None or NaN: null in --json) is named in a note,
    unless the rig's own notes already say why."""
    unexplained = [k for k, v in result.scalars.items()
                   if _is_missing(v) and not any(k in note for note in result.notes)]
    if unexplained:
        result.notes.append(f"not computed in this run: {', '.join(unexplained)}")


def _check_range(rig_name: str, flag: str, decl: ParamDecl, value: Any) -> None:
    """One-line refusal of a number that is not finite or outside the declared range."""
    typ = decl[0]
    if typ not in (int, float) or isinstance(value, bool):
        return
    if not isinstance(value, int | float) or not math.isfinite(value):
        raise TwinInputError(f"{_flag(flag)} = {value!r}", field=f"rig {rig_name}",
                             expected="a finite number")
    if len(decl) < 4:
        return
    low, high = decl[3]
    if (low is not None and value < low) or (high is not None and value > high):
        if low is not None and high is not None:
            expected = f"between {low:g} and {high:g}"
        else:
            expected = f">= {low:g}" if low is not None else f"<= {high:g}"
        raise TwinInputError(f"{_flag(flag)} = {value:g}", field=f"rig {rig_name}",
                             expected=f"{expected} ({decl[2]})")


# ---------------------------------------------------------------------------------------
# command line (twin bench)
# ---------------------------------------------------------------------------------------
def configure_parser(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("name", nargs="?", help="rig name (see --list)")
    parser.add_argument("--list", action="store_true", help="list the rigs and their flags")
    # after --list (a rig's --json comes after its name, in rig_args)
    parser.add_argument("--json", action="store_true",
                        help="with --list: one JSON object, rig name -> description")
    parser.add_argument("rig_args", nargs=argparse.REMAINDER,
                        help="rig flags (--FLAG VALUE ...), --params FILE, --set KEY=VALUE "
                             "(a pump or valve parameter with its unit, repeatable), --json, "
                             "--series (with --json); twin bench NAME --help lists them")


#: words a boolean rig flag takes (any case); anything else is refused, not read as False
TRUE_WORDS = ("1", "true", "yes", "on")
FALSE_WORDS = ("0", "false", "no", "off")


def parse_bool(text: str) -> bool:
    """``--peak true`` -> True; a word that is neither true nor false is an error (argparse
    turns the ArgumentTypeError into its one-line usage error)."""
    word = text.strip().lower()
    if word in TRUE_WORDS or word in FALSE_WORDS:
        return word in TRUE_WORDS
    raise argparse.ArgumentTypeError(
        f"{text!r} is not a boolean (expected one of {', '.join(TRUE_WORDS + FALSE_WORDS)})")


def _rig_parser(spec: RigSpec) -> argparse.ArgumentParser:
    from twin.cli import OneLineArgumentParser

    p = OneLineArgumentParser(prog=f"twin bench {spec.name}", description=spec.help)
    for flag, (typ, default, doc, *_) in spec.params.items():
        if typ is bool:
            p.add_argument(_flag(flag), dest=_ident(flag), default=default, type=parse_bool,
                           help=f"{doc} (default {default})")
        else:
            p.add_argument(_flag(flag), dest=_ident(flag), type=typ, default=default,
                           help=f"{doc} (default {default})")
    p.add_argument("--params", dest="params_file", default=None, type=input_name,
                   help="parameter file replacing the bundled one")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="a pump or valve parameter for this run, by its file key with its "
                        "unit (fc.preload_shift=-0.2 mm); repeatable")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--series", action="store_true", help="with --json: include time series")
    return p


def _print_table(result: RigResult) -> None:
    print(f"rig {result.name}")
    width = max((len(k) for k in result.scalars), default=0)
    for key, value in result.scalars.items():
        txt = "n/a" if _is_missing(value) else f"{value:.6g}" if isinstance(value, float) \
            else value
        print(f"  {key:<{width}}  {txt}")
    for note in result.notes:
        print(f"  note: {note}")


def _print_list(as_json: bool) -> None:
    """The rigs: a table of names, descriptions and flags, or ``{name: description}``."""
    if as_json:
        print(jsonout.dumps({spec.name: spec.help for spec in list_rigs()}, indent=1))
        return
    for spec in list_rigs():
        flags = " ".join(f"{_flag(k)} {v[1]}" for k, v in spec.params.items())
        print(f"{spec.name:<18} {spec.help}")
        if flags:
            print(f"{'':<18} {flags}")


def run_cli(args: argparse.Namespace) -> int:
    """Execute ``twin bench``: list rigs, or run one and print its result."""
    if args.list or args.name is None:  # an empty name ("$RIG" unset) is refused below
        _print_list(as_json=args.json)
        return 0
    spec = get_rig(args.name)
    parser = _rig_parser(spec)
    try:
        ns = parser.parse_args(args.rig_args)
    except SystemExit as exc:  # argparse already printed its one-line usage error
        return 0 if exc.code == 0 else 2
    ns.json = ns.json or args.json  # given before the rig's name
    if ns.series and not ns.json:  # the table has no place for series: it was ignored
        raise TwinInputError("time series are printed in the JSON only", field="--series",
                             expected="--json as well")
    kwargs = {_ident(k): getattr(ns, _ident(k)) for k in spec.params}
    result = run_rig(spec.name, params_file=ns.params_file, sets=ns.sets, **kwargs)
    if ns.json:
        print(jsonout.dumps(result.to_json(with_series=ns.series)))
    else:
        _print_table(result)
    return 0
