"""The env's per-step fast paths (``bert_gym.readings``, the scalar cores of
``bert_gym.kinematics`` and ``bert_gym.support``, ``HeightMap.height_at`` of one point) equal the
general, vectorised computations: every observation and info value on a walk within 1e-12
(float32 observations to the ulp of their float64 reference), heights, the stability margin's
shortcut past the hull and the roll's clip bit for bit. And the env's way of stepping MuJoCo
(``BertCrawlEnv._simulate``) is plain ``mj_step`` x frame skip + ``mj_forward``, bit for bit."""

from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from scipy.spatial import ConvexHull, QhullError

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
import terrains
from bert_gym import kinematics as kin
from bert_gym import observation, robot, support
from bert_gym.rewards import squared_change

TOL = 1e-12
PUSHES = {"force": 5.0, "duration": 0.1, "interval": [0.2, 0.3]}  # N, s, s: several in 45 steps


def reference_roll_pitch(up: np.ndarray) -> tuple[float, float]:
    """Roll, pitch (rad) from the up axis seen in B, with numpy's functions."""
    g = np.asarray(up, dtype=float) / np.linalg.norm(up)
    return float(np.arcsin(np.clip(g[1], -1.0, 1.0))), float(np.arctan2(-g[0], g[2]))


def reference_task(q: np.ndarray, roll: float, pitch: float) -> np.ndarray:
    """Task coordinates from the vectorised functions (feet_heading, soles, ...)."""
    feet = kin.soles(kin.feet_heading(q, roll, pitch))
    w = kin.diagonal_intersection(feet[:, :2])
    d = kin.side_lengths(feet[:, :2])
    return np.array([-w[0], -feet[:, 2].mean(), roll, pitch, *d])


def _segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    e = b - a
    t = np.clip((p - a) @ e / max(e @ e, 1e-300), 0.0, 1.0)
    return float(np.linalg.norm(p - a - t * e))


def reference_margin(p: np.ndarray, pts: np.ndarray) -> float:
    """Def. 4.3 by brute force: Qhull's hull, inside by every edge, distances to every edge."""
    pts = np.unique(np.asarray(pts, dtype=float), axis=0)
    if len(pts) == 0:
        return -np.inf
    if len(pts) == 1:
        return -float(np.linalg.norm(p - pts[0]))
    try:
        hull = pts[ConvexHull(pts).vertices]  # counter-clockwise
    except QhullError:  # collinear: the segment between the extremes
        order = np.lexsort((pts[:, 1], pts[:, 0]))
        return -_segment(p, pts[order[0]], pts[order[-1]])
    if len(pts) == 2:
        return -_segment(p, pts[0], pts[1])
    edges = [(hull[i], hull[(i + 1) % len(hull)]) for i in range(len(hull))]
    dist = min(_segment(p, a, b) for a, b in edges)
    inside = all((b - a)[0] * (p - a)[1] - (b - a)[1] * (p - a)[0] >= 0.0 for a, b in edges)
    return dist if inside else -dist


def reference_contacts(env: gym.Env) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """Per foot in contact, normal force (mj_contactForce), mean point; trunk touching."""
    u = env.unwrapped
    m, d = u.model, u.data
    feet = [m.geom(f"foot_{leg}").id for leg in robot.LEG_NAMES]
    trunk = m.geom("trunk").id
    on, force, points, count = np.zeros(4, bool), np.zeros(4), np.zeros((4, 3)), np.zeros(4)
    f6 = np.zeros(6)
    touch = False
    for i in range(d.ncon):
        g = list(d.contact.geom[i])
        touch = touch or trunk in g
        legs = [feet.index(x) for x in g if x in feet]
        if not legs:
            continue
        mujoco.mj_contactForce(m, d, i, f6)
        on[legs[0]] = True
        force[legs[0]] += f6[0]
        points[legs[0]] += d.contact.pos[i]
        count[legs[0]] += 1
    points[on] /= count[on, None]
    return on, force, points, touch


