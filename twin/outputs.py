"""Output files of the commands: checked before the work starts, written under a temporary
name and renamed when complete.

Why: a command that fails (a bad value, Ctrl-C, a full disk) must never lose a file the
user already had, and the checks come first so that a long computation is not thrown away
at its end because the output path was wrong.

The temporary name is ``OUT.<pid>.part``, beside ``OUT``: two commands writing the same
output at once do not write into one file. Without ``--force`` the final rename does not
replace a file that appeared at ``OUT`` while the command ran (another process wrote it):
the result is then kept beside it (``r.mcap``: ``r.new.mcap``), and the command ends with one
line naming both. A process killed outright (SIGKILL, a power cut) leaves its ``OUT.<pid>.part``
behind: the next command writing ``OUT`` removes it (:func:`fresh_part_path`).
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import glob
import os
import re
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

from twin.errors import TwinInputError

#: the command-line switch that lets an output replace an existing file
FORCE = "--force"
#: what a file being written is called until it is complete (after the process id)
PART_SUFFIX = ".part"
#: a process id as part_path writes it (ASCII digits, no leading zero)
_PID = re.compile(r"[1-9][0-9]*")
#: os.link errors that mean "this file system has no hard links", not "the target exists"
_NO_HARD_LINKS = {errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.ENOSYS, errno.EXDEV,
                  errno.EMLINK}


def file_name(text: str) -> Path:
    """The argparse type of every output file option (``-o``, ``--rrd``, ``--demo-fall``).

    An empty path (``-o "$OUT"`` with OUT unset) is refused as the parser reads it, before
    any work: commands read ``""`` as not given (the default output, or none at all) or as
    the current folder, without a word."""
    return _not_empty(text, "a file name")


def folder_name(text: str) -> Path:
    """The argparse type of every output folder option (``--logs``, ``--report``, ``-o
    DIR``): an empty one is refused as in :func:`file_name`."""
    return _not_empty(text, "a folder name")


def input_name(text: str) -> str:
    """The argparse type of every input file argument and option (a scenario, a log,
    ``--pump``, ``--mapping``...): an empty one is refused as in :func:`file_name`; it fell
    back to the bundled file (``twin modes ""``) or read the current folder. The text is
    kept as typed (the commands name it in their messages)."""
    _not_empty(text, "a file name")
    return text


def input_path(text: str) -> Path:
    """:func:`input_name` for the options that take a :class:`~pathlib.Path`."""
    return Path(input_name(text))


def _not_empty(text: str, expected: str) -> Path:
    if not text:  # argparse names the option: "argument -o/--output: ..."
        raise argparse.ArgumentTypeError(f"an empty path (expected {expected})")
    return Path(text)


def check_output(out: Path, *, field: str | None, force: bool, suffix: str | None = None,
                 inputs: Mapping[str, Path | str | None] | Iterable[Path | str | None] | None
                 = None, switch: str = FORCE) -> None:
    """Refuse an output path that cannot or must not be written; ``field`` is the option
    that named it (None: a default path), ``switch`` what sets ``force`` (``--force``; in
    the Python API ``overwrite=True``).

    ``inputs``: what each input is called in the message (``"input log"``) -> its path, or
    just the paths (each then called "input file"); an output onto an input is refused even
    with ``force``. ``suffix``: the extension the
    output must have (``".mcap"``), any when None."""
    if out.is_dir():
        raise TwinInputError("is a directory", file=out, field=field,
                             expected="a file name")
    named = inputs.items() if isinstance(inputs, Mapping) else [(None, p) for p in inputs or ()]
    for name, path in named:
        if path is not None and same_file(out, Path(path)):
            what = f"is the {name}: writing there would overwrite the input" if name else \
                "would overwrite an input file"
            raise TwinInputError(what, file=out, field=field, expected="another file name")
    if suffix is not None and out.name.lower() == suffix:  # Path(".mcap").suffix is ""
        raise TwinInputError("has no name before its extension", file=out, field=field,
                             expected=f"a name such as run{suffix}")
    if suffix is not None and out.suffix.lower() != suffix:
        raise TwinInputError(f"must be a {suffix} file", file=out, field=field,
                             expected=f"a name ending in {suffix}")
    check_parent_folder(out, field=field)
    if os.path.lexists(out) and not force:  # a dangling link too: the rename would refuse it
        raise TwinInputError("output exists", file=out, field=field,
                             expected=f"a new file name, or {switch}")
    if part_path(out).is_dir():
        raise TwinInputError("is a directory where the output's temporary file goes",
                             file=part_path(out), field=field, expected="no such directory")


def check_parent_folder(path: Path, *, field: str | None) -> None:
    """Refuse an output whose folder does not exist, is not a folder or cannot be written:
    found now, not after the work; a missing folder is not made (a mistyped path would
    silently put the output somewhere new)."""
    folder = path.parent
    if not folder.exists():
        raise TwinInputError("folder does not exist", file=folder, field=field)
    if not folder.is_dir():
        raise TwinInputError("is not a folder", file=folder, field=field)
    if not os.access(folder, os.W_OK):
        raise TwinInputError("folder is not writable", file=folder, field=field)


def check_folder(folder: Path, *, field: str, expected: str) -> None:
    """Refuse an output folder that is a file (or inside one) or cannot be written; one that
    does not exist yet is fine if its parent is a writable folder (as for an output file:
    :func:`check_parent_folder`). ``expected``: what the message asks for instead ("a
    folder for the logs")."""
    existing = next(f for f in (folder, *folder.parents) if f.exists())
    if not existing.is_dir():
        raise TwinInputError("is a file", file=existing, field=field,
                             expected=expected)
    if existing == folder:
        if not os.access(folder, os.W_OK):
            raise TwinInputError("folder is not writable", file=folder, field=field)
    else:
        check_parent_folder(folder, field=field)


def make_folder(folder: Path, *, field: str) -> None:
    """Create an output folder (its parent exists: :func:`check_folder`); a failure is one
    line naming it."""
    try:
        folder.mkdir(exist_ok=True)
    except OSError as exc:
        raise TwinInputError(f"cannot create the folder ({exc.strerror})", file=folder,
                             field=field) from None


def same_file(a: Path, b: Path) -> bool:
    """Whether ``a`` and ``b`` are one existing file (also through links)."""
    return a.exists() and b.exists() and a.samefile(b)  # also through links


def part_path(out: Path) -> Path:
    """The temporary name of ``out`` while this process writes it: beside it (the rename is
    atomic) and visible, with the process id (two runs onto one ``-o`` do not share it)."""
    return out.with_name(f"{out.name}.{os.getpid()}{PART_SUFFIX}")


def fresh_part_path(out: Path) -> Path:
    """:func:`part_path` of ``out`` for a command that starts writing it: the temporary files
    that ended writers left beside it are removed first (:func:`remove_stale_parts`)."""
    remove_stale_parts(out)
    return part_path(out)


def remove_stale_parts(out: Path, *, mine_too: bool = False) -> None:
    """Remove the ``OUT.<pid>.part`` files beside ``out`` whose writing process has ended
    (killed by SIGKILL, they stay forever). Only regular files of exactly that name: never a
    live process's (another command writing ``OUT``: its pid may be another user's, alive
    too), a folder or a link. ``mine_too``: this process's as well (it has stopped writing
    ``out``). Best effort: a file that cannot be removed stays, and the command goes on."""
    for part in out.parent.glob(f"{glob.escape(out.name)}.*{PART_SUFFIX}"):
        pid = part.name[len(out.name) + 1:-len(PART_SUFFIX)]
        if _PID.fullmatch(pid) and _writer_gone(int(pid), mine_too=mine_too) \
                and part.is_file() and not part.is_symlink():
            with contextlib.suppress(OSError):
                part.unlink()


def _writer_gone(pid: int, *, mine_too: bool) -> bool:
    """Whether process ``pid`` has ended (this process: ``mine_too``)."""
    if pid == os.getpid():
        return mine_too
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except OverflowError:  # beyond a C int: no process has it
        return True
    except OSError:  # PermissionError: alive, another user's
        return False
    return False


def kept_path(out: Path) -> Path:
    """Where a result goes when a file appeared at ``out`` while it was made."""
    return out.with_name(f"{out.stem}.new{out.suffix}")


@contextmanager
def written_atomically(out: Path, *, replace: bool, switch: str | None = FORCE
                       ) -> Iterator[Path]:
    """Yield the temporary path to write; on success it becomes ``out``, on any failure
    it is removed and ``out`` is untouched.

    ``replace`` (``switch``, ``--force``): an existing ``out`` is replaced. Without it, a
    file that appeared at ``out`` after :func:`check_output` is left alone, the result is
    kept at :func:`kept_path` (or the temporary name) and a :class:`TwinInputError` names
    both."""
    part = fresh_part_path(out)
    kept = None
    try:
        yield part
        put_in_place(part, out, replace=replace, switch=switch)
    except OutputAppeared as exc:
        kept = exc.kept
        raise
    finally:
        if kept != part and not part.is_dir():  # never remove what the user made there
            part.unlink(missing_ok=True)


class OutputAppeared(TwinInputError):
    """A file appeared at the output while the command ran; the result is at ``kept``.
    ``switch``: what would have replaced it (None: nothing can, ``twin run``)."""

    def __init__(self, out: Path, kept: Path, switch: str | None = FORCE) -> None:
        remedy = f"{switch} to replace it, or another output name" if switch else \
            "another output name"
        super().__init__(f"a file appeared here while the command ran: not replaced; the "
                         f"result is in {kept}", file=out, expected=remedy)
        self.kept = kept


def put_in_place(part: Path, out: Path, *, replace: bool, switch: str | None = FORCE) -> None:
    """Rename the finished ``part`` to ``out``. ``replace`` (``switch``, ``--force``): an
    existing ``out`` is replaced; without it, one that appeared after :func:`check_output`
    is left alone and :class:`OutputAppeared` names it and where the result went (beside
    it, at :func:`kept_path`, else still at ``part``; see :func:`_keep`). A rename that
    fails is a TwinInputError."""
    try:
        if replace:
            os.replace(part, out)
        elif not put_if_absent(part, out):
            raise OutputAppeared(out, _keep(part, out), switch)
    except OSError as exc:  # e.g. ``out`` became a directory while we worked
        raise TwinInputError(f"cannot write ({exc.strerror})", file=out) from None


def put_if_absent(part: Path, target: Path) -> bool:
    """Rename ``part`` to ``target`` unless something is there; False if something was.

    A hard link fails atomically when the target exists; where the file system has none,
    a check just before ``os.replace`` narrows the window to microseconds."""
    try:
        os.link(part, target)
    except FileExistsError:
        return False
    except OSError as exc:
        if exc.errno not in _NO_HARD_LINKS:
            raise
        if os.path.lexists(target):
            return False
        os.replace(part, target)
        return True
    part.unlink()
    return True


def _keep(part: Path, out: Path) -> Path:
    """Put the result at :func:`kept_path`, or ``r.new.<pid>.mcap`` if that is taken too (not
    left at ``part``: once this process has ended, the next command writing ``out`` would
    remove it as stale); where it is now (``part`` only if neither rename could be made)."""
    pid_kept = out.with_name(f"{out.stem}.new.{os.getpid()}{out.suffix}")
    for kept in (kept_path(out), pid_kept):
        try:
            if put_if_absent(part, kept):
                return kept
        except OSError:
            pass
    return part
