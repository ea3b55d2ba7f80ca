"""The critic search space (acnfc/tuning.py): every point builds a valid critic, hand-built invalid ones are refused."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from acnfc.cascade import CascadeOptions
from acnfc.critic_file import check_duration, late_breakpoint
from acnfc.critics import Critic, FuzzyCritic
from acnfc.learning import LearningRateSchedule
from acnfc.membership import MFKind
from acnfc.tables import FUZZY_CRITIC_TABLES, LEARNING_RATES, PD_CRITIC_GAINS, Axis
from acnfc.tuning import (FUZZY_GAIN_SPACE, FUZZY_SCALING_SPACE, FUZZY_SLOPE_SPACE, FUZZY_SPACE,
                          HALF_SPAN_BREAKPOINTS, HORIZON_BREAKPOINTS, LEARNING_SPACE, LEGACY_BREAKPOINTS,
                          MIN_COVERAGE, PD_SPACE, OddRules, SymmetricInput, SymmetricOutput, build, build_fuzzy,
                          build_pd, critic_slopes, paper_point, space_of)


H = 20.0  # s: the horizon the x/y breakpoints are relative to (5 s and 10 s at the start point)


def _points(space):
    return st.fixed_dictionaries({
        p.name: (st.integers(int(p.low), int(p.high)) if p.integer
                 else st.floats(p.low, p.high, allow_nan=False, allow_infinity=False))
        for p in space})


def _check_partition_symmetric(partition, n):
    sets = partition.sets
    assert len(sets) == n
    centers = [mf.center for mf in sets]
    assert centers == sorted(centers) and len(set(centers)) == n  # strictly ordered breakpoints
    for a, b in zip(sets, reversed(sets)):  # mirror symmetry: c -> -c, sigmoid slope -> -slope
        assert a.kind is b.kind and a.center == -b.center
        assert a.sigma == (-b.sigma if a.kind is MFKind.SIGMOID else b.sigma)


@settings(max_examples=60, deadline=None)
@given(_points(FUZZY_SPACE + LEARNING_SPACE))
def test_every_fuzzy_point_builds_ordered_symmetric_covering_odd_critics(point):
    params = build_fuzzy(point, horizon_s=H)
    assert set(params.critic_tables) == {Axis.X, Axis.Y, Axis.Z, Axis.PHI, Axis.THETA}
    for axis, table in params.critic_tables.items():
        for partition in (table.inputs.error, table.inputs.error_rate):
            _check_partition_symmetric(partition, 3)
            # Coverage over the whole line (the claim of SymmetricInput): the largest membership never
            # falls below exp(-2), checked on a grid from far outside to the middle.
            c = partition.sets[2].center
            x = np.linspace(-20 * c, 20 * c, 4001)
            assert partition.memberships(x).max(axis=0).min() >= MIN_COVERAGE * (1 - 1e-12)
        _check_partition_symmetric(table.output, 5)
        rules = np.array(table.rules)
        assert (rules == rules.T).all() and (rules == np.vectorize(
            {"NB": "PB", "NS": "PS", "Z": "Z", "PS": "NS", "PB": "NB"}.get)(rules[::-1, ::-1])).all()
        critic = FuzzyCritic(table)
        e = np.array([0.0, 0.3, -1.1, 2.0]) * c
        de = np.array([0.0, -0.7, 0.4, 3.0]) * table.inputs.error_rate.sets[2].center
        r = critic.evaluate(e, de)
        # Odd symmetry of the critic output r(-e, -de) = -r(e, de), to the centroid's rounding.
        np.testing.assert_allclose(critic.evaluate(-e, -de), -r, atol=1e-12)
        assert abs(critic(0.0, 0.0)) <= 1e-15
        schedule = params.learning_rates[axis]
        assert all(rate > 0 for rate in schedule.rates)
        assert list(schedule.breakpoints_s) == sorted(set(schedule.breakpoints_s))


@settings(max_examples=60, deadline=None)
@given(_points(PD_SPACE + LEARNING_SPACE))
def test_every_pd_point_builds_positive_gains(point):
    params = build_pd(point, horizon_s=H)
    # The learning dimensions become the cascade's options, and any value in range is a valid one.
    assert dict(params.learning_options) == {"critic_dead_zone": point["dead_zone"], "leakage": point["leakage"]}
    CascadeOptions.flight().replace(**params.learning_options)
    assert params.options_for(CascadeOptions.flight()).critic_dead_zone == point["dead_zone"]
    for axis, gains in params.pd_gains.items():
        assert gains.k1 > 0 and gains.k2 > 0
        ratio = gains.k1 / PD_CRITIC_GAINS[axis].k1
        assert 0.25 * (1 - 1e-12) <= ratio <= 4 * (1 + 1e-12)


def test_the_paper_point_is_the_paper_but_for_the_xy_breakpoints():
    fuzzy = build_fuzzy(paper_point(Critic.FUZZY), horizon_s=H)
    for axis, table in fuzzy.critic_tables.items():
        paper = FUZZY_CRITIC_TABLES[axis]  # the same numbers, bit for bit (only the sources' names differ)
        assert table.inputs.error.sets == paper.inputs.error.sets
        assert table.inputs.error_rate.sets == paper.inputs.error_rate.sets
        assert table.output.sets == FUZZY_CRITIC_TABLES[axis].output.sets
        assert table.rules == FUZZY_CRITIC_TABLES[axis].rules
        if axis in (Axis.X, Axis.Y):  # Table 7's rates, switching at T / 4 and T / 2 (HALF_SPAN_BREAKPOINTS)
            assert fuzzy.learning_rates[axis] == LearningRateSchedule(LEARNING_RATES[axis].rates, (H / 4, H / 2))
        else:
            assert fuzzy.learning_rates[axis] == LEARNING_RATES[axis]
    pd = build_pd(paper_point(Critic.PD), horizon_s=H)
    assert pd.learning_rates == fuzzy.learning_rates
    assert build_pd(paper_point(Critic.PD), horizon_s=40.0).learning_rates[Axis.X] == LEARNING_RATES[Axis.X]  # T/4, T/2
    assert dict(pd.pd_gains) == {a: PD_CRITIC_GAINS[a] for a in pd.pd_gains}
    # With the learning dimensions, the paper point is also the flight preset's own dead-zone and leakage.
    flight = CascadeOptions.flight()
    for critic in Critic:
        assert build(critic, paper_point(critic, learning=True), horizon_s=H).options_for(flight) == flight


@pytest.mark.parametrize("make, message", [
    (lambda: SymmetricInput(0.0), "center must be a positive"),
    (lambda: SymmetricInput(1.0, width_ratio=0.4), "width_ratio must be >= 0.5"),
    (lambda: SymmetricInput(1.0, steepness=-1.0), "steepness must be a positive"),
    (lambda: SymmetricInput(math.nan), "center must be a positive"),
    (lambda: SymmetricOutput(0.45, inner_ratio=1.0), "inner_ratio b/a must be < 1"),
    (lambda: SymmetricOutput(-0.45), "scale must be a positive"),
    (lambda: OddRules(pz=0), "pz must be 1"),
    (lambda: OddRules(pz=2, pp=1), "pp must be between"),
    (lambda: OddRules(pz=1.0), "integer level"),
])
def test_hand_built_invalid_shapes_are_refused(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_out_of_range_or_missing_points_are_refused_naming_the_parameter():
    point = paper_point(Critic.FUZZY)
    with pytest.raises(ValueError, match="xy_e_width = 0.3 is outside"):
        build_fuzzy({**point, "xy_e_width": 0.3}, horizon_s=H)
    with pytest.raises(ValueError, match="z_rate is missing"):
        build_fuzzy({k: v for k, v in point.items() if k != "z_rate"}, horizon_s=H)
    with pytest.raises(ValueError, match="unknown critic parameter"):
        build_fuzzy({**point, "bogus": 1.0}, horizon_s=H)
    with pytest.raises(ValueError, match="dead_zone = 5.0 is outside"):
        build_fuzzy({**point, "dead_zone": 5.0}, horizon_s=H)
    with pytest.raises(ValueError, match="leakage = -0.1 is outside"):
        build_pd({**paper_point(Critic.PD), "leakage": -0.1}, horizon_s=H)


def test_the_scaling_space_scales_each_input_and_keeps_the_shapes():
    # 13 dimensions as the PD critic's: a scaling factor per input, Table 7's rates; Tables 4-6's shapes kept.
    assert len(FUZZY_SCALING_SPACE) == len(PD_SPACE) == 13
    paper = build_fuzzy(paper_point(Critic.FUZZY), horizon_s=H)
    scaled = build_fuzzy({**paper_point(Critic.FUZZY, space="scaling"), "xy_e_center": 2.0, "att_de_center": 0.5},
                         horizon_s=H)
    e, de = np.array([0.0, 0.01, -0.05, 0.3, -2.0]), np.array([0.0, -0.02, 0.04, 0.5, 1.0])
    for axis in Axis.X, Axis.Y:  # the error's universe doubled: r_scaled(2e, de) = r_paper(e, de)
        t, p = scaled.critic_tables[axis], paper.critic_tables[axis]
        np.testing.assert_allclose(FuzzyCritic(t).evaluate(2 * e, de), FuzzyCritic(p).evaluate(e, de), rtol=1e-12,
                                   atol=1e-15)
        assert t.inputs.error_rate.sets == p.inputs.error_rate.sets and t.output.sets == p.output.sets
        assert t.rules == p.rules
    for axis in Axis.PHI, Axis.THETA:  # the error rate's universe halved
        t, p = scaled.critic_tables[axis], paper.critic_tables[axis]
        np.testing.assert_allclose(FuzzyCritic(t).evaluate(e, de / 2), FuzzyCritic(p).evaluate(e, de), rtol=1e-12,
                                   atol=1e-15)
    assert scaled.critic_tables[Axis.Z].inputs.error.sets == paper.critic_tables[Axis.Z].inputs.error.sets
    # A point of neither space is refused naming what is missing.
    with pytest.raises(ValueError, match="is missing"):
        build_fuzzy({k: v for k, v in paper_point(Critic.FUZZY, space="scaling").items() if k != "z_rate"},
                    horizon_s=H)


def test_the_slope_space_puts_the_fuzzy_slopes_on_the_pd_critics_scale():
    # The PD space's 13 dimensions (the same names and ranges: k1, k2 multipliers of Table 3) and a saturation per
    # group: 16. For PD, --space slopes is the PD space itself.
    assert len(FUZZY_SLOPE_SPACE) == 16 and space_of(Critic.PD, space="slopes") == PD_SPACE
    pd_rows = {p.name: p for p in PD_SPACE}
    for p in FUZZY_SLOPE_SPACE:
        if p.name in pd_rows:
            assert (p.low, p.high, p.paper, p.log) == (pd_rows[p.name].low, pd_rows[p.name].high,
                                                       pd_rows[p.name].paper, pd_rows[p.name].log)
    assert sorted(set(p.name for p in FUZZY_SLOPE_SPACE) - set(pd_rows)) == ["att_out_scale", "xy_out_scale",
                                                                               "z_out_scale"]
    point = {**paper_point(Critic.FUZZY, space="slopes"), "xy_k1": 3.0, "z_k2": 0.5, "att_out_scale": 0.25}
    params = build_fuzzy(point, horizon_s=H)
    paper = FUZZY_CRITIC_TABLES
    for axis, table in params.critic_tables.items():
        k1 = PD_CRITIC_GAINS[axis].k1 * (3.0 if axis in (Axis.X, Axis.Y) else 1.0)
        k2 = PD_CRITIC_GAINS[axis].k2 * (0.5 if axis is Axis.Z else 1.0)
        np.testing.assert_allclose(critic_slopes(table), (k1, k2), rtol=1e-9)  # the slopes are the point's
        scale = 0.25 if axis in (Axis.PHI, Axis.THETA) else 1.0
        assert table.output.sets[-1].center == pytest.approx(paper[axis].output.sets[-1].center * scale, rel=1e-15)
        assert table.rules == paper[axis].rules
        for mine, theirs in ((table.inputs.error, paper[axis].inputs.error),
                             (table.inputs.error_rate, paper[axis].inputs.error_rate)):
            assert SymmetricInput.of(mine).width_ratio == pytest.approx(SymmetricInput.of(theirs).width_ratio)
            assert SymmetricInput.of(mine).steepness == pytest.approx(SymmetricInput.of(theirs).steepness)
        # Where r saturates: far from zero error r tends to the output's centroid bound, which scales with the
        # outer centre (a quarter of the paper's for phi, theta), however steep the slope.
        critic, far = FuzzyCritic(table), 50.0 * table.inputs.error.sets[2].center
        assert 0.5 * table.output.sets[-1].center < critic(far, 0.0) <= table.output.sets[-1].center * 1.2
    # Every point of the space builds, with slopes within the declared range.
    with pytest.raises(ValueError, match="xy_out_scale = 5.0 is outside"):
        build_fuzzy({**point, "xy_out_scale": 5.0}, horizon_s=H)


@settings(max_examples=25, deadline=None)
@given(_points(FUZZY_SLOPE_SPACE + LEARNING_SPACE))
def test_every_slope_point_builds_symmetric_critics_with_its_slopes(point):
    params = build_fuzzy(point, horizon_s=H)
    for axis, table in params.critic_tables.items():
        for partition in (table.inputs.error, table.inputs.error_rate):
            _check_partition_symmetric(partition, 3)
        _check_partition_symmetric(table.output, 5)
        group = "xy" if axis in (Axis.X, Axis.Y) else "z" if axis is Axis.Z else "att"
        np.testing.assert_allclose(critic_slopes(table), (PD_CRITIC_GAINS[axis].k1 * point[f"{group}_k1"],
                                                          PD_CRITIC_GAINS[axis].k2 * point[f"{group}_k2"]), rtol=1e-7)


def test_the_gain_space_is_the_pd_space_and_builds_fuzzy_critics_with_those_slopes():
    # The two critics' searches differ only in the critic they build: the same rows, names, ranges and paper
    # values, so a seeded sampler proposes the same first points to both.
    def rows(space):  # all but the help text, which says what each critic does with the value
        return [(p.name, p.low, p.high, p.paper, p.log, p.integer) for p in space]

    assert rows(FUZZY_GAIN_SPACE) == rows(PD_SPACE)
    assert rows(space_of(Critic.FUZZY, True, "gains")) == rows(space_of(Critic.PD, True))
    point = {**paper_point(Critic.PD), "att_k1": 2.0, "xy_k2": 0.3}
    fuzzy, pd = build(Critic.FUZZY, point, horizon_s=H), build(Critic.PD, point, horizon_s=H)
    assert fuzzy.critic is Critic.FUZZY and pd.critic is Critic.PD and fuzzy.learning_rates == pd.learning_rates
    for axis, table in fuzzy.critic_tables.items():
        np.testing.assert_allclose(critic_slopes(table), (pd.pd_gains[axis].k1, pd.pd_gains[axis].k2), rtol=1e-9)
        assert table.output.sets == FUZZY_CRITIC_TABLES[axis].output.sets  # Table 5 kept: no saturation knob
        assert table.rules == FUZZY_CRITIC_TABLES[axis].rules


SPACE_NAMES = ["full", "scaling", "slopes", "gains", "pd"]


def _named_points():
    return st.sampled_from(SPACE_NAMES).flatmap(lambda name: st.tuples(
        st.just(name), _points(PD_SPACE if name == "pd" else space_of(Critic.FUZZY, space=name))))


@settings(max_examples=80, deadline=None)
@given(_named_points(), st.floats(1.0, 600.0))
def test_every_point_switches_its_rates_within_the_first_half_of_the_training_horizon(named_point, horizon_s):
    # The breakpoints are relative to the horizon the split gives: 0 < t1 < t2 <= T / 2, so the last x/y rate, the
    # one that acts after the horizon, is flown for at least T / 2 of every training flight, and no built critic
    # is refused by a flight of any length (acnfc.critic_file.check_duration).
    name, point = named_point
    params = build(Critic.PD if name == "pd" else Critic.FUZZY, point,
                   {"training": ["a/b/seed0"], "training_horizon_s": horizon_s})
    t1, t2 = params.learning_rates[Axis.X].breakpoints_s
    assert 0.0 < t1 < t2 <= horizon_s / 2 and params.learning_rates[Axis.Y].breakpoints_s == (t1, t2)
    assert horizon_s - t2 >= horizon_s / 2  # the last segment of a training flight of length T
    assert late_breakpoint(params) is None
    check_duration(params, 10 * horizon_s)


def test_every_space_searches_the_half_span_breakpoints_only():
    for name in SPACE_NAMES:
        rows = PD_SPACE if name == "pd" else space_of(Critic.FUZZY, space=name)
        names = {p.name for p in rows}
        assert {p.name for p in HALF_SPAN_BREAKPOINTS} <= names, name
        assert not names & {p.name for p in HORIZON_BREAKPOINTS + LEGACY_BREAKPOINTS}, name


def test_the_breakpoints_scale_with_the_horizon_and_earlier_forms_still_build():
    point = paper_point(Critic.PD)
    assert build_pd(point, horizon_s=20.0).learning_rates[Axis.X].breakpoints_s == (5.0, 10.0)
    assert build_pd(point, horizon_s=60.0).learning_rates[Axis.X].breakpoints_s == (15.0, 30.0)
    early = build_pd({**point, "xy_break1_ratio": 0.25, "xy_break2_half": 0.5}, horizon_s=20.0)
    assert early.learning_rates[Axis.X].breakpoints_s == (1.25, 5.0)
    with pytest.raises(ValueError, match="relative to the training horizon: give horizon_s"):
        build_pd(point)
    others = {k: v for k, v in point.items() if not k.startswith("xy_break")}
    # A committed equal-effort study's point: fractions of the whole horizon (t2 up to T), as they built before.
    fractions = others | {"xy_break1_frac": 0.5, "xy_break2_frac": 1.0}
    assert build_pd(fractions, horizon_s=20.0).learning_rates[Axis.X] == LEARNING_RATES[Axis.X]  # Table 7 exactly
    half = build_pd({**fractions, "xy_break2_frac": 0.5}, horizon_s=20.0)
    assert half.learning_rates[Axis.X].breakpoints_s == (10.0, 15.0)
    with pytest.raises(ValueError, match="xy_break1_frac and xy_break2_frac are relative to the training horizon"):
        build_pd(fractions)
    # A committed study's point, the breakpoints in seconds (searched before they were bounded by the horizon).
    legacy = others | {"xy_break1_s": 7.5, "xy_gap_s": 14.0}
    assert build_pd(legacy).learning_rates[Axis.X].breakpoints_s == (7.5, 21.5)
    assert build_fuzzy({k: v for k, v in paper_point(Critic.FUZZY, space="gains").items()
                        if not k.startswith("xy_break")} | {"xy_break1_s": 10.0, "xy_gap_s": 10.0}).point
    for mixed in ({**point, "xy_break1_s": 7.5}, {**point, "xy_break1_frac": 0.5}, {**fractions, "xy_gap_s": 3.0}):
        with pytest.raises(ValueError, match="unknown critic parameter"):
            build_pd(mixed, horizon_s=20.0)  # two forms at once
    with pytest.raises(ValueError, match="xy_break2_half = 1.5 is outside"):
        build_pd({**point, "xy_break2_half": 1.5}, horizon_s=20.0)  # t2 = 15 s: after T / 2
