"""BertCrawl-v0 on procedural terrain (issue 3, environment part).

The ``terrain=`` kwarg in its three forms, seeding and ``fixed_terrain``, reset without recompile,
the MuJoCo heightfield against the ``HeightMap``, the render context's re-upload, every suite
terrain (spawn without penetration, random-action rollouts), vector envs and bad kwargs.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Callable, Iterator

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
import terrains
from bert_gym import robot
from bert_gym.terrain_boxes import POOL_PREFIX

TILES = {"kind": "tiles", "max_height": 0.012}
ROUGH_TILES = {"kind": "tiles", "difficulty": 1.0, "length": 2.0}  # 2.5 cm blocks, 2 m: in view
# a heightfield kind (tiles are boxes, bert_gym.terrain_boxes) over the whole path, for frames
HFIELD_NOISE = {"kind": "noise", "amplitude": 0.03, "wavelength": 0.2, "length": 2.65}
FRAME_CHANGED = 0.25  # mean |pixel difference| between frames of two noise seeds: 0.52 measured
WEIGHT = robot.M_TOTAL * robot.GRAVITY  # N, 2.52 kg * 9.81 m/s^2
RENDER = {"render_mode": "rgb_array", "width": 96, "height": 72}
THESIS_ROUGH = terrains.suite_entry("thesis_sim5_rough")  # seeded tiles: random if unseeded

ALL_SUITE_ENTRIES = [entry for name in terrains.SUITES for entry in terrains.suite(name)]
ENTRY_IDS = [entry["name"] for entry in ALL_SUITE_ENTRIES]
# Random-action rollout length per suite: the 2,000 steps on every entry (23 of them).
# At about 2 ms a step that is ~95 s of this file's ~1 min 45 s on 2 cores; should it grow too
# slow, 300 steps on the graded `rough` entries keep the `thesis` and `smoke` cases at full length.
ROLLOUT_STEPS = {"thesis": 2000, "smoke": 2000, "rough": 2000}  # suites not listed: 2000
ROLLOUT_CASES = [
    pytest.param(entry, ROLLOUT_STEPS.get(name, 2000), id=entry["name"])
    for name in terrains.SUITES
    for entry in terrains.suite(name)
]


@pytest.fixture
def make_env() -> Iterator[Callable[..., gym.Env]]:
    """``make_env(**kwargs)``: a BertCrawl-v0 that is closed when the test ends."""
    envs: list[gym.Env] = []

    def _make(**kwargs) -> gym.Env:
        env = gym.make("BertCrawl-v0", **kwargs)
        envs.append(env)
        return env

    yield _make
    for env in envs:
        env.close()


def terrain_geom(env: gym.Env) -> int:
    return env.unwrapped.model.geom("terrain").id


def terrain_state(env: gym.Env) -> tuple[np.ndarray, float]:
    """The heightfield samples (a copy) and the hfield geom's z position, as MuJoCo holds them."""
    u = env.unwrapped
    return u.model.hfield_data.copy(), float(u.model.geom_pos[terrain_geom(env), 2])


def assert_same_terrain(a: tuple[np.ndarray, float], b: tuple[np.ndarray, float]) -> None:
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1] == b[1]


