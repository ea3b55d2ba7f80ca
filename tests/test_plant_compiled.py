"""What the plant hands the compiled flight loop (``native_stepping``) and takes back (``resume``).

Short flights on both loops from fresh objects: the compiled one must fly the interpreted one bit for bit
and leave the plant where ``step_controls`` would have, so that the plant steps on identically afterwards
(the rotor sum sets the next period's Omega_dot, the clip count and the lag state carry over).
"""

from __future__ import annotations

import numpy as np
import pytest

from acnfc.kernels import fastpath as _fastpath
from acnfc.cascade import ACNFCCascade
from acnfc.critics import Critic
from models import QuadrotorParams, State
from models.mixing import ROTOR_SPIN_SIGNS, mixing_matrix
from sims.flight import compiled as fastloop
from sims.effects.plan import EffectPlan
from sims.flight.loop import fly
from sims.plant import PlantOptions, QuadrotorPlant
from sims.trajectory import Spiral

pytestmark = pytest.mark.skipif(not _fastpath.COMPILED, reason="the compiled loop needs numba")

PARAMS = QuadrotorParams()
N = 100  # periods: 1 s


def _flight(monkeypatch, interpreted: bool, options: PlantOptions | None, inputs: EffectPlan,
            start: State | None):
    with monkeypatch.context() as patch:
        if interpreted:
            patch.setenv(fastloop.ENV_INTERPRETED, "1")
        plant = QuadrotorPlant(options=options)
        result = fly(plant, ACNFCCascade(Critic.PD, params=PARAMS), Spiral(), duration=N * 0.01, inputs=inputs,
                     initial_state=start)
    return plant, result


