"""``python -m sims.reproduce fit``: search the readings of the paper for the one closest to Tables 8-10.

    python -m sims.reproduce fit --trials 300 --jobs 1          # studies/fit-text-tpe/
    python -m sims.reproduce fit --space stretch                # with the two weakly-justified scale factors
    python -m sims.reproduce fit --resume --trials 600          # continue (or extend) after Ctrl-C or a kill
    python -m sims.reproduce fit-report --folder studies/fit-text-tpe   # docs/reproduction-fit.md from it

Each trial is one reading (``sims.experiments.fit.space``: every choice the text leaves open, one value each,
the same for all four cases) flown in the paper's four cases (PD and fuzzy critics, nominal and disturbed) and
scored by its distance to Tables 8-10 (``sims.experiments.fit.objective``). Writes into the study folder:
``definition.json`` (the space, objective, sampler, budget; ``--resume`` refuses a study of another space),
``study.db`` (the SQLite storage, unless ``--storage``), ``trials.parquet`` (every trial, for the page) and
``timing.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Sequence

from sims.cli.common import (ArgumentParser, check_storage, check_writable_folder, engine_jobs, engine_seeds,
                             flag_given, int_in, interrupted_line, stop_if_interrupted)

__all__ = ["main", "main_report"]

_PROG = "python -m sims.reproduce fit"
#: Largest --seed: Optuna's samplers seed numpy with 32 bits, and worker k of session s adds 1009 k + 100003 s.
MAX_SEED = 2**32 - 1 - 10**7


def _parser() -> ArgumentParser:
    from sims.experiments.fit.space import SPACES

    parser = ArgumentParser(prog=_PROG, description=__doc__.split("\n\n")[0].replace("``", ""),
                            formatter_class=argparse.RawDescriptionHelpFormatter,
                            epilog="Exit status: 0 done, 2 bad arguments (nothing written), 130 interrupted "
                                   "(finished trials kept: rerun with --resume).")
    parser.add_argument("--space", choices=SPACES, default="text",
                        help="text: the choices the paper's text leaves open (docs/reproduction-fit.md lists "
                             "them); stretch: those plus Table 7 and the fuzzy critics' r on other scales")
    parser.add_argument("--sampler", choices=["tpe", "random"], default="tpe",
                        help="Optuna sampler: multivariate TPE, or independent random draws")
    parser.add_argument("--trials", type=engine_seeds, default=None, metavar="N",
                        help="budget of finished readings (default 300); with --resume a larger number extends it")
    parser.add_argument("--jobs", type=engine_jobs, default=1, metavar="N", help="worker processes (default 1)")
    parser.add_argument("--study", default=None, help="study name (default fit-SPACE-SAMPLER)")
    parser.add_argument("--folder", type=Path, default=None, help="study folder (default studies/NAME)")
    parser.add_argument("--storage", default=None, help="Optuna RDB URL (default sqlite:///FOLDER/study.db)")
    parser.add_argument("--resume", action="store_true",
                        help="continue an existing study to its budget with its stored definition")
    parser.add_argument("--seed", type=int_in(0, MAX_SEED, "numpy's 32-bit seeds"), default=0, metavar="N",
                        help="sampler seed")
    parser.add_argument("--quiet", action="store_true", help="no progress (errors and the summary only)")
    return parser


def _refuse(message: str, prog: str = _PROG) -> None:
    """A user's mistake found after parsing: one line, exit status 2, nothing written."""
    print(f"{prog}: error: {message}", file=sys.stderr)
    raise SystemExit(2)


