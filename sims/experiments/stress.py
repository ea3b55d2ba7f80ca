"""Breaking points: the largest magnitude of an effect at which a controller still completes its flights.

For one effect (``EFFECTS``: delay, wind, payload, com-shift, rotor-fault, noise, mass-error), every
(controller, trajectory) gets a ``Bisection`` over the effect's magnitude on a grid of step ``resolution``:
a magnitude *passes* when at least ``PASS_RATE`` (95 %) of the N seeds complete their flight (no divergence).
The seeds are the same at every magnitude and for every controller (``run_seed`` of the trajectory's name),
so that a magnitude's success rate changes only with the magnitude.

Each bisection step is one campaign round (``sims.experiments``): the flights of every search still open,
flown on the local pool or Ray, journaled in ``rounds/NN/runs.jsonl``. The decisions of a round are
computed from its journal alone, so a resumed run (``--resume``) replays the finished rounds' journals to
the same decisions, flies what is missing and goes on. ``docs/stress.md`` states the method and results.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

from sims.config.markdown import table
from sims.config.tree import VARIANTS
from sims.experiments.cells import UNITS, level
from sims.experiments import interrupts
from sims.experiments.execution import execute
from sims.experiments.runs import Campaign, RunSpec, run_seed
from sims.experiments.scenarios import FLYERS, PAPER_DISTURBED, ScenarioSpec, parse_flyer
from sims.experiments.store import CAMPAIGN_FILES, CampaignStore
from sims.output.policy import CommandOutputs, OutputRefused, check_resumed, clear, record
from sims.output.policy import check_folder as policy_check
from sims.trajectory import TRAJECTORIES

__all__ = ["EFFECTS", "MAX_GRID_STEPS", "PASS_RATE", "Bisection", "BreakingPoint", "Effect", "StressResult",
           "StressSpec", "default_flyers", "finest_resolution", "run_stress", "split_flyer"]

#: The fraction of seeds that must complete for a magnitude to pass.
PASS_RATE = 0.95


@dataclass(frozen=True)
class Effect:
    """One effect whose magnitude is searched: a unit of the cell registry, its range and default resolution.

    Magnitude m flies ``sign * m`` units of ``sims.experiments.cells.UNITS[scale]`` (``settings``), read from the
    registry when flown.
    """

    name: str
    scale: str  # the registry unit (sims.experiments.cells.UNITS) the magnitude counts
    meaning: str  # what the magnitude is, for tables and docs
    low: float  # the search range's lower end (the nominal case, 0)
    high: float  # its upper end
    resolution: float  # default grid step (a whole number of periods for delay)
    sign: float = 1.0  # -1: the magnitude counts units the other way (mass-error: the vehicle heavier)
    starts_s: float = 0.0  # s: when the effect begins to act; a flight must last longer to see it

    @property
    def unit(self) -> str:
        """The magnitude's unit ("periods", "m/s", "kg", "m", "x" for multiples, "" for a fraction)."""
        return UNITS[self.scale].label

    @property
    def integer(self) -> bool:
        """Whether the magnitude is a whole number (control periods)."""
        return UNITS[self.scale].integer

    def settings(self, magnitude: float) -> dict[str, Any]:
        """The flat settings at ``magnitude``."""
        return level(self.scale, self.sign * magnitude)

    def check_resolution(self, resolution: float) -> None:
        """``ValueError`` unless ``resolution`` is a usable grid step for this effect."""
        if not (math.isfinite(resolution) and resolution > 0.0):
            raise ValueError(f"resolution must be a positive number of {self.unit}, got {resolution!r}")
        if self.integer and resolution != int(resolution):
            raise ValueError(f"{self.name} is a whole number of {self.unit}: resolution must be a whole number, "
                             f"got {resolution:g}")
        if resolution >= self.high - self.low:
            raise ValueError(f"resolution {resolution:g} {self.unit} must be below the {self.name} range "
                             f"{self.low:g}..{self.high:g} {self.unit}")
        finest = finest_resolution(self.low, self.high)
        if resolution < finest:
            shown = float(f"{finest:.3g}")
            if shown < finest:  # the value named must itself be accepted
                shown = float(f"{finest * (1 + 1e-3):.3g}")
            raise ValueError(f"resolution {resolution:g} {self.unit} is too fine for the {self.name} range "
                             f"{self.low:g}..{self.high:g} {self.unit}: at most {MAX_GRID_STEPS} grid steps: the "
                             f"smallest allowed is {shown:g} {self.unit}")


