"""One declaration, every surface: flatten a frozen-dataclass tree into dotted keys and back, and derive CLI flags.

A configuration is a tree of frozen dataclasses (``sims.config.tree.FlightConfig``). Each leaf field declares
itself once, with ``dataclasses.field(default=..., metadata={"unit": ..., "help": ...})`` (``option`` below
is a shorthand); from that one declaration this module derives

* the flat form ``{"trajectory": "circle", "trajectory.radius": 2.0, "realism.control_delay": 1, ...}``
  that scenario files, campaign tables and metrics files use (``flatten`` / ``unflatten``, a round trip);
* the command-line flags of every flight command (``add_arguments`` / ``overrides_from_args``): one flag
  per key, ``--trajectory.radius``, plus the short aliases users already type (``--radius``);
* the schema (``schema``) that docs/configuration.md and the report's assumptions table are generated from.

Two kinds of inner node besides nested dataclasses:

* a *choice* (``metadata["choice"]``, a ``Choice``): a field holding one of several kinds, written as a tag
  key (``controller = "pid"``, ``disturbance = "none"``) and the chosen kind's own fields below it. A tag
  ``"none"`` may mean None; a tag containing ``":"`` may name a user's object (``package.module:attribute``).
* *presets* (``metadata["presets"]``): a nested dataclass whose key may name a preset constructor
  (``controller.cascade = "literal"``), the starting point that the keys below it then change.

Values in the flat form are plain TOML/JSON values: numbers, strings, booleans, lists; None is ``"none"``;
enums are their values.
"""

from __future__ import annotations

import argparse
import dataclasses
import difflib
import enum
import functools
import math
import re
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

__all__ = [
    "Choice",
    "ConfigError",
    "OptionInfo",
    "add_arguments",
    "flatten",
    "nest",
    "option",
    "overrides_from_args",
    "register_choice",
    "schema",
    "unflatten",
]

NONE = "none"


class ConfigError(ValueError):
    """A configuration value or key that cannot be used; the message names the key."""


def option(default: Any = dataclasses.MISSING, *, unit: str = "", help: str, flags: tuple[str, ...] = (),
           default_factory: Any = dataclasses.MISSING, **metadata: Any) -> Any:
    """A dataclass field declared once: its default, unit ("" when dimensionless), help text and CLI aliases.

    ``flags`` are extra command-line spellings (``("--radius",)``) besides the dotted ``--key`` flag.
    Further ``metadata`` keys: ``choice`` (a ``Choice``), ``presets`` (name -> constructor),
    ``zero_is_none`` (an optional number where 0 also means off), ``implied`` (not part of the flat form:
    the enclosing choice's tag sets it), ``omit_default`` (left out of the flat form at its default; ``flatten``).
    """
    meta = {"unit": unit, "help": help, "flags": tuple(flags), **metadata}
    if default_factory is not dataclasses.MISSING:
        return field(default_factory=default_factory, metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class Choice:
    """The kinds a choice field can hold.

    Attributes:
      kinds: tag -> constructor of that kind with its defaults (``None`` for the tag meaning None).
      tag_of: the tag of a value of the field.
      user: builds a user's object from a ``package.module:attribute`` tag (None: not allowed).
      implicit: a key of one kind's fields given without the tag switches to that kind (when exactly one
        kind has that key); otherwise such a key is an error naming the tags it applies to.
    """

    kinds: Mapping[str, Callable[[], Any] | None]
    tag_of: Callable[[Any], str]
    user: Callable[[str], Any] | None = None
    implicit: bool = False

    def build(self, tag: str, key: str) -> Any:
        """The default value of kind ``tag``."""
        if tag in self.kinds:
            make = self.kinds[tag]
            return None if make is None else make()
        if self.user is not None and ":" in tag:
            return self.user(tag)
        extra = " or package.module:attribute" if self.user is not None else ""
        raise ConfigError(f"{key}: unknown choice {tag!r}; choose from {', '.join(self.kinds)}{extra}")


# ---------------------------------------------------------------------------------------------- types
@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _strip_optional(hint: Any) -> tuple[Any, bool]:
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) < len(typing.get_args(hint)):
            return (args[0] if len(args) == 1 else typing.Union[tuple(args)]), True
    return hint, False


