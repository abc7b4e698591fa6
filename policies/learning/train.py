"""``bert-crawl train``: residual (or plain) RL on Bert with stable-baselines3.

    bert-crawl train --algo ppo --suite rough --timesteps 200000 --out runs/ppo_residual
    bert-crawl train --algo ppo --no-residual --timesteps 200000 --out runs/ppo_scratch

**Environments.** ``--residual`` (default): ``BertCrawlResidual-v0`` (the thesis controller
inside, a normalised residual in [-1, 1]^8 scaled by ``--residual-scale`` rad, the expert's
action and phase in the observation; :mod:`policies.learning.residual`). ``--no-residual``: plain
``BertCrawl-v0``, the policy outputs the desired motor angles in rad directly. That action box
is not normalised, but it spans only about ±3 rad (O(1), what SB3's Gaussian handles); instead
of rescaling it (a policy that could then not be evaluated on ``BertCrawl-v0`` as it is), the
Gaussian's mean is initialised at the standing pose (bias of the last layer, zero weights) with
a small std, so the untrained policy stands rather than collapses. For SAC the tanh-squashed
mean is initialised at the same pose. Either way, each episode's terrain is drawn from
``--suite`` with a fresh terrain seed (:class:`bert_gym.wrappers.SuiteTerrainWrapper`); the
suite's own seeded entries stay held out for the final evaluation. ``--curriculum`` raises the
suite's difficulty ceiling linearly from 0.25 to 1 over the first 60 % of the steps.

**Near-zero initial residual.** PPO: last layer of the actor zero (mean residual exactly 0),
``log_std_init`` = -1.5 (std 0.22, i.e. about 0.011 rad of exploration at scale 0.05). SAC:
actor mean layer zero and its log-std layer biased to -2 (std 0.14 before the tanh); random
warm-up actions only for ``learning_starts`` = 1000 steps.

**Defaults** (``DEFAULTS``), chosen for a 2-core, ~15 min budget rather than tuned:
PPO ``n_steps`` 1024 per env, ``batch_size`` 256, ``n_epochs`` 5, ``learning_rate`` 3e-4,
``gamma`` 0.99, ``gae_lambda`` 0.95, ``clip_range`` 0.2, networks [64, 64] (tanh);
SAC ``learning_rate`` 3e-4, ``buffer_size`` 200 000, ``batch_size`` 256, ``tau`` 0.005,
``gamma`` 0.99, ``train_freq`` 1, ``gradient_steps`` 1, networks [64, 64] (ReLU). Training
episodes last ``--time-limit`` 30 s (1500 control steps at 50 Hz).

**Outputs** in ``--out``: ``model.zip`` + ``model.json`` (sidecar ``{"algo", "env_id",
"env_kwargs"}``, what ``bert-crawl evaluate --policy`` reads), ``checkpoints/step_N.zip`` (+
sidecars, every ``--checkpoint-every`` env steps and every ``--checkpoint-minutes`` of wall
time), ``progress.csv`` (SB3's logger, also on stdout), ``monitor.csv`` (one row per episode:
reward, length, time, distance), ``eval.json`` / ``eval.md`` (the policy and the expert on the
held-out suite entries) and ``config.json``.

**One run per folder.** A ``--out`` that holds files is refused before anything is written;
``--overwrite`` removes an earlier run's files (those above) and keeps everything else. Every
option, ``--hp`` setting and ``--gait-init`` entry is checked first
(:mod:`policies.learning.train_args`). **Ctrl-C** ends the training: the model as it is is saved
to ``model.zip`` (+ sidecar), ``config.json`` says ``"interrupted": true``, the path is printed
and the exit status is 130.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import math
import signal
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import terrains
from bert_gym import model as bert_model
from policies.learning.residual import (
    DEFAULT_MARGIN_WEIGHT,
    DEFAULT_RESIDUAL_SCALE,
    GAIT_OPTIONS,
    gait_entries,
)
from policies.learning.train_args import (
    CHECKPOINT_DIR,
    check_gait_init,
    check_hp,
    check_options,
    prepare_out,
)
from policies.learning.train_args import add_arguments as add_arguments  # the CLI reads it here
from policies.learning.train_eval import (
    eval_entries,
    evaluate_on_suite,
    markdown_table,
    summarise,
)
from policies.saved import save_model
from policies.usage import EXIT_USAGE, UsageError, parse_env_kwargs

EXIT_INTERRUPTED = 130  # Ctrl-C: the model as it was is saved

RESIDUAL_ENV = "BertCrawlResidual-v0"
PLAIN_ENV = "BertCrawl-v0"
PPO_LOG_STD_INIT = -1.5  # initial log std of PPO's Gaussian (normalised residual units)
SAC_LOG_STD_BIAS = -2.0  # initial log std of SAC's Gaussian before the tanh squash
PLAIN_LOG_STD_INIT = math.log(0.05)  # rad: exploration of the from-scratch policy around the pose
CURRICULUM_START = 0.25  # initial difficulty ceiling of --curriculum
CURRICULUM_END_FRACTION = 0.6  # fraction of the steps after which every difficulty is allowed

DEFAULTS: dict[str, dict[str, Any]] = {
    "ppo": {
        "n_steps": 1024,
        "batch_size": 256,
        "n_epochs": 5,
        "learning_rate": 3e-4,
        "gamma": 0.99,
        "gae_lambda": 0.95,
        "clip_range": 0.2,
        "ent_coef": 0.0,
        "net_arch": [64, 64],
        "log_std_init": None,  # None: PPO_LOG_STD_INIT (residual) or PLAIN_LOG_STD_INIT
    },
    "sac": {
        "learning_rate": 3e-4,
        "buffer_size": 200_000,
        "batch_size": 256,
        "tau": 0.005,
        "gamma": 0.99,
        "train_freq": 1,
        "gradient_steps": 1,
        "learning_starts": 1000,
        "net_arch": [64, 64],
    },
}


# --- environments ---------------------------------------------------------------------------
def env_kwargs_for(
    residual: bool,
    time_limit: float,
    residual_scale: float = DEFAULT_RESIDUAL_SCALE,
    gait: str = "off",
) -> dict[str, Any]:
    """The env kwargs stored in the sidecar: what a saved model needs, without the terrain
    (evaluation chooses that). ``gait``: ``"off"`` (joint residual), ``"with"`` (joint and
    gait-level residual) or ``"only"`` (the gait-level residual alone)."""
    kwargs: dict[str, Any] = {"time_limit": float(time_limit)}
    if residual:
        kwargs.update(
            residual_scale=float(residual_scale), include_expert_action=True, include_phase=True
        )
        if gait != "off":
            kwargs.update(gait_residual=True, joint_residual=gait == "with")
    return kwargs


def make_env_fn(
    env_id: str, env_kwargs: dict[str, Any], suite: str, max_difficulty: float = 1.0
) -> Callable[[], gym.Env]:
    """A picklable thunk building ``env_id`` with per-episode terrains from ``suite``."""

    def thunk() -> gym.Env:
        import policies.learning.residual  # noqa: F401  (registers the residual id)
        from bert_gym.wrappers import make_suite_env

        if env_id == RESIDUAL_ENV:
            return gym.make(
                env_id, terrain_suite=suite, max_difficulty=max_difficulty, **env_kwargs
            )
        return make_suite_env(terrain_suite=suite, max_difficulty=max_difficulty, **env_kwargs)

    return thunk


def make_vec_env(
    env_id: str,
    env_kwargs: dict[str, Any],
    suite: str,
    n_envs: int,
    seed: int,
    monitor_path: str | None = None,
    max_difficulty: float = 1.0,
    gamma: float = 0.99,
):
    """``n_envs`` copies (SubprocVecEnv for more than one), seeded ``seed + i``, in a VecMonitor
    that records each episode's reward, length and ``distance`` (m), in a VecNormalize that
    scales rewards only (returns of O(100) otherwise dominate the value loss; observations are
    left raw so a saved model needs no statistics to be evaluated)."""
    from stable_baselines3.common.vec_env import (
        DummyVecEnv,
        SubprocVecEnv,
        VecMonitor,
        VecNormalize,
    )

    fns = [make_env_fn(env_id, env_kwargs, suite, max_difficulty) for _ in range(n_envs)]
    vec = SubprocVecEnv(fns, start_method="spawn") if n_envs > 1 else DummyVecEnv(fns)
    vec.seed(seed)
    vec = VecMonitor(vec, filename=monitor_path, info_keywords=("distance",))
    return VecNormalize(vec, norm_obs=False, norm_reward=True, gamma=gamma)


# --- models ---------------------------------------------------------------------------------
def _standing_command() -> np.ndarray:
    """Servo set-points (rad) of the default standing pose, the plain policy's initial mean."""
    return np.asarray(bert_model.standing_pose().servo_command, dtype=np.float64)


