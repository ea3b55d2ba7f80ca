"""Each baseline law's design space, its shipped design as a point of it, and design files (tuned designs).

A law's *design* is the handful of numbers a practitioner chooses when designing it — pole locations or
bandwidths (PID, geometric, INDI), Bryson maxima, horizon and model (MPC), adaptation poles and filter
cut-offs (L1) — from which the gains follow for the vehicle's nominal parameters. ``SPACES`` declares each
law's dimensions with their ranges and its shipped value (``Parameter.paper`` is the start point of a
study: the shipped design, so the first trial of a tuning study flies exactly the controller that
``make_baseline(law)`` builds). ``build_design`` turns a point into the controller; ``write_design_file`` and
``read_design_file`` keep a point in a TOML file with its provenance, as the tuned critic files do
(``controllers/<law>-tuned.toml``, written by ``python -m sims.tune --controller LAW``).

A design point holds no time: none of these parameters acts only after some moment of a flight, so a tuned
design is not bound to its training horizon the way a learning-rate schedule is (``acnfc.critic_file``).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

from acnfc.interface import Controller
from acnfc.tuning import Parameter
from models.params import QuadrotorParams

__all__ = ["DESIGN_FILE_VERSION", "DesignFile", "LAWS", "SPACES", "TUNED_FOLDER", "build_design", "check_point",
           "read_design_file", "shipped_point", "tuned_path", "write_design_file"]

#: The folder of the shipped tuned designs, ``controllers/<law>-tuned.toml`` (beside ``critics/``).
TUNED_FOLDER: Path = Path(__file__).resolve().parents[2] / "controllers"
DESIGN_FILE_VERSION = 1
_T_REFERENCE = 0.01  # s, the plant's control period: the shipped delay designs' w T are computed at it


def _delay_w_t(law: str) -> float:
    """w_att T of the shipped delay design of ``law`` (45 deg of phase margin at 2 periods), at T = 10 ms."""
    if law == "pid":
        from acnfc.baselines.pid import PIDGains

        return PIDGains.for_delay(QuadrotorParams(), _T_REFERENCE).attitude_pole * _T_REFERENCE
    from acnfc.baselines.geometric import DESIGN_DELAY, DESIGN_PHASE_MARGIN_DEG, _delay_bandwidth

    return _delay_bandwidth(_T_REFERENCE, DESIGN_DELAY, DESIGN_PHASE_MARGIN_DEG, 5.0, math.sqrt(0.5),
                            QuadrotorParams().gravity) * _T_REFERENCE


def _poles(law: str, damping: bool = True) -> list[Parameter]:
    start = _delay_w_t(law)
    out = [Parameter("attitude_pole_times_period", 0.01, 0.6, start, log=True,
                     help="w_att T: the attitude loop's pole (rad/s) times the control period; 0.3 is the "
                          "instant-loop textbook design, the shipped delay design's value is the start"),
           Parameter("separation", 2.0, 15.0, 5.0, help="attitude / position bandwidth ratio")]
    if damping:
        out.append(Parameter("damping", 0.4, 1.5, math.sqrt(0.5), help="zeta of both pole pairs"))
    return out


def _spaces() -> dict[str, tuple[Parameter, ...]]:
    pid = (*_poles("pid", damping=False),
           Parameter("yaw_pole_ratio", 0.2, 1.5, 0.5, help="yaw pole / attitude pole"))
    geometric = tuple(_poles("geometric"))
    indi = (*_poles("geometric"),
            Parameter("filter_cutoff_times_period", 0.05, 1.5, 0.3, log=True,
                      help="w_f T: the Butterworth cut-off on accelerations and inputs times the period"))
    l1 = (*_poles("geometric"),
          Parameter("predictor_pole_velocity", 0.2, 50.0, 1.0, log=True, help="-A_s on v, 1/s"),
          Parameter("predictor_pole_rate", 0.2, 50.0, 1.0, log=True, help="-A_s on W, 1/s"),
          Parameter("thrust_cutoff", 2.0, 150.0, 30.0, log=True, help="w_c of the thrust channel, rad/s"),
          Parameter("moment_cutoff", 2.0, 150.0, 30.0, log=True, help="w_c of the moment channels, rad/s"))
    mpc = (Parameter("position", 0.01, 1.0, 0.1, log=True, help="Bryson maximum of the position error, m"),
           Parameter("velocity", 0.1, 10.0, 1.0, log=True, help="Bryson maximum of the velocity error, m/s"),
           Parameter("angle", 0.05, 1.5, 0.5, log=True, help="Bryson maximum of the angles, rad"),
           Parameter("rate", 0.5, 50.0, 5.0, log=True, help="Bryson maximum of the body rates, rad/s"),
           Parameter("thrust", 0.002, 0.2, 0.02, log=True, help="Bryson maximum of a rotor's thrust change, N"),
           Parameter("horizon", 5, 40, 20, integer=True, help="prediction horizon, periods"),
           Parameter("delay", 0, 3, 2, integer=True, help="periods of command latency the model assumes"),
           Parameter("rotor_lag", 0.0, 0.05, 0.03, help="rotor time constant the model assumes, s"))
    return {"pid": pid, "geometric": geometric, "mpc": mpc, "l1": l1, "indi": indi}


class _Spaces(Mapping):
    """The design spaces, built on first use: the PID and geometric start points are the shipped delay designs,
    a second of loop-margin bisection that a process which never reads a space (``sims.tune --help``, a tuning
    worker of a critic study) should not pay at import."""

    def __init__(self) -> None:
        self._built: Mapping[str, tuple[Parameter, ...]] | None = None

    def _spaces(self) -> Mapping[str, tuple[Parameter, ...]]:
        if self._built is None:
            built = _spaces()
            if tuple(built) != LAWS:  # the names below are the keys, in order, without building
                raise AssertionError(f"design laws {tuple(built)} differ from LAWS {LAWS}")
            self._built = MappingProxyType(built)
        return self._built

    def __getitem__(self, law: str) -> tuple[Parameter, ...]:
        return self._spaces()[law]

    def __iter__(self):
        return iter(LAWS)

    def __len__(self) -> int:
        return len(LAWS)

    def __contains__(self, law: object) -> bool:
        return law in LAWS

    def __repr__(self) -> str:
        return f"SPACES({', '.join(LAWS)})"


#: The tunable laws, in the order of their spaces (the RL policy is trained, not designed: it has none).
LAWS: tuple[str, ...] = ("pid", "geometric", "mpc", "l1", "indi")
#: Each tunable law's design space (read-only), built when first read.
SPACES: Mapping[str, tuple[Parameter, ...]] = _Spaces()


def shipped_point(law: str) -> dict[str, float]:
    """The shipped design of ``law`` (what ``make_baseline(law)`` flies) as a point of its space."""
    return {p.name: (int(p.paper) if p.integer else p.paper) for p in _space(law)}


def _space(law: str) -> tuple[Parameter, ...]:
    if law not in SPACES:
        raise ValueError(f"no design space for controller {law!r}; designed laws: {', '.join(LAWS)}")
    return SPACES[law]


def check_point(law: str, point: Mapping[str, Any], where: str = "design") -> dict[str, float]:
    """The point with every dimension of ``law``'s space present, a finite number, whole where integer.

    Values outside the search range are allowed (a user may design outside it); the law's own checks
    (``build_design``) refuse what cannot be built.

    Raises:
      ValueError: one line naming ``where`` and the missing, unknown or malformed keys.
    """
    space = _space(law)
    names = [p.name for p in space]
    missing, unknown = [n for n in names if n not in point], sorted(set(point) - set(names))
    if missing or unknown:
        raise ValueError(f"{where}: the {law} design needs {', '.join(names)}"
                         + (f"; missing {', '.join(missing)}" if missing else "")
                         + (f"; unknown {', '.join(unknown)}" if unknown else ""))
    out: dict[str, float] = {}
    for p in space:
        value = point[p.name]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{where}: {p.name} must be a finite number, got {value!r}")
        if p.integer:
            if value != int(value):
                raise ValueError(f"{where}: {p.name} must be a whole number, got {value!r}")
            value = int(value)
        out[p.name] = value
    return out


def build_design(law: str, point: Mapping[str, Any], params: QuadrotorParams, control_period: float,
                 *, name: str | None = None) -> Controller:
    """The ``law`` controller with the gains of design ``point`` for the vehicle ``params``.

    Raises:
      ValueError: a point the law cannot be built from (a pole outside (0, 2) / T, say).
    """
    p = check_point(law, point)
    if law == "pid":
        from acnfc.baselines.pid import CascadedPID, PIDGains

        gains = PIDGains.derive(params, control_period, attitude_pole_times_period=p["attitude_pole_times_period"],
                                separation=p["separation"], yaw_pole_ratio=p["yaw_pole_ratio"])
        controller: Any = CascadedPID(params, control_period=control_period, gains=gains)
    elif law == "mpc":
        from acnfc.baselines.mpc import LinearMPC, MPCOptions, MPCWeights

        weights = MPCWeights(position=p["position"], velocity=p["velocity"], angle=p["angle"], rate=p["rate"],
                             thrust=p["thrust"])
        options = MPCOptions(horizon=p["horizon"], delay=p["delay"], rotor_lag=p["rotor_lag"])
        controller = LinearMPC(params, control_period=control_period, weights=weights, options=options)
    else:
        from acnfc.baselines.geometric import GeometricController, GeometricGains

        poles = dict(attitude_pole_times_period=p["attitude_pole_times_period"], separation=p["separation"],
                     damping=p["damping"])
        if law == "geometric":
            controller = GeometricController(params, control_period=control_period,
                                             gains=GeometricGains.pole_placement(params, control_period, **poles))
        elif law == "indi":
            from acnfc.baselines.indi import INDIController, INDIGains

            unit = QuadrotorParams(mass=1.0, inertia_x=1.0, inertia_y=1.0, inertia_z=1.0)
            g = GeometricGains.pole_placement(unit, control_period, **poles)  # per unit mass and inertia
            cutoff = p["filter_cutoff_times_period"]
            if not 0.0 < cutoff < math.pi:
                raise ValueError(f"filter_cutoff_times_period (w_f T) must be in (0, pi), got {cutoff!r}")
            gains = INDIGains(position=g.position, velocity=g.velocity, attitude=g.attitude, rate=g.rate,
                              filter_cutoff=cutoff / control_period)
            controller = INDIController(params, control_period=control_period, gains=gains)
        else:  # l1
            from acnfc.baselines.l1 import L1AdaptiveGeometric, L1Parameters

            adaptation = L1Parameters(predictor_pole_velocity=-p["predictor_pole_velocity"],
                                      predictor_pole_rate=-p["predictor_pole_rate"],
                                      thrust_cutoff=p["thrust_cutoff"], moment_cutoff=p["moment_cutoff"])
            controller = L1AdaptiveGeometric(params, control_period=control_period, adaptation=adaptation,
                                             gains=GeometricGains.pole_placement(params, control_period, **poles))
    if name is not None:
        controller.name = name
    return controller


@dataclass(frozen=True)
class DesignFile:
    """A design point of one law and where it came from (a study's provenance, or a user's note)."""

    law: str
    point: Mapping[str, float]
    provenance: Mapping[str, Any] = field(default_factory=dict)


def tuned_path(law: str) -> Path:
    """``controllers/<law>-tuned.toml``: the shipped tuned design of ``law`` (the ``<law>-tuned`` flyer)."""
    _space(law)
    return TUNED_FOLDER / f"{law}-tuned.toml"


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise ValueError(f"cannot write {value!r} to a design file")


def write_design_file(design: DesignFile, path: str | Path) -> Path:
    """Write ``design`` as TOML (``version``, ``law``, ``[design]``, ``[provenance]``); floats round-trip exactly."""
    point = check_point(design.law, design.point)
    lines = [f"# The {design.law} controller's design (acnfc/baselines/designs.py); fly it with",
             f"#   python -m sims.fly --controller {design.law} --design {Path(path).name}",
             f"version = {DESIGN_FILE_VERSION}", f"law = {_toml_value(design.law)}", "", "[design]"]
    space = {p.name: p for p in SPACES[design.law]}
    lines += [f"{name} = {_toml_value(value)}  # {space[name].help}" for name, value in point.items()]
    if design.provenance:
        lines += ["", "[provenance]"]
        lines += [f"{key} = {_toml_value(value)}" for key, value in design.provenance.items() if value is not None]
    path = Path(path)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def read_design_file(path: str | Path, law: str | None = None) -> DesignFile:
    """The design in ``path``; with ``law``, refused unless the file designs that law.

    Raises:
      ValueError: one line naming the file: unreadable, not TOML, another version or law, or a bad point.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ValueError(f"design file {path} not found") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"design file {path}: cannot read it ({error})") from None
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"design file {path}: not TOML ({error})") from None
    if data.get("version") != DESIGN_FILE_VERSION:
        raise ValueError(f"design file {path}: version {data.get('version')!r}, this code reads {DESIGN_FILE_VERSION}")
    file_law = data.get("law")
    if file_law not in SPACES:
        raise ValueError(f"design file {path}: law {file_law!r} is not one of {', '.join(LAWS)}")
    if law is not None and file_law != law:
        raise ValueError(f"design file {path} designs the {file_law} controller, not {law}")
    if not isinstance(data.get("design"), dict):
        raise ValueError(f"design file {path}: no [design] table")
    point = check_point(file_law, data["design"], f"design file {path}")
    return DesignFile(file_law, point, dict(data.get("provenance", {})))
