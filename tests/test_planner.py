"""Step planner (thesis ch. 4) and the workspace analysis, from kinematics and joint limits."""

from __future__ import annotations

import math

import matplotlib.image
import numpy as np
import pytest

from bert_gym import kinematics as kin
from bert_gym import robot
from policies.crawl import equilibrium as ve
from policies.crawl import planner, workspace
from policies.crawl.params import JOINT_MARGIN, REACH_FRACTION


def rectangle_feet() -> np.ndarray:
    feet = robot.SHOULDER_POSITIONS.copy()
    feet[:, 2] = robot.FOOT_RADIUS
    return feet


def test_gait_sequence_and_critical_edges_follow_section_4_2_and_tab_4_3() -> None:
    order = [planner.next_leg(planner.FL)]
    for _ in range(3):
        order.append(planner.next_leg(order[-1]))
    assert order == [planner.RR, planner.FR, planner.RL, planner.FL]
    assert planner.CRITICAL_EDGE[planner.RR] == (planner.RL, planner.FR)
    assert planner.CRITICAL_EDGE[planner.FL] == (planner.RL, planner.FR)


def test_shift_for_margin_reaches_the_threshold_on_the_tab_4_3_edge() -> None:
    feet = rectangle_feet()
    x, margin = planner.shift_for_margin(feet, planner.RR, 0.0, 0.14, 0.03)
    assert margin == pytest.approx(0.03, abs=1e-9)
    cog, centres = planner.cog_of(ve.Pose(x, 0.14), feet)
    soles = centres[:, :2]
    check = kin.stability_margin(cog[:2], soles[[planner.FR, planner.FL, planner.RL]])
    assert check == pytest.approx(0.03, abs=1e-9)  # Def. 4.3 agrees on the triangle
    # the planning probe: a margin of about 0.47 x the shift along x on a rectangle
    assert margin / x == pytest.approx(0.47, abs=0.03)


def test_body_height_limits_alg_3() -> None:
    feet = rectangle_feet()
    limits = planner.body_height_limits(feet, 0.0)
    reach = REACH_FRACTION * (robot.L_THIGH + robot.L_SHANK)
    assert limits.z_max == pytest.approx(robot.FOOT_RADIUS + reach, abs=1e-12)  # feet under
    assert limits.feasible and limits.z_min < limits.z_max
    # at z_min the inner hip limits (60 deg less 3 deg) are what stops the descent
    q = kin.feet_ik(feet - [0.0, 0.0, limits.z_min])
    assert planner.joint_limits_hit(q[None], JOINT_MARGIN)[0]
    assert JOINT_MARGIN == pytest.approx(math.radians(3.0))
    q_above = kin.feet_ik(feet - [0.0, 0.0, limits.z_min + 0.0005])
    assert not planner.joint_limits_hit(q_above[None], JOINT_MARGIN)[0]
    # far forward the band closes: error code 1
    assert not planner.body_height_limits(feet, 0.14).feasible


def test_periodic_gait_keeps_the_margin_at_every_lift_off() -> None:
    steps = planner.simulate_gait(0.05, 0.03, cycles=4)
    assert steps is not None and len(steps) == 16
    np.testing.assert_allclose([s.margin for s in steps], 0.03, atol=1e-6)
    assert all(s.limits.z_min <= s.body_z <= s.limits.z_max for s in steps)
    # periodic: the landing offsets repeat cycle after cycle
    np.testing.assert_allclose(
        [s.landing_offset for s in steps[-4:]],
        [s.landing_offset for s in steps[-8:-4]],
        atol=1e-6,
    )
    assert planner.simulate_gait(0.05, 0.08, cycles=2) is None  # beyond Bert's legs


def test_workspace_margin_map_and_plot(tmp_path) -> None:
    best = workspace.max_margin(0.05, workspace.MIDDLE, cycles=3)
    assert 0.03 <= best <= 0.045  # the thesis' 3 cm fits, the probe's ~3 cm ceiling was low
    margins = workspace.margin_map(
        [0.04, 0.05], [workspace.MIDDLE, 0.125], cycles=2, progress=False
    )
    assert margins.shape == (2, 2)
    assert margins[0, 1] == pytest.approx(workspace.max_margin(0.05, None, cycles=2))
    path = workspace.plot(
        [0.04, 0.05], [workspace.MIDDLE, 0.125], margins, tmp_path / "ws.png", chosen=(0.05, None)
    )
    image = matplotlib.image.imread(path)
    assert image.ndim == 3 and image.shape[0] > 100


