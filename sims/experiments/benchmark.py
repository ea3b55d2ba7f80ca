"""The benchmark that ranks controllers: controllers x trajectories x effect cells x seeds on the campaign engine.

A benchmark cell is data: a name and a set of flat configuration settings (``sims.config.options`` keys such as
``"realism.control_delay"``), read by name from the cell registry (``sims.experiments.cells``, docs/cells.md)
or from a user's file; a benchmark trajectory is a name, the flat settings of its reference and a
flight duration. Scenario ``"<trajectory>/<cell>"`` is the paper's disturbed case (Table 9's white-noise
roll moment, so that seeds differ in every cell) with the trajectory's and then the cell's settings applied;
every controller flies every scenario on the same seeds (``sims.experiments.runs.run_seed``).

The leaderboard, its statistics and the heat map are computed from the stored rows alone (``runs.parquet``,
rebuilt from the journal), never from what the run held in memory, so a resumed benchmark prints the same
leaderboard as an uninterrupted one (STYLE.md 27). docs/benchmark.md describes what is flown and why.
"""

from __future__ import annotations

import json
import math
import shlex
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from sims.config.markdown import table
from sims.config.tree import FlightConfig
from sims.experiments.cells import Cell, Selection, check_name
from sims.experiments.driver import run_campaign
from sims.experiments.runs import Campaign, RunSpec, fly_run
from sims.experiments.scenarios import ABLATION, FLYERS, ScenarioSpec, parse_flyer_variant, variant_options
from sims.experiments.statistics import mean_interval, wilson
from sims.config.options import ConfigError, unflatten
from sims.flight.result import Outcome

__all__ = [
    "BENCHMARK_CELLS", "BENCH_TRAJECTORIES", "BenchTrajectory", "Benchmark", "BenchmarkResult", "CELLS",
    "CONTROLLER_NOTES", "Cell", "ControllerStats", "CriticComparison", "DEFAULT_CELLS", "DEFAULT_TRAJECTORIES",
    "GroupStats", "Leaderboard", "QUICK_CELLS", "QUICK_TRAJECTORIES", "controller_notes", "critic_pairs",
    "first_of_each_kind", "leaderboard", "leaderboard_markdown", "load_cells", "percentile", "read_rows",
    "run_benchmark", "write_heatmap", "write_outputs",
]

#: The reference controller of the RMSE ratios (Lee et al.'s geometric controller).
REFERENCE_CONTROLLER = "geometric"
#: The cell whose RMSE ratios to the reference the leaderboard reports per trajectory.
NOMINAL = "nominal"


def _check_settings(settings: Mapping[str, Any], what: str) -> FlightConfig:
    try:
        return unflatten(dict(settings), FlightConfig, base=ScenarioSpec().flight)
    except (ConfigError, ValueError) as error:
        raise ValueError(f"{what}: {error}") from None


# ---------------------------------------------------------------------------------------------- cells
#: The benchmark's cells (registry names; ``CELLS`` looks them up when read), in leaderboard order; the first of
#: each kind is the headline level (``--quick``). Mismatch: the single-effect cells fly the two corners (+30 % and
#: -30 % on mass and inertia together, the same on every seed); the combined cell draws mass and inertia errors
#: independently and uniformly within +-30 % per run, so that it samples the whole box, mixed corners included.
#: The last three are the faults of docs/stress.md (the plant knows, the controllers are not told); not in the
#: default matrix, which was sized to its 15-minute budget before they existed: --cells payload-20g,...
BENCHMARK_CELLS: tuple[str, ...] = ("nominal", "delay-1", "delay-2", "noise", "noise-half", "lag-15ms", "lag-30ms",
                                    "gust-7.7", "gust-15", "mismatch+30", "mismatch-30", "all", "payload-20g",
                                    "payload-10g-off-centre", "rotor-loss-30")
