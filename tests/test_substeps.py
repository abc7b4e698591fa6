"""bert_gym.substeps: the env's physics substep by substep is the env's physics, bit for bit."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import bert_gym  # noqa: F401  (registers the envs)
from bert_gym.robot import THESIS
from bert_gym.substeps import SubstepRecorder, foot_forces
from policies.crawl.policy import CrawlPolicy


def _walk(record: bool, steps: int = 150) -> tuple[np.ndarray, SubstepRecorder | None, object]:
    env = gym.make("BertCrawl-v0", terrain="flat")
    recorder = SubstepRecorder.install(env.unwrapped) if record else None
    policy = CrawlPolicy()
    obs, _ = env.reset(seed=0)
    observations = []
    for _ in range(steps):
        action, _ = policy.predict(obs)
        obs, *_ = env.step(action)
        observations.append(obs)
    return np.array(observations), recorder, env


def test_recorded_physics_is_the_envs_and_sees_the_feet_on_the_ground() -> None:
    plain, _, env_a = _walk(False)
    recorded, recorder, env_b = _walk(True)
    np.testing.assert_array_equal(recorded, plain)  # 3 s of the expert, bit for bit
    assert recorder is not None
    n = len(recorder.time)
    assert n == 150 * env_b.unwrapped.frame_skip  # every substep, 1 kHz
    np.testing.assert_allclose(np.diff(recorder.time), env_b.unwrapped.model.opt.timestep)
    force = np.array(recorder.force)[-100:]
    z = np.array(recorder.z)[-100:]
    # standing in Stance on flat ground: four feet down, their radius above it, ~Bert's weight
    normal, _ = foot_forces(env_b.unwrapped)
    weight = float(env_b.unwrapped.model.body_subtreemass[1]) * 9.81
    assert abs(normal.sum() - weight) < 0.1 * weight
    assert abs(force[-1].sum() - weight) < 0.1 * weight
    assert np.all(np.abs(z[-1] - THESIS.foot_radius) < 1e-3)  # foot centres, flat ground
    env_a.close()
    env_b.close()
