"""The plant's native passive callback: the same forces as a plain Python reference, and other MuJoCo
models (a free box, a dm_control suite task) compile and step unharmed beside the plant."""

import ctypes
import math

import mujoco
import numpy as np
import pytest

from models import ROTOR_SPIN_SIGNS, QuadrotorParams, State
from sims.plant import PlantOptions, QuadrotorPlant
from sims.plant import native

PARAMS = QuadrotorParams()
HOVER = PARAMS.hover_rotor_speed
SPINNING = State(0.1, -0.2, 1.0, 1.5, -1.0, 0.5, 0.2, -0.1, 0.3, 2.0, -1.5, 0.8)
REALISTIC = PlantOptions(rotor_time_constant=0.02, timestep=0.0025)  # drag, gyroscopic, rotor lag (+ wind below)

# A free box in free fall, with userdata of its own that is not a plant block (random numbers).
FREE_BOX_XML = """
<mujoco>
  <size nuserdata="40"/>
  <option timestep="0.005" integrator="RK4" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="box" pos="0 0 10"><freejoint/><geom type="box" size=".1 .2 .3" mass="2"/></body>
  </worldbody>
</mujoco>
"""


def fly(plant: QuadrotorPlant, n_periods: int, seed: int) -> np.ndarray:
    """(n_periods, 16) states and rotor speeds of a flight with random rotor commands, torques and wind."""
    rng = np.random.default_rng(seed)
    plant.reset(SPINNING)
    rows = []
    for _ in range(n_periods):
        wind = rng.normal(0.0, 2.0, 3) if plant.options.drag else None
        plant.step(HOVER + rng.normal(0.0, 150.0, 4), disturbance_torque=rng.normal(0.0, 1e-4, 3),
                   wind_velocity=wind)
        rows.append(np.concatenate([plant.state_vector(), plant.rotor_speeds]))
    return np.array(rows)


def reference_passive(plant: QuadrotorPlant, wind, t: float):
    """The in-stage forces written plainly (the former Python callback): (6,) qfrc_passive and (4,) ctrl."""
    qvel = plant.data.qvel
    kx, ky, kz = PARAMS.drag_gains
    jp, b = PARAMS.rotor_inertia, PARAMS.thrust_coefficient
    force = np.zeros(6)
    if plant.options.drag:
        v = [qvel[i] - wind[i] for i in range(3)]
        force[0] = 0.0 - kx * v[0] * abs(v[0])
        force[1] = 0.0 - ky * v[1] * abs(v[1])
        force[2] = 0.0 - kz * v[2] * abs(v[2])
    tau = plant.options.rotor_time_constant
    if tau is None:
        speeds = plant.rotor_speeds
        thrusts = plant.data.ctrl.copy()
        if plant.options.gyroscopic:
            h = jp * sum(s * w for s, w in zip(ROTOR_SPIN_SIGNS, speeds))
            force[3] -= h * qvel[4]
            force[4] += h * qvel[3]
        return force, thrusts
    decay = math.exp((plant._lag_t0 - t) / tau)
    w = [c + (s - c) * decay for c, s in zip(plant._lag_command, plant._lag_start)]
    thrusts = np.array([b * x * x for x in w])
    if plant.options.gyroscopic:
        s1, s2, s3, s4 = ROTOR_SPIN_SIGNS
        c1, c2, c3, c4 = plant._lag_command
        h = jp * (s1 * w[0] + s2 * w[1] + s3 * w[2] + s4 * w[3])
        rate = (s1 * (c1 - w[0]) + s2 * (c2 - w[1]) + s3 * (c3 - w[2]) + s4 * (c4 - w[3])) / tau
        force[3] -= h * qvel[4]
        force[4] += h * qvel[3]
        force[5] -= jp * rate
    return force, thrusts


@pytest.mark.parametrize("options", [PlantOptions(), PlantOptions(drag=False), PlantOptions(gyroscopic=False),
                                     REALISTIC, PlantOptions(rotor_time_constant=0.01, gyroscopic=False)],
                         ids=["paper", "no-drag", "no-gyro", "lag", "lag-no-gyro"])
