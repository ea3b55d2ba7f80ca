"""The reading search (sims.experiments.fit, ``python -m sims.reproduce fit``): space, objective, odd inputs."""

from __future__ import annotations

import json
import math
import shutil

import optuna
import pytest

from acnfc.cascade import CascadeOptions
from acnfc.critics import Critic
from acnfc.tables import LEARNING_RATES, Axis
from models.params import QuadrotorParams
from sims.cli.reproduce_fit import main as fit_main
from sims.experiments.fit.objective import CELL_NAMES, DIVERGED, fit_of
from sims.experiments.fit.space import CASES, DIMENSIONS, SPACES, default_point, dimensions_of, \
    distance_from_default, reading
from sims.experiments.fit.study import FitDefinition, SpaceMismatch
from sims.experiments.reproduce import _case
from sims.flight.metrics import PAPER_CHANGE_PERCENT, PAPER_RMSE_M


def _values(dimension):
    if dimension.categorical:
        return list(dimension.values)
    return [dimension.low, dimension.default, dimension.high]


@pytest.mark.parametrize("dimension", DIMENSIONS, ids=lambda d: d.name)
def test_every_value_of_every_dimension_is_a_valid_configuration(dimension, tmp_path):
    for value in _values(dimension):
        configs = reading({dimension.name: value}).configs(tmp_path)
        assert len(configs) == 4
        for config, (critic, disturbed) in zip(configs, CASES):
            assert config.controller.critic is critic and (config.disturbance is not None) is disturbed
            config.controller.check_duration(config.duration)  # a critic file is read back and accepted
            config.controller.build(QuadrotorParams(), 0.01)  # the cascade takes the options


def test_the_default_point_flies_exactly_the_reproductions_four_cases():
    configs = reading(default_point()).configs()
    assert configs == [_case(c, d) for c, d in CASES]
    assert configs[0].controller.cascade == CascadeOptions()
    assert distance_from_default(default_point()) == 0.0


def test_a_rate_scale_reaches_table_7_through_a_critic_file(tmp_path):
    configs = reading({"learning_rate_scale": 2.0, "fuzzy_signal_scale": 3.0}).configs(tmp_path)
    pd_rates = configs[0].controller.tuned_critic().learning_rates
    fuzzy_rates = configs[1].controller.tuned_critic().learning_rates
    assert pd_rates[Axis.X].rates == tuple(2.0 * r for r in LEARNING_RATES[Axis.X].rates)
    assert fuzzy_rates[Axis.PHI].rates == tuple(6.0 * r for r in LEARNING_RATES[Axis.PHI].rates)
    assert fuzzy_rates[Axis.X].breakpoints_s == LEARNING_RATES[Axis.X].breakpoints_s


def test_the_text_space_holds_no_stretch_dimension_and_values_outside_are_refused():
    assert {d.space for d in dimensions_of("text")} == {"text"}
    assert len(dimensions_of("stretch")) == len(DIMENSIONS) and SPACES == ("text", "stretch")
    with pytest.raises(ValueError, match="tilt_limit"):
        reading({"tilt_limit": 3.0})
    with pytest.raises(ValueError, match="unknown dimension"):
        reading({"no_such_thing": 1})


def test_distance_counts_choices_and_fractions_of_ranges():
    tilt = next(d for d in DIMENSIONS if d.name == "tilt_limit")
    noise = next(d for d in DIMENSIONS if d.name == "disturbance_std")
    point = {"seed": "zero", "aggregation": "sum", "tilt_limit": tilt.high, "disturbance_std": noise.default * 2.0}
    # log range of the noise: 1/4x to 4x, so doubling moves ln 2 / ln 16 = 1/4 of it
    assert distance_from_default(point) == pytest.approx(2.0 + (tilt.high - 1.0) / (tilt.high - tilt.low) + 0.25)


def _paper():
    return {(c, d): list(PAPER_RMSE_M[(c.value, d)]) for c, d in CASES}


def test_the_objective_of_a_hand_built_result_is_its_formula():
    rmse = _paper()
    rmse[(Critic.PD, False)][0] = 0.0974 * 1.2  # x PD nominal 20 % high
    rmse[(Critic.FUZZY, True)][1] = 0.1358 / 1.05  # y fuzzy disturbed 5 % low
    fit = fit_of(rmse)
    assert fit.log_ratios[0] == pytest.approx(math.log(1.2))
    assert fit.log_ratios[3 * 3 + 1] == pytest.approx(-math.log(1.05))
    assert [v for i, v in enumerate(fit.log_ratios) if i not in (0, 10)] == pytest.approx([0.0] * 10, abs=1e-12)
    # Table 10's changes from these RMSEs, written out: nominal x = 100 (0.0287 - 0.1169) / 0.1169
    nominal_x = 100.0 * (0.0287 - 0.0974 * 1.2) / (0.0974 * 1.2)
    disturbed_y = 100.0 * (0.1358 / 1.05 - 0.1540) / 0.1540
    assert fit.changes[0] == pytest.approx(nominal_x)
    assert fit.changes[4] == pytest.approx(disturbed_y)
    assert fit.change_errors[0] == pytest.approx(nominal_x - PAPER_CHANGE_PERCENT[0])
    normalised = ([abs(v) / math.log(1.1) for v in fit.log_ratios]
                  + [abs(v) / 10.0 for v in fit.change_errors])
    assert fit.normalised == pytest.approx(normalised)
    assert fit.value == fit.worst == pytest.approx(max(normalised))
    assert fit.worst == pytest.approx(math.log(1.2) / math.log(1.1))  # 1.91: the 20 % cell is the worst
    assert fit.rms == pytest.approx(math.sqrt(sum(v * v for v in normalised) / 18))
    assert not fit.goal_met and len(CELL_NAMES) == 18