#: The most grid steps a bisection may search: 2^20 keeps a search to 22 rounds and its grid points distinct
#: at the 12 significant digits they are named with; a finer grid only multiplies rounds of flights.
MAX_GRID_STEPS = 2**20


def finest_resolution(low: float, high: float) -> float:
    """The smallest grid step a bisection on ``low..high`` takes: the range in ``MAX_GRID_STEPS`` steps."""
    return (high - low) / MAX_GRID_STEPS


def rotor_fault_time_s() -> float:
    """When the rotor-fault effect's rotor loses efficiency, s (the registry's rotor-loss unit: after the 2 s
    smooth start)."""
    return float(UNITS["rotor-loss"].settings["faults.rotor.time"])


def _noise_text(unit: str) -> str:
    s = UNITS[unit].settings
    return (f"({s['realism.sensor_noise.position_std'] * 1e3:g} mm, {s['realism.sensor_noise.velocity_std'] * 1e3:g} "
            f"mm/s, {s['realism.sensor_noise.attitude_std'] * 1e3:g} mrad, "
            f"{s['realism.sensor_noise.rate_std'] * 1e3:g} mrad/s)")


# The noise unit is noise-mild (the campaign's sensor-noise preset), not the benchmark's noise: the committed
# breaking points (docs/stress.md) count multiples of it.
EFFECTS: dict[str, Effect] = {e.name: e for e in (
    Effect("delay", "delay", "control delay (10 ms periods)", 0, 32, 1),
    Effect("wind", "wind", "steady wind along +x", 0.0, 64.0, 0.5),
    Effect("payload", "payload", "point mass at the centre of mass, carried from the start", 0.0, 0.16, 0.0025),
    Effect("com-shift", "com-shift", "offset along body x of a "
           f"{UNITS['com-shift'].settings['faults.payload.mass'] * 1e3:g} g payload", 0.0, 0.128, 0.002),
    Effect("rotor-fault", "rotor-loss", f"loss of efficiency of rotor 1 from t = {rotor_fault_time_s():g} s "
           "(1: lost)", 0.0, 1.0, 0.02, starts_s=rotor_fault_time_s()),
    Effect("noise", "noise-mild", f"sensor noise, multiples of {_noise_text('noise-mild')}", 0.0, 32.0, 0.5),
    Effect("mass-error", "mass-error", "the controller assumes m (1 - magnitude): the vehicle is heavier", 0.0, 0.9,
           0.025, sign=-1.0),
)}


# ------------------------------------------------------------------------------------------- bisection
@dataclass(frozen=True)
class BreakingPoint:
    """Where a search ended: the largest magnitude that passed and the smallest that failed.

    ``passed`` None: even the range's low end failed; ``failed`` None: even its high end passed. Otherwise
    the breaking point lies in [passed, failed), and failed - passed <= the resolution.
    """

    passed: float | None
    failed: float | None
    tested: tuple[tuple[float, float], ...]  # (magnitude, success rate), in the order tested

    def text(self, unit: str = "") -> str:
        """``0.05``, ``< 0`` (fails nominally) or ``>= 0.16`` (survives the whole range), with the unit."""
        suffix = f" {unit}" if unit and unit != "x" else (" x" if unit == "x" else "")
        if self.passed is None:
            return f"fails at {_number(self.failed)}{suffix}"
        if self.failed is None:
            return f">= {_number(self.passed)}{suffix}"
        return f"{_number(self.passed)}{suffix}"


def _number(value: float | None) -> str:
    return "-" if value is None else f"{value:.6g}"


