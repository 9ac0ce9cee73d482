"""The report folder of ``twin compare --report`` and ``twin report -o``: all or nothing."""

from __future__ import annotations

import pytest

from twin.analysis import report_folder
from twin.analysis.report_folder import INDEX, write_report_files


def _failing(path):
    path.write_text("half a figure")
    raise RuntimeError("the figure could not be drawn")


def test_a_failed_report_removes_the_folder_it_made(tmp_path):
    out = tmp_path / "new"
    with pytest.raises(RuntimeError):
        write_report_files(out, {"a.png": lambda p: p.write_text("a"), INDEX: _failing})
    assert list(tmp_path.iterdir()) == []


def test_a_failed_report_keeps_a_folder_that_was_there_and_its_files(tmp_path):
    (tmp_path / "mine.txt").write_text("mine")
    with pytest.raises(RuntimeError):
        write_report_files(tmp_path, {"a.png": lambda p: p.write_text("a"), INDEX: _failing})
    assert [(p.name, p.read_text()) for p in tmp_path.iterdir()] == [("mine.txt", "mine")]


def test_undoing_a_report_takes_the_one_folder_it_made_or_none(tmp_path):
    """_remove took a list of folders that held one at most: now the folder or None."""
    made, part = tmp_path / "made", tmp_path / "kept" / "a.png.1.part"
    made.mkdir()
    part.parent.mkdir()
    part.write_text("half")
    report_folder._remove([part], None)
    assert not part.exists() and part.parent.is_dir()
    report_folder._remove([], made)
    assert not made.exists()
    report_folder._remove([], made)  # already gone: nothing to undo, no error
