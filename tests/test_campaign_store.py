"""The campaign folder (``sims.experiments.store``) without flying: its refusals and resume, the Parquet table
it rebuilds from the journal, what it says about a damaged journal, and the code version results record.

Rows here are synthetic (the store keeps whatever a run reports); tests/test_campaign.py and
tests/test_outputs_and_resume.py fly real campaigns through it. Fast enough for the module's mutation run.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from sims.experiments import store as store_module
from sims.experiments.runs import Campaign
from sims.experiments.scenarios import PRESETS
from sims.experiments.store import CampaignStore, code_version, journal_line, journal_rows, read_journal, write_parquet
from sims.output.policy import MANIFEST, OutputRefused

SHORT = PRESETS["paper-disturbed"].changed({"duration": 0.3})
WIND = PRESETS["wind"].changed({"duration": 0.3})  # has gust keys SHORT lacks
TWO = Campaign((SHORT, WIND), runs=2)
ROOT = Path(__file__).resolve().parents[1]


def row(spec, status: str = "completed", rmse: float = 0.125) -> dict:
    return {"run_id": spec.run_id, "scenario": spec.scenario.name, "flyer": spec.flyer, "index": spec.index,
            "seed": spec.seed, "status": status, "rmse_3d_m": rmse, "wall_s": 0.5, "worker": "host:1"}


def filled(folder: Path, campaign: Campaign = TWO) -> CampaignStore:
    store = CampaignStore(folder, campaign)
    for i, spec in enumerate(campaign.specs()):
        store.record(row(spec, rmse=0.1 + i / 64))
    return store


def test_a_new_store_writes_its_definition_and_records_its_files(tmp_path):
    folder = tmp_path / "a" / "c"  # parents made
    CampaignStore(folder, TWO).close()
    assert json.loads((folder / "campaign.json").read_text()) == TWO.definition() | {"runs": 2}
    assert json.loads((folder / MANIFEST).read_text())["commands"]["sims.campaign"] == ["campaign.json",
                                                                                       "runs.jsonl"]


def test_a_folder_with_a_campaign_is_refused_and_overwrite_replaces_only_its_files(tmp_path):
    folder = tmp_path / "c"
    filled(folder).close()
    (folder / "mine.txt").write_text("a user's")
    with pytest.raises(OutputRefused, match=r"holds a campaign \(campaign\.json, runs\.jsonl\); pass --resume"):
        CampaignStore(folder, TWO)
    store = CampaignStore(folder, Campaign((SHORT,), runs=1), overwrite=True)
    store.close()
    assert store.rows == {} and (folder / "runs.jsonl").read_bytes() == b""
    assert json.loads((folder / "campaign.json").read_text())["runs"] == 1
    assert (folder / "mine.txt").read_text() == "a user's"


@pytest.mark.parametrize("definition, message", [
    (None, "has no readable campaign.json; cannot check that it continues the same campaign"),
    ("not json", "has no readable campaign.json"),
    ("[1, 2]", "campaign.json is not a campaign definition"),
])
def test_resume_refuses_a_definition_it_cannot_check(tmp_path, definition, message):
    folder = tmp_path / "c"
    filled(folder).close()
    if definition is None:
        (folder / "campaign.json").unlink()
    else:
        (folder / "campaign.json").write_text(definition)
    journal = (folder / "runs.jsonl").read_bytes()
    with pytest.raises(OutputRefused, match=message):
        CampaignStore(folder, TWO, resume=True)
    assert (folder / "runs.jsonl").read_bytes() == journal


def test_resume_of_another_campaign_names_the_folder(tmp_path):
    folder = tmp_path / "c"
    filled(folder).close()
    with pytest.raises(OutputRefused) as refused:
        CampaignStore(folder, Campaign((SHORT, WIND), runs=2, seed=1), resume=True)
    assert str(refused.value).startswith(f"--resume: {folder} holds a different campaign (campaign_seed: 0 there, "
                                         f"1 here)")


def test_resume_continues_the_journal_and_pending_retries_errors_only_when_asked(tmp_path):
    folder = tmp_path / "c"
    store = CampaignStore(folder, TWO)
    specs = TWO.specs()
    store.record(row(specs[0]))
    store.record(row(specs[1], status="error"))
    store.record(row(specs[2], status="diverged"))
    store.close()
    again = CampaignStore(folder, Campaign((SHORT, WIND), runs=3), resume=True)  # more runs: fine
    again.close()
    assert json.loads((folder / "campaign.json").read_text())["runs"] == 3
    assert [s.run_id for s in again.pending(specs)] == [s.run_id for s in specs[3:]]
    assert [s.run_id for s in again.pending(specs, retry_errors=True)] == [specs[1].run_id] + [
        s.run_id for s in specs[3:]]


def test_sorted_rows_are_in_table_order_and_only_the_campaigns(tmp_path):
    store = CampaignStore(tmp_path / "c", TWO)
    specs = TWO.specs()  # seed index first
    for spec in reversed(specs):
        store.record(row(spec))
    store.record({"run_id": "other|acnfc-fuzzy|0", "status": "completed"})  # a run of a bigger campaign
    store.close()
    order = sorted(specs, key=lambda s: (TWO.scenarios.index(s.scenario), TWO.flyers.index(s.flyer), s.index))
    assert [r["run_id"] for r in store.sorted_rows()] == [s.run_id for s in order]
    assert order != specs  # the table's order is not the journal's


def test_the_table_holds_every_row_with_the_scenarios_settings_as_typed_columns(tmp_path):
    store = filled(tmp_path / "c")
    store.close()
    path = store.write_table(store.sorted_rows())
    assert path == tmp_path / "c" / "runs.parquet" and not (tmp_path / "c" / "runs.parquet.partial").exists()
    table = pq.read_table(path)
    types = {field.name: str(field.type) for field in table.schema}
    assert types["index"] == types["seed"] == "int64"
    assert types["run_id"] == types["status"] == types["worker"] == types["message"] == "string"
    assert types["rmse_3d_m"] == types["wall_s"] == types["duration"] == "double"
    assert types["plant.drag"] == types["faults.payload.position"] == types["realism.wind.gust"] == "string"
    assert types["realism.wind.gust.w20"] == types["plant.timestep"] == "double"  # "none" and missing: null
    rows = table.to_pylist()
    assert [r["run_id"] for r in rows] == [r["run_id"] for r in store.sorted_rows()]
    by_scenario = {r["scenario"]: r for r in rows}
    short, wind = by_scenario[SHORT.name], by_scenario[WIND.name]
    assert short["realism.wind.gust.w20"] is None and wind["realism.wind.gust.w20"] == 7.7
    assert short["realism.wind.gust"] == "none" and wind["realism.wind.gust"] == "low-altitude"
    assert short["plant.timestep"] is None and short["plant.drag"] == "True" and short["duration"] == 0.3
    assert json.loads(wind["realism.wind.steady"]) == [2.0, 0.0, 0.0]
    assert short["wall_s"] == 0.5 and short["worker"] == "host:1" and short["message"] is None
    assert sorted(r["rmse_3d_m"] for r in rows) == [0.1 + i / 64 for i in range(len(rows))]


def test_parquet_is_zstd_with_spread_floats_byte_stream_split(tmp_path):
    import pyarrow as pa

    n = 40
    table = pa.table({"many": [i / 7 for i in range(n)], "few": [float(i % 2) for i in range(n)],
                      "four": [float(i % 4) for i in range(n)], "name": ["a"] * n})
    path = write_parquet(table, tmp_path / "t.parquet")
    assert pq.read_table(path).equals(table) and not (tmp_path / "t.parquet.partial").exists()
    meta = pq.ParquetFile(path).metadata.row_group(0)
    columns = {meta.column(i).path_in_schema: meta.column(i) for i in range(meta.num_columns)}
    assert {c.compression for c in columns.values()} == {"ZSTD"}
    # more distinct values than a tenth of the rows (4 of 40 is not): byte-stream-split, no dictionary
    assert "BYTE_STREAM_SPLIT" in columns["many"].encodings and not columns["many"].has_dictionary_page
    for name in ("few", "four", "name"):
        assert columns[name].has_dictionary_page and "BYTE_STREAM_SPLIT" not in columns[name].encodings
    write_parquet(pa.table({"few": [1.0] * n}), path)  # no spread column at all
    assert pq.ParquetFile(path).metadata.row_group(0).column(0).has_dictionary_page


def test_journal_rows_counts_distinct_intact_runs(tmp_path):
    assert journal_rows(tmp_path / "missing") == 0
    store = CampaignStore(tmp_path / "c", TWO)
    assert journal_rows(tmp_path / "c") == 0
    spec = TWO.specs()[0]
    store.record(row(spec, status="error"))
    store.record(row(spec))  # retried: one run
    store.record(row(TWO.specs()[1]))
    store.close()
    assert journal_rows(tmp_path / "c") == 2


@pytest.mark.parametrize("damaged, said", [
    (2, "lines 1, 2 are damaged"),
    (10, "lines 1, 2, 3, 4, 5, 6, 7, 8, 9, 10 are damaged"),
    (11, "lines 1, 2, 3, 4, 5, 6, 7, 8, 9, 10 and 1 more are damaged"),
    (12, "lines 1, 2, 3, 4, 5, 6, 7, 8, 9, 10 and 2 more are damaged"),
])
def test_damaged_lines_are_counted_in_one_line(tmp_path, capsys, damaged, said):
    campaign = Campaign((SHORT,), runs=10)  # 20 runs
    filled(tmp_path / "c", campaign).close()
    journal = tmp_path / "c" / "runs.jsonl"
    lines = journal.read_bytes().splitlines(keepends=True)
    broken = [b"x" + line[1:] for line in lines[:damaged]]
    journal.write_bytes(b"".join(broken + lines[damaged:-1]) + lines[-1][:20])
    CampaignStore(tmp_path / "c", campaign, resume=True).close()
    kept = 19 - damaged
    assert capsys.readouterr().err == (f"{journal}: {said} (dropped, flown again); line 20 was cut short "
                                       f"(truncated, flown again); {kept} rows kept\n")
    assert journal.read_bytes() == b"".join(lines[damaged:-1])
    journal.write_bytes(journal.read_bytes() + b"{}\n")
    CampaignStore(tmp_path / "c", campaign, resume=True).close()
    assert capsys.readouterr().err == (f"{journal}: line {kept + 1} is damaged (dropped, flown again); "
                                       f"{kept} rows kept\n")


def test_a_line_is_a_row_only_with_a_text_run_id_and_status():
    for row in ({"run_id": 1, "status": "completed"}, {"run_id": "a", "status": None}, {"status": "completed"}):
        read = read_journal(journal_line(row).encode())  # checksums intact: only the row is wrong
        assert read.rows == [] and read.damaged == [1]


def test_an_earlier_releases_journal_keeps_only_its_rows():
    legacy = [b'{"run_id": "a", "status": "completed"}\n', b"[1, 2]\n", b'{"run_id": "b", "status": 3}\n',
              b"not json\n", b'{"run_id": "c", "status": "completed", "crc_2": "1a2b3c4d"}\n',
              b'{"run_id": "d", "status": "error"}\n']
    read = read_journal(b"".join(legacy))
    # the line whose checksum key was damaged ("crc_2") is a checksummed line, not an earlier release's
    assert [r["run_id"] for r in read.rows] == ["a", "d"] and read.damaged == [2, 3, 4, 5] and read.legacy == 2
    assert read.lines == [journal_line(r).encode() for r in read.rows]


def test_a_journal_line_covers_the_row_without_a_stale_checksum():
    line = journal_line({"run_id": "a", "status": "completed", "crc32": "00000000"})
    assert line.count("crc32") == 1 and json.loads(line)["crc32"] != "00000000"


def _fake_git(folder: Path, head: str, status: str, code: int = 0) -> None:
    """A ``git`` on PATH answering rev-parse and status as told, run in the code's own folder (and failing
    anywhere else, as git does outside a checkout, and on any other command)."""
    here = Path(store_module.__file__).resolve().parent
    folder.mkdir()
    script = folder / "git"
    script.write_text(f"""#!/bin/sh
