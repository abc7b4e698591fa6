"""Virtual equilibrium (thesis ch. 3): the motor angles that make a desired pose a static
equilibrium of Bert under gravity with its springs.

Both frameworks of the thesis are solved by one routine:

* **Three-Contact-Points** (§3.2, eqs. 3.2-3.11): three feet on the ground, task coordinates
  ``z_h = [x_b, z_b, roll, pitch, d_j, d_k]`` (Tab. 3.1);
* **Four-Contact-Points** (§3.3, eqs. 3.12-3.15): four feet, ``z_a = [x_b, z_b, roll, pitch,
  d2, d3, d4]`` plus the load coordinate ``a_i`` of the selected leg (eq. 3.14).

The thesis eliminates the Lagrange multipliers (the contact forces) through ``Phi_qz`` and picks
the side lengths ``d`` as coordinates so that the internal forces along them do no work, "to
reduce the internal tension between the legs" (§3.1). We solve the same statics in the forces
directly: the ground forces ``lambda`` must balance gravity on the whole robot (three force and
three moment equations, eq. 3.3) and, with four contacts, satisfy eq. 3.14 for ``a_i``; of all
such forces we take the one with the smallest tangential components (no internal tension).
Then eq. 3.2 gives the joint torques, ``tau = -J^T lambda + dU_g/dq``, and Assumption 1 gives
``theta = q + K^-1 tau`` (eq. 3.9). For a rectangle of feet on level ground this equals the
thesis' reading with full rank (docs/thesis-notes.md, "4CP rank").

Two corrections the thesis did not need and a real SEA robot does (the planning probe of this
model; each costs 1-1.6 mm of foot placement otherwise): the feet are spheres that *roll* as
the shank turns, so the foot centre moves by ``r`` times the change of the shank's angle; and
the servo holds its motor angle only up to its own compliance, so it is commanded
``theta + tau / kp``.

Everything is computed in Python floats on the float paths of :mod:`bert_gym.kinematics` (a
tick's equilibrium costs a few tens of us; numpy only at the interface); nothing here reads
MuJoCo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from itertools import chain
from typing import NamedTuple

import numpy as np

from bert_gym import kinematics as kin
from bert_gym import robot as bert

_TANGENTIAL_WEIGHT = 1.0  # cost of tangential force components (x, y)
_NORMAL_WEIGHT = 1e-6  # tiny cost on normal components: keeps the KKT system regular

_Floats = tuple[float, ...]
_Feet = tuple[tuple[float, ...], ...] | list[tuple[float, ...]]


class Statics(NamedTuple):
    """What the virtual equilibrium reads of a robot (:func:`statics`): its weight ``M g`` (N),
    foot radius (m), the mean of its shoulders' y (m in B), each leg's shoulder ``x, y, z`` (m
    in B) with its knee sign (Tab. 2.3) and the legs' reach ``l1 + l2`` (m)."""

    weight: float
    foot_radius: float
    shoulder_y_mean: float
    legs: tuple[tuple[float, float, float, float], ...]
    reach: float

    @classmethod
    def of(cls, robot: bert.Robot) -> Statics:
        """The statics of ``robot``."""
        shoulders = np.array(robot.shoulder_positions)
        legs = tuple(
            (*xyz, float(sign))
            for xyz, sign in zip(shoulders.tolist(), robot.knee_signs, strict=True)
        )
        return cls(
            robot.total_mass * bert.GRAVITY,
            robot.foot_radius,
            float(np.mean(shoulders[:, 1])),
            legs,
            robot.thigh_length + robot.shank_length,
        )


_NOMINAL = Statics.of(bert.THESIS)
_statics_of = lru_cache(maxsize=64)(Statics.of)


def statics(robot: bert.Robot = bert.THESIS) -> Statics:
    """:class:`Statics` of ``robot``: the nominal robot's at no cost, any other's computed once."""
    return _NOMINAL if robot is bert.THESIS else _statics_of(robot)


_WEIGHT = _NOMINAL.weight
_R = _NOMINAL.foot_radius

