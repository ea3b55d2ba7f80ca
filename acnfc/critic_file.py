"""The critic file: tuned critic values with their provenance, as TOML (``--critic-params FILE``).

    format = "acnfc-critic/1"
    critic = "fuzzy"                      # or "pd"
    [provenance]                          # study, trial, budget, split, objective, code version, date
    [point]                               # the raw values of the search space (acnfc.tuning)
    [cascade]                             # CascadeOptions fields the file sets (acnfc.tuning.LEARNING_OPTIONS)
    critic_dead_zone = 0.8                # the flight preset's dead-zone on r and leakage, tuned with the critic
    leakage = 0.2
    [axes.x]                              # one table per tuned axis; an absent axis keeps the paper's
    learning_rates = [0.1, 0.25, 1.0]     # Table 7
    learning_breakpoints_s = [10.0, 20.0]
    rules = [["NB", "NS", "Z"], ...]      # Table 6 (fuzzy)
    error = [["N", "S", -0.5, -6.0], ...] # Table 4 rows (title, type, c, sigma) (fuzzy)
    error_rate = [...]
    output = [...]                        # Table 5 rows (fuzzy)
    k1 = 0.1                              # Table 3 (pd)
    k2 = 0.05

The tables read back are the rows written (not rebuilt from ``point``), so a hand-edited file flies what it
says. Reading refuses anything malformed with a one-line ``ValueError`` naming the key.

A tuned file records its training horizon, the longest flight it was tuned on (``training_horizon_s`` in
``[provenance]``). A learning rate that starts after the horizon was never flown, so such a file is refused by
a flight longer than the horizon (``check_duration``); a file without a horizon (the paper's) never is. The
searched space (``acnfc.tuning.HALF_SPAN_BREAKPOINTS``) guarantees more, the last rate flown for at least half of
every training flight; the refusal asks only that every rate was flown, so that the files of the earlier forms
(fractions of the whole horizon, whose last rate may have been flown for a few seconds) still fly as they did.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any, Mapping

from acnfc.critics import Critic, FuzzyCriticTable, PDCriticGains
from acnfc.learning import LearningRateSchedule
from acnfc.membership import FuzzyPartition, InputPartitions
from acnfc.tables import Axis
from acnfc.tuning import CriticParameters, check_learning_options

__all__ = ["FORMAT", "TUNED_FOLDER", "check_duration", "tuned_critic_path", "dumps", "late_breakpoint", "loads", "read_critic_file", "training_horizon_s",
           "write_critic_file"]

FORMAT = "acnfc-critic/1"
#: The shipped tuned critics, ``critics/<critic>-tuned.toml`` (the ``acnfc-<critic>-tuned`` flyers).
TUNED_FOLDER: Path = Path(__file__).resolve().parents[1] / "critics"


def tuned_critic_path(critic: Critic) -> Path:
    """``critics/<critic>-tuned.toml``: the shipped tuned ``critic``, flown with the flight preset."""
    return TUNED_FOLDER / f"{Critic(critic).value}-tuned.toml"

_AXIS_KEYS = {"learning_rates", "learning_breakpoints_s", "rules", "error", "error_rate", "output", "k1", "k2"}


# ----------------------------------------------------------------------------------------------- writing
def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return "nan" if value != value else ("inf" if value > 0 else "-inf")
        return repr(value)  # shortest round-tripping decimal
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to a critic file")


def _table(header: str, entries: Mapping[str, Any]) -> list[str]:
    lines = [f"[{header}]"]
    for key, value in entries.items():
        if isinstance(value, Mapping):
            continue
        lines.append(f"{key} = {_value(value)}")
    return lines


def _rows(partition: FuzzyPartition) -> list[list[Any]]:
    return [[mf.title, mf.kind.value, mf.center, mf.sigma] for mf in partition.sets]


def dumps(params: CriticParameters) -> str:
    """The TOML text of a critic file (exact: floats are written with Python's round-tripping repr)."""
    lines = ["# Critic values for the ACNFC cascade (python -m sims.tune); fly them with --critic-params FILE.",
             f'format = "{FORMAT}"', f'critic = "{params.critic.value}"', ""]
    if params.provenance:
        lines += _table("provenance", params.provenance) + [""]
    if params.point:
        lines += _table("point", params.point) + [""]
    if params.learning_options:
        lines += _table("cascade", params.learning_options) + [""]
    for axis in Axis:
        entries: dict[str, Any] = {}
        schedule = params.learning_rates.get(axis)
        if schedule is not None:
            entries["learning_rates"] = list(schedule.rates)
            entries["learning_breakpoints_s"] = list(schedule.breakpoints_s)
        table = params.critic_tables.get(axis)
        if table is not None:
            entries["rules"] = [list(row) for row in table.rules]
            entries["error"] = _rows(table.inputs.error)
            entries["error_rate"] = _rows(table.inputs.error_rate)
            entries["output"] = _rows(table.output)
        gains = params.pd_gains.get(axis)
        if gains is not None:
            entries["k1"], entries["k2"] = gains.k1, gains.k2
        if entries:
            lines += _table(f"axes.{axis.value}", entries) + [""]
    return "\n".join(lines)


def write_critic_file(params: CriticParameters, path: str | Path) -> Path:
    """Write ``params`` to ``path`` (parents created) and return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(dumps(params), encoding="utf-8")
    return path


# ----------------------------------------------------------------------------------------------- reading
def _numbers(value: Any, key: str) -> tuple[float, ...]:
    if not isinstance(value, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        raise ValueError(f"{key} must be a list of numbers, got {value!r}")
    return tuple(float(v) for v in value)


def _partition(value: Any, key: str) -> FuzzyPartition:
    if not isinstance(value, list):
        raise ValueError(f"{key} must be a list of rows [title, type, c, sigma], got {value!r}")
    rows = []
    for index, row in enumerate(value):
        if (not isinstance(row, list) or len(row) != 4 or not isinstance(row[0], str) or not isinstance(row[1], str)
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in row[2:])):
            raise ValueError(f"{key}[{index}] must be [title, type, c, sigma], got {row!r}")
        rows.append((row[0], row[1], float(row[2]), float(row[3])))
    return FuzzyPartition.from_rows(key, rows)


def _axis(params: dict, axis: Axis, entries: Any, critic: Critic) -> None:
    where = f"axes.{axis.value}"
    if not isinstance(entries, dict):
        raise ValueError(f"{where} must be a table, got {entries!r}")
    unknown = sorted(set(entries) - _AXIS_KEYS)
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; known: {sorted(_AXIS_KEYS)}")
    if "learning_rates" in entries:
        rates = _numbers(entries["learning_rates"], f"{where}.learning_rates")
        breaks = _numbers(entries.get("learning_breakpoints_s", []), f"{where}.learning_breakpoints_s")
        try:
            params["learning_rates"][axis] = LearningRateSchedule(rates, breaks)
        except ValueError as error:
            raise ValueError(f"{where}.learning_rates: {error}") from None
    elif "learning_breakpoints_s" in entries:
        raise ValueError(f"{where}.learning_breakpoints_s is given without learning_rates")
    fuzzy_keys = {"rules", "error", "error_rate", "output"} & set(entries)
    pd_keys = {"k1", "k2"} & set(entries)
    if critic is Critic.PD and fuzzy_keys:
        raise ValueError(f"{where}: {sorted(fuzzy_keys)} belong to a fuzzy critic, but the file says critic = \"pd\"")
    if critic is Critic.FUZZY and pd_keys:
        raise ValueError(f"{where}: {sorted(pd_keys)} belong to a PD critic, but the file says critic = \"fuzzy\"")
    if fuzzy_keys:
        missing = sorted({"rules", "error", "error_rate", "output"} - fuzzy_keys)
        if missing:
            raise ValueError(f"{where}: a fuzzy critic needs rules, error, error_rate and output; missing {missing}")
        rules = entries["rules"]
        if not isinstance(rules, list) or not all(isinstance(r, list) and all(isinstance(t, str) for t in r)
                                                  for r in rules):
            raise ValueError(f"{where}.rules must be a list of rows of output-set titles, got {rules!r}")
        inputs = InputPartitions(_partition(entries["error"], f"{where}.error"),
                                 _partition(entries["error_rate"], f"{where}.error_rate"))
        params["critic_tables"][axis] = FuzzyCriticTable(
            inputs, _partition(entries["output"], f"{where}.output"), tuple(tuple(r) for r in rules),
            rules_source=f"{where}.rules")
    if pd_keys:
        if pd_keys != {"k1", "k2"}:
            raise ValueError(f"{where}: a PD critic needs both k1 and k2")
        for name in ("k1", "k2"):
            if isinstance(entries[name], bool) or not isinstance(entries[name], (int, float)):
                raise ValueError(f"{where}.{name} must be a number, got {entries[name]!r}")
        try:
            params["pd_gains"][axis] = PDCriticGains(float(entries["k1"]), float(entries["k2"]))
        except ValueError as error:
            raise ValueError(f"{where}: {error}") from None


def loads(text: str) -> CriticParameters:
    """Parse the text of a critic file.

    Raises:
        ValueError: one line, naming the key, for anything malformed.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"not valid TOML: {error}") from None
    if data.get("format") != FORMAT:
        raise ValueError(f'format must be "{FORMAT}", got {data.get("format")!r}')
    try:
        critic = Critic(data.get("critic"))
    except ValueError:
        raise ValueError(f'critic must be "fuzzy" or "pd", got {data.get("critic")!r}') from None
    unknown = sorted(set(data) - {"format", "critic", "provenance", "point", "cascade", "axes"})
    if unknown:
        raise ValueError(f"unknown top-level key(s) {unknown}")
    axes = data.get("axes", {})
    if not isinstance(axes, dict):
        raise ValueError(f"axes must be a table, got {axes!r}")
    names = {axis.value: axis for axis in Axis}
    params: dict = {"critic_tables": {}, "pd_gains": {}, "learning_rates": {}}
    for name, entries in axes.items():
        if name not in names:
            raise ValueError(f"axes.{name}: unknown axis; use {sorted(names)}")
        _axis(params, names[name], entries, critic)
    for key in ("provenance", "point", "cascade"):
        if not isinstance(data.get(key, {}), dict):
            raise ValueError(f"{key} must be a table")
    options = check_learning_options(data.get("cascade", {}), "cascade.")
    point = data.get("point", {})
    for key, value in point.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"point.{key} must be a number, got {value!r}")
    parsed = CriticParameters(critic, point=point, provenance=data.get("provenance", {}), learning_options=options,
                              **params)
    training_horizon_s(parsed)  # a malformed horizon is refused on reading, not when a flight asks for it
    return parsed


