"""``CrawlPolicy`` keeps its own controllers: the plain SB3 loop ``policy.predict(obs)`` walks."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
from policies import CrawlPolicy

WALK_TIME = 30.0  # s of simulated time
MIN_DISTANCE = 0.08  # m the plain loop must cover on flat ground in WALK_TIME


def _plain_loop(policy: CrawlPolicy, env: gym.Env, steps: int) -> float:
    obs, _ = env.reset(seed=0)
    x0 = float(env.unwrapped.data.qpos[0])
    for _ in range(steps):
        action, _ = policy.predict(obs)  # no state passed back
        obs, _, terminated, _, _ = env.step(action)
        assert not terminated
    return float(env.unwrapped.data.qpos[0]) - x0


def test_plain_predict_loop_walks_and_reset_starts_over() -> None:
    env = gym.make("BertCrawl-v0", terrain="flat", time_limit=2 * WALK_TIME)
    policy = CrawlPolicy()
    steps = round(WALK_TIME / env.unwrapped.dt)
    distance = _plain_loop(policy, env, steps)
    assert distance >= MIN_DISTANCE, f"walked {distance:.3f} m in {WALK_TIME} s"
    # a reset policy on a reset env repeats the walk exactly (the controllers started over)
    policy.reset()
    again = _plain_loop(policy, env, steps)
    assert again == distance
    # passing the state back, as SB3's evaluate_policy does, gives the same walk
    obs, _ = env.reset(seed=0)
    x0 = float(env.unwrapped.data.qpos[0])
    fresh, state = CrawlPolicy(), None
    for _ in range(steps):
        action, state = fresh.predict(obs, state=state)
        obs, *_ = env.step(action)
    assert float(env.unwrapped.data.qpos[0]) - x0 == distance
    env.close()


def test_batch_size_change_makes_new_controllers() -> None:
    env = gym.make("BertCrawl-v0", terrain="flat")
    obs, _ = env.reset(seed=0)
    policy = CrawlPolicy()
    one, _ = policy.predict(obs)
    two, state = policy.predict(np.stack([obs, obs]))
    assert len(state) == 2 and np.array_equal(two[0], two[1])
    assert one.shape == (8,) and two.shape == (2, 8)
    env.close()
