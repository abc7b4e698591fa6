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
sidecars), ``progress.csv`` (SB3's logger, also on stdout), ``monitor.csv`` (one row per
episode: reward, length, time, distance), ``eval.json`` / ``eval.md`` (the policy and the
expert on the held-out suite entries) and ``config.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import terrains
from bert_gym import model as bert_model
from bert_gym.env import DEFAULT_CONTROL_FREQUENCY
from policies.learning.residual import (
    DEFAULT_MARGIN_WEIGHT,
    DEFAULT_RESIDUAL_SCALE,
    GAIT_RESIDUAL_EXPONENTS,
)
from policies.saved import ALGOS, save_model
from policies.usage import EXIT_USAGE, UsageError, parse_env_kwargs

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
):
    from stable_baselines3.common.callbacks import BaseCallback

    class Checkpoints(BaseCallback):
        """Save model + sidecar every ``every`` env steps and log the curriculum level."""

        def __init__(self) -> None:
            super().__init__()
            self._next = every
            self._level = None
            self._t0 = time.perf_counter()

        def _on_step(self) -> bool:
            if curriculum:
                frac = min(1.0, self.num_timesteps / (CURRICULUM_END_FRACTION * total))
                level = round(CURRICULUM_START + (1.0 - CURRICULUM_START) * frac, 2)
                if level != self._level:
                    self.training_env.env_method("set_max_difficulty", level)
                    self._level = level
                self.logger.record("train/max_difficulty", level)
            if self.num_timesteps >= self._next:
                name = out / "checkpoints" / f"step_{self.num_timesteps}"
                save_model(self.model, name, algo, env_id, env_kwargs)
                self._next += every
            if time.perf_counter() - self._t0 > max_seconds:
                print(f"wall-clock cap reached after {self.num_timesteps} steps")
                return False
            return True

    return [Checkpoints()]


# --- evaluation -------------------------------------------------------------------------------
EVAL_FRACTION = 0.25  # the final evaluation simulates at most this fraction of the training