# Status codes of a solution
OK = 0
SINGULAR = 1  # the contact-force system has no unique solution (e.g. collinear feet)
UNREACHABLE = 2  # a foot lies beyond the leg's reach (feasibility condition 1, §4.3)
NEGATIVE_LOAD = 3  # the equilibrium needs a foot to pull on the ground (unilateral contact)


@dataclass(frozen=True)
class Pose:
    """Desired trunk pose in the controller's ground frame F (m, rad; thesis ``x`` of §2.1).

    F is fixed to the ground between re-estimations: z along gravity, x along the trunk's
    heading. ``x`` and ``z`` are the body frame B's position; B's y follows from the feet.
    """

    x: float
    z: float
    roll: float = 0.0
    pitch: float = 0.0

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.z, self.roll, self.pitch])


@dataclass
class Solution:
    """A virtual equilibrium: joint angles ``q`` (8, rad) of the desired pose, motor angles
    ``theta`` (8, rad, eq. 3.9), servo commands (8, rad: ``theta + tau / kp`` for the rotor
    model), spring torques ``tau`` (8, Nm), ground forces ``forces`` (4, 3; N in F, zero for
    lifted legs), foot centres ``feet`` (4, 3; m in F, after rolling), centre of gravity
    ``cog`` (3, m in F), B's position ``body`` (3, m in F) and a ``status`` code."""

    q: np.ndarray
    theta: np.ndarray
    command: np.ndarray
    tau: np.ndarray
    forces: np.ndarray
    feet: np.ndarray
    cog: np.ndarray
    body: np.ndarray
    status: int

    @property
    def ok(self) -> bool:
        return self.status == OK


def load_coordinate(normal_forces: np.ndarray, leg: int) -> float:
    """Eq. 3.14: ``a_i = (3 lambda_i - sum_{j != i} lambda_j) / sum_j lambda_j``."""
    n = np.asarray(normal_forces, dtype=float)
    total = float(n.sum())
    return float((4.0 * n[leg] - total) / total)


def even_share(
    pose: Pose,
    feet: np.ndarray,
    anchor_psi: np.ndarray,
    leg: int,
    servo_kp: float | None = bert.SERVO_KP,
    robot: bert.Robot = bert.THESIS,
) -> float:
    """The load coordinate (eq. 3.14) of ``leg`` in the most even distribution of the four
    feet's normal forces at ``pose``: eq. 3.15 with no leg's ``a`` prescribed."""
    even = solve(
        pose, feet, np.ones(bert.N_LEGS, dtype=bool), anchor_psi, None, 0.0, servo_kp, robot
    )
    return load_coordinate(even.forces[:, 2], leg)


def rolled_feet(
    anchors: np.ndarray,
    anchor_psi: np.ndarray,
    q: np.ndarray,
    pitch: float,
    robot: bert.Robot = bert.THESIS,
) -> np.ndarray:
    """Foot centres after rolling: a sphere rolling without slip moves its centre by ``r`` times
    the change of its absolute angle about y, ``psi = q2 + pitch`` (``anchors`` are the centres
    at shank angles ``anchor_psi``; ``r`` the foot radius of ``robot``)."""
    r = statics(robot).foot_radius
    out = np.array(anchors, dtype=float)
    psi0, q2 = np.asarray(anchor_psi).tolist(), np.asarray(q, dtype=float)[1::2].tolist()
    out[:, 0] = [
        _rolled_x(f[0], a, b, pitch, r) for f, a, b in zip(out.tolist(), psi0, q2, strict=True)
    ]
    return out


def _rolled_x(x: float, anchor_psi: float, q2: float, pitch: float, r: float = _R) -> float:
    """:func:`rolled_feet` of one foot: the x of its centre (m) at shank angle ``q2`` (rad), foot
    radius ``r`` (m)."""
    return x + r * (q2 + pitch - anchor_psi)


