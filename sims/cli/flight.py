"""The command line of a single flight, shared by ``python -m sims.fly`` and ``python -m sims.spiral``.

Every configuration flag is derived from ``sims.config.tree.FlightConfig`` (``sims.config.options``): the dotted
``--key`` of every field plus the short spellings users already type (``--critic``, ``--radius``,
``--control-delay``, ...). ``--config FILE.toml`` reads the same keys as campaign scenarios; flags given on
the command line override the file. Outputs: a Rerun recording (default ``recordings/<name>.rrd``, numbered
rather than replacing an earlier one), a metrics JSON (``--metrics FILE`` or ``-`` for standard output).

Exit status: 0 the flight completed, 1 it diverged (outputs written up to that moment), 2 bad arguments
(one line on stderr, nothing written), 130 interrupted (nothing written).
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from sims.cli.common import ArgumentParser, OutputPathError, Progress, check_output_path, free_path, start_up
from sims.config.tree import FlightConfig, UserController, UserTrajectory
from sims.config.files import expand_waypoint_file, read_settings
from sims.config.options import ConfigError, OptionInfo, add_arguments, nest, overrides_from_args, schema, unflatten
from sims.flight.result import FlightResult, Outcome

__all__ = ["FlightCommand", "config_options", "read_settings"]

RECORDINGS = Path("recordings")

GROUP_TITLES = {
    "trajectory": "trajectory (docs/trajectories.md)",
    "smooth_start": "trajectory (docs/trajectories.md)",
    "controller": "controller (docs/acnfc.md, docs/baselines.md)",
    "disturbance": "disturbance",
    "plant": "plant (docs/plant.md)",
    "realism": "realism (all off by default: the paper's case; docs/campaign.md)",
    "start": "flight", "start_offset": "flight", "duration": "flight", "seed": "flight",
    "limits": "divergence limits",
}


def config_options(*, trajectory: str | None = None) -> list[OptionInfo]:
    """The configuration's options as flags: every key, each trajectory parameter also as ``--<parameter>``.

    With ``trajectory`` given (``sims.spiral``), only that trajectory's parameters and no ``--trajectory``.
    """
    out = []
    for info in schema(FlightConfig):
        if info.key.startswith("trajectory."):
            kinds = info.applies_to
            if trajectory is not None and trajectory not in kinds:
                continue
            if trajectory is not None:
                info = _only(info, trajectory)
            name = info.key.split(".", 1)[1]
            short = "--" + name.replace("_", "-")
            legacy = ("--omega",) if name == "angular_rate" else ()  # sims.spiral's flag since the first release
            info = _with_flags(info, (short, *legacy))
        elif info.key == "trajectory" and trajectory is not None:
            continue
        out.append(info)
    return out


def _only(info: OptionInfo, kind: str) -> OptionInfo:
    from dataclasses import replace

    return replace(info, defaults=tuple((k, v) for k, v in info.defaults if k == kind))


def _with_flags(info: OptionInfo, flags: tuple[str, ...]) -> OptionInfo:
    from dataclasses import replace

    return replace(info, flags=tuple(dict.fromkeys(info.flags + flags)))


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

    @property
    def live(self) -> bool:
        """Whether the flight streams while it flies."""
        return self.spawn or self.connect is not None

    @property
    def frames(self) -> bool:
        """Whether camera frames are rendered."""
        return self.render or self.video is not None


class _LiveMonitor:
    """Streams a flight to a ``sims.output.recording.Recorder`` as it flies (``sims.flight.loop.Monitor``), frames too."""

    def __init__(self, recorder: Any, renderer: Any, fps: float, every: int) -> None:
        self.recorder, self.renderer, self.fps, self.every = recorder, renderer, fps, every
        self.frames: list[np.ndarray] = []

    def log(self, chunk: FlightResult) -> None:
        self.recorder.log(chunk)
        if self.renderer is not None and chunk.n_periods:
            times, images = self.renderer.render(chunk, fps=self.fps)
            if len(times):
                self.recorder.log_frames(times, images)
                self.frames.append(images)


def _size(text: str) -> tuple[int, int]:
    parts = text.lower().split("x")
    try:
        width, height = (int(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"needs WIDTHxHEIGHT in pixels, e.g. 320x240, got {text!r}") from None
    if not (16 <= width <= 1280 and 16 <= height <= 720):
        raise argparse.ArgumentTypeError(f"frame size must be within 16x16 and 1280x720 pixels, got {text!r}")
    return width, height


def _fps(text: str) -> float:
    from sims.cli.common import positive_float

    value = positive_float(text)
    if value > 100.0:
        raise argparse.ArgumentTypeError(f"must be at most 100 (the control rate), got {text}")
    return value


class FlightCommand:
    """A flight command: its parser, config, outputs and report (``sims.fly`` and ``sims.spiral`` configure it).

    Args:
      prog: the command's name in messages.
      description, epilog: ``--help`` text.
      trajectory: a fixed trajectory kind (``spiral``) or None for ``--trajectory``.
      default_name: the default recording's stem from the config (``spiral-fuzzy``).
      report: the printed summary of a flight.
    """

    def __init__(self, prog: str, description: str, epilog: str, *, trajectory: str | None,
                 default_name: Callable[[FlightConfig], str],
                 report: Callable[[FlightResult, FlightConfig, Outputs], str]) -> None:
        self.trajectory = trajectory
        self.default_name = default_name
        self.report = report
        self.options = config_options(trajectory=trajectory)
        self.parser = ArgumentParser(prog=prog, description=description, epilog=epilog)
        self.parser.add_argument("--config", type=Path, metavar="FILE.toml",
                                 help="read the flight's settings from a TOML file (the keys of campaign scenarios, "
                                      "docs/configuration.md); flags on the command line override it")
        if trajectory is None:
            self.parser.add_argument("--waypoints", type=Path, metavar="FILE",
                                     help="fly a minimum-snap path through the waypoints of a CSV (t,x,y,z[,yaw] or "
                                          "x,y,z[,yaw]) or TOML file (implies --trajectory waypoints)")
        self.dests = add_arguments(self.parser, self.options, group_titles=GROUP_TITLES)
        output = self.parser.add_argument_group("output")
        output.add_argument("--recording", type=Path, metavar="PATH",
                            help="Rerun file to write (default recordings/<trajectory>-<controller>.rrd, numbered "
                                 "-2, -3, ... rather than replacing an earlier one)")
        output.add_argument("--no-recording", action="store_true", help="do not write a recording")
        output.add_argument("--metrics", type=Path, metavar="PATH",
                            help="also write the metrics as JSON here ('-': standard output)")
        output.add_argument("--overwrite", action="store_true",
                            help="allow --recording / --metrics to replace existing files")
        output.add_argument("--quiet", action="store_true", help="print nothing but errors (and --metrics -)")
        watch = self.parser.add_argument_group("watching (docs/watching.md)")
        watch.add_argument("--render", action="store_true",
                           help="add camera frames of the vehicle (MuJoCo's offscreen renderer, headless EGL) to the "
                                "recording")
        watch.add_argument("--render-fps", type=_fps, default=10.0, metavar="FPS",
                           help="frames per second of --render and --video (default 10)")
        watch.add_argument("--render-size", type=_size, default=(320, 240), metavar="WxH",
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

    # ---------------------------------------------------------------------------------------- parsing
    def config(self, args: argparse.Namespace) -> FlightConfig:
        """The flight configuration the arguments describe (``ConfigError`` naming the flag if not)."""
        flat: dict[str, Any] = {}
        if args.config is not None:
            flat = expand_waypoint_file(read_settings(args.config), args.config.parent)
            if self.trajectory is not None and flat.get("trajectory", self.trajectory) != self.trajectory:
                raise ConfigError(f"{args.config}: this command flies the {self.trajectory}; use sims.fly for "
                                  f"trajectory {flat['trajectory']!r}")
        overrides = overrides_from_args(args, self.dests)
        if getattr(args, "waypoints", None) is not None:
            overrides = expand_waypoint_file(overrides | {"trajectory.file": str(args.waypoints)})
        if "trajectory" in overrides and "trajectory" in flat and overrides["trajectory"] != flat["trajectory"]:
            # another trajectory than the file's: the file's trajectory parameters do not apply to it
            flat = {k: v for k, v in flat.items() if not k.startswith("trajectory.")}
        if "controller" in overrides and "controller" in flat and overrides["controller"] != flat["controller"]:
            flat = {k: v for k, v in flat.items() if not k.startswith("controller.")}
        flat |= overrides
        if self.trajectory is not None:
            flat.setdefault("trajectory", self.trajectory)
        try:
            config = unflatten(flat, FlightConfig)
        except ConfigError as error:
            raise ConfigError(self._with_flags(str(error))) from None
        # A user's trajectory or controller that cannot be loaded is a usage error: find out before flying.
        if isinstance(config.trajectory, UserTrajectory):
            config.trajectory.load()
        if isinstance(config.controller, UserController):
            from models.params import QuadrotorParams

            config.controller.build(QuadrotorParams(), config.plant.control_period)
        return config

    def _with_flags(self, message: str) -> str:
        """Names the flag beside each dotted key in a message (``controller.critic (--critic)``); a top-level
        key (``duration``) only where the message opens with it or names it as a setting (``seed = ...``),
        and only if no dotted key was named."""
        named = False
        for info in sorted(self.options, key=lambda i: -len(i.key)):
            key = re.escape(info.key)
            dotted = "." in info.key
            pattern = (rf"(?<![\w.]){key}(?![\w.(])(?! \(--)" if dotted
                       else rf"(?:^{key}(?=[ :])|(?<![\w.]){key}(?= =))")
            opens = not dotted and re.match(rf"{key}(?=[ :])", message) is not None
            if (dotted or opens or not named) and re.search(pattern, message):
                flag = info.flags[0] if info.flags else info.flag
                message = re.sub(pattern, f"{info.key} ({flag})", message, count=1)
                named = named or dotted
                if not dotted:
                    break
        return message

    def outputs(self, args: argparse.Namespace, config: FlightConfig) -> Outputs:
        """Checks every output path before anything is flown (``OutputPathError`` if one cannot be written)."""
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
                    recording = RECORDINGS / f"{self.default_name(config)}.rrd"
                else:
                    recording = check_output_path(free_path(RECORDINGS / f"{self.default_name(config)}.rrd"),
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
        if args.render and recording is None and not (args.spawn or args.connect):
            raise OutputPathError("--render adds frames to the recording: it needs a recording, --spawn or --connect")
        if args.connect is not None and not args.connect.startswith(("rerun://", "rerun+http://", "rerun+https://")):
            raise OutputPathError(f"--connect needs a Rerun URL like rerun+http://127.0.0.1:9876/proxy, "
                                  f"got {args.connect!r}")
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

    # ------------------------------------------------------------------------------------------- main
    def prepare(self, argv: list[str] | None = None, *,
                parsed: Callable[[argparse.Namespace], None] | None = None,
                ) -> tuple[argparse.Namespace, FlightConfig, Outputs]:
        """Everything before the flight: parses, builds and checks the config and the outputs.

        ``parsed(args)`` is called as soon as the arguments are parsed, before the heavy imports.
        Exits with status 2 and one line on stderr (``parser.error``) for anything it refuses; writes nothing.
        """
        args = self.parser.parse_args(argv)
        if parsed is not None:
            parsed(args)
        from sims.plant import QuadrotorPlant  # after parsing: --help answers without MuJoCo and numba

        try:
            # absurd trajectory parameters (a waypoint speed of 1e300) overflow while the trajectory is built;
            # check_flyable below then refuses the non-finite reference in one line, without numpy's warnings
            with np.errstate(all="ignore"):
                config = self.config(args)
            try:  # refuses impossible plant options before anything is written
                QuadrotorPlant(options=config.plant)
            except ValueError as error:
                from sims.config.options import _keyed
                from sims.plant import PlantOptions

                raise ConfigError(self._with_flags(_keyed(str(error), PlantOptions, "plant."))) from None
            try:
                check_flyable(config)
            except ConfigError as error:
                raise ConfigError(self._with_flags(str(error))) from None
            outputs = self.outputs(args, config)
        except (OutputPathError, ValueError) as error:
            self.parser.error(str(error))
        return args, config, outputs

    def main(self, argv: list[str] | None = None) -> int:
        """Runs the command; returns the exit status."""
        try:
            return self._main(argv)
        finally:
            gc.unfreeze()  # start_up froze what it built; a caller that goes on gets it collected again

    def _main(self, argv: list[str] | None) -> int:
        from sims.output.writer import take_early

        early = take_early()  # started before the command's imports (python -m sims.spiral, sims.fly)
        writers: list[Any] = [early] if early is not None else []

        def start_writer(args: argparse.Namespace) -> None:
            # A recording written after the flight (not streamed, no camera frames): a second process imports
            # Rerun on the other core while this one starts and flies (sims/output/writer.py).
            if not (args.no_recording or args.spawn or args.connect or args.render):
                if not writers:
                    from sims.output.writer import RecordingWriter

                    writers.append(RecordingWriter())
            else:
                for writer in writers:
                    writer.cancel()
                writers.clear()

        try:
            return self._fly(argv, start_writer, writers)
        finally:
            for writer in writers:
                writer.cancel()  # unless it wrote: a refused argument, Ctrl-C or a failure leaves no recording

    def _fly(self, argv: list[str] | None, start_writer: Callable[[argparse.Namespace], None],
             writers: list[Any]) -> int:
        with start_up():
            args, config, outputs = self.prepare(argv, parsed=start_writer)
            from sims.flight.run import reference_of, run_flight
            from sims.trajectory import positions_of

            if (outputs.recording is not None or outputs.live) and not writers:
                import sims.output.recording  # noqa: F401  (Rerun's import, a third of start-up, is start-up too)

        title = f"{config.trajectory_name}, {config.controller.label}"
        path_times = np.linspace(0.0, config.duration, max(2, int(config.duration * 20) + 1))
        reference_path = positions_of(reference_of(config), path_times)
        if outputs.recording is not None and outputs.make_recordings_folder:
            RECORDINGS.mkdir(exist_ok=True)
            outputs.recording = free_path(outputs.recording)
        monitor, renderer = None, None
        if outputs.live:
            from sims.output.recording import Recorder

            if outputs.frames:
                from sims.output.render import FlightRenderer

                renderer = FlightRenderer(width=outputs.size[0], height=outputs.size[1])
            realism = config.realism.sensor_noise.active or not config.realism.wind.calm
            learning = config.controller.name.startswith("acnfc-")
            recorder = Recorder(title=title, learning=learning, realism=realism, reference_path=reference_path,
                                path=outputs.recording, spawn=outputs.spawn, connect=outputs.connect,
                                camera=outputs.render)
            monitor = _LiveMonitor(recorder, renderer, outputs.fps, every=10)  # 0.1 s of flight per message
        progress = Progress(self.parser.prog.split()[-1], quiet=args.quiet)
        try:
            result = run_flight(config, progress=progress.callback(), monitor=monitor)
        except KeyboardInterrupt:
            print(f"{self.parser.prog}: interrupted; nothing more was written", file=sys.stderr)
            return 130
        finally:
            progress.close()
            if monitor is not None:
                monitor.recorder.close()
            if renderer is not None:
                renderer.close()
        frames = None
        if monitor is not None and monitor.frames:
            frames = np.concatenate(monitor.frames)
        elif outputs.frames and not outputs.live:
            from sims.output.render import render_frames

            frames_times, frames = render_frames(result, fps=outputs.fps, width=outputs.size[0],
                                                 height=outputs.size[1])
        if outputs.recording is not None and not outputs.live and writers:
            from sims.output.writer import RecordingWriteError

            try:
                writers[0].write(result, outputs.recording, reference_path=reference_path, title=title)
            except RecordingWriteError as error:
                print(f"{self.parser.prog}: error: {error}", file=sys.stderr)
                return 1
        elif outputs.recording is not None and not outputs.live:
            from sims.output.recording import write_recording

            write_recording(result, outputs.recording, reference_path=reference_path, title=title,
                            frames=(frames_times, frames) if outputs.render else None)
        if outputs.video is not None and frames is not None and len(frames):
            from sims.output.render import write_video

            write_video(outputs.video, frames, outputs.fps)
        if outputs.metrics is not None:
            text = json.dumps(metrics_document(result), indent=2) + "\n"
            if str(outputs.metrics) == "-":
                sys.stdout.write(text)
            else:
                outputs.metrics.write_text(text)
        if not args.quiet:
            print(self.report(result, config, outputs))
            if outputs.video is not None:
                print(f"video: {outputs.video}")
        if outputs.viewer:
            replay_in_viewer(result)
        return 0 if result.outcome is Outcome.COMPLETED else 1


def check_flyable(config: FlightConfig) -> None:
    """Refuses a flight that diverges by construction: a start or a reference beyond the divergence limit.

    Such a flight (``--radius 1e6``: 5e5 m/s) diverges on its first period whatever the controller does;
    flying it would only print the errors of one sample. Raises ``ConfigError`` saying what to change.
    """
    from sims.flight.run import reference_of
    from sims.trajectory import positions_of

    period = config.plant.control_period
    n = max(1, int(round(config.duration / period)))
    with np.errstate(all="ignore"):  # absurd parameters overflow: the checks below say so in one line
        positions = positions_of(reference_of(config), np.arange(n + 1) * period)
        steps = np.sqrt(np.sum(np.diff(positions, axis=0) ** 2, axis=1))
    limit = config.limits.max_position_error
    offset = math.dist(config.start_offset, (0.0, 0.0, 0.0))
    if offset > limit:
        raise ConfigError(f"start_offset puts the vehicle {offset:g} m from the reference's start, farther than the "
                          f"divergence limit limits.max_position_error of {limit:g} m: the flight would end at once")
    if not np.all(np.isfinite(positions)):
        raise ConfigError(f"the reference of trajectory {config.trajectory_name!r} is not finite within the "
                          f"{config.duration:g} s flight; check its parameters")
    k = int(np.argmax(~(steps <= limit)))  # the first period that outruns the limit (or overflows)
    if not steps[k] <= limit:
        raise ConfigError(f"the reference moves {steps[k]:.3g} m in one {period:g} s control period (t = "
                          f"{k * period:.2f} s, {steps[k] / period:.3g} m/s), farther than the divergence limit "
                          f"limits.max_position_error of {limit:g} m: no vehicle can follow it; make the "
                          f"trajectory slower ({_trajectory_settings(config)})")


def _trajectory_settings(config: FlightConfig) -> str:
    """The trajectory's numeric settings as ``trajectory.radius = 1e+06`` pairs (flags added by ``_with_flags``)."""
    from sims.config.options import flatten

    pairs = [f"{k} = {_value(v)}" for k, v in flatten(config).items()
             if k.startswith("trajectory.") and isinstance(v, (int, float)) and not isinstance(v, bool)]
    return ", ".join(pairs) or f"trajectory {config.trajectory_name}"


