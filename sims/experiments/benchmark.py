"""The benchmark that ranks controllers: controllers x trajectories x effect cells x seeds on the campaign engine.

A benchmark cell is data: a name and a set of flat configuration settings (``sims.config.options`` keys such as
``"realism.control_delay"``), read by name from the cell registry (``sims.experiments.cells``, docs/cells.md)
or from a user's file; a benchmark trajectory is a name, the flat settings of its reference and a
flight duration. Scenario ``"<trajectory>/<cell>"`` is the plain flight (``BASE``: no disturbance) with the
trajectory's and then the cell's settings applied, so that ``nominal`` is undisturbed and the paper's roll
moment is a cell of its own (``roll-moment``); every controller flies every scenario on the same seeds
(``sims.experiments.runs.run_seed``).

The leaderboard (``sims.experiments.leaderboard``: each controller against the best one of each (trajectory,
cell)), its statistics and the heat map are computed from the stored rows alone (``runs.parquet``, rebuilt from
the journal), never from what the run held in memory, so a resumed benchmark prints the same leaderboard as an
uninterrupted one (STYLE.md 27). docs/benchmark.md describes what is flown and why.
"""

from __future__ import annotations

import json
import math
import shlex
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from acnfc.baselines import DESIGNS, TUNED
from models.vehicle import DEFAULT_VEHICLE, load_vehicle
from sims.config.tree import FlightConfig
from sims.experiments.cells import Cell, Selection, check_name
from sims.experiments.driver import run_campaign
from sims.experiments.leaderboard import (CONTROLLER_NOTES, ControllerStats, CriticComparison, GroupStats,
                                          Leaderboard, best_of, controller_notes, critic_pairs, leaderboard,
                                          leaderboard_markdown, percentile, write_heatmap)
from sims.experiments.runs import Campaign, RunSpec, fly_run
from sims.experiments.store import CAMPAIGN_FILES, CAMPAIGN_OUTPUTS
from sims.flight.run import draws_from_seed
from sims.output.policy import CommandOutputs, record
from sims.experiments.scenarios import FLYERS, ScenarioSpec, parse_flyer_variant
from sims.config.options import ConfigError, unflatten

__all__ = [
    "BASE", "BENCHMARK_CELLS", "BENCH_TRAJECTORIES", "BenchTrajectory", "Benchmark", "BenchmarkResult", "CELLS",
    "CONTROLLER_NOTES", "Cell", "ControllerStats", "CriticComparison", "DEFAULT_CELLS", "DEFAULT_CONTROLLERS",
    "DEFAULT_TRAJECTORIES", "GroupStats", "Leaderboard", "QUICK_CELLS", "QUICK_TRAJECTORIES", "best_of",
    "controller_notes", "critic_pairs", "first_of_each_kind", "leaderboard", "leaderboard_markdown", "load_cells",
    "percentile", "read_rows", "run_benchmark", "write_heatmap", "write_outputs",
]

#: The flight every benchmark scenario starts from: ``FlightConfig()``'s defaults, no disturbance.
BASE = FlightConfig()

def _with_designs(flyer: str) -> tuple[str, ...]:
    if flyer == "geometric":  # its two textbook designs rather than its short name (an alias of the second)
        return (*DESIGNS, "geometric-tuned")
    if f"{flyer}-tuned" in TUNED:
        return (flyer, f"{flyer}-tuned")
    if flyer == "acnfc-pd-flight":  # the tuned critics after the hand-designed preset they were tuned in
        return (flyer, "acnfc-fuzzy-tuned", "acnfc-pd-tuned")
    return (flyer,)


#: The default controllers: every flyer, each designed law at its textbook design(s) and at its tuned design
#: (``<law>-tuned``: the same budget, sampler and training flights as the ACNFC's tuned critics,
#: ``acnfc-<critic>-tuned``), the geometric law as its two named designs (the instant-loop pole placement and
#: the shipped delay-margin design) rather than under its short name, an alias of the latter.
DEFAULT_CONTROLLERS: tuple[str, ...] = tuple(name for flyer in FLYERS for name in _with_designs(flyer))


def _check_settings(settings: Mapping[str, Any], what: str) -> FlightConfig:
    try:
        return unflatten(dict(settings), FlightConfig, base=BASE)
    except (ConfigError, ValueError) as error:
        raise ValueError(f"{what}: {error}") from None


