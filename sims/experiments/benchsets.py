"""The benchmark's two sets: the development set, free for design, and the sealed test set, flown for the headline.

The *development set* is the benchmark as it has been flown while controllers were designed, tuned and chosen:
every trajectory of ``sims.experiments.benchmark.BENCH_TRAJECTORIES``, every cell of its ``CELLS``, on the
campaign seeds ``DEV_CAMPAIGN_SEEDS`` (``python -m sims.benchmark --set dev``, the default).

The *test set* is one file, ``testset.toml`` beside this module: its trajectories, cells, campaign seed and seed
count under ``[definition]``, and ``digest``, the sha256 of that table's canonical JSON (``canonical_digest``).
``read_test_set`` refuses the file when the two disagree, so an edited test set cannot be flown under the old
one's name. Its cells are literal settings rather than registry names: a later change to a registry cell cannot
change a sealed flight behind its digest. ``python -m sims.benchmark --set test`` flies it and records the run in
the ledger ``docs/benchmark/test-runs.json`` (``record_test_run``), whose count every leaderboard prints.

A benchmark folder holds ``benchmark-set.json`` naming its set (``mark_folder``); a folder of one set is refused
to the other (``check_folder``). ``python -m sims.experiments.benchsets --write`` regenerates docs/testset.md.
"""

from __future__ import annotations

import datetime
import hashlib
import json
import re
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

from sims.experiments.benchmark import (BENCH_TRAJECTORIES, CELLS, DEFAULT_CONTROLLERS, SET_MARKER, Benchmark,
                                       BenchTrajectory, Cell)
from sims.experiments.store import CampaignStore, code_version

__all__ = ["DEV", "DEV_CAMPAIGN_SEEDS", "DEV_SEED_INDICES", "LEDGER_PATH", "SETS", "SET_MARKER", "TEST",
           "TESTSET_PATH", "BenchSet", "TestSetError", "canonical_digest", "check_development", "check_folder",
           "development_set", "finish_test_run", "ledger_line", "mark_folder", "markdown", "read_ledger",
           "read_test_set", "record_test_run", "rl_range_note", "seal", "test_runs"]

ROOT = Path(__file__).resolve().parents[2]
TESTSET_PATH = Path(__file__).resolve().with_name("testset.toml")
LEDGER_PATH = ROOT / "docs" / "benchmark" / "test-runs.json"
DOC_PATH = ROOT / "docs" / "testset.md"
DEV, TEST = "dev", "test"
SETS = (DEV, TEST)

#: The campaign seeds the development set has been flown on: 0, the committed benchmark's (docs/benchmark), and
#: 1, the RL policy's validation benchmark (docs/rl.md, "What is held out").
DEV_CAMPAIGN_SEEDS: tuple[int, ...] = (0, 1)
#: Seed indices counted as seen per development scenario: the campaign engine's default run count, well above the
#: 30 of the committed benchmark, so that a longer development run cannot reach a test seed either.
DEV_SEED_INDICES = 100


class TestSetError(ValueError):
    """The test-set file cannot be used: unreadable, malformed, or its digest does not match its definition."""

    __test__ = False  # not a pytest class, whatever its name


@dataclass(frozen=True)
class BenchSet:
    """One set of benchmark flights: trajectories x cells x seed indices on campaign seeds.

    ``campaign_seeds[0]`` is the one it is flown on; the development set lists every campaign seed it has been
    flown on. ``digest`` is the test-set file's (empty for the development set).
    """

    name: str  # DEV or TEST
    trajectories: tuple[BenchTrajectory, ...]
    cells: tuple[Cell, ...]
    campaign_seeds: tuple[int, ...]
    seeds: int  # seed indices per (controller, trajectory, cell)
    digest: str = ""
    path: Path | None = None  # the file it was read from

    def benchmark(self, controllers: Sequence[str] = DEFAULT_CONTROLLERS) -> Benchmark:
        """The benchmark that flies this set with ``controllers``."""
        return Benchmark(controllers=tuple(controllers), trajectories=self.trajectories, cells=self.cells,
                         seeds=self.seeds, seed=self.campaign_seeds[0])


