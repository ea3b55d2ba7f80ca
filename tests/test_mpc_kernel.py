"""The linear MPC's compiled period (acnfc/kernels/mpc.py): DAQP called by address is ``daqp.Model`` to the bit, the
compiled flight loop flies the MPC bit for bit as the interpreted one (every MPC name, each effect, the delay line
and the lag model), its errors are the interpreted step's, and DAQP's memory is freed.

Both loops call the same kernel (``LinearMPC.step`` calls it too), so the flights compared here differ only in the
loop around the controller; that the kernel is the MPC of the module docstring is checked against its plain numpy
form in tests/test_baselines.py (the stacked map) and by ``test_the_kernel_is_the_numpy_period_to_rounding``."""

from __future__ import annotations

import gc
import math

import daqp
import numpy as np
import pytest

from acnfc.baselines import make_baseline
from acnfc.baselines.mpc import LinearMPC, MPCOptions, MPCWeights
from acnfc.kernels import fastpath as _fastpath
from acnfc.kernels import mpc as kernel
from models.params import QuadrotorParams
from models.state import State
from sims.effects.plan import EffectPlan
from sims.flight import compiled as fastloop
from sims.flight.loop import fly
from sims.flight.result import Outcome
from sims.plant import PlantOptions, QuadrotorPlant
from sims.trajectory import Circle, Spiral, Waypoints, smooth_start

from flights import interpreted  # noqa: F401  (a fixture)
from test_fastloop_baselines import EFFECTS, _fly_both, effect_flies_compiled_bit_for_bit

pytestmark = pytest.mark.skipif(not _fastpath.COMPILED, reason="the compiled loop needs numba")

#: MPC designs: the shipped one, without delay or lag states, and a short horizon with a long delay line.
OPTIONS = {"default": MPCOptions(), "instant": MPCOptions(delay=0, rotor_lag=0.0),
           "short, delay 3": MPCOptions(horizon=6, delay=3, rotor_lag=0.05)}


# --------------------------------------------------------------------------------- DAQP by address
@pytest.mark.parametrize("options", OPTIONS.values(), ids=OPTIONS.keys())
def test_daqp_by_address_is_daqp_model_bit_for_bit_on_random_qps_of_the_mpcs_shape(options):
    mpc = LinearMPC(options=options)
    hessian, constraints = mpc._objective, mpc._constraint_matrix
    n_var, n_tilt = mpc._n_var, mpc._n_tilt
    upper, lower = mpc._bounds(mpc._hover_thrust, np.zeros(n_tilt))
    model = daqp.Model()
    model.setup(hessian.copy(), np.zeros(n_var), constraints.copy(), upper.copy(), lower.copy())
    model.settings = {"iter_limit": options.iter_limit}
    solver = kernel.DAQPSolver(hessian, np.zeros(n_var), constraints, upper, lower, iter_limit=options.iter_limit)
    rng = np.random.default_rng(7)
    flags, iterations = set(), []
    for _ in range(200):  # a chain, as in flight: each solve warm-starts from the previous active set
        f = rng.normal(size=n_var) * 10.0 ** rng.uniform(0.0, 4.0)
        upper, lower = mpc._bounds(mpc._hover_thrust * (1.0 + 0.3 * rng.normal()), 0.6 * rng.normal(size=n_tilt))
        model.update(f=f, bupper=upper, blower=lower)
        expected, _, flag, info = model.solve()
        solver.f[:], solver.bupper[:], solver.blower[:] = f, upper, lower
        x, exitflag, count = solver.update_and_solve()
        assert np.array_equal(x, expected) and exitflag == flag and count == info["iterations"]
        flags.add(flag)
        iterations.append(count)
    assert flags <= {1, 2} and max(iterations) > 5  # optimal, and the constraints were active (real work)


def test_the_workspace_is_freed_at_the_next_reset_and_when_collected():
    mpc = LinearMPC()
    first = mpc._solver
    assert first._finalizer.alive
    mpc.reset()
    assert not first._finalizer.alive and mpc._solver._finalizer.alive
    last = mpc._solver._finalizer
    del mpc, first
    gc.collect()
    assert not last.alive


