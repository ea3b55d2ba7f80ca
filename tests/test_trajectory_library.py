"""The trajectory library: exact derivatives, vectorised positions, the Spiral oracle, parameters and the API."""

import dataclasses
import math
import typing

import numpy as np
import pytest

from sims.trajectory import (
    TRAJECTORIES, Circle, FigureEight, Helix, Hover, Reference, SmoothStart, Spiral, Trajectory, Waypoints,
    positions_of, smooth_start,
)

WAYPOINTS_TIMED = Waypoints(points=((0.0, 0.0, 1.0), (1.5, 0.5, 1.2), (2.0, 2.0, 0.8), (0.5, 1.0, 1.0)),
                            times=(0.0, 1.3, 3.0, 4.1), yaws=(0.0, 0.6, -0.4, 1.0))

# Every built-in at its defaults plus variants that exercise every term (yaw, unequal amplitudes, descent).
TRAJECTORY_CASES = {
    **{kind: cls() for kind, cls in TRAJECTORIES.items()},
    "spiral-variant": Spiral(radius=3.0, angular_rate=-1.1, climb_rate=0.3, yaw=0.4),
    "circle-variant": Circle(radius=1.0, angular_rate=-2.0, height=2.0, yaw=-1.0),
    "helix-variant": Helix(radius=1.5, angular_rate=0.8, climb_rate=-0.4, height=3.0),
    "figure-eight-variant": FigureEight(amplitude_x=1.0, amplitude_y=2.5, period=5.0, height=0.5, yaw=0.3),
    "hover-variant": Hover(position=(1.0, -2.0, 3.0), yaw=0.7),
    "waypoints-timed": WAYPOINTS_TIMED,
}
SMOOTH_CASES = {
    "spiral": SmoothStart(Spiral(), 2.0),
    "figure-eight": SmoothStart(FigureEight(), 1.5),
    "waypoints-timed": SmoothStart(WAYPOINTS_TIMED, 1.0),
    "nested": SmoothStart(SmoothStart(Circle(), 0.7), 1.2),
}

# Central differences f'(t) ~ (f(t + h) - f(t - h)) / 2h at h = 1e-5 s err by h^2 / 6 |f'''| (the third derivative of
# the differenced quantity) plus rounding ~ 2e-16 |f| / h. The largest |f'''| here is ~1.4e3 (a 1 s smooth start's
# crackle), so truncation <= 2.3e-8 (the worst error measured over these cases) and rounding <= 2e-16 * 20 / 1e-5
# = 4e-10: 1e-6 leaves a margin of 40, while a wrong term (a missing factor w, a sign, a dropped chain-rule term)
# is off by order one.
H = 1e-5
FD_TOLERANCE = 1e-6


def _differences(trajectory, t, h, side):
    """d/dt of position, velocity, acceleration, yaw at t: central (side 0) or one-sided second-order (+1 / -1)."""
    names = ("position", "velocity", "acceleration", "yaw")
    if side == 0:
        ahead, behind = trajectory(t + h), trajectory(t - h)
        return {n: (np.array(getattr(ahead, n)) - np.array(getattr(behind, n))) / (2.0 * h) for n in names}
    r0, r1, r2 = trajectory(t), trajectory(t + side * h), trajectory(t + 2 * side * h)
    return {n: side * (-3.0 * np.array(getattr(r0, n)) + 4.0 * np.array(getattr(r1, n)) - np.array(getattr(r2, n)))
            / (2.0 * h) for n in names}


def assert_derivatives_match(trajectory, t, h, tolerance, side=0):
    """velocity ~ d position, acceleration ~ d velocity, jerk ~ d acceleration, yaw_rate ~ d yaw, at t."""
    now, difference = trajectory(t), _differences(trajectory, t, h, side)
    for value, lower in (("velocity", "position"), ("acceleration", "velocity"), ("jerk", "acceleration"),
                         ("yaw_rate", "yaw")):
        np.testing.assert_allclose(getattr(now, value), difference[lower], rtol=0.0, atol=tolerance,
                                   err_msg=f"{value} vs d/dt {lower} at t = {t} (side {side})")


def breakpoints(trajectory):
    """Times at which snap jumps (0, waypoint ends, smooth-start ends): checked one-sided from each side."""
    if isinstance(trajectory, Waypoints):
        return [0.0, trajectory.duration]
    if isinstance(trajectory, SmoothStart):
        inner = [trajectory.delay + b for b in breakpoints(trajectory.trajectory) if b > 0.0]
        return [0.0, trajectory.duration] + [t for t in inner if t > trajectory.duration]
    return []


