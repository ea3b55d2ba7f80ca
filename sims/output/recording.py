"""Flights in Rerun (0.41 API): a finished ``FlightResult`` to an ``.rrd`` file, or a flight streamed live.

``write_recording`` writes a whole result; ``Recorder`` opens one recording stream with every sink asked for
at once (a file, a spawned viewer, a viewer or web viewer at a gRPC URL) and sends a flight chunk by chunk
as it flies. Both go through the same code (``_Stream``), so a recording streamed in chunks holds the same
rows as one written whole (tests/test_recording_stream.py reads both back and compares them).

Everything time-varying is sent with ``send_columns`` on the ``sim_time`` timeline, a column per signal for
a chunk at once: a few milliseconds for a 40 s flight, where ``rr.log`` per step would cost seconds.
The flown path is a time-varying line (one segment per period) that the blueprint shows from the start up
to the time cursor, so it grows while a flight streams and while a recording plays back.

Camera frames (``sims.output.render``) are logged as JPEG ``EncodedImage``s on ``camera``: each frame stands alone,
so they stream chunk by chunk exactly as they are saved (an mp4 ``AssetVideo`` needs the whole video up
front, and a live ``VideoStream`` needs per-packet H.264 encoding we have no encoder API for), and at
quality 85 a 320 x 240 frame is about 10 kB where a raw ``Image`` is 230 kB.

Open a file with ``rerun <file>.rrd``; on a machine with no display, ``rerun <file>.rrd --web-viewer
--bind 127.0.0.1`` serves a browser viewer on this machine only.
"""

from __future__ import annotations

import io
import os
import sys
import uuid
from dataclasses import fields, replace
from pathlib import Path
from typing import Sequence

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from acnfc.interface import AXIS_ORDER
from models.params import QuadrotorParams
from models.state import quat_wxyz_from_euler
from sims.flight.result import FlightResult

__all__ = ["CAMERA_ENTITY", "ENTITY_PATHS", "Recorder", "ViewerUnavailable", "concat_results", "result_rows",
           "write_recording"]

_TIMELINE = "sim_time"
APPLICATION_ID = "acnfc_quadrotor"
#: Where camera frames go (a 2-D view beside the 3-D one shows them).
CAMERA_ENTITY = "camera"
_JPEG_QUALITY = 85
#: Where a spawned viewer listens (Rerun's default port).
SPAWN_PORT = 9876

#: Time-series entities every recording holds (learning signals only for learning controllers).
ENTITY_PATHS: tuple[str, ...] = (
    "world/quadrotor", "world/quadrotor/thrust", "world/reference_path", "world/flown_path",
    "position/x", "position/y", "position/z", "error/position", "attitude/phi", "attitude/theta",
    "attitude/psi", "rotor_speeds", "controls/U1", "controls/U2", "controls/U3", "controls/U4",
    "disturbance/m_x",
)
_LEARNING_GROUPS = ("critic_signal", "consequent_norm", "learning_rate")
# The airframe is tiny (arms of 4 cm) next to a 10 m spiral: draw it this many times larger.
_FRAME_SCALE = 20.0
# One colour per axis (x red, y green, z blue) wherever three axes share a plot.
_XYZ_COLOURS = [(220, 50, 47), (40, 160, 40), (38, 110, 230)]


class ViewerUnavailable(RuntimeError):
    """A Rerun viewer cannot be spawned: no display, or the viewer exited as it started."""


_HEADLESS_HINT = ("on a machine without a display run `rerun --serve-web --bind 127.0.0.1` and stream to it with "
                  "connect='rerun+http://127.0.0.1:9876/proxy' (--connect), then open the "
                  "http://127.0.0.1:9090 link it prints")


