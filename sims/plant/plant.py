"""The MuJoCo quadrotor plant: rotor speeds (or U1..U4) in, the paper's state out.

MuJoCo integrates the rigid body, the rotor thrusts and the Eq. 7 drag torques (site actuators of
models/quadrotor.xml). What the MJCF cannot express is added here:

* Eq. 4 air drag (a force quadratic in the inertial velocity) and the rotor gyroscopic torques
  -Jp Omega q, +Jp Omega p of Eq. 5 depend on the state, so they are added inside every RK4 stage through
  MuJoCo's passive-force callback; written once before ``mj_step`` they would be held over the four stages
  and RK4 would drop to first order (../shared/TOOLING-NOTES.md). The callback is native code
  (``sims.plant.native``): no Python runs inside ``mj_step``, and other MuJoCo models compile and step in
  the same process. It reads this plant's parameters from a block at the end of ``data.userdata``, which
  the plant writes between steps.
* The yaw reaction -Jp Omega_dot and an external body torque m_b (the paper's disturbance m_x) do not depend
  on the state within a control period, so they go into ``qfrc_applied``. For a free joint the rotational
  generalised forces are body-frame torques and the translational ones inertial forces, which is exactly
  the frame of m_b and of f in Eqs. 3 and 5.

The rotor speeds are held constant over a control period (zero-order hold). Omega_dot is then an impulse
at each switch; spreading the change of the signed rotor sum uniformly over the following period gives the
same angular impulse -Jp (Omega_k - Omega_{k-1}), which is what a backward-difference derivative block in
the paper's Simulink model would apply.

Two realism options, both off by default (the paper's plant):

* ``PlantOptions.rotor_time_constant`` (or, when it is None, the vehicle's ``motor_time_constant``): first-order
  rotor dynamics tau Omega_i_dot = Omega_cmd_i - Omega_i.
  The command is held over the period, so Omega_i(t) = Omega_cmd_i + (Omega_i(t0) - Omega_cmd_i)
  exp(-(t - t0) / tau) exactly; the passive callback evaluates it at each RK4 stage's time and writes the
  stage's thrusts b Omega_i(t)^2 into ``ctrl`` (MuJoCo computes actuator forces after passive forces in
  every stage), and the gyroscopic terms, yaw reaction -Jp Omega_dot included, use the same Omega(t).
* wind: ``step(..., wind_velocity=w)`` makes Eq. 4's drag act on the airspeed v - w instead of v (in every
  stage, as the drag itself); the wind velocity is held over the period (sims.effects.wind draws it).

Faults and loads (``sims.plant.faults.Faults``, all off by default; with them off nothing below runs and the
plant is bit-identical to one built without them). The controllers are not told of any of them:

* a payload is a point-mass body built into this plant's own model with ``MjSpec`` (``load_model``). A
  pick-up switches ``model.body_mass`` of that body from 0 to m_p between two periods. MuJoCo reads
  body_mass, body_ipos and body_inertia afresh in every ``mj_forward`` (composite inertia, gravity), but
  ``body_subtreemass`` (by which ``mj_comPos`` divides to find the subtree centre of mass) and the other
  qpos0 constants are computed at compile time: ``mj_setConst`` recomputes them. It overwrites the state
  of the MjData it is given with qpos0, so it is given a scratch MjData, never the plant's;
* a rotor fault sets the rotor actuator's gain (``actuator_gainprm[i, 0]``, 1 for a motor) to the
  efficiency k_i: MuJoCo's actuator force is gain x ctrl, and the site's gear turns it into the thrust
  along z and the drag torque about z, so both scale by k_i exactly, with or without rotor lag (whose
  in-stage thrusts go through the same gain). ``ctrl`` stays the commanded thrust; the gyroscopic terms
  keep the commanded rotor speeds (a damaged propeller on a spinning motor);
* an external wrench is added to ``qfrc_applied`` with the disturbance torque and external force, at its
  value at the period's midpoint (held over the period, like the disturbance).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path
from collections.abc import Sequence
from typing import Any
import mujoco
import numpy as np

from models.mixing import Mixer
from models.params import QuadrotorParams
from models.state import State, euler_from_quat_wxyz, quat_wxyz_from_euler
from models.vehicle import VehicleSpec
from sims.plant.faults import Faults
from sims.plant import native
from models.loader import MODEL_PATH, PAYLOAD_BODY
from sims.plant.native import LAG_COMMAND, LAG_START, LAG_START_TIME, ROTOR_SUM, WIND
from sims.plant.options import PlantOptions  # defined apart so that a CLI's --help needs no MuJoCo
from sims.plant.physics import ROTOR_NAMES, QuadrotorPhysics

__all__ = ["NativeStepping", "PlantDivergedError", "PlantOptions", "QuadrotorPlant"]


class PlantDivergedError(RuntimeError):
    """MuJoCo found the state numerically invalid (it would otherwise reset the data silently)."""


from sims.plant.options import MAX_CONTROL_PERIOD  # noqa: E402,F401 - re-exported beside the plant's limits

#: Most MuJoCo steps per control period: beyond it a flight crawls (1000 RK4 steps of 0.01 ms per period
#: already resolve any rotor lag the plant accepts) and a typo such as timestep = 1e-9 would hang the command.
MAX_SUBSTEPS = 1000
_ZERO3 = (0.0, 0.0, 0.0)  # the inputs' default: no torque, no force (skips their checks)

#: How MuJoCo's mjWARN_BADQACC warning opens (engine_support.c); the plant raises PlantDivergedError for it.
_BADQACC_TEXT = "Nan, Inf or huge value in QACC"


class _BadQaccFilter(logging.Filter):
    """Keeps MuJoCo's bad-acceleration warning off the terminal: the plant reports it as PlantDivergedError.

    dm_control routes MuJoCo's warnings to absl logging (``mujoco.set_mju_user_warning``), which prints
    "WARNING:absl:Nan, Inf or huge value in QACC ..." beside the flight's own report. Other warnings pass.
    """

    def filter(self, record: logging.LogRecord) -> bool:
        return not str(record.getMessage()).startswith(_BADQACC_TEXT)


def _silence_badqacc_warning() -> None:
    logger = logging.getLogger("absl")
    if not any(isinstance(f, _BadQaccFilter) for f in logger.filters):
        logger.addFilter(_BadQaccFilter())


@dataclass(frozen=True, eq=False)
class NativeStepping:
    """What compiled code needs to fly ``QuadrotorPlant.step_controls`` without Python (``native_stepping``).

    A compiled flight loop (``sims.flight.compiled``) does, per period, what ``step_controls`` does with these
    values: inverted Eq. 7 with the clip to [0, Omega_max] (``Mixer.clipped_rotor_speeds``), the inputs
    ``set_inputs`` writes (thrusts into ``ctrl``, the disturbance torque and the yaw reaction
    -Jp Omega_dot into ``qfrc_applied``, the signed rotor sum into the parameter block the native passive
    callback reads), ``substeps`` calls of MuJoCo's C ``mj_step``, and the bad-acceleration check; then it
    reads the state as ``state`` does. Afterwards ``QuadrotorPlant.resume`` puts the plant's own
    bookkeeping where ``step_controls`` would have left it.

    Attributes: model_address, data_address: the ``mjModel*`` and ``mjData*``. time_address: of
    ``mjData.time`` (double). badqacc_address: of the mjWARN_BADQACC warning count (int32) and badqacc_seen
    its value now. qpos, qvel, ctrl, qfrc_applied: views of the data's arrays; block: view of the
    callback's parameter block (``sims.plant.native``), rotor_sum_slot its signed-rotor-sum slot.
    qpos_address, dof_address: of the free joint. actuators: (4,) ctrl indices of rotor1..rotor4.
    inverse_mixer: (4, 4) inverted Eq. 7 rows. spin_signs: (4,) of Eq. 5's signed sum. rotor_sum: the
    signed sum of the last period (rad/s), which sets the next period's Omega_dot.

    Wind: with ``drag``, a period's inertial wind goes into the block at ``wind_slot`` (3 doubles) when it
    differs from the last one written (``set_inputs``); without drag only still air can be flown.
    Rotor lag (``lagging``, time constant ``lag_time_constant`` in s): instead of the rotor sum and the
    yaw reaction, a period writes the lag's state as ``set_inputs`` does: the speeds the rotors have now,
    c + (s - c) exp((t0 - now) / tau) from the previous period's start speeds s, command c and start time t0
    (``lag_start``, ``lag_command``, ``lag_t0`` hold them now), into ``ctrl`` as thrusts and into the block at
    ``lag_slots`` (start time, 4 commands, 4 start speeds); the callback lags the thrusts inside the period.
    """

    model_address: int
    data_address: int
    time_address: int
    badqacc_address: int
    badqacc_seen: int
    qpos: np.ndarray
    qvel: np.ndarray
    ctrl: np.ndarray
    qfrc_applied: np.ndarray
    block: np.ndarray
    rotor_sum_slot: int
    qpos_address: int
    dof_address: int
    actuators: tuple[int, int, int, int]
    substeps: int
    control_period: float  # s
    thrust_coefficient: float  # b, N s^2/rad^2
    rotor_inertia: float  # Jp, kg m^2
    gyroscopic: bool
    rotor_speed_max: float  # rad/s
    inverse_mixer: tuple[tuple[float, float, float, float], ...]
    spin_signs: tuple[int, int, int, int]
    rotor_sum: float  # rad/s
    drag: bool
    wind_slot: int
    lagging: bool
    lag_time_constant: float  # s (0 without lag)
    lag_slots: tuple[int, int, int]  # LAG_START_TIME, LAG_COMMAND, LAG_START
    lag_start: tuple[float, float, float, float]  # rad/s
    lag_command: tuple[float, float, float, float]  # rad/s
    lag_t0: float  # s


class QuadrotorPlant:
    """The quadrotor of Table 1 stepped by MuJoCo, read out in the paper's variables.

    Args:
      model_path: MJCF file (default: the packaged models/quadrotor.xml).
      params: the parameters the plant uses for Eq. 4 drag, the gyroscopic terms and the Eq. 7 mixing;
        mass, inertia and geometry come from the MJCF (tests assert that it matches Table 1).
      options: which effects to include and the control period.
      faults: payload, rotor faults and external wrench (``sims.plant.faults``; default: none).
      vehicle: a vehicle file's spec (``models.vehicle``): the plant flies its model and its parameters (then
        ``params`` must be None). Its motor time constant is the rotor lag unless ``options`` sets one.

    One ``step`` advances one control period: ``control_period / timestep`` MuJoCo steps (an integer).
    """

    def __init__(
        self,
        model_path: str | Path = MODEL_PATH,
        *,
        params: QuadrotorParams | None = None,
        options: PlantOptions | None = None,
        faults: Faults | None = None,
        vehicle: VehicleSpec | None = None,
    ) -> None:
        if vehicle is not None and params is not None:
            raise ValueError("QuadrotorPlant takes a vehicle (its model and parameters) or params, not both")
        self.vehicle = vehicle
        self.params = vehicle.params if vehicle is not None else (params if params is not None else QuadrotorParams())
        self.options = options if options is not None else PlantOptions()
        self.faults = faults if faults is not None else Faults()
        if not isinstance(self.faults, Faults):
            raise ValueError(f"faults must be a sims.plant.faults.Faults, got {self.faults!r}")
        _silence_badqacc_warning()
        native.install()  # first: a foreign Python callback would fail the model's compile with a vaguer error
        payload = self.faults.payload
        # A vehicle other than the paper's flies the model built from its parameters (models.vehicle_model); the
        # paper's flies models/quadrotor.xml, which tests/test_vehicles.py finds equal to the built one.
        built = vehicle.params if vehicle is not None and vehicle.params != QuadrotorParams() else None
        if payload.active:
            self.physics = QuadrotorPhysics.load(model_path, payload_mass=payload.mass,
                                                 payload_position=payload.position, vehicle=built)
        else:
            self.physics = QuadrotorPhysics.load(model_path, vehicle=built)
        self.model: mujoco.MjModel = self.physics.model.ptr
        self.data: mujoco.MjData = self.physics.data.ptr
        self.mixer = Mixer(self.params)
        if self.options.timestep is not None:
            self.model.opt.timestep = self.options.timestep
        # The rotor lag: the option's if set, else the vehicle's motor time constant (0: instant rotors).
        tau = self.options.rotor_time_constant
        if tau is None and self.params.motor_time_constant > 0.0:
            tau = self.params.motor_time_constant
            if self.options.timestep is None and tau < self.model.opt.timestep:
                # A vehicle's own fast motor: the MuJoCo step shrinks to a whole fraction of the control period
                # no longer than tau, which RK4 resolves (see PlantOptions.rotor_time_constant).
                self.model.opt.timestep = self.options.control_period / math.ceil(self.options.control_period / tau)
        self.timestep = float(self.model.opt.timestep)
        substeps = self.options.control_period / self.timestep
        self.substeps = int(round(substeps))
        if self.substeps < 1 or abs(substeps - self.substeps) > 1e-9:
            raise ValueError(f"control_period {self.options.control_period} s is not a whole number of "
                             f"MuJoCo timesteps (timestep {self.timestep} s)")
        if self.substeps > MAX_SUBSTEPS:
            raise ValueError(f"timestep {self.timestep:g} s makes {self.substeps} MuJoCo steps per {self.options.control_period:g} "
                             f"s control period, more than {MAX_SUBSTEPS} (a 40 s flight would take hours); use a "
                             f"timestep of at least {self.options.control_period / MAX_SUBSTEPS:g} s")
        self.control_period = self.substeps * self.timestep
        if tau is not None and tau < self.timestep:
            raise ValueError(f"rotor_time_constant {tau} s is shorter than the MuJoCo timestep {self.timestep} s; "
                             f"RK4 cannot resolve it: use a smaller plant.timestep (--plant.timestep) or a longer rotor time constant")
        self._lagging = tau is not None
        self._lag: float = tau if tau is not None else 0.0  # s, the rotor time constant when lagging

        joint = self.model.joint("root")
        self._qpos_adr = int(joint.qposadr[0])
        self._dof_adr = int(joint.dofadr[0])
        self._actuator_ids = [self.model.actuator(name).id for name in ROTOR_NAMES]
        # Cached views into MjData (the buffers live as long as the data). The per-step path reads and
        # writes single elements through memoryviews: about 0.1 us per access instead of ~0.25 us for a
        # numpy scalar (benchmarks/bench_plant.py measures the whole step).
        # (Typed Any: typeshed's memoryview assumes integer items; these hold doubles.)
        self._qpos: Any = memoryview(self.data.qpos)
        self._qvel: Any = memoryview(self.data.qvel)
        self._ctrl: Any = memoryview(self.data.ctrl)
        self._qfrc_applied: Any = memoryview(self.data.qfrc_applied)
        self._badqacc = self.data.warning[mujoco.mjtWarning.mjWARN_BADQACC]

        self._kx, self._ky, self._kz = self.params.drag_gains
        self._jp = self.params.rotor_inertia
        self._drag = self.options.drag
        self._gyroscopic = self.options.gyroscopic
        self._b = self.params.thrust_coefficient
        self._speed_max = self.params.rotor_speed_max
        self._signs = tuple(self.params.rotor_spin_signs)
        self._rotor_sum = 0.0  # signed Omega of Eq. 5 over the current period, rad/s
        self._rotor_speeds = (0.0, 0.0, 0.0, 0.0)
        # Rotor lag: the speeds at the start of the current period, the held command and the period's start.
        self._lag_start = (0.0, 0.0, 0.0, 0.0)
        self._lag_command = (0.0, 0.0, 0.0, 0.0)
        self._lag_t0 = 0.0
        self._wind = (0.0, 0.0, 0.0)  # m/s, inertial wind velocity over the current period
        self.saturation_count = 0  # rotor commands clipped to [0, Omega_max] since reset

        # The native passive callback's inputs for this data (per data: plants never share them).
        self._block: Any = native.parameter_block(self.model, self.data)
        self._faulty = self.faults.active
        if self._faulty:
            self._init_faults()
        self.reset()

    # ----------------------------------------------------------------------------------------- state
    def reset(self, state: State | None = None, *, rotor_speeds: np.ndarray | None = None) -> State:
        """Puts the vehicle in ``state`` (default: hovering at the origin) and time back to 0.

        ``rotor_speeds`` (default: the hover speed on every rotor) are the speeds "before" the first step;
        they set Omega_dot of the first period.
        """
        state = state if state is not None else State.hover()
        values = state.as_array()
        if not np.all(np.isfinite(values)):
            raise ValueError(f"initial state must be finite, got {values.tolist()}")
        mujoco.mj_resetData(self.model, self.data)
        a, v = self._qpos_adr, self._dof_adr
        self.data.qpos[a:a + 3] = values[0:3]
        self.data.qpos[a + 3:a + 7] = quat_wxyz_from_euler(values[6], values[7], values[8])
        self.data.qvel[v:v + 3] = values[3:6]
        self.data.qvel[v + 3:v + 6] = values[9:12]
        hover = (self.params.hover_rotor_speed,) * 4
        speeds = hover if rotor_speeds is None else self._checked_speeds(rotor_speeds)[0]
        self._rotor_speeds = speeds
        self._rotor_sum = sum(sign * speed for sign, speed in zip(self._signs, speeds))
        for k, speed in zip(self._actuator_ids, speeds):
            self._ctrl[k] = self._b * speed * speed
        self._lag_start = self._lag_command = speeds
        self._lag_t0 = 0.0
        self._wind = (0.0, 0.0, 0.0)
        self.saturation_count = 0
        self._badqacc_seen = self._badqacc.number
        if self._faulty:
            self._reset_faults()
        self._write_block()  # after mj_resetData, which zeroes userdata
        mujoco.mj_forward(self.model, self.data)
        return self.state

    @property
    def time(self) -> float:
        """Simulated time in s."""
        return float(self.data.time)

    @property
    def rotor_speeds(self) -> np.ndarray:
        """(4,) rotor speeds applied over the last period, rad/s.

        With a rotor time constant: the rotors' actual speeds now (the end of the last period).
        """
        return np.array(self.rotor_speed_values)

    @property
    def rotor_speed_values(self) -> tuple[float, float, float, float]:
        """``rotor_speeds`` as four floats (what the flight loop records every period, without an array)."""
        if self._lagging:
            return self._lagged_speeds(float(self.data.time))
        return self._rotor_speeds

    @property
    def state(self) -> State:
        """The current state in the paper's variables."""
        a, v = self._qpos_adr, self._dof_adr
        # Python floats, not numpy scalars: the same doubles, and a Python controller's arithmetic on them
        # costs about half (the geometric controller's step: 13 us against 28 us).
        x, y, z, qw, qx, qy, qz = self._qpos[a:a + 7].tolist()
        vx, vy, vz, p, q, r = self._qvel[v:v + 6].tolist()
        phi, theta, psi = euler_from_quat_wxyz(qw, qx, qy, qz)
        return State(x, y, z, vx, vy, vz, phi, theta, psi, p, q, r)

    def state_vector(self) -> np.ndarray:
        """The current (12,) state in ``models.STATE_NAMES`` order."""
        return self.state.as_array()

    # ------------------------------------------------------------------------------------------ step
    def step(
        self,
        rotor_speeds: Sequence[float] | np.ndarray,
        *,
        disturbance_torque: tuple[float, float, float] | np.ndarray = _ZERO3,
        external_force: tuple[float, float, float] | np.ndarray = _ZERO3,
        wind_velocity: tuple[float, float, float] | np.ndarray | None = None,
    ) -> int:
        """Flies one control period with the given rotor speeds held.

        Args:
          rotor_speeds: (4,) commanded Omega_1..Omega_4 in rad/s; values outside [0, Omega_max] are clipped
            and counted in ``saturation_count``. With a rotor time constant they are the commands the
            rotors lag behind.
          disturbance_torque: body-frame external torque m_b of Eq. 5 in N m (m_x is its first entry).
          external_force: inertial external force of Eq. 3 in N, besides drag (pushes).
          wind_velocity: inertial wind velocity in m/s held over the period: Eq. 4 drag then acts on the
            airspeed v - w (None: still air). Needs ``PlantOptions.drag``.

        Returns:
          How many rotors were clipped in this period.

        Raises:
          ValueError: if a speed, the torque or the force is not finite.
          PlantDivergedError: if MuJoCo rejected the state as numerically invalid.
        """
        speeds, clipped = self._checked_speeds(rotor_speeds)
        return self._fly_period(speeds, clipped, disturbance_torque, external_force, wind_velocity)

    def _fly_period(self, speeds: tuple[float, float, float, float], clipped: int,
                    disturbance_torque: tuple[float, float, float] | np.ndarray,
                    external_force: tuple[float, float, float] | np.ndarray,
                    wind_velocity: tuple[float, float, float] | np.ndarray | None) -> int:
        """``step`` for speeds already finite and within [0, Omega_max] (``clipped`` of them were clipped)."""
        clipped = self._write_inputs(speeds, clipped, disturbance_torque, external_force, wind_velocity)
        began = self.data.time  # MuJoCo's reset on a bad state zeroes data.time: say when from here
        mujoco.mj_step(self.model, self.data, self.substeps)
        if self._badqacc.number != self._badqacc_seen:
            self._badqacc_seen = self._badqacc.number
            raise PlantDivergedError(f"MuJoCo reported invalid accelerations at t = {began + self.control_period:.3f} s "
                                     f"(in the period from {began:.3f} s)")
        return clipped

    def set_inputs(
        self,
        rotor_speeds: Sequence[float] | np.ndarray,
        *,
        disturbance_torque: tuple[float, float, float] | np.ndarray = _ZERO3,
        external_force: tuple[float, float, float] | np.ndarray = _ZERO3,
        wind_velocity: tuple[float, float, float] | np.ndarray | None = None,
    ) -> int:
        """Writes the inputs of the next control period into MuJoCo without stepping (see ``step``).

        The change of the signed rotor sum since the previous call sets Omega_dot of this period (with a
        rotor time constant, the rotors' lag sets it inside the period instead).
        Returns the number of rotors clipped.
        """
        speeds, clipped = self._checked_speeds(rotor_speeds)
        return self._write_inputs(speeds, clipped, disturbance_torque, external_force, wind_velocity)

    def _write_inputs(self, speeds: tuple[float, float, float, float], clipped: int,
                      disturbance_torque: tuple[float, float, float] | np.ndarray,
                      external_force: tuple[float, float, float] | np.ndarray,
                      wind_velocity: tuple[float, float, float] | np.ndarray | None) -> int:
        """``set_inputs`` for speeds already finite and within [0, Omega_max] (``clipped`` of them were clipped)."""
        tx, ty, tz = _finite3(disturbance_torque, "disturbance torque")
        fx, fy, fz = (0.0, 0.0, 0.0) if external_force is _ZERO3 else _finite3(external_force, "external force")
        if self._faulty:
            (fx, fy, fz), (tx, ty, tz) = self._apply_faults((fx, fy, fz), (tx, ty, tz))
        if wind_velocity is not None:
            wind = _finite3(wind_velocity, "wind velocity")
            if not self._drag and wind != (0.0, 0.0, 0.0):
                raise ValueError("wind acts through Eq. 4 drag, which PlantOptions(drag=False) switched off")
            if wind != self._wind:
                self._wind = wind
                self._block[WIND], self._block[WIND + 1], self._block[WIND + 2] = wind
        elif self._wind != (0.0, 0.0, 0.0):
            self._wind = (0.0, 0.0, 0.0)
            self._block[WIND] = self._block[WIND + 1] = self._block[WIND + 2] = 0.0
        self.saturation_count += clipped

        if self._lagging:
            return self._set_lagged_inputs(speeds, clipped, (fx, fy, fz), (tx, ty, tz))
        w1, w2, w3, w4 = speeds
        s1, s2, s3, s4 = self._signs
        rotor_sum = s1 * w1 + s2 * w2 + s3 * w3 + s4 * w4
        if self._gyroscopic:
            tz -= self._jp * (rotor_sum - self._rotor_sum) / self.control_period
        self._rotor_sum = rotor_sum
        self._block[ROTOR_SUM] = rotor_sum
        self._rotor_speeds = speeds
        b, ctrl = self._b, self._ctrl
        k1, k2, k3, k4 = self._actuator_ids
        ctrl[k1], ctrl[k2], ctrl[k3], ctrl[k4] = b * w1 * w1, b * w2 * w2, b * w3 * w3, b * w4 * w4
        v = self._dof_adr
        frc = self._qfrc_applied
        frc[v], frc[v + 1], frc[v + 2] = fx, fy, fz
        frc[v + 3], frc[v + 4], frc[v + 5] = tx, ty, tz
        return clipped

    def accelerations(self) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo's accelerations for the current state and inputs (runs ``mj_forward``).

        Returns:
          (3,) inertial linear acceleration in m/s^2 and (3,) body angular acceleration (p, q, r)_dot in
          rad/s^2: the quantities Eqs. 3 and 5 give.
        """
        mujoco.mj_forward(self.model, self.data)
        v = self._dof_adr
        qacc = self.data.qacc
        return qacc[v:v + 3].copy(), qacc[v + 3:v + 6].copy()

    def native_stepping(self) -> NativeStepping | None:
        """What compiled code needs to do ``step_controls(controls, disturbance_torque=m_b)`` itself, or None
        where this plant does something that description does not cover (faults, wind not calm now).
        ``NativeStepping`` says what the code must do; ``resume`` must follow it."""
        if self._faulty or self._wind != (0.0, 0.0, 0.0):
            return None
        n = int(self.model.nuserdata)
        warning_counts = self.data.warning.number  # int32 view into mjData.warning[:].number
        return NativeStepping(
            model_address=int(self.model._address),
            data_address=int(self.data._address),
            time_address=int(self.data._address) + native.struct_layout().data_time,
            badqacc_address=int(warning_counts.ctypes.data)
            + int(mujoco.mjtWarning.mjWARN_BADQACC) * int(warning_counts.strides[0]),
            badqacc_seen=int(self._badqacc_seen),
            qpos=self.data.qpos, qvel=self.data.qvel, ctrl=self.data.ctrl, qfrc_applied=self.data.qfrc_applied,
            block=self.data.userdata[n - native.BLOCK_SIZE:], rotor_sum_slot=ROTOR_SUM,
            qpos_address=self._qpos_adr, dof_address=self._dof_adr,
            actuators=tuple(int(k) for k in self._actuator_ids),  # type: ignore[arg-type]
            substeps=self.substeps, control_period=self.control_period, thrust_coefficient=self._b,
            rotor_inertia=self._jp, gyroscopic=bool(self._gyroscopic), rotor_speed_max=self._speed_max,
            inverse_mixer=self.mixer._inv_rows, spin_signs=self._signs, rotor_sum=self._rotor_sum,
            drag=bool(self._drag), wind_slot=WIND, lagging=bool(self._lagging), lag_time_constant=self._lag,
            lag_slots=(LAG_START_TIME, LAG_COMMAND, LAG_START), lag_start=self._lag_start,
            lag_command=self._lag_command, lag_t0=self._lag_t0,
        )

    def resume(self, rotor_speeds: tuple[float, float, float, float], rotor_sum: float, clipped: int, *,
               wind: tuple[float, float, float] = (0.0, 0.0, 0.0),
               lag: tuple[tuple[float, ...], tuple[float, ...], float] | None = None) -> None:
        """After compiled code flew periods per ``native_stepping``: the plant's bookkeeping as ``step_controls``
        would have left it (the last period's clipped ``rotor_speeds`` and signed ``rotor_sum``, ``clipped``
        rotors counted in all those periods, the last ``wind`` written, with rotor lag the lag's (start
        speeds, command, start time)); MuJoCo's data and the callback's block were written in place."""
        self._rotor_speeds = tuple(float(w) for w in rotor_speeds)  # type: ignore[assignment]
        self._rotor_sum = float(rotor_sum)
        self._wind = tuple(float(w) for w in wind)  # type: ignore[assignment]
        if lag is not None:
            start, command, t0 = lag
            self._lag_start = tuple(float(w) for w in start)  # type: ignore[assignment]
            self._lag_command = tuple(float(w) for w in command)  # type: ignore[assignment]
            self._lag_t0 = float(t0)
        self.saturation_count += int(clipped)
        self._badqacc_seen = self._badqacc.number

    def step_controls(
        self,
        controls: tuple[float, float, float, float],
        *,
        disturbance_torque: tuple[float, float, float] | np.ndarray = _ZERO3,
        external_force: tuple[float, float, float] | np.ndarray = _ZERO3,
        wind_velocity: tuple[float, float, float] | np.ndarray | None = None,
    ) -> int:
        """Flies one control period with the rotor speeds that realise (U1..U4) through inverted Eq. 7.

        Returns the number of rotors clipped (by the mixer, to [0, Omega_max]); the keyword arguments are
        ``step``'s.
        """
        speeds, clipped = self.mixer.clipped_rotor_speeds(controls)
        self.saturation_count += clipped
        # The mixer's speeds are finite (it refuses non-finite controls) and clipped: step's own check of
        # them would find nothing, so they go straight to the period (this runs every control period).
        return self._fly_period(speeds, 0, disturbance_torque, external_force, wind_velocity) + clipped

    # -------------------------------------------------------------------------------------- internals
    def _init_faults(self) -> None:
        """What the faults need besides the model the payload was built into (``reset`` arms them)."""
        faults = self.faults
        payload = faults.payload
        self._payload_id = self.model.body(PAYLOAD_BODY).id if payload.active else -1
        self._payload_mass = float(payload.mass)
        self._pick_time = payload.pick_time if payload.active and payload.pick_time else None
        self._pick_pending = False
        # mj_setConst overwrites the MjData it is given with the qpos0 state: never the plant's own.
        self._scratch = mujoco.MjData(self.model) if self._pick_time is not None else None
        self._efficiency = faults.rotor.efficiency if faults.rotor.active else None
        self._fault_time = float(faults.rotor.time)
        self._fault_pending = False
        self._wrench = faults.wrench if faults.wrench.active else None

    def _reset_faults(self) -> None:
        """Back to the start of a flight: no payload yet if it is picked up later, healthy rotors until the fault."""
        if self._pick_time is not None:
            self._set_payload_mass(0.0)
            self._pick_pending = True
        if self._efficiency is not None:
            self._set_rotor_gains((1.0, 1.0, 1.0, 1.0))
            self._fault_pending = True
            self._switch_events(0.0)  # a fault at t = 0 acts from the first period

    def _switch_events(self, now: float) -> None:
        """Switches on the events due at ``now`` (s, the start of the coming period)."""
        # data.time is a sum of timesteps: 2 s may read 1.9999999999999996, which is still "at 2 s".
        if self._pick_pending and now >= self._pick_time - 1e-9 * max(1.0, self._pick_time):
            self._set_payload_mass(self._payload_mass)
            self._pick_pending = False
        if self._fault_pending and now >= self._fault_time - 1e-9 * max(1.0, self._fault_time):
            self._set_rotor_gains(self._efficiency)
            self._fault_pending = False

    def _apply_faults(self, force: tuple[float, float, float], torque: tuple[float, float, float]
                      ) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """Switches the events due now and adds the external wrench of this period to ``force``, ``torque``."""
        now = float(self.data.time)
        self._switch_events(now)
        wrench = self._wrench
        if wrench is None:
            return force, torque
        s = wrench.scale(now + 0.5 * self.control_period)  # the period's midpoint: its mean to O(period^2)
        (fx, fy, fz), (tx, ty, tz) = wrench.force, wrench.torque
        return ((force[0] + s * fx, force[1] + s * fy, force[2] + s * fz),
                (torque[0] + s * tx, torque[1] + s * ty, torque[2] + s * tz))

    def _set_payload_mass(self, mass: float) -> None:
        if float(self.model.body_mass[self._payload_id]) == mass:
            return
        self.model.body_mass[self._payload_id] = mass
        mujoco.mj_setConst(self.model, self._scratch)  # body_subtreemass and the other qpos0 constants

    def _set_rotor_gains(self, gains: tuple[float, float, float, float]) -> None:
        for k, gain in zip(self._actuator_ids, gains):
            self.model.actuator_gainprm[k, 0] = gain

    def _set_lagged_inputs(self, speeds: tuple[float, float, float, float], clipped: int,
                           force: tuple[float, float, float], torque: tuple[float, float, float]) -> int:
        now = float(self.data.time)
        start = self._lagged_speeds(now)  # where the rotors are: the running period's exact solution at now
        self._lag_start, self._lag_command, self._lag_t0 = start, speeds, now
        self._write_lag_state()
        self._rotor_speeds = speeds
        b, ctrl = self._b, self._ctrl
        for k, w in zip(self._actuator_ids, start):
            ctrl[k] = b * w * w  # what the rotors give now; the passive callback updates it in every stage
        v = self._dof_adr
        frc = self._qfrc_applied
        frc[v], frc[v + 1], frc[v + 2] = force
        frc[v + 3], frc[v + 4], frc[v + 5] = torque  # -Jp Omega_dot is added in-stage: the lag makes it smooth
        return clipped

    def _lagged_speeds(self, t: float) -> tuple[float, float, float, float]:
        """The rotor speeds at time ``t`` of the current period (first-order lag towards the command)."""
        decay = math.exp((self._lag_t0 - t) / self._lag)
        c1, c2, c3, c4 = self._lag_command
        s1, s2, s3, s4 = self._lag_start
        return (c1 + (s1 - c1) * decay, c2 + (s2 - c2) * decay, c3 + (s3 - c3) * decay, c4 + (s4 - c4) * decay)

    def _checked_speeds(self, rotor_speeds: Sequence[float] | np.ndarray) -> tuple[tuple[float, float, float, float], int]:
        if len(rotor_speeds) != 4:
            raise ValueError(f"rotor_speeds needs 4 values (Omega_1..Omega_4 in rad/s), got {len(rotor_speeds)}")
        w1, w2, w3, w4 = (float(w) for w in rotor_speeds)
        if not (math.isfinite(w1) and math.isfinite(w2) and math.isfinite(w3) and math.isfinite(w4)):
            raise ValueError(f"rotor speeds must be finite, got {[w1, w2, w3, w4]} rad/s")
        top = self._speed_max
        speeds = (w1, w2, w3, w4)
        clipped = 0
        for w in speeds:
            if w < 0.0 or w > top:
                clipped += 1
        if clipped:
            w1, w2, w3, w4 = (0.0 if w < 0.0 else (top if w > top else w) for w in speeds)
            speeds = (w1, w2, w3, w4)
        return speeds, clipped

    def _write_block(self) -> None:
        """Writes every parameter the native passive callback reads (``sims.plant.native``'s slots)."""
        block = self._block
        block[native.DRAG] = 1.0 if self._drag else 0.0
        block[native.GYROSCOPIC] = 1.0 if self._gyroscopic else 0.0
        block[native.LAGGING] = 1.0 if self._lagging else 0.0
        block[native.DOF] = float(self._dof_adr)
        for i, k in enumerate(self._actuator_ids):
            block[native.ACTUATORS + i] = float(k)
        for i, gain in enumerate((self._kx, self._ky, self._kz)):
            block[native.DRAG_GAINS + i] = gain
        for i, sign in enumerate(self._signs):
            block[native.SPIN_SIGNS + i] = float(sign)
        block[WIND], block[WIND + 1], block[WIND + 2] = self._wind
        block[native.ROTOR_INERTIA] = self._jp
        block[ROTOR_SUM] = self._rotor_sum
        block[native.THRUST_COEFFICIENT] = self._b
        block[native.LAG_TIME_CONSTANT] = self._lag
        self._write_lag_state()
        block[native.MAGIC_SLOT] = native.MAGIC  # last: the callback acts only on a complete block

    def _write_lag_state(self) -> None:
        block = self._block
        block[LAG_START_TIME] = self._lag_t0
        block[LAG_COMMAND], block[LAG_COMMAND + 1], block[LAG_COMMAND + 2], block[LAG_COMMAND + 3] = self._lag_command
        block[LAG_START], block[LAG_START + 1], block[LAG_START + 2], block[LAG_START + 3] = self._lag_start


def _finite3(values: tuple[float, float, float] | np.ndarray, what: str) -> tuple[float, float, float]:
    if len(values) != 3:
        raise ValueError(f"{what} needs 3 values, got {len(values)}")
    a, b, c = float(values[0]), float(values[1]), float(values[2])
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        raise ValueError(f"{what} must be finite, got {[a, b, c]}")
    return a, b, c