@pytest.mark.parametrize("name", list(TRAJECTORY_CASES) + [f"smooth-{k}" for k in SMOOTH_CASES])
def test_every_derivative_matches_finite_differences(name):
    trajectory = TRAJECTORY_CASES.get(name) or SMOOTH_CASES[name.removeprefix("smooth-")]
    kinks = breakpoints(trajectory)
    smooth_times = [-0.5, 0.013, 0.4, 0.999, 1.3, 1.7, 2.0, 2.6, 3.0, 4.3, 7.9, 12.0]
    for t in smooth_times:
        if all(abs(t - k) > 10 * H for k in kinks):
            assert_derivatives_match(trajectory, t, H, FD_TOLERANCE)
    # At a kink the differenced quantity's derivative is continuous but the next one jumps, so a central difference
    # errs by h |jump| / 4; one-sided second-order differences (error h^2 / 3 |f'''|) from each side must both agree.
    for t in kinks:
        for side in (-1, 1):
            assert_derivatives_match(trajectory, t, H, FD_TOLERANCE, side)


@pytest.mark.parametrize("name", list(TRAJECTORY_CASES) + [f"smooth-{k}" for k in SMOOTH_CASES])
def test_positions_equal_the_per_time_call(name):
    trajectory = TRAJECTORY_CASES.get(name) or SMOOTH_CASES[name.removeprefix("smooth-")]
    times = np.concatenate([[-1.0, 0.0], np.linspace(0.0, 15.0, 301), [4.1, 100.0]])
    per_call = np.array([trajectory(float(t)).position for t in times])
    # numpy's vectorised sin/cos may differ from math's by an ulp; the polynomial paths are the same arithmetic.
    np.testing.assert_allclose(trajectory.positions(times), per_call, rtol=0.0, atol=1e-12)
    if isinstance(trajectory, Waypoints):
        np.testing.assert_array_equal(trajectory.positions(times), per_call)
    assert isinstance(trajectory, Trajectory)


# --- Spiral: bit-identical to the implementation before the library (copied here as the oracle) --------------

class OldSpiral:
    """sims/trajectory.py's Spiral at commit 04f2f71: its __call__ and positions verbatim (validation left out)."""

    def __init__(self, radius=10.0, angular_rate=0.5, climb_rate=1.0, yaw=0.0):
        self.radius, self.angular_rate, self.climb_rate, self.yaw = radius, angular_rate, climb_rate, yaw

    def __call__(self, t: float) -> Reference:
        r, w, c = self.radius, self.angular_rate, self.climb_rate
        cw, sw = math.cos(w * t), math.sin(w * t)
        return Reference(
            position=(r * (cw - 1.0), r * sw, c * t),
            velocity=(-r * w * sw, r * w * cw, c),
            acceleration=(-r * w * w * cw, -r * w * w * sw, 0.0),
            yaw=self.yaw,
        )

    def positions(self, times: np.ndarray) -> np.ndarray:
        t = np.asarray(times, dtype=float)
        r, w = self.radius, self.angular_rate
        return np.stack([r * (np.cos(w * t) - 1.0), r * np.sin(w * t), self.climb_rate * t], axis=1)


@pytest.mark.parametrize("parameters", [{}, {"radius": 3.0, "angular_rate": -1.1, "climb_rate": 0.3, "yaw": 0.4},
                                        {"radius": 0.0, "climb_rate": 0.0}])
def test_spiral_is_bit_identical_to_the_old_implementation(parameters):
    new, old = Spiral(**parameters), OldSpiral(**parameters)
    times = np.arange(0, 40001) * 1e-3 * 1.000123  # a 40 s flight's worth of irregular times
    np.testing.assert_array_equal(new.positions(times), old.positions(times))
    for t in times[::97]:
        a, b = new(float(t)), old(float(t))
        assert (a.position, a.velocity, a.acceleration, a.yaw, a.yaw_rate) == \
               (b.position, b.velocity, b.acceleration, b.yaw, b.yaw_rate)


def test_spiral_is_eq20_and_starts_at_the_origin():
    reference = Spiral()(0.0)
    assert reference.position == (0.0, 0.0, 0.0)
    assert reference.velocity == (0.0, 5.0, 1.0)  # (0, R w, c)
    assert reference.jerk == (0.0, -1.25, 0.0)  # (R w^3 sin, -R w^3 cos, 0) at t = 0


