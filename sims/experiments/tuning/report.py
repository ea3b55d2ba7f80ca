"""The tuning report: validation of the tuned critics against the hand-tuned ones and every baseline, figures.

    python -m sims.experiments.tuning.report --fuzzy studies/fuzzy-flight --pd studies/pd-flight --out docs/tuning.md

flies the validation set of the studies' split (never flown inside the objective) with the paper's and
the tuned fuzzy and PD critics and every baseline, stores one row per flight in
``<images>/validation.parquet`` (zstd Parquet; a former ``validation.json`` there is still read), and writes
the Markdown report from those rows (with ``--reuse`` the stored rows are read back instead of flown again:
the same table either way). Its figures are drawn from the studies alone (their trials: ``study.db``, or the
``trials.parquet`` that ``sims.tune`` exports; the tuned fuzzy critic's tables) into ``--figures`` (default:
the ``--images`` folder): a report on the same studies as another one, validated on other flights, points
``--figures`` at that report's folder and links its figures instead of storing copies.

This module flies and stores; the page is made in three parts: its facts (``report_facts``: every number and
judgement, from the rows and the study folders), its text (``report_markdown``: formatting only) and its figures
(``report_figures``). The rows' names and storage are ``report_rows``'.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import asdict, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Sequence

from acnfc.baselines import Baseline
from acnfc.critic_file import read_critic_file, write_critic_file
from acnfc.critics import Critic
from acnfc.tuning import CriticParameters, build
from sims.output.policy import CommandOutputs, OutputRefused, check_generated, record_generated
from sims.config.options import flatten
from sims.config.tree import BaselineController
from sims.experiments.execution import execute_in_order
from sims.experiments.tuning.flights import SPLITS, TrainingFlight
from sims.experiments.tuning.objective import controller_for, fly_candidate, fly_set, mean_cost
from sims.experiments.tuning.report_facts import (ped_anova_importances, pool_choice, read_definition, report_facts,
                                                  study_facts, study_trials)
from sims.experiments.tuning.report_figures import (FIGURE_AXES, HISTORY, IMPORTANCE, critic_figures, draw_history,
                                                    draw_importances, draw_mfs, draw_surfaces)
from sims.experiments.tuning.report_markdown import render
from sims.experiments.tuning.report_rows import (ABLATIONS, CONTROLLERS, POOLED, ROWS_TABLE, SWAPS, read_stored,
                                                 repeat_name, write_stored)
from sims.experiments.tuning.study import (TRIALS_TABLE, VALIDATION_TABLE, StudyDefinition, code_version, preset,
                                           preset_name)

__all__ = ["build_parser", "fly_validation", "main", "pool_candidates", "read_stored", "write_report", "write_stored"]


def _ablation_files(fuzzy_file: Path, pd_file: Path, scratch: Path) -> dict[str, Path]:
    """The critic files of ``ABLATIONS`` (written into ``scratch``), for the tuned files that set options."""
    out = {}
    for title, what, path in (("fuzzy", "tables", fuzzy_file), ("PD", "gains", pd_file)):
        tuned = read_critic_file(path)
        if not tuned.learning_options:
            continue
        out[f"ACNFC {title}, tuned {what} only"] = write_critic_file(
            replace(tuned, learning_options={}), scratch / f"{title}-tables.toml")
        out[f"ACNFC {title}, tuned dead-zone/leakage only"] = write_critic_file(
            CriticParameters(tuned.critic, learning_options=tuned.learning_options, provenance=tuned.provenance),
            scratch / f"{title}-options.toml")
    fuzzy, pd = read_critic_file(fuzzy_file), read_critic_file(pd_file)
    if fuzzy.point and set(fuzzy.point) == set(pd.point):  # the same space's rows: swap the critics
        for name, critic, other in ((SWAPS[0], Critic.PD, fuzzy), (SWAPS[1], Critic.FUZZY, pd)):
            swapped = build(critic, other.point, {**other.provenance, "built_as": critic.value})
            out[name] = write_critic_file(swapped, scratch / f"swap-{critic.value}.toml")
    return out


def _controller(name: str, fuzzy_file: Path, pd_file: Path, files: dict[str, Path] | None = None) -> Any:
    """The controller a row name stands for: an ACNFC critic (paper's, tuned, or a file of ``files``) or a baseline."""
    cascade = preset()
    if name.startswith("ACNFC"):
        critic = Critic.FUZZY if name.startswith("ACNFC fuzzy") else Critic.PD
        tuned = fuzzy_file if critic is Critic.FUZZY else pd_file
        if files is not None and name in files:  # an ablation's file, or a repeated study's
            return controller_for(critic, cascade, str(files[name]))
        return controller_for(critic, cascade, str(tuned) if name.endswith("tuned") else "")
    return BaselineController(Baseline(name))


def _fly_one(job: tuple[str, Any, TrainingFlight]) -> dict:
    """One row: the (row name, controller, flight) ``job`` flown and scored."""
    name, controller, flight = job
    score = fly_set([flight], controller, n_for_penalty=1)[0]
    trajectory, cell, seed = flight.label.split("/")
    return {"controller": name, "flight": flight.label, "trajectory": trajectory, "cell": cell,
            "seed": int(seed.removeprefix("seed")), **asdict(score)}


def fly_validation(definition: StudyDefinition, fuzzy_file: Path, pd_file: Path, jobs: int,
                   names: Sequence[str] = CONTROLLERS + ABLATIONS, also: dict[str, Path] | None = None) -> list[dict]:
    """One row per (controller, validation flight), for the controllers ``names`` (an ablation only where its
    tuned file sets the dead-zone and leakage) and the critic files ``also`` (row name: file)."""
    flights = definition.split.validation.flights()
    with tempfile.TemporaryDirectory(prefix="ablation-") as scratch:
        files = {**_ablation_files(fuzzy_file, pd_file, Path(scratch)), **(also or {})}
        names = [*names, *(also or {})]
        work = [(name, _controller(name, fuzzy_file, pd_file, files), flight)
                for name in names if name not in ABLATIONS or name in files for flight in flights]
        # max(1, jobs): execute reads jobs=0 as "every core", this command's 0 as "in this process"
        return execute_in_order(work, _fly_one, jobs=max(1, jobs))


def write_report(out: Path, images: Path, fuzzy_folder: Path, pd_folder: Path, rows: list[dict],
                 validation_s: float | None, earlier: Sequence[tuple[Path, Path]] = (),
                 repeats: Sequence[tuple[Critic, Path]] = (), pool: Sequence[dict] = (),
                 validation: str | None = None, figures: Path | None = None) -> None:
    """Draw the figures into ``figures`` (default ``images``) and write the report ``out`` linking them.

    The facts are ``report_facts.report_facts``'s, the text ``report_markdown.render``'s.
    """
    figures = images if figures is None else figures
    studies = {}
    for title, folder in (("fuzzy critic", fuzzy_folder), ("PD critic", pd_folder)):
        studies[title] = study_trials(folder, read_definition(folder))
    found = {title: ped_anova_importances(study) for title, study in studies.items()}
    draw_history(studies, figures / HISTORY)
    draw_importances(found, figures / IMPORTANCE)
    tuned = read_critic_file(fuzzy_folder / "critic.toml")
    for axis in FIGURE_AXES:
        mfs, surface = critic_figures(axis)
        draw_mfs(axis, tuned.critic_tables[axis], figures / mfs)
        draw_surfaces(axis, tuned.critic_tables[axis], figures / surface)
    facts = report_facts(
        out=out, images=images, figures=figures, fuzzy=study_facts(fuzzy_folder, studies["fuzzy critic"]),
        pd=study_facts(pd_folder, studies["PD critic"]), rows=rows, validation_s=validation_s, importances=found,
        earlier=earlier, repeats=[(critic, study_facts(folder)) for critic, folder in repeats], pool=pool,
        validation=validation)
    out.write_text(render(facts), encoding="utf-8")


def _pool_job(job: tuple[Critic, str, dict, list[TrainingFlight], float]) -> dict:
    """One pooled candidate: a study's point built as ``critic``, its mean cost over the training flights."""
    critic, study, point, flights, horizon = job
    scores = fly_candidate(build(critic, point, horizon_s=horizon), critic, preset(), flights)
    return {"critic": critic.value, "study": study, "training": mean_cost(scores),
            "diverged": sum(s.diverged for s in scores)}


def pool_point(folder: Path) -> dict:
    """The best point of the study in ``folder``, checked to build as both critics.

    Raises:
        ValueError: naming the folder, if it has no critic file or its point is not of the rows both critics share.
    """
    try:
        tuned = read_critic_file(folder / "critic.toml")
        point = dict(tuned.point)
        build(Critic.FUZZY, point, tuned.provenance), build(Critic.PD, point, tuned.provenance)
    except (OSError, ValueError) as error:
        raise ValueError(f"--pool {folder}: not a study whose best point builds as both critics ({error})") from None
    return point


def pool_candidates(definition: StudyDefinition, folders: Sequence[Path], jobs: int) -> list[dict]:
    """Each folder's best point flown as both critics on the training flights (``--pool``).

    Raises:
        ValueError: for a study whose point is not of the rows both critics share (``--space gains`` / PD).
    """
    flights = definition.split.training.flights()
    work = []
    for folder in folders:
        point = pool_point(folder)
        work += [(critic, folder.name, point, flights, definition.split.training_horizon_s) for critic in Critic]
    return execute_in_order(work, _pool_job, jobs=max(1, jobs))


def _pooled_files(pool: list[dict], folders: Sequence[Path], scratch: Path) -> dict[str, Path]:
    """Each critic's best candidate on training, written as a critic file, by its row name."""
    files = {folder.name: read_critic_file(folder / "critic.toml") for folder in folders}
    version = code_version()  # before the first file is written (writing it would make the tree "dirty")
    out = {}
    for critic in Critic:
        best = pool_choice(pool, critic)
        source = files[best["study"]]
        params = build(critic, dict(source.point), {
            **source.provenance,  # the study, trial, budget, split and flights the point comes from
            "selection": "pooled: the best on the training flights of every candidate below, flown as this critic",
            "point_from_study": best["study"], "candidates": [f.name for f in folders],
            "training_objective": best["training"], "code_version": version,
            "date": datetime.now(timezone.utc).isoformat(timespec="seconds")})
        out[POOLED[critic]] = write_critic_file(params, scratch / f"pooled-{critic.value}.toml")
    return out


#: Where the committed reports live: the pages in docs/, their rows, critic files and figures in docs/tuning*/.
#: There the declared names below are this command's own, replaced at each run (``check_generated``).
_DOCS = Path(__file__).resolve().parents[3] / "docs"
DEFAULT_FOLDERS = (_DOCS, _DOCS / "tuning", _DOCS / "tuning-pooled", _DOCS / "tuning-reproduction")
#: What it writes: the page (``--out``), the validation rows and pooled critic files (``--images``), the figures
#: (``--figures``, default ``--images``). Elsewhere a file of these names it did not write (not in the folder's
#: manifest) is refused without ``--overwrite``.
REPORT_OUTPUTS = CommandOutputs(
    "sims.experiments.tuning.report", "tuning report",
    fixed=("tuning.md", "tuning-pooled.md", "tuning-reproduction.md", ROWS_TABLE, HISTORY, IMPORTANCE,
           *(name for axis in FIGURE_AXES for name in critic_figures(axis))),
    patterns=(r"pooled-[a-z]+\.toml",), flag="--out")


def _check_outputs(parser: argparse.ArgumentParser, args: argparse.Namespace, images: Path) -> None:
    """The output policy for every file this run will write, before anything is flown: one line and exit 2."""
    figures = args.figures or images
    writes: list[tuple[str, Path, list[str]]] = [] if args.no_report else [("--out", args.out.parent,
                                                                            [args.out.name])]
    at_images = [] if args.reuse else [ROWS_TABLE]
    if args.pool and not args.only and not args.reuse:
        at_images += [f"pooled-{critic.value}.toml" for critic in Critic]
    writes.append(("--images", images, at_images))
    if not args.no_report:
        writes.append(("--figures" if args.figures else "--images", figures,
                       [HISTORY, IMPORTANCE, *(name for axis in FIGURE_AXES for name in critic_figures(axis))]))
    try:
        for flag, folder, names in writes:
            check_generated(REPORT_OUTPUTS, folder, names, overwrite=args.overwrite, default_folders=DEFAULT_FOLDERS,
                            flag=flag)
    except OutputRefused as error:
        parser.exit(2, f"{parser.prog}: error: {error}\n")
    args.written = [(folder, names) for _, folder, names in writes]


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``main`` (the command a report prints in its header parses with it)."""
    from sims.version import add_version_argument

    parser = argparse.ArgumentParser(prog="python -m sims.experiments.tuning.report",
                                     description=__doc__.split("\n\n")[0])
    add_version_argument(parser)
    parser.add_argument("--fuzzy", type=Path, required=True, help="the fuzzy study's folder")
    parser.add_argument("--pd", type=Path, required=True, help="the PD study's folder")
    parser.add_argument("--out", type=Path, default=Path("docs/tuning.md"), help="the page to write (default: docs/tuning.md)")
    parser.add_argument("--images", type=Path, default=None,
                        help="folder of the validation rows (validation.parquet) and pooled critic files, and of the "
                             "figures unless --figures (default: docs/tuning/ beside --out)")
    parser.add_argument("--figures", type=Path, default=None,
                        help="folder the figures are drawn into and linked from (default: --images); a report on the "
                             "same studies as another one passes that one's folder, so each figure is stored once")
    parser.add_argument("--jobs", type=int, default=2, help="processes flying the validation set")
    parser.add_argument("--reuse", action="store_true", help="read the stored validation rows, do not fly")
    parser.add_argument("--only", nargs="+", choices=CONTROLLERS + ABLATIONS, default=None, metavar="NAME",
                        help="fly only these controllers and replace their rows in the stored ones (the others are "
                             f"kept); names: {', '.join(CONTROLLERS + ABLATIONS)}")
    parser.add_argument("--no-report", action="store_true", help="only fly and store the rows")
    parser.add_argument("--earlier", type=Path, nargs=2, action="append", default=[], metavar=("FUZZY", "PD"),
                        help="an earlier pair of study folders, summarised from their own validation.parquet (or a "
                             "former validation.json; repeat for several, oldest first)")
    for critic in Critic:
        parser.add_argument(f"--repeat-{critic.value}", type=Path, action="append", default=[], metavar="FOLDER",
                            help=f"another {critic.value} study of the same space rows, budget and training flights "
                                 f"(another sampler or seed), its critic flown on this validation set too: every "
                                 f"fuzzy run against every PD run (the critic, or the search's luck?); repeatable")
    parser.add_argument("--validation", choices=[n for n in SPLITS if n != "quick"], default=None, metavar="SPLIT",
                        help="fly the validation flights of this split (same training flights as the studies') "
                             "instead of the fuzzy study's own: a confirmatory test on seeds nothing has flown")
    parser.add_argument("--pool", type=Path, nargs="+", default=[], metavar="FOLDER",
                        help="studies of the rows both critics share: each one's best point flown as both critics on "
                             "the training flights, each critic's best on training flown on the validation flights")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace existing files of the report's names that this command did not write (its own "
                             "earlier output, listed in the folder's manifest or committed in docs/, is replaced "
                             "anyway)")
    return parser


def main(argv: Sequence[str] | None = None) -> None:
    """Check the folders, fly (or with ``--reuse`` read) the validation rows, store them, write the report."""
    parser = build_parser()
    args = parser.parse_args(argv)
    images = args.images or args.out.parent / "tuning"
    _check_outputs(parser, args, images)
    studies = [("--fuzzy", args.fuzzy), ("--pd", args.pd), *(("--earlier", f) for pair in args.earlier for f in pair),
               *((f"--repeat-{c.value}", f) for c in Critic for f in getattr(args, f"repeat_{c.value}"))]
    for flag, folder in studies:  # refused in one line before anything is flown or written
        missing = [name for name in ("definition.json", "critic.toml") if not (folder / name).is_file()]
        if missing:
            parser.error(f"{flag} {folder}: not a study folder (no {' or '.join(missing)}; sims.tune writes them)")
    try:
        for folder in args.pool:
            pool_point(folder)
    except ValueError as error:
        parser.error(str(error))
    if args.reuse and read_stored(images) is None:
        parser.error(f"--reuse: no stored validation rows ({ROWS_TABLE} in {images}); run without --reuse once")
    if args.only and not args.reuse and not args.no_report and read_stored(images) is None:
        # the page compares every row with the paper's critics: the named rows alone make no report
        parser.error(f"--only: no stored validation rows to keep ({ROWS_TABLE} in {images}); run without --only "
                     f"once, or add --no-report")
    definitions = {}
    for flag, folder in studies:
        try:
            definitions[folder] = read_definition(folder)
        except ValueError as error:
            parser.error(f"{flag} {error}")
    for flag, folder in studies if not args.no_report else ():
        if flag == "--earlier":  # summarised from the validation flights it flew at its end
            if not any((folder / name).is_file() for name in (VALIDATION_TABLE, "validation.json")):
                parser.error(f"{flag} {folder}: no validation rows ({VALIDATION_TABLE}; sims.tune writes it)")
        elif not any((folder / name).is_file() for name in ("study.db", TRIALS_TABLE)):  # figures, training tables
            parser.error(f"{flag} {folder}: no trials to report (neither study.db nor {TRIALS_TABLE}; sims.tune "
                         f"writes both)")
    definition = definitions[args.fuzzy]
    if args.validation is not None and not args.reuse:
        if SPLITS[args.validation].training != definition.split.training:
            parser.error(f"--validation {args.validation}: its training flights are not the studies'")
        definition = replace(definition, split_name=args.validation)
    repeats = [(Critic.FUZZY, f) for f in args.repeat_fuzzy] + [(Critic.PD, f) for f in args.repeat_pd]
    also = {repeat_name(critic, folder): folder / "critic.toml" for critic, folder in repeats}
    images.mkdir(parents=True, exist_ok=True)
    validation_s, pool = None, []
    if args.reuse:
        data = read_stored(images)
        rows, validation_s, pool = data["rows"], data.get("wall_s"), data.get("pool", [])
    else:
        began = time.perf_counter()
        names = args.only or CONTROLLERS + ABLATIONS
        if args.pool and not args.only:
            pool = pool_candidates(definition, args.pool, args.jobs)
            # the pooled critics are kept beside the figures (images/pooled-fuzzy.toml, pooled-pd.toml)
            also = {**also, **_pooled_files(pool, args.pool, images)}
        rows = fly_validation(definition, args.fuzzy / "critic.toml", args.pd / "critic.toml", args.jobs, names,
                              {} if args.only else also)
        validation_s = time.perf_counter() - began
        before = read_stored(images) if args.only else None
        if before is not None:
            kept = [r for r in before["rows"] if r["controller"] not in names]
            order = [*CONTROLLERS, *ABLATIONS, *dict.fromkeys(r["controller"] for r in before["rows"])]
            rows = sorted(kept + rows, key=lambda r: order.index(r["controller"]))
            validation_s += before.get("wall_s") or 0.0
            pool = before.get("pool", [])  # the pooled rows are kept, and the candidates they were chosen from
        write_stored(images, {"preset": preset_name(), "preset_fields": flatten(preset()), "wall_s": validation_s,
                              "rows": rows, "pool": pool})
    if not args.no_report:
        for folder in (args.out.parent, args.figures):
            if folder is not None:
                folder.mkdir(parents=True, exist_ok=True)
        write_report(args.out, images, args.fuzzy, args.pd, rows, validation_s, [tuple(p) for p in args.earlier],
                     repeats, pool, args.validation, args.figures)
    for folder, names in args.written:
        record_generated(REPORT_OUTPUTS, folder, names, default_folders=DEFAULT_FOLDERS)
    print(args.out)


if __name__ == "__main__":
    main()
