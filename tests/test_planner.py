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