def check_step(env: gym.Env, obs: np.ndarray, info: dict) -> None:
    """Every observation and info value against the references, for the current state."""
    u = env.unwrapped
    m, d = u.model, u.data

    def sensor(name: str) -> np.ndarray:
        s = m.sensor(name)
        return d.sensordata[s.adr[0] : s.adr[0] + s.dim[0]]

    legs = robot.LEG_NAMES
    hip = np.array([sensor(f"hip_{leg}")[0] for leg in legs])
    knee = np.array([sensor(f"knee_{leg}")[0] for leg in legs])
    q = np.stack([hip, hip + knee], axis=-1).ravel()
    hv = np.array([sensor(f"hip_vel_{leg}")[0] for leg in legs])
    kv = np.array([sensor(f"knee_vel_{leg}")[0] for leg in legs])
    dq = np.stack([hv, hv + kv], axis=-1).ravel()
    if u._actuation == "sea":
        theta = np.array([sensor(f"motor{s}_{leg}")[0] for leg in legs for s in (1, 2)])
    else:
        theta = d.ctrl[u._actuator_ids]
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, sensor("imu_quat"))
    roll, pitch = reference_roll_pitch(mat[6:9])
    task = reference_task(q, roll, pitch)
    fast = kin.task_coordinate_values(q.tolist(), *kin.roll_pitch_from_gravity(mat[6:9]))
    np.testing.assert_allclose(fast, task, rtol=0, atol=TOL)
    ref = np.concatenate([theta, q, dq, [roll, pitch], sensor("imu_gyro"), task, [u._command]])
    ref32 = np.clip(ref.astype(np.float32), -observation.HIGH, observation.HIGH)
    np.testing.assert_array_max_ulp(obs, ref32, maxulp=1)  # 1e-12 in float64 can round over

    np.testing.assert_array_equal(info["trunk_position"], d.qpos[u._root_qpos : u._root_qpos + 3])
    xmat = d.xmat[m.body("trunk").id].reshape(3, 3)
    rpy = [*reference_roll_pitch(xmat[2]), np.arctan2(-xmat[0, 1], xmat[1, 1])]
    np.testing.assert_allclose(info["trunk_rpy"], rpy, rtol=0, atol=TOL)
    on, force, points, _ = reference_contacts(env)
    np.testing.assert_array_equal(info["contact"], on)
    np.testing.assert_allclose(info["contact_forces"], force, rtol=0, atol=TOL)
    assert info["support_feet"] == on.sum()
    cog = d.subtree_com[m.body("trunk").id, :2]
    if on.any():
        margin = reference_margin(cog, points[on, :2])
    else:
        feet = d.geom_xpos[[m.geom(f"foot_{leg}").id for leg in legs], :2]
        margin = -float(np.min(np.linalg.norm(feet - cog, axis=1)))
    assert info["stability_margin"] == pytest.approx(margin, abs=TOL)
    x, y, z = d.qpos[u._root_qpos : u._root_qpos + 3]
    height = u.heightmap.height_at(np.array([x]), np.array([y]))[0]  # the vectorised path
    assert info["terrain_height"] == height
    assert info["height_above_terrain"] == pytest.approx(z - height, abs=TOL)


@pytest.mark.parametrize(
    ("terrain", "kwargs"),
    [
        ("tiles", {}),
        ("noise", {}),
        ("stairs", {"actuation": "ideal"}),
        ("tiles", {"physics": "thesis"}),
    ],
)
def test_observation_and_info_equal_the_general_computation_on_a_walk(
    terrain: str, kwargs: dict
) -> None:
    env = gym.make("BertCrawl-v0", terrain={"kind": terrain, "difficulty": 1.0}, **kwargs)
    obs, info = env.reset(seed=3)
    check_step(env, obs, info)
    rng = np.random.default_rng(3)
    mid = (env.action_space.low + env.action_space.high) / 2
    action = env.unwrapped.last_action.copy()
    for t in range(120):  # slow wandering about the standing pose, with a few large kicks
        prev = action
        action = action + rng.normal(0.0, 0.3 if t % 40 == 39 else 0.02, 8)
        action = np.clip(0.98 * action + 0.02 * mid, env.action_space.low, env.action_space.high)
        obs, reward, terminated, truncated, info = env.step(action)
        check_step(env, obs, info)
        u = env.unwrapped
        w = u._weights
        expected = {
            "orientation": -w["orientation"]
            * (info["trunk_rpy"][0] ** 2 + info["trunk_rpy"][1] ** 2),
            "action_rate": -w["action_rate"] * float(np.sum((action - prev) ** 2)),
        }
        for name, value in expected.items():
            assert info[f"reward_{name}"] == pytest.approx(value, abs=TOL)
        assert reward == pytest.approx(sum(info[f"reward_{k}"] for k in w), abs=TOL)
        if terminated or truncated:
            obs, info = env.reset()
            check_step(env, obs, info)
            action = env.unwrapped.last_action.copy()
    env.close()


