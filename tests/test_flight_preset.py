"""The flight preset's switches (acnfc.cascade.CascadeOptions.flight): each does what it says, defaults untouched."""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np
import pytest

from acnfc.kernels import fastpath as _fastpath
from acnfc.cascade import ACNFCCascade, CascadeOptions, LoopGains
from acnfc.controller import PDSeed
from acnfc.critics import Critic
from acnfc.learning import consequent_update, dead_zone, leak_and_project, normalised_gain
from acnfc.tables import LEARNING_RATES, Axis
from models.state import State
from sims.trajectory import Reference

ROBUST_FIELDS = ("tilt_limit", "yaw_rotation", "reference_feedforward", "jerk_feedforward", "attitude_reference_filter", "gains", "leakage",
                 "critic_dead_zone", "consequent_bound", "normalised_learning", "saturation_freeze", "exact_tilt",
                 "drag_feedforward", "tilt_acceleration_feedforward", "acceleration_observer", "moment_observer",
                 "body_feedforward", "rejoin")


def _loop(**robust) -> "object":
    from acnfc.controller import ACNFC
    from acnfc.critics import PDCritic
    from acnfc.tables import NETWORK_INPUTS, PD_CRITIC_GAINS
    from acnfc.tsk import TSKNetwork

    return ACNFC(TSKNetwork(NETWORK_INPUTS[Axis.Z]), PDCritic(PD_CRITIC_GAINS[Axis.Z]), LEARNING_RATES[Axis.Z],
                 jacobian_sign=1, initial_consequents=PDSeed(4.0, 2.0), **robust)


def test_defaults_are_the_reproduction_and_the_preset_differs_in_each_switch():
    default, flight = CascadeOptions(), CascadeOptions.flight()
    assert default.leakage == 0.0 and default.critic_dead_zone == 0.0 and default.consequent_bound == 0.0
    assert not (default.jerk_feedforward or default.normalised_learning or default.saturation_freeze)
    assert default.attitude_reference_filter is None and default.gains == LoopGains()
    for name in ROBUST_FIELDS:
        assert getattr(flight, name) != getattr(default, name), name
        ablated = flight.without(name)
        changed = [f.name for f in fields(flight) if getattr(ablated, f.name) != getattr(flight, f.name)]
        assert changed == [name]
    with pytest.raises(ValueError, match="no field"):
        flight.without("nonsense")


def test_leakage_pulls_the_consequents_toward_the_seed_when_the_critic_is_zero():
    loop = _loop(leakage=0.01)
    for k in range(20):  # learn something: consequents leave the seed
        loop.step(0.0, 0.3, -0.2)
    seed = loop.initial_consequents
    before = loop.consequents - seed
    assert np.abs(before).max() > 1e-3
    for _ in range(50):  # e = e_dot = 0: the PD critic is exactly 0, Eq. 18 adds nothing
        loop.step(0.0, 0.0, 0.0)
    np.testing.assert_allclose(loop.consequents - seed, before * 0.99**50, rtol=1e-9, atol=1e-15)


def test_without_leakage_the_zero_critic_keeps_what_was_learned():
    loop = _loop()
    for _ in range(20):
        loop.step(0.0, 0.3, -0.2)
    learned = loop.consequents
    for _ in range(50):
        loop.step(0.0, 0.0, 0.0)
    np.testing.assert_array_equal(loop.consequents, learned)


def test_dead_zone_zeroes_the_update_below_its_width_and_shifts_it_above():
    width = 0.5  # PD critic of z: r = 1.0 e + 0.3 e_dot
    loop = _loop(dead_zone=width)
    seed = loop.consequents
    loop.step(0.0, 0.4, 0.3)  # r = 0.49 < width
    np.testing.assert_array_equal(loop.consequents, seed)
    loop.step(0.0, 0.8, 0.0)  # r = 0.8: learns from r - width = 0.3
    firing = loop.diagnostics.firing_strengths
    expected = seed + consequent_update(firing, 0.8, 0.0, 0.8 - width, LEARNING_RATES[Axis.Z](0.0), 1.0)
    np.testing.assert_allclose(loop.consequents, expected, rtol=1e-12)
    assert dead_zone(-0.7, 0.5) == pytest.approx(-0.2) and dead_zone(0.3, 0.5) == 0.0 and dead_zone(0.3, 0.0) == 0.3