def slope_feet(angle_deg: float) -> np.ndarray:
    """The rectangle of feet on a plane rising along +x at ``angle_deg``."""
    feet = rectangle_feet()
    feet[:, 2] += feet[:, 0] * math.tan(math.radians(angle_deg))
    return feet


def test_foot_plane_pitch_follows_a_slope_nose_up_negative() -> None:
    for angle in (-6.0, 0.0, 6.0):
        pitch = planner.foot_plane_pitch(slope_feet(angle))
        assert pitch == pytest.approx(-math.radians(angle), abs=1e-9)


def test_on_a_6_degree_slope_the_pitched_trunk_keeps_alg_3s_band_open() -> None:
    """Slopes (issue 9): with the trunk pitched with the feet's plane the band stays open where
    the CoG moves; with a level trunk it shrinks and closes 4 cm forward (the front legs fold
    against their inner hip limits while the rear ones stretch)."""
    feet = slope_feet(6.0)
    pitch = planner.foot_plane_pitch(feet)
    for x in (-0.04, 0.0, 0.04):
        pitched = planner.body_height_limits(feet, x, pitch=pitch)
        level = planner.body_height_limits(feet, x)
        assert pitched.z_max - pitched.z_min > level.z_max - level.z_min + 0.008
    assert planner.body_height_limits(feet, 0.04, pitch=pitch).feasible
    assert not planner.body_height_limits(feet, 0.04).feasible


def test_alg_3_band_holds_the_planned_landing_point() -> None:
    """Alg. 3 with the next swing's landing point (issue 9): a landing far ahead and low
    lowers z_max (the leg must reach it), and one beyond reach closes the band."""
    feet = rectangle_feet()
    alone = planner.body_height_limits(feet, 0.0)
    landing = feet[planner.FR] + [0.06, 0.0, -0.005]
    both = planner.body_height_limits(feet, 0.0, extra=((planner.FR, landing),))
    assert both.z_max < alone.z_max - 0.005
    far = feet[planner.FR] + [0.2, 0.0, 0.0]
    assert not planner.body_height_limits(feet, 0.0, extra=((planner.FR, far),)).feasible


def test_plan_move_reaches_the_margin_inside_the_band() -> None:
    feet = rectangle_feet()

    def landing(x: float, pitch: float) -> np.ndarray:
        return np.array([x - 0.15 + 0.03, -0.09, robot.FOOT_RADIUS - 0.005])

    plan = planner.plan_move(feet, np.zeros(4), planner.RR, 0.0, 0.13, 0.03, (0.0, 0.0), landing)
    assert plan is not None and plan.margin == pytest.approx(0.03, abs=1e-4)
    assert plan.limits.z_min <= plan.z <= plan.limits.z_max
    assert plan.landing_x == pytest.approx(plan.x - 0.12)
    assert (
        planner.plan_move(feet, np.zeros(4), planner.RR, 0.0, 0.13, 0.09, (0.0, 0.0), landing)
        is None
    )


def reference_contact_forces(soles: np.ndarray, cog: np.ndarray, sel, a: float) -> np.ndarray:
    """The minimum of ``f^T W f`` subject to ``A f = b`` (force and moment balance, eq. 3.15's
    load row) by a generic dense solve of the KKT system."""
    n = len(soles)
    arm = soles - cog
    rows = [np.kron(np.ones(n), e) for e in np.eye(3)]  # force sums
    for axis in np.eye(3):  # moments about the CoG: axis . (arm x f)
        rows.append(np.cross(axis, arm).ravel() * -1.0)
    b = [0.0, 0.0, robot.M_TOTAL * robot.GRAVITY, 0.0, 0.0, 0.0]
    if sel is not None:
        c = np.full(n, a + 1.0)
        c[sel] = a - 3.0
        rows.append(np.kron(c, [0.0, 0.0, 1.0]))
        b.append(0.0)
    A = np.array(rows)
    w_inv = np.tile([1.0, 1.0, 1e6], n)
    mu = np.linalg.solve((A * w_inv) @ A.T, np.array(b))
    return (w_inv * (A.T @ mu)).reshape(n, 3)


