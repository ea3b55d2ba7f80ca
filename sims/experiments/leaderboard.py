"""The benchmark's leaderboard: statistics of its stored rows, the ranking, the Markdown page and the heat map.

Every controller is measured against the **best** controller of each (trajectory, cell), not against one chosen
in advance: among the controllers with the lowest divergence rate there (in the usual case: those that diverged on
none of the cell's seeds), the one with the lowest median 3-D RMSE over its completed flights (``best_of``). A
controller's *ratio* in a (trajectory, cell) is its median 3-D RMSE over the best one's; its *score* is the median
of its ratios over every (trajectory, cell); the ranking orders by divergence rate over all flights (with its
Wilson 95 % bound), then score, then name (``leaderboard``). Everything here is a pure function of the rows
(``runs.parquet``) and of the benchmark's axes, so a resumed benchmark prints the same page (STYLE.md 27).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping, Protocol, Sequence

import numpy as np

from acnfc.cascade import PositionOutput
from sims.config.markdown import table
from sims.experiments.cells import Cell
from sims.experiments.runs import Campaign
from acnfc.baselines import TUNED, law_of
from sims.experiments.scenarios import ABLATION, TUNED_VARIANT, ScenarioSpec, parse_flyer_variant, variant_options
from sims.experiments.statistics import mean_interval, wilson
from sims.flight.result import Outcome

__all__ = ["CONTROLLER_NOTES", "ControllerStats", "controller_compute", "CriticComparison", "GroupStats", "Leaderboard", "Matrix",
           "best_of", "controller_notes", "critic_pairs", "leaderboard", "leaderboard_markdown", "percentile",
           "write_heatmap"]


class Matrix(Protocol):
    """What the leaderboard reads of a benchmark (``sims.experiments.benchmark.Benchmark``): its axes."""

    controllers: tuple[str, ...]
    trajectories: tuple[Any, ...]  # BenchTrajectory: .name, .description
    cells: tuple[Cell, ...]
    seeds: int
    seed: int

    def duration_of(self, trajectory: Any) -> float: ...

    def scenario(self, trajectory: Any, cell: Cell) -> ScenarioSpec: ...

    def campaign(self) -> Campaign: ...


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
    score: float  # median over (trajectory, cell) of its ratio to the best there (best_of; inf: none completed)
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
    best: dict[tuple[str, str], str | None]  # (trajectory, cell) -> the best controller (best_of); None: none completed
    ratios: dict[tuple[str, str, str], float]  # (controller, trajectory, cell) -> median RMSE / the best's
    comparisons: list[CriticComparison]  # for every ACNFC variant flown with both critics
    recorded: int
    expected: int
    focus: list[FocusRatio] = field(default_factory=list)  # the headline controller against the best, with CIs

    def ratio_to_best(self, controller: str, cell: str, trajectories: Sequence[str]) -> tuple[float, int]:
        """Geometric mean, over the ``trajectories`` where the controller completed flights, of its ratio to the
        best controller in ``cell``, and over how many trajectories it was taken (nan, 0 when none)."""
        ratios = [self.ratios[(controller, t, cell)] for t in trajectories]
        ratios = [r for r in ratios if math.isfinite(r) and r > 0]
        return (float(np.exp(np.mean(np.log(ratios)))) if ratios else math.nan), len(ratios)


#: The controller whose ratio to the best the leaderboard gives with intervals, the first of these flown.
FOCUS_CONTROLLERS: tuple[str, ...] = ("acnfc-fuzzy-tuned", "acnfc-fuzzy-flight")
BOOTSTRAP_RESAMPLES = 2000
_BOOTSTRAP_SEED = 20261224  # the intervals are a pure function of the rows


@dataclass(frozen=True)
class FocusRatio:
    """The headline controller's median 3-D RMSE over the best controller's in one (trajectory, cell), or over a
    cell's trajectories (``trajectory`` = "all": the geometric mean over them), with a 95 % percentile
    bootstrap interval over seed indices (both controllers resampled on the same indices). A cell flown once
    (it draws nothing from the seed) has an exact ratio: its interval is the ratio itself."""

    controller: str
    best: str | None
    trajectory: str
    cell: str
    ratio: float
    low: float
    high: float
    flights: int  # seed indices flown by both
    diverged: int  # of the headline controller, on those


def _row_medians(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each row's median over its finite entries (``np.median``'s value: the middle one, or the two middle
    ones' sum halved) and how many there were; NaN where a row has none."""
    if values.shape[1] == 0:  # no seed index flown by both
        return np.full(len(values), np.nan), np.zeros(len(values), dtype=int)
    ordered = np.sort(np.where(np.isfinite(values), values, np.nan), axis=1)  # NaN sorts last
    count = np.sum(np.isfinite(ordered), axis=1)
    rows = np.arange(len(ordered))
    upper = ordered[rows, np.minimum(count // 2, ordered.shape[1] - 1)]
    lower = ordered[rows, np.maximum(count - 1, 0) // 2]
    median = np.where(count % 2 == 1, upper, (lower + upper) / 2.0)
    return np.where(count > 0, median, np.nan), count


def _median_ratios(own: np.ndarray, best: np.ndarray) -> np.ndarray:
    """Per row pair of two (resamples, seeds) arrays: the median over completed flights (finite) of ``own`` over
    that of ``best``; inf where ``own`` completed none, NaN where ``best`` did or its median is not positive. All
    rows at once (the bootstrap asks for thousands: one call each took most of the leaderboard's time)."""
    own_median, own_count = _row_medians(own)
    best_median, best_count = _row_medians(best)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(own_count > 0, own_median / best_median, math.inf)
    return np.where((best_count > 0) & (best_median > 0), ratio, math.nan)


def _geomeans(ratios: np.ndarray) -> np.ndarray:
    """Each row's geometric mean of the per-trajectory ratios as ``focus_ratios`` states it: exp of the mean log
    where every ratio is finite and positive, else inf if one is inf, else NaN."""
    good = np.all((ratios > 0) & (ratios < math.inf), axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        value = np.exp(np.mean(np.log(np.where(good[:, None], ratios, 1.0)), axis=1))
    return np.where(good, value, np.where(np.any(ratios == math.inf, axis=1), math.inf, math.nan))


def focus_ratios(by_index: Mapping[tuple[str, str, str], Mapping[int, float]], board_best: Mapping[tuple[str, str], str | None],
                 controller: str, trajectories: Sequence[str], cells: Sequence[str]) -> list[FocusRatio]:
    """``FocusRatio`` of ``controller`` per (trajectory, cell) and per cell, from each group's RMSE by seed index
    (NaN: diverged)."""
    rng = np.random.default_rng(_BOOTSTRAP_SEED)
    out: list[FocusRatio] = []
    for c in cells:
        per_cell: list[tuple[np.ndarray, np.ndarray]] = []
        for t in trajectories:
            top = board_best.get((t, c))
            if top is None:
                continue
            mine, theirs = by_index.get((controller, t, c), {}), by_index.get((top, t, c), {})
            shared = sorted(set(mine) & set(theirs))
            own = np.array([mine[i] for i in shared], dtype=float)
            best = np.array([theirs[i] for i in shared], dtype=float)
            per_cell.append((own, best))
            ratio = float(_median_ratios(own[None, :], best[None, :])[0])
            if len(shared) > 1:
                draws = rng.integers(0, len(shared), size=(BOOTSTRAP_RESAMPLES, len(shared)))
                boot = _median_ratios(own[draws], best[draws])
                low, high = (float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5)))
            else:
                low = high = ratio
            out.append(FocusRatio(controller, top, t, c, ratio, low, high, len(shared),
                                  int(np.sum(~np.isfinite(own)))))
        if per_cell:
            ratio = float(_geomeans(np.array([[float(_median_ratios(o[None, :], b[None, :])[0])
                                               for o, b in per_cell]]))[0])
            if any(len(o) > 1 for o, _ in per_cell):
                # The draws in the order the resamples take them (resample by resample, trajectory by
                # trajectory: the generator's stream), then every resample's ratios at once.
                picks = [[rng.integers(0, len(o), size=len(o)) for o, _ in per_cell]
                         for _ in range(BOOTSTRAP_RESAMPLES)]
                ratios = np.column_stack([
                    _median_ratios(o[np.array([p[k] for p in picks])], b[np.array([p[k] for p in picks])])
                    for k, (o, b) in enumerate(per_cell)])
                boot = _geomeans(ratios)
                low, high = float(np.percentile(boot, 2.5)), float(np.percentile(boot, 97.5))
            else:
                low = high = ratio
            out.append(FocusRatio(controller, None, "all", c, ratio, low, high, sum(len(o) for o, _ in per_cell),
                                  sum(int(np.sum(~np.isfinite(o))) for o, _ in per_cell)))
    return out


def best_of(groups: Sequence[GroupStats]) -> GroupStats | None:
    """The best of one (trajectory, cell)'s groups: among those with the lowest divergence rate there (none
    diverged, wherever some controller completed every flight it flew), the lowest median 3-D RMSE; a tie goes
    to the first name. None when no controller completed a flight there.

    A controller that diverged on some seeds may still have a lower median over its completed flights than the
    best: its ratio is then below 1, and its divergences count first in the ranking.
    """
    candidates = [g for g in groups if g.completed]
    if not candidates:
        return None
    fewest = min(g.divergence_rate for g in candidates)
    return min((g for g in candidates if g.divergence_rate == fewest), key=lambda g: (g.median_m, g.controller))


def leaderboard(rows: Sequence[Mapping[str, Any]], benchmark: Matrix) -> Leaderboard:
    """The leaderboard of a benchmark's stored rows (``read_rows``); a pure function of the rows.

    Ranking rule: fewer divergences first (the divergence rate over every flown run of the controller),
    then the lower score: the median, over every (trajectory, cell), of the controller's ratio there, its
    median 3-D RMSE divided by the best controller's (``best_of``; infinite where it completed no run, left
    out where no controller completed one); then the name.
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
    best: dict[tuple[str, str], str | None] = {}
    ratios: dict[tuple[str, str, str], float] = {}
    for t in benchmark.trajectories:
        for c in benchmark.cells:
            top = best_of([groups[(k, t.name, c.name)] for k in benchmark.controllers])
            best[(t.name, c.name)] = top.controller if top is not None else None
            for k in benchmark.controllers:
                mine = groups[(k, t.name, c.name)].median_m
                ratios[(k, t.name, c.name)] = (math.nan if top is None or not top.median_m > 0 else
                                               mine / top.median_m if math.isfinite(mine) else math.inf)
    stats = []
    for controller in benchmark.controllers:
        mine = [g for (k, _, _), g in groups.items() if k == controller]
        runs, diverged, errors = (sum(g.runs for g in mine), sum(g.diverged for g in mine),
                                  sum(g.errors for g in mine))
        scores = [r for (k, _, _), r in ratios.items() if k == controller and not math.isnan(r)]
        flown = runs - errors
        stats.append(ControllerStats(controller, runs, diverged, errors, diverged / flown if flown else math.nan,
                                     wilson(diverged, flown).high, float(np.median(scores)) if scores
                                     else math.nan, 0))
    order = sorted(stats, key=lambda s: (_nan_last(s.divergence_rate), _nan_last(s.score), s.controller))
    ranked = [replace(s, rank=i + 1) for i, s in enumerate(order)]
    comparisons = [_compare(by_group, fuzzy, pd, t.name, c.name, names[(t.name, c.name)])
                   for fuzzy, pd in critic_pairs(benchmark.controllers)
                   for t in benchmark.trajectories for c in benchmark.cells]
    focus: list[FocusRatio] = []
    headline = next((k for k in FOCUS_CONTROLLERS if k in benchmark.controllers), None)
    if headline is not None:
        by_index = {(k, t.name, c.name): {r["index"]: (r["rmse_3d_m"] if r["status"] == Outcome.COMPLETED.value
                                                       else math.nan)
                                          for r in by_group.get((k, names[(t.name, c.name)]), [])
                                          if r["status"] != "error"}
                    for k in benchmark.controllers for t in benchmark.trajectories for c in benchmark.cells}
        focus = focus_ratios(by_index, best, headline, [t.name for t in benchmark.trajectories],
                             [c.name for c in benchmark.cells])
    return Leaderboard(ranked, groups, best, ratios, comparisons, recorded=len(rows),
                       expected=len(benchmark.campaign().specs()), focus=focus)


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
_GEOMETRIC_FEEDFORWARD = "reference velocity, acceleration and jerk (Lee et al. 2010; jerk as W_d)"
#: Steady height error of the geometric law under an unknown +25 % mass, 0.25 m g / k_x, m (k_x of
#: GeometricGains.pole_placement and .for_delay for Table 1's vehicle at T = 10 ms: 1.000 and 0.0571 N/m).
_INSTANT_SAG_M, _DELAY_SAG_M = 0.098, 1.72


def _no_integral(sag_m: float) -> str:
    return (f"No integral action: under an unknown +25 % mass it hovers {sag_m:.2g} m low (0.25 m g / k_x), and "
            f"the mismatch cells' RMSE carries such an offset")


#: Per flyer: (reference feed-forward, how its gains were chosen), as the controllers' docs state them.
#: The ACNFC rows are derived from their cascade options (``controller_notes``); another controller adds
#: its own line here.
CONTROLLER_NOTES: dict[str, tuple[str, str]] = {
    "pid": ("reference velocity in the D term; no acceleration feed-forward (docs/baselines.md)",
            "discrete pole placement on the hover model for 45 deg of phase margin at 2 periods of delay "
            "(docs/robust.md); not tuned on a trajectory"),
    "geometric-instant": (_GEOMETRIC_FEEDFORWARD,
                          "the textbook design for a loop without delay: pole placement of the law's hover "
                          "linearisation at 6 and 30 rad/s (GeometricGains.pole_placement, docs/baselines.md); "
                          "not tuned on a trajectory. " + _no_integral(_INSTANT_SAG_M)),
    "geometric-delay": (_GEOMETRIC_FEEDFORWARD,
                        "the shipped design: the same pole placement at the fastest poles with 45 deg of phase "
                        "margin at 2 periods of delay (GeometricGains.for_delay, docs/robust.md); not tuned on a "
                        "trajectory. " + _no_integral(_DELAY_SAG_M)),
    "geometric": (_GEOMETRIC_FEEDFORWARD,
                  "geometric-delay under its short name: pole placement of the law's hover linearisation for 45 deg "
                  "at 2 periods of delay (docs/robust.md); not tuned on a trajectory. " + _no_integral(_DELAY_SAG_M)),
    "mpc": ("the reference's position, velocity and acceleration, extrapolated over the 0.2 s horizon; "
            "U1 trim m (g + a_z)", "Bryson's rule weights, DARE terminal cost, the 2 commands in transit and a "
                                   "30 ms rotor lag in its model (docs/robust.md); not tuned on a trajectory. "
                                   "No integral action or disturbance estimate: a mass error or steady drag "
                                   "leaves a steady position error"),
    "l1": ("as geometric (velocity, acceleration, jerk)",
           "the geometric law with its delay-design gains (45 deg at 2 periods) plus L1 adaptation (A_s = -1/s, "
           "30 rad/s filters; docs/baselines.md); not tuned on a trajectory"),
    "indi": ("reference acceleration and jerk (Tal and Karaman)",
             "the geometric delay-design poles (45 deg at 2 periods) per unit mass and inertia, accelerations "
             "differenced and filtered at 30 rad/s (docs/baselines.md); not tuned on a trajectory"),
    "rl": ("through its observation (reference velocity and acceleration in the body frame)",
           "PPO, 4.5 M steps on hovers, circles, spirals (catch-ups from rest included), figure-eights and legs "
           "under realism effects drawn per episode, in ranges that span the development cells (docs/rl.md); "
           "checkpoint chosen on validation spirals under drawn effects, on seeds apart from the benchmark's, "
           "but its training and checkpoint tasks include the development set's circle and spiral shapes, "
           "which the test set's trajectories do not repeat"),
}
_ACNFC_TUNING = {
    "reproduction": "the paper's Tables 2-7; open choices chosen to match Tables 8-10 on the spiral "
                    "(docs/reproduction.md)",
    "literal": "the paper's Tables 2-7 read literally (docs/reproduction.md)",
    "robust": "the reproduction with attitude networks in angular acceleration (docs/acnfc.md)",
}


def _tuned_provenance(flyer: str) -> Mapping[str, Any] | None:
    """The provenance of a tuned flyer's file (``<law>-tuned``, ``acnfc-<critic>-tuned``); None for another."""
    name, critic, variant = parse_flyer_variant(flyer)
    if name in TUNED:
        from acnfc.baselines.designs import read_design_file, tuned_path

        return read_design_file(tuned_path(law_of(name))).provenance
    if name == "acnfc" and variant is not None and variant.split(ABLATION)[0] == TUNED_VARIANT:
        from acnfc.critic_file import read_critic_file, tuned_critic_path

        return read_critic_file(tuned_critic_path(critic)).provenance
    return None


def controller_compute(flyer: str) -> str:
    """How much search or training a flyer's design got, for the leaderboard: trials x flight-seconds of a tuned
    file (its provenance), training steps of the RL policy, none for a design made without flying."""
    provenance = _tuned_provenance(flyer)
    if provenance is not None:
        trials, flights = provenance.get("finished_trials"), len(provenance.get("training", ()))
        horizon = float(provenance.get("training_horizon_s", math.nan))
        return (f"{trials} trials ({provenance.get('sampler')}, split {provenance.get('split')}) x {flights} "
                f"training flights x {horizon:g} s = {trials * flights * horizon:,.0f} flight-s at most (pruned "
                f"trials stop early)")
    name, _, variant = parse_flyer_variant(flyer)
    if name == "rl":
        from acnfc.baselines.rl import MlpPolicy

        meta = MlpPolicy.load().provenance
        return (f"{meta.get('steps', 0):,} training steps of {meta.get('settings', {}).get('episode_duration', '?')} s "
                f"episodes, {meta.get('cpu_s', math.nan):,.0f} CPU-s (trained, not tuned)")
    if name == "acnfc" and variant is not None:
        return "none searched: a hand design, made and checked on development flights"
    return "none: a design from the law's model, no flight searched"


def acnfc_feedforward(options: Any) -> str:
    """The reference feed-forward a cascade's options give, in words (the leaderboard's and the tuning report's
    column), with the disturbance observers whose estimates it takes off. ``options``: a ``CascadeOptions``, or
    anything with its field names (a study's recorded preset)."""
    # The faster constants act only with the delay test, which needs the moment observer (ACNFCCascade.__init__).
    tested = getattr(options, "undelayed_moment_observer", None) is not None \
        and getattr(options, "moment_observer", None) is not None

    def faster(flag: str, axes: str) -> str:
        value = getattr(options, flag, None)
        return "" if value is None or not tested else f"; {value:g} s{axes} while the controls act without delay"
    observers = [f"{label} ({value:g} s{faster(fast, axes)})" for flag, fast, axes, label in (
        ("acceleration_observer", "undelayed_acceleration_observer", "", "an acceleration disturbance observer"),
        ("moment_observer", "undelayed_moment_observer", " for roll and pitch",
         "an angular-acceleration disturbance observer on U2..U4"))
        if (value := getattr(options, flag, None)) is not None]
    text = _reference_feedforward(options)
    return text + ("; " + " and ".join(observers) if observers else "")


def _reference_feedforward(options: Any) -> str:
    if not getattr(options, "reference_feedforward", False):
        return "none: the paper's loops have none"
    if not (getattr(options, "jerk_feedforward", False)
            and PositionOutput(getattr(options, "position_output", PositionOutput.ANGLE)) is PositionOutput.ANGLE):
        return "reference acceleration (CascadeOptions.reference_feedforward)"  # the law uses the jerk only then
    extras = [text for flag, text in (("drag_feedforward", "Eq. 4's drag at the reference velocity"),
                                      ("exact_tilt", "the exact tilt of Eq. 3"),
                                      ("tilt_acceleration_feedforward", "the tilt reference's angular acceleration"),
                                      ("body_feedforward", "in the body frame with Eq. 5's coupling"),
                                      ("rejoin", "a re-join model for starts off the reference"))
              if getattr(options, flag, False)]
    return ("reference acceleration and jerk (CascadeOptions.reference_feedforward, .jerk_feedforward)"
            + ("; " + ", ".join(extras) if extras else ""))


def controller_notes(flyer: str) -> tuple[str, str]:
    """(reference feed-forward, tuning) of a flyer, for the leaderboard's table."""
    if flyer in CONTROLLER_NOTES:
        return CONTROLLER_NOTES[flyer]
    provenance = _tuned_provenance(flyer)
    name, critic, variant = parse_flyer_variant(flyer)
    if provenance is not None and name != "acnfc":
        base = law_of(name)
        return (controller_notes("geometric-delay" if base == "geometric" else base)[0],
                f"tuned: the best of a {provenance.get('sampler')} study ({provenance.get('study')}) over the law's "
                f"design space (acnfc/baselines/designs.py), started at its shipped design, on the equal-effort "
                f"training flights; controllers/{name}.toml")
    if name != "acnfc":
        return "not stated (add it to sims.experiments.leaderboard.CONTROLLER_NOTES)", "not stated"
    variant = variant or "reproduction"
    feedforward = acnfc_feedforward(variant_options(variant))
    preset, *ablated = variant.split(ABLATION)
    if preset == TUNED_VARIANT and provenance is not None:
        tuning = (f"tuned critic: the best of a {provenance.get('sampler')} study ({provenance.get('study')}) over "
                  f"the critic's gains in the flight preset, started at the paper's critic, on the same training "
                  f"flights as the tuned baselines; critics/{critic.value}-tuned.toml")
    else:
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


def _diverged(g: GroupStats) -> str:
    return f" ({g.diverged}/{g.runs - g.errors} d)" if g.diverged else ""


#: What the page says of the flights' base and of where its trajectories and seeds come from.
BASE_TEXT = ("Every cell adds its settings to the plain flight, started at rest: `nominal` has no disturbance at "
             "all, `roll-moment` adds the paper's Table 9 white-noise roll moment (std 1.1e-3 N m) and nothing "
             "else. Where a cell draws nothing at random (nominal, delay, lag, the fixed mismatch corners), its "
             "seeds fly the same flight.")
DEVELOPMENT_TEXT = ("These are development-set flights: the trajectories, cells and seeds on which the designs "
                    "and presets were made and chosen, not a held-out test.")
TEST_TEXT = ("These are test-set flights: trajectories, effect levels and seeds that no tuning, training, checkpoint "
             "choice or design decision has used (docs/testset.md lists, per controller, what its design saw); the set "
             "is flown for a release only, and design changes are judged on the development set.")
RULE_TEXT = ("The best controller of a (trajectory, cell) is, among the controllers with the lowest divergence "
             "rate there (in the usual case, those that diverged on none of its seeds), the one with the lowest "
             "median 3-D RMSE over its completed flights (a tie goes to the first name). A controller's ratio "
             "there is its median 3-D RMSE over the best one's: 1.00 is the best, below 1 a controller that "
             "tracked closer on the flights it completed but diverged on others, inf one that completed none.")


def leaderboard_markdown(board: Leaderboard, benchmark: Matrix, *, command: str, heatmap: str | None,
                         preamble: Sequence[str] = (), held_out: bool = False) -> str:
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
    lines += [TEST_TEXT if held_out else DEVELOPMENT_TEXT, "", "## Ranking", "",
              "Rule: the lower divergence rate over all the controller's flights first; then the lower score, the "
              "median over every (trajectory, cell) of the controller's ratio to the best controller there "
              "(below; inf where it completed no flight); then the name. The divergence bound is the upper end of "
              "the Wilson 95 % score interval.", "",
              *table(["rank", "controller", "flights", "diverged", "divergence rate", "Wilson 95 % upper", "errors",
                      "score"],
                     ([s.rank, s.controller, s.runs - s.errors, s.diverged, _pct(s.divergence_rate),
                       _pct(s.wilson_upper), s.errors, _ratio(s.score)] for s in board.controllers))]
    if board.focus:
        headline = board.focus[0].controller
        lines += ["", f"## {headline} against the best controller, per cell", "",
                  f"Its median 3-D RMSE over the best controller's (the rule below) in each (trajectory, cell), and "
                  f"per cell the geometric mean over the trajectories; 95 % percentile bootstrap intervals over the "
                  f"seed indices ({BOOTSTRAP_RESAMPLES} resamples, both controllers on the same indices). A cell "
                  f"that draws nothing from the seed is flown once: its ratio is exact.", "",
                  *table(["cell", "trajectory", "best there", "ratio [95 % CI]", "flights", f"{headline} diverged"],
                         ([f.cell, f.trajectory, f.best or "-",
                           f"{_ratio(f.ratio)} [{_ratio(f.low)}, {_ratio(f.high)}]" if f.flights > 1 or
                           f.trajectory == "all" else _ratio(f.ratio), f.flights, f.diverged]
                          for f in board.focus))]
    lines += ["", "## The best controller per trajectory and cell", "", RULE_TEXT, "",
              "Each entry: the best controller and its median 3-D RMSE (m).", "",
              *table(["cell", *trajectories],
                     ([c, *(_best_entry(board, t, c) for t in trajectories)] for c in cells))]
    lines += ["", "## 3-D RMSE ratio to the best controller, per trajectory and cell", "",
              "The controller's median 3-D RMSE over the best one's in the same (trajectory, cell); `d/n d`: "
              "flights diverged there."]
    for t in trajectories:
        lines += ["", f"### {t}", "",
                  *table(["controller", *cells],
                         ([s.controller, *(_ratio(board.ratios[(s.controller, t, c)])
                                           + _diverged(board.groups[(s.controller, t, c)]) for c in cells)]
                          for s in board.controllers))]
    lines += ["", "## Who has reference feed-forward, how each was tuned, and the compute its design got", "",
              *table(["controller", "reference feed-forward", "gains / tuning", "compute"],
                     ([flyer, *controller_notes(flyer), controller_compute(flyer)] for flyer in benchmark.controllers))]
    lines += ["", "## What is flown", "",
              *table(["trajectory", "flight (s)", "what"],
                     ([t.name, f"{benchmark.duration_of(t):g}", t.description] for t in benchmark.trajectories)),
              "",
              *table(["cell", "settings", "what"],
                     ([c.name, ", ".join(f"`{k} = {json.dumps(v)}`" for k, v in c.settings.items()) or "none",
                       c.description] for c in benchmark.cells))]
    lines += ["", BASE_TEXT]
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
                entries.append(f"{_m(g.median_m)} / {_m(g.p90_m)}{_diverged(g)}")
            rows.append([s.controller, *entries])
        lines += ["", f"### {t}", "", *table(["controller", *cells], rows)]
    return "\n".join(lines) + "\n"


def _best_entry(board: Leaderboard, trajectory: str, cell: str) -> str:
    best = board.best[(trajectory, cell)]
    if best is None:
        return "none completed"
    return f"{best} {_m(board.groups[(best, trajectory, cell)].median_m)}" + _diverged(
        board.groups[(best, trajectory, cell)])


def write_heatmap(board: Leaderboard, benchmark: Matrix, path: Path) -> Path:
    """Controller x cell heat map (PNG): colour the geometric mean over trajectories of the ratio to the best
    controller (``best_of``; log scale), annotated with it and the divergence rate."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    controllers = [s.controller for s in board.controllers]
    cells, trajectories = [c.name for c in benchmark.cells], [t.name for t in benchmark.trajectories]
    pairs = [[board.ratio_to_best(k, c, trajectories) for c in cells] for k in controllers]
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
    fig.colorbar(image, ax=ax, label="median 3-D RMSE / the best's")
    ax.set_title(f"median 3-D RMSE ratio to the best controller per (trajectory, cell), geometric mean over "
                 f"{len(trajectories)} trajectories, and divergence rate\n*: over the trajectories where it "
                 f"completed flights; grey: none", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


