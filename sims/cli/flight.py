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
import importlib
import json
import math
import re
import sys
from pathlib import Path
from typing import Any, Callable

import numpy as np

from sims.cli.common import ArgumentParser, OutputPathError, Progress, free_path, start_up
from sims.cli.flight_outputs import (RECORDINGS, LiveMonitor, Outputs, add_output_arguments, check_outputs,
                                     replay_in_viewer)
from sims.cli.flight_report import metrics_document, trajectory_settings
from sims.config.tree import BaselineController, FlightConfig, UserController, UserTrajectory
from sims.config.files import expand_waypoint_file, read_settings
from sims.config.options import ConfigError, OptionInfo, add_arguments, overrides_from_args, schema, unflatten
from sims.flight.result import FlightResult, Outcome

__all__ = ["FlightCommand", "check_flyable", "config_options"]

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
        # --help shows the flags most flights need; --help-all every key of the configuration (hundreds of lines).
        self.parser = ArgumentParser(prog=prog, description=description, epilog=epilog, add_help=False,
                                     usage="%(prog)s [options]")
        about = self.parser.add_argument_group("help")
        about.add_argument("-h", "--help", action=_BriefHelp, help="show the common options and exit")
        about.add_argument("--help-all", action=_FullHelp,
                           help="show every option (every key of the flight configuration) and exit")
        if trajectory is not None:  # its parameters are what a user of a one-trajectory command changes
            self.parser.brief_groups = frozenset({GROUP_TITLES["trajectory"]})  # type: ignore[attr-defined]
        if trajectory is None:
            from sims.cli.listing import LISTS

            about.add_argument("--list", choices=LISTS, metavar="|".join(LISTS),
                               help="list the trajectories, controllers or effect cells (as the flags that fly "
                                    "them) and exit")
        self.parser.add_argument("--config", type=Path, metavar="FILE.toml",
                                 help="read the flight's settings from a TOML file (the keys of campaign scenarios, "
                                      "docs/configuration.md); flags on the command line override it")
        if trajectory is None:
            self.parser.add_argument("--waypoints", type=Path, metavar="FILE",
                                     help="fly a minimum-snap path through the waypoints of a CSV (t,x,y,z[,yaw] or "
                                          "x,y,z[,yaw]) or TOML file (implies --trajectory waypoints)")
        self.dests = add_arguments(self.parser, self.options, group_titles=GROUP_TITLES)
        add_output_arguments(self.parser)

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
        if isinstance(config.controller, (UserController, BaselineController)):
            try:
                config.controller.check(config.plant.control_period)
            except ValueError as error:
                raise ConfigError(self._with_flags(f"controller.{error}")) from None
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

    # ------------------------------------------------------------------------------------------- main
    def prepare(self, argv: list[str] | None = None, *,
                parsed: Callable[[argparse.Namespace], None] | None = None,
                ) -> tuple[argparse.Namespace, FlightConfig, Outputs]:
        """Everything before the flight: parses, builds and checks the config and the outputs.

        ``parsed(args)`` is called as soon as the arguments are parsed, before the heavy imports.
        Exits with status 2 and one line on stderr (``parser.error``) for anything it refuses; writes nothing.
        """
        args = self.parser.parse_args(argv)
        if getattr(args, "list", None) is not None:
            from sims.cli.listing import listing

            print(listing(args.list, self.options))
            raise SystemExit(0)
        if parsed is not None:
            parsed(args)
        from sims.plant import QuadrotorPlant  # after parsing: --help answers without MuJoCo and numba

        try:
            # absurd trajectory parameters (a waypoint speed of 1e300) overflow while the trajectory is built;
            # check_flyable below then refuses the non-finite reference in one line, without numpy's warnings
            with np.errstate(all="ignore"):
                config = self.config(args)
            try:  # refuses impossible plant options before anything is written
                QuadrotorPlant(vehicle=config.vehicle_spec, options=config.plant)
            except ValueError as error:
                from sims.config.options import _keyed
                from sims.plant import PlantOptions

                raise ConfigError(self._with_flags(_keyed(str(error), PlantOptions, "plant."))) from None
            try:
                check_flyable(config)
            except ConfigError as error:
                raise ConfigError(self._with_flags(str(error))) from None
            outputs = check_outputs(args, self.default_name(config))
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
                importlib.import_module("sims.output.recording")  # Rerun's import, a third of start-up, is start-up too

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

                renderer = FlightRenderer(_vehicle_model(config), width=outputs.size[0], height=outputs.size[1])
            realism = config.realism.sensor_noise.active or not config.realism.wind.calm
            learning = config.controller.name.startswith("acnfc-")
            recorder = Recorder(title=title, learning=learning, realism=realism, reference_path=reference_path,
                                path=outputs.recording, spawn=outputs.spawn, connect=outputs.connect,
                                camera=outputs.render, params=config.vehicle_spec.params)
            monitor = LiveMonitor(recorder, renderer, outputs.fps, every=10)  # 0.1 s of flight per message
        progress = Progress(self.parser.prog.split()[-1], quiet=args.quiet)
        try:
            result = run_flight(config, progress=progress.callback(), monitor=monitor)
        except KeyboardInterrupt:
            print(f"{self.parser.prog}: interrupted; nothing more was written", file=sys.stderr)
            return 130
        finally:
            progress.close()
            if monitor is not None:
                monitor.flush()  # the periods held since its last send (a Ctrl-C too: they were flown)
                monitor.recorder.close()
            if renderer is not None:
                renderer.close()
        frames = None
        if monitor is not None and monitor.frames:
            frames = np.concatenate(monitor.frames)
        elif outputs.frames and not outputs.live:
            import time

            from sims.output.progress import CountProgress
            from sims.output.render import render_frames

            # After the flight and often longer than it (tens of ms a frame): a bar on a terminal, plain lines
            # on stderr when piped (stdout may carry --metrics -), and its time in the report.
            rendering = CountProgress("rendering", quiet=args.quiet, lines=sys.stderr, unit="frames")
            began = time.perf_counter()
            try:
                frames_times, frames = render_frames(result, fps=outputs.fps, width=outputs.size[0],
                                                     height=outputs.size[1], model=_vehicle_model(config),
                                                     progress=lambda done, total: rendering.update(done, total))
            except KeyboardInterrupt:
                print(f"{self.parser.prog}: interrupted while rendering; nothing was written", file=sys.stderr)
                return 130
            finally:
                rendering.close()
            outputs.render_s, outputs.frames_rendered = time.perf_counter() - began, len(frames)
        if outputs.recording is not None and not outputs.live and writers:
            from sims.output.writer import RecordingWriteError

            try:
                writers[0].write(result, outputs.recording, reference_path=reference_path, title=title,
                                 params=config.vehicle_spec.params)
            except RecordingWriteError as error:
                print(f"{self.parser.prog}: error: {error}", file=sys.stderr)
                return 1
        elif outputs.recording is not None and not outputs.live:
            from sims.output.recording import write_recording

            write_recording(result, outputs.recording, reference_path=reference_path, title=title,
                            frames=(frames_times, frames) if outputs.render else None,
                            params=config.vehicle_spec.params)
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


