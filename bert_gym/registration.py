"""Gymnasium registration of the environments of :mod:`bert_gym`."""

from __future__ import annotations

import math

import gymnasium

from bert_gym.observation import CONTROL_FREQUENCY


def max_episode_steps(time_limit: float, control_frequency: float = CONTROL_FREQUENCY) -> int:
    """The control step at which an episode of ``time_limit`` s truncates: what
    ``env.spec.max_episode_steps`` reports (Minari's ``recover_environment``, d3rlpy and RL Zoo
    read it)."""
    return math.ceil(float(time_limit) * float(control_frequency) - 1e-6)


def register_envs() -> None:
    """Register ``BertCrawl-v0`` and ``BertCrawlSuite-v0`` (a suite terrain every episode);
    idempotent. Envs with a controller inside are registered by the package of that controller.

    Both without Gymnasium's passive env checker (``disable_env_checker``): a wrapper frame on
    every step (about 1 us of the env overhead) for checks of the first step only, which
    ``tests/test_env.py`` runs in full (``gymnasium.utils.env_checker.check_env``, and SB3's);
    ``gym.make(..., disable_env_checker=False)`` puts it back.
    """
    if "BertCrawl-v0" not in gymnasium.registry:
        gymnasium.register(
            id="BertCrawl-v0", entry_point="bert_gym.env:BertCrawlEnv", disable_env_checker=True
        )
    if "BertCrawlSuite-v0" not in gymnasium.registry:
        gymnasium.register(
            id="BertCrawlSuite-v0",
            entry_point="bert_gym.wrappers:make_suite_env",
            disable_env_checker=True,
        )
