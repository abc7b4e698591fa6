"""Behavioural cloning of the thesis controller from a Minari dataset
(:mod:`policies.learning.collect`).

    from policies.learning import bc
    model = bc.train_bc("bert/crawl-rough/expert-v0", epochs=30)
    bc.save_bc(model, "runs/bc/model")           # runs/bc/model.zip + model.json
    action, _ = model.predict(obs, deterministic=True)

The cloned policy *is* a stable-baselines3 ``PPO`` model on ``BertCrawl-v0`` whose actor was
fitted by supervised regression (MSE between the Gaussian's mean and the expert's motor
angles, rad; the critic and the log std are left untrained). So it has SB3's ``predict``
signature, and ``bert-crawl evaluate --policy runs/bc/model.zip`` loads it like any other
saved model (sidecar ``{"algo": "ppo", "env_id": "BertCrawl-v0", ...}``). It is memoryless:
the expert is a state machine (its phase is not in the observation), so BC has to infer the
phase from the pose, which is the obvious reason for it to fail where it does.

Defaults (``BC_DEFAULTS``): network [256, 256] (tanh), Adam 1e-3, batch 256, 30 epochs,
observations fed raw (their scales are O(1) rad, rad/s, m).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

BC_DEFAULTS: dict[str, Any] = {
    "net_arch": [256, 256],
    "learning_rate": 1e-3,
    "batch_size": 256,
    "epochs": 30,
}


def load_demonstrations(dataset_id: str) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """Observations (n, 38) and expert actions (n, 8, rad) of every step of Minari dataset
    ``dataset_id`` (the final observation of each episode has no action and is dropped), and
    the dataset's ``bert_gym`` metadata."""
    import minari

    dataset = minari.load_dataset(dataset_id)
    obs, actions = [], []
    for episode in dataset.iterate_episodes():
        obs.append(np.asarray(episode.observations[:-1], dtype=np.float32))
        actions.append(np.asarray(episode.actions, dtype=np.float32))
    return np.concatenate(obs), np.concatenate(actions), dict(dataset.storage.metadata["bert_gym"])


def _actor_mean(policy, obs):
    """The Gaussian mean of an SB3 ``ActorCriticPolicy`` (rad), differentiable."""
    features = policy.extract_features(obs, policy.pi_features_extractor)
    return policy.action_net(policy.mlp_extractor.forward_actor(features))


def fit_bc(
    obs: np.ndarray,
    actions: np.ndarray,
    seed: int = 0,
    time_limit: float = 120.0,
    history: int = 1,
    motor_delta: float | None = None,
    **overrides: Any,
):
    """Fit a PPO actor to ``(obs, actions)`` by MSE; returns the SB3 model (untrained critic).
    ``overrides`` update ``BC_DEFAULTS``; ``time_limit`` (s), ``history`` (observations the
    policy sees, :class:`bert_gym.wrappers.ObservationHistory`) and ``motor_delta`` (rad per
    unit: ``actions`` are then :class:`bert_gym.wrappers.MotorDeltaAction` changes of the motor
    angles) describe its env, which the sidecar records (:func:`policy_env`)."""
    import torch
    from stable_baselines3 import PPO

    from bert_gym.wrappers import make_suite_env

    unknown = set(overrides) - set(BC_DEFAULTS)
    if unknown:
        raise ValueError(f"unknown BC setting(s) {sorted(unknown)}; known {sorted(BC_DEFAULTS)}")
    hp = {**BC_DEFAULTS, **overrides}
    if len(obs) != len(actions) or len(obs) == 0:
        raise ValueError(
            f"need as many observations as actions (> 0), got {len(obs)}, {len(actions)}"
        )
    env = make_suite_env(**policy_env(time_limit, history, motor_delta)[1])
    model = PPO(
        "MlpPolicy",
        env,
        seed=seed,
        device="cpu",
        policy_kwargs={"net_arch": list(hp["net_arch"]), "log_std_init": np.log(0.01)},
    )
    env.close()
    policy = model.policy
    with torch.no_grad():  # start from the mean action: the regression then fits the rest
        policy.action_net.bias.copy_(torch.as_tensor(actions.mean(axis=0)))
    params = [
        *policy.features_extractor.parameters(),
        *policy.mlp_extractor.policy_net.parameters(),
        *policy.action_net.parameters(),
    ]
    optimiser = torch.optim.Adam(params, lr=hp["learning_rate"])
    x = torch.as_tensor(obs, dtype=torch.float32)
    y = torch.as_tensor(actions, dtype=torch.float32)
    generator = torch.Generator().manual_seed(seed)
    losses = []
    policy.set_training_mode(True)
    for _ in range(int(hp["epochs"])):
        order = torch.randperm(len(x), generator=generator)
        total = 0.0
        for start in range(0, len(x), int(hp["batch_size"])):
            idx = order[start : start + int(hp["batch_size"])]
            loss = torch.nn.functional.mse_loss(_actor_mean(policy, x[idx]), y[idx])
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += float(loss.detach()) * len(idx)
        losses.append(total / len(x))
    policy.set_training_mode(False)
    model.bc_losses = losses  # per-epoch mean squared error, rad^2
    model.bc_env = policy_env(time_limit, history, motor_delta)
    return model


def policy_env(
    time_limit: float, history: int = 1, motor_delta: float | None = None
) -> tuple[str, dict[str, Any]]:
    """Env id and kwargs of a cloned policy: ``BertCrawl-v0``, or ``BertCrawlSuite-v0`` with an
    observation history when ``history`` > 1 and motor-delta actions when ``motor_delta``."""
    if history == 1 and motor_delta is None:
        return "BertCrawl-v0", {"time_limit": float(time_limit)}
    kwargs: dict[str, Any] = {"time_limit": float(time_limit), "history": int(history)}
    if motor_delta is not None:
        kwargs["motor_delta"] = float(motor_delta)
    return "BertCrawlSuite-v0", kwargs


def train_bc(dataset_id: str, seed: int = 0, **overrides: Any):
    """:func:`fit_bc` on every step of Minari dataset ``dataset_id``."""
    obs, actions, meta = load_demonstrations(dataset_id)
    time_limit = float(meta.get("env_kwargs", {}).get("time_limit", 120.0))
    return fit_bc(obs, actions, seed=seed, time_limit=time_limit, **overrides)


def save_bc(model, path: str | Path) -> Path:
    """Save the cloned policy as ``path.zip`` + sidecar for ``bert-crawl evaluate --policy``."""
    from policies.saved import save_model

    env_id, kwargs = getattr(model, "bc_env", policy_env(120.0))
    return save_model(model, Path(path), "ppo", env_id, kwargs)
