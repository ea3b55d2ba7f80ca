"""acnfc/delay_test.py: the observers' test for a control delay, alone and in the cascade."""

from __future__ import annotations

import collections
import dataclasses

import numpy as np
import pytest

from acnfc import delay_test as dt_module
from acnfc.cascade import ACNFCCascade, CascadeOptions
from acnfc.critics import Critic
from acnfc.delay_test import EVIDENCE, SIZE, WINDOW, delay_test
from models.state import State
from sims.trajectory import Reference

_DT = 0.01
_IX = _IY = 2.093e-5
_HOVER = Reference((0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, 0.0, jerk=(0.0, 0.0, 0.0))


def _controls(n: int, rng: np.random.Generator) -> np.ndarray:
    return 1e-4 * rng.standard_normal((n, 2))


def _run(delay: int, n: int, rng: np.random.Generator, noise: float = 0.0, disturbance=None) -> list[bool]:
    """The test's answers on a vehicle whose roll and pitch accelerations over each period are the realised
    controls of ``delay`` periods before (rad/s^2 residuals of the no-delay model, as ``_observe`` gives them)."""
    memory = [0.0] * SIZE
    u = _controls(n, rng)
    out = []
    for k in range(1, n):
        acting = u[k - 1 - delay] if k - 1 - delay >= 0 else np.zeros(2)
        extra = 0.0 if disturbance is None else disturbance(k)
        raw = (acting - u[k - 1]) / np.array([_IX, _IY]) + extra + noise * rng.standard_normal(2)
        out.append(delay_test(memory, raw[0], raw[1], u[k - 1][0], u[k - 1][1], _IX, _IY, _DT))
    return out


def test_without_delay_the_fast_constants_stay_from_the_second_period_on():
    answers = _run(0, 300, np.random.default_rng(1))
    assert answers[0] is False and all(answers[1:])


@pytest.mark.parametrize("delay", [1, 2, 3])
def test_a_control_delay_gives_them_up_at_once_and_for_good(delay):
    answers = _run(delay, 300, np.random.default_rng(2))
    assert not any(answers)


def test_after_the_window_a_disturbance_does_not_undo_the_decision():
    # A large random moment from 1.5 s on (a lost rotor, gusts) makes both models' innovations alike: inside the
    # window that would give the fast constants up; after it the decision holds.
    n = int(3.0 / _DT)
    def late(k):
        return 0.0 if k * _DT < WINDOW + 0.5 else 500.0 * np.sin(1.3 * k)
    answers = _run(0, n, np.random.default_rng(3), disturbance=late)
    assert all(answers[1:])
    def early(k):
        return 0.0 if k * _DT < WINDOW / 2 else 500.0 * np.sin(1.3 * k)
    answers = _run(0, n, np.random.default_rng(3), disturbance=early)
    assert any(answers) and not any(answers[int(WINDOW / _DT):])


def test_noise_that_hides_the_difference_gives_them_up():
    # Residual noise far larger than what a period of delay would change: no evidence that the controls act at
    # once, so the preset's constants stay (the noise cells, docs/robust.md).
    assert not any(_run(0, 300, np.random.default_rng(4), noise=1e3)[5:])


def _memory(e0: float, e1: float, periods: float) -> list[float]:
    """A test part-way: last controls 0 (and some), both models' low-passes at 0, mean squares e0, e1."""
    return [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, e0, e1, periods, 0.0]


@pytest.mark.parametrize(("e1", "kept"), [(1.9, False), (2.1, True)])
def test_the_no_delay_model_must_be_evidence_times_better(e1, kept):
    # A period that adds nothing (zero residuals, the same controls) scales both mean squares alike: the ratio
    # decides, EVIDENCE = 2, not 1 (docs/robust.md: "no better" kept a delayed noisy flight fast).
    assert EVIDENCE == 2.0
    memory = _memory(1.0, e1, 10.0)
    assert delay_test(memory, 0.0, 0.0, 0.0, 0.0, _IX, _IY, _DT) is kept
    assert memory[10] == (0.0 if kept else 1.0)


def test_after_the_window_the_ratio_no_longer_matters():
    memory = _memory(1.0, 1.0, WINDOW / _DT)
    assert delay_test(memory, 0.0, 0.0, 0.0, 0.0, _IX, _IY, _DT) is True


# ---------------------------------------------------------------------------------------------- in the cascade
def _fly(options: CascadeOptions, delay: int, n: int = 120, fused: bool = False) -> tuple[ACNFCCascade, list]:
    """The cascade on a rigid body that integrates Eq. 5's roll/pitch/yaw without coupling, its realised controls
    acting ``delay`` periods late, from a small tilt toward a hover reference."""
    cascade = ACNFCCascade(Critic.PD, options)
    if not fused:
        cascade._fused = None
    p = cascade.params
    state = State(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.05, -0.04, 0.0, 0.0, 0.0, 0.0)
    queue = collections.deque([(0.0, 0.0, 0.0)] * (delay + 1), maxlen=delay + 1)
    commands = []
    for k in range(n):
        command = cascade.step(k * _DT, state, _HOVER)
        commands.append(command.controls)
        u1, u2, u3, u4 = command.controls
        queue.append((u2, u3, u4))
        a2, a3, a4 = queue[0]
        pr, qr, rr = state.p + _DT * a2 / p.inertia_x, state.q + _DT * a3 / p.inertia_y, state.r + _DT * a4 / p.inertia_z
        state = dataclasses.replace(state, phi=state.phi + _DT * pr, theta=state.theta + _DT * qr,
                                    psi=state.psi + _DT * rr, p=pr, q=qr, r=rr)
    return cascade, commands


def test_the_flight_preset_keeps_the_fast_constants_without_delay_and_gives_them_up_with_one():
    preset = CascadeOptions.flight()
    assert (preset.undelayed_moment_observer, preset.undelayed_acceleration_observer) == (0.01, 0.05)
    undelayed, fast = _fly(preset, 0)
    assert undelayed._delay_test[10] == 0.0 and undelayed.observers_undelayed
    _, slow = _fly(preset.replace(undelayed_moment_observer=None, undelayed_acceleration_observer=None), 0)
    assert fast != slow  # the constants act
    delayed, _ = _fly(preset, 1)
    assert delayed._delay_test[10] == 1.0 and not delayed.observers_undelayed
    assert _fly(preset, 0, fused=True)[0].observers_undelayed and not _fly(preset, 1, fused=True)[0].observers_undelayed


def test_the_fused_kernel_runs_the_same_test_bit_for_bit():
    preset = CascadeOptions.flight()
    for delay in (0, 2):
        interpreted, a = _fly(preset, delay)
        fused, b = _fly(preset, delay, fused=True)
        assert fused._fused is not None
        assert a == b
        memory = fused._fused._memory
        from acnfc.kernels import fused as kernel
        assert list(memory[kernel._DELAY_TEST_MEMORY:kernel._DELAY_TEST_MEMORY + SIZE]) == interpreted._delay_test


def test_reset_forgets_the_test():
    cascade, _ = _fly(CascadeOptions.flight(), 1)
    assert cascade._delay_test != [0.0] * SIZE
    cascade.reset()
    assert cascade._delay_test == [0.0] * SIZE


def test_without_the_moment_observer_the_fields_do_nothing():
    options = CascadeOptions.flight().without("moment_observer")
    assert options.undelayed_moment_observer == 0.01
    cascade, a = _fly(options, 0)
    _, b = _fly(options.replace(undelayed_moment_observer=None, undelayed_acceleration_observer=None), 0)
    assert a == b and cascade._undelayed_moment_gain is None
    assert dt_module.SIZE == len(cascade._delay_test)