def build_model(
    algo: str,
    env,
    residual: bool,
    seed: int,
    overrides: dict[str, Any] | None = None,
    gait_init: list[float] | None = None,
):
    """An SB3 model for ``env`` with ``DEFAULTS[algo]`` (updated by ``overrides``), its actor's
    output initialised near a zero residual (or at the standing pose for ``residual=False``);
    ``gait_init`` (PPO) sets the mean of the last entries, the gait-level residual's."""
    import torch
    from stable_baselines3 import PPO, SAC

    hp = {**DEFAULTS[algo], **(overrides or {})}
    net_arch = hp.pop("net_arch")
    if algo == "ppo":
        log_std = hp.pop("log_std_init")
        if log_std is None:
            log_std = PPO_LOG_STD_INIT if residual else PLAIN_LOG_STD_INIT
        policy_kwargs = {"net_arch": net_arch, "log_std_init": log_std}
        m = PPO("MlpPolicy", env, seed=seed, policy_kwargs=policy_kwargs, verbose=0, **hp)
        layer = m.policy.action_net
        with torch.no_grad():
            layer.weight.zero_()
            bias = np.zeros(layer.bias.shape) if residual else _standing_command()
            if gait_init is not None:
                bias[len(bias) - len(gait_init) :] = gait_init
            layer.bias.copy_(torch.as_tensor(bias, dtype=layer.bias.dtype))
        return m
    m = SAC("MlpPolicy", env, seed=seed, policy_kwargs={"net_arch": net_arch}, verbose=0, **hp)
    actor = m.policy.actor
    with torch.no_grad():
        actor.mu.weight.zero_()
        if residual:
            actor.mu.bias.zero_()
        else:  # tanh-squashed mean at the standing pose, in SB3's [-1, 1] action scaling
            scaled = m.policy.scale_action(_standing_command().astype(np.float32))
            mean = np.arctanh(np.clip(scaled, -0.999, 0.999))
            actor.mu.bias.copy_(torch.as_tensor(mean, dtype=actor.mu.bias.dtype))
        actor.log_std.weight.zero_()
        actor.log_std.bias.fill_(SAC_LOG_STD_BIAS)
    return m


