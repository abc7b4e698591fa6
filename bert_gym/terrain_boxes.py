"""Piecewise-flat terrain as boxes: one analytic sphere-box contact per foot instead of a
heightfield's one contact per triangle prism.

A sphere on a MuJoCo heightfield collides with every prism it overlaps: on flat ground at a grid
node that is six contacts at the same point, so the per-contact spring of the thesis (1e6 N/m)
would act six times over. Terrains made of level patches (``flat``, ``step``, ``tiles``,
``stairs``) are decomposed here into rectangles of constant height, and a pool of box geoms,
compiled into the model by :func:`bert_gym.model.scene_xml`, is moved onto them at reset (no
recompile). Each node of the height map stands for the cell ``+-resolution / 2`` around it, so
an edge between two levels is a vertical wall half-way between two nodes (the heightfield
draws it as a ramp one cell wide). Maps with more rectangles than the pool (slopes, noise) stay
on the heightfield.
"""

from __future__ import annotations

from typing import Final

import mujoco
import numpy as np

POOL_NX: Final[int] = 40  # boxes per row of the pool's compile-time layout
POOL_NY: Final[int] = 16  # rows: 640 boxes, more than the 480 tiles of 0.1 m on the default grid
POOL_SIZE: Final[int] = POOL_NX * POOL_NY
POOL_PREFIX: Final[str] = "terrain_box"  # geom names: terrain_box0 ... terrain_box639
BOX_DEPTH: Final[float] = 0.05  # m, every box reaches this far below the map's lowest point
# Terrain kinds whose maps are level patches by construction (terrains.generators): slopes and
# noise are smooth surfaces that a heightfield represents exactly and boxes would turn to stairs.
PIECEWISE_FLAT_KINDS: Final[frozenset[str]] = frozenset({"flat", "step", "tiles", "stairs"})
HIDDEN_GROUP: Final[int] = 5  # geom group that viewers do not draw by default
VISIBLE_GROUP: Final[int] = 0


def rectangles(heights: np.ndarray, max_count: int) -> np.ndarray | None:
    """Cover the nodes of ``heights`` (ny, nx) with rectangles of constant height.

    Returns rows ``[ix0, ix1, iy0, iy1, h]`` (node index ranges, end exclusive), or ``None``
    when more than ``max_count`` are needed. Each row of the map is cut into runs of equal
    height; runs with the same columns and height in consecutive rows merge into one rectangle
    (vectorised: a few milliseconds for a 401 x 121 map).
    """
    h = np.asarray(heights, dtype=np.float64)
    ny, nx = h.shape
    change = np.ones((ny, nx), dtype=bool)  # a run starts at column 0 and at every change
    change[:, 1:] = h[:, 1:] != h[:, :-1]
    row, start = np.nonzero(change)
    end = np.empty_like(start)  # a run ends where the next one (of the same row) starts
    end[:-1] = start[1:]
    last = np.ones(len(start), dtype=bool)
    last[:-1] = row[1:] != row[:-1]
    end[last] = nx
    level = h[row, start]
    order = np.lexsort((row, level, end, start))  # same columns and height, rows in order
    row, start, end, level = row[order], start[order], end[order], level[order]
    new = np.ones(len(row), dtype=bool)  # a rectangle starts unless the run continues one
    new[1:] = (
        (start[1:] != start[:-1])
        | (end[1:] != end[:-1])
        | (level[1:] != level[:-1])
        | (row[1:] != row[:-1] + 1)
    )
    first = np.flatnonzero(new)
    if len(first) > max_count:
        return None
    stop = np.append(first[1:], len(row)) - 1  # the last run of each rectangle
    rects = np.column_stack(
        [start[first], end[first], row[first], row[stop] + 1, level[first]]
    ).astype(np.float64)
    return rects[np.lexsort((rects[:, 0], rects[:, 2]))]  # raster order: y, then x


