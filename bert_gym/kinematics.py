"""Bert's kinematics and statics (thesis ch. 2), pure numpy and Python floats.

One implementation, shared by the environment (observation) and by the thesis controller (the
ground-plane geometry and the stability margin of Def. 4.3 are :mod:`bert_gym.support`'s). Each
formula is written once (the private ``_Num`` functions) and evaluated on numpy arrays (the
vectorised API) or on Python floats (the ``*_value(s)`` functions the env and the controller
call every tick, a few us for four legs). Nothing here reads MuJoCo data; the tests check every
formula against what MuJoCo measures (``tests/test_kinematics_sim.py``).

Frames and signs (thesis §2.1, fixed in ``docs/thesis-notes.md``):

* body frame B: origin at the centre of the shoulder/hip rectangle, x forward, y left, z up;
  the trunk's attitude is ``H_B^W = T_x(x_b) T_z(z_b) R_x(roll) R_y(pitch)`` (Tab. 2.1);
* heading frame: origin at B, z against gravity, x along the projection of the trunk's x axis.
  Everything Bert can compute from its own sensors (joint encoders and the IMU's roll and
  pitch) lives in this frame;
* leg joints are hinges about +y (Tab. 2.1-2.2): ``q1`` hip, ``q2 = q1 + knee`` the shank's
  angle to the trunk. Foot centre relative to the shoulder, in B:
  ``x = -l1 sin q1 - l2 sin q2``, ``z = -l1 cos q1 - l2 cos q2``.

Arrays of joint angles are ``(..., 8)`` in the thesis order ``[q1_Fr, q2_Fr, ..., q1_Rr, q2_Rr]``
or ``(..., 4, 2)``; foot positions are ``(..., 4, 3)`` in leg order Fr, Fl, Rl, Rr.
"""

from __future__ import annotations

import math
from collections import namedtuple
from collections.abc import Sequence
from functools import lru_cache
from typing import NamedTuple, TypeVar

import numpy as np

from bert_gym import robot as bert
from bert_gym.attitude import roll_pitch_from_gravity as roll_pitch_from_gravity
from bert_gym.attitude import rot_x as rot_x
from bert_gym.attitude import rot_y as rot_y
from bert_gym.attitude import trunk_rotation as trunk_rotation
from bert_gym.attitude import trunk_rotation_rows as trunk_rotation_rows
from bert_gym.robot import THESIS, Robot
from bert_gym.support import (  # re-exported: the support polygon of eqs. 2.1-2.6
    SupportQuadrilateral as SupportQuadrilateral,
)
from bert_gym.support import cross as cross  # re-exported (the planner's eqs. 4.4, Alg. 2)
from bert_gym.support import diagonal_intersection as diagonal_intersection
from bert_gym.support import diagonal_intersection_values as diagonal_intersection_values
from bert_gym.support import length
from bert_gym.support import quadrilateral_feet as quadrilateral_feet
from bert_gym.support import side_lengths as side_lengths
from bert_gym.support import stability_margin as stability_margin  # re-exported (Def. 4.3)
from bert_gym.support import support_quadrilateral as support_quadrilateral

_Num = TypeVar("_Num", float, np.ndarray)  # a formula written once for floats and for arrays
_Rows = tuple[tuple[float, float, float], ...]  # a rotation matrix as rows of floats
_Jac = tuple[_Num, _Num, _Num, _Num]  # a leg's 2x2 Jacobian [[j0, j1], [j2, j3]]


class LegLengths(NamedTuple):
    """A robot's leg lengths (m) and the products eqs. 2.8-2.9 use, computed once per robot."""

    l1: float  # thigh, shoulder to knee
    l2: float  # shank, knee to foot centre
    l1_sq: float
    l2_sq: float
    two_l1_l2: float

    @classmethod
    def of(cls, robot: Robot) -> LegLengths:
        """The leg lengths of ``robot``."""
        l1, l2 = robot.thigh_length, robot.shank_length
        return cls(l1, l2, l1**2, l2**2, 2.0 * l1 * l2)


