"""Systematic design of a controller: an Optuna study over the ACNFC's critic (Tables 3-7) or a baseline's design.

    python -m sims.tune                                   # fuzzy critic, TPE, 200 trials, studies/fuzzy-tpe/
    python -m sims.tune --critic pd                       # the PD critic's gains, same budget and split
    python -m sims.tune --controller geometric --sampler cmaes --split equal-effort --trials 300
                                                          # a baseline's design (poles), same flights and objective
    python -m sims.tune --sampler cmaes --jobs 2          # CMA-ES from the paper's critic, two workers
    python -m sims.tune --resume                          # continue after Ctrl-C or a killed run
    python -m sims.tune --storage postgresql://host/db    # any Optuna RDB URL: several machines, one study
    python -m sims.tune --quick                           # a few trials of short flights (seconds)

Writes into the study folder: ``definition.json`` (critic, sampler, budget, preset, and the split by name
and the digest of its flights: ``--resume`` refuses a split the code has changed since), ``study.db`` (the
SQLite storage, unless ``--storage``), ``critic.toml`` (the best trial's critic with its provenance: fly it
with ``--critic-params``; a baseline's study writes ``controller.toml``, its design: fly it with ``--controller LAW
--design FILE``), ``trials.parquet`` (every trial: number, state, value, parameters, user
attributes, intermediate values; what a report reads where the storage is not kept), ``validation.parquet``
(the validation flights of the tuned and the paper's critic) and ``timing.json``. ``python -m
sims.experiments.tuning.report`` builds docs/tuning.md from a fuzzy and a PD study.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Sequence

import optuna

from acnfc.critics import Critic
from acnfc.tuning import SPACES
from sims.cli.common import (ArgumentParser, check_output_folder, check_storage, engine_jobs, engine_seeds, flag_given,
                             float_in, int_in, interrupted_line, stop_if_interrupted)
from sims.experiments import interrupts
from sims.output.progress import CountProgress
from sims.experiments.tuning.flights import SPLITS
from sims.experiments.tuning.study import (TRIALS_TABLE, TUNABLE, TUNE_OUTPUTS, Progress, Sampler,
                                           StudyDefinition, export_best, export_trials, finished_trials, open_study,
                                           optimize, preset_name, result_file_name, shown_storage, validate,
                                           write_definition, write_validation)
from sims.output.policy import OutputRefused, check_writable, record

__all__ = ["MAX_SAMPLER_SEED", "main", "parse_args", "run"]

PROG = "python -m sims.tune"
#: Largest --seed: Optuna's samplers seed numpy with 32 bits, and worker k uses seed + k.
MAX_SAMPLER_SEED = 2**32 - 1 - 256


def _cpu_seconds() -> float:
    """User + system CPU seconds of this process and of its children that have ended (the workers)."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime

def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0],
                            formatter_class=argparse.RawDescriptionHelpFormatter,
                            epilog="Exit status: 0 done, 2 bad arguments (nothing written), 130 interrupted "
                                   "(finished trials kept: rerun with --resume).")
    parser.add_argument("--controller", choices=TUNABLE, default=None,
                        help="what to tune: the ACNFC with fuzzy or PD critics (as --critic), or a baseline "
                             "law's design (acnfc/baselines/designs.py: poles and bandwidths for pid, geometric "
                             "and indi, Bryson maxima, horizon and model for mpc, adaptation poles and filters "
                             "for l1); every one with the same objective, sampler and flights, started at its "
                             "shipped design (default: acnfc-CRITIC)")
    parser.add_argument("--critic", choices=[c.value for c in Critic], default=Critic.FUZZY.value,
                        help="the critic to tune: fuzzy (Tables 4-7) or pd (Tables 3 and 7)")
    parser.add_argument("--sampler", choices=[s.value for s in Sampler], default=Sampler.TPE.value,
                        help="Optuna sampler: multivariate TPE or CMA-ES started at the shipped design (the paper's critic)")
    parser.add_argument("--trials", type=engine_seeds, default=None, metavar="N",
                        help="budget of finished (complete or pruned) trials (default 200, --quick 4); with "
                             "--resume, a larger number extends the study, a smaller one is refused (budgets only "
                             "grow)")
    parser.add_argument("--jobs", type=engine_jobs, default=1, metavar="N", help="local worker processes")
    parser.add_argument("--study", default=None, help="study name (default: CRITIC-SAMPLER, -quick with --quick)")
    parser.add_argument("--folder", type=Path, default=None, help="study folder (default: studies/NAME)")
    parser.add_argument("--storage", default=None,
                        help="Optuna RDB URL (default: sqlite:///FOLDER/study.db)")
    parser.add_argument("--resume", action="store_true",
                        help="continue an existing study to its budget, with its stored definition (critic, "
                             "sampler, split, space, seed); --trials may extend the budget")
    parser.add_argument("--split", choices=[n for n in SPLITS if n != "quick"], default="smooth-starts-fresh",
                        help="the training and validation flights (sims/experiments/tuning/flights.py; the committed pair "
                             "flies smooth-starts-601; docs/tuning.md has them all)")
    parser.add_argument("--space", choices=SPACES, default="full",
                        help="full: Tables 4-7 (40 fuzzy dimensions, 13 PD); scaling: the fuzzy critic's input "
                             "scaling factors (Table 4's centres, the shapes kept) and Table 7, 13 dimensions as "
                             "the PD critic's; slopes: the fuzzy critic's slopes at zero error over the PD "
                             "critic's k1, k2 range, where its r saturates, and Table 7, 16 dimensions; gains: the "
                             "same without the saturation, the PD space's 13 exactly (for PD every space is the "
                             "same 13)")
    parser.add_argument("--critic-only", action="store_true",
                        help="search the critic's tables alone, the flight preset's dead-zone and leakage fixed "
                             "(default: searched with them)")
    parser.add_argument("--quick", action="store_true", help="a few trials of 2 s flights (for tests)")
    parser.add_argument("--seed", type=int_in(0, MAX_SAMPLER_SEED, "numpy's 32-bit seeds, worker k uses seed + k"),
                        default=0, metavar="N", help="sampler seed (worker k uses seed + k)")
    parser.add_argument("--heartbeat", type=float_in(0.0, 3600.0, "a silent worker is failed after 3x this"),
                        default=10.0, metavar="SECONDS",
                        help="s between a running trial's heartbeats; silent for 3x that: failed and re-queued")
    parser.add_argument("--no-validate", action="store_true", help="skip flying the validation set at the end")
    parser.add_argument("--no-progress", action="store_true",
                        help="no progress (default: a bar on a terminal, else a line on stdout per 10 %% of the "
                             "trials and every 30 s)")
    args = parser.parse_args(argv)
    given = list(sys.argv[1:] if argv is None else argv)
    if args.controller is None:
        args.controller = f"acnfc-{args.critic}"
    elif args.controller.startswith("acnfc-"):
        if flag_given(given, "--critic") and args.controller != f"acnfc-{args.critic}":
            parser.error(f"--controller {args.controller} and --critic {args.critic} disagree; pass one of them")
        args.critic = args.controller.removeprefix("acnfc-")
    else:
        for flag in ("--critic", "--space", "--critic-only"):
            if flag_given(given, flag):
                parser.error(f"{flag} is a choice of the ACNFC's critics; the {args.controller} controller has one "
                             f"design space (acnfc/baselines/designs.py)")
    name, folder = _study_of(args)
    try:  # before anything is written: the name as the study definition checks it, a folder we can write
        StudyDefinition(name=name)
    except ValueError as error:
        parser.error(str(error))
    # The output policy (sims.output.policy): a folder holding a study's files is refused to a new study, and
    # --resume needs one there, except with --storage: its study is continued from any folder (a worker on
    # another machine has one of its own, a second worker here shares this one), the storage says what to resume.
    if args.storage is not None and args.resume:
        try:
            check_writable(TUNE_OUTPUTS, folder)
        except OutputRefused as error:
            parser.error(str(error))
    else:
        check_output_folder(parser, TUNE_OUTPUTS, folder, resume=args.resume)
    check_storage(parser, args.storage)
    return args


def _study_of(args: argparse.Namespace) -> tuple[str, Path]:
    """The study's name (default CRITIC-SAMPLER or LAW-SAMPLER, -quick with --quick) and folder (default
    studies/NAME)."""
    tuned = args.critic if args.controller.startswith("acnfc-") else args.controller
    name = args.study or f"{tuned}-{args.sampler}" + ("-quick" if args.quick else "")
    return name, args.folder or Path("studies") / name


def _refuse(message: str) -> None:
    """A user's mistake found after parsing: one line and exit status 2, as the parser's own errors."""
    print(f"python -m sims.tune: error: {message}", file=sys.stderr)
    raise SystemExit(2)


