"""BertCrawl-v0: the Gymnasium contract, determinism, bad input, robustness and rendering."""

from __future__ import annotations

import gc
import inspect
import pickle
import re
import warnings

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
from bert_gym import robot
from bert_gym.env import BertCrawlEnv

TILES = {"kind": "tiles", "max_height": 0.012}


def full_state(env: gym.Env) -> np.ndarray:
    u = env.unwrapped
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    out = np.empty(mujoco.mj_stateSize(u.model, spec))
    mujoco.mj_getState(u.model, u.data, out, spec)
    return out


def rollout(env: gym.Env, seed: int, steps: int, action_seed: int = 0):
    """Observations, rewards and MuJoCo states of ``steps`` random actions after reset(seed)."""
    rng = np.random.default_rng(action_seed)
    obs, _ = env.reset(seed=seed)
    out_obs, rewards, states = [obs], [], []
    low, high = env.action_space.low, env.action_space.high
    for _ in range(steps):
        obs, reward, terminated, truncated, _ = env.step(rng.uniform(low, high).astype(np.float32))
        out_obs.append(obs)
        rewards.append(reward)
        states.append(full_state(env))
        if terminated or truncated:
            obs, _ = env.reset()
            out_obs.append(obs)
    return np.array(out_obs), np.array(rewards), np.array(states)


def test_gymnasium_check_env_passes() -> None:
    from gymnasium.utils.env_checker import check_env

    env = gym.make("BertCrawl-v0", terrain=TILES)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
    messages = [str(w.message) for w in caught]
    # the one advice allowed: actions are motor angles in radians, not a normalised box
    assert all("symmetric and normalized" in m for m in messages), messages
    env.close()


def test_stable_baselines3_check_env_passes() -> None:
    from stable_baselines3.common import env_checker as sb3_checker

    env = gym.make("BertCrawl-v0", terrain=TILES)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_checker.check_env(env.unwrapped, warn=True)
    messages = [str(w.message) for w in caught]
    # the only advice SB3 gives is to normalise the action box: ours is in radians on purpose
    assert all("symmetric and normalized" in m for m in messages), messages
    env.close()


@pytest.mark.parametrize("mode", ["rgb_array", "depth_array"])
def test_offscreen_frames_show_the_robot_on_the_terrain(mode: str) -> None:
    env = gym.make("BertCrawl-v0", terrain=TILES, render_mode=mode, width=160, height=120)
    env.reset(seed=0)
    frame = env.render()
    env.close()
    if mode == "rgb_array":
        assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
        sky = frame[:10].reshape(-1, 3).mean(axis=0)
        ground = frame[-20:].reshape(-1, 3).mean(axis=0)
        assert sky[2] > sky[0] + 20  # blue sky at the top
        assert ground[0] > ground[2] + 20  # brown terrain at the bottom
        assert frame[-20:].std() > 5  # with texture and relief, not a flat colour
    else:
        assert frame.shape == (120, 160) and frame.dtype == np.float32
        assert np.all(np.isfinite(frame))
        # the terrain is nearer at the bottom of the image than the sky at the top
        assert frame[-10:].mean() < frame[:5].mean()


@pytest.mark.parametrize("mode", ["depth_array", "rgb_array"])
def test_closed_envs_collected_later_leave_another_envs_frames_alone(mode: str) -> None:
    """Issue 14 F6: two rgb_array envs closed, then garbage-collected while a new env renders,
    blanked the new env's frames (depth 1.0 everywhere from its second frame on): Gymnasium's
    viewer kept its MjrContext past close, and freeing it hit the current GL context."""
    closed = []
    for i in range(2):
        old = gym.make("BertCrawl-v0", terrain=TILES, render_mode="rgb_array", width=64, height=48)
        old.reset(seed=i)
        old.render()
        old.close()
        closed.append(old)
    env = gym.make("BertCrawl-v0", terrain=TILES, render_mode=mode, width=64, height=48)
    env.reset(seed=0)
    first = env.render().copy()
    del closed, old
    gc.collect()
    np.testing.assert_array_equal(env.render(), first)
    env.reset(seed=0)
    np.testing.assert_array_equal(env.render(), first)
    env.close()