# --- callbacks --------------------------------------------------------------------------------
def _callbacks(
    out: Path,
    every: int,
    algo: str,
    env_id: str,
    env_kwargs: dict[str, Any],
    total: int,
    curriculum: bool,
    max_seconds: float = math.inf,
    every_seconds: float = math.inf,
):
    """The training's one callback: the curriculum, checkpoints every ``every`` env steps and
    every ``every_seconds`` of wall time, and the wall-clock cap ``max_seconds``."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Checkpoints(BaseCallback):
        """Save model + sidecar every ``every`` env steps and every ``every_seconds``, log the
        curriculum level, stop at ``max_seconds``."""

        def __init__(self) -> None:
            super().__init__()
            self._next = every
            self._level = None
            self._t0 = self._saved_at = time.perf_counter()

        def _on_step(self) -> bool:
            if curriculum:
                self._curriculum()
            now = time.perf_counter()
            if self.num_timesteps >= self._next or now - self._saved_at >= every_seconds:
                name = out / CHECKPOINT_DIR / f"step_{self.num_timesteps}"
                save_model(self.model, name, algo, env_id, env_kwargs)
                self._saved_at = now
                while self._next <= self.num_timesteps:
                    self._next += every
            if now - self._t0 > max_seconds:
                print(f"wall-clock cap reached after {self.num_timesteps} steps")
                return False
            return True

        def _curriculum(self) -> None:
            frac = min(1.0, self.num_timesteps / (CURRICULUM_END_FRACTION * total))
            level = round(CURRICULUM_START + (1.0 - CURRICULUM_START) * frac, 2)
            if level != self._level:
                self.training_env.env_method("set_max_difficulty", level)
                self._level = level
            self.logger.record("train/max_difficulty", level)

    return [Checkpoints()]


# --- command line -----------------------------------------------------------------------------
def _logger(out: Path, tensorboard: str | None, algo: str) -> Any:
    """SB3's logger: ``progress.csv`` in ``out`` and stdout, and with ``tensorboard`` a
    TensorBoard run ``<tensorboard>/<ALGO>_<n>`` as SB3's ``tensorboard_log`` names them."""
    from stable_baselines3.common.logger import configure, make_output_format
    from stable_baselines3.common.utils import get_latest_run_id

    logger = configure(str(out), ["csv", "stdout"])
    if tensorboard is not None:
        name = algo.upper()
        run = Path(tensorboard) / f"{name}_{get_latest_run_id(tensorboard, name) + 1}"
        logger.output_formats.append(make_output_format("tensorboard", str(run)))
    return logger