CASES = {
    # 3 m below the spiral's start and rolled: the cascade asks for more than Omega_max, rotors clip
    "clipping": (None, EffectPlan(), State(1.0, 0.0, -3.0, 0, 0, 0, 0.3, -0.2, 0.1, 0, 0, 0)),
    "lag": (PlantOptions(rotor_time_constant=0.02), EffectPlan(), None),
    "wind": (None, EffectPlan(wind_velocity=np.tile([1.5, -0.8, 0.3], (N, 1))), None),
    "no-gyroscopic": (PlantOptions(gyroscopic=False, drag=False), EffectPlan(
        disturbance_torque=np.tile([2e-5, -1e-5, 3e-6], (N, 1))), None),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_compiled_flight_leaves_the_plant_as_the_interpreted_flight_does(monkeypatch, case):
    options, inputs, start = CASES[case]
    slow_plant, slow = _flight(monkeypatch, True, options, inputs, start)
    fast_plant, fast = _flight(monkeypatch, False, options, inputs, start)
    assert slow.timing["loop"] == "interpreted" and fast.timing["loop"] == "compiled"
    assert fast == slow
    if case == "clipping":
        assert fast_plant.saturation_count > 0 and fast.rotors_saturated.sum() == fast_plant.saturation_count
    assert fast_plant.saturation_count == slow_plant.saturation_count
    assert fast_plant.rotor_speed_values == slow_plant.rotor_speed_values
    assert type(fast_plant.rotor_speed_values[0]) is float
    assert fast_plant.time == slow_plant.time and fast_plant.state == slow_plant.state
    # Stepping on: Omega_dot from the last rotor sum, the lag from its carried state, the last wind held.
    for plant in (slow_plant, fast_plant):
        last_wind = None if inputs.wind_velocity is None else inputs.wind_velocity[-1]
        for k in range(3):
            plant.step_controls((PARAMS.hover_thrust * (1.02 + 0.01 * k), 1e-5, -2e-5, 3e-6),
                                wind_velocity=last_wind)
    assert fast_plant.state == slow_plant.state
    assert fast_plant.rotor_speed_values == slow_plant.rotor_speed_values
    assert fast_plant.saturation_count == slow_plant.saturation_count


def test_native_stepping_describes_this_plant():
    """The description against the plant's own model, data and parameters, field by field."""
    import mujoco

    from sims.plant import native

    plant = QuadrotorPlant(options=PlantOptions(rotor_time_constant=0.03, timestep=0.005))
    plant.reset(rotor_speeds=[500.0, 510.0, 520.0, 530.0])
    st = plant.native_stepping()
    assert (st.model_address, st.data_address) == (plant.model._address, plant.data._address)
    assert st.time_address - st.data_address == native.struct_layout().data_time
    counts = plant.data.warning.number
    assert st.badqacc_address == counts.ctypes.data + int(mujoco.mjtWarning.mjWARN_BADQACC) * counts.strides[0]
    assert st.badqacc_seen == plant.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
    assert np.shares_memory(st.qpos, plant.data.qpos) and np.shares_memory(st.qvel, plant.data.qvel)
    assert np.shares_memory(st.ctrl, plant.data.ctrl) and np.shares_memory(st.qfrc_applied, plant.data.qfrc_applied)
    assert st.block.shape == (native.BLOCK_SIZE,) and np.shares_memory(st.block, plant.data.userdata)
    assert st.block[native.MAGIC_SLOT] == native.MAGIC  # the block's last slot is the end of userdata
    assert st.rotor_sum_slot == native.ROTOR_SUM and st.wind_slot == native.WIND
    assert st.lag_slots == (native.LAG_START_TIME, native.LAG_COMMAND, native.LAG_START)
    root = plant.model.joint("root")
    assert (st.qpos_address, st.dof_address) == (root.qposadr[0], root.dofadr[0])
    assert st.actuators == tuple(plant.model.actuator(f"rotor{i}").id for i in range(1, 5))
    assert (st.substeps, st.control_period) == (2, 0.01)
    assert st.thrust_coefficient == PARAMS.thrust_coefficient and st.rotor_inertia == PARAMS.rotor_inertia
    assert st.rotor_speed_max == PARAMS.rotor_speed_max
    assert st.gyroscopic is True and st.drag is True and st.lagging is True and st.lag_time_constant == 0.03
    # inverted Eq. 7: its rows times Eq. 7's matrix give the identity
    np.testing.assert_allclose(np.array(st.inverse_mixer) @ mixing_matrix(PARAMS), np.eye(4), atol=1e-9)
    assert st.spin_signs == ROTOR_SPIN_SIGNS
    assert st.rotor_sum == 500.0 * st.spin_signs[0] + 510.0 * st.spin_signs[1] + 520.0 * st.spin_signs[2] \
        + 530.0 * st.spin_signs[3]
    assert st.lag_start == st.lag_command == (500.0, 510.0, 520.0, 530.0) and st.lag_t0 == 0.0
    plain = QuadrotorPlant(options=PlantOptions(drag=False, gyroscopic=False)).native_stepping()
    assert plain.gyroscopic is False and plain.drag is False and plain.lagging is False
    assert plain.lag_time_constant == 0.0 and plain.substeps == 1


def test_resume_takes_the_compiled_loops_bookkeeping():
    plant = QuadrotorPlant(options=PlantOptions(rotor_time_constant=0.03))
    plant.saturation_count = 2
    plant.resume((1, 2, 3, 4), 7, 3, wind=(1, 0, -1), lag=((5, 6, 7, 8), (9, 10, 11, 12), 1))
    assert plant._rotor_speeds == (1.0, 2.0, 3.0, 4.0) and type(plant._rotor_speeds[0]) is float
    assert plant._rotor_sum == 7.0 and plant._wind == (1.0, 0.0, -1.0) and plant.saturation_count == 5
    assert (plant._lag_start, plant._lag_command, plant._lag_t0) == ((5.0, 6.0, 7.0, 8.0), (9.0, 10.0, 11.0, 12.0), 1.0)
    assert type(plant._lag_t0) is float and type(plant._rotor_sum) is float
    assert plant._badqacc_seen == plant._badqacc.number
    calm = QuadrotorPlant()
    calm.resume((1.0, 2.0, 3.0, 4.0), 0.0, 0)
    assert calm._wind == (0.0, 0.0, 0.0) and calm._lag_t0 == 0.0 and calm._lag_command == (calm.params.hover_rotor_speed,) * 4