def _blueprint(learning: bool, realism: bool = False, *, title: str | None = None,
               camera: bool = False) -> rrb.Blueprint:
    tracking = rrb.Vertical(
        *(rrb.TimeSeriesView(origin=f"/position/{axis}", name=f"{axis} vs {axis}_d (m)") for axis in "xyz"),
        rrb.TimeSeriesView(origin="/error", name="Tracking error (m)"),
        name="Tracking",
    )
    attitude = rrb.Vertical(
        *(rrb.TimeSeriesView(origin=f"/attitude/{name}", name=f"{name} vs {name}_d (rad)")
          for name in ("phi", "theta", "psi")),
        name="Attitude",
    )
    actuation = rrb.Vertical(
        rrb.TimeSeriesView(origin="/rotor_speeds", name="Rotor speeds and Omega_max (rad/s)"),
        rrb.TimeSeriesView(origin="/controls/U1", name="U1 (N)"),
        rrb.TimeSeriesView(origin="/controls", contents=["/controls/U2", "/controls/U3", "/controls/U4"],
                           name="U2, U3, U4 (N m)"),
        rrb.TimeSeriesView(origin="/disturbance", name="Disturbance m_x (N m)"),
        name="Actuation",
    )
    tabs = [tracking, attitude, actuation]
    if realism:
        tabs.append(rrb.Vertical(
            rrb.TimeSeriesView(origin="/measured/position", name="Measured minus true position (m)"),
            rrb.TimeSeriesView(origin="/measured/attitude", name="Measured minus true attitude (rad)"),
            rrb.TimeSeriesView(origin="/wind", name="Wind velocity (m/s)"),
            name="Realism",
        ))
    if learning:
        tabs.append(rrb.Vertical(
            rrb.TimeSeriesView(origin="/critic_signal", name="Critic signal r (Eq. 13)"),
            rrb.TimeSeriesView(origin="/consequent_norm", name="Consequent norm |(a, b, c)|"),
            rrb.TimeSeriesView(origin="/learning_rate", name="Learning rate (Table 7)"),
            name="Learning",
        ))
    # The flown path is one segment per period: show every segment from the start to the time cursor.
    trail = rrb.VisibleTimeRanges(rrb.VisibleTimeRange(
        _TIMELINE, start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.cursor_relative()))
    flight: rrb.Container | rrb.View = rrb.Spatial3DView(
        origin="/world", name=title or "Flight", overrides={"/world/flown_path": trail})
    if camera:
        flight = rrb.Vertical(flight, rrb.Spatial2DView(origin=f"/{CAMERA_ENTITY}", name="Camera (track)"),
                              row_shares=[3, 2])
    return rrb.Blueprint(
        rrb.Horizontal(flight, rrb.Tabs(*tabs), column_shares=[3, 2]),
        collapse_panels=True,
    )


def result_rows(result: FlightResult, start: int, stop: int) -> FlightResult:
    """The periods ``start:stop`` of ``result`` as a result of their own (times stay absolute).

    What a flight loop hands ``Recorder.log`` every few periods, and how tests cut a finished flight.
    """
    n = result.n_periods
    sliced = {f.name: getattr(result, f.name)[start:stop] for f in fields(result)
              if isinstance(getattr(result, f.name), np.ndarray) and getattr(result, f.name).shape[:1] == (n,)}
    return replace(result, **sliced)


def concat_results(chunks: Sequence[FlightResult]) -> FlightResult:
    """Consecutive chunks of one flight (``result_rows`` of it, in order) as one chunk: the per-period arrays
    joined, everything else the last chunk's (its outcome, message and so on are the flight's latest)."""
    if len(chunks) == 1:
        return chunks[0]
    last = chunks[-1]
    joined = {}
    for f in fields(last):
        value = getattr(last, f.name)
        if isinstance(value, np.ndarray) and all(
                isinstance(getattr(c, f.name), np.ndarray) and getattr(c, f.name).shape[:1] == (c.n_periods,)
                for c in chunks):
            joined[f.name] = np.concatenate([getattr(c, f.name) for c in chunks])
    return replace(last, **joined)


