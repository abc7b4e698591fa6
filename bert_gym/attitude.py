"""The trunk's attitude (thesis Tab. 2.1): rotation matrices and roll and pitch from gravity.

Pure numpy and Python floats; :mod:`bert_gym.kinematics` re-exports every function (the body
frame B and the heading frame are defined there).
"""

from __future__ import annotations

import math

import numpy as np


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
