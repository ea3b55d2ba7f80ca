"""``acnfc train-rl``: train the RL tracking policy (PPO, Stable-Baselines3) and export it for numpy inference.

    python -m sims.train_rl --steps 3000000 --seed 0 --out runs/rl

The training is ``sims.experiments.train_rl``'s; this module is its command line.
"""

from __future__ import annotations

import os

# One BLAS thread: set before numpy first loads (see sims.experiments.train_rl, which sets it too).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import importlib  # noqa: E402
import math  # noqa: E402
import shlex  # noqa: E402
import shutil  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

from sims.cli.common import (ArgumentParser, OutputPathError, check_output_path, float_in, int_in,  # noqa: E402
                             non_negative_float, positive_float, run_main)
from sims.config.options import ConfigError, add_arguments, overrides_from_args, schema, unflatten  # noqa: E402
from sims.experiments.train_rl import (LATEST_CHECKPOINT, PPOSettings, TrainingInterrupted,  # noqa: E402
                                       TrainingOptions, check_run_folder, evaluate_policy, run_definition, train, validate_policy)

__all__ = ["TRAINING_LIMITS", "build_parser", "main", "resume_command", "run"]


class _TrainingLimits:
    """Upper bounds of the training's size flags, each with what it protects: an error names it."""

    # environments in one process, each a MuJoCo plant and its share of the rollout buffer: 100 000 of them
    # took 12.5 GB within 45 s
    n_envs = 256
    steps = 1_000_000_000  # environment steps: over 300 times the 3 000 000 the shipped policy was trained with
    validation_flights = 10_000  # 40 s Eq. 20 spirals flown at every evaluation
    # numpy and gymnasium take seeds from 0 to 2**32 - 1, and environment k of the vector is seeded seed + k
    seed = 2**32 - 1 - n_envs


TRAINING_LIMITS = _TrainingLimits()
_n_envs = int_in(1, TRAINING_LIMITS.n_envs, f"each environment holds a MuJoCo plant and {PPOSettings.n_steps} steps "
                                            "of rollout buffer in this one process")
_steps = int_in(1, TRAINING_LIMITS.steps, "over 300 times the shipped policy's training")
_validation_flights = int_in(0, TRAINING_LIMITS.validation_flights, "each is flown again at every evaluation")
_seed = int_in(0, TRAINING_LIMITS.seed, "32-bit seeds; environment k is seeded seed + k")