class RobotConstants(NamedTuple):
    """What the formulas of this module read of a robot, computed once per robot
    (:func:`constants`): its leg lengths, shoulders (Tab. 2.1), masses (§1.3), foot radius,
    spring stiffness (§1.3) and knee signs (Tab. 2.3)."""

    legs: LegLengths
    shoulders: np.ndarray  # (4, 3) m in B, read-only
    shoulders_xyz: tuple[tuple[float, float, float], ...]  # the same as Python floats
    shoulder_joints: tuple[tuple[float, float, float, int], ...]  # and the index of each q1
    trunk_moment: tuple[float, float, float]  # kg m: trunk mass times its com_offset
    legs_y_moment: float  # kg m: the legs' masses times their shoulders' y, plus the trunk's
    thigh_mass: float  # kg
    shank_mass: float  # kg
    total_mass: float  # kg
    foot_radius: float  # m
    spring_stiffness: float  # Nm/rad
    knee_signs: np.ndarray  # (4,), the sign of q2 - q1 per leg, read-only

    @classmethod
    def of(cls, robot: Robot) -> RobotConstants:
        """The constants of ``robot``."""
        shoulders = np.array(robot.shoulder_positions)
        shoulders.setflags(write=False)
        xyz = tuple(map(tuple, shoulders.tolist()))
        joints = tuple((*p, 2 * i) for i, p in enumerate(xyz))
        trunk = tuple(robot.trunk_mass * c for c in robot.com_offset)
        legs_y = sum((robot.thigh_mass + robot.shank_mass) * y for _, y, _ in xyz)
        if trunk[1] != 0.0:  # the thesis' trunk has its CoM at B: its sum stays as it was
            legs_y += trunk[1]
        signs = np.asarray(robot.knee_signs, dtype=float)
        signs.setflags(write=False)
        return cls(
            LegLengths.of(robot),
            shoulders,
            xyz,
            joints,
            trunk,
            legs_y,
            robot.thigh_mass,
            robot.shank_mass,
            robot.total_mass,
            robot.foot_radius,
            robot.spring_stiffness,
            signs,
        )


_NOMINAL = RobotConstants.of(THESIS)  # the nominal robot's: every function's default
_of_robot = lru_cache(maxsize=64)(RobotConstants.of)


def constants(robot: Robot = THESIS) -> RobotConstants:
    """:class:`RobotConstants` of ``robot``: the nominal robot's at no cost, any other's
    computed once (cached on the robot, a frozen hashable value)."""
    return _NOMINAL if robot is THESIS else _of_robot(robot)


_LEGS = _NOMINAL.legs
_L1, _L2 = _LEGS.l1, _LEGS.l2
_SHOULDERS = _NOMINAL.shoulders
_KNEE_SIGN = _NOMINAL.knee_signs


def _as_legs(q: np.ndarray) -> np.ndarray:
    """Reshape ``(..., 8)`` joint angles to ``(..., 4, 2)``; pass ``(..., 4, 2)`` through."""
    q = np.asarray(q, dtype=float)
    if q.shape[-1] == bert.N_JOINTS:
        return q.reshape(q.shape[:-1] + (bert.N_LEGS, 2))
    if q.shape[-2:] == (bert.N_LEGS, 2):
        return q
    raise ValueError(f"joint angles must have shape (..., 8) or (..., 4, 2), got {q.shape}")


# --- formulas, written once for arrays and for Python floats --------------------------------
# the elementary functions a formula calls: numpy's for arrays, math's for Python floats
_Ops = namedtuple("_Ops", "sin cos acos atan2 clip")
_ARRAYS = _Ops(np.sin, np.cos, np.arccos, np.arctan2, np.clip)
_FLOATS = _Ops(math.sin, math.cos, math.acos, math.atan2, lambda v, a, b: a if v < a else min(v, b))


def _foot_xz(
    s1: _Num, c1: _Num, s2: _Num, c2: _Num, l1: float = _L1, l2: float = _L2
) -> tuple[_Num, _Num]:
    """Tab. 2.2 from ``sin, cos`` of ``q1``, ``q2``: foot centre ``(x, z)`` to the shoulder, m,
    for the leg lengths ``l1``, ``l2`` (m)."""
    return -l1 * s1 - l2 * s2, -l1 * c1 - l2 * c2


