"""Kinematics and statics of thesis ch. 2 in pure numpy (no simulator)."""

from __future__ import annotations

import numpy as np
import pytest

from bert_gym import kinematics as kin
from bert_gym import robot, support
from policies.crawl import planner

RNG_SEED = 20170101


def random_reachable_feet(rng: np.random.Generator, n: int) -> np.ndarray:
    """Foot positions (x, z) relative to a shoulder with reach in [0.03, 0.155] m, below it."""
    reach = rng.uniform(0.03, 0.155, n)
    angle = rng.uniform(-1.2, 1.2, n)  # from -z
    return np.stack([-reach * np.sin(angle), -reach * np.cos(angle)], axis=-1)


@pytest.mark.parametrize("knee_sign", [-1.0, 1.0])
def test_fk_of_ik_round_trips(knee_sign: float) -> None:
    rng = np.random.default_rng(RNG_SEED)
    xz = random_reachable_feet(rng, 2000)
    q = kin.leg_ik(xz[:, 0], xz[:, 1], knee_sign)
    assert np.all(np.sign(q[:, 1] - q[:, 0]) == knee_sign)  # the asked knee branch
    np.testing.assert_allclose(kin.leg_fk(q[:, 0], q[:, 1]), xz, rtol=0, atol=1e-9)


def test_ik_of_fk_round_trips_in_both_configurations() -> None:
    rng = np.random.default_rng(RNG_SEED + 1)
    q1 = rng.uniform(-1.5, 1.5, 1000)
    knee = rng.uniform(0.05, 2.0, 1000) * rng.choice([-1.0, 1.0], 1000)
    xz = kin.leg_fk(q1, q1 + knee)
    q = kin.leg_ik(xz[:, 0], xz[:, 1], np.sign(knee))
    np.testing.assert_allclose(q[:, 0], q1, atol=1e-9)
    np.testing.assert_allclose(q[:, 1] - q[:, 0], knee, atol=1e-9)


def test_knee_inside_nominal_stance_matches_design_numbers() -> None:
    feet = robot.SHOULDER_POSITIONS + [0.0, 0.0, -0.12]
    q = kin.feet_ik(feet).reshape(4, 2)
    np.testing.assert_allclose(np.degrees(q[0]), [41.41, -41.41], atol=0.01)  # front
    np.testing.assert_allclose(np.degrees(q[3]), [-41.41, 41.41], atol=0.01)  # rear
    knees = kin.knees_body(q.ravel())
    # knee-inside: front knees behind their shoulders, rear knees ahead of theirs
    assert np.all(knees[:2, 0] < robot.SHOULDER_POSITIONS[:2, 0])
    assert np.all(knees[2:, 0] > robot.SHOULDER_POSITIONS[2:, 0])


def test_leg_jacobian_matches_finite_differences() -> None:
    rng = np.random.default_rng(RNG_SEED + 2)
    eps = 1e-6
    for q1, q2 in rng.uniform(-2.0, 2.0, (50, 2)):
        jac = kin.leg_jacobian(q1, q2)
        fd = np.stack(
            [
                (kin.leg_fk(q1 + eps, q2) - kin.leg_fk(q1 - eps, q2)) / (2 * eps),
                (kin.leg_fk(q1, q2 + eps) - kin.leg_fk(q1, q2 - eps)) / (2 * eps),
            ],
            axis=-1,
        )
        np.testing.assert_allclose(jac, fd, atol=1e-9)


def test_gravity_torques_are_the_gradient_of_the_legs_potential() -> None:
    rng = np.random.default_rng(RNG_SEED + 3)

    def potential(q: np.ndarray, roll: float, pitch: float) -> float:
        ql = q.reshape(4, 2)
        knee = kin.knee_fk(ql[:, 0])
        foot = kin.leg_fk(ql[:, 0], ql[:, 1])
        rot = kin.trunk_rotation(roll, pitch)
        u = 0.0
        for mass, mid in ((robot.M_THIGH, 0.5 * knee), (robot.M_SHANK, 0.5 * (knee + foot))):
            pts = np.stack([mid[:, 0], np.zeros(4), mid[:, 1]], axis=-1) @ rot.T
            u += mass * robot.GRAVITY * pts[:, 2].sum()
        return u

    eps = 1e-6
    for _ in range(10):
        q = rng.uniform(-1.5, 1.5, 8)
        roll, pitch = rng.uniform(-0.3, 0.3, 2)
        grad = np.array(
            [
                (potential(q + eps * e, roll, pitch) - potential(q - eps * e, roll, pitch))
                / (2 * eps)
                for e in np.eye(8)
            ]
        )
        np.testing.assert_allclose(kin.leg_gravity_torques(q, roll, pitch), grad, atol=1e-9)


