"""Baseline controllers flown on the same plant as the ACNFC: PID, geometric SE(3), linear MPC, L1, INDI, RL (PPO).

Every baseline implements ``acnfc.interface.Controller``; ``make_baseline(name)`` builds one by name. A law
may also fly under the name of one of its designs (``DESIGNS``: ``geometric-instant``, the textbook pole placement
for a loop without delay, and ``geometric-delay``, the shipped delay-margin design); its short name flies the
shipped design (``geometric`` is ``geometric-delay``, flight for flight). ``<law>-tuned`` flies the law's tuned
design, ``controllers/<law>-tuned.toml`` (``acnfc.baselines.designs``: written by ``python -m sims.tune
--controller LAW`` with the same budget, sampler and training flights as the ACNFC's critics).
"""

from __future__ import annotations

import enum
import math

from acnfc.interface import Controller
from models.params import QuadrotorParams

__all__ = ["ALIASES", "BASELINES", "Baseline", "DESIGNS", "NAMES", "TUNED", "law_of", "make_baseline"]


class Baseline(enum.Enum):
    """The baseline controllers, by the name ``--controller`` takes."""

    PID = "pid"  # cascaded PID, discrete pole placement on the hover model
    GEOMETRIC = "geometric"  # Lee, Leok and McClamroch (2010), SE(3)
    MPC = "mpc"  # linear MPC about hover, rotor limits exact (DAQP)
    L1 = "l1"  # L1-adaptive augmentation of the geometric controller (L1Quad)
    INDI = "indi"  # incremental nonlinear dynamic inversion (Smeur et al.; Tal and Karaman)
    RL = "rl"  # a PPO policy (Stable-Baselines3) flown in plain numpy (docs/rl.md)
    # named designs of one law (DESIGNS); listed last so that BASELINES keeps one name per law
    GEOMETRIC_INSTANT = "geometric-instant"  # GeometricGains.pole_placement: the textbook, delay-free design
    GEOMETRIC_DELAY = "geometric-delay"  # GeometricGains.for_delay: 45 deg of phase margin at 2 periods
    # tuned designs (TUNED): controllers/<law>-tuned.toml
    PID_TUNED = "pid-tuned"
    GEOMETRIC_TUNED = "geometric-tuned"
    MPC_TUNED = "mpc-tuned"
    L1_TUNED = "l1-tuned"
    INDI_TUNED = "indi-tuned"


#: The named designs of a law, beside the law's short name (the scripts' and the stress test's default lists keep
#: one name per law; the benchmark flies these instead of the short name).
DESIGNS: tuple[str, ...] = ("geometric-instant", "geometric-delay")
#: The tuned design of each designed law, ``<law>-tuned`` (``acnfc.baselines.designs.LAWS``, in its order).
TUNED: tuple[str, ...] = ("pid-tuned", "geometric-tuned", "mpc-tuned", "l1-tuned", "indi-tuned")
#: Short name -> the design it flies: old commands keep their flights.
ALIASES: dict[str, str] = {"geometric": "geometric-delay"}
#: One name per control law, each at its shipped design (``ALIASES``).
BASELINES: tuple[str, ...] = tuple(b.value for b in Baseline if b.value not in DESIGNS + TUNED)
#: Every name ``make_baseline`` (and ``python -m sims.fly --controller``) accepts.
NAMES: tuple[str, ...] = tuple(b.value for b in Baseline)


def law_of(name: str | Baseline) -> str:
    """The control law a baseline name flies: ``geometric`` for ``geometric-instant`` and ``geometric-tuned``."""
    name = name.value if isinstance(name, Baseline) else name
    return name.removesuffix("-tuned").removesuffix("-instant").removesuffix("-delay")


def make_baseline(name: str | Baseline, *, params: QuadrotorParams | None = None, control_period: float = 0.01,
                  design: str = "") -> Controller:
    """The baseline controller called ``name`` for the vehicle ``params``, stepped every ``control_period`` s.

    ``design``: a design file (``acnfc.baselines.designs``) of the name's law, flown in place of the name's own
    design; ``<law>-tuned`` names read ``controllers/<law>-tuned.toml``.

    Raises:
      ValueError: for a name not in ``NAMES``, a non-positive control period, a design file that cannot be
        read or designs another law, or a design for the RL policy (trained, not designed).
      ModuleNotFoundError: for ``"mpc"`` when its QP solver (the ``daqp`` package) is not installed.
    """
    if isinstance(name, Baseline):
        name = name.value
    if name not in NAMES:
        raise ValueError(f"unknown baseline controller {name!r}; choose one of {', '.join(NAMES)}")
    if not (isinstance(control_period, (int, float)) and math.isfinite(control_period) and control_period > 0.0):
        raise ValueError(f"control_period must be a positive number of seconds, got {control_period!r}")
    params = params if params is not None else QuadrotorParams()
    if design or name in TUNED:
        from acnfc.baselines.designs import build_design, read_design_file, tuned_path

        law = law_of(name)
        if law == "rl":
            raise ValueError("the rl policy is trained, not designed: it takes no design file")
        if law == "mpc":
            _require_daqp()
        file = read_design_file(design or tuned_path(law), law)
        return build_design(law, file.point, params, control_period, name=name)
    # Imported on demand: the registry stays importable (and ``--help`` fast) without the MPC's solver.
    if name == "pid":
        from acnfc.baselines.pid import CascadedPID
        return CascadedPID(params, control_period=control_period)
    if name in ("geometric", "geometric-delay"):
        from acnfc.baselines.geometric import GeometricController
        return GeometricController(params, control_period=control_period, name=name)  # for_delay by default
    if name == "geometric-instant":
        from acnfc.baselines.geometric import GeometricController, GeometricGains
        return GeometricController(params, control_period=control_period, name=name,
                                   gains=GeometricGains.pole_placement(params, control_period))
    if name == "l1":
        from acnfc.baselines.l1 import L1AdaptiveGeometric
        return L1AdaptiveGeometric(params, control_period=control_period)
    if name == "indi":
        from acnfc.baselines.indi import INDIController
        return INDIController(params, control_period=control_period)
    if name == "rl":
        from acnfc.baselines.rl import RLController
        return RLController(params, control_period=control_period)
    _require_daqp()
    from acnfc.baselines.mpc import LinearMPC

    return LinearMPC(params, control_period=control_period)


def _require_daqp() -> None:
    try:
        import acnfc.baselines.mpc  # noqa: F401
    except ModuleNotFoundError as error:
        if error.name != "daqp":
            raise
        raise ModuleNotFoundError("the mpc baseline needs the DAQP QP solver: pip install daqp", name="daqp") from None
