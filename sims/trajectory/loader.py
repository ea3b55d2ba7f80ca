"""A user's own trajectory named by ``"package.module:attribute"`` (the CLI's and scenario files' escape hatch)."""

import importlib
import inspect
import math
from typing import Any

__all__ = ["load_trajectory_object"]

_REFERENCE_FIELDS = ("position", "velocity", "acceleration")


def _one_line(error: BaseException) -> str:
    text = " ".join(str(error).split())
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


def _takes_no_arguments(candidate: Any) -> bool:
    try:
        signature = inspect.signature(candidate)
    except (TypeError, ValueError):  # builtins without a signature: treat as a trajectory, checked below
        return False
    try:
        signature.bind()
    except TypeError:
        return False
    return True


def load_trajectory_object(spec: str) -> Any:
    """The trajectory named by ``spec`` = ``"package.module:attribute"`` (attribute may be dotted).

    The attribute is used as the trajectory if it is callable with a time; a class, or a factory that can be
    called with no arguments, is called first and its result used (a function whose time has a default, whose
    no-argument call returns a reference, is the trajectory itself). The trajectory is checked by calling it at
    t = 0: the result must have ``position``, ``velocity`` and ``acceleration``, each 3 finite numbers. Any
    failure is a one-line ValueError naming the spec and what is wrong.
    """
    if not isinstance(spec, str) or spec.count(":") != 1 or not all(spec.split(":")):
        raise ValueError(f"trajectory spec {spec!r} must look like 'package.module:attribute'")
    module_name, attribute = spec.split(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as error:
        raise ValueError(f"trajectory spec {spec!r}: module {error.name or module_name!r} not found") from None
    except Exception as error:  # a user's module can fail to import in any way; report it on one line
        raise ValueError(f"trajectory spec {spec!r}: importing {module_name!r} failed ({_one_line(error)})") from None
    target: Any = module
    for part in attribute.split("."):
        if not hasattr(target, part):
            raise ValueError(f"trajectory spec {spec!r}: {module_name!r} has no attribute {attribute!r}")
        target = getattr(target, part)
    if not callable(target):
        raise ValueError(f"trajectory spec {spec!r}: {attribute!r} is not callable (type {type(target).__name__})")

    if inspect.isclass(target) or _takes_no_arguments(target):
        try:
            made = target()
        except Exception as error:
            raise ValueError(f"trajectory spec {spec!r}: calling {attribute}() failed ({_one_line(error)})") from None
        if not inspect.isclass(target) and all(hasattr(made, name) for name in _REFERENCE_FIELDS):
            trajectory = target  # a trajectory whose time has a default (def f(t=0.0)), not a factory
        elif callable(made):
            trajectory = made
        else:
            raise ValueError(f"trajectory spec {spec!r}: {attribute}() returned a {type(made).__name__} "
                             "value, not a callable t -> Reference")
    else:
        trajectory = target

    try:
        reference = trajectory(0.0)
    except Exception as error:
        raise ValueError(f"trajectory spec {spec!r}: calling it at t = 0 failed ({_one_line(error)})") from None
    for name in _REFERENCE_FIELDS:
        value = getattr(reference, name, None)
        if value is None:
            raise ValueError(f"trajectory spec {spec!r}: at t = 0 it returned a {type(reference).__name__} "
                             f"value without {name} (expected a sims.trajectory.Reference)")
        try:
            ok = len(value) == 3 and all(math.isfinite(float(x)) for x in value)
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ValueError(f"trajectory spec {spec!r}: at t = 0 its {name} is {value!r}, "
                             "expected 3 finite numbers")
    return trajectory