def development_set() -> BenchSet:
    """The development set: every benchmark trajectory and cell, the seeds it has been flown on."""
    return BenchSet(DEV, tuple(BENCH_TRAJECTORIES.values()), tuple(CELLS.values()), DEV_CAMPAIGN_SEEDS,
                    Benchmark().seeds)


# ------------------------------------------------------------------------------------------ the file
def canonical_digest(definition: Mapping[str, Any]) -> str:
    """sha256 (hex) of ``definition``'s canonical JSON: keys sorted, no spaces, ASCII (TOML layout and comments
    do not count, every value does)."""
    text = json.dumps(definition, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def _load(path: Path) -> tuple[dict, str]:
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as error:
        raise TestSetError(f"cannot read the test-set file {path}: {error.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise TestSetError(f"test-set file {path} is not valid TOML: {error}") from None
    if set(data) != {"digest", "definition"} or not isinstance(data["definition"], dict):
        raise TestSetError(f"test-set file {path} must hold `digest` and a [definition] table, got "
                           f"{sorted(data)}")
    return data["definition"], str(data["digest"])


def read_test_set(path: Path | None = None) -> BenchSet:
    """The sealed test set of ``path`` (default ``TESTSET_PATH``), its digest checked first.

    Raises:
      TestSetError: one line naming the file: unreadable, a digest that does not match the definition (an
        edited test set), or a definition the benchmark cannot fly.
    """
    path = TESTSET_PATH if path is None else Path(path)
    definition, stored = _load(path)
    actual = canonical_digest(definition)
    if stored != actual:
        raise TestSetError(f"test-set file {path}: digest mismatch (the file says {stored[:12]}..., its definition "
                           f"hashes to {actual[:12]}...): the sealed test set was edited; restore it")
    expected = {"campaign_seed", "seeds", "trajectory", "cell"}
    if set(definition) != expected:
        raise TestSetError(f"test-set file {path}: [definition] must hold {sorted(expected)}, got "
                           f"{sorted(definition)}")
    try:
        trajectories = tuple(BenchTrajectory(t["name"], dict(t["settings"]), float(t["duration"]),
                                             t.get("description", "")) for t in definition["trajectory"])
        cells = tuple(Cell(c["name"], dict(c["settings"]), kind=c.get("kind", ""),
                           description=c.get("description", "")) for c in definition["cell"])
        bench = BenchSet(TEST, trajectories, cells, (int(definition["campaign_seed"]),), int(definition["seeds"]),
                         digest=actual, path=path)
        bench.benchmark()  # repeated names, bad seeds
    except (KeyError, TypeError, ValueError) as error:
        raise TestSetError(f"test-set file {path}: {error}") from None
    return bench


def seal(path: Path) -> str:
    """Writes the digest of ``path``'s definition into its ``digest`` line; returns it (before the first run only)."""
    definition, _ = _load(path)
    digest = canonical_digest(definition)
    text = path.read_text(encoding="utf-8")
    new, count = re.subn(r'(?m)^digest = "[0-9a-f]*"$', f'digest = "{digest}"', text)
    if count != 1:
        raise TestSetError(f"test-set file {path}: expected one `digest = \"...\"` line, found {count}")
    path.write_text(new, encoding="utf-8")
    return digest


# ---------------------------------------------------------------------------------------- the ledger
def read_ledger(path: Path | None = None) -> list[dict]:
    """Every recorded test-set run, oldest first (none when the ledger does not exist yet)."""
    path = LEDGER_PATH if path is None else Path(path)
    if not path.exists():
        return []
    return list(json.loads(path.read_text(encoding="utf-8"))["runs"])


def _write_ledger(runs: list[dict], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"what": "every run of the sealed test set (python -m sims.benchmark --set test), oldest first; "
                    "a resumed run continues the run before it and is not counted again", "runs": runs}
    path.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")


def test_runs(path: Path | None = None) -> int:
    """How many times the test set has been flown: the ledger's runs, a resume not counted again."""
    return sum(not run.get("resume", False) for run in read_ledger(path))


test_runs.__test__ = False  # type: ignore[attr-defined]  # not a pytest test, whatever its name


def record_test_run(test_set: BenchSet, *, out: Path | str, controllers: Sequence[str], flights: int,
                    resume: bool, path: Path | None = None) -> int:
    """Appends a test-set run to the ledger before any of its flights is flown; returns its index.

    Recorded first, so that an interrupted run, which has shown some test flights, counts as well.
    """
    path = LEDGER_PATH if path is None else Path(path)
    runs = read_ledger(path)
    runs.append({"date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                 "commit": code_version("+dirty"), "digest": test_set.digest, "out": str(out),
                 "controllers": list(controllers), "flights": flights, "resume": resume, "status": "started"})
    _write_ledger(runs, path)
    return len(runs) - 1


def finish_test_run(index: int, status: str, *, flown: int, path: Path | None = None) -> None:
    """Records how run ``index`` of the ledger ended (``completed``, ``errors``, ``interrupted``)."""
    path = LEDGER_PATH if path is None else Path(path)
    runs = read_ledger(path)
    runs[index] |= {"status": status, "flown": flown}
    _write_ledger(runs, path)


def ledger_line(path: Path | None = None) -> str:
    """The leaderboard's line on the test set's use: how many times it has been flown."""
    n = test_runs(path)
    return (f"Test set flown {n} time{'' if n == 1 else 's'} so far (docs/benchmark/test-runs.json; "
            f"docs/testset.md).")


def check_development(benchmark: Benchmark, test_set: BenchSet | None = None) -> None:
    """``ValueError`` if a development benchmark would fly part of the test set: its campaign seed, or a cell (a
    user's cell file) with a test cell's settings. The test set's trajectories are not benchmark trajectories.

    Without a readable test-set file there is nothing to keep apart from (``--set test`` reports the file).
    """
    if test_set is None:
        try:
            test_set = read_test_set()
        except TestSetError:
            return
    if benchmark.seed in test_set.campaign_seeds:
        raise ValueError(f"campaign seed {benchmark.seed} is the sealed test set's: choose another --campaign-seed")
    # the cell that adds nothing is every set's: it cannot be kept apart
    sealed = {json.dumps(dict(c.settings), sort_keys=True): c.name for c in test_set.cells
              if dict(c.settings) not in ({}, {"disturbance": "none"})}
    for c in benchmark.cells:
        name = sealed.get(json.dumps(dict(c.settings), sort_keys=True))
        if name is not None:
            raise ValueError(f"cell {c.name!r} has the settings of the sealed test set's cell {name!r}: a development "
                             f"run does not fly test cells")


# ---------------------------------------------------------------------------------------- the folder
def check_folder(folder: Path, set_name: str) -> None:
    """``ValueError`` if ``folder`` holds a benchmark of the other set: a test-set run never writes into a
    development folder, nor the reverse.

    A folder without a marker but with a benchmark's files predates the two sets: a development folder.
    """
    marker = folder / SET_MARKER
    if marker.exists():
        found = json.loads(marker.read_text(encoding="utf-8")).get("set")
    elif any((folder / name).exists() for name in (CampaignStore.JOURNAL, CampaignStore.TABLE, "benchmark.json")):
        found = DEV
    else:
        return
    if found != set_name:
        raise ValueError(f"--out {folder} holds a {found}-set benchmark: a {set_name}-set run writes into a folder "
                         f"of its own (choose another --out)")


def mark_folder(folder: Path, bench: BenchSet) -> Path:
    """Writes ``folder``'s set marker (``SET_MARKER``): the set's name and digest."""
    folder.mkdir(parents=True, exist_ok=True)
    marker = folder / SET_MARKER
    marker.write_text(json.dumps({"set": bench.name, "digest": bench.digest}, indent=2) + "\n", encoding="utf-8")
    return marker


# ----------------------------------------------------------------------------------------------- docs
#: Per controller, the flights its design saw, as its docs state them (docs/tuning.md, docs/robust.md,
#: docs/baselines.md, docs/rl.md): (flyers, what its design or training saw, where it is told).
DESIGN_FLIGHTS: tuple[tuple[str, str, str], ...] = (
    ("acnfc-fuzzy, acnfc-pd (reproduction)",
     "the paper's Tables 2-7; its open choices matched to Tables 8-10 on Eq. 20's 40 s spiral (R 10 m)",
     "docs/reproduction.md"),
    ("acnfc-fuzzy-flight, acnfc-pd-flight (flight preset)",
     "the development set: `thrust_tilt_floor` was added for one benchmark flight (spiral, lag-30ms, seed index 4, "
     "campaign seed 0) and the preset's fields were ablated on the development set's cells; its seed gains by the "
     "45 deg at 2 periods rule on the hover linearisation; **and the test set's 4th run**: its 4 flight-preset "
     "divergences (spiral-r6 with delay-3, one all-test pentagon flight) prompted the body feed-forward's change "
     "to reference-only inputs, chosen on development flights (dev trajectories with 45-60 ms rotor lags); the "
     "faster observers without delay (`undelayed_moment_observer`, `undelayed_acceleration_observer`) aim at the "
     "gaps every test run so far reported under mismatch, payload and rotor loss (the development set shows the "
     "same), and were designed and chosen on development flights only",
     "docs/robust.md"),
    ("acnfc-fuzzy-tuned, acnfc-pd-tuned (critics/fuzzy-tuned.toml, critics/pd-tuned.toml)",
     "the `equal-effort` split below: trained on its 27 training flights (the best trial on them is the file); its "
     "60 s validation flights measured them after the choice, chose nothing; they fly the flight preset, so the "
     "test set's 4th run touched them as it did the preset (above)", "docs/tuning-equal-effort.md"),
    ("pid-tuned, geometric-tuned, mpc-tuned, l1-tuned, indi-tuned (controllers/<law>-tuned.toml)",
     "the same `equal-effort` training flights, budget and sampler as the tuned critics, each started at the "
     "law's shipped design", "docs/tuning-equal-effort.md"),
    ("pid, geometric (delay designs)",
     "the hover linearisation (45 deg of phase margin at 2 periods of delay, the development set's delay-2 "
     "level); the PID's yaw pole halved after reports.robust's combined cell (`all-max`) diverged 3 of 8",
     "docs/robust.md"),
    ("mpc", "Bryson's rule weights and a DARE terminal cost; its model holds the 2 commands in transit and a "
            "30 ms rotor lag (the development set's delay-2 and lag-30ms levels)", "docs/robust.md"),
    ("l1, indi (delay designs)",
     "switched to the geometric delay-design gains after their instant-loop designs diverged on the development "
     "set's delay-2, lag-30ms and all cells", "docs/baselines.md"),
    ("rl", "trained on `TrainingTasks` (random hovers, circles and spirals up to 6 m/s and 10 m radius, "
           "figure-eights, minimum-jerk legs, catch-up spirals) under effects drawn within `benchmark_effects()`'s "
           "ranges, environment seeds from 0; checkpoint chosen on `EVALUATION_TASKS` and 16 validation spirals "
           "(seeds (20240901, i)), then checked on the development set at campaign seed 1; the recipe redesigned "
           "after the first policy's divergences on the development set at campaign seed 0", "docs/rl.md"),
)


def _settings(settings: Mapping[str, Any]) -> str:
    return "<br>".join(f"`{key} = {json.dumps(value)}`" for key, value in settings.items()) or "none"


def rl_range_note(cell: Cell) -> str:
    """Where ``cell``'s levels lie against the RL randomisation's ranges (``benchmark_effects``): inside,
    outside, or an effect the RL never trained with."""
    from sims.experiments.cells import cell as registry_cell
    from sims.experiments.train_rl import BENCHMARK_SPAN

    span = {key: abs(registry_cell(name).settings[key]) for name, key in BENCHMARK_SPAN.values()}
    inside, outside, unseen = [], [], []
    for key, value in cell.settings.items():
        if not isinstance(value, (int, float)) or isinstance(value, bool) or key == "disturbance":
            if key.startswith("faults."):
                unseen.append(key)
            continue
        if key in span:
            (inside if abs(value) <= span[key] else outside).append(key)
        elif key.endswith("_spread"):  # a spread draws errors within +-value: inside when the error range holds it
            error_key = key.replace("_spread", "_error")
            (inside if error_key in span and abs(value) <= span[error_key] else outside).append(key)
        else:
            unseen.append(key)
    words = []
    if inside:
        words.append("inside")
    if outside:
        words.append("beyond (" + ", ".join(f"`{k.split('.')[-1]}`" for k in outside) + ")")
    if unseen:
        words.append("not an RL training effect (" + ", ".join(f"`{k.split('.')[-1]}`" for k in unseen) + ")")
    return "; ".join(words) or "no effect (nominal episodes)"


def markdown(test_set: BenchSet | None = None) -> str:
    """docs/testset.md: both sets, the test set's use so far, and per controller which flights its design saw."""
    from sims.experiments.tuning.flights import SPLITS

    dev = development_set()
    test = read_test_set() if test_set is None else test_set
    lines = ["# The development set and the sealed test set", "",
             "<!-- Generated by `python -m sims.experiments.benchsets --write` from sims/experiments/benchsets.py "
             "and sims/experiments/testset.toml; do not edit by hand (tests/test_testset.py checks that this page "
             "is current). -->", "",
             "The benchmark (docs/benchmark.md) has two sets. The **development set** is free for design, tuning and "
             "checkpoint choice: `python -m sims.benchmark` (`--set dev`, the default) flies it, and every design "
             "decision so far was made on it or on flights like it. The **test set** is flown for the headline "
             "leaderboard only (`python -m sims.benchmark --set test --out docs/benchmark-test`): trajectories, "
             "effect levels and seeds that no tuning split, RL training or checkpoint choice, design decision or "
             "development flight has used. Once its headline run is committed, later changes are judged on the "
             "development set, and the test set is flown again only for a release.", "",
             "## Development set", "",
             f"Every trajectory of `BENCH_TRAJECTORIES` and every cell of the benchmark's `CELLS`, on campaign "
             f"seeds {', '.join(map(str, dev.campaign_seeds))} (0: the committed docs/benchmark; 1: the RL policy's "
             f"validation benchmark), {dev.seeds} seeds per cell by default (seed indices below "
             f"{DEV_SEED_INDICES} are counted as seen). A flight's seed derives from the campaign seed, the seed "
             f"index and the scenario name (`sims.experiments.runs.run_seed`).", "",
             "| trajectory | flight (s) | what |", "|---|---|---|",
             *(f"| `{t.name}` | {t.duration:g} | {t.description} |" for t in dev.trajectories), "",
             "Cells (settings in [cells.md](cells.md)): " + ", ".join(f"`{c.name}`" for c in dev.cells) + ".", "",
             "## Test set", "",
             f"Defined in one file, `sims/experiments/testset.toml`, with its digest `{test.digest}` (sha256 of the "
             f"canonical JSON of its `[definition]`): `--set test` refuses the file, exit status 2 before anything "
             f"is written, when the two disagree. Campaign seed {test.campaign_seeds[0]}, {test.seeds} seeds per "
             f"(controller, trajectory, cell). {ledger_line()}", "",
             "| trajectory | flight (s) | settings | what |", "|---|---|---|---|",
             *(f"| `{t.name}` | {t.duration:g} | {_settings(t.settings)} | {t.description} |"
               for t in test.trajectories), "",
             "The cells are literal settings in the file, not registry names, so that a later change to a registry "
             "cell cannot change a sealed flight; each sets the roll-moment `disturbance` itself. The last column "
             "says where each level lies against the ranges the RL policy was trained under (`benchmark_effects()`: "
             "a continuous draw, so \"inside\" means interpolated, never flown at that value by design).", "",
             "| cell | kind | settings | what | RL training ranges |", "|---|---|---|---|---|",
             *(f"| `{c.name}` | {c.kind} | {_settings(c.settings)} | {c.description} | {rl_range_note(c)} |"
               for c in test.cells), "",
             "`nominal` is the one cell whose effects (none) other sets share: there is a single way to add "
             "nothing. Its flights are still new: new trajectories, new seeds.", "",
             "## What each controller's design saw", "",
             "| controller | flights its design, tuning or training saw | told in |", "|---|---|---|",
             *(f"| {who} | {what} | {where} |" for who, what, where in DESIGN_FLIGHTS), "",
             "The tuning splits (`sims.experiments.tuning.flights.SPLITS`, every one a study has been defined "
             "with):", "",
             "| split | part | trajectories | cells | seeds | flight (s) |", "|---|---|---|---|---|---|"]
    for name, split in SPLITS.items():
        for part in ("training", "validation"):
            s = getattr(split, part).summary()
            seeds = s["seeds"]
            seed_text = (f"{seeds[0]}-{seeds[-1]}" if len(seeds) > 2 and seeds == list(range(seeds[0], seeds[-1] + 1))
                         else ", ".join(map(str, seeds)))
            lines.append(f"| `{name}` | {part} | {', '.join(s['trajectories'])} | {', '.join(s['cells'])} | "
                         f"{seed_text} | {s['duration_s']:g} |")
    lines += ["", "## How the separation is checked", "",
              "`tests/test_testset.py` reads every set from the code and the test-set file, and checks that the test "
              "set shares with none of the tuning splits, the RL training and checkpoint tasks, the registry's cells "
              "and the development set:", "",
              "* a trajectory: no test trajectory has the parameters of any other set's, nor (moved to start at the "
              "same point) its path over the test flight; one test flight lasts at least 2 x the longest tuning "
              "flight;",
              "* a cell: no test cell has the effects of another set's flight (the empty `nominal` aside), and no "
              "level of a test cell (a numeric setting) is one that another set's cell uses;",
              "* a seed: no run seed of the test set equals a tuning split's seed, the RL training's environment "
              "seeds or its validation seed, or a run seed of the development set (its campaign seeds, seed indices "
              f"below {DEV_SEED_INDICES}, every development scenario);",
              "* the digest: an edited file is refused, and `--set test` exits with status 2 before writing.", "",
              "Not covered: the RL policy's training draws (continuous ranges, see the cells' last column) and the "
              "stress test (docs/stress.md), which bisects continuous ranges of delay, payload, rotor fault, noise "
              "and mass error on its own flights and so may have flown a test level; it measures breaking points "
              "and no design above was chosen on it.", "",
              "Each `--set test` run is recorded, before its first flight, in `docs/benchmark/test-runs.json` (date, "
              "code commit, digest, folder, controllers); every leaderboard prints the count. A benchmark folder "
              f"names its set in `{SET_MARKER}`, and a folder of one set is refused to the other. A development "
              "run refuses the test set's campaign seed and a cell with a test cell's settings (a user's cell "
              "file), and the test set's trajectories are not benchmark trajectories: the development set cannot "
              "fly a test flight."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Prints docs/testset.md (``--write`` writes it), the test-set file's digest (``--digest``), or seals the
    file (``--seal``: writes its definition's digest into it; refused once the test set has been flown)."""
    argv = sys.argv[1:] if argv is None else argv
    usage = "usage: python -m sims.experiments.benchsets [--write | --digest | --seal]"
    if argv in (["--help"], ["-h"]):
        print(f"{usage}\n\n{main.__doc__}")
        return 0
    try:
        if argv == ["--digest"]:
            print(canonical_digest(_load(TESTSET_PATH)[0]))
            return 0
        if argv == ["--seal"]:
            if test_runs():
                print(f"the test set has been flown {test_runs()} times: it cannot be re-sealed", file=sys.stderr)
                return 2
            print(seal(TESTSET_PATH))
            return 0
        if argv == ["--write"]:
            DOC_PATH.write_text(markdown())
            print(f"wrote {DOC_PATH}")
            return 0
        if argv:
            print(usage, file=sys.stderr)
            return 2
        sys.stdout.write(markdown())
    except TestSetError as error:
        print(error, file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