def _knee_xz(s1: _Num, c1: _Num, l1: float = _L1) -> tuple[_Num, _Num]:
    """Tab. 2.2: the knee ``(x, z)`` relative to its shoulder in B, m (thigh ``l1`` m)."""
    return -l1 * s1, -l1 * c1


def _jacobian(s1: _Num, c1: _Num, s2: _Num, c2: _Num, l1: float = _L1, l2: float = _L2) -> _Jac:
    """``d[x, z]/d[q1, q2]`` of :func:`_foot_xz` as ``(dx/dq1, dx/dq2, dz/dq1, dz/dq2)``."""
    return -l1 * c1, -l2 * c2, l1 * s1, l2 * s2


def _sole_jacobian(j: _Jac, rows: _Rows, r: float = bert.FOOT_RADIUS) -> _Jac:
    """The sole's Jacobian from the foot centre's ``j`` (:func:`sole_jacobians`): ``r (d_z,
    -d_x)`` added to the ``q2`` column, ``d = R^T (0, 0, -1)`` the downward unit vector in B,
    ``r`` the foot radius (m)."""
    return j[0], j[1] - r * rows[2][2], j[2], j[3] + r * rows[2][0]


def _joint_torques(j: _Jac, fx: _Num, fz: _Num) -> tuple[_Num, _Num]:
    """``-J^T f``: the shaft torques that hold the force ``(fx, fz)`` at the point of ``J``."""
    return -(j[0] * fx + j[2] * fz), -(j[1] * fx + j[3] * fz)


def _gravity_torques(
    j: _Jac, rows: _Rows, m1: float = bert.M_THIGH, m2: float = bert.M_SHANK
) -> tuple[_Num, _Num]:
    """``dU_g/dq`` of one leg (Nm, :func:`leg_gravity_torques`) from the foot centre's Jacobian
    ``j`` (its columns: d knee/d q1, d (foot - knee)/d q2), gravity ``R^T (0, 0, -g)`` in B,
    thigh and shank masses ``m1``, ``m2`` (kg)."""
    gx, gz = -bert.GRAVITY * rows[2][0], -bert.GRAVITY * rows[2][2]
    dq1x, dq2x, dq1z, dq2z = j
    tau1 = -(0.5 * m1 + m2) * (dq1x * gx + dq1z * gz)
    return tau1, -(0.5 * m2) * (dq2x * gx + dq2z * gz)


def _moments(
    sx: _Num, sz: _Num, s1: _Num, c1: _Num, s2: _Num, c2: _Num, c: RobotConstants = _NOMINAL
) -> tuple[_Num, _Num]:
    """Thigh and shank masses times their midpoints (§1.3), x and z in B, kg m; shoulder sx, sz;
    the robot's constants ``c``."""
    m1, m2, legs = c.thigh_mass, c.shank_mass, c.legs
    kx, kz = _knee_xz(s1, c1, legs.l1)
    fx, fz = _foot_xz(s1, c1, s2, c2, legs.l1, legs.l2)
    mx = m1 * (sx + 0.5 * kx) + m2 * (sx + 0.5 * (kx + fx))
    return mx, m1 * (sz + 0.5 * kz) + m2 * (sz + 0.5 * (kz + fz))


def _leg_ik(
    x: _Num, z: _Num, knee_sign: _Num, m: _Ops, legs: LegLengths = _LEGS
) -> tuple[_Num, _Num]:
    """Eqs. 2.8-2.15 (:func:`leg_ik`) with the functions ``m``: ``(q1, q2)``, rad."""
    l1, l2, l1_sq, l2_sq, two_l1_l2 = legs
    cos_knee = m.clip((x * x + z * z - l1_sq - l2_sq) / two_l1_l2, -1.0, 1.0)
    knee = knee_sign * m.acos(cos_knee)  # eqs. 2.8-2.9
    psi = m.atan2(-x, -z)  # direction of the shoulder->foot vector from -z (eq. 2.12)
    q1 = psi - m.atan2(l2 * m.sin(knee), l1 + l2 * m.cos(knee))  # eq. 2.11
    return q1, q1 + knee