def eval_entries(requested: int | None, available: int, timesteps: int, time_limit: float) -> int:
    """How many suite entries the final evaluation runs: ``requested`` (clamped to the suite),
    or by default as many as keep its simulated time (expert and policy, ``time_limit`` s each
    per entry) within :data:`EVAL_FRACTION` of the training's (``timesteps`` at 50 Hz), at
    least one."""
    if requested is not None:
        return min(max(0, requested), available)
    budget = EVAL_FRACTION * timesteps / DEFAULT_CONTROL_FREQUENCY
    return min(available, max(1, int(budget // (2.0 * time_limit))))


def evaluate_on_suite(
    policy: Any,
    env_id: str,
    env_kwargs: dict[str, Any],
    entries: list[dict[str, Any]],
    seed: int = 0,
) -> list[dict[str, Any]]:
    """Run ``policy`` (an SB3 model, or None for the expert on plain BertCrawl-v0) once on each
    suite entry with :func:`policies.harness.run_episode`, until the entry's course is crossed
    or the episode ends; one row per entry. A quick check for the end of training with the
    evaluation's one definition of success (:func:`policies.evaluation.records.classify`): the
    course crossed (:func:`~policies.evaluation.courses.crossing_goal` m of trunk travel) within
    ``env_kwargs["time_limit"]``, without a fall or a controller stop."""
    import bert_gym  # noqa: F401
    from policies.crawl.policy import CrawlPolicy
    from policies.evaluation.courses import crossing_goal
    from policies.evaluation.episodes import stop_condition
    from policies.evaluation.records import classify
    from policies.harness import run_episode

    rows = []
    for entry in entries:
        goal = crossing_goal(entry)
        actor = CrawlPolicy() if policy is None else policy
        env = gym.make(env_id, terrain=entry, **env_kwargs)
        try:
            traj = run_episode(env, actor, seed=seed, until=stop_condition(actor, goal))
        finally:
            env.close()
        margins = traj.margins
        rows.append(
            {
                "terrain": entry["name"],
                "goal_m": goal,
                "success": classify(traj, goal)[0] == "success",
                "fell": bool(traj.terminated),
                "distance_m": traj.distance,
                "speed_mm_s": 1e3 * traj.speed,
                "min_sm_mm": 1e3 * float(margins.min()) if margins.size else float("nan"),
                "median_sm_mm": 1e3 * float(np.median(margins)) if margins.size else float("nan"),
                "liftoffs": int(margins.size),
            }
        )
    return rows


def summarise(rows: list[dict[str, Any]]) -> dict[str, float]:
    """Suite-level columns: success rate (courses crossed, as ``bert-crawl evaluate`` counts
    them), mean distance (m) and speed (mm/s), min and median stability margin at lift-off over
    all entries (mm), falls."""

    def finite(key: str) -> np.ndarray:
        v = np.array([r[key] for r in rows], dtype=float)
        return v[np.isfinite(v)]

    mins, meds = finite("min_sm_mm"), finite("median_sm_mm")
    return {
        "episodes": len(rows),
        "success": float(np.mean([r["success"] for r in rows])),
        "distance_m": float(np.mean([r["distance_m"] for r in rows])),
        "speed_mm_s": float(np.mean([r["speed_mm_s"] for r in rows])),
        "min_sm_mm": float(mins.min()) if mins.size else float("nan"),
        "median_sm_mm": float(np.median(meds)) if meds.size else float("nan"),
        "falls": int(sum(r["fell"] for r in rows)),
    }


def markdown_table(summaries: dict[str, dict[str, float]]) -> str:
    """A markdown table of :func:`summarise` results, one row per policy."""
    head = (
        "| policy | episodes | crossed | distance (m) | speed (mm/s) | min SM (mm) "
        "| median SM (mm) | falls |"
    )
    lines = [head, "|" + "---|" * 8]
    for name, s in summaries.items():
        lines.append(
            f"| {name} | {s['episodes']} | {s['success']:.2f} | {s['distance_m']:.4f} | "
            f"{s['speed_mm_s']:.2f} | {s['min_sm_mm']:.1f} | {s['median_sm_mm']:.1f} | "
            f"{s['falls']} |"
        )
    return "\n".join(lines) + "\n"


# --- command line -----------------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``bert-crawl train``."""
    add = parser.add_argument
    parser.add_argument("--algo", choices=ALGOS, default="ppo", help="SB3 algorithm")
    parser.add_argument(
        "--residual",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="residual on the thesis controller (default) or raw motor angles from scratch",
    )
    parser.add_argument("--suite", default="rough", help="terrain suite (default rough)")
    parser.add_argument("--timesteps", type=int, default=200_000, help="env steps in total")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--envs", type=int, default=1, help="parallel envs (subprocesses if >1)")
    parser.add_argument("--seed", type=int, default=0, help="training seed")
    parser.add_argument("--curriculum", action="store_true", help="difficulty curriculum")
    parser.add_argument(
        "--residual-scale",
        type=float,
        default=DEFAULT_RESIDUAL_SCALE,
        help=f"rad per unit residual (default {DEFAULT_RESIDUAL_SCALE:g})",
    )
    add("--time-limit", type=float, default=30.0, help="episode length, s (default 30)")
    parser.add_argument(
        "--checkpoint-every", type=int, default=50_000, help="env steps between checkpoints"
    )
    parser.add_argument(
        "--eval-entries",
        type=int,
        default=None,
        help="evaluate on the first N suite entries (0 skips; default: as many as keep the "
        f"evaluation's simulated time within {EVAL_FRACTION:g} of the training's, at least 1)",
    )
    parser.add_argument(
        "--hp", default="{}", help="JSON overrides of the defaults, e.g. '{\"n_steps\": 64}'"
    )
    parser.add_argument(
        "--max-minutes", type=float, default=None, help="wall-clock cap on training, min"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--env-kwargs",
        metavar="JSON",
        default=None,
        help='env arguments for every env, saved in the sidecar, e.g. \'{"randomize": "default"}\'',
    )
    parser.add_argument(
        "--margin-weight",
        type=float,
        default=DEFAULT_MARGIN_WEIGHT,
        help=f"reward per cm of SM short of the threshold at a lift-off (default "
        f"{DEFAULT_MARGIN_WEIGHT})",
    )
    parser.add_argument(
        "--gait",
        choices=("off", "with", "only"),
        default="off",
        help="gait-level residual (pace, margin target, stride): off, with the joint residual, "
        "or only (one action per gait step while training)",
    )
    add("--gait-overlap", action="store_true", help="a 4th gait entry: overlapped phases")
    add("--gait-height", action="store_true", help="a gait entry after those: body height")
    add("--stop-penalty", type=float, default=0.0, help="--gait only: cost of a controller stop")
    add("--gait-init", help="JSON list: the gait entries' initial mean, e.g. '[0, 0, 0, 0.5]'")


def _fail(message: str) -> int:
    sys.stderr.write(f"bert-crawl train: error: {message}\n")
    return EXIT_USAGE


def run(args: argparse.Namespace) -> int:
    """Train, save, evaluate; returns the exit status."""
    if args.timesteps <= 0:
        return _fail(f"--timesteps must be a positive integer, got {args.timesteps}")
    if args.envs <= 0:
        return _fail(f"--envs must be a positive integer, got {args.envs}")
    if not args.residual_scale > 0 or not math.isfinite(args.residual_scale):
        return _fail(
            f"--residual-scale must be a positive number of rad, got {args.residual_scale}"
        )
    if not args.time_limit > 0:
        return _fail(f"--time-limit must be positive (s), got {args.time_limit}")
    if args.max_minutes is not None and not args.max_minutes > 0:
        return _fail(f"--max-minutes must be positive, got {args.max_minutes}")
    if args.checkpoint_every <= 0:
        return _fail(f"--checkpoint-every must be positive, got {args.checkpoint_every}")
    try:
        entries = terrains.suite(args.suite)
    except ValueError as err:
        return _fail(str(err))
    try:
        overrides = json.loads(args.hp)
        if not isinstance(overrides, dict):
            raise ValueError
    except ValueError:
        return _fail(f"--hp must be a JSON object, got {args.hp!r}")
    unknown = set(overrides) - set(DEFAULTS[args.algo])
    if unknown:
        return _fail(f"--hp: unknown {args.algo} setting(s) {sorted(unknown)}")
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        return _fail(f"--out {args.out!r}: {err.strerror}")

    import torch
    from stable_baselines3.common.logger import configure

    torch.set_num_threads(1)  # small networks: threads only fight the simulators for cores

    env_id = RESIDUAL_ENV if args.residual else PLAIN_ENV
    if args.gait != "off" and not args.residual:
        return _fail("--gait needs the residual (drop --no-residual)")
    for name in ("margin_weight", "stop_penalty"):
        if not (math.isfinite(getattr(args, name)) and getattr(args, name) >= 0):
            flag = "--" + name.replace("_", "-")
            return _fail(f"{flag} must be a number >= 0, got {getattr(args, name)}")
    env_kwargs = env_kwargs_for(args.residual, args.time_limit, args.residual_scale, args.gait)
    extra = [name for name in ("gait_overlap", "gait_height") if getattr(args, name)]
    if extra and args.gait == "off":  # one more gait entry each, in this order (residual.py)
        return _fail(f"--{extra[0].replace('_', '-')} needs --gait with or only")
    env_kwargs.update(dict.fromkeys(extra, True))
    try:  # e.g. a randomisation of the robot, for every training and evaluation env
        env_kwargs.update(parse_env_kwargs(args.env_kwargs))
    except UsageError as err:
        return _fail(str(err))
    gait_init = None
    if args.gait_init is not None:
        n_gait = len(GAIT_RESIDUAL_EXPONENTS) + len(extra)
        try:
            gait_init = [float(v) for v in json.loads(args.gait_init)]
        except (ValueError, TypeError):
            gait_init = []
        inside = all(-1 <= v <= 1 for v in gait_init)  # False for NaN too
        if args.gait == "off" or len(gait_init) != n_gait or not inside:
            n_numbers = f"{n_gait} numbers in [-1, 1] (with --gait)"
            return _fail(f"--gait-init must be a JSON list of {n_numbers}, got {args.gait_init!r}")
        if args.algo != "ppo":
            return _fail("--gait-init is for --algo ppo")
    if args.residual and args.margin_weight != DEFAULT_MARGIN_WEIGHT:
        env_kwargs["margin_weight"] = float(args.margin_weight)
    # the gait-only residual trains one decision per gait step (GaitStepWrapper) and is
    # evaluated, like every model, in the tick-rate env its sidecar names
    per_step = {"per_gait_step": True, "stop_penalty": float(args.stop_penalty)}
    train_kwargs = env_kwargs | (per_step if args.gait == "only" else {})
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
    (out / "config.json").write_text(json.dumps(config, indent=2) + "\n")
    start_level = CURRICULUM_START if args.curriculum else 1.0
    monitor = str(out / "monitor.csv")
    vec = make_vec_env(env_id, train_kwargs, args.suite, args.envs, args.seed, monitor, start_level)
    try:
        model = build_model(args.algo, vec, args.residual, args.seed, overrides, gait_init)
        model.set_logger(configure(str(out), ["csv", "stdout"]))
        callbacks = _callbacks(
            out,
            args.checkpoint_every,
            args.algo,
            env_id,
            env_kwargs,
            args.timesteps,
            args.curriculum,
            60.0 * args.max_minutes if args.max_minutes is not None else math.inf,
        )
        t0 = time.perf_counter()
        model.learn(args.timesteps, callback=callbacks, progress_bar=not args.no_progress)
        wall = time.perf_counter() - t0
    finally:
        vec.close()
    path = save_model(model, out / "model", args.algo, env_id, env_kwargs)
    config["train_wall_time_s"] = wall
    config["trained_timesteps"] = int(model.num_timesteps)
    (out / "config.json").write_text(json.dumps(config, indent=2) + "\n")
    print(f"trained {model.num_timesteps} steps in {wall:.0f} s; saved {path}")

    n_eval = eval_entries(args.eval_entries, len(entries), args.timesteps, args.time_limit)
    if n_eval == 0:
        return 0
    held_out = entries[:n_eval]
    t0 = time.perf_counter()
    base_kwargs = {"time_limit": float(args.time_limit)}
    rows = {
        "expert": evaluate_on_suite(None, PLAIN_ENV, base_kwargs, held_out),
        args.algo + (" residual" if args.residual else " scratch"): evaluate_on_suite(
            model, env_id, env_kwargs, held_out
        ),
    }
    summaries = {name: summarise(r) for name, r in rows.items()}
    (out / "eval.json").write_text(
        json.dumps({"rows": rows, "summary": summaries}, indent=2) + "\n"
    )
    table = markdown_table(summaries)
    (out / "eval.md").write_text(table)
    print(table + f"(evaluated in {time.perf_counter() - t0:.0f} s)")
    return 0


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