def test_observation_structure_and_documentation_match_the_model() -> None:
    env = gym.make("BertCrawl-v0")
    u = env.unwrapped
    obs, _ = env.reset(seed=0)
    sizes = {k: s.stop - s.start for k, s in u.observation_structure.items()}
    assert sizes == {
        "motor_angles": 8,
        "joint_angles": 8,
        "joint_velocities": 8,
        "imu": 5,
        "task_coordinates": 8,
        "command": 1,
    }
    assert sum(sizes.values()) == obs.shape[0] == env.observation_space.shape[0]
    doc = BertCrawlEnv.__doc__
    for name in sizes:
        assert name in doc
    names = [u.model.actuator(i).name for i in u._actuator_ids]
    assert names == [f"servo{s}_{leg}" for leg in robot.LEG_NAMES for s in (1, 2)]
    for i in range(robot.N_LEGS):
        lo, hi = robot.hip_range(i)
        assert env.action_space.low[2 * i] == pytest.approx(lo)
        assert env.action_space.high[2 * i + 1] == pytest.approx(hi + robot.KNEE_RANGE[1])
    for key in (
        "trunk_position",
        "trunk_rpy",
        "contact",
        "contact_forces",
        "stability_margin",
        "terrain_height",
        "distance",
        "physics_warning",
    ):
        assert f"``{key}``" in doc
    env.close()


def test_reset_stands_on_four_feet_with_the_weight_shared() -> None:
    env = gym.make("BertCrawl-v0", terrain=TILES, reset_noise_scale=0.0)
    obs, info = env.reset(seed=4)
    assert info["contact"].all()
    assert info["contact_forces"].sum() == pytest.approx(robot.M_TOTAL * robot.GRAVITY, rel=0.01)
    assert info["stability_margin"] == pytest.approx(robot.L_HH / 2, abs=1e-3)
    task = obs[env.unwrapped.observation_structure["task_coordinates"]]
    assert task[1] == pytest.approx(robot.NOMINAL_SHOULDER_HEIGHT + robot.FOOT_RADIUS, abs=1e-5)
    env.close()


def test_info_has_the_same_keys_at_reset_and_step_and_rewards_sum() -> None:
    env = gym.make("BertCrawl-v0", terrain=TILES)
    _, info0 = env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(30):
        a = env.unwrapped.last_action + rng.normal(0, 0.05, 8)
        _, reward, terminated, _, info = env.step(a.astype(np.float32))
        assert set(info) == set(info0)
        parts = [v for k, v in info.items() if k.startswith("reward_")]
        assert len(parts) == 4
        assert reward == pytest.approx(sum(parts), abs=1e-12)
        assert not terminated
    env.close()


def test_same_seed_gives_bit_identical_trajectories() -> None:
    a = gym.make("BertCrawl-v0", terrain=TILES)
    b = gym.make("BertCrawl-v0", terrain=TILES)
    obs_a, rew_a, st_a = rollout(a, seed=11, steps=500)
    obs_b, rew_b, st_b = rollout(b, seed=11, steps=500)
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(rew_a, rew_b)
    np.testing.assert_array_equal(st_a, st_b)
    obs_c, _, _ = rollout(b, seed=12, steps=5)
    assert not np.array_equal(obs_a[:6], obs_c[:6])
    a.close()
    b.close()


def test_state_after_reset_does_not_depend_on_history() -> None:
    fresh = gym.make("BertCrawl-v0", terrain=TILES)
    used = gym.make("BertCrawl-v0", terrain=TILES)
    rollout(used, seed=99, steps=200, action_seed=3)
    obs_f, info_f = fresh.reset(seed=5)
    obs_u, info_u = used.reset(seed=5)
    np.testing.assert_array_equal(obs_f, obs_u)
    np.testing.assert_array_equal(full_state(fresh), full_state(used))
    np.testing.assert_array_equal(
        fresh.unwrapped.model.hfield_data, used.unwrapped.model.hfield_data
    )
    assert info_f["terrain"] == info_u["terrain"]
    fresh.close()
    used.close()