@pytest.mark.parametrize("kind", terrains.KINDS)
def test_height_of_one_point_is_the_vectorised_height_bit_for_bit(kind: str) -> None:
    hm = terrains.from_spec({"kind": kind, "difficulty": 1.0, "seed": 5})
    rng = np.random.default_rng(5)
    nodes = np.round(rng.uniform(-1.0, 3.0, (2, 3000)), 2)  # on, and just off, the nodes
    jitter = rng.choice([0.0, 1e-10, -1e-10, 5e-9, -5e-9], (2, 3000))
    xs = np.concatenate([rng.uniform(-1.5, 3.5, 3000), nodes[0] + jitter[0]])
    ys = np.concatenate([rng.uniform(-0.8, 0.8, 3000), np.clip(nodes[1], -0.6, 0.6) + jitter[1]])
    vector = hm.height_at(xs, ys)
    scalar = np.array([hm.height_at(x, y) for x, y in zip(xs.tolist(), ys.tolist(), strict=True)])
    np.testing.assert_array_equal(scalar, vector)
    assert isinstance(hm.height_at(np.float64(xs[0]), 0), float)
    with pytest.raises(ValueError, match="finite"):
        hm.height_at(float("nan"), 0.0)


def test_scalar_kinematics_equal_the_vectorised_functions() -> None:
    rng = np.random.default_rng(7)
    for _ in range(2000):
        q = rng.uniform(-1.5, 1.5, 8)
        roll, pitch = rng.uniform(-0.6, 0.6, 2)
        np.testing.assert_allclose(
            kin.task_coordinates(q, roll, pitch), reference_task(q, roll, pitch), rtol=0, atol=TOL
        )
        up = rng.normal(size=3)
        rp = kin.roll_pitch_from_gravity(up)
        assert rp == kin.roll_pitch_from_gravity(up.tolist())
        np.testing.assert_allclose(rp, reference_roll_pitch(up), rtol=0, atol=1e-9)  # |roll|~pi/2
        pts = rng.uniform(-0.2, 0.2, (rng.integers(1, 6), 2))
        if len(pts) >= 3 and rng.random() < 0.2:
            pts[2] = 0.3 * pts[0] + 0.7 * pts[1]  # a point on an edge
        p = rng.uniform(-0.3, 0.3, 2)
        assert kin.stability_margin(p, pts) == pytest.approx(reference_margin(p, pts), abs=TOL)
    np.testing.assert_allclose(
        kin.trunk_rotation(0.3, -0.2), kin.rot_x(0.3) @ kin.rot_y(-0.2), rtol=0, atol=TOL
    )


def _bits(value: float) -> bytes:
    return np.float64(value).tobytes()  # the sign of a zero too


def _margin_cases(rng: np.random.Generator) -> list[tuple[float, float, list[list[float]]]]:
    """CoG and support points: the feet about their stance (in leg order: convex; shuffled,
    some lifted, shrunk to near-collinear, a foot on an edge or doubled) and CoGs inside,
    outside, on a corner and on an edge (a zero margin of either sign)."""
    stand = np.array([[0.15, -0.09], [0.15, 0.09], [-0.15, 0.09], [-0.15, -0.09]])
    cases = []
    for _ in range(6000):
        pts = stand + rng.normal(0.0, 0.04, (4, 2)) * 10.0 ** rng.integers(-3, 1)
        kind = rng.integers(8)
        if kind == 1:
            pts = pts[rng.permutation(4)]
        if kind == 2:
            pts[:, 1] *= 10.0 ** -rng.integers(6, 14)  # flattened: collinear within rounding
        if kind == 3:
            pts[2] = pts[0] + rng.uniform() * (pts[1] - pts[0]) + rng.choice([0, 1e-15, 1e-9])
        if kind == 4:
            pts[3] = pts[rng.integers(3)]
        pts = pts[np.sort(rng.choice(4, rng.integers(1, 5), replace=False))]
        if rng.random() < 0.1:
            pts += 10.0 ** rng.integers(1, 4)  # far from the origin, as after a long walk
        k, where = rng.integers(len(pts)), rng.integers(4)
        if where == 0:
            p = pts[k].copy()  # on a corner
        elif where == 1:
            p = 0.5 * (pts[k] + pts[(k + 1) % len(pts)])  # on an edge
        else:
            p = pts.mean(axis=0) + rng.normal(0.0, 0.1 if where == 2 else 0.01, 2)
        cases.append((*p.tolist(), pts.tolist()))
    return cases


