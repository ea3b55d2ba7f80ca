"""A campaign folder: the fsync'ed journal of runs, the campaign's definition and the Parquet table."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Iterable

from sims.experiments.runs import _HEAD_COLUMNS, _METRIC_COLUMNS, Campaign, RunSpec

class CampaignStore:
    """A campaign folder: the append-only journal and the files rebuilt from it.

    Args:
      folder: the campaign folder (created if missing).
      campaign: the campaign to run or continue.
      resume: continue the journal in ``folder`` (it must hold the same campaign).
      overwrite: delete this command's files in ``folder`` first.

    Raises:
      FileExistsError: ``folder`` holds a campaign and neither ``resume`` nor ``overwrite`` is given.
      ValueError: ``resume`` on a folder that holds a different campaign.
    """

    JOURNAL, TABLE, SUMMARY, DEFINITION, FIGURES = "runs.jsonl", "runs.parquet", "summary.md", "campaign.json", "figures"

    def __init__(self, folder: Path, campaign: Campaign, *, resume: bool = False, overwrite: bool = False) -> None:
        self.folder = folder
        self.campaign = campaign
        self.journal = folder / self.JOURNAL
        definition = folder / self.DEFINITION
        ours = [folder / name for name in (self.JOURNAL, self.TABLE, self.SUMMARY, self.DEFINITION)]
        exists = any(path.exists() for path in ours)
        if exists and not (resume or overwrite):
            raise FileExistsError(f"campaign folder {folder} holds results; pass --resume to continue it, "
                                  f"--overwrite to replace them, or choose another --out")
        if overwrite:
            for path in ours:
                path.unlink(missing_ok=True)
            # The figures sims.experiments.figures draws, by their names: a user's own in figures/ stay.
            for pattern in ("rmse-*.png", "paired-*.png"):
                for png in (folder / self.FIGURES).glob(pattern):
                    png.unlink()
        elif exists:
            try:
                stored = json.loads(definition.read_text())
            except (OSError, ValueError):
                raise ValueError(f"campaign folder {folder} has no readable {self.DEFINITION}; cannot check that "
                                 f"--resume continues the same campaign") from None
            if stored != json.loads(json.dumps(campaign.definition())):
                raise ValueError(f"campaign folder {folder} holds a different campaign (scenarios, controllers or "
                                 f"campaign seed differ); choose another --out or pass --overwrite")
        folder.mkdir(parents=True, exist_ok=True)
        definition.write_text(json.dumps(campaign.definition(), indent=2) + "\n")
        self.rows: dict[str, dict] = {}  # run_id -> row, the last record of each run
        self._load()
        self._file = open(self.journal, "a", encoding="utf-8")

    def _load(self) -> None:
        """Reads the journal: every intact line is kept, a damaged one reported on stderr by its number.

        A line that does not read as a row is dropped (its run is flown again), whatever follows it: a line
        damaged in the middle costs that run alone. A last line without its newline is what a kill mid-write
        leaves; it is dropped too. Once said, the journal is rewritten without them (atomically), so that the
        rows appended next start on a line of their own.
        """
        if not self.journal.exists():
            return
        data = self.journal.read_bytes()
        kept, damaged, cut = [], [], None
        lines = data.splitlines(keepends=True)
        for number, line in enumerate(lines, start=1):
            row = _row(line)
            if row is None or not line.endswith(b"\n"):
                if number == len(lines) and not line.endswith(b"\n"):
                    cut = number
                else:
                    damaged.append(number)
                continue
            self.rows[row["run_id"]] = row
            kept.append(line)
        if not damaged and cut is None:
            return
        said = []
        if damaged:
            which = ", ".join(map(str, damaged[:10])) + (f" and {len(damaged) - 10} more" if len(damaged) > 10 else "")
            said.append(f"line{'s' if len(damaged) > 1 else ''} {which} {'are' if len(damaged) > 1 else 'is'} "
                        f"damaged (dropped, flown again)")
        if cut is not None:
            said.append(f"line {cut} was cut short (truncated, flown again)")
        print(f"{self.journal}: {'; '.join(said)}; {len(kept)} rows kept", file=sys.stderr, flush=True)
        partial = self.journal.with_name(self.journal.name + ".partial")
        with open(partial, "wb") as journal:
            journal.write(b"".join(kept))
            journal.flush()
            os.fsync(journal.fileno())
        os.replace(partial, self.journal)

    def pending(self, specs: Iterable[RunSpec], *, retry_errors: bool = False) -> list[RunSpec]:
        """The specs not yet in the journal (and those recorded as errors, with ``retry_errors``)."""
        out = []
        for spec in specs:
            row = self.rows.get(spec.run_id)
            if row is None or (retry_errors and row["status"] == "error"):
                out.append(spec)
        return out

    def record(self, row: dict) -> None:
        """Appends one finished run to the journal and forces it to disk before returning."""
        self._file.write(json.dumps(row, allow_nan=True) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())
        self.rows[row["run_id"]] = row

    def close(self) -> None:
        """Closes the journal."""
        self._file.close()

    def sorted_rows(self) -> list[dict]:
        """The campaign's rows in table order: scenario, controller, seed index (runs of other sizes dropped)."""
        order = {spec.run_id: i for i, spec in enumerate(
            sorted(self.campaign.specs(), key=lambda s: (self.campaign.scenarios.index(s.scenario),
                                                         self.campaign.flyers.index(s.flyer), s.index)))}
        return sorted((row for row in self.rows.values() if row["run_id"] in order), key=lambda r: order[r["run_id"]])

    def write_table(self, rows: list[dict]) -> Path:
        """Writes ``runs.parquet`` (``write_parquet``: compressed, atomic)."""
        import pyarrow as pa

        # Scenario settings as columns named by their configuration keys; a key that only some scenarios have
        # (a trajectory's parameter) is null elsewhere. Numbers stay numbers; everything else is text
        # (vectors as JSON lists), so that a column has one type whatever the scenarios hold.
        settings = {spec.name: spec.columns() for spec in self.campaign.scenarios}
        columns = list(dict.fromkeys(key for values in settings.values() for key in values))
        numeric = {key for key in columns if all(_numeric(values.get(key)) for values in settings.values())}
        full = [row | {key: _cell(settings[row["scenario"]].get(key), key in numeric) for key in columns}
                for row in rows]
        names = [*_HEAD_COLUMNS, *_METRIC_COLUMNS, "wall_s", "worker", *columns]
        types = {"index": pa.int64(), "seed": pa.int64()}
        types |= {name: pa.string() for name in (*_HEAD_COLUMNS, "worker") if name not in types}
        types |= {name: pa.string() for name in columns if name not in numeric}
        table = pa.Table.from_pylist(full, schema=pa.schema([(name, types.get(name, pa.float64())) for name in names]))
        return write_parquet(table, self.folder / self.TABLE)


