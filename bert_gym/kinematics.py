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
from typing import NamedTuple, TypeVar

import numpy as np

from bert_gym import robot as bert
from bert_gym.robot import THESIS, Robot
from bert_gym.support import cross as cross  # re-exported (the planner's eqs. 4.4, Alg. 2)
from bert_gym.support import length
from bert_gym.support import stability_margin as stability_margin  # re-exported (Def. 4.3)

_SHOULDERS = bert.SHOULDER_POSITIONS
_KNEE_SIGN = np.asarray(bert.KNEE_INSIDE_SIGN, dtype=float)
_SHOULDERS_XYZ: tuple[tuple[float, float, float], ...] = tuple(map(tuple, _SHOULDERS.tolist()))
_LEGS_Y_MOMENT = sum((bert.M_THIGH + bert.M_SHANK) * y for _, y, _ in _SHOULDERS_XYZ)  # kg m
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


_LEGS = LegLengths.of(THESIS)  # the nominal robot's: every function's default
_L1, _L2 = _LEGS.l1, _LEGS.l2


def _as_legs(q: np.ndarray) -> np.ndarray:
    """Reshape ``(..., 8)`` joint angles to ``(..., 4, 2)``; pass ``(..., 4, 2)`` through."""
    q = np.asarray(q, dtype=float)
    if q.shape[-1] == bert.N_JOINTS:
        return q.reshape(q.shape[:-1] + (bert.N_LEGS, 2))
    if q.shape[-2:] == (bert.N_LEGS, 2):
        return q
    raise ValueError(f"joint angles must have shape (..., 8) or (..., 4, 2), got {q.shape}")


# --- rotations (thesis Tab. 2.1) -----------------------------------------------------------
def rot_x(angle: float | np.ndarray) -> np.ndarray:
    """Rotation matrix about x by ``angle`` rad, shape ``(..., 3, 3)``."""
    c, s = np.cos(angle), np.sin(angle)
    o, z = np.ones_like(c), np.zeros_like(c)
    return np.stack([o, z, z, z, c, -s, z, s, c], axis=-1).reshape(np.shape(c) + (3, 3))


def rot_y(angle: float | np.ndarray) -> np.ndarray:
    """Rotation matrix about y by ``angle`` rad, shape ``(..., 3, 3)``."""
    c, s = np.cos(angle), np.sin(angle)
    o, z = np.ones_like(c), np.zeros_like(c)
    return np.stack([c, z, s, z, o, z, -s, z, c], axis=-1).reshape(np.shape(c) + (3, 3))


def trunk_rotation(roll: float, pitch: float) -> np.ndarray:
    """Trunk attitude ``R_x(roll) R_y(pitch)`` of thesis Tab. 2.1 (heading frame <- body)."""
    if np.ndim(roll) == 0 and np.ndim(pitch) == 0:  # the controller's hot path: scalars
        return np.array(trunk_rotation_rows(roll, pitch))
    return rot_x(roll) @ rot_y(pitch)


