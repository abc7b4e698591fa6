"""Where Load (thesis §4.4.7) takes the trunk and the landed leg's share (issue 25, issue 22).

:func:`load_share` is the share Load ends at: the thesis' ``a = 0`` where that needs no foot
to pull, else the most even share (a stance stretched far beyond the CoG, e.g. the long stride
of the footprint gait, docs/thesis-notes.md).

In Load (§4.4.7) the trunk holds the pose of the step while the map moves from the commanded
swing point to where the landed foot was measured (:meth:`CrawlController._enter_load`). A foot
that searched down a step's edge lands at the end of Fig. 4.21's reach circle; a robot softer
or heavier than the controller's model then sags onto it, and the measured foot can lie beyond
its leg's full reach at that pose. The equilibrium of the next ticks has no solution and the
thesis' controller stops with error code 3 (seen under ``randomize="default"`` on the held-out
11 mm step and 10 mm stairs, Fr stepping down; docs/thesis-notes.md). :func:`reach_pose` is the
trunk pose Load moves to instead: lowered to Alg. 3's ``z_max`` there.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from bert_gym import robot as bert
from policies.crawl import equilibrium as ve
from policies.crawl import planner
from policies.crawl.motion import Transition
from policies.crawl.params import GaitParams

_ALL = np.ones(bert.N_LEGS, dtype=bool)


def reach_pose(
    params: GaitParams,
    pose: ve.Pose,
    feet: np.ndarray,
    psi: np.ndarray,
    selected: int,
    robot: bert.Robot = bert.THESIS,
) -> ve.Pose | None:
    """The trunk pose Load should end at when ``pose`` puts one of the feet ``feet`` (4, 3; m
    in F, the measured map, shank angles ``psi`` rad) beyond its leg's reach (the equilibrium's
    feasibility condition 1, §4.3): ``pose`` lowered to Alg. 3's ``z_max`` at its x and
    attitude, every leg at ``reach_fraction`` of its full length (Fig. 4.19). None where every
    foot is in reach at ``pose`` (the thesis' Load) or lowering would not help."""
    p = params
    check = ve.solve(pose, feet, _ALL, psi, selected, -1.0, p.servo_kp, robot)
    if check.status != ve.UNREACHABLE:
        return None
    limits = planner.body_height_limits(
        feet,
        pose.x,
        reach_fraction=p.reach_fraction,
        joint_margin=p.joint_margin,
        pitch=pose.pitch,
        roll=pose.roll,
        robot=robot,
    )
    if not limits.z_max < pose.z:
        return None
    return ve.Pose(pose.x, limits.z_max, pose.roll, pose.pitch)


def load_share(
    params: GaitParams,
    pose: ve.Pose,
    feet: np.ndarray,
    psi: np.ndarray,
    selected: int,
    robot: bert.Robot = bert.THESIS,
) -> float | None:
    """The load coordinate (eq. 3.14) Load takes the landed leg ``selected`` to at ``pose``,
    on the map ``feet`` (4, 3; m in F), ``psi`` (rad): None for the thesis' ``a = 0``, where
    that needs no foot to pull; otherwise the most even share of the four feet there, at
    least -1."""
    nominal = ve.solve(pose, feet, _ALL, psi, selected, 0.0, params.servo_kp, robot)
    if nominal.status != ve.NEGATIVE_LOAD:
        return None
    return max(-1.0, ve.even_share(pose, feet, psi, selected, params.servo_kp, robot))


class LoadPlan(NamedTuple):
    """What Load (§4.4.7) does after a landing: the trunk's ``motion`` (None: it holds its
    pose, the thesis' Load), the load coordinate ``a_to`` it ends at, and whether that is the
    most even share (``shared``) rather than the thesis' 0."""

    motion: Transition | None
    a_to: float
    shared: bool


def load_plan(
    params: GaitParams,
    pose: ve.Pose,
    feet: np.ndarray,
    psi: np.ndarray,
    selected: int,
    robot: bert.Robot = bert.THESIS,
) -> LoadPlan:
    """Load's plan at the trunk ``pose`` on the measured map ``feet`` (4, 3; m in F), ``psi``
    (rad) of the landed leg ``selected``: down to :func:`reach_pose` in ``load_time`` where a
    foot is out of reach, and the leg to :func:`load_share` at the pose Load ends in."""
    lowered = reach_pose(params, pose, feet, psi, selected, robot)
    motion = None if lowered is None else Transition(pose, lowered, params.load_time)
    share = load_share(params, pose if lowered is None else lowered, feet, psi, selected, robot)
    return LoadPlan(motion, 0.0 if share is None else share, share is not None)
