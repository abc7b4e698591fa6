"""Domain randomisation (randomize=, bert_gym.randomize): ranges and their errors, the seed fixing
the robot with the terrain and the initial state, no compounding between resets, the drawn
robot in the model and in info, and the env's machinery (pickling, vector envs, heightfields,
rendering) under it. And: with the defaults the env is today's, bit for bit."""

from __future__ import annotations

import hashlib
import json
import pickle

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
import terrains
from bert_gym import model as bm
from bert_gym import randomize, robot
from bert_gym.model_edit import ModelEditor
from bert_gym.robot import THESIS

TILES = {"kind": "tiles", "max_height": 0.012}
# sha256 of a 300-step walk (tests/test_randomize.py: trajectory_digest) recorded with the env
# as it was before the robot became a value (main at 52a2d59): observations, rewards and every
# numeric info, then an unseeded reset
GOLDEN_DIGEST = "176b5c0cff97d0c261a1ac4b3d34141bedb7eb51f1b8e65584b883822757afbc"
# model arrays the draw reaches (directly or through mj_setConst)
DRAWN_ARRAYS = (
    "body_mass",
    "body_inertia",
    "body_ipos",
    "body_invweight0",
    "dof_damping",
    "dof_frictionloss",
    "tendon_stiffness",
    "actuator_gainprm",
    "actuator_forcerange",
    "geom_friction",
    "geom_solref",
    "geom_solimp",
    "key_qpos",
    "key_ctrl",
)


def trajectory_digest(**kwargs) -> str:
    """sha256 of 300 steps of a slow wander about the standing pose on tiles from reset(seed=11):
    observations, rewards and every numeric info (not ``robot``, ``push`` or ``is_success``,
    added after the recording), then an unseeded reset's observation and info."""
    env = gym.make("BertCrawl-v0", terrain=TILES, **kwargs)
    h = hashlib.sha256()

    def add(obs: np.ndarray, info: dict, reward: float = 0.0) -> None:
        h.update(obs.tobytes())
        h.update(np.float64(reward).tobytes())
        for key in sorted(info):
            if isinstance(info[key], (dict, str)) or key in ("robot", "push", "is_success"):
                continue
            h.update(key.encode())
            h.update(np.asarray(info[key], dtype=np.float64).tobytes())

    obs, info = env.reset(seed=11)
    add(obs, info)
    rng = np.random.default_rng(11)
    low, high = env.action_space.low, env.action_space.high
    action = env.unwrapped.last_action.copy()
    for _ in range(300):
        action = np.clip(
            0.98 * (action + rng.normal(0, 0.01, 8)) + 0.02 * (low + high) / 2, low, high
        )
        obs, reward, terminated, truncated, info = env.step(action)
        add(obs, info, reward)
        if terminated or truncated:
            obs, info = env.reset()
            add(obs, info)
    obs, info = env.reset()
    add(obs, info)
    env.close()
    return h.hexdigest()


def test_the_default_env_is_the_recorded_one_bit_for_bit() -> None:
    assert trajectory_digest() == GOLDEN_DIGEST