def trunk_rotation_rows(roll: float, pitch: float) -> tuple[tuple[float, float, float], ...]:
    """:func:`trunk_rotation` of scalar angles (rad) as three rows of Python floats."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    return ((cp, 0.0, sp), (sr * sp, cr, -sr * cp), (-cr * sp, sr, cr * cp))


def roll_pitch_from_gravity(gravity_body: np.ndarray) -> tuple[float, float]:
    """Roll and pitch (rad) of the Tab. 2.1 convention from the up direction seen in B.

    ``gravity_body`` is the world's +z axis expressed in the body frame (what an IMU's
    accelerometer reads at rest, normalised). With ``R = R_z(yaw) R_x(roll) R_y(pitch)`` it is
    ``[-sin(pitch) cos(roll), sin(roll), cos(pitch) cos(roll)]``, independent of yaw.
    """
    if isinstance(gravity_body, list):  # the env's readings: floats already
        gx, gy, gz = gravity_body
    else:
        gx, gy, gz = np.asarray(gravity_body, dtype=float).tolist()  # scalar math: ~1 us a call
    norm = math.sqrt(gx * gx + gy * gy + gz * gz)
    if norm == 0.0:  # no direction at all: undefined, as 0/0
        return math.nan, math.nan
    s = gy / norm
    roll = math.asin(-1.0 if s < -1.0 else 1.0 if s > 1.0 else s)  # min(max()), cheaper
    pitch = math.atan2(-gx / norm, gz / norm)
    return roll, pitch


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


def _knee_xz(s1: _Num, c1: _Num) -> tuple[_Num, _Num]:
    """Tab. 2.2: the knee ``(x, z)`` relative to its shoulder in B, m."""
    return -_L1 * s1, -_L1 * c1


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


def _moments(sx: _Num, sz: _Num, s1: _Num, c1: _Num, s2: _Num, c2: _Num) -> tuple[_Num, _Num]:
    """Thigh and shank masses times their midpoints (§1.3), x and z in B, kg m; shoulder sx, sz."""
    kx, kz = _knee_xz(s1, c1)
    fx, fz = _foot_xz(s1, c1, s2, c2)
    mx = bert.M_THIGH * (sx + 0.5 * kx) + bert.M_SHANK * (sx + 0.5 * (kx + fx))
    return mx, bert.M_THIGH * (sz + 0.5 * kz) + bert.M_SHANK * (sz + 0.5 * (kz + fz))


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
def leg_fk(q1: np.ndarray | float, q2: np.ndarray | float) -> np.ndarray:
    """Foot centre relative to its shoulder in B, ``(..., 2)`` as ``[x, z]`` in m (Tab. 2.2)."""
    return np.stack(_foot_xz(np.sin(q1), np.cos(q1), np.sin(q2), np.cos(q2)), axis=-1)


def knee_fk(q1: np.ndarray | float) -> np.ndarray:
    """Knee relative to its shoulder in B, ``(..., 2)`` as ``[x, z]`` in m (Tab. 2.2)."""
    return np.stack(_knee_xz(np.sin(q1), np.cos(q1)), axis=-1)


def _planar_to_body(xz: np.ndarray) -> np.ndarray:
    """Leg-plane ``(..., 4, 2)`` vectors to body-frame points ``(..., 4, 3)`` at the shoulders."""
    out = np.broadcast_to(_SHOULDERS, xz.shape[:-1] + (3,)).copy()
    out[..., 0] += xz[..., 0]
    out[..., 2] += xz[..., 1]
    return out


def feet_body(q: np.ndarray) -> np.ndarray:
    """Foot centres in the body frame, ``(..., 4, 3)`` m, from joint angles (Tab. 2.1-2.2)."""
    ql = _as_legs(q)
    return _planar_to_body(leg_fk(ql[..., 0], ql[..., 1]))


def knees_body(q: np.ndarray) -> np.ndarray:
    """Knee positions in the body frame, ``(..., 4, 3)`` m."""
    ql = _as_legs(q)
    return _planar_to_body(knee_fk(ql[..., 0]))


def _trig(q: np.ndarray) -> tuple[np.ndarray, ...]:
    """``sin q1, cos q1, sin q2, cos q2``, each ``(..., 4)``, of joint angles ``q``."""
    ql = _as_legs(q)
    return np.sin(ql[..., 0]), np.cos(ql[..., 0]), np.sin(ql[..., 1]), np.cos(ql[..., 1])


def leg_trig_values(q: list[float]) -> list[tuple[float, float, float, float]]:
    """``(sin q1, cos q1, sin q2, cos q2)`` per leg of eight joint angles (rad), Python floats."""
    sin, cos = math.sin, math.cos
    return [(sin(a), cos(a), sin(b), cos(b)) for a, b in zip(q[0::2], q[1::2], strict=True)]


def leg_jacobian(q1: np.ndarray | float, q2: np.ndarray | float) -> np.ndarray:
    """``d[x, z]/d[q1, q2]`` of :func:`leg_fk`, shape ``(..., 2, 2)``, m/rad.

    In the ``(q1, q2)`` coordinates of the belt coupling the Jacobian is the one of two
    independent links; it is singular only when thigh and shank are collinear (§4.3, cond. 1).
    """
    j = _jacobian(np.sin(q1), np.cos(q1), np.sin(q2), np.cos(q2))
    return np.stack(j, axis=-1).reshape(np.shape(j[0]) + (2, 2))


def sole_jacobians(q: np.ndarray, roll: float = 0.0, pitch: float = 0.0) -> np.ndarray:
    """Jacobians ``(4, 2, 2)`` of the feet's *contact points* in B, m/rad.

    A ground force acts at the sole, ``r`` below the foot centre along gravity, not at the
    centre. That material point of the spherical foot turns with the shank angle ``q2``, which
    adds ``r (d_z, -d_x)`` to the ``q2`` column, ``d`` being the downward unit vector in B.
    Without it a tangential force ``f_x`` would be mistaken for ``r f_x`` of shank torque.
    """
    j = _sole_jacobian(_jacobian(*_trig(q)), trunk_rotation_rows(roll, pitch))
    return np.stack(j, axis=-1).reshape(j[0].shape + (2, 2))


def feet_heading(q: np.ndarray, roll: float, pitch: float) -> np.ndarray:
    """Foot centres in the heading frame (origin B, z up), ``(4, 3)`` m, from sensors (§4.4.2)."""
    return feet_body(q) @ trunk_rotation(roll, pitch).T


def center_of_mass_body(q: np.ndarray) -> np.ndarray:
    """Centre of gravity of the whole robot in B, ``(..., 3)`` m (masses of thesis §1.3).

    The trunk's centre is B itself; each thigh and shank has its mass at its midpoint.
    """
    mx, mz = _moments(_SHOULDERS[:, 0], _SHOULDERS[:, 2], *_trig(q))
    my = np.full(mx.shape[:-1], _LEGS_Y_MOMENT)
    return np.stack([mx.sum(axis=-1), my, mz.sum(axis=-1)], axis=-1) / bert.M_TOTAL


def center_of_mass_values(trig: Sequence[tuple[float, ...]]) -> tuple[float, float, float]:
    """:func:`center_of_mass_body` in Python floats (m) from :func:`leg_trig_values`."""
    mx = mz = 0.0
    for (sx, _, sz), (s1, c1, s2, c2) in zip(_SHOULDERS_XYZ, trig, strict=True):
        x, z = _moments(sx, sz, s1, c1, s2, c2)
        mx, mz = mx + x, mz + z
    return mx / bert.M_TOTAL, _LEGS_Y_MOMENT / bert.M_TOTAL, mz / bert.M_TOTAL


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
    legs and ``+1`` for rear legs (:data:`bert_gym.bert.KNEE_INSIDE_SIGN`; Tab. 2.3 prints the
    opposite sign, see ``docs/thesis-notes.md``). This is eqs. 2.9-2.15 written in the body
    frame, which equals the thesis' world-frame form at zero roll.

    Points beyond the leg's reach ``l1 + l2`` are projected onto the reach circle (the leg
    stretches straight towards them); check :func:`leg_reach` beforehand where that matters.
    """
    x, z, sign = (np.asarray(v, dtype=float) for v in (x, z, knee_sign))
    legs = _LEGS if robot is THESIS else LegLengths.of(robot)
    return np.stack(_leg_ik(x, z, sign, _ARRAYS, legs), axis=-1)