def main(argv: Sequence[str] | None = None) -> int:
    """Run (or resume) one fit study; returns 0 (the exit status)."""
    parser = _parser()
    args = parser.parse_args(argv)
    name = args.study or f"fit-{args.space}-{args.sampler}"
    folder = args.folder or Path("studies") / name
    from sims.experiments.fit.study import FitDefinition, FitSampler, SpaceMismatch

    try:
        requested = FitDefinition(name=name, space=args.space, sampler=FitSampler(args.sampler),
                                  trials=args.trials or 300, seed=args.seed)
        check_writable_folder(folder, what="--folder")
    except ValueError as error:
        parser.error(str(error))
    check_storage(parser, args.storage)
    url = args.storage or f"sqlite:///{folder / 'study.db'}"

    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    existing = None
    if args.storage is not None or (folder / "study.db").exists():  # the default file: only if it is there
        try:
            existing = optuna.load_study(study_name=name, storage=url)
        except KeyError:
            pass
    if existing is not None and existing.get_trials(deepcopy=False) and not args.resume:
        _refuse(f"study {name!r} already has {len(existing.get_trials(deepcopy=False))} trials in {url}; pass "
                f"--resume to continue it, or --study NEW for a new one")
    if args.resume:
        if existing is None:
            _refuse(f"--resume: no study {name!r} in {url}")
        stored = existing.user_attrs.get("definition")
        try:
            definition = FitDefinition.from_json(stored)
        except SpaceMismatch as error:
            _refuse(f"--resume: {error}")
        given = list(sys.argv[1:] if argv is None else argv)
        for flag, field in (("--space", "space"), ("--sampler", "sampler"), ("--seed", "seed")):
            if flag_given(given, flag) \
                    and getattr(definition, field) != getattr(requested, field):
                value = getattr(definition, field)
                _refuse(f"--resume: study {name!r} was defined with {field} = {getattr(value, 'value', value)}; "
                        f"{flag} cannot change it (drop {flag}, or pass --study NEW)")
        if args.trials is not None:
            from sims.experiments.tuning.study import finished_trials

            done = len(finished_trials(existing))
            if args.trials < done:
                _refuse(f"--resume: study {name!r} has {done} finished trials; --trials {args.trials} cannot lower "
                        f"its budget below them (drop --trials, or pass {done} or more)")
            definition = FitDefinition(name=definition.name, space=definition.space, sampler=definition.sampler,
                                       trials=args.trials, seed=definition.seed, heartbeat_s=definition.heartbeat_s)
    else:
        definition = requested

    stop_if_interrupted(_PROG)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "definition.json").write_text(json.dumps(definition.to_json(), indent=1) + "\n", encoding="utf-8")
    from sims.experiments.fit.study import optimize_fit
    from sims.experiments.tuning.study import TRIALS_TABLE, export_trials, finished_trials, shown_storage
    from sims.output.progress import RunProgress

    progress = RunProgress("fit", quiet=args.quiet, unit="readings", steps=20)
    seen: list[int | None] = [None]

    def on_progress(done: int, total: int, best: float | None) -> None:
        if seen[0] is None:  # the readings a resumed study holds already are not this run's: the rate leaves them out
            seen[0] = done - 1
        while seen[0] < done:  # one call per finished reading (the bar and the plain lines count calls)
            seen[0] += 1
            progress({"status": "ok"}, min(seen[0], total), total)

    began = time.perf_counter()
    from sims.experiments import interrupts
    from sims.experiments.fit.study import open_fit_study

    with interrupts.guard():
        try:
            study, lost = optimize_fit(definition, url, jobs=args.jobs, on_progress=on_progress)
            interrupts.check()
        except KeyboardInterrupt as stop:
            progress.close()
            done = len(finished_trials(open_fit_study(definition, url)))
            given = list(sys.argv[1:] if argv is None else argv)
            print(interrupted_line(_PROG, stop, f"{done} finished readings are saved in {shown_storage(url)}", given),
                  file=sys.stderr)
            return interrupts.EXIT_STATUS
        except RuntimeError as error:  # workers died before the budget was reached
            progress.close()
            print(f"{_PROG}: error: {error}", file=sys.stderr)
            return 1
        finally:
            progress.close()
    if lost:
        print(f"{_PROG}: {len(lost)} worker(s) died (exit status {', '.join(map(str, lost))}); the others finished "
              f"the study; the reading each was flying is not counted (failed once its heartbeat fell silent, and "
              f"flown again)", file=sys.stderr)
    wall = time.perf_counter() - began
    export_trials(study, folder / TRIALS_TABLE)
    trials = finished_trials(study)
    walls = [t.user_attrs["wall_s"] for t in trials if "wall_s" in t.user_attrs]
    best = study.best_trial
    summary = {"study": name, "storage": url, "space": definition.space, "sampler": definition.sampler.value,
               "finished_trials": len(trials), "best_trial": best.number, "best_value": best.value,
               "best_worst_ratio": _worst_ratio(best.user_attrs), "best_changes": best.user_attrs.get("changes"),
               "timing": {"this_run_wall_s": wall, "jobs": args.jobs, "trials_timed": len(walls),
                          "reading_wall_s_mean": sum(walls) / len(walls) if walls else None,
                          "reading_wall_s_sum": sum(walls)}}
    timing_path = folder / "timing.json"
    if timing_path.exists():  # a resumed run adds its wall time to the runs before it
        try:
            before = json.loads(timing_path.read_text(encoding="utf-8"))
            summary["timing"]["runs_wall_s"] = before.get("timing", {}).get("runs_wall_s", []) + [wall]
        except (OSError, ValueError):
            summary["timing"]["runs_wall_s"] = [wall]
    else:
        summary["timing"]["runs_wall_s"] = [wall]
    timing_path.write_text(json.dumps(summary, indent=1) + "\n", encoding="utf-8")
    print(json.dumps(summary, indent=1))
    print(f"wrote {folder / TRIALS_TABLE}; the page: python -m sims.reproduce fit-report --folder {folder}")
    return 0


