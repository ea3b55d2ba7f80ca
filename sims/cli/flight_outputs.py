"""A single flight's outputs: where they go (checked before anything is flown), the live stream, the files
written after the flight (recording, video, metrics) and the replay in MuJoCo's viewer.

``check_outputs`` refuses, before the flight, any output that could not be written or would replace a file
without ``--overwrite``; the default recording is numbered (``-2``, ``-3``) rather than replacing one.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from sims.cli.common import OutputPathError, check_output_path, free_path
from sims.flight.result import FlightResult

__all__ = ["LiveMonitor", "Outputs", "RECORDINGS", "add_output_arguments", "check_outputs", "frame_size",
           "frames_per_second", "replay_in_viewer"]

RECORDINGS = Path("recordings")


@dataclass
class Outputs:
    """Where a flight's outputs go, checked before anything is flown."""

    recording: Path | None
    make_recordings_folder: bool
    metrics: Path | None  # None: no metrics; Path("-"): standard output
    video: Path | None = None
    render: bool = False  # camera frames into the recording
    spawn: bool = False  # stream live to a spawned Rerun viewer
    connect: str | None = None  # stream live to this gRPC URL
    viewer: bool = False  # replay in MuJoCo's passive viewer afterwards
    fps: float = 10.0
    size: tuple[int, int] = (320, 240)
    render_s: float | None = None  # s spent rendering frames after the flight (set once done; None: none)
    frames_rendered: int = 0

    @property
    def live(self) -> bool:
        """Whether the flight streams while it flies."""
        return self.spawn or self.connect is not None

    @property
    def frames(self) -> bool:
        """Whether camera frames are rendered."""
        return self.render or self.video is not None


