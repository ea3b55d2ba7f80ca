"""Eq. 19's RMSE, the largest error and the saturation figures on hand-built results with known answers."""

import json
import math
import warnings

import numpy as np
import pytest

from sims.flight.metrics import PAPER_CHANGE_PERCENT, PAPER_RMSE_M, max_abs_error, rmse, summary
from sims.flight.result import FlightResult, Outcome


def hand_built(errors, *, saturated=None, period=0.01, outcome=Outcome.COMPLETED, diverged_at=None,
               message="flew") -> FlightResult:
    """A result whose position errors (reference minus position) are exactly ``errors`` (n, 3)."""
    errors = np.asarray(errors, dtype=float).reshape(-1, 3)
    n = len(errors)
    state = np.zeros((n, 12))
    state[:, 0:3] = [1.0, -2.0, 3.0]  # an offset the error must not depend on
    return FlightResult(
        time=np.arange(n) * period, state=state, reference_position=state[:, 0:3] + errors,
        reference_velocity=np.zeros((n, 3)), attitude_reference=np.zeros((n, 3)), controls=np.zeros((n, 4)),
        rotor_speeds=np.zeros((n, 4)),
        rotors_saturated=np.asarray(saturated if saturated is not None else np.zeros(n), dtype=int),
        disturbance_torque=np.zeros((n, 3)), critic_signal=None, learning_rate=None, consequent_norm=None,
        outcome=outcome, message=message, diverged_at=diverged_at, control_period=period)


def test_rmse_is_the_root_of_the_mean_over_n_of_the_squared_errors():
    # x: errors 3 and 4 -> sqrt((9 + 16) / 2) = sqrt(12.5); y: 1 and -1 -> 1; z: 0 and 2 -> sqrt(2).
    # Dividing by n - 1 would give 5, sqrt(2) and 2: every axis tells the two apart.
    result = hand_built([[3.0, 1.0, 0.0], [4.0, -1.0, 2.0]])
    assert rmse(result) == pytest.approx([math.sqrt(12.5), 1.0, math.sqrt(2.0)], rel=1e-15)
    assert max_abs_error(result).tolist() == [4.0, 1.0, 2.0]


def test_rmse_against_a_plain_reference_on_random_errors():
    rng = np.random.default_rng(7)
    errors = rng.normal(size=(257, 3)) * [0.1, 2.0, 0.003]
    result = hand_built(errors)
    for j in range(3):
        plain = math.sqrt(sum(e * e for e in errors[:, j]) / len(errors))
        assert rmse(result)[j] == pytest.approx(plain, rel=1e-12)
        # approx: the result stores reference = position + error, and the subtraction back rounds by an ulp
        assert max_abs_error(result)[j] == pytest.approx(max(abs(e) for e in errors[:, j]), rel=1e-14)


def test_the_sign_of_an_error_does_not_matter_and_the_largest_is_by_magnitude():
    result = hand_built([[-5.0, 0.5, -0.25], [1.0, -0.75, 0.0]])
    assert max_abs_error(result).tolist() == [5.0, 0.75, 0.25]
    assert rmse(result)[0] == pytest.approx(math.sqrt(13.0))


def test_summary_holds_eq_19_the_largest_error_and_the_saturation_time():
    # 4 periods of 0.02 s, rotors clipped in two of them (one rotor, then three): 0.04 s, 4 clip events.
    result = hand_built([[0.0, 3.0, 0.0], [0.0, 4.0, 0.0], [1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]],
                        saturated=[0, 1, 3, 0], period=0.02)
    data = summary(result)
    assert data["status"] == "completed" and data["diverged_at_s"] is None and data["message"] == "flew"
    assert data["rmse_m"] == {"x": pytest.approx(math.sqrt(0.5)), "y": pytest.approx(2.5), "z": 0.0}
    assert data["max_abs_error_m"] == {"x": 1.0, "y": 4.0, "z": 0.0}
    assert data["rmse_3d_m"] == pytest.approx(math.sqrt(0.5 + 6.25))
    assert data["flown_s"] == pytest.approx(0.08)
    assert data["rotor_saturation_periods"] == 2
    assert data["rotor_saturation_time_s"] == pytest.approx(0.04)
    assert data["rotor_saturation_events"] == 4
    assert json.loads(json.dumps(data)) == data  # plain JSON values only


def test_a_diverged_result_says_when_and_why():
    result = hand_built([[1.0, 0.0, 0.0]] * 3, outcome=Outcome.DIVERGED, diverged_at=0.03, message="tilt")
    data = summary(result)
    assert (data["status"], data["diverged_at_s"], data["message"]) == ("diverged", 0.03, "tilt")


def test_a_flight_of_no_period_has_no_errors_and_warns_nothing():
    """Diverged on its first period: no RMSE (null in JSON, NaN from rmse), never 0 or a numpy warning."""
    result = hand_built(np.zeros((0, 3)), outcome=Outcome.DIVERGED, diverged_at=0.0, message="bad state")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "Mean of empty slice" would fail here
        values = rmse(result)
        largest = max_abs_error(result)
        data = summary(result)
    assert np.isnan(values).all() and np.isnan(largest).all()
    assert data["rmse_m"] == {"x": None, "y": None, "z": None}
    assert data["max_abs_error_m"] == {"x": None, "y": None, "z": None}
    assert data["rmse_3d_m"] is None
    assert data["flown_s"] == 0.0 and data["rotor_saturation_periods"] == 0
    json.dumps(data, allow_nan=False)  # valid JSON: NaN would raise


def test_one_period_has_its_single_error_as_rmse():
    result = hand_built([[0.5, -0.25, 2.0]])
    assert rmse(result).tolist() == [0.5, 0.25, 2.0]
    assert summary(result)["rmse_3d_m"] == pytest.approx(math.sqrt(0.25 + 0.0625 + 4.0))


def test_the_paper_tables_as_printed():
    # Tables 8 and 9 of the paper (x, y, z in m) and Table 10's change row, digit for digit.
    assert PAPER_RMSE_M[("pd", False)] == (0.0974, 0.1573, 0.0024)
    assert PAPER_RMSE_M[("fuzzy", False)] == (0.0287, 0.0948, 0.0026)
    assert PAPER_RMSE_M[("pd", True)] == (0.0980, 0.1540, 0.0023)
    assert PAPER_RMSE_M[("fuzzy", True)] == (0.0274, 0.1358, 0.0025)
    assert PAPER_CHANGE_PERCENT == (-70.59, -39.78, 11.25, -72.01, -11.82, 7.71)
    # The change row is (fuzzy - pd) / pd from unrounded values: the rounded x and y agree to 1.5 points
    # (z, at two significant digits, does not: 8.3 % against 11.25 %).
    for i, (pd, fz) in enumerate(zip(PAPER_RMSE_M[("pd", False)][:2], PAPER_RMSE_M[("fuzzy", False)][:2])):
        assert 100.0 * (fz - pd) / pd == pytest.approx(PAPER_CHANGE_PERCENT[i], abs=1.5)
