"""Campaign runs: their seeds, ``RunSpec``, ``Campaign``, flying one run and the columns of its row."""

from __future__ import annotations

import hashlib
import multiprocessing
import os
import socket
import time
import traceback
from dataclasses import dataclass

import numpy as np

from sims.flight.metrics import rmse, summary as flight_summary
from sims.experiments.scenarios import FUZZY, PD, PRESETS, ScenarioSpec, parse_flyer
from sims.flight.run import PlantCache, run_flight

AXES = ("x", "y", "z")


def run_seed(campaign_seed: int, index: int, scenario: str) -> int:
    """The seed of run ``index`` of ``scenario``: the same for every controller, independent of the worker."""
    name = int.from_bytes(hashlib.sha256(scenario.encode()).digest()[:8], "little")
    low, high = np.random.SeedSequence([campaign_seed, index, name]).generate_state(2, np.uint32)
    return int(low) | (int(high) & 0x7FFFFFFF) << 32  # 63 bits: fits Parquet's int64


@dataclass(frozen=True)
class RunSpec:
    """One flight of a campaign (picklable: this is what a worker receives)."""

    scenario: ScenarioSpec
    flyer: str
    index: int  # 0 .. runs - 1
    seed: int

    @property
    def run_id(self) -> str:
        """The run's key in the journal: ``scenario|flyer|index``."""
        return f"{self.scenario.name}|{self.flyer}|{self.index}"


@dataclass(frozen=True)
class Campaign:
    """Which runs make a campaign: every scenario x flyer x seed index."""

    scenarios: tuple[ScenarioSpec, ...] = (PRESETS["paper-disturbed"],)
    flyers: tuple[str, ...] = (FUZZY, PD)
    runs: int = 100  # seeds per (scenario, flyer)
    seed: int = 0  # campaign seed
    #: scenarios flown at seed index 0 only: those that draw nothing from the seed
    #: (``sims.flight.run.draws_from_seed``), whose every seed would fly the same flight again
    single: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not self.scenarios:
            raise ValueError("a campaign needs at least one scenario")
        if not self.flyers:
            raise ValueError("a campaign needs at least one controller")
        for flyer in self.flyers:
            parse_flyer(flyer)
        for what, items in (("scenario", [s.name for s in self.scenarios]), ("controller", list(self.flyers))):
            repeated = sorted({item for item in items if items.count(item) > 1})
            if repeated:
                raise ValueError(f"{what} listed twice: {', '.join(repeated)}")
        if self.runs < 1:
            raise ValueError(f"runs must be >= 1, got {self.runs}")
        if self.seed < 0:
            raise ValueError(f"campaign seed must be >= 0, got {self.seed}")
        unknown = sorted(set(self.single) - {s.name for s in self.scenarios})
        if unknown:
            raise ValueError(f"single-run scenarios {', '.join(unknown)} are not scenarios of the campaign")

    def specs(self) -> list[RunSpec]:
        """Every run, seed index first: an interrupted campaign has whole pairs of critics on the same seeds."""
        single = set(self.single)
        return [RunSpec(scenario, flyer, index, run_seed(self.seed, index, scenario.name))
                for index in range(self.runs) for scenario in self.scenarios for flyer in self.flyers
                if index == 0 or scenario.name not in single]

    def definition(self) -> dict:
        """What must match for ``--resume`` (everything but the number of runs, which may grow)."""
        out = {"campaign_seed": self.seed, "flyers": list(self.flyers),
               "scenarios": [{"name": scenario.name, **scenario.columns()} for scenario in self.scenarios]}
        if self.single:  # absent otherwise: the definitions of campaigns before it still match
            out["single"] = sorted(self.single)
        return out


#: A pool worker's plants: it flies many runs, and rebuilding the plant for each costs a tenth of a flight.
_PLANTS = PlantCache()


def fly_run(spec: RunSpec) -> dict:
    """Flies one run and returns its row; never raises: an exception is recorded with status ``error``."""
    began = time.perf_counter()
    row = _row_head(spec)
    try:
        config = spec.scenario.config(spec.flyer, spec.seed)
        # A pool worker (a child process) flies run after run: it keeps its plants. In the campaign's own
        # process (jobs=1) each run gets a fresh plant, as any other caller of run_flight.
        result = (run_flight(config, plants=_PLANTS) if multiprocessing.parent_process() is not None
                  else run_flight(config))
    except Exception as error:  # noqa: BLE001 - a campaign records the error and goes on
        row.update(status="error", message=f"{type(error).__name__}: {error}", error=traceback.format_exc())
    else:
        data = flight_summary(result)
        errors = rmse(result)
        row.update(status=result.outcome.value, message=result.message, diverged_at_s=result.diverged_at,
                   flown_s=result.flown_duration)
        for i, axis in enumerate(AXES):
            row[f"rmse_{axis}_m"] = float(errors[i])
            row[f"max_abs_error_{axis}_m"] = data["max_abs_error_m"][axis]
        row["rotor_saturation_s"] = data["rotor_saturation_time_s"]
        row["rmse_3d_m"] = data["rmse_3d_m"]
        row["controller_us_per_step"] = result.timing["controller_us_per_step"]
        row["mass_error_drawn"] = result.info.get("drawn.mass_error")
        row["inertia_error_drawn"] = result.info.get("drawn.inertia_error")
    row["wall_s"] = time.perf_counter() - began
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return row


def _row_head(spec: RunSpec) -> dict:
    controller, critic = parse_flyer(spec.flyer)
    row: dict = dict.fromkeys(_HEAD_COLUMNS)
    row.update(run_id=spec.run_id, scenario=spec.scenario.name, flyer=spec.flyer, controller=controller,
               critic=critic.value if critic else None, index=spec.index, seed=spec.seed)
    row.update({column: None for column in _METRIC_COLUMNS})
    return row


def error_row(spec: RunSpec, message: str) -> dict:
    """The row of a run that could not report itself (its worker died)."""
    row = _row_head(spec)
    row.update(status="error", message=message, error=message, worker=None, wall_s=None)
    return row


_HEAD_COLUMNS = ("run_id", "scenario", "flyer", "controller", "critic", "index", "seed", "status", "message",
                 "error")
_METRIC_COLUMNS = ("diverged_at_s", "flown_s", *(f"rmse_{a}_m" for a in AXES), "rmse_3d_m",
                   *(f"max_abs_error_{a}_m" for a in AXES), "rotor_saturation_s", "controller_us_per_step",
                   "mass_error_drawn", "inertia_error_drawn")
#: Columns that do not depend on where or how fast a run was flown (the backends must agree on these).
RESULT_COLUMNS = ("run_id", "scenario", "flyer", "controller", "critic", "index", "seed", "status", "message",
                  *(c for c in _METRIC_COLUMNS if c != "controller_us_per_step"))
