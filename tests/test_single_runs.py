"""A scenario that draws nothing from its seed is flown once: ``draws_from_seed`` checked against real flights.

Every registry cell and every test-set cell is flown under two seeds; where ``draws_from_seed`` says the flight
draws nothing, the two flights must be identical bit for bit (so flying one stands for all), and where it says
they draw, they must differ (else the campaign would fly 30 copies of one flight and call them a sample).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from sims.config.options import unflatten
from sims.config.tree import BaselineController, FlightConfig
from sims.experiments import benchsets, cells
from sims.experiments.benchmark import BASE, Benchmark
from sims.experiments.runs import Campaign
from acnfc.baselines import Baseline
from sims.flight.run import draws_from_seed, run_flight

_SHORT = {"trajectory": "circle", "duration": 1.5}


def _cases() -> list[tuple[str, FlightConfig]]:
    out = [(f"registry/{name}", cells.flight_of(name)) for name in cells.REGISTRY]
    out += [(f"test-set/{c.name}", unflatten({**c.settings}, FlightConfig, base=BASE))
            for c in benchsets.read_test_set().cells]
    return out


@pytest.mark.parametrize("name,config", _cases(), ids=[n for n, _ in _cases()])
def test_draws_from_seed_says_whether_two_seeds_fly_different_flights(name, config):
    config = replace(unflatten(_SHORT, FlightConfig, base=config), controller=BaselineController(Baseline.GEOMETRIC))
    a, b = run_flight(replace(config, seed=11)), run_flight(replace(config, seed=12))
    same = np.array_equal(a.state, b.state) and np.array_equal(a.controls, b.controls)
    assert same == (not draws_from_seed(config)), name


def test_the_benchmark_flies_a_seedless_scenario_once_and_every_other_on_every_seed():
    bench = Benchmark(controllers=("pid",), cells=cells.cells_named(("nominal", "noise", "delay-1")), seeds=4,
                      trajectories=Benchmark().trajectories[:1])
    campaign = bench.campaign()
    counts = {}
    for spec in campaign.specs():
        counts[spec.scenario.name] = counts.get(spec.scenario.name, 0) + 1
    assert counts == {"spiral/nominal": 1, "spiral/noise": 4, "spiral/delay-1": 1}
    assert campaign.definition()["single"] == ["spiral/delay-1", "spiral/nominal"]
    # one seed: nothing is single, and the definition stays the form campaigns had before single runs
    assert "single" not in replace(bench, seeds=1).campaign().definition()


def test_a_single_run_scenario_must_be_a_scenario_of_the_campaign():
    campaign = Benchmark(controllers=("pid",), seeds=2).campaign()
    with pytest.raises(ValueError, match="not scenarios of the campaign"):
        Campaign(campaign.scenarios, campaign.flyers, runs=2, single=("no-such",))
