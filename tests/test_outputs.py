"""twin.outputs: output paths checked before the work, files written whole or not at all."""

import errno
import os

import pytest

from twin.errors import TwinInputError
from twin.outputs import check_output, part_path, written_atomically


def test_named_and_unnamed_inputs_are_never_overwritten(tmp_path):
    log = tmp_path / "log.csv"
    log.write_text("x")
    with pytest.raises(TwinInputError, match="is the field log: writing there would overwrite"):
        check_output(log, field="-o", force=True, inputs={"field log": log})
    with pytest.raises(TwinInputError, match="would overwrite an input file"):
        check_output(log, field="-o", force=True, inputs=[None, log])
    check_output(tmp_path / "new.csv", field="-o", force=False, inputs=[log])


def test_a_folder_that_is_not_writable_is_refused(tmp_path, monkeypatch):
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda path, mode: False if mode == os.W_OK
                        else real_access(path, mode))
    with pytest.raises(TwinInputError, match="folder is not writable"):
        check_output(tmp_path / "out.mcap", field="-o", force=False, suffix=".mcap")


def test_existing_output_needs_force_and_suffix_is_checked(tmp_path):
    out = tmp_path / "out.mcap"
    out.write_bytes(b"old")
    with pytest.raises(TwinInputError, match="output exists"):
        check_output(out, field="-o", force=False, suffix=".mcap")
    check_output(out, field="-o", force=True, suffix=".mcap")
    with pytest.raises(TwinInputError, match="must be a .toml file"):
        check_output(out, field="-o", force=True, suffix=".toml")


def test_written_atomically_keeps_the_old_file_on_failure(tmp_path):
    out = tmp_path / "out.json"
    out.write_text("old")
    with pytest.raises(RuntimeError), written_atomically(out, replace=True) as part:
        part.write_text("half")
        raise RuntimeError
    assert out.read_text() == "old" and not part_path(out).exists()
    with written_atomically(out, replace=True) as part:
        part.write_text("new")
    assert out.read_text() == "new" and not part_path(out).exists()


def test_a_directory_at_the_temporary_name_is_refused_and_kept(tmp_path):
    """OUT.part a directory: five commands crashed (IsADirectoryError, re-raised from the
    clean-up); now one line before the work, and the directory is left alone."""
    out = tmp_path / "out.mcap"
    part_path(out).mkdir()
    with pytest.raises(TwinInputError, match="temporary file"):
        check_output(out, field="-o", force=False, suffix=".mcap")
    with pytest.raises(IsADirectoryError), written_atomically(out, replace=True) as part:
        part.write_bytes(b"x")  # the writer's own error, not one from the clean-up
    assert part_path(out).is_dir() and not out.exists()


def test_a_name_that_is_only_the_extension_is_refused_clearly(tmp_path):
    with pytest.raises(TwinInputError, match="has no name before its extension"):
        check_output(tmp_path / ".mcap", field="-o", force=False, suffix=".mcap")


def test_a_file_that_appears_meanwhile_is_not_replaced_and_the_result_is_kept(tmp_path):
    """The output was checked absent, then another process wrote it while the command ran:
    os.replace replaced it silently without --force. Now both are kept, in one line."""
    out = tmp_path / "out.mcap"
    with pytest.raises(TwinInputError) as err, written_atomically(out, replace=False) as part:
        part.write_bytes(b"our result")
        out.write_bytes(b"another process's file")
    assert out.read_bytes() == b"another process's file"
    kept = tmp_path / "out.new.mcap"
    assert kept.read_bytes() == b"our result"
    assert str(err.value) == (f"{out}: a file appeared here while the command ran: not "
                              f"replaced; the result is in {kept} (expected --force to "
                              f"replace it, or another output name)")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.mcap", "out.new.mcap"]


def test_when_the_kept_name_is_taken_too_the_result_is_kept_by_the_process_id(tmp_path):
    """Not at its temporary name: a later command writing OUT would remove that as stale."""
    out = tmp_path / "out.mcap"
    (tmp_path / "out.new.mcap").write_bytes(b"an earlier kept result")
    pid_kept = tmp_path / f"out.new.{os.getpid()}.mcap"
    with pytest.raises(TwinInputError, match=f"the result is in {pid_kept}"), \
            written_atomically(out, replace=False) as part:
        part.write_bytes(b"our result")
        out.write_bytes(b"another process's file")
    assert pid_kept.read_bytes() == b"our result" and not part.exists()
    assert (tmp_path / "out.new.mcap").read_bytes() == b"an earlier kept result"
    assert out.read_bytes() == b"another process's file"


