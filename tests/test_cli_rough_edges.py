"""What a user expects of every command: --version, a short --help, lists from the registries, progress when
output is piped (rendering, tuning), a video without a recording."""

from __future__ import annotations

import importlib
import io
import os
import subprocess
import sys

import pytest

from sims.cli.main import SUBCOMMANDS
from sims.version import package_version


# ------------------------------------------------------------------------------------------- --version
@pytest.mark.parametrize("name", sorted(SUBCOMMANDS))
def test_every_command_answers_version_from_the_package_metadata(name, capsys):
    module = importlib.import_module(SUBCOMMANDS[name].module)
    with pytest.raises(SystemExit) as done:
        module.main(["--version"])
    assert done.value.code == 0
    out = capsys.readouterr().out.strip()
    assert out.endswith(" " + package_version()) and len(out.splitlines()) == 1, out


def test_the_version_is_the_installed_distributions():
    from importlib.metadata import PackageNotFoundError, version

    try:
        expected = version("acnfc-quadrotor")
    except PackageNotFoundError:
        pytest.skip("the source tree is not installed")
    assert package_version() == expected


# ------------------------------------------------------------------------------------- sims.fly --help
def _help(*flags: str) -> str:
    from sims.cli.fly import COMMAND

    out = io.StringIO()
    with pytest.raises(SystemExit) as done:
        stdout, sys.stdout = sys.stdout, out
        try:
            COMMAND.parser.parse_args(list(flags))
        finally:
            sys.stdout = stdout
    assert done.value.code == 0
    return out.getvalue()


def test_fly_help_is_short_and_says_where_the_rest_is():
    text = _help("--help")
    lines = text.splitlines()
    assert lines[0] == "usage: python -m sims.fly [options]"  # was a 90-line usage block
    assert len(lines) <= 110, len(lines)  # was 426 lines
    for flag in ("--trajectory", "--controller", "--critic", "--variant", "--critic-params", "--duration", "--seed",
                 "--recording", "--no-recording", "--render", "--video", "--connect", "--list", "--help-all",
                 "--version"):
        assert f"  {flag}" in text, flag
    assert "--controller.critic" not in text and "--controller.cascade.leakage" not in text
    assert "--help-all lists them, docs/configuration.md explains each" in text


def test_fly_help_all_lists_every_option_of_the_configuration():
    from sims.cli.fly import COMMAND

    text = _help("--help-all")
    assert text.startswith("usage: python -m sims.fly [options]\n")
    for info in COMMAND.options:
        for flag in info.flags or (info.flag,):
            assert flag in text, flag


# ---------------------------------------------------------------------------------------- sims.fly --list
def _listing(what: str, capsys) -> list[str]:
    from sims.cli.fly import COMMAND

    with pytest.raises(SystemExit) as done:
        COMMAND.prepare(["--list", what])
    assert done.value.code == 0
    return capsys.readouterr().out.splitlines()


def test_list_trajectories_and_controllers_name_the_registries_entries(capsys):
    from sims.config.tree import CONTROLLER_CHOICE
    from sims.trajectory import TRAJECTORIES

    lines = _listing("trajectories", capsys)
    assert [line.split()[0] for line in lines[1:]] == list(TRAJECTORIES)
    lines = _listing("controllers", capsys)
    assert [line.split()[0] for line in lines[1:]] == list(CONTROLLER_CHOICE.kinds)
    assert "--critic pd|fuzzy" in lines[1]


def test_list_cells_prints_flags_that_fly_exactly_each_cell(capsys):
    import shlex

    from sims.cli.fly import COMMAND
    from sims.config.options import overrides_from_args, unflatten
    from sims.config.tree import FlightConfig
    from sims.experiments.cells import REGISTRY, cell

    lines = _listing("cells", capsys)[1:]
    named = {line.split()[0]: line for line in lines if not line.startswith("    ")}
    assert list(named) == list(REGISTRY)
    for name, line in named.items():
        flags = line.split(None, 1)[1] if len(line.split(None, 1)) > 1 else ""
        argv = [] if flags.startswith("(nothing") else shlex.split(flags)
        args = COMMAND.parser.parse_args(argv)
        parsed = overrides_from_args(args, COMMAND.dests)
        settings = dict(cell(name).settings)
        assert set(parsed) == set(settings), name
        assert unflatten(parsed, FlightConfig) == unflatten(settings, FlightConfig), name