def _fail(message: str) -> int:
    sys.stderr.write(f"bert-crawl train: error: {message}\n")
    return EXIT_USAGE


@dataclasses.dataclass
class _Setup:
    """A checked training run: its envs' arguments, ``config.json`` and where it goes."""

    out: Path
    env_id: str
    env_kwargs: dict[str, Any]  # the sidecar's: what evaluation rebuilds
    train_kwargs: dict[str, Any]  # the training env's (the gait-only residual: per gait step)
    overrides: dict[str, Any]
    gait_init: list[float] | None
    entries: list[dict[str, Any]]
    config: dict[str, Any]


def _setup(args: argparse.Namespace) -> _Setup:
    """Check every option and the output folder (UsageError), before anything is written."""
    check_options(args)
    try:
        entries = terrains.suite(args.suite)
    except ValueError as err:
        raise UsageError(str(err)) from None
    overrides = check_hp(args.hp, DEFAULTS[args.algo], args.algo)
    env_id = RESIDUAL_ENV if args.residual else PLAIN_ENV
    if args.gait != "off" and not args.residual:
        raise UsageError("--gait needs the residual (drop --no-residual)")
    env_kwargs = env_kwargs_for(args.residual, args.time_limit, args.residual_scale, args.gait)
    extra = [name for name in GAIT_OPTIONS if getattr(args, name)]
    if extra and args.gait == "off":  # one more gait entry each, in this order (residual.py)
        raise UsageError(f"--{extra[0].replace('_', '-')} needs --gait with or only")
    env_kwargs.update(dict.fromkeys(extra, True))
    # e.g. a randomisation of the robot, for every training and evaluation env
    env_kwargs.update(parse_env_kwargs(args.env_kwargs))
    n_gait = len(gait_entries(**dict.fromkeys(extra, True)))
    gait_init = check_gait_init(args.gait_init, n_gait, args.gait, args.algo)
    if args.residual and args.margin_weight != DEFAULT_MARGIN_WEIGHT:
        env_kwargs["margin_weight"] = float(args.margin_weight)
    # the gait-only residual trains one decision per gait step (GaitStepWrapper) and is
    # evaluated, like every model, in the tick-rate env its sidecar names
    per_step = {"per_gait_step": True, "stop_penalty": float(args.stop_penalty)}
    config = {
        "algo": args.algo,
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "suite": args.suite,
        "timesteps": args.timesteps,
        "envs": args.envs,
        "seed": args.seed,
        "curriculum": args.curriculum,
        "gait_init": gait_init,
        "hyperparameters": {**DEFAULTS[args.algo], **overrides},
    }
    out = Path(args.out)
    kept = prepare_out(out, args.overwrite)  # the last check: it removes an earlier run's files
    if kept:
        print(f"bert-crawl train: kept {len(kept)} files in {out} that it did not write")
    train_kwargs = env_kwargs | (per_step if args.gait == "only" else {})
    return _Setup(out, env_id, env_kwargs, train_kwargs, overrides, gait_init, entries, config)


def run(args: argparse.Namespace) -> int:
    """Train, save, evaluate; returns the exit status (130 after Ctrl-C, the model saved)."""
    try:
        setup = _setup(args)
    except UsageError as err:
        return _fail(str(err))
    out, config = setup.out, setup.config
    _write_config(out, config)
    try:
        model, wall, interrupted = _learn(args, setup)
    except KeyboardInterrupt:  # before the first step: there is no model yet
        sys.stderr.write("bert-crawl train: interrupted before training started; no model\n")
        return EXIT_INTERRUPTED
    path = _save(model, out / "model", args.algo, setup.env_id, setup.env_kwargs)
    config["train_wall_time_s"] = wall
    config["trained_timesteps"] = int(model.num_timesteps)
    config["interrupted"] = interrupted
    _write_config(out, config)
    if interrupted:
        sys.stderr.write(
            f"bert-crawl train: interrupted after {model.num_timesteps} steps; saved {path}\n"
        )
        return EXIT_INTERRUPTED
    print(f"trained {model.num_timesteps} steps in {wall:.0f} s; saved {path}")
    n_eval = eval_entries(args.eval_entries, len(setup.entries), args.timesteps, args.time_limit)
    if n_eval > 0:
        _final_evaluation(args, setup, model, setup.entries[:n_eval])
    return 0


def _write_config(out: Path, config: dict[str, Any]) -> None:
    (out / "config.json").write_text(json.dumps(config, indent=2) + "\n")