def metrics_document(result: FlightResult) -> dict:
    """What ``--metrics`` writes: the summary of ``sims.flight.metrics`` and the configuration flown, nested."""
    from sims.flight.metrics import summary

    data = summary(result)
    data["config"] = nest({k: v for k, v in result.info.items() if not k.startswith("drawn.")})
    drawn = {k.split(".", 1)[1]: v for k, v in result.info.items() if k.startswith("drawn.")}
    if drawn:
        data["drawn"] = drawn
    data["timing"] = dict(result.timing)
    return data


def disturbance_text(config: FlightConfig) -> str:
    """The disturbance flown, for a report's first line."""
    if config.disturbance is None:
        return "no disturbance"
    return f"white-noise m_x (std {config.disturbance.std:g} N m, seed {config.seed})"


def settings_lines(config: FlightConfig) -> list[str]:
    """``group: key = value, ...`` for each of realism, plant and faults that differs from the default."""
    lines = []
    for group in ("realism", "plant", "faults"):
        changed = settings_line(config, group)
        if changed:
            lines.append(f"{group}: {changed}")
    return lines


def closing_lines(result: FlightResult, outputs: Outputs) -> list[str]:
    """A report's last lines: wall time (and the kernels' one-off compile), where the outputs went."""
    lines = []
    wall = result.timing.get("wall_time_s")
    if wall:
        line = f"wall time: {wall:.2f} s ({result.flown_duration / wall:.3g} x real time)"
        warm_up = result.timing.get("warm_up_s", 0.0)
        if warm_up > 0.5:  # a fresh machine: numba compiled the kernels (cached for later runs)
            line += f", after {warm_up:.1f} s compiling the controller kernels once"
        lines.append(line)
    if outputs.recording is not None:
        lines.append(f"recording: {outputs.recording}   (view: rerun {outputs.recording})")
    if outputs.metrics is not None and str(outputs.metrics) != "-":
        lines.append(f"metrics: {outputs.metrics}")
    return lines