def ray_heights(env: gym.Env, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Height of the terrain geom under each (x, y), from a vertical ``mj_ray`` cast from above.

    Only the terrain's geom group is enabled (the robot's geoms are in groups 2 and 3), and the
    hit geom id is checked to be the terrain.
    """
    u = env.unwrapped
    m, d = u.model, u.data
    terrain = terrain_geom(env)
    group = np.zeros(mujoco.mjNGROUP, dtype=np.uint8)
    group[m.geom_group[terrain]] = 1
    top = terrains.HEIGHT_MAX + 0.5
    down = np.array([0.0, 0.0, -1.0])
    geomid = np.full(1, -1, dtype=np.int32)
    out = np.empty(len(xs))
    for k, (x, y) in enumerate(zip(xs, ys, strict=True)):
        dist = mujoco.mj_ray(m, d, np.array([x, y, top]), down, group, 1, -1, geomid)
        assert dist >= 0.0 and geomid[0] == terrain, (x, y, dist, geomid[0])
        out[k] = top - dist
    return out


def random_nodes(hm: terrains.HeightMap, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """World (x, y) of ``n`` random grid nodes, x = x_min + i * resolution (same for y)."""
    rng = np.random.default_rng(seed)
    ix = rng.integers(0, hm.nx, n)
    iy = rng.integers(0, hm.ny, n)
    return hm.x_min + ix * hm.resolution, hm.y_min + iy * hm.resolution


def mean_abs_diff(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a.astype(np.int16) - b.astype(np.int16)).mean())


# --- the terrain kwarg ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "terrain",
    [
        pytest.param("tiles", id="kind-name"),
        pytest.param(TILES, id="dict"),
        pytest.param(THESIS_ROUGH, id="suite-entry"),
        pytest.param(terrains.suite("thesis")[3], id="suite-entry-step"),
    ],
)
def test_terrain_kwarg_forms_build_and_serialise(make_env, terrain) -> None:
    env = make_env(terrain=terrain)
    text = json.dumps(env.spec.kwargs)  # dataset tools store the kwargs as JSON
    assert json.loads(text)["terrain"] == terrain
    _, info = env.reset(seed=3)
    kind = terrain if isinstance(terrain, str) else terrain["kind"]
    assert info["terrain"]["kind"] == kind
    # the spec actually used (with the seed drawn for it) is JSON and regenerates the terrain
    used = json.loads(json.dumps(info["terrain"]))
    np.testing.assert_array_equal(terrains.from_spec(used).heights, env.unwrapped.heightmap.heights)
    # an env rebuilt from the stored kwargs gives the same terrain and first observation
    again = make_env(**json.loads(text))
    obs_a, _ = env.reset(seed=3)
    obs_b, _ = again.reset(seed=3)
    assert_same_terrain(terrain_state(env), terrain_state(again))
    np.testing.assert_array_equal(obs_a, obs_b)


@pytest.mark.parametrize(
    ("terrain", "name"),
    [
        ("lava", "kind"),
        ({"kind": "tiles", "difficulty": 2}, "difficulty"),
        ({"max_height": 0.01}, "kind"),
    ],
)
def test_bad_terrain_kwargs_raise_naming_the_parameter(terrain, name: str) -> None:
    with pytest.raises(ValueError, match="terrain") as err:
        gym.make("BertCrawl-v0", terrain=terrain)
    assert name in str(err.value)


# --- seeding --------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "terrain",
    [
        pytest.param(TILES, id="tiles"),
        pytest.param("noise", id="noise"),  # negative heights: the hfield's z offset matters
        pytest.param(THESIS_ROUGH, id="suite-entry"),
    ],
)
def test_same_seed_same_terrain_and_first_observation(make_env, terrain) -> None:
    env = make_env(terrain=terrain)
    obs_a, _ = env.reset(seed=7)
    state_a = terrain_state(env)
    env.reset(seed=8)
    env.step(env.action_space.sample())
    obs_b, _ = env.reset(seed=7)  # after other history: still the same
    assert_same_terrain(state_a, terrain_state(env))
    np.testing.assert_array_equal(obs_a, obs_b)
    other = make_env(terrain=terrain)  # and in another instance
    obs_c, _ = other.reset(seed=7)
    assert_same_terrain(state_a, terrain_state(other))
    np.testing.assert_array_equal(obs_a, obs_c)


@pytest.mark.parametrize("terrain", ["tiles", TILES, {"kind": "noise", "difficulty": 0.5}])
def test_different_seeds_give_different_terrains_without_a_spec_seed(make_env, terrain) -> None:
    env = make_env(terrain=terrain)
    states, seeds = [], []
    for seed in range(4):
        _, info = env.reset(seed=seed)
        states.append(terrain_state(env)[0])
        seeds.append(info["terrain"]["seed"])
    for a, b in itertools.combinations(states, 2):
        assert not np.array_equal(a, b)
    assert len(set(seeds)) == len(seeds)


@pytest.mark.parametrize(
    "entry",
    [e for e in ALL_SUITE_ENTRIES if e["kind"] in ("tiles", "noise")],
    ids=lambda e: e["name"],
)
def test_a_spec_seed_fixes_the_terrain_whatever_the_reset_seed(make_env, entry) -> None:
    env = make_env(terrain=entry)
    expected = terrains.from_spec(entry).heights
    first = None
    for seed in (0, 1, 12345, None):
        _, info = env.reset(seed=seed)
        assert info["terrain"]["seed"] == entry["seed"]
        np.testing.assert_array_equal(env.unwrapped.heightmap.heights, expected)
        if first is None:
            first = terrain_state(env)
        assert_same_terrain(first, terrain_state(env))


def test_fixed_terrain_keeps_the_first_episodes_terrain(make_env) -> None:
    fixed = make_env(terrain=TILES, fixed_terrain=True)
    free = make_env(terrain=TILES)
    _, info0 = fixed.reset(seed=0)
    free.reset(seed=0)
    first = terrain_state(fixed)
    assert_same_terrain(first, terrain_state(free))  # the first episode draws as usual
    for seed in (1, 2, None):
        _, info = fixed.reset(seed=seed)
        assert_same_terrain(first, terrain_state(fixed))
        assert info["terrain"] == info0["terrain"]
    free.reset(seed=1)  # without the option seed 1 would have drawn another terrain
    assert not np.array_equal(first[0], terrain_state(free)[0])


def test_reset_writes_the_terrain_without_recompiling(make_env) -> None:
    env = make_env(terrain=TILES)
    u = env.unwrapped
    model, data = u.model, u.data
    buffer = model.hfield_data.ctypes.data
    for seed in range(5):
        env.reset(seed=seed)
        assert u.model is model and u.data is data
        assert u.model.hfield_data.ctypes.data == buffer  # written in place


# --- the heightfield in MuJoCo against the HeightMap ----------------------------------------------
@pytest.mark.parametrize(
    "terrain",
    [
        pytest.param(ROUGH_TILES, id="tiles"),
        pytest.param({"kind": "noise", "difficulty": 1.0}, id="noise"),  # below 0: z offset
        pytest.param({"kind": "stairs", "difficulty": 1.0}, id="stairs"),
        pytest.param({"kind": "slope", "difficulty": 1.0}, id="slope"),
        pytest.param(terrains.suite_entry("thesis_exp1_step"), id="step"),
    ],
)
def test_mujoco_heightfield_matches_the_heightmap_at_grid_nodes(make_env, terrain) -> None:
    env = make_env(terrain=terrain)
    env.reset(seed=5)
    hm = env.unwrapped.heightmap
    # MuJoCo collides with (and ray-casts onto) two triangles per grid cell, HeightMap.height_at
    # interpolates bilinearly: the two agree exactly only on the grid nodes (inside a cell they
    # differ by up to a fraction of the cell's height change, ~0.3 mm on 2.5 cm tiles), so the
    # comparison is made at nodes x = x_min + i * res, y = y_min + j * res.
    xs, ys = random_nodes(hm, 300, seed=1)
    expected = hm.height_at(xs, ys)
    assert np.ptp(expected) > 0.005  # the sample sees relief, not only the flat pad
    np.testing.assert_allclose(ray_heights(env, xs, ys), expected, rtol=0, atol=1e-6)


def test_info_terrain_height_is_the_height_under_the_trunk(make_env) -> None:
    env = make_env(terrain=ROUGH_TILES)
    u = env.unwrapped
    obs, info = env.reset(seed=2)
    hm = u.heightmap
    x, y = info["trunk_position"][:2]
    assert info["terrain_height"] == hm.height_at(x, y) == 0.0  # on the start pad
    # lift the robot over the highest node ahead of the pad and let it drop for one step
    xs, ys = hm.xs, hm.ys
    region = np.ix_((np.abs(ys) < 0.2), (xs > 0.6) & (xs < 2.0))
    iy, ix = np.unravel_index(np.argmax(hm.heights[region]), hm.heights[region].shape)
    x, y = xs[(xs > 0.6) & (xs < 2.0)][ix], ys[np.abs(ys) < 0.2][iy]
    root = u.model.joint("root").qposadr[0]
    qpos = u.data.qpos.copy()
    qpos[root : root + 3] += [x, y, hm.height_at(x, y) + 0.02]
    u.set_state(qpos, np.zeros(u.model.nv))
    _, _, _, _, info = env.step(obs[u.observation_structure["motor_angles"]])
    px, py, pz = info["trunk_position"]
    assert info["terrain_height"] == hm.height_at(px, py)
    assert info["terrain_height"] > 0.01
    assert info["height_above_terrain"] == pytest.approx(pz - info["terrain_height"], abs=1e-12)


# --- rendering ------------------------------------------------------------------------------------
def test_render_context_reuploads_the_heightfield_on_set_heightfield(make_env) -> None:
    rough = terrains.generate("tiles", seed=1, difficulty=1.0)
    env = make_env(terrain="flat", **RENDER)
    env.reset(seed=0)
    flat_frame = env.render().copy()  # creates the render context with the flat terrain
    env.unwrapped.set_heightfield(rough)
    rough_frame = env.render().copy()
    assert mean_abs_diff(flat_frame, rough_frame) > 1.0  # the frame shows the new terrain
    env.close()
    # a context created after the change shows the same image as the re-uploaded one
    late = make_env(terrain="flat", **RENDER)
    late.reset(seed=0)
    late.unwrapped.set_heightfield(rough)
    assert mean_abs_diff(late.render(), rough_frame) < 1.0


def test_render_context_reuploads_the_heightfield_at_reset(make_env) -> None:
    # no reset noise: between the two resets only the terrain changes, not the robot's pose
    env = make_env(terrain=HFIELD_NOISE, reset_noise_scale=0.0, **RENDER)
    env.reset(seed=0)
    frame0 = env.render().copy()
    env.reset(seed=1)
    frame1 = env.render().copy()
    assert mean_abs_diff(frame0, frame1) > FRAME_CHANGED
    env.close()
    fresh = make_env(terrain=HFIELD_NOISE, reset_noise_scale=0.0, **RENDER)
    fresh.reset(seed=1)
    assert mean_abs_diff(fresh.render(), frame1) < FRAME_CHANGED / 10


def test_two_render_envs_in_one_process_show_their_own_terrain(make_env) -> None:
    """Regression: env A's second frame shows env B's terrain.

    Gymnasium's MujocoRenderer makes a viewer's GL context current only when it holds more than
    one viewer; creating B's context (or B's set_heightfield) leaves B's context current, and
    A renders into it with B's uploaded heightfield.
    """
    a = make_env(terrain=HFIELD_NOISE, reset_noise_scale=0.0, **RENDER)
    b = make_env(terrain=HFIELD_NOISE, reset_noise_scale=0.0, **RENDER)
    a.reset(seed=0)
    frame_a = a.render().copy()
    b.reset(seed=1)
    frame_b = b.render().copy()
    assert mean_abs_diff(frame_a, frame_b) > FRAME_CHANGED
    assert mean_abs_diff(a.render(), frame_a) < FRAME_CHANGED / 10


def test_render_right_after_set_heightfield_places_the_terrain_at_its_height(make_env) -> None:
    """Regression: set_heightfield moved model.geom_pos but not data.geom_xpos.

    Until the next mj_forward/mj_step the renderer (and mj_ray) see the terrain at the previous
    map's z offset: 15 mm off here, as this noise map goes below 0.
    """
    hm = terrains.generate("noise", seed=0, difficulty=1.0)
    assert hm.heights.min() < -0.01
    env = make_env(terrain="flat", **RENDER)
    u = env.unwrapped
    env.reset(seed=0)
    env.render()
    u.set_heightfield(hm)
    frame = env.render().copy()
    mujoco.mj_forward(u.model, u.data)  # nothing physical changes: only derived quantities
    assert mean_abs_diff(env.render(), frame) < 1.0


# --- API robustness: regressions of bugs found while testing ------------------------------------
def test_spec_with_null_seed_is_reproducible_from_the_reset_seed(make_env) -> None:
    """Regression: ``{"seed": None}`` made every reset draw the terrain from OS entropy.

    ``_draw_terrain`` only draws a seed when the key is absent (``"seed" not in spec``), and
    ``terrains.from_spec`` treats a None seed as "fresh entropy"; info["terrain"] then records
    ``seed: None``, so the episode's terrain cannot be reproduced.
    """
    env = make_env(terrain={"kind": "tiles", "seed": None})
    env.reset(seed=0)
    first = terrain_state(env)
    _, info = env.reset(seed=0)
    assert_same_terrain(first, terrain_state(env))
    assert info["terrain"]["seed"] is not None


def test_set_heightfield_keeps_mujoco_and_the_heightmap_consistent(make_env) -> None:
    """Regression: set_heightfield accepted a map on another grid, ignoring its origin.

    The samples are written as if on the model's grid, while env.heightmap (and so
    info["terrain_height"] and the trunk-clearance termination) use the map's own grid. Refusing
    the map with a ValueError would be as good as resampling it.
    """
    env = make_env(terrain="flat")
    u = env.unwrapped
    env.reset(seed=0)
    base = terrains.generate("tiles", seed=0, difficulty=1.0)
    other_grid = terrains.HeightMap(base.heights, resolution=0.005, x_min=-0.5, y_min=-0.3)
    try:
        u.set_heightfield(other_grid)
    except ValueError:
        return
    mujoco.mj_forward(u.model, u.data)
    hm = u.heightmap
    xs, ys = random_nodes(hm, 200, seed=2)
    np.testing.assert_allclose(ray_heights(env, xs, ys), hm.height_at(xs, ys), rtol=0, atol=1e-6)


# --- every suite terrain --------------------------------------------------------------------------
def assert_stands_on_four_feet_without_penetration(env: gym.Env, info: dict) -> None:
    u = env.unwrapped
    m, d = u.model, u.data
    feet = {m.geom(f"foot_{leg}").id for leg in robot.LEG_NAMES}
    # the heightfield, or the boxes that stand in for it on level patches (bert_gym.terrain_boxes)
    ground = {terrain_geom(env)} | {
        g for g in range(m.ngeom) if m.geom(g).name.startswith(POOL_PREFIX)
    }
    assert info["contact"].all()
    assert d.ncon > 0
    for i in range(d.ncon):
        pair = set(d.contact.geom[i].tolist())
        names = [m.geom(g).name for g in pair]
        # only feet touch, and only the terrain: the trunk, thighs and shanks are free
        assert len(pair & ground) == 1 and len(pair & feet) == 1, names
        assert d.contact.dist[i] > -1e-5, (names, d.contact.dist[i])


@pytest.mark.parametrize("entry", ALL_SUITE_ENTRIES, ids=ENTRY_IDS)
def test_suite_terrain_spawns_on_four_feet_without_penetration(make_env, entry) -> None:
    env = make_env(terrain=entry)
    for seed in range(3):
        _, info = env.reset(seed=seed)
        assert_stands_on_four_feet_without_penetration(env, info)
    # The normal forces carry the weight. Without reset noise the spawn pose is the static
    # equilibrium; the default 0.01 rad noise on the motor angles is not one and moves the t = 0
    # force sum by up to ~3 % (measured over 200 seeds), so the weight is checked noise-free.
    still = make_env(terrain=entry, reset_noise_scale=0.0)
    _, info = still.reset(seed=0)
    assert_stands_on_four_feet_without_penetration(still, info)
    assert info["contact_forces"].sum() == pytest.approx(WEIGHT, rel=0.02)


@pytest.mark.parametrize(("entry", "steps"), ROLLOUT_CASES)
def test_suite_terrain_random_actions_stay_finite_without_warnings(
    make_env, entry, steps: int
) -> None:
    env = make_env(terrain=entry)
    rng = np.random.default_rng(ENTRY_IDS.index(entry["name"]))
    low, high = env.action_space.low, env.action_space.high
    obs, _ = env.reset(seed=0)
    for _ in range(steps):
        obs, _, terminated, truncated, info = env.step(rng.uniform(low, high).astype(np.float32))
        assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
        assert not info["physics_warning"]
        if terminated or truncated:
            obs, _ = env.reset()


# --- vector envs ----------------------------------------------------------------------------------
def test_sync_vector_env_seeds_give_different_terrains() -> None:
    envs = gym.vector.SyncVectorEnv([lambda: gym.make("BertCrawl-v0", terrain="tiles")] * 3)
    try:
        envs.reset(seed=[0, 1, 2])
        data = [sub.unwrapped.model.hfield_data.copy() for sub in envs.envs]
        for a, b in itertools.combinations(data, 2):
            assert not np.array_equal(a, b)
        single = gym.make("BertCrawl-v0", terrain="tiles")
        for seed, sub_data in enumerate(data):  # each is the terrain its seed gives alone
            single.reset(seed=seed)
            np.testing.assert_array_equal(single.unwrapped.model.hfield_data, sub_data)
        single.close()
    finally:
        envs.close()
