"""Stance re-estimation (thesis §4.4.2, Fig. 4.14): where the feet are, from the legs' encoders
and the IMU, in the controller's ground frame F.

The controller's map of the feet (foot centres in F, shank angles psi for their rolling) is
fixed between re-estimations. A re-estimation measures some feet relative to the trunk B
(kinematics of the joint encoders, the IMU's roll and pitch) and places them in F through B as
estimated from the other stance feet, which stand where the map says
(:func:`body_estimate`). Pure functions on :mod:`bert_gym.kinematics`.
"""

from __future__ import annotations

import numpy as np

from bert_gym import kinematics as kin
from bert_gym import robot as bert
from policies.crawl import equilibrium as ve
from policies.crawl.sensors import Sensors


def body_estimate(
    s: Sensors, feet: np.ndarray, psi: np.ndarray, legs: np.ndarray, robot: bert.Robot
) -> np.ndarray:
    """B in F (m, (3,)) from the feet of ``legs`` (4 bools) that stand where the map ``feet``
    (4, 3; m in F), ``psi`` (rad) says, each rolled to the shank angle it has now
    (§4.4.2, Fig. 4.14)."""
    rel = kin.feet_heading(s.q, s.roll, s.pitch, robot)
    anchored = ve.rolled_feet(feet, psi, s.q, s.pitch, robot)
    return np.mean(anchored[legs] - rel[legs], axis=0)


def reestimated(
    s: Sensors,
    feet: np.ndarray,
    psi: np.ndarray,
    stance: np.ndarray,
    legs: np.ndarray,
    robot: bert.Robot = bert.THESIS,
) -> tuple[np.ndarray, np.ndarray]:
    """Stance re-estimation (§4.4.2): the map ``(feet, psi)`` with the feet of ``legs`` (4
    bools) from kinematics and the IMU, placed in F through B as estimated from the other
    ``stance`` feet (or all of them). The map passed in is not changed (the controller blends
    its map towards this one, Figs. 4.16, 4.20)."""
    rel = kin.feet_heading(s.q, s.roll, s.pitch, robot)
    others = stance & ~legs
    body = body_estimate(s, feet, psi, others if others.any() else stance, robot)
    feet, psi = feet.copy(), psi.copy()
    feet[legs] = body + rel[legs]
    psi[legs] = s.q[1::2][legs] + s.pitch
    return feet, psi


def initial_map(
    s: Sensors, robot: bert.Robot = bert.THESIS
) -> tuple[np.ndarray, np.ndarray, float]:
    """Init's map (§4.4.1): the feet (4, 3; m in F) from kinematics and the IMU, with F's
    origin under B at the mean sole height, their shank angles psi (rad), and B's height z_b
    (m) in F."""
    rel = kin.feet_heading(s.q, s.roll, s.pitch, robot)
    z_b = -float(np.mean(rel[:, 2] - robot.foot_radius))
    return np.array([0.0, 0.0, z_b]) + rel, s.q[1::2] + s.pitch, z_b


def desired_task_coordinates(
    pose: ve.Pose, feet: np.ndarray, robot: bert.Robot = bert.THESIS
) -> np.ndarray:
    """Desired ``[x_b, z_b, roll, pitch]`` (m, rad) as the observation defines them (§3.1) for
    the trunk ``pose`` over the (rolled) feet ``feet`` (4, 3; m in F): x_b from the diagonal
    intersection W of the feet, z_b above their mean sole height."""
    rows = feet.tolist()
    w_x, _ = kin.diagonal_intersection_values(rows)
    ground = sum([f[2] for f in rows]) / bert.N_LEGS - robot.foot_radius  # np.mean's sum
    return np.array([pose.x - w_x, pose.z - ground, pose.roll, pose.pitch])