class _Stream:
    """Sends a flight to one open RecordingStream, one chunk of periods at a time."""

    def __init__(self, rec: rr.RecordingStream, params: QuadrotorParams, reference_path: np.ndarray) -> None:
        self.rec, self.params = rec, params
        self._static_done: set[str] = set()
        self._last_position: np.ndarray | None = None
        self._last_time = -np.inf
        _log_static(rec, reference_path, params)

    def _static_once(self, entity: str, archetype: rr.AsComponents) -> None:
        if entity not in self._static_done:
            self.rec.log(entity, archetype, static=True)
            self._static_done.add(entity)

    def log(self, chunk: FlightResult) -> None:
        if chunk.n_periods == 0:
            return
        if chunk.time[0] <= self._last_time:
            raise ValueError(f"chunk starts at t = {chunk.time[0]:g} s, not after the last one logged "
                             f"(t = {self._last_time:g} s): log each period once, in order")
        _log_columns(self, chunk)
        self._last_position = chunk.position[-1].copy()
        self._last_time = float(chunk.time[-1])

    def log_frames(self, times: np.ndarray, images: np.ndarray) -> None:
        times, images = np.asarray(times, dtype=float), np.asarray(images)
        if images.ndim != 4 or images.shape[3] != 3 or images.dtype != np.uint8:
            raise ValueError(f"frames must be (m, H, W, 3) uint8 RGB, got {images.shape} {images.dtype}")
        if times.shape != (len(images),):
            raise ValueError(f"need one time per frame, got {times.shape} times for {len(images)} frames")
        if len(images) == 0:
            return
        from PIL import Image  # a dependency of rerun-sdk

        blobs = []
        for image in images:
            buffer = io.BytesIO()
            Image.fromarray(image).save(buffer, format="JPEG", quality=_JPEG_QUALITY)
            blobs.append(buffer.getvalue())
        self.rec.send_columns(CAMERA_ENTITY, [rr.TimeColumn(_TIMELINE, duration=times)],
                              rr.EncodedImage.columns(blob=blobs, media_type=["image/jpeg"] * len(blobs)))


def write_recording(
    result: FlightResult,
    path: str | Path,
    *,
    reference_path: np.ndarray | None = None,
    params: QuadrotorParams | None = None,
    title: str | None = None,
    frames: tuple[np.ndarray, np.ndarray] | None = None,
    application_id: str = APPLICATION_ID,
) -> Path:
    """Writes ``result`` to ``path`` (an ``.rrd`` file) and returns the path.

    Args:
      result: the flight.
      path: output file; its folder must exist.
      reference_path: (m, 3) points of the whole reference trajectory for the 3-D view (default: the
        reference positions the flight sampled).
      params: vehicle parameters for the rotor geometry and Omega_max (default Table 1).
      title: the recording's name and the 3-D view's title, e.g. "figure-eight, ACNFC fuzzy".
      frames: (times (m,), images (m, H, W, 3) uint8) from ``sims.output.render.render_frames``, shown beside the
        3-D view.
    """
    params = params if params is not None else QuadrotorParams()
    path = Path(path)
    rec = rr.RecordingStream(application_id, recording_id=str(uuid.uuid4()))
    realism = result.measured_state is not None or result.wind_velocity is not None
    rec.save(path, default_blueprint=_blueprint(result.critic_signal is not None, realism, title=title,
                                                camera=frames is not None))
    try:
        if title:
            rec.send_recording_name(title)
        stream = _Stream(rec, params, result.reference_position if reference_path is None else reference_path)
        stream.log(result)
        if frames is not None:
            stream.log_frames(*frames)
        rec.flush()
    finally:
        rec.disconnect()  # finalises the file (footer)
    return path


