"""Offline RL from the Minari datasets: TD3+BC and IQL on stable-baselines3's TD3.

    from policies.learning import offline
    data, meta = offline.load_transitions(["bert/crawl-crossing/expert-v0"], history=3)
    model, log = offline.fit_offline(data, algo="td3bc", steps=100_000)
    offline.save_offline(model, "runs/td3bc/model")   # bert-crawl evaluate --policy ...zip

    bert-crawl offline --algo iql --dataset bert/crawl-crossing/expert-v0 --out runs/iql

Both learn from the datasets' recorded transitions alone (the executed action, the env's
reward, the next observation), with no roll-out:

- **TD3+BC** (Fujimoto and Gu 2021, "A Minimalist Approach to Offline Reinforcement
  Learning", Alg. 1): TD3's critics; the actor maximises ``lambda Q(s, pi(s)) - (pi(s) -
  a)^2`` with ``lambda = alpha / mean|Q|`` (the batch's, not differentiated), ``alpha`` 2.5;
  the observations standardised with the data's mean and spread.
- **IQL** (Kostrikov, Nair and Levine 2022, "Offline Reinforcement Learning with Implicit
  Q-Learning", eqs. 5-7): a state value ``V`` fitted to the target critics' ``Q(s, a)`` of the
  data's actions by expectile regression (``expectile`` 0.7), the critics to ``r + gamma
  V(s')``, and the actor by advantage-weighted regression onto the data's actions, weights
  ``exp(beta (Q - V))`` capped at 100, ``beta`` 3. The actor is TD3's deterministic one, so the
  regression is a weighted squared error (the Gaussian log-likelihood at a fixed spread).

Both papers' settings were made for D4RL, whose actions fill their [-1, 1] box; Bert's
motor commands fill about a tenth of theirs (the per-motor spread of the crossing data is
0.09-0.18 of the box's half-width). So the actions' error terms (TD3+BC's BC term, IQL's
regression) and TD3+BC's target noise and its clip are in units of the data's per-motor
spread: with the box's units the Q term outweighed the BC term fifty-fold and TD3+BC's
critics diverged (mean Q 1.2e6 after 19,000 steps on the 21 + 21 crossing episodes, where
the returns are about 50). ``critic_layer_norm=True`` (``--critic-layer-norm``) puts a LayerNorm
after each hidden layer of the critics (:class:`policies.learning.features.LayerNormCriticPolicy`),
the field's remedy for critics that diverge offline.

Either way the result *is* an SB3 ``TD3`` model on the cloned policies' env
(:func:`policies.learning.bc.policy_env`: ``BertCrawl-v0``, or ``BertCrawlSuite-v0`` with an
observation history of ``history`` frames, newest first), so ``bert-crawl evaluate --policy``
loads it through its sidecar (``"algo": "td3"``). The standardisation is a features extractor
(:class:`policies.learning.features.Standardise`) whose mean and spread are saved with the
weights. The networks are memoryless: like BC they see only the history, not the expert's phase.

d3rlpy, the field's offline-RL library, is not used: its newest release (2.8.1) pins
``gymnasium==1.0.0``, and this project runs on Gymnasium 1.4.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bert_gym.wrappers import stack_history
from policies.learning import bc
from policies.saved import OFFLINE_ALGO

ALGOS = ("td3bc", "iql")  # offline learners of this module
MIN_STD = 1e-3  # floor of the standardisation's spread (constant inputs such as the command)

DEFAULTS: dict[str, Any] = {
    "net_arch": [256, 256],
    "learning_rate": 3e-4,
    "batch_size": 256,
    "gamma": 0.99,  # per control step of 0.02 s: a horizon of about 2 s
    "tau": 0.005,
    "alpha": 2.5,  # TD3+BC: weight of the Q term against the BC term
    "policy_noise": 0.2,  # TD3+BC: target smoothing noise (actions scaled to [-1, 1])
    "noise_clip": 0.5,
    "policy_delay": 2,
    "expectile": 0.7,  # IQL: tau of the value's expectile regression
    "beta": 3.0,  # IQL: inverse temperature of the advantage weights
    "max_weight": 100.0,  # IQL: cap of the advantage weights
    "critic_layer_norm": False,  # a LayerNorm after each hidden layer of the critics
}


@dataclasses.dataclass(frozen=True)
class Transitions:
    """``n`` recorded steps: observations and next observations (n, 38 * history), the executed
    actions (n, 8, rad), the env's rewards (n,) and whether the step ended the episode by
    termination (n,; a truncated episode's last step bootstraps)."""

    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    next_obs: np.ndarray
    terminated: np.ndarray

    def __len__(self) -> int:
        return len(self.actions)


def load_transitions(
    dataset_ids: str | Sequence[str], history: int = 1
) -> tuple[Transitions, dict[str, Any]]:
    """Every step of the Minari datasets ``dataset_ids`` as :class:`Transitions` seen through an
    observation history of ``history`` frames, and the first dataset's ``bert_gym`` metadata."""
    import minari

    ids = [dataset_ids] if isinstance(dataset_ids, str) else list(dataset_ids)
    if not ids:
        raise ValueError("need at least one dataset id")
    parts: dict[str, list[np.ndarray]] = {f.name: [] for f in dataclasses.fields(Transitions)}
    meta: dict[str, Any] | None = None
    for dataset_id in ids:
        dataset = minari.load_dataset(dataset_id)
        meta = meta or dict(dataset.storage.metadata["bert_gym"])
        for ep in dataset.iterate_episodes():
            stacked = stack_history(np.asarray(ep.observations, dtype=np.float32), history)
            parts["obs"].append(stacked[:-1])
            parts["next_obs"].append(stacked[1:])
            parts["actions"].append(np.asarray(ep.actions, dtype=np.float32))
            parts["rewards"].append(np.asarray(ep.rewards, dtype=np.float32))
            parts["terminated"].append(np.asarray(ep.terminations, dtype=bool))
    data = Transitions(**{k: np.concatenate(v) for k, v in parts.items()})
    return data, meta or {}


def check_settings(algo: str, steps: int, overrides: dict[str, Any]) -> dict[str, Any]:
    """The settings (``DEFAULTS`` updated by ``overrides``); ValueError naming a bad one."""
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
    unknown = set(overrides) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"unknown offline setting(s) {sorted(unknown)}; known {sorted(DEFAULTS)}")
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
        raise ValueError(f"steps must be an integer >= 1, got {steps!r}")
    hp = {**DEFAULTS, **overrides}
    if not 0.0 <= float(hp["gamma"]) < 1.0:
        raise ValueError(f"gamma must be in [0, 1), got {hp['gamma']!r}")
    if not 0.0 < float(hp["tau"]) <= 1.0:
        raise ValueError(f"tau must be in (0, 1], got {hp['tau']!r}")
    if not 0.0 < float(hp["expectile"]) < 1.0:
        raise ValueError(f"expectile must be in (0, 1), got {hp['expectile']!r}")
    for key in ("learning_rate", "beta", "max_weight"):
        if not float(hp[key]) > 0:
            raise ValueError(f"{key} must be > 0, got {hp[key]!r}")
    for key in ("alpha", "policy_noise", "noise_clip"):
        if not float(hp[key]) >= 0:
            raise ValueError(f"{key} must be >= 0, got {hp[key]!r}")
    if not isinstance(hp["critic_layer_norm"], bool):
        raise ValueError(
            f"critic_layer_norm must be True or False, got {hp['critic_layer_norm']!r}"
        )
    for key in ("batch_size", "policy_delay"):
        if isinstance(hp[key], bool) or not isinstance(hp[key], int) or hp[key] < 1:
            raise ValueError(f"{key} must be an integer >= 1, got {hp[key]!r}")
    return hp