def test_observations_never_share_memory() -> None:
    env = gym.make("BertCrawl-v0")
    obs0, _ = env.reset(seed=0)
    keep = obs0.copy()
    obs1, *_ = env.step(env.action_space.sample())
    obs2, *_ = env.step(env.action_space.sample())
    assert not np.shares_memory(obs0, obs1) and not np.shares_memory(obs1, obs2)
    latest = obs2.copy()
    obs0[:] = 1e6  # a user scribbling on observations changes nothing inside the env
    obs2[:] = 1e6
    assert not np.shares_memory(obs2, env.unwrapped._last_obs)
    np.testing.assert_array_equal(env.unwrapped._last_obs, latest)
    state = full_state(env)
    _, info = env.reset(seed=0)
    np.testing.assert_array_equal(env.unwrapped._get_obs(), keep)  # reset state unharmed
    for value in info.values():  # nor does scribbling on the info's arrays
        if isinstance(value, np.ndarray):
            value[...] = 0
    assert not np.array_equal(full_state(env), state)
    np.testing.assert_array_equal(env.unwrapped._get_obs(), keep)
    env.close()


@pytest.mark.parametrize(
    "action, match",
    [
        (np.zeros(7), "shape"),
        (np.zeros((2, 8)), "shape"),
        (np.full(8, np.nan), "finite"),
        (np.r_[np.zeros(7), np.inf], "finite"),
        (np.zeros(8) + 0.1j, "real"),  # silently lost its imaginary part (issue 14 F5)
        (np.zeros(8, dtype=complex), "real"),
        (np.array(["0.1"] * 8), "real"),
        ([None] * 8, "real"),
    ],
)
def test_bad_actions_raise(action: np.ndarray, match: str) -> None:
    env = gym.make("BertCrawl-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.unwrapped.step(action)
    env.close()


def test_out_of_range_actions_behave_like_the_clipped_action() -> None:
    a = gym.make("BertCrawl-v0", terrain=TILES)
    b = gym.make("BertCrawl-v0", terrain=TILES)
    a.reset(seed=2)
    b.reset(seed=2)
    rng = np.random.default_rng(1)
    for _ in range(20):
        wild = rng.uniform(-10, 10, 8)
        clipped = np.clip(wild, a.action_space.low, a.action_space.high)
        out_a = a.unwrapped.step(wild)
        out_b = b.unwrapped.step(clipped)
        np.testing.assert_array_equal(out_a[0], out_b[0])
        assert out_a[1:4] == out_b[1:4]
        assert out_a[4]["reward_action_rate"] == out_b[4]["reward_action_rate"]
        if out_a[2]:
            break
    a.close()
    b.close()


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"terrain": "lava"}, "terrain"),
        ({"terrain": {"kind": "tiles", "max_height": -0.01}}, "max_height"),
        ({"terrain": 3}, "terrain"),
        ({"command_velocity": 5.0}, "command_velocity"),
        ({"command_velocity": "fast"}, "command_velocity"),
        ({"control_frequency": 33.0}, "control_frequency"),
        ({"control_frequency": 0}, "control_frequency"),
        ({"actuation": "hydraulic"}, "actuation"),
        ({"reward_weights": {"speed": 1.0}}, "reward_weights"),
        ({"reward_weights": {"forward": -1.0}}, "reward_weights"),
        ({"reset_noise_scale": -0.1}, "reset_noise_scale"),
        ({"time_limit": 0.0}, "time_limit"),
        ({"max_tilt": 7.0}, "max_tilt"),
        ({"render_mode": "ascii"}, "render_mode"),
        ({"width": 0}, "width"),
        ({"camera_name": "top"}, "camera_name"),
        ({"fixed_terrain": "yes"}, "fixed_terrain"),
    ],
)
def test_bad_constructor_arguments_name_the_argument(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        BertCrawlEnv(**kwargs)


def test_the_command_can_be_set_during_an_episode_and_through_a_vector_env() -> None:
    """``set_command_velocity`` changes the observed command from the next observation on and
    keeps it across resets; out of range it names the argument and its range."""
    from gymnasium.vector import SyncVectorEnv

    from bert_gym import observation

    index = observation.STRUCTURE["command"].start
    env = gym.make("BertCrawl-v0", command_velocity=0.01)
    obs, _ = env.reset(seed=0)
    assert obs[index] == pytest.approx(0.01)
    env.get_wrapper_attr("set_command_velocity")(0.004)
    obs, *_ = env.step(env.unwrapped._pose.servo_command.astype(np.float32))
    assert obs[index] == pytest.approx(0.004) and env.unwrapped.command_velocity == 0.004
    obs, _ = env.reset(seed=1)
    assert obs[index] == pytest.approx(0.004)
    with pytest.raises(ValueError, match=re.escape("command_velocity must be in [-0.2, 0.2]")):
        env.unwrapped.set_command_velocity(0.3)
    env.close()
    vec = SyncVectorEnv([lambda: gym.make("BertCrawl-v0") for _ in range(2)])
    vec.call("set_command_velocity", 0.0)
    obs, _ = vec.reset(seed=0)
    np.testing.assert_array_equal(obs[:, index], 0.0)
    vec.close()


def test_forced_divergence_ends_the_episode_with_a_flag() -> None:
    env = gym.make("BertCrawl-v0")
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(env.unwrapped.last_action)
    env.unwrapped.data.qvel[:] = 1e30  # blow the physics up
    obs2, _, terminated, truncated, info = env.step(env.unwrapped.last_action)
    assert terminated and not truncated
    assert info["physics_warning"]
    assert np.all(np.isfinite(obs2))
    np.testing.assert_array_equal(obs2, obs)  # the last valid observation, not MuJoCo's reset
    obs3, info3 = env.reset(seed=0)
    assert np.all(np.isfinite(obs3)) and not info3["physics_warning"]
    env.close()


def test_time_limit_truncates() -> None:
    env = gym.make("BertCrawl-v0", time_limit=1.0, control_frequency=25)
    env.reset(seed=0)
    action = env.unwrapped.last_action
    for i in range(25):
        _, _, terminated, truncated, _ = env.step(action)
        assert not terminated
        assert truncated == (i == 24)
    env.close()


def test_tilting_past_max_tilt_terminates() -> None:
    env = gym.make("BertCrawl-v0", max_tilt=0.15)
    env.reset(seed=0)
    lean = env.unwrapped.last_action.copy()
    for i, leg in enumerate(robot.LEG_NAMES):  # fold the right legs, stretch the left ones
        fold = 0.5 if leg.endswith("r") else -0.35
        sign = 1.0 if robot.IS_FRONT[i] else -1.0
        lean[2 * i] += sign * fold
        lean[2 * i + 1] -= sign * fold
    terminated = False
    for _ in range(200):
        _, _, terminated, _, info = env.step(lean)
        if terminated:
            break
    assert terminated and not info["physics_warning"]
    assert abs(info["trunk_rpy"][0]) > 0.15
    env.close()


def _lying_down(env: gym.Env, trunk_bottom: float) -> np.ndarray:
    """Put the trunk level with its bottom ``trunk_bottom`` m above the flat ground, at rest,
    legs folded out horizontally (front legs forward, rear legs backward, springs relaxed) so
    that nothing but the trunk can touch the ground; return the motor angles that hold it."""
    u = env.unwrapped
    m = u.model
    qpos = u.data.qpos.copy()
    qpos[2] = robot.TRUNK_SIZE[2] / 2 + trunk_bottom
    qpos[3:7] = [1.0, 0.0, 0.0, 0.0]
    theta = []
    for i, leg in enumerate(robot.LEG_NAMES):
        q1 = -np.pi / 2 if robot.IS_FRONT[i] else np.pi / 2  # thigh horizontal, knee straight
        qpos[m.joint(f"hip_{leg}").qposadr[0]] = q1
        qpos[m.joint(f"knee_{leg}").qposadr[0]] = 0.0
        for s in (1, 2):
            qpos[m.joint(f"motor{s}_{leg}").qposadr[0]] = q1
        theta += [q1, q1]
    u.set_state(qpos, np.zeros(m.nv))
    return np.array(theta)


def test_trunk_touching_the_ground_terminates() -> None:
    # The trunk rests on the ground at the static depth of its weight on the 1e6 N/m contact
    # and only the trunk touches. (The test used to put the legs 6-11 cm through the ground,
    # a state that MuJoCo 4.0.1 and 4.1.0 resolve differently: 4.1.0 throws the trunk up.)
    env = gym.make("BertCrawl-v0")
    env.reset(seed=0)
    depth = robot.M_TOTAL * robot.GRAVITY / robot.CONTACT_STIFFNESS  # m, 2.5e-5
    theta = _lying_down(env, trunk_bottom=-depth)
    _, _, terminated, _, info = env.step(theta)
    u = env.unwrapped
    touching = {
        u.model.geom(g).name for c in u.data.contact[: u.data.ncon] for g in (c.geom1, c.geom2)
    }
    assert terminated
    assert not info["contact"].any() and not info["shank_contact"].any()
    assert "trunk" in touching
    env.close()


@pytest.mark.parametrize(
    ("clearance", "ends"),
    [(0.003, True), (0.02, False)],  # under the trunk, m: < 5 mm ends it before anything touches
)
def test_trunk_clearance_under_5_mm_terminates(clearance: float, ends: bool) -> None:
    env = gym.make("BertCrawl-v0")
    env.reset(seed=0)
    _, _, terminated, _, _ = env.step(_lying_down(env, trunk_bottom=clearance))
    assert terminated == ends
    assert env.unwrapped.data.ncon == 0  # it fell 2 mm at most in one 20 ms step
    env.close()


def test_random_actions_stay_finite_without_mujoco_warnings() -> None:
    env = gym.make("BertCrawl-v0", terrain=TILES)
    rng = np.random.default_rng(7)
    env.reset(seed=0)
    low, high = env.action_space.low, env.action_space.high
    seen = []
    for _ in range(20_000):
        obs, _, terminated, truncated, info = env.step(rng.uniform(low, high))
        assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
        assert not info["physics_warning"]
        if len(seen) < 2000:
            seen.append(obs)
        if terminated or truncated:
            env.reset()
    spread = np.ptp(np.array(seen), axis=0)
    command = env.unwrapped.observation_structure["command"]
    assert np.all(np.delete(spread, np.arange(command.start, command.stop)) > 0)
    env.close()


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096 / 2**20


def test_memory_stays_flat_over_resets() -> None:
    env = gym.make("BertCrawl-v0", terrain=TILES)
    for i in range(50):
        env.reset(seed=i)
    before = _rss_mb()
    for i in range(300):
        env.reset(seed=i)
        env.step(env.unwrapped.last_action)
    assert _rss_mb() - before < 5.0
    env.close()


def test_pickled_env_continues_identically() -> None:
    env = gym.make("BertCrawl-v0", terrain=TILES).unwrapped
    env.reset(seed=3)
    for _ in range(10):
        env.step(env.last_action + 0.01)
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(20):
        a = env.step(env.last_action + 0.01)
        b = clone.step(clone.last_action + 0.01)
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1] == b[1]
    np.testing.assert_array_equal(env.reset()[0], clone.reset()[0])  # same RNG stream too
    env.close()
    clone.close()


