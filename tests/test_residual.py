"""The residual wrapper: exact expert reproduction, the residual's effect, spaces and terrains."""

from __future__ import annotations

import json
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import bert_gym  # noqa: F401  (registers the envs)
import terrains
from bert_gym import observation
from policies import CrawlPolicy
from policies.harness import run_episode
from policies.learning.residual import N_PHASES, ResidualCrawlWrapper, make_residual_env

TERRAIN = {"kind": "tiles", "seed": 5, "max_height": 0.005, "tile_size": 0.1}


def test_zero_residual_reproduces_the_expert_bit_for_bit() -> None:
    """A full 20 s episode: every observation, reward (the base env's terms; the wrapper adds
    its margin term) and trunk position is identical."""
    base = gym.make("BertCrawl-v0", terrain=TERRAIN, time_limit=20.0)
    expert = run_episode(base, None, seed=11)
    env = gym.make("BertCrawlResidual-v0", terrain=TERRAIN, time_limit=20.0)
    obs, info = env.reset(seed=11)
    positions, motor, rewards, done = [], [], [], False
    base_part = env.unwrapped.observation_structure["motor_angles"]
    while not done:
        obs, reward, terminated, truncated, info = env.step(np.zeros(8, dtype=np.float32))
        done = terminated or truncated
        positions.append(info["trunk_position"])
        motor.append(obs[base_part])
        rewards.append(reward - info["reward_margin"])  # the base env's terms
        bounds = env.unwrapped.action_space  # the base env's motor-angle bounds (rad)
        clipped = np.clip(info["expert_action"], bounds.low, bounds.high)
        np.testing.assert_array_equal(info["applied_action"], clipped)
    assert truncated and not expert.terminated
    assert len(positions) == len(expert.trunk_position) == 1000
    np.testing.assert_array_equal(np.array(positions), expert.trunk_position)
    np.testing.assert_array_equal(np.array(motor), expert.motor_angles)
    assert sum(rewards) == expert.reward
    # run_episode itself drives the residual env with the expert's info keys: same distance
    assert info["distance"] == expert.distance


def test_the_inner_expert_told_the_robot_is_the_told_expert() -> None:
    """``expert_params={"robot": ...}`` tells the inner expert the env's robot: with a zero
    residual it walks the env as ``CrawlPolicy(robot=...)`` does, trunk position for trunk
    position, and not as the nominal expert does."""
    robot, steps = "hardware_2023", 250
    base = gym.make("BertCrawl-v0", terrain=TERRAIN, time_limit=steps / 50.0, robot=robot)
    told = run_episode(base, CrawlPolicy(robot=robot), seed=3)
    nominal = run_episode(base, CrawlPolicy(), seed=3)
    env = gym.make(
        "BertCrawlResidual-v0",
        terrain=TERRAIN,
        time_limit=steps / 50.0,
        robot=robot,
        expert_params={"robot": robot},
    )
    env.reset(seed=3)
    assert env.get_wrapper_attr("expert").robot.spring_stiffness == 2.75  # Nm/rad, the preset's
    positions, done = [], False
    while not done:
        _, _, terminated, truncated, info = env.step(np.zeros(8, dtype=np.float32))
        done = terminated or truncated
        positions.append(info["trunk_position"])
    np.testing.assert_array_equal(np.array(positions), told.trunk_position)
    assert np.abs(told.trunk_position - nominal.trunk_position).max() > 1e-4  # m


def test_info_reports_the_planned_pace() -> None:
    """Issue 10: the residual env's info carries the pace the expert planned for the command:
    0 before the first Stance and while standing, MAX_SPEED (clamped) for 10 mm/s on flat."""
    from policies.crawl import pace

    for command, planned, clamped in ((0.01, pace.MAX_SPEED, True), (0.0, 0.0, False)):
        env = make_residual_env(terrain="flat", time_limit=5.0, command_velocity=command)
        env.reset(seed=0)
        infos = [env.step(np.zeros(8, dtype=np.float32))[-1] for _ in range(150)]
        env.close()
        assert infos[0]["planned_speed"] == 0.0  # Init
        assert infos[-1]["planned_speed"] == pytest.approx(planned)
        assert infos[-1]["pace_clamped"] is clamped