def test_start_points_are_as_documented():
    assert Circle(radius=2.0, height=1.5)(0.0).position == (2.0, 0.0, 1.5)
    assert Helix(radius=2.0, height=1.5)(0.0).position == (2.0, 0.0, 1.5)
    assert FigureEight(height=0.5)(0.0).position == (0.0, 0.0, 0.5)
    eight = FigureEight(amplitude_x=2.0, amplitude_y=1.0, period=8.0)
    np.testing.assert_allclose(eight(2.0).position, (2.0, 0.0, 1.0), atol=1e-15)  # a quarter period: lobe tip
    assert Hover(position=(1.0, 2.0, 3.0))(5.0).position == (1.0, 2.0, 3.0)


# --- API contract the configuration tree relies on -----------------------------------------------------------

def test_reference_keeps_positional_construction_and_adds_jerk_last():
    reference = Reference((1.0, 2.0, 3.0), (0.1, 0.2, 0.3), (0.0, 0.0, -1.0), 0.5, 0.25)
    assert (reference.yaw, reference.yaw_rate, reference.jerk) == (0.5, 0.25, (0.0, 0.0, 0.0))
    assert [f.name for f in dataclasses.fields(Reference)][-1] == "jerk"


def test_registry_names_and_order():
    assert list(TRAJECTORIES) == ["spiral", "hover", "circle", "helix", "figure-eight", "waypoints"]
    assert all(cls.kind == kind for kind, cls in TRAJECTORIES.items())


def _allowed(annotation) -> bool:
    """float, int, bool, str, a fixed-length tuple of float, or a tuple (of any length) of those."""
    if annotation in (float, int, bool, str):
        return True
    if typing.get_origin(annotation) is not tuple:
        return False
    args = typing.get_args(annotation)
    if len(args) == 2 and args[1] is Ellipsis:  # a list: of floats (times, yaws) or of 3-vectors (points)
        return args[0] is float or _allowed(args[0])
    return all(arg is float for arg in args)


@pytest.mark.parametrize("kind", list(TRAJECTORIES))
def test_every_field_has_unit_help_and_a_flattenable_type(kind):
    fields = dataclasses.fields(TRAJECTORIES[kind])
    assert fields
    for field in fields:
        assert isinstance(field.metadata.get("unit"), str), f"{kind}.{field.name} has no unit"
        assert field.metadata.get("help"), f"{kind}.{field.name} has no help"
        assert _allowed(field.type), f"{kind}.{field.name}: {field.type!r}"
        assert field.default is not dataclasses.MISSING, f"{kind}.{field.name} has no default"
    assert TRAJECTORIES[kind]() == TRAJECTORIES[kind]()


def test_positions_of_works_for_a_plain_callable():
    def line(t: float) -> Reference:
        return Reference((t, 2.0 * t, 1.0), (1.0, 2.0, 0.0), (0.0, 0.0, 0.0))

    times = np.array([0.0, 0.5, 2.0])
    assert not isinstance(line, Trajectory)
    np.testing.assert_array_equal(positions_of(line, times), [[0.0, 0.0, 1.0], [0.5, 1.0, 1.0], [2.0, 4.0, 1.0]])
    np.testing.assert_array_equal(positions_of(Circle(), times), Circle().positions(times))
    assert positions_of(line, np.array([])).shape == (0, 3)
    # SmoothStart around a plain callable: warped positions, and no jerk in the base means jerk from v and a only.
    smooth = SmoothStart(line, 1.0)
    np.testing.assert_array_equal(smooth.positions(times), [smooth(t).position for t in times])


# --- Parameters refused with a one-line message naming the parameter, its unit and the value -------------------