def _transposed_solve(j: _Jac, t1: _Num, t2: _Num) -> tuple[_Num, _Num]:
    """``f`` with ``J^T f = (t1, t2)`` for ``J = [[j0, j1], [j2, j3]]`` (Cramer's rule)."""
    det = j[0] * j[3] - j[1] * j[2]
    if (det == 0.0) if isinstance(det, float) else not np.all(det):
        raise np.linalg.LinAlgError("singular leg Jacobian (thigh and shank collinear)")
    return (j[3] * t1 - j[2] * t2) / det, (j[0] * t2 - j[1] * t1) / det


# --- forward kinematics (thesis Tab. 2.1-2.2) ---------------------------------------------
def leg_fk(q1: np.ndarray | float, q2: np.ndarray | float, robot: Robot = THESIS) -> np.ndarray:
    """Foot centre relative to its shoulder in B, ``(..., 2)`` as ``[x, z]`` in m (Tab. 2.2),
    on ``robot``'s legs."""
    legs = constants(robot).legs
    xz = _foot_xz(np.sin(q1), np.cos(q1), np.sin(q2), np.cos(q2), legs.l1, legs.l2)
    return np.stack(xz, axis=-1)


def knee_fk(q1: np.ndarray | float, robot: Robot = THESIS) -> np.ndarray:
    """Knee relative to its shoulder in B, ``(..., 2)`` as ``[x, z]`` in m (Tab. 2.2)."""
    return np.stack(_knee_xz(np.sin(q1), np.cos(q1), constants(robot).legs.l1), axis=-1)


def _planar_to_body(xz: np.ndarray, shoulders: np.ndarray = _SHOULDERS) -> np.ndarray:
    """Leg-plane ``(..., 4, 2)`` vectors to body-frame points ``(..., 4, 3)`` at the shoulders
    ``(4, 3)`` (m in B)."""
    out = np.broadcast_to(shoulders, xz.shape[:-1] + (3,)).copy()
    out[..., 0] += xz[..., 0]
    out[..., 2] += xz[..., 1]
    return out


def feet_body(q: np.ndarray, robot: Robot = THESIS) -> np.ndarray:
    """Foot centres in the body frame, ``(..., 4, 3)`` m, from joint angles (Tab. 2.1-2.2), on
    ``robot``'s legs and shoulders."""
    ql = _as_legs(q)
    return _planar_to_body(leg_fk(ql[..., 0], ql[..., 1], robot), constants(robot).shoulders)


def knees_body(q: np.ndarray, robot: Robot = THESIS) -> np.ndarray:
    """Knee positions in the body frame, ``(..., 4, 3)`` m."""
    ql = _as_legs(q)
    return _planar_to_body(knee_fk(ql[..., 0], robot), constants(robot).shoulders)


def _trig(q: np.ndarray) -> tuple[np.ndarray, ...]:
    """``sin q1, cos q1, sin q2, cos q2``, each ``(..., 4)``, of joint angles ``q``."""
    ql = _as_legs(q)
    return np.sin(ql[..., 0]), np.cos(ql[..., 0]), np.sin(ql[..., 1]), np.cos(ql[..., 1])


def leg_trig_values(q: list[float]) -> list[tuple[float, float, float, float]]:
    """``(sin q1, cos q1, sin q2, cos q2)`` per leg of eight joint angles (rad), Python floats."""
    sin, cos = math.sin, math.cos
    return [(sin(a), cos(a), sin(b), cos(b)) for a, b in zip(q[0::2], q[1::2], strict=True)]


def leg_jacobian(
    q1: np.ndarray | float, q2: np.ndarray | float, robot: Robot = THESIS
) -> np.ndarray:
    """``d[x, z]/d[q1, q2]`` of :func:`leg_fk`, shape ``(..., 2, 2)``, m/rad.

    In the ``(q1, q2)`` coordinates of the belt coupling the Jacobian is the one of two
    independent links; it is singular only when thigh and shank are collinear (§4.3, cond. 1).
    """
    legs = constants(robot).legs
    j = _jacobian(np.sin(q1), np.cos(q1), np.sin(q2), np.cos(q2), legs.l1, legs.l2)
    return np.stack(j, axis=-1).reshape(np.shape(j[0]) + (2, 2))


