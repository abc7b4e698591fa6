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

Everything is pure numpy on :mod:`bert_gym.kinematics`; nothing here reads MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bert_gym import kinematics as kin
from bert_gym import robot

_WEIGHT = robot.M_TOTAL * robot.GRAVITY
_R = robot.FOOT_RADIUS
_TANGENTIAL_WEIGHT = 1.0  # cost of tangential force components (x, y)
_NORMAL_WEIGHT = 1e-6  # tiny cost on normal components: keeps the KKT system regular

_W_INV = 1.0 / np.tile([_TANGENTIAL_WEIGHT, _TANGENTIAL_WEIGHT, _NORMAL_WEIGHT], robot.N_LEGS)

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


def rolled_feet(
    anchors: np.ndarray, anchor_psi: np.ndarray, q: np.ndarray, pitch: float
) -> np.ndarray:
    """Foot centres after rolling: a sphere rolling without slip moves its centre by ``r`` times
    the change of its absolute angle about y, ``psi = q2 + pitch`` (``anchors`` are the centres
    at shank angles ``anchor_psi``)."""
    psi = np.asarray(q, dtype=float)[1::2] + pitch
    out = np.array(anchors, dtype=float)
    out[:, 0] += _R * (psi - anchor_psi)
    return out


def place_legs(
    pose: Pose,
    feet: np.ndarray,
    anchor_psi: np.ndarray | None = None,
    rolling: np.ndarray | None = None,
    iterations: int = 3,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """Joint angles that put the foot centres at ``feet`` (4, 3; F) with the trunk at ``pose``.

    Returns ``q`` (8), B's position (3), the foot centres used (after rolling for the legs in
    ``rolling``) and whether every foot was within reach. B's y is the least-squares fit of
    the planar legs to the feet's y (the legs have no lateral joint, §2.1). Each leg is solved
    in closed form (eqs. 2.7-2.15); the rolling correction is a fixed point of a few
    iterations (its gain, r / leg length, is below 0.1).
    """
    rot = kin.trunk_rotation(pose.roll, pose.pitch)
    feet = np.asarray(feet, dtype=float)
    target = feet.copy()
    body = np.array([pose.x, 0.0, pose.z])
    rel_y = robot.SHOULDER_POSITIONS[:, 1]
    q = np.zeros(robot.N_JOINTS)
    roll_mask = np.zeros(robot.N_LEGS, dtype=bool) if rolling is None else np.asarray(rolling)
    for it in range(iterations if roll_mask.any() else 1):
        if it > 0:  # roll the stance feet with the shank angles of the last solution
            rolled = rolled_feet(feet, anchor_psi, q, pose.pitch)
            target = np.where(roll_mask[:, None], rolled, feet)
        # B's y: least-squares fit of the planar legs to the feet's y
        rel = (target - body) @ rot  # feet in B
        rel[:, 1] = rel_y
        body[1] = float(np.mean(target[:, 1] - (rel @ rot.T)[:, 1]))
        rel = (target - body) @ rot
        q = kin.feet_ik(rel)
    rel = (target - body) @ rot - robot.SHOULDER_POSITIONS
    reach = kin.leg_reach(rel[:, 0], rel[:, 2])
    return q, body, target, bool(np.all(reach < robot.L_THIGH + robot.L_SHANK))


def contact_forces(
    soles: np.ndarray, cog: np.ndarray, selected: int | None = None, a: float = 0.0
) -> tuple[np.ndarray, bool]:
    """Ground forces (n, 3) at ``soles`` (n, 3) that hold the robot's weight at ``cog``.

    Force and moment balance on the whole robot (6 equations) and, when ``selected`` is the
    index (into ``soles``) of the controlled leg, eq. 3.15's load row
    ``a sum(lambda) - (3 lambda_i - sum_{j != i} lambda_j) = 0``; among the solutions, the
    smallest tangential forces (no internal tension, §3.1): minimise ``f^T W f`` subject to
    ``A f = b``, i.e. ``f = W^-1 A^T (A W^-1 A^T)^-1 b``. Returns the forces and whether the
    system was regular (``A`` of full row rank).
    """
    soles = np.asarray(soles, dtype=float)
    n = len(soles)
    ax, ay, az = (soles - cog).T
    m = 7 if selected is not None else 6
    A = np.zeros((m, 3 * n))
    A[0, 0::3] = 1.0  # sum f_x = 0
    A[1, 1::3] = 1.0  # sum f_y = 0
    A[2, 2::3] = 1.0  # sum f_z = M g
    A[3, 1::3], A[3, 2::3] = -az, ay  # moments about the CoG: (arm x f)_x = 0
    A[4, 0::3], A[4, 2::3] = az, -ax  # (arm x f)_y = 0
    A[5, 0::3], A[5, 1::3] = -ay, ax  # (arm x f)_z = 0
    rhs = np.zeros(m)
    rhs[2] = _WEIGHT
    if selected is not None:  # eq. 3.15's load row
        A[6, 2::3] = a + 1.0
        A[6, 3 * selected + 2] = a - 3.0
    w_inv = _W_INV[: 3 * n]
    gram = (A * w_inv) @ A.T
    try:
        chol = np.linalg.cholesky(gram)
    except np.linalg.LinAlgError:
        return np.zeros((n, 3)), False
    diag = np.abs(np.diag(chol))
    if diag.min() < 1e-7 * diag.max():  # (nearly) rank deficient: e.g. collinear feet
        return np.zeros((n, 3)), False
    mu = np.linalg.solve(gram, rhs)
    return (w_inv * (A.T @ mu)).reshape(n, 3), True


def solve(
    pose: Pose,
    feet: np.ndarray,
    stance: np.ndarray,
    anchor_psi: np.ndarray | None = None,
    selected: int | None = None,
    a: float = 0.0,
    servo_kp: float | None = robot.SERVO_KP,
) -> Solution:
    """Motor angles that make ``pose`` with feet at ``feet`` a static equilibrium.

    ``feet`` (4, 3, m in F): foot centres; for stance legs the centre at shank angle
    ``anchor_psi`` (rad; rolling is applied for them), for lifted legs the desired swing
    position. ``stance`` (4 bools) selects the contacts: three gives the Three-Contact-Points
    framework (eq. 3.9), four the Four-Contact-Points framework with ``a`` on leg ``selected``
    (eq. 3.15). ``servo_kp`` adds the servo-compliance correction (None: ideal motors).
    Lifted legs get ``theta = q + K^-1 dU_g/dq`` (Remark 2 plus the legs' own weight).
    """
    stance = np.asarray(stance, dtype=bool)
    if anchor_psi is None:
        anchor_psi = np.zeros(robot.N_LEGS)
    q, body, centres, reachable = place_legs(pose, feet, anchor_psi, rolling=stance)
    rot = kin.trunk_rotation(pose.roll, pose.pitch)
    cog = body + rot @ kin.center_of_mass_body(q)
    soles = centres[stance] - np.array([0.0, 0.0, _R])
    idx = np.flatnonzero(stance)
    sel = None
    if selected is not None and stance.sum() == robot.N_LEGS:
        sel = int(np.flatnonzero(idx == selected)[0])
    f_stance, regular = contact_forces(soles, cog, sel, a)
    forces = np.zeros((robot.N_LEGS, 3))
    forces[idx] = f_stance
    f_body = forces @ rot  # in B
    tau = kin.torques_from_foot_forces(q, f_body[:, [0, 2]], pose.roll, pose.pitch)
    tau = tau + kin.leg_gravity_torques(q, pose.roll, pose.pitch)
    theta, command = kin.motor_angles(q, tau, servo_kp)
    status = OK
    if not reachable:
        status = UNREACHABLE
    elif not regular:
        status = SINGULAR
    elif np.any(f_stance[:, 2] < -1e-9):
        status = NEGATIVE_LOAD
    return Solution(q, theta, command, tau, forces, centres, cog, body, status)
