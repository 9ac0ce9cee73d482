"""The bundled SYNTHETIC field log, and short pieces of it for fast command tests."""

from __future__ import annotations

from pathlib import Path

from twin.resources import data_path

SAMPLE = data_path("sample/SYNTHETIC_es850_bucket_1500rpm.csv")


def short_log(folder: Path, rows: int) -> Path:
    """``folder``/short.csv: the sample log's comments and header and its first ``rows``
    samples (200 Hz: 100 rows are 0.5 s)."""
    lines = SAMPLE.read_text().splitlines()
    header = [i for i, line in enumerate(lines) if not line.startswith("#")][0]
    short = folder / "short.csv"
    short.write_text("\n".join(lines[: header + 1 + rows]) + "\n")
    return short