def test_async_vector_env_matches_sync() -> None:
    def make() -> gym.Env:
        return gym.make("BertCrawl-v0", terrain=TILES)

    sync = gym.vector.SyncVectorEnv([make, make])
    asyn = gym.vector.AsyncVectorEnv([make, make])
    obs_s, _ = sync.reset(seed=[1, 2])
    obs_a, _ = asyn.reset(seed=[1, 2])
    np.testing.assert_array_equal(obs_s, obs_a)
    assert not np.array_equal(obs_s[0], obs_s[1])
    rng = np.random.default_rng(0)
    for _ in range(30):
        actions = rng.uniform(sync.action_space.low, sync.action_space.high).astype(np.float32)
        out_s = sync.step(actions)
        out_a = asyn.step(actions)
        np.testing.assert_array_equal(out_s[0], out_a[0])
        np.testing.assert_array_equal(out_s[1], out_a[1])
    sync.close()
    asyn.close()


def test_close_twice_is_safe() -> None:
    env = gym.make("BertCrawl-v0", render_mode="rgb_array", width=64, height=48)
    env.reset(seed=0)
    env.render()
    env.close()
    env.close()


def test_ideal_actuation_stands_in_the_sea_posture_on_loaded_springs() -> None:
    """Same springs, same statics: holding the standing command, the ideal variant (a position
    source behind each spring) settles where the SEA variant does, its springs deflected by
    the load (it is not a rigid position servo)."""
    settled = {}
    for actuation in ("sea", "ideal"):
        env = gym.make("BertCrawl-v0", actuation=actuation, reset_noise_scale=0.0)
        obs, info = env.reset(seed=0)
        for _ in range(100):
            obs, _, terminated, _, info = env.step(env.unwrapped.last_action)
        assert not terminated and info["contact"].all()
        s = env.unwrapped.observation_structure
        settled[actuation] = (obs[s["joint_angles"]], obs[s["motor_angles"]], info)
        env.close()
    (q_sea, _, info_sea), (q_ideal, theta_ideal, info_ideal) = settled["sea"], settled["ideal"]
    np.testing.assert_allclose(q_ideal, q_sea, atol=1e-4)
    np.testing.assert_allclose(info_ideal["trunk_position"], info_sea["trunk_position"], atol=1e-5)
    assert np.all(np.abs(theta_ideal - q_ideal) > 0.05)  # rad: the springs carry the trunk
    weight = robot.M_TOTAL * robot.GRAVITY
    assert info_ideal["contact_forces"].sum() == pytest.approx(weight, rel=1e-3)