@dataclass
class Bisection:
    """Bisection on a grid ``low + i * resolution`` (i = 0..n, the last point clipped to ``high``).

    ``pending()`` gives the magnitudes to test next (both ends first, then one midpoint at a time);
    ``record(magnitude, passed)`` takes a result. Success is assumed monotone in the magnitude (it holds
    between the bracketing points the search keeps): low passes, high fails, and the bracket halves until
    its two ends are neighbours on the grid, after ceil(log2 n) midpoints.
    """

    low: float
    high: float
    resolution: float
    results: dict[int, bool] = field(default_factory=dict)  # grid index -> passed
    rates: dict[int, float] = field(default_factory=dict)
    order: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.high > self.low):
            raise ValueError(f"bisection range must be finite with high > low, got {self.low!r}..{self.high!r}")
        if not (math.isfinite(self.resolution) and 0.0 < self.resolution < self.high - self.low):
            raise ValueError(f"resolution must be in (0, {self.high - self.low:g}), got {self.resolution!r}")
        if self.resolution < finest_resolution(self.low, self.high):
            raise ValueError(f"resolution {self.resolution!r} is too fine for {self.low:g}..{self.high:g}: at most "
                             f"{MAX_GRID_STEPS} grid steps")
        self.steps = math.ceil((self.high - self.low) / self.resolution - 1e-9)

    def magnitude(self, i: int) -> float:
        """The grid point ``i`` (rounded to 12 significant digits, so that names and keys are stable)."""
        if i >= self.steps:
            return float(self.high)
        return float(f"{self.low + i * self.resolution:.12g}")

    def _index(self, magnitude: float) -> int:
        # the nearest grid index or a neighbour (rounding), or the clipped end: not a scan of the whole grid
        guess = round((magnitude - self.low) / self.resolution)
        for i in (guess, guess - 1, guess + 1, self.steps):
            if 0 <= i <= self.steps and self.magnitude(i) == magnitude:
                return i
        raise ValueError(f"{magnitude!r} is not on the bisection grid")

    def _bracket(self) -> tuple[int | None, int | None]:
        failed = [i for i, ok in self.results.items() if not ok]
        hi = min(failed) if failed else None
        passed = [i for i, ok in self.results.items() if ok and (hi is None or i < hi)]
        return (max(passed) if passed else None), hi

    def pending(self) -> list[float]:
        """The magnitudes to test next; [] when the search is over."""
        ends = [i for i in (0, self.steps) if i not in self.results]
        if ends:
            return [self.magnitude(i) for i in ends]
        lo, hi = self._bracket()
        if lo is None or hi is None or hi - lo <= 1:
            return []
        return [self.magnitude((lo + hi) // 2)]

    def record(self, magnitude: float, rate: float) -> None:
        """The success rate (fraction of seeds completed) at ``magnitude``; it passes at >= ``PASS_RATE``."""
        i = self._index(magnitude)
        self.results[i] = rate >= PASS_RATE - 1e-12
        self.rates[i] = rate
        self.order.append(i)

    @property
    def done(self) -> bool:
        return not self.pending()

    def result(self) -> BreakingPoint:
        lo, hi = self._bracket()
        return BreakingPoint(None if lo is None else self.magnitude(lo), None if hi is None else self.magnitude(hi),
                             tuple((self.magnitude(i), self.rates[i]) for i in self.order))


def bisect(success_rate: Callable[[float], float], low: float, high: float, resolution: float) -> BreakingPoint:
    """The breaking point of a success-rate function, tested one magnitude at a time (tests, examples)."""
    search = Bisection(low, high, resolution)
    while pending := search.pending():
        for magnitude in pending:
            search.record(magnitude, success_rate(magnitude))
    return search.result()


# ------------------------------------------------------------------------------------------- flyers
def default_flyers() -> tuple[str, ...]:
    """Every campaign flyer, then the fuzzy ACNFC in each other preset of ``sims.config.tree.VARIANTS``."""
    extra = (f"acnfc-fuzzy-{name}" for name in VARIANTS if name != "reproduction")
    return tuple(dict.fromkeys(FLYERS + tuple(extra)))  # FLYERS may already hold some presets


def split_flyer(name: str) -> tuple[str, str | None]:
    """(campaign flyer, cascade preset or None) of a stress flyer: ``acnfc-fuzzy-robust`` -> (acnfc-fuzzy, robust).

    A name the campaign grammar knows (``sims.experiments.scenarios.parse_flyer``) is taken as it is;
    otherwise ``acnfc-<critic>-<preset>`` flies the campaign's ``acnfc-<critic>`` in that preset.
    """
    try:
        parse_flyer(name)
        return name, None
    except ValueError:
        pass
    for preset in VARIANTS:
        base = name.removesuffix(f"-{preset}")
        if base != name and base.startswith("acnfc-"):
            try:
                parse_flyer(base)
            except ValueError:
                break
            return base, preset
    raise ValueError(f"unknown controller {name!r}; choose from {', '.join(FLYERS)} or acnfc-<critic>-<preset> "
                     f"with a preset from {', '.join(VARIANTS)}")


# ---------------------------------------------------------------------------------------- the stress run
@dataclass(frozen=True)
class StressSpec:
    """One stress test: the effect, who flies what, how many seeds and how finely the magnitude is searched."""

    effect: str
    flyers: tuple[str, ...] = field(default_factory=default_flyers)
    trajectories: tuple[str, ...] = ("circle",)
    seeds: int = 10
    resolution: float | None = None  # None: the effect's default
    duration: float = 10.0  # s per flight
    campaign_seed: int = 0

    def __post_init__(self) -> None:
        if self.effect not in EFFECTS:
            raise ValueError(f"unknown effect {self.effect!r}; choose from {', '.join(EFFECTS)}")
        if not self.flyers:
            raise ValueError("no controller given")
        for flyer in self.flyers:
            split_flyer(flyer)
        for what, items in (("controller", self.flyers), ("trajectory", self.trajectories)):
            repeated = sorted({x for x in items if items.count(x) > 1})
            if repeated:
                raise ValueError(f"{what} listed twice: {', '.join(repeated)}")
        if not self.trajectories:
            raise ValueError("no trajectory given")
        for name in self.trajectories:
            if name not in TRAJECTORIES or name == "waypoints":
                choices = ", ".join(t for t in TRAJECTORIES if t != "waypoints")
                raise ValueError(f"unknown trajectory {name!r}; choose from {choices}")
        if isinstance(self.seeds, bool) or not isinstance(self.seeds, int) or self.seeds < 1:
            raise ValueError(f"seeds must be a whole number >= 1, got {self.seeds!r}")
        self.effect_spec.check_resolution(self.step)
        starts = self.effect_spec.starts_s
        if not (math.isfinite(self.duration) and self.duration > starts):
            why = f" (the {self.effect} effect starts at t = {starts:g} s)" if starts else ""
            raise ValueError(f"duration must be a number of seconds above {starts:g}{why}, got {self.duration!r}")

    @property
    def effect_spec(self) -> Effect:
        return EFFECTS[self.effect]

    @property
    def step(self) -> float:
        """The grid step in force (the resolution given, or the effect's)."""
        return float(self.resolution if self.resolution is not None else self.effect_spec.resolution)

    @property
    def needed(self) -> int:
        """Seeds that must complete for a magnitude to pass: ceil(0.95 N)."""
        return math.ceil(PASS_RATE * self.seeds - 1e-9)

    def definition(self) -> dict:
        """What must match for ``--resume``."""
        e = self.effect_spec
        return {"effect": self.effect, "flyers": list(self.flyers), "trajectories": list(self.trajectories),
                "seeds": self.seeds, "resolution": self.step, "range": [e.low, e.high], "duration_s": self.duration,
                "campaign_seed": self.campaign_seed, "pass_rate": PASS_RATE}

    def scenario(self, flyer: str, trajectory: str, magnitude: float) -> tuple[ScenarioSpec, str]:
        """The scenario (and campaign flyer) of ``flyer`` on ``trajectory`` at ``magnitude``."""
        campaign_flyer, preset = split_flyer(flyer)
        settings: dict[str, Any] = {"trajectory": trajectory, "duration": self.duration}
        if preset is not None:
            settings["controller.cascade"] = preset
        settings |= self.effect_spec.settings(magnitude)
        name = f"{trajectory}/{self.effect}={magnitude:.12g}" + (f"/{preset}" if preset else "")
        return ScenarioSpec(name, PAPER_DISTURBED).changed(settings), campaign_flyer


@dataclass(frozen=True)
class StressRound(Campaign):
    """One bisection step as a campaign: explicit (scenario, flyer) cells, N seeds each.

    Every cell's run i flies the seed ``run_seed(campaign seed, i, trajectory)``: the same for every
    magnitude and controller.
    """

    cells: tuple[tuple[str, str], ...] = ()  # (scenario name, campaign flyer)

    def specs(self) -> list[RunSpec]:
        by_name = {scenario.name: scenario for scenario in self.scenarios}
        return [RunSpec(by_name[name], flyer, index,
                        run_seed(self.seed, index, by_name[name].flight.trajectory_name))
                for index in range(self.runs) for name, flyer in self.cells]

    def definition(self) -> dict:
        return super().definition() | {"runs": self.runs, "cells": [list(cell) for cell in self.cells]}


@dataclass
class StressResult:
    """The searches' breaking points and every journaled row."""

    spec: StressSpec
    points: dict[tuple[str, str], BreakingPoint]  # (flyer, trajectory) ->
    rows: list[dict]
    rounds: int
    flown: int
    files: list[Path] = field(default_factory=list)


DEFINITION = "stress.json"
#: What a stress test writes into its folder (``sims.output.policy``): its definition, the breaking points and
#: figure, and each round's campaign folder ``rounds/NN/`` (the round folders go when ``clear`` empties them).
STRESS_OUTPUTS = CommandOutputs(
    "sims.stress", "stress test",
    fixed=(DEFINITION, "breaking_points.md", "breaking_points.json", "success_rate.png"),
    patterns=(r"rounds/[0-9]{2,}/(runs\.jsonl|runs\.parquet|campaign\.json|summary\.md|\.acnfc-outputs\.json)",),
    resumable=(DEFINITION,))
#: A round's campaign folder: its manifest lists the round's files, for a reader of that folder alone.
ROUND_OUTPUTS = CommandOutputs("sims.stress", "stress round", fixed=CAMPAIGN_FILES,
                               resumable=(CampaignStore.DEFINITION,))


def check_folder(folder: Path, spec: StressSpec, *, resume: bool, overwrite: bool = False) -> None:
    """Raises ``OutputRefused`` before anything is written: results without ``resume`` or ``overwrite``, a
    ``resume`` with nothing to resume or of a different stress test (``sims.output.policy``)."""
    policy_check(STRESS_OUTPUTS, folder, resume=resume, overwrite=overwrite)
    if not resume:
        return
    try:
        stored = json.loads((folder / DEFINITION).read_text())
    except (OSError, ValueError):
        raise OutputRefused(f"--resume: {folder} has an unreadable {DEFINITION}") from None
    if not isinstance(stored, dict):
        raise OutputRefused(f"--resume: {folder}/{DEFINITION} is not a stress test's definition")
    check_resumed(STRESS_OUTPUTS, folder, stored, spec.definition())


def run_stress(
    spec: StressSpec,
    folder: Path,
    *,
    backend: str = "local",
    jobs: int | None = None,
    ray_address: str | None = None,
    resume: bool = False,
    overwrite: bool = False,
    figures: bool = True,
    progress: Callable[[str], None] | None = None,
    fly: Callable[[RunSpec], dict] | None = None,
    flight_progress: Callable[[dict, int, int], None] | None = None,
) -> StressResult:
    """Runs (or resumes) the stress test into ``folder``: one campaign round per bisection step.

    ``progress(text)`` is told each round as it begins; ``flight_progress(row, done, total)`` is called after
    each flight is journaled, counting the flights of the current round (as ``run_campaign``'s ``progress``).

    ``overwrite`` removes the stress test's files in ``folder`` first (``STRESS_OUTPUTS``; nothing else).
    Writes ``stress.json``, ``rounds/NN/`` (each a campaign folder: journal, definition, Parquet table),
    ``breaking_points.md`` and ``breaking_points.json`` and, with ``figures``, ``success_rate.png``.
    """
    from sims.experiments.runs import fly_run

    check_folder(folder, spec, resume=resume, overwrite=overwrite)
    if overwrite:
        clear(STRESS_OUTPUTS, folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / DEFINITION).write_text(json.dumps(spec.definition(), indent=2) + "\n")
    record(STRESS_OUTPUTS, folder)
    effect = spec.effect_spec
    searches = {(flyer, trajectory): Bisection(effect.low, effect.high, spec.step)
                for flyer in spec.flyers for trajectory in spec.trajectories}
    all_rows: list[dict] = []
    rounds = flown = 0
    while True:
        interrupts.check()  # between rounds: a --resume replays the finished ones from their journals
        wanted = [(key, magnitude) for key, search in searches.items() for magnitude in search.pending()]
        if not wanted:
            break
        cells: dict[tuple[str, str], tuple[tuple[str, str], float]] = {}
        scenarios: dict[str, ScenarioSpec] = {}
        for (flyer, trajectory), magnitude in wanted:
            scenario, campaign_flyer = spec.scenario(flyer, trajectory, magnitude)
            scenarios[scenario.name] = scenario
            cells[(scenario.name, campaign_flyer)] = ((flyer, trajectory), magnitude)
        campaign = StressRound(scenarios=tuple(scenarios.values()),
                               flyers=tuple(dict.fromkeys(flyer for _, flyer in cells)),
                               runs=spec.seeds, seed=spec.campaign_seed, cells=tuple(cells))
        round_folder = folder / "rounds" / f"{rounds:02d}"
        store = CampaignStore(round_folder, campaign, resume=round_folder.exists(), outputs=ROUND_OUTPUTS)
        todo = store.pending(campaign.specs())
        if progress is not None:
            progress(f"round {rounds}: {len(cells)} searches x {spec.seeds} seeds, {len(todo)} flights to fly")
        try:
            execute(todo, _counted(store.record, flight_progress, len(campaign.specs()), len(todo)),
                    backend=backend, jobs=jobs, ray_address=ray_address, fly=fly or fly_run)
        finally:
            store.close()
        flown += len(todo)
        rows = store.sorted_rows()
        store.write_table(rows)
        # The decisions come from the journal's rows only: a resumed run replays them exactly.
        completed: dict[tuple[str, str], int] = {cell: 0 for cell in cells}
        for row in rows:
            if row["status"] == "completed":
                completed[(row["scenario"], row["flyer"])] += 1
        for cell, (key, magnitude) in cells.items():
            searches[key].record(magnitude, completed[cell] / spec.seeds)
        for row in rows:
            key, magnitude = cells[(row["scenario"], row["flyer"])]
            all_rows.append(row | {"stress_flyer": key[0], "trajectory": key[1], "magnitude": magnitude,
                                   "round": rounds})
        rounds += 1
    points = {key: search.result() for key, search in searches.items()}
    result = StressResult(spec, points, all_rows, rounds, flown)
    result.files += write_outputs(result, folder, figures=figures)
    record(STRESS_OUTPUTS, folder)
    return result


def _counted(record: Callable[[dict], None], progress: Callable[[dict, int, int], None] | None, total: int,
             todo: int) -> Callable[[dict], None]:
    """``record``, followed by ``progress(row, done, total)`` when there is one."""
    if progress is None:
        return record
    done = total - todo

    def on_result(row: dict) -> None:
        nonlocal done
        record(row)
        done += 1
        progress(row, done, total)

    return on_result


# ------------------------------------------------------------------------------------------- outputs
def breaking_point_table(result: StressResult) -> str:
    """The breaking points side by side (Markdown): one row per controller, one column per trajectory."""
    spec, effect = result.spec, result.spec.effect_spec
    unit = f" ({effect.unit})" if effect.unit and effect.unit != "x" else ""
    shown = "x" if effect.unit == "x" else ""
    return "\n".join(table(["controller", *(f"{t}{unit}" for t in spec.trajectories)],
                           ([flyer, *(result.points[(flyer, t)].text(shown) for t in spec.trajectories)]
                            for flyer in spec.flyers)))


def tested_table(result: StressResult) -> str:
    """Every tested magnitude's success rate (Markdown), per controller and trajectory."""
    spec = result.spec
    rows = []
    for flyer in spec.flyers:
        for trajectory in spec.trajectories:
            point = result.points[(flyer, trajectory)]
            rows.append([flyer, trajectory, ", ".join(f"{m:.6g}: {round(rate * spec.seeds)}/{spec.seeds}"
                                                       for m, rate in sorted(point.tested))])
    return "\n".join(table(["controller", "trajectory", "magnitude: completed seeds"], rows))


def summary_markdown(result: StressResult) -> str:
    spec, effect = result.spec, result.spec.effect_spec
    errors = sum(1 for row in result.rows if row["status"] == "error")
    return "\n".join([
        f"# Breaking points: {spec.effect}",
        "",
        f"Magnitude: {effect.meaning}" + (f", in {effect.unit}" if effect.unit and effect.unit != "x" else "") + ".",
        f"A magnitude passes when at least {spec.needed} of {spec.seeds} seeds complete ({PASS_RATE:.0%}); "
        f"bisection on {effect.low:g}..{effect.high:g} with resolution {spec.step:g}: the breaking point lies "
        f"between the value shown and one resolution step above it. Flights: {spec.duration:g} s on the paper's "
        f"disturbed case (Table 9 roll-moment noise, drawn per seed). {result.rounds} rounds, "
        f"{len(result.rows)} flights journaled" + (f", {errors} errors (counted as failures)" if errors else "") + ".",
        "",
        breaking_point_table(result),
        "",
        "Tested magnitudes (completed seeds of each):",
        "",
        tested_table(result),
        "",
    ])


def write_outputs(result: StressResult, folder: Path, *, figures: bool = True) -> list[Path]:
    """Writes breaking_points.md, breaking_points.json and (``figures``) success_rate.png into ``folder``."""
    files = [folder / "breaking_points.md", folder / "breaking_points.json"]
    files[0].write_text(summary_markdown(result))
    data = {"definition": result.spec.definition(),
            "points": [{"controller": flyer, "trajectory": trajectory, "passed": point.passed, "failed": point.failed,
                        "tested": [list(t) for t in point.tested]}
                       for (flyer, trajectory), point in result.points.items()]}
    files[1].write_text(json.dumps(data, indent=2) + "\n")
    if figures:
        files.append(write_figure(result, folder / "success_rate.png"))
    return files


def write_figure(result: StressResult, path: Path) -> Path:
    """Success rate against magnitude per controller (one panel per trajectory), and the breaking points."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spec, effect = result.spec, result.spec.effect_spec
    n = len(spec.trajectories)
    fig, panels = plt.subplots(1, n + 1, figsize=(5.2 * (n + 1), 4.2), squeeze=False)
    colours = plt.get_cmap("tab10")
    unit = f" ({effect.unit})" if effect.unit and effect.unit != "x" else (" (x)" if effect.unit == "x" else "")
    for t, trajectory in enumerate(spec.trajectories):
        panel = panels[0][t]
        for f, flyer in enumerate(spec.flyers):
            tested = sorted(result.points[(flyer, trajectory)].tested)
            panel.plot([m for m, _ in tested], [100 * r for _, r in tested], "o-", ms=3, lw=1, color=colours(f % 10),
                       label=flyer)
        panel.axhline(100 * PASS_RATE, color="grey", ls="--", lw=0.8)
        panel.set_xlabel(f"{spec.effect}{unit}")
        panel.set_ylabel(f"completed seeds (% of {spec.seeds})")
        panel.set_title(f"{trajectory}: success rate")
        panel.set_ylim(-5, 105)
    panels[0][0].legend(fontsize=7)
    bars = panels[0][n]
    width = 0.8 / n
    for t, trajectory in enumerate(spec.trajectories):
        values, labels = [], []
        for flyer in spec.flyers:
            point = result.points[(flyer, trajectory)]
            values.append(point.passed if point.passed is not None else 0.0)
            labels.append(point.text())
        rows = [i + t * width for i in range(len(spec.flyers))]
        bars.barh(rows, values, height=width, label=trajectory)
        for row, value, label in zip(rows, values, labels):
            bars.text(value, row, f" {label}", va="center", fontsize=7)
    bars.set_yticks([i + (n - 1) * width / 2 for i in range(len(spec.flyers))], spec.flyers, fontsize=8)
    bars.invert_yaxis()
    bars.margins(x=0.25)  # room for the labels
    bars.set_xlabel(f"breaking point{unit}")
    bars.set_title(f"largest {spec.effect} passed (resolution {spec.step:g})")
    if n > 1:
        bars.legend(fontsize=7)
    fig.suptitle(f"Breaking points under {spec.effect}: {effect.meaning}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def load_points(folder: Path) -> dict[tuple[str, str], tuple[float | None, float | None]]:
    """The breaking points written into ``folder`` (breaking_points.json): (flyer, trajectory) -> (passed, failed)."""
    data = json.loads((folder / "breaking_points.json").read_text())
    return {(p["controller"], p["trajectory"]): (p["passed"], p["failed"]) for p in data["points"]}


def iter_effects() -> Iterable[Effect]:
    return EFFECTS.values()
