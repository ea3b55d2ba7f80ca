"""The configuration tree's own code (``sims.config.tree``): the defaults in force, what each class refuses and the
whole message it gives, user code named ``package.module:attribute``, and the tree walk.

tests/test_config.py checks the surfaces derived from the tree (flags, files, schema); these check the tree.
"""

from __future__ import annotations

import math
import types

import pytest

from acnfc.baselines import Baseline
from acnfc.cascade import CascadeOptions
from acnfc.critics import Critic, MamdaniOptions
from acnfc.interface import Controller
from models.params import QuadrotorParams
from models.vehicle import load_vehicle
from sims.config.limits import DivergenceLimits
from sims.config.options import ConfigError
from sims.config.tree import (ACNFCController, BaselineController, FlightConfig, UserController, UserTrajectory,
                              VARIANTS, load_object, tree_classes)
from sims.effects.disturbance import WhiteNoiseRollMoment
from sims.effects.realism import Realism
from sims.effects.wind import Wind
from sims.plant import PlantOptions
from sims.plant.faults import Faults
from sims.trajectory import Circle, Hover, Spiral, Waypoints


class Toy:
    """A user's controller: the Controller interface, built as Toy(params=..., control_period=...)."""

    name = "toy"

    def __init__(self, params=None, control_period=None):
        self.params, self.control_period = params, control_period

    def reset(self) -> None:
        pass

    def step(self, t, state, reference):
        raise NotImplementedError


INSTANCE = Toy()
NOT_CALLABLE = 3
CIRCLE = Circle(radius=2.0)


def wrong_signature(gain):
    return Toy()


def not_a_controller(params, control_period):
    return object()


NESTED = types.SimpleNamespace(inner=types.SimpleNamespace(factory=Toy))


def refused(build, error=ValueError) -> str:
    with pytest.raises(error) as caught:
        build()
    return str(caught.value)


# ------------------------------------------------------------------------------------------ defaults in force
@pytest.mark.parametrize("trajectory, seconds", [(Spiral(), 0.0), (Hover(), 0.0),
                                                 (Waypoints(((0.0, 0.0, 1.0), (1.0, 0.0, 1.0))), 0.0),
                                                 (Circle(), 2.0)])
def test_the_smooth_start_in_force_is_the_trajectorys_default_unless_given(trajectory, seconds):
    config = FlightConfig(trajectory=trajectory)
    assert config.smooth_start_s == seconds
    given = FlightConfig(trajectory=trajectory, smooth_start=3)
    assert given.smooth_start_s == 3.0 and isinstance(given.smooth_start_s, float)
    assert FlightConfig(trajectory=trajectory, smooth_start=0.0).smooth_start_s == 0.0


def test_the_variants_are_the_cascades_presets():
    assert {name: make() for name, make in VARIANTS.items()} == {
        "reproduction": CascadeOptions(), "literal": CascadeOptions.literal(), "robust": CascadeOptions.robust(),
        "flight": CascadeOptions.flight()}


def test_names_and_labels_of_the_controllers():
    assert (ACNFCController().name, ACNFCController().label) == ("acnfc-fuzzy", "ACNFC, fuzzy critics")
    assert (ACNFCController(Critic.PD).name, ACNFCController(Critic.PD).label) == ("acnfc-pd", "ACNFC, pd critics")
    assert (BaselineController(Baseline.PID).name, BaselineController(Baseline.PID).label) == ("pid", "pid")
    user = UserController(f"{__name__}:Toy")
    assert (user.name, user.label) == (f"{__name__}:Toy",) * 2
    assert FlightConfig(controller=user).trajectory_name == "spiral"
    assert FlightConfig(trajectory=UserTrajectory("m:t")).trajectory_name == "m:t"


