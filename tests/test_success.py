"""Success as the ecosystem reads it: ``info["is_success"]``, ``terminate_on_success`` and the
spec's ``max_episode_steps`` (what SB3's EvalCallback, Minari's ``recover_environment`` and
d3rlpy's ``get_minari`` read)."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import bert_gym  # noqa: F401
import policies  # noqa: F401  (registers BertCrawlResidual-v0)
import terrains
from bert_gym.crossing import crossing_goal
from policies import CrawlPolicy

SHORT = {"kind": "flat", "length": 0.05}  # a course whose goal is 0.6 m of trunk travel


def _move_trunk_to(env: gym.Env, x: float) -> None:
    u = env.unwrapped
    qpos = u.data.qpos.copy()
    qpos[0] = x
    u.set_state(qpos, u.data.qvel.copy())


def _hold(env: gym.Env) -> np.ndarray:
    return env.unwrapped.data.ctrl.copy()  # the servo commands of the home pose (~ at rest)


def test_goal_is_the_evaluations_crossing_goal() -> None:
    env = gym.make("BertCrawl-v0", terrain=SHORT)
    env.reset(seed=0)
    assert crossing_goal(SHORT) == pytest.approx(terrains.course_end(SHORT) + 0.15 + 0.05)
    assert crossing_goal(SHORT) == pytest.approx(0.6)
    env.close()


def test_is_success_latches_once_the_trunk_passes_the_goal() -> None:
    env = gym.make("BertCrawl-v0", terrain=SHORT)
    _, info = env.reset(seed=0)
    assert info["is_success"] is False
    _, _, terminated, _, info = env.step(_hold(env))
    assert info["is_success"] is False and not terminated
    _move_trunk_to(env, 0.59)  # 1 cm short
    _, _, _, _, info = env.step(_hold(env))
    assert info["is_success"] is False
    _move_trunk_to(env, 0.61)
    _, _, terminated, _, info = env.step(_hold(env))
    assert info["is_success"] is True and not terminated  # the default does not end it
    _move_trunk_to(env, 0.0)  # once crossed, crossed
    _, _, _, _, info = env.step(_hold(env))
    assert info["is_success"] is True
    _, info = env.reset(seed=1)
    assert info["is_success"] is False
    env.close()


def test_terminate_on_success_ends_the_episode_there() -> None:
    env = gym.make("BertCrawl-v0", terrain=SHORT, terminate_on_success=True)
    env.reset(seed=0)
    _move_trunk_to(env, 0.61)
    _, _, terminated, truncated, info = env.step(_hold(env))
    assert terminated and not truncated and info["is_success"]
    assert not info["physics_warning"]
    env.close()


def test_terminate_on_success_must_be_a_bool() -> None:
    with pytest.raises(ValueError, match="terminate_on_success must be a bool"):
        gym.make("BertCrawl-v0", terminate_on_success=1)


def test_a_height_map_without_a_course_never_succeeds() -> None:
    env = gym.make("BertCrawl-v0")
    env.reset(seed=0)
    u = env.unwrapped
    u.set_heightfield(u.heightmap)  # no spec: a custom map, no course, no goal
    _move_trunk_to(env, 0.9)
    _, _, _, _, info = env.step(_hold(env))
    assert info["terrain"] == {"kind": "custom"} and info["is_success"] is False
    env.close()


@pytest.mark.parametrize(
    ("env_id", "kwargs", "steps"),
    [
        ("BertCrawl-v0", {}, 6000),  # 120 s at 50 Hz
        ("BertCrawl-v0", {"time_limit": 420.0}, 21000),
        ("BertCrawl-v0", {"time_limit": 2.01, "control_frequency": 100}, 201),
        ("BertCrawlSuite-v0", {"terrain_suite": "crossing", "time_limit": 300.0}, 15000),
        ("BertCrawlResidual-v0", {}, 6000),
    ],
)
def test_spec_max_episode_steps_is_the_time_limit(env_id: str, kwargs: dict, steps: int) -> None:
    env = gym.make(env_id, **kwargs)
    assert env.spec.max_episode_steps == steps
    env.close()


def test_the_env_truncates_at_its_spec_max_episode_steps() -> None:
    env = gym.make("BertCrawl-v0", time_limit=0.1)
    env.reset(seed=0)
    n, truncated = 0, False
    while not truncated:
        _, _, terminated, truncated, _ = env.step(_hold(env))
        assert not terminated
        n += 1
    assert n == env.spec.max_episode_steps == 5
    env.close()


def test_an_explicit_max_episode_steps_still_wins() -> None:
    env = gym.make("BertCrawl-v0", max_episode_steps=7)
    assert env.spec.max_episode_steps == 7
    env.reset(seed=0)
    for _ in range(6):
        assert not env.step(_hold(env))[3]
    assert env.step(_hold(env))[3]  # TimeLimit at step 7
    env.close()


@pytest.mark.filterwarnings(r"ignore:`\w+` is set to None")
def test_minari_dataset_recovers_an_env_with_max_episode_steps_and_the_same_end(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # d3rlpy's get_minari wraps the recovered env in TimeLimit(env.spec.max_episode_steps):
    # it needs an int there. The episode, ended by the crossing (terminated), replays so.
    import minari
    from minari.data_collector import EpisodeBuffer

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    env = gym.make("BertCrawl-v0", terrain=SHORT, time_limit=200.0, terminate_on_success=True)
    policy = CrawlPolicy()
    obs, _ = env.reset(seed=3)
    observations, actions, rewards, terminations, truncations = [obs], [], [], [], []
    terminated = truncated = False
    while not (terminated or truncated):
        action, _ = policy.predict(obs, deterministic=True)
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        actions.append(action)
        rewards.append(reward)
        terminations.append(terminated)
        truncations.append(truncated)
    assert terminated and info["is_success"] and not truncated
    buffer = EpisodeBuffer(
        id=0,
        seed=3,
        observations=np.stack(observations),
        actions=np.stack(actions),
        rewards=np.array(rewards),
        terminations=np.array(terminations),
        truncations=np.array(truncations),
    )
    minari.create_dataset_from_buffers(
        "bert/success-test-v0", [buffer], env=env, algorithm_name="expert"
    )
    env.close()

    dataset = minari.load_dataset("bert/success-test-v0")
    episode = next(dataset.iterate_episodes())
    assert episode.terminations[-1] and not episode.truncations.any()
    recovered = dataset.recover_environment()
    assert recovered.spec.max_episode_steps == 10000  # 200 s at 50 Hz
    recovered.reset(seed=3)
    ends = [recovered.step(a)[2] for a in episode.actions]
    assert ends[-1] and not any(ends[:-1])  # terminated at the recorded step, not before
    recovered.close()


def _ended(terminated: bool, is_success: bool, distance: float):
    from policies.harness import Trajectory

    empty = np.empty((0,))
    arrays = dict.fromkeys(
        ("time", "phase", "task", "pose_des", "task_des", "trunk_position", "joint_angles",
         "motor_angles", "contact_forces"), empty,
    )  # fmt: skip
    return Trajectory(
        **arrays, terminated=terminated, is_success=is_success, distance=distance, sim_time=9.0
    )


def test_an_episode_the_env_ended_on_its_crossing_is_a_success() -> None:
    from policies.evaluation.records import classify

    assert classify(_ended(True, True, 0.61), goal=0.6)[0] == "success"
    assert classify(_ended(True, False, 0.61), goal=0.6)[0] == "fall"  # terminated otherwise
    assert classify(_ended(True, True, 0.61), goal=0.8)[0] == "fall"  # short of a --goal
    assert classify(_ended(False, True, 0.61), goal=0.6)[0] == "success"


def test_the_harness_reads_is_success_at_the_end() -> None:
    from policies.harness import run_episode

    env = gym.make("BertCrawl-v0", terrain=SHORT, time_limit=200.0, terminate_on_success=True)
    traj = run_episode(env, CrawlPolicy(), seed=0)
    env.close()
    assert traj.terminated and traj.is_success and traj.distance >= 0.6
