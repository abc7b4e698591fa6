"""Geometry in the ground plane and the stability margin of thesis Def. 4.3, in Python floats.

The support polygon's arithmetic, shared by the environment (``info["stability_margin"]``, the
true margin of the feet in contact, every step) and the thesis controller (its planner's eq. 4.4
and Alg. 2 are built on :func:`cross` and :func:`length`; :mod:`bert_gym.kinematics` re-exports
both and :func:`stability_margin`). Nothing here reads MuJoCo data; numpy only for the arrays
the vectorised front end takes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple, TypeVar

import numpy as np

_Num = TypeVar("_Num", float, np.ndarray)  # a formula written once for floats and for arrays
_Point = tuple[float, float]


# --- planar vectors ------------------------------------------------------------------------
def cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z component of the cross product of planar vectors ``a``, ``b`` (..., 2)."""
    return cross(a[..., 0], a[..., 1], b[..., 0], b[..., 1])


def cross(ax: _Num, ay: _Num, bx: _Num, by: _Num) -> _Num:
    """:func:`cross2` of ``(ax, ay)`` and ``(bx, by)``, floats or arrays."""
    return ax * by - ay * bx


def length(dx: _Num, dy: _Num) -> _Num:
    """Euclidean length of ``(dx, dy)``, m, floats or arrays (as ``np.linalg.norm``, bit for bit;
    ``x ** 0.5`` is not sqrt for floats)."""
    square = dx * dx + dy * dy
    return math.sqrt(square) if isinstance(square, float) else np.sqrt(square)


# --- stability margin (thesis Def. 4.3; eq. 4.4 and Alg. 2 live in the planner) -------------
def _convex_hull(points: list[list[float]]) -> list[_Point]:
    """Counter-clockwise convex hull of a few 2-D points ``[x, y]`` (monotone chain), from the
    lowest ``(x, y)``."""
    pts = sorted({(float(x), float(y)) for x, y in points})
    return pts if len(pts) <= 2 else _chain(pts)[:-1] + _chain(pts[::-1])[:-1]


def _chain(pts: list[_Point]) -> list[_Point]:
    """One half of :func:`_convex_hull`: the left turns through ``pts`` in their order."""
    out: list[_Point] = []
    for p in pts:
        while len(out) >= 2 and _turn(out[-2], out[-1], p) <= 0:
            out.pop()
        out.append(p)
    return out


def _convex_in_order(pts: list[list[float]]) -> bool:
    """Whether 3 or 4 points ``[x, y]`` turn left at every corner in their order (the feet in
    leg order, as they stand) by far more than rounding: the cross product of the two edges
    at least 1e-8 of their squared lengths, where rounding errs by 1e-15 of them. Then every
    three points are consecutive corners, each :func:`_turn` of :func:`_convex_hull` has its
    exact sign and its hull is ``pts``, the same cycle."""
    (ax, ay), (bx, by) = pts[-2], pts[-1]
    fx, fy = bx - ax, by - ay
    for cx, cy in pts:
        ex, ey = cx - bx, cy - by
        if not cross(fx, fy, ex, ey) > 1e-8 * (fx * fx + fy * fy + ex * ex + ey * ey):
            return False  # (NaN too)
        bx, by, fx, fy = cx, cy, ex, ey
    return True


def _turn(a: _Point, b: _Point, c: _Point) -> float:
    """:func:`cross2` of ``b - a`` and ``c - a``: > 0 for a left turn at ``b``."""
    return cross(b[0] - a[0], b[1] - a[1], c[0] - a[0], c[1] - a[1])