def sole_jacobians(
    q: np.ndarray, roll: float = 0.0, pitch: float = 0.0, robot: Robot = THESIS
) -> np.ndarray:
    """Jacobians ``(4, 2, 2)`` of the feet's *contact points* in B, m/rad.

    A ground force acts at the sole, ``r`` below the foot centre along gravity, not at the
    centre. That material point of the spherical foot turns with the shank angle ``q2``, which
    adds ``r (d_z, -d_x)`` to the ``q2`` column, ``d`` being the downward unit vector in B.
    Without it a tangential force ``f_x`` would be mistaken for ``r f_x`` of shank torque.
    ``robot``'s legs and foot radius.
    """
    c = constants(robot)
    j = _jacobian(*_trig(q), c.legs.l1, c.legs.l2)
    j = _sole_jacobian(j, trunk_rotation_rows(roll, pitch), c.foot_radius)
    return np.stack(j, axis=-1).reshape(j[0].shape + (2, 2))


def feet_heading(q: np.ndarray, roll: float, pitch: float, robot: Robot = THESIS) -> np.ndarray:
    """Foot centres in the heading frame (origin B, z up), ``(4, 3)`` m, from sensors (§4.4.2),
    on ``robot``'s legs and shoulders."""
    return feet_body(q, robot) @ trunk_rotation(roll, pitch).T


def center_of_mass_body(q: np.ndarray, robot: Robot = THESIS) -> np.ndarray:
    """Centre of gravity of the whole robot in B, ``(..., 3)`` m (masses of thesis §1.3, or
    ``robot``'s).

    The trunk's centre of mass is B shifted by its ``com_offset`` (B itself for the thesis'
    Bert); each thigh and shank has its mass at its midpoint.
    """
    c = constants(robot)
    shoulders = c.shoulders
    mx, mz = _moments(shoulders[:, 0], shoulders[:, 2], *_trig(q), c)
    my = np.full(mx.shape[:-1], c.legs_y_moment)
    mx, mz = mx.sum(axis=-1), mz.sum(axis=-1)
    tx, _, tz = c.trunk_moment
    if tx != 0.0 or tz != 0.0:
        mx, mz = mx + tx, mz + tz
    return np.stack([mx, my, mz], axis=-1) / c.total_mass


def center_of_mass_values(
    trig: Sequence[tuple[float, ...]], robot: Robot = THESIS
) -> tuple[float, float, float]:
    """:func:`center_of_mass_body` in Python floats (m) from :func:`leg_trig_values`."""
    c = constants(robot)
    mx = mz = 0.0
    for (sx, _, sz), (s1, c1, s2, c2) in zip(c.shoulders_xyz, trig, strict=True):
        x, z = _moments(sx, sz, s1, c1, s2, c2, c)
        mx, mz = mx + x, mz + z
    tx, _, tz = c.trunk_moment
    if tx != 0.0 or tz != 0.0:
        mx, mz = mx + tx, mz + tz
    m = c.total_mass
    return mx / m, c.legs_y_moment / m, mz / m


def leg_gravity_torques(
    q: np.ndarray, roll: float = 0.0, pitch: float = 0.0, robot: Robot = THESIS
) -> np.ndarray:
    """Shaft torques ``(8,)`` (Nm) that hold the legs' own weight: ``dU_g/dq`` (eq. 3.7's
    ``(dU_g/dq)^T``) with thigh and shank masses at their midpoints (thesis §1.3) of ``robot``.

    Gravity is expressed in B through the trunk attitude (roll, pitch, rad): only its x and z
    components act in the leg plane.
    """
    j = _jacobian(*_trig(q), robot.thigh_length, robot.shank_length)
    rows = trunk_rotation_rows(roll, pitch)
    tau = _gravity_torques(j, rows, robot.thigh_mass, robot.shank_mass)
    return np.stack(tau, axis=-1).reshape(tau[0].shape[:-1] + (bert.N_JOINTS,))


# --- inverse kinematics (thesis eqs. 2.7-2.15, Tab. 2.3) -----------------------------------
def leg_reach(x: np.ndarray | float, z: np.ndarray | float) -> np.ndarray:
    """Shoulder-foot distance ``|v_fs|`` in m (eq. 4.1's left-hand side)."""
    return np.hypot(x, z)


