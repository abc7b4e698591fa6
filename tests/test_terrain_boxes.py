"""Level terrain as boxes (bert_gym.terrain_boxes): the boxes reproduce the height map, and
MuJoCo finds their contacts after they are moved (the world's bounding-volume tree is rebuilt)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from bert_gym import model as bm
from bert_gym import terrain_boxes

GRID = bm.HeightfieldGrid()


def tiles_map(seed: int = 0, tile: int = 10) -> np.ndarray:
    """Random 0-20 mm blocks of ``tile`` x ``tile`` nodes, level 0 around the start (m)."""
    rng = np.random.default_rng(seed)
    levels = rng.uniform(0.0, 0.02, (GRID.ny // tile + 1, GRID.nx // tile + 1))
    h = np.kron(levels, np.ones((tile, tile)))[: GRID.ny, : GRID.nx]
    x = GRID.x_min + np.arange(GRID.nx) * GRID.resolution
    y = GRID.y_min + np.arange(GRID.ny) * GRID.resolution
    pad = (np.abs(x)[None, :] <= 0.35) & (np.abs(y)[:, None] <= 0.3)
    return np.where(pad, 0.0, h)


def test_rectangles_cover_every_node_once_at_its_height() -> None:
    h = tiles_map()
    rects = terrain_boxes.rectangles(h, 10_000)
    cover = np.zeros(h.shape, dtype=int)
    for ix0, ix1, iy0, iy1, level in rects:
        block = h[int(iy0) : int(iy1), int(ix0) : int(ix1)]
        assert np.all(block == level)
        cover[int(iy0) : int(iy1), int(ix0) : int(ix1)] += 1
    assert np.all(cover == 1)
    assert terrain_boxes.rectangles(h, 10) is None  # more than the pool: the heightfield stays


def test_boxes_are_the_map_and_collide_after_placement() -> None:
    """Rays cast down onto nodes hit the boxes at the map's heights (to 1e-9 m), the heightfield
    is off, and a foot dropped onto a raised block rests on it with one contact."""
    m = bm.build_model()
    d = mujoco.MjData(m)
    h = tiles_map(seed=1)
    boxes = terrain_boxes.BoxTerrain(m, m.geom("terrain").id)
    assert boxes.place(h, GRID.x_min, GRID.y_min, GRID.resolution)
    assert m.geom_conaffinity[m.geom("terrain").id] == 0
    mujoco.mj_forward(m, d)
    rng = np.random.default_rng(2)
    geomid = np.zeros(1, dtype=np.int32)
    for iy, ix in zip(rng.integers(0, GRID.ny, 200), rng.integers(0, GRID.nx, 200), strict=True):
        x, y = GRID.x_min + ix * GRID.resolution, GRID.y_min + iy * GRID.resolution
        start, down = np.array([x, y, 1.0]), np.array([0.0, 0.0, -1.0])
        visible = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)  # terrain group 0: not the robot
        dist = mujoco.mj_ray(m, d, start, down, visible, 1, -1, geomid)
        assert geomid[0] in boxes.geoms
        assert 1.0 - dist == pytest.approx(h[iy, ix], abs=1e-9)
    # the robot lifted onto a block 2 m ahead: its feet find the boxes through the rebuilt tree
    mujoco.mj_resetDataKeyframe(m, d, 0)
    iy, ix = np.unravel_index(np.argmax(h), h.shape)
    d.qpos[0] = GRID.x_min + ix * GRID.resolution - 0.15  # the Fr foot over the block
    d.qpos[1] = GRID.y_min + iy * GRID.resolution + 0.09
    d.qpos[2] += 0.05 + h.max()
    for _ in range(int(1.0 / m.opt.timestep)):
        mujoco.mj_step(m, d)
    assert d.ncon >= 3  # standing, not fallen through
    world = [g for g in d.contact.geom[: d.ncon].ravel() if m.geom_bodyid[g] == 0]
    assert set(world) <= set(boxes.geoms.tolist())


@pytest.mark.parametrize("kind", ["slope", "noise"])
def test_smooth_kinds_stay_on_the_heightfield(kind: str) -> None:
    assert kind not in terrain_boxes.PIECEWISE_FLAT_KINDS
    m = bm.build_model()
    boxes = terrain_boxes.BoxTerrain(m, m.geom("terrain").id)
    assert not boxes.place(None, GRID.x_min, GRID.y_min, GRID.resolution)
    assert m.geom_conaffinity[m.geom("terrain").id] == 1
    assert np.all(m.geom_conaffinity[boxes.geoms] == 0)
