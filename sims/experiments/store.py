"""A campaign folder: the fsync'ed, checksummed journal of runs, the campaign's definition and the Parquet table."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

from sims.experiments.runs import _HEAD_COLUMNS, _METRIC_COLUMNS, Campaign, RunSpec
from sims.output.policy import CommandOutputs, OutputRefused, check_folder, check_resumed, clear, record

#: What a campaign writes into its folder (``sims.output.policy``): the journal, the table, the summary, the
#: definition and the figures ``sims.experiments.figures`` draws (by their names: a user's own in figures/ stay).
CAMPAIGN_FILES = ("runs.jsonl", "runs.parquet", "summary.md", "campaign.json")
CAMPAIGN_OUTPUTS = CommandOutputs("sims.campaign", "campaign", fixed=CAMPAIGN_FILES,
                                  patterns=(r"figures/(rmse|paired)-.+\.png",),
                                  resumable=("campaign.json", "runs.jsonl"), budgets=(("runs", "--runs"),))


class CampaignStore:
    """A campaign folder: the append-only journal and the files rebuilt from it.

    Args:
      folder: the campaign folder (created with its parents if missing).
      campaign: the campaign to run or continue.
      resume: continue the journal in ``folder`` (it must hold the same campaign, with no fewer runs).
      overwrite: delete this command's files in ``folder`` first (``sims.output.policy.clear``).
      outputs: the command whose folder it is (its files, its resume check); a benchmark's or a stress
        round's folder is a campaign folder with more files.

    Raises:
      OutputRefused: ``folder`` holds results and neither ``resume`` nor ``overwrite`` is given, or ``resume`` on
        a folder that holds a different campaign or more runs than asked (budgets only grow).
    """

    JOURNAL, TABLE, SUMMARY, DEFINITION, FIGURES = "runs.jsonl", "runs.parquet", "summary.md", "campaign.json", "figures"

    def __init__(self, folder: Path, campaign: Campaign, *, resume: bool = False, overwrite: bool = False,
                 outputs: CommandOutputs = CAMPAIGN_OUTPUTS) -> None:
        self.folder = folder
        self.campaign = campaign
        self.journal = folder / self.JOURNAL
        definition = folder / self.DEFINITION
        requested = campaign.definition() | {"runs": campaign.runs}
        exists = any((folder / name).exists() for name in CAMPAIGN_FILES)
        if overwrite:
            clear(outputs, folder)
        elif exists and not resume:
            check_folder(outputs, folder)  # refuses, naming the files found
        elif exists:
            try:
                stored = json.loads(definition.read_text())
            except (OSError, ValueError):
                raise OutputRefused(f"--resume: {folder} has no readable {self.DEFINITION}; cannot check that it "
                                    f"continues the same {outputs.noun}") from None
            if not isinstance(stored, dict):
                raise OutputRefused(f"--resume: {folder}/{self.DEFINITION} is not a campaign definition")
            check_resumed(outputs, folder, stored, requested)
        folder.mkdir(parents=True, exist_ok=True)
        definition.write_text(json.dumps(requested, indent=2) + "\n")
        record(outputs, folder, [self.DEFINITION, self.JOURNAL])
        self.rows: dict[str, dict] = {}  # run_id -> row, the last record of each run
        self._load()
        self._file = open(self.journal, "a", encoding="utf-8")

    def _load(self) -> None:
        """Reads the journal (``read_journal``): every intact line is kept, each damaged one reported on stderr
        by its number, a cut last line truncated; once said, the journal is rewritten without them (atomically),
        so that the rows appended next start on a line of their own. A journal of an earlier release (lines
        without checksums) is rewritten with them, and said so."""
        if not self.journal.exists():
            return
        read = read_journal(self.journal.read_bytes())
        for row in read.rows:
            self.rows[row["run_id"]] = row
        if not read.damaged and read.cut is None and not read.legacy:
            return
        said = []
        if read.damaged:
            n = len(read.damaged)
            which = ", ".join(map(str, read.damaged[:10])) + (f" and {n - 10} more" if n > 10 else "")
            said.append(f"line{'s' if n > 1 else ''} {which} {'are' if n > 1 else 'is'} damaged (dropped, flown again)")
        if read.cut is not None:
            said.append(f"line {read.cut} was cut short (truncated, flown again)")
        if read.legacy:
            said.append(f"{read.legacy} rows of an earlier release had no checksums (kept as they read, now "
                        f"checksummed)")
        print(f"{self.journal}: {'; '.join(said)}; {len(read.rows)} rows kept", file=sys.stderr, flush=True)
        partial = self.journal.with_name(self.journal.name + ".partial")
        with open(partial, "wb") as journal:
            journal.write(b"".join(read.lines))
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
        self._file.write(journal_line(row))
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
    return len({row["run_id"] for row in read_journal(path.read_bytes()).rows}) if path.exists() else 0


#: A journal line: the row's JSON with its CRC-32 as a last key, ``{..., "crc32": "1a2b3c4d"}``. The checksum
#: covers the line's bytes before ``,"crc32"`` (the row's JSON without its closing brace), so a damaged line is
#: found even when it still reads as JSON, and the line stays one JSON object for any other reader.
_CHECKSUM = re.compile(rb',"crc32":"([0-9a-f]{8})"}\n\Z')
CHECKSUM_KEY = "crc32"


def journal_line(row: dict) -> str:
    """The journal line of ``row`` (a dict with ``run_id`` and ``status``), newline included."""
    body = json.dumps({k: v for k, v in row.items() if k != CHECKSUM_KEY}, allow_nan=True)[:-1]
    return f'{body},"{CHECKSUM_KEY}":"{zlib.crc32(body.encode("utf-8")):08x}"}}\n'


@dataclass(frozen=True)
class JournalRead:
    """What ``read_journal`` found: the intact rows in journal order and their checksummed lines (an earlier
    release's given their checksums), the damaged lines by number (from 1), the number of a last line cut short
    (None if none) and how many intact rows had no checksum (an earlier release's)."""

    rows: list[dict]
    lines: list[bytes]
    damaged: list[int]
    cut: int | None
    legacy: int


def read_journal(data: bytes) -> JournalRead:
    """Reads a journal's bytes line by line; every intact line is kept, whatever is damaged before it.

    A line is intact when its checksum matches (``journal_line``). A line without a checksum is an earlier
    release's only if no line of the journal has one (journals are rewritten with checksums when read, so a
    journal mixes no kinds); it is kept if it reads as a row. Any other line is damaged. A last line without its
    newline is what a kill mid-write leaves: reported as cut, not as damaged.
    """
    *whole, last = data.split(b"\n")  # lines end at b"\n" alone: a damaged b"\r" is inside a line
    lines = [line + b"\n" for line in whole] + ([last] if last else [])
    checked = any(_CHECKSUM.search(line) for line in lines)
    rows, kept, damaged, cut, legacy = [], [], [], None, 0
    for number, line in enumerate(lines, start=1):
        if not line.endswith(b"\n"):
            cut = number  # only the last line can lack its newline
            continue
        match = _CHECKSUM.search(line)
        if match is not None:
            body = line[:match.start()]
            row = _row(body + b"}") if zlib.crc32(body) == int(match.group(1), 16) else None
        elif not checked:
            row = _row(line)
            if row is not None and any(CHECKSUM_KEY[:3] in key for key in row):
                row = None  # a checksummed line whose checksum key was damaged
            legacy += row is not None
        else:
            row = None
        if row is None:
            damaged.append(number)
        else:
            rows.append(row)
            kept.append(line if match is not None else journal_line(row).encode("utf-8"))
    return JournalRead(rows, kept, damaged, cut, legacy)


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
