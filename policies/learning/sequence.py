"""Training the recurrent learners of :mod:`policies.sequence` from Minari demonstrations.

    from policies.learning import sequence
    policy = sequence.train_sequence("bert/crawl-crossing/expert-v0", learner="phase")
    sequence.save_sequence(policy, "runs/phase/model")  # bert-crawl evaluate --policy ...zip

    bert-crawl imitate --learner phase --dataset bert/crawl-crossing/expert-v0 --out runs/phase

Each demonstration is one episode: its observations, the expert's actions (``infos
["expert_action"]`` where the dataset has it, the medium tier's clean labels, else the stored
actions) and, for the phase student, the expert's phase and selected leg of each action
(``infos["expert_phase"]``, ``infos["expert_leg"]``, recorded by ``bert-crawl collect``).

Truncated backpropagation through time with the state carried: each epoch cuts every episode
into segments of ``segment`` steps (at a random offset), runs ``streams`` segments side by side
from a zero state, and takes an Adam step every ``chunk`` steps, the GRU's state carried
(detached) from chunk to chunk. A segment starting mid-episode starts from zeros as well, so the
learner also learns to find the gait's state from a cold start. Loss: MSE of the normalised
output (motor angles, or their change, :data:`policies.sequence.TARGETS`), plus
``phase_weight`` x the cross-entropy of the phase and ``leg_weight`` x that of the leg (phase
student). With action chunking (``horizon`` H > 1) the output of step t is the expert's actions
of steps t .. t+H-1 (less the reference of step t), each offset normalised on its own; offsets
past an episode's end are left out of the loss.

Defaults (``SEQUENCE_DEFAULTS``): GRU 128, action head 128 (tanh), Adam 1e-3, 20 epochs,
segments of 1000 steps (20 s), chunks of 100 (2 s), 16 streams, gradients clipped at norm 1,
no action chunking (``horizon`` 1; ``ensemble_decay`` 0.01/step is ACT's, used when H > 1).
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from policies.sequence import LEARNERS, TARGETS, SequenceConfig, SequenceNet, SequencePolicy

__all__ = ["SEQUENCE_DEFAULTS", "TARGETS", "Demonstration", "fit_sequence", "train_sequence"]

SEQUENCE_DEFAULTS: dict[str, Any] = {
    "hidden": 128,
    "head": 128,
    "learning_rate": 1e-3,
    "epochs": 20,
    "segment": 1000,  # steps of one stream (20 s at 50 Hz)
    "chunk": 100,  # steps between Adam steps (2 s)
    "streams": 16,  # segments per batch
    "phase_weight": 1.0,
    "leg_weight": 0.5,
    "grad_clip": 1.0,  # max gradient norm
    "target": "absolute",  # policies.sequence.TARGETS
    "horizon": 1,  # steps of commands predicted per decision (action chunking; 1: none)
    "ensemble_decay": 0.01,  # ACT's temporal-ensembling m (1/step), when horizon > 1
}
ENV_ID = "BertCrawl-v0"  # env of a sequence policy (it sees the plain observation)
MIN_STD = 1e-4  # floor of the normalisers' spread (a constant input such as the command)


@dataclasses.dataclass(frozen=True)
class Demonstration:
    """One episode: ``obs`` (T, 38), ``actions`` (T, 8, the expert's, rad), ``phase`` and
    ``leg`` (T,) the expert's phase code and selected leg for each action, or None."""

    obs: np.ndarray
    actions: np.ndarray
    phase: np.ndarray | None = None
    leg: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.actions)