# ---------------------------------------------------------------------------------------------- cells
#: The benchmark's cells (registry names; ``CELLS`` looks them up when read), in leaderboard order; the first of
#: each kind is the headline level (``--quick``). ``nominal`` adds nothing to the undisturbed base; ``roll-moment``
#: is the paper's Table 9 white-noise roll moment, the only cell that carries it. Mismatch: the single-effect cells fly the two corners (+30 % and
#: -30 % on mass and inertia together, the same on every seed); the combined cell draws mass and inertia errors
#: independently and uniformly within +-30 % per run, so that it samples the whole box, mixed corners included.
#: The last three are the faults of docs/stress.md (the plant knows, the controllers are not told); not in the
#: default matrix, which was sized to its 15-minute budget before they existed: --cells payload-20g,...
BENCHMARK_CELLS: tuple[str, ...] = ("nominal", "roll-moment", "delay-1", "delay-2", "noise", "noise-half", "lag-15ms", "lag-30ms",
                                    "gust-7.7", "gust-15", "mismatch+30", "mismatch-30", "all", "payload-20g",
                                    "payload-10g-off-centre", "rotor-loss-30")
CELLS: Selection = Selection(BENCHMARK_CELLS)
#: The default matrix's cells: every realism effect, one at a time and combined (the fault cells on request).
DEFAULT_CELLS: tuple[str, ...] = ("nominal", "roll-moment", "delay-1", "delay-2", "noise", "noise-half", "lag-15ms", "lag-30ms",
                                  "gust-7.7", "gust-15", "mismatch+30", "mismatch-30", "all")


def first_of_each_kind(cells: Sequence[Cell]) -> tuple[Cell, ...]:
    """The first cell of each kind, in order (``--quick``'s cells)."""
    first: dict[str, Cell] = {}
    for cell in cells:
        first.setdefault(cell.kind, cell)
    return tuple(first.values())


QUICK_CELLS: tuple[str, ...] = tuple(c.name for c in first_of_each_kind(tuple(CELLS.values())))


def load_cells(path: Path) -> tuple[Cell, ...]:
    """Cells from a TOML file of ``[[cell]]`` tables: ``name``, optional ``kind`` and ``description``, and
    configuration keys, dotted in quotes (``"realism.control_delay" = 1``) or nested (``[cell.realism]``).

    Raises:
      ValueError: naming the file, the cell and what is wrong.
    """
    from sims.config.files import flatten_table, read_toml

    data = read_toml(path, "cell")
    if set(data) != {"cell"} or not isinstance(data["cell"], list) or not data["cell"]:
        raise ValueError(f"cell file {path} must hold [[cell]] tables and nothing else")
    cells = []
    for i, entry in enumerate(data["cell"]):
        entry = dict(entry)
        if "name" not in entry:
            raise ValueError(f"cell file {path}: [[cell]] number {i + 1} has no name")
        name, kind, description = entry.pop("name"), entry.pop("kind", ""), entry.pop("description", "")
        try:
            cells.append(Cell(name, flatten_table(entry), kind=kind, description=description))
        except ValueError as error:
            raise ValueError(f"cell file {path}: {error}") from None
    names = [c.name for c in cells]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ValueError(f"cell file {path}: cell listed twice: {', '.join(repeated)}")
    return tuple(cells)


# --------------------------------------------------------------------------------------- trajectories
@dataclass(frozen=True)
class BenchTrajectory:
    """One trajectory of the benchmark: a name, the flat settings of its reference and the flight time."""

    name: str
    settings: Mapping[str, Any]  # flat keys: {"trajectory": "circle"}, {"trajectory.radius": 2.0}, limits.*, ...
    duration: float  # s
    description: str = ""

    def __post_init__(self) -> None:
        check_name(self.name, "trajectory")
        if not (isinstance(self.duration, (int, float)) and math.isfinite(self.duration) and self.duration > 0):
            raise ValueError(f"trajectory {self.name!r}: duration must be a positive number of seconds, got "
                             f"{self.duration!r}")
        if any(key.split(".")[0] not in ("trajectory", "smooth_start", "limits") for key in self.settings):
            raise ValueError(f"trajectory {self.name!r}: only trajectory.*, smooth_start and limits.* keys, got "
                             f"{sorted(self.settings)}")
        _check_settings({**self.settings, "duration": self.duration}, f"trajectory {self.name!r}")


