"""The fused cascade kernel (acnfc/_fused.py) against the interpreted ``ACNFCCascade.step``, bit for bit.

Both paths run the same IEEE operations in the same order, and both call the same compiled exp and libm
trigonometry, so the comparison is exact (``==`` on every float), for every option set the kernel supports.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from acnfc import _fastpath, _fused
from acnfc.cascade import (ACNFCCascade, AttitudeOutput, CascadeOptions, ErrorRate, PositionOutput, Seed,
                           ThrustOutput, YJacobian)
from acnfc.critics import Aggregation, Critic, Defuzzification, FuzzyAnd, Implication, MamdaniOptions
from acnfc.learning import LearningRateMode
from models.state import State
from sims.trajectory import Reference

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
                              float(rng.normal(0.0, 0.3)), float(rng.normal(0.0, 0.2)))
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


def test_the_flight_preset_runs_the_interpreted_path() -> None:
    # Its robust switches (leakage, dead-zone, projection, ...) are not in the kernel.
    assert not _fused.supports(CascadeOptions.flight())
    assert ACNFCCascade(Critic.FUZZY, CascadeOptions.flight())._fused is None