def _is_dataclass_type(hint: Any) -> bool:
    return isinstance(hint, type) and dataclasses.is_dataclass(hint)


def _describe_type(hint: Any) -> str:
    hint, optional = _strip_optional(hint)
    suffix = " or none" if optional else ""
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        return "one of " + ", ".join(m.value for m in hint) + suffix
    if hint is bool:
        return "true/false" + suffix
    if hint is int:
        return "whole number" + suffix
    if hint is float:
        return "number" + suffix
    if hint in (str, Path):
        return "text" + suffix
    origin = typing.get_origin(hint)
    if origin is tuple:
        args = typing.get_args(hint)
        if len(args) == 2 and args[1] is Ellipsis:
            inner = args[0]
            if typing.get_origin(inner) is tuple:
                return f"list of {len(typing.get_args(inner))}-vectors" + suffix
            return "list of numbers" + suffix
        return f"{len(args)} numbers" + suffix
    return str(hint)


# ------------------------------------------------------------------------------------------- coercion
_TRUE, _FALSE = {"true", "yes", "on", "1"}, {"false", "no", "off", "0"}


def _number(value: Any, key: str) -> float:
    if isinstance(value, bool):
        raise ConfigError(f"{key} must be a number, got {value!r}")
    if isinstance(value, (int, float)):
        number = float(value)
    elif isinstance(value, str):
        try:
            number = float(value)
        except ValueError:
            raise ConfigError(f"{key} must be a number, got {value!r}") from None
    else:
        raise ConfigError(f"{key} must be a number, got {value!r}")
    if not math.isfinite(number):
        raise ConfigError(f"{key} must be finite, got {value!r}")
    return number


def _vector(value: Any, key: str) -> list:
    if isinstance(value, str):
        return [part.strip() for part in value.split(",")] if value.strip() else []
    if isinstance(value, (list, tuple)):
        return list(value)
    raise ConfigError(f"{key} must be a list of numbers, got {value!r}")


def coerce(value: Any, hint: Any, key: str, meta: Mapping[str, Any] | None = None) -> Any:
    """``value`` (from TOML, JSON or a command line string) as the field type ``hint``; ``ConfigError`` if not."""
    meta = meta or {}
    hint, optional = _strip_optional(hint)
    if optional:
        if value is None or (isinstance(value, str) and value.strip().lower() == NONE):
            return None
        if meta.get("zero_is_none") and not isinstance(value, bool):
            try:
                if float(value) == 0.0:
                    return None
            except (TypeError, ValueError):
                pass
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        if isinstance(value, hint):
            return value
        for member in hint:
            if value == member.value:
                return member
        raise ConfigError(f"{key} must be one of {', '.join(m.value for m in hint)}"
                          f"{' or none' if optional else ''}, got {value!r}")
    if hint is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.strip().lower() in _TRUE | _FALSE:
            return value.strip().lower() in _TRUE
        raise ConfigError(f"{key} must be true or false, got {value!r}")
    if hint is int:
        if isinstance(value, bool):
            raise ConfigError(f"{key} must be a whole number, got {value!r}")
        if isinstance(value, int):
            return value
        number = _number(value, key)
        if number != int(number):
            raise ConfigError(f"{key} must be a whole number, got {value!r}")
        return int(number)
    if hint is float:
        return _number(value, key)
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{key} must be text, got {value!r}")
        return value
    if hint is Path:
        if not isinstance(value, (str, Path)):
            raise ConfigError(f"{key} must be a path, got {value!r}")
        return Path(value)
    if typing.get_origin(hint) is tuple:
        args = typing.get_args(hint)
        if len(args) == 2 and args[1] is Ellipsis:
            inner = args[0]
            if typing.get_origin(inner) is tuple:  # a list of vectors: "x,y,z;x,y,z" on a command line
                items = ([part for part in value.split(";") if part.strip()] if isinstance(value, str)
                         else _vector(value, key))
                return tuple(coerce(item, inner, f"{key}[{i}]") for i, item in enumerate(items))
            return tuple(_number(item, f"{key}[{i}]") for i, item in enumerate(_vector(value, key)))
        items = _vector(value, key)
        if len(items) != len(args):
            raise ConfigError(f"{key} needs {len(args)} comma-separated numbers, got {value!r}")
        return tuple(coerce(item, arg, f"{key}[{i}]") for i, (item, arg) in enumerate(zip(items, args)))
    raise ConfigError(f"{key}: unsupported option type {hint!r}")  # a bug in a declaration, not user input