def load_demonstrations(
    dataset_ids: str | Sequence[str],
) -> tuple[list[Demonstration], dict[str, Any]]:
    """Every episode of the Minari datasets ``dataset_ids`` as a :class:`Demonstration`, and the
    first dataset's ``bert_gym`` metadata."""
    import minari

    ids = [dataset_ids] if isinstance(dataset_ids, str) else list(dataset_ids)
    demos, meta = [], None
    for dataset_id in ids:
        dataset = minari.load_dataset(dataset_id)
        meta = meta or dict(dataset.storage.metadata["bert_gym"])
        for ep in dataset.iterate_episodes():
            infos = ep.infos
            actions = infos["expert_action"][1:] if "expert_action" in infos else ep.actions
            demos.append(
                Demonstration(
                    obs=np.asarray(ep.observations[:-1], dtype=np.float32),
                    actions=np.asarray(actions, dtype=np.float32),
                    phase=_labels(infos, "expert_phase"),
                    leg=_labels(infos, "expert_leg"),
                )
            )
    return demos, meta or {}


def _labels(infos: dict[str, Any], key: str) -> np.ndarray | None:
    """``infos[key]`` of each action (entry 0 is the reset's), or None if not recorded."""
    return np.asarray(infos[key][1:], dtype=np.int64) if key in infos else None


def check_demonstrations(demos: Sequence[Demonstration], learner: str) -> None:
    """ValueError naming what is wrong: no episode, mismatched lengths, or a phase student on
    demonstrations without phase or leg labels (datasets collected before they were recorded)."""
    if learner not in LEARNERS:
        raise ValueError(f"learner must be one of {LEARNERS}, got {learner!r}")
    if not demos or not all(len(d) > 0 for d in demos):
        raise ValueError("need at least one demonstration, each with at least one step")
    for i, d in enumerate(demos):
        if len(d.obs) != len(d.actions):
            raise ValueError(f"demonstration {i}: {len(d.obs)} observations, {len(d)} actions")
        if learner == "phase" and (d.phase is None or d.leg is None):
            raise ValueError(
                f"learner 'phase' needs infos 'expert_phase' and 'expert_leg'; demonstration {i} "
                "lacks them (collect the dataset again with bert-crawl collect)"
            )


def _unnormalised_target(net: SequenceNet, d: Demonstration, a: int, b: int) -> np.ndarray:
    """The expert's actions of steps ``a:b`` less ``net``'s reference (rad), shape (b - a, 8);
    with chunking (b - a, H x 8): offset k of row t is the action of step t + k, NaN past the
    episode's end."""
    import torch

    reference = net.reference(torch.from_numpy(d.obs[a:b])).numpy()
    horizon = net.config.horizon
    if horizon == 1:
        return d.actions[a:b] - reference
    span = d.actions[a : b + horizon - 1]  # the actions rows a .. b-1 look ahead to
    gap = np.full((b + horizon - 1 - a - len(span), span.shape[1]), np.nan)
    padded = np.concatenate([span, gap])
    ahead = np.stack([padded[k : k + b - a] for k in range(horizon)], axis=1)  # (T, H, 8)
    return (ahead - reference[:, None]).reshape(b - a, -1).astype(np.float32)


def _normalisers(net: SequenceNet, demos: Sequence[Demonstration]) -> dict[str, np.ndarray]:
    obs = np.concatenate([d.obs for d in demos])
    target = np.concatenate([_unnormalised_target(net, d, 0, len(d)) for d in demos])
    mean, std = (np.mean, np.std) if net.config.horizon == 1 else (np.nanmean, np.nanstd)
    return {
        "obs_mean": obs.mean(axis=0),
        "obs_std": np.maximum(obs.std(axis=0), MIN_STD),
        "target_mean": mean(target, axis=0),
        "target_std": np.maximum(std(target, axis=0), MIN_STD),
    }


def _segments(
    demos: Sequence[Demonstration], segment: int, rng: np.random.Generator
) -> list[tuple[int, int, int]]:
    """(demonstration, start, stop) of every segment of one epoch: each episode cut every
    ``segment`` steps from a random offset (the first segment shorter)."""
    out = []
    for i, d in enumerate(demos):
        cuts = list(range(int(rng.integers(0, segment)), len(d), segment))
        bounds = sorted({0, *cuts, len(d)})
        out += [(i, a, b) for a, b in itertools.pairwise(bounds) if b > a]
    return out