def test_foot_forces_and_torques_are_inverse_maps() -> None:
    rng = np.random.default_rng(RNG_SEED + 4)
    q = kin.feet_ik(robot.SHOULDER_POSITIONS + rng.uniform(-0.03, 0.03, (4, 3)) - [0, 0, 0.11])
    forces = rng.uniform(-5.0, 5.0, (4, 2))
    tau = kin.torques_from_foot_forces(q, forces, 0.1, -0.2)
    np.testing.assert_allclose(kin.foot_forces_from_torques(q, tau, 0.1, -0.2), forces, atol=1e-10)


def test_support_quadrilateral_law_of_sines_and_reconstruction() -> None:
    rng = np.random.default_rng(RNG_SEED + 5)
    base = np.array([[0.15, -0.09], [0.15, 0.09], [-0.15, 0.09], [-0.15, -0.09]])
    for _ in range(20):
        feet = base + rng.uniform(-0.04, 0.04, (4, 2))
        quad = kin.support_quadrilateral(feet)
        np.testing.assert_allclose(quad.p, np.linalg.norm(feet - quad.origin, axis=1), atol=1e-12)
        np.testing.assert_allclose(
            quad.d, np.linalg.norm(np.roll(feet, -1, axis=0) - feet, axis=1), atol=1e-12
        )
        np.testing.assert_allclose(
            kin.quadrilateral_feet(quad.origin, quad.gamma, quad.p), feet, atol=1e-12
        )
        assert quad.alpha.sum() == pytest.approx(2 * np.pi)


def test_diagonal_intersection_of_a_rectangle_is_its_centre() -> None:
    feet = robot.SHOULDER_POSITIONS[:, :2] + [0.02, 0.0]
    np.testing.assert_allclose(kin.diagonal_intersection(feet), [0.02, 0.0], atol=1e-15)
    with pytest.raises(ValueError, match="degenerate"):
        kin.diagonal_intersection(np.array([[0, 0], [1, 0], [2, 0], [3, 0.0]]))


def test_stability_margin_def_4_3() -> None:
    square = np.array([[0.1, -0.1], [0.1, 0.1], [-0.1, 0.1], [-0.1, -0.1]])
    assert kin.stability_margin([0.0, 0.0], square) == pytest.approx(0.1)
    assert kin.stability_margin([0.07, 0.0], square) == pytest.approx(0.03)
    assert kin.stability_margin([0.13, 0.0], square) == pytest.approx(-0.03)
    assert kin.stability_margin([0.13, 0.14], square) == pytest.approx(-0.05)
    tri = square[[0, 1, 2]]  # Rr lifted: the edge Rl-Fr is the critical one (Tab. 4.3)
    assert kin.stability_margin([0.05, 0.0], tri) == pytest.approx(0.05 / np.sqrt(2))
    assert kin.stability_margin([0.0, 0.0], square[[0, 2]]) == pytest.approx(0.0)
    assert kin.stability_margin([0.0, 0.0], np.zeros((0, 2))) == -np.inf
    assert kin.stability_margin is support.stability_margin  # re-exported, as cross
    assert kin.cross is support.cross and kin.length is support.length


def test_triangle_margin_eq_4_4_and_alg_2_agree_with_def_4_3_on_the_critical_edge() -> None:
    fr, fl, rl = np.array([0.15, -0.09]), np.array([0.15, 0.09]), np.array([-0.15, 0.09])
    # up to x = 0.09 the diagonal Rl-Fr is the nearest edge; beyond, the front edge is nearer
    # and eq. 4.4 (which only looks at the Tab. 4.3 edge) over-estimates Def. 4.3
    for x in np.linspace(-0.1, 0.09, 11):
        p = np.array([x, 0.0])
        margin = planner.triangle_margin(p, (rl, fr), fl)
        assert margin == pytest.approx(kin.stability_margin(p, np.stack([fr, fl, rl])), abs=1e-12)


