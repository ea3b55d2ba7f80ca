"""Minimum-snap waypoints: closed form, the QP it solves, joins, exact passage, rest, and the file formats."""

import math

import numpy as np
import pytest
import scipy.linalg

from sims.trajectory import Waypoints
from sims.trajectory.minsnap import minimum_snap_coefficients

POINTS = ((0.0, 0.0, 1.0), (1.5, 0.5, 1.2), (2.0, 2.0, 0.8), (0.5, 1.0, 1.0), (-1.0, 0.0, 2.0), (0.0, 0.3, 1.0))
TIMES = (0.0, 1.3, 3.0, 4.1, 6.5, 7.0)  # deliberately unequal segments (0.5 s to 2.4 s)
YAWS = (0.0, 0.6, -0.4, 1.0, 2.5, 3.0)


def smoothstep7(tau: float) -> list[float]:
    """The 7th-order smoothstep 35 tau^4 - 84 tau^5 + 70 tau^6 - 20 tau^7 and its tau-derivatives 1..3."""
    return [35 * tau**4 - 84 * tau**5 + 70 * tau**6 - 20 * tau**7,
            140 * tau**3 - 420 * tau**4 + 420 * tau**5 - 140 * tau**6,
            420 * tau**2 - 1680 * tau**3 + 2100 * tau**4 - 840 * tau**5,
            840 * tau - 5040 * tau**2 + 8400 * tau**3 - 4200 * tau**4]