def leg_ik(
    x: np.ndarray | float,
    z: np.ndarray | float,
    knee_sign: np.ndarray | float,
    robot: Robot = THESIS,
) -> np.ndarray:
    """Closed-form leg IK: ``[q1, q2]`` (rad, ``(..., 2)``) that put the foot at ``(x, z)``.

    ``(x, z)`` is the foot centre relative to the shoulder in B, m. ``knee_sign`` selects the
    branch of eq. 2.9: the sign of the knee angle ``q2 - q1``; knee-inside is ``-1`` for front
    legs and ``+1`` for rear legs (:attr:`bert_gym.robot.Robot.knee_signs`; Tab. 2.3 prints the
    opposite sign, see ``docs/thesis-notes.md``). This is eqs. 2.9-2.15 written in the body
    frame, which equals the thesis' world-frame form at zero roll.

    Points beyond the leg's reach ``l1 + l2`` are projected onto the reach circle (the leg
    stretches straight towards them); check :func:`leg_reach` beforehand where that matters.
    """
    x, z, sign = (np.asarray(v, dtype=float) for v in (x, z, knee_sign))
    return np.stack(_leg_ik(x, z, sign, _ARRAYS, constants(robot).legs), axis=-1)


def leg_ik_value(
    x: float, z: float, knee_sign: float, robot: Robot = THESIS
) -> tuple[float, float]:
    """:func:`leg_ik` of one leg in Python floats: ``(q1, q2)``, rad."""
    legs = _LEGS if robot is THESIS else _of_robot(robot).legs  # constants(), inline: hot
    return _leg_ik(x, z, knee_sign, _FLOATS, legs)


def feet_ik(
    feet_rel_body: np.ndarray, knee_signs: np.ndarray | None = None, robot: Robot = THESIS
) -> np.ndarray:
    """Joint angles ``(8,)`` that put the four foot centres at ``feet_rel_body`` (``(4, 3)``, B)
    on ``robot``'s legs and shoulders, its knees as ``knee_signs`` says (default
    ``robot.knee_signs``, Tab. 2.3).

    Only the x and z components relative to each shoulder are used: the legs are planar (§2.1).
    """
    c = constants(robot)
    signs = c.knee_signs if knee_signs is None else np.asarray(knee_signs, dtype=float)
    shoulders = c.shoulders
    rel = np.asarray(feet_rel_body, dtype=float) - shoulders
    q = leg_ik(rel[..., 0], rel[..., 2], signs, robot)
    return q.reshape(rel.shape[:-2] + (bert.N_JOINTS,))


# --- statics (thesis eqs. 3.11, 4.5) -------------------------------------------------------
def spring_torques(theta: np.ndarray, q: np.ndarray, robot: Robot = THESIS) -> np.ndarray:
    """Spring torques ``K (theta - q)`` on the output shafts, Nm (eq. 3.11; ``K = k I``, ``k``
    the spring stiffness of ``robot``)."""
    k = constants(robot).spring_stiffness
    return k * (np.asarray(theta, dtype=float) - np.asarray(q, dtype=float))


