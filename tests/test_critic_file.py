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
from sims.config import ACNFCController, FlightConfig
from sims.run import run_flight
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
