"""Rewrite study and report folders in the compact forms the code now writes, checking each before dropping.

    python tools/compact_studies.py studies/* docs/tuning docs/tuning-pooled docs/tuning-reproduction

For each study folder (one with a ``definition.json``):

* ``definition.json`` of the first form (the split with every flight flattened): its split block is replaced by
  the split's name and digest (``StudyDefinition.to_json``'s form), only if its stored flights equal, key for
  key and in order, the ones this code builds for that split; every other key (the preset, space and objective
  the study ran with) is kept as stored. A definition whose flights differ is left untouched and named.
* ``study.db``: every trial exported to ``trials.parquet`` (``sims.experiments.tuning.study.export_trials``) and read back
  against the database; the database itself is left for git to drop.
* ``validation.json`` (``{"tuned": [...], "paper": [...]}``): rewritten as ``validation.parquet``, read back
  equal.

For each report folder (a ``validation.json`` with ``rows``): rewritten as ``validation.parquet``, read back
equal. Prints one line per file; exit status 1 if any definition was left because its flights differ.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import optuna

from sims.experiments.tuning.flights import QUICK_SPLIT, SPLITS
from sims.experiments.tuning.report_rows import read_stored, write_stored
from sims.experiments.tuning.objective import FlightScore
from sims.experiments.tuning.study import (TRIALS_TABLE, StudyDefinition, export_trials, load_trials, read_validation,
                               write_validation)


def _same(a: object, b: object) -> bool:
    """JSON equality with NaN equal to NaN (the rows' RMSE of a diverged flight)."""
    return json.dumps(a, allow_nan=True) == json.dumps(b, allow_nan=True)


def compact_definition(folder: Path) -> str:
    path = folder / "definition.json"
    data = json.loads(path.read_text(encoding="utf-8"))
    block = data.get("split", {})
    if "flights" not in block.get("training", {}):
        return f"{path}: already compact"
    name = data.get("split_name", "spiral-catch-up")
    split = QUICK_SPLIT if data.get("quick") else SPLITS[name]
    code = split.describe()
    for part in ("training", "validation"):
        stored, built = block[part]["flights"], code[part]["flights"]
        if list(stored) != list(built) or stored != json.loads(json.dumps(built)):
            raise LookupError(f"{path}: left as it is: its {part} flights differ from split {name!r} as this code "
                              f"builds it")
    before = StudyDefinition.from_json(data)
    compact = {**data, "split": before.to_json()["split"]}
    if StudyDefinition.from_json(compact) != before:
        raise AssertionError(f"{path}: the compact form reads as another definition")
    path.write_text(json.dumps(compact, indent=1) + "\n", encoding="utf-8")
    return f"{path}: split {name!r} now by name and digest {compact['split']['sha256'][:12]}"


def export_db(folder: Path) -> str:
    db = folder / "study.db"
    names = optuna.get_all_study_names(f"sqlite:///{db}")
    if len(names) != 1:
        raise AssertionError(f"{db}: {len(names)} studies, expected one")
    study = optuna.load_study(study_name=names[0], storage=f"sqlite:///{db}")
    path = export_trials(study, folder / TRIALS_TABLE)
    keys = ("number", "state", "value", "datetime_start", "datetime_complete", "params", "distributions",
            "user_attrs", "intermediate_values")
    original, again = study.get_trials(deepcopy=False), load_trials(path).get_trials(deepcopy=False)
    if [[getattr(t, k) for k in keys] for t in original] != [[getattr(t, k) for k in keys] for t in again]:
        raise AssertionError(f"{path}: does not read back as {db}'s trials")
    return f"{path}: {len(again)} trials of {db}, read back equal ({path.stat().st_size} bytes)"


def compact_study_validation(folder: Path) -> str:
    old = folder / "validation.json"
    data = json.loads(old.read_text(encoding="utf-8"))
    scores = {which: [FlightScore(**row) for row in rows] for which, rows in data.items()}
    path = write_validation(folder, scores)  # removes validation.json
    if not _same(read_validation(folder), data):
        old.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
        raise AssertionError(f"{path}: does not read back as the rows of {old}; {old} restored")
    return f"{path}: {sum(map(len, data.values()))} rows, read back equal ({path.stat().st_size} bytes)"


def compact_report_rows(folder: Path) -> str:
    old = folder / "validation.json"
    data = json.loads(old.read_text(encoding="utf-8"))
    path = write_stored(folder, data)  # removes validation.json
    again = read_stored(folder)
    if set(again) != set(data) or not _same({k: again[k] for k in data}, data):
        old.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
        raise AssertionError(f"{path}: does not read back as the rows of {old}; {old} restored")
    return f"{path}: {len(data['rows'])} rows, read back equal ({path.stat().st_size} bytes)"


def main(argv: list[str]) -> int:
    left = 0
    for folder in map(Path, argv):
        steps = []
        if (folder / "definition.json").is_file():
            steps.append(compact_definition)
            if (folder / "study.db").is_file():
                steps.append(export_db)
            if (folder / "validation.json").is_file():
                steps.append(compact_study_validation)
        elif (folder / "validation.json").is_file():
            steps.append(compact_report_rows)
        for step in steps:
            try:
                print(step(folder))
            except LookupError as error:
                print(error)
                left += 1
    return 1 if left else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