@pytest.mark.parametrize(
    "seed", [True, False, -1, 1.5, "3", np.float64(2.0)], ids=lambda s: repr(s)
)
def test_bad_reset_seeds_name_the_seed(seed) -> None:
    env = BertCrawlEnv()
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=seed)
    env.close()


def test_numpy_integer_seed_is_the_same_as_the_int() -> None:
    env = BertCrawlEnv(terrain=TILES)
    obs_np, _ = env.reset(seed=np.int64(7))
    obs_int, _ = env.reset(seed=7)
    np.testing.assert_array_equal(obs_np, obs_int)
    env.close()


@pytest.mark.parametrize("options", [{"foo": 1}, {"terrain_index": 0}, ["foo"], "foo"])
def test_unknown_reset_options_are_rejected(options) -> None:
    env = BertCrawlEnv()
    with pytest.raises(ValueError, match=r"options.*allowed"):
        env.reset(seed=0, options=options)
    env.reset(seed=0, options={})  # an empty dict is no option at all
    env.close()


def test_suite_wrapper_passes_unknown_options_to_the_env_which_rejects_them() -> None:
    env = gym.make("BertCrawlSuite-v0", terrain_suite="smoke")
    env.reset(seed=0, options={"terrain_index": 1})
    with pytest.raises(ValueError, match="foo"):
        env.reset(seed=0, options={"terrain_index": 1, "foo": 2})
    env.close()


