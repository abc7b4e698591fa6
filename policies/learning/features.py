"""Features extractors of the offline learners (:mod:`policies.learning.offline`), in a module of
their own so that a saved model names a class that imports without side effects."""

from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor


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
