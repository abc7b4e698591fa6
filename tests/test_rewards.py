"""``bert_gym.rewards``: the one table of reward terms drives the env's info keys, its weights
argument and its reward (their sum), so a term is added in one place."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import bert_gym  # noqa: F401
from bert_gym import rewards
from bert_gym.env import BertCrawlEnv


def test_every_term_is_an_info_key_a_weight_and_documented() -> None:
    env = gym.make("BertCrawl-v0")
    _, info = env.reset(seed=0)
    assert [k for k in info if k.startswith("reward_")] == list(rewards.INFO_KEYS)
    assert all(info[k] == 0.0 for k in rewards.INFO_KEYS)  # zeros at reset
    assert dict(rewards.DEFAULT_WEIGHTS) == {n: t.weight for n, t in rewards.TERMS.items()}
    for name in rewards.TERMS:
        assert f"``{name}``" in BertCrawlEnv.__doc__, name  # the docstring's reward section
    env.close()


def test_terms_are_the_documented_formulas() -> None:
    step = rewards.Step(0.002, 0.02, False, 0.1, -0.2, [0.5] * 8, [0.4] * 8)
    got = rewards.terms(rewards.DEFAULT_WEIGHTS, step)
    assert got["reward_forward"] == pytest.approx(100.0 * 0.1)  # 0.1 m/s
    assert got["reward_healthy"] == 0.05
    assert got["reward_orientation"] == pytest.approx(-(0.01 + 0.04))
    assert got["reward_action_rate"] == pytest.approx(-8 * 0.01)
    fell = rewards.terms(rewards.DEFAULT_WEIGHTS, step._replace(fell=True))
    assert fell["reward_healthy"] == 0.0


def test_the_reward_is_the_sum_of_the_terms_with_the_weights_given() -> None:
    weights = {"forward": 10.0, "healthy": 0.0, "orientation": 3.0, "action_rate": 0.5}
    env = gym.make("BertCrawl-v0", reward_weights=weights)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    action = env.unwrapped.data.ctrl.copy()
    for _ in range(20):
        action = action + rng.normal(0.0, 0.01, 8)
        _, reward, _, _, info = env.step(action)
        assert reward == pytest.approx(sum(info[k] for k in rewards.INFO_KEYS), abs=1e-12)
        assert info["reward_healthy"] == 0.0  # its weight is 0
    env.close()