# ----------------------------------------------------------------------------- the kernel's arithmetic
def _numpy_step(mpc: LinearMPC, state: State, reference) -> tuple[float, ...]:
    """The MPC's period as acnfc/baselines/mpc.py had it before the kernel (numpy, daqp.Model): U1..U4, attitude."""
    from acnfc.baselines.linear_hover import signed_rotor_speed_sum

    p, o = mpc.params, mpc.options
    cpsi, spsi = math.cos(state.psi), math.sin(state.psi)
    (rx, ry, rz), (rvx, rvy, rvz), (rax, ray, raz) = reference.position, reference.velocity, reference.acceleration
    dx, dy = state.x - rx, state.y - ry
    tilt = max(math.cos(state.phi) * math.cos(state.theta), mpc._min_trim_cos)
    trim = min(0.25 * p.mass * p.gravity / tilt, mpc._upper)
    hover = (mpc._hover_thrust,) * 4
    z = [cpsi * dx + spsi * dy, -spsi * dx + cpsi * dy, state.z - rz, cpsi * state.vx + spsi * state.vy,
         -spsi * state.vx + cpsi * state.vy, state.vz, state.phi, state.theta,
         math.remainder(state.psi - reference.yaw, 2.0 * math.pi), state.p, state.q, state.r,
         signed_rotor_speed_sum(hover, p)]
    if mpc._beta > 0.0:
        z.extend([c - trim for c in hover])
    for _ in range(o.delay):
        z.extend(hover)
    z.extend((trim, cpsi * rvx + spsi * rvy, -spsi * rvx + cpsi * rvy, rvz, cpsi * rax + spsi * ray,
              -spsi * rax + cpsi * ray, raz, reference.yaw_rate))
    data = mpc._stacked @ np.array(z)
    n_f = mpc._n_var - 1
    upper, lower = mpc._bounds(trim, data[n_f:n_f + mpc._n_tilt])
    model = daqp.Model()
    model.setup(mpc._objective.copy(), np.append(data[:n_f], o.tilt_slack_linear), mpc._constraint_matrix.copy(),
                upper, lower)
    model.settings = {"iter_limit": o.iter_limit}
    solution = model.solve()[0]
    thrusts = np.minimum(np.maximum(solution[:4] + trim, mpc._lower), mpc._upper)
    x1 = data[n_f + mpc._n_tilt:] + mpc._bd_attitude @ thrusts
    return (*(mpc._thrust_to_controls @ thrusts).tolist(), float(x1[0]), float(x1[1]), float(x1[2]) + reference.yaw)


@pytest.mark.parametrize("options", OPTIONS.values(), ids=OPTIONS.keys())
def test_the_kernel_is_the_numpy_period_to_rounding(options):
    # The kernel sums the stacked map row by row in z's order, numpy's BLAS in its own: the same numbers to
    # rounding (a cold start each, from the hover history, so both solve the same QP).
    rng = np.random.default_rng(3)
    for k in range(20):
        state = State(*(rng.normal(0.0, 0.3, 12) * [1, 1, 1, 1, 1, 1, 0.3, 0.3, 1, 1, 1, 1]).tolist())
        reference = Circle()(0.37 * k)
        mpc = LinearMPC(options=options)
        command = mpc.step(0.0, state, reference)
        np.testing.assert_allclose((*command.controls, *command.attitude_reference), _numpy_step(mpc, state, reference),
                                   rtol=1e-9, atol=1e-12)
        assert mpc.last_exitflag in (1, 2) and mpc.last_iterations >= 0


# ------------------------------------------------------------------------------- compiled = interpreted
MPC_NAMES = ("mpc", "mpc-tuned")


@pytest.mark.parametrize("name", MPC_NAMES)
def test_every_mpc_name_flies_compiled_bit_for_bit(interpreted, name):
    for reference in (Spiral(), smooth_start(Spiral(), 1.0), Waypoints()):
        slow, fast = _fly_both(interpreted, name, lambda p, c: fly(p, c, reference, duration=3.0))
        assert slow.timing["loop"] == "interpreted" and fast.timing["loop"] == "compiled"
        assert fast == slow and fast.outcome is Outcome.COMPLETED


@pytest.mark.parametrize("options", OPTIONS.values(), ids=OPTIONS.keys())
def test_each_mpc_design_flies_compiled_bit_for_bit_with_delay_and_lag(interpreted, options):
    # The MPC's own delay line and lag states against the plant's delay and rotor lag (and without either).
    inputs = EffectPlan(control_delay=2)
    slow, fast = _fly_both(interpreted, "mpc",
                           lambda p, c: fly(p, c, smooth_start(Circle(), 1.0), duration=2.0, inputs=inputs),
                           plant_options=PlantOptions(rotor_time_constant=0.03),
                           controller=lambda: LinearMPC(options=options))
    assert fast == slow and fast.timing["loop"] == "compiled"


@pytest.mark.parametrize("effect", EFFECTS)
@pytest.mark.parametrize("name", MPC_NAMES)
def test_each_effect_flies_the_mpc_compiled_bit_for_bit(interpreted, name, effect):
    effect_flies_compiled_bit_for_bit(interpreted, name, effect)