class Placement(NamedTuple):
    """Where the legs are for a trunk pose and foot centres (:func:`placement`): joint angles
    ``q`` (8, rad), B's position ``body`` (3, m in F), the foot centres used ``feet`` (4 x 3,
    after rolling), whether every foot is within reach, the centre of gravity ``cog`` (3, m in
    F) and the sines and cosines of ``q`` (:func:`bert_gym.kinematics.leg_trig_values`).
    Python floats."""

    q: tuple[float, ...]
    body: tuple[float, float, float]
    feet: tuple[tuple[float, ...], ...]
    reachable: bool
    cog: tuple[float, float, float]
    trig: tuple[tuple[float, ...], ...]


def place_legs(
    pose: Pose,
    feet: np.ndarray,
    anchor_psi: np.ndarray | None = None,
    rolling: np.ndarray | None = None,
    iterations: int = 3,
    robot: bert.Robot = bert.THESIS,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """Joint angles that put the foot centres at ``feet`` (4, 3; F) with the trunk at ``pose``.

    Returns ``q`` (8), B's position (3), the foot centres used (after rolling for the legs in
    ``rolling``) and whether every foot was within reach. B's y is the least-squares fit of
    the planar legs to the feet's y (the legs have no lateral joint, §2.1). Each leg is solved
    in closed form (eqs. 2.7-2.15); the rolling correction is a fixed point of a few
    iterations (its gain, r / leg length, is below 0.1). Computed by :func:`placement`, on
    ``robot``'s legs, shoulders, knees and feet.
    """
    p = placement(pose, feet, anchor_psi, rolling, iterations, robot)
    return np.array(p.q), np.array(p.body), np.array(p.feet), p.reachable


def placement(
    pose: Pose,
    feet: np.ndarray,
    anchor_psi: np.ndarray | None = None,
    rolling: np.ndarray | None = None,
    iterations: int = 3,
    robot: bert.Robot = bert.THESIS,
) -> Placement:
    """:func:`place_legs` and the centre of gravity there, in Python floats. The last few
    results are kept (they are pure functions of the arguments, ``robot`` among them): in Stance
    and Unload the pose and the map stay as they are from tick to tick."""
    return _placement(
        (pose.x, pose.z, pose.roll, pose.pitch),
        tuple(map(tuple, np.asarray(feet, dtype=float).tolist())),
        (0.0,) * bert.N_LEGS if anchor_psi is None else tuple(np.asarray(anchor_psi).tolist()),
        (False,) * bert.N_LEGS if rolling is None else _bools(rolling),
        iterations,
        None if robot is bert.THESIS else robot,  # hashing None is cheaper (every tick)
    )


def _bools(flags: np.ndarray | tuple[bool, ...]) -> tuple[bool, ...]:
    """Leg flags as a tuple of bools (the cache key of :func:`_placement`)."""
    return flags if isinstance(flags, tuple) else tuple(np.asarray(flags, dtype=bool).tolist())


@lru_cache(maxsize=16)
def _placement(
    pose: tuple[float, float, float, float],
    feet: _Feet,
    anchor_psi: _Floats,
    rolling: tuple[bool, ...],
    iterations: int,
    robot: bert.Robot | None,
) -> Placement:
    """:func:`placement` of hashable arguments: pose ``(x, z, roll, pitch)``, the feet as
    tuples, the anchors' shank angles, the rolling legs' flags, the robot (None: the thesis')."""
    if robot is None:
        robot = bert.THESIS
    c = statics(robot)
    r = c.foot_radius
    x_b, z_b, roll, pitch = pose
    rows = kin.trunk_rotation_rows(roll, pitch)
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rows
    n = bert.N_LEGS
    # B's y, the least-squares fit of the planar legs (feet in B with the shoulders' y) to the
    # feet's y, is linear in the feet: the fit at their centroid. Rolling moves feet along x.
    y_mean, dz_mean = sum(f[1] for f in feet) / n, sum(f[2] for f in feet) / n - z_b
    xs = [f[0] for f in feet]
    by = 0.0
    q: list[float] = []
    rel: list[tuple[float, float]] = []
    ik = kin.leg_ik_value
    for it in range(iterations if any(rolling) else 1):
        if it > 0:  # roll the stance feet with the shank angles of the last solution
            xs = [
                _rolled_x(f[0], a, q2, pitch, r) if rolls else f[0]
                for f, a, q2, rolls in zip(feet, anchor_psi, q[1::2], rolling, strict=True)
            ]
        dx, dy = sum(xs) / n - x_b, y_mean - by
        rx, rz = dx * r00 + dy * r10 + dz_mean * r20, dx * r02 + dy * r12 + dz_mean * r22
        by = y_mean - (r10 * rx + r11 * c.shoulder_y_mean + r12 * rz)
        rel, q = [], []  # each foot relative to its shoulder in B, then eqs. 2.7-2.15
        for x, (_, y, z), (sx, _, sz, sign) in zip(xs, feet, c.legs, strict=True):
            dx, dy, dz = x - x_b, y - by, z - z_b
            rx, rz = dx * r00 + dy * r10 + dz * r20 - sx, dx * r02 + dy * r12 + dz * r22 - sz
            rel.append((rx, rz))
            q += ik(rx, rz, sign, robot)
    trig = tuple(kin.leg_trig_values(q))
    mx, my, mz = kin.center_of_mass_values(trig, robot)  # in B, to F
    cog = (
        x_b + r00 * mx + r01 * my + r02 * mz,
        by + r10 * mx + r11 * my + r12 * mz,
        z_b + r20 * mx + r21 * my + r22 * mz,
    )
    reach = c.reach
    reachable = all(math.hypot(x, z) < reach for x, z in rel)
    target = tuple((x, f[1], f[2]) for x, f in zip(xs, feet, strict=True))
    return Placement(tuple(q), (x_b, by, z_b), target, reachable, cog, trig)


def contact_forces(
    soles: np.ndarray,
    cog: np.ndarray,
    selected: int | None = None,
    a: float = 0.0,
    robot: bert.Robot = bert.THESIS,
) -> tuple[np.ndarray, bool]:
    """Ground forces (n, 3) at ``soles`` (n, 3) that hold the robot's weight at ``cog``.

    Force and moment balance on the whole robot (6 equations) and, when ``selected`` is the
    index (into ``soles``) of the controlled leg, eq. 3.15's load row
    ``a sum(lambda) - (3 lambda_i - sum_{j != i} lambda_j) = 0``; among the solutions, the
    smallest tangential forces (no internal tension, §3.1): minimise ``f^T W f`` subject to
    ``A f = b``, i.e. ``f = W^-1 A^T (A W^-1 A^T)^-1 b``. Returns the forces and whether the
    system was regular (``A`` of full row rank). The weight is ``robot``'s. Computed in Python
    floats (:func:`contact_force_values`).
    """
    soles_l = np.asarray(soles, dtype=float).reshape(-1, 3).tolist()
    cog_l = np.asarray(cog, dtype=float).tolist()
    forces, regular = contact_force_values(soles_l, cog_l, selected, a, statics(robot).weight)
    return np.array(forces).reshape(len(soles_l), 3), regular


def contact_force_values(
    soles: list[list[float]],
    cog: list[float],
    selected: int | None = None,
    a: float = 0.0,
    weight: float = _WEIGHT,
) -> tuple[list[list[float]], bool]:
    """:func:`contact_forces` of Python floats (the robot's ``weight`` in N), through the KKT
    system ``G mu = b`` with the Gram matrix ``G = A W^-1 A^T`` in closed form. The rows of
    ``A``: the force sums (x, y, z), the moments about the CoG (arm x f, arms ``soles - cog``)
    and the load row ``c``. The force sums fix their multipliers given the others, which leaves
    the Schur complement ``S``: the moment and load rows with the arms and ``c`` taken about
    their means over the feet (4x4; 3x3 without the load row). ``G``'s Cholesky factor is
    ``S``'s below the force sums' ``sqrt(w n)``, so the regularity test is the one of the full
    ``G``."""
    cx, cy, cz = cog
    n = len(soles)
    c = [0.0] * n if selected is None else [a + 1.0] * n
    if selected is not None:  # eq. 3.15's load row
        c[selected] = a - 3.0
    arms = [(x - cx, y - cy, z - cz) for x, y, z in soles]
    sx = sy = sz = 0.0
    for x, y, z in arms:
        sx, sy, sz = sx + x, sy + y, sz + z
    sc = sum(c)
    mx, my, mz, mc = sx / n, sy / n, sz / n, sc / n  # means over the feet
    cxx = cyy = czz = cxy = cxz = cyz = ccx = ccy = ccc = 0.0  # centred moments
    for (x, y, z), k in zip(arms, c, strict=True):
        x, y, z, k = x - mx, y - my, z - mz, k - mc
        cxx, cyy, czz = cxx + x * x, cyy + y * y, czz + z * z
        cxy, cxz, cyz = cxy + x * y, cxz + x * z, cyz + y * z
        ccx, ccy, ccc = ccx + k * x, ccy + k * y, ccc + k * k
    wt, wn = 1.0 / _TANGENTIAL_WEIGHT, 1.0 / _NORMAL_WEIGHT
    mu = _spd4_solve(  # without the load row S is padded with an identity row: m6 = 0
        (wt * czz + wn * cyy, -wn * cxy, -wt * cxz, wn * ccy),
        (wt * czz + wn * cxx, -wt * cyz, -wn * ccx),
        (wt * (cxx + cyy), 0.0),
        wn * ccc if selected is not None else 1.0,
        (-weight * my, weight * mx, 0.0, -weight * mc),
        (math.sqrt(wt * n), math.sqrt(wn * n)),  # G's factor on the force sums
        4 if selected is not None else 3,
    )
    if mu is None:
        return [[0.0, 0.0, 0.0] for _ in range(n)], False
    m3, m4, m5, m6 = mu
    m0, m1 = (sy * m5 - sz * m4) / n, (sz * m3 - sx * m5) / n
    m2 = (weight / wn - sy * m3 + sx * m4 - sc * m6) / n
    forces = [  # W^-1 A^T mu
        [
            wt * (m0 + z * m4 - y * m5),
            wt * (m1 - z * m3 + x * m5),
            wn * (m2 + y * m3 - x * m4 + k * m6),
        ]
        for (x, y, z), k in zip(arms, c, strict=True)
    ]
    return forces, True


def _spd4_solve(
    row0: tuple[float, float, float, float],
    row1: tuple[float, float, float],
    row2: tuple[float, float],
    s33: float,
    rhs: tuple[float, float, float, float],
    leading: tuple[float, ...],
    rank: int,
) -> tuple[float, float, float, float] | None:
    """``S^-1 b`` for a symmetric positive definite 4x4 ``S`` (its upper triangle by rows) by
    Cholesky's ``S = L L^T``; None when ``S`` is not positive definite or (nearly) rank
    deficient: a diagonal of ``L`` among the first ``rank`` (or of the ``leading`` part of a
    larger factor) below 1e-7 of the largest, e.g. collinear feet."""
    s00, s01, s02, s03 = row0
    s11, s12, s13 = row1
    s22, s23 = row2
    p0 = s00
    if not p0 > 0.0:
        return None
    l00 = math.sqrt(p0)
    l10, l20, l30 = s01 / l00, s02 / l00, s03 / l00
    p1 = s11 - l10 * l10
    if not p1 > 0.0:
        return None
    l11 = math.sqrt(p1)
    l21, l31 = (s12 - l20 * l10) / l11, (s13 - l30 * l10) / l11
    p2 = s22 - l20 * l20 - l21 * l21
    if not p2 > 0.0:
        return None
    l22 = math.sqrt(p2)
    l32 = (s23 - l30 * l20 - l31 * l21) / l22
    p3 = s33 - l30 * l30 - l31 * l31 - l32 * l32
    if not p3 > 0.0:
        return None
    l33 = math.sqrt(p3)
    diag = (l00, l11, l22, l33)[:rank]
    if min(diag) < 1e-7 * max(*diag, *leading):
        return None
    b0, b1, b2, b3 = rhs
    y0 = b0 / l00  # L y = b
    y1 = (b1 - l10 * y0) / l11
    y2 = (b2 - l20 * y0 - l21 * y1) / l22
    y3 = (b3 - l30 * y0 - l31 * y1 - l32 * y2) / l33
    x3 = y3 / l33  # L^T x = y
    x2 = (y2 - l32 * x3) / l22
    x1 = (y1 - l21 * x2 - l31 * x3) / l11
    return (y0 - l10 * x1 - l20 * x2 - l30 * x3) / l00, x1, x2, x3


def solve(
    pose: Pose,
    feet: np.ndarray,
    stance: np.ndarray,
    anchor_psi: np.ndarray | None = None,
    selected: int | None = None,
    a: float = 0.0,
    servo_kp: float | None = bert.SERVO_KP,
    robot: bert.Robot = bert.THESIS,
) -> Solution:
    """Motor angles that make ``pose`` with feet at ``feet`` a static equilibrium.

    ``feet`` (4, 3, m in F): foot centres; for stance legs the centre at shank angle
    ``anchor_psi`` (rad; rolling is applied for them), for lifted legs the desired swing
    position. ``stance`` (4 bools) selects the contacts: three gives the Three-Contact-Points
    framework (eq. 3.9), four the Four-Contact-Points framework with ``a`` on leg ``selected``
    (eq. 3.15). ``servo_kp`` adds the servo-compliance correction (None: ideal motors).
    Lifted legs get ``theta = q + K^-1 dU_g/dq`` (Remark 2 plus the legs' own weight).
    Everything is ``robot``'s: its geometry, knees, masses, feet and springs (``servo_kp`` is the
    caller's, so that ``actuation="ideal"`` can drop it). Python floats throughout (a few tens of
    us).
    """
    c = statics(robot)
    r = c.foot_radius
    stance_t = tuple(np.asarray(stance, dtype=bool).tolist())
    q, body, centres, reachable, cog, trig = placement(pose, feet, anchor_psi, stance_t, 3, robot)
    idx = [i for i, on in enumerate(stance_t) if on]
    soles = [(x, y, z - r) for x, y, z in (centres[i] for i in idx)]
    sel = idx.index(selected) if selected is not None and len(idx) == bert.N_LEGS else None
    f_stance, regular = contact_force_values(soles, cog, sel, a, c.weight)
    forces: list[list[float]] = [[0.0, 0.0, 0.0]] * bert.N_LEGS
    for i, f in zip(idx, f_stance, strict=True):
        forces[i] = f
    rows = kin.trunk_rotation_rows(pose.roll, pose.pitch)
    (r00, _, r02), (r10, _, r12), (r20, _, r22) = rows
    f_body = [  # in B
        (fx * r00 + fy * r10 + fz * r20, fx * r02 + fy * r12 + fz * r22) for fx, fy, fz in forces
    ]
    tau = kin.equilibrium_torque_values(trig, f_body, rows, robot)
    # one array holds the solution's vectors (views into it)
    flat = np.fromiter(chain(q, tau, *forces, *centres, cog, body), float, 46)
    q_arr, tau_arr = flat[:8], flat[8:16]
    theta, command = kin.motor_angles(q_arr, tau_arr, servo_kp, robot)
    status = OK
    if not reachable:
        status = UNREACHABLE
    elif not regular:
        status = SINGULAR
    elif any(f[2] < -1e-9 for f in f_stance):
        status = NEGATIVE_LOAD
    f_arr, c_arr = flat[16:28].reshape(bert.N_LEGS, 3), flat[28:40].reshape(bert.N_LEGS, 3)
    return Solution(q_arr, theta, command, tau_arr, f_arr, c_arr, flat[40:43], flat[43:46], status)