class Recorder:
    """One Rerun recording stream to every sink asked for at once, fed chunk by chunk during a flight.

    Args:
      title: the recording's name and the 3-D view's title.
      learning: the controller learns (adds the Learning tab).
      realism: sensor noise or wind are on (adds the Realism tab).
      reference_path: (m, 3) points of the whole reference trajectory, drawn from the start.
      path: an ``.rrd`` file to write (its folder must exist).
      spawn: start a native Rerun viewer (needs a display) and stream to it.
      connect: stream to a running viewer or ``rerun --serve-web`` at this gRPC URL,
        e.g. ``rerun+http://127.0.0.1:9876/proxy``.
      params: vehicle parameters (default Table 1).
      camera: frames will be logged (``log_frames``): the blueprint shows a camera view.

    Raises:
      ValueError: no sink asked for, a missing folder, a malformed URL, spawn and connect to the same URL.
      ViewerUnavailable: ``spawn`` without a display, or the viewer exited at start.
    """

    def __init__(self, *, title: str, learning: bool, realism: bool, reference_path: np.ndarray,
                 path: str | Path | None = None, spawn: bool = False, connect: str | None = None,
                 params: QuadrotorParams | None = None, camera: bool = False,
                 application_id: str = APPLICATION_ID) -> None:
        self.path = Path(path) if path is not None else None
        if self.path is None and not spawn and connect is None:
            raise ValueError("a Recorder needs at least one sink: a path, spawn=True or a connect URL")
        if self.path is not None and not self.path.parent.is_dir():
            raise ValueError(f"recording folder does not exist: {self.path.parent}")
        if connect is not None and not connect.startswith(("rerun://", "rerun+http://", "rerun+https://")):
            raise ValueError(f"connect URL must look like rerun+http://127.0.0.1:9876/proxy, got {connect!r}")
        spawn_url = f"rerun+http://127.0.0.1:{SPAWN_PORT}/proxy"
        if spawn and connect == spawn_url:
            raise ValueError(f"spawn already streams to {spawn_url}; pass spawn or connect, not both")
        sinks: list = []
        if self.path is not None:
            sinks.append(rr.FileSink(str(self.path)))
        if spawn:
            _spawn_viewer()
            sinks.append(rr.GrpcSink(spawn_url))
        if connect is not None:
            sinks.append(rr.GrpcSink(connect))
        self._rec = rr.RecordingStream(application_id, recording_id=str(uuid.uuid4()))
        self._rec.set_sinks(*sinks, default_blueprint=_blueprint(learning, realism, title=title, camera=camera))
        self._rec.send_recording_name(title)
        self._stream = _Stream(self._rec, params if params is not None else QuadrotorParams(),
                               np.asarray(reference_path, dtype=float))
        self._closed = False

    def log(self, chunk: FlightResult) -> None:
        """Sends the periods of ``chunk`` (only those since the previous call; ``time`` absolute)."""
        self._check_open()
        self._stream.log(chunk)

    def log_frames(self, times: np.ndarray, images: np.ndarray) -> None:
        """Sends camera frames: (m,) times in s and (m, H, W, 3) uint8 images (``sims.output.render``)."""
        self._check_open()
        self._stream.log_frames(times, images)

    def close(self) -> None:
        """Flushes every sink and finalises the file; safe to call twice."""
        if not self._closed:
            self._rec.flush()
            self._rec.disconnect()
            self._closed = True

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("this Recorder is closed")

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _spawn_viewer() -> None:
    """Starts the native viewer that ships with rerun-sdk, or says in one line why it cannot."""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ViewerUnavailable(f"cannot spawn a Rerun viewer: no display (DISPLAY is not set); {_HEADLESS_HINT}")
    # The venv's bin folder is often not on PATH: prefer the viewer installed beside this Python.
    beside = Path(sys.executable).with_name("rerun")
    from rerun._spawn import _spawn_viewer as spawn  # rr.spawn without connecting, to add it to our sinks

    pid = spawn(port=SPAWN_PORT, executable_path=str(beside) if beside.is_file() else None,
                hide_welcome_screen=True)
    if pid is not None and _exited(pid):
        raise ViewerUnavailable(f"the Rerun viewer exited at start (no usable display?); {_HEADLESS_HINT}")


def _exited(pid: int) -> bool:
    try:
        done, _ = os.waitpid(pid, os.WNOHANG)
        return done != 0
    except ChildProcessError:  # detached: not our child, so ask whether it still exists
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        return False


def _log_static(rec: rr.RecordingStream, reference_path: np.ndarray, params: QuadrotorParams) -> None:
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log("world/reference_path", rr.LineStrips3D([reference_path], colors=[(120, 120, 120)], radii=[0.02]),
            static=True)
    rec.log("world/flown_path", rr.LineStrips3D.from_fields(colors=[(30, 144, 255)], radii=[0.025]), static=True)
    l = params.arm_moment * _FRAME_SCALE
    if params.rotor_positions is None:  # Eq. 7's X: the two diagonals
        strips = [[(-l, -l, 0), (l, l, 0)], [(l, -l, 0), (-l, l, 0)]]
    else:  # a vehicle's own layout: an arm from the centre to each rotor
        strips = [[(0.0, 0.0, 0.0), tuple(v * _FRAME_SCALE for v in p)] for p in params.rotor_xyz]
    rec.log("world/quadrotor/frame", rr.LineStrips3D(strips, colors=[(60, 60, 60)], radii=[0.03]), static=True)
    flown_and_reference = [(30, 144, 255), (150, 150, 150)]
    for name, (series, reference) in _attitude_names().items():
        rec.log(f"attitude/{name}", rr.SeriesLines(names=[series, reference], colors=flown_and_reference),
                static=True)
    for axis in "xyz":
        rec.log(f"position/{axis}", rr.SeriesLines(names=[axis, f"{axis}_d"], colors=flown_and_reference),
                static=True)
    for i in range(4):
        rec.log(f"controls/U{i + 1}", rr.SeriesLines(names=[f"U{i + 1}"]), static=True)
    rec.log("error/position", rr.SeriesLines(names=["e_x", "e_y", "e_z"], colors=_XYZ_COLOURS), static=True)
    rec.log("rotor_speeds", rr.SeriesLines(names=["Omega_1", "Omega_2", "Omega_3", "Omega_4", "Omega_max"]),
            static=True)
    rec.log("disturbance/m_x", rr.SeriesLines(names=["m_x"]), static=True)