def test_the_acnfc_builds_the_critic_and_cascade_it_is_given_for_the_vehicle_given(tmp_path):
    crazyflie = load_vehicle("crazyflie").params
    controller = ACNFCController(Critic.PD, CascadeOptions.literal()).build(crazyflie, 0.02)
    assert controller.critic is Critic.PD and controller.options == CascadeOptions.literal()
    assert controller.control_period == 0.02 and controller.params is crazyflie
    from acnfc.critic_file import write_critic_file
    from acnfc.tuning import build_pd, paper_point

    tuned = write_critic_file(build_pd(paper_point(Critic.PD), {}, horizon_s=20.0), tmp_path / "pd.toml")
    from_file = ACNFCController(Critic.PD, critic_params=str(tuned)).build(crazyflie, 0.02)
    assert from_file.control_period == 0.02 and from_file.params is crazyflie


def test_a_flight_config_is_replaced_field_by_field():
    config = FlightConfig(duration=5.0, seed=3)
    changed = config.replace(duration=7.0)
    assert changed.duration == 7.0 and changed.seed == 3 and config.duration == 5.0


# ------------------------------------------------------------------------------------------ refusals
@pytest.mark.parametrize("changes, message", [
    (dict(vehicle=3), "vehicle must be a built-in's name or a vehicle file's path (str), got 3"),
    (dict(trajectory=3.0), "trajectory must be callable as trajectory(t), got 3.0"),
    (dict(plant=Faults()), "plant must be a PlantOptions, got Faults("),
    (dict(faults=PlantOptions()), "faults must be a Faults, got PlantOptions("),
    (dict(realism=Faults()), "realism must be a Realism, got Faults("),
    (dict(limits=Realism()), "limits must be a DivergenceLimits, got Realism("),
    (dict(disturbance=Realism()), "disturbance must be None or a WhiteNoiseRollMoment, got Realism("),
    (dict(duration=-1.0), "duration must be a positive number of seconds, got -1.0"),
    (dict(duration=math.inf), "duration must be a positive number of seconds, got inf"),
    (dict(duration="40"), "duration must be a positive number of seconds, got '40'"),
    (dict(duration=0.005), "duration 0.005 s is shorter than one control period (0.01 s)"),
    (dict(duration=3600.5), "duration 3600.5 s is longer than 3600 s (one flight keeps every period in memory; "
                            "fly several shorter flights instead)"),
    (dict(seed=2**63), f"seed must be a whole number from 0 to 2^63 - 1, got {2**63}"),
    (dict(seed=1.0), "seed must be a whole number from 0 to 2^63 - 1, got 1.0"),
    (dict(smooth_start=math.nan), "smooth_start must be a non-negative number of seconds or None, got nan"),
    (dict(smooth_start="2"), "smooth_start must be a non-negative number of seconds or None, got '2'"),
    (dict(start_offset=(0.0, 0.0)), "start_offset needs 3 finite m values, got (0.0, 0.0)"),
    (dict(start_offset=(0.0, math.nan, 0.0)), "start_offset needs 3 finite m values, got (0.0, nan, 0.0)"),
    (dict(realism=Realism(wind=Wind((1.0, 0.0, 0.0))), plant=PlantOptions(drag=False)),
     "wind acts through Eq. 4 drag; it needs plant.drag on"),
])
def test_a_flight_refuses_with_the_whole_message(changes, message):
    assert refused(lambda: FlightConfig(**changes)).startswith(message)


def test_the_edges_of_a_flight_are_accepted():
    FlightConfig(duration=0.01)  # one control period
    FlightConfig(duration=3600.0, trajectory=Hover())
    FlightConfig(seed=2**63 - 1)
    FlightConfig(seed=0, smooth_start=0)
    FlightConfig(disturbance=WhiteNoiseRollMoment(), limits=DivergenceLimits())


@pytest.mark.parametrize("build, message", [
    (lambda: ACNFCController(cascade=MamdaniOptions()), "cascade must be a CascadeOptions, got MamdaniOptions("),
    (lambda: ACNFCController(critic_params=3), "critic_params must be a file path (str), got 3"),
    (lambda: BaselineController(Baseline.PID, design=3), "design must be a file path (str), got 3"),
    (lambda: UserController("nocolon"), "a user controller is given as package.module:attribute, got 'nocolon'"),
    (lambda: UserTrajectory("nocolon"), "a user trajectory is given as package.module:attribute, got 'nocolon'"),
])
def test_each_class_refuses_with_the_whole_message(build, message):
    assert refused(build) == message or refused(build).startswith(message)


