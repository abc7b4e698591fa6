"""A stance foot that slid off an edge (policies.crawl.slide, issue 25): found from the sensors,
checked against MuJoCo's feet, and the map re-anchored on the others before the next lift-off."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from benchmark_loader import load_benchmark

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
from bert_gym.robot import LEG_NAMES
from policies.crawl import slide
from policies.crawl.fsm import Phase, next_phase
from policies.crawl.params import GaitParams
from policies.crawl.policy import CrawlPolicy
from policies.harness import run_episode

# The crossing frontier's sparse 8-15 mm blocks of seed 9082 with the reset seed that run gave
# it (``benchmarks/frontier.py --first-seed 9050 --seeds 50 --rows mixed,sparse``): Rr slides
# 13.6 mm down off a block in Move CoG at t = 93.7 s, and Fr lifts at 94.8 s (trunk x 0.50 m)
# at a true 2.21 cm against the 3.0 cm planned.
BLOCKS = {"kind": "tiles", "seed": 9082, "min_height": 0.008, "max_height": 0.015, "coverage": 0.25}
RESET = 4033942579
UNTIL = 0.6  # m of trunk travel: past that lift-off (the trunk goes 8 cm back and forth)


def test_the_foot_off_the_others_height_is_found() -> None:
    level = np.full(4, 0.150)
    assert slide.slid_foot(level, [0, 1, 2, 3], 0.003) is None
    dropped = level + [0.0, 0.0, 0.0, 0.0136]  # Rr 13.6 mm lower: B seems higher from it
    assert slide.slid_foot(dropped, [0, 1, 2, 3], 0.003) == 3
    assert slide.slid_foot(dropped, [0, 1, 2], 0.003) is None  # Rr not compared
    assert slide.slid_foot(level + [0.0025, 0, 0, 0], [0, 1, 2, 3], 0.003) is None  # < 3 mm
    # two feet off: which ones moved cannot be told, the map is kept
    assert slide.slid_foot(level + [0.01, 0.0, 0.0, -0.01], [0, 1, 2, 3], 0.003) is None
    # three compared feet (a leg unloading) still tell one that slid
    assert slide.slid_foot(level + [0.0, 0.008, 0.0, 0.0], [0, 1, 2], 0.003) == 1


def test_a_slide_sends_move_cog_and_unload_to_a_new_move_cog() -> None:
    assert next_phase(Phase.MOVE_COG, "slid") == Phase.MOVE_COG
    assert next_phase(Phase.UNLOAD, "slid") == Phase.MOVE_COG
    with pytest.raises(ValueError, match="slide_threshold must be in"):
        GaitParams(slide_threshold=-0.001)


class _Recorder(gym.Wrapper):
    """Records after every step MuJoCo's foot centre heights (m, world), the expert's phase and
    its count of slides."""

    def __init__(self, env: gym.Env, policy: CrawlPolicy) -> None:
        super().__init__(env)
        self.policy = policy
        self.rows: list[tuple[np.ndarray, int, int, int]] = []

    def step(self, action):  # type: ignore[no-untyped-def]
        out = super().step(action)
        model, data = self.unwrapped.model, self.unwrapped.data
        ids = [model.geom(f"foot_{leg}").id for leg in LEG_NAMES]
        tel = self.policy.telemetry[0]
        self.rows.append((data.geom_xpos[ids, 2].copy(), tel.phase, tel.slides, tel.slid_leg))
        return out


def test_flat_ground_has_no_slide_and_walks_as_the_thesis() -> None:
    """On flat ground the feet's heights agree with the map within 0.14 mm (60 s, seed 0), so
    a 3 mm threshold never fires and the walk is the default's, tick for tick."""
    walks = []
    for threshold in (0.0, 0.003):
        env = gym.make("BertCrawl-v0", terrain={"kind": "flat"}, time_limit=20.0)
        policy = CrawlPolicy(slide_threshold=threshold)
        walks.append(run_episode(env, policy, seed=0))
        env.close()
        assert policy.telemetry[0].slides == 0
    np.testing.assert_array_equal(walks[0].motor_angles, walks[1].motor_angles)


def test_a_foot_that_unloads_in_move_cog_is_no_slide() -> None:
    """With the overlapped unload (``unload_overlap``) the selected leg unloads while the CoG
    still moves, and its foot rises as it does (up to 2.2 mm): it is left out of the
    comparison then, as in Unload, so flat ground has no slide. With an overlapped Load the
    controller does not look at all (a landed foot can still bounce in the air)."""
    for overlaps in ({"unload_overlap": 1.0}, {"unload_overlap": 1.0, "load_overlap": 1.0}):
        env = gym.make("BertCrawl-v0", terrain={"kind": "flat"}, time_limit=20.0)
        policy = CrawlPolicy(**overlaps)
        run_episode(env, policy, seed=0)
        env.close()
        assert policy.telemetry[0].step_count >= 6
        assert policy.telemetry[0].slides == 0, overlaps
    assert slide.watches(GaitParams()) and not slide.watches(GaitParams(load_overlap=0.5))
    assert not slide.watches(GaitParams(slide_threshold=0.0))


def _walk(threshold: float) -> tuple[float, list[tuple[np.ndarray, int, int, int]]]:
    policy = CrawlPolicy(slide_threshold=threshold)
    env = _Recorder(gym.make("BertCrawl-v0", terrain=BLOCKS, time_limit=420.0), policy)
    traj = run_episode(env, policy, seed=RESET, until=lambda i: i["trunk_position"][0] >= UNTIL)
    env.close()
    return min(lo["margin"] for lo in traj.liftoffs), env.rows


def test_the_slide_off_a_block_is_found_and_the_lift_off_keeps_its_margin() -> None:
    """Seed 9082's blocks: by default Fr lifts below 2.5 cm after Rr slid off a block. With
    ``slide_threshold`` 3 mm the controller finds each foot that slid, which MuJoCo confirms:
    of the four feet it is the one whose height changed most since that Move CoG began, by
    more than 2 mm (measured: Fr 3.0 mm at t = 85.3 s, Rr 13.3 mm at 93.9 s). Each time the map
    is re-anchored and Move CoG planned again, and every lift-off to x = 0.6 m keeps >= 2.5 cm
    (measured: 2.67 cm, against 2.21 cm by default)."""
    default, _ = _walk(0.0)
    assert default < 0.025
    margin, rows = _walk(0.003)
    events = [k for k in range(1, len(rows)) if rows[k][2] > rows[k - 1][2]]
    assert events
    drops = []
    for k in events:
        start = k - 1
        while rows[start - 1][1] in (Phase.MOVE_COG, Phase.UNLOAD):
            start -= 1
        change = np.abs(rows[k][0] - rows[start][0])  # m, per foot, since Move CoG began
        leg = rows[k][3]
        assert int(np.argmax(change)) == leg and change[leg] > 0.002, (k, leg, change)
        drops.append((leg, change[leg]))
    assert any(leg == 3 and drop > 0.010 for leg, drop in drops), drops
    assert margin >= 0.025


def test_the_slide_off_a_tile_edge_keeps_the_margin() -> None:
    """benchmarks/slip.py's walk (5-20 mm tiles, seed 9024): Fr slides 16 mm forward and 19 mm
    down off a tile's edge in Move CoG, and by default Rr then lifts at 2.21 cm; re-anchored,
    no lift-off is below 2.5 cm (measured: least 2.71 cm)."""
    w = load_benchmark("slip").walk(slide_threshold=0.003)
    assert w["margins"].min() >= 0.025
