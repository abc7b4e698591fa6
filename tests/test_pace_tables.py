"""One pace table per robot (issue 22): the thesis' Bert's table unchanged, another robot's
table loaded, checked and walked in MuJoCo."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
from policies import CrawlPolicy
from policies.crawl import pace, pace_tables
from policies.crawl.pace_tables import THESIS_TABLE, PaceTable
from policies.harness import run_episode

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

LONG_LEGS = "long_legs_34_knee_outside"  # the shipped table of the long-stride crawl
LONG_ROBOT = {
    "thigh_length": 0.1125,
    "shank_length": 0.1125,
    "spring_stiffness": 4.0,
    "knee": "outside",
}


def test_the_thesis_table_is_the_pace_of_before() -> None:
    """Bert's table gives :func:`pace.pace`'s answer for every command, bit for bit."""
    for v in np.concatenate([[-1.0, 0.0, 1e-4], np.linspace(0.0005, 0.012, 40)]):
        assert THESIS_TABLE.pace(float(v)) == pace.pace(float(v))
    assert THESIS_TABLE.max_speed == pace.MAX_SPEED
    assert pace_tables.load(None) is THESIS_TABLE
    assert CrawlPolicy().pace_table is THESIS_TABLE


def test_a_table_survives_json(tmp_path: Path) -> None:
    """:meth:`PaceTable.as_dict` -> a JSON file -> :func:`pace_tables.load`: the same table."""
    table = PaceTable(
        ((0.004, {}), (0.01, {"step_length": 0.1, "step_time": 1.0})),
        3.0,
        {"sm_threshold": 0.04},
        {"knee": "outside"},
        "a test",
    )
    path = tmp_path / "t.json"
    path.write_text(json.dumps(table.as_dict()))
    assert pace_tables.load(str(path)) == table
    assert pace_tables.load(table.as_dict()) == table


@pytest.mark.parametrize(
    "change, match",
    [
        ({"anchors": ((0.01, {}), (0.005, {}))}, "increasing"),
        ({"anchors": ((0.01, {"sm_threshold": 0.03}),)}, "not a pace field"),
        ({"anchors": ((0.01, {"step_length": 0.5}),)}, "step_length must be in"),
        ({"anchors": ()}, "at least one anchor"),
        ({"slow_period": 0.0}, "slow_period"),
        ({"params": {"step_length": 0.1}}, "params must be"),
        ({"robot": {"thigh_lenght": 0.1}}, "thigh_lenght"),
    ],
)
def test_a_bad_table_is_refused_naming_the_entry(change: dict[str, Any], match: str) -> None:
    good: dict[str, Any] = {"anchors": ((0.01, {}),), "slow_period": 3.0}
    with pytest.raises(ValueError, match=match):
        PaceTable(**(good | change))


def test_bad_table_arguments_are_refused() -> None:
    with pytest.raises(ValueError, match="shipped table"):
        pace_tables.load("no_such_table")
    with pytest.raises(ValueError, match="schema"):
        pace_tables.load({"anchors": []})
    with pytest.raises(ValueError, match="pace_table must be"):
        pace_tables.load(3)  # type: ignore[arg-type]


def test_the_table_belongs_to_its_robot_and_brings_its_margin() -> None:
    """A shipped table of another robot is refused by the thesis' Bert's policy; told the same
    robot, the policy takes it with the keywords it was measured with, unless given."""
    assert LONG_LEGS in pace_tables.shipped()
    with pytest.raises(ValueError, match="measured on robot"):
        CrawlPolicy(pace_table=LONG_LEGS)
    policy = CrawlPolicy(robot=LONG_ROBOT, pace_table=LONG_LEGS)
    table = policy.pace_table
    assert policy.params.sm_threshold == table.params["sm_threshold"] == 0.05
    assert (
        CrawlPolicy(robot=LONG_ROBOT, pace_table=LONG_LEGS, sm_threshold=0.045).params.sm_threshold
        == 0.045
    )
    strides = [o.get("step_length", 0.05) for _, o in table.anchors]
    assert strides == sorted(strides) and strides[-1] >= 0.2


def test_anchors_are_the_candidates_that_walk_faster_at_the_bar() -> None:
    """benchmarks/pace_table.py keeps, in order, the candidates without an error or a fall
    whose lift-offs keep the bar and that are faster than the anchor before."""
    import pace_table

    def row(speed: float, sm: float, error: int = 0, fell: bool = False) -> dict[str, Any]:
        return {
            "speed": speed,
            "min_sm": sm,
            "error": error,
            "fell": fell,
            "step_period": 3.0,
            "overrides": {"step_length": round(0.05 + speed, 3)},
        }

    rows = [
        row(0.004, 0.05),
        row(0.006, 0.03),
        row(0.008, 0.05, error=1),
        row(0.003, 0.05),
        row(0.01, 0.045),
        row(0.012, 0.05, fell=True),
    ]
    kept = pace_table.anchors_of(rows, 0.04)
    assert [r["speed"] for r in kept] == [0.004, 0.01]
    table = pace_table.table_of(rows, 0.04, LONG_ROBOT, {"sm_threshold": 0.05}, "")
    assert [s for s, _ in table.anchors] == [0.004, 0.01] and table.slow_period == 3.0
    with pytest.raises(ValueError, match="no candidate"):
        pace_table.table_of(rows, 0.06, None, {}, "")


def _walk(command: float, seconds: float) -> tuple[float, float]:
    """The steady speed (m/s, whole gait cycles after 20 s: the trunk sways 15 cm within one)
    and the planned speed of the long-legged robot on its table under ``command`` (m/s)."""
    import gait_speed

    env = gym.make(
        "BertCrawl-v0",
        terrain={"kind": "flat"},
        robot=LONG_ROBOT,
        command_velocity=command,
        time_limit=seconds,
    )
    policy = CrawlPolicy(robot=LONG_ROBOT, pace_table=LONG_LEGS)
    walk = run_episode(env, policy, seed=0)
    env.close()
    assert not walk.terminated and walk.error == 0
    speed, _ = gait_speed.steady_speed(walk.time, walk.trunk_position[:, 0], walk.liftoffs, 20.0)
    return speed, policy.telemetry[0].planned_speed


def test_the_long_legged_robot_follows_the_command_on_its_table() -> None:
    """On its own table the 3/4 knee-outside robot plans the command (6 mm/s) and walks it
    within 15 % (steady, 20-90 s); asked 30 mm/s it is clamped to the table's fastest anchor
    (18.8 mm/s; Bert's table tops at 8.1) and walks it within 10 %."""
    table = pace_tables.load(LONG_LEGS)
    slow, planned_slow = _walk(0.006, 90.0)
    assert planned_slow == pytest.approx(0.006)
    assert slow == pytest.approx(0.006, rel=0.15)
    fast, planned_fast = _walk(0.03, 90.0)
    assert planned_fast == table.max_speed and table.max_speed > 2 * pace.MAX_SPEED
    assert fast == pytest.approx(table.max_speed, rel=0.1)