def test_callback_forces_equal_a_plain_reference_exactly(options):
    """From random states and inputs, mj_forward's qfrc_passive and ctrl are the reference's, bit for bit.

    The MJCF has no springs, dampers or fluid forces, so MuJoCo's own passive force is 0.0 and the whole of
    qfrc_passive is the callback's.
    """
    rng = np.random.default_rng(11)
    plant = QuadrotorPlant(options=options)
    for _ in range(20):
        plant.reset(State.from_array(rng.uniform(-3.0, 3.0, 12)))
        for _ in range(int(rng.integers(0, 3))):  # some periods in, so the lag has a start and a command
            plant.step(HOVER + rng.normal(0.0, 200.0, 4))
        wind = tuple(rng.normal(0.0, 3.0, 3)) if options.drag else (0.0, 0.0, 0.0)
        plant.set_inputs(HOVER + rng.normal(0.0, 200.0, 4), wind_velocity=wind if options.drag else None)
        plant.data.time += rng.uniform(0.0, plant.control_period)  # a stage's time inside the period
        expected_force, expected_ctrl = reference_passive(plant, wind, plant.data.time)
        mujoco.mj_forward(plant.model, plant.data)
        np.testing.assert_array_equal(plant.data.qfrc_passive, expected_force)
        np.testing.assert_array_equal(plant.data.ctrl, expected_ctrl)