def _learn(args: argparse.Namespace, setup: _Setup) -> tuple[Any, float, bool]:
    """Train in ``setup.out``: ``(model, wall time s, interrupted)``; Ctrl-C ends the training
    and keeps the model as it is."""
    import torch

    torch.set_num_threads(1)  # small networks: threads only fight the simulators for cores
    start_level = CURRICULUM_START if args.curriculum else 1.0
    monitor = str(setup.out / "monitor.csv")
    vec = make_vec_env(
        setup.env_id, setup.train_kwargs, args.suite, args.envs, args.seed, monitor, start_level
    )
    interrupted = False
    t0 = time.perf_counter()
    try:
        model = build_model(
            args.algo, vec, args.residual, args.seed, setup.overrides, setup.gait_init
        )
        model.set_logger(_logger(setup.out, args.tensorboard, args.algo))
        callbacks = _callbacks(
            setup.out,
            args.checkpoint_every,
            args.algo,
            setup.env_id,
            setup.env_kwargs,
            args.timesteps,
            args.curriculum,
            60.0 * args.max_minutes if args.max_minutes is not None else math.inf,
            60.0 * args.checkpoint_minutes,
        )
        try:
            model.learn(args.timesteps, callback=callbacks, progress_bar=not args.no_progress)
        except KeyboardInterrupt:
            interrupted = True
    finally:
        with contextlib.suppress(Exception) if interrupted else contextlib.nullcontext():
            vec.close()  # after Ctrl-C the subprocess envs may be gone already
    return model, time.perf_counter() - t0, interrupted


def _save(model: Any, path: Path, algo: str, env_id: str, env_kwargs: dict[str, Any]) -> Path:
    """:func:`policies.saved.save_model`, with a second Ctrl-C held off until it is done."""
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        return save_model(model, path, algo, env_id, env_kwargs)
    finally:
        signal.signal(signal.SIGINT, previous)


def _final_evaluation(
    args: argparse.Namespace, setup: _Setup, model: Any, held_out: list[dict[str, Any]]
) -> None:
    """The policy and the expert on the held-out entries: ``eval.json``, ``eval.md``."""
    t0 = time.perf_counter()
    base_kwargs = {"time_limit": float(args.time_limit)}
    name = args.algo + (" residual" if args.residual else " scratch")
    rows = {
        "expert": evaluate_on_suite(None, PLAIN_ENV, base_kwargs, held_out),
        name: evaluate_on_suite(model, setup.env_id, setup.env_kwargs, held_out),
    }
    summaries = {n: summarise(r) for n, r in rows.items()}
    (setup.out / "eval.json").write_text(
        json.dumps({"rows": rows, "summary": summaries}, indent=2) + "\n"
    )
    table = markdown_table(summaries)
    (setup.out / "eval.md").write_text(table)
    print(table + f"(evaluated in {time.perf_counter() - t0:.0f} s)")


# --- learning curves ----------------------------------------------------------------------------
def read_monitor(run_dir: str | Path) -> dict[str, np.ndarray]:
    """Episodes of a run's ``monitor.csv``: ``steps`` (env steps at the episode's end),
    ``reward``, ``length`` (steps), ``time`` (s since start) and ``distance`` (m)."""
    import csv

    with open(Path(run_dir) / "monitor.csv") as f:
        f.readline()  # SB3's JSON comment line
        rows = list(csv.DictReader(f))
    length = np.array([float(r["l"]) for r in rows])
    return {
        "steps": np.cumsum(length),
        "reward": np.array([float(r["r"]) for r in rows]),
        "length": length,
        "time": np.array([float(r["t"]) for r in rows]),
        "distance": np.array([float(r["distance"]) for r in rows]),
    }


def plot_learning_curves(
    runs: dict[str, str | Path], path: str | Path | None = None, window: int = 10
):
    """Episode return and distance (m) against env steps for each run (moving average over
    ``window`` episodes, raw episodes faint); saved to ``path`` if given. Returns the figure."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for name, run_dir in runs.items():
        m = read_monitor(run_dir)
        for ax, key in zip(axes, ("reward", "distance"), strict=True):
            (line,) = ax.plot(m["steps"], m[key], alpha=0.25)
            if len(m[key]) >= window:
                smooth = np.convolve(m[key], np.ones(window) / window, mode="valid")
                ax.plot(m["steps"][window - 1 :], smooth, color=line.get_color(), label=name)
            else:
                line.set_label(name)
    axes[0].set_ylabel("episode return")
    axes[1].set_ylabel("distance per episode (m)")
    for ax in axes:
        ax.set_xlabel("env steps")
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig
