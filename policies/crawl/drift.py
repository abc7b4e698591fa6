"""Drift compensation for friction in the joints, the two options of thesis ch. 6.

The thesis closes: with friction in the joints, the oscillations after each step make the system
drift from the desired virtual equilibrium, which "if not compensated with an ad-hoc attitude
reference or with the inclusion of the friction in the model, affects the loading and unloading
capabilities". Measured in this project (``benchmarks/drift.py``, docs/design-study.md): Coulomb
friction on the output shafts does not make the error grow over a walk; the trunk stops wherever
static friction holds it after the step's oscillation, a few degrees off the planned attitude, and
the landed leg ends Load with a load-coordinate error of up to 0.25 (6 % of the weight). Both
options act on that error:

* ``"attitude"`` (:class:`AttitudeReference`): an attitude reference from the IMU. While all four
  feet are down, the planned roll and pitch of the virtual equilibrium are offset by the integral
  of the IMU's attitude error (``attitude_gain``, 1/s), bounded by ``attitude_limit`` (rad), so
  that the springs are wound until the trunk stands at the planned attitude.
* ``"friction"`` (:func:`friction_feedforward`): the friction in the controller's model. Each
  output shaft needs ``tau_f`` (Nm, ``GaitParams.model_friction``) more spring torque to move
  than the statics of eq. 3.9 give; the servo commands get that torque's deflection
  ``tau_f (1/k + 1/k_p)`` in the direction the shaft must move, from the encoders' joint angles
  to the equilibrium's (a sign smoothed over ``FRICTION_BAND``, so that a joint at its
  equilibrium gets no push).

``"both"`` runs the two; ``"none"`` (the default) is the thesis' controller unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Final

import numpy as np

from bert_gym import robot
from policies.crawl import equilibrium as ve

COMPENSATIONS: Final[tuple[str, ...]] = ("none", "attitude", "friction", "both")
FRICTION_BAND: Final[float] = math.radians(0.5)  # rad: joint error at which the push is full
# Fractions of the attitude offset tried, largest first, where the equilibrium cannot hold all of it
OFFSET_SCALES: Final[tuple[float, ...]] = (1.0, 0.5, 0.0)


def uses_attitude(mode: str) -> bool:
    """Whether ``mode`` (one of :data:`COMPENSATIONS`) runs the attitude reference."""
    return mode in ("attitude", "both")


def uses_friction(mode: str) -> bool:
    """Whether ``mode`` (one of :data:`COMPENSATIONS`) runs the friction feed-forward."""
    return mode in ("friction", "both")


class AttitudeReference:
    """The integral of the IMU's attitude error: offsets (rad) added to the planned roll and
    pitch of the virtual equilibrium (thesis ch. 6's "ad-hoc attitude reference").

    ``gain`` (1/s): the offset's rate per rad of error; ``limit`` (rad): the bound on each
    offset. The integral runs only while ``four_feet`` (the controller's four-foot phases), and
    holds while a leg swings (three feet cannot hold an attitude against the integral).

    An offset the virtual equilibrium cannot hold (a foot would have to pull, error 3) is never
    a reason to stop: :meth:`candidates` offers it halved and then none, and :meth:`keep`
    scales the integral to the fraction that held, so it does not wind up against the stance
    (on rough ground the mapped soles are a few mm off and the IMU never reads the plan)."""

    def __init__(self, gain: float, limit: float) -> None:
        self.gain = float(gain)
        self.limit = float(limit)
        self.roll = 0.0
        self.pitch = 0.0

    def reset(self) -> None:
        """Start over with no offset."""
        self.roll = self.pitch = 0.0

    def update(
        self,
        roll_des: float,
        pitch_des: float,
        roll: float,
        pitch: float,
        four_feet: bool,
        dt: float,
    ) -> tuple[float, float]:
        """The offsets (roll, pitch; rad) after one tick of ``dt`` s with the planned attitude
        ``roll_des``, ``pitch_des`` and the IMU's ``roll``, ``pitch`` (rad)."""
        if four_feet:
            k, lim = self.gain * dt, self.limit
            self.roll = min(lim, max(-lim, self.roll + k * (roll_des - roll)))
            self.pitch = min(lim, max(-lim, self.pitch + k * (pitch_des - pitch)))
        return self.roll, self.pitch

    def candidates(self) -> list[tuple[float, float, float]]:
        """``(scale, roll, pitch)``: the offsets (rad) to solve with, largest first."""
        if self.roll == 0.0 and self.pitch == 0.0:
            return [(1.0, 0.0, 0.0)]
        return [(k, k * self.roll, k * self.pitch) for k in OFFSET_SCALES]

    def keep(self, scale: float) -> None:
        """Scale the offsets to the fraction ``scale`` of them that the equilibrium held."""
        self.roll *= scale
        self.pitch *= scale

    def solve(self, pose: ve.Pose, solve: Callable[[ve.Pose], ve.Solution]) -> ve.Solution:
        """``solve`` (the virtual equilibrium at a pose) at ``pose`` offset by the largest of
        :meth:`candidates` that it holds; the offsets kept at that fraction (:meth:`keep`)."""
        for scale, roll, pitch in self.candidates():
            sol = solve(ve.Pose(pose.x, pose.z, pose.roll + roll, pose.pitch + pitch))
            if sol.ok:
                self.keep(scale)
                break
        return sol


def friction_feedforward(
    q_des: np.ndarray,
    q: np.ndarray,
    friction: float,
    stiffness: float,
    servo_kp: float | None,
    band: float = FRICTION_BAND,
) -> np.ndarray:
    """The servo-command correction (8, rad) that adds ``friction`` (Nm) of spring torque on
    every output shaft in the direction it must move from the measured joint angles ``q`` to
    the equilibrium's ``q_des`` (both ``[q1, q2]`` per leg, rad).

    The friction acts on the MuJoCo joints, hip ``q1`` and knee ``q2 - q1``; the springs on
    ``q1`` and ``q2`` (the belt coupling of §1.3). A push ``f_h`` on the hip and ``f_k`` on
    the knee are the spring torques ``tau_1 = f_h - f_k``, ``tau_2 = f_k`` (virtual work:
    ``f_h dq1 + f_k (dq2 - dq1)``). Each push is ``friction`` times the sign of its joint's
    error, smoothed linearly over ``band`` (rad). The command moves by the torque's deflection
    of the spring ``stiffness`` (Nm/rad) in series with the servo's ``servo_kp`` (Nm/rad; None:
    an ideal servo)."""
    dq = (np.asarray(q_des, dtype=float) - np.asarray(q, dtype=float)).reshape(robot.N_LEGS, 2)
    hip = np.clip(dq[:, 0] / band, -1.0, 1.0) * friction
    knee = np.clip((dq[:, 1] - dq[:, 0]) / band, -1.0, 1.0) * friction
    tau = np.stack([hip - knee, knee], axis=1).reshape(-1)
    compliance = 1.0 / stiffness + (0.0 if servo_kp is None else 1.0 / servo_kp)
    return tau * compliance