#: A minimum-snap path through five points, climbing and descending 0.5 m between corners of a 2 m square
#: at an average 1 m/s (8.2 s of motion, rest to rest).
MIN_SNAP_POINTS = ((0.0, 0.0, 1.0), (2.0, 0.0, 1.5), (2.0, 2.0, 1.0), (0.0, 2.0, 1.5), (0.0, 0.0, 1.0))

#: The trajectories ``--trajectories`` accepts. All start at rest (FlightConfig's default start) with
#: FlightConfig's default smooth start (none for the spiral, whose 5.1 m/s catch-up is the paper's case,
#: and for waypoints, rest to rest already; 2 s for the others). Durations are sized so that the full
#: default benchmark fits in 15 minutes on 2 free cores (docs/benchmark.md): the spiral flies 15 s of the
#: paper's 40 s (the catch-up and 1.2 turns), the circle 2 turns after its smooth start.
BENCH_TRAJECTORIES: dict[str, BenchTrajectory] = {t.name: t for t in (
    BenchTrajectory("spiral", {"trajectory": "spiral"}, 15.0, "the paper's Eq. 20 spiral (R 10 m, 0.5 rad/s, "
                                                             "1 m/s climb), vehicle at rest 5.1 m/s behind"),
    BenchTrajectory("circle", {"trajectory": "circle"}, 12.0, "horizontal circle r 2 m, 0.2 Hz, at 1 m"),
    BenchTrajectory("figure-eight", {"trajectory": "figure-eight"}, 12.0,
                    "1:2 Lissajous figure-eight 4 m x 2 m, 8 s period, at 1 m"),
    BenchTrajectory("min-snap", {"trajectory": "waypoints", "trajectory.points": [list(p) for p in MIN_SNAP_POINTS],
                                 "trajectory.speed": 1.0}, 10.0,
                    "minimum-snap path through 5 points, 2 m square, 1 to 1.5 m high, 1 m/s average"),
    BenchTrajectory("helix", {"trajectory": "helix"}, 12.0, "helix r 2 m, 0.2 Hz, climbing 0.2 m/s"),
    BenchTrajectory("hover", {"trajectory": "hover"}, 10.0, "hover at (0, 0, 1) m"),
)}
DEFAULT_TRAJECTORIES: tuple[str, ...] = ("spiral", "circle", "figure-eight", "min-snap")
QUICK_TRAJECTORIES: tuple[str, ...] = ("circle", "min-snap")
QUICK_SEEDS, QUICK_DURATION_S = 3, 5.0