def test_a_controller_that_is_not_one_is_named():
    assert refused(lambda: FlightConfig(controller="pid")) == (
        "controller must be an ACNFCController, BaselineController or UserController, got 'pid'")


# ------------------------------------------------------------------------------------------ user code
def test_load_object_follows_the_dotted_attribute():
    assert load_object(f"{__name__}:NESTED.inner.factory", "controller") is Toy
    assert load_object("math:pi", "thing") == math.pi


@pytest.mark.parametrize("spec, message", [
    ("math", "controller 'math' must look like package.module:attribute"),
    (":pi", "controller ':pi' must look like package.module:attribute"),
    ("math:", "controller 'math:' must look like package.module:attribute"),
    ("no_such_module_here:x", "controller 'no_such_module_here:x': cannot import no_such_module_here: No module"),
    ("math:nope", "controller 'math:nope': math has no attribute 'nope'"),
    (f"{__name__}:NESTED.inner.nope", f"controller '{__name__}:NESTED.inner.nope': {__name__} has no attribute "
                                       f"'NESTED.inner.nope'"),
    ("math:pi:x", "controller 'math:pi:x': math has no attribute 'pi:x'"),  # the module is before the first ":"
])
def test_load_object_says_what_is_wrong(spec, message):
    assert refused(lambda: load_object(spec, "controller"), ConfigError).startswith(message)


def test_a_users_controller_that_cannot_be_found_is_called_a_controller():
    assert refused(lambda: UserController("math:nope").build(QuadrotorParams(), 0.01), ConfigError) == (
        "controller 'math:nope': math has no attribute 'nope'")


def test_a_users_controller_is_an_instance_a_class_or_a_factory():
    params = QuadrotorParams()
    assert UserController(f"{__name__}:INSTANCE").build(params, 0.01) is INSTANCE
    built = UserController(f"{__name__}:Toy").build(params, 0.02)
    assert isinstance(built, Toy) and built.params is params and built.control_period == 0.02
    UserController(f"{__name__}:Toy").check()  # Table 1's vehicle at the plant's period: no error


@pytest.mark.parametrize("attribute, message", [
    ("NOT_CALLABLE", "is neither a Controller nor a class or factory"),
    ("wrong_signature", "must accept params= and control_period=: "),
    ("not_a_controller", "gave object, which lacks the Controller interface (name, reset(), step(t, state, "
                         "reference)) of acnfc/interface.py"),
])
def test_a_users_controller_that_cannot_be_built_is_refused_naming_it(attribute, message):
    spec = f"{__name__}:{attribute}"
    assert refused(lambda: UserController(spec).build(QuadrotorParams(), 0.01), ConfigError) .startswith(
        f"controller {spec!r} {message}")
    assert isinstance(Toy(), Controller)


def test_a_users_trajectory_is_loaded_when_flown():
    trajectory = UserTrajectory("no_such_module_here:path")  # not loaded when made
    with pytest.raises(ConfigError, match="no_such_module_here"):
        trajectory(0.0)
    assert UserTrajectory(f"{__name__}:Toy").kind == "user"
    flown = UserTrajectory(f"{__name__}:CIRCLE")(1.5)
    assert list(flown.position) == list(CIRCLE(1.5).position)


def test_a_trajectory_that_is_not_a_builtin_is_named():
    config = FlightConfig(trajectory=lambda t: Spiral()(t))
    with pytest.raises(ConfigError, match=r"is not a built-in; wrap a user's own as UserTrajectory\('module:attr'\)"):
        config.trajectory_name