def motor_angles(
    q: np.ndarray, tau: np.ndarray, servo_kp: float | None = bert.SERVO_KP, robot: Robot = THESIS
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 3.9: the motor angles ``theta = q + K^-1 tau`` that hold the joints at ``q`` against
    the shaft torques ``tau`` (Nm) through ``robot``'s springs, and the servo set-points
    ``theta + tau / kp`` that reach them through the servo's own compliance (``servo_kp``
    Nm/rad; None: ideal motors). Both rad."""
    q = np.asarray(q, dtype=float)
    tau = np.asarray(tau, dtype=float)
    theta = q + tau / robot.spring_stiffness
    return theta, (theta + tau / servo_kp if servo_kp else theta.copy())


def foot_forces_from_torques(
    q: np.ndarray, tau: np.ndarray, roll: float = 0.0, pitch: float = 0.0, robot: Robot = THESIS
) -> np.ndarray:
    """Ground forces on the feet, ``(4, 2)`` ``[f_x, f_z]`` in B, N, from shaft torques (eq. 4.5).

    Static balance of a massless leg: ``tau + J^T f = 0``, hence ``f = -J^-T tau``, with ``J``
    the Jacobian of the contact point (:func:`sole_jacobians`; trunk attitude in rad). Eq. 4.5
    writes ``f = J^-T K (theta - q)`` for the force the leg exerts; we return the ground
    reaction, which is positive along z when the foot is pressed down. Subtract
    :func:`leg_gravity_torques` from ``tau`` first for the legs' own weight. ``robot``'s legs
    and foot radius.
    """
    c = constants(robot)
    j = _jacobian(*_trig(q), c.legs.l1, c.legs.l2)
    j = _sole_jacobian(j, trunk_rotation_rows(roll, pitch), c.foot_radius)
    tau_l = _as_legs(tau)
    return np.stack(_transposed_solve(j, -tau_l[..., 0], -tau_l[..., 1]), axis=-1)


def ground_forces(
    theta: np.ndarray, q: np.ndarray, roll: float, pitch: float, robot: Robot = THESIS
) -> np.ndarray:
    """Eq. 4.5 from Bert's encoders and IMU: ground reaction on each foot, ``(4, 3)`` N in the
    heading frame (z up; y is 0, the legs are planar). The spring torques ``K (theta - q)``
    less the legs' own weight (:func:`leg_gravity_torques`) through the contact-point Jacobians
    (:func:`foot_forces_from_torques`); used for the contact detection of §4.4.6 (at every tick
    of a swing: Python floats, a few us). ``robot``'s springs, legs, masses and feet."""
    c = constants(robot)
    l1, l2, m1, m2, r = c.legs.l1, c.legs.l2, c.thigh_mass, c.shank_mass, c.foot_radius
    rows = trunk_rotation_rows(float(roll), float(pitch))
    (r00, _, r02), (r10, _, r12), (r20, _, r22) = rows
    k, trig = spring_torques(theta, q, robot).tolist(), leg_trig_values(np.asarray(q).tolist())
    out = []
    for trig_leg, k1, k2 in zip(trig, k[0::2], k[1::2], strict=True):
        j = _jacobian(*trig_leg, l1, l2)
        g1, g2 = _gravity_torques(j, rows, m1, m2)
        fx, fz = _transposed_solve(_sole_jacobian(j, rows, r), g1 - k1, g2 - k2)
        out += (r00 * fx + r02 * fz, r10 * fx + r12 * fz, r20 * fx + r22 * fz)  # to heading
    return np.array(out).reshape(bert.N_LEGS, 3)


def torques_from_foot_forces(
    q: np.ndarray,
    forces_body: np.ndarray,
    roll: float = 0.0,
    pitch: float = 0.0,
    robot: Robot = THESIS,
) -> np.ndarray:
    """Shaft torques ``(8,)`` that hold ground forces ``[f_x, f_z]`` (``(4, 2)``, B) acting at the
    soles: ``-J^T f`` with the contact-point Jacobians of :func:`sole_jacobians` on ``robot``'s
    legs and feet."""
    j = _jacobian(*_trig(q), robot.thigh_length, robot.shank_length)
    j = _sole_jacobian(j, trunk_rotation_rows(roll, pitch), robot.foot_radius)
    f = np.asarray(forces_body, dtype=float)
    tau = _joint_torques(j, f[..., 0], f[..., 1])
    return np.stack(tau, axis=-1).reshape(f.shape[:-2] + (bert.N_JOINTS,))


