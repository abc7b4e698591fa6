"""The re-plan that replaces error code 1 (issue 25, :mod:`policies.crawl.replan`).

Planner-level cases are stances the expert met and stopped on before the re-plan existed (the
re-estimated feet map, m in F, the shank angles psi, rad, and the body (x, z), m, rounded to
0.1 mm and 1e-4 rad); the walks check in MuJoCo that what the planner promises is what
happens.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import bert_gym  # noqa: F401  (registers the envs)
from bert_gym import kinematics as kin
from bert_gym import robot as bert
from policies.crawl import equilibrium as ve
from policies.crawl import planner, replan
from policies.crawl.fsm import Error
from policies.crawl.params import GaitParams
from policies.crawl.policy import CrawlPolicy
from policies.harness import run_episode

FR, FL, RL, RR = range(4)
# A 15 mm step up with the step down 0.3 m on (benchmarks/frontier.py's step row, seed 9000),
# t = 98 s: Fr is down past the far edge, Fl and Rr on the platform, Rl before it.
STEP_15MM = (
    np.array(
        [
            [0.7205, -0.0899, 0.0148],
            [0.6757, 0.0899, 0.0298],
            [0.3812, 0.0901, 0.0148],
            [0.4266, -0.0902, 0.0298],
        ]
    ),
    np.array([-0.6972, -0.8094, 0.29, -0.063]),
    (0.4995, 0.1522),
)
# 15 mm noise (seed 9005), where the expert first had no plan for Fl, the next leg.
NOISE_15MM = (
    np.array(
        [
            [0.8335, -0.0899, 0.0112],
            [0.8017, 0.0901, 0.0112],
            [0.5947, 0.0901, 0.0045],
            [0.5593, -0.0899, 0.0209],
        ]
    ),
    np.array([-0.207, 0.1867, 0.4786, 0.9148]),
    (0.7326, 0.1372),
)
THESIS_PLANNER = {"replan_shifts": (), "replan_pitches": ()}


def _pattern(leg: int, params: GaitParams) -> replan.Nominal:
    """Where the default gait at ``params``' stride lands ``leg`` (Fig. 4.22)."""
    offsets = planner.landing_offsets(
        params.step_length, params.sm_threshold, params.reach_fraction, params.joint_margin
    )
    return replan.on_pattern(float(kin.constants(bert.THESIS).shoulders[leg, 0]), offsets[leg])


def _within_limits(plan: planner.MovePlan, feet: np.ndarray) -> bool:
    """The legs at ``plan``'s target on ``feet`` keep Tab. 4.1 less the joint margin."""
    q, _, _, reachable = ve.place_legs(ve.Pose(plan.x, plan.z, plan.roll, plan.pitch), feet)
    return bool(reachable) and not planner.joint_limits_hit(q[None], GaitParams().joint_margin)[0]


def test_a_nose_up_trunk_lifts_the_rear_foot_between_two_edges() -> None:
    """The feet's plane is level (the diagonal Fr-Rl is down, Fl-Rr up), so Move CoG tries only
    a level trunk, where the CoG cannot pass the diagonal Rr-Fl: Rl is at the end of its reach
    and Fl's hip past its limit. A trunk pitched nose up lowers the rear shoulders and turns
    the front hips back: Rl can be lifted at the full 3 cm margin."""
    feet, psi, start = STEP_15MM
    p = GaitParams()
    nominal = _pattern(RL, p)
    assert abs(planner.foot_plane_pitch(feet)) < math.radians(0.5)
    assert replan.search_move(p, feet, psi, RL, start, nominal) is None
    found = replan.find_replacement(p, feet, psi, RL, start, nominal)
    assert found is not None and (found.leg, found.shift, found.blocked) == (RL, 0.0, RL)
    plan = found.plan
    assert plan.pitch < -math.radians(2.0)  # nose up (Tab. 2.1: nose down is positive)
    assert plan.margin == pytest.approx(p.sm_threshold, abs=1e-4)
    assert plan.limits.z_min <= plan.z <= plan.limits.z_max
    assert _within_limits(plan, feet)