def _batch(
    net: SequenceNet, demos: Sequence[Demonstration], segs: Sequence[tuple[int, int, int]]
) -> dict[str, Any]:
    """Padded tensors of ``segs``: obs (B, S, 38), target (B, S, 8 or H x 8; ``net``'s
    normalised output), phase and leg (B, S; -1 where padded or unlabelled), mask (B, S) and,
    with chunking, target_mask (B, S, H: 0 past an episode's end)."""
    import torch

    length = max(b - a for _, a, b in segs)
    n = len(segs)
    horizon = net.config.horizon
    obs = np.zeros((n, length, demos[0].obs.shape[1]), np.float32)
    target = np.zeros((n, length, horizon * demos[0].actions.shape[1]), np.float32)
    phase = np.full((n, length), -1, np.int64)
    leg = np.full((n, length), -1, np.int64)
    mask = np.zeros((n, length), np.float32)
    for row, (i, a, b) in enumerate(segs):
        d, k = demos[i], b - a
        obs[row, :k] = d.obs[a:b]
        mean, std = net.target_mean.numpy(), net.target_std.numpy()
        target[row, :k] = (_unnormalised_target(net, d, a, b) - mean) / std
        mask[row, :k] = 1.0
        if d.phase is not None:
            phase[row, :k] = d.phase[a:b]
        if d.leg is not None:
            leg[row, :k] = d.leg[a:b]
    arrays = {"obs": obs, "target": target, "phase": phase, "leg": leg, "mask": mask}
    if horizon > 1:
        known = np.isfinite(target).reshape(n, length, horizon, -1).all(axis=-1)
        arrays["target_mask"] = known.astype(np.float32)
        arrays["target"] = np.nan_to_num(target, nan=0.0)
    return {k: torch.from_numpy(v) for k, v in arrays.items()}


def _spaces() -> tuple[Any, Any]:
    """Observation and action spaces of :data:`ENV_ID`."""
    import gymnasium

    import bert_gym  # noqa: F401  (registers the envs)

    env = gymnasium.make(ENV_ID)
    try:
        return env.observation_space, env.action_space
    finally:
        env.close()


def fit_sequence(
    demos: Sequence[Demonstration],
    learner: str = "phase",
    seed: int = 0,
    time_limit: float = 120.0,
    progress: bool = False,
    **overrides: Any,
) -> SequencePolicy:
    """Fit a :class:`policies.sequence.SequencePolicy` of kind ``learner`` to ``demos``.
    ``overrides`` update :data:`SEQUENCE_DEFAULTS` (ValueError naming unknown ones);
    ``time_limit`` (s) goes to the sidecar's env. The policy's ``training_log`` holds the
    per-epoch losses, the phase and leg accuracies, the sample count and the wall time (s)."""
    import torch
    from tqdm import tqdm

    unknown = set(overrides) - set(SEQUENCE_DEFAULTS)
    if unknown:
        raise ValueError(
            f"unknown sequence setting(s) {sorted(unknown)}; known {sorted(SEQUENCE_DEFAULTS)}"
        )
    hp = {**SEQUENCE_DEFAULTS, **overrides}
    for name in ("epochs", "segment", "chunk", "streams", "horizon"):
        if isinstance(hp[name], bool) or not isinstance(hp[name], int) or hp[name] < 1:
            raise ValueError(f"{name} must be an int >= 1, got {hp[name]!r}")
    check_demonstrations(demos, learner)
    start = time.perf_counter()
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    obs_space, action_space = _spaces()
    config = SequenceConfig(
        learner=learner,
        hidden=int(hp["hidden"]),
        head=int(hp["head"]),
        target=hp["target"],
        horizon=hp["horizon"],
        ensemble_decay=hp["ensemble_decay"],
    )
    net = SequenceNet(config, obs_space.shape[0], action_space.shape[0])
    for name, value in _normalisers(net, demos).items():
        getattr(net, name).copy_(torch.as_tensor(value))
    optimiser = torch.optim.Adam(net.parameters(), lr=float(hp["learning_rate"]))
    log: dict[str, list[float]] = {"action_mse": [], "phase_accuracy": [], "leg_accuracy": []}
    net.train()
    for _ in tqdm(range(hp["epochs"]), desc=f"fit {learner}", disable=not progress):
        segs = _segments(demos, hp["segment"], rng)
        order = rng.permutation(len(segs))
        sums = np.zeros(4)  # squared error, phase right, leg right, steps
        for g in range(0, len(segs), hp["streams"]):
            batch = _batch(net, demos, [segs[j] for j in order[g : g + hp["streams"]]])
            hidden = None
            for t in range(0, batch["obs"].shape[1], hp["chunk"]):
                part = {k: v[:, t : t + hp["chunk"]] for k, v in batch.items()}
                loss, hidden, counts = _chunk_loss(net, part, hidden, hp)
                optimiser.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(net.parameters(), float(hp["grad_clip"]))
                optimiser.step()
                sums += counts
        steps = max(sums[3], 1.0)
        log["action_mse"].append(float(sums[0] / steps))
        log["phase_accuracy"].append(float(sums[1] / steps))
        log["leg_accuracy"].append(float(sums[2] / steps))
    net.eval()
    policy = SequencePolicy(net, obs_space, action_space)
    policy.training_log = {
        **log,
        "learner": learner,
        "settings": hp,
        "episodes": len(demos),
        "samples": int(sum(len(d) for d in demos)),
        "fit_seconds": time.perf_counter() - start,
    }
    policy.sequence_env = (ENV_ID, {"time_limit": float(time_limit)})
    return policy


