"""Validation shared by the frozen dataclasses of every package: enum fields that refuse anything but the enum.

``CascadeOptions(position_output="acceleration")`` used to be accepted and then compared with ``is`` against
the enum members, taking one branch in one place and the other in another. Every dataclass whose fields are
enums calls ``check_enum_fields(self)`` in ``__post_init__`` so that such a value is refused at construction.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import types
import typing
from typing import Any

__all__ = ["check_enum_fields", "enum_fields"]


@functools.cache
def enum_fields(cls: type) -> tuple[tuple[str, type[enum.Enum], bool], ...]:
    """(field name, enum class, None allowed) for every field of dataclass ``cls`` annotated with an Enum."""
    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        hint = hints.get(f.name)
        optional = False
        if typing.get_origin(hint) in (typing.Union, types.UnionType):
            args = [a for a in typing.get_args(hint) if a is not type(None)]
            optional = len(args) < len(typing.get_args(hint))
            hint = args[0] if len(args) == 1 else None
        if isinstance(hint, type) and issubclass(hint, enum.Enum):
            out.append((f.name, hint, optional))
    return tuple(out)


def check_enum_fields(obj: Any) -> None:
    """Raises ``ValueError`` naming the field and the valid values if an enum field holds anything else.

    A plain string equal to a member's value is refused too: the configuration layer converts strings
    (``sims.config.options``); code that builds the dataclass directly passes the enum.
    """
    cls = type(obj)
    for name, kind, optional in enum_fields(cls):
        value = getattr(obj, name)
        if value is None and optional:
            continue
        if not isinstance(value, kind):
            choices = ", ".join(f"{kind.__name__}.{m.name}" for m in kind)
            raise ValueError(f"{cls.__name__}.{name} must be one of {choices}"
                             f"{' or None' if optional else ''}, got {value!r}")
