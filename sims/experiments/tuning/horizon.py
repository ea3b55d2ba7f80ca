"""The training horizon of a tuned critic file: the longest flight it was tuned on, s.

A tuned learning rate that starts after the training flights end was never flown, so a flight longer than the
horizon refuses such a file (``acnfc.critic_file.check_duration``). ``sims.tune`` records the horizon in the
file's provenance (``training_horizon_s``); a file written before it did is given its horizon from what its
provenance names (``training_horizon_of``):

    python -m sims.experiments.tuning.horizon critics/fuzzy-tuned.toml studies/*/critic.toml

adds ``training_horizon_s`` to each file that lacks it, and changes nothing else in it.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path
from typing import Any, Mapping, Sequence

from acnfc.critic_file import dumps, read_critic_file
from sims.experiments.tuning.flights import QUICK_SPLIT, SPLITS

__all__ = ["definition_of", "main", "stamp", "training_horizon_of"]

_KEY = "training_horizon_s"


def _recorded_training_s(definition: Mapping[str, Any]) -> float | None:
    """The longest training flight a study's definition.json records, s (either form of its split)."""
    training = definition.get("split", {}).get("training", {})
    if isinstance(training.get("flights"), dict) and training["flights"]:
        return max(float(flat["duration"]) for flat in training["flights"].values())
    duration = training.get("duration_s")
    return None if duration is None else float(duration)


def training_horizon_of(provenance: Mapping[str, Any], definition: Mapping[str, Any] | None = None) -> float | None:
    """The training horizon of a tuned file, s, from what its provenance names.

    In order: its own ``training_horizon_s``; the ``--quick`` split's, for a quick study; the training flights of
    the split it names (``split``, one of ``SPLITS``); the training flights its study's ``definition`` (the
    definition.json beside the study) records. None when none of these is known (the paper's files).
    """
    if provenance.get(_KEY) is not None:
        return float(provenance[_KEY])
    if provenance.get("quick") is True:
        return QUICK_SPLIT.training_horizon_s
    split = provenance.get("split")
    if isinstance(split, str) and split in SPLITS:
        return SPLITS[split].training_horizon_s
    if definition is not None:
        return _recorded_training_s(definition)
    return None


def definition_of(path: Path, provenance: Mapping[str, Any]) -> dict | None:
    """The definition.json of the study a critic file comes from: beside the file, or beside its SQLite storage."""
    candidates = [path.parent / "definition.json"]
    storage = provenance.get("storage")
    if isinstance(storage, str) and storage.startswith("sqlite:///"):
        candidates.append(Path(storage.removeprefix("sqlite:///")).parent / "definition.json")
    for candidate in candidates:
        if candidate.is_file():
            return json.loads(candidate.read_text(encoding="utf-8"))
    return None


def stamp(path: Path) -> float | None:
    """Add ``training_horizon_s`` to the provenance of the critic file ``path`` if it lists training flights and
    lacks it (after ``split``, or at the end); returns the file's horizon (None: not a tuned file)."""
    params = read_critic_file(path)
    if "training" not in params.provenance:
        return None
    if _KEY in params.provenance:
        return float(params.provenance[_KEY])
    horizon = training_horizon_of(params.provenance, definition_of(path, params.provenance))
    if horizon is None:
        raise ValueError(f"{path}: its provenance names no split or study whose training flights are known")
    provenance: dict[str, Any] = {}
    after = "split" if "split" in params.provenance else None
    for key, value in params.provenance.items():
        provenance[key] = value
        if key == after:
            provenance[_KEY] = horizon
    provenance.setdefault(_KEY, horizon)
    path.write_text(dumps(replace(params, provenance=provenance)), encoding="utf-8")
    return horizon


def main(argv: Sequence[str] | None = None) -> None:
    """Stamp every critic file given with its training horizon; print each file's horizon."""
    parser = argparse.ArgumentParser(prog="python -m sims.experiments.tuning.horizon",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("files", type=Path, nargs="+", metavar="FILE.toml")
    args = parser.parse_args(argv)
    for path in args.files:
        try:
            horizon = stamp(path)
        except ValueError as error:
            parser.error(str(error))
        print(f"{path}: {'not tuned on flights' if horizon is None else f'{horizon:g} s'}")


if __name__ == "__main__":
    main()