def plain(value: Any) -> Any:
    """A leaf value as a TOML/JSON value (enums by value, tuples as lists, None as "none")."""
    if value is None:
        return NONE
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, tuple):
        return [plain(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    return value


# ------------------------------------------------------------------------------------ flatten, unflatten
#: Choices declared for fields of classes outside ``sims`` (which cannot import this module), by (class, field).
_CHOICES: dict[tuple[type, str], Choice] = {}


def register_choice(cls: type, name: str, choice: Choice) -> None:
    """Declares field ``name`` of dataclass ``cls`` a choice (for classes that must not depend on ``sims``)."""
    _CHOICES[(cls, name)] = choice


def _choice(cls: type, f: dataclasses.Field) -> Choice | None:
    return f.metadata.get("choice") or _CHOICES.get((cls, f.name))


def _node(f: dataclasses.Field, hint: Any, cls: type | None = None) -> str:
    if "choice" in f.metadata or (cls is not None and (cls, f.name) in _CHOICES):
        return "choice"
    inner, _ = _strip_optional(hint)
    if _is_dataclass_type(inner):
        return "nested"
    return "leaf"


def flatten(obj: Any, prefix: str = "") -> dict[str, Any]:
    """The flat ``{dotted key: plain value}`` form of a dataclass tree (every leaf, defaults included).

    Except a field declared with ``omit_default=True`` while it holds its default: a key added after flights
    were digested in their flat form (committed study definitions, the benchmark's test set), whose default
    flies what those flights flew; it appears as soon as it holds anything else.
    """
    out: dict[str, Any] = {}
    cls = type(obj)
    hints = _hints(cls)
    for f in dataclasses.fields(obj):
        if f.metadata.get("implied"):
            continue
        key, value = prefix + f.name, getattr(obj, f.name)
        if f.metadata.get("omit_default") and value == f.default:
            continue
        kind = _node(f, hints[f.name], cls)
        if kind == "choice":
            out[key] = _choice(cls, f).tag_of(value)
            if value is not None and dataclasses.is_dataclass(value) and ":" not in out[key]:
                out.update(flatten(value, key + "."))
        elif kind == "nested":
            if value is None:
                out[key] = NONE
            else:
                out.update(flatten(value, key + "."))
        else:
            out[key] = plain(value)
    return out


def nest(flat: Mapping[str, Any]) -> dict[str, Any]:
    """The flat form as nested dicts (``{"a.b": 1}`` -> ``{"a": {"b": 1}}``); a tag goes under ``"kind"``."""
    out: dict[str, Any] = {}
    for key in sorted(flat, key=lambda k: k.count(".")):
        parts = key.split(".")
        node = out
        for part in parts[:-1]:
            child = node.get(part)
            if not isinstance(child, dict):
                child = node[part] = {} if child is None else {"kind": child}
            node = child
        if isinstance(node.get(parts[-1]), dict):
            node[parts[-1]]["kind"] = flat[key]
        else:
            node[parts[-1]] = flat[key]
    return out


def unflatten(flat: Mapping[str, Any], cls: type, *, base: Any = None) -> Any:
    """A ``cls`` built from ``base`` (default ``cls()``) with the flat keys of ``flat`` changed.

    Raises:
      ConfigError: naming the key, for an unknown key (with the closest valid one), a key that does not
        apply to the chosen kind, a value of the wrong type, or a value the dataclass refuses.
    """
    base = base if base is not None else cls()
    remaining = dict(flat)
    result = _build(cls, base, remaining, "")
    if remaining:
        key = next(iter(remaining))
        known = [info.key for info in schema(cls)]
        close = difflib.get_close_matches(key, known, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ConfigError(f"unknown setting {key!r}{hint}")
    return result


def _take(remaining: dict[str, Any], prefix: str) -> dict[str, Any]:
    return {k: remaining.pop(k) for k in [k for k in remaining if k.startswith(prefix)]}


def _build(cls: type, base: Any, remaining: dict[str, Any], prefix: str) -> Any:
    hints = _hints(cls)
    changes: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if f.metadata.get("implied"):
            continue
        key = prefix + f.name
        kind = _node(f, hints[f.name], cls)
        current = getattr(base, f.name)
        if kind == "leaf":
            if key in remaining:
                changes[f.name] = coerce(remaining.pop(key), hints[f.name], key, f.metadata)
            continue
        children = _take(remaining, key + ".")
        given = bool(children)  # _build pops what it uses from children
        if kind == "choice":
            choice = _choice(cls, f)
            tag = remaining.pop(key, None)
            if tag is not None and not isinstance(tag, str):
                raise ConfigError(f"{key} must be a name, got {tag!r}")
            current_tag = choice.tag_of(current)
            if tag is None and children and choice.implicit and (current is None or current_tag == NONE):
                tag = _implied_tag(choice, children, key)
            if tag is not None and tag != current_tag:
                current = choice.build(tag, key)
            if children:
                if current is None or not dataclasses.is_dataclass(current) or ":" in choice.tag_of(current):
                    name = next(iter(children))
                    raise ConfigError(f"{name} does not apply to {key} = {choice.tag_of(current)!r}"
                                      + _applies_to(choice, name[len(key) + 1:]))
                current = _build(type(current), current, children, key + ".")
                if children:
                    name = next(iter(children))
                    applies = _applies_to(choice, name[len(key) + 1:])
                    if applies:
                        raise ConfigError(f"{name} does not apply to {key} = {choice.tag_of(current)!r}{applies}")
                    _check_all_used(children, key, choice.tag_of(current))
            if tag is not None or given:
                changes[f.name] = current
            continue
        # nested dataclass, possibly with named presets
        presets = f.metadata.get("presets")
        preset = remaining.pop(key, None)
        if preset is not None:
            if not presets:
                raise ConfigError(f"{key} is a group of settings, not a value; set its keys ({key}.<name>)")
            if preset not in presets:
                raise ConfigError(f"{key}: unknown preset {preset!r}; choose from {', '.join(presets)}")
            current = presets[preset]()
        if children:
            inner, _ = _strip_optional(hints[f.name])
            current = _build(inner, current, children, key + ".")
            _check_all_used(children, key, None)
        if preset is not None or given:
            changes[f.name] = current
    if not changes:
        return base
    try:
        return dataclasses.replace(base, **changes)
    except ConfigError:
        raise
    except (ValueError, TypeError) as error:
        raise ConfigError(_keyed(str(error), cls, prefix)) from None


def _keyed(message: str, cls: type, prefix: str) -> str:
    """A dataclass's own message with its fields named by their full keys (``realism.mismatch.mass_error ...``).

    The checks in ``__post_init__`` name their fields (``mass_error must ...``, or in words, ``sample
    time``); the user knows the keys, so each field named becomes ``prefix + field`` (its first mention);
    a message naming none gets the prefix in front.
    """
    message = message.replace(f"{cls.__name__}.", "")  # "ModelMismatch.mass_error": the class is not a key
    found = False
    for f in sorted(dataclasses.fields(cls), key=lambda f: -len(f.name)):
        if prefix + f.name in message:
            found = True
            continue
        spelled = re.escape(f.name).replace("_", "[ _]")  # "sample_time" or "sample time"
        match = re.search(rf"(?<![\w.]){spelled}(?![\w])", message)
        # a one-word name ("timestep", "radius") may be prose ("the MuJoCo timestep"): replaced where it is
        # the subject of the check ("radius (m) must", "std must", "altitude <= 304.8") or opens the message
        subject = match is not None and re.match(r"\s*(?:\([^)]*\)\s*)?(?:must|needs|is\b|<=|>=|=|-?\d)",
                                                 message[match.end():])
        if match and ("_" in f.name or match.start() == 0 or subject):
            message = message[:match.start()] + prefix + f.name + message[match.end():]
            found = True
    if found or not prefix:
        return message
    return f"{prefix.rstrip('.')}: {message}"


def _check_all_used(children: dict[str, Any], key: str, tag: str | None) -> None:
    if children:
        name = next(iter(children))
        what = f"{key} = {tag!r}" if tag else key
        raise ConfigError(f"unknown setting {name!r} for {what}")


def _implied_tag(choice: Choice, children: dict[str, Any], key: str) -> str:
    names = {name[len(key) + 1:].split(".")[0] for name in children}
    owners = [tag for tag, make in choice.kinds.items()
              if make is not None and names <= {f.name for f in dataclasses.fields(make())}]
    if len(owners) != 1:
        raise ConfigError(f"{next(iter(children))} needs {key} to be set (one of {', '.join(choice.kinds)})")
    return owners[0]


def _applies_to(choice: Choice, name: str) -> str:
    tags = [tag for tag, make in choice.kinds.items()
            if make is not None and name.split(".")[0] in {f.name for f in dataclasses.fields(make())}]
    return f" (it applies to {', '.join(tags)})" if tags else ""


# -------------------------------------------------------------------------------------------- schema
@dataclass(frozen=True)
class OptionInfo:
    """One key of the flat form, as the CLI, scenario files and docs show it."""

    key: str
    type: Any  # the field's annotation (for a choice or preset key: str)
    unit: str
    help: str
    defaults: tuple[tuple[str, Any], ...]  # (kind it applies to, or "" for all) -> default plain value
    flags: tuple[str, ...]  # extra command-line spellings
    choices: tuple[str, ...] = ()  # for a choice or preset key
    meta: Mapping[str, Any] = field(default_factory=dict)

    @property
    def flag(self) -> str:
        """The dotted command-line flag, ``--trajectory.angular-rate``."""
        return "--" + self.key.replace("_", "-")

    @property
    def type_text(self) -> str:
        """The value's type in words."""
        if self.choices:
            return "one of " + ", ".join(self.choices)
        return _describe_type(self.type)

    @property
    def applies_to(self) -> tuple[str, ...]:
        """The kinds of the enclosing choice this key belongs to ("" alone: always)."""
        return tuple(kind for kind, _ in self.defaults)


def schema(cls: type, *, instance: Any = None) -> list[OptionInfo]:
    """Every key of ``cls``'s flat form, tree order, with the kinds of each choice merged (a key shared by
    several kinds appears once, its default per kind)."""
    merged: dict[str, OptionInfo] = {}
    _schema(cls, instance if instance is not None else cls(), "", "", merged)
    return list(merged.values())


def _add(merged: dict[str, OptionInfo], info: OptionInfo) -> None:
    old = merged.get(info.key)
    if old is None:
        merged[info.key] = info
    else:
        merged[info.key] = dataclasses.replace(old, defaults=old.defaults + info.defaults)


def _schema(cls: type, default: Any, prefix: str, within: str, merged: dict[str, OptionInfo]) -> None:
    hints = _hints(cls)
    for f in dataclasses.fields(cls):
        if f.metadata.get("implied"):
            continue
        key = prefix + f.name
        meta = f.metadata
        value = getattr(default, f.name) if default is not None else None
        kind = _node(f, hints[f.name], cls)
        common = dict(unit=meta.get("unit", ""), help=meta.get("help", ""), flags=tuple(meta.get("flags", ())),
                      meta=meta)
        if kind == "leaf":
            _add(merged, OptionInfo(key, hints[f.name], defaults=((within, plain(value)),), **common))
        elif kind == "choice":
            choice = _choice(cls, f)
            tags = tuple(choice.kinds) + (("package.module:attribute",) if choice.user else ())
            _add(merged, OptionInfo(key, str, defaults=((within, choice.tag_of(value)),), choices=tags, **common))
            for tag, make in choice.kinds.items():
                if make is None:
                    continue
                instance = make()
                _schema(type(instance), instance, key + ".", tag, merged)
        else:
            presets = meta.get("presets")
            if presets:
                _add(merged, OptionInfo(key, str, defaults=((within, _preset_of(value, presets)),),
                                        choices=tuple(presets), **common))
            inner, _ = _strip_optional(hints[f.name])
            _schema(inner, value if value is not None else inner(), key + ".", within, merged)


def _preset_of(value: Any, presets: Mapping[str, Callable[[], Any]]) -> str:
    for name, make in presets.items():
        if make() == value:
            return name
    return "custom"


# ------------------------------------------------------------------------------------------------ CLI
def add_arguments(parser: argparse.ArgumentParser, options: Iterable[OptionInfo], *,
                  group_titles: Mapping[str, str] | None = None) -> dict[str, str]:
    """Adds one flag per option (``--key`` and its aliases) to ``parser``; returns flag dest -> key.

    Every flag defaults to "not given" so that only what the user typed overrides the configuration
    (file or defaults) underneath; values are converted and checked by ``unflatten``.
    """
    groups: dict[str, argparse._ArgumentGroup] = {}
    dests: dict[str, str] = {}
    for info in options:
        top = info.key.split(".")[0]
        title = (group_titles or {}).get(top, top)
        group = groups.get(title)
        if group is None:
            group = groups[title] = parser.add_argument_group(title)
        dest = "cfg__" + info.key.replace(".", "__")
        dests[dest] = info.key
        names = list(dict.fromkeys([*info.flags, info.flag]))
        text = _help_text(info)
        if info.type is bool:
            group.add_argument(*names, dest=dest, action=argparse.BooleanOptionalAction, default=argparse.SUPPRESS,
                               help=text)
        else:
            group.add_argument(*names, dest=dest, default=argparse.SUPPRESS, metavar=_metavar(info), help=text)
    return dests


def overrides_from_args(args: argparse.Namespace, dests: Mapping[str, str]) -> dict[str, Any]:
    """The flat keys the user gave on the command line, as strings (booleans as booleans)."""
    return {key: getattr(args, dest) for dest, key in dests.items() if hasattr(args, dest)}


def _metavar(info: OptionInfo) -> str:
    if info.choices:
        shown = [c for c in info.choices if c != "package.module:attribute"]
        extra = "|module:attr" if len(shown) < len(info.choices) else ""
        return "{" + ",".join(shown) + "}" + extra if len(shown) <= 8 else "NAME"
    hint, _ = _strip_optional(info.type)
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        return "{" + ",".join(m.value for m in hint) + "}"
    if typing.get_origin(hint) is tuple:
        args = typing.get_args(hint)
        if len(args) == 3 and args[1] is not Ellipsis:
            return "X,Y,Z"
        return "LIST"
    unit = info.unit.replace("/", "_").replace("^", "").replace(" ", "_").upper()
    return unit or ("N" if hint is int else "VALUE")


def _help_text(info: OptionInfo) -> str:
    parts = [info.help.rstrip(".")] if info.help else []
    if info.unit:
        parts.append(f"in {info.unit}")
    defaults = [(kind, value) for kind, value in info.defaults]
    if len({repr(v) for _, v in defaults}) == 1:
        parts.append(f"default {_show(defaults[0][1])}")
    else:
        parts.append("default " + ", ".join(f"{_show(v)} ({k})" for k, v in defaults))
    kinds = [k for k, _ in defaults if k]
    if kinds:
        parts.append("for " + ", ".join(dict.fromkeys(kinds)))
    # argparse formats help with %: a literal percent sign must be doubled.
    return "; ".join(parts).replace("%", "%%")


def _show(value: Any) -> str:
    if isinstance(value, list):
        return ",".join(_show(v) for v in value)
    if isinstance(value, float):
        return f"{value:g}"
    return str(value).lower() if isinstance(value, bool) else str(value)