#: The configuration flags ``--help`` shows (by their short spelling); the others are in ``--help-all``.
BRIEF_FLAGS = frozenset({"--version", "--config", "--waypoints", "--trajectory", "--smooth-start", "--controller",
                         "--critic", "--variant", "--critic-params", "--disturbance", "--start", "--duration", "--seed"})
#: Groups ``--help`` shows whole.
BRIEF_GROUPS = frozenset({"help", "output", "watching (docs/watching.md)"})


class _BriefHelp(argparse.Action):
    """``--help``: the usage line, the common flags (each by its short spelling), and where the rest are."""

    def __init__(self, option_strings: list[str], dest: str = argparse.SUPPRESS, **kwargs: Any) -> None:
        super().__init__(option_strings, dest=dest, nargs=0, default=argparse.SUPPRESS, help=kwargs.get("help"))

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        groups = BRIEF_GROUPS | getattr(parser, "brief_groups", frozenset())
        shown = {id(a) for g in parser._action_groups if g.title in groups for a in g._group_actions}
        hidden, saved = 0, []
        for action in parser._actions:
            saved.append((action, action.help, action.option_strings))
            if id(action) in shown or action.dest == "help":
                continue
            if BRIEF_FLAGS & set(action.option_strings):
                # the short spelling alone (--critic, not also --controller.critic)
                action.option_strings = [f for f in action.option_strings if f in BRIEF_FLAGS] or \
                    action.option_strings
            else:
                action.help = argparse.SUPPRESS
                hidden += 1
        try:
            text = parser.format_help()
        finally:
            for action, help_text, flags in saved:
                action.help, action.option_strings = help_text, flags
        print(text + f"\n{hidden} more options, one for every key of the flight configuration (the trajectory's "
                     f"parameters, the cascade's options, plant, faults, realism, limits): --help-all lists them, "
                     f"docs/configuration.md explains each.")
        parser.exit(0)


class _FullHelp(argparse.Action):
    """``--help-all``: argparse's full help, every option."""

    def __init__(self, option_strings: list[str], dest: str = argparse.SUPPRESS, **kwargs: Any) -> None:
        super().__init__(option_strings, dest=dest, nargs=0, default=argparse.SUPPRESS, help=kwargs.get("help"))

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        parser.print_help()
        parser.exit(0)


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
                          f"trajectory slower ({trajectory_settings(config)})")




def _vehicle_model(config: FlightConfig):
    """The MuJoCo model frames of ``config``'s flight are rendered with: None (the packaged model) for the
    paper's vehicle, else the model built from the vehicle's file (``models.vehicle_model``)."""
    from models.loader import load_model
    from models.params import QuadrotorParams

    params = config.vehicle_spec.params
    return None if params == QuadrotorParams() else load_model(vehicle=params)
