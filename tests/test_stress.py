"""sims.stress: the bisection on synthetic success functions, resume replay on real flights, CLI errors."""

from __future__ import annotations

import json
import math

import pytest

from sims.cli import stress as cli
from sims.experiments.runs import fly_run
from sims.experiments.stress import (EFFECTS, PASS_RATE, Bisection, StressSpec, bisect, run_stress, split_flyer)


# ------------------------------------------------------------------------------------- the bisection
@pytest.mark.parametrize("threshold", [0.0, 0.013, 0.05, 0.0999, 0.1, 0.37, 0.999])
@pytest.mark.parametrize("resolution", [0.01, 0.03])
def test_bisection_brackets_the_threshold_within_the_resolution(threshold, resolution):
    tested = []

    def rate(m):
        tested.append(m)
        return 1.0 if m <= threshold else 0.0

    point = bisect(rate, 0.0, 1.0, resolution)
    steps = math.ceil(1.0 / resolution)
    assert point.passed is not None and point.failed is not None
    assert point.passed <= threshold < point.failed
    assert point.failed - point.passed <= resolution + 1e-12
    # Both ends, then one midpoint per halving of the grid: ceil(log2 n) evaluations at most.
    assert len(tested) <= 2 + math.ceil(math.log2(steps))
    assert len(set(tested)) == len(tested)  # no magnitude flown twice
    # Every tested magnitude is on the grid low + i * resolution (or the high end).
    assert all(m == 1.0 or abs(m / resolution - round(m / resolution)) < 1e-9 for m in tested)


def test_bisection_ends_of_the_range():
    survives = bisect(lambda m: 1.0, 0.0, 2.0, 0.1)
    assert (survives.passed, survives.failed) == (2.0, None) and len(survives.tested) == 2
    assert survives.text("kg") == ">= 2 kg"
    fails = bisect(lambda m: 0.0, 0.0, 2.0, 0.1)
    assert (fails.passed, fails.failed) == (None, 0.0)
    assert fails.text() == "fails at 0"


def test_pass_rate_is_95_percent_of_seeds():
    # 19 of 20 seeds pass (95 %), 18 of 20 do not.
    point = bisect(lambda m: 19 / 20 if m <= 0.5 else 18 / 20, 0.0, 1.0, 0.25)
    assert (point.passed, point.failed) == (0.5, 0.75)
    assert StressSpec("payload", flyers=("pid",), seeds=20).needed == 19
    assert StressSpec("payload", flyers=("pid",), seeds=10).needed == 10
    assert PASS_RATE == 0.95


def test_integer_effect_searches_whole_periods():
    search = Bisection(0, 32, 1)
    assert search.steps == 32
    point = bisect(lambda m: 1.0 if m <= 7 else 0.0, 0, 32, 1)
    assert (point.passed, point.failed) == (7, 8)
    assert all(m == int(m) for m, _ in point.tested)
    with pytest.raises(ValueError, match="whole number"):
        StressSpec("delay", flyers=("pid",), resolution=0.5)


def test_flyer_names():
    assert split_flyer("pid") == ("pid", None)
    assert split_flyer("acnfc-fuzzy") == ("acnfc-fuzzy", None)
    # The campaign grammar knows acnfc-<critic>-<preset> itself (sims.experiments.scenarios.parse_flyer_variant):
    # such a name is a campaign flyer as it is, and flies that preset.
    assert split_flyer("acnfc-pd-robust") == ("acnfc-pd-robust", None)
    with pytest.raises(ValueError, match="unknown controller"):
        split_flyer("acnfc-fuzzy-nonsense")


# ------------------------------------------------------------------------------- real flights, resume
_SPEC = dict(effect="payload", flyers=("pid", "acnfc-pd-robust"), seeds=2, resolution=0.02, duration=2.5)


class _Interrupt:
    """fly_run for the first ``n`` flights, then the Ctrl-C a user would press."""

    def __init__(self, n):
        self.n = n

    def __call__(self, spec):
        if self.n == 0:
            raise KeyboardInterrupt
        self.n -= 1
        return fly_run(spec)


def test_resume_replays_the_journal_to_the_same_decisions(tmp_path):
    spec = StressSpec(**_SPEC)
    whole = run_stress(spec, tmp_path / "whole", jobs=1, figures=False)
    assert whole.flown == len(whole.rows) and whole.rounds >= 3  # a real search: ends, then midpoints
    assert all(p.passed is not None and p.failed is not None for p in whole.points.values())
    with pytest.raises(KeyboardInterrupt):
        run_stress(spec, tmp_path / "cut", jobs=1, figures=False, fly=_Interrupt(9))
    resumed = run_stress(spec, tmp_path / "cut", jobs=1, figures=False, resume=True)
    assert resumed.points == whole.points
    assert resumed.flown == len(whole.rows) - 9  # the 9 journaled flights were not flown again
    assert (tmp_path / "cut" / "breaking_points.md").read_text() == (tmp_path / "whole" / "breaking_points.md").read_text()
    # Every search's seeds are the same at each magnitude and for both controllers.
    seeds = {}
    for row in whole.rows:
        seeds.setdefault(row["index"], set()).add(row["seed"])
    assert all(len(s) == 1 for s in seeds.values())
    # A resumed run of a finished test flies nothing.
    again = run_stress(spec, tmp_path / "whole", jobs=1, figures=False, resume=True)
    assert again.flown == 0 and again.points == whole.points


# ------------------------------------------------------------------------------------------------- CLI
@pytest.mark.parametrize("argv, message", [
    (["--effect", "gravity"], "invalid choice"),
    (["--effect", "payload", "--controllers", "pid,nobody"], "unknown controller 'nobody'"),
    (["--effect", "payload", "--trajectories", "moon"], "unknown trajectory 'moon'"),
    (["--effect", "payload", "--seeds", "0"], "--seeds: must be a whole number from 1 to 100000"),
    (["--effect", "payload", "--resolution", "1"], "resolution 1 kg must be below"),
    (["--effect", "delay", "--resolution", "0.5"], "whole number"),
    (["--effect", "payload", "--controllers", "pid,pid"], "listed twice"),
    # only the rotor fault acts late (t = 2 s); the other effects act from the start, whatever the duration
    (["--effect", "rotor-fault", "--duration", "1"], "duration must be a number of seconds above 2 (the rotor-fault "
                                                     "effect starts at t = 2 s)"),
    (["--controllers", "pid"], "the following arguments are required: --effect"),
])
def test_bad_arguments_exit_2_with_one_line_and_write_nothing(tmp_path, capsys, argv, message):
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exit_info:
        cli.main([*argv, "--out", str(out)])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not out.exists()


def test_existing_results_need_resume_and_the_same_test(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "stress.json").write_text(json.dumps(StressSpec(**_SPEC).definition()))
    before = sorted(p.name for p in out.iterdir())
    for argv, message in (([], "pass --resume"), (["--resume", "--seeds", "3"], "different stress test")):
        with pytest.raises(SystemExit) as exit_info:
            cli.main(["--effect", "payload", "--controllers", "pid,acnfc-pd-robust", "--seeds", "2",
                      "--resolution", "0.02", "--duration", "2.5", "--out", str(out), *argv])
        assert exit_info.value.code == 2 and message in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == before


def test_every_effect_sets_configuration_keys():
    from sims.config.tree import FlightConfig
    from sims.config.options import unflatten

    for effect in EFFECTS.values():
        for magnitude in (effect.low, 0.5 * (effect.low + effect.high), effect.high):
            unflatten(effect.settings(magnitude), FlightConfig)  # raises ConfigError on a wrong key or value