def build_parser() -> ArgumentParser:
    """The ``sims.train_rl`` argument parser."""
    parser = ArgumentParser(prog="python -m sims.train_rl",
                            description="Train the PPO tracking policy on sims.envs.gym and export it for numpy "
                                        "inference (acnfc.baselines.rl).")
    parser.add_argument("--out", type=Path, default=Path("runs/rl"), help="run folder (default runs/rl)")
    parser.add_argument("--steps", type=_steps, default=3_000_000,
                        help="environment steps in all, a resumed run included (default 3 000 000)")
    parser.add_argument("--seed", type=_seed, default=0,
                        help=f"seed of the environments and of PPO, 0 to {TRAINING_LIMITS.seed} (default 0)")
    parser.add_argument("--resume", action="store_true",
                        help="continue from --out's latest checkpoint (the same --seed and --n-envs; --steps only "
                             "grows)")
    parser.add_argument("--overwrite", action="store_true",
                        help="replace the training run in --out (only its files: the folder's others stay), and an "
                             "existing --export file")
    parser.add_argument("--n-envs", type=_n_envs, default=PPOSettings.n_envs,
                        help=f"environments in the one process (default {PPOSettings.n_envs})")
    parser.add_argument("--eval-every", type=_steps, default=200_000, help="steps between evaluations")
    parser.add_argument("--checkpoint-every", type=_steps, default=200_000, help="steps between checkpoints")
    parser.add_argument("--max-speed", type=positive_float, default=None,
                        help="largest reference speed of the training tasks, m/s (default TrainingTasks': 6)")
    parser.add_argument("--max-radius", type=positive_float, default=None,
                        help="largest circle/spiral radius of the training tasks, m (default TrainingTasks': 10)")
    parser.add_argument("--tilt-penalty", type=positive_float, default=None,
                        help="reward penalty per rad of tilt beyond 50 degrees (default RewardWeights': 0, off)")
    parser.add_argument("--catch-up", type=non_negative_float, default=None,
                        help="weight of the catch-up spirals (reference 3.5-6 m/s, vehicle at rest) among the "
                             "training tasks, beside hover 0.25, spiral 0.4, figure-eight 0.15, path 0.2 "
                             "(default TrainingTasks': 0)")
    parser.add_argument("--max-tilt", type=float_in(1.0, 90.0, "a roll or pitch limit in degrees"), default=None,
                        help="training episodes end as crashed beyond this roll or pitch, in degrees (a margin "
                             "below the flights' limit; default the flight loop's 80)")
    parser.add_argument("--validation-flights", type=_validation_flights, default=16,
                        help="with effects: Eq. 20 spirals under drawn effects flown at every evaluation "
                             "(validate_policy; seeds apart from the benchmark's); 0: none (default 16)")
    dests = add_arguments(parser, schema(TrainingOptions),
                          group_titles={"effects": "domain randomisation (sims.effects.randomisation.Effects)"})
    parser.set_defaults(training_option_dests=dests)
    parser.add_argument("--export", type=Path, default=None,
                        help="also write the final numpy policy to this file (an existing one only with --overwrite)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Parses the arguments and trains; prints the final evaluation."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        importlib.import_module("stable_baselines3")  # only whether it is installed, before any work
    except ModuleNotFoundError:
        parser.error("training needs Stable-Baselines3: pip install -e .[rl]")
    try:  # the output and resume policy (sims.output.policy), then the export file: before any work
        check_run_folder(args.out, resume=args.resume, overwrite=args.overwrite,
                         definition=run_definition(steps=args.steps, seed=args.seed, n_envs=args.n_envs))
        if args.export is not None:
            if args.resume and args.export.is_file():  # --overwrite would replace the run being resumed
                raise OutputPathError(f"--export {args.export} exists; a resumed run exports to a new file "
                                      f"(choose another path, or move that one away)")
            if args.export.resolve() == (args.out / "policy.npz").resolve():
                raise OutputPathError(f"--export {args.export} is the run's own policy.npz; choose another file")
            check_output_path(args.export, overwrite=args.overwrite, what="--export")
    except ValueError as error:
        parser.error(str(error))
    try:
        options = unflatten(overrides_from_args(args, args.training_option_dests), TrainingOptions)
    except ConfigError as error:
        parser.error(str(error))
    settings = PPOSettings(n_envs=args.n_envs)
    from sims.config.limits import DivergenceLimits
    from sims.envs.gym import RewardWeights, TrainingTasks

    defaults = TrainingTasks()
    tasks = TrainingTasks(max_speed=args.max_speed if args.max_speed is not None else defaults.max_speed,
                          max_radius=args.max_radius if args.max_radius is not None else defaults.max_radius,
                          catch_up=args.catch_up if args.catch_up is not None else defaults.catch_up)
    limits = DivergenceLimits(max_tilt=math.radians(args.max_tilt)) if args.max_tilt is not None else None
    given = list(sys.argv[1:] if argv is None else argv)
    command = "python -m sims.train_rl " + " ".join(given)
    try:
        policy = train(args.out, steps=args.steps, seed=args.seed, settings=settings, resume=args.resume,
                       overwrite=args.overwrite,
                       eval_every=args.eval_every, checkpoint_every=args.checkpoint_every,
                       progress=not args.no_progress and sys.stderr.isatty(), command=command, tasks=tasks,
                       reward=RewardWeights(tilt=args.tilt_penalty) if args.tilt_penalty is not None else None,
                       effects=options.effects, limits=limits, validation_flights=args.validation_flights)
    except TrainingInterrupted as stopped:
        print(f"{parser.prog}: interrupted at {stopped.steps} of {args.steps} steps; saved {stopped.checkpoint} and "
              f"{args.out / 'policy.npz'}; continue with: {resume_command(given)}", file=sys.stderr)
        return 130
    except KeyboardInterrupt:  # while training started (imports, environments), or a second signal while saving
        if (args.out / LATEST_CHECKPOINT).is_file():
            print(f"{parser.prog}: interrupted; the last complete checkpoint is {args.out / LATEST_CHECKPOINT}; "
                  f"continue with: {resume_command(given)}", file=sys.stderr)
        else:
            print(f"{parser.prog}: interrupted before the first checkpoint, nothing to resume; start again with: "
                  f"{restart_command(given)}", file=sys.stderr)
        return 130
    result = evaluate_policy(policy)
    for name, row in result["tasks"].items():
        print(f"{name:24s} {'completed' if row['completed'] else 'DIVERGED ':9s} RMSE {row['rmse_m']:.4f} m")
    print(f"score {result['score']:.4f} m; policy in {args.out / 'policy.npz'}")
    if options.effects.active and args.validation_flights:
        check = validate_policy(policy, options.effects, flights=args.validation_flights)
        print(f"validation (Eq. 20 spiral under drawn effects): {check['diverged']} of {check['flights']} diverged, "
              f"score {check['score']:.4f} m")
    if args.export is not None:
        shutil.copyfile(args.out / "policy.npz", args.export)
        print(f"exported to {args.export}")
    return 0


def resume_command(argv: list[str]) -> str:
    """The command that continues the run ``argv`` started: the same arguments, ``--resume`` for ``--overwrite``."""
    words = [word for word in argv if word not in ("--overwrite", "--resume")]
    return shlex.join(["python", "-m", "sims.train_rl", *words, "--resume"])


def restart_command(argv: list[str]) -> str:
    """The command that starts the run ``argv`` again in its folder: ``--overwrite`` replaces its first files."""
    words = [word for word in argv if word not in ("--overwrite", "--resume")]
    return shlex.join(["python", "-m", "sims.train_rl", *words, "--overwrite"])


def run() -> None:
    """Console entry point: runs ``main`` and exits with its status."""
    run_main(main)