def make_model(data: Transitions, hp: dict[str, Any], seed: int, time_limit: float, history: int):
    """An untrained SB3 ``TD3`` on the cloned policies' env, its inputs standardised by
    ``data``'s observation statistics."""
    from stable_baselines3 import TD3

    from bert_gym.wrappers import make_suite_env
    from policies.learning.features import LayerNormCriticPolicy, Standardise

    env_id, kwargs = bc.policy_env(time_limit, history)
    env = make_suite_env(**kwargs)
    if env.observation_space.shape != data.obs.shape[1:]:
        env.close()
        raise ValueError(
            f"observations of {data.obs.shape[1]} floats do not fit the env's "
            f"{env.observation_space.shape} (history {history})"
        )
    std = np.maximum(data.obs.std(axis=0), MIN_STD)
    model = TD3(
        LayerNormCriticPolicy if hp["critic_layer_norm"] else "MlpPolicy",
        env,
        learning_rate=float(hp["learning_rate"]),
        buffer_size=1,  # the data live in this module's tensors, not in SB3's buffer
        batch_size=int(hp["batch_size"]),
        gamma=float(hp["gamma"]),
        tau=float(hp["tau"]),
        policy_delay=int(hp["policy_delay"]),
        target_policy_noise=float(hp["policy_noise"]),
        target_noise_clip=float(hp["noise_clip"]),
        seed=seed,
        device="cpu",
        policy_kwargs={
            "net_arch": list(hp["net_arch"]),
            "features_extractor_class": Standardise,
            "features_extractor_kwargs": {
                "mean": data.obs.mean(axis=0).astype(float).tolist(),
                "std": std.astype(float).tolist(),
            },
        },
    )
    env.close()
    model.offline_env = (env_id, kwargs)
    return model


