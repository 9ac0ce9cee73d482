"""An option under its documented name with a first spelling kept as a hidden alias.

Times are spelled with their unit everywhere (``--duration-s``, ``--dt-s``); a command that
first took ``--duration`` or ``--dt`` keeps that spelling working, hidden from ``--help``,
so that no script breaks. An error names the spelling the user typed
(:func:`given_spelling`), and giving both at once is refused.
"""

from __future__ import annotations

import argparse
from typing import Any


class Spelled(argparse.Action):
    """Stores a value given under either of its spellings, and which one (``<dest>_flag``),
    so that an error names what the user typed; both spellings at once are refused."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        flag_attr = f"{self.dest}_flag"
        earlier = getattr(namespace, flag_attr, None)
        if earlier is not None and earlier != option_string:
            raise argparse.ArgumentError(self, f"given as {earlier} too (give one of them)")
        setattr(namespace, self.dest, values)
        setattr(namespace, flag_attr, option_string)


def add_with_alias(parser: argparse.ArgumentParser, flag: str, alias: str, *, dest: str,
                   type: Any = None, default: Any = None, **shown: Any) -> None:
    """``flag`` as documented (``shown``: its metavar and help), ``alias`` the same option
    hidden from ``--help``."""
    parser.add_argument(flag, dest=dest, type=type, default=default, action=Spelled, **shown)
    parser.add_argument(alias, dest=dest, type=type, default=default, action=Spelled,
                        help=argparse.SUPPRESS)


def given_spelling(args: argparse.Namespace, dest: str, flag: str) -> str:
    """The spelling of option ``dest`` the user typed (``flag``, the documented one, when
    the option was not given)."""
    return getattr(args, f"{dest}_flag", None) or flag
