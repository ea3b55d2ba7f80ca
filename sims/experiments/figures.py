"""Campaign figures: RMSE distributions per scenario and the paired fuzzy-PD differences (PNG)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sims.experiments.runs import AXES, Campaign
from sims.experiments.scenarios import FUZZY, PD
from sims.experiments.summary import Summary

def write_figures(rows: list[dict], summary: Summary, campaign: Campaign, folder: Path) -> list[str]:
    """RMSE distributions per controller for each scenario, and the paired fuzzy-PD differences (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(exist_ok=True)
    names = []
    jitter = np.random.default_rng(0)
    for s, scenario in enumerate(campaign.scenarios):
        fig, panels = plt.subplots(1, 3, figsize=(4.0 * 3, 3.8))
        for panel, axis in zip(panels, AXES):
            data, labels = [], []
            for flyer in campaign.flyers:
                values = [r[f"rmse_{axis}_m"] for r in rows if r["scenario"] == scenario.name
                          and r["flyer"] == flyer and r["status"] == "completed"]
                group = next(g for g in summary.groups if g.scenario == scenario.name and g.flyer == flyer)
                data.append(values)
                labels.append(f"{flyer}\n{group.completed}/{group.runs} done")
            positions = np.arange(1, len(data) + 1)
            panel.boxplot([d if d else [np.nan] for d in data], positions=positions, widths=0.5, showfliers=False)
            for position, values in zip(positions, data):
                panel.plot(position + jitter.uniform(-0.15, 0.15, len(values)), values, ".", alpha=0.5, ms=4)
            panel.set_xticks(positions, labels, fontsize=7)
            panel.set_ylabel(f"RMSE {axis} (m)")
            panel.set_title(f"{axis}")
        fig.suptitle(f"{scenario.name}: RMSE over seeds (completed runs)")
        names.append(_save(fig, folder / f"rmse-{_slug(scenario.name)}.png"))

        pairs = [c for c in summary.comparisons if c.scenario == scenario.name and c.pairs >= 2]
        if pairs:
            fuzzy = {r["index"]: r for r in rows if r["scenario"] == scenario.name and r["flyer"] == FUZZY}
            pd = {r["index"]: r for r in rows if r["scenario"] == scenario.name and r["flyer"] == PD}
            done = [i for i in sorted(set(fuzzy) & set(pd))
                    if fuzzy[i]["status"] == pd[i]["status"] == "completed"]
            fig, panels = plt.subplots(1, 3, figsize=(4.0 * 3, 3.4))
            for panel, axis, c in zip(panels, AXES, pairs):
                d = np.array([fuzzy[i][f"rmse_{axis}_m"] - pd[i][f"rmse_{axis}_m"] for i in done])
                panel.hist(d, bins=max(5, min(30, len(d) // 3)), color="tab:blue", alpha=0.7)
                panel.axvspan(c.difference.low, c.difference.high, color="tab:red", alpha=0.3, label="95 % CI of mean")
                low, high = float(d.min()), float(d.max())
                if low - 0.2 * (high - low) <= 0.0 <= high + 0.2 * (high - low):
                    panel.axvline(0.0, color="k", lw=1, label="no difference")
                panel.set_xlabel(f"fuzzy - PD RMSE {axis} (m)")
                panel.set_title(f"{axis}: {c.change_percent.value:+.1f} %, fuzzy lower on {c.fuzzy_better}/{c.pairs}",
                                fontsize=9)
                panel.legend(fontsize=7)
            fig.suptitle(f"{scenario.name}: paired differences on {len(done)} seeds")
            names.append(_save(fig, folder / f"paired-{_slug(scenario.name)}.png"))
    return names


def _slug(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


def _save(fig, path: Path) -> str:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path.name
