"""User-facing errors.

Everything a user can get wrong (a file, a field, a value) raises :class:`TwinInputError`.
The CLI turns it into one line on stderr and exit status 2, without a traceback.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any


class TwinInputError(Exception):
    """A bad input: names the file, the field and what was expected."""

    def __init__(
        self,
        problem: str,
        *,
        file: str | Path | None = None,
        field: str | None = None,
        expected: str | None = None,
    ) -> None:
        self.file = str(file) if file is not None else None
        self.field = field
        self.problem = problem
        self.expected = expected
        super().__init__(self.one_line())

    def one_line(self) -> str:
        where = ""
        if self.file:
            where = self.file
        if self.field:
            where = f"{where}: {self.field}" if where else self.field
        text = f"{where}: {self.problem}" if where else self.problem
        if self.expected:
            text += f" (expected {self.expected})"
        return " ".join(text.split())


class SimulationDiverged(RuntimeError):
    """A run left the physically meaningful region (NaN, runaway pressure...).

    ``summary``: the run's figures up to the last good step (a
    :class:`twin.cosim.RunSummary` with status ``"diverged"``) when the run got that far;
    ``log``: where the log of the run so far was kept, if anywhere."""

    def __init__(self, message: str, *, summary: Any = None,
                 log: str | Path | None = None) -> None:
        super().__init__(message)
        self.summary = summary
        self.log = log

    def in_scenario(self, scenario: str | Path, log: str | Path | None = None
                    ) -> SimulationDiverged:
        """The same divergence named by its scenario file (and where its log was kept), as
        every command and the API report it; the figures so far go with it."""
        kept = f"; the log so far is in {log}" if log is not None else ""
        return SimulationDiverged(f"{scenario}: {self}{kept}", summary=self.summary,
                                  log=log if log is not None else self.log)