def test_support_margin_of_feet_convex_in_order_is_the_hull_path_bit_for_bit(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Points convex in their order skip the hull (``support._convex_in_order``): the margin is
    the hull path's, the sign of a zero included, and near-collinear or doubled feet take the
    hull. The shortcut is taken for most stances."""
    cases = _margin_cases(np.random.default_rng(11))
    fast = [support.support_margin(*case) for case in cases]
    taken = sum(3 <= len(pts) <= 4 and support._convex_in_order(pts) for *_, pts in cases)
    assert not support._convex_in_order([[0.0, 0.0], [1.0, 0.0], [2.0, 1e-9]])  # too flat
    assert not support._convex_in_order([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]])  # clockwise
    assert support._convex_in_order([[0.0, 0.0], [1.0, 0.0], [2.0, 1e-3]])
    monkeypatch.setattr(support, "_convex_in_order", lambda pts: False)
    for case, value in zip(cases, fast, strict=True):
        assert _bits(value) == _bits(support.support_margin(*case)), case
    assert taken > len(cases) / 4
    assert any(value == 0.0 and math.copysign(1.0, value) < 0 for value in fast)  # -0.0 seen


def test_roll_pitch_clips_as_np_clip_bit_for_bit() -> None:
    rng = np.random.default_rng(12)
    ups = rng.normal(size=(5000, 3)).tolist() + [[0.0, 1.0, 0.0], [0.0, -1.0, 1e-300]]
    for gx, gy, gz in ups:
        norm = math.sqrt(gx * gx + gy * gy + gz * gz)
        roll = math.asin(float(np.clip(gy / norm, -1.0, 1.0)))
        assert kin.roll_pitch_from_gravity([gx, gy, gz]) == (
            roll,
            math.atan2(-gx / norm, gz / norm),
        )


def _physics(m: mujoco.MjModel, d: mujoco.MjData) -> dict[str, np.ndarray]:
    """What a step leaves in ``d``: the full physics state and every derived quantity read."""
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS | mujoco.mjtState.mjSTATE_WARMSTART
    state = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state, spec)
    con = d.contact
    return {
        "state": state,
        "sensordata": d.sensordata.copy(),
        "efc_force": d.efc_force.copy(),
        "contact_geom": con.geom.copy(),
        "contact_pos": con.pos.copy(),
        "xmat": d.xmat.copy(),
        "subtree_com": d.subtree_com.copy(),
        "geom_xpos": d.geom_xpos.copy(),
        "cfrc_ext": d.cfrc_ext.copy(),
        "qacc": d.qacc.copy(),
    }


@pytest.mark.parametrize(
    ("terrain", "kwargs"),
    [
        ("tiles", {}),
        ("noise", {"actuation": "ideal"}),
        ("tiles", {"physics": "thesis"}),
        ("tiles", {"randomize": "default", "action_delay": 1, "push": PUSHES}),
    ],
)
def test_env_steps_mujoco_as_mj_step_then_mj_forward_bit_for_bit(
    terrain: str, kwargs: dict
) -> None:
    """``_simulate`` reuses the final ``mj_forward`` for the next step's first substep
    (``mj_step2``) and leaves the sensors off until that ``mj_forward``: a twin ``MjData``
    stepped plainly holds the same bits after every step, also after a write to ``qvel`` and
    a new heightfield between steps (both force the plain first substep), and with a robot
    drawn into the model, late commands and pushes on the trunk."""
    env = gym.make("BertCrawl-v0", terrain={"kind": terrain, "difficulty": 1.0}, **kwargs)
    env.reset(seed=2)
    u = env.unwrapped
    m = u.model
    flags = m.opt.disableflags
    twin = mujoco.MjData(m)
    mujoco.mj_copyData(twin, m, u.data)
    rng = np.random.default_rng(2)
    action = u.last_action.copy()
    other = terrains.from_spec({"kind": "tiles", "difficulty": 0.5, "seed": 9})
    for t in range(45):
        if t == 15:  # a write between steps, without mj_forward
            u.data.qvel[u._root_qvel] += 1e-3
            twin.qvel[u._root_qvel] += 1e-3
        if t == 30:  # the model changes between steps (the twin shares it)
            u.set_heightfield(other, {"kind": "tiles"})
        action = np.clip(action + rng.normal(0.0, 0.02, 8), u._action_low, u._action_high)
        _, _, terminated, _, _ = env.step(action)
        twin.ctrl[:] = u.data.ctrl
        twin.xfrc_applied[:] = u.data.xfrc_applied  # pushes (bert_gym.disturbances)
        mujoco.mj_step(m, twin, nstep=u.frame_skip)
        mujoco.mj_forward(m, twin)
        ours, plain = _physics(m, u.data), _physics(m, twin)
        for key, value in plain.items():
            np.testing.assert_array_equal(ours[key], value, err_msg=f"{key} at step {t}")
        assert m.opt.disableflags == flags  # the sensors are on again
        assert not terminated
    env.close()


def test_the_fused_readings_equal_the_single_readings() -> None:
    env = gym.make("BertCrawl-v0", terrain={"kind": "tiles", "difficulty": 1.0})
    env.reset(seed=4)
    u = env.unwrapped
    r, m, d = u._readings, u.model, u.data
    for _ in range(30):
        env.step(u.last_action + 0.01)
        obs, rpy, in_contact, forces, trunk, n_support, margin, shank = r.read(m, d, u._command)
        contacts = r.contacts(m, d)
        np.testing.assert_array_equal(obs, r.observation(d, u._command))
        assert rpy == r.trunk_rpy(d)
        np.testing.assert_array_equal(in_contact, contacts.in_contact)
        np.testing.assert_array_equal(forces, contacts.forces)
        assert trunk == contacts.trunk and n_support == len(contacts.support)
        assert margin == r.stability_margin(d, contacts.support)
        np.testing.assert_array_equal(shank, contacts.shank)
    env.close()


def test_squared_change_is_numpys_sum_of_squares_bit_for_bit() -> None:
    rng = np.random.default_rng(8)
    for _ in range(20_000):
        a = rng.normal(size=8) * 10.0 ** rng.integers(-9, 2, 8)
        b = a + rng.normal(size=8) * 10.0 ** rng.integers(-9, 2, 8)
        assert squared_change(a.tolist(), b.tolist()) == float(np.add.reduce((a - b) ** 2))


def test_with_a_global_mujoco_callback_set_the_env_steps_as_mj_step_does() -> None:
    """MuJoCo's callbacks are global and called in every substep: with one set, the env steps
    as plain ``mj_step``, and the callback sees as many calls as on a twin ``MjData``."""
    env = gym.make("BertCrawl-v0", terrain={"kind": "tiles", "difficulty": 1.0})
    env.reset(seed=5)
    u = env.unwrapped
    m = u.model
    twin = mujoco.MjData(m)
    mujoco.mj_copyData(twin, m, u.data)
    calls = {"env": 0, "twin": 0}

    def passive(_m: mujoco.MjModel, d: mujoco.MjData) -> None:
        calls["twin" if d is twin else "env"] += 1

    mujoco.set_mjcb_passive(passive)
    try:
        for _ in range(5):
            env.step(u.last_action + 0.01)
            twin.ctrl[:] = u.data.ctrl
            mujoco.mj_step(m, twin, nstep=u.frame_skip)
            mujoco.mj_forward(m, twin)
    finally:
        mujoco.set_mjcb_passive(None)
    assert calls["env"] == calls["twin"] == 5 * (u.frame_skip + 1)
    for key, value in _physics(m, twin).items():
        np.testing.assert_array_equal(_physics(m, u.data)[key], value, err_msg=key)
    env.close()