def test_the_paper_itself_meets_the_goal_and_a_divergence_outscores_any_completed_reading():
    fit = fit_of(_paper())
    # Its own rounded table gives ratios exactly 1 and changes off the printed row: most by < 1 point, nominal z
    # by 2.9 (0.0026 / 0.0024 is +8.3 %, printed +11.25 %: the paper computed it from unrounded RMSEs).
    assert fit.goal_met and fit.worst == pytest.approx((11.25 - 100.0 * (0.0026 - 0.0024) / 0.0024) / 10.0)
    rmse = _paper()
    rmse[(Critic.FUZZY, True)] = None
    diverged = fit_of(rmse, {(Critic.FUZZY, True): 0.25})
    assert diverged.value == pytest.approx(DIVERGED + 0.75) and diverged.diverged == 1
    assert math.isnan(diverged.worst) and not diverged.goal_met


# ------------------------------------------------------------------------------------------ odd inputs
def _refused(argv, capsys, match):
    with pytest.raises(SystemExit) as raised:
        fit_main(argv)
    assert raised.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err, err
    return err


def test_a_folder_that_is_a_file_is_refused_and_nothing_written(tmp_path, capsys):
    target = tmp_path / "taken"
    target.write_text("mine")
    _refused(["--folder", str(target), "--trials", "3"], capsys, "is a file")
    assert target.read_text() == "mine" and sorted(p.name for p in tmp_path.iterdir()) == ["taken"]


@pytest.mark.parametrize("trials", ["0", "-3", "many", "2.5"])
def test_a_bad_trials_is_refused(trials, tmp_path, capsys):
    _refused(["--folder", str(tmp_path / "s"), "--trials", trials], capsys, "--trials")
    assert not (tmp_path / "s").exists()


def test_resume_without_a_study_is_refused(tmp_path, capsys):
    _refused(["--folder", str(tmp_path / "s"), "--study", "s", "--resume"], capsys, "no study")
    assert not (tmp_path / "s").exists()


@pytest.fixture(scope="module")
def empty_storage(tmp_path_factory):
    """A SQLite file with Optuna's schema and no study: made once (the schema costs a second), copied per test."""
    path = tmp_path_factory.mktemp("storage") / "study.db"
    optuna.storages.RDBStorage(f"sqlite:///{path}").engine.dispose()
    return path


def _stored_study(folder, definition, template):
    folder.mkdir()
    shutil.copyfile(template, folder / "study.db")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(study_name="s", storage=f"sqlite:///{folder / 'study.db'}")
    study.set_user_attr("definition", definition)
    study.add_trial(optuna.trial.create_trial(value=1.0))
    return sorted(p.name for p in folder.iterdir())


def test_resume_of_a_critic_study_is_refused_in_one_line(tmp_path, capsys, empty_storage):
    folder = tmp_path / "s"
    before = _stored_study(folder, {"name": "s", "critic": "fuzzy", "sampler": "tpe", "trials": 5}, empty_storage)
    _refused(["--folder", str(folder), "--study", "s", "--resume"], capsys, "not a reproduction-fit study")
    assert sorted(p.name for p in folder.iterdir()) == before  # no definition.json, no trials table


def test_resume_of_another_space_is_refused_in_one_line(tmp_path, capsys, empty_storage):
    folder = tmp_path / "s"
    stored = FitDefinition(name="s", space="text").to_json()
    stored["dimensions"][0]["values"] = ["zero"]  # a space whose seed had one value
    before = _stored_study(folder, stored, empty_storage)
    _refused(["--folder", str(folder), "--study", "s", "--resume"], capsys, "another space")
    assert sorted(p.name for p in folder.iterdir()) == before
    with pytest.raises(SpaceMismatch):
        FitDefinition.from_json(stored)


def test_resume_refuses_a_flag_that_would_change_the_study(tmp_path, capsys, empty_storage):
    folder = tmp_path / "s"
    before = _stored_study(folder, FitDefinition(name="s", space="text").to_json(), empty_storage)
    _refused(["--folder", str(folder), "--study", "s", "--resume", "--space", "stretch"], capsys, "space = text")
    _refused(["--folder", str(folder), "--study", "s"], capsys, "--resume")  # exists: refused without it
    assert sorted(p.name for p in folder.iterdir()) == before


def test_a_definition_round_trips():
    definition = FitDefinition(name="x", space="stretch", trials=7, seed=3)
    assert FitDefinition.from_json(json.loads(json.dumps(definition.to_json()))) == definition