def test_normalised_learning_divides_the_gain_by_the_regressor_size():
    loop = _loop(normalisation=(0.1, 0.5))
    seed = loop.consequents
    e, e_dot = 0.3, -0.4
    loop.step(0.0, e, e_dot)
    r = 1.0 * e + 0.3 * e_dot
    eta = LEARNING_RATES[Axis.Z](0.0)
    factor = 1.0 / (1.0 + (e / 0.1) ** 2 + (e_dot / 0.5) ** 2)
    expected = seed + consequent_update(loop.diagnostics.firing_strengths, e, e_dot, r, eta, 1.0) * factor
    np.testing.assert_allclose(loop.consequents, expected, rtol=1e-12)
    assert normalised_gain(2.0, 0.0, 0.0) == 2.0


def test_projection_keeps_the_consequents_within_the_bound():
    radius = 0.05
    loop = _loop(projection_radius=radius)
    free = _loop()
    seed = loop.initial_consequents
    for k in range(200):
        e, e_dot = 0.5 * math.sin(0.1 * k), 0.5 * math.cos(0.1 * k)
        loop.step(0.0, e, e_dot)
        free.step(0.0, e, e_dot)
        assert np.linalg.norm(loop.consequents - seed) <= radius * (1.0 + 1e-12)
    assert np.linalg.norm(free.consequents - seed) > 10 * radius  # the bound was active, not vacuous
    assert np.linalg.norm(loop.consequents - seed) == pytest.approx(radius, rel=1e-9)


def test_leak_and_project_kernel_matches_the_plain_reference():
    rng = np.random.default_rng(3)
    w, seed = rng.normal(size=27), rng.normal(size=27)
    for leakage, radius in ((0.0, 0.3), (0.02, 0.0), (0.02, 0.3), (0.02, 100.0)):
        buffer = _fastpath.buffer(w)
        _fastpath.leak_and_project(buffer, _fastpath.buffer(seed), 27, leakage, radius)
        expected = leak_and_project(w.reshape(9, 3), seed.reshape(9, 3), leakage, radius).ravel()
        # Same operations in the same order, except numpy's pairwise sum of squares in the reference's norm.
        np.testing.assert_allclose(np.asarray(buffer), expected, rtol=1e-14, atol=1e-15)


def test_adapt_false_skips_the_update_exactly():
    loop = _loop()
    seed = loop.consequents
    effort = loop.step(0.0, 0.3, 0.1, adapt=False)
    np.testing.assert_array_equal(loop.consequents, seed)
    assert effort == pytest.approx(4.0 * 0.3 + 2.0 * 0.1)  # the seed's PD law still acts


