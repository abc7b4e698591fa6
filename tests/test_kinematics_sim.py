"""The shared kinematics against what MuJoCo measures (foot sites, CoG, gravity, contact forces)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from bert_gym import kinematics as kin
from bert_gym import model as bm
from bert_gym import robot


@pytest.fixture(scope="module")
def sim() -> tuple[mujoco.MjModel, mujoco.MjData]:
    m = bm.build_model("sea")
    return m, mujoco.MjData(m)


def joint_angles(d: mujoco.MjData) -> np.ndarray:
    """``[q1, q2 = q1 + knee]`` per leg from the joint encoders (8,), rad."""
    hip = np.array([d.sensor(f"hip_{leg}").data[0] for leg in robot.LEG_NAMES])
    knee = np.array([d.sensor(f"knee_{leg}").data[0] for leg in robot.LEG_NAMES])
    return np.stack([hip, hip + knee], axis=1).ravel()


def set_pose(m, d, q: np.ndarray, quat: np.ndarray, pos=(0.3, -0.2, 0.4)) -> None:
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.qpos[:3] = pos
    d.qpos[3:7] = quat / np.linalg.norm(quat)
    for i, leg in enumerate(robot.LEG_NAMES):
        d.qpos[m.joint(f"hip_{leg}").qposadr[0]] = q[2 * i]
        d.qpos[m.joint(f"knee_{leg}").qposadr[0]] = q[2 * i + 1] - q[2 * i]
    mujoco.mj_forward(m, d)


def test_fk_matches_the_simulators_foot_sites(sim) -> None:
    m, d = sim
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = rng.uniform(-2.0, 2.0, 8)
        set_pose(m, d, q, rng.normal(size=4))
        rot = d.xmat[m.body("trunk").id].reshape(3, 3)
        origin = d.xpos[m.body("trunk").id]
        feet_sim = np.array([d.site(f"foot_{leg}").xpos for leg in robot.LEG_NAMES])
        np.testing.assert_allclose((feet_sim - origin) @ rot, kin.feet_body(q), atol=1e-6)


def test_ik_recovers_the_simulators_joint_angles_from_its_foot_sites(sim) -> None:
    """Eqs. 2.7-2.15, vectorised and in floats, invert MuJoCo's kinematics (knee-inside)."""
    m, d = sim
    rng = np.random.default_rng(6)
    for _ in range(50):
        q1 = rng.uniform(-0.8, 0.8, 4)
        knee = rng.uniform(0.2, 1.8, 4) * np.asarray(robot.KNEE_INSIDE_SIGN)
        q = np.stack([q1, q1 + knee], axis=1).ravel()
        set_pose(m, d, q, rng.normal(size=4))
        rot = d.xmat[m.body("trunk").id].reshape(3, 3)
        origin = d.xpos[m.body("trunk").id]
        feet = (np.array([d.site(f"foot_{leg}").xpos for leg in robot.LEG_NAMES]) - origin) @ rot
        np.testing.assert_allclose(kin.feet_ik(feet), q, atol=1e-6)
        rel = feet - robot.SHOULDER_POSITIONS
        flt = [
            kin.leg_ik_value(x, z, sign)
            for (x, _, z), sign in zip(rel.tolist(), robot.KNEE_INSIDE_SIGN, strict=True)
        ]
        np.testing.assert_allclose(np.ravel(flt), q, atol=1e-6)


def test_fk_in_the_heading_frame_uses_the_tab_2_1_attitude(sim) -> None:
    m, d = sim
    rng = np.random.default_rng(2)
    for _ in range(20):
        q = rng.uniform(-1.5, 1.5, 8)
        roll, pitch, yaw = rng.uniform(-0.4, 0.4, 3)
        rot = kin.rot_x(roll) @ kin.rot_y(pitch)
        rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, (rz @ rot).ravel())
        set_pose(m, d, q, quat)
        origin = d.xpos[m.body("trunk").id]
        feet_sim = np.array([d.site(f"foot_{leg}").xpos for leg in robot.LEG_NAMES]) - origin
        np.testing.assert_allclose(feet_sim @ rz, kin.feet_heading(q, roll, pitch), atol=1e-6)


def test_center_of_mass_matches_the_simulator(sim) -> None:
    m, d = sim
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(-2.0, 2.0, 8)
        set_pose(m, d, q, rng.normal(size=4))
        rot = d.xmat[m.body("trunk").id].reshape(3, 3)
        com = (d.subtree_com[m.body("trunk").id] - d.xpos[m.body("trunk").id]) @ rot
        # the rotors' token masses (8 x 0.1 g at the shoulders) are the only difference
        np.testing.assert_allclose(com, kin.center_of_mass_body(q), atol=2e-6)
        trig = kin.leg_trig_values(q.tolist())  # the controller's float path
        np.testing.assert_allclose(com, kin.center_of_mass_values(trig), atol=2e-6)


