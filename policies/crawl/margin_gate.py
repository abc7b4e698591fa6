"""The lift-off gate (issue 25): the stability margin read from the sensors before a leg is
lifted, and the Move CoG that restores it where the map was wrong.

Move CoG (§4.4.4) puts the CoG ``sm_threshold`` inside the support triangle *of the map*: the
feet where the stance re-estimation (§4.4.2) put them. Where a stance foot slid since (off a
tile's edge, docs/thesis-notes.md "What a slide costs") or the map is a few mm off (an 8 deg
slope), the true margin at lift-off falls 2-8 mm below the plan, and the thesis' controller
lifts the leg anyway. The sensors give the margin directly: the encoders' joint angles place
the three other feet and the CoG in the trunk's frame (the forward kinematics and masses of
:mod:`bert_gym.kinematics`), the IMU's roll and pitch turn them into the heading frame, and
Def. 4.3 (:func:`bert_gym.kinematics.stability_margin`, the env's own margin) measures the CoG's
projection in their triangle. Measured against MuJoCo's true margin at 63 lift-offs of the
5-20 mm tiles (seed 9024): 0.2 mm low on average, 0.5 mm standard deviation, 1.8 mm at most
(the lift-off right after the slide: sensed 2.39 cm, true 2.21 cm).

With ``GaitParams.margin_gate`` > 0 the controller reads that margin at the end of Unload (the
leg carries nothing, a = -1) and, where it is below the gate, moves the CoG once more before
the lift-off (:func:`corrected_target`): along x (planar legs, as Move CoG itself), on the same
map, to the map's margin that the deficit asks for, ``planned + (aim - sensed)`` with the aim
the larger of the plan and the gate. The map is not re-estimated: the slid foot is exactly what
a re-estimation would trust. ``margin_gate`` 0 (the default) is the thesis' controller.

Measured on the thesis' map (before :mod:`policies.crawl.slide`'s re-anchoring became the
default; docs/thesis-notes.md, "The lift-off margin from the sensors"): with the gate at
3.0 cm the 5-20 mm tiles keep 2.5 cm at every lift-off on 48 of 50 held-out seeds (9050-9099;
default 44) and the sparse blocks on 47 (default 47), at 7-10 % less speed; on flat ground it
costs 11 % of the speed. It cannot reach a foot that leaves in Unload, before its end, where
the trunk moves while the leg unloads (``benchmarks/unload_margin.py``).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Final

import numpy as np

from bert_gym import kinematics as kin
from bert_gym import robot as bert
from policies.crawl import equilibrium as ve
from policies.crawl import planner
from policies.crawl.motion import StepPlan, Transition
from policies.crawl.params import GaitParams
from policies.crawl.sensors import Sensors

# m, the largest correction of the body x; beyond it the leg lifts as planned
MAX_SHIFT: Final[float] = 0.02
# of the deficit, tried in order where Alg. 3's band cannot take the whole correction
FRACTIONS: Final[tuple[float, ...]] = (1.0, 0.5, 0.25)


def sensed_margin(
    q: np.ndarray, roll: float, pitch: float, lifted: int, robot: bert.Robot = bert.THESIS
) -> float:
    """Def. 4.3's stability margin (m) of the CoG in the triangle of the three feet other than
    ``lifted``, from the joint angles ``q`` (8, rad) and the IMU's ``roll``, ``pitch`` (rad)
    only: the feet's sole points and the CoG in the heading frame, projected along gravity."""
    feet = kin.feet_heading(q, roll, pitch, robot)
    cog = kin.center_of_mass_body(q, robot) @ kin.trunk_rotation(roll, pitch).T
    stance = [k for k in range(bert.N_LEGS) if k != lifted]
    return float(kin.stability_margin(cog[:2], feet[stance, :2]))


def corrected_target(
    target: planner.MovePlan,
    sensed: float,
    feet: np.ndarray,
    psi: np.ndarray,
    lifted: int,
    params: GaitParams,
    robot: bert.Robot = bert.THESIS,
) -> planner.MovePlan | None:
    """Move CoG's ``target`` moved along x so that the margin on the map ``feet``, ``psi``
    rises by the deficit ``max(target.margin, gate) - sensed`` (m), ``gate`` being
    ``params.margin_gate``, or by the largest of :data:`FRACTIONS` of it that Alg. 3's band
    (``params``' reach and joint margin) still holds within :data:`MAX_SHIFT` of body x. None
    where the gate does not fire (``sensed >= gate``) or no fraction fits; the leg then lifts
    as planned. The body height stays where it was if the band still holds it, and goes to the
    band's middle otherwise, as in Move CoG's plan."""
    gate = params.margin_gate
    if sensed >= gate:
        return None
    deficit = max(target.margin, gate) - sensed

    def band(x: float) -> planner.HeightLimits:
        return planner.body_height_limits(
            feet,
            x,
            reach_fraction=params.reach_fraction,
            joint_margin=params.joint_margin,
            pitch=target.pitch,
            roll=target.roll,
            robot=robot,
        )

    def shifted(want: float) -> planner.MovePlan | None:
        def secant(x0: float, z: float) -> tuple[float, float]:
            return planner.shift_for_margin(
                feet, lifted, x0, z, want, psi, pitch=target.pitch, roll=target.roll, robot=robot
            )

        x, _ = secant(target.x, target.z)
        limits = band(x)
        if not (abs(x - target.x) <= MAX_SHIFT and limits.feasible):
            return None
        z = target.z if limits.z_min <= target.z <= limits.z_max else limits.middle
        x, reached = secant(x, z)  # as plan_move: the height moved, the margin with it
        limits = band(x)
        if not (abs(x - target.x) <= MAX_SHIFT and limits.z_min <= z <= limits.z_max):
            return None
        return replace(target, x=x, z=z, margin=reached, limits=limits)

    for fraction in FRACTIONS:
        fixed = shifted(target.margin + fraction * deficit)
        if fixed is not None:
            return fixed
    return None


def gated_step(
    step: StepPlan,
    s: Sensors,
    pose: ve.Pose,
    feet: np.ndarray,
    psi: np.ndarray,
    lifted: int,
    params: GaitParams,
    robot: bert.Robot = bert.THESIS,
) -> StepPlan | None:
    """At Unload's end, the step with one more Move CoG where the gate fires: from ``pose`` to
    :func:`corrected_target` on the map ``feet``, ``psi`` in ``params.min_move_time`` s, the
    leg ``lifted`` held at a = -1 (its Unload then runs again at a = -1 before the lift-off).
    None where ``params.margin_gate`` is 0, where this step was gated already (once per step)
    or where the gate does not fire or finds no correction: the leg lifts."""
    if not params.margin_gate > 0.0 or step.gated:
        return None
    sensed = sensed_margin(s.q, s.roll, s.pitch, lifted, robot)
    target = corrected_target(step.target, sensed, feet, psi, lifted, params, robot)
    if target is None:
        return None
    to = ve.Pose(target.x, target.z, target.roll, target.pitch)
    move = Transition(pose, to, params.min_move_time, -1.0, -1.0)
    return replace(step, target=target, move=move, unload_lead=0.0, gated=True)