def main(argv: Sequence[str] | None = None) -> dict:
    """Run (or resume) one study, export the best critic and fly the validation set; returns the summary."""
    args = parse_args(argv)
    # Optuna's INFO lines (a study created, each trial's value) would interleave with the progress lines; the
    # trials are in the storage and trials.parquet. Its warnings stay.
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    critic, sampler = Critic(args.critic), Sampler(args.sampler)
    name, folder = _study_of(args)
    url = args.storage or f"sqlite:///{folder / 'study.db'}"
    shown = shown_storage(url)  # without its password, if it has one
    definition_path = folder / "definition.json"
    requested = StudyDefinition(name=name, critic=critic, sampler=sampler,
                                trials=args.trials or (4 if args.quick else 200), seed=args.seed, quick=args.quick,
                                heartbeat_s=args.heartbeat, pruner_startup_trials=2 if args.quick else 10,
                                split_name=args.split, learning_options=not args.critic_only,
                                space_name=args.space, controller=args.controller)
    existing = None
    if args.storage is not None or (folder / "study.db").exists():  # the default SQLite file: only if it exists
        try:
            existing = optuna.load_study(study_name=name, storage=url)
        except KeyError:
            pass
    if existing is not None and existing.get_trials(deepcopy=False) and not args.resume:
        _refuse(f"study {name!r} already has {len(existing.get_trials(deepcopy=False))} trials in {shown}; "
                f"pass --resume to continue it, or --study NEW for a new one")
    if args.resume:
        if existing is None:
            _refuse(f"--resume: no study {name!r} in {shown}; start it first (without --resume) on one machine")
        stored = existing.user_attrs.get("definition")
        if stored is None and definition_path.exists():
            stored = json.loads(definition_path.read_text())
        if stored is None:
            _refuse(f"--resume: study {name!r} has no stored definition")
        try:
            definition = StudyDefinition.from_json(stored)
            definition.check_space(stored.get("space"))
        except ValueError as error:  # a split or space changed since the study was defined, or a bad field
            _refuse(f"--resume: {error}")
        except (KeyError, TypeError) as error:
            _refuse(f"--resume: study {name!r}: its stored definition is not a study definition ({error!r})")
        given = list(sys.argv[1:] if argv is None else argv)
        for flag, field in (("--controller", "controller"), ("--critic", "critic"), ("--sampler", "sampler"), ("--split", "split_name"),
                            ("--seed", "seed"), ("--critic-only", "learning_options"), ("--space", "space_name")):
            if (flag_given(given, flag)
                    and getattr(definition, field) != getattr(requested, field)):
                stored_value = getattr(definition, field)
                _refuse(f"--resume: study {name!r} was defined with {field} = "
                        f"{getattr(stored_value, 'value', stored_value)}; {flag} cannot change it (drop {flag}, or "
                        f"pass --study NEW for a new study)")
        # The budget as last grown: the study's record (kept in the storage, which every worker reads) or, for a
        # study an earlier release extended, the folder's definition.json.
        budget = definition.trials
        if definition_path.exists():
            try:
                budget = max(budget, int(json.loads(definition_path.read_text()).get("trials", budget)))
            except (ValueError, TypeError, AttributeError):
                pass
        definition = StudyDefinition(**{**asdict(definition), "trials": budget})
        if args.trials is not None:
            # Budgets only grow (sims.output.policy): a study's budget is part of its definition, and one lowered
            # on resume would no longer say what the study set out to do.
            if args.trials < budget:
                _refuse(f"--resume: study {name!r} has a budget of {budget} trials; --trials {args.trials} "
                        f"cannot lower it (budgets only grow: drop --trials, or pass {budget} or more)")
            if args.trials > budget:
                definition = StudyDefinition(**{**asdict(definition), "trials": args.trials})
                stored["trials"] = args.trials  # the study's own record grows with it
                existing.set_user_attr("definition", stored)
    else:
        definition = requested
    stop_if_interrupted(PROG)
    folder.mkdir(parents=True, exist_ok=True)
    write_definition(definition, folder)
    record(TUNE_OUTPUTS, folder)

    bar = CountProgress("tune", quiet=args.no_progress, unit="trials")
    lost_workers: list[int] = []

    def on_progress(p: Progress) -> None:
        lost_workers[:] = p.lost_workers
        bar.update(p.finished, definition.trials,
                   {"best": f"{p.best:.4f} m" if p.best is not None else "-", "pruned": str(p.pruned)})

    began, cpu_began = time.perf_counter(), _cpu_seconds()
    with interrupts.guard():
        try:
            study = optimize(definition, url, jobs=args.jobs, on_progress=on_progress, joined=args.resume)
            interrupts.check()
        except KeyboardInterrupt as stop:
            bar.close()
            study = open_study(definition, url)
            given = list(sys.argv[1:] if argv is None else argv)
            print(interrupted_line(PROG, stop, f"{len(finished_trials(study))} finished trials are saved in {shown}",
                                   given), file=sys.stderr)
            raise SystemExit(interrupts.EXIT_STATUS) from None
        except RuntimeError as error:  # workers died before the budget was reached
            bar.close()
            print(f"{PROG}: error: {error}", file=sys.stderr)
            raise SystemExit(1) from None
        finally:
            bar.close()
    if lost_workers:
        print(f"{PROG}: {len(lost_workers)} worker(s) died (exit status {', '.join(map(str, lost_workers))}); the "
              f"others finished the study; the trial each was flying is not counted (failed once its heartbeat fell "
              f"silent, its parameters queued again)",
              file=sys.stderr)
    optimize_s = time.perf_counter() - began
    # CPU seconds of this process and its finished workers: the figure that does not depend on what else
    # the machine runs (wall time does), i.e. the wall time on as many free cores as workers.
    optimize_cpu_s = _cpu_seconds() - cpu_began

    result_file = folder / result_file_name(definition)
    params = export_best(study, definition, url, result_file)
    export_trials(study, folder / TRIALS_TABLE)
    trials = study.get_trials(deepcopy=False)
    walls = [t.user_attrs.get("wall_s", 0.0) for t in trials if "wall_s" in t.user_attrs]
    flight_walls = [t.user_attrs.get("flight_wall_s", 0.0) for t in trials if "flight_wall_s" in t.user_attrs]
    summary: dict = {
        "study": name, "storage": shown, "controller": definition.controller, "sampler": definition.sampler.value,
        "preset": preset_name() if definition.law is None else "design", "finished_trials": len(finished_trials(study)), "best_trial": study.best_trial.number,
        "best_value_m": study.best_value, "paper_value_m": _paper_value(study),
        "timing": {"optimize_wall_s": optimize_s, "optimize_cpu_s": optimize_cpu_s, "jobs": args.jobs,
                   "trials_timed": len(walls),
                   "trial_wall_s_sum": sum(walls), "complete_trial_flight_wall_s_sum": sum(flight_walls),
                   "trial_wall_s_mean": sum(walls) / len(walls) if walls else None},
    }
    if not args.no_validate:
        began = time.perf_counter()
        try:
            with interrupts.guard(), interrupts.interruptible():
                scores = validate(definition, params)
        except KeyboardInterrupt as stop:
            print(f"{PROG}: interrupted ({interrupts.signal_name(stop)}) while flying the validation set; the study "
                  f"is finished and {folder / 'critic.toml'} written; fly the validation set with: "
                  f"{interrupts.resume_command(PROG, list(sys.argv[1:] if argv is None else argv))}",
                  file=sys.stderr)
            raise SystemExit(interrupts.EXIT_STATUS) from None
        summary["timing"]["validation_wall_s"] = time.perf_counter() - began
        write_validation(folder, scores)
        for which, values in scores.items():
            done = [s.rmse_3d for s in values if not s.diverged]
            summary[f"validation_{which}"] = {
                "mean_rmse_3d_m": sum(done) / len(done) if done else None,
                "diverged": sum(s.diverged for s in values), "flights": len(values)}
    (folder / "timing.json").write_text(json.dumps(summary, indent=1) + "\n", encoding="utf-8")
    record(TUNE_OUTPUTS, folder)
    print(json.dumps(summary, indent=1))
    # The JSON above is for scripts (and timing.json); a person reading the end of the output wants the file.
    if definition.law is None:
        print(f"wrote {result_file} (fly it with --critic-params {result_file})")
    else:
        print(f"wrote {result_file} (fly it with --controller {definition.law} --design {result_file})")
    return summary


def _paper_value(study: optuna.Study) -> float | None:
    for t in study.get_trials(deepcopy=False):
        if t.user_attrs.get("paper") and t.value is not None:
            return float(t.value)
    return None


def run() -> None:
    """Console entry point."""
    main()


if __name__ == "__main__":
    main()