def test_stepping_the_raw_class_before_reset_says_so() -> None:
    env = BertCrawlEnv()
    with pytest.raises(gym.error.ResetNeeded, match=r"reset\(\)"):
        env.step(env.action_space.sample())
    env.reset(seed=0)
    env.step(env.action_space.sample())
    env.close()


def _argument_table() -> dict[str, tuple[str, str]]:
    """The class docstring's argument table: name -> (type, default) as written."""
    doc = BertCrawlEnv.__doc__
    table = doc[doc.index("**Arguments**") : doc.index("**Version history**")]
    rows = {}
    for line in table.splitlines():
        cells = re.split(r"\s{2,}", line.strip())
        if cells[0].startswith("``") and len(cells) >= 4:
            rows[cells[0].strip("`")] = (cells[1], cells[2])
    return rows


def test_argument_table_names_every_constructor_argument_with_its_default() -> None:
    params = inspect.signature(BertCrawlEnv.__init__).parameters
    rows = _argument_table()
    assert list(rows) == [p for p in params if p != "self"]
    for name, (kind, written) in rows.items():
        default = params[name].default
        token = written.split()[0].strip("`")
        if token in ("None", "True", "False"):
            assert repr(default) == token, name
        elif token.startswith('"'):
            assert default == token.strip('"'), name
        else:
            assert default == pytest.approx(float(token), abs=1e-3), name
        types = {t.strip() for t in kind.split("|")}
        assert type(default).__name__ in types or (default is None and "None" in types), name
    assert "**Starting State**" in BertCrawlEnv.__doc__
