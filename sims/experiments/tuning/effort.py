"""docs/tuning-equal-effort.md: every controller tuned with the same budget, sampler, flights and objective.

    python -m sims.experiments.tuning.effort                 # reads studies/<name>-equal/, writes the page
    python -m sims.experiments.tuning.effort --no-windows    # without re-flying the tuned critics' 60 s windows

Each study was run by ``python -m sims.tune --controller NAME --split equal-effort --sampler cmaes --trials 300
--jobs 2`` (the ACNFC's critics with ``--space gains``): CMA-ES started at the shipped design, the median pruner,
the 27 training flights of 20 s, and the 64 validation flights of 60 s on seeds no study flew. The page reads
each study's committed ``definition.json``, ``timing.json`` and ``validation.parquet``; with windows (the
default) it also flies the tuned critics on the validation flights again to measure whether their tracking
holds after the training horizon: the 3-D RMSE of the last 20 s against that of seconds 10-30; and the
fixed-gain textbook designs ``FIXED_GAIN`` on the same flights, whose ratios are the path's and the wind's alone.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Sequence

import numpy as np

from sims.config.markdown import table
from sims.output.policy import CommandOutputs, OutputRefused, check_generated, record_generated

__all__ = ["FIXED_GAIN", "STUDIES", "WINDOW_GOAL", "main", "markdown", "reference_window_ratios", "window_ratios"]

ROOT = Path(__file__).resolve().parents[3]
DOC_PATH = ROOT / "docs" / "tuning-equal-effort.md"
#: The re-flown windows (``window_ratios``), so the page regenerates without flying (``--no-windows``).
WINDOWS_PATH = ROOT / "docs" / "tuning-equal-effort" / "windows.json"
#: What it writes (``sims.output.policy.check_generated``): the page, and the window ratios it flew beside it. In
#: docs/ and docs/tuning-equal-effort/ these are its committed files, replaced at each run; elsewhere (``--out``) a
#: file it did not write is refused without ``--overwrite``.
EFFORT_OUTPUTS = CommandOutputs("sims.experiments.tuning.effort", "equal-effort page",
                                fixed=(DOC_PATH.name, WINDOWS_PATH.name), flag="--out")
#: (controller, study folder name), in the leaderboard's order.
STUDIES: tuple[tuple[str, str], ...] = (("acnfc-fuzzy", "fuzzy-equal"), ("acnfc-pd", "pd-equal"), ("pid", "pid-equal"),
                                        ("geometric", "geometric-equal"), ("mpc", "mpc-equal-compiled"), ("l1", "l1-equal"),
                                        ("indi", "indi-equal"))
#: Studies run in more than one session: timing.json holds the last session's CPU and wall time only.
SESSIONS: dict[str, str] = {
    "l1-equal": "flown in the interpreted loop, before the fixed-gain baselines flew the compiled one; re-run on the compiled loop for "
                "its time only (docs/speed.md), the same command took 341 CPU s (2.8 min on 2 free cores), and its "
                "search went elsewhere (two CMA-ES workers on one storage are not deterministic: their trials "
                "interleave as the scheduler lets them), so the shipped `controllers/l1-tuned.toml` stays this "
                "study's best point",
}
#: The tuned critics' goal: on 60 s held-out flights, RMSE(last 20 s) <= 1.5 x RMSE(10-30 s).
WINDOW_GOAL = 1.5
EARLY, LATE = (10.0, 30.0), (40.0, 60.0)
#: Fixed-gain textbook designs flown on the same windows (their shipped designs complete every validation flight):
#: a ratio above the goal that they share is the flight's (its wind grows stronger late), not a schedule's.
FIXED_GAIN: tuple[str, ...] = ("mpc", "indi")
#: Where windows.json keeps the fixed-gain designs' windows, beside the critics'.
FIXED_GAIN_KEY = "fixed-gain"


def _validation(folder: Path) -> dict[str, list[dict]]:
    from sims.experiments.tuning.study import read_validation

    return read_validation(folder)


def _mean_and_diverged(rows: list[dict]) -> tuple[float, int, int]:
    done = [r["rmse_3d"] for r in rows if not r["diverged"]]
    return (float(np.mean(done)) if done else math.nan), sum(r["diverged"] for r in rows), len(rows)


def window_ratios(critic: str, folder: Path, *, say=print) -> list[dict]:
    """Each validation flight of the study in ``folder`` flown with its tuned critic (``critic.toml``):
    label, RMSE of seconds 10-30 and 40-60 (m), and their ratio (NaN where the flight diverged first)."""
    from acnfc.critics import Critic
    from sims.config.tree import ACNFCController
    from sims.experiments.tuning.study import preset

    controller = ACNFCController(Critic(critic), preset(), critic_params=str(folder / "critic.toml"))
    return _windows(lambda flight: controller, folder, critic, say)


def reference_window_ratios(flyer: str, folder: Path, *, say=print) -> list[dict]:
    """``window_ratios`` for a fixed-gain design (``FIXED_GAIN``: no learning, no schedule, nothing that knows the
    training horizon) on the same validation flights: what the wind and the path alone do to the ratio."""
    from sims.experiments.scenarios import controller_of

    return _windows(lambda flight: controller_of(flyer, flight.config.controller), folder, flyer, say)


def _windows(controller_of_flight, folder: Path, name: str, say) -> list[dict]:
    from dataclasses import replace

    from sims.experiments.tuning.report_facts import read_definition
    from sims.flight.metrics import window_rmse_3d
    from sims.flight.run import run_flight

    flights = read_definition(folder).split.validation.flights()
    out = []
    for i, flight in enumerate(flights):
        result = run_flight(replace(flight.config, controller=controller_of_flight(flight)))
        early, late = window_rmse_3d(result, *EARLY), window_rmse_3d(result, *LATE)
        out.append({"label": flight.label, "early_m": early, "late_m": late, "ratio": late / early})
        if (i + 1) % 16 == 0 or i + 1 == len(flights):
            say(f"{name}: {i + 1}/{len(flights)} validation flights re-flown")
    return out


def _fmt(value: float, digits: int = 4) -> str:
    return "-" if not math.isfinite(value) else f"{value:.{digits}f}"


def markdown(studies: Sequence[tuple[str, Path]], windows: dict[str, list[dict]] | None) -> str:
    rows, missing = [], []
    for controller, folder in studies:
        if not (folder / "timing.json").exists():
            missing.append(f"{controller} ({folder.name})")
            continue
        timing = json.loads((folder / "timing.json").read_text(encoding="utf-8"))
        definition = json.loads((folder / "definition.json").read_text(encoding="utf-8"))
        validation = _validation(folder)
        shipped, tuned = _mean_and_diverged(validation["paper"]), _mean_and_diverged(validation["tuned"])
        t = timing["timing"]
        rows.append([controller, f"`{folder.relative_to(ROOT)}`", len(definition["space"]),
                     f"{timing['finished_trials']}", f"{t['optimize_cpu_s']:.0f}", f"{t['optimize_wall_s'] / 60:.1f}",
                     f"{t['optimize_cpu_s'] / 60 / t['jobs']:.1f}",
                     f"{_fmt(timing['paper_value_m'])} -> {_fmt(timing['best_value_m'])}",
                     f"{_fmt(shipped[0])} ({shipped[1]}/{shipped[2]} d)", f"{_fmt(tuned[0])} ({tuned[1]}/{tuned[2]} d)"])
    lines = ["# Every controller tuned with equal effort", "",
             "<!-- Generated by `python -m sims.experiments.tuning.effort` from the committed studies; a test checks "
             "the page is current. -->", "",
             "Each controller's design was searched by the same study: `python -m sims.tune --controller NAME --split "
             "equal-effort --sampler cmaes --trials 300 --jobs 2` (the ACNFC's critics with `--space gains`, their "
             "Table 3-7 gains and learning rates with the flight preset's dead-zone and leakage). CMA-ES starts at "
             "the shipped design (the paper's critic in the flight preset, its x/y learning rates switching at "
             "T/4 and T/2 of the 20 s horizon T rather than Table 7's 10 s and 20 s: the space keeps the last rate "
             "flown for at least T/2, acnfc/tuning.py; each baseline's textbook design, "
             "[acnfc/baselines/designs.py](../acnfc/baselines/designs.py)), whose score is the first trial's. The "
             "objective is the mean 3-D RMSE over the 27 training flights of 20 s (spiral, circle and figure-eight "
             "from rest x nominal, +15 % mass with a 10 ms rotor lag, and light gusts with one period of delay and "
             "half the sensor noise x 3 seeds); a divergence costs more than any completed flight. The best trial "
             "is the tuned file (`controllers/<law>-tuned.toml`, `critics/<critic>-tuned.toml`), flown by the "
             "`<law>-tuned` and `acnfc-<critic>-tuned` rows of the benchmark. Validation: 64 flights of 60 s, three "
             "times the training horizon (a helix and a waypoint path x a mass-inertia spread, cross-wind with "
             "moderate gusts, a 20 ms rotor lag with gusts, two periods of delay with noise x seeds 801-808), "
             "flown once per study after it ended and never by the sampler.", "",
             "CPU time is the optimisation's (the workers' user + system seconds, validation excluded); the machine "
             "also ran other jobs (load 2-10), so the wall time is longer than the CPU time over the two workers, "
             "which is what two free cores would take.", "",
             *table(["controller", "study", "dimensions", "finished trials", "CPU (s)", "wall (min)",
                     "on 2 free cores (min)", "training objective (m): shipped -> tuned",
                     "validation 60 s, shipped: mean 3-D RMSE (m) (diverged)", "tuned"], rows)]
    lines += [f"\n`{name}` was {note}." for name, note in SESSIONS.items()
              if any(folder.name == name for _, folder in studies)]
    if missing:
        lines += ["", "Not run to its budget in this release: " + ", ".join(missing) + " (no tuned file; its "
                  "benchmark row is missing from the defaults until there is one)."]
    lines += ["", "A tuned fixed-gain design that diverges on validation flights the shipped design completes was "
                  "made faster than its delay and lag margins allow: the training flights carry one period of delay "
                  "and a 10 ms lag, the validation flights two periods and 20 ms. The benchmark's tuned rows fly "
                  "these files as they are: tuning is what the budget bought, on the training flights alone."]
    if windows:
        critics = {k: v for k, v in windows.items() if k != FIXED_GAIN_KEY}
        fixed = windows.get(FIXED_GAIN_KEY, {})
        lines += ["", "## Do the tuned critics keep tracking after the training horizon?", "",
                  f"Each tuned critic flown again on the 64 validation flights of 60 s: the 3-D RMSE of the last 20 s "
                  f"(40-60 s) over that of seconds 10-30, per flight. Goal: at most {WINDOW_GOAL:g}."
                  + (f" Beside them, the same flights flown by the fixed-gain textbook designs "
                     f"{', '.join(f'`{name}`' for name in fixed)} (no learning, no schedule: nothing that knows the "
                     f"training horizon), so that a ratio the path and the wind give every controller is told from "
                     f"one a critic's schedule gives." if fixed else ""), ""]
        named = [*((f"acnfc-{c}-tuned", f) for c, f in critics.items()), *fixed.items()]
        rows = []
        for name, flights in named:
            ratios = np.array([f["ratio"] for f in flights if math.isfinite(f["ratio"])])
            worst = max(flights, key=lambda f: f["ratio"] if math.isfinite(f["ratio"]) else math.inf)
            rows.append([name, len(ratios), _fmt(float(np.median(ratios)), 2),
                         _fmt(float(np.max(ratios)), 2), worst["label"],
                         f"{int(np.sum(ratios <= WINDOW_GOAL))} of {len(flights)}",
                         _fmt(float(np.median([f['early_m'] for f in flights])), 4),
                         _fmt(float(np.median([f['late_m'] for f in flights])), 4)])
        lines += table(["controller", "flights", "median ratio", "worst ratio", "worst flight", f"ratio <= {WINDOW_GOAL:g}",
                        "median RMSE 10-30 s (m)", "median RMSE 40-60 s (m)"], rows)
        over = sorted({f["label"] for flights in critics.values() for f in flights
                       if not f["ratio"] <= WINDOW_GOAL}, key=str)
        if over and fixed:
            by_label = {name: {f["label"]: f["ratio"] for f in flights} for name, flights in named}
            shared = [label for label in over if all(not by_label[name][label] <= WINDOW_GOAL for name in fixed)]
            lines += ["", f"The flights on which a tuned critic's ratio exceeds {WINDOW_GOAL:g}, with every "
                          f"controller's ratio on them:", "",
                      *table(["flight", *by_label], [[label, *(_fmt(by_label[name][label], 2) for name in by_label)]
                                                    for label in over]),
                      "", f"On {len(shared)} of these {len(over)} flights every fixed-gain design's ratio exceeds "
                          f"{WINDOW_GOAL:g} too" + (": on them the late window is harder for every controller, not for the "
                                                    "critics alone." if len(shared) == len(over) else ".")]
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sims.experiments.tuning.effort", description=__doc__.split("\n\n")[0])
    parser.add_argument("--studies", type=Path, default=ROOT / "studies", help="folder of the <name>-equal studies")
    parser.add_argument("--out", type=Path, default=DOC_PATH, help="the page to write (default docs/tuning-equal-effort.md)")
    parser.add_argument("--no-windows", action="store_true",
                        help="do not re-fly the tuned critics' validation flights (nor the fixed-gain designs' beside them): the "
                             "window table comes from docs/tuning-equal-effort/windows.json, as last flown")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace an existing --out this command did not write (its own are replaced anyway)")
    args = parser.parse_args(argv)
    defaults = (DOC_PATH.parent, WINDOWS_PATH.parent)
    try:  # before anything is flown: nothing replaced that is not this command's
        check_generated(EFFORT_OUTPUTS, args.out.parent, [args.out.name], overwrite=args.overwrite,
                        default_folders=defaults)
        if not args.no_windows:
            check_generated(EFFORT_OUTPUTS, WINDOWS_PATH.parent, [WINDOWS_PATH.name], overwrite=args.overwrite,
                            default_folders=defaults, flag="the window ratios")
    except OutputRefused as error:
        parser.exit(2, f"{parser.prog}: error: {error}\n")
    if not args.out.parent.is_dir():
        parser.exit(2, f"{parser.prog}: error: --out {args.out}: folder {args.out.parent} does not exist\n")
    studies = [(controller, args.studies / name) for controller, name in STUDIES]
    if args.no_windows:
        windows = json.loads(WINDOWS_PATH.read_text(encoding="utf-8")) if WINDOWS_PATH.exists() else None
    else:
        windows = {}
        say = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
        for controller, folder in studies[:2]:
            if (folder / "critic.toml").exists():
                windows[controller.removeprefix("acnfc-")] = window_ratios(controller.removeprefix("acnfc-"), folder,
                                                                           say=say)
        if windows:  # the same validation flights (every study's split is one: test_equal_effort)
            folder = next(folder for _, folder in studies[:2] if (folder / "critic.toml").exists())
            windows[FIXED_GAIN_KEY] = {flyer: reference_window_ratios(flyer, folder, say=say) for flyer in FIXED_GAIN}
        WINDOWS_PATH.parent.mkdir(parents=True, exist_ok=True)
        WINDOWS_PATH.write_text(json.dumps(windows, indent=1) + "\n", encoding="utf-8")
    args.out.write_text(markdown(studies, windows), encoding="utf-8")
    record_generated(EFFORT_OUTPUTS, args.out.parent, [args.out.name], default_folders=defaults)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
