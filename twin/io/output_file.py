"""Output files of the commands: checked before any work, written whole or not at all.

The rule (README, user errors): an existing output is never truncated or replaced by a
failed command, and replaced by a successful one only with ``--force``. A command calls
:func:`check_output` before it reads or computes anything, then writes into
:func:`replacing`'s temporary ``.<name>.part`` beside the output, which is renamed over it
only when the writing finished.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from twin.errors import TwinInputError


def check_output(out: Path, *, suffix: str, inputs: Iterable[str | Path | None] = (),
                 force: bool = False, field: str = "-o") -> None:
    """Refuse ``out`` (one line naming it and ``field``) when it is one of ``inputs``, a
    directory, not a ``suffix`` file, in a folder that does not exist, or exists and
    ``force`` is not given."""
    if out.exists() and any(p is not None and Path(p).exists()
                            and out.resolve() == Path(p).resolve() for p in inputs):
        raise TwinInputError("would overwrite an input file", file=out, field=field,
                             expected="another output path")
    if out.is_dir():
        raise TwinInputError("is a directory", file=out, field=field,
                             expected=f"a file name ending in {suffix}")
    if out.suffix.lower() != suffix:
        raise TwinInputError(f"not a {suffix} file name", file=out, field=field,
                             expected=f"a name ending in {suffix}")
    if not out.parent.is_dir():
        raise TwinInputError("the folder does not exist", file=out, field=field,
                             expected="an output in an existing folder")
    if out.exists() and not force:
        raise TwinInputError("output exists", file=out, field=field,
                             expected="a new file name, or --force to replace it")


def part_path(out: Path) -> Path:
    """The temporary file an output is written to before it is renamed."""
    return out.with_name(f".{out.name}.part")


@contextmanager
def replacing(out: Path) -> Iterator[Path]:
    """Yields the temporary path to write; renames it to ``out`` when the block ends
    normally, removes it otherwise (``out`` is then untouched)."""
    tmp = part_path(out)
    try:
        yield tmp
        try:
            os.replace(tmp, out)
        except OSError as exc:  # e.g. a directory made at ``out`` while the command ran
            raise TwinInputError(f"cannot write ({exc.strerror})", file=out) from None
    finally:
        tmp.unlink(missing_ok=True)