def test_task_coordinates_of_the_nominal_stance() -> None:
    feet = robot.SHOULDER_POSITIONS + [0.0, 0.0, -0.12]
    q = kin.feet_ik(feet)
    task = kin.task_coordinates(q, 0.0, 0.0)
    np.testing.assert_allclose(
        task, [0.0, 0.12 + robot.FOOT_RADIUS, 0, 0, 0.18, 0.30, 0.18, 0.30], atol=1e-12
    )


def test_roll_pitch_from_gravity_inverts_the_tab_2_1_rotation() -> None:
    rng = np.random.default_rng(RNG_SEED + 6)
    for roll, pitch, yaw in rng.uniform(-1.0, 1.0, (20, 3)):
        rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1.0]])
        rot = rz @ kin.trunk_rotation(roll, pitch)
        got = kin.roll_pitch_from_gravity(rot[2])
        np.testing.assert_allclose(got, [roll, pitch], atol=1e-12)


def test_bad_joint_array_shape_is_rejected() -> None:
    with pytest.raises(ValueError, match="shape"):
        kin.feet_body(np.zeros(7))


def random_stance_q(rng: np.random.Generator) -> np.ndarray:
    """Joint angles (8,) of feet scattered around the nominal stance, knee-inside."""
    return kin.feet_ik(robot.SHOULDER_POSITIONS + rng.uniform(-0.03, 0.03, (4, 3)) - [0, 0, 0.11])


def test_the_float_paths_equal_the_vectorised_functions() -> None:
    """The controller's Python-float paths evaluate the same formulas as the numpy API."""
    rng = np.random.default_rng(RNG_SEED + 7)
    xz = np.vstack([random_reachable_feet(rng, 200), [[0.0, -0.3], [0.2, 0.0]]])  # 2 beyond reach
    for knee_sign in (-1.0, 1.0):
        vec = kin.leg_ik(xz[:, 0], xz[:, 1], knee_sign)
        flt = [kin.leg_ik_value(x, z, knee_sign) for x, z in xz.tolist()]
        np.testing.assert_allclose(flt, vec, rtol=0, atol=1e-12)
    assert np.isnan(kin.leg_ik_value(float("nan"), -0.1, 1.0)).all()  # as np.clip keeps nan
    for _ in range(20):
        q = rng.uniform(-2.0, 2.0, 8)
        roll, pitch = rng.uniform(-0.4, 0.4, 2)
        trig = kin.leg_trig_values(q.tolist())
        np.testing.assert_allclose(
            kin.center_of_mass_values(trig), kin.center_of_mass_body(q), rtol=0, atol=1e-15
        )
        forces = rng.uniform(-5.0, 5.0, (4, 2))
        rows = kin.trunk_rotation_rows(roll, pitch)
        expected = kin.torques_from_foot_forces(q, forces, roll, pitch) + kin.leg_gravity_torques(
            q, roll, pitch
        )
        got = kin.equilibrium_torque_values(trig, forces.tolist(), rows)
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-13)


def test_ground_forces_are_eq_4_5_in_the_heading_frame() -> None:
    """``ground_forces`` (Python floats) equals eq. 4.5 through the vectorised functions:
    ``-J^-T`` of the spring torques less the legs' weight, turned to the heading frame."""
    rng = np.random.default_rng(RNG_SEED + 8)
    for _ in range(20):
        q = random_stance_q(rng)
        theta = q + rng.uniform(-0.1, 0.1, 8)
        roll, pitch = rng.uniform(-0.3, 0.3, 2)
        tau = kin.spring_torques(theta, q) - kin.leg_gravity_torques(q, roll, pitch)
        jac = kin.sole_jacobians(q, roll, pitch)
        f = -np.linalg.solve(np.swapaxes(jac, -1, -2), tau.reshape(4, 2, 1))[..., 0]
        body = np.stack([f[:, 0], np.zeros(4), f[:, 1]], axis=-1)
        expected = body @ kin.trunk_rotation(roll, pitch).T
        np.testing.assert_allclose(kin.ground_forces(theta, q, roll, pitch), expected, atol=1e-12)
        np.testing.assert_allclose(kin.foot_forces_from_torques(q, tau, roll, pitch), f, atol=1e-12)
