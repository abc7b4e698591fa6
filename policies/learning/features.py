"""Features extractors and the policy class of the offline learners
(:mod:`policies.learning.offline`), in a module of their own so that a saved model names
classes that import without side effects."""

from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3.common.policies import ContinuousCritic
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, create_mlp
from stable_baselines3.td3.policies import TD3Policy


class Standardise(BaseFeaturesExtractor):
    """Features ``(obs - mean) / std`` with the training data's per-entry mean and spread
    (units of the observation), kept as buffers so that they are saved with the weights."""

    def __init__(self, observation_space: gym.spaces.Box, mean: list[float], std: list[float]):
        if len(mean) != len(std) or len(mean) != int(observation_space.shape[0]):
            raise ValueError(
                f"mean and std need {observation_space.shape[0]} entries, got "
                f"{len(mean)} and {len(std)}"
            )
        if min(std) <= 0:
            raise ValueError(f"std must be > 0 everywhere, got a minimum of {min(std):g}")
        super().__init__(observation_space, features_dim=len(mean))
        self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float32))
        self.register_buffer("std", torch.as_tensor(std, dtype=torch.float32))

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return (observations - self.mean) / self.std


class LayerNormCriticPolicy(TD3Policy):
    """SB3's TD3 policy whose critics normalise each hidden layer (``Linear -> LayerNorm ->
    ReLU``); the actor is unchanged. Offline, a critic's bootstrap targets query actions
    outside the data, and without the normalisation its values there can grow step after
    step; with it they stay bounded by the last layer's weights (Yue et al. 2023,
    "Understanding, Predicting and Better Resolving Q-Value Divergence in Offline-RL", and
    Ball et al. 2023, "Efficient Online Reinforcement Learning with Offline Data")."""

    def make_critic(
        self, features_extractor: BaseFeaturesExtractor | None = None
    ) -> ContinuousCritic:
        critic = super().make_critic(features_extractor)
        width = critic.features_extractor.features_dim + int(self.action_space.shape[0])
        arch = list(self.critic_kwargs["net_arch"])
        for idx in range(critic.n_critics):
            layers = create_mlp(
                width, 1, arch, self.activation_fn, post_linear_modules=[torch.nn.LayerNorm]
            )
            net = torch.nn.Sequential(*layers).to(self.device)
            critic.add_module(f"qf{idx}", net)
            critic.q_networks[idx] = net
        return critic