def read_critic_file(path: str | Path) -> CriticParameters:
    """Read a critic file.

    Raises:
        ValueError: one line naming the file and the key, if the file is missing or malformed.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise ValueError(f"{path}: cannot read ({error.strerror or error})") from None
    try:
        return loads(text)
    except ValueError as error:
        raise ValueError(f"{path}: {' '.join(str(error).split())}") from None


# ----------------------------------------------------------------------------------------------- horizon
def training_horizon_s(params: CriticParameters) -> float | None:
    """The training horizon, s: the longest flight the values were tuned on (provenance ``training_horizon_s``);
    None for values no flight tuned (the paper's, a hand-built file).

    Raises:
        ValueError: if the provenance holds something other than a positive number there.
    """
    value = params.provenance.get("training_horizon_s")
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"provenance.training_horizon_s must be a positive number of seconds, got {value!r}")
    return float(value)


def late_breakpoint(params: CriticParameters) -> tuple[Axis, float] | None:
    """The earliest (axis, breakpoint s) of a learning-rate schedule (Table 7, the eta of Eq. 18) after the
    training horizon: the rate from there on was never flown in training. None if none, or without a horizon."""
    horizon = training_horizon_s(params)
    if horizon is None:
        return None
    late = [(brk, index, axis) for index, axis in enumerate(Axis) if axis in params.learning_rates
            for brk in params.learning_rates[axis].breakpoints_s if brk > horizon]
    return (min(late)[2], min(late)[0]) if late else None


def check_duration(params: CriticParameters, duration_s: float) -> None:
    """Refuse a flight of ``duration_s`` longer than the training horizon when a schedule outlives the horizon.

    Shorter flights pass, and so do values without a time schedule or without a horizon (the paper's). A file
    that lists its training flights but no horizon is refused whatever the flight: its schedule cannot be checked.

    Raises:
        ValueError: one line naming the axis, the breakpoint, the horizon and the flight's duration.
    """
    horizon = training_horizon_s(params)
    if horizon is None:
        if "training" in params.provenance and any(s.breakpoints_s for s in params.learning_rates.values()):
            raise ValueError("its provenance lists training flights but no training_horizon_s (the longest "
                             "training flight, s), so its learning-rate schedule cannot be checked against the "
                             "flights it was tuned on; add it to [provenance]")
        return
    late = late_breakpoint(params)
    if late is not None and duration_s > horizon:
        axis, brk = late
        raise ValueError(f"its {axis.value} learning rate (Eq. 18's eta) switches at {brk:g} s, after its training "
                         f"horizon of {horizon:g} s, so the rate from {brk:g} s on was never flown: refused for a "
                         f"{duration_s:g} s flight (fly at most {horizon:g} s, or re-tune within the horizon)")
