"""Train the RL tracking policy (PPO, Stable-Baselines3) on ``sims.envs.gym`` and export it for numpy inference.

    python -m sims.train_rl --steps 3000000 --seed 0 --out runs/rl   # nominal plant (the first policy's recipe)
    python -m sims.train_rl --out runs/rl --resume          # continue from the last checkpoint
    python -m sims.train_rl --out runs/rl --steps 5000000 --seed 0 --effects benchmark --catch-up 0.15 \
        --tilt-penalty 2 --max-tilt 70                      # the shipped policy's recipe (docs/rl.md)

``--effects`` draws realism effects for every training episode (``sims.effects.randomisation.Effects``; the
``benchmark`` preset, ``benchmark_effects``, spans the benchmark's cells); with effects, every evaluation also
flies validation spirals under drawn effects (``validate_policy``, seeds apart from the benchmark's) and
``best_policy.npz`` is chosen on both.

Writes into ``--out``: ``checkpoints/`` (the PPO model and the observation statistics every
``--checkpoint-every`` steps, and ``latest``), ``evaluations.jsonl`` (every ``--eval-every`` steps: each
built-in trajectory of ``sims.envs.gym.EVALUATION_TASKS`` flown from rest by ``sims.flight.loop.fly`` with the numpy
policy, the real criterion), ``episodes.jsonl`` (training episode returns), ``policy.npz`` (the final
numpy policy), ``best_policy.npz`` (the one with the lowest evaluation score so far) and
``training-curve.png``. ``--export`` copies the final policy elsewhere (the shipped one lives at
``acnfc/baselines/rl_policy.npz``).

Exit status: 0 done, 2 bad arguments (nothing written), 130 interrupted (the state at that step saved: rerun
with --resume). Needs the ``rl`` extra (``pip install -e .[rl]``).
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import math
import os
import shutil
import signal
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

# One BLAS thread, like torch's one thread below: the machine is shared. Effective when this module is the
# first to load numpy (python -m sims.train_rl). Measured: with gusts drawn per episode (sims.effects.wind's
# (n, 2) @ (2, 2) products) an idle OpenBLAS worker spinning beside the main thread added 45 % CPU time.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from acnfc.baselines.rl import ActionScale, MlpPolicy, RLController
from sims.effects.randomisation import Effects
from sims.config.options import option
from sims.experiments.cells import cell
from sims.experiments.store import code_version
from sims.output.policy import CommandOutputs, OutputRefused, check_folder, check_resumed, clear, record
from sims.trajectory import Spiral

__all__ = ["BENCHMARK_SPAN", "PPOSettings", "RUN_DEFINITION", "RUN_FILES", "TRAINING_OUTPUTS", "TrainingInterrupted",
           "VALIDATION_SEED", "VALIDATION_TRAJECTORY", "TrainingOptions", "benchmark_effects", "check_run_folder",
           "clear_run", "evaluate_policy", "export_policy", "run_definition", "train", "validate_policy"]

#: Seed of the validation flights that pick ``best_policy.npz`` under effects (``validate_policy``): flight i
#: draws from ``numpy.random.default_rng((VALIDATION_SEED, i))``. The benchmark's seeds derive from its campaign
#: seed (0 for the committed docs/benchmark) through ``sims.experiments.runs``, never from this one.
VALIDATION_SEED = 20_240_901
#: The validation flights' trajectory (``validate_policy``): Eq. 20's spiral, flown from rest.
VALIDATION_TRAJECTORY = Spiral()


@dataclass(frozen=True)
class PPOSettings:
    """PPO's hyper-parameters (Schulman et al. 2017; names as in Stable-Baselines3)."""

    n_envs: int = 8  # environments stepped in one process (SB3's DummyVecEnv)
    n_steps: int = 512  # steps per environment per rollout
    batch_size: int = 1024  # minibatch size
    n_epochs: int = 5
    learning_rate: float = 3e-4  # at the start; changes linearly to final_learning_rate over the run
    final_learning_rate: float = 3e-4  # constant by default (the shipped policy's training)
    gamma: float = 0.99  # 1 s horizon at 100 Hz
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    log_std_init: float = -1.0  # initial action noise std 0.37: zero action is hover, full noise crashes
    policy_layers: tuple[int, ...] = (64, 64)  # what is exported and flown
    value_layers: tuple[int, ...] = (128, 128)
    episode_duration: float = 10.0  # s