def _chunk_loss(net: Any, part: dict[str, Any], hidden: Any, hp: dict[str, Any]):
    """Loss of one chunk, the GRU's state after it (detached) and the chunk's sums (squared
    error per joint, right phases, right legs, valid steps)."""
    import torch.nn.functional as F

    out = net(part["obs"], hidden)
    mask = part["mask"]
    valid = mask.sum().clamp(min=1.0)
    if "target_mask" in part:  # action chunking: every known offset of every step
        known = part["target_mask"] * mask.unsqueeze(-1)
        err = ((out["target"] - part["target"]) ** 2).reshape(*known.shape, -1).mean(dim=-1)
        mse = (err * known).sum() / known.sum().clamp(min=1.0)
    else:
        err = ((out["target"] - part["target"]) ** 2).mean(dim=-1)
        mse = (err * mask).sum() / valid
    loss = mse
    counts = np.array([float(mse.detach()) * float(valid), 0.0, 0.0, float(mask.sum())])
    if "phase_logits" in out:
        for k, (key, weight) in enumerate((("phase", "phase_weight"), ("leg", "leg_weight"))):
            logits = out[f"{key}_logits"].reshape(-1, out[f"{key}_logits"].shape[-1])
            labels = part[key].reshape(-1)
            if (labels >= 0).any():
                loss = loss + float(hp[weight]) * F.cross_entropy(logits, labels, ignore_index=-1)
            right = (logits.argmax(dim=-1) == labels) & (labels >= 0)
            counts[1 + k] = float(right.sum())
    return loss, out["hidden"].detach(), counts


def train_sequence(
    dataset_ids: str | Sequence[str], learner: str = "phase", seed: int = 0, **kwargs: Any
) -> SequencePolicy:
    """:func:`fit_sequence` on every episode of the Minari datasets ``dataset_ids``."""
    demos, meta = load_demonstrations(dataset_ids)
    time_limit = float(meta.get("env_kwargs", {}).get("time_limit", 120.0))
    return fit_sequence(demos, learner=learner, seed=seed, time_limit=time_limit, **kwargs)


def save_sequence(policy: SequencePolicy, path: str | Path) -> Path:
    """Save as ``path.zip`` + sidecar (``algo`` ``"sequence"``) for ``bert-crawl evaluate``."""
    from policies.saved import SEQUENCE_ALGO, save_model

    env_id, kwargs = getattr(policy, "sequence_env", (ENV_ID, {"time_limit": 120.0}))
    return save_model(policy, Path(path), SEQUENCE_ALGO, env_id, kwargs)
