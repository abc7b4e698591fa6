"""The swing foot's trajectory of the Step phase (thesis §4.4.6, Fig. 4.21).

Two quintics (§3.4) in x and z take the foot up by the step height, forward to its landing x
and down to a little below its lift-off height. Where the ground is not there yet (a negative
slope, a hole, a step down) the foot keeps searching downwards and, once the leg would pass
``reach_fraction`` of full extension, it "keeps extending while coming back along x to evade
kinematic singularities" (Fig. 4.21): the foot slides along the circle of that radius around
its shoulder, back towards the point under it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bert_gym import robot as bert
from policies.crawl.hermite import quintic
from policies.crawl.params import GaitParams


@dataclass(frozen=True)
class SwingPlan:
    """One swing in the ground frame F (m): from ``start`` (3,) up to ``top_z``, along x to
    ``target_x``, down to ``land_z``, searching on down to ``floor_z``; ``shoulder`` (3,) is the
    swing leg's shoulder during the step (the trunk holds its pose in Step)."""

    start: np.ndarray
    top_z: float
    target_x: float
    land_z: float
    floor_z: float
    shoulder: np.ndarray

    @classmethod
    def lift_off(
        cls, start: np.ndarray, target_x: float, shoulder: np.ndarray, params: GaitParams
    ) -> SwingPlan:
        """Fig. 4.21's swing of a foot lifting off at ``start`` (3,; m in F): up by
        ``step_height``, forward to ``target_x``, down to ``landing_depth`` below the lift-off
        height, then on down to ``max_descent`` below it until contact."""
        z = float(start[2])
        return cls(
            start,
            z + params.step_height,
            float(target_x),
            z - params.landing_depth,
            z - params.max_descent,
            shoulder,
        )


@dataclass(frozen=True)
class SwingPoint:
    """Where the swing foot is commanded at one instant: its centre (3,) in F, whether contact
    may end the swing (the foot is on its way down) and whether the search is exhausted (no
    ground within ``max_descent`` or within the leg's reach)."""

    foot: np.ndarray
    may_land: bool
    exhausted: bool


def reach_radius(params: GaitParams, robot: bert.Robot = bert.THESIS) -> float:
    """The longest shoulder-foot distance a swing may command, m (Alg. 3's reach, Fig. 4.19):
    ``reach_fraction`` of ``robot``'s ``l1 + l2``."""
    return params.reach_fraction * (robot.thigh_length + robot.shank_length)


def swing_point(
    plan: SwingPlan, elapsed: float, params: GaitParams, robot: bert.Robot = bert.THESIS
) -> SwingPoint:
    """The swing foot at ``elapsed`` s into the step (Fig. 4.21), on ``robot``'s legs."""
    p = params
    T = p.step_time
    start = plan.start
    foot = np.array(start, dtype=float)
    x = float(
        quintic(
            elapsed, p.swing_forward_start * T, p.swing_forward_end * T, start[0], plan.target_x
        )
    )
    t_lift, t_lower = p.swing_lift_end * T, p.swing_lower_start * T
    lowered = plan.land_z + p.approach_height  # where the lowering quintic stops, at rest
    if elapsed < t_lift:
        z = float(quintic(elapsed, 0.0, t_lift, start[2], plan.top_z))
    elif elapsed < T:
        z = float(quintic(elapsed, t_lower, T, plan.top_z, lowered))
    else:  # no ground where it should be (or the approach): search downwards, slowly
        z = lowered - p.descent_speed * (elapsed - T)
    exhausted = z < plan.floor_z
    z = max(z, plan.floor_z)
    # Fig. 4.21: beyond the reach circle, come back along x (keep extending downwards)
    radius = reach_radius(p, robot)
    dx, dz = x - plan.shoulder[0], z - plan.shoulder[2]
    if dx * dx + dz * dz > radius * radius:
        if abs(dz) >= radius:  # even straight under the shoulder the leg is too short
            exhausted = True
            dz = -radius
            z = plan.shoulder[2] + dz
        x = plan.shoulder[0] + math.copysign(math.sqrt(max(radius * radius - dz * dz, 0.0)), dx)
    foot[0], foot[2] = x, z
    return SwingPoint(foot, elapsed > t_lower, exhausted)


def retry_plan(plan: SwingPlan, foot: np.ndarray, scale: float) -> SwingPlan:
    """A new swing from where the foot is now (``foot``, (3,)) to ``scale`` of the planned step
    (0: back above the lift-off point, where there was ground): shorter, same heights (the
    trunk holds its pose in F, so the shoulder stays where it is)."""
    target_x = float(plan.start[0] + scale * (plan.target_x - plan.start[0]))
    return SwingPlan(
        np.array(foot, dtype=float),
        plan.top_z,
        target_x,
        plan.land_z,
        plan.floor_z,
        plan.shoulder,
    )