def _worst_ratio(attrs: dict) -> float | None:
    import math

    ratios = attrs.get("log_ratios") or []
    if not ratios or any(v is None for v in ratios):
        return None
    return math.exp(max(abs(v) for v in ratios))


def main_report(argv: Sequence[str] | None = None) -> int:
    """``python -m sims.reproduce fit-report``: write docs/reproduction-fit.md (and its figure) from fit studies."""
    prog = "python -m sims.reproduce fit-report"
    parser = ArgumentParser(prog=prog, description="Write the page of the reading search (docs/reproduction-fit.md "
                                                   "and its figure) from fit studies' trials.parquet; re-flies the "
                                                   "best reading (one at a time from it, 30 disturbance seeds, "
                                                   "other spirals) in this process.")
    parser.add_argument("--folder", type=Path, action="append", default=None,
                        help="a fit study folder (repeatable; default: every studies/fit-*/ holding a trials table)")
    parser.add_argument("--out", type=Path, default=Path("docs/reproduction-fit.md"), help="the page to write")
    parser.add_argument("--seeds", type=int_in(1, 1000, "each seed flies four cases"), default=30,
                        help="disturbance seeds of the noise guard (default 30)")
    parser.add_argument("--no-guard", action="store_true", help="skip re-flying the best reading (seeds, spirals)")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace an existing page or figure this command did not write (its own, listed in the "
                             "folder's manifest or committed in docs/, are replaced anyway)")
    args = parser.parse_args(argv)
    from sims.experiments.fit.page import DEFAULT_FOLDERS, FIGURE, PAGE_OUTPUTS
    from sims.experiments.tuning.study import TRIALS_TABLE
    from sims.output.policy import OutputRefused, check_generated, record_generated

    written = [(args.out.parent, [args.out.name]), (args.out.parent / "images", [FIGURE])]
    try:  # before the guard flies anything: nothing replaced that is not this command's
        for folder, names in written:
            check_generated(PAGE_OUTPUTS, folder, names, overwrite=args.overwrite, default_folders=DEFAULT_FOLDERS)
    except OutputRefused as error:
        parser.error(str(error))

    folders = args.folder or sorted(p.parent for p in Path("studies").glob(f"fit-*/{TRIALS_TABLE}"))
    if not folders:
        parser.error("no studies/fit-*/ holds a trials table; run python -m sims.reproduce fit first, or pass --folder")
    for folder in folders:
        for needed in ("definition.json", TRIALS_TABLE):
            if not (folder / needed).is_file():
                parser.error(f"--folder {folder}: no {needed} (run python -m sims.reproduce fit there first)")
        try:
            from sims.experiments.fit.study import FitDefinition

            FitDefinition.from_json(json.loads((folder / "definition.json").read_text(encoding="utf-8")))
        except ValueError as error:
            parser.error(f"--folder {folder}: {error}")
    if args.out.parent and not args.out.parent.is_dir():
        parser.error(f"--out {args.out}: folder {args.out.parent} does not exist")
    from sims.experiments.fit.page import write_page

    write_page(folders, args.out, seeds=args.seeds, guard=not args.no_guard, quiet=args.quiet)
    for folder, names in written:
        record_generated(PAGE_OUTPUTS, folder, names, default_folders=DEFAULT_FOLDERS)
    print(f"wrote {args.out}")
    return 0