@dataclasses.dataclass
class FitLog:
    """Means over each block of ``every`` gradient steps: the critics' loss, the actor's loss,
    the mean Q of the data's actions, and IQL's value loss (NaN for TD3+BC)."""

    every: int
    steps: list[int] = dataclasses.field(default_factory=list)
    critic_loss: list[float] = dataclasses.field(default_factory=list)
    actor_loss: list[float] = dataclasses.field(default_factory=list)
    q_mean: list[float] = dataclasses.field(default_factory=list)
    value_loss: list[float] = dataclasses.field(default_factory=list)


def expectile_loss(diff, expectile: float):
    """IQL's eq. 5 loss ``|tau - 1(u < 0)| u^2`` of ``diff = Q - V``, averaged (torch)."""
    weight = (expectile - (diff < 0).float()).abs()
    return (weight * diff.pow(2)).mean()


def fit_offline(
    data: Transitions,
    algo: str = "td3bc",
    steps: int = 100_000,
    seed: int = 0,
    time_limit: float = 420.0,
    history: int = 1,
    progress: bool = False,
    log_every: int = 1000,
    **overrides: Any,
):
    """Fit ``algo`` (``"td3bc"`` or ``"iql"``) for ``steps`` gradient steps on ``data``; returns
    the SB3 ``TD3`` model and a :class:`FitLog`. ``time_limit`` (s) and ``history`` describe the
    env the model acts in (its sidecar); ``overrides`` update :data:`DEFAULTS`."""
    import torch

    hp = check_settings(algo, steps, overrides)
    if len(data) == 0:
        raise ValueError("need at least one transition")
    torch.manual_seed(seed)
    model = make_model(data, hp, seed, time_limit, history)
    policy = model.policy
    tensors = _tensors(data, policy)
    spread = tensors[1].std(dim=0).clamp_min(MIN_STD)  # the data's, per motor, scaled units
    make_update = _td3bc_update if algo == "td3bc" else _iql_update
    update = make_update(model, hp, spread)
    log = FitLog(every=max(1, int(log_every)))
    generator = torch.Generator().manual_seed(seed)
    block: list[list[float]] = []
    policy.set_training_mode(True)
    bar = _progress(steps, algo) if progress else None
    for step in range(1, steps + 1):
        idx = torch.randint(len(data), (int(hp["batch_size"]),), generator=generator)
        block.append(update(step, *(t[idx] for t in tensors)))
        if step % log.every == 0 or step == steps:
            means = _column_means(np.asarray(block, dtype=float))
            log.steps.append(step)
            names = ("critic_loss", "actor_loss", "q_mean", "value_loss")
            for name, value in zip(names, means, strict=True):
                getattr(log, name).append(float(value))
            block = []
            if bar is not None:
                bar.set_postfix(q=f"{log.q_mean[-1]:.2f}", actor=f"{log.actor_loss[-1]:.3f}")
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    policy.set_training_mode(False)
    model.offline_algo = algo
    model.offline_settings = hp
    return model, log


def _column_means(block: np.ndarray) -> list[float]:
    """Each column's mean over its finite entries; NaN for a column with none (no warning)."""
    finite = np.isfinite(block)
    counts = finite.sum(axis=0)
    sums = np.where(finite, block, 0.0).sum(axis=0)
    return [float(t / c) if c else float("nan") for t, c in zip(sums, counts, strict=True)]


def _progress(steps: int, algo: str):
    from tqdm.auto import tqdm

    return tqdm(total=steps, desc=algo, unit="step", mininterval=2.0)


def _tensors(data: Transitions, policy) -> tuple:
    """The data as float tensors, the actions scaled to the actor's [-1, 1]."""
    import torch

    scaled = np.clip(policy.scale_action(data.actions), -1.0, 1.0)
    return tuple(
        torch.as_tensor(np.asarray(x, dtype=np.float32))
        for x in (data.obs, scaled, data.rewards[:, None], data.next_obs, data.terminated[:, None])
    )


def _critic_step(model, loss) -> float:
    model.critic.optimizer.zero_grad()
    loss.backward()
    model.critic.optimizer.step()
    return float(loss.detach())


