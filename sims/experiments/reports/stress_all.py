"""Every effect's breaking points, side by side: the table and figures of docs/stress.md.

Run:  nice -n 10 python -m sims.experiments.reports.stress_all --out stress [--resume] [--jobs 2] [--images docs/images]

Runs ``python -m sims.stress --effect E --out OUT/E`` (the library call behind it, defaults: every
controller, the circle, 10 seeds, 10 s flights, each effect's default resolution) for the seven effects in
turn, then prints one Markdown table (controllers x effects) built from the seven ``breaking_points.json``
files and copies each ``success_rate.png`` to ``IMAGES/stress-E.png``. With ``--resume`` a finished effect
replays its journals (no flight is flown again) and an interrupted one continues.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

from sims.config.markdown import table
from sims.experiments.stress import EFFECTS, StressSpec, check_folder, load_points, run_stress
from sims.output.policy import CommandOutputs, OutputRefused, check_generated, record_generated

_DOCS = Path(__file__).resolve().parents[3] / "docs"
#: The figures copied into ``--images`` (docs/images/ for the committed page, where they are this command's own);
#: each effect's folder under ``--out`` is a stress test's (``STRESS_OUTPUTS``).
IMAGES_OUTPUTS = CommandOutputs("sims.experiments.reports.stress_all", "stress figure copies",
                                patterns=(r"stress-[a-z0-9_-]+\.png",), flag="--images")


def combined_table(out: Path, effects: list[str]) -> str:
    points = {effect: load_points(out / effect) for effect in effects}
    flyers = list(dict.fromkeys(flyer for effect in effects for flyer, _ in points[effect]))
    trajectories = list(dict.fromkeys(t for effect in effects for _, t in points[effect]))
    head = []
    for effect in effects:
        e = EFFECTS[effect]
        unit = f" ({e.unit})" if e.unit and e.unit != "x" else (" (x)" if e.unit == "x" else "")
        head.append(f"{effect}{unit}")
    lines = []
    for trajectory in trajectories:
        rows = []
        for flyer in flyers:
            cells = []
            for effect in effects:
                passed, failed = points[effect].get((flyer, trajectory), (None, None))
                if passed is None:
                    cells.append(f"fails at {failed:.6g}" if failed is not None else "-")
                elif failed is None:
                    cells.append(f">= {passed:.6g}")
                else:
                    cells.append(f"{passed:.6g}")
            rows.append([flyer, *cells])
        lines += [*table([f"{trajectory}: controller", *head], rows), ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m sims.experiments.reports.stress_all", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("stress"))
    parser.add_argument("--resume", action="store_true")
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--images", type=Path, default=None, help="copy the figures here as stress-EFFECT.png")
    parser.add_argument("--effects", default=",".join(EFFECTS))
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the stress tests' files in --out/EFFECT and copies in --images it did not write")
    args = parser.parse_args(argv)
    effects = [e.strip() for e in args.effects.split(",") if e.strip()]
    unknown = [e for e in effects if e not in EFFECTS]
    if unknown:
        parser.exit(2, f"{parser.prog}: error: --effects: unknown {', '.join(unknown)}; effects: {', '.join(EFFECTS)}\n")
    try:  # every folder and copy checked before the first flight (sims.output.policy)
        for effect in effects:
            check_folder(args.out / effect, StressSpec(effect), resume=args.resume, overwrite=args.overwrite)
        if args.images is not None:
            check_generated(IMAGES_OUTPUTS, args.images, [f"stress-{e}.png" for e in effects],
                            overwrite=args.overwrite, default_folders=(_DOCS / "images",), flag="--images")
    except OutputRefused as error:
        parser.exit(2, f"{parser.prog}: error: {error}\n")
    for effect in effects:
        began = time.perf_counter()
        result = run_stress(StressSpec(effect), args.out / effect, jobs=args.jobs, resume=args.resume,
                            overwrite=args.overwrite,
                            progress=lambda text: print(f"{effect}: {text}", file=sys.stderr, flush=True))
        print(f"{effect}: {result.rounds} rounds, {len(result.rows)} flights ({result.flown} flown now), "
              f"{time.perf_counter() - began:.0f} s", file=sys.stderr)
        if args.images is not None:
            args.images.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(args.out / effect / "success_rate.png", args.images / f"stress-{effect}.png")
            record_generated(IMAGES_OUTPUTS, args.images, [f"stress-{effect}.png"], default_folders=(_DOCS / "images",))
    print(combined_table(args.out, effects))


if __name__ == "__main__":
    main()