class LiveMonitor:
    """Streams a flight to a ``sims.output.recording.Recorder`` as it flies (``sims.flight.loop.Monitor``), frames too.

    The loop hands it the periods flown every ``every`` periods; it sends them on at most every ``interval_s``
    seconds of wall time, the chunks held meanwhile joined into one (``flush`` sends what is held: call it when
    the flight ends). Each send costs ~30 ms of Rerun's Python whatever its length (about 35 columns built and
    sent), so sending every 10 periods made a 20 s hover that flies in 0.15 s take 6.4 s; a viewer redrawn
    five times a second loses nothing a person can see.
    """

    def __init__(self, recorder: Any, renderer: Any, fps: float, every: int, *, interval_s: float = 0.2,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.recorder, self.renderer, self.fps, self.every = recorder, renderer, fps, every
        self.interval_s, self._clock = interval_s, clock
        self.frames: list[np.ndarray] = []
        self._held: list[FlightResult] = []
        self._sent_at = clock()

    def log(self, chunk: FlightResult) -> None:
        if chunk.n_periods:
            self._held.append(chunk)
        if self._clock() - self._sent_at >= self.interval_s:
            self.flush()

    def flush(self) -> None:
        """Sends the periods held (joined into one chunk), and their frames."""
        self._sent_at = self._clock()
        if not self._held:
            return
        from sims.output.recording import concat_results

        chunk, self._held = concat_results(self._held), []
        self.recorder.log(chunk)
        if self.renderer is not None:
            times, images = self.renderer.render(chunk, fps=self.fps)
            if len(times):
                self.recorder.log_frames(times, images)
                self.frames.append(images)


def frame_size(text: str) -> tuple[int, int]:
    """``--render-size``: WIDTHxHEIGHT in pixels, within 16x16 and 1280x720."""
    parts = text.lower().split("x")
    try:
        width, height = (int(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"needs WIDTHxHEIGHT in pixels, e.g. 320x240, got {text!r}") from None
    if not (16 <= width <= 1280 and 16 <= height <= 720):
        raise argparse.ArgumentTypeError(f"frame size must be within 16x16 and 1280x720 pixels, got {text!r}")
    return width, height


def frames_per_second(text: str) -> float:
    """``--render-fps``: positive, at most the control rate."""
    from sims.cli.common import positive_float

    value = positive_float(text)
    if value > 100.0:
        raise argparse.ArgumentTypeError(f"must be at most 100 (the control rate), got {text}")
    return value


def add_output_arguments(parser: argparse.ArgumentParser) -> None:
    """The output and watching flags of a flight command (docs/watching.md)."""
    output = parser.add_argument_group("output")
    output.add_argument("--recording", type=Path, metavar="PATH",
                        help="Rerun file to write (default recordings/<trajectory>-<controller>.rrd, numbered "
                             "-2, -3, ... rather than replacing an earlier one)")
    output.add_argument("--no-recording", action="store_true", help="do not write a recording")
    output.add_argument("--metrics", type=Path, metavar="PATH",
                        help="also write the metrics as JSON here ('-': standard output)")
    output.add_argument("--overwrite", action="store_true",
                        help="allow --recording / --metrics to replace existing files")
    output.add_argument("--quiet", action="store_true", help="print nothing but errors (and --metrics -)")
    watch = parser.add_argument_group("watching (docs/watching.md)")
    watch.add_argument("--render", action="store_true",
                       help="add camera frames of the vehicle (MuJoCo's offscreen renderer, headless EGL) to the "
                            "recording")
    watch.add_argument("--render-fps", type=frames_per_second, default=10.0, metavar="FPS",
                       help="frames per second of --render and --video (default 10)")
    watch.add_argument("--render-size", type=frame_size, default=(320, 240), metavar="WxH",
                       help="frame size in pixels (default 320x240)")
    watch.add_argument("--video", type=Path, metavar="FILE.mp4", help="also write the frames as an H.264 video")
    watch.add_argument("--spawn", action="store_true",
                       help="start a Rerun viewer and stream the flight to it while it flies (needs a display)")
    watch.add_argument("--connect", metavar="URL",
                       help="stream the flight while it flies to a running Rerun viewer or web viewer, e.g. "
                            "rerun+http://127.0.0.1:9876/proxy (start one with: rerun --serve-web --bind "
                            "127.0.0.1)")
    watch.add_argument("--viewer", action="store_true",
                       help="replay the flight in MuJoCo's interactive viewer afterwards (needs a display)")


def check_outputs(args: argparse.Namespace, default_name: str) -> Outputs:
    """The outputs the arguments ask for, every path checked before anything is flown (``OutputPathError`` if one
    cannot be written); ``default_name`` is the default recording's stem (``spiral-fuzzy``)."""
    if args.no_recording and args.recording is not None:
        raise OutputPathError("--no-recording and --recording contradict each other; give one")
    recording, make_folder = None, False
    if not args.no_recording:
        if args.recording is not None:
            recording = check_output_path(args.recording, overwrite=args.overwrite, what="recording")
        else:
            make_folder = not RECORDINGS.is_dir()
            if make_folder:
                if not os.access(RECORDINGS.resolve().parent, os.W_OK):
                    raise OutputPathError(f"cannot create the recordings folder {RECORDINGS.resolve()}")
                recording = RECORDINGS / f"{default_name}.rrd"
            else:
                recording = check_output_path(free_path(RECORDINGS / f"{default_name}.rrd"),
                                              overwrite=False, what="recording")
    metrics = None
    if args.metrics is not None:
        if str(args.metrics) == "-":
            metrics = Path("-")
        else:
            metrics = check_output_path(args.metrics, overwrite=args.overwrite, what="metrics")
            if recording is not None and metrics.resolve() == recording.resolve():
                raise OutputPathError(f"--metrics and the recording are the same file {metrics}; choose two paths")
    video = None
    if args.video is not None:
        if args.video.suffix.lower() != ".mp4":
            raise OutputPathError(f"--video {args.video} must be an .mp4 file")
        video = check_output_path(args.video, overwrite=args.overwrite, what="video")
        for other in (recording, metrics):
            if other is not None and str(other) != "-" and other.resolve() == video.resolve():
                raise OutputPathError(f"--video and another output are the same file {video}; choose two paths")
    if args.render and recording is None and not (args.spawn or args.connect or video is not None):
        raise OutputPathError("--render adds frames to the recording: it needs a recording, --spawn, --connect or "
                              "--video")
    if args.connect is not None and not args.connect.startswith(("rerun://", "rerun+http://", "rerun+https://")):
        raise OutputPathError(f"--connect needs a Rerun URL like rerun+http://127.0.0.1:9876/proxy, "
                              f"got {args.connect!r}")
    if args.connect is not None:
        from sims.output.viewer import ViewerUnreachable, check_viewer

        try:  # Rerun itself would retry a dead address for ever, deaf to Ctrl-C
            check_viewer(args.connect)
        except (ViewerUnreachable, ValueError) as error:
            raise OutputPathError(f"--connect {args.connect}: {error}; start one with: rerun --serve-web "
                                  f"--bind 127.0.0.1") from None
    if (args.spawn or args.viewer) and sys.platform.startswith("linux") and not (
            os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        flag = "--spawn" if args.spawn else "--viewer"
        hint = ("; stream to a web viewer instead: rerun --serve-web --bind 127.0.0.1, then --connect "
                "rerun+http://127.0.0.1:9876/proxy") if args.spawn else "; use --render or --video instead"
        raise OutputPathError(f"{flag} needs a display and none is set (DISPLAY){hint}")
    outputs = Outputs(recording, make_folder, metrics, video, args.render, args.spawn, args.connect,
                      args.viewer, args.render_fps, args.render_size)
    if outputs.frames:
        from sims.output.render import FlightRenderer, RenderUnavailable

        try:  # a machine that cannot render is told so before anything is flown or written
            FlightRenderer(width=outputs.size[0], height=outputs.size[1]).close()
        except RenderUnavailable as error:
            raise OutputPathError(str(error)) from None
    return outputs


def replay_in_viewer(result: FlightResult) -> None:
    """Replays a flight's states at real time in MuJoCo's passive viewer (needs a display)."""
    import time

    import mujoco
    import mujoco.viewer

    from models.loader import load_model
    from models.state import quat_wxyz_from_euler

    model = load_model()
    data = mujoco.MjData(model)
    address = model.jnt_qposadr[model.joint("root").id]
    with mujoco.viewer.launch_passive(model, data) as viewer:
        began = time.perf_counter()
        for t, state in zip(result.time, result.state):
            if not viewer.is_running():
                break
            data.qpos[address:address + 3] = state[0:3]
            data.qpos[address + 3:address + 7] = quat_wxyz_from_euler(*state[6:9])
            mujoco.mj_forward(model, data)
            viewer.sync()
            delay = t - (time.perf_counter() - began)
            if delay > 0:
                time.sleep(delay)