def test_reset_restarts_the_expert() -> None:
    """After an episode the controller starts afresh: the second episode equals the first."""
    env = make_residual_env(terrain="flat", time_limit=1.0)
    runs = []
    for _ in range(2):
        obs, _ = env.reset(seed=3)
        steps = [obs]
        for _ in range(30):
            obs, *_ = env.step(np.zeros(8, dtype=np.float32))
            steps.append(obs)
        runs.append(np.array(steps))
    np.testing.assert_array_equal(runs[0], runs[1])


@pytest.mark.parametrize("scale", [0.05, [0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08]])
def test_constant_residual_shifts_the_command_by_scale_times_residual(scale) -> None:
    env = make_residual_env(terrain="flat", residual_scale=scale, time_limit=1.0)
    residual = np.array([1.0, -1.0, 0.5, -0.5, 0.25, -0.25, 0.1, 0.0], dtype=np.float32)
    env.reset(seed=0)
    for _ in range(20):
        _, _, _, _, info = env.step(residual)
        expected = info["expert_action"].astype(np.float64) + np.asarray(scale) * residual
        low, high = env.env.action_space.low, env.env.action_space.high
        assert np.all((expected > low) & (expected < high))  # no clipping here
        np.testing.assert_array_equal(info["applied_action"], expected)


def test_residual_is_clipped_to_the_action_bounds() -> None:
    env = make_residual_env(terrain="flat", residual_scale=10.0, time_limit=1.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.full(8, 5.0, dtype=np.float32))  # |r| > 1 is clipped too
    np.testing.assert_array_equal(info["applied_action"], env.env.action_space.high)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.full(8, np.nan, dtype=np.float32))


def test_check_env_and_json_kwargs() -> None:
    env = gym.make("BertCrawlResidual-v0", terrain=TERRAIN, residual_scale=0.05, time_limit=2.0)
    json.dumps(env.spec.kwargs)
    env.spec.to_json()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "different from the unwrapped version": intended
        check_env(env.env.env, skip_render_check=True)  # the wrapper itself, no checkers
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (8,), np.float32)


def test_observation_structure() -> None:
    env = make_residual_env(terrain="flat", time_limit=1.0)
    s = env.observation_structure
    assert s["expert_action"] == slice(observation.SIZE, observation.SIZE + 8)
    assert s["expert_phase"] == slice(observation.SIZE + 8, observation.SIZE + 8 + N_PHASES)
    obs, info = env.reset(seed=1)
    assert obs.shape == env.observation_space.shape == (observation.SIZE + 8 + N_PHASES,)
    np.testing.assert_array_equal(obs[s["expert_action"]], info["expert_action"])
    assert obs[s["expert_phase"]].sum() == 1.0
    assert int(np.argmax(obs[s["expert_phase"]])) == info["expert_phase"]
    bare = make_residual_env(
        terrain="flat", include_expert_action=False, include_phase=False, time_limit=1.0
    )
    assert bare.observation_space.shape == (observation.SIZE,)
    assert set(bare.observation_structure) == set(observation.STRUCTURE)


def test_terrain_suite_per_episode() -> None:
    env = gym.make("BertCrawlResidual-v0", terrain_suite="rough", time_limit=1.0)
    names = {e["name"] for e in terrains.suite("rough")}
    first = [env.reset(seed=s)[1]["terrain"] for s in range(6)]
    again = [env.reset(seed=s)[1]["terrain"] for s in range(6)]
    assert first == again  # the episode seed fixes the entry and its terrain seed
    assert all(t["name"] in names for t in first)
    assert len({t["name"] for t in first}) > 1
    _, info = env.reset(seed=0, options={"terrain_index": 3})
    assert info["terrain"]["name"] == terrains.suite("rough")[3]["name"]
    env.get_wrapper_attr("set_max_difficulty")(0.25)
    for s in range(8):
        assert env.reset(seed=s)[1]["terrain"].get("difficulty", 0.0) <= 0.25


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"residual_scale": -0.1}, "residual_scale"),
        ({"residual_scale": [0.1, 0.2]}, "residual_scale"),
        ({"include_phase": "yes"}, "include_phase"),
        ({"terrain_suite": "nope"}, "suite"),
        ({"terrain_suite": "smoke", "terrain": "flat"}, "terrain_suite or terrain"),
        ({"terrain_suite": "smoke", "max_difficulty": 2}, "max_difficulty"),
    ],
)
def test_bad_kwargs(kwargs, message) -> None:
    with pytest.raises(ValueError, match=message):
        make_residual_env(**kwargs)