def test_two_points_are_the_seventh_order_smoothstep():
    start, end, duration = np.array([1.0, -2.0, 0.5]), np.array([4.0, 2.0, 1.5]), 2.5
    trajectory = Waypoints(points=(tuple(start), tuple(end)), times=(0.0, duration), yaws=(0.2, -1.0))
    for tau in np.linspace(0.0, 1.0, 11)[:-1]:
        s = smoothstep7(tau)
        reference = trajectory(tau * duration)
        delta = end - start
        # Rounding of a 7-term polynomial whose coefficients reach 84 * |delta| = 420: a few 1e-14.
        np.testing.assert_allclose(reference.position, start + delta * s[0], rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(reference.velocity, delta * s[1] / duration, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(reference.acceleration, delta * s[2] / duration**2, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(reference.jerk, delta * s[3] / duration**3, rtol=0.0, atol=1e-11)
        assert reference.yaw == pytest.approx(0.2 - 1.2 * s[0], abs=1e-12)
        assert reference.yaw_rate == pytest.approx(-1.2 * s[1] / duration, abs=1e-12)


def test_speed_sets_segment_times_and_a_lone_segment_peaks_at_35_16_of_it():
    trajectory = Waypoints(points=((0.0, 0.0, 0.0), (3.0, 4.0, 0.0), (3.0, 4.0, 2.0)), speed=2.0)
    assert trajectory.arrival_times == (0.0, 2.5, 3.5)  # 5 m then 2 m at 2 m/s
    assert trajectory.duration == 3.5
    lone = Waypoints(points=((0.0, 0.0, 0.0), (5.0, 0.0, 0.0)), speed=2.0)
    assert lone(1.25).velocity[0] == pytest.approx(2.0 * 35.0 / 16.0, rel=1e-14)


def minimum_snap_by_kkt(times, values):
    """The minimum-snap QP solved directly: (n_segments, 8) coefficients in the local time u = t - t_i.

    min sum_i int_0^T_i (p_i'''')^2 du over 7th-order pieces, subject only to what the problem states: the values
    at the times, rest (derivatives 1..3 zero) at both ends, and derivatives 1..3 continuous at the joins (what a
    finite snap integral needs). The continuity of derivatives 4..6 is NOT imposed here: it must come out.
    """
    durations = np.diff(times)
    n = len(durations)

    def row(segment, u, k):
        r = np.zeros(8 * n)
        for p in range(k, 8):
            r[8 * segment + p] = math.perm(p, k) * u ** (p - k)
        return r

    cost = np.zeros((8 * n, 8 * n))
    for i, duration in enumerate(durations):
        for p in range(4, 8):
            for q in range(4, 8):
                cost[8 * i + p, 8 * i + q] = (math.perm(p, 4) * math.perm(q, 4) * duration ** (p + q - 7)
                                              / (p + q - 7))
    constraints, rhs = [], []
    for i, duration in enumerate(durations):
        constraints += [row(i, 0.0, 0), row(i, duration, 0)]
        rhs += [values[i], values[i + 1]]
        if i + 1 < n:
            for k in (1, 2, 3):
                constraints.append(row(i, duration, k) - row(i + 1, 0.0, k))
                rhs.append(0.0)
    for k in (1, 2, 3):
        constraints += [row(0, 0.0, k), row(n - 1, durations[-1], k)]
        rhs += [0.0, 0.0]
    a = np.array(constraints)
    kkt = np.block([[2.0 * cost, a.T], [a, np.zeros((len(a), len(a)))]])
    solution = scipy.linalg.solve(kkt, np.concatenate([np.zeros(8 * n), rhs]))
    return solution[:8 * n].reshape(n, 8)


def test_the_boundary_value_solution_is_the_minimum_snap_qp_optimum():
    trajectory = Waypoints(points=POINTS, times=TIMES, yaws=YAWS)
    polynomial = trajectory.polynomial
    values = np.column_stack([np.array(POINTS), YAWS])
    for axis in range(4):
        local = minimum_snap_by_kkt(np.array(TIMES), values[:, axis])
        for i, (t0, t1) in enumerate(zip(TIMES[:-1], TIMES[1:])):
            for t in np.linspace(t0, t1, 7)[:-1]:
                for order in range(4):
                    expected = sum(math.perm(p, order) * local[i, p] * (t - t0) ** (p - order)
                                   for p in range(order, 8))
                    got = polynomial.evaluate(np.array([t]), order)[0, axis]
                    # Two different solves of the same optimum: they agree to 8e-11 (measured; the dense KKT
                    # system in raw local time is the worse conditioned); a wrong condition moves them by O(1).
                    assert got == pytest.approx(expected, abs=1e-9), (axis, i, t, order)


def test_joins_are_continuous_through_the_sixth_derivative_and_only_the_seventh_jumps():
    polynomial = Waypoints(points=POINTS, times=TIMES, yaws=YAWS).polynomial
    jumps_7 = []
    for i in range(1, len(TIMES) - 1):
        for order in range(7):
            left = polynomial.segment_derivative(i - 1, 1.0, order)
            right = polynomial.segment_derivative(i, 0.0, order)
            # Derivative 6 reaches ~1e3 here; the solve's rounding is ~6e-14 of the magnitude (measured).
            scale = 1.0 + np.max(np.abs(left))
            np.testing.assert_allclose(left, right, rtol=0.0, atol=1e-11 * scale, err_msg=f"join {i}, order {order}")
        jumps_7.append(np.max(np.abs(polynomial.segment_derivative(i - 1, 1.0, 7)
                                     - polynomial.segment_derivative(i, 0.0, 7))))
    # The check can see a discontinuity: the 7th derivative (the Lagrange multiplier of each waypoint) does jump.
    assert min(jumps_7) > 1.0


def test_waypoints_are_passed_exactly_at_their_times_and_held_after():
    trajectory = Waypoints(points=POINTS, times=TIMES, yaws=YAWS)
    for point, time, yaw in zip(POINTS, TIMES, YAWS):
        reference = trajectory(time)
        assert reference.position == point
        assert reference.yaw == yaw
    np.testing.assert_array_equal(trajectory.positions(np.array(TIMES)), np.array(POINTS))
    for later in (TIMES[-1], TIMES[-1] + 1e-9, 100.0):
        reference = trajectory(later)
        assert reference.position == POINTS[-1] and reference.yaw == YAWS[-1]
        assert reference.velocity == reference.acceleration == reference.jerk == (0.0, 0.0, 0.0)
        assert reference.yaw_rate == 0.0
    before = trajectory(-1.0)
    assert before.position == POINTS[0] and before.velocity == (0.0, 0.0, 0.0)


def test_rest_at_both_ends():
    trajectory = Waypoints(points=POINTS, times=TIMES, yaws=YAWS)
    polynomial = trajectory.polynomial
    last = len(TIMES) - 2
    for order in (1, 2, 3):
        # Solved coefficients: zero to the rounding of the sparse LU (~1e-15 of the largest, ~10 here).
        np.testing.assert_allclose(polynomial.segment_derivative(0, 0.0, order), 0.0, atol=1e-12)
        np.testing.assert_allclose(polynomial.segment_derivative(last, 1.0, order), 0.0, atol=1e-11)
    start = trajectory(0.0)
    np.testing.assert_allclose([*start.velocity, *start.acceleration, *start.jerk, start.yaw_rate], 0.0, atol=1e-12)


def test_coefficients_solve_all_axes_at_once_and_match_one_axis_at_a_time():
    values = np.column_stack([np.array(POINTS), YAWS])
    together = minimum_snap_coefficients(np.array(TIMES), values)
    for axis in range(4):
        alone = minimum_snap_coefficients(np.array(TIMES), values[:, axis])
        np.testing.assert_allclose(together[:, :, axis], alone[:, :, 0], rtol=0.0, atol=1e-13)


def test_many_waypoints_use_the_sparse_solver_quickly():
    rng = np.random.default_rng(3)
    points = tuple(map(tuple, np.cumsum(rng.normal(size=(2000, 3)), axis=0)))
    trajectory = Waypoints(points=points, speed=2.0)  # a dense 14000 x 14000 solve would take ~1.5 GB
    assert trajectory(trajectory.arrival_times[1234]).position == points[1234]


# --- Files ---------------------------------------------------------------------------------------------------

def test_csv_with_times_and_yaws(tmp_path):
    path = tmp_path / "route.csv"
    path.write_text("# a comment line\nt, x, y, z, yaw\n" + "".join(
        f"{t},{x},{y},{z},{yaw}\n" for t, (x, y, z), yaw in zip(TIMES, POINTS, YAWS)) + "\n")
    assert Waypoints.from_file(path) == Waypoints(points=POINTS, times=TIMES, yaws=YAWS)


def test_csv_without_times_uses_the_speed(tmp_path):
    path = tmp_path / "route.csv"
    path.write_text("x,y,z\n0,0,1\n2,0,1\n2,2,1\n")
    assert Waypoints.from_file(path) == Waypoints(points=((0, 0, 1), (2, 0, 1), (2, 2, 1)))
    assert Waypoints.from_file(path, speed=0.5).arrival_times == (0.0, 4.0, 8.0)


def test_toml(tmp_path):
    path = tmp_path / "route.toml"
    path.write_text("points = [[0, 0, 1], [2, 0, 1], [2, 2, 1.5]]\nyaws = [0.0, 0.5, 1.0]\nspeed = 0.5\n")
    expected = Waypoints(points=((0, 0, 1), (2, 0, 1), (2, 2, 1.5)), yaws=(0.0, 0.5, 1.0), speed=0.5)
    assert Waypoints.from_file(path) == expected
    assert Waypoints.from_file(path, speed=2.0) == Waypoints(points=expected.points, yaws=expected.yaws, speed=2.0)
    timed = tmp_path / "timed.toml"
    timed.write_text("points = [[0, 0, 1], [2, 0, 1]]\ntimes = [0, 3]\n")
    assert Waypoints.from_file(timed).arrival_times == (0.0, 3.0)


BAD_FILES = [
    ("a.csv", "t,x,y\n0,0,0\n1,1,1\n", "line 1: header must be t,x,y,z[,yaw] or x,y,z[,yaw], got 't,x,y'"),
    ("a.csv", "t,x,y,z\n0,0,0,0\n1,1,1\n", "line 3: expected 4 values (t,x,y,z), got 3"),
    ("a.csv", "t,x,y,z\n0,0,0,0\n1,one,1,1\n", "line 3: x must be a finite number, got 'one'"),
    ("a.csv", "x,y,z\n0,0,0\n1,nan,1\n", "line 3: y must be a finite number, got 'nan'"),
    ("a.csv", "t,x,y,z\n0,0,0,0\n\n0,1,1,1\n", "line 4: t must be strictly increasing, got 0.0 after 0.0"),
    ("a.csv", "t,x,y,z\n1,0,0,0\n2,1,1,1\n", "line 2: the first t must be 0, got 1.0"),
    ("a.csv", "x,y,z\n0,0,0\n", "needs at least 2 points, got 1"),
    ("a.csv", "# only a comment\n", "empty, expected a header line"),
    ("a.csv", "x,y,z\n0,0,0\n0,0,0\n", "waypoints points[0] and points[1] coincide"),
    ("a.toml", "points = [[0, 0, 0], [1, 1]]\n", "field points[1] must be a list of 3 numbers, got [1, 1]"),
    ("a.toml", "points = [[0, 0, 0], [1, 1, 1]]\nspead = 2\n", "unknown field 'spead' (expected points, times"),
    ("a.toml", "points = [[0, 0, 0],\n", "not valid TOML"),
    ("a.toml", "times = [0, 1]\n", "missing field 'points'"),
    ("a.toml", "points = [[0, 0, 0], [1, 1, 1]]\ntimes = [0, 0]\n",
     "waypoints times (s) must be strictly increasing, got times[1] = 0.0 after times[0] = 0.0"),
    ("a.toml", "points = [[0, 0, 0], [1, 1, 1]]\nspeed = 0\n", "waypoints speed (m/s) must be > 0, got 0.0"),
    ("a.toml", "points = [[0, 0, 0], [1, 1, 1]]\nspeed = true\n", "field speed must be a number (m/s), got True"),
    ("a.txt", "x,y,z\n", "expected a .csv or .toml file, got '.txt'"),
]


@pytest.mark.parametrize("name, content, message", BAD_FILES, ids=[m for _, _, m in BAD_FILES])
def test_malformed_files_are_refused_naming_the_file_and_the_line_or_field(tmp_path, name, content, message):
    path = tmp_path / name
    path.write_text(content)
    with pytest.raises(ValueError) as caught:
        Waypoints.from_file(path)
    text = str(caught.value)
    assert text.startswith(f"waypoint file {str(path)!r}")
    assert message in text
    assert "\n" not in text


def test_missing_file(tmp_path):
    with pytest.raises(ValueError, match=r"^waypoint file '.*nowhere\.csv' not found$"):
        Waypoints.from_file(tmp_path / "nowhere.csv")


def test_the_documented_file_examples_load(tmp_path):
    """docs/trajectories.md's CSV and TOML examples are real files that load to what they say."""
    import pathlib
    import re

    text = (pathlib.Path(__file__).parents[1] / "docs" / "trajectories.md").read_text()
    csv_block = re.search(r"```csv\n(.*?)```", text, re.S).group(1)
    toml_block = re.search(r"```toml\n(.*?)```", text, re.S).group(1)
    (tmp_path / "square.csv").write_text(csv_block)
    (tmp_path / "route.toml").write_text(toml_block)
    square = Waypoints.from_file(tmp_path / "square.csv")
    assert square.arrival_times == (0.0, 2.0, 4.0, 6.0, 8.0) and square(4.0).yaw == 3.1416
    assert Waypoints.from_file(tmp_path / "route.toml") == Waypoints(
        points=((0, 0, 1), (2, 0, 1), (2, 2, 1.5)), yaws=(0.0, 0.5, 1.0), speed=0.5)
