"""A report folder (``index.html`` and its figures), written all or nothing.

Shared by ``twin compare --report DIR`` and ``twin report RUN -o DIR``. Why all or nothing:
a half-written report would block (or, with ``--force``, mix with) the next one, and a
report that fails must not cost the user the one already there. So every file is first
drawn under its temporary name (:func:`twin.outputs.part_path`); only when all are drawn
are they renamed into place, the index last. A failure removes the temporary files and the
folder the report created (only the report's own: its parent must exist); the files already in
the folder are untouched.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

from twin.errors import TwinInputError
from twin.outputs import check_folder, fresh_part_path, make_folder, put_if_absent, same_file

INDEX = "index.html"
#: what a refused folder is asked to be instead, when the command has no --force
NO_FORCE = "an empty or new directory, or remove it"


def check_report_dir(out: Path, files: Sequence[Path], *, field: str = "--report",
                     force: bool = False, expected: str = NO_FORCE,
                     inputs: Mapping[str, Path] | None = None) -> None:
    """Refuse a report folder that is a file (or inside one), or (unless ``force``) that
    already holds one of ``files``; ``expected`` is the remedy the message names.
    ``inputs``: what each input is called (``"input log"``) -> its path; one of ``files``
    that is an input is refused even with ``force`` (the report would replace it)."""
    check_folder(out, field=field, expected="a directory for the report")
    for name, source in (inputs or {}).items():
        for path in files:
            if same_file(path, source):
                raise TwinInputError(f"is the {name}: the report would overwrite it",
                                     file=path, field=field,
                                     expected="another directory for the report")
    for path in files:
        if path.is_dir() or (path.exists() and not force):
            raise TwinInputError("a report is already here", file=path, field=field,
                                 expected=expected)


def write_report_files(out: Path, writers: Mapping[str, Callable[[Path], object]], *,
                       field: str = "--report", force: bool = False,
                       expected: str = NO_FORCE) -> list[Path]:
    """Write ``out/<name>`` for each ``name -> writer``, in order (put the index last).

    Each ``writer(path)`` writes its whole file at the temporary ``path`` it is given (pass
    matplotlib an explicit ``format``: the name ends in ``.part``). Returns the final paths.
    ``force``: files already there are replaced; without it they are refused, before
    anything is drawn and again (a file that appeared meanwhile) at the rename."""
    finals = [out / name for name in writers]
    check_report_dir(out, finals, field=field, force=force, expected=expected)
    made = None if out.exists() else out  # its parent exists (check_report_dir)
    parts: list[Path] = []
    placed: list[Path] = []
    try:
        make_folder(out, field=field)
        for final, writer in zip(finals, writers.values(), strict=True):
            # named before drawing, so that a half-drawn file is removed too; earlier
            # writers' leftovers (a killed report) are cleared
            parts.append(fresh_part_path(final))
            writer(parts[-1])
        for part, final in zip(parts, finals, strict=True):
            _rename(part, final, force=force, field=field, expected=expected)
            placed.append(final)
    except BaseException:
        _remove([*parts, *([] if force else placed)], made)
        raise
    return finals


def _rename(part: Path, final: Path, *, force: bool, field: str, expected: str) -> None:
    """``part`` to ``final``; without ``force``, never over a file that appeared there."""
    try:
        if force:
            os.replace(part, final)
        elif not put_if_absent(part, final):
            raise TwinInputError("a file appeared here while the report was written",
                                 file=final, field=field, expected=expected)
    except OSError as exc:
        raise TwinInputError(f"cannot write ({exc.strerror})", file=final,
                             field=field) from None


def _remove(files: Sequence[Path], made: Path | None) -> None:
    """Undo a failed report: its files, then the folder it made (None: it made none), if
    that is empty."""
    for path in files:
        path.unlink(missing_ok=True)
    if made is not None:
        with contextlib.suppress(OSError):  # not empty (someone else wrote there), or gone
            made.rmdir()


def fmt_figure(value: object) -> str:
    """A figure as a report page shows it: 4 significant digits, integers, words and flags
    as they are, "n/a" for one that could not be computed (None)."""
    if value is None:
        return "n/a"
    if isinstance(value, bool | int | str):
        return str(value)
    return f"{value:.4g}"
