"""The README's benchmark numbers are the committed leaderboard's: both parsed, compared entry by entry."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BOARD = ROOT / "docs" / "benchmark" / "leaderboard.md"
RATIOS = "## 3-D RMSE ratio to the best controller, per trajectory and cell"
BEST = "## The best controller per trajectory and cell"


def _section(text: str, title: str) -> str:
    """The lines under ``title`` up to the next second-level heading."""
    return text.split(title + "\n", 1)[1].split("\n## ", 1)[0]


def _rows(lines: list[str]) -> list[list[str]]:
    """The cells of a Markdown table's lines (header first, the |---| rule left out)."""
    return [[cell.strip() for cell in line.strip().strip("|").split("|")] for line in lines
            if line.startswith("|") and not line.startswith("|---")]


def ratio_tables(text: str) -> dict[tuple[str, str, str], str]:
    """(trajectory, controller, cell) -> the ratio as the leaderboard prints it (``2.61``, ``0.17 (1/3 d)``)."""
    out = {}
    for block in _section(text, RATIOS).split("\n### ")[1:]:
        trajectory, *lines = block.splitlines()
        header, *body = _rows(lines)
        for row in body:
            out.update({(trajectory.strip(), row[0], cell): value for cell, value in zip(header[1:], row[1:])})
    return out


def best_table(text: str) -> dict[tuple[str, str], str]:
    """(trajectory, cell) -> the best controller's name."""
    header, *body = _rows(_section(text, BEST).splitlines())
    return {(trajectory, row[0]): entry.split()[0] for row in body for trajectory, entry in zip(header[1:], row[1:])}


def _numbers(text: str) -> list[str]:
    return [word.strip() for word in text.split("/")]


def test_the_readme_quotes_the_committed_leaderboard():
    board, readme = BOARD.read_text(), (ROOT / "README.md").read_text()
    matrix = re.search(r"(\d+) controllers x (\d+) trajectories x (\d+) cells x (\d+) seeds", board).groups()
    quoted = re.search(r"the full development benchmark \((\d+) controllers x (\d+) trajectories x (\d+) cells x "
                       r"(\d+) seeds", " ".join(readme.split()))
    assert quoted and quoted.groups() == matrix
    flights = re.search(r"(\d+) of (\d+) flights recorded", board).groups()
    assert f"{int(flights[1]):,} development flights" in " ".join(readme.split())


def test_the_parsers_read_the_tables_the_leaderboard_writes():
    from sims.experiments import benchmark as bm

    bench = bm.Benchmark(controllers=("pid", "geometric-instant"), trajectories=(bm.BENCH_TRAJECTORIES["circle"],),
                         cells=(bm.CELLS["nominal"], bm.CELLS["delay-2"]), seeds=2)
    rows = [{"flyer": f, "scenario": f"circle/{c}", "index": i, "status": "completed", "rmse_3d_m": v}
            for f, c, values in (("pid", "nominal", (0.02, 0.02)), ("geometric-instant", "nominal", (0.01, 0.01)),
                                 ("pid", "delay-2", (0.03, 0.03)), ("geometric-instant", "delay-2", (0.06, 0.06)))
            for i, v in enumerate(values)]
    text = bm.leaderboard_markdown(bm.leaderboard(rows, bench), bench, command="x", heatmap=None)
    assert ratio_tables(text) == {("circle", "pid", "nominal"): "2.00", ("circle", "pid", "delay-2"): "1.00",
                                  ("circle", "geometric-instant", "nominal"): "1.00",
                                  ("circle", "geometric-instant", "delay-2"): "2.00"}
    assert best_table(text) == {("circle", "nominal"): "geometric-instant", ("circle", "delay-2"): "pid"}


TEST_BOARD = ROOT / "docs" / "benchmark-test" / "leaderboard.md"


def focus_table(text: str) -> tuple[str, dict[str, str]]:
    """(controller, {cell: "ratio [low, high]"}) of the leaderboard's headline section, its per-cell rows."""
    title = re.search(r"^## (\S+) against the best controller, per cell$", text, re.MULTILINE)
    header, *body = _rows(_section(text, title.group(0)[3:]).splitlines())
    return title.group(1), {row[0]: row[3] for row in body if row[1] == "all"}


def test_the_readme_quotes_the_test_set_headline():
    board, readme = TEST_BOARD.read_text(), " ".join((ROOT / "README.md").read_text().split())
    controller, cells = focus_table(board)
    quoted = re.search(rf"`{re.escape(controller)}`'s 3-D RMSE over the best controller's, per cell \(([^)]*)\): (.+?\])\. ",
                       readme)
    assert quoted, "README: the test-set headline sentence is missing"
    entries = dict(re.findall(r"([\w.+%-]+) ([0-9.]+ \[[0-9.]+, [0-9.]+\]|[0-9.]+|inf)", quoted.group(2)))
    assert entries == {cell: value for cell, value in cells.items()}
    flights = re.search(r"(\d+) of (\d+) flights recorded", board).groups()
    assert f"{int(flights[1]):,} flights" in readme


def test_the_committed_test_set_leaderboard_regenerates_from_its_rows():
    """docs/benchmark-test/leaderboard.md, byte for byte, from its runs.parquet (the ledger line as committed)."""
    import sims.cli.benchmark as cli
    from sims.experiments import benchsets
    from sims.experiments.benchmark import HEATMAP, leaderboard, leaderboard_markdown, read_rows

    folder = TEST_BOARD.parent
    bench = benchsets.read_test_set().benchmark()
    board = leaderboard(read_rows(folder), bench)
    text = leaderboard_markdown(board, bench, command=cli._test_command(bench, Path("docs/benchmark-test")),
                                heatmap=HEATMAP, preamble=(benchsets.ledger_line(),), held_out=True)
    assert text == TEST_BOARD.read_text()