# ------------------------------------------------------------------------------------------ benchmark
@dataclass(frozen=True)
class Benchmark:
    """Which flights make a benchmark: controllers x trajectories x cells x seeds.

    ``Benchmark()`` is the full default; ``Benchmark.quick()`` the first look (3 seeds, 5 s flights, two
    trajectories, one cell of each kind, every controller).
    """

    controllers: tuple[str, ...] = DEFAULT_CONTROLLERS
    trajectories: tuple[BenchTrajectory, ...] = tuple(BENCH_TRAJECTORIES[n] for n in DEFAULT_TRAJECTORIES)
    # read from the registry when a Benchmark is made, so that a changed registry cell shows in the next one
    cells: tuple[Cell, ...] = field(default_factory=lambda: tuple(CELLS[n] for n in DEFAULT_CELLS))
    seeds: int = 30  # per (controller, trajectory, cell)
    seed: int = 0  # the campaign seed every run's seed derives from
    duration: float | None = None  # s; None: each trajectory's own
    cells_file: str | None = None  # where the cells came from, for the regeneration command
    vehicle: str = DEFAULT_VEHICLE  # FlightConfig.vehicle of every flight (a built-in's name or a vehicle file)

    def __post_init__(self) -> None:
        load_vehicle(self.vehicle)  # a bad name or file: one line (models.vehicle.VehicleError, a ValueError)
        for what, items in (("controller", self.controllers), ("trajectory", [t.name for t in self.trajectories]),
                            ("cell", [c.name for c in self.cells])):
            if not items:
                raise ValueError(f"a benchmark needs at least one {what}")
            repeated = sorted({item for item in items if list(items).count(item) > 1})
            if repeated:
                raise ValueError(f"{what} listed twice: {', '.join(repeated)}")
        for flyer in self.controllers:
            parse_flyer_variant(flyer)
        if isinstance(self.seeds, bool) or not isinstance(self.seeds, int) or self.seeds < 1:
            raise ValueError(f"seeds must be a whole number >= 1, got {self.seeds!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"the campaign seed must be a whole number >= 0, got {self.seed!r}")
        if self.duration is not None and not (math.isfinite(self.duration) and self.duration > 0.0):
            raise ValueError(f"duration must be a positive number of seconds, got {self.duration!r}")

    @classmethod
    def quick(cls, **changes: Any) -> Benchmark:
        """The first look: every controller, two trajectories, one cell of each kind, 3 seeds of 5 s."""
        values: dict[str, Any] = dict(trajectories=tuple(BENCH_TRAJECTORIES[n] for n in QUICK_TRAJECTORIES),
                                      cells=tuple(CELLS[n] for n in QUICK_CELLS), seeds=QUICK_SEEDS,
                                      duration=QUICK_DURATION_S)
        return cls(**(values | changes))

    def duration_of(self, trajectory: BenchTrajectory) -> float:
        """The flight time of ``trajectory``'s scenarios, s."""
        return self.duration if self.duration is not None else trajectory.duration

    def scenario(self, trajectory: BenchTrajectory, cell: Cell) -> ScenarioSpec:
        """Scenario ``"<trajectory>/<cell>"``: the plain flight (``BASE``) with the trajectory's, then the cell's
        settings."""
        settings = {**trajectory.settings, "duration": self.duration_of(trajectory), **cell.settings}
        if self.vehicle != DEFAULT_VEHICLE:  # the paper's: the scenarios as they were before vehicles existed
            settings["vehicle"] = self.vehicle
        return ScenarioSpec(f"{trajectory.name}/{cell.name}", BASE).changed(settings)

    def scenarios(self) -> tuple[ScenarioSpec, ...]:
        """Every scenario, trajectory-major."""
        return tuple(self.scenario(t, c) for t in self.trajectories for c in self.cells)

    def campaign(self) -> Campaign:
        """The campaign the benchmark flies (its definition guards ``--resume``)."""
        scenarios = self.scenarios()
        # A scenario that draws nothing from its seed flies the same flight under every seed: flown once.
        single = tuple(s.name for s in scenarios if not draws_from_seed(s.flight)) if self.seeds > 1 else ()
        return Campaign(scenarios, self.controllers, runs=self.seeds, seed=self.seed, single=single)

    def definition(self) -> dict:
        """The benchmark as data (``benchmark.json``): axes, cells' settings, durations, seeds."""
        return {
            "controllers": list(self.controllers),
            "trajectories": [{"name": t.name, "settings": dict(t.settings), "duration_s": self.duration_of(t),
                              "description": t.description} for t in self.trajectories],
            "cells": [{"name": c.name, "kind": c.kind, "settings": dict(c.settings), "description": c.description}
                      for c in self.cells],
            "seeds": self.seeds, "campaign_seed": self.seed,
            **({"vehicle": self.vehicle} if self.vehicle != DEFAULT_VEHICLE else {}),
        }

    def command(self, out: Path | str) -> str:
        """The shortest ``python -m sims.benchmark`` command that flies exactly this benchmark into ``out``."""
        quick = Benchmark.quick(controllers=self.controllers, seed=self.seed, vehicle=self.vehicle)
        same_axes = (self.trajectories, self.cells, self.seeds, self.duration) == (
            quick.trajectories, quick.cells, quick.seeds, quick.duration)
        reference = quick if same_axes else Benchmark(controllers=self.controllers, seed=self.seed, vehicle=self.vehicle)
        words = ["python", "-m", "sims.benchmark"] + (["--quick"] if same_axes else [])
        if self.controllers != DEFAULT_CONTROLLERS:
            words += ["--controllers", ",".join(self.controllers)]
        if self.trajectories != reference.trajectories:
            words += ["--trajectories", ",".join(t.name for t in self.trajectories)]
        if self.cells_file is not None:
            words += ["--cells", self.cells_file]
        elif self.cells != reference.cells:
            words += ["--cells", ",".join(c.name for c in self.cells)]
        if self.seeds != reference.seeds:
            words += ["--seeds", str(self.seeds)]
        if self.seed != 0:
            words += ["--campaign-seed", str(self.seed)]
        if self.duration != reference.duration:
            words += ["--duration", repr(float(self.duration))]  # repr: parses back to the same float
        if self.vehicle != DEFAULT_VEHICLE:
            words += ["--vehicle", self.vehicle]
        words += ["--out", str(out)]
        return shlex.join(words)


# ---------------------------------------------------------------------------------------------- files
LEADERBOARD, HEATMAP, DEFINITION = "leaderboard.md", "heatmap.png", "benchmark.json"
#: The file naming the set (development or test) a benchmark folder holds (``sims.experiments.benchsets``).
SET_MARKER = "benchmark-set.json"
#: What a benchmark writes into its folder (``sims.output.policy``): a campaign folder's files (a benchmark's
#: budget is its seeds, the campaign's runs), the leaderboard, heat map, definition and set marker.
BENCHMARK_OUTPUTS = CommandOutputs("sims.benchmark", "benchmark",
                                   fixed=(*CAMPAIGN_FILES, LEADERBOARD, HEATMAP, DEFINITION, SET_MARKER),
                                   resumable=CAMPAIGN_OUTPUTS.resumable, budgets=(("runs", "--seeds"),))


def read_rows(folder: Path) -> list[dict]:
    """The stored rows of a benchmark folder (``runs.parquet``), in table order."""
    import pyarrow.parquet as pq

    return pq.read_table(folder / "runs.parquet").to_pylist()


@dataclass
class BenchmarkResult:
    """What ``run_benchmark`` did: the leaderboard of the stored rows, the flights flown now, the files."""

    board: Leaderboard
    flown: int
    wall_s: float
    files: list[Path]
    errors: int


def write_outputs(folder: Path, benchmark: Benchmark, *, out_name: Path | str | None = None,
                  figure: bool = True, command: str | None = None,
                  preamble: Sequence[str] = (), held_out: bool = False) -> tuple[Leaderboard, list[Path]]:
    """Reads the stored rows of ``folder`` and writes ``leaderboard.md``, ``heatmap.png`` and ``benchmark.json``
    (``command``: the regeneration command, default ``benchmark.command``; ``preamble``: lines under the title)."""
    rows = read_rows(folder)
    board = leaderboard(rows, benchmark)
    files = []
    definition = folder / DEFINITION
    definition.write_text(json.dumps(benchmark.definition(), indent=2) + "\n")
    files.append(definition)
    heatmap = None
    if figure and rows:
        files.append(write_heatmap(board, benchmark, folder / HEATMAP))
        heatmap = HEATMAP
    if command is None:
        command = benchmark.command(out_name if out_name is not None else folder)
    text = leaderboard_markdown(board, benchmark, command=command, heatmap=heatmap, preamble=preamble,
                                held_out=held_out)
    (folder / LEADERBOARD).write_text(text)
    files.append(folder / LEADERBOARD)
    return board, files


def run_benchmark(
    benchmark: Benchmark,
    folder: Path,
    *,
    backend: str = "local",
    jobs: int | None = None,
    ray_address: str | None = None,
    resume: bool = False,
    overwrite: bool = False,
    retry_errors: bool = False,
    figure: bool = True,
    progress: Callable[[dict, int, int], None] | None = None,
    fly: Callable[[RunSpec], dict] = fly_run,
    command: str | None = None,
    preamble: Sequence[str] = (),
    held_out: bool = False,
) -> BenchmarkResult:
    """Flies the benchmark's missing flights into ``folder`` (journal, Parquet, the campaign's summary.md),
    then writes the leaderboard, heat map and definition from the stored rows (``command`` and ``preamble`` as
    ``write_outputs``'s).

    Raises ``KeyboardInterrupt`` when interrupted (finished flights are kept in the journal).
    """
    import time

    began = time.perf_counter()
    result = run_campaign(benchmark.campaign(), folder, backend=backend, jobs=jobs, ray_address=ray_address,
                          resume=resume, overwrite=overwrite, retry_errors=retry_errors, figures=False,
                          progress=progress, fly=fly, outputs=BENCHMARK_OUTPUTS)
    board, files = write_outputs(folder, benchmark, figure=figure, command=command, preamble=preamble,
                                 held_out=held_out)
    record(BENCHMARK_OUTPUTS, folder)
    errors = sum(row["status"] == "error" for row in result.rows)
    return BenchmarkResult(board, result.flown, time.perf_counter() - began, result.files + files, errors)
