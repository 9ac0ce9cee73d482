"""A run log survives its writer being killed: the first part is recovered."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from mcap.records import Message
from mcap.stream_reader import StreamReader

from twin.errors import TwinInputError
from twin.io.reader import RunLog
from twin.io.synthetic import demo_topics, sample_values, write_synthetic_run

RATE_HZ = 1000.0
HALF_S = 1.0
CHUNK_BYTES = 32 * 1024  # ~20 ms of the demo topics at 1 kHz

# The child writes the demo topics at 1 kHz, says when it has written HALF_S seconds,
# then keeps writing (slowly) until it is killed: the kill lands in the middle of a run.
CHILD = textwrap.dedent(f"""
    import sys, time
    from twin.io.log import RunLogWriter
    from twin.io.synthetic import demo_topics, sample_values, transforms
    from twin.io.topics import TERRAIN
    topics = {{k: v for k, v in demo_topics().items() if k != TERRAIN}}
    order = list(enumerate(topics.items()))
    with RunLogWriter(sys.argv[1], topics=topics, chunk_size={CHUNK_BYTES},
                      attachments={{"scenario.toml": ("application/toml", b"x = 1")}}) as log:
        k = 0
        while True:
            t = k / {RATE_HZ}
            for i, (topic, spec) in order:
                log.write(topic, t, sample_values(topic, spec, i, t))
            log.write_transforms(t, transforms(t))
            if k == round({HALF_S} * {RATE_HZ}):
                print("HALF", flush=True)
            if k > round({HALF_S} * {RATE_HZ}):
                time.sleep(0.001)
            k += 1
""")


@pytest.fixture(scope="module")
def killed_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("killed") / "killed.mcap"
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(path)], stdout=subprocess.PIPE,
                             text=True)
    try:
        line = child.stdout.readline() if child.stdout else ""
        assert line.strip() == "HALF", f"writer did not start: {line!r}"
        os.kill(child.pid, signal.SIGKILL)
        child.wait(timeout=30)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == -signal.SIGKILL
    return path


def _topic_index(topic: str) -> int:
    from twin.io.topics import TERRAIN

    return [t for t in demo_topics() if t != TERRAIN].index(topic)


def test_plain_mcap_stream_reader_recovers_the_first_part(killed_log: Path) -> None:
    """mcap's own non-seeking reader reads every complete chunk, then hits the cut."""
    times = []
    with killed_log.open("rb") as fh:
        records = StreamReader(fh, validate_crcs=True).records
        with pytest.raises(Exception):  # noqa: B017 - the truncated tail; its type varies
            for record in records:
                if isinstance(record, Message):
                    times.append(record.log_time)
    assert max(times) >= (HALF_S - 0.1) * 1e9


def test_runlog_refuses_then_recovers_the_first_part(killed_log: Path) -> None:
    with pytest.raises(TwinInputError, match="truncated"):
        RunLog.open(killed_log)
    log = RunLog.open(killed_log, recover=True)
    assert log.recovered and not log.complete and log.run_end is None
    assert log.t_end_s >= HALF_S - 0.1
    assert log.attachments["scenario.toml"].data == b"x = 1"
    spec = demo_topics()["/pump"]
    pump = log.channels("/pump")
    n = pump.time.size
    # every sample from 0 on, none missing, with the values the child wrote
    assert np.array_equal(pump.time, np.arange(n) / RATE_HZ)
    k = n // 2
    assert [pump[f][k] for f in spec.names] == pytest.approx(sample_values(
        "/pump", spec, _topic_index("/pump"), pump.time[k]), rel=1e-13)
    # the topics stop within one chunk of each other
    ends = [log.channels(t).time[-1] for t in log.topics]
    assert max(ends) - min(ends) < 0.05
    assert log.transforms()["boom"].time_s[-1] >= HALF_S - 0.1


@pytest.fixture(scope="module")
def finished_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("cut") / "run.mcap"
    write_synthetic_run(path, duration_s=0.5, chunk_size=CHUNK_BYTES)
    return path


@pytest.mark.parametrize("fraction", [0.02, 0.3, 0.55, 0.8, 0.97, 0.999])
def test_a_log_cut_anywhere_reads_a_prefix(finished_log: Path, tmp_path: Path,
                                           fraction: float) -> None:
    data = finished_log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * fraction)])
    with pytest.raises(TwinInputError, match="truncated"):
        RunLog.open(cut)
    try:
        log = RunLog.open(cut, recover=True)
    except TwinInputError as exc:  # cut before the first chunk: said in one line
        assert "nothing to recover" in str(exc) and fraction < 0.1
        return
    full = RunLog.open(finished_log)
    for topic in log.topics:
        part, whole = log.channels(topic), full.channels(topic)
        n = part.time.size
        assert np.array_equal(part.time, whole.time[:n])
        for name in part:
            assert np.array_equal(part[name], whole[name][:n], equal_nan=True)


def test_a_damaged_attachment_of_a_recovered_log_is_refused(killed_log: Path,
                                                            tmp_path: Path) -> None:
    """Read without its summary, a log's attachments were not CRC-checked: a damaged
    scenario was used as it read."""
    data = bytearray(killed_log.read_bytes())
    data[data.index(b"x = 1") + len("x = ")] = ord("2")
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(TwinInputError) as info:
        RunLog.open(bad, recover=True)
    assert info.value.one_line() == (f"{bad}: corrupt MCAP attachment 'scenario.toml' (CRC "
                                     "mismatch) (expected an undamaged log)")
