"""The disturbance observers' test for a control delay (``CascadeOptions.undelayed_moment_observer``,
``.undelayed_acceleration_observer``): faster observers where the controls act without delay.

The observers (``ACNFCCascade._observe``) compare the acceleration measured over the last period with what the
last period's controls should have given. Where the controls act as soon as they are sent, that residual is the
disturbance, and a fast observer takes a lost rotor, an unknown mass or a gust off within a few periods. Where they
act one or more periods late (a control delay) or through a slow rotor, the residual also holds the difference
between the controls sent and those acting, and a fast observer feeds it back: measured on the development set,
a 0.01 s roll/pitch observer diverges with two periods of delay, and the 0.05 s of the flight preset is about the
fastest three periods allow (docs/robust.md, "Why a faster moment observer diverges"). So the fast time constants
are used only while a test finds no delay, and the preset's otherwise.

The test is a bank of two models of the last period's roll and pitch accelerations, in the manner of
multiple-model adaptive estimation (D. T. Magill, "Optimal adaptive estimation of sampled stochastic processes",
IEEE Trans. Automatic Control 10(4), 1965; K. S. Narendra, J. Balakrishnan, "Adaptive control using multiple
models", IEEE Trans. Automatic Control 42(2), 1997): the controls of the last period (no delay: the observers'
own residual) and those of the period before (one period of delay). Each model's residual is low-passed
(``INNOVATION``); its innovation (residual minus that low-pass: what the model does not explain, a disturbance's
slow part taken out) is squared and averaged over the flight so far. The fast time constants apply from the second
observed period on and are given up for good the first time, within the first ``WINDOW`` seconds, that the
no-delay model does not explain the rates ``EVIDENCE`` times better than the delayed one (by mean-square
innovation). After ``WINDOW`` the decision holds: a control delay does not appear in mid-flight, and a lost rotor or
a gust, which change the residuals of both models alike, must not undo it.

Why ``EVIDENCE`` is 2 and not 1 (measured on the development set, docs/robust.md): with sensor noise the
innovations are mostly the noise's, alike for both models, and a fast observer, which feeds the last residual
back, makes the no-delay model's innovations look smaller than they are. With "no better" as the rule, a
combined-effect circle (one period of delay, a 15 ms rotor lag, noise; seed index 0, a 0.1 s translational
constant) kept the fast constants and flew at 0.19 m instead of 5.4 mm; with twice better, the 120 combined-effect
dev flights (30 seeds, 4 trajectories) fly within 2.2 % of the preset's median with the same worst flight, the
noise cells mostly give the constants up (where they would cost accuracy), and every undelayed flight without
noise keeps them. A plant with a delay or a rotor lag gives them up within the
first periods (every dev flight with one did), so it flies as with the preset's observers but for those periods.

``delay_test`` is the one implementation: the interpreted cascade calls it on a list, the fused kernel
(acnfc/kernels/fused.py) on its memory array, compiled from this same function.
"""

from __future__ import annotations

from typing import Any

__all__ = ["EVIDENCE", "INNOVATION", "SIZE", "WINDOW", "delay_test", "keeps_fast"]

#: The test's memory: the realised U2, U3 of the period before last (N m) and 1.0 once there are some; the two
#: models' low-passed roll and pitch residuals (rad/s^2); their innovations' mean squares; the periods tested; and
#: 1.0 once the fast constants are given up.
SIZE = 11
#: Where in it: 1.0 once a period has been observed (``STARTED``); 1.0 once the fast constants are given up (``GIVEN_UP``).
STARTED, GIVEN_UP = 2, 10
#: s: the time constant of each model's low-pass of its residual, whose difference from the residual is the
#: innovation the models are compared by.
INNOVATION = 0.05
#: s: how long into the flight the test may give the fast constants up.
WINDOW = 1.0
#: How many times smaller the no-delay model's mean-square innovation must stay than the delayed model's.
EVIDENCE = 2.0


def delay_test(memory: Any, raw_p: float, raw_q: float, u2: float, u3: float, ix: float, iy: float,
               dt: float) -> bool:
    """Whether the observers use their fast time constants this period; ``memory`` (``SIZE`` values, zero at the
    start) is updated in place. ``raw_p``, ``raw_q``: the roll and pitch residuals of the observers' own model (the
    differenced rates minus Eq. 5's accelerations for the last period's realised controls), rad/s^2; ``u2``,
    ``u3``: those realised controls, N m; ``ix``, ``iy``: the inertia assumed; ``dt``: the control period."""
    if memory[STARTED] == 0.0:  # the first observed period: no controls of a period before to compare with
        memory[0], memory[1], memory[STARTED] = u2, u3, 1.0
        return False
    # The delayed model's residual: the rates measured against the controls of the period before last.
    delayed_p = raw_p + (u2 - memory[0]) / ix
    delayed_q = raw_q + (u3 - memory[1]) / iy
    memory[0], memory[1] = u2, u3
    gain = dt / (INNOVATION + dt)
    n = memory[9] + 1.0
    memory[9] = n
    i0p, i0q = raw_p - memory[3], raw_q - memory[4]
    i1p, i1q = delayed_p - memory[5], delayed_q - memory[6]
    memory[3], memory[4] = memory[3] + gain * i0p, memory[4] + gain * i0q
    memory[5], memory[6] = memory[5] + gain * i1p, memory[6] + gain * i1q
    memory[7] += (i0p * i0p + i0q * i0q - memory[7]) / n
    memory[8] += (i1p * i1p + i1q * i1q - memory[8]) / n
    if n * dt < WINDOW and memory[8] < EVIDENCE * memory[7]:
        memory[GIVEN_UP] = 1.0
    return memory[GIVEN_UP] == 0.0


def keeps_fast(memory: Any) -> bool:
    """Whether the test with this ``memory`` has begun and not given the fast constants up: from its second period
    on, what ``delay_test`` returns."""
    return memory[STARTED] != 0.0 and memory[GIVEN_UP] == 0.0
