"""``CrawlPolicy(robot=...)`` with the thesis' Bert is today's controller, bit for bit.

``tests/data/crawl_golden.npz`` holds the expert's actions (float32, as ``predict`` returns
them) over :data:`STEPS` control steps on flat ground and on one course of the ``crossing``
suite, recorded at the commit before the controller took the robot as a value (issue 22,
item 1). The test replays the walks with the default robot, the preset name and the
:data:`bert_gym.robot.THESIS` value and compares every byte. Re-record (only when a change of
behaviour is meant) with ``python tests/test_policy_robot_golden.py``.
"""

from __future__ import annotations

import inspect
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
import terrains
from policies import CrawlPolicy

GOLDEN = Path(__file__).parent / "data" / "crawl_golden.npz"
STEPS = 1000  # control steps per walk (20 s at 50 Hz: Init and five steps)
COURSES: dict[str, dict[str, Any]] = {
    "flat": {"kind": "flat"},
    "crossing_sparse_blocks": next(
        s for s in terrains.suite("crossing") if s["name"] == "crossing_sparse_blocks"
    ),
}


def walk(spec: dict[str, Any], steps: int = STEPS, **policy_kwargs: Any) -> np.ndarray:
    """The expert's actions ``(steps, 8)`` (float32) on ``spec`` from ``reset(seed=0)``."""
    env = gym.make("BertCrawl-v0", terrain=spec, time_limit=steps / 50.0 + 1.0)
    policy = CrawlPolicy(**policy_kwargs)
    obs, _ = env.reset(seed=0)
    actions = []
    for _ in range(steps):
        action, _ = policy.predict(obs)
        actions.append(action)
        obs, _, terminated, truncated, _ = env.step(action)
        assert not (terminated or truncated)
    env.close()
    return np.array(actions, dtype=np.float32)


def _robot_arguments() -> list[dict[str, Any]]:
    """The ways of saying "the thesis' Bert" (only the default before ``robot=`` existed)."""
    if "robot" not in inspect.signature(CrawlPolicy).parameters:
        return [{}]
    from bert_gym.robot import THESIS

    return [{}, {"robot": None}, {"robot": "thesis"}, {"robot": THESIS}, {"robot": {}}]


@pytest.mark.parametrize("course", list(COURSES))
@pytest.mark.parametrize("kwargs", _robot_arguments(), ids=lambda k: repr(k.get("robot", "-")))
def test_the_thesis_robot_walks_as_recorded(course: str, kwargs: dict[str, Any]) -> None:
    expected = np.load(GOLDEN)[course]
    actions = walk(COURSES[course], **kwargs)
    assert actions.dtype == expected.dtype and actions.shape == expected.shape
    assert actions.tobytes() == expected.tobytes(), (
        f"first difference at step {int(np.argmax(np.any(actions != expected, axis=1)))}"
    )


def test_copies_of_the_thesis_robot_keep_the_nominal_fast_paths() -> None:
    """A deep copy or a pickle round trip (the bench's restarts, the process pools) of the
    thesis' robot, or of a policy holding it, is :data:`bert_gym.robot.THESIS` itself: the
    controller's nominal fast paths test identity. Other robots come back equal."""
    import copy
    import pickle

    from bert_gym.robot import THESIS, resolve

    assert copy.deepcopy(THESIS) is THESIS and pickle.loads(pickle.dumps(THESIS)) is THESIS
    policy = copy.deepcopy(CrawlPolicy())
    assert policy.robot is THESIS and policy.new_controller().robot is THESIS
    other = resolve({"knee": "outside", "trunk_mass": 2.8})
    again = pickle.loads(pickle.dumps(other))
    assert again == other and hash(again) == hash(other) and again.knee_signs == (1, 1, -1, -1)


if __name__ == "__main__":
    if len(sys.argv) > 1:
        raise SystemExit("usage: python tests/test_policy_robot_golden.py")
    recorded = {name: walk(spec) for name, spec in COURSES.items()}
    GOLDEN.parent.mkdir(exist_ok=True)
    np.savez_compressed(GOLDEN, **recorded)
    print({name: a.shape for name, a in recorded.items()})