@pytest.mark.parametrize(
    "kwargs",
    [
        {"robot": "thesis", "randomize": None},
        {"robot": THESIS.to_dict()},
        {"encoder_noise": 0.0, "imu_noise": {"angle": 0.0, "rate": 0.0}, "action_delay": 0},
    ],
    ids=["names", "dict", "no-imperfections"],
)
def test_explicit_defaults_are_the_default_env_bit_for_bit(kwargs: dict) -> None:
    assert trajectory_digest(**kwargs) == GOLDEN_DIGEST


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ("wide", "randomize must be None, 'default' or a dict"),
        ({"spring_stifness": [1.0, 2.0]}, "unknown field 'spring_stifness'; randomisable"),
        ({"knee": ["inside", "inside"]}, "'knee' is not a number to draw"),
        ({"thigh_length": [0.04, 0.08], "shank_length": [0.04, 0.08]}, "at the low ends"),
        ({"friction": 0.3}, r"friction must be \[low, high\]"),
        ({"friction": {"scale": 2.0}}, "friction must be"),
        ({"friction": {"factor": [1, 2]}}, "takes {'scale': \\[low, high\\]}"),
        ({"friction": [0.5, 0.2]}, "low <= high"),
        ({"friction": [0.2, 5.0]}, r"friction would draw from \[0.2, 5\], outside its range"),
        ({"trunk_mass": {"scale": [0.01, 1.0]}}, "trunk_mass would draw from"),
        ({"com_offset": [[0, 0], [1, 1]]}, "com_offset must be"),
        ({"friction": [True, 0.5]}, "of numbers"),
    ],
)
def test_bad_randomize_specs_name_the_field_and_range(spec, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        randomize.parse(spec, THESIS)
    with pytest.raises(ValueError, match=match):
        gym.make("BertCrawl-v0", randomize=spec)


def test_default_ranges_are_valid_for_every_preset_and_round_trip_as_json() -> None:
    for name in robot.PRESETS:
        r = randomize.parse("default", robot.preset(name))
        assert set(r.ranges) == set(randomize.DEFAULT)
        again = randomize.parse(json.loads(json.dumps(r.to_spec())), robot.preset(name))
        assert again == r


def test_draws_stay_in_their_ranges_and_scale_the_nominal_robot() -> None:
    nominal = robot.resolve("hardware_2023")
    r = randomize.parse(
        {"spring_stiffness": {"scale": [0.5, 0.6]}, "com_offset": [[-0.01, 0, 0], [0.01, 0, 0]]},
        nominal,
    )
    rng = np.random.default_rng(0)
    draws = [r.draw(rng, nominal) for _ in range(200)]
    k = np.array([d.spring_stiffness for d in draws])
    assert 0.5 * 2.75 <= k.min() < k.max() <= 0.6 * 2.75
    com = np.array([d.com_offset for d in draws])
    assert np.all(np.abs(com[:, 0]) <= 0.01) and np.all(com[:, 1:] == 0.0)
    assert {d.trunk_mass for d in draws} == {nominal.trunk_mass}  # not randomised


def model_arrays(env: gym.Env) -> dict[str, np.ndarray]:
    m = env.unwrapped.model
    return {name: getattr(m, name).copy() for name in DRAWN_ARRAYS}


def test_the_same_seed_gives_the_same_robot_terrain_and_state_bit_for_bit() -> None:
    envs = [gym.make("BertCrawl-v0", terrain="tiles", randomize="default") for _ in range(2)]
    envs[1].reset(seed=99)  # a different history first
    runs = []
    for env in envs:
        obs, info = env.reset(seed=5)
        obs2, *_ = env.step(env.unwrapped.last_action)
        runs.append((obs, obs2, info["robot"], model_arrays(env), env.unwrapped.heightmap.heights))
    (o1, s1, r1, a1, h1), (o2, s2, r2, a2, h2) = runs
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(s1, s2)
    np.testing.assert_array_equal(h1, h2)
    assert r1 == r2 and r1 != THESIS.to_dict()
    for name in DRAWN_ARRAYS:
        np.testing.assert_array_equal(a1[name], a2[name], err_msg=name)
    for env in envs:
        env.close()


def test_randomisation_leaves_the_terrain_and_the_initial_noise_of_a_seed_alone() -> None:
    plain = gym.make("BertCrawl-v0", terrain="tiles")
    drawn = gym.make("BertCrawl-v0", terrain="tiles", randomize="default")
    plain.reset(seed=8)
    drawn.reset(seed=8)
    np.testing.assert_array_equal(
        plain.unwrapped.heightmap.heights, drawn.unwrapped.heightmap.heights
    )
    noise = plain.unwrapped.data.ctrl - plain.unwrapped._pose.servo_command
    drawn_pose = drawn.unwrapped.data.ctrl - noise  # the drawn robot's set-points
    assert not np.allclose(drawn_pose, plain.unwrapped._pose.servo_command)
    plain.close()
    drawn.close()


def test_an_unseeded_reset_draws_a_new_robot() -> None:
    env = gym.make("BertCrawl-v0", randomize="default")
    _, info = env.reset(seed=0)
    robots = [info["robot"]] + [env.reset()[1]["robot"] for _ in range(3)]
    assert len({json.dumps(r) for r in robots}) == 4
    env.close()


def test_draws_do_not_compound_and_the_drawn_robot_is_in_the_model() -> None:
    env = gym.make("BertCrawl-v0", randomize={"spring_stiffness": {"scale": [0.8, 1.2]}})
    u = env.unwrapped
    _, info = env.reset(seed=1)
    first = model_arrays(env)
    springs = [u.model.tendon(f"spring{s}_{leg}").id for leg in robot.LEG_NAMES for s in (1, 2)]
    np.testing.assert_array_equal(
        u.model.tendon_stiffness[springs], info["robot"]["spring_stiffness"]
    )
    for seed in range(2, 12):  # ten draws in between
        env.reset(seed=seed)
    _, again = env.reset(seed=1)
    assert again["robot"] == info["robot"]
    for name, values in first.items():
        np.testing.assert_array_equal(getattr(u.model, name), values, err_msg=name)
    env.close()


def test_the_drawn_robot_starts_in_its_own_standing_equilibrium() -> None:
    """The home pose is recomputed for the drawn springs, masses and gains: the trunk barely moves
    in the first half second and the feet carry the drawn robot's weight."""
    env = gym.make(
        "BertCrawl-v0",
        reset_noise_scale=0.0,
        randomize={"spring_stiffness": [1.3, 1.3], "trunk_mass": [2.6, 2.6], "servo_kp": [30, 30]},
    )
    _, info = env.reset(seed=0)
    z0 = info["trunk_position"][2]
    for _ in range(25):
        _, _, _, _, info = env.step(env.unwrapped.last_action)
    weight = (2.6 + 4 * (THESIS.thigh_mass + THESIS.shank_mass)) * robot.GRAVITY
    assert info["contact_forces"].sum() == pytest.approx(weight, rel=0.01)
    assert abs(info["trunk_position"][2] - z0) < 2e-4  # m
    env.close()


def test_a_pickled_randomised_env_continues_identically() -> None:
    env = gym.make(
        "BertCrawl-v0", terrain="tiles", randomize="default", action_delay=2, encoder_noise=0.01
    ).unwrapped
    env.reset(seed=3)
    for _ in range(5):
        env.step(env.last_action + 0.01)
    copy = pickle.loads(pickle.dumps(env))
    for name in DRAWN_ARRAYS:
        np.testing.assert_array_equal(getattr(copy.model, name), getattr(env.model, name))
    for t in range(10):
        a = env.last_action + 0.002 * t
        o1, r1, *_, i1 = env.step(a)
        o2, r2, *_, i2 = copy.step(a)
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2 and i1["robot"] == i2["robot"]
    env.close()
    copy.close()


@pytest.mark.parametrize("vector", [gym.vector.SyncVectorEnv, gym.vector.AsyncVectorEnv])
def test_vector_envs_draw_each_env_its_robot_as_a_single_env_would(vector) -> None:
    kwargs = {"terrain": "tiles", "randomize": "default"}
    vec = vector([lambda: gym.make("BertCrawl-v0", **kwargs)] * 2)
    obs, infos = vec.reset(seed=[4, 5])
    for i, seed in enumerate((4, 5)):
        single = gym.make("BertCrawl-v0", **kwargs)
        o, info = single.reset(seed=seed)
        np.testing.assert_array_equal(obs[i], o)
        assert infos["robot"]["trunk_mass"][i] == info["robot"]["trunk_mass"]
        single.close()
    vec.close()


def test_set_heightfield_and_rendering_after_a_randomised_reset() -> None:
    env = gym.make(
        "BertCrawl-v0", randomize="default", render_mode="rgb_array", width=96, height=64
    )
    env.reset(seed=0)
    frame = env.render()
    hm = terrains.from_spec({"kind": "step", "height": 0.02, "seed": 0})
    env.unwrapped.set_heightfield(hm, {"kind": "step"})
    env.step(env.unwrapped.last_action)
    env.reset(seed=1)
    frame2 = env.render()
    assert frame.shape == frame2.shape == (64, 96, 3)
    assert frame.std() > 0 and frame2.std() > 0
    d = env.unwrapped.data
    assert mujoco.mj_getTotalmass(env.unwrapped.model) == pytest.approx(
        robot.resolve(env.unwrapped._variations.robot).total_mass
    )
    assert np.isfinite(d.qpos).all()
    env.close()


GEOMETRY = {
    "thigh_length": [0.075, 0.09],
    "shank_length": {"scale": [0.9, 1.1]},
    "friction": [0.3, 0.5],
}


def test_drawn_link_lengths_rebuild_the_model_and_reach_the_foot_sites() -> None:
    env = gym.make("BertCrawl-v0", terrain="tiles", randomize=GEOMETRY)
    u = env.unwrapped
    for seed in (1, 2):
        _, info = env.reset(seed=seed)
        m, d = u.model, u.data
        l1, l2 = info["robot"]["thigh_length"], info["robot"]["shank_length"]
        assert 0.075 <= l1 <= 0.09 and 0.072 <= l2 <= 0.088
        for leg in robot.LEG_NAMES:
            hip, knee = (d.xanchor[m.joint(f"{j}_{leg}").id] for j in ("hip", "knee"))
            foot = d.site_xpos[m.site(f"foot_{leg}").id]
            assert np.linalg.norm(knee - hip) == pytest.approx(l1, abs=1e-9)
            assert np.linalg.norm(foot - knee) == pytest.approx(l2, abs=1e-9)
        heights = u.heightmap.heights  # the episode's terrain, placed again after the copy
        assert m.geom_pos[u._terrain_geom, 2] == heights.min()
        span = u._grid.height_span
        np.testing.assert_allclose(m.hfield_data, ((heights - heights.min()) / span).ravel())
        for _ in range(25):
            _, _, terminated, _, info = env.step(u.last_action)
        assert not terminated and info["support_feet"] == 4
    first = model_arrays(env)
    env.reset(seed=7)
    env.reset(seed=2)  # the same robot again, built anew
    for name, values in first.items():
        np.testing.assert_array_equal(getattr(u.model, name), values, err_msg=name)
    env.close()


def test_after_other_geometry_the_nominal_robot_restores_the_compiled_model() -> None:
    m = bm.build_model()
    names = [*DRAWN_ARRAYS, "body_pos", "geom_size", "geom_pos", "site_pos", "hfield_data"]
    before = {name: getattr(m, name).copy() for name in names}
    editor = ModelEditor(m, THESIS, "sea", bm.DEFAULT_PHYSICS)
    editor.rebuild(THESIS.with_overrides({"thigh_length": 0.09}), bm.HeightfieldGrid(), "fast")
    assert not np.array_equal(m.body_pos, before["body_pos"])
    assert editor.apply(mujoco.MjData(m), THESIS)  # the terrain is to be placed again
    for name, values in before.items():
        np.testing.assert_array_equal(getattr(m, name), values, err_msg=name)


def test_a_pickled_env_of_drawn_geometry_continues_identically() -> None:
    env = gym.make("BertCrawl-v0", terrain="tiles", randomize=GEOMETRY).unwrapped
    env.reset(seed=4)
    copy = pickle.loads(pickle.dumps(env))
    np.testing.assert_array_equal(copy.model.body_pos, env.model.body_pos)
    np.testing.assert_array_equal(copy.model.hfield_data, env.model.hfield_data)
    for _ in range(5):
        o1, *_ = env.step(env.last_action)
        o2, *_ = copy.step(env.last_action)
        np.testing.assert_array_equal(o1, o2)
    env.close()
    copy.close()
