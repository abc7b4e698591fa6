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
# A 10 deg slope up (benchmarks/frontier.py's slope row, seed 9002, replan_search "deep"),
# t = 103 s: the front feet on the slope's top, the rear ones at its foot, Rl next and no
# single re-placement of replan_shifts frees it.
SLOPE_10DEG = (
    np.array(
        [
            [0.7307, -0.0901, 0.0615],
            [0.6883, 0.0899, 0.054],
            [0.3644, 0.0899, 0.0128],
            [0.431, -0.0901, 0.0128],
        ]
    ),
    np.array([-1.2229, -1.0206, 0.706, -0.028]),
    (0.5054, 0.1477),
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


def test_the_deep_search_frees_the_blocked_leg_two_re_placements_ahead() -> None:
    """On the 10 deg slope no single re-placement gives Rl a plan ("first" stops with error
    code 1). "deep" looks two ahead: Fr 2 cm back, then Rr 4 cm back, after which Rl has a
    plan; the next Next leg, planning Rl again, finds the second re-placement itself."""
    feet, psi, start = SLOPE_10DEG
    first, deep = GaitParams(), GaitParams(replan_search="deep")
    nominal = _pattern(RL, first)
    assert replan.search_wide(first, feet, psi, RL, start, nominal) is None
    assert replan.find_replacement(first, feet, psi, RL, start, nominal) is None
    found = replan.find_replacement(deep, feet, psi, RL, start, nominal)
    assert found is not None and (found.leg, found.shift, found.blocked) == (FR, -0.02, RL)
    assert _within_limits(found.plan, feet)
    after = feet.copy()
    after[FR, 0] = found.plan.landing_x
    start2 = (found.plan.x, found.plan.z)
    assert replan.search_wide(deep, after, psi, RL, start2, nominal) is None
    second = replan.find_replacement(deep, after, psi, RL, start2, nominal)
    assert second is not None and (second.leg, second.shift) == (RR, -0.04)
    after[RR, 0] = second.plan.landing_x
    then = replan.search_wide(deep, after, psi, RL, (second.plan.x, second.plan.z), nominal)
    assert then is not None and then[0].margin >= deep.sm_min - 1e-9
    assert then[0].limits.z_min <= then[0].z <= then[0].limits.z_max  # a band 0.5 mm wide


def test_the_deep_search_keeps_the_re_placement_that_leaves_the_most_margin() -> None:
    """Of the re-placements that free Fl on the 15 mm noise, "deep" keeps the one after which
    Fl's plan has the largest margin; "first" keeps the first in :func:`candidates`' order."""
    feet, psi, start = NOISE_15MM
    p = GaitParams()
    nominal = _pattern(FL, p)
    margins = {}
    for leg, shift in replan.candidates(FL, p.replan_shifts):
        found = replan.search_wide(
            p, feet, psi, leg, start, replan.shifted(float(feet[leg, 0]), shift)
        )
        if found is None:
            continue
        after = feet.copy()
        after[leg, 0] = found[0].landing_x
        then = replan.search_wide(p, after, psi, FL, (found[0].x, found[0].z), nominal)
        if then is not None:
            margins[leg, shift] = round(then[0].margin, 4)
    assert len(margins) >= 2
    first = replan.find_replacement(p, feet, psi, FL, start, nominal)
    deep = replan.find_replacement(GaitParams(replan_search="deep"), feet, psi, FL, start, nominal)
    assert first is not None and deep is not None
    assert (first.leg, first.shift) == next(iter(margins))
    assert margins[deep.leg, deep.shift] == max(margins.values())


def test_the_deep_search_re_places_the_last_leg_only_on_the_critical_edge() -> None:
    """Tab. 4.3: Rl's edge is Rr-Fl, Fr's is Rr-Fl. Fr stepped last before Rl: moving it does
    not move Rl's edge, so "deep" leaves it to the look-ahead; Rr, last before Fr, is on Fr's
    edge and is still re-placed. "first" re-places the last leg always."""
    first, deep = GaitParams(), GaitParams(replan_search="deep")
    for last, blocked in zip(planner.GAIT_SEQUENCE, planner.GAIT_SEQUENCE[1:] + (RR,), strict=True):
        assert replan.replaces_last(first, last, blocked)
    assert not replan.replaces_last(deep, FR, RL)
    assert not replan.replaces_last(deep, FL, RR)
    assert replan.replaces_last(deep, RR, FR)
    assert replan.replaces_last(deep, RL, FL)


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
    [
        ("replan_shifts", (0.2,)),
        ("replan_pitches", (1.0,)),
        ("max_replans", -1),
        ("replan_search", "widest"),
    ],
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


def test_the_deep_search_climbs_the_10_degree_slope_where_first_stops() -> None:
    """Issue 25's goal 2 in MuJoCo, its ascent only: a 10 deg slope up, a 0.2 m top and down
    again (benchmarks/frontier.py's slope row, seed 9000's reset), on which "first" stops with
    error code 1 at trunk x = 0.48 m: the front feet on the top, the rear ones at the foot of
    the slope, Rl with no plan. With ``replan_search="deep"`` the expert walks 0.9 m, up the
    slope with all four feet and onto the way down, every lift-off at a true margin of at
    least 2.5 cm. The crossing (1.4 m, the descent included) is not asserted: on the
    frontier's seeds "deep" does not cross every descent (docs/thesis-notes.md)."""
    env = gym.make(
        "BertCrawl-v0", terrain={"kind": "slope", "angle_deg": 10.0, "seed": 9000}, time_limit=300.0
    )
    policy = CrawlPolicy(replan_search="deep")
    out = run_episode(env, policy, seed=2448784655, until=lambda info: info["distance"] >= 0.9)
    env.close()
    assert out.distance >= 0.9 and out.error == Error.NONE
    assert out.margins.min() >= 0.025
    assert policy.telemetry[0].replans >= 3


def test_with_the_look_ahead_alone_the_expert_crosses_the_10_degree_slope() -> None:
    """Issue 25's goal 2 with the option pair of docs/evaluate.md ("Telling 8 deg from
    10 deg"): no blind re-placement of the last leg (``max_replaces=0``), every re-placement
    chosen by the deep look-ahead. On the frontier's 10 deg slope (seed 9007's reset of its
    ``--rows slope`` run), which the default stops on with error code 1 at trunk x = 0.47 m,
    the expert crosses all 1.4 m, up and down, with every lift-off at a true margin of at
    least 2.5 cm, without one blind re-placement and with at least one re-plan."""
    env = gym.make(
        "BertCrawl-v0", terrain={"kind": "slope", "angle_deg": 10.0, "seed": 9007}, time_limit=420.0
    )
    policy = CrawlPolicy(max_replaces=0, replan_search="deep")
    out = run_episode(env, policy, seed=4136511919, until=lambda info: info["distance"] >= 1.4)
    env.close()
    assert out.distance >= 1.4 and out.error == Error.NONE and not out.terminated
    assert out.margins.min() >= 0.025
    telemetry = policy.telemetry[0]
    assert telemetry.foot_replacements == 0 and telemetry.replans >= 1
