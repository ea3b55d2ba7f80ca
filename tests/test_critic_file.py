"""The critic file (acnfc/critic_file.py): round trip, refusal of malformed files, and --critic-params flights."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from acnfc.cascade import ACNFCCascade
from acnfc.critic_file import dumps, loads, read_critic_file, write_critic_file
from acnfc.critics import Critic
from acnfc.tables import Axis
from acnfc.tuning import build_fuzzy, build_pd, paper_point
from sims.config.tree import ACNFCController, FlightConfig
from sims.flight.run import run_flight
from sims.trajectory import Circle

PROVENANCE = {"study": "s", "trial": 7, "budget_trials": 200, "objective_value": 0.1234567890123,
              "training": ["circle/nominal/seed0"], "code_version": "abc", "date": "2026-12-15T22:00:00+00:00"}


def _odd_point():
    point = paper_point(Critic.FUZZY)
    return {**point, "xy_e_center": 0.37, "xy_de_width": 1.7, "z_out_inner": 0.21, "att_rule_pz": 2,
            "att_rule_pp_step": 0, "xy_rate2": 3.3, "xy_break1_s": 2.2}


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


def test_pd_file_round_trips_exactly(tmp_path):
    params = build_pd({**paper_point(Critic.PD), "xy_k1": 2.5, "att_k2": 0.3}, PROVENANCE)
    back = read_critic_file(write_critic_file(params, tmp_path / "pd.toml"))
    assert dict(back.pd_gains) == dict(params.pd_gains) and dict(back.learning_rates) == dict(params.learning_rates)


GOOD = dumps(build_fuzzy(paper_point(Critic.FUZZY)))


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
    path = write_critic_file(build_pd(paper_point(Critic.PD)), tmp_path / "pd.toml")
    with pytest.raises(ValueError, match="holds a pd critic, but critic is fuzzy; pass --critic pd"):
        ACNFCController(critic=Critic.FUZZY, critic_params=str(path))


def test_the_paper_file_flies_bit_identically_and_a_tuned_one_differently(tmp_path):
    base = FlightConfig(trajectory=Circle(), duration=1.5)
    paper_file = write_critic_file(build_fuzzy(paper_point(Critic.FUZZY)), tmp_path / "paper.toml")
    tuned_file = write_critic_file(build_fuzzy({**paper_point(Critic.FUZZY), "xy_rate0": 8.0}), tmp_path / "t.toml")
    plain = run_flight(base)
    same = run_flight(replace(base, controller=ACNFCController(critic_params=str(paper_file))))
    other = run_flight(replace(base, controller=ACNFCController(critic_params=str(tuned_file))))
    assert np.array_equal(plain.state, same.state)
    assert not np.array_equal(plain.state, other.state)


def test_the_cascade_hook_replaces_only_the_axes_given():
    params = build_pd({**paper_point(Critic.PD), "z_k1": 3.0})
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
    assert build_fuzzy(paper_point(Critic.FUZZY)).options_for(flight) is flight
    # Flying the file is flying the preset with those values set by hand and the same tables.
    tables_only = write_critic_file(build_fuzzy(paper_point(Critic.FUZZY)), tmp_path / "t.toml")
    base = FlightConfig(trajectory=Circle(), duration=1.5)
    by_file = run_flight(replace(base, controller=ACNFCController(cascade=flight, critic_params=str(path))))
    by_hand = run_flight(replace(base, controller=ACNFCController(
        cascade=flight.replace(critic_dead_zone=0.5, leakage=0.35), critic_params=str(tables_only))))
    preset = run_flight(replace(base, controller=ACNFCController(cascade=flight, critic_params=str(tables_only))))
    assert np.array_equal(by_file.state, by_hand.state)
    assert not np.array_equal(by_file.state, preset.state)


def test_learning_options_are_refused_where_the_preset_has_the_switch_off(tmp_path):
    path = write_critic_file(build_pd(_learning_point(Critic.PD, 1.0, 0.2)), tmp_path / "pd.toml")
    with pytest.raises(ValueError) as caught:
        ACNFCController(critic=Critic.PD, critic_params=str(path))  # the reproduction preset: no dead-zone
    message = str(caught.value)
    assert "\n" not in message and message.startswith(f"critic_params: {path}: it sets critic_dead_zone = 1")
    assert "--variant flight" in message
    # A value equal to the switch's "off" is no change and is accepted anywhere.
    off = write_critic_file(build_pd(_learning_point(Critic.PD, 0.0, 0.0)), tmp_path / "off.toml")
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