def test_wrapper_needs_bert() -> None:
    with pytest.raises(ValueError, match="BertCrawl-v0"):
        ResidualCrawlWrapper(gym.make("Pendulum-v1"))


def test_margin_term_penalises_lift_offs_below_the_threshold() -> None:
    """Above the expert's own margin every lift-off is penalised by the shortfall; at 0 none."""

    def run(threshold: float) -> tuple[list[float], list[float]]:
        env = gym.make(
            "BertCrawlResidual-v0", terrain="flat", time_limit=30.0, margin_threshold=threshold
        )
        _, info = env.reset(seed=0)
        contact = np.asarray(info["contact"], dtype=bool)
        terms, shortfalls = [], []
        done = False
        while not done:
            _, _, term, trunc, info = env.step(np.zeros(8, dtype=np.float32))
            now = np.asarray(info["contact"], dtype=bool)
            if now.sum() == 3 and (contact & ~now).sum() == 1:
                shortfalls.append(threshold - info["stability_margin"])
            contact = now
            terms.append(info["reward_margin"])
            done = term or trunc
        env.close()
        return terms, shortfalls

    terms, shortfalls = run(0.06)
    penalties = [t for t in terms if t < 0]
    assert len(penalties) == len(shortfalls) >= 3  # one per lift-off in 30 s
    np.testing.assert_allclose(penalties, [-200.0 * s for s in shortfalls], rtol=1e-12)
    terms, _ = run(0.0)
    assert all(t == 0.0 for t in terms)


def test_gait_residual_scales_the_pace_and_zero_is_the_expert() -> None:
    """Issue 12: the gait-level residual (3 entries after the joints') modulates the expert's
    gait through ``request_gait``: zero reproduces the expert bit for bit, ``g0 = -1`` halves
    the speed the pace is planned for (10 mm/s -> 5 mm/s: unclamped), and the stride and the
    margin target follow ``g2`` and ``g1``."""
    from policies.crawl import pace
    from policies.learning.residual import gait_entries

    def run(env, action, steps=300):
        env.reset(seed=4)
        return [env.step(action)[-1] for _ in range(steps)]

    plain = make_residual_env(terrain="flat", time_limit=10.0)
    both = make_residual_env(terrain="flat", time_limit=10.0, gait_residual=True)
    gait = make_residual_env(
        terrain="flat", time_limit=10.0, gait_residual=True, joint_residual=False
    )
    assert both.action_space.shape == (8 + len(gait_entries()),)
    assert gait.action_space.shape == (len(gait_entries()),)
    expert = run(plain, np.zeros(8, dtype=np.float32))
    zero = run(both, np.zeros(11, dtype=np.float32))
    np.testing.assert_array_equal(
        [i["trunk_position"] for i in expert], [i["trunk_position"] for i in zero]
    )
    slow = run(gait, np.array([-1.0, 0.0, 0.0], dtype=np.float32))
    assert expert[-1]["planned_speed"] == pace.MAX_SPEED
    assert slow[-1]["planned_speed"] == pytest.approx(0.005, rel=1e-6)
    assert not slow[-1]["pace_clamped"]
    assert slow[-1]["distance"] < expert[-1]["distance"]
    run(gait, np.array([0.0, 1.0, -1.0], dtype=np.float32), steps=150)
    params = gait.expert_controller.params
    assert params.step_length == pytest.approx(round(0.08 * 2**-0.25, 3))
    assert params.sm_threshold == pytest.approx(round(0.03 * 2**0.2, 3))
    with pytest.raises(ValueError, match="both be False"):
        make_residual_env(terrain="flat", joint_residual=False)
    for env in (plain, both, gait):
        env.close()
