"""Running a campaign end to end: fly the missing runs, then write the table, summary and figures."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from sims.experiments import interrupts
from sims.experiments.execution import execute
from sims.experiments.figures import write_figures
from sims.experiments.runs import Campaign, RunSpec, fly_run
from sims.experiments.summary import Summary, summarise, summary_markdown
from sims.experiments.store import CAMPAIGN_OUTPUTS, CampaignStore
from sims.output.policy import CommandOutputs, record

@dataclass
class CampaignResult:
    """What ``run_campaign`` did: the rows, their summary and the files written."""

    rows: list[dict]
    summary: Summary
    flown: int
    wall_s: float
    files: list[Path] = field(default_factory=list)


def run_campaign(
    campaign: Campaign,
    folder: Path,
    *,
    backend: str = "local",
    jobs: int | None = None,
    ray_address: str | None = None,
    resume: bool = False,
    overwrite: bool = False,
    retry_errors: bool = False,
    figures: bool = True,
    progress: Callable[[dict, int, int], None] | None = None,
    fly: Callable[[RunSpec], dict] = fly_run,
    outputs: CommandOutputs = CAMPAIGN_OUTPUTS,
) -> CampaignResult:
    """Flies the campaign's missing runs into ``folder`` and writes the table, summary and figures.

    ``progress(row, done, total)`` is called after each run is journaled. ``outputs``: the command whose folder
    it is (``sims.output.policy``; the benchmark's has more files), whose manifest lists what was written.
    Raises ``KeyboardInterrupt`` (after closing the journal) when interrupted; the runs finished until then are
    kept.
    """
    began = time.perf_counter()
    store = CampaignStore(folder, campaign, resume=resume, overwrite=overwrite, outputs=outputs)
    specs = campaign.specs()
    todo = store.pending(specs, retry_errors=retry_errors)
    total, done = len(specs), len(specs) - len(todo)
    flown = 0

    def on_result(row: dict) -> None:
        nonlocal done, flown
        store.record(row)
        done, flown = done + 1, flown + 1
        if progress is not None:
            progress(row, done, total)

    try:
        execute(todo, on_result, backend=backend, jobs=jobs, ray_address=ray_address, fly=fly)
    finally:
        store.close()
    rows = store.sorted_rows()
    stats = summarise(rows, campaign)
    files = [store.write_table(rows)]
    interrupts.check()  # between the steps (the figures take seconds): a --resume writes them again
    names = write_figures(rows, stats, campaign, folder / store.FIGURES) if figures and rows else []
    interrupts.check()
    wall = time.perf_counter() - began
    (folder / store.SUMMARY).write_text(summary_markdown(stats, campaign, wall_s=wall, figures=names))
    files += [folder / store.SUMMARY] + [folder / store.FIGURES / name for name in names]
    record(outputs, folder, [f"{store.FIGURES}/{name}" for name in names])
    return CampaignResult(rows, stats, flown, wall, files)
