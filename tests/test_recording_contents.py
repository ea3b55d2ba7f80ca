"""A recording read back (rerun.chunk.RrdReader) holds the FlightResult value by value, each in its place."""

import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader
from scipy.spatial.transform import Rotation

from acnfc.interface import AXIS_ORDER
from models import QuadrotorParams
from sims.config.tree import FlightConfig
from sims.effects.disturbance import WhiteNoiseRollMoment
from sims.config.options import unflatten
from sims.output.recording import write_recording
from sims.flight.run import run_flight

PARAMS = QuadrotorParams()


@pytest.fixture(scope="module")
def flight():
    """A 1 s spiral with every recorded signal present and distinct: disturbance, sensor noise, wind, learning."""
    config = unflatten({"duration": 1.0, "seed": 3, "disturbance": "white-noise",
                        "realism.sensor_noise.position_std": 0.01, "realism.sensor_noise.attitude_std": 0.01,
                        "realism.wind.steady": [1.0, -0.5, 0.2]}, FlightConfig)
    assert isinstance(config.disturbance, WhiteNoiseRollMoment)
    return run_flight(config)


@pytest.fixture
def recorded(flight, tmp_path):
    """{entity: (times in ns, {"Archetype:field": [row values]})} of the time-varying chunks.

    Written anew for each test (0.1 s): mutmut runs, for a mutant of ``sims.output.recording``, the tests that called
    it, and a module-scoped fixture calls it in the first test's setup only."""
    path = write_recording(flight, tmp_path / "flight.rrd", title="contents")
    out: dict = {}
    reader = RrdReader(str(path))
    (store,) = reader.recordings()
    for chunk in reader.stream(store=store).to_chunks():
        if chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        times, columns = out.setdefault(chunk.entity_path, ([], {}))
        times.extend(batch.column("sim_time").cast(pa.int64()).to_pylist())
        for name in batch.schema.names:
            if ":" in name:
                columns.setdefault(name, []).extend(batch.column(name).to_pylist())
    # chunks may arrive in any order: sort each entity's rows by time
    for entity, (times, columns) in out.items():
        order = np.argsort(times, kind="stable")
        out[entity] = (np.asarray(times)[order], {k: [v[i] for i in order] for k, v in columns.items()})
    return out


def scalars(recorded, entity) -> np.ndarray:
    times, columns = recorded[entity]
    return np.array([row for row in columns["Scalars:scalars"]], dtype=float)


def test_every_entity_is_sampled_at_the_flights_times(flight, recorded):
    expected = [round(t * 1e9) for t in flight.time]
    for entity in ("/world/quadrotor", "/position/x", "/error/position", "/rotor_speeds", "/controls/U3",
                   "/disturbance/m_x", "/wind", "/measured/position", "/critic_signal/x"):
        assert recorded[entity][0].tolist() == expected, entity


def test_positions_and_their_references(flight, recorded):
    for i, axis in enumerate("xyz"):
        np.testing.assert_array_equal(scalars(recorded, f"/position/{axis}"),
                                      np.stack([flight.state[:, i], flight.reference_position[:, i]], axis=1))
    np.testing.assert_array_equal(scalars(recorded, "/error/position"),
                                  flight.reference_position - flight.state[:, 0:3])
    _, columns = recorded["/world/quadrotor"]
    translation = np.array([row[0] if np.ndim(row) == 2 else row for row in columns["Transform3D:translation"]])
    np.testing.assert_allclose(translation.reshape(-1, 3), flight.state[:, 0:3], rtol=1e-6)  # stored as float32


def test_the_attitude_quaternion_is_xyzw_of_the_zyx_euler_angles(flight, recorded):
    """Rerun's quaternions (x, y, z, w) turned back into ZYX Euler angles give the flown phi, theta, psi."""
    _, columns = recorded["/world/quadrotor"]
    quat = np.array([row[0] if np.ndim(row) == 2 else row for row in columns["Transform3D:quaternion"]],
                    dtype=float).reshape(-1, 4)
    assert np.all(np.abs(flight.state[:, 6:9]).max(axis=0) > 1e-3)  # all three angles move: order matters
    psi, theta, phi = Rotation.from_quat(quat).as_euler("ZYX").T  # scipy takes (x, y, z, w), scalar last
    np.testing.assert_allclose(np.stack([phi, theta, psi], axis=1), flight.state[:, 6:9], atol=1e-6)  # float32
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-6)
    for i, name in enumerate(("phi", "theta", "psi")):
        np.testing.assert_array_equal(scalars(recorded, f"/attitude/{name}"),
                                      np.stack([flight.state[:, 6 + i], flight.attitude_reference[:, i]], axis=1))


def test_rotor_speeds_controls_thrust_arrows_and_disturbance(flight, recorded):
    speeds = scalars(recorded, "/rotor_speeds")
    np.testing.assert_array_equal(speeds[:, :4], flight.rotor_speeds)
    np.testing.assert_array_equal(speeds[:, 4], PARAMS.rotor_speed_max)
    for i in range(4):
        np.testing.assert_array_equal(scalars(recorded, f"/controls/U{i + 1}")[:, 0], flight.controls[:, i])
    assert np.ptp(flight.controls, axis=0).min() > 0.0  # every column varies: a swap would show
    np.testing.assert_array_equal(scalars(recorded, "/disturbance/m_x")[:, 0], flight.disturbance_torque[:, 0])
    assert np.ptp(flight.disturbance_torque[:, 0]) > 0.0
    _, columns = recorded["/world/quadrotor/thrust"]
    vectors = np.array(columns["Arrows3D:vectors"], dtype=float)  # (n, 4, 3): one arrow per rotor
    np.testing.assert_allclose(vectors[:, :, 2], PARAMS.thrust_coefficient * flight.rotor_speeds**2 * 10.0,
                               rtol=1e-6)  # 1 m per 0.1 N, float32
    np.testing.assert_array_equal(vectors[:, :, :2], 0.0)


def test_noise_wind_and_learning_signals(flight, recorded):
    noise = flight.measured_state - flight.state
    np.testing.assert_array_equal(scalars(recorded, "/measured/position"), noise[:, 0:3])
    np.testing.assert_array_equal(scalars(recorded, "/measured/attitude"), noise[:, 6:9])
    assert np.abs(noise[:, 0:3]).max() > 0.0
    np.testing.assert_array_equal(scalars(recorded, "/wind"), flight.wind_velocity)
    np.testing.assert_array_equal(flight.wind_velocity, np.tile([1.0, -0.5, 0.2], (flight.n_periods, 1)))
    for group in ("critic_signal", "consequent_norm", "learning_rate"):
        values = getattr(flight, group)
        for i, axis in enumerate(AXIS_ORDER):
            np.testing.assert_array_equal(scalars(recorded, f"/{group}/{axis}")[:, 0], values[:, i])
        assert len(np.unique(values)) > 1  # not one constant: a wrong column would show