def pool_xml(x_min: float, y_min: float, resolution: float, nx: int, ny: int) -> str:
    """MJCF of the box pool, laid out on a coarse grid over the map so that the compiled
    bounding-volume hierarchy groups neighbours (it is refitted at every placement)."""
    sx = (nx - 1) * resolution / POOL_NX
    sy = (ny - 1) * resolution / POOL_NY
    lines = []
    for k in range(POOL_SIZE):
        x = x_min + (k % POOL_NX + 0.5) * sx
        y = y_min + (k // POOL_NX + 0.5) * sy
        lines.append(
            f'    <geom name="{POOL_PREFIX}{k}" type="box" size="{sx / 2:.6g} {sy / 2:.6g} 0.01" '
            f'pos="{x:.6g} {y:.6g} -1" material="ground" contype="0" conaffinity="1" '
            'condim="3"/>\n'
        )
    return "".join(lines)


class BoxTerrain:
    """The box pool of a compiled model and its placement onto a height map. The pool compiles
    1 m below the map (MuJoCo builds its bounding-volume tree only over geoms that can collide,
    so the boxes must be collidable when compiled): a model never placed stands on its
    heightfield."""

    def __init__(self, model: mujoco.MjModel, hfield_geom: int) -> None:
        self.model = model
        self.hfield_geom = hfield_geom
        self.geoms = np.array([model.geom(f"{POOL_PREFIX}{k}").id for k in range(POOL_SIZE)])
        self.conaffinity = int(model.geom_conaffinity[hfield_geom])  # the terrain's collision bits
        self.in_use = False

    def place(
        self, heights: np.ndarray | None, x_min: float, y_min: float, resolution: float
    ) -> bool:
        """Move the pool onto ``heights`` (m, world; node ``[iy, ix]`` at ``x_min + ix *
        resolution``, ``y_min + iy * resolution``) and switch the heightfield off; if
        ``heights`` is None (not a piecewise-flat map) or needs more boxes than the pool has,
        switch the boxes off and the heightfield on. Returns whether the boxes are in use."""
        m = self.model
        rects = None if heights is None else rectangles(heights, POOL_SIZE)
        self.in_use = rects is not None
        m.geom_conaffinity[self.hfield_geom] = 0 if self.in_use else self.conaffinity
        m.geom_group[self.hfield_geom] = HIDDEN_GROUP if self.in_use else VISIBLE_GROUP
        n = 0 if rects is None else len(rects)
        size = np.zeros((POOL_SIZE, 3))
        pos = np.zeros((POOL_SIZE, 3))
        if n:
            ny, nx = np.shape(heights)
            x_max = x_min + (nx - 1) * resolution
            y_max = y_min + (ny - 1) * resolution
            x0 = np.maximum(x_min + (rects[:, 0] - 0.5) * resolution, x_min)
            x1 = np.minimum(x_min + (rects[:, 1] - 0.5) * resolution, x_max)
            y0 = np.maximum(y_min + (rects[:, 2] - 0.5) * resolution, y_min)
            y1 = np.minimum(y_min + (rects[:, 3] - 0.5) * resolution, y_max)
            top = rects[:, 4]
            bottom = float(np.min(heights)) - BOX_DEPTH
            pos[:n] = np.column_stack([(x0 + x1) / 2, (y0 + y1) / 2, (top + bottom) / 2])
            size[:n] = np.column_stack([(x1 - x0) / 2, (y1 - y0) / 2, (top - bottom) / 2])
            pos[n:] = pos[0]  # unused boxes: zero size at a used one, so no bound grows
        g = self.geoms
        m.geom_pos[g] = pos
        m.geom_size[g] = size
        m.geom_rbound[g] = np.linalg.norm(size, axis=1)
        m.geom_aabb[g] = np.column_stack([np.zeros((POOL_SIZE, 3)), size])
        used = np.arange(POOL_SIZE) < n
        m.geom_conaffinity[g] = np.where(used, self.conaffinity, 0)
        self._rebuild_world_bvh()
        return self.in_use

    def _rebuild_world_bvh(self) -> None:
        """Rebuild the world body's bounding-volume hierarchy over its colliding geoms, in the
        node range MuJoCo compiled for it: a tree split at the median of the longest axis, as
        MuJoCo's compiler builds it (a refit of the compiled tree over moved boxes keeps its
        old grouping and made collision 2x slower, measured). Nodes: centre and half-size,
        children relative to the body's first node, leaves holding geom ids."""
        m = self.model
        adr, num = int(m.body_bvhadr[0]), int(m.body_bvhnum[0])
        first = int(m.body_geomadr[0])
        world = np.arange(first, first + int(m.body_geomnum[0]))
        geoms = world[(m.geom_conaffinity[world] > 0) | (m.geom_contype[world] > 0)]
        # world geoms here are axis-aligned (identity orientation): a leaf is the geom's own box
        centre = m.geom_pos[geoms] + m.geom_aabb[geoms, :3]
        half = m.geom_aabb[geoms, 3:]
        lo_all, hi_all = centre - half, centre + half
        aabb = np.zeros((num, 6))
        child = -np.ones((num, 2), dtype=np.int32)
        nodeid = -np.ones(num, dtype=np.int32)
        depth = np.zeros(num, dtype=np.int32)
        count = 0

        def build(items: np.ndarray, level: int) -> int:
            nonlocal count
            node = count
            count += 1
            lo, hi = lo_all[items].min(axis=0), hi_all[items].max(axis=0)
            aabb[node] = np.concatenate([(lo + hi) / 2, (hi - lo) / 2])
            depth[node] = level
            if len(items) == 1:
                nodeid[node] = geoms[items[0]] - first
                return node
            axis = int(np.argmax(hi - lo))
            order = items[np.argsort(centre[items, axis], kind="stable")]
            mid = len(order) // 2
            child[node, 0] = build(order[:mid], level + 1)
            child[node, 1] = build(order[mid:], level + 1)
            return node

        build(np.arange(len(geoms)), 0)
        assert count <= num, "world bounding-volume tree larger than compiled"
        nodes = slice(adr, adr + num)
        m.bvh_aabb[nodes] = aabb
        m.bvh_child[nodes] = child
        m.bvh_nodeid[nodes] = nodeid
        m.bvh_depth[nodes] = depth