def leg_ik_value(x: float, z: float, knee_sign: float) -> tuple[float, float]:
    """:func:`leg_ik` of one leg in Python floats: ``(q1, q2)``, rad."""
    return _leg_ik(x, z, knee_sign, _FLOATS)


def feet_ik(
    feet_rel_body: np.ndarray, knee_signs: np.ndarray | None = None, robot: Robot = THESIS
) -> np.ndarray:
    """Joint angles ``(8,)`` that put the four foot centres at ``feet_rel_body`` (``(4, 3)``, B)
    on ``robot``'s legs and shoulders.

    Only the x and z components relative to each shoulder are used: the legs are planar (§2.1).
    """
    signs = _KNEE_SIGN if knee_signs is None else np.asarray(knee_signs, dtype=float)
    shoulders = _SHOULDERS if robot is THESIS else np.array(robot.shoulder_positions)
    rel = np.asarray(feet_rel_body, dtype=float) - shoulders
    q = leg_ik(rel[..., 0], rel[..., 2], signs, robot)
    return q.reshape(rel.shape[:-2] + (bert.N_JOINTS,))


# --- statics (thesis eqs. 3.11, 4.5) -------------------------------------------------------
def spring_torques(theta: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Spring torques ``K (theta - q)`` on the output shafts, Nm (eq. 3.11; ``K = k I``)."""
    return bert.SPRING_STIFFNESS * (np.asarray(theta, dtype=float) - np.asarray(q, dtype=float))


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
    q: np.ndarray, tau: np.ndarray, roll: float = 0.0, pitch: float = 0.0
) -> np.ndarray:
    """Ground forces on the feet, ``(4, 2)`` ``[f_x, f_z]`` in B, N, from shaft torques (eq. 4.5).

    Static balance of a massless leg: ``tau + J^T f = 0``, hence ``f = -J^-T tau``, with ``J``
    the Jacobian of the contact point (:func:`sole_jacobians`; trunk attitude in rad). Eq. 4.5
    writes ``f = J^-T K (theta - q)`` for the force the leg exerts; we return the ground
    reaction, which is positive along z when the foot is pressed down. Subtract
    :func:`leg_gravity_torques` from ``tau`` first for the legs' own weight.
    """
    j = _sole_jacobian(_jacobian(*_trig(q)), trunk_rotation_rows(roll, pitch))
    tau_l = _as_legs(tau)
    return np.stack(_transposed_solve(j, -tau_l[..., 0], -tau_l[..., 1]), axis=-1)


def ground_forces(theta: np.ndarray, q: np.ndarray, roll: float, pitch: float) -> np.ndarray:
    """Eq. 4.5 from Bert's encoders and IMU: ground reaction on each foot, ``(4, 3)`` N in the
    heading frame (z up; y is 0, the legs are planar). The spring torques ``K (theta - q)``
    less the legs' own weight (:func:`leg_gravity_torques`) through the contact-point Jacobians
    (:func:`foot_forces_from_torques`); used for the contact detection of §4.4.6 (at every tick
    of a swing: Python floats, a few us)."""
    rows = trunk_rotation_rows(float(roll), float(pitch))
    (r00, _, r02), (r10, _, r12), (r20, _, r22) = rows
    k, trig = spring_torques(theta, q).tolist(), leg_trig_values(np.asarray(q).tolist())
    out = []
    for trig_leg, k1, k2 in zip(trig, k[0::2], k[1::2], strict=True):
        j = _jacobian(*trig_leg)
        g1, g2 = _gravity_torques(j, rows)
        fx, fz = _transposed_solve(_sole_jacobian(j, rows), g1 - k1, g2 - k2)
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
    trig: Sequence[tuple[float, ...]], forces_body: list[tuple[float, float]], rows: _Rows
) -> list[float]:
    """:func:`torques_from_foot_forces` plus :func:`leg_gravity_torques` (eq. 3.2's ``-J^T lambda
    + dU_g/dq``, 8 floats, Nm) for the joint angles of ``trig`` (:func:`leg_trig_values`), forces
    ``[f_x, f_z]`` on each sole in B (N) and the attitude ``rows`` (:func:`trunk_rotation_rows`)."""
    tau = []
    for trig_leg, (fx, fz) in zip(trig, forces_body, strict=True):
        j = _jacobian(*trig_leg)
        t1, t2 = _joint_torques(_sole_jacobian(j, rows), fx, fz)
        g1, g2 = _gravity_torques(j, rows)
        tau += (t1 + g1, t2 + g2)
    return tau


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


# --- task coordinates (thesis §3.1) --------------------------------------------------------
TASK_COORDINATE_NAMES: tuple[str, ...] = ("x_b", "z_b", "roll", "pitch", "d1", "d2", "d3", "d4")


def soles(feet: np.ndarray) -> np.ndarray:
    """Lowest points of the spherical feet, ``(..., 4, 3)``: foot centres minus r along z."""
    out = np.array(feet, dtype=float)
    out[..., 2] -= bert.FOOT_RADIUS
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


_SoleGeometry = tuple[float, float, float, tuple[tuple[float, float, float, int], ...]]


def _sole_geometry(robot: Robot) -> _SoleGeometry:
    """``(l1, l2, foot radius, ((x, y, z, index of q1) of each shoulder))`` of ``robot``: what
    :func:`task_coordinate_values` reads, in one tuple (m)."""
    shoulders = tuple((*xyz, 2 * i) for i, xyz in enumerate(robot.shoulder_positions))
    return robot.thigh_length, robot.shank_length, robot.foot_radius, shoulders


_THESIS_SOLES = _sole_geometry(THESIS)  # the nominal robot's, computed once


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
    l1, l2, r, shoulders = _THESIS_SOLES if robot is THESIS else _sole_geometry(robot)
    xs, ys, zs = [], [], []  # soles in the heading frame: feet_heading, then soles
    for sx, sy, sz, i in shoulders:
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
