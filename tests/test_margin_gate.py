"""The lift-off gate (policies.crawl.margin_gate, issue 25): the stability margin read from the
encoders and the IMU against MuJoCo's, the corrected Move CoG target, and the gate on the walk
where a foot slides off a tile's edge (benchmarks/slip.py)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from benchmark_loader import load_benchmark

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
from bert_gym import robot
from policies.crawl import margin_gate, planner
from policies.crawl.fsm import Phase, next_phase
from policies.crawl.params import GaitParams
from policies.crawl.policy import CrawlPolicy
from policies.harness import run_episode


def _rectangle() -> np.ndarray:
    feet = robot.SHOULDER_POSITIONS.copy()
    feet[:, 2] = robot.FOOT_RADIUS
    return feet


def _plan() -> planner.MovePlan:
    def landing(x: float, pitch: float) -> np.ndarray:
        return np.array([x - 0.15 + 0.03, -0.09, robot.FOOT_RADIUS - 0.005])

    plan = planner.plan_move(
        _rectangle(), np.zeros(4), planner.RR, 0.0, 0.13, 0.03, (0.0, 0.0), landing
    )
    assert plan is not None
    return plan


def test_the_sensed_margin_is_mujocos_at_every_lift_off() -> None:
    """Flat ground, 30 s: the margin from the encoders and the IMU a few ticks before each
    lift-off against the env's (MuJoCo's CoM and foot contacts) at the lift-off (measured on
    the 5-20 mm tiles: 0.2 mm low on average, 0.5 mm sd, 1.8 mm at most; on this walk 12
    lift-offs, 0.5 mm low on average, 1.4 mm at most)."""
    env = gym.make("BertCrawl-v0", terrain={"kind": "flat"}, time_limit=30.0)
    traj = run_episode(env, CrawlPolicy(), seed=0)
    env.close()
    assert len(traj.liftoffs) >= 6
    for lo in traj.liftoffs:
        i = int(np.searchsorted(traj.time, lo["time"])) - 3
        roll, pitch = traj.task[i, 2], traj.task[i, 3]
        sensed = margin_gate.sensed_margin(traj.joint_angles[i], roll, pitch, lo["leg"])
        assert sensed == pytest.approx(lo["margin"], abs=0.002), lo


def test_the_gate_asks_for_the_deficit_on_the_map() -> None:
    plan, feet, psi = _plan(), _rectangle(), np.zeros(4)
    params = GaitParams(margin_gate=0.027)
    assert margin_gate.corrected_target(plan, 0.027, feet, psi, planner.RR, params) is None
    fixed = margin_gate.corrected_target(plan, 0.024, feet, psi, planner.RR, params)
    assert fixed is not None
    assert fixed.margin == pytest.approx(plan.margin + (0.03 - 0.024), abs=1e-4)
    assert fixed.x > plan.x  # Rr lifts: the CoG goes further forward
    assert fixed.limits.z_min <= fixed.z <= fixed.limits.z_max
    assert fixed.landing_x == plan.landing_x  # the swing lands where it was planned to
    # a deficit beyond what a 2 cm shift of the body gives: lift as planned
    assert margin_gate.corrected_target(plan, -0.05, feet, psi, planner.RR, params) is None


def test_the_gate_sends_unload_back_to_move_cog() -> None:
    assert next_phase(Phase.UNLOAD, "short") == Phase.MOVE_COG
    with pytest.raises(ValueError, match="margin_gate must be in"):
        GaitParams(margin_gate=-0.01)


def test_the_gate_keeps_the_margin_after_the_slide() -> None:
    """benchmarks/slip.py's walk: by default Rr lifts at 2.21 cm after Fr slid off a tile's
    edge; with the gate at 2.7 cm the CoG moves 13 mm further first (sensed 2.42 cm) and no
    lift-off is below 2.5 cm (measured: least 2.71 cm)."""
    slip = load_benchmark("slip")
    w = slip.walk(margin_gate=0.027)
    assert w["margins"].min() >= 0.025
