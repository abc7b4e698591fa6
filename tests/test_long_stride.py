"""The optimal crawl of the thesis' reference [1] where the legs reach (issue 22, item 4).

McGhee and Frank's optimal crawl places each rear foot in the footprint of the front foot on
the same side (thesis ch. 4.2); ch. 6 claims a leg to trunk length ratio of about 3/4 is enough
for it. The stride at which the periodic gait does that, the longest stride the kinematics
allow, the knee clearance in Alg. 3's band that long legs need and Load's share on a stretched
stance are each checked here: against the planner's own gait and against MuJoCo.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
from bert_gym import kinematics as kin
from bert_gym.robot import THESIS, resolve
from policies import CrawlPolicy
from policies.crawl import equilibrium as ve
from policies.crawl import landing, pace_tables, planner, workspace
from policies.crawl.gait import CrawlController
from policies.crawl.params import KNEE_CLEARANCE, GaitParams
from policies.harness import run_episode

LEGS_34 = {"thigh_length": 0.1125, "shank_length": 0.1125, "spring_stiffness": 4.0}
KNEE_OUT_34 = {**LEGS_34, "knee": "outside"}
LEGS_83_OUT = {"thigh_length": 0.125, "shank_length": 0.125, "knee": "outside"}
# the long-stride crawl that walks (docs/design-study.md): the top anchor of the shipped pace
# table, 24 cm strides with a 1.2 s swing and the fast pace's Stance, Load and swing shape, at
# the margin Alg. 3 allows there (5 cm planned)
_TABLE = pace_tables.load("long_legs_34_knee_outside")
LONG_STRIDE = {**_TABLE.anchors[-1][1], **{k: _TABLE.params[k] for k in ("sm_threshold", "sm_min")}}


def test_the_footprint_stride_is_the_body_length_less_the_gap() -> None:
    """S = l_hs - gap (m); a gap outside [0, l_hs) is refused, naming it."""
    assert workspace.footprint_stride() == pytest.approx(0.3 - workspace.FOOTPRINT_GAP)
    assert workspace.footprint_stride(gap=0.0) == pytest.approx(0.3)
    for gap in (-0.01, 0.3):
        with pytest.raises(ValueError, match="gap must be in"):
            workspace.footprint_stride(gap=gap)


def test_at_the_footprint_stride_the_rear_foot_lands_behind_the_front_one() -> None:
    """In the planner's periodic gait at the footprint stride (ratio 0.83, knee outside: a
    robot whose legs reach it) every rear foot lands ``FOOTPRINT_GAP`` behind the front foot of
    its side, the next to lift (§4.2's Rr-Fr, Rl-Fl)."""
    robot = resolve(LEGS_83_OUT)
    stride = workspace.footprint_stride(robot)
    margins = workspace.stride_margins(stride, robot)
    assert margins, "the 0.83 knee-outside legs reach the footprint"
    steps = planner.simulate_gait(stride, margins[-1], robot=robot)
    assert steps is not None
    shoulders = kin.constants(robot).shoulders
    landed: dict[int, float] = {i: float(shoulders[i, 0]) for i in range(4)}  # reset stance
    gaps = []
    for s in steps:
        landed[s.leg] = s.body_x + float(shoulders[s.leg, 0]) + s.landing_offset
        if s.leg in (planner.RR, planner.RL):
            front = planner.FR if s.leg == planner.RR else planner.FL
            gaps.append(landed[front] - landed[s.leg])
    np.testing.assert_allclose(gaps, workspace.FOOTPRINT_GAP, atol=1e-9)


def test_bert_cannot_reach_the_footprint_and_the_long_legs_can() -> None:
    """The thesis' claim, from the kinematics: Bert's longest periodic stride is 13 cm, half
    the footprint's 27.5 cm; at ratio 0.75 knee inside stops at 19 cm, knee outside reaches
    26 cm; at 0.83 knee outside the footprint is reached (benchmarks/strides.py)."""
    assert workspace.longest_stride(THESIS)[0] == pytest.approx(0.13)
    assert not workspace.stride_margins(0.14, THESIS)
    assert workspace.longest_stride(resolve(LEGS_34), upper=0.22)[0] == pytest.approx(0.19)
    assert workspace.stride_margins(0.26, resolve(KNEE_OUT_34))
    assert not workspace.stride_margins(0.27, resolve(KNEE_OUT_34))
    assert workspace.stride_margins(workspace.footprint_stride(), resolve(LEGS_83_OUT))


def test_the_knee_rise_is_the_simulator_s() -> None:
    """:func:`planner.knee_rise` (knee above the foot centre, along gravity) against MuJoCo's
    knee (the shank body's origin) and foot site, for every leg of the knee-outside long-legged
    robot after 1 s of standing with a pitched trunk (the equilibrium's pose)."""
    env = gym.make("BertCrawl-v0", terrain={"kind": "flat"}, robot=KNEE_OUT_34)
    obs, _ = env.reset(seed=0)
    robot = resolve(KNEE_OUT_34)
    policy = CrawlPolicy(robot=robot)
    for _ in range(60):
        obs, *_ = env.step(policy.predict(obs)[0])
    data = env.unwrapped.data
    names = ("Fr", "Fl", "Rl", "Rr")
    hip = np.array([data.joint(f"hip_{n}").qpos[0] for n in names])
    knee = np.array([data.joint(f"knee_{n}").qpos[0] for n in names])
    q = np.stack([hip, hip + knee], axis=1).ravel()
    rel = kin.feet_body(q, robot) - kin.constants(robot).shoulders
    rot = data.body("trunk").xmat.reshape(3, 3)
    rise = planner.knee_rise(hip, rel[:, 0], rel[:, 2], rot, robot.thigh_length)
    measured = [data.body(f"shank_{n}").xpos[2] - data.site(f"foot_{n}").xpos[2] for n in names]
    env.close()
    np.testing.assert_allclose(rise, measured, atol=1e-9)


def test_alg3_keeps_the_knees_off_the_ground(monkeypatch: pytest.MonkeyPatch) -> None:
    """Where the band's bottom would put the knees on the floor (3/4 legs knee outside, the
    feet gathered 14 cm towards the trunk's middle as in the long-stride crawl), ``z_min`` is
    the first height (0.5 mm steps) at which a knee comes within ``KNEE_CLEARANCE`` of the
    ground: 12.1 cm instead of 5.7 cm by the joint limits alone. The thesis' Bert's band at
    reset is unchanged (its knees stay far up)."""
    robot = resolve(KNEE_OUT_34)
    c = kin.constants(robot)
    feet = c.shoulders.copy()
    feet[:, 2] = robot.foot_radius
    feet[:2, 0] -= 0.14  # the front feet far behind their shoulders
    feet[2:, 0] += 0.14  # the rear ones far ahead of their hips
    limits = planner.body_height_limits(feet, 0.0, robot=robot)
    assert limits.feasible

    def lowest_knee(z: float) -> float:
        rel = feet - [0.0, 0.0, z] - c.shoulders
        q = kin.leg_ik(rel[:, 0], rel[:, 2], c.knee_signs, robot)
        rise = planner.knee_rise(q[:, 0], rel[:, 0], rel[:, 2], np.eye(3), robot.thigh_length)
        return float(np.min(rise - (robot.leg_radius - robot.foot_radius)))

    assert lowest_knee(limits.z_min) < KNEE_CLEARANCE
    assert lowest_knee(limits.z_min + 0.0005) >= KNEE_CLEARANCE
    bert = planner.body_height_limits(THESIS_FEET, 0.0)
    monkeypatch.setattr(planner, "KNEE_CLEARANCE", -1.0)  # no knee rule: Alg. 3 as the thesis
    assert planner.body_height_limits(THESIS_FEET, 0.0) == bert
    assert planner.body_height_limits(feet, 0.0, robot=robot).z_min < limits.z_min - 0.05


THESIS_FEET = np.array(
    [[0.15, -0.09, 0.01], [0.15, 0.09, 0.01], [-0.15, 0.09, 0.01], [-0.15, -0.09, 0.01]]
)  # m, the thesis' Bert at reset: feet under the shoulders


def test_load_ends_at_the_even_share_where_a_zero_would_pull() -> None:
    """§4.4.7's Load ends at a = 0 (a quarter of the weight on the landed leg). On a stance
    stretched far in front of the CoG (front feet 25 cm ahead of the trunk, rear feet under
    it) a = 0 asks a foot to pull; Load then ends at the most even share of the four feet,
    which needs none. On the nominal stance it is 0 exactly."""
    robot = resolve(KNEE_OUT_34)
    params = CrawlController(robot=robot).params
    pose = ve.Pose(0.0, 0.12)
    nominal = THESIS_FEET.copy()
    plan = landing.load_plan(params, pose, nominal, np.zeros(4), planner.FL, robot)
    assert plan.a_to == 0.0 and not plan.shared and plan.motion is None
    stretched = nominal.copy()
    stretched[:2, 0] = 0.25
    stretched[2:, 0] = -0.01
    plan = landing.load_plan(params, pose, stretched, np.zeros(4), planner.FL, robot)
    assert plan.shared and -1.0 < plan.a_to < -0.3
    at_zero = ve.solve(
        pose, stretched, np.ones(4, bool), np.zeros(4), planner.FL, 0.0, params.servo_kp, robot
    )
    assert at_zero.status == ve.NEGATIVE_LOAD


def _walk(robot: dict[str, Any], **params: Any) -> Any:
    env = gym.make(
        "BertCrawl-v0",
        terrain={"kind": "flat"},
        robot=robot,
        time_limit=120.0,
        terminate_on_success=True,
    )
    policy = CrawlPolicy(robot=robot, **params)
    trajectory = run_episode(env, policy, seed=0)
    env.close()
    return trajectory, policy.telemetry[0]


def test_the_long_stride_crawl_walks_flat_ground_faster_at_a_larger_margin() -> None:
    """The 3/4 knee-outside robot on 24 cm strides (the rear foot lands 6 cm behind the front
    foot's footprint) crosses the 0.95 m flat course in MuJoCo at 19 mm/s (Bert: 8.6 mm/s at
    2.98 cm) with every lift-off >= 4 cm inside the support triangle (planned 5), its knees
    off the ground but for two one-tick touches of the rear thigh in Move CoG (the band is
    checked at the target, not along the way), and Load ending at the even share on the
    stretched stances."""
    assert LONG_STRIDE == {
        "step_length": 0.24,
        "step_time": 1.2,
        "stance_time": 0.1,
        "load_time": 0.3,
        "swing_forward_end": 0.7,
        "sm_threshold": 0.05,
        "sm_min": 0.04,
    }
    assert _TABLE.robot == KNEE_OUT_34
    walk, telemetry = _walk(KNEE_OUT_34, **LONG_STRIDE)
    assert walk.is_success and walk.error == 0 and not walk.shank_contacts[2:]
    assert float(np.min(walk.margins)) >= 0.04
    assert walk.distance / walk.sim_time >= 0.016
    assert telemetry.load_shares > 0
    assert GaitParams(step_length=0.3).step_length == 0.3
    with pytest.raises(ValueError, match="step_length must be in"):
        GaitParams(step_length=0.31)


def test_with_the_thesis_load_end_the_long_stride_stops(monkeypatch: pytest.MonkeyPatch) -> None:
    """The counter-check: Load ending at a = 0 always (§4.4.7 as written) stops the same walk
    with error code 3 (no virtual equilibrium: a foot would have to pull) within 0.5 m."""
    monkeypatch.setattr(landing, "load_share", lambda *args: None)
    walk, _ = _walk(KNEE_OUT_34, **LONG_STRIDE)
    assert walk.error == 3 and not walk.is_success and walk.distance < 0.5