def test_leg_gravity_torques_match_the_simulators_bias_forces() -> None:
    m = bm.build_model("sea", fixed_base=True)
    d = mujoco.MjData(m)
    rng = np.random.default_rng(4)
    for _ in range(20):
        q = rng.uniform(-2.0, 2.0, 8)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        for i, leg in enumerate(robot.LEG_NAMES):
            d.qpos[m.joint(f"hip_{leg}").qposadr[0]] = q[2 * i]
            d.qpos[m.joint(f"knee_{leg}").qposadr[0]] = q[2 * i + 1] - q[2 * i]
        mujoco.mj_forward(m, d)
        tau = kin.leg_gravity_torques(q)  # in (q1, q2); MuJoCo's dofs are (hip, knee)
        no_force = [(0.0, 0.0)] * 4  # the controller's float path, eq. 3.2 with lambda = 0
        rows = kin.trunk_rotation_rows(0.0, 0.0)
        flt = kin.equilibrium_torque_values(kin.leg_trig_values(q.tolist()), no_force, rows)
        np.testing.assert_allclose(flt, tau, rtol=0, atol=1e-12)
        for i, leg in enumerate(robot.LEG_NAMES):
            hip, knee = m.joint(f"hip_{leg}").dofadr[0], m.joint(f"knee_{leg}").dofadr[0]
            assert d.qfrc_bias[hip] == pytest.approx(tau[2 * i] + tau[2 * i + 1], abs=1e-12)
            assert d.qfrc_bias[knee] == pytest.approx(tau[2 * i + 1], abs=1e-12)


def test_contact_forces_from_spring_torques_match_the_simulator() -> None:
    """Eq. 4.5: the ground forces estimated from K (theta - q) equal MuJoCo's contact forces."""
    m = bm.build_model("sea")
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.ctrl[m.actuator("servo1_Fr").id] += 0.05  # an uneven load share
    for _ in range(8000):
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    theta = np.array(
        [d.sensor(f"motor{s}_{leg}").data[0] for leg in robot.LEG_NAMES for s in (1, 2)]
    )
    q = joint_angles(d)
    rot = d.xmat[m.body("trunk").id].reshape(3, 3)
    roll, pitch = kin.roll_pitch_from_gravity(rot[2])
    tau = kin.spring_torques(theta, q) - kin.leg_gravity_torques(q, roll, pitch)
    est = kin.foot_forces_from_torques(q, tau, roll, pitch)  # body frame, [f_x, f_z]
    f6 = np.zeros(6)
    measured = np.zeros((4, 3))
    for i in range(d.ncon):
        leg = [m.geom(f"foot_{n}").id for n in robot.LEG_NAMES].index(d.contact.geom[i][1])
        mujoco.mj_contactForce(m, d, i, f6)
        frame = d.contact.frame[i].reshape(3, 3)
        measured[leg] += frame.T @ f6[:3]  # contact frame -> world, force on the foot
    measured_body = measured @ rot
    np.testing.assert_allclose(est[:, 1], measured_body[:, 2], atol=0.02)  # N, of ~6 N
    np.testing.assert_allclose(est[:, 0], measured_body[:, 0], atol=0.02)
    heading = kin.ground_forces(theta, q, roll, pitch)  # the controller's float path
    np.testing.assert_allclose(heading[:, 2], measured[:, 2], atol=0.02)  # z is the world's
    assert abs(est[0, 1] - est[1, 1]) > 0.1  # the load share is uneven indeed


def test_task_coordinates_from_sensors_match_the_true_pose_on_flat_ground() -> None:
    m = bm.build_model("sea")
    d = mujoco.MjData(m)
    rng = np.random.default_rng(5)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.ctrl[:] += rng.uniform(-0.08, 0.08, m.nu)  # lean the trunk into a random pose
    for _ in range(6000):
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    q = joint_angles(d)
    rot = d.xmat[m.body("trunk").id].reshape(3, 3)
    roll, pitch = kin.roll_pitch_from_gravity(rot[2])
    task = kin.task_coordinates(q, roll, pitch)
    origin = d.xpos[m.body("trunk").id]
    soles = np.array([d.site(f"foot_{leg}").xpos for leg in robot.LEG_NAMES])
    soles[:, 2] -= robot.FOOT_RADIUS
    w = kin.diagonal_intersection(soles[:, :2])
    assert abs(roll) + abs(pitch) > 0.01  # a non-trivial pose
    yaw = np.arctan2(-rot[0, 1], rot[1, 1])  # the heading frame is the world turned by yaw
    heading_x = np.array([np.cos(yaw), np.sin(yaw)])
    assert task[0] == pytest.approx((origin[:2] - w) @ heading_x, abs=1e-6)  # x_b
    assert task[1] == pytest.approx(origin[2], abs=1e-4)  # z_b above the ground, m
    np.testing.assert_allclose(task[4:], kin.side_lengths(soles[:, :2]), atol=1e-6)