def _segment_distance(p: _Point, a: _Point, b: _Point) -> float:
    """Distance (m) from ``p`` to the segment ``ab``, all float pairs."""
    ex, ey = b[0] - a[0], b[1] - a[1]
    t = ((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / max(ex * ex + ey * ey, 1e-300)
    t = min(max(t, 0.0), 1.0)
    return length(p[0] - (a[0] + t * ex), p[1] - (a[1] + t * ey))


def stability_margin(cog_xy: np.ndarray, support_xy: np.ndarray) -> float:
    """Stability margin, thesis Def. 4.3 (m): signed shortest distance from the CoG projection to
    the boundary of the support polygon (the convex hull of ``support_xy``), positive inside.

    With fewer than three support points the polygon has no interior and the margin is minus
    the distance to it (``-inf`` with no support at all). Computed in Python floats
    (:func:`support_margin`): a few points, and the env asks every step.
    """
    px, py = np.asarray(cog_xy, dtype=float)[:2].tolist()
    support = np.asarray(support_xy, dtype=float)
    return support_margin(px, py, support.reshape(-1, support.shape[-1])[:, :2].tolist())


def support_margin(px: float, py: float, pts: list[list[float]]) -> float:
    """:func:`stability_margin` (m) of the CoG projection ``(px, py)`` and the support points
    ``[[x, y], ...]`` (m), all Python floats: the one implementation of Def. 4.3. Three or four
    points convex in their order (:func:`_convex_in_order`) are their own hull."""
    if not pts:
        return -math.inf
    if 3 <= len(pts) <= 4 and _convex_in_order(pts):
        margin = _polygon_margin(px, py, pts)
        if margin != 0.0:  # (a zero's sign follows the order of the edges: the hull's, below)
            return margin
    hull = _convex_hull(pts)
    if len(hull) == 1:
        return -length(px - hull[0][0], py - hull[0][1])
    if len(hull) == 2:
        return -_segment_distance((px, py), hull[0], hull[1])
    return _polygon_margin(px, py, hull)


def _polygon_margin(px: float, py: float, ring: Sequence[Sequence[float]]) -> float:
    """Def. 4.3 for the convex polygon of the corners ``ring`` (>= 3, counter-clockwise): the
    distance (m) from ``(px, py)`` to the nearest edge inside, minus the distance outside."""
    signed, inside = [], True  # distances from each edge's line, > 0 left of the ccw edge
    ax, ay = ring[0]
    for bx, by in [*ring[1:], ring[0]]:
        ex, ey = bx - ax, by - ay
        s = cross(ex, ey, px - ax, py - ay) / length(ex, ey)
        signed.append(s)
        inside = inside and s >= 0.0  # (NaN: outside)
        ax, ay = bx, by
    if inside:
        return min(signed)
    edges = zip(ring, [*ring[1:], ring[0]], strict=True)
    return -min(_segment_distance((px, py), a, b) for a, b in edges)


# --- support polygon (thesis eqs. 2.1-2.6) -------------------------------------------------
class SupportQuadrilateral(NamedTuple):
    """Support-polygon parameters of thesis §2.2 for feet projections Fr, Fl, Rl, Rr.

    ``origin`` is W, the intersection of the diagonals Fr-Rl and Fl-Rr (m, ``(2,)``);
    ``p`` the distances from W to each foot (eq. 2.3); ``d`` the side lengths
    ``d1 = |Fr Fl|, d2 = |Fl Rl|, d3 = |Rl Rr|, d4 = |Rr Fr|`` (eq. 2.1); ``gamma`` the
    directions of the rays W->Fr and W->Fl from +x (rad, eq. 2.4; see docs/thesis-notes.md for
    the sign convention); ``alpha`` the angles at W opposite each side (eq. 2.1).
    """

    origin: np.ndarray
    p: np.ndarray
    d: np.ndarray
    gamma: np.ndarray
    alpha: np.ndarray


def diagonal_intersection(feet_xy: np.ndarray) -> np.ndarray:
    """Intersection W of the diagonals Fr-Rl and Fl-Rr, ``(2,)`` m (thesis §2.1-2.2).

    Raises ``ValueError`` when the diagonals are parallel (degenerate quadrilateral).
    """
    f = np.asarray(feet_xy, dtype=float)[:, :2].tolist()
    return np.array(diagonal_intersection_values(f))


def diagonal_intersection_values(f: list[list[float]]) -> tuple[float, float]:
    """:func:`diagonal_intersection` of four ``[x, y, ...]`` float sequences, as ``(x, y)`` (m)."""
    a, b, c, d = f  # indexed: star-unpacking four points costs 0.4 us
    x0, y0, x1, y1, x2, y2, x3, y3 = a[0], a[1], b[0], b[1], c[0], c[1], d[0], d[1]
    ux, uy = x2 - x0, y2 - y0  # Fr -> Rl
    vx, vy = x3 - x1, y3 - y1  # Fl -> Rr
    det = ux * (-vy) - uy * (-vx)
    if abs(det) < 1e-12:
        raise ValueError("support quadrilateral is degenerate: its diagonals are parallel")
    rx, ry = x1 - x0, y1 - y0
    s = (rx * (-vy) - ry * (-vx)) / det
    return x0 + s * ux, y0 + s * uy


def side_lengths(feet_xy: np.ndarray) -> np.ndarray:
    """Side lengths ``[d1, d2, d3, d4]`` (m) of the feet quadrilateral Fr-Fl-Rl-Rr (eq. 2.1)."""
    f = np.asarray(feet_xy, dtype=float)[..., :2]
    e = np.roll(f, -1, axis=-2) - f
    return length(e[..., 0], e[..., 1])


def _angle(u: np.ndarray, v: np.ndarray) -> float:
    """Angle between two vectors, eq. 2.2."""
    return float(np.arccos(np.clip(u @ v / (np.linalg.norm(u) * np.linalg.norm(v)), -1.0, 1.0)))


def support_quadrilateral(feet_xy: np.ndarray) -> SupportQuadrilateral:
    """Parameters of the support quadrilateral, eqs. 2.1-2.3 (law of sines around W)."""
    f = np.asarray(feet_xy, dtype=float)[:, :2]
    w = diagonal_intersection(f)
    d = side_lengths(f)
    rays = f - w
    alpha = np.array([_angle(rays[i], rays[(i + 1) % 4]) for i in range(4)])
    p = np.empty(4)
    for i in range(4):  # eq. 2.3: p_i = d_i sin(beta) / sin(alpha_i), beta at foot i+1
        j = (i + 1) % 4
        beta = _angle(f[i] - f[j], w - f[j])
        p[i] = d[i] * np.sin(beta) / np.sin(alpha[i])
    gamma = np.arctan2(rays[:2, 1], rays[:2, 0])
    return SupportQuadrilateral(w, p, d, gamma, alpha)


def quadrilateral_feet(origin: np.ndarray, gamma: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Feet projections ``(4, 2)`` from W, the diagonal directions and distances (eq. 2.4).

    Fr lies at angle ``gamma[0]``, Rl opposite it at ``gamma[0] + pi``; Fl at ``gamma[1]``, Rr
    opposite at ``gamma[1] + pi`` (the thesis' ``R_z(pi + gamma_2)`` with its sign made
    consistent, see docs/thesis-notes.md).
    """
    ang = np.array([gamma[0], gamma[1], gamma[0] + np.pi, gamma[1] + np.pi])
    return np.asarray(origin, dtype=float) + np.asarray(p)[:, None] * np.stack(
        [np.cos(ang), np.sin(ang)], axis=-1
    )
