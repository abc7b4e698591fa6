"""The ground contact is the thesis' (ch. 5): 1e6 N/m, 2000 N s/m per foot, friction 0.3.

Measured in the simulator on level ground (the box terrain of ``bert_gym.terrain_boxes``), under
every physics preset.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from bert_gym import model as bm
from bert_gym import robot, terrain_boxes

WEIGHT = robot.M_TOTAL * robot.GRAVITY  # N


def standing(physics_name: str) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """Bert at its home keyframe on level box ground (height 0) under ``physics_name``."""
    m = bm.build_model(physics_name=physics_name)
    grid = bm.HeightfieldGrid()
    boxes = terrain_boxes.BoxTerrain(m, m.geom("terrain").id)
    assert boxes.place(np.zeros((grid.ny, grid.nx)), grid.x_min, grid.y_min, grid.resolution)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    return m, d


def foot_contacts(m: mujoco.MjModel, d: mujoco.MjData) -> dict[str, list[int]]:
    """Contact indices per foot."""
    feet = {m.geom(f"foot_{leg}").id: leg for leg in robot.LEG_NAMES}
    out: dict[str, list[int]] = {leg: [] for leg in robot.LEG_NAMES}
    for i in range(d.ncon):
        for g in d.contact.geom[i]:
            if g in feet:
                out[feet[g]].append(i)
    return out


@pytest.mark.parametrize("physics_name", list(bm.PHYSICS))
def test_static_penetration_is_the_thesis_spring(physics_name: str) -> None:
    """Standing on constant motor angles, each foot sinks by its load / 1e6 N/m (within 30 %,
    the issue's bar; measured: 0.1 %), with one contact per foot."""
    m, d = standing(physics_name)
    for _ in range(int(2.0 / m.opt.timestep)):
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    f6 = np.zeros(6)
    total = 0.0
    for leg, idx in foot_contacts(m, d).items():
        assert len(idx) == 1, leg
        mujoco.mj_contactForce(m, d, idx[0], f6)
        depth = -d.contact.dist[idx[0]]
        assert depth == pytest.approx(f6[0] / robot.CONTACT_STIFFNESS, rel=0.3), leg
        assert f6[0] / depth == pytest.approx(robot.CONTACT_STIFFNESS, rel=0.02), leg
        total += f6[0]
    assert total == pytest.approx(WEIGHT, rel=0.01)


@pytest.mark.parametrize("physics_name", list(bm.PHYSICS))
def test_drop_fits_spring_damper_with_numerical_mass(physics_name: str) -> None:
    """A 1 mm drop: the normal force of each foot, regressed on penetration r, its rate and
    its acceleration, gives f = K r + C dr/dt + M d2r/dt2 with K = 1e6 N/m and C = 2000 N s/m
    (within 5 % and 10 %) and M about the preset's numerical contact mass
    (model.contact_parameters)."""
    m, d = standing(physics_name)
    d.qpos[2] += 0.001
    h = m.opt.timestep
    rows: list[tuple[float, float, float]] = []  # (r, dr/dt, f) of the Fr foot
    for _ in range(int(0.3 / h)):
        mujoco.mj_forward(m, d)
        idx = foot_contacts(m, d)["Fr"]
        if idx:
            adr = d.contact.efc_address[idx[0]]
            rows.append((-d.efc_pos[adr], -d.efc_vel[adr], d.efc_force[adr]))
        else:
            rows.append((np.nan, np.nan, np.nan))
        mujoco.mj_step(m, d)
    data = np.array(rows)
    r, v, f = data[:-1, 0], data[:-1, 1], data[:-1, 2]
    a = (data[1:, 1] - data[:-1, 1]) / h
    ok = np.isfinite(r) & np.isfinite(a)
    assert ok.sum() > 50  # the foot landed and stayed down
    (k, c, mass), *_ = np.linalg.lstsq(np.column_stack([r, v, a])[ok], f[ok], rcond=None)
    assert k == pytest.approx(robot.CONTACT_STIFFNESS, rel=0.05)
    assert c == pytest.approx(robot.CONTACT_DAMPING, rel=0.1)  # 1 ms: +8 % (discretisation)
    # the numerical mass is the least well-determined term (measured 1.18 kg for 1.0 kg at
    # 0.5 ms, 2.5 kg for 1.75 kg at 1 ms): the preset's value plus the foot's own inertia
    assert 1.0 <= mass / bm.PHYSICS[physics_name].contact_mass < 1.6
    assert np.nanmax(r) > 2 * np.nanmin(r[ok][-10:])  # a real impact, not only the rest state


@pytest.mark.parametrize("physics_name", list(bm.PHYSICS))
def test_friction_coefficient_is_0_3(physics_name: str) -> None:
    """Pushed sideways by 0.2 W the feet hold (they creep as the friction's regularisation
    predicts, within 50 %); pushed by 0.45 W they slide,
    and then the tangential contact forces are 0.3 of the normal ones (within 2 %)."""
    m, d = standing(physics_name)
    trunk = m.body("trunk").id
    for _ in range(int(1.0 / m.opt.timestep)):
        mujoco.mj_step(m, d)
    f6 = np.zeros(6)

    sites = [m.site(f"foot_{leg}").id for leg in robot.LEG_NAMES]

    def push(fraction: float, seconds: float) -> tuple[float, float]:
        """Mean foot speed along y over the second half of the push (m/s), and the median ratio
        of tangential to normal contact force over that half (steps carrying > 0.2 W)."""
        d.xfrc_applied[trunk, 1] = fraction * WEIGHT  # along y, across the planar legs' plane
        n = int(seconds / m.opt.timestep)
        for _ in range(n // 2):
            mujoco.mj_step(m, d)
        y0 = d.site_xpos[sites, 1].mean()
        ratios = []
        for _ in range(n - n // 2):
            mujoco.mj_step(m, d)
            normal = tangential = 0.0
            for i in range(d.ncon):
                mujoco.mj_contactForce(m, d, i, f6)
                normal += f6[0]
                tangential += float(np.hypot(f6[1], f6[2]))
            if normal > 0.2 * WEIGHT:
                ratios.append(tangential / normal)
        return (d.site_xpos[sites, 1].mean() - y0) / (seconds / 2), float(np.median(ratios))

    speed, _ = push(0.2, 2.0)
    # creep, the regularised friction's F_t / (impratio C) at 1.24 N per foot: 6 um/s under
    # impratio 100 (thesis), 62 um/s under 10 (fast); the old contact crept 41 um/s
    creep = 0.2 * WEIGHT / robot.N_LEGS / (m.opt.impratio * robot.CONTACT_DAMPING)
    assert abs(speed) < 1.5 * creep
    speed, ratio = push(0.45, 0.3)
    assert speed > 0.05
    assert ratio == pytest.approx(robot.FRICTION, rel=0.02)


@pytest.mark.parametrize("kind", sorted(terrain_boxes.PIECEWISE_FLAT_KINDS))
def test_every_level_terrain_kind_stands_on_one_contact_per_foot(kind: str) -> None:
    """At reset on every piecewise-flat kind (boxes): one contact per foot, each at the thesis'
    static depth (load / 1e6 N/m within 30 %). Slopes and noise stay on the heightfield, where a
    foot standing at grid nodes has 6 (docs/model.md)."""
    import gymnasium as gym

    import bert_gym  # noqa: F401

    env = gym.make("BertCrawl-v0", terrain=kind, reset_noise_scale=0.0)
    u = env.unwrapped
    env.reset(seed=0)
    hold = u.data.ctrl[u._actuator_ids].copy()
    for _ in range(50):
        env.step(hold)
    m, d = u.model, u.data
    f6 = np.zeros(6)
    for leg, idx in foot_contacts(m, d).items():
        assert len(idx) == 1, (kind, leg)
        mujoco.mj_contactForce(m, d, idx[0], f6)
        assert -d.contact.dist[idx[0]] == pytest.approx(f6[0] / robot.CONTACT_STIFFNESS, rel=0.3)
    env.close()
