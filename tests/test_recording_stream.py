"""Recordings streamed chunk by chunk (to a file and to a live gRPC server) hold what a whole write holds."""

import contextlib
import io
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from PIL import Image
from rerun.chunk import RrdReader

from sims.output.recording import CAMERA_ENTITY, Recorder, ViewerUnavailable, result_rows, write_recording
from sims.flight.run import run_flight

from flights import spiral_config

TITLE = "spiral, ACNFC fuzzy"
CHUNK = 7  # periods per Recorder.log call: not a divisor of 200, so the last chunk is short


@pytest.fixture(scope="module")
def flight():
    return run_flight(spiral_config(duration=2.0))


@pytest.fixture(scope="module")
def frames(flight):
    """Smooth synthetic camera frames (no GL needed here): a gradient that shifts with the frame index."""
    times = flight.time[::10]
    y, x = np.mgrid[0:48, 0:64]
    images = np.stack([np.stack([(x * 4 + 3 * k) % 256, (y * 5 + k) % 256, np.full_like(x, 40 + k)], axis=-1)
                       for k in range(len(times))]).astype(np.uint8)
    return times, images


def contents(path: Path) -> tuple[dict, dict]:
    """(static, temporal) of the recording store: {(entity, "Archetype:field"): last value} and
    {(entity, "Archetype:field"): [(sim_time ns, value), ...] sorted by time} over every chunk."""
    reader = RrdReader(str(path))
    (store,) = reader.recordings()
    static, temporal = {}, {}
    for chunk in reader.stream(store=store).to_chunks():
        batch = chunk.to_record_batch()
        columns = [name for name in batch.schema.names if ":" in name]
        if chunk.is_static:
            for name in columns:
                static[(chunk.entity_path, name)] = batch.column(name).to_pylist()[-1]
        else:
            times = batch.column("sim_time").cast(pa.int64()).to_pylist()
            for name in columns:
                temporal.setdefault((chunk.entity_path, name), []).extend(zip(times, batch.column(name).to_pylist()))
    static.pop(("/__properties", "RecordingInfo:start_time"), None)  # wall-clock time of each recording
    return static, {key: sorted(rows, key=lambda row: row[0]) for key, rows in temporal.items()}


def stream_in_chunks(flight, frames, **sinks) -> None:
    times, images = frames
    with Recorder(title=TITLE, learning=True, realism=False, reference_path=flight.reference_position,
                  camera=True, **sinks) as recorder:
        for start in range(0, flight.n_periods, CHUNK):
            recorder.log(result_rows(flight, start, start + CHUNK))
            # Frames arrive with the chunk they belong to, as a renderer called per chunk would send them.
            shown = (times >= flight.time[start]) & (times < flight.time[min(start + CHUNK, flight.n_periods) - 1]
                                                     + flight.control_period)
            recorder.log_frames(times[shown], images[shown])


def test_result_rows_cuts_every_per_period_array(flight):
    part = result_rows(flight, 5, 12)
    assert part.n_periods == 7 and part.time[0] == flight.time[5]
    np.testing.assert_array_equal(part.state, flight.state[5:12])
    np.testing.assert_array_equal(part.critic_signal, flight.critic_signal[5:12])
    assert part.control_period == flight.control_period and part.outcome is flight.outcome


def test_recorder_in_chunks_holds_what_write_recording_holds(flight, frames, tmp_path):
    whole, chunked = tmp_path / "whole.rrd", tmp_path / "chunked.rrd"
    write_recording(flight, whole, title=TITLE, frames=frames)
    stream_in_chunks(flight, frames, path=chunked)
    static_whole, temporal_whole = contents(whole)
    static_chunked, temporal_chunked = contents(chunked)
    assert static_chunked == static_whole
    assert temporal_chunked.keys() == temporal_whole.keys()
    for key in temporal_whole:
        assert temporal_chunked[key] == temporal_whole[key], key
    # Not two equally empty files: the rows are the flight's.
    assert static_whole[("/__properties", "RecordingInfo:name")] == [TITLE]
    rows = temporal_whole[("/position/x", "Scalars:scalars")]
    assert [t for t, _ in rows] == [round(t * 1e9) for t in flight.time]
    np.testing.assert_array_equal([v for _, v in rows], np.stack([flight.state[:, 0],
                                                                  flight.reference_position[:, 0]], axis=1))
    # The flown path is one segment per period from the previous position, across chunk boundaries too.
    segments = np.array([v[0] for _, v in temporal_whole[("/world/flown_path", "LineStrips3D:strips")]])
    np.testing.assert_allclose(segments[1:, 0], flight.position[:-1], rtol=1e-6)  # stored as float32
    np.testing.assert_allclose(segments[:, 1], flight.position, rtol=1e-6)
    assert len(temporal_whole[(f"/{CAMERA_ENTITY}", "EncodedImage:blob")]) == len(frames[0])


