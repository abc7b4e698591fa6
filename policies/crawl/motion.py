"""The walking controller's plans: what one phase or one step makes, uses and drops together.

:class:`policies.crawl.gait.CrawlController` keeps its live state (the feet map, the trunk
pose, the load coordinate ``a`` of eq. 3.14) in a few attributes and everything it plans in
one value each: the quintic transition a phase runs (:class:`Transition`, §3.4), the plan of a
step from Next leg to Load (:class:`StepPlan`, §4.4.3-4.4.7, with Unload's ramp,
:class:`UnloadRamp`, and the swing), the blend of a re-estimated map (:class:`MapBlend`, Figs. 4.16,
4.20) and a balancing request (:class:`BalanceRequest`, Sims. 1-2); :func:`move_cog_step`
makes a step's plan from Move CoG's target. Pure values and functions on numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from bert_gym import robot as bert
from policies.crawl import equilibrium as ve
from policies.crawl import overlap, planner
from policies.crawl.hermite import quintic
from policies.crawl.params import GaitParams
from policies.crawl.swing import SwingPlan


@dataclass(frozen=True)
class Transition:
    """A quintic transition (§3.4) of ``duration`` s: the trunk from ``pose_from`` to
    ``pose_to`` and the load coordinate ``a`` from ``a_from`` to ``a_to`` (Init moves the trunk
    only; a balancing transition and Move CoG both)."""

    pose_from: ve.Pose
    pose_to: ve.Pose
    duration: float
    a_from: float = 0.0
    a_to: float = 0.0

    def pose(self, elapsed: float) -> ve.Pose:
        """The trunk pose ``elapsed`` s into the transition."""
        start, end = self.pose_from.as_array(), self.pose_to.as_array()
        return ve.Pose(*map(float, quintic(elapsed, 0.0, self.duration, start, end)))

    def a(self, elapsed: float) -> float:
        """The load coordinate ``elapsed`` s into the transition."""
        return float(quintic(elapsed, 0.0, self.duration, self.a_from, self.a_to))


@dataclass(frozen=True)
class UnloadRamp:
    """Unload's ramp of ``a`` (§4.4.5) from ``a_start`` (Move CoG's own ramp at its end) to -1,
    of which ``ran`` s ran in Move CoG already (an overlapped unload; 0 without one)."""

    a_start: float
    ran: float


@dataclass(frozen=True)
class StepPlan:
    """One step, made in Next leg and dropped at Load (§4.4.3-4.4.7). Next leg plans Move
    CoG's ``target`` (body pose, margin, Alg. 3's band, the swing's landing x), the ``move``
    there (the CoG by a quintic, ``a`` of the selected leg to its most even share at the
    target) and ``unload_lead``, the s before the move's end at which the overlapped unload
    ramp starts (:mod:`policies.crawl.overlap`; 0 is the thesis). Move CoG's end adds the
    ``unload`` ramp, Step the ``swing`` (Fig. 4.21) and each of its ``swing_retries``."""

    target: planner.MovePlan
    move: Transition
    unload_lead: float
    unload: UnloadRamp | None = None
    swing: SwingPlan | None = None
    swing_retries: int = 0
    gated: bool = False  # the lift-off gate moved the CoG once more (policies.crawl.margin_gate)
    reanchors: int = 0  # times planned again after a stance foot slid (policies.crawl.slide)
    # the least f_z of eq. 4.5 the swing leg read since its foot began to lower, N: what the
    # leg reads in the air (friction in its joints biases it), the zero of the contact check
    air_force: float | None = None


def move_cog_step(
    pose: ve.Pose,
    a: float,
    target: planner.MovePlan,
    feet: np.ndarray,
    psi: np.ndarray,
    leg: int,
    params: GaitParams,
    robot: bert.Robot = bert.THESIS,
) -> StepPlan:
    """The step of ``leg`` whose Move CoG (§4.4.4) takes the trunk from ``pose`` (and the load
    coordinate from ``a``) to ``target`` on the map ``feet`` (4, 3; m in F), ``psi`` (rad).
    ``a`` at the target is the most even load share there (Alg. 1's a_{k+1} is only right for
    the CoG where the switch happened; held fixed while the CoG moves it could ask a foot to
    pull), the move as long as ``cog_speed`` needs (at least ``min_move_time``, s), the unload
    lead as long as static stability permits
    (:func:`policies.crawl.overlap.feasible_unload_lead`)."""
    p = params
    pose_to = ve.Pose(target.x, target.z, target.roll, target.pitch)
    a_to = ve.even_share(pose_to, feet, psi, leg, p.servo_kp, robot)
    distance = math.hypot(target.x - pose.x, target.z - pose.z)
    move = Transition(pose, pose_to, max(p.min_move_time, distance / p.cog_speed), a, a_to)
    lead = overlap.feasible_unload_lead(
        pose, pose_to, feet, psi, leg, a, a_to, move.duration, p, robot
    )
    return StepPlan(target, move, lead)


@dataclass(frozen=True)
class MapBlend:
    """The feet map moving from ``feet0``/``psi0`` by ``dfeet``/``dpsi`` (m, rad) over
    ``duration`` s from ``t0`` (quintic), so that a re-estimation does not step theta."""

    feet0: np.ndarray
    psi0: np.ndarray
    dfeet: np.ndarray
    dpsi: np.ndarray
    t0: float
    duration: float

    @classmethod
    def between(
        cls,
        start: tuple[np.ndarray, np.ndarray],
        end: tuple[np.ndarray, np.ndarray],
        t0: float,
        duration: float,
    ) -> MapBlend:
        """The blend from the map ``start`` to ``end`` (each ``(feet, psi)``), from ``t0``."""
        feet0, psi0 = start[0].copy(), start[1].copy()
        return cls(feet0, psi0, end[0] - feet0, end[1] - psi0, t0, duration)

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The map ``(feet, psi)`` at time ``t``, its weight computed once for both."""
        blend = quintic(t, self.t0, self.t0 + self.duration, 0.0, 1.0)  # a float
        return self.feet0 + self.dfeet * blend, self.psi0 + self.dpsi * blend

    def end(self) -> tuple[np.ndarray, np.ndarray]:
        """The map ``(feet, psi)`` the blend arrives at."""
        return self.feet0 + self.dfeet, self.psi0 + self.dpsi

    def ended(self, t: float) -> bool:
        """Whether the map has arrived at time ``t``."""
        return t >= self.t0 + self.duration


class BalanceRequest(NamedTuple):
    """A balancing transition asked for (``CrawlController.balance``): ``displacement`` of the
    desired ``[x_b, z_b, roll, pitch]``, ``leg`` and the ``a`` to drive it to (None: keep),
    ``duration`` s."""

    displacement: np.ndarray
    leg: int | None
    a: float | None
    duration: float

    @classmethod
    def checked(
        cls,
        displacement: tuple[float, float, float, float],
        leg: int | None,
        a: float | None,
        duration: float,
    ) -> BalanceRequest:
        """The request, its values checked (ValueError naming the parameter and its range)."""
        if not duration > 0:
            raise ValueError(f"duration must be > 0 s, got {duration!r}")
        if leg is not None and leg not in range(bert.N_LEGS):
            raise ValueError(f"leg must be in 0..3 (Fr, Fl, Rl, Rr), got {leg!r}")
        if a is not None and not -1.0 <= a <= 1.0:
            raise ValueError(f"a must be in [-1, 1], got {a!r}")
        return cls(np.asarray(displacement, dtype=float), leg, a, float(duration))