# ----------------------------------------------------------------------------------- rendering, piped
def _can_render() -> bool:
    from sims.output.render import FlightRenderer, RenderUnavailable

    try:
        FlightRenderer(width=64, height=48).close()
    except RenderUnavailable:
        return False
    return True


def test_render_video_without_a_recording_prints_progress_when_piped_and_times_the_rendering(tmp_path):
    if not _can_render():
        pytest.skip("no OpenGL for offscreen rendering here")
    pytest.importorskip("imageio_ffmpeg")
    video = tmp_path / "flight.mp4"
    done = subprocess.run([sys.executable, "-m", "sims.fly", "--trajectory", "hover", "--duration", "0.6",
                           "--render", "--video", str(video), "--no-recording", "--render-size", "64x48"],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path,
                          env=dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl")))
    assert done.returncode == 0, done.stderr  # was refused: "--render ... needs a recording"
    assert video.stat().st_size > 0 and not (tmp_path / "recordings").exists()
    progress = [line for line in done.stderr.splitlines() if line.startswith("rendering: ")]
    assert progress and progress[-1].startswith("rendering: 6/6 frames (100 %)"), done.stderr
    wall = [line for line in done.stdout.splitlines() if line.startswith("wall time: ")]
    assert len(wall) == 1 and " s rendering 6 frames" in wall[0], done.stdout


# ------------------------------------------------------------------------------------ counted progress
class _Stream(io.StringIO):
    def __init__(self, tty: bool) -> None:
        super().__init__()
        self._tty = tty

    def isatty(self) -> bool:
        return self._tty


def test_count_progress_prints_plain_lines_per_step_when_not_a_terminal():
    from sims.output.progress import CountProgress

    clock = iter(range(1000)).__next__
    terminal, lines = _Stream(tty=False), _Stream(tty=False)
    bar = CountProgress("tune", terminal=terminal, lines=lines, unit="trials", steps=4, interval_s=1e9,
                        clock=lambda: float(clock()))
    for done in (0, 0, 1, 1, 2, 3, 4, 5, 6, 7, 8, 8):  # polls repeat counts
        bar.update(done, 8, {"best": "0.1 m"})
    bar.close()
    printed = lines.getvalue().splitlines()
    assert [line.split(" trials")[0] for line in printed] == ["tune: 0/8", "tune: 2/8", "tune: 4/8", "tune: 6/8",
                                                                 "tune: 8/8"]
    assert printed[-1].startswith("tune: 8/8 trials (100 %)") and printed[-1].endswith(", best 0.1 m")
    assert terminal.getvalue() == ""  # nothing on the terminal's stream: it is not one


def test_count_progress_draws_a_bar_on_a_terminal_and_no_lines():
    from sims.output.progress import CountProgress

    terminal, lines = _Stream(tty=True), _Stream(tty=False)
    bar = CountProgress("tune", terminal=terminal, lines=lines, unit="trials")
    for done in range(5):
        bar.update(done, 4)
    bar.close()
    assert "4/4" in terminal.getvalue() and lines.getvalue() == ""


@pytest.mark.long
def test_tune_prints_progress_lines_on_stdout_when_piped_and_no_optuna_info(tmp_path):
    done = subprocess.run([sys.executable, "-m", "sims.tune", "--quick", "--trials", "2", "--folder",
                           str(tmp_path / "s"), "--no-validate"], capture_output=True, text=True, timeout=600,
                          env=dict(os.environ, MUJOCO_GL="disable"))
    assert done.returncode == 0, done.stderr
    assert "[I " not in done.stderr and "\r" not in done.stderr, done.stderr  # no Optuna INFO, no bar
    assert done.stdout.splitlines()[0].startswith("tune: 0/2 trials (0 %)"), done.stdout
    assert any(line.startswith("tune: 2/2 trials (100 %)") for line in done.stdout.splitlines()), done.stdout
