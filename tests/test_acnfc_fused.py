"""The fused cascade kernel (acnfc/kernels/fused.py) against the interpreted ``ACNFCCascade.step``, bit for bit.

Both paths run the same IEEE operations in the same order, and both call the same compiled exp and libm
trigonometry, so the comparison is exact (``==`` on every float), for every option set the kernel supports.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from acnfc.kernels import fastpath as _fastpath
from acnfc.kernels import fused as _fused
from acnfc.critic_file import read_critic_file
from acnfc.cascade import (ACNFCCascade, AttitudeOutput, CascadeOptions, ErrorRate, PositionOutput, Seed,
                           ThrustOutput, YJacobian)
from acnfc.critics import Aggregation, Critic, Defuzzification, FuzzyAnd, Implication, MamdaniOptions
from acnfc.learning import LearningRateMode
from models.state import State
from sims.trajectory import Circle, Reference

pytestmark = pytest.mark.skipif(not _fastpath.COMPILED, reason="the fused kernel needs numba")

OPTION_SETS = {
    "reproduction": CascadeOptions(),
    "literal": CascadeOptions.literal(),
    "robust": CascadeOptions.robust(),
    "acceleration-outputs": CascadeOptions(position_output=PositionOutput.ACCELERATION,
                                           thrust_output=ThrustOutput.FORCE, y_jacobian=YJacobian.PAPER,
                                           attitude_output=AttitudeOutput.ANGULAR_ACCELERATION),
    "feedforward-yaw": CascadeOptions(reference_feedforward=True, yaw_rotation=True, tilt_limit=0.3,
                                      thrust_tilt_floor=0.9, position_learning=LearningRateMode.PER_SECOND),
    "feedforward-acceleration": CascadeOptions(reference_feedforward=True,
                                               position_output=PositionOutput.ACCELERATION,
                                               thrust_output=ThrustOutput.FORCE, seed=Seed.ZERO),
    "finite-difference": CascadeOptions(error_rate=ErrorRate.FINITE_DIFFERENCE, tilt_limit=None),
    "product-sum": CascadeOptions(mamdani=MamdaniOptions(
        and_operator=FuzzyAnd.PRODUCT, implication=Implication.PRODUCT, aggregation=Aggregation.SUM,
        defuzzification=Defuzzification.CENTROID_SAMPLE_SUM)),
    "max-product": CascadeOptions(mamdani=MamdaniOptions(implication=Implication.PRODUCT)),
    "bounded-sum": CascadeOptions(mamdani=MamdaniOptions(aggregation=Aggregation.BOUNDED_SUM)),
    "product-and-max-min": CascadeOptions(mamdani=MamdaniOptions(and_operator=FuzzyAnd.PRODUCT)),
    # The flight preset's switches with the other outputs and e_dot: no jerk rate with acceleration outputs,
    # no reference rate at all by finite difference, the freeze on the inertia-scaled U2..U4.
    "flight": CascadeOptions.flight(),
    "flight-acceleration-outputs": CascadeOptions.flight().replace(
        position_output=PositionOutput.ACCELERATION, attitude_output=AttitudeOutput.ANGULAR_ACCELERATION,
        attitude_learning=LearningRateMode.PER_SAMPLE),
    "flight-finite-difference": CascadeOptions.flight().replace(error_rate=ErrorRate.FINITE_DIFFERENCE),
    "robust-switches-alone": CascadeOptions(leakage=1.0, critic_dead_zone=0.5, consequent_bound=0.1,
                                            normalised_learning=True, normalisation_scales=(0.3, 0.2, 0.05, 0.5),
                                            saturation_freeze=True, attitude_reference_filter=0.05),
    # The precision switches (all three in the flight preset): each alone on the preset before them, the exact
    # tilt and the drag with a force output, and without the jerk's rate (the tilt acceleration is then 0).
    "flight-small-angle": CascadeOptions.flight().replace(exact_tilt=False, drag_feedforward=False,
                                                          tilt_acceleration_feedforward=False),
    "flight-exact-tilt-alone": CascadeOptions.flight().replace(drag_feedforward=False,
                                                               tilt_acceleration_feedforward=False),
    "flight-drag-alone": CascadeOptions.flight().replace(exact_tilt=False, tilt_acceleration_feedforward=False),
    "flight-tilt-acceleration-alone": CascadeOptions.flight().replace(exact_tilt=False, drag_feedforward=False),
    "precision-force-thrust": CascadeOptions.flight().replace(thrust_output=ThrustOutput.FORCE),
    "precision-without-jerk": CascadeOptions(reference_feedforward=True, exact_tilt=True, drag_feedforward=True,
                                             tilt_acceleration_feedforward=True, yaw_rotation=True),
    # The disturbance observers: both on the flight preset, each alone, with the small-angle tilt and no drag
    # model, on the reproduction default (no feed-forward: the translational estimate is kept, not used), and
    # with acceleration outputs and finite-difference e_dot.
    "flight-observers": CascadeOptions.flight().replace(acceleration_observer=0.1, moment_observer=0.05),
    "flight-acceleration-observer": CascadeOptions.flight().replace(acceleration_observer=0.1, moment_observer=None),
    "flight-moment-observer": CascadeOptions.flight().replace(acceleration_observer=None, moment_observer=0.05),
    "observers-small-angle": CascadeOptions.flight().replace(acceleration_observer=0.2, moment_observer=0.03,
                                                             exact_tilt=False, drag_feedforward=False),
    "observers-reproduction": CascadeOptions(acceleration_observer=0.1, moment_observer=0.05),
    "observers-acceleration-outputs": CascadeOptions.flight().replace(
        acceleration_observer=0.1, moment_observer=0.05, position_output=PositionOutput.ACCELERATION,
        attitude_output=AttitudeOutput.ANGULAR_ACCELERATION, thrust_output=ThrustOutput.FORCE,
        attitude_learning=LearningRateMode.PER_SAMPLE),
    "observers-finite-difference": CascadeOptions.flight().replace(
        acceleration_observer=0.1, moment_observer=0.05, error_rate=ErrorRate.FINITE_DIFFERENCE),
}


def _inputs(rng: np.random.Generator, n: int) -> list[tuple[float, State, Reference]]:
    """n periods of states scattered around a moving reference (open loop: any states will do)."""
    periods = []
    for k in range(n):
        t = 0.01 * k + (4.0 if k > n // 2 else 0.0)  # crosses Table 7's learning-rate breakpoints
        position = rng.normal(0.0, 1.0, 3)
        # Python floats, as the plant gives them (np.float64 would only change the repr in error messages).
        state = State(*np.concatenate([position, rng.normal(0.0, 0.5, 3), rng.normal(0.0, 0.2, 3),
                                       rng.normal(0.0, 0.5, 3)]).tolist())
        reference = Reference(tuple((position + rng.normal(0.0, 0.3, 3)).tolist()),
                              tuple(rng.normal(0.0, 0.5, 3).tolist()), tuple(rng.normal(0.0, 0.5, 3).tolist()),
                              float(rng.normal(0.0, 0.3)), float(rng.normal(0.0, 0.2)),
                              jerk=tuple(rng.normal(0.0, 1.0, 3).tolist()))
        periods.append((t, state, reference))
    return periods


def _interpreted(critic: Critic, options: CascadeOptions) -> ACNFCCascade:
    cascade = ACNFCCascade(critic, options)
    cascade._fused = None  # the reference path
    return cascade


def _assert_same_loops(fused: ACNFCCascade, interpreted: ACNFCCascade) -> None:
    for a, b in zip(fused._ordered, interpreted._ordered):
        assert np.array_equal(a.consequents, b.consequents)
        assert a.diagnostics == b.diagnostics  # t, e, e_dot, r, eta, firing strengths, norm, effort
        assert a.learning_signals() == b.learning_signals()


@pytest.mark.parametrize("critic", list(Critic))
@pytest.mark.parametrize("name", list(OPTION_SETS))
def test_fused_step_is_the_interpreted_step_bit_for_bit(name: str, critic: Critic) -> None:
    options = OPTION_SETS[name]
    fused = ACNFCCascade(critic, options)
    assert fused._fused is not None, "every option set here is one the kernel supports"
    interpreted = _interpreted(critic, options)
    periods = _inputs(np.random.default_rng(13), 60)
    for run in range(2):  # the second run after reset(): no memory survives it on either path
        for t, state, reference in periods:
            a, b = fused.step(t, state, reference), interpreted.step(t, state, reference)
            assert a == b  # controls, attitude references, learning diagnostics: exact
        _assert_same_loops(fused, interpreted)
        fused.reset()
        interpreted.reset()


def test_an_error_raises_what_the_interpreted_step_raises_and_leaves_the_same_state() -> None:
    fused, interpreted = ACNFCCascade(Critic.FUZZY), _interpreted(Critic.FUZZY, CascadeOptions())
    periods = _inputs(np.random.default_rng(3), 5)
    for t, state, reference in periods:
        assert fused.step(t, state, reference) == interpreted.step(t, state, reference)
    t, state, reference = periods[-1]
    broken = dataclasses.replace(state, phi=math.nan)  # the position loops step, the phi loop cannot
    errors = []
    for cascade in (fused, interpreted):
        with pytest.raises(ValueError, match="finite inputs") as raised:
            cascade.step(t + 0.01, broken, reference)
        errors.append(str(raised.value))
    assert errors[0] == errors[1]
    for a, b in zip(fused._ordered, interpreted._ordered):
        assert np.array_equal(a.consequents, b.consequents)
        assert (a.diagnostics is None) == (b.diagnostics is None) and a.diagnostics == b.diagnostics


def test_options_the_kernel_does_not_know_fall_back_to_the_interpreted_path() -> None:
    # A switch added to CascadeOptions after the kernel: supported at its default value only.
    Extended = dataclasses.make_dataclass("Extended", [("leak", float, dataclasses.field(default=0.0))],
                                          bases=(CascadeOptions,), frozen=True)
    assert _fused.supports(Extended())
    assert not _fused.supports(Extended(leak=0.1))
    assert ACNFCCascade(Critic.PD, Extended(leak=0.1))._fused is None
    assert ACNFCCascade(Critic.PD, Extended())._fused is not None
    for options in OPTION_SETS.values():
        assert _fused.supports(options)


# ------------------------------------------------------------------------ the flight preset, switch by switch
#: Every field the flight preset sets away from its ``CascadeOptions()`` value: the switches the ablation
#: (``CascadeOptions.without``, ``acnfc-<critic>-flight~<field>``) turns off one at a time.
FLIGHT_SWITCHES = tuple(f.name for f in dataclasses.fields(CascadeOptions)
                        if getattr(CascadeOptions.flight(), f.name) != getattr(CascadeOptions(), f.name))
CRITIC_FILES = Path(__file__).resolve().parents[1] / "critics"


def _flight_like_periods(n: int = 1000) -> list[tuple[float, State, Reference]]:
    """A circle flown open loop with a tracking error that makes every switch of the flight preset act.

    A start 3 m off the reference (tilt references at the limit, commands that saturate the rotors: the
    freeze), sensor-like noise on every state (errors inside the critic dead-zone), a burst of tilts beyond
    45 deg (the thrust tilt floor), yaw (the yaw rotation), the circle's acceleration and jerk (the
    feed-forwards), and from period 600 a steady error late in the flight (t >= 20 s, Table 7's largest
    x/y rate), which drives the x and y consequents to the projection bound.
    """
    rng = np.random.default_rng(5)
    circle = Circle(radius=2.0, angular_rate=1.2)
    offset = np.array([-2.5, 1.5, -1.0])
    periods = []
    for k in range(n):
        t = 0.01 * k + (20.0 if k >= 600 else 0.0)
        reference = circle(t)
        offset = 0.995 * offset + rng.normal(0.0, 0.004, 3)
        if 600 <= k < 900:
            offset = np.array([0.15, -0.12, 0.08])
        position = np.array(reference.position) - offset + rng.normal(0.0, 0.01, 3)
        velocity = np.array(reference.velocity) + rng.normal(0.0, 0.05, 3)
        attitude = rng.normal(0.0, 0.9 if 300 <= k < 330 else 0.05, 3)
        attitude[2] = 0.3 + rng.normal(0.0, 0.05)
        state = State(*np.concatenate([position, velocity, attitude, rng.normal(0.0, 0.3, 3)]).tolist())
        periods.append((t, state, reference))
    return periods


def _cascade(critic: Critic, options: CascadeOptions, tuned: bool) -> ACNFCCascade:
    extra = read_critic_file(CRITIC_FILES / f"{critic.value}-tuned.toml").cascade_arguments() if tuned else {}
    return ACNFCCascade(critic, options, **extra)


def _both(critic: Critic, options: CascadeOptions, periods, *, tuned: bool = False, activity: bool = False):
    """The commands of both paths over ``periods`` (checked equal, with what the loops learned) and, with
    ``activity``, per period whether the cascade is saturated, each loop's |r| <= its dead-zone, and each loop's
    consequents on the projection bound."""
    fused, interpreted = _cascade(critic, options, tuned), _cascade(critic, options, tuned)
    assert fused._fused is not None
    interpreted._fused = None
    commands, saturated, dead, bound = [], [], [], []
    for t, state, reference in periods:
        command = fused.step(t, state, reference)
        assert command == interpreted.step(t, state, reference), t
        commands.append(command)
        if activity:
            saturated.append(interpreted._saturated)
            dead.append([abs(loop._last[3]) <= loop._dead_zone for loop in interpreted._ordered])
            bound.append([np.linalg.norm(np.subtract(loop._w, loop._seed)) >= loop._projection_radius * (1.0 - 1e-12)
                          for loop in interpreted._ordered])
    _assert_same_loops(fused, interpreted)
    return commands, np.array(saturated), np.array(dead), np.array(bound)


def test_the_kernel_supports_the_flight_preset_and_every_ablation_of_it() -> None:
    for options in (CascadeOptions.flight(), *(CascadeOptions.flight().without(name) for name in FLIGHT_SWITCHES)):
        assert _fused.supports(options)
    assert ACNFCCascade(Critic.FUZZY, CascadeOptions.flight())._fused is not None


@pytest.mark.long
@pytest.mark.parametrize("critic", list(Critic))
def test_the_flight_preset_and_each_ablation_are_the_interpreted_path_bit_for_bit(critic: Critic) -> None:
    periods = _flight_like_periods()
    preset, *_ = _both(critic, CascadeOptions.flight(), periods)
    # Not vacuous: each mechanism acts in these periods (the freeze, the dead-zone, the projection), counted
    # without the disturbance observers: these open-loop periods draw new body rates every period (no vehicle's),
    # which the moment observer reads as disturbance moments that saturate nearly every command (and so freeze
    # the learning the other switches act on).
    observers = ("acceleration_observer", "moment_observer")
    before_observers = CascadeOptions.flight().replace(**dict.fromkeys(observers))
    base, saturated, dead, bound = _both(critic, before_observers, periods, activity=True)
    assert 50 < saturated.sum() < len(periods) - 50
    assert dead.any(axis=0).sum() >= 4  # r inside the dead-zone in at least 4 of the 6 loops
    assert bound[:, 0].sum() > 100  # the x consequents held on the projection bound
    for name in FLIGHT_SWITCHES:
        ablated, *_ = _both(critic, CascadeOptions.flight().without(name), periods)
        # ... and each switch changes the commands (U1..U4) somewhere: on the preset for the observers, on the
        # preset without them for the others (where their mechanisms act, above).
        if name in ("undelayed_moment_observer", "undelayed_acceleration_observer"):
            # These periods' rates are drawn at random, which the delay test reads as no evidence of undelayed
            # controls: it gives the fast constants up at once, and the ablation changes nothing here (both paths
            # agree, above); tests/test_delay_test.py flies them where they act.
            continue
        if name in observers:
            assert any(a.controls != b.controls for a, b in zip(preset, ablated)), name
        elif name == "tilt_acceleration_feedforward":  # body_feedforward's moments replace its own: off with it
            plain = before_observers.replace(body_feedforward=False)
            with_it, *_ = _both(critic, plain, periods)
            ablated, *_ = _both(critic, plain.without(name), periods)
            assert any(a.controls != b.controls for a, b in zip(with_it, ablated)), name
        else:
            ablated, *_ = _both(critic, before_observers.without(name), periods)
            assert any(a.controls != b.controls for a, b in zip(base, ablated)), name


@pytest.mark.parametrize("critic", list(Critic))
def test_the_flight_preset_with_the_tuned_critic_file_is_the_interpreted_path(critic: Critic) -> None:
    # critics/*-tuned.toml: what the flight studies produce (their own critic tables or gains and Table 7).
    periods = _flight_like_periods(400)
    tuned, *_ = _both(critic, CascadeOptions.flight(), periods, tuned=True)
    paper, *_ = _both(critic, CascadeOptions.flight(), periods)
    assert any(a.controls != b.controls for a, b in zip(tuned, paper))  # the file's values are in the kernel