def _actor_step(model, loss) -> float:
    model.actor.optimizer.zero_grad()
    loss.backward()
    model.actor.optimizer.step()
    return float(loss.detach())


def _td3bc_update(model, hp: dict[str, Any], spread) -> Callable[..., list[float]]:
    """One TD3+BC gradient step (Fujimoto and Gu 2021, Alg. 1) on a batch; the BC term and the
    target noise in units of the data's per-motor ``spread`` (see the module's docstring)."""
    import torch
    import torch.nn.functional as F
    from stable_baselines3.common.utils import polyak_update

    gamma, alpha, tau = float(hp["gamma"]), float(hp["alpha"]), float(hp["tau"])
    noise_std, noise_clip = float(hp["policy_noise"]), float(hp["noise_clip"])
    delay = int(hp["policy_delay"])

    def update(step, obs, actions, rewards, next_obs, done) -> list[float]:
        with torch.no_grad():
            noise = (torch.randn_like(actions) * noise_std).clamp(-noise_clip, noise_clip)
            noise = noise * spread
            next_actions = (model.actor_target(next_obs) + noise).clamp(-1.0, 1.0)
            next_q = torch.min(*model.critic_target(next_obs, next_actions))
            target = rewards + gamma * (1.0 - done) * next_q
        q1, q2 = model.critic(obs, actions)
        critic = _critic_step(model, F.mse_loss(q1, target) + F.mse_loss(q2, target))
        actor = float("nan")
        if step % delay == 0:
            pi = model.actor(obs)
            q = model.critic.q1_forward(obs, pi)
            lmbda = alpha / q.abs().mean().detach().clamp_min(1e-6)
            bc_term = ((pi - actions) / spread).pow(2).mean()
            actor = _actor_step(model, -lmbda * q.mean() + bc_term)
            polyak_update(model.critic.parameters(), model.critic_target.parameters(), tau)
            polyak_update(model.actor.parameters(), model.actor_target.parameters(), tau)
        return [critic, actor, float(q1.detach().mean()), float("nan")]

    return update


def _iql_update(model, hp: dict[str, Any], spread) -> Callable[..., list[float]]:
    """One IQL gradient step (Kostrikov et al. 2022, Alg. 1: value, critics, actor) on a batch;
    the value network is an MLP of the actor's width on the standardised observation, the
    actor's error in units of the data's per-motor ``spread``."""
    import torch
    import torch.nn.functional as F
    from stable_baselines3.common.torch_layers import create_mlp
    from stable_baselines3.common.utils import polyak_update

    extractor = model.actor.features_extractor
    value_net = torch.nn.Sequential(
        *create_mlp(extractor.features_dim, 1, list(hp["net_arch"]), torch.nn.ReLU)
    )
    value_opt = torch.optim.Adam(value_net.parameters(), lr=float(hp["learning_rate"]))
    gamma, tau, expectile = float(hp["gamma"]), float(hp["tau"]), float(hp["expectile"])
    beta, max_weight = float(hp["beta"]), float(hp["max_weight"])

    def value(obs):
        with torch.no_grad():
            features = extractor(obs)
        return value_net(features)

    def update(step, obs, actions, rewards, next_obs, done) -> list[float]:
        with torch.no_grad():
            q_data = torch.min(*model.critic_target(obs, actions))
        v = value(obs)
        value_loss = expectile_loss(q_data - v, expectile)
        value_opt.zero_grad()
        value_loss.backward()
        value_opt.step()
        with torch.no_grad():
            target = rewards + gamma * (1.0 - done) * value(next_obs)
            weights = torch.exp(beta * (q_data - value(obs))).clamp(max=max_weight)
        q1, q2 = model.critic(obs, actions)
        critic = _critic_step(model, F.mse_loss(q1, target) + F.mse_loss(q2, target))
        polyak_update(model.critic.parameters(), model.critic_target.parameters(), tau)
        error = ((model.actor(obs) - actions) / spread).pow(2).sum(dim=1, keepdim=True)
        actor = _actor_step(model, (weights * error).mean())
        return [critic, actor, float(q1.detach().mean()), float(value_loss.detach())]

    model.iql_value = value_net
    return update


def save_offline(model, path: str | Path) -> Path:
    """Save the model as ``path.zip`` + sidecar (``"algo": "td3"``) for ``bert-crawl evaluate
    --policy``; the value network of IQL is not saved (the actor alone acts)."""
    from policies.saved import save_model

    env_id, kwargs = model.offline_env
    return save_model(model, Path(path), OFFLINE_ALGO, env_id, kwargs)