def test_frames_come_back_as_the_images_logged(flight, frames, tmp_path):
    path = tmp_path / "frames.rrd"
    times, images = frames
    write_recording(flight, path, frames=frames)
    _, temporal = contents(path)
    rows = temporal[(f"/{CAMERA_ENTITY}", "EncodedImage:blob")]
    assert [t for t, _ in rows] == [round(t * 1e9) for t in times]
    assert all(v == ["image/jpeg"] for _, v in temporal[(f"/{CAMERA_ENTITY}", "EncodedImage:media_type")])
    for (_, blob), image in zip(rows, images):
        decoded = np.asarray(Image.open(io.BytesIO(bytes(blob[0]))).convert("RGB"))
        assert decoded.shape == image.shape
        # JPEG at quality 85 is lossy; on these smooth gradients the mean error is about one level.
        assert np.abs(decoded.astype(int) - image).mean() < 4.0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_port(port: int, process: subprocess.Popen, timeout: float = 20.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if process.poll() is not None:
            pytest.fail(f"rerun server exited with {process.returncode}: {process.stderr.read()[-500:]}")
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.1)
    pytest.fail(f"rerun server did not listen on port {port} within {timeout} s")


# The server saves the stream as it arrives, without the footer a file sink writes on close.
@contextlib.contextmanager
def _grpc_server(received: Path, local: Path):
    """A real `rerun --serve-grpc` server saving what it receives to ``received``; yields its URL.

    On leaving, it waits (up to 20 s) until ``received`` holds what the local file ``local`` holds, then stops
    the server: `rerun` in a venv is a Python launcher running the real binary as its child, so the whole
    session the server was started in is signalled, and neither outlives the test.
    """
    viewer = Path(sys.executable).with_name("rerun")
    if not viewer.is_file():
        pytest.skip(f"no rerun executable beside {sys.executable}")
    port = _free_port()
    server = subprocess.Popen([str(viewer), "--serve-grpc", "--bind", "127.0.0.1", "--port", str(port),
                               "--save", str(received)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True, start_new_session=True)
    try:
        _wait_for_port(port, server)
        yield f"rerun+http://127.0.0.1:{port}/proxy"
        # The sender flushed its gRPC sink; give the server a moment to write what it received.
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and contents_or_none(received) != contents_or_none(local):
            time.sleep(0.2)
    finally:
        os.killpg(server.pid, signal.SIGINT)
        try:
            server.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(server.pid, signal.SIGKILL)
            server.wait()


@pytest.mark.long
@pytest.mark.filterwarnings("ignore:RRD file has no footer")
def test_live_stream_to_a_grpc_server_holds_the_flight(flight, frames, tmp_path):
    """A flight streamed to a gRPC server (the venv's `rerun`, saving what it receives) and to a file at once."""
    received, local = tmp_path / "received.rrd", tmp_path / "local.rrd"
    with _grpc_server(received, local) as url:
        stream_in_chunks(flight, frames, path=local, connect=url)
    static_live, temporal_live = contents(received)
    static_local, temporal_local = contents(local)
    assert static_live == static_local
    assert temporal_live == temporal_local
    assert len(temporal_live[("/world/quadrotor", "Transform3D:translation")]) == flight.n_periods


def contents_or_none(path: Path):
    try:
        return contents(path)
    except Exception:  # the server may not have written (all of) the file yet
        return None


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the no-display check is Linux's DISPLAY")
def test_spawn_without_a_display_is_a_one_line_error(flight, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ViewerUnavailable, match="no display.*serve-web --bind 127.0.0.1") as error:
        Recorder(title=TITLE, learning=True, realism=False, reference_path=flight.reference_position, spawn=True)
    assert "\n" not in str(error.value)


@pytest.mark.parametrize(("sinks", "message"), [
    ({}, "at least one sink"),
    ({"path": "/nonexistent-folder/x.rrd"}, "does not exist"),
    ({"connect": "http://127.0.0.1:9876"}, "rerun\\+http://"),
    ({"spawn": True, "connect": "rerun+http://127.0.0.1:9876/proxy"}, "not both"),
])
def test_recorder_rejects_bad_sinks(flight, sinks, message):
    with pytest.raises(ValueError, match=message):
        Recorder(title=TITLE, learning=False, realism=False, reference_path=flight.reference_position, **sinks)


def test_chunks_out_of_order_are_refused(flight, tmp_path):
    with Recorder(title=TITLE, learning=True, realism=False, reference_path=flight.reference_position,
                  path=tmp_path / "r.rrd") as recorder:
        recorder.log(result_rows(flight, 10, 20))
        with pytest.raises(ValueError, match="in order"):
            recorder.log(result_rows(flight, 15, 25))
    with pytest.raises(RuntimeError, match="closed"):
        recorder.log(result_rows(flight, 20, 30))


@pytest.mark.long
@pytest.mark.filterwarnings("ignore:RRD file has no footer")
def test_sims_fly_streams_live_to_a_viewer_while_it_flies(tmp_path):
    """`python -m sims.fly --connect URL --recording FILE --render`: one flight, both sinks, frames included."""
    from sims.cli import fly as fly_cli

    try:
        from sims.output.render import FlightRenderer
        FlightRenderer().close()
    except Exception as error:  # noqa: BLE001 - no GL here: the streaming part is tested above
        pytest.skip(f"no OpenGL for --render: {error}")
    received, local = tmp_path / "received.rrd", tmp_path / "local.rrd"
    with _grpc_server(received, local) as url:
        status = fly_cli.main(["--trajectory", "circle", "--duration", "1.5", "--quiet", "--recording", str(local),
                               "--render", "--render-fps", "10", "--connect", url])
        assert status == 0
    static_live, temporal_live = contents(received)
    assert (static_live, temporal_live) == contents(local)
    assert len(temporal_live[("/world/quadrotor", "Transform3D:translation")]) == 150
    camera = [key for key in temporal_live if key[0] == "/" + CAMERA_ENTITY]
    assert camera and len(temporal_live[camera[0]]) == 15  # 1.5 s at 10 frames per second


class _Sent:
    """A recorder that keeps what it is sent."""

    def __init__(self) -> None:
        self.chunks = []

    def log(self, chunk) -> None:
        self.chunks.append(chunk)


def test_the_live_monitor_sends_at_most_every_interval_and_every_period_once(flight):
    from sims.cli.flight_outputs import LiveMonitor

    now = [0.0]
    sent = _Sent()
    monitor = LiveMonitor(sent, None, 10.0, every=CHUNK, interval_s=0.2, clock=lambda: now[0])
    calls = 0
    for start in range(0, flight.n_periods, CHUNK):  # 29 calls, 10 ms of wall time apart
        now[0] += 0.01
        monitor.log(result_rows(flight, start, start + CHUNK))
        calls += 1
    monitor.flush()
    # Every 0.2 s of the 0.29 s: one send at 0.2 s, the rest at the flush. Sent once per loop call, as before,
    # the stream cost ~30 ms of Rerun's Python each (a 20 s hover: 6.4 s instead of 0.15 s).
    assert calls == 29 and len(sent.chunks) == 2
    times = np.concatenate([c.time for c in sent.chunks])
    np.testing.assert_array_equal(times, flight.time)
    for name in ("state", "controls", "rotor_speeds", "critic_signal", "reference_position"):
        np.testing.assert_array_equal(np.concatenate([getattr(c, name) for c in sent.chunks]), getattr(flight, name))
    monitor.flush()  # nothing held: nothing sent
    assert len(sent.chunks) == 2


def test_a_batched_live_recording_holds_what_write_recording_holds(flight, tmp_path):
    from sims.cli.flight_outputs import LiveMonitor

    whole, live = tmp_path / "whole.rrd", tmp_path / "live.rrd"
    write_recording(flight, whole, title=TITLE)
    now = [0.0]
    with Recorder(title=TITLE, learning=True, realism=False, reference_path=flight.reference_position,
                  path=live) as recorder:
        monitor = LiveMonitor(recorder, None, 10.0, every=CHUNK, interval_s=0.05, clock=lambda: now[0])
        for start in range(0, flight.n_periods, CHUNK):
            now[0] += 0.01  # a send every 5 calls: chunks of 35 periods, joined across the loop's chunks
            monitor.log(result_rows(flight, start, start + CHUNK))
        monitor.flush()
    assert contents(live) == contents(whole)
