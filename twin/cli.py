"""The ``twin`` command line.

Each sub-command lives in ``twin/commands/<name>.py`` with ``configure(parser)`` and
``execute(args) -> int``; it is imported only when used, so ``twin --help`` stays fast.
User errors (:class:`TwinInputError`) end with one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
from typing import NoReturn

from twin import __version__
from twin.errors import SimulationDiverged, TwinInputError

#: command -> one-line help. A command appears when its module exists.
COMMANDS = {
    "run": "run a scenario (dig cycle or machine demo), write an MCAP log, print a summary",
    "bench": "thesis test rigs as reproducible experiments (twin bench --list)",
    "machine": "machine model facts: reach, depth, dump height, cylinder strokes",
    "view": "turn a run log into a Rerun recording (.rrd) or open the viewer",
    "import": "import a field log (CSV/MCAP) into a twin MCAP log",
    "replay": "drive the twin with a field log",
    "compare": "error figures between a measured log and a run, per channel",
    "report": "plots and figures of one run log: an HTML page with PNGs",
    "calibrate": "fit grey-box parameters to a field or bench log",
    "sweep": "many runs over a parameter grid, locally or on a Dask cluster",
    "modes": "linearise a run at a time: its modes (frequency, damping, states taking part)",
}


def _module_name(cmd: str) -> str:
    return f"twin.commands.{cmd.replace('-', '_')}" if cmd != "import" else "twin.commands.import_"


def available_commands() -> list[str]:
    return [c for c in COMMANDS if importlib.util.find_spec(_module_name(c)) is not None]


class OneLineArgumentParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line: ``twin <command>: <message>``.

    argparse prints the whole usage block before its message (2-6 lines); the project's
    rule is one line on stderr and exit status 2 for every user error. ``--help`` is
    unchanged. Sub-parsers made by ``add_subparsers`` inherit the class."""

    #: command -> its sub-parser (filled by build_parser), to report unknown flags under it
    commands: dict[str, argparse.ArgumentParser]

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: {' '.join(message.split())}\n")


def build_parser(only: str | None = None) -> OneLineArgumentParser:
    parser = OneLineArgumentParser(prog="twin", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"twin {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    parser.commands = {}
    for cmd in available_commands():
        p = sub.add_parser(cmd, help=COMMANDS[cmd], description=COMMANDS[cmd])
        parser.commands[cmd] = p
        if only is None or cmd == only:
            importlib.import_module(_module_name(cmd)).configure(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    chosen = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(chosen if chosen in COMMANDS else None)
    args, unknown = parser.parse_known_args(argv)
    if unknown:  # argparse would name "twin", not the command the flag was given to
        parser.commands.get(args.command, parser).error(
            f"unrecognized arguments: {' '.join(unknown)}")
    if not args.command:  # usage on stderr in one line, as every other mistake
        print(f"twin: no command given (expected one of {', '.join(COMMANDS)}; twin --help)",
              file=sys.stderr)
        return 2
    module = importlib.import_module(_module_name(args.command))
    try:
        rc = int(module.execute(args) or 0)
    except TwinInputError as exc:
        print(f"twin {args.command}: {exc.one_line()}", file=sys.stderr)
        return 2
    except SimulationDiverged as exc:
        print(f"twin {args.command}: simulation diverged: {exc}", file=sys.stderr)
        return 3
    except KeyboardInterrupt:
        print(f"twin {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    if rc == 130:  # a command that caught the stop itself (to keep its results) says it too
        print(f"twin {args.command}: interrupted", file=sys.stderr)
    return rc


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