NAN = float("nan")
BAD_PARAMETERS = [
    (lambda: Spiral(radius=-1.0), "spiral radius (m) must be >= 0, got -1.0"),
    (lambda: Spiral(angular_rate=NAN), "spiral angular_rate (rad/s) must be a finite number, got nan"),
    (lambda: Circle(radius=-2.0), "circle radius (m) must be >= 0, got -2.0"),
    (lambda: Circle(height=math.inf), "circle height (m) must be a finite number, got inf"),
    (lambda: Helix(climb_rate=NAN), "helix climb_rate (m/s) must be a finite number, got nan"),
    (lambda: Helix(radius=-0.1), "helix radius (m) must be >= 0, got -0.1"),
    (lambda: FigureEight(period=0.0), "figure-eight period (s) must be > 0, got 0.0"),
    (lambda: FigureEight(amplitude_y=-1.0), "figure-eight amplitude_y (m) must be >= 0, got -1.0"),
    (lambda: FigureEight(yaw="north"), "figure-eight yaw (rad) must be a finite number, got 'north'"),
    (lambda: Hover(position=(0.0, 1.0)), "hover position (m) must be 3 numbers (x, y, z), got (0.0, 1.0)"),
    (lambda: Hover(position=(0.0, NAN, 1.0)), "hover position (m) must be 3 finite numbers (x, y, z), got (0.0, nan"),
    (lambda: Waypoints(points=((0.0, 0.0, 0.0),)), "waypoints points (m) must hold at least 2 points, got 1"),
    (lambda: Waypoints(points=((0.0, 0.0, 0.0), (1.0, NAN, 0.0))), "waypoints points[1] (m) must be 3 finite"),
    (lambda: Waypoints(points=((0, 0, 0), (1, 0, 0), (2, 0, 0)), times=(0.0, 1.0, 1.0)),
     "waypoints times (s) must be strictly increasing, got times[2] = 1.0 after times[1] = 1.0"),
    (lambda: Waypoints(points=((0, 0, 0), (1, 0, 0)), times=(0.5, 1.0)),
     "waypoints times (s) must start at 0, got times[0] = 0.5"),
    (lambda: Waypoints(points=((0, 0, 0), (1, 0, 0)), times=(0.0, NAN)),
     "waypoints times[1] (s) must be a finite number, got nan"),
    (lambda: Waypoints(points=((0, 0, 0), (1, 0, 0)), times=(0.0, 1.0, 2.0)),
     "waypoints times must be empty or one per point (2), got 3"),
    (lambda: Waypoints(speed=0.0), "waypoints speed (m/s) must be > 0, got 0.0"),
    (lambda: Waypoints(speed=-1.0), "waypoints speed (m/s) must be > 0, got -1.0"),
    (lambda: Waypoints(points=((0, 0, 0), (0, 0, 0))),
     "waypoints points[0] and points[1] coincide, so speed cannot give a segment time: give times"),
    (lambda: Waypoints(points=((0, 0, 0), (1, 0, 0)), yaws=(0.0,)),
     "waypoints yaws must be empty or one per point (2), got 1"),
    (lambda: SmoothStart(Circle(), 0.0), "smooth start duration (s) must be > 0, got 0.0"),
    (lambda: SmoothStart(Circle(), NAN), "smooth start duration (s) must be a finite number, got nan"),
    (lambda: SmoothStart(3.0, 1.0), "smooth start trajectory must be callable t -> Reference, got 3.0"),
    (lambda: smooth_start(Circle(), -1.0), "smooth start duration (s) must be >= 0, got -1.0"),
]


@pytest.mark.parametrize("make, message", BAD_PARAMETERS, ids=[m for _, m in BAD_PARAMETERS])
def test_bad_parameters_are_refused_with_a_one_line_message(make, message):
    with pytest.raises(ValueError) as caught:
        make()
    assert str(caught.value).startswith(message)
    assert "\n" not in str(caught.value)


def test_waypoint_lists_are_normalised_to_tuples_of_floats():
    from_lists = Waypoints(points=[[0, 0, 1], [1, 2, 3]], times=[0, 2], yaws=[0, 1])
    assert from_lists == Waypoints(points=((0.0, 0.0, 1.0), (1.0, 2.0, 3.0)), times=(0.0, 2.0), yaws=(0.0, 1.0))
    assert hash(from_lists) == hash(Waypoints(points=((0.0, 0.0, 1.0), (1.0, 2.0, 3.0)), times=(0.0, 2.0),
                                              yaws=(0.0, 1.0)))
    assert Hover(position=np.array([1, 2, 3])).position == (1.0, 2.0, 3.0)


def test_the_trajectories_page_lists_every_field_with_its_unit():
    import pathlib

    text = (pathlib.Path(__file__).parents[1] / "docs" / "trajectories.md").read_text()
    table = text.split("### Parameters and defaults")[1].split("\n\n")[1]
    documented, kind = set(), None
    for line in table.splitlines()[2:]:  # after the header and the |---| row
        cells = [cell.strip() for cell in line.strip("|").split("|")]
        kind = cells[0].strip("`") or kind
        documented.add((kind, cells[1].strip("`"), cells[2]))
    declared = {(kind, field.name, field.metadata["unit"])
                for kind, cls in TRAJECTORIES.items() for field in dataclasses.fields(cls)}
    assert documented == declared