def _reference(t: float) -> Reference:
    return Reference((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


@pytest.mark.parametrize("freeze", [True, False])
def test_saturation_freeze_stops_learning_while_the_mixer_would_clip(freeze):
    cascade = ACNFCCascade(Critic.PD, CascadeOptions(saturation_freeze=freeze))
    low = State.hover(0.0, 0.0, -3.0)  # 3 m below the reference: U1 far above 4 T_max
    command = cascade.step(0.0, low, _reference(0.0))
    assert cascade.saturates(*command.controls)
    before = [loop.consequents for loop in cascade.loops.values()]
    cascade.step(0.01, low, _reference(0.01))
    after = [loop.consequents for loop in cascade.loops.values()]
    frozen = all(np.array_equal(a, b) for a, b in zip(before, after))
    assert frozen is freeze
    # Back in range, learning resumes.
    near = State.hover(0.0, 0.0, -0.01)
    command = cascade.step(0.02, near, _reference(0.02))
    assert not cascade.saturates(*command.controls)
    z_before = cascade.loops[Axis.Z].consequents
    cascade.step(0.03, near, _reference(0.03))
    assert not np.array_equal(cascade.loops[Axis.Z].consequents, z_before)


def test_jerk_feedforward_enters_the_attitude_error_rate():
    """With the reference's jerk and no error, the attitude e_dot is the jerk's tilt rate j_x / g."""
    options = CascadeOptions(reference_feedforward=True, jerk_feedforward=True, attitude_reference_filter=0.05)

    class Ref:
        position, velocity, acceleration = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        jerk, yaw, yaw_rate = (0.981, 0.0, 0.0), 0.0, 0.0

    cascade = ACNFCCascade(Critic.PD, options)
    cascade.step(0.0, State.hover(), Ref())
    assert cascade.loops[Axis.THETA].diagnostics.error_rate == pytest.approx(0.1, rel=1e-12)
    plain = ACNFCCascade(Critic.PD, options.without("jerk_feedforward"))
    plain.step(0.0, State.hover(), Ref())
    assert plain.loops[Axis.THETA].diagnostics.error_rate == 0.0


def test_flight_preset_is_bit_identical_run_to_run():
    from sims.effects.plan import EffectPlan
    from sims.flight.loop import fly
    from sims.plant import QuadrotorPlant
    from sims.trajectory import Spiral

    plant = QuadrotorPlant()
    noise = np.random.default_rng(0).normal(size=(100, 12)) * 1e-3
    a = fly(plant, ACNFCCascade(Critic.FUZZY, CascadeOptions.flight()), Spiral(), duration=1.0, inputs=EffectPlan(measurement_noise=noise))
    b = fly(plant, ACNFCCascade(Critic.FUZZY, CascadeOptions.flight()), Spiral(), duration=1.0, inputs=EffectPlan(measurement_noise=noise))
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_array_equal(a.controls, b.controls)


_CASCADE_SCRIPT = """
import json, sys
import numpy as np
import acnfc
from acnfc.cascade import ACNFCCascade, CascadeOptions
from acnfc.critics import Critic
from models.state import State
from sims.trajectory import Spiral
assert not acnfc.KERNELS_COMPILED
rng = np.random.default_rng(7)
out = {}
for critic in Critic:
    cascade = ACNFCCascade(critic, CascadeOptions.flight())
    controls = []
    for k, noise in enumerate(rng.normal(size=(40, 12)) * 0.05):
        state = State(*(np.array([0, 0, 0, 0, 0.5, 0.1, 0, 0, 0, 0, 0, 0]) + noise))
        controls.append(list(cascade.step(0.01 * k, state, Spiral()(0.01 * k)).controls))
    out[critic.name] = [controls, [loop.consequents.ravel().tolist() for loop in cascade.loops.values()]]
json.dump(out, sys.stdout)
"""


def test_flight_preset_runs_the_same_compiled_and_interpreted():
    """The robust switches run partly outside the kernels (gain shaping in Python, leak_and_project its own
    kernel): compiled and interpreted (NUMBA_DISABLE_JIT=1) give the same flight to the existing 1e-13."""
    import json
    import os
    import subprocess
    import sys

    from models.state import State
    from sims.trajectory import Spiral

    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    done = subprocess.run([sys.executable, "-c", _CASCADE_SCRIPT], env=env, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    interpreted = json.loads(done.stdout)
    rng = np.random.default_rng(7)
    for critic in Critic:
        cascade = ACNFCCascade(critic, CascadeOptions.flight())
        controls = []
        for k, noise in enumerate(rng.normal(size=(40, 12)) * 0.05):
            state = State(*(np.array([0, 0, 0, 0, 0.5, 0.1, 0, 0, 0, 0, 0, 0]) + noise))
            controls.append(list(cascade.step(0.01 * k, state, Spiral()(0.01 * k)).controls))
        ref_controls, ref_consequents = interpreted[critic.name]
        # Only exp may differ (numba's intrinsic against libm), as in tests/test_acnfc_fastpath.py.
        np.testing.assert_allclose(controls, ref_controls, rtol=1e-13, atol=1e-15)
        for loop, ref in zip(cascade.loops.values(), ref_consequents):
            np.testing.assert_allclose(loop.consequents.ravel(), ref, rtol=1e-13, atol=1e-15)
