"""DAgger (Ross, Gordon and Bagnell 2011) with the thesis controller as the labeller.

    from policies.learning import dagger
    model, stats = dagger.train_dagger(suite="rough", iterations=4, episodes=4)
    bc.save_bc(model, "runs/dagger/model")   # then: bert-crawl evaluate --policy ...model.zip

    bert-crawl imitate --out runs/dagger       # the same from the command line, with a plot
    bert-crawl imitate --learner phase --dataset bert/crawl-crossing/expert-v0 --iterations 1

``learner`` is ``"bc"`` (an SB3 PPO actor, :mod:`policies.learning.bc`) or one of the recurrent
learners of :mod:`policies.sequence` (``"gru"``, ``"phase"``; :mod:`policies.learning.sequence`),
whose GRU state the roll-outs carry across steps and which the loop refits on whole episodes,
with the expert's phase and selected leg recorded beside its actions. ``dataset`` (Minari ids):
iteration 0 fits on the datasets' episodes instead of rolling the expert out (a medium tier's
episodes with the expert's clean actions as labels, ``infos["expert_action"]``).

Iteration ``i`` rolls out the mixture policy that executes the expert's action with probability
``beta_i = beta0 * decay**i`` and the learner's otherwise (iteration 0, ``beta = 1``, is
behavioural cloning), labels *every* visited observation with the expert's action, adds the
pairs to the data set and refits the learner on all of it (:func:`policies.learning.bc.fit_bc`).

The expert is a state machine, so it labels from its own controller run alongside the episode:
at each step it is given the observation the env returned (the current frame, the first 38
entries) and its answer is recorded, whatever was executed. Its planner re-estimates the feet
and the body from the sensors at every phase (thesis §4.4.2), so it labels states off its own
path as it would act there. The learner sees ``history`` observations (newest first,
:class:`bert_gym.wrappers.ObservationHistory`), from which the direction the motors are moving
in, i.e. part of the expert's hidden phase, can be read.

The ``imitation`` library (1.0.1, the newest) pins ``gymnasium~=0.29`` and
``stable-baselines3~=2.2.1``, so it does not install beside Gymnasium 1.x and SB3 2.9; this
module is the compact loop instead.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from bert_gym import observation
from bert_gym.wrappers import MotorDeltaAction
from policies.crawl.policy import CrawlPolicy
from policies.learning import bc, sequence
from policies.usage import EXIT_USAGE, UsageError, check_int, check_positive
from policies.writable import check_folder

DEFAULT_SUITE = "rough"  # terrains of the roll-outs (fresh terrain seeds, the suite held out)
DEFAULT_ITERATIONS = 4  # DAgger iterations (the first is behavioural cloning)
DEFAULT_EPISODES = 4  # roll-outs per iteration
DEFAULT_TIME_LIMIT = 60.0  # s of simulated time per roll-out
DEFAULT_HISTORY = 3  # observations the learner sees, newest first
DEFAULT_BETA0 = 1.0  # probability of executing the expert's action in iteration 0
DEFAULT_DECAY = 0.5  # beta_i = beta0 * decay**i
LEARNERS = ("bc", "gru", "phase")  # bc: memoryless PPO actor; gru, phase: policies.sequence


@dataclasses.dataclass
class IterationStats:
    """One DAgger iteration: its beta, the roll-outs' mean distance (m) and falls, the share of
    executed actions that were the learner's, the data set size, and the learner's fit (MSE on
    all data after the refit: rad^2 for BC, the normalised change of the motor angles for a
    sequence learner) and its error on this iteration's new states before the refit (rad RMS;
    NaN in iteration 0, which has no learner yet). An iteration 0 fitted on a dataset has no
    roll-outs: distance NaN."""

    iteration: int
    beta: float
    distance: float
    falls: int
    learner_share: float
    samples: int
    fit_mse: float
    new_state_rms: float


def rollout(
    env: Any,
    expert: CrawlPolicy,
    learner: Any | None,
    beta: float,
    rng: np.random.Generator,
    seed: int,
    telemetry: list[tuple[int, int]] | None = None,
) -> tuple[np.ndarray, np.ndarray, dict[str, float]]:
    """One episode of the mixture policy; returns the visited observations (learner's view),
    the expert's labels for them (rad; with motor-delta actions, ``env``'s
    :class:`bert_gym.wrappers.MotorDeltaAction`, the actions that command them) and
    ``{"distance", "fell", "learner_share", "rms"}`` (``rms`` in rad). The learner's recurrent
    state, if it has one, is carried across the steps (SB3's ``predict`` signature).
    ``telemetry``, if given, receives the expert's (phase, selected leg) of every label."""
    obs, _ = env.reset(seed=seed)
    expert.reset()
    delta = _motor_delta(env)
    unit = 1.0 if delta is None else delta.scale  # rad per action unit
    observations, labels, errors = [], [], []
    executed_learner = 0
    terminated = truncated = False
    info: dict[str, Any] = {"distance": 0.0}
    state, first = None, np.array([True])
    while not (terminated or truncated):
        label, _ = expert.predict(obs[: observation.SIZE])
        if telemetry is not None:
            telemetry.append(
                (int(expert.telemetry[0].phase), int(expert.telemetry[0].selected_leg))
            )
        if delta is not None:
            label = delta.delta(obs, label)
        observations.append(obs)
        labels.append(label)
        action = label
        if learner is not None:
            guess, state = learner.predict(
                obs, state=state, episode_start=first, deterministic=True
            )
            first = np.array([False])
            errors.append(float(np.mean(((guess - label) * unit) ** 2)))
            if rng.random() >= beta:
                action, executed_learner = guess, executed_learner + 1
        obs, _, terminated, truncated, info = env.step(action)
    stats = {
        "distance": float(info["distance"]),
        "fell": bool(terminated),
        "learner_share": executed_learner / max(1, len(labels)),
        "rms": float(np.sqrt(np.mean(errors))) if errors else float("nan"),
    }
    return np.asarray(observations, np.float32), np.asarray(labels, np.float32), stats


def _motor_delta(env: Any) -> MotorDeltaAction | None:
    """The :class:`bert_gym.wrappers.MotorDeltaAction` in ``env``'s wrapper chain, or None."""
    while not isinstance(env, MotorDeltaAction):
        if not hasattr(env, "env"):
            return None
        env = env.env
    return env


def train_dagger(
    suite: str = DEFAULT_SUITE,
    iterations: int = DEFAULT_ITERATIONS,
    episodes: int = DEFAULT_EPISODES,
    time_limit: float = DEFAULT_TIME_LIMIT,
    history: int | None = None,
    beta0: float = DEFAULT_BETA0,
    decay: float = DEFAULT_DECAY,
    seed: int = 0,
    progress: bool = False,
    motor_delta: float | None = None,
    learner: str = "bc",
    dataset: str | list[str] | None = None,
    **fit_overrides: Any,
) -> tuple[Any, list[IterationStats]]:
    """Run DAgger; returns the final learner (saved with :func:`save_learner`) and one
    :class:`IterationStats` per iteration. ``learner`` is one of :data:`LEARNERS`;
    ``history`` the observations a BC learner sees (default :data:`DEFAULT_HISTORY`; a sequence
    learner sees one, its GRU the rest). ``motor_delta`` (rad per unit, BC only): the learner's
    action changes the motor angles it sees (:class:`bert_gym.wrappers.MotorDeltaAction`)
    instead of setting them. ``dataset``: Minari dataset ids whose episodes are iteration 0's
    data, in place of expert roll-outs; the saved learner's env then keeps the datasets' episode
    time limit (their metadata's), not the roll-outs' ``time_limit``.

    ``fit_overrides`` go to :func:`policies.learning.bc.fit_bc` or
    :func:`policies.learning.sequence.fit_sequence` (e.g. ``epochs``)."""
    from tqdm import tqdm

    from bert_gym.wrappers import make_suite_env

    history = _check_learner(learner, history, motor_delta, dataset)
    iterations = check_int("iterations", iterations, 1)
    episodes = check_int("episodes", episodes, 1)
    time_limit = check_positive("time_limit", time_limit)
    seed = check_int("seed", seed, 0)
    for name, value in (("beta0", beta0), ("decay", decay)):
        if isinstance(value, bool) or not isinstance(value, int | float) or not 0 <= value <= 1:
            raise ValueError(f"{name} must be a number in [0, 1], got {value!r}")
    env = make_suite_env(
        terrain_suite=suite, time_limit=time_limit, history=history, motor_delta=motor_delta
    )
    rng = np.random.default_rng(seed)
    expert = CrawlPolicy()
    data: list[sequence.Demonstration] = []
    episode_limit = time_limit  # s, the saved policy's env (its sidecar)
    if dataset is not None:
        data, meta = sequence.load_demonstrations(dataset)
        episode_limit = float(meta.get("env_kwargs", {}).get("time_limit", time_limit))
    model = None
    stats: list[IterationStats] = []
    rollouts = iterations * episodes - (episodes if dataset is not None else 0)
    bar = tqdm(total=rollouts, desc="dagger", unit="episode", disable=not progress)
    try:
        for i in range(iterations):
            beta = float(beta0 * decay**i) if model is not None else 1.0
            runs = []
            for e in range(episodes if model is not None or dataset is None else 0):
                tel: list[tuple[int, int]] = []
                o, a, s = rollout(env, expert, model, beta, rng, seed * 10_000 + i * 100 + e, tel)
                phase, leg = np.asarray(tel, dtype=np.int64).reshape(-1, 2).T
                data.append(sequence.Demonstration(o, a, phase, leg))
                runs.append(s)
                bar.update(1)
            model = _fit(learner, data, seed, episode_limit, history, motor_delta, fit_overrides)
            stats.append(
                IterationStats(
                    iteration=i,
                    beta=beta,
                    distance=float(np.mean([r["distance"] for r in runs]))
                    if runs
                    else float("nan"),
                    falls=int(sum(r["fell"] for r in runs)),
                    learner_share=float(np.mean([r["learner_share"] for r in runs]))
                    if runs
                    else 0.0,
                    samples=int(sum(len(d) for d in data)),
                    fit_mse=_fit_mse(model),
                    new_state_rms=float(np.nanmean([r["rms"] for r in runs]))
                    if i > 0
                    else float("nan"),
                )
            )
            bar.set_postfix_str(f"it {i}: {stats[-1].distance:.3f} m, beta {beta:.2f}")
    finally:
        bar.close()
        env.close()
    return model, stats


def _check_learner(
    learner: str, history: int | None, motor_delta: float | None, dataset: Any
) -> int:
    """The history the learner sees; ValueError naming an argument that does not fit it."""
    if learner not in LEARNERS:
        raise ValueError(f"learner must be one of {LEARNERS}, got {learner!r}")
    if learner == "bc":
        if dataset is not None:
            raise ValueError(
                "dataset needs a sequence learner ('gru' or 'phase'): a BC learner with a "
                "history is fitted on roll-outs through its history wrapper"
            )
        return check_int("history", DEFAULT_HISTORY if history is None else history, 1)
    if history not in (None, 1) or motor_delta is not None:
        raise ValueError(
            f"learner {learner!r} sees one observation (its GRU holds the rest) and commands "
            f"motor angles: history must be 1 and motor_delta None, got {history!r}, "
            f"{motor_delta!r}"
        )
    return 1


def _fit(
    learner: str,
    data: list[sequence.Demonstration],
    seed: int,
    time_limit: float,
    history: int,
    motor_delta: float | None,
    overrides: dict[str, Any],
) -> Any:
    """Refit ``learner`` on all episodes so far (BC on their steps, a sequence learner on the
    episodes as sequences)."""
    if learner == "bc":
        x = np.concatenate([d.obs for d in data])
        y = np.concatenate([d.actions for d in data])
        return bc.fit_bc(
            x,
            y,
            seed=seed,
            time_limit=time_limit,
            history=history,
            motor_delta=motor_delta,
            **overrides,
        )
    return sequence.fit_sequence(
        data, learner=learner, seed=seed, time_limit=time_limit, **overrides
    )


def _fit_mse(model: Any) -> float:
    """The refit's last-epoch MSE (rad^2 for BC, normalised for a sequence learner)."""
    if hasattr(model, "bc_losses"):
        return float(model.bc_losses[-1])
    return float(model.training_log["action_mse"][-1])


def save_learner(model: Any, path: str | Path) -> Path:
    """Save a learner of :func:`train_dagger` as ``path.zip`` + sidecar (``bert-crawl evaluate
    --policy``)."""
    if hasattr(model, "bc_losses"):
        return bc.save_bc(model, path)
    return sequence.save_sequence(model, path)


def plot_stats(stats: list[IterationStats], path: str | Path) -> Path:
    """Distance of the roll-outs and the learner's error on new states per iteration (PNG)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 3))
    FigureCanvasAgg(fig)
    it = [s.iteration for s in stats]
    ax = fig.add_subplot(1, 2, 1)
    ax.plot(it, [s.distance for s in stats], "o-")
    ax.set(xlabel="DAgger iteration", ylabel="roll-out distance [m]", title="mixture roll-outs")
    ax = fig.add_subplot(1, 2, 2)
    ax.plot(it, [s.new_state_rms for s in stats], "o-", label="on new states")
    ax.set(xlabel="DAgger iteration", ylabel="action error [rad RMS]", title="learner vs expert")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    return path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``bert-crawl imitate``."""
    parser.add_argument("--suite", default=DEFAULT_SUITE, help=f"roll-out suite ({DEFAULT_SUITE})")
    parser.add_argument("--iterations", type=int, default=DEFAULT_ITERATIONS, help="(1: BC only)")
    parser.add_argument("--episodes", type=int, default=DEFAULT_EPISODES, help="per iteration")
    parser.add_argument("--time-limit", type=float, default=DEFAULT_TIME_LIMIT, help="s")
    parser.add_argument(
        "--learner",
        choices=LEARNERS,
        default="bc",
        help="bc: PPO actor on a history; gru: recurrent BC; phase: GRU phase student (bc)",
    )
    parser.add_argument(
        "--dataset",
        nargs="+",
        default=None,
        help="Minari dataset ids: iteration 0 fits on their episodes (gru, phase; "
        "MINARI_DATASETS_PATH)",
    )
    parser.add_argument(
        "--target",
        choices=sequence.TARGETS,
        default=None,
        help="gru, phase: the output, motor angles (absolute, the default) or their change "
        "from the measured ones (motor)",
    )
    parser.add_argument(
        "--history",
        type=int,
        default=None,
        help=f"observations seen (bc: default {DEFAULT_HISTORY}; gru, phase: 1)",
    )
    parser.add_argument(
        "--horizon",
        type=int,
        default=None,
        help="gru, phase: action chunking, the steps of commands predicted per decision and "
        "executed with ACT's temporal ensembling (default 1: none)",
    )
    parser.add_argument(
        "--ensemble-decay",
        type=float,
        default=None,
        help="gru, phase with --horizon > 1: ACT's m, weights exp(-m i) from the oldest "
        f"prediction (1/step, in [-1, 1]; default {sequence.SEQUENCE_DEFAULTS['ensemble_decay']})",
    )
    parser.add_argument("--decay", type=float, default=DEFAULT_DECAY, help="beta_i = decay**i")
    parser.add_argument(
        "--epochs",
        type=int,
        default=None,
        help=f"per fit (bc {bc.BC_DEFAULTS['epochs']}, gru and phase "
        f"{sequence.SEQUENCE_DEFAULTS['epochs']})",
    )
    parser.add_argument(
        "--motor-delta",
        type=float,
        default=None,
        help="rad per unit: the learner changes the motor angles it sees (default: sets them)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="runs/dagger", help="output folder")


def run(args: argparse.Namespace) -> int:
    """``bert-crawl imitate``: DAgger (or, with ``--dataset`` and ``--iterations 1``, a fit on a
    dataset); writes model.zip + model.json, dagger.json, dagger.png."""
    import torch

    # small networks, one sample per predict: threads only fight the simulator for the cores
    # (as in ``bert-crawl train``); with two they made a roll-out step and a refit >10x slower
    torch.set_num_threads(1)
    out = Path(args.out)
    try:
        fit: dict[str, Any] = {}  # the fit's settings from the command line
        if args.epochs is not None:
            fit["epochs"] = check_int("--epochs", args.epochs, 1)
        check_folder(out, "--out")  # before the roll-outs, not after them
        if args.dataset is not None:
            from policies.learning.collect import check_dataset_id

            for dataset_id in args.dataset:
                check_dataset_id(dataset_id)
        if args.target is not None:
            if args.learner == "bc":
                raise UsageError("--target is for the gru and phase learners (bc: --motor-delta)")
            fit["target"] = args.target
        for option, key in (("--horizon", "horizon"), ("--ensemble-decay", "ensemble_decay")):
            value = getattr(args, key)
            if value is None:
                continue
            if args.learner == "bc":
                raise UsageError(f"{option} is for the gru and phase learners")
            if key == "ensemble_decay" and not -1.0 <= value <= 1.0:
                raise UsageError(f"{option} must be in [-1, 1] (1/step), got {value:g}")
            fit[key] = check_int(option, value, 1) if key == "horizon" else value
        model, stats = train_dagger(
            suite=args.suite,
            iterations=args.iterations,
            episodes=args.episodes,
            time_limit=args.time_limit,
            history=args.history,
            decay=args.decay,
            seed=args.seed,
            progress=True,
            motor_delta=args.motor_delta,
            learner=args.learner,
            dataset=args.dataset,
            **fit,
        )
    except (UsageError, ValueError, FileNotFoundError) as err:  # FileNotFoundError: --dataset
        sys.stderr.write(f"bert-crawl imitate: error: {err}\n")
        return EXIT_USAGE
    path = save_learner(model, out / "model")
    rows = [dataclasses.asdict(s) for s in stats]
    (out / "dagger.json").write_text(
        json.dumps([{k: (None if v != v else v) for k, v in r.items()} for r in rows], indent=1)
    )
    plot_stats(stats, out / "dagger.png")
    for r in rows:
        print(
            f"iteration {r['iteration']}: beta {r['beta']:.2f}, distance {r['distance']:.3f} m, "
            f"falls {r['falls']}, learner share {r['learner_share']:.2f}, "
            f"samples {r['samples']}, error on new states {r['new_state_rms']:.4f} rad"
        )
    print(f"model: {path}  (bert-crawl evaluate --policy {path})")
    return 0