def test_when_both_kept_names_are_taken_the_result_stays_at_its_temporary_name(tmp_path):
    out = tmp_path / "out.mcap"
    (tmp_path / "out.new.mcap").write_bytes(b"an earlier kept result")
    (tmp_path / f"out.new.{os.getpid()}.mcap").write_bytes(b"another")
    with pytest.raises(TwinInputError, match="the result is in .*out.mcap.[0-9]+.part"), \
            written_atomically(out, replace=False) as part:
        part.write_bytes(b"our result")
        out.write_bytes(b"another process's file")
    assert part.read_bytes() == b"our result"


def test_without_hard_links_a_check_before_the_rename_still_refuses(tmp_path, monkeypatch):
    def no_links(src, dst):
        raise OSError(errno.EPERM, "Operation not permitted")

    monkeypatch.setattr(os, "link", no_links)
    out = tmp_path / "out.json"
    with written_atomically(out, replace=False) as part:
        part.write_text("new")
    assert out.read_text() == "new"
    with pytest.raises(TwinInputError, match="appeared"), \
            written_atomically(tmp_path / "b.json", replace=False) as part:
        part.write_text("ours")
        (tmp_path / "b.json").write_text("theirs")
    assert (tmp_path / "b.json").read_text() == "theirs"
    assert (tmp_path / "b.new.json").read_text() == "ours"


def test_the_temporary_name_is_a_visible_sibling_unique_to_the_process(tmp_path):
    """Two runs writing the same -o shared OUT.part and wrote into one file."""
    out = tmp_path / "run.mcap"
    assert part_path(out).parent == tmp_path
    assert part_path(out).name == f"run.mcap.{os.getpid()}.part"


def test_a_dangling_link_at_the_output_is_refused_before_the_work(tmp_path):
    """Not after it: the final rename without --force refuses anything at OUT."""
    out = tmp_path / "out.mcap"
    out.symlink_to(tmp_path / "gone.mcap")
    with pytest.raises(TwinInputError, match="output exists"):
        check_output(out, field="-o", force=False, suffix=".mcap")


def test_put_in_place_keeps_a_file_that_appeared_unless_told_to_replace_it(tmp_path):
    """The rename of written_atomically, for results written elsewhere (a sweep's case
    logs, written by the workers)."""
    from twin.outputs import OutputAppeared, put_in_place

    out, part = tmp_path / "case.mcap", tmp_path / "case.mcap.1.part"
    out.write_bytes(b"theirs")
    part.write_bytes(b"ours")
    with pytest.raises(OutputAppeared) as err:
        put_in_place(part, out, replace=False)
    assert err.value.kept == tmp_path / "case.new.mcap" and str(err.value.kept) in str(err.value)
    assert out.read_bytes() == b"theirs" and err.value.kept.read_bytes() == b"ours"
    part.write_bytes(b"ours again")
    put_in_place(part, out, replace=True)
    assert out.read_bytes() == b"ours again" and not part.exists()


def _a_pid_no_process_has() -> int:
    with open("/proc/sys/kernel/pid_max") as f:
        return int(f.read()) + 1


def test_starting_to_write_removes_only_the_parts_of_ended_writers(tmp_path):
    """A run killed by SIGKILL leaves OUT.<pid>.part behind forever: the next command writing
    OUT removes it, but never a live process's (another command writing OUT), a file of
    another name, a folder or a link."""
    import subprocess

    out = tmp_path / "run.mcap"
    dead = tmp_path / f"run.mcap.{_a_pid_no_process_has()}.part"
    dead.write_bytes(b"killed mid-run")
    with subprocess.Popen(["sleep", "60"]) as live_process:
        try:
            live = tmp_path / f"run.mcap.{live_process.pid}.part"
            live.write_bytes(b"another run, still writing")
            kept = {name: tmp_path / name for name in (
                "run.mcap.notes.part", "run.mcap.0.part", "run.mcap.01.part", "other.mcap.9.part",
                "run.mcap.4999999.txt", "xrun.mcap.4999999.part", "run.mcap.4999999.part.old")}
            for path in kept.values():
                path.write_bytes(b"the user's")
            folder = tmp_path / "run.mcap.4999998.part"
            folder.mkdir()
            link = tmp_path / "run.mcap.4999997.part"
            link.symlink_to(tmp_path / "run.mcap.notes.part")
            with written_atomically(out, replace=False) as part:
                part.write_bytes(b"new")
            assert not dead.exists()
            assert live.read_bytes() == b"another run, still writing"
            assert all(p.read_bytes() == b"the user's" for p in kept.values())
            assert folder.is_dir() and link.is_symlink() and out.read_bytes() == b"new"
        finally:
            live_process.kill()
