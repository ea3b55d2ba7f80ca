"""The critic file (acnfc/critic_file.py): round trip, refusal of malformed files, and --critic-params flights."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import hashlib

import numpy as np
import pytest

from acnfc.cascade import ACNFCCascade, CascadeOptions
from acnfc.critic_file import (check_duration, dumps, late_breakpoint, loads, read_critic_file, training_horizon_s,
                               write_critic_file)
from acnfc.critics import Critic
from acnfc.learning import LearningRateSchedule
from acnfc.tables import Axis
from acnfc.tuning import build, build_fuzzy, build_pd, paper_point
from sims.cli import fly
from sims.config.tree import ACNFCController, FlightConfig
from sims.effects.disturbance import WhiteNoiseRollMoment
from sims.experiments.tuning import horizon
from sims.experiments.tuning.flights import CMAES_SPLIT, QUICK_SPLIT
from sims.flight.run import run_flight
from sims.trajectory import Circle

PROVENANCE = {"study": "s", "trial": 7, "budget_trials": 200, "objective_value": 0.1234567890123,
              "training": ["circle/nominal/seed0"], "training_horizon_s": 20.0, "code_version": "abc",
              "date": "2026-12-15T22:00:00+00:00"}
H = 20.0  # s: the horizon the points' x/y breakpoints are relative to (5 s and 10 s at the start point)


def _odd_point():
    point = paper_point(Critic.FUZZY)
    return {**point, "xy_e_center": 0.37, "xy_de_width": 1.7, "z_out_inner": 0.21, "att_rule_pz": 2,
            "att_rule_pp_step": 0, "xy_rate2": 3.3, "xy_break1_ratio": 0.11}


def test_fuzzy_file_round_trips_exactly(tmp_path):
    params = build_fuzzy(_odd_point(), PROVENANCE)
    path = write_critic_file(params, tmp_path / "c.toml")
    back = read_critic_file(path)
    assert back.critic is Critic.FUZZY
    for axis, table in params.critic_tables.items():
        got = back.critic_tables[axis]
        assert got.inputs.error.sets == table.inputs.error.sets  # floats written with repr: exact
        assert got.inputs.error_rate.sets == table.inputs.error_rate.sets
        assert got.output.sets == table.output.sets and got.rules == table.rules
    assert dict(back.learning_rates) == dict(params.learning_rates)
    assert dict(back.point) == dict(params.point) and dict(back.provenance) == PROVENANCE
    assert dumps(back) == dumps(params)


def test_a_file_of_the_searched_space_round_trips_and_flies_its_schedule(tmp_path):
    # The half-span breakpoints (xy_break1_ratio, xy_break2_half): t1 = 0.3 t2, t2 = 0.8 T / 2 = 8 s of T = 20 s.
    point = {**paper_point(Critic.PD, learning=True), "xy_break1_ratio": 0.3, "xy_break2_half": 0.8, "xy_rate2": 0.4}
    params = build_pd(point, PROVENANCE)
    assert params.learning_rates[Axis.X] == LearningRateSchedule((0.1, 0.25, 0.4), (0.3 * 8.0, 8.0))
    path = write_critic_file(params, tmp_path / "half.toml")
    back = read_critic_file(path)
    assert dumps(back) == dumps(params) and dict(back.point) == point and dict(back.learning_rates) == dict(
        params.learning_rates)
    assert dumps(build(Critic.PD, back.point, back.provenance)) == dumps(back)  # its point rebuilds the file
    assert late_breakpoint(back) is None
    controller = ACNFCController(critic=Critic.PD, cascade=CascadeOptions.flight(), critic_params=str(path))
    FlightConfig(trajectory=Circle(), controller=controller, duration=60.0)  # 3 x its horizon: allowed


#: sha256 of the state of a 20 s circle flown with the flight preset (without its observers) and each committed
#: file, recorded on the code before the half-span breakpoints (9223083): the files of the earlier breakpoint forms must fly as they did. The
#: equal-effort studies' files (the tables of critics/*-tuned.toml as first shipped), not the shipped files, which a
#: re-tuning replaces.
OLD_FILE_FLIGHTS = {
    ("studies/pd-equal-before-observers/critic.toml", Critic.PD): "4acd3f6f58636404ae4df1f5ac780312bbf817b8b9c3e531ee7be24aa33ae7bf",
    ("studies/fuzzy-equal-before-observers/critic.toml", Critic.FUZZY):
        "ab86f4fbff3ed12f4b23800cdcad7dc7eba269a0a79e4e3d90b5f833f0b478b1",
    ("docs/tuning-pooled/pooled-pd.toml", Critic.PD):
        "850c8f46c19af2e8588ed4d2c79ccc1eb8c51a0e67ee1b40705661cb9efadedd",
}


@pytest.mark.parametrize("relative, critic", list(OLD_FILE_FLIGHTS))
def test_files_of_the_earlier_breakpoint_forms_load_rebuild_and_fly_bit_identically(relative, critic):
    # pd-equal and fuzzy-equal give their breakpoints as fractions of the whole horizon (xy_break1_frac,
    # xy_break2_frac), pooled-pd in seconds (xy_break1_s, xy_gap_s): both forms still build the schedule written.
    path = CRITICS.parent / relative
    params = read_critic_file(path)
    rebuilt = build(critic, params.point, params.provenance)
    assert dict(rebuilt.learning_rates) == dict(params.learning_rates)
    # The flight preset as it was when the hashes were recorded: before its disturbance observers, its re-join
    # model and its body-frame attitude feed-forward.
    before = CascadeOptions.flight().replace(acceleration_observer=None, moment_observer=None, rejoin=None,
                                             body_feedforward=False)
    controller = ACNFCController(critic=critic, cascade=before, critic_params=str(path))
    state = run_flight(FlightConfig(trajectory=Circle(), controller=controller, duration=20.0)).state
    assert hashlib.sha256(np.ascontiguousarray(state).tobytes()).hexdigest() == OLD_FILE_FLIGHTS[relative, critic]


def test_pd_file_round_trips_exactly(tmp_path):
    params = build_pd({**paper_point(Critic.PD), "xy_k1": 2.5, "att_k2": 0.3}, PROVENANCE)
    back = read_critic_file(write_critic_file(params, tmp_path / "pd.toml"))
    assert dict(back.pd_gains) == dict(params.pd_gains) and dict(back.learning_rates) == dict(params.learning_rates)


GOOD = dumps(build_fuzzy(paper_point(Critic.FUZZY), horizon_s=H))


@pytest.mark.parametrize("text, names", [
    ("this is = not toml [", "not valid TOML"),
    (GOOD.replace('format = "acnfc-critic/1"', 'format = "v0"'), "format"),
    (GOOD.replace('critic = "fuzzy"', 'critic = "neural"'), "critic"),
    (GOOD.replace("[axes.x]", "[axes.w]"), "axes.w"),
    (GOOD.replace('["Z", "G", 0.0, 0.5]', '["Z", "G", 0.0, -0.5]', 1), "axes.x.error"),
    (GOOD.replace('["Z", "G", 0.0, 0.5]', '["Z", "G", 0.0]', 1), "axes.x.error[1]"),
    (GOOD.replace("learning_rates = [0.1, 0.25, 1.0]", "learning_rates = [0.1, -0.25, 1.0]", 1),
     "axes.x.learning_rates"),
    (GOOD.replace('rules = [["NB", "NS", "Z"]', 'rules = [["NB", "XX", "Z"]', 1), "axes.x.rules"),
    (GOOD + "\n[axes.psi]\nk1 = 1.0\nk2 = 2.0\n", "axes.psi"),
])
def test_malformed_files_are_refused_in_one_line_naming_the_field(tmp_path, text, names):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError) as caught:
        ACNFCController(critic_params=str(path))
    message = str(caught.value)
    assert "\n" not in message
    assert message.startswith("critic_params: ") and names in message and str(path) in message


def test_missing_file_and_wrong_critic_are_refused(tmp_path):
    with pytest.raises(ValueError, match=r"^critic_params: .*nope.toml: cannot read"):
        ACNFCController(critic_params=str(tmp_path / "nope.toml"))
    path = write_critic_file(build_pd(paper_point(Critic.PD), horizon_s=H), tmp_path / "pd.toml")
    with pytest.raises(ValueError, match="holds a pd critic, but critic is fuzzy; pass --critic pd"):
        ACNFCController(critic=Critic.FUZZY, critic_params=str(path))


def test_the_paper_file_flies_bit_identically_and_a_tuned_one_differently(tmp_path):
    base = FlightConfig(trajectory=Circle(), duration=1.5)
    # At T = 40 s the start point's breakpoints, T / 4 and T / 2, are Table 7's 10 s and 20 s: the paper's critic.
    paper_file = write_critic_file(build_fuzzy(paper_point(Critic.FUZZY), horizon_s=40.0), tmp_path / "paper.toml")
    tuned_file = write_critic_file(build_fuzzy({**paper_point(Critic.FUZZY), "xy_rate0": 8.0}, horizon_s=H),
                                   tmp_path / "t.toml")
    plain = run_flight(base)
    same = run_flight(replace(base, controller=ACNFCController(critic_params=str(paper_file))))
    other = run_flight(replace(base, controller=ACNFCController(critic_params=str(tuned_file))))
    assert np.array_equal(plain.state, same.state)
    assert not np.array_equal(plain.state, other.state)


def test_the_cascade_hook_replaces_only_the_axes_given():
    params = build_pd({**paper_point(Critic.PD), "z_k1": 3.0}, horizon_s=H)
    z_only = {Axis.Z: params.pd_gains[Axis.Z]}
    cascade = ACNFCCascade(Critic.PD, pd_gains=z_only)
    paper = ACNFCCascade(Critic.PD)
    for axis in Axis:
        gains = cascade.loops[axis]._critic.gains
        assert gains == (z_only[axis] if axis is Axis.Z else paper.loops[axis]._critic.gains)
    assert cascade.loops[Axis.Z]._critic.gains.k1 == pytest.approx(3.0)


# ------------------------------------------------- the flight preset's dead-zone and leakage in a critic file
def _learning_point(critic: Critic, dead_zone: float, leakage: float) -> dict:
    return {**paper_point(critic), "dead_zone": dead_zone, "leakage": leakage}


def test_learning_options_round_trip_and_set_the_cascade(tmp_path):
    from acnfc.cascade import CascadeOptions

    params = build_fuzzy(_learning_point(Critic.FUZZY, 0.5, 0.35), PROVENANCE)
    assert dict(params.learning_options) == {"critic_dead_zone": 0.5, "leakage": 0.35}
    path = write_critic_file(params, tmp_path / "c.toml")
    back = read_critic_file(path)
    assert dict(back.learning_options) == {"critic_dead_zone": 0.5, "leakage": 0.35} and dumps(back) == dumps(params)
    assert "[cascade]" in path.read_text()
    flight = CascadeOptions.flight()
    assert back.options_for(flight) == flight.replace(critic_dead_zone=0.5, leakage=0.35)
    # A point without them is a critic-only one: the file sets nothing on the cascade.
    assert build_fuzzy(paper_point(Critic.FUZZY), horizon_s=H).options_for(flight) is flight
    # Flying the file is flying the preset with those values set by hand and the same tables.
    tables_only = write_critic_file(build_fuzzy(paper_point(Critic.FUZZY), horizon_s=H), tmp_path / "t.toml")
    # Table 9's roll moment: errors outside the dead-zone, so that the learning the file changes acts (the flight
    # preset's feed-forward keeps an undisturbed circle's errors inside it).
    base = FlightConfig(trajectory=Circle(), duration=1.5, disturbance=WhiteNoiseRollMoment())
    by_file = run_flight(replace(base, controller=ACNFCController(cascade=flight, critic_params=str(path))))
    by_hand = run_flight(replace(base, controller=ACNFCController(
        cascade=flight.replace(critic_dead_zone=0.5, leakage=0.35), critic_params=str(tables_only))))
    preset = run_flight(replace(base, controller=ACNFCController(cascade=flight, critic_params=str(tables_only))))
    assert np.array_equal(by_file.state, by_hand.state)
    assert not np.array_equal(by_file.state, preset.state)


def test_learning_options_are_refused_where_the_preset_has_the_switch_off(tmp_path):
    path = write_critic_file(build_pd(_learning_point(Critic.PD, 1.0, 0.2), horizon_s=H), tmp_path / "pd.toml")
    with pytest.raises(ValueError) as caught:
        ACNFCController(critic=Critic.PD, critic_params=str(path))  # the reproduction preset: no dead-zone
    message = str(caught.value)
    assert "\n" not in message and message.startswith(f"critic_params: {path}: it sets critic_dead_zone = 1")
    assert "--variant flight" in message
    # A value equal to the switch's "off" is no change and is accepted anywhere.
    off = write_critic_file(build_pd(_learning_point(Critic.PD, 0.0, 0.0), horizon_s=H), tmp_path / "off.toml")
    ACNFCController(critic=Critic.PD, critic_params=str(off))


@pytest.mark.parametrize("table, names", [
    ("[cascade]\ntilt_limit = 0.5\n", "cascade.tilt_limit: a critic file sets only critic_dead_zone, leakage"),
    ("[cascade]\nleakage = -0.1\n", "cascade.leakage must be a finite number >= 0"),
    ("[cascade]\ncritic_dead_zone = nan\n", "cascade.critic_dead_zone must be a finite number >= 0"),
    ("[cascade]\nleakage = true\n", "cascade.leakage must be a finite number >= 0"),
    ('cascade = "flight"\n', "cascade must be a table"),
])
def test_malformed_learning_options_are_refused_naming_the_field(tmp_path, table, names):
    text = GOOD.replace('critic = "fuzzy"\n', 'critic = "fuzzy"\n' + table, 1) if not table.startswith("[") \
        else GOOD + "\n" + table
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError) as caught:
        ACNFCController(critic_params=str(path))
    assert "\n" not in str(caught.value) and names in str(caught.value)


# ----------------------------------------------------------------------------------------- training horizon
CRITICS = Path(__file__).resolve().parents[1] / "critics"


def _late_file(tmp_path, horizon_s=20.0, **provenance):
    """A tuned PD file whose x/y rate switches at 21.75 s, after its 20 s training horizon (the shipped files')."""
    point = {k: v for k, v in paper_point(Critic.PD).items() if not k.startswith("xy_break")} | {
        "xy_break1_frac": 7.6 / H, "xy_break2_frac": 1.0}  # the equal-effort studies' form, t2 up to T
    params = build_pd(point, {**PROVENANCE, "training_horizon_s": horizon_s, **provenance}, horizon_s=H)
    schedule = params.learning_rates[Axis.X]
    late = LearningRateSchedule(schedule.rates, (7.6, 21.75))
    return write_critic_file(replace(params, learning_rates={**params.learning_rates, Axis.X: late, Axis.Y: late}),
                             tmp_path / "late.toml")


def test_a_schedule_that_outlives_its_training_horizon_is_refused_by_a_longer_flight(tmp_path):
    path = _late_file(tmp_path)
    controller = ACNFCController(critic=Critic.PD, critic_params=str(path))
    assert late_breakpoint(read_critic_file(path)) == (Axis.X, 21.75)
    with pytest.raises(ValueError) as refused:
        FlightConfig(trajectory=Circle(), controller=controller, duration=25.0)
    message = str(refused.value)
    assert "\n" not in message and message.startswith(f"controller.critic_params: {path}: its x learning rate")
    assert "21.75 s" in message and "training horizon of 20 s" in message and "25 s flight" in message
    for duration in (20.0, 19.5, 1.0):  # within the horizon: flown as before
        FlightConfig(trajectory=Circle(), controller=controller, duration=duration)
    assert run_flight(FlightConfig(trajectory=Circle(), controller=controller, duration=1.0)).n_periods == 100


def test_a_schedule_within_its_horizon_and_the_papers_files_fly_any_duration(tmp_path):
    within = build_pd(paper_point(Critic.PD), {**PROVENANCE, "training_horizon_s": 20.0})
    assert within.learning_rates[Axis.X].breakpoints_s == (5.0, 10.0) and late_breakpoint(within) is None
    path = write_critic_file(within, tmp_path / "within.toml")
    FlightConfig(controller=ACNFCController(critic=Critic.PD, critic_params=str(path)), duration=3600.0)
    for critic in Critic:  # Table 7 switches at 10 s and 20 s, but no flight tuned it: never refused
        paper = CRITICS / f"paper-{critic.value}.toml"
        assert training_horizon_s(read_critic_file(paper)) is None
        FlightConfig(controller=ACNFCController(critic=critic, critic_params=str(paper)), duration=3600.0)
    # A constant rate has no breakpoint to outlive.
    constant = replace(within, learning_rates={a: LearningRateSchedule.constant(0.1) for a in within.learning_rates})
    check_duration(constant, 3600.0)


@pytest.mark.parametrize("critic", list(Critic))
def test_the_shipped_tuned_files_keep_their_schedules_within_their_horizon_and_fly_60_s(critic):
    # critics/<critic>-tuned.toml come from the equal-effort studies, whose breakpoints are fractions of the
    # training horizon: no learning rate starts after the 20 s the file was tuned on, so longer flights are allowed
    path = CRITICS / f"{critic.value}-tuned.toml"
    tuned = read_critic_file(path)
    assert training_horizon_s(tuned) == 20.0 and late_breakpoint(tuned) is None
    controller = ACNFCController(critic=critic, cascade=CascadeOptions.flight(), critic_params=str(path))
    FlightConfig(trajectory=Circle(), controller=controller, duration=60.0)


@pytest.mark.parametrize("critic", list(Critic))
def test_the_former_pooled_files_are_refused_beyond_their_20_s_horizon(critic):
    # the files shipped before the equal-effort studies: an x/y breakpoint at 21.75 s after 20 s of training
    path = CRITICS.parent / "docs" / "tuning-pooled" / f"pooled-{critic.value}.toml"
    controller = ACNFCController(critic=critic, cascade=CascadeOptions.flight(), critic_params=str(path))
    FlightConfig(trajectory=Circle(), controller=controller, duration=20.0)
    with pytest.raises(ValueError, match=r"switches at 21\.7475 s, after its training horizon of 20 s"):
        FlightConfig(trajectory=Circle(), controller=controller, duration=25.0)


def test_a_tuned_file_without_its_horizon_is_refused_and_a_malformed_one_on_reading(tmp_path):
    params = build_pd(paper_point(Critic.PD), PROVENANCE)
    unknown = write_critic_file(replace(params, provenance={k: v for k, v in PROVENANCE.items()
                                                            if k != "training_horizon_s"}), tmp_path / "u.toml")
    with pytest.raises(ValueError, match=r"^critic_params: .*u\.toml: its provenance lists training flights but no "
                                         r"training_horizon_s"):
        ACNFCController(critic=Critic.PD, critic_params=str(unknown))
    bad = write_critic_file(replace(params, provenance={**PROVENANCE, "training_horizon_s": "20 s"}),
                            tmp_path / "bad.toml")
    with pytest.raises(ValueError, match=r"bad\.toml: provenance\.training_horizon_s must be a positive number"):
        read_critic_file(bad)


def test_the_flight_command_refuses_it_with_exit_2_and_one_line(tmp_path, capsys):
    path = _late_file(tmp_path)
    recording = tmp_path / "r.rrd"
    with pytest.raises(SystemExit) as exit_info:
        fly.main(["--trajectory", "circle", "--critic", "pd", "--critic-params", str(path), "--duration", "25",
                  "--recording", str(recording)])
    assert exit_info.value.code == 2 and not recording.exists()
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "controller.critic_params (--critic-params)" in err and str(path) in err
    assert "21.75 s, after its training horizon of 20 s" in err


def test_the_horizon_round_trips_and_old_files_get_theirs_from_their_split(tmp_path):
    params = build_pd(paper_point(Critic.PD), PROVENANCE)
    back = read_critic_file(write_critic_file(params, tmp_path / "c.toml"))
    assert training_horizon_s(back) == 20.0 and back.provenance["training_horizon_s"] == 20.0
    # A file written before the horizon was recorded: derived from the split it names, one line added.
    old = {k: v for k, v in PROVENANCE.items() if k != "training_horizon_s"} | {"split": "smooth-starts-601"}
    path = write_critic_file(replace(params, provenance=old), tmp_path / "old.toml")
    before = path.read_text()
    assert horizon.stamp(path) == CMAES_SPLIT.training_horizon_s
    added = [line for line in path.read_text().splitlines() if line not in before.splitlines()]
    assert added == [f"training_horizon_s = {CMAES_SPLIT.training_horizon_s!r}"]
    assert horizon.training_horizon_of({"split": "x", "quick": True}) == QUICK_SPLIT.training_horizon_s
    assert horizon.training_horizon_of({}) is None


def test_every_committed_tuned_file_carries_the_horizon_its_split_gives():
    root = CRITICS.parent
    files = [*CRITICS.glob("*.toml"), *root.glob("studies/*/critic.toml"), *root.glob("docs/**/*.toml")]
    tuned = 0
    for path in files:
        params = read_critic_file(path)
        if "training" not in params.provenance:
            continue
        tuned += 1
        recorded = {k: v for k, v in params.provenance.items() if k != "training_horizon_s"}
        derived = horizon.training_horizon_of(recorded, horizon.definition_of(path, recorded))
        assert training_horizon_s(params) == derived, path
    assert tuned >= 20