def write_parquet(table: object, path: Path) -> Path:
    """Write the Arrow ``table`` to ``path`` as compressed Parquet, atomically (the old file or the new one).

    zstd throughout; a float column with many distinct values (more than a tenth of the rows: metrics, times)
    is stored byte-stream-split without a dictionary, the rest dictionary-encoded. On the benchmark's
    14,400-run table: 0.98 MB, against 1.30 MB with zstd alone and 1.44 MB with pyarrow's default (snappy).
    """
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    spread = [f.name for f in table.schema if pa.types.is_floating(f.type)
              and pc.count_distinct(table[f.name]).as_py() > table.num_rows / 10]
    partial = path.with_name(path.name + ".partial")
    pq.write_table(table, partial, compression="zstd", use_byte_stream_split=spread or False,
                   use_dictionary=[name for name in table.column_names if name not in spread])
    os.replace(partial, path)
    return path


def journal_rows(folder: Path) -> int:
    """How many distinct runs the journal in ``folder`` holds (intact lines only)."""
    path = folder / CampaignStore.JOURNAL
    lines = path.read_bytes().splitlines(keepends=True) if path.exists() else []
    return len({row["run_id"] for row in map(_row, lines) if row is not None})


def _row(line: bytes) -> dict | None:
    """The journal row ``line`` holds, None if it is damaged (not a JSON object with a run id)."""
    try:
        row = json.loads(line)
    except ValueError:  # UnicodeDecodeError included
        return None
    if not isinstance(row, dict) or not isinstance(row.get("run_id"), str) or not isinstance(row.get("status"), str):
        return None
    return row


def _numeric(value: object) -> bool:
    return value is None or value == "none" or (isinstance(value, (int, float)) and not isinstance(value, bool))


def _cell(value: object, numeric: bool) -> object:
    if value is None or (numeric and value == "none"):
        return None
    if numeric:
        return value
    return json.dumps(value) if isinstance(value, list) else str(value)


def code_version(dirty_mark: str = "-dirty") -> str:
    """``git rev-parse HEAD`` of this checkout, plus ``dirty_mark`` with uncommitted changes to tracked files, or
    "unknown" (no git, not a checkout, or git not answering within 10 s): the provenance every stored result
    records (study definitions and critic files with "-dirty", the RL run and the test-set ledger with "+dirty")."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=10,
                              check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return head + (dirty_mark if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"