[ "$(pwd -P)" = "{here}" ] || exit 128
[ "$*" = "rev-parse HEAD" ] && {{ printf '%s\\n' '{head}'; exit {code}; }}
[ "$*" = "status --porcelain --untracked-files=no" ] && {{ printf '%s' '{status}'; exit 0; }}
exit 3
""")
    script.chmod(0o755)


def test_code_version_is_this_checkouts_head_marked_dirty(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # not the checkout: the version is the code's, not the working folder's
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    assert code_version().removesuffix("-dirty") == head and len(head) == 40
    _fake_git(tmp_path / "bin", "abc123", " M sims/x.py\n")
    monkeypatch.setenv("PATH", f"{tmp_path / 'bin'}{os.pathsep}{os.environ['PATH']}")
    assert code_version() == "abc123-dirty" and code_version("+dirty") == "abc123+dirty"


def test_code_version_of_a_clean_checkout_and_without_git(tmp_path, monkeypatch):
    _fake_git(tmp_path / "clean", "abc123", "")
    monkeypatch.setenv("PATH", str(tmp_path / "clean"))
    assert code_version() == "abc123"
    _fake_git(tmp_path / "failing", "", "", code=128)  # not a checkout
    monkeypatch.setenv("PATH", str(tmp_path / "failing"))
    assert code_version() == "unknown"
    monkeypatch.setenv("PATH", str(tmp_path / "nowhere"))  # no git at all
    assert code_version() == "unknown"