def test_layout_found_at_import_points_at_the_buffers_of_any_model():
    """Another model than the probes the offsets were found on: a hinge and two motors."""
    model = mujoco.MjModel.from_xml_string("""
      <mujoco><size nuserdata="7"/>
        <worldbody><body><joint name="hinge"/><geom size=".1"/><site name="s"/></body></worldbody>
        <actuator><motor joint="hinge"/><motor site="s"/></actuator>
      </mujoco>""")
    data = mujoco.MjData(model)
    data.time = 3.25
    word = lambda address, offset: ctypes.c_uint64.from_address(address + offset).value  # noqa: E731
    layout = native.struct_layout()
    assert word(data._address, layout.data_qvel) == data.qvel.ctypes.data
    assert word(data._address, layout.data_ctrl) == data.ctrl.ctypes.data
    assert word(data._address, layout.data_qfrc_passive) == data.qfrc_passive.ctypes.data
    assert word(data._address, layout.data_userdata) == data.userdata.ctypes.data
    assert ctypes.c_double.from_address(data._address + layout.data_time).value == 3.25
    assert ctypes.c_int64.from_address(model._address + layout.model_nuserdata).value == 7
    # The compiled (possibly disk-cached) callback reports the same offsets, in words.
    offsets = (layout.data_time, layout.data_qvel, layout.data_ctrl, layout.data_qfrc_passive, layout.data_userdata,
               layout.model_nuserdata)
    assert native._compiled_layout(native.passive_callback()) == tuple(k // 8 for k in offsets)


def free_box_fall(seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """Compiles FREE_BOX_XML and lets it fall: (n,) times and (n, 7) qpos after each step."""
    model = mujoco.MjModel.from_xml_string(FREE_BOX_XML)
    data = mujoco.MjData(model)
    data.userdata[:] = np.random.default_rng(2).normal(size=40)
    times, qpos = [], []
    for _ in range(round(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)
        times.append(data.time)
        qpos.append(data.qpos.copy())
    assert not np.any(data.qfrc_passive)
    return np.array(times), np.array(qpos)


def cartpole_swingup(n_steps: int) -> np.ndarray:
    """Loads dm_control's cartpole swingup and steps it with a fixed action: (n_steps, 4) observations."""
    from dm_control import suite
    env = suite.load("cartpole", "swingup", task_kwargs={"random": 0})
    env.reset()
    rows = []
    for k in range(n_steps):
        timestep = env.step(np.array([math.sin(0.05 * k)]))
        rows.append(np.concatenate([timestep.observation["position"], timestep.observation["velocity"]]))
    return np.array(rows)


def without_callback(run, *args):
    """``run(*args)`` with no passive callback installed (the plain MuJoCo answer), then the plant's back."""
    mujoco.set_mjcb_passive(None)
    try:
        return run(*args)
    finally:
        native.install()


def test_other_models_compile_and_step_beside_the_plant_and_the_plant_is_unchanged():
    plant = QuadrotorPlant(options=REALISTIC)
    first = fly(plant, 300, seed=4)
    assert mujoco.get_mjcb_passive() is native.passive_callback().ctypes

    # A free box compiled and flown now falls as -g t^2/2 (RK4 is exact for a constant acceleration up to
    # rounding: 1e-12 m bounds it over 1 s from 10 m) and exactly as with no callback at all.
    times, qpos = free_box_fall(1.0)
    np.testing.assert_allclose(qpos[:, 2], 10.0 - 0.5 * 9.81 * times**2, rtol=0.0, atol=1e-12)
    np.testing.assert_array_equal(qpos[:, [0, 1]], 0.0)
    np.testing.assert_array_equal(qpos[:, 3:], np.tile([1.0, 0.0, 0.0, 0.0], (len(times), 1)))
    np.testing.assert_array_equal(qpos, without_callback(free_box_fall, 1.0)[1])

    # A dm_control suite task (nuserdata = 0) loads and steps exactly as without the callback.
    beside = cartpole_swingup(200)
    np.testing.assert_array_equal(beside, without_callback(cartpole_swingup, 200))
    assert np.ptp(beside[:, 0]) > 0.01  # the cart did move

    again = fly(plant, 300, seed=4)
    np.testing.assert_array_equal(again, first)
    np.testing.assert_array_equal(fly(QuadrotorPlant(options=REALISTIC), 300, seed=4), first)


def test_interleaved_plants_with_different_options_equal_each_alone():
    """Each data carries its own parameter block: two plants stepped in turn fly as each flies alone."""
    options = (PlantOptions(), REALISTIC)
    alone = [fly(QuadrotorPlant(options=o), 100, seed=7 + k) for k, o in enumerate(options)]
    plants = [QuadrotorPlant(options=o) for o in options]
    rngs = [np.random.default_rng(7 + k) for k in range(2)]
    rows: list[list[np.ndarray]] = [[], []]
    for plant in plants:
        plant.reset(SPINNING)
    for _ in range(100):
        for plant, rng, out in zip(plants, rngs, rows):
            wind = rng.normal(0.0, 2.0, 3)
            plant.step(HOVER + rng.normal(0.0, 150.0, 4), disturbance_torque=rng.normal(0.0, 1e-4, 3),
                       wind_velocity=wind)
            out.append(np.concatenate([plant.state_vector(), plant.rotor_speeds]))
    for k in range(2):
        np.testing.assert_array_equal(np.array(rows[k]), alone[k])
    assert not np.array_equal(alone[0], alone[1])


def test_a_foreign_passive_callback_is_refused_with_a_clear_message():
    def foreign(model, data):
        pass

    mujoco.set_mjcb_passive(foreign)
    try:
        with pytest.raises(RuntimeError, match="another mjcb_passive callback is installed"):
            QuadrotorPlant()
    finally:
        mujoco.set_mjcb_passive(None)
        native.install()


def test_a_model_without_the_reserved_block_is_refused():
    model = mujoco.MjModel.from_xml_string(FREE_BOX_XML.replace('nuserdata="40"', 'nuserdata="3"'))
    with pytest.raises(ValueError, match=f"nuserdata = 3.*needs {native.BLOCK_SIZE}"):
        native.parameter_block(model, mujoco.MjData(model))


def test_the_callback_reports_the_offsets_it_was_compiled_with(monkeypatch):
    """What makes a stale disk cache detectable: the report is the compiled code's constants, not Python's.

    Code compiled while an offset was different (as for another MuJoCo's layout) keeps reporting that
    offset after the module's value is back, and so differs from the layout the plant would install.
    """
    from numba import cfunc

    installed = native._compiled_layout(native.passive_callback())
    monkeypatch.setattr(native, "_D_TIME", native._D_TIME + 1)
    other = cfunc(native._SIGNATURE)(native._passive)  # uncached: compiled with the shifted constant
    monkeypatch.undo()
    assert native._compiled_layout(other) == (installed[0] + 1, *installed[1:])
    assert native._compiled_layout(native.passive_callback()) == installed