def settings_line(config: FlightConfig, keys_from: str) -> str:
    """The non-default settings under ``keys_from`` (``realism``, ``plant``), as ``key = value`` pairs."""
    from sims.config.options import flatten

    default = flatten(FlightConfig())
    ours = flatten(config)
    changed = [f"{k.split('.', 1)[1]} = {_value(v)}" for k, v in ours.items()
               if k.startswith(keys_from + ".") and default.get(k) != v]
    return ", ".join(changed)


def _value(value: Any) -> str:
    if isinstance(value, list):
        return "(" + ", ".join(_value(v) for v in value) + ")"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


#: A diverged flight's errors are printed only if it flew at least this many periods: the error of one
#: sample (the start, where the vehicle sits on the reference) is no tracking result.
MIN_PERIODS_FOR_ERRORS = 2


def no_errors_line(result: FlightResult) -> str | None:
    """Why a flight has no tracking errors worth printing (diverged within its first period), or None."""
    if result.n_periods >= MIN_PERIODS_FOR_ERRORS:
        return None
    return (f"  no tracking errors: the flight diverged after {result.n_periods} control period"
            f"{'' if result.n_periods == 1 else 's'}")


def error_table(result: FlightResult) -> list[str]:
    """RMSE, largest error and the 3-D RMSE of a flight, one row per axis (one line if it flew too little)."""
    from sims.flight.metrics import max_abs_error, rmse

    short = no_errors_line(result)
    if short is not None:
        return [short]
    ours = rmse(result)
    largest = max_abs_error(result)
    lines = ["  axis   RMSE (m)   max |e| (m)"]
    for i, axis in enumerate("xyz"):
        lines.append(f"  {axis:4s} {ours[i]:10.4f}   {largest[i]:11.4f}")
    lines.append(f"  3-D  {math.sqrt(float(np.sum(ours**2))):10.4f}")
    return lines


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