def test_contact_forces_are_the_minimum_tangential_force_solution() -> None:
    """The closed-form Schur complement of ``equilibrium.contact_forces`` equals a generic KKT
    solve, with three contacts and with four (eq. 3.15); collinear feet are singular."""
    rng = np.random.default_rng(7)
    for trial in range(60):
        soles = rectangle_feet() + rng.uniform(-0.03, 0.03, (4, 3)) * [1.0, 1.0, 0.3]
        cog = np.array([*rng.uniform(-0.04, 0.04, 2), 0.13])
        if trial % 2:
            legs, sel, a = [0, 1, 2, 3], int(rng.integers(4)), float(rng.uniform(-1.0, 1.0))
        else:
            legs, sel, a = sorted(rng.choice(4, 3, replace=False)), None, 0.0
        forces, regular = ve.contact_forces(soles[legs], cog, sel, a)
        assert regular
        expected = reference_contact_forces(soles[legs], cog, sel, a)
        np.testing.assert_allclose(forces, expected, rtol=0, atol=1e-9)
        assert forces[:, 2].sum() == pytest.approx(robot.M_TOTAL * robot.GRAVITY, abs=1e-9)
    line = np.array([[0.1, -0.05, 0.0], [0.0, 0.0, 0.0], [-0.1, 0.05, 0.0]])
    _, regular = ve.contact_forces(line + [0.0, 0.0, 0.01], [0.0, 0.01, 0.13])
    assert not regular


def reference_place_legs(pose: ve.Pose, feet: np.ndarray, psi: np.ndarray, iterations=3):
    """``place_legs`` step by step with the vectorised kinematics: each iteration rolls the feet
    with the last shank angles, fits B's y by least squares, solves the legs (eqs. 2.7-2.15)."""
    rot = kin.trunk_rotation(pose.roll, pose.pitch)
    body, target, q = np.array([pose.x, 0.0, pose.z]), feet.copy(), np.zeros(8)
    for it in range(iterations):
        if it > 0:
            target = ve.rolled_feet(feet, psi, q, pose.pitch)
        rel = (target - body) @ rot
        rel[:, 1] = robot.SHOULDER_POSITIONS[:, 1]
        body[1] = np.mean(target[:, 1] - (rel @ rot.T)[:, 1])
        q = kin.feet_ik((target - body) @ rot)
    return q, body, target


def test_place_legs_is_the_rolling_fixed_point_of_the_least_squares_legs() -> None:
    rng = np.random.default_rng(8)
    for _ in range(30):
        feet = rectangle_feet() + rng.uniform(-0.02, 0.02, (4, 3))
        pose = ve.Pose(*rng.uniform(-0.02, 0.02, 1), 0.13, *rng.uniform(-0.1, 0.1, 2))
        psi = rng.uniform(-0.5, 0.5, 4)
        q, body, centres, reachable = ve.place_legs(pose, feet, psi, np.ones(4, bool))
        q_ref, body_ref, centres_ref = reference_place_legs(pose, feet, psi)
        assert reachable
        np.testing.assert_allclose(q, q_ref, rtol=0, atol=1e-12)
        np.testing.assert_allclose(body, body_ref, rtol=0, atol=1e-15)
        np.testing.assert_allclose(centres, centres_ref, rtol=0, atol=1e-15)
        cog, _ = planner.cog_of(pose, feet, psi)
        expected = body_ref + kin.trunk_rotation(pose.roll, pose.pitch) @ kin.center_of_mass_body(
            q_ref
        )
        np.testing.assert_allclose(cog, expected, rtol=0, atol=1e-15)
    assert not ve.place_legs(ve.Pose(0.0, 0.4), rectangle_feet())[3]  # legs far too short


def test_body_height_limits_search_the_whole_depth() -> None:
    """Alg. 3's z_min is the first height of the 0.5 mm grid with a joint limit hit, however deep
    (the search looks at the first few centimetres first)."""
    feet = rectangle_feet()
    for x, depth in ((0.0, 0.12), (0.03, 0.12), (-0.05, 0.2), (0.0, 0.01)):
        limits = planner.body_height_limits(feet, x, depth=depth)
        zs = limits.z_max - 0.0005 * np.arange(int(depth / 0.0005) + 1)
        hit = [
            planner.joint_limits_hit(kin.feet_ik(feet - [x, 0.0, z])[None], JOINT_MARGIN)[0]
            for z in zs
        ]
        first = int(np.argmax(hit)) if any(hit) else len(zs) - 1
        assert limits.z_min == pytest.approx(zs[first], abs=1e-12)


def test_feasible_landing_offsets_are_cached_and_immutable() -> None:
    args = (0.05, 0.03, 0.02, REACH_FRACTION, JOINT_MARGIN)
    first = planner.feasible_landing_offsets(*args)
    hits = planner.feasible_landing_offsets.cache_info().hits
    assert planner.feasible_landing_offsets(*args) is first  # no second gait simulation
    assert planner.feasible_landing_offsets.cache_info().hits == hits + 1
    offsets, margin = first
    assert isinstance(offsets, tuple) and len(offsets) == 4 and margin == pytest.approx(0.03)