# ------------------------------------------------------------------------------------------ the tree walk
def test_the_tree_walk_finds_every_class_once():
    classes = tree_classes()
    assert classes[0] is FlightConfig and len(classes) == len(set(classes))
    for cls in (ACNFCController, BaselineController, CascadeOptions, MamdaniOptions,
                PlantOptions, Faults, Realism, DivergenceLimits, WhiteNoiseRollMoment, Spiral, Circle, Waypoints):
        assert cls in classes, cls
    assert tree_classes(Faults)[0] is Faults and FlightConfig not in tree_classes(Faults)


# ------------------------------------------------------------------------------------------ baseline designs
BUILT: list[tuple] = []


def recording_factory(params, control_period):
    """A user's factory that notes what it was built with."""
    BUILT.append((params, control_period))
    return Toy(params, control_period)


def test_a_users_controller_is_checked_at_the_period_asked_or_the_plants():
    BUILT.clear()
    UserController(f"{__name__}:recording_factory").check(0.02)
    UserController(f"{__name__}:recording_factory").check()
    assert [period for _, period in BUILT] == [0.02, PlantOptions().control_period]
    assert all(params == QuadrotorParams() for params, _ in BUILT)


def _design(tmp_path, law: str, point: dict, name: str = "d.toml"):
    from acnfc.baselines.designs import DesignFile, write_design_file

    path = tmp_path / name
    write_design_file(DesignFile(law, point, {}), path)
    return str(path)


def test_a_baseline_without_a_design_reads_no_file_and_a_missing_tuned_one_says_how_to_write_it(tmp_path,
                                                                                               monkeypatch):
    from acnfc.baselines import designs

    monkeypatch.setattr(designs, "tuned_path", lambda law: tmp_path / f"{law}-tuned.toml")  # none there
    BaselineController(Baseline.PID).check()
    message = refused(lambda: BaselineController(Baseline("pid-tuned")).check())
    assert message.startswith("design: ") and str(tmp_path / "pid-tuned.toml") in message
    assert message.endswith(" (write it with python -m sims.tune --controller pid)")


def test_a_design_file_is_read_for_its_law_and_built_once(tmp_path):
    from acnfc.baselines.designs import read_design_file, shipped_point

    geometric = _design(tmp_path, "geometric", shipped_point("geometric"))
    message = refused(lambda: BaselineController(Baseline.PID, design=geometric))
    assert message.startswith("design: ") and "designs the geometric controller, not pid" in message
    with pytest.raises(ValueError) as read:
        read_design_file(geometric, "pid")
    assert message == f"design: {read.value}"  # a file the user named: no hint to write the shipped one
    impossible = _design(tmp_path, "pid", {**shipped_point("pid"), "attitude_pole_times_period": 2.5}, "p.toml")
    assert refused(lambda: BaselineController(Baseline.PID, design=impossible)).startswith("design: ")
    assert refused(lambda: BaselineController(Baseline.RL, design=geometric)) == (
        "design: the rl policy is trained, not designed: it takes no design file")
    # the MPC's point is checked when read, its (slow) build left to the flight: a point scipy cannot solve passes
    riccati = {"position": 0.01, "thrust": 0.002, "velocity": 1.2533154056994416, "delay": 0,
               "rate": 0.674750921827741, "rotor_lag": 0.007, "horizon": 5, "angle": 0.05}
    BaselineController(Baseline.MPC, design=_design(tmp_path, "mpc", riccati, "m.toml"))


def test_a_baseline_is_built_with_its_design_for_the_vehicle_and_period_given(tmp_path):
    from acnfc.baselines.designs import shipped_point

    params = QuadrotorParams()
    shipped = BaselineController(Baseline.PID).build(params, 0.02)
    assert shipped.params is params and shipped.control_period == 0.02
    slow = _design(tmp_path, "pid", {**shipped_point("pid"), "attitude_pole_times_period": 0.03})
    tuned = BaselineController(Baseline.PID, design=slow).build(params, 0.02)
    assert tuned.control_period == 0.02 and tuned.gains != shipped.gains
