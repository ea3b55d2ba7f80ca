"""The paper's figures (Figs. 5-13 and the critic surfaces): every one named, each drawn.

``acnfc figures`` writes them (tests/test_figures_cli.py)."""

from pathlib import Path

from acnfc import figures


def test_every_paper_figure_has_a_name() -> None:
    names = list(figures.figure_builders())
    assert [n[:5] for n in names[:9]] == [f"fig{i:02d}" for i in range(5, 14)]
    assert names[9:] == [f"critic_surface_{a}" for a in ("x", "y", "z", "phi", "theta", "psi")]


def test_surface_figure_draws(tmp_path: Path) -> None:
    fig = figures.draw_critic_surface(figures.Axis.PSI, points=9)
    fig.savefig(tmp_path / "s.png", dpi=30)
    assert (tmp_path / "s.png").stat().st_size > 0
