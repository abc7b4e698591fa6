"""Soak: random actions over every terrain kind at full difficulty never raise, never warn,
and never give a non-finite observation, reward or ``info`` value (issue 14 F4).

At CI size 3,600 steps in all (26 s for this file, measured on two shared cores at load 6-7);
``--run-slow`` adds a 10**6-step soak over all kinds (hours at that load; figures in
docs/reliability.md)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
import terrains

CI_STEPS_PER_KIND = 600  # x 6 kinds = 3,600 random steps
SLOW_STEPS = 10**6


@dataclasses.dataclass
class Soak:
    """What a soak saw."""

    steps: int = 0
    episodes: int = 0
    airborne: int = 0  # steps with no foot in contact (stability margin by the finite rule)
    warnings: int = 0  # steps with info["physics_warning"]
    bad: list[str] = dataclasses.field(default_factory=list)  # first non-finite findings


def _nonfinite(prefix: str, value: Any) -> list[str]:
    """Names of the non-finite numbers in an info value (nested dicts and arrays included)."""
    if isinstance(value, dict):
        return [n for k, v in value.items() for n in _nonfinite(f"{prefix}.{k}", v)]
    if isinstance(value, str | bool | np.bool_) or value is None:
        return []
    array = np.asarray(value)
    if array.dtype.kind in "fc" and not np.all(np.isfinite(array)):
        return [prefix]
    return []


def soak(kind: str, steps: int, seed: int = 0) -> Soak:
    """``steps`` uniformly random actions on ``kind`` at difficulty 1 (a fresh terrain each
    episode), checking every observation, reward and info value."""
    env = gym.make("BertCrawl-v0", terrain={"kind": kind, "difficulty": 1.0})
    rng = np.random.default_rng(seed)
    low, high = env.action_space.low, env.action_space.high
    seen = Soak()
    obs, info = env.reset(seed=seed)
    keys = set(info)
    while seen.steps < steps:
        obs, reward, terminated, truncated, info = env.step(rng.uniform(low, high))
        seen.steps += 1
        seen.airborne += not np.any(info["contact"])
        seen.warnings += bool(info["physics_warning"])
        problems = [n for k, v in info.items() for n in _nonfinite(k, v)]
        if not np.all(np.isfinite(obs)) or not env.observation_space.contains(obs):
            problems.append("observation")
        if not math.isfinite(reward):
            problems.append("reward")
        if set(info) != keys:
            problems.append(f"info keys {sorted(set(info) ^ keys)}")
        if problems and len(seen.bad) < 10:
            seen.bad.append(f"{kind} step {seen.steps}: {problems}")
        if terminated or truncated:
            seen.episodes += 1
            obs, info = env.reset()
            if any(_nonfinite(k, v) for k, v in info.items()):
                seen.bad.append(f"{kind} reset after step {seen.steps}")
    env.close()
    return seen


@pytest.mark.parametrize("kind", terrains.KINDS)
def test_random_actions_keep_every_value_finite(kind: str) -> None:
    seen = soak(kind, CI_STEPS_PER_KIND, seed=terrains.KINDS.index(kind))
    assert seen.bad == []
    assert seen.warnings == 0


def test_the_soak_covers_steps_with_no_foot_down() -> None:
    """The case that gave -inf (issue 14 F4) is exercised: random actions lift every foot."""
    seen = soak("tiles", 300, seed=1)
    assert seen.airborne > 0 and seen.bad == []


@pytest.mark.slow
def test_a_million_random_steps_over_every_kind() -> None:
    per_kind = SLOW_STEPS // len(terrains.KINDS) + 1
    for i, kind in enumerate(terrains.KINDS):
        seen = soak(kind, per_kind, seed=100 + i)
        assert seen.bad == [] and seen.warnings == 0, seen
        assert seen.episodes > 0  # random actions fall: resets are soaked too
