"""Output files of the commands: checked before the work starts, written under a temporary
name and renamed when complete.

Why: a command that fails (a bad value, Ctrl-C, a full disk) must never lose a file the
user already had, and the checks come first so that a long computation is not thrown away
at its end because the output path was wrong.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

from twin.errors import TwinInputError

#: what a file being written is called until it is complete
PART_SUFFIX = ".part"


def check_output(out: Path, *, field: str | None, force: bool, suffix: str | None = None,
                 inputs: Mapping[str, Path | str | None] | Iterable[Path | str | None] | None
                 = None) -> None:
    """Refuse an output path that cannot or must not be written; ``field`` is the option
    that named it (None: a default path).

    ``inputs``: what each input is called in the message (``"input log"``) -> its path, or
    just the paths (each then called "input file"); an output onto an input is refused even
    with ``force``. ``suffix``: the extension the
    output must have (``".mcap"``), any when None."""
    if out.is_dir():
        raise TwinInputError("is a directory", file=out, field=field,
                             expected="a file name")
    named = inputs.items() if isinstance(inputs, Mapping) else [(None, p) for p in inputs or ()]
    for name, path in named:
        if path is not None and _same_file(out, Path(path)):
            what = f"is the {name}: writing there would overwrite the input" if name else \
                "would overwrite an input file"
            raise TwinInputError(what, file=out, field=field, expected="another file name")
    if suffix is not None and out.name.lower() == suffix:  # Path(".mcap").suffix is ""
        raise TwinInputError("has no name before its extension", file=out, field=field,
                             expected=f"a name such as run{suffix}")
    if suffix is not None and out.suffix.lower() != suffix:
        raise TwinInputError(f"must be a {suffix} file", file=out, field=field,
                             expected=f"a name ending in {suffix}")
    folder = out.parent
    if not folder.exists():
        raise TwinInputError("folder does not exist", file=folder, field=field)
    if not folder.is_dir():
        raise TwinInputError("is not a folder", file=folder, field=field)
    if not os.access(folder, os.W_OK):  # found now, not after the work
        raise TwinInputError("folder is not writable", file=folder, field=field)
    if out.exists() and not force:
        raise TwinInputError("output exists", file=out, field=field,
                             expected="a new file name, or --force")
    if part_path(out).is_dir():
        raise TwinInputError("is a directory where the output's temporary file goes",
                             file=part_path(out), field=field, expected="no such directory")


def _same_file(a: Path, b: Path) -> bool:
    return a.exists() and b.exists() and a.samefile(b)  # also through links


def part_path(out: Path) -> Path:
    """The temporary name of ``out`` while it is written (beside it: the rename is atomic)."""
    return out.with_name(out.name + PART_SUFFIX)


@contextmanager
def written_atomically(out: Path) -> Iterator[Path]:
    """Yield the temporary path to write; on success it replaces ``out``, on any failure
    it is removed and ``out`` is untouched."""
    part = part_path(out)
    try:
        yield part
        try:
            os.replace(part, out)
        except OSError as exc:  # e.g. ``out`` became a directory while we worked
            raise TwinInputError(f"cannot write ({exc.strerror})", file=out) from None
    finally:
        if not part.is_dir():  # never remove what the user made there
            part.unlink(missing_ok=True)
