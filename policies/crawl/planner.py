"""Step planner of thesis ch. 4: gait sequence, stability-margin target and body-height limits.

Pure numpy on :mod:`bert_gym.kinematics` and :mod:`policies.crawl.equilibrium`; shared by the
walking controller (:mod:`policies.crawl.gait`) and the workspace analysis
(:mod:`policies.crawl.workspace`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from bert_gym import kinematics as kin
from bert_gym import robot as bert
from policies.crawl import equilibrium as ve
from policies.crawl.params import JOINT_MARGIN, KNEE_CLEARANCE, MARGIN_STEP, REACH_FRACTION

FR, FL, RL, RR = range(4)
GAIT_SEQUENCE: tuple[int, ...] = (RR, FR, RL, FL)  # §4.2: Rr - Fr - Rl - Fl
# Tab. 4.3: the support-triangle edge that decides the margin when a leg is lifted
CRITICAL_EDGE: dict[int, tuple[int, int]] = {RR: (RL, FR), FR: (RR, FL), RL: (RR, FL), FL: (RL, FR)}
_Z_STEP = 0.0005  # m, Alg. 3's search step for z_b,min
_Z_FIRST = 64  # heights searched first (3.2 cm), before the rest of the depth
_Z_DEPTH = 0.12  # m, how far below z_max Alg. 3 searches for z_b,min at most
_SECANT_START = 0.01  # m, the secant's second body x after the first, for Move CoG's x
_SECANT_ITERATIONS = 3  # secant steps of Move CoG's x (the margin is nearly linear in x)
_SECANT_FLAT = 1e-12  # m, margins this close at two body x leave the secant where it is
RANGE_END = 1e-9  # m, below the last margin of a range, so that it is included
_GAIT_CYCLES = 8  # gait cycles simulated for the periodic foot pattern (Fig. 4.22)
_CACHE_SIZE = 256  # strides and margins whose foot pattern is kept


def next_leg(current: int) -> int:
    """The leg after ``current`` in the gait sequence Rr-Fr-Rl-Fl (§4.2)."""
    return GAIT_SEQUENCE[(GAIT_SEQUENCE.index(current) + 1) % len(GAIT_SEQUENCE)]


_Point = tuple[float, float]


def _xy(point: np.ndarray) -> _Point:
    """The x and y (m) of a point as Python floats."""
    x, y = np.asarray(point, dtype=float)[:2].tolist()
    return x, y


def _line_distance(p: _Point, a: _Point, b: _Point) -> float:
    """Distance from ``p`` to the line through ``a`` and ``b`` (eq. 4.4 without sign)."""
    ex, ey = b[0] - a[0], b[1] - a[1]
    return abs(kin.cross(ex, ey, p[0] - a[0], p[1] - a[1])) / kin.length(ex, ey)


def _same_side(c1: _Point, c2: _Point, a: _Point, b: _Point) -> bool:
    """Alg. 2 ``SameSide``: true if ``c1`` and ``c2`` lie on the same side of line ``ab``."""
    ex, ey = b[0] - a[0], b[1] - a[1]
    cp1 = kin.cross(ex, ey, c1[0] - a[0], c1[1] - a[1])
    return cp1 * kin.cross(ex, ey, c2[0] - a[0], c2[1] - a[1]) >= 0.0


def triangle_margin(
    point: np.ndarray, edge: tuple[np.ndarray, np.ndarray], third: np.ndarray
) -> float:
    """Eq. 4.4 with Alg. 2: signed distance of ``point`` to the triangle edge ``edge``.

    ``edge`` is the pair of feet of Tab. 4.3 for the leg about to be lifted, ``third`` the
    remaining stance foot. The sign is +1 inside the triangle, -1 outside (Alg. 2).
    """
    return _triangle_margin(_xy(point), _xy(edge[0]), _xy(edge[1]), _xy(third))


def _triangle_margin(p: _Point, q1: _Point, q2: _Point, third: _Point) -> float:
    """:func:`triangle_margin` of float pairs, the edge ``q1 q2``."""
    inside = (
        _same_side(p, q1, q2, third)
        and _same_side(p, q2, q1, third)
        and _same_side(p, third, q1, q2)
    )
    return (1.0 if inside else -1.0) * _line_distance(p, q1, q2)


def _support_margin(cog: _Point, soles: list[_Point], lifted: int) -> float:
    """Eq. 4.4 with Alg. 2: margin of ``cog`` in the triangle left when ``lifted`` is up,
    measured to the edge of Tab. 4.3; soles in leg order, m (Move CoG's secant evaluates it)."""
    a, b = CRITICAL_EDGE[lifted]
    third = next(i for i in range(bert.N_LEGS) if i not in (lifted, a, b))
    return _triangle_margin(cog, soles[a], soles[b], soles[third])


def cog_of(
    pose: ve.Pose,
    feet: np.ndarray,
    anchor_psi: np.ndarray | None = None,
    robot: bert.Robot = bert.THESIS,
) -> tuple[np.ndarray, np.ndarray]:
    """Centre of gravity (3, m in F) and foot centres (4, 3) of ``robot`` with the trunk at
    ``pose`` and the feet anchored at ``feet``; with ``anchor_psi`` the feet roll as the legs
    move (§ rolling in :mod:`policies.crawl.equilibrium`)."""
    legs = _legs_at(pose, feet, anchor_psi, robot)
    return np.array(legs.cog), np.array(legs.feet)


def _legs_at(
    pose: ve.Pose, feet: np.ndarray, anchor_psi: np.ndarray | None, robot: bert.Robot = bert.THESIS
) -> ve.Placement:
    """``robot``'s legs at ``pose`` on ``feet`` (:func:`policies.crawl.equilibrium.placement`),
    every foot rolling when ``anchor_psi`` is given."""
    rolling = None if anchor_psi is None else np.ones(bert.N_LEGS, dtype=bool)
    return ve.placement(pose, feet, anchor_psi, rolling, 3, robot)


def shift_for_margin(
    feet: np.ndarray,
    lifted: int,
    x0: float,
    z: float,
    threshold: float,
    anchor_psi: np.ndarray | None = None,
    iterations: int = _SECANT_ITERATIONS,
    pitch: float = 0.0,
    roll: float = 0.0,
    robot: bert.Robot = bert.THESIS,
) -> tuple[float, float]:
    """Body x (m in F) that puts the CoG ``threshold`` m inside the support triangle (Move CoG,
    §4.4.4), by secant iterations on eq. 4.4; returns ``(x, margin reached)``. The CoG can only
    move along x (planar legs): the y of the feet fixes it sideways. The feet roll with the
    legs when ``anchor_psi`` is given (the margin moves by up to 4 mm otherwise). The trunk has
    the attitude ``roll``, ``pitch`` (rad); the CoG and the feet are ``robot``'s."""

    def margin(x: float) -> float:
        legs = _legs_at(ve.Pose(x, z, roll, pitch), feet, anchor_psi, robot)
        return _support_margin(legs.cog[:2], [f[:2] for f in legs.feet], lifted)

    xa, ma = x0, margin(x0)
    xb = x0 + _SECANT_START
    mb = margin(xb)
    for _ in range(iterations):
        if abs(mb - ma) < _SECANT_FLAT:
            break
        xc = xb + (threshold - mb) * (xb - xa) / (mb - ma)
        xa, ma, xb, mb = xb, mb, xc, margin(xc)
    return xb, mb


def foot_plane_pitch(feet: np.ndarray) -> float:
    """Pitch (rad, Tab. 2.1 signs: nose down is positive) of the least-squares plane through
    the foot centres ``feet`` (4, 3; m in F): the trunk pitch that keeps the legs as on level
    ground when the feet climb or descend (a slope, a step or a tile under some feet only)."""
    f = np.asarray(feet, dtype=float)
    a = np.column_stack([np.ones(len(f)), f[:, 0], f[:, 1]])
    coef = np.linalg.lstsq(a, f[:, 2], rcond=None)[0]
    return -math.atan(float(coef[1]))


@dataclass(frozen=True)
class HeightLimits:
    """Alg. 3: the band of body heights (m in F) where the planned CoG position is reachable
    (``z_max``: legs at ``reach_fraction`` of full extension at the largest shoulder-foot x
    distance, Fig. 4.19) without hitting a joint limit (``z_min``, Tab. 4.1 less a margin)."""

    z_max: float
    z_min: float

    @property
    def feasible(self) -> bool:
        return self.z_max > self.z_min

    @property
    def middle(self) -> float:
        """Where §4.4.4 puts the body: halfway between the limits."""
        return 0.5 * (self.z_max + self.z_min)


def joint_limits_hit(q: np.ndarray, margin: float) -> np.ndarray:
    """Whether joint angles ``(..., 8)`` violate Tab. 4.1 shrunk by ``margin`` rad (per pose)."""
    ql = np.asarray(q).reshape(q.shape[:-1] + (bert.N_LEGS, 2))
    knee = ql[..., 1] - ql[..., 0]
    hit = np.zeros(q.shape[:-1], dtype=bool)
    for i in range(bert.N_LEGS):
        lo, hi = bert.hip_range(i)
        hit |= (ql[..., i, 0] < lo + margin) | (ql[..., i, 0] > hi - margin)
        hit |= knee[..., i] < bert.KNEE_RANGE[0] + margin
        hit |= knee[..., i] > bert.KNEE_RANGE[1] - margin
    return hit


def knee_rise(
    q1: np.ndarray, foot_x: np.ndarray, foot_z: np.ndarray, rot: np.ndarray, l1: float
) -> np.ndarray:
    """Height (m, along gravity) of the knee above its foot centre: hip angle ``q1`` (rad),
    the foot centre ``(foot_x, foot_z)`` relative to the shoulder in B (m, Tab. 2.2), the trunk
    rotation ``rot`` (3, 3; B to F) and the thigh length ``l1`` (m). Alg. 3's band keeps it at
    least ``leg_radius - foot_radius + KNEE_CLEARANCE``: the thigh off the ground."""
    kx, kz = -l1 * np.sin(q1) - foot_x, -l1 * np.cos(q1) - foot_z
    return rot[2, 0] * kx + rot[2, 2] * kz


_HIP_LO = np.array([bert.hip_range(i)[0] for i in range(bert.N_LEGS)])
_HIP_HI = np.array([bert.hip_range(i)[1] for i in range(bert.N_LEGS)])


def body_height_limits(
    feet: np.ndarray,
    x: float,
    legs: tuple[int, ...] = tuple(range(bert.N_LEGS)),
    reach_fraction: float = REACH_FRACTION,
    joint_margin: float = JOINT_MARGIN,
    depth: float = _Z_DEPTH,
    pitch: float = 0.0,
    extra: tuple[tuple[int, np.ndarray], ...] = (),
    roll: float = 0.0,
    robot: bert.Robot = bert.THESIS,
) -> HeightLimits:
    """Alg. 3 ``BodyHeightLimits`` at body x ``x`` (m in F, trunk attitude ``roll``, ``pitch``
    rad) for the feet ``legs`` and the ``extra`` (leg, foot centre) pairs, e.g. where the swing
    leg will land (its planned landing point and depth).

    ``z_max = min_i (z_foot_i + sqrt((f L)^2 - SF_i^2))`` (the thesis writes ``SF_max`` for
    ``SF_max^2`` and takes the largest distance; with feet at different heights each leg has
    its own bound; with an attitude each leg's bound is the root of the same condition in its
    own plane, a quadratic in z); ``z_min`` is lowered from ``z_max`` in 0.5 mm steps while no
    joint limit is hit and every knee keeps ``KNEE_CLEARANCE`` above the ground under its foot
    (not in the thesis; it leaves the thesis' Bert's recorded walks as they were, while long
    legs on a low trunk would kneel, docs/thesis-notes.md), searching at most ``depth`` m.
    ``z_max == z_min`` means infeasible: error code 1. The legs, shoulders and knee signs
    (Tab. 2.3) are ``robot``'s; the joint limits are Tab. 4.1's (the mechanism's, the same for
    every robot).
    """
    c = kin.constants(robot)
    # m, the least height of a knee above its foot centre: the thigh's capsule keeps
    # KNEE_CLEARANCE above the ground under the foot (long legs, a low body, knee outside)
    knee_floor = robot.leg_radius - robot.foot_radius + KNEE_CLEARANCE
    feet = np.asarray(feet, dtype=float)
    ids = np.array(list(legs) + [leg for leg, _ in extra], dtype=int)
    points = np.vstack([feet[list(legs)]] + [np.asarray(pt, float)[None] for _, pt in extra])
    length = reach_fraction * (c.legs.l1 + c.legs.l2)
    rot = kin.trunk_rotation(roll, pitch)
    body_y = float(np.mean(feet[:, 1] - c.shoulders[:, 1]))
    # foot relative to its shoulder in B, affine in the body height z: a - z u
    a = (points - [x, body_y, 0.0]) @ rot - c.shoulders[ids]
    u = rot[2, [0, 2]]  # R^T e_z, its x and z components in B
    ax, az = a[:, 0], a[:, 2]
    qa = u @ u
    qb = ax * u[0] + az * u[1]
    disc = qb * qb - qa * (ax * ax + az * az - length**2)
    if np.any(disc <= 0.0):  # some foot is out of reach at any height
        z = float(np.max(points[:, 2]))
        return HeightLimits(z, z)
    z_max = float(np.min((qb + np.sqrt(disc)) / qa))
    steps = np.arange(int(depth / _Z_STEP) + 1)
    m = joint_margin
    for chunk in (steps[:_Z_FIRST], steps[_Z_FIRST:]):  # most bands close within a few cm
        zs = z_max - _Z_STEP * chunk
        bx = ax[None, :] - zs[:, None] * u[0]
        bz = az[None, :] - zs[:, None] * u[1]
        q = kin.leg_ik(bx, bz, c.knee_signs[ids][None, :], robot)
        q1, knee = q[..., 0], q[..., 1] - q[..., 0]
        hit = (q1 < _HIP_LO[ids] + m) | (q1 > _HIP_HI[ids] - m)
        hit |= (knee < bert.KNEE_RANGE[0] + m) | (knee > bert.KNEE_RANGE[1] - m)
        hit |= knee_rise(q1, bx, bz, rot, c.legs.l1) < knee_floor
        hit = hit.any(axis=1)
        if hit.any():
            return HeightLimits(z_max, float(zs[int(np.argmax(hit))]))
    return HeightLimits(z_max, float(z_max - _Z_STEP * steps[-1]))


@dataclass(frozen=True)
class MovePlan:
    """Move CoG's target (§4.4.4): body ``x``, ``z`` (m in F), ``roll`` and ``pitch`` (rad),
    the margin planned there (eq. 4.4, m), Alg. 3's band and the swing's landing x (m in F)."""

    x: float
    z: float
    roll: float
    pitch: float
    margin: float
    limits: HeightLimits
    landing_x: float


def plan_move(
    feet: np.ndarray,
    psi: np.ndarray,
    leg: int,
    x0: float,
    z0: float,
    threshold: float,
    attitude: tuple[float, float],
    landing: Callable[[float, float], np.ndarray],
    reach_fraction: float = REACH_FRACTION,
    joint_margin: float = JOINT_MARGIN,
    height_fraction: float = 0.0,
    robot: bert.Robot = bert.THESIS,
) -> MovePlan | None:
    """Move CoG target for lifting ``leg`` with margin ``threshold`` (eq. 4.4, Alg. 3) with the
    trunk at ``attitude`` (roll, pitch; rad); ``landing(x, pitch)`` is where the swing will land
    (foot centre (3,) in F) with the body at ``x``: Alg. 3's band must hold the foot there too.
    The body height is ``height_fraction`` of the half band above the band's middle (§4.4.4
    puts it at the middle of Alg. 3's band, ``height_fraction`` 0, exactly as the thesis; 1
    would be ``z_max``, -1 ``z_min``). None when the band is closed (z_max == z_min, error
    code 1 unless a re-plan exists) or the height is outside the band after the x shift. The
    kinematics and statics are ``robot``'s."""
    roll, pitch = attitude

    def band(x: float) -> HeightLimits:
        return body_height_limits(
            feet,
            x,
            reach_fraction=reach_fraction,
            joint_margin=joint_margin,
            pitch=pitch,
            extra=((leg, landing(x, pitch)),),
            roll=roll,
            robot=robot,
        )

    x, _ = shift_for_margin(feet, leg, x0, z0, threshold, psi, pitch=pitch, roll=roll, robot=robot)
    limits = band(x)
    if not limits.feasible:
        return None
    z = limits.middle
    if height_fraction != 0.0:  # 0: the middle exactly, as the thesis (bit for bit)
        z += height_fraction * 0.5 * (limits.z_max - limits.z_min)
    x, margin = shift_for_margin(
        feet, leg, x, z, threshold, psi, pitch=pitch, roll=roll, robot=robot
    )
    limits = band(x)  # the secant moved x a little: the height must still be inside the band
    if not limits.z_min <= z <= limits.z_max:
        return None
    return MovePlan(x, z, roll, pitch, margin, limits, float(landing(x, pitch)[0]))


@dataclass(frozen=True)
class PlannedStep:
    """One step of :func:`simulate_gait`: the leg, the body x (m) and height (m) it was taken
    at, the margin planned (m), Alg. 3's band, and where the foot landed relative to its
    shoulder (m)."""

    leg: int
    body_x: float
    body_z: float
    margin: float
    limits: HeightLimits
    landing_offset: float


def simulate_gait(
    step_length: float,
    sm_threshold: float,
    body_height: float | None = None,
    cycles: int = _GAIT_CYCLES,
    reach_fraction: float = REACH_FRACTION,
    joint_margin: float = JOINT_MARGIN,
    robot: bert.Robot = bert.THESIS,
) -> list[PlannedStep] | None:
    """The gait on flat ground from the kinematics and joint limits alone: every step moves its
    foot ``step_length`` m forward, each Move CoG reaches ``sm_threshold`` (eq. 4.4) at the
    height Alg. 3 allows (the middle of its band, or ``body_height`` if given and inside the
    band). Returns the steps, or None as soon as one is infeasible (error code 1, or a foot
    landing beyond the joint limits). Starts from the rectangular stance under the shoulders,
    ``NOMINAL_SHOULDER_HEIGHT`` above the foot centres (the env's reset). ``robot``'s kinematics
    and statics.
    """
    c = kin.constants(robot)
    feet = c.shoulders.copy()
    feet[:, 2] = c.foot_radius
    x, z = 0.0, bert.NOMINAL_SHOULDER_HEIGHT + c.foot_radius
    leg = FL
    steps: list[PlannedStep] = []
    for _ in range(cycles * bert.N_LEGS):
        leg = next_leg(leg)
        x, _ = shift_for_margin(feet, leg, x, z, sm_threshold, robot=robot)
        limits = body_height_limits(
            feet, x, reach_fraction=reach_fraction, joint_margin=joint_margin, robot=robot
        )
        if not limits.feasible:
            return None
        if body_height is None:
            z = limits.middle
        elif limits.z_min <= body_height <= limits.z_max:
            z = body_height
        else:
            return None
        x, margin = shift_for_margin(feet, leg, x, z, sm_threshold, robot=robot)
        feet[leg, 0] += step_length
        q, _, _, reachable = ve.place_legs(ve.Pose(x, z), feet, robot=robot)
        if not reachable or joint_limits_hit(q[None], joint_margin)[0]:
            return None
        offset = feet[leg, 0] - (x + c.shoulders[leg, 0])
        steps.append(PlannedStep(leg, x, z, margin, limits, float(offset)))
    return steps


@lru_cache(maxsize=_CACHE_SIZE)
def landing_offsets(
    step_length: float,
    sm_threshold: float,
    reach_fraction: float,
    joint_margin: float,
    robot: bert.Robot = bert.THESIS,
) -> tuple[float, ...]:
    """Where each foot lands relative to its shoulder in the periodic gait of
    :func:`simulate_gait` (m, leg order). Landing there rather than ``step_length`` ahead of
    the lift-off point keeps the stance on the periodic pattern: landing errors do not add
    up from step to step (the thesis' rule of Fig. 4.22 with one S per leg). Cached on every
    argument, ``robot`` among them.

    Raises ``ValueError`` when the gait is infeasible for these parameters.
    """
    steps = simulate_gait(
        step_length,
        sm_threshold,
        cycles=_GAIT_CYCLES,
        reach_fraction=reach_fraction,
        joint_margin=joint_margin,
        robot=robot,
    )
    if steps is None:
        raise ValueError(
            f"no periodic gait with step_length {step_length} m and sm_threshold "
            f"{sm_threshold} m within Bert's joint limits (see python -m policies.crawl.workspace)"
            + ("" if robot is bert.THESIS else " for this robot")
        )
    last = {s.leg: s.landing_offset for s in steps[-bert.N_LEGS :]}
    return tuple(last[i] for i in range(bert.N_LEGS))


@lru_cache(maxsize=_CACHE_SIZE)
def feasible_landing_offsets(
    step_length: float,
    sm_threshold: float,
    sm_min: float,
    reach_fraction: float,
    joint_margin: float,
    robot: bert.Robot = bert.THESIS,
) -> tuple[tuple[float, ...], float]:
    """:func:`landing_offsets` for the largest margin from ``sm_threshold`` down to ``sm_min``
    (steps of ``MARGIN_STEP``) whose periodic gait exists; returns the offsets and that margin
    (m). Raises ``ValueError`` when even ``sm_min`` has none. Cached (the answer is immutable):
    a controller asks at construction and whenever its stride changes, and each miss simulates
    the gait for every margin it tries (~0.1 s). Keyed on ``robot`` too (its legs, masses and
    knees decide the pattern)."""
    levels = np.arange(sm_threshold, sm_min - RANGE_END, -MARGIN_STEP)
    for level in [*levels, sm_min]:
        try:
            offsets = landing_offsets(
                step_length, round(float(level), 6), reach_fraction, joint_margin, robot
            )
        except ValueError:
            continue
        return offsets, float(level)
    raise ValueError(
        f"no periodic gait with step_length {step_length} m for any margin in "
        f"[{sm_min}, {sm_threshold}] m within Bert's joint limits "
        "(python -m policies.crawl.workspace)" + ("" if robot is bert.THESIS else " for this robot")
    )
