"""L1 and INDI against the plain geometric controller under a payload and a rotor efficiency loss, paired over seeds.

Run:  nice -n 10 python -m sims.experiments.reports.faults [--seeds 10] [--duration 20] [--jobs 2] [--out DIR]

Cases (``sims.plant.faults``; the controllers fly the nominal Table 1 model and are not told), each a cell of the
registry (``CASES``: ``sims.experiments.cells``, docs/cells.md):
* ``payload`` (``payload-20g``): a 20 g point mass (half the vehicle's 40 g) at the centre of mass, carried from
  the start;
* ``payload-pick`` (``payload-20g-pick-5s``): the same mass picked up at t = 5 s;
* ``rotor-loss`` (``rotor-loss-30-at-5s``): rotor 1 loses 30 % of its thrust and drag torque at t = 5 s.
Every flight also has the paper's white-noise roll moment (Table 9), drawn per seed: a campaign on the
engine of ``sims.campaign``, whose run i of a scenario flies the same seed for every controller.

Printed (Markdown, computed from the campaign's rows): per (trajectory, case, controller) the flights
completed, the 3-D RMSE mean over completed seeds and, against geometric on the same seeds (both
completed), the mean paired difference with its t 95 % interval and on how many seeds it is lower.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from sims.experiments.cells import cell
from sims.experiments.driver import run_campaign
from sims.experiments.runs import Campaign
from sims.output.policy import OutputRefused
from sims.experiments.scenarios import PAPER_DISTURBED, ScenarioSpec
from sims.config.markdown import header, row

#: This script's case labels (its scenario names) -> the registry cell each one flies.
CASES = {"payload": "payload-20g", "payload-pick": "payload-20g-pick-5s", "rotor-loss": "rotor-loss-30-at-5s"}
TRAJECTORIES = ("circle", "figure-eight")
FLYERS = ("geometric", "l1", "indi")


def scenarios(duration: float) -> tuple[ScenarioSpec, ...]:
    """Every (trajectory, case) on the paper's disturbed case, flown ``duration`` s."""
    return tuple(ScenarioSpec(f"{trajectory}/{case}", PAPER_DISTURBED).changed(
        {"trajectory": trajectory, "duration": duration} | dict(cell(name).settings))
        for trajectory in TRAJECTORIES for case, name in CASES.items())


def table(rows: list[dict]) -> str:
    from sims.experiments.statistics import mean_interval

    by = {(r["scenario"], r["flyer"], r["index"]): r for r in rows}
    names = list(dict.fromkeys(r["scenario"] for r in rows))
    seeds = sorted({r["index"] for r in rows})
    lines = header(["trajectory / case", "controller", "completed", "3-D RMSE (m)", "minus geometric, paired (m)",
                    "lower on"])
    for name in names:
        for flyer in FLYERS:
            mine = [by[(name, flyer, i)] for i in seeds if (name, flyer, i) in by]
            done = [r for r in mine if r["status"] == "completed"]
            rmse = np.mean([r["rmse_3d_m"] for r in done]) if done else math.nan
            paired = ""
            lower = ""
            if flyer != "geometric":
                pairs = [(by[(name, flyer, i)]["rmse_3d_m"], by[(name, "geometric", i)]["rmse_3d_m"]) for i in seeds
                         if by[(name, flyer, i)]["status"] == "completed"
                         and by[(name, "geometric", i)]["status"] == "completed"]
                if len(pairs) >= 2:
                    d = np.array([a - b for a, b in pairs])
                    interval = mean_interval(d)
                    paired = f"{interval.value:+.4f} [{interval.low:+.4f}, {interval.high:+.4f}]"
                    lower = f"{int((d < 0).sum())}/{len(d)}"
            lines.append(row([name, flyer, f"{len(done)}/{len(mine)}", f"{rmse:.4f}", paired, lower]))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m sims.experiments.reports.faults", description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("/tmp/faults-report"),
                        help="the campaign's folder (CAMPAIGN_OUTPUTS): continued when it holds this campaign, "
                             "refused when it holds another one")
    parser.add_argument("--overwrite", action="store_true", help="replace the campaign's files in --out (only them)")
    args = parser.parse_args(argv)
    campaign = Campaign(scenarios=scenarios(args.duration), flyers=FLYERS, runs=args.seeds)
    began = time.perf_counter()
    # The campaign's own output policy (``sims.experiments.store.CampaignStore``): a folder holding this campaign
    # is continued (the report's cache: a rerun flies only what is missing), one holding another is refused in one
    # line before anything is flown, --overwrite replaces only the campaign's files.
    try:
        result = run_campaign(campaign, args.out, jobs=args.jobs, resume=not args.overwrite,
                              overwrite=args.overwrite, figures=False)
    except OutputRefused as error:
        parser.exit(2, f"{parser.prog}: error: {error}\n")
    print(table(result.rows))
    print(f"\n{len(result.rows)} flights ({result.flown} flown now) in {time.perf_counter() - began:.0f} s; "
          f"rows in {args.out}/runs.parquet")


if __name__ == "__main__":
    main()
