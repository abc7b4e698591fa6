"""After ``close()`` the env refuses to step, reset or render (it rendered black frames), and
rendering without a render mode says what to pass (issue 24, item 10)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import error

import bert_gym  # noqa: F401  (registers BertCrawl-v0)


@pytest.mark.parametrize("method", ["step", "reset", "render"])
def test_a_closed_env_refuses_to_go_on(method: str) -> None:
    env = gym.make("BertCrawl-v0", terrain={"kind": "flat"}, render_mode="rgb_array")
    env.reset(seed=0)
    env.render()
    env.close()
    calls = {
        "step": lambda: env.unwrapped.step(np.zeros(8)),
        "reset": lambda: env.unwrapped.reset(seed=0),
        "render": lambda: env.unwrapped.render(),
    }
    with pytest.raises(error.ClosedEnvironmentError, match=f"{method}\\(\\) after close"):
        calls[method]()


def test_render_without_a_render_mode_says_what_to_pass() -> None:
    env = gym.make("BertCrawl-v0", terrain={"kind": "flat"})
    env.reset(seed=0)
    with pytest.raises(ValueError, match="render_mode='rgb_array'"):
        env.unwrapped.render()
    env.close()
