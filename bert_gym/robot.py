"""Bert's physical parameters: the single source of truth.

Every number the model, the kinematics, the environment and the controller use lives here,
with its unit and its source. Sources:

* thesis: Y. Federigi, *Balancing and Static Walking Control for a Compliantly Actuated
  Quadruped Exploiting System Inherent Elasticities*, DLR-IB-RM-OP-2017-229 (2017).
* datasheet: Savox SV-1270TG servo at 7.4 V (about 3.43 Nm stall, 0.11 s/60°).
* probe: a feasibility probe of this model made while planning it (its findings and the tests
  that hold them: ``docs/model.md``).
* choice: a modelling decision of this project, explained in ``docs/model.md``.

Conventions (thesis Tab. 2.1-2.2, checked against MuJoCo in ``tests/test_kinematics_sim.py``):
the body frame B sits at the centre of the shoulder/hip rectangle, x forward, y left, z up.
All leg joints are hinges about +y. ``q1`` is the hip angle of the thigh relative to the trunk,
``q2 = q1 + knee`` is the shank angle relative to the trunk (the belt coupling of §1.3).
A positive angle swings the foot backwards (towards -x). Legs are ordered as in the thesis:
Fr, Fl, Rl, Rr (front-right, front-left, rear-left, rear-right), and vectors of joint or motor
angles are ``[q1_Fr, q2_Fr, q1_Fl, q2_Fl, q1_Rl, q2_Rl, q1_Rr, q2_Rr]`` (thesis §2.1).
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np

# --- legs -----------------------------------------------------------------------------------
LEG_NAMES: Final[tuple[str, ...]] = ("Fr", "Fl", "Rl", "Rr")  # thesis §2.1 order
N_LEGS: Final[int] = 4
N_JOINTS: Final[int] = 8  # two output shafts (q1, q2) per leg
IS_FRONT: Final[tuple[bool, ...]] = (True, True, False, False)

# --- geometry, thesis §1.3 ----------------------------------------------------------------
L_HS: Final[float] = 0.30  # m, hip-to-shoulder distance along x (thesis §1.3)
L_HH: Final[float] = 0.18  # m, hip-to-hip (= shoulder-to-shoulder) distance along y (§1.3)
L_THIGH: Final[float] = 0.08  # m, l1, shoulder to knee (thesis §1.3)
L_SHANK: Final[float] = 0.08  # m, l2, knee to foot centre (thesis §1.3)
FOOT_RADIUS: Final[float] = 0.010  # m, spherical foot (choice: the thesis feet are points)
LEG_RADIUS: Final[float] = 0.007  # m, capsule radius of thigh and shank (choice)

# Shoulder/hip positions in the body frame, thesis Tab. 2.1 (rows in leg order), m.
SHOULDER_POSITIONS: Final[np.ndarray] = np.array(
    [
        [+L_HS / 2, -L_HH / 2, 0.0],  # Fr
        [+L_HS / 2, +L_HH / 2, 0.0],  # Fl
        [-L_HS / 2, +L_HH / 2, 0.0],  # Rl
        [-L_HS / 2, -L_HH / 2, 0.0],  # Rr
    ]
)
SHOULDER_POSITIONS.setflags(write=False)

# --- masses, thesis §1.3 ------------------------------------------------------------------
M_TRUNK: Final[float] = 2.2  # kg, trunk incl. servos and electronics (thesis §1.3)
M_THIGH: Final[float] = 0.05  # kg per thigh (thesis §1.3)
M_SHANK: Final[float] = 0.03  # kg per shank incl. foot (thesis §1.3)
M_TOTAL: Final[float] = M_TRUNK + N_LEGS * (M_THIGH + M_SHANK)  # kg, 2.52
GRAVITY: Final[float] = 9.81  # m/s^2
TRUNK_SIZE: Final[tuple[float, float, float]] = (0.34, 0.14, 0.05)  # m, box (choice)

# --- joint limits, thesis Tab. 4.1 (rad) ----------------------------------------------------
# The knee is q2 - q1. Under this project's sign convention the inner knee limit of a front
# leg is the negative one (Tab. 4.2 prints it with the opposite sign, see docs/thesis-notes.md);
# the knee range is symmetric, so Tab. 4.1's numbers hold unchanged.
HIP_RANGE_FRONT: Final[tuple[float, float]] = (math.radians(-120.0), math.radians(60.0))
HIP_RANGE_REAR: Final[tuple[float, float]] = (math.radians(-60.0), math.radians(120.0))
KNEE_RANGE: Final[tuple[float, float]] = (math.radians(-120.0), math.radians(120.0))
# Knee-inside configuration (thesis ch. 6): sign of the knee angle q2 - q1 per leg.
KNEE_INSIDE_SIGN: Final[tuple[int, ...]] = (-1, -1, +1, +1)


def hip_range(leg: int) -> tuple[float, float]:
    """Hip joint range [min, max] of leg ``leg`` (0..3, thesis order), rad (Tab. 4.1)."""
    return HIP_RANGE_FRONT if IS_FRONT[leg] else HIP_RANGE_REAR


# --- series-elastic actuation, thesis §1.3 and the servo datasheet ----------------------------
SPRING_STIFFNESS: Final[float] = 1.75  # Nm/rad, k of every torsional spring (thesis §1.3)
SPRING_DAMPING: Final[float] = 0.03  # Nm s/rad, spring/belt damping (choice; probe: 0.02-0.05)
JOINT_DAMPING: Final[float] = 0.002  # Nm s/rad, output-shaft bearing damping (choice)
JOINT_ARMATURE: Final[float] = 1e-5  # kg m^2, output-shaft/pulley inertia (choice)

# Savox SV-1270TG at 7.4 V (datasheet): stall torque and no-load speed.
SERVO_STALL_TORQUE: Final[float] = 3.43  # Nm
SERVO_NO_LOAD_SPEED: Final[float] = math.radians(60.0) / 0.11  # rad/s, 0.11 s/60 deg = 9.52
# Linear torque-speed line: rotor damping = stall torque / no-load speed (datasheet).
SERVO_DAMPING: Final[float] = SERVO_STALL_TORQUE / SERVO_NO_LOAD_SPEED  # Nm s/rad, 0.360
SERVO_KP: Final[float] = 40.0  # Nm/rad, servo position gain (choice: not published)
SERVO_ROTOR_INERTIA: Final[float] = 2e-4  # kg m^2, reflected rotor inertia (choice)
# Token mass of each rotor body, which MuJoCo needs; the model takes it off the trunk (choice).
SERVO_ROTOR_MASS: Final[float] = 1e-4  # kg

# --- contact, thesis ch. 5 ----------------------------------------------------------------------
# The thesis' ground: a unilateral spring-damper per foot plus Coulomb friction. How MuJoCo's
# solref/solimp are derived from these numbers: bert_gym.model.contact_parameters, docs/model.md.
CONTACT_STIFFNESS: Final[float] = 1e6  # N/m, ground spring per foot (thesis ch. 5)
CONTACT_DAMPING: Final[float] = 2000.0  # N s/m, ground damper per foot (thesis ch. 5)
FRICTION: Final[float] = 0.3  # Coulomb friction coefficient (thesis ch. 5)
# Initial overlap of feet and ground: the static depth of the thesis' spring under M g / 4, so
# that the contacts exist from the first step and the robot starts near equilibrium, m (6.2e-6).
SPAWN_PENETRATION: Final[float] = M_TOTAL * GRAVITY / N_LEGS / CONTACT_STIFFNESS

# --- nominal stance (probe, thesis ch. 6) -------------------------------------------------------
NOMINAL_SHOULDER_HEIGHT: Final[float] = 0.12  # m, shoulders above the foot centres at reset