def test_a_re_placed_foot_frees_the_blocked_leg() -> None:
    """Fl cannot be lifted at any margin, pitch or step; stepping Rl 2 cm back first shortens
    the diagonal Rl-Fr's lead, after which Fl's step is planned on the stance that results."""
    feet, psi, start = NOISE_15MM
    p = GaitParams()
    nominal = _pattern(FL, p)
    assert replan.search_move(p, feet, psi, FL, start, nominal) is None
    assert replan.search_wide(p, feet, psi, FL, start, nominal) is None
    found = replan.find_replacement(p, feet, psi, FL, start, nominal)
    assert found is not None and found.leg != FL and found.blocked == FL
    assert found.leg in planner.CRITICAL_EDGE[FL] and found.shift < 0
    assert found.plan.landing_x == pytest.approx(feet[found.leg, 0] + found.shift, abs=1e-9)
    assert found.plan.margin >= p.sm_min - 1e-9
    after = feet.copy()
    after[found.leg, 0] = found.plan.landing_x
    searched = replan.search_wide(p, after, psi, FL, (found.plan.x, found.plan.z), nominal)
    assert searched is not None
    then = searched[0]
    assert then.margin >= p.sm_min - 1e-9 and _within_limits(then, after)
    # without shifts only the pitches are tried, and they do not help here
    assert (
        replan.find_replacement(GaitParams(replan_shifts=()), feet, psi, FL, start, nominal) is None
    )


def test_candidates_try_the_critical_edge_first() -> None:
    order = list(replan.candidates(RL, (-0.02, 0.02)))
    assert [leg for leg, _ in order] == [RR, RR, FL, FL, FR, FR]  # Tab. 4.3: Rl's edge Rr-Fl
    assert [s for _, s in order[:2]] == [-0.02, 0.02]


def test_replan_pitches_offset_the_plane_bounded_and_new() -> None:
    p = GaitParams(replan_pitches=(-0.05, 0.05, -0.5), max_pitch=0.2)
    feet = STEP_15MM[0]
    base = replan.plane_pitch(p, feet)
    got = replan.replan_pitches(p, feet)
    assert got == pytest.approx((base - 0.05, base + 0.05, -0.2))
    assert replan.replan_pitches(GaitParams(replan_pitches=(0.0,)), feet) == ()


@pytest.mark.parametrize(
    ("field", "value"),
    [("replan_shifts", (0.2,)), ("replan_pitches", (1.0,)), ("max_replans", -1)],
)
def test_gait_params_reject_bad_replan_values(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=field):
        GaitParams(**{field: value})


def _climb(height: float, **params: object) -> tuple[object, CrawlPolicy]:
    env = gym.make(
        "BertCrawl-v0",
        terrain={"kind": "step", "height": height, "x": 0.4, "depth": None},
        time_limit=250.0,
    )
    policy = CrawlPolicy(**params)
    out = run_episode(env, policy, seed=0, until=lambda info: info["trunk_position"][0] > 0.7)
    env.close()
    return out, policy


def test_the_re_plan_climbs_the_step_the_thesis_planner_stops_at() -> None:
    """A 3 cm step that stays up (23 % of the trunk height; the thesis planner stops before
    it with error code 1, ``tests/test_policy.py``): with the re-plan the rear feet follow the
    front ones up, every lift-off at a true margin of at least 2.5 cm, and the trunk walks on
    past x = 0.7 m, 3 cm higher than it started."""
    out, policy = _climb(0.03)
    assert out.error == Error.NONE and not out.terminated
    assert out.trunk_position[-1][0] > 0.7
    assert out.trunk_position[-1][2] - out.trunk_position[0][2] > 0.025
    assert out.margins.min() >= 0.025
    assert policy.telemetry[0].replans >= 1


def test_the_default_expert_crosses_a_15_mm_step_up_and_down() -> None:
    """Issue 25's case in MuJoCo: a 15 mm step (12 % of the trunk height) up at 0.4 m and down
    0.3 m on, which stopped the expert with error 1 at trunk x = 0.49 m on every seed
    (docs/evaluate.md, the crossing frontier). With the re-plan the default expert crosses it,
    every lift-off at a true margin of at least 2.5 cm, having re-planned at least once."""
    env = gym.make(
        "BertCrawl-v0",
        terrain={"kind": "step", "height": 0.015, "depth": 0.3, "seed": 9000},
        time_limit=300.0,
        terminate_on_success=True,
    )
    policy = CrawlPolicy()
    out = run_episode(env, policy, seed=9000)
    env.close()
    assert out.is_success and out.error == Error.NONE
    assert out.margins.min() >= 0.025
    assert policy.telemetry[0].replans >= 1
