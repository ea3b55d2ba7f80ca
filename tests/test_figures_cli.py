"""``acnfc figures``: names every figure, writes real PNGs inside --out only, never replaces a file unasked,
and refuses bad input in one line with status 2 before anything is written."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from acnfc.figures import figure_builders
from sims.cli import figures as command
from sims.cli.main import SUBCOMMANDS
from sims.output import figures as library
from sims.output.figures import DOC_FIGURES, DocFigure

ROOT = Path(__file__).resolve().parents[1]
GUIDE_FIGURES = ("trajectories", "fly-figure-eight", "rendered-frame-spiral")


def _files(folder: Path) -> list[str]:
    """Every file under ``folder`` (hidden ones too: a left-over partial drawing would show), relative."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())


def _refused(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """Runs the command expecting exit status 2 and returns its single line of stderr."""
    with pytest.raises(SystemExit) as done:
        command.main(argv)
    assert done.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("acnfc figures: error: "), err
    return err


def test_help_documents_every_flag(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:
        command.main(["--help"])
    assert done.value.code == 0
    out = capsys.readouterr().out
    for flag in ("--out", "--only", "--list", "--dpi", "--overwrite", "Exit status"):
        assert flag in out


def test_list_names_every_figure(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert command.main(["--list", "--out", str(tmp_path / "out")]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == list(DOC_FIGURES)
    assert [line.split()[1] for line in lines] == [figure.filename for figure in DOC_FIGURES.values()]
    assert set(figure_builders()) | set(GUIDE_FIGURES) == set(DOC_FIGURES)  # the paper's Figs. 5-13 and surfaces
    assert not (tmp_path / "out").exists()


def test_only_trajectories_writes_one_real_image_and_refuses_to_replace_it(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "new" / "images"
    assert command.main(["--only", "trajectories", "--out", str(out), "--dpi", "40"]) == 0
    target = out / "trajectories.png"
    assert f"[1/1] wrote {target}" in capsys.readouterr().out
    assert _files(tmp_path) == ["new/images/trajectories.png"]
    with Image.open(target) as image:
        assert image.format == "PNG" and image.size == (12 * 40, round(7.6 * 40))  # figsize (in) x dpi
        image.verify()

    before, stamp = target.read_bytes(), target.stat().st_mtime_ns
    err = _refused(["--only", "trajectories", "--out", str(out), "--dpi", "30"], capsys)
    assert str(target) in err and "--overwrite" in err
    assert target.read_bytes() == before and target.stat().st_mtime_ns == stamp
    assert _files(tmp_path) == ["new/images/trajectories.png"]

    assert command.main(["--only", "trajectories", "--out", str(out), "--dpi", "30", "--overwrite"]) == 0
    with Image.open(target) as image:
        assert image.size == (12 * 30, round(7.6 * 30))
    assert _files(tmp_path) == ["new/images/trajectories.png"]


def test_a_glob_chooses_several(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert command.main(["--only", "fig07*", "critic_surface_psi", "--out", str(tmp_path), "--dpi", "20"]) == 0
    assert _files(tmp_path) == ["critic_surface_psi.png", "fig07_network_mfs_psi.png"]
    assert capsys.readouterr().out.count(" wrote ") == 2


def test_an_unknown_name_is_one_line_and_writes_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    err = _refused(["--only", "trajectories", "fig99", "--out", str(tmp_path / "out")], capsys)
    assert "'fig99'" in err and "--list" in err
    assert not any(tmp_path.iterdir())


def test_an_out_that_is_a_file_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "images"
    out.write_text("not a folder")
    assert "is a file" in _refused(["--only", "fig07*", "--out", str(out)], capsys)
    assert out.read_text() == "not a folder"


def test_missing_matplotlib_is_one_line_and_writes_nothing(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # makes `import matplotlib` fail
    assert "pip install" in _refused(["--out", str(tmp_path / "out")], capsys)
    assert not any(tmp_path.iterdir())


def test_without_opengl_a_named_rendered_frame_is_refused_before_anything_is_written(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(library, "rendering_problem", lambda: "no OpenGL context here")
    err = _refused(["--only", "fig07*", "rendered-frame-spiral", "--out", str(tmp_path)], capsys)
    assert "rendered-frame-spiral" in err and "no OpenGL context here" in err
    assert not any(tmp_path.iterdir())


def test_without_opengl_the_rendered_frame_is_skipped_and_the_others_drawn(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(library, "rendering_problem", lambda: "no OpenGL context here")
    assert command.main(["--only", "rendered*", "fig07*", "--out", str(tmp_path), "--dpi", "20"]) == 0
    captured = capsys.readouterr()
    assert _files(tmp_path) == ["fig07_network_mfs_psi.png"]
    assert "[1/1] wrote" in captured.out
    [skip] = captured.err.splitlines()
    assert skip == "acnfc figures: skipping rendered-frame-spiral: no OpenGL context here"


def test_a_file_appearing_after_the_checks_is_not_replaced(tmp_path: Path) -> None:
    target = tmp_path / "late.png"
    target.write_bytes(b"someone else's")
    figure = DocFigure("late", "late.png", "a stand-in", lambda path, dpi: path.write_bytes(b"ours"))
    with pytest.raises(FileExistsError):
        command._write(figure, target, dpi=10, overwrite=False)
    assert target.read_bytes() == b"someone else's"
    assert _files(tmp_path) == ["late.png"]  # the partial drawing is gone
    command._write(figure, target, dpi=10, overwrite=True)
    assert target.read_bytes() == b"ours" and _files(tmp_path) == ["late.png"]


def test_the_figure_eight_figure_draws_from_short_flights(tmp_path: Path) -> None:
    path = tmp_path / "f8.png"
    library.draw_fly_figure_eight(path, 30, duration=2.5)  # the docs' figure flies 20 s
    with Image.open(path) as image:
        assert image.size == (11 * 30, round(4.2 * 30))


def test_the_rendered_frame_is_a_camera_image(tmp_path: Path) -> None:
    problem = library.rendering_problem()
    if problem is not None:
        pytest.skip(problem)
    path = tmp_path / "frame.png"
    library.draw_rendered_frame(path, duration=1.0, frame_time=0.5)
    with Image.open(path) as image:
        assert image.size == (library.FRAME_WIDTH, library.FRAME_HEIGHT) and image.mode == "RGB"
        colours = np.unique(np.asarray(image).reshape(-1, 3), axis=0)
        assert len(colours) > 100  # a scene, not a blank buffer


def test_the_subcommand_and_its_entry_point(tmp_path: Path) -> None:
    assert SUBCOMMANDS["figures"].module == "sims.cli.figures"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}  # this checkout, from any folder
    done = subprocess.run([sys.executable, "-m", "sims.figures", "--list", "--only", "fig1*"],
                          capture_output=True, text=True, cwd=tmp_path, env=env, timeout=120)
    assert done.returncode == 0, done.stderr
    assert [line.split()[0] for line in done.stdout.splitlines()] == [
        "fig10_critic_mfs_z", "fig11_critic_mfs_phi", "fig12_critic_mfs_theta", "fig13_critic_mfs_psi"]
