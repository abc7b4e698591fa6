"""The expert crosses obstacles with all four feet (thesis §4.3-4.4, Fig. 4.21; issue 9).

A course is crossed when the trunk passes the obstacles' end plus half the hip-to-shoulder
distance plus a margin, both rear feet stand past that end, every foot has stood on the
obstacle on its way, and the walk neither fell nor stopped. The true stability margin (Def.
4.3) is checked at every lift-off of the expert. CI-size courses are short (the obstacle
starts just past the start pad); full-length ones are marked slow.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import bert_gym  # noqa: F401
import terrains
from bert_gym import robot
from policies import CrawlPolicy, Error
from policies.harness import Trajectory, run_episode

GOAL_MARGIN = 0.03  # m past the obstacles' end + L_HS / 2, for the trunk
SM_BAR = 0.025  # m, the true margin every lift-off keeps (issue 9's bar; goal 3 cm)


@dataclass
class Crossing:
    """A walk over one course and what the feet met."""

    out: Trajectory
    end: float
    goal: float
    feet_x: np.ndarray  # (4,) foot x at the end, m (world)
    top: np.ndarray  # (4,) highest terrain each foot stood on while in contact, m
    low: np.ndarray  # (4,) lowest terrain each foot stood on past the obstacle's start, m
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def crossed(self) -> bool:
        out = self.out
        return bool(
            out.trunk_position[-1, 0] > self.goal
            and not out.terminated
            and out.error == Error.NONE
            and np.all(self.feet_x[2:] > self.end)
        )


def cross(
    spec: dict[str, Any], end: float, seconds: float, start: float = 0.35, **params: Any
) -> Crossing:
    """Walk the expert over ``spec`` until the trunk passes ``end + L_HS / 2 + GOAL_MARGIN``
    and both rear feet stand on the ground past ``end`` (the trunk sways by up to 10 cm over
    a gait cycle); record per foot the highest and lowest terrain it stood on beyond
    x = ``start``."""
    env = gym.make("BertCrawl-v0", terrain=spec, time_limit=seconds)
    sim = env.unwrapped
    feet_ids = [sim.model.geom(f"foot_{leg}").id for leg in robot.LEG_NAMES]
    goal = end + robot.L_HS / 2 + GOAL_MARGIN
    top = np.full(robot.N_LEGS, -np.inf)
    low = np.full(robot.N_LEGS, np.inf)

    def until(info: dict[str, Any]) -> bool:
        xs = sim.data.geom_xpos[feet_ids]
        terrain = sim.heightmap
        for i in np.flatnonzero(info["contact"]):
            if xs[i, 0] > start:
                h = terrain.height_at(xs[i, 0], xs[i, 1])
                top[i], low[i] = max(top[i], h), min(low[i], h)
        rear_down = np.all(info["contact"][2:]) and np.all(xs[2:, 0] > end)
        return bool(info["trunk_position"][0] > goal and rear_down)

    out = run_episode(env, CrawlPolicy(**params), seed=spec.get("seed", 0), until=until)
    feet_x = sim.data.geom_xpos[feet_ids, 0].copy()
    env.close()
    return Crossing(out, end, goal, feet_x, top, low)


def assert_crossed(c: Crossing, height: float) -> None:
    """Crossed, every foot stood on the obstacle (at least ``height`` up), SM bar kept."""
    out = c.out
    assert c.crossed, (
        f"x {out.trunk_position[-1, 0]:.3f} of {c.goal:.3f} m, t {out.sim_time:.0f} s, "
        f"error {out.error}, fell {out.terminated}, feet x {np.round(c.feet_x, 3)}"
    )
    assert np.all(c.top >= height), f"feet on top: {np.round(c.top * 1000, 1)} mm"
    assert out.margins.min() >= SM_BAR, f"min true SM {out.margins.min() * 100:.2f} cm"


# --- CI size: one short course per kind ---------------------------------------------------------
CI_COURSES = [
    pytest.param(
        {"kind": "step", "seed": 1, "height": 0.0104, "x": 0.36, "depth": 0.15},
        0.010,
        id="step_up_down",
    ),
    pytest.param(
        {
            "kind": "stairs",
            "seed": 304,
            "rise": 0.01,
            "n_steps": 2,
            "run": 0.1,
            "landing": 0.1,
            "x": 0.4,
        },
        0.015,
        id="stairs_2x10mm",
    ),
    pytest.param(
        {"kind": "slope", "seed": 3, "angle_deg": 6.0, "length": 0.12, "plateau": 0.06, "x": 0.36},
        0.010,
        id="slope_6deg",
    ),
]


@pytest.mark.parametrize(("spec", "height"), CI_COURSES)
def test_crosses_a_short_course_with_all_four_feet(spec, height) -> None:
    """Up and down again: every foot stands on the obstacle and comes back down. The step
    down is issue 9's failure (the next target out of reach, error 3): Fig. 4.21 lets the
    foot search down along the reach circle, and Alg. 3's band, planned with the landing
    point and a search reserve below it, keeps the next target reachable."""
    c = cross(spec, terrains.course_end(spec), 300.0)
    assert_crossed(c, height)
    assert np.all(c.low <= 0.002), "every foot came back down"


@pytest.mark.parametrize(
    "spec",
    [
        pytest.param(
            {"kind": "tiles", "seed": 301, "min_height": 0.005, "max_height": 0.02, "length": 0.15},
            id="tiles_5_20mm",
        ),
        pytest.param({"kind": "noise", "seed": 5, "amplitude": 0.01, "length": 0.15}, id="noise"),
    ],
)
def test_crosses_short_rough_courses(spec) -> None:
    """5-20 mm tiles (Sim. 5) and 10 mm noise over 0.15 m. On these tiles a front foot lands
    on a 16 mm tile and closes the next rear leg's band at every margin: the controller
    re-places that foot further forward instead of stopping (error 1 before)."""
    c = cross(spec, terrains.course_end(spec), 300.0)
    assert c.crossed, (c.out.trunk_position[-1, 0], c.out.error, c.out.sim_time)
    assert c.out.margins.min() >= SM_BAR


# --- full length: the crossing suite's courses ----------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("spec", terrains.suite("crossing"), ids=lambda spec: spec["name"])
def test_crosses_full_length_courses_within_420_s(spec) -> None:
    c = cross(spec, terrains.course_end(spec), 420.0)
    assert c.crossed, (c.out.trunk_position[-1, 0], c.out.error, c.out.sim_time)
    assert c.out.margins.min() >= SM_BAR
