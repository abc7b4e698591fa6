"""Height maps: terrain heights on a regular grid, laid out as a MuJoCo heightfield stores them.

Everything about the grid lives here, in one place: its default extent and resolution, the height
span the environment's heightfield can represent, and the flat start pad under the initial pose.
Every generator writes onto the same default grid, so the environment compiles one heightfield
and only rewrites its data at reset (MuJoCo needs no recompile for new ``hfield_data``).

Grid convention: ``heights[iy, ix]`` is the height of the node at world
``x = x_min + ix * resolution``, ``y = y_min + iy * resolution`` (row = y, column = x, first row at
the smallest y, as MuJoCo's ``hfield_data``). The thesis' reference plane ``z = 0`` (§2.1, the
plane through the feet at the initial time) is height 0, which the start pad keeps exactly.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Final, TypeVar

import numpy as np

# --- default grid ---------------------------------------------------------------------------------
GRID_X_MIN: Final[float] = -1.0  # m, world x of the first column (behind the start pose)
GRID_X_MAX: Final[float] = 3.0  # m, world x of the last column (the path ahead, along +x)
GRID_Y_MIN: Final[float] = -0.6  # m, world y of the first row
GRID_Y_MAX: Final[float] = 0.6  # m, world y of the last row
GRID_RESOLUTION: Final[float] = 0.01  # m per cell, one foot radius (spherical feet, r = 0.01 m)
GRID_NX: Final[int] = round((GRID_X_MAX - GRID_X_MIN) / GRID_RESOLUTION) + 1  # 401 nodes along x
GRID_NY: Final[int] = round((GRID_Y_MAX - GRID_Y_MIN) / GRID_RESOLUTION) + 1  # 121 nodes along y

# --- height span ----------------------------------------------------------------------------------
# The environment's heightfield spans [HEIGHT_MIN, HEIGHT_MAX]; MuJoCo needs hfield data in [0, 1]
# of that span (MuJoCo's hfield convention), so every map must lie inside it.
HEIGHT_MIN: Final[float] = -0.25  # m, lowest representable terrain height
HEIGHT_MAX: Final[float] = 0.25  # m, highest representable terrain height

# --- start pad ------------------------------------------------------------------------------------
# Level ground under the initial pose (feet at x = +-0.15 m, y = +-0.09 m), height exactly 0.0.
PAD_X: Final[float] = 0.35  # m, the pad is |x| <= PAD_X (0.2 m of level ground before the feet)
PAD_Y: Final[float] = 0.30  # m, and |y| <= PAD_Y
PAD_BLEND: Final[float] = 0.25  # m, smooth kinds fade in from the pad (and out) over this


# --- robot facts the terrains are scaled by -------------------------------------------------------
# Shoulders above the ground at the nominal stance: bert_gym.robot.NOMINAL_SHOULDER_HEIGHT (0.12 m
# above the foot centres) plus the foot radius (0.01 m). terrains must not import bert_gym (the
# dependency runs bert_gym.env -> terrains); tests/test_terrains.py checks that the two agree.
NOMINAL_TRUNK_HEIGHT: Final[float] = 0.13  # m, trunk above the floor (thesis Exp. 1 scale)

COORD_TOL: Final[float] = 1e-9  # m, a node this close to an edge counts as lying on it

_Num = TypeVar("_Num", float, np.ndarray)  # a formula written once for floats and for arrays


@dataclass(frozen=True, eq=False)
class HeightMap:
    """Terrain heights on a regular grid, metres, world frame.

    Attributes:
        heights: float64 array of shape (ny, nx), indexed ``[iy, ix]`` (row = y, as MuJoCo
            hfields store it), m. Read-only: the constructor takes a private copy.
        resolution: grid spacing, m per cell, > 0.
        x_min: world x of the nodes ``heights[:, 0]``, m.
        y_min: world y of the nodes ``heights[0, :]``, m.

    Every height lies in [HEIGHT_MIN, HEIGHT_MAX] (the environment's heightfield span), otherwise
    the constructor raises ``ValueError``.
    """

    heights: np.ndarray
    resolution: float = GRID_RESOLUTION
    x_min: float = GRID_X_MIN
    y_min: float = GRID_Y_MIN

    def __post_init__(self) -> None:
        heights = np.array(self.heights, dtype=np.float64)  # always a private copy
        if heights.ndim != 2 or heights.shape[0] < 2 or heights.shape[1] < 2:
            raise ValueError(
                f"HeightMap: heights must be 2-D with >= 2x2 nodes, got {heights.shape}"
            )
        if not np.all(np.isfinite(heights)):
            raise ValueError("HeightMap: heights must be finite")
        low, high = float(heights.min()), float(heights.max())
        if low < HEIGHT_MIN or high > HEIGHT_MAX:
            raise ValueError(
                f"HeightMap: heights must be in [{HEIGHT_MIN:g}, {HEIGHT_MAX:g}] m, "
                f"got [{low:g}, {high:g}]"
            )
        for name in ("resolution", "x_min", "y_min"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"HeightMap: {name} must be finite, got {getattr(self, name)}")
        if self.resolution <= 0.0:
            raise ValueError(f"HeightMap: resolution must be > 0 m, got {self.resolution}")
        heights.setflags(write=False)
        object.__setattr__(self, "heights", heights)
        for name in ("resolution", "x_min", "y_min"):
            object.__setattr__(self, name, float(getattr(self, name)))

    @property
    def nx(self) -> int:
        """Number of nodes along x (columns)."""
        return int(self.heights.shape[1])

    @property
    def ny(self) -> int:
        """Number of nodes along y (rows)."""
        return int(self.heights.shape[0])

    @property
    def x_max(self) -> float:
        """World x of the last column, m."""
        return self.x_min + (self.nx - 1) * self.resolution

    @property
    def y_max(self) -> float:
        """World y of the last row, m."""
        return self.y_min + (self.ny - 1) * self.resolution

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` in m (matplotlib's ``imshow`` extent order)."""
        return (self.x_min, self.x_max, self.y_min, self.y_max)

    @property
    def xs(self) -> np.ndarray:
        """World x of every column, m, shape (nx,)."""
        return self.x_min + self.resolution * np.arange(self.nx)

    @property
    def ys(self) -> np.ndarray:
        """World y of every row, m, shape (ny,)."""
        return self.y_min + self.resolution * np.arange(self.ny)

    def height_at(self, x: float | np.ndarray, y: float | np.ndarray) -> float | np.ndarray:
        """Terrain height under the point(s) (x, y), m: bilinear between nodes, vectorised.

        ``x`` and ``y`` broadcast against each other; points outside the grid take the height of
        the nearest edge (clamped); a point within COORD_TOL of a node gets the node's height
        exactly. Returns a float for scalar inputs, else an array. Note that
        MuJoCo's hfield collides with two triangles per cell, not a bilinear patch: the two agree
        on every node and on smooth terrain, and differ by at most a fraction of a cell's height
        change inside a cell.
        """
        if type(x) is float is type(y) or (  # the env's per-step query (type: 0.1 us cheaper)
            isinstance(x, float | int) and isinstance(y, float | int)
        ):
            return self._height_at_point(float(x), float(y))
        xa, ya = np.broadcast_arrays(
            np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
        )
        if not (np.all(np.isfinite(xa)) and np.all(np.isfinite(ya))):
            raise ValueError("height_at: x and y must be finite")
        u = _snap(np.clip((xa - self.x_min) / self.resolution, 0.0, self.nx - 1), self.resolution)
        v = _snap(np.clip((ya - self.y_min) / self.resolution, 0.0, self.ny - 1), self.resolution)
        i0 = np.minimum(np.floor(u).astype(np.intp), self.nx - 2)
        j0 = np.minimum(np.floor(v).astype(np.intp), self.ny - 2)
        h = self.heights
        out = _bilinear(h[j0, i0], h[j0, i0 + 1], h[j0 + 1, i0], h[j0 + 1, i0 + 1], u - i0, v - j0)
        return float(out) if out.ndim == 0 else out

    def _height_at_point(self, x: float, y: float) -> float:
        """:meth:`height_at` of one point (m) in Python floats: ~1 us instead of ~30."""
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError("height_at: x and y must be finite")
        h, resolution = self.heights, self.resolution
        ny, nx = h.shape
        u = _node_float((x - self.x_min) / resolution, nx - 1.0, resolution)
        v = _node_float((y - self.y_min) / resolution, ny - 1.0, resolution)
        i0, j0 = math.floor(u), math.floor(v)  # min(floor, n - 2) as comparisons, cheaper
        i0, j0 = (nx - 2 if i0 > nx - 2 else i0), (ny - 2 if j0 > ny - 2 else j0)
        at = h.item  # four Python floats, cheaper than a 2x2 slice and tolist
        return _bilinear(
            at(j0, i0), at(j0, i0 + 1), at(j0 + 1, i0), at(j0 + 1, i0 + 1), u - i0, v - j0
        )


def _bilinear(h00: _Num, h01: _Num, h10: _Num, h11: _Num, fu: _Num, fv: _Num) -> _Num:
    """Bilinear interpolation between the heights of a cell's nodes (m), ``h[j, i]`` named
    ``h<j><i>``, at the fractions ``fu`` along x and ``fv`` along y; floats or arrays."""
    lower = h00 * (1.0 - fu) + h01 * fu
    upper = h10 * (1.0 - fu) + h11 * fu
    return lower * (1.0 - fv) + upper * fv


def _snap(u: np.ndarray, resolution: float) -> np.ndarray:
    """Grid coordinates ``u`` (in cells) rounded to the node when within COORD_TOL of it."""
    nearest = np.round(u)
    return np.where(np.abs(u - nearest) * resolution <= COORD_TOL, nearest, u)


def _node_float(u: float, last: float, resolution: float) -> float:
    """:func:`_snap` of ``np.clip(u, 0.0, last)`` for one float (``last`` >= 0): comparisons
    instead of ``min``/``max`` calls, and ``round`` half-to-even, as ``np.round``."""
    u = 0.0 if u < 0.0 else last if u > last else u
    nearest = float(round(u))
    return nearest if abs(u - nearest) * resolution <= COORD_TOL else u


def grid_xs() -> np.ndarray:
    """World x of the default grid's columns, m, shape (GRID_NX,), read-only."""
    return _grid()[0]


def grid_ys() -> np.ndarray:
    """World y of the default grid's rows, m, shape (GRID_NY,), read-only."""
    return _grid()[1]


def pad_mask() -> np.ndarray:
    """Boolean (GRID_NY, GRID_NX) mask of the start pad, |x| <= PAD_X and |y| <= PAD_Y."""
    return _grid()[2]


def course_window(start: float, end: float) -> np.ndarray:
    """Blend weight over the default grid's x nodes, shape (GRID_NX,): 0 up to ``start`` (m) and
    from ``end`` (m) on, rising and falling over PAD_BLEND in between.

    The product of two quintic smoothsteps, of ``(x - start) / PAD_BLEND`` and of
    ``(end - x) / PAD_BLEND``; each has a slope of at most ``BLEND_MAX_SLOPE`` (1/m), and the
    window C2 and in [0, 1].
    """
    xs = grid_xs()
    window = smootherstep((xs - start) / PAD_BLEND) * smootherstep((end - xs) / PAD_BLEND)
    window[(xs <= start + COORD_TOL) | (xs >= end - COORD_TOL)] = 0.0  # a node on an end is off
    return window


BLEND_MAX_SLOPE: Final[float] = 15.0 / 8.0 / PAD_BLEND  # 1/m, max slope of one course_window fade


def smootherstep(t: np.ndarray) -> np.ndarray:
    """Quintic smoothstep 6t^5 - 15t^4 + 10t^3 of t clipped to [0, 1]; max slope 15/8."""
    t = np.clip(t, 0.0, 1.0)
    return t * t * t * (t * (6.0 * t - 15.0) + 10.0)


@functools.cache
def _grid() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The default grid's coordinates and pad mask, computed once, read-only."""
    xs = GRID_X_MIN + GRID_RESOLUTION * np.arange(GRID_NX)
    ys = GRID_Y_MIN + GRID_RESOLUTION * np.arange(GRID_NY)
    dx = np.maximum(np.abs(xs) - PAD_X, 0.0)[np.newaxis, :]
    dy = np.maximum(np.abs(ys) - PAD_Y, 0.0)[:, np.newaxis]
    mask = (dx <= COORD_TOL) & (dy <= COORD_TOL)
    for array in (xs, ys, mask):
        array.setflags(write=False)
    return xs, ys, mask