def _attitude_names() -> dict[str, tuple[str, str]]:
    return {"phi": ("phi", "phi_d"), "theta": ("theta", "theta_d"), "psi": ("psi", "psi_d")}


def _log_columns(stream: _Stream, result: FlightResult) -> None:
    rec, params = stream.rec, stream.params
    n = result.n_periods
    times = [rr.TimeColumn(_TIMELINE, duration=result.time)]

    def scalars(entity: str, values: np.ndarray) -> None:
        rec.send_columns(entity, times, rr.Scalars.columns(scalars=np.asarray(values, dtype=float)))

    state = result.state
    quat_xyzw = np.array([_xyzw(*row) for row in state[:, 6:9]])
    rec.send_columns("world/quadrotor", times,
                     rr.Transform3D.columns(translation=state[:, 0:3], quaternion=quat_xyzw))
    # Segment k joins the position of period k - 1 (the previous chunk's last, for a chunk's first) to
    # that of period k; the very first is a point.
    previous = np.concatenate([[state[0, 0:3] if stream._last_position is None else stream._last_position],
                               state[:-1, 0:3]])
    segments = np.stack([previous, state[:, 0:3]], axis=1)
    rec.send_columns("world/flown_path", times, rr.LineStrips3D.columns(strips=segments))
    l = params.arm_moment * _FRAME_SCALE
    sites = (np.array([(-l, -l, 0.0), (l, -l, 0.0), (-l, l, 0.0), (l, l, 0.0)]) if params.rotor_positions is None
             else np.array(params.rotor_xyz) * _FRAME_SCALE)
    # Thrust arrows in the body frame, 1 m per 0.1 N so that hover (0.098 N a rotor) is visible.
    thrust = params.thrust_coefficient * result.rotor_speeds**2
    vectors = np.zeros((n, 4, 3))
    vectors[:, :, 2] = thrust * 10.0
    origins = np.broadcast_to(sites, (n, 4, 3))
    rec.send_columns("world/quadrotor/thrust", times, rr.Arrows3D.columns(
        vectors=vectors.reshape(-1, 3), origins=origins.reshape(-1, 3)).partition([4] * n))

    for i, axis in enumerate("xyz"):
        scalars(f"position/{axis}", np.stack([state[:, i], result.reference_position[:, i]], axis=1))
    scalars("error/position", result.position_error)
    for i, name in enumerate(_attitude_names()):
        scalars(f"attitude/{name}", np.stack([state[:, 6 + i], result.attitude_reference[:, i]], axis=1))
    scalars("rotor_speeds", np.concatenate([result.rotor_speeds, np.full((n, 1), params.rotor_speed_max)],
                                           axis=1))
    for i in range(4):
        scalars(f"controls/U{i + 1}", result.controls[:, i])
    scalars("disturbance/m_x", result.disturbance_torque[:, 0])
    if result.measured_state is not None:
        stream._static_once("measured/position", rr.SeriesLines(names=["x", "y", "z"], colors=_XYZ_COLOURS))
        stream._static_once("measured/attitude", rr.SeriesLines(names=["phi", "theta", "psi"],
                                                                colors=_XYZ_COLOURS))
        noise = result.measured_state - state
        scalars("measured/position", noise[:, 0:3])
        scalars("measured/attitude", noise[:, 6:9])
    if result.wind_velocity is not None:
        stream._static_once("wind", rr.SeriesLines(names=["w_x", "w_y", "w_z"], colors=_XYZ_COLOURS))
        scalars("wind", result.wind_velocity)
    for group in _LEARNING_GROUPS:
        values = getattr(result, group)
        if values is None:
            continue
        for i, axis in enumerate(AXIS_ORDER):
            scalars(f"{group}/{axis}", values[:, i])


def _xyzw(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    w, x, y, z = quat_wxyz_from_euler(phi, theta, psi)
    return (x, y, z, w)  # Rerun wants (x, y, z, w); MuJoCo and models.state use (w, x, y, z)
