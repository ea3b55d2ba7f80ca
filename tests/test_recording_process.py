"""The recording written by a second process (sims/output/writer.py) is the one write_recording writes."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from sims.config.tree import FlightConfig
from sims.output.recording import write_recording
from sims.output.writer import RecordingWriter, RecordingWriteError
from sims.flight.run import run_flight

# A fresh recording has its own row ids and start time; everything else is the flight's.
_PER_RECORDING = {"rerun.controls.RowId", "RecordingInfo:start_time"}


def _content(path):
    out = []
    for chunk in RrdReader(str(path)).stream().to_chunks():
        batch = chunk.to_record_batch()
        names = [n for n in batch.schema.names if n not in _PER_RECORDING]
        out.append((chunk.entity_path, chunk.is_static, names, [batch.column(n) for n in names]))
    return out


def _ignores_sigint(pid: int) -> bool:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigIgn:"):
            return bool(int(line.split()[1], 16) >> (signal.SIGINT - 1) & 1)
    return False


@pytest.fixture(scope="module")
def flight():
    return run_flight(FlightConfig(duration=1.0))


def test_the_writer_process_writes_what_write_recording_writes(flight, tmp_path):
    reference = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]])
    here = write_recording(flight, tmp_path / "here.rrd", reference_path=reference, title="spiral, test")
    there = RecordingWriter().write(flight, tmp_path / "there.rrd", reference_path=reference, title="spiral, test")
    a, b = _content(here), _content(there)
    assert len(a) == len(b) > 20
    for (path_a, static_a, names_a, columns_a), (path_b, static_b, names_b, columns_b) in zip(a, b):
        assert (path_a, static_a, names_a) == (path_b, static_b, names_b)
        assert all(x.equals(y) for x, y in zip(columns_a, columns_b)), path_a


def test_a_failed_write_is_one_line_naming_the_file(flight, tmp_path):
    target = tmp_path / "no-such-folder" / "flight.rrd"
    with pytest.raises(RecordingWriteError) as error:
        RecordingWriter().write(flight, target)
    message = str(error.value)
    assert "\n" not in message and str(target) in message and message.startswith("could not write the recording")


def test_a_cancelled_writer_ends_without_writing(tmp_path):
    writer = RecordingWriter()
    process = writer._process
    writer.cancel()
    writer.cancel()  # a second cancel (the command's finally after a write) is harmless
    assert process.wait(timeout=30) == 0 and not list(tmp_path.iterdir())
    with pytest.raises(RuntimeError, match="once"):
        writer.write(None, tmp_path / "late.rrd")


def test_the_writer_ignores_ctrl_c_and_ends_when_the_command_does(tmp_path):
    # Ctrl-C reaches every process of the terminal's group; the writer leaves it to the command, which closes
    # the pipe (tested above): no traceback from a second process on the user's terminal.
    status = Path(f"/proc/{os.getpid()}/status")
    if not status.exists():
        pytest.skip("needs Linux's /proc to see when the child ignores SIGINT")
    # The child must start with SIGINT at its default, as under a terminal, for the test to see it ignore it
    # itself: a test process run as a background job (`pytest &`) has SIGINT ignored, and children inherit that.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)  # exec resets a handler to the default
    try:
        writer = RecordingWriter()
    finally:
        signal.signal(signal.SIGINT, previous)
    process = writer._process
    deadline = time.monotonic() + 60
    while not _ignores_sigint(process.pid):  # the first thing the child does, once Python is up
        assert time.monotonic() < deadline and process.poll() is None
        time.sleep(0.02)
    process.send_signal(signal.SIGINT)
    time.sleep(0.2)
    assert process.poll() is None  # still waiting for the flight
    writer.cancel()
    assert process.wait(timeout=30) == 0 and process.stderr.read() == b""
