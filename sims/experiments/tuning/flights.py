"""The study's flights as data: trajectories x effect cells x seeds, split into training and validation.

A ``FlightSet`` is the product of named trajectories, named effect cells (what ``Realism`` and
``PlantOptions`` add) and seeds, at one duration. A ``Split`` holds the training set (flown inside the
objective) and the validation set (flown only for the reported best candidates); its trajectories, cells
and seeds are pairwise disjoint, so the validation numbers measure generalisation, not memory. The split is
part of a study's definition, which names it and records its digest (``Split.digest``): the flights are
rebuilt from this code when a study is read, and a changed split is detected rather than flown or reported.

``SPLITS`` names every split a study can be defined with (``--split``): ``smooth-starts-fresh``
(``DEFAULT_SPLIT``, a new study's default), ``smooth-starts-401`` (the scaling-space studies'),
``smooth-starts-501`` (the slope- and gain-space TPE studies'), ``smooth-starts-601`` (the committed CMA-ES
studies'), ``smooth-starts-701`` (the pooled selection's confirmatory validation) and ``smooth-starts`` (the
critic-only studies'), all with the same training flights validated on different seeds; ``spiral-catch-up``
(the first flight-preset studies'); each kept so that its studies' folders still load and report. ``QUICK_SPLIT``
is the ``--quick`` one (two short flights each).
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field, replace
from typing import Any

from sims.config.tree import FlightConfig
from sims.config.options import flatten
from sims.experiments.cells import realism_and_plant
from sims.plant import PlantOptions
from sims.effects.realism import Realism
from sims.trajectory import Circle, FigureEight, Helix, Spiral, Waypoints

__all__ = ["DEFAULT_SPLIT", "EffectCell", "FlightSet", "QUICK_SPLIT", "SMOOTH_STARTS_SPLIT", "SPLITS",
           "SPIRAL_CATCH_UP_SPLIT", "Split", "TRAINING_CELLS", "TrainingFlight", "VALIDATION_CELLS", "flights_digest"]


@dataclass(frozen=True)
class EffectCell:
    """One cell of effects: what the realism layer and the plant add to a flight.

    Attributes:
        name: the cell's label in tables (unique within a split).
        realism: sensor noise, delay, model error, wind.
        plant: the plant's options (rotor lag, drag, ...).
    """

    name: str
    realism: Realism = field(default_factory=Realism)
    plant: PlantOptions = field(default_factory=PlantOptions)

    def __post_init__(self) -> None:
        if not self.name or "/" in self.name:
            raise ValueError(f"EffectCell.name must be a non-empty label without '/', got {self.name!r}")
        if not isinstance(self.realism, Realism) or not isinstance(self.plant, PlantOptions):
            raise ValueError(f"EffectCell {self.name}: realism must be a Realism and plant a PlantOptions")

    @classmethod
    def named(cls, name: str) -> EffectCell:
        """The registry cell ``name`` (``sims.experiments.cells``) as an effect cell of the same name.

        Raises:
          ValueError: an unknown name, or a cell setting more than the realism layer and the plant (a fault, a
            disturbance: a training flight carries neither).
        """
        return cls(name, *realism_and_plant(name, "a tuning split's effect cell"))


@dataclass(frozen=True)
class TrainingFlight:
    """One flight of a set: its label (trajectory/cell/seed) and its configuration (controller to be set)."""

    label: str
    config: FlightConfig


@dataclass(frozen=True)
class FlightSet:
    """trajectories x cells x seeds, each flown for ``duration`` s, starting at rest.

    Attributes:
        trajectories: (name, trajectory) pairs, names unique.
        cells: the effect cells.
        seeds: the seeds (each flight's random draws: gusts, model-error spreads).
        duration: s, of every flight.
        smooth_start: s of ``FlightConfig.smooth_start`` for every flight (None: FlightConfig's default, which
            is none for Eq. 20's spiral, 2 s for the others).
    """

    trajectories: tuple[tuple[str, Any], ...]
    cells: tuple[EffectCell, ...]
    seeds: tuple[int, ...]
    duration: float  # s
    smooth_start: float | None = None  # s

    def __post_init__(self) -> None:
        for what, names in (("trajectory", [n for n, _ in self.trajectories]), ("cell", [c.name for c in self.cells])):
            if not names or len(set(names)) != len(names):
                raise ValueError(f"FlightSet needs at least one {what} and unique {what} names, got {names}")
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise ValueError(f"FlightSet needs unique seeds, got {self.seeds}")
        if not self.duration > 0.0:
            raise ValueError(f"FlightSet.duration must be > 0 s, got {self.duration!r}")

    def flights(self, controller: Any = None) -> list[TrainingFlight]:
        """Every flight, trajectory-major then cell then seed; ``controller`` set when given."""
        out = []
        for name, trajectory in self.trajectories:
            for cell in self.cells:
                for seed in self.seeds:
                    config = FlightConfig(trajectory=trajectory, realism=cell.realism, plant=cell.plant,
                                          duration=self.duration, seed=seed, smooth_start=self.smooth_start)
                    if controller is not None:
                        config = replace(config, controller=controller)
                    out.append(TrainingFlight(f"{name}/{cell.name}/seed{seed}", config))
        return out

    def __len__(self) -> int:
        return len(self.trajectories) * len(self.cells) * len(self.seeds)

    def summary(self) -> dict:
        """JSON-ready: the names, seeds, duration and number of flights (what a reader of a definition wants)."""
        return {"trajectories": [n for n, _ in self.trajectories], "cells": [c.name for c in self.cells],
                "seeds": list(self.seeds), "duration_s": self.duration, "smooth_start_s": self.smooth_start,
                "n_flights": len(self)}

    def describe(self) -> dict:
        """JSON-ready: names, seeds, duration and every flight's flat configuration (``sims.config.options.flatten``)."""
        return {"trajectories": [n for n, _ in self.trajectories], "cells": [c.name for c in self.cells],
                "seeds": list(self.seeds), "duration_s": self.duration, "smooth_start_s": self.smooth_start,
                "flights": {f.label: flatten(f.config) for f in self.flights()}}


@dataclass(frozen=True)
class Split:
    """The training and validation sets of a study: disjoint trajectories, cells and seeds."""

    training: FlightSet
    validation: FlightSet

    def __post_init__(self) -> None:
        t, v = self.training, self.validation
        for what, a, b in (("trajectories", {n for n, _ in t.trajectories}, {n for n, _ in v.trajectories}),
                           ("effect cells", {c.name for c in t.cells}, {c.name for c in v.cells}),
                           ("seeds", set(t.seeds), set(v.seeds))):
            if a & b:
                raise ValueError(f"training and validation share {what} {sorted(a & b)}: validation must be "
                                 f"flights the study was not tuned on")

    @property
    def training_horizon_s(self) -> float:
        """The longest training flight, s: how long a tuned learning-rate schedule was flown (Eq. 18's eta)."""
        return float(self.training.duration)

    def describe(self) -> dict:
        """JSON-ready: both sets with every flight's flat configuration (the form of the first definition files)."""
        return {"training": self.training.describe(), "validation": self.validation.describe()}

    def digest(self) -> str:
        """``flights_digest`` of this split's flights as this code builds them."""
        cached = self.__dict__.get("_digest")
        if cached is None:  # ~0.2 s of flattening, and a report reads a definition per study folder
            cached = flights_digest({part: s["flights"] for part, s in self.describe().items()})
            object.__setattr__(self, "_digest", cached)  # frozen, so the flights cannot change after this
        return cached


def _flown(flat: dict) -> dict:
    """What ``flights_digest`` hashes of a flat flight configuration: all but the controller's keys."""
    # Every flight of a study is flown with its controller replaced (the candidate's critic in the study's
    # preset), so a changed controller default changes no flight a study flies and must not fail its digest.
    return {k: v for k, v in flat.items() if k != "controller" and not k.startswith("controller.")}


def flights_digest(flights: dict[str, dict[str, dict]]) -> str:
    """sha256 (hex) of the canonical JSON of ``{"training": {label: flat}, "validation": {label: flat}}``.

    The canonical JSON keeps each set's flights in their order (the order they are flown and pruned in), sorts
    the keys of each flat configuration and drops its controller keys (see ``_flown``): a definition file's
    stored flights (the first files' form) and the code's own give the same digest exactly when they agree on
    every flight's label, order and configuration outside the controller.
    """
    canonical = {part: [[label, _flown(flat)] for label, flat in flights[part].items()]
                 for part in ("training", "validation")}
    text = json.dumps(canonical, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


#: The registry cells (``sims.experiments.cells``, docs/cells.md) of every split's training and validation sets,
#: by the names the flights' labels carry (``<trajectory>/<cell>/seed<n>``).
# Chosen for the flight preset (which survives every benchmark cell: docs/benchmark/). Training and validation
# both hold actuator lag, control delay and sensor noise, at different magnitudes and in different combinations:
# the first study (reproduction preset) trained without any actuator lag and its tuned critic diverged on 2 of 24
# validation flights with a rotor lag (docs/tuning.md's history).
TRAINING_CELLS: tuple[str, ...] = ("nominal", "mass+15%+lag-10ms", "wind+light-gust+delay-1+half-noise")
VALIDATION_CELLS: tuple[str, ...] = ("mass-inertia-spread", "crosswind+moderate-gust", "rotor-lag-20ms+gust",
                                     "delay-2+noise")
_TRAIN_CELLS = tuple(EffectCell.named(name) for name in TRAINING_CELLS)
_VALIDATION_CELLS = tuple(EffectCell.named(name) for name in VALIDATION_CELLS)

#: The first flight-preset studies' split (studies/fuzzy-flight, studies/pd-flight): one training seed, and Eq.
#: 20's spiral with its 5.1 m/s catch-up from rest, whose three flights made 90 % of the objective
#: (0.51-0.54 m each against 0.02-0.05 m for a circle or figure-eight: trial 0, the paper critic), so the
#: study tuned mostly that transient.
SPIRAL_CATCH_UP_SPLIT = Split(
    training=FlightSet(
        trajectories=(("spiral", Spiral()), ("circle", Circle()), ("figure-eight", FigureEight())),
        cells=_TRAIN_CELLS, seeds=(0,), duration=20.0),
    validation=FlightSet(
        trajectories=(("helix", Helix(radius=3.0, angular_rate=1.0, climb_rate=0.3)), ("waypoints", Waypoints())),
        cells=_VALIDATION_CELLS, seeds=(101, 102, 103, 104), duration=20.0),
)

#: The critic-only studies' split (studies/fuzzy-smooth, studies/pd-smooth), defined before either was run:
#: every training trajectory smoothly started (the spiral too, so that no single transient dominates the
#: mean), three training seeds (the gusts, noise and spreads of one seed are a small sample), and a validation
#: set four times the first one's on fresh seeds (201-216: the first split's 101-104 had been looked at).
SMOOTH_STARTS_SPLIT = Split(
    training=FlightSet(
        trajectories=(("spiral", Spiral()), ("circle", Circle()), ("figure-eight", FigureEight())),
        cells=_TRAIN_CELLS, seeds=(0, 1, 2), duration=20.0, smooth_start=2.0),
    validation=FlightSet(
        trajectories=(("helix", Helix(radius=3.0, angular_rate=1.0, climb_rate=0.3)), ("waypoints", Waypoints())),
        cells=_VALIDATION_CELLS, seeds=tuple(range(201, 217)), duration=20.0),
)

QUICK_SPLIT = Split(
    training=FlightSet(trajectories=(("circle", Circle()),), cells=_TRAIN_CELLS[:2], seeds=(0,), duration=2.0),
    validation=FlightSet(trajectories=(("helix", Helix()),), cells=_VALIDATION_CELLS[:1], seeds=(101, 102),
                         duration=2.0),
)


def _validated_on(seeds: range) -> Split:
    """``SMOOTH_STARTS_SPLIT``'s training flights, validated on other seeds."""
    return Split(training=SMOOTH_STARTS_SPLIT.training,
                 validation=replace(SMOOTH_STARTS_SPLIT.validation, seeds=tuple(seeds)))


#: A new study's default split, the full-space studies' with the dead-zone and leakage (studies/fuzzy-fresh,
#: studies/pd-fresh): validated on seeds 301-316, a design made after the critic-only studies' validation on
#: seeds 201-216 had been seen; fresh seeds keep its validation unseen.
DEFAULT_SPLIT = _validated_on(range(301, 317))

#: The committed scaling-space studies' split (studies/fuzzy-scaling, studies/pd-scaling; the fuzzy critic's
#: 13 scaling dimensions, as the PD critic's), designed after the 301-316 validation had been seen.
SCALING_SPLIT = _validated_on(range(401, 417))

#: The slope-space studies' split (studies/fuzzy-slopes, studies/pd-slopes: both critics' slopes at zero error on
#: Table 3's scale), designed after the 401-416 validation had been seen.
SLOPES_SPLIT = _validated_on(range(501, 517))

#: The CMA-ES studies' split (studies/fuzzy-cmaes, studies/pd-cmaes), designed after the 501-516 validation of
#: the TPE studies had been seen (their repeats disagreed: the search's luck decided).
CMAES_SPLIT = _validated_on(range(601, 617))

#: The confirmatory test of the pooled selection (docs/tuning-pooled.md: ``python -m sims.experiments.tuning.report
#: --validation smooth-starts-701``), decided before any of its flights was flown; no study tunes on it.
CONFIRMATION_SPLIT = _validated_on(range(701, 717))

#: The equal-effort studies' split (``python -m sims.tune --controller NAME --split equal-effort``): every
#: controller, the ACNFC's critics and each baseline's design, tuned on the same training flights (the
#: smooth-starts ones, 20 s) and validated on flights three times as long (60 s) on fresh seeds (801-808), so
#: that a tuned parameter that only helps within the training horizon shows in its validation numbers.
EQUAL_EFFORT_SPLIT = Split(training=SMOOTH_STARTS_SPLIT.training,
                           validation=replace(SMOOTH_STARTS_SPLIT.validation, seeds=tuple(range(801, 809)),
                                              duration=60.0))

#: Every split by the name ``--split`` and a study's definition.json give it.
SPLITS: dict[str, Split] = {"smooth-starts-fresh": DEFAULT_SPLIT, "smooth-starts-401": SCALING_SPLIT,
                            "smooth-starts-501": SLOPES_SPLIT, "smooth-starts-601": CMAES_SPLIT,
                            "smooth-starts-701": CONFIRMATION_SPLIT, "equal-effort": EQUAL_EFFORT_SPLIT,
                            "smooth-starts": SMOOTH_STARTS_SPLIT,
                            "spiral-catch-up": SPIRAL_CATCH_UP_SPLIT, "quick": QUICK_SPLIT}