def _linear(start: float, end: float):
    """SB3 learning-rate schedule: ``start`` at the beginning of ``learn`` to ``end`` at its end."""
    def schedule(progress_remaining: float) -> float:
        return end + (start - end) * progress_remaining
    return schedule


def export_policy(model, vec_normalize, *, scale: ActionScale, provenance: dict) -> MlpPolicy:
    """The numpy ``MlpPolicy`` of an SB3 PPO ``model`` and its ``VecNormalize`` observation statistics."""
    import torch

    layers = [m for m in model.policy.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    layers.append(model.policy.action_net)
    weights = tuple(layer.weight.detach().cpu().numpy().astype(np.float64) for layer in layers)
    biases = tuple(layer.bias.detach().cpu().numpy().astype(np.float64) for layer in layers)
    rms = vec_normalize.obs_rms
    return MlpPolicy(obs_mean=np.asarray(rms.mean, dtype=np.float64), obs_var=np.asarray(rms.var, dtype=np.float64),
                     clip_obs=float(vec_normalize.clip_obs), epsilon=float(vec_normalize.epsilon),
                     weights=weights, biases=biases, scale=scale, provenance=provenance)


def evaluate_policy(policy: MlpPolicy) -> dict:
    """Flies every ``EVALUATION_TASKS`` trajectory from rest with ``policy``; 3-D RMSE and outcome of each.

    The score is the mean over tasks of the RMSE in m, a diverged flight counting 10 m.
    """
    from sims.flight.loop import fly
    from sims.envs.gym import EVALUATION_TASKS
    from sims.plant import QuadrotorPlant
    from sims.flight.result import Outcome

    plant = QuadrotorPlant()
    controller = RLController(policy=policy, control_period=plant.control_period)
    rows, score = {}, 0.0
    for name, trajectory, duration in EVALUATION_TASKS:
        result = fly(plant, controller, trajectory, duration=duration)
        error = result.position_error
        value = float(np.sqrt(np.mean(np.sum(error * error, axis=1)))) if result.n_periods else math.inf
        completed = result.outcome is Outcome.COMPLETED
        rows[name] = {"rmse_m": value, "completed": completed}
        score += value if completed else 10.0
    return {"tasks": rows, "score": score / len(EVALUATION_TASKS)}


def validate_policy(policy: MlpPolicy, effects, *, flights: int = 16, seed: int = VALIDATION_SEED,
                    duration: float = 15.0) -> dict:
    """Flies Eq. 20's spiral from rest ``flights`` times, each under effects drawn from ``effects`` (its
    ``nominal`` share ignored: every flight gets effects); how many diverged and their 3-D RMSEs.

    The benchmark's spiral flight (15 s, at rest 5.1 m/s behind) under ``sims.envs.gym.Effects`` draws, flown as
    ``sims.flight.run.run_flight`` flies a benchmark cell: the rate loop assumes the drawn mass and inertia, the plant
    has the drawn rotor lag, ``sims.flight.loop.fly`` adds the noise, delay, gusts and roll moment. Flight i draws
    from ``default_rng((seed, i))``: held apart from the benchmark's own seeds. The score is the mean over
    flights of the RMSE in m, a diverged flight counting 10 m.
    """
    from models.params import QuadrotorParams
    from sims.effects.plan import EffectPlan
    from sims.flight.loop import fly
    from sims.plant import PlantOptions, QuadrotorPlant
    from sims.flight.result import Outcome

    params = QuadrotorParams()
    effects = dataclasses.replace(effects, nominal=0.0)
    plants: dict = {}
    rmses, diverged, score = [], 0, 0.0
    for i in range(flights):
        rng = np.random.default_rng((seed, i))
        timestep = 0.01  # the plant's (models/quadrotor.xml); checked against the plant below
        drawn = effects.draw(rng, timestep)
        tau = drawn.rotor_time_constant
        plant = plants.get(tau)
        if plant is None:
            plant = plants[tau] = QuadrotorPlant(params=params, options=PlantOptions(rotor_time_constant=tau))
            assert plant.timestep == timestep
        n = int(round(duration / plant.control_period))
        roll = drawn.roll_moment()
        torques = roll.samples(n, rng) if roll is not None else None
        noise = drawn.sensor_noise.samples(n, rng) if drawn.sensor_noise.active else None
        wind = drawn.wind().samples(n, plant.control_period, rng) if drawn.gust_w20 else None
        assumed = drawn.assumed(params)
        controller = RLController(assumed, control_period=plant.control_period, policy=policy)
        inputs = EffectPlan(disturbance_torque=torques, measurement_noise=noise,
                              control_delay=drawn.control_delay, wind_velocity=wind)
        result = fly(plant, controller, VALIDATION_TRAJECTORY, duration=n * plant.control_period, inputs=inputs)
        error = result.position_error
        value = float(np.sqrt(np.mean(np.sum(error * error, axis=1)))) if result.n_periods else math.inf
        completed = result.outcome is Outcome.COMPLETED
        diverged += not completed
        rmses.append(value if completed else None)
        score += value if completed else 10.0
    return {"flights": flights, "seed": seed, "diverged": diverged, "rmse_m": rmses, "score": score / flights}


#: The ``benchmark`` preset's ranges: each ``Effects`` maximum is one setting of a registry cell
#: (``sims.experiments.cells``), so that the draws span the benchmark's cells: delay 0-2 periods, sensor noise
#: up to the "noise" cell's, rotor lag up to 30 ms, mass and inertia errors within +-30 %, gusts up to W20
#: 15 m/s, roll-moment noise up to twice Table 9's.
BENCHMARK_SPAN: dict[str, tuple[str, str]] = {
    "max_control_delay": ("delay-2", "realism.control_delay"),
    "max_position_noise": ("noise", "realism.sensor_noise.position_std"),
    "max_velocity_noise": ("noise", "realism.sensor_noise.velocity_std"),
    "max_attitude_noise": ("noise", "realism.sensor_noise.attitude_std"),
    "max_rate_noise": ("noise", "realism.sensor_noise.rate_std"),
    "max_rotor_time_constant": ("lag-30ms", "plant.rotor_time_constant"),
    "max_mass_error": ("mismatch+30", "realism.mismatch.mass_error"),
    "max_inertia_error": ("mismatch+30", "realism.mismatch.inertia_error"),
    "max_gust_w20": ("gust-15", "realism.wind.gust.w20"),
    "max_roll_moment_std": ("roll-moment-x2", "disturbance.std"),
}
#: The ``benchmark`` preset's share of episodes flown without any effect.
BENCHMARK_NOMINAL_SHARE = 0.2


def benchmark_effects() -> Effects:
    """The ``benchmark`` preset: ``BENCHMARK_SPAN``'s ranges, read from the registry now; a fifth of the
    episodes nominal."""
    return Effects(nominal=BENCHMARK_NOMINAL_SHARE,
                   **{name: cell(cell_name).settings[key] for name, (cell_name, key) in BENCHMARK_SPAN.items()})


@dataclass(frozen=True)
class TrainingOptions:
    """The training settings declared once, with units, defaults and help: their flags on ``sims.train_rl``
    (``--effects benchmark``, ``--effects.max-control-delay 1``) and their record in the provenance."""

    effects: Effects = option(default_factory=Effects, help=(
        "the realism effects drawn for every training episode (domain randomisation); a preset: none (the "
        "nominal plant) or benchmark (spans the benchmark's cells)"),
        presets={"none": Effects, "benchmark": benchmark_effects})


#: The training run's parameters a ``--resume`` must keep (its seed, its number of environments: the checkpoint's
#: rollout buffer is theirs) and its budget, which may only grow (``steps``).
RUN_DEFINITION = "training.json"
#: The files a training run writes into its folder, besides its numbered checkpoints (``TRAINING_OUTPUTS``'s
#: pattern): a folder holding any is a run, refused without ``resume``; ``overwrite`` removes these and nothing else.
RUN_FILES = ("policy.npz", "best_policy.npz", "best.json", "runs.json", RUN_DEFINITION, "evaluations.jsonl",
             "episodes.jsonl", "cpu_seconds.json", "training-curve.png", "checkpoints/latest.zip",
             "checkpoints/latest-vecnormalize.pkl")
#: The file without which a run cannot be resumed.
LATEST_CHECKPOINT = "checkpoints/latest.zip"
#: What a training run writes into its folder (``sims.output.policy``).
TRAINING_OUTPUTS = CommandOutputs("sims.train_rl", "training run", fixed=RUN_FILES,
                                  patterns=(r"checkpoints/ppo-[0-9]+(\.zip|-vecnormalize\.pkl)",
                                            r"checkpoints/\.latest(\.zip|-vecnormalize\.pkl)\.partial"),
                                  resumable=(LATEST_CHECKPOINT,), budgets=(("steps", "--steps"),))


def run_definition(*, steps: int, seed: int, n_envs: int) -> dict:
    """What ``training.json`` stores of a run: its seed and environments, which a resume keeps, and its budget."""
    return {"seed": seed, "n_envs": n_envs, "steps": steps}


def check_run_folder(out: Path, *, resume: bool, overwrite: bool = False, definition: dict | None = None) -> None:
    """Checks, before anything is written, that training into ``out`` destroys nothing (``sims.output.policy``).

    With ``resume`` and a ``definition`` (``run_definition``), the run stored in ``out`` must have the same seed
    and environments and no larger budget; for a run of an earlier release (no ``training.json``) the seed and
    environments are read from its checkpoint (Stable-Baselines3's ``data`` member), and its budget is not known.

    Raises:
      OutputRefused: ``out`` is a file or cannot be written; it holds a training run and neither ``resume`` nor
        ``overwrite`` is given (a new run would replace its policies and checkpoints and mix its logs into the
        old ones); ``resume`` and it holds no checkpoint, or a different run, or a larger budget.
    """
    check_folder(TRAINING_OUTPUTS, out, resume=resume, overwrite=overwrite)
    if not resume or definition is None:
        return
    stored_file = out / RUN_DEFINITION
    if stored_file.is_file():
        try:
            stored = json.loads(stored_file.read_text())
        except ValueError:
            raise OutputRefused(f"--resume: {stored_file} cannot be read") from None
    else:
        stored = _checkpoint_definition(out / LATEST_CHECKPOINT)
    if isinstance(stored, dict):
        check_resumed(TRAINING_OUTPUTS, out, stored, {k: v for k, v in definition.items() if k in stored or
                                                      k == "steps"})


def _checkpoint_definition(checkpoint: Path) -> dict | None:
    """The seed and environments a Stable-Baselines3 checkpoint was trained with (its ``data`` member, JSON);
    None if it cannot be read so (the load will say what is wrong)."""
    import zipfile

    try:
        with zipfile.ZipFile(checkpoint) as archive:
            data = json.loads(archive.read("data"))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None
    found = {key: data.get(key) for key in ("seed", "n_envs")}
    return {key: value for key, value in found.items() if isinstance(value, int)}


def clear_run(out: Path) -> list[str]:
    """Removes the training run's files from ``out`` (``TRAINING_OUTPUTS``), nothing else; returns their names.

    ``checkpoints/`` itself goes only if that leaves it empty: the folder's other files are the user's.
    """
    return clear(TRAINING_OUTPUTS, out)


class TrainingInterrupted(Exception):
    """Training stopped by SIGINT or SIGTERM after saving its state: ``steps`` done, the checkpoint to resume."""

    def __init__(self, steps: int, checkpoint: Path) -> None:
        super().__init__(f"interrupted at {steps} steps; checkpoint {checkpoint}")
        self.steps, self.checkpoint = steps, checkpoint


def train(out: Path, *, steps: int, seed: int, settings: PPOSettings = PPOSettings(), resume: bool = False,
          eval_every: int = 200_000, checkpoint_every: int = 200_000, progress: bool = True,
          command: str = "", figure: bool = True, tasks=None, reward=None, effects: Effects = Effects(),
          limits=None, validation_flights: int = 16, overwrite: bool = False) -> MlpPolicy:
    """Trains (or resumes) PPO until ``steps`` environment steps in all; returns the exported numpy policy.

    SIGINT or SIGTERM while it trains: the state at that step is saved (the checkpoint, ``policy.npz``) and
    ``TrainingInterrupted`` raised. A folder that holds a run is refused unless ``resume`` (continue from its
    latest checkpoint, which must exist) or ``overwrite`` (its run's files removed first, the folder's other
    files kept): ``check_run_folder``.

    ``tasks``: the training distribution (default ``sims.envs.gym.TrainingTasks()``) and ``reward`` the reward's
    weights (default ``sims.envs.gym.RewardWeights()``); a resumed run may change both (a curriculum).
    ``effects``: the realism effects drawn per episode (``sims.envs.gym.Effects``; default none, the nominal plant).
    ``limits``: the training episodes' divergence check (default the flight loop's ``DivergenceLimits()``); a
    smaller tilt than the flights' 80 degrees keeps a margin. With effects, each evaluation also runs
    ``validate_policy`` (``validation_flights`` flights) and ``best_policy.npz`` is the lowest mean of the two
    scores.
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    import sims.envs.gym as quad_gym

    definition = run_definition(steps=steps, seed=seed, n_envs=settings.n_envs)
    check_run_folder(out, resume=resume, overwrite=overwrite, definition=definition)
    torch.set_num_threads(1)  # one core per training process: the machine is shared
    if overwrite and out.is_dir():
        clear_run(out)
    out.mkdir(parents=True, exist_ok=True)
    checkpoints = out / "checkpoints"
    checkpoints.mkdir(exist_ok=True)
    (out / RUN_DEFINITION).write_text(json.dumps(definition, indent=1) + "\n")
    record(TRAINING_OUTPUTS, out, [RUN_DEFINITION])
    scale = ActionScale()
    tasks = tasks if tasks is not None else quad_gym.TrainingTasks()
    reward = reward if reward is not None else quad_gym.RewardWeights()
    env_kwargs = {"task": tasks, "reward": reward, "duration": settings.episode_duration, "scale": scale,
                  "render_mode": None}
    if effects.active:
        env_kwargs["effects"] = effects
    if limits is not None:
        env_kwargs["limits"] = limits
    venv = make_vec_env(quad_gym.ENV_ID, n_envs=settings.n_envs, seed=seed, env_kwargs=env_kwargs)
    latest = checkpoints / "latest.zip"
    if resume:  # check_run_folder has seen the checkpoint
        venv = VecNormalize.load(str(checkpoints / "latest-vecnormalize.pkl"), venv)
        model = PPO.load(str(latest), env=venv, device="cpu")
        done = model.num_timesteps
    else:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=True, clip_obs=10.0, gamma=settings.gamma)
        policy_kwargs = {"net_arch": {"pi": list(settings.policy_layers), "vf": list(settings.value_layers)},
                         "activation_fn": torch.nn.Tanh, "log_std_init": settings.log_std_init}
        model = PPO("MlpPolicy", venv, n_steps=settings.n_steps, batch_size=settings.batch_size,
                    n_epochs=settings.n_epochs, learning_rate=_linear(settings.learning_rate,
                                                                      settings.final_learning_rate),
                    gamma=settings.gamma,
                    gae_lambda=settings.gae_lambda, clip_range=settings.clip_range, ent_coef=settings.ent_coef,
                    policy_kwargs=policy_kwargs, seed=seed, device="cpu", verbose=0)
        done = 0
    started = time.perf_counter()
    version = code_version("+dirty")  # now, at the start: the working tree may change while the run goes on
    cpu_before = 0.0
    cpu_file = out / "cpu_seconds.json"
    if resume and cpu_file.exists():
        cpu_before = json.loads(cpu_file.read_text())["cpu_s"]
    cpu_started = time.process_time()
    # Every command that trained this run (a resumed run has several), for the provenance.
    runs_file = out / "runs.json"
    runs = json.loads(runs_file.read_text()) if resume and runs_file.exists() else []
    runs.append({"command": command, "code_version": version, "from_steps": int(done)})
    runs_file.write_text(json.dumps(runs, indent=1))

    def cpu_seconds() -> float:
        """CPU time of the run so far, resumed parts included: on a shared machine wall time says little."""
        return cpu_before + time.process_time() - cpu_started

    def provenance() -> dict:
        import stable_baselines3

        return {"command": command, "seed": seed, "control_period": venv.get_attr("period", [0])[0],
                "steps": int(model.num_timesteps),
                "cpu_s": round(cpu_seconds(), 1), "code_version": version, "runs": runs,
                "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                "library": f"stable-baselines3 {stable_baselines3.__version__}, torch {torch.__version__}",
                "settings": {k: (list(v) if isinstance(v, tuple) else v) for k, v in settings.__dict__.items()},
                "tasks": dataclasses.asdict(tasks), "reward": dataclasses.asdict(reward),
                "effects": dataclasses.asdict(effects),
                "limits": dataclasses.asdict(limits) if limits is not None else None}

    class Hooks(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.bar = None
            self.next_eval = (done // eval_every + 1) * eval_every
            self.next_checkpoint = (done // checkpoint_every + 1) * checkpoint_every
            self.best = math.inf
            best_file = out / "best.json"
            if resume and best_file.exists():
                self.best = json.loads(best_file.read_text())["score"]
            self.episodes = open(out / "episodes.jsonl", "a")

        def _on_training_start(self) -> None:
            if progress:
                from tqdm import tqdm

                self.bar = tqdm(total=steps, initial=done, unit="step", desc="PPO", file=sys.stderr,
                                dynamic_ncols=True)

        def _on_step(self) -> bool:
            if stop:
                return False  # SIGINT or SIGTERM: learn() ends here, between two steps, and the state is saved
            n = self.model.num_timesteps
            if self.bar is not None:
                self.bar.n = n
                self.bar.refresh() if n % 4096 < settings.n_envs else None
            for info in self.locals.get("infos", ()):
                episode = info.get("episode")
                if episode is not None:
                    self.episodes.write(json.dumps({"steps": n, "return": float(episode["r"]),
                                                    "length": int(episode["l"]), "task": info.get("task", "")})
                                        + "\n")
            if n >= self.next_checkpoint:
                self.next_checkpoint += checkpoint_every
                save_checkpoint(n)
            if n >= self.next_eval:
                self.next_eval += eval_every
                self.evaluate(n)
            return True

        def evaluate(self, n: int) -> None:
            policy = export_policy(self.model, venv, scale=scale, provenance=provenance())
            result = evaluate_policy(policy)
            if effects.active and validation_flights:
                result["nominal_score"] = result["score"]
                result["validation"] = validate_policy(policy, effects, flights=validation_flights)
                result["score"] = 0.5 * (result["score"] + result["validation"]["score"])
            result |= {"steps": n, "wall_s": time.perf_counter() - started, "cpu_s": cpu_seconds()}
            with open(out / "evaluations.jsonl", "a") as f:
                f.write(json.dumps(result) + "\n")
            if result["score"] < self.best:
                self.best = result["score"]
                policy.save(out / "best_policy.npz")
                (out / "best.json").write_text(json.dumps(result))
            if self.bar is not None:
                extra = (f", validation {result['validation']['diverged']}/{result['validation']['flights']} "
                         f"diverged" if "validation" in result else "")
                self.bar.write(f"{n} steps: score {result['score']:.3f} m, spiral "
                               f"{result['tasks']['spiral Eq. 20']['rmse_m']:.3f} m{extra}")

        def _on_training_end(self) -> None:
            if self.bar is not None:
                self.bar.close()
            self.episodes.close()

    def save_checkpoint(n: int) -> None:
        model.save(str(checkpoints / f"ppo-{n}.zip"))
        venv.save(str(checkpoints / f"ppo-{n}-vecnormalize.pkl"))
        # each latest file replaced whole (a kill while copying leaves the old one, not half of the new); a signal
        # while saving is held until the save is done (request_stop)
        for source, target in ((f"ppo-{n}-vecnormalize.pkl", "latest-vecnormalize.pkl"),
                               (f"ppo-{n}.zip", latest.name)):
            partial = checkpoints / f".{target}.partial"
            shutil.copyfile(checkpoints / source, partial)
            os.replace(partial, checkpoints / target)
        cpu_file.write_text(json.dumps({"cpu_s": cpu_seconds(), "steps": n}))
        record(TRAINING_OUTPUTS, out)

    # SIGINT and SIGTERM stop the training at its next step (the callback says so to learn()), so that the state
    # saved is one PPO itself would save, not one cut inside an update; a second signal interrupts at once.
    stop: list[int] = []

    def request_stop(signum: int, frame: object) -> None:
        stop.append(signum)
        for number, handler in previous.items():
            signal.signal(number, handler)

    hooks = Hooks()
    remaining = max(steps - done, 0)
    previous = {number: signal.getsignal(number) for number in (signal.SIGINT, signal.SIGTERM)}
    in_main_thread = threading.current_thread() is threading.main_thread()
    if in_main_thread:
        for number in previous:
            signal.signal(number, request_stop)
    try:
        if remaining:
            model.learn(total_timesteps=remaining, callback=hooks, reset_num_timesteps=False)
        save_checkpoint(int(model.num_timesteps))
        policy = export_policy(model, venv, scale=scale, provenance=provenance())
        policy.save(out / "policy.npz")
        record(TRAINING_OUTPUTS, out)
    finally:
        if in_main_thread:
            for number, handler in previous.items():
                signal.signal(number, handler)
    if stop:
        raise TrainingInterrupted(int(model.num_timesteps), latest)
    if figure:
        try:
            write_training_curve(out)
        except ModuleNotFoundError as error:
            if error.name != "matplotlib":
                raise
            print("no training-curve.png: it needs matplotlib (pip install -e .[rl,plots])", file=sys.stderr)
        record(TRAINING_OUTPUTS, out)
    return policy


def write_training_curve(out: Path) -> Path:
    """``training-curve.png``: episode returns (mean per 20 000 steps) and the evaluation RMSEs over steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    episodes = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines() if line]
    if episodes:
        steps = np.array([e["steps"] for e in episodes])
        returns = np.array([e["return"] for e in episodes])
        bins = (steps // 20_000) * 20_000
        centres = np.unique(bins)
        if len(centres) > 1:
            centres = centres[:-1]  # the last bin is still filling: its few episodes are not a mean
        top.plot(centres, [returns[bins == c].mean() for c in centres])
    top.set_ylabel("episode return (mean per 20k steps)")
    top.grid(True, alpha=0.3)
    path = out / "evaluations.jsonl"
    evaluations = [json.loads(line) for line in path.read_text().splitlines() if line] if path.exists() else []
    if evaluations:
        steps = [e["steps"] for e in evaluations]
        for name in evaluations[0]["tasks"]:
            values = [e["tasks"][name]["rmse_m"] if e["tasks"][name]["completed"] else np.nan for e in evaluations]
            bottom.semilogy(steps, values, marker=".", label=name)
        bottom.legend(fontsize=8)
    bottom.set_ylabel("3-D RMSE from rest, m (gaps: diverged)")
    bottom.set_xlabel("environment steps")
    bottom.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    figure = out / "training-curve.png"
    fig.savefig(figure, dpi=120)
    plt.close(fig)
    return figure
