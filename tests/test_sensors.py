"""Sensors and actuation as on a robot: encoder and IMU noise (bert_gym.sensors), command latency
and pushes on the trunk (bert_gym.disturbances), all drawn from the env's RNG."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
from bert_gym import kinematics as kin

STEPS = 400
PUSH = {"force": 5.0, "duration": 0.2, "interval": [1.0, 1.5]}


def twin_walks(steps: int = STEPS, **kwargs) -> tuple[np.ndarray, np.ndarray, list, list]:
    """Observations and infos of a noiseless env and of one with ``kwargs``, from the same seed
    with the same actions (holding the standing command)."""
    out = []
    for kw in ({}, kwargs):
        env = gym.make("BertCrawl-v0", terrain="tiles", **kw)
        obs, info = env.reset(seed=2)
        action = env.unwrapped.last_action.copy()
        observations, infos = [obs], [info]
        for _ in range(steps):
            obs, *_, info = env.step(action)
            observations.append(obs)
            infos.append(info)
        env.close()
        out.append((np.array(observations, dtype=float), infos))
    (clean, clean_infos), (noisy, noisy_infos) = out
    return clean, noisy, clean_infos, noisy_infos


def structure() -> dict[str, slice]:
    env = gym.make("BertCrawl-v0")
    s = env.unwrapped.observation_structure
    env.close()
    return s


def test_encoder_noise_has_its_std_on_every_angle_and_nothing_else() -> None:
    std = math.radians(0.5)
    clean, noisy, clean_infos, noisy_infos = twin_walks(encoder_noise=std)
    s = structure()
    diff = noisy - clean
    angles = np.concatenate([diff[:, s["motor_angles"]], diff[:, s["joint_angles"]]], axis=1)
    assert angles.std() == pytest.approx(std, rel=0.05)
    assert np.abs(angles.mean()) < 0.1 * std
    assert np.all(angles.std(axis=0) > 0.7 * std)  # each of the 16
    np.testing.assert_array_equal(diff[:, s["joint_velocities"]], 0.0)
    np.testing.assert_array_equal(diff[:, s["imu"]], 0.0)
    for a, b in zip(clean_infos, noisy_infos, strict=True):  # the physics is untouched
        np.testing.assert_array_equal(a["trunk_position"], b["trunk_position"])


def test_imu_noise_on_roll_pitch_and_rates_and_the_task_coordinates_see_it() -> None:
    clean, noisy, _, _ = twin_walks(imu_noise={"angle": 0.01, "rate": 0.02})
    s = structure()
    imu = (noisy - clean)[:, s["imu"]]
    assert imu[:, :2].std() == pytest.approx(0.01, rel=0.05)
    assert imu[:, 2:].std() == pytest.approx(0.02, rel=0.05)
    np.testing.assert_array_equal((noisy - clean)[:, s["joint_angles"]], 0.0)
    for obs in noisy[-5:]:  # the task coordinates are computed from the noisy readings
        q, (roll, pitch) = obs[s["joint_angles"]], obs[s["imu"]][:2]
        np.testing.assert_allclose(
            obs[s["task_coordinates"]], kin.task_coordinates(q, roll, pitch), atol=2e-6
        )
    _, same, _, _ = twin_walks(steps=20, imu_noise=0.01)  # a number: both, in rad and rad/s
    assert np.abs(same[:, s["imu"]] - clean[:21, s["imu"]])[:, 2:].std() > 0.005


def test_noise_is_seeded_with_the_env() -> None:
    a = twin_walks(steps=10, encoder_noise=0.01, imu_noise=0.01)[1]
    b = twin_walks(steps=10, encoder_noise=0.01, imu_noise=0.01)[1]
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("delay", [1, 3])
def test_action_delay_applies_each_command_exactly_n_steps_late(delay: int) -> None:
    env = gym.make("BertCrawl-v0", action_delay=delay)
    u = env.unwrapped
    env.reset(seed=0)
    start = u.data.ctrl.copy()
    rng = np.random.default_rng(0)
    actions, applied = [], []
    for _ in range(12):
        a = u.last_action + rng.normal(0.0, 0.01, 8)
        env.step(a)
        actions.append(a)
        applied.append(u.data.ctrl.copy())
    for t in range(12):
        expected = start if t < delay else actions[t - delay]
        np.testing.assert_array_equal(applied[t], expected)
    env.reset(seed=0)  # a reset starts the queue again
    env.step(actions[0])
    np.testing.assert_array_equal(u.data.ctrl, start)
    env.close()


def test_pushes_report_their_force_and_move_the_trunk() -> None:
    _, _, clean_infos, infos = twin_walks(steps=300, push=PUSH)
    force = np.array([i["push"] for i in infos])
    assert np.all(force[:, 2] == 0.0)
    magnitude = np.linalg.norm(force, axis=1)
    on = magnitude > 0
    np.testing.assert_allclose(magnitude[on], 5.0)
    starts = np.flatnonzero(on[1:] & ~on[:-1]) + 1
    dt = 0.02
    assert len(starts) >= 3
    gaps = np.diff(starts) * dt
    assert np.all(gaps >= 1.0 - 1e-9) and np.all(gaps <= 1.5 + dt)
    for start in starts[:-1]:  # 0.2 s = 10 control steps, one direction each
        assert on[start : start + 10].all() and not on[start + 10]
        assert len({tuple(f) for f in force[start : start + 10]}) == 1
    first = starts[0]
    moved = infos[first + 10]["trunk_position"] - clean_infos[first + 10]["trunk_position"]
    direction = force[first, :2] / 5.0
    assert moved[:2] @ direction > 1e-4  # m, along the push
    np.testing.assert_array_equal(infos[0]["push"], 0.0)  # at reset


def test_without_push_info_reports_zero_force() -> None:
    env = gym.make("BertCrawl-v0")
    _, info = env.reset(seed=0)
    _, *_, step_info = env.step(env.unwrapped.last_action)
    np.testing.assert_array_equal(info["push"], 0.0)
    np.testing.assert_array_equal(step_info["push"], 0.0)
    env.close()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"encoder_noise": -0.1}, r"encoder_noise must be in \[0, 0.2\] rad"),
        ({"imu_noise": 1.0}, r"imu_noise must be in \[0, 0.2\]"),
        ({"imu_noise": {"angel": 0.01}}, r"imu_noise: unknown key\(s\) \['angel'\]"),
        ({"action_delay": 1.5}, "action_delay"),
        ({"action_delay": 51}, r"action_delay must be in \[0, 50\]"),
        ({"push": {"force": 5.0}}, "push must be None or a dict with keys"),
        ({"push": {**PUSH, "force": -1.0}}, r"push\['force'\] must be in \[0, 100\] N"),
        ({"push": {**PUSH, "interval": [0.1, 0.5]}}, r"push\['interval'\]\[0\] must be in"),
        ({"push": {**PUSH, "interval": [2.0, 1.0]}}, r"push\['interval'\]\[1\] must be in"),
        ({"push": {**PUSH, "interval": 3.0}}, r"push\['interval'\] must be \[lo, hi\]"),
    ],
)
def test_bad_imperfection_arguments_name_the_argument_and_range(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        gym.make("BertCrawl-v0", **kwargs)