CELLS: Selection = Selection(BENCHMARK_CELLS)
#: The default matrix's cells: every realism effect, one at a time and combined (the fault cells on request).
DEFAULT_CELLS: tuple[str, ...] = ("nominal", "delay-1", "delay-2", "noise", "noise-half", "lag-15ms", "lag-30ms",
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
#: default benchmark fits in 15 minutes on 2 cores (docs/benchmark.md): the spiral flies 15 s of the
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

    controllers: tuple[str, ...] = FLYERS
    trajectories: tuple[BenchTrajectory, ...] = tuple(BENCH_TRAJECTORIES[n] for n in DEFAULT_TRAJECTORIES)
    # read from the registry when a Benchmark is made, so that a changed registry cell shows in the next one
    cells: tuple[Cell, ...] = field(default_factory=lambda: tuple(CELLS[n] for n in DEFAULT_CELLS))
    seeds: int = 30  # per (controller, trajectory, cell)
    seed: int = 0  # the campaign seed every run's seed derives from
    duration: float | None = None  # s; None: each trajectory's own
    cells_file: str | None = None  # where the cells came from, for the regeneration command

    def __post_init__(self) -> None:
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
        """Scenario ``"<trajectory>/<cell>"``: the paper's disturbed case with the trajectory's, then the cell's
        settings."""
        settings = {**trajectory.settings, "duration": self.duration_of(trajectory), **cell.settings}
        return ScenarioSpec().changed(settings, name=f"{trajectory.name}/{cell.name}")

    def scenarios(self) -> tuple[ScenarioSpec, ...]:
        """Every scenario, trajectory-major."""
        return tuple(self.scenario(t, c) for t in self.trajectories for c in self.cells)

    def campaign(self) -> Campaign:
        """The campaign the benchmark flies (its definition guards ``--resume``)."""
        return Campaign(self.scenarios(), self.controllers, runs=self.seeds, seed=self.seed)

    def definition(self) -> dict:
        """The benchmark as data (``benchmark.json``): axes, cells' settings, durations, seeds."""
        return {
            "controllers": list(self.controllers),
            "trajectories": [{"name": t.name, "settings": dict(t.settings), "duration_s": self.duration_of(t),
                              "description": t.description} for t in self.trajectories],
            "cells": [{"name": c.name, "kind": c.kind, "settings": dict(c.settings), "description": c.description}
                      for c in self.cells],
            "seeds": self.seeds, "campaign_seed": self.seed,
        }

    def command(self, out: Path | str) -> str:
        """The shortest ``python -m sims.benchmark`` command that flies exactly this benchmark into ``out``."""
        quick = Benchmark.quick(controllers=self.controllers, seed=self.seed)
        same_axes = (self.trajectories, self.cells, self.seeds, self.duration) == (
            quick.trajectories, quick.cells, quick.seeds, quick.duration)
        reference = quick if same_axes else Benchmark(controllers=self.controllers, seed=self.seed)
        words = ["python", "-m", "sims.benchmark"] + (["--quick"] if same_axes else [])
        if self.controllers != FLYERS:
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
        words += ["--out", str(out)]
        return shlex.join(words)


# ---------------------------------------------------------------------------------------- statistics
def percentile(values: Sequence[float], q: float) -> float:
    """The q-th percentile (numpy's default linear interpolation); nan for no values."""
    return float(np.percentile(np.asarray(values, dtype=float), q)) if len(values) else math.nan


@dataclass(frozen=True)
class GroupStats:
    """One (controller, trajectory, cell): its runs and the 3-D RMSE of the completed ones (m)."""

    controller: str
    trajectory: str
    cell: str
    runs: int
    completed: int
    diverged: int
    errors: int
    median_m: float  # median 3-D RMSE over completed runs
    p90_m: float  # 90th percentile

    @property
    def divergence_rate(self) -> float:
        flown = self.runs - self.errors
        return self.diverged / flown if flown else math.nan


@dataclass(frozen=True)
class ControllerStats:
    """One controller over the whole benchmark: divergences with the Wilson 95 % upper bound, score, rank."""

    controller: str
    runs: int
    diverged: int
    errors: int
    divergence_rate: float  # diverged / runs flown (errors excluded)
    wilson_upper: float  # the Wilson 95 % interval's upper bound of the divergence rate
    score: float  # median over (trajectory, cell) of its median RMSE / the best controller's (inf: none completed)
    rank: int  # 1 = best


@dataclass(frozen=True)
class CriticComparison:
    """Fuzzy against PD critics of one ACNFC variant in one (trajectory, cell), paired on the seeds."""

    fuzzy: str  # flyer names, e.g. acnfc-fuzzy-flight and acnfc-pd-flight
    pd: str
    trajectory: str
    cell: str
    pairs: int  # seeds where both completed
    mean_difference_m: float  # mean over pairs of fuzzy - PD 3-D RMSE (negative: fuzzy better)
    low_m: float  # its 95 % t interval (paired)
    high_m: float
    change: float  # mean difference / mean PD RMSE
    fuzzy_better: int  # pairs where the fuzzy RMSE is lower
    fuzzy_only_diverged: int  # seeds where one critic diverged and the other completed
    pd_only_diverged: int


@dataclass(frozen=True)
class Leaderboard:
    """The benchmark's statistics, from its stored rows."""

    controllers: list[ControllerStats]  # in rank order
    groups: dict[tuple[str, str, str], GroupStats]  # (controller, trajectory, cell) -> stats
    nominal_ratios: dict[tuple[str, str], float]  # (controller, trajectory) -> median RMSE / geometric's, nominal
    comparisons: list[CriticComparison]  # for every ACNFC variant flown with both critics
    recorded: int
    expected: int

    def ratio_to_reference(self, controller: str, cell: str, trajectories: Sequence[str]) -> tuple[float, int]:
        """Geometric mean, over the ``trajectories`` where both completed flights, of the controller's median
        3-D RMSE over the reference's in ``cell`` (the reference: geometric when flown, else the best in each
        group), and over how many trajectories it was taken (nan, 0 when none)."""
        ratios = []
        for trajectory in trajectories:
            mine = self.groups[(controller, trajectory, cell)].median_m
            ref = self._reference_median(trajectory, cell)
            if math.isfinite(mine) and math.isfinite(ref) and ref > 0 and mine > 0:
                ratios.append(mine / ref)
        return (float(np.exp(np.mean(np.log(ratios)))) if ratios else math.nan), len(ratios)

    def _reference_median(self, trajectory: str, cell: str) -> float:
        key = (REFERENCE_CONTROLLER, trajectory, cell)
        if key in self.groups:
            return self.groups[key].median_m
        return min((g.median_m for (c, t, k), g in self.groups.items() if t == trajectory and k == cell
                    and math.isfinite(g.median_m)), default=math.nan)


def leaderboard(rows: Sequence[Mapping[str, Any]], benchmark: Benchmark) -> Leaderboard:
    """The leaderboard of a benchmark's stored rows (``read_rows``); a pure function of the rows.

    Ranking rule: fewer divergences first (the divergence rate over every flown run of the controller),
    then the lower score (the median, over every (trajectory, cell), of the controller's median 3-D RMSE
    divided by the lowest median of any controller there; a cell where it completed no run counts as
    infinite), then the name.
    """
    names = {(t.name, c.name): benchmark.scenario(t, c).name for t in benchmark.trajectories for c in benchmark.cells}
    by_group: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for row in rows:
        by_group.setdefault((row["flyer"], row["scenario"]), []).append(row)
    groups: dict[tuple[str, str, str], GroupStats] = {}
    for controller in benchmark.controllers:
        for t in benchmark.trajectories:
            for c in benchmark.cells:
                members = by_group.get((controller, names[(t.name, c.name)]), [])
                rmse = [r["rmse_3d_m"] for r in members if r["status"] == Outcome.COMPLETED.value]
                groups[(controller, t.name, c.name)] = GroupStats(
                    controller, t.name, c.name, len(members), len(rmse),
                    sum(r["status"] == Outcome.DIVERGED.value for r in members),
                    sum(r["status"] == "error" for r in members), percentile(rmse, 50), percentile(rmse, 90))
    best = {(t.name, c.name): min((groups[(k, t.name, c.name)].median_m for k in benchmark.controllers
                                   if math.isfinite(groups[(k, t.name, c.name)].median_m)), default=math.nan)
            for t in benchmark.trajectories for c in benchmark.cells}
    stats = []
    for controller in benchmark.controllers:
        mine = [g for (k, _, _), g in groups.items() if k == controller]
        runs, diverged, errors = (sum(g.runs for g in mine), sum(g.diverged for g in mine),
                                  sum(g.errors for g in mine))
        ratios = [g.median_m / best[(g.trajectory, g.cell)] if math.isfinite(g.median_m) else math.inf
                  for g in mine if best[(g.trajectory, g.cell)] > 0]
        flown = runs - errors
        stats.append(ControllerStats(controller, runs, diverged, errors, diverged / flown if flown else math.nan,
                                     wilson(diverged, flown).high, float(np.median(ratios)) if ratios
                                     else math.nan, 0))
    order = sorted(stats, key=lambda s: (_nan_last(s.divergence_rate), _nan_last(s.score), s.controller))
    ranked = [replace(s, rank=i + 1) for i, s in enumerate(order)]
    nominal: dict[tuple[str, str], float] = {}
    cell_names = [c.name for c in benchmark.cells]
    if REFERENCE_CONTROLLER in benchmark.controllers and NOMINAL in cell_names:
        for controller in benchmark.controllers:
            for t in benchmark.trajectories:
                ref = groups[(REFERENCE_CONTROLLER, t.name, NOMINAL)].median_m
                nominal[(controller, t.name)] = groups[(controller, t.name, NOMINAL)].median_m / ref if ref > 0 \
                    else math.nan
    comparisons = [_compare(by_group, fuzzy, pd, t.name, c.name, names[(t.name, c.name)])
                   for fuzzy, pd in critic_pairs(benchmark.controllers)
                   for t in benchmark.trajectories for c in benchmark.cells]
    return Leaderboard(ranked, groups, nominal, comparisons, recorded=len(rows),
                       expected=len(benchmark.campaign().specs()))


def critic_pairs(controllers: Sequence[str]) -> list[tuple[str, str]]:
    """(fuzzy, PD) flyer names of every ACNFC variant flown with both critics, in the controllers' order."""
    out = []
    for flyer in controllers:
        name, critic, variant = parse_flyer_variant(flyer)
        if name == "acnfc" and critic is not None and critic.value == "fuzzy":
            partner = "acnfc-pd" + (f"-{variant}" if variant else "")
            if partner in controllers:
                out.append((flyer, partner))
    return out


def _compare(by_group: Mapping[tuple[str, str], list[Mapping[str, Any]]], fuzzy: str, pd: str, trajectory: str,
             cell: str, scenario: str) -> CriticComparison:
    f = {r["index"]: r for r in by_group.get((fuzzy, scenario), [])}
    p = {r["index"]: r for r in by_group.get((pd, scenario), [])}
    both = sorted(set(f) & set(p))
    done = [i for i in both if f[i]["status"] == p[i]["status"] == Outcome.COMPLETED.value]
    f_only = sum(f[i]["status"] == Outcome.DIVERGED.value and p[i]["status"] == Outcome.COMPLETED.value for i in both)
    p_only = sum(p[i]["status"] == Outcome.DIVERGED.value and f[i]["status"] == Outcome.COMPLETED.value for i in both)
    difference = np.array([f[i]["rmse_3d_m"] - p[i]["rmse_3d_m"] for i in done])
    interval = mean_interval(difference)
    mean, low, high = interval.value, interval.low, interval.high
    pd_mean = float(np.mean([p[i]["rmse_3d_m"] for i in done])) if done else math.nan
    return CriticComparison(fuzzy, pd, trajectory, cell, len(done), mean, low, high,
                            mean / pd_mean if done and pd_mean > 0 else math.nan, int(np.sum(difference < 0)),
                            f_only, p_only)


def _nan_last(value: float) -> float:
    return math.inf if math.isnan(value) else value


# ----------------------------------------------------------------------------- what each controller is
#: Per flyer: (reference feed-forward, how its gains were chosen), as the controllers' docs state them.
#: The ACNFC rows are derived from their cascade options (``controller_notes``); another controller adds
#: its own line here.
CONTROLLER_NOTES: dict[str, tuple[str, str]] = {
    "pid": ("reference velocity in the D term; no acceleration feed-forward (docs/baselines.md)",
            "discrete pole placement on the hover model for 45 deg of phase margin at 2 periods of delay "
            "(docs/robust.md); not tuned on a trajectory"),
    "geometric": ("reference velocity, acceleration and jerk (Lee et al. 2010; jerk as W_d)",
                  "pole placement of the law's hover linearisation for 45 deg at 2 periods of delay "
                  "(docs/robust.md); not tuned on a trajectory"),
    "mpc": ("the reference's position, velocity and acceleration, extrapolated over the 0.2 s horizon; "
            "U1 trim m (g + a_z)", "Bryson's rule weights, DARE terminal cost, the 2 commands in transit and a "
                                   "30 ms rotor lag in its model (docs/robust.md); not tuned on a trajectory"),
    "l1": ("as geometric (velocity, acceleration, jerk)",
           "the geometric law with its delay-design gains (45 deg at 2 periods) plus L1 adaptation (A_s = -1/s, "
           "30 rad/s filters; docs/baselines.md); not tuned on a trajectory"),
    "indi": ("reference acceleration and jerk (Tal and Karaman)",
             "the geometric delay-design poles (45 deg at 2 periods) per unit mass and inertia, accelerations "
             "differenced and filtered at 30 rad/s (docs/baselines.md); not tuned on a trajectory"),
    "rl": ("through its observation (reference velocity and acceleration in the body frame)",
           "PPO, 4.5 M steps on hovers, circles, spirals (catch-ups from rest included), figure-eights and legs "
           "under realism effects drawn per episode, in ranges that span these cells (docs/rl.md); checkpoint "
           "chosen on validation flights, never on these seeds"),
}
_ACNFC_TUNING = {
    "reproduction": "the paper's Tables 2-7; open choices chosen to match Tables 8-10 on the spiral "
                    "(docs/reproduction.md)",
    "literal": "the paper's Tables 2-7 read literally (docs/reproduction.md)",
    "robust": "the reproduction with attitude networks in angular acceleration (docs/acnfc.md)",
}


def controller_notes(flyer: str) -> tuple[str, str]:
    """(reference feed-forward, tuning) of a flyer, for the leaderboard's table."""
    if flyer in CONTROLLER_NOTES:
        return CONTROLLER_NOTES[flyer]
    name, _, variant = parse_flyer_variant(flyer)
    if name != "acnfc":
        return "not stated (add it to sims.experiments.benchmark.CONTROLLER_NOTES)", "not stated"
    variant = variant or "reproduction"
    options = variant_options(variant)
    feedforward = ("reference acceleration (CascadeOptions.reference_feedforward)"
                   if getattr(options, "reference_feedforward", False) else "none: the paper's loops have none")
    preset, *ablated = variant.split(ABLATION)
    tuning = _ACNFC_TUNING.get(preset, f"the CascadeOptions.{preset}() preset (docs/acnfc.md)")
    if ablated:
        tuning += " with " + ", ".join(f"`{f}`" for f in ablated) + " back at the CascadeOptions() value (ablation)"
    return feedforward, tuning


# --------------------------------------------------------------------------------------------- output
def _m(value: float) -> str:
    return "-" if math.isnan(value) else f"{value:.4f}"


def _ratio(value: float) -> str:
    return "-" if math.isnan(value) else ("inf" if math.isinf(value) else f"{value:.2f}")


def _change(value: float) -> str:
    return "-" if math.isnan(value) else f"{100 * value:+.1f} %"


def _pct(value: float) -> str:
    return "-" if math.isnan(value) else f"{100 * value:.1f} %"


def leaderboard_markdown(board: Leaderboard, benchmark: Benchmark, *, command: str, heatmap: str | None,
                         preamble: Sequence[str] = ()) -> str:
    """The leaderboard as Markdown (``leaderboard.md``): nothing in it depends on how or when it was flown but
    the ``preamble`` lines under the title (the test set's use so far, ``sims.experiments.benchsets``)."""
    trajectories, cells = [t.name for t in benchmark.trajectories], [c.name for c in benchmark.cells]
    lines = ["# Controller benchmark: leaderboard", "", *(f"{line}\n" for line in preamble),
             f"{board.recorded} of {board.expected} flights recorded: {len(benchmark.controllers)} controllers x "
             f"{len(trajectories)} trajectories x {len(cells)} cells x {benchmark.seeds} seeds (campaign seed "
             f"{benchmark.seed}; every controller flies the same seeds). Regenerate with:", "",
             "```bash", command, "```", ""]
    if board.recorded < board.expected:
        lines += [f"**Incomplete**: {board.expected - board.recorded} flights missing; continue with `--resume`.", ""]
    lines += ["## Ranking", "",
              "Rule: the lower divergence rate over all the controller's flights first; then the lower score, the "
              "median over every (trajectory, cell) of the controller's median 3-D RMSE divided by the lowest "
              "median of any controller there (inf where it completed no flight); then the name. The divergence "
              "bound is the upper end of the Wilson 95 % score interval.", "",
              *table(["rank", "controller", "flights", "diverged", "divergence rate", "Wilson 95 % upper", "errors",
                      "score"],
                     ([s.rank, s.controller, s.runs - s.errors, s.diverged, _pct(s.divergence_rate),
                       _pct(s.wilson_upper), s.errors, _ratio(s.score)] for s in board.controllers))]
    if board.nominal_ratios:
        lines += ["", f"## 3-D RMSE ratio to the {REFERENCE_CONTROLLER} controller, {NOMINAL} cell", "",
                  "Median 3-D RMSE over seeds divided by the geometric controller's on the same trajectory.", "",
                  *table(["controller", *trajectories],
                         ([s.controller, *(_ratio(board.nominal_ratios[(s.controller, t)]) for t in trajectories)]
                          for s in board.controllers))]
    lines += ["", "## Who has reference feed-forward, and how each was tuned", "",
              *table(["controller", "reference feed-forward", "gains / tuning"],
                     ([flyer, *controller_notes(flyer)] for flyer in benchmark.controllers))]
    lines += ["", "## What is flown", "",
              *table(["trajectory", "flight (s)", "what"],
                     ([t.name, f"{benchmark.duration_of(t):g}", t.description] for t in benchmark.trajectories)),
              "",
              *table(["cell", "settings", "what"],
                     ([c.name, ", ".join(f"`{k} = {json.dumps(v)}`" for k, v in c.settings.items()) or "none",
                       c.description] for c in benchmark.cells))]
    lines += ["", "Every cell adds its settings to the paper's disturbed case (Table 9: white-noise roll moment, "
                  "std 1.1e-3 N m), started at rest."]
    for fuzzy, pd in critic_pairs(benchmark.controllers):
        rows = []
        for c in board.comparisons:
            if (c.fuzzy, c.pd) == (fuzzy, pd):
                interval = "-" if math.isnan(c.mean_difference_m) else (
                    f"{c.mean_difference_m:+.5f} [{c.low_m:+.5f}, {c.high_m:+.5f}]" if c.pairs >= 2
                    else f"{c.mean_difference_m:+.5f}")
                rows.append([c.trajectory, c.cell, c.pairs, interval, _change(c.change),
                             f"{c.fuzzy_better} of {c.pairs}", c.fuzzy_only_diverged, c.pd_only_diverged])
        lines += ["", f"## Fuzzy against PD critics: {fuzzy} - {pd}, paired on seeds", "",
                  "3-D RMSE difference over the seeds where both completed: mean with its paired 95 % t interval "
                  "(negative: the fuzzy critic tracks closer), relative to the PD mean; seeds where only one "
                  "diverged.", "",
                  *table(["trajectory", "cell", "pairs", "fuzzy - PD (m) [95 % CI]", "change", "fuzzy lower on",
                          "only fuzzy diverged", "only PD diverged"], rows)]
    if heatmap:
        lines += ["", "## Heat map", "", f"![controller x cell]({heatmap})"]
    lines += ["", "## Median and 90th-percentile 3-D RMSE (m) per trajectory and cell", "",
              "Over completed flights; `d/n` flights diverged (errors, if any, are not counted as flown)."]
    for t in trajectories:
        rows = []
        for s in board.controllers:
            entries = []
            for c in cells:
                g = board.groups[(s.controller, t, c)]
                entries.append(f"{_m(g.median_m)} / {_m(g.p90_m)}" + (f" ({g.diverged}/{g.runs - g.errors} d)"
                                                                      if g.diverged else ""))
            rows.append([s.controller, *entries])
        lines += ["", f"### {t}", "", *table(["controller", *cells], rows)]
    return "\n".join(lines) + "\n"


def write_heatmap(board: Leaderboard, benchmark: Benchmark, path: Path) -> Path:
    """Controller x cell heat map (PNG): colour the geometric mean over trajectories of the median 3-D RMSE
    ratio to the geometric controller (log scale), annotated with it and the divergence rate."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    controllers = [s.controller for s in board.controllers]
    cells, trajectories = [c.name for c in benchmark.cells], [t.name for t in benchmark.trajectories]
    pairs = [[board.ratio_to_reference(k, c, trajectories) for c in cells] for k in controllers]
    ratio = np.array([[value for value, _ in row] for row in pairs])
    partial = np.array([[0 < count < len(trajectories) for _, count in row] for row in pairs])
    diverged = np.array([[sum(board.groups[(k, t, c)].diverged for t in trajectories) for c in cells]
                         for k in controllers])
    flown = np.array([[sum(board.groups[(k, t, c)].runs - board.groups[(k, t, c)].errors for t in trajectories)
                       for c in cells] for k in controllers])
    finite = ratio[np.isfinite(ratio)]
    low, high = (max(1e-2, finite.min()), max(finite.max(), 1.01 * max(1e-2, finite.min()))) if finite.size else (1, 2)
    fig, ax = plt.subplots(figsize=(1.0 + 0.95 * len(cells), 1.2 + 0.5 * len(controllers)))
    colours = matplotlib.colormaps["viridis"].with_extremes(bad="0.85")
    image = ax.imshow(np.ma.masked_invalid(ratio), cmap=colours, norm=LogNorm(low, high), aspect="auto")
    for i in range(len(controllers)):
        for j in range(len(cells)):
            share = diverged[i, j] / flown[i, j] if flown[i, j] else math.nan
            text = f"{_ratio(ratio[i, j])}{'*' if partial[i, j] else ''}\n{_pct(share).replace(' ', '')} div"
            light = np.isfinite(ratio[i, j]) and ratio[i, j] < math.sqrt(low * high)
            ax.text(j, i, text, ha="center", va="center", fontsize=7, color="white" if light else "black")
    ax.set_xticks(range(len(cells)), cells, rotation=45, ha="right", fontsize=8)
    ax.set_yticks(range(len(controllers)), controllers, fontsize=8)
    reference = REFERENCE_CONTROLLER if REFERENCE_CONTROLLER in benchmark.controllers else "the best"
    fig.colorbar(image, ax=ax, label=f"median 3-D RMSE / {reference}'s")
    ax.set_title(f"median 3-D RMSE ratio to {reference} (geometric mean over {len(trajectories)} trajectories) "
                 f"and divergence rate\n*: over the trajectories where both completed flights; grey: none",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# ---------------------------------------------------------------------------------------------- files
LEADERBOARD, HEATMAP, DEFINITION = "leaderboard.md", "heatmap.png", "benchmark.json"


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
                  preamble: Sequence[str] = ()) -> tuple[Leaderboard, list[Path]]:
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
    text = leaderboard_markdown(board, benchmark, command=command, heatmap=heatmap, preamble=preamble)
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
                          progress=progress, fly=fly)
    board, files = write_outputs(folder, benchmark, figure=figure, command=command, preamble=preamble)
    errors = sum(row["status"] == "error" for row in result.rows)
    return BenchmarkResult(board, result.flown, time.perf_counter() - began, result.files + files, errors)