def test_the_mpcs_memory_after_a_compiled_flight_is_the_interpreted_ones(interpreted):
    n = 200
    rng = np.random.default_rng(5)
    inputs = EffectPlan(measurement_noise=rng.normal(0.0, 0.002, (n, 12)), control_delay=1,
                        wind_velocity=np.repeat([[1.0, 0.0, 0.0], [0.5, 0.5, 0.0]], n // 2, axis=0),
                        disturbance_torque=rng.normal(0.0, 0.01, (n, 3)))
    controllers = []

    def flight(plant, controller):
        controllers.append(controller)
        return fly(plant, controller, Spiral(), duration=n * 0.01, inputs=inputs)

    slow, fast = _fly_both(interpreted, "mpc", flight, plant_options=PlantOptions(rotor_time_constant=0.02))
    assert fast == slow and fast.timing["loop"] == "compiled"
    a, b = controllers
    assert (a.last_exitflag, a.last_iterations, a.last_tilt_slack) == (b.last_exitflag, b.last_iterations,
                                                                      b.last_tilt_slack)
    assert a.last_exitflag in (1, 2) and a.last_iterations > 0
    assert np.array_equal(a._work, b._work)  # the delay line, the lag estimate, the thrusts last held


def test_a_diverging_mpc_flight_ends_at_the_same_period_with_the_same_message(interpreted):
    from sims.config.limits import DivergenceLimits

    limits = DivergenceLimits(max_position_error=0.5)
    slow, fast = _fly_both(interpreted, "mpc", lambda p, c: fly(p, c, Spiral(), duration=3.0, limits=limits))
    assert slow.outcome is Outcome.DIVERGED and "position error" in slow.message
    assert fast == slow and fast.message == slow.message and fast.timing["loop"] == "compiled"


# ------------------------------------------------------------------------------------------ errors
def test_a_failed_qp_raises_one_clear_error_on_both_loops_and_leaves_the_same_memory(interpreted, monkeypatch):
    # One active-set iteration is not enough once the spiral's tilt bound acts: DAQP's exit flag -4 (iteration
    # limit), in the same period on both loops.
    def tight() -> LinearMPC:
        return LinearMPC(options=MPCOptions(iter_limit=1))

    original, flown = fastloop.fly_compiled, []

    def spy(*args, **kwargs):
        flown.append(True)
        return original(*args, **kwargs)

    monkeypatch.setattr(fastloop, "fly_compiled", spy)
    slow, fast = _fly_both(interpreted, "mpc", lambda p, c: fly(p, c, Spiral(), duration=1.0), controller=tight,
                           step_after=False)
    assert flown == [True]  # the second flight flew compiled
    assert isinstance(slow, RuntimeError) and type(fast) is RuntimeError and str(fast) == str(slow)
    assert str(slow).startswith("MPC QP failed at t = ") and str(slow).endswith("DAQP exit flag -4")
    mpc = tight()
    with pytest.raises(RuntimeError, match="DAQP exit flag -4"):
        for k in range(100):
            mpc.step(k * 0.01, State(*([0.0] * 12)), Spiral()(k * 0.01))
    assert mpc.last_exitflag == -4 and mpc.last_iterations >= 1


def test_an_infinite_angle_raises_pythons_error_and_changes_nothing():
    mpc = LinearMPC()
    mpc.step(0.0, State(*([0.0] * 12)), Circle()(0.0))
    before = mpc._work.copy()
    for angle in (6, 7, 8):
        values = [0.0] * 12
        values[angle] = math.inf
        with pytest.raises(ValueError, match="math domain error"):
            mpc.step(0.01, State(*values), Circle()(0.01))
        work, fdata, idata, rows, buffers = mpc.kernel_arguments()
        assert kernel.step(0.01, work, fdata, idata, rows, buffers) == kernel.FAILED_DOMAIN
        memory = slice(kernel.MEMORY, None)
        assert np.array_equal(mpc._work[memory], before[memory])


def test_a_subclass_of_the_mpc_flies_interpreted():
    class MPC(LinearMPC):
        pass

    assert fly(QuadrotorPlant(), MPC(), Circle(), duration=0.2).timing["loop"] == "interpreted"
    assert fly(QuadrotorPlant(), make_baseline("mpc"), Circle(), duration=0.2).timing["loop"] == "compiled"


def test_another_vehicle_and_weights_fly_compiled_bit_for_bit(interpreted):
    params = QuadrotorParams(mass=0.044)
    slow, fast = _fly_both(interpreted, "mpc", lambda p, c: fly(p, c, smooth_start(Circle(), 1.0), duration=2.0),
                           controller=lambda: LinearMPC(params, weights=MPCWeights(position=0.05, thrust=None)))
    assert fast == slow and fast.timing["loop"] == "compiled"