def equilibrium_torque_values(
    trig: Sequence[tuple[float, ...]],
    forces_body: list[tuple[float, float]],
    rows: _Rows,
    robot: Robot = THESIS,
) -> list[float]:
    """:func:`torques_from_foot_forces` plus :func:`leg_gravity_torques` (eq. 3.2's ``-J^T lambda
    + dU_g/dq``, 8 floats, Nm) for the joint angles of ``trig`` (:func:`leg_trig_values`), forces
    ``[f_x, f_z]`` on each sole in B (N) and the attitude ``rows`` (:func:`trunk_rotation_rows`),
    on ``robot``'s legs, masses and feet."""
    c = constants(robot)
    l1, l2, m1, m2, r = c.legs.l1, c.legs.l2, c.thigh_mass, c.shank_mass, c.foot_radius
    tau = []
    for trig_leg, (fx, fz) in zip(trig, forces_body, strict=True):
        j = _jacobian(*trig_leg, l1, l2)
        t1, t2 = _joint_torques(_sole_jacobian(j, rows, r), fx, fz)
        g1, g2 = _gravity_torques(j, rows, m1, m2)
        tau += (t1 + g1, t2 + g2)
    return tau


# --- task coordinates (thesis §3.1) --------------------------------------------------------
TASK_COORDINATE_NAMES: tuple[str, ...] = ("x_b", "z_b", "roll", "pitch", "d1", "d2", "d3", "d4")


def soles(feet: np.ndarray, robot: Robot = THESIS) -> np.ndarray:
    """Lowest points of the spherical feet, ``(..., 4, 3)``: foot centres minus ``robot``'s foot
    radius r along z."""
    out = np.array(feet, dtype=float)
    out[..., 2] -= constants(robot).foot_radius
    return out


def task_coordinates(q: np.ndarray, roll: float, pitch: float, robot: Robot = THESIS) -> np.ndarray:
    """Task coordinates ``[x_b, z_b, roll, pitch, d1, d2, d3, d4]`` from sensors (thesis §3.1).

    Uses only joint angles and the IMU's roll and pitch (§4.4.2, Fig. 4.14): the feet are placed
    in the heading frame, the world frame W is the intersection of the diagonals of their
    projections (§2.1), ``x_b`` is B's distance from W along x, ``z_b`` the height of B above the
    mean height of the four soles (the reference plane of §4.4.1 when all four feet touch level
    ground), ``d`` the side lengths of the feet quadrilateral (eq. 2.1). Units m and rad;
    ``robot``'s legs, feet and shoulders.
    """
    q = np.asarray(q, dtype=float)
    if q.shape != (bert.N_JOINTS,):
        q = _as_legs(q)  # (4, 2) passes, any other shape raises
    values = task_coordinate_values(q.ravel().tolist(), float(roll), float(pitch), robot)
    return np.array(values)


def task_coordinate_values(
    q: list[float], roll: float, pitch: float, robot: Robot = THESIS
) -> list[float]:
    """:func:`task_coordinates` of eight joint angles (rad, thesis order) as Python floats, in
    Python floats throughout: a few us, for the env's every step. The formulas are the
    vectorised functions' own (_foot_xz of leg_fk, trunk_rotation_rows, soles' FOOT_RADIUS,
    diagonal_intersection_values, length of side_lengths); tests/test_env_speed_paths.py holds the
    result to those functions within 1e-12."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = trunk_rotation_rows(roll, pitch)
    sin, cos = math.sin, math.cos
    c = constants(robot)
    (l1, l2, *_), r = c.legs, c.foot_radius
    xs, ys, zs = [], [], []  # soles in the heading frame: feet_heading, then soles
    for sx, sy, sz, i in c.shoulder_joints:
        q1, q2 = q[i], q[i + 1]
        x, z = _foot_xz(sin(q1), cos(q1), sin(q2), cos(q2), l1, l2)
        bx, bz = sx + x, sz + z  # _planar_to_body (by = sy)
        xs.append(r00 * bx + r01 * sy + r02 * bz)
        ys.append(r10 * bx + r11 * sy + r12 * bz)
        zs.append(r20 * bx + r21 * sy + r22 * bz - r)
    (x0, x1, x2, x3), (y0, y1, y2, y3) = xs, ys
    wx, _ = diagonal_intersection_values(((x0, y0), (x1, y1), (x2, y2), (x3, y3)))
    d1, d2 = length(x1 - x0, y1 - y0), length(x2 - x1, y2 - y1)
    d3, d4 = length(x3 - x2, y3 - y2), length(x0 - x3, y0 - y3)
    return [-wx, -(zs[0] + zs[1] + zs[2] + zs[3]) / 4.0, roll, pitch, d1, d2, d3, d4]
