"""SmoothStart's time warp, and a user's own trajectory loaded from ``"module:attribute"``."""

import textwrap

import numpy as np
import pytest

from sims.trajectory import Circle, FigureEight, Reference, SmoothStart, Spiral, Waypoints, load_trajectory_object, \
    smooth_start

BASES = [Spiral(), FigureEight(), Circle(radius=1.0, angular_rate=-2.0, yaw=0.3),
         Waypoints(points=((0, 0, 1), (1, 0, 1), (1, 1, 2)), times=(0.0, 1.0, 2.5), yaws=(0.0, 1.0, -0.5))]


@pytest.mark.parametrize("base", BASES, ids=lambda b: b.kind)
@pytest.mark.parametrize("duration", [0.5, 2.0, 3.7])
def test_starts_at_rest_at_the_base_start(base, duration):
    smooth = SmoothStart(base, duration)
    for t in (0.0, -1.0):
        reference = smooth(t)
        assert reference.position == base(0.0).position
        assert reference.yaw == base(0.0).yaw
        assert reference.velocity == reference.acceleration == reference.jerk == (0.0, 0.0, 0.0)
        assert reference.yaw_rate == 0.0


@pytest.mark.parametrize("base", BASES, ids=lambda b: b.kind)
@pytest.mark.parametrize("duration", [0.5, 2.0, 3.7])
def test_after_the_duration_it_is_the_base_delayed_by_half_the_duration(base, duration):
    smooth = SmoothStart(base, duration)
    assert smooth.delay == duration / 2.0
    for t in duration + np.array([0.0, 1e-9, 0.3, 2.0, 11.0]):
        # s(t) = t - D / 2 and s' = 1, s'' = s''' = 0 exactly there, so the chain rule returns the base's values.
        assert smooth(float(t)) == base(float(t) - duration / 2.0)


def test_warp_is_continuous_through_its_third_derivative_at_the_duration():
    smooth = SmoothStart(Circle(), 2.0)
    inside, at = np.array(smooth.warp(2.0 - 1e-9)), np.array(smooth.warp(2.0))
    np.testing.assert_allclose(at, (1.0, 1.0, 0.0, 0.0))  # s(D) = D / 2, s' = 1, s'' = s''' = 0
    # Within 1e-9 s of D: each quantity moves by at most (its derivative) * 1e-9, the largest ~ 60 / D^3 s^-3.
    np.testing.assert_allclose(inside, at, rtol=0.0, atol=1e-8)


def test_warp_derivatives_are_exact_polynomials():
    smooth = SmoothStart(Circle(), 1.6)
    for t in (0.1, 0.8, 1.5):
        tau = t / 1.6
        s, rate, rate_dot, rate_ddot = smooth.warp(t)
        assert s == pytest.approx(1.6 * (tau**6 - 3 * tau**5 + 2.5 * tau**4), rel=1e-14)
        assert rate == pytest.approx(6 * tau**5 - 15 * tau**4 + 10 * tau**3, rel=1e-14)
        assert rate_dot == pytest.approx((30 * tau**4 - 60 * tau**3 + 30 * tau**2) / 1.6, rel=1e-13)
        assert rate_ddot == pytest.approx((120 * tau**3 - 180 * tau**2 + 60 * tau) / 1.6**2, rel=1e-13)


def test_smooth_start_of_zero_is_the_trajectory_itself():
    circle = Circle()
    assert smooth_start(circle, 0.0) is circle
    assert smooth_start(circle, 1.5) == SmoothStart(circle, 1.5)


# --- A user's own trajectory -----------------------------------------------------------------------------------

USER_MODULE = textwrap.dedent('''
    from sims.trajectory import Circle, Reference

    class Line:
        """A class: called with no arguments to make the trajectory."""
        def __init__(self, speed=2.0):
            self.speed = speed
        def __call__(self, t):
            return Reference((self.speed * t, 0.0, 1.0), (self.speed, 0.0, 0.0), (0.0, 0.0, 0.0))

    def line(t):
        return Reference((t, 0.0, 1.0), (1.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    def make_circle(radius=3.0):
        return Circle(radius=radius)

    def with_default_time(t=0.0):
        return Reference((t, 1.0, 1.0), (1.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    CIRCLE = Circle(radius=1.5)
    NUMBER = 3

    class Nested:
        CIRCLE = Circle(radius=0.5)

    def tuples(t):
        return ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    def broken():
        raise RuntimeError("boom\\nsecond line")

    def not_a_trajectory():
        return 42

    def two_dimensional(t):
        return Reference((0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    def nan_velocity(t):
        return Reference((0.0, 0.0, 0.0), (float("nan"), 0.0, 0.0), (0.0, 0.0, 0.0))
''')


@pytest.fixture
def user_module(tmp_path, monkeypatch):
    (tmp_path / "my_user_trajectories.py").write_text(USER_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(__import__("sys").modules, "my_user_trajectories", raising=False)
    return "my_user_trajectories"


def test_loads_a_class_a_function_a_factory_and_an_instance(user_module):
    line_object = load_trajectory_object(f"{user_module}:Line")
    assert type(line_object).__name__ == "Line" and line_object(1.5).position == (3.0, 0.0, 1.0)
    function = load_trajectory_object(f"{user_module}:line")
    assert function.__name__ == "line" and function(2.0).position == (2.0, 0.0, 1.0)
    assert load_trajectory_object(f"{user_module}:make_circle") == Circle(radius=3.0)
    with_default = load_trajectory_object(f"{user_module}:with_default_time")
    assert with_default.__name__ == "with_default_time" and with_default(2.0).position == (2.0, 1.0, 1.0)
    assert load_trajectory_object(f"{user_module}:CIRCLE") == Circle(radius=1.5)
    assert load_trajectory_object(f"{user_module}:Nested.CIRCLE") == Circle(radius=0.5)
    assert load_trajectory_object("sims.trajectory:FigureEight") == FigureEight()
    # And it works where a built-in does: smoothly started, its reference at rest at t = 0.
    assert SmoothStart(function, 1.0)(0.0) == Reference((0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


@pytest.mark.parametrize("attribute_spec, message", [
    ("no_such_module_xyz:thing", "module 'no_such_module_xyz' not found"),
    ("{m}:missing", "'{m}' has no attribute 'missing'"),
    ("{m}:NUMBER", "'NUMBER' is not callable (type int)"),
    ("{m}:broken", "calling broken() failed (RuntimeError: boom second line)"),
    ("{m}:not_a_trajectory", "not_a_trajectory() returned a int value, not a callable t -> Reference"),
    ("{m}:tuples", "at t = 0 it returned a tuple value without position"),
    ("{m}:two_dimensional", "at t = 0 its position is (0.0, 0.0), expected 3 finite numbers"),
    ("{m}:nan_velocity", "at t = 0 its velocity is (nan, 0.0, 0.0), expected 3 finite numbers"),
    ("{m}", "must look like 'package.module:attribute'"),
    ("{m}:a:b", "must look like 'package.module:attribute'"),
])
def test_failures_are_one_line_errors_naming_the_spec(user_module, attribute_spec, message):
    spec = attribute_spec.format(m=user_module)
    with pytest.raises(ValueError) as caught:
        load_trajectory_object(spec)
    text = str(caught.value)
    assert text.startswith(f"trajectory spec {spec!r}")
    assert message.format(m=user_module) in text
    assert "\n" not in text
