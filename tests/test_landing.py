"""Load with a foot landed out of reach (issue 25, :mod:`policies.crawl.landing`)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import bert_gym  # noqa: F401  (registers the envs)
from policies.crawl import equilibrium as ve
from policies.crawl import landing
from policies.crawl.fsm import Error
from policies.crawl.params import GaitParams
from policies.crawl.policy import CrawlPolicy

FR = 0
ALL = np.ones(4, dtype=bool)
# The held-out 11 mm step under randomize="default" (reset seed 2613022947, the robot's springs
# 1.56 Nm/rad, trunk 2.28 kg): Load of Fr, which has stepped down past the far edge; the map
# (m in F, shank angles rad) and the trunk pose where the thesis' Load had no equilibrium.
FEET = np.array(
    [
        [0.7273, -0.0902, 0.0149],
        [0.6824, 0.0897, 0.0247],
        [0.3804, 0.0897, 0.0137],
        [0.4352, -0.0903, 0.0247],
    ]
)
PSI = np.array([-0.9061, -0.0036, 0.9015, 0.8341])
POSE = ve.Pose(0.4969, 0.1486, 0.0, -0.02178)
STEP = {"name": "heldout_step_11mm", "kind": "step", "seed": 503, "height": 0.011, "depth": 0.3}


def test_reach_pose_lowers_the_trunk_until_every_foot_is_in_reach() -> None:
    p = GaitParams()
    assert ve.solve(POSE, FEET, ALL, PSI, FR, -1.0, p.servo_kp).status == ve.UNREACHABLE
    lowered = landing.reach_pose(p, POSE, FEET, PSI, FR)
    assert lowered is not None
    assert (lowered.x, lowered.roll, lowered.pitch) == (POSE.x, POSE.roll, POSE.pitch)
    assert 0.0 < POSE.z - lowered.z < 0.01  # a few mm down, not a crouch
    assert ve.solve(lowered, FEET, ALL, PSI, FR, -1.0, p.servo_kp).ok
    feet = FEET.copy()
    feet[FR] = [0.70, -0.0902, 0.0247]  # on the platform, under its shoulder: in reach
    assert landing.reach_pose(p, POSE, feet, PSI, FR) is None


def test_a_softer_robot_steps_down_the_edge_without_error_3() -> None:
    """The same walk in MuJoCo: the expert (not told the robot) passes the far edge with no
    error where the thesis' Load stopped at trunk x = 0.48 m with error code 3."""
    env = gym.make("BertCrawl-v0", terrain=STEP, randomize="default", time_limit=140.0)
    policy = CrawlPolicy()
    obs, _ = env.reset(seed=2613022947)
    for _ in range(7000):
        action, state = policy.predict(obs)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    telemetry = state[0].telemetry
    assert not terminated and telemetry.error == Error.NONE
    assert telemetry.load_lowerings >= 1
    assert info["trunk_position"][0] > 0.6
    env.close()
