"""Move CoG's plan search (§4.4.4) and the re-placement that replaces error code 1 (issue 25).

:func:`search_move` is the order in which Next leg tries to plan Move CoG for one leg (the SM
threshold lowered towards ``sm_min``, the trunk pitched with the feet's plane and level, the
landing kept reachable below its depth, the step shortened). Where it finds nothing for the
next leg, the thesis stops with error code 1 ("give an error code and stop", §4.4.4), and the
controller first re-places the leg that stepped last further forward
(``CrawlController._next_leg_tick``).

That is not always the cure. On two 12 mm stairs the front feet stand 24 mm above the rear
ones, and Rl cannot be lifted: the CoG would have to go 12 cm forward, past the diagonal Rr-Fl,
where Rl's own leg is at the end of its reach while the front hips pass their Tab. 4.1 limit
(docs/thesis-notes.md, "Re-planning the stance"). Re-placing Fr, the leg that stepped last, does
not move that diagonal. :func:`find_replacement` looks one step ahead instead: it re-places one
of the other stance feet by a few cm, forwards or backwards (:attr:`GaitParams.replan_shifts`),
and keeps the first re-placement whose own plan exists and after which the blocked leg has one,
on the stance it predicts (the re-placed foot at its planned landing x, at the height it lifted
off from, and the trunk at that step's Move CoG target). Pure numbers on the planner.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from bert_gym import robot as bert
from policies.crawl import planner
from policies.crawl.params import GaitParams

LEVEL_PITCH = 1e-4  # rad: a planned trunk pitch at most this is level (no second, level try)

# Where the swing foot lands along x (m in F) as a function of the body x (m) and the trunk
# pitch (rad) at Move CoG's target, before the step is scaled.
Nominal = Callable[[float, float], float]


def on_pattern(shoulder_x: float, offset: float) -> Nominal:
    """Fig. 4.22's landing: ``offset`` m ahead of the shoulder (``shoulder_x`` m in B) at the
    planned body x, the shoulder's x in F following the trunk's pitch."""

    def nominal(x: float, pitch: float) -> float:
        return x + math.cos(pitch) * shoulder_x + offset

    return nominal


def shifted(lift_x: float, shift: float) -> Nominal:
    """A re-placement's landing: ``shift`` m along x from where the foot lifts off
    (``lift_x`` m in F), whatever the body does."""

    def nominal(x: float, pitch: float) -> float:
        return lift_x + shift

    return nominal


def plane_pitch(params: GaitParams, feet: np.ndarray) -> float:
    """The trunk pitch Move CoG plans first (rad): ``pitch_gain`` of the feet's plane
    (:func:`policies.crawl.planner.foot_plane_pitch`), bounded by ``max_pitch``."""
    plane = planner.foot_plane_pitch(feet)
    return float(np.clip(params.pitch_gain * plane, -params.max_pitch, params.max_pitch))


def replan_pitches(params: GaitParams, feet: np.ndarray) -> tuple[float, ...]:
    """The trunk pitches a re-plan tries (rad): the feet's plane pitch offset by each of
    ``replan_pitches`` in turn, bounded by ``max_pitch``, those :func:`search_move` tries
    anyway left out. Where one foot pair of a diagonal stands higher than the other (a step
    under Fr and Rl only) the plane is level, yet a nose-up trunk lowers the rear shoulders
    towards a rear foot at the end of its reach and turns the front hips away from their
    limit."""
    base = plane_pitch(params, feet)
    tried = {base, 0.0}
    out: list[float] = []
    for offset in params.replan_pitches:
        pitch = float(np.clip(base + offset, -params.max_pitch, params.max_pitch))
        if all(abs(pitch - q) > LEVEL_PITCH for q in (*tried, *out)):
            out.append(pitch)
    return tuple(out)


def search_move(
    params: GaitParams,
    feet: np.ndarray,
    psi: np.ndarray,
    leg: int,
    start: tuple[float, float],
    nominal: Nominal,
    robot: bert.Robot = bert.THESIS,
    pitches: tuple[float, ...] | None = None,
) -> tuple[planner.MovePlan, bool] | None:
    """Move CoG's target for lifting ``leg`` (§4.4.4, eq. 4.4, Alg. 3) on the map ``feet``
    (4, 3; m in F), ``psi`` (rad), the trunk starting at body ``start`` = (x, z) (m), the swing
    to land at ``nominal``. Tried in order until Alg. 3's band is open: the margin from the
    SM threshold down to ``sm_min`` in ``margin_step`` steps, at each the trunk pitched with
    the feet's plane (``pitch_gain``) and, failing that, level, at each the landing point kept
    reachable ``search_reserve`` below the landing depth (Fig. 4.21's search) and, failing that,
    at the landing depth; then all of it with the step shortened to ``retry_scales[0]``.
    ``pitches`` (rad) replaces the two trunk pitches (:func:`replan_pitches`).

    Returns the plan and whether it is a fallback (not the first margin and pitch), or None."""
    p = params
    if pitches is None:
        pitch = plane_pitch(params, feet)
        pitches = (pitch, 0.0) if abs(pitch) > LEVEL_PITCH else (0.0,)
    levels = np.arange(p.sm_threshold, p.sm_min - planner.RANGE_END, -p.margin_step)
    lift = feet[leg].copy()

    def landing_at(scale: float, depth: float) -> Callable[[float, float], np.ndarray]:
        def landing(x: float, pitch_: float) -> np.ndarray:
            z = lift[2] - depth
            return np.array([lift[0] + scale * (nominal(x, pitch_) - lift[0]), lift[1], z])

        return landing

    depths = (p.landing_depth + p.search_reserve, p.landing_depth)
    tries = [
        (float(threshold), (0.0, trunk_pitch), scale, depth)
        for scale in (1.0, *p.retry_scales[:1])
        for threshold in levels
        for trunk_pitch in pitches
        for depth in depths
    ]
    for k, (threshold, attitude, scale, depth) in enumerate(tries):
        target = planner.plan_move(
            feet,
            psi,
            leg,
            start[0],
            start[1],
            threshold,
            attitude,
            landing_at(scale, depth),
            p.reach_fraction,
            p.joint_margin,
            p.height_fraction,
            robot,
        )
        if target is not None:
            return target, k >= len(depths)
    return None


def search_wide(
    params: GaitParams,
    feet: np.ndarray,
    psi: np.ndarray,
    leg: int,
    start: tuple[float, float],
    nominal: Nominal,
    robot: bert.Robot = bert.THESIS,
) -> tuple[planner.MovePlan, bool] | None:
    """:func:`search_move`, and failing that the same at every pitch of
    :func:`replan_pitches`: a re-plan's search (arguments and result as there)."""
    found = search_move(params, feet, psi, leg, start, nominal, robot)
    if found is None:
        pitches = replan_pitches(params, feet)
        if pitches:
            found = search_move(params, feet, psi, leg, start, nominal, robot, pitches)
    return found


@dataclass(frozen=True)
class Replacement:
    """A foot re-placed before the leg that had no plan: ``leg`` steps by ``shift`` m along x
    (from where it stands) with Move CoG's ``plan``; then ``blocked`` is planned again."""

    leg: int
    shift: float
    plan: planner.MovePlan
    blocked: int


def candidates(blocked: int, shifts: tuple[float, ...]) -> Iterator[tuple[int, float]]:
    """The re-placements :func:`find_replacement` tries, in order: the two feet of the edge
    that decides ``blocked``'s margin (Tab. 4.3), then the third stance foot, each by every
    shift of ``shifts`` (m) in turn."""
    edge = planner.CRITICAL_EDGE[blocked]
    third = tuple(i for i in range(bert.N_LEGS) if i not in (blocked, *edge))
    for leg in (*edge, *third):
        for shift in shifts:
            yield leg, shift


def replaces_last(params: GaitParams, last: int, blocked: int) -> bool:
    """Whether Next leg re-places ``last``, the leg that stepped last, further forward without
    looking ahead when ``blocked`` has no plan: always with ``replan_search`` "first" (the
    rule since the thesis-era planner); with "deep" only where ``last`` is on ``blocked``'s
    critical edge (Tab. 4.3), where moving it moves the edge that decides the margin. On a
    10 deg slope Fr, re-placed for Rl again and again, stretches the stance until no
    re-placement frees Rl (docs/thesis-notes.md)."""
    return params.replan_search == "first" or last in planner.CRITICAL_EDGE[blocked]


def _replaced(
    params: GaitParams,
    feet: np.ndarray,
    psi: np.ndarray,
    leg: int,
    shift: float,
    start: tuple[float, float],
    robot: bert.Robot,
) -> tuple[planner.MovePlan, np.ndarray] | None:
    """``leg`` re-placed by ``shift`` m from where it stands, the trunk starting at ``start``:
    its Move CoG plan (:func:`search_wide`) and the stance it predicts (its foot at the plan's
    landing x, at its lift-off height); None when that step has no plan."""
    found = search_wide(params, feet, psi, leg, start, shifted(float(feet[leg, 0]), shift), robot)
    if found is None:
        return None
    after = feet.copy()
    after[leg, 0] = found[0].landing_x
    return found[0], after


def _replacements(
    params: GaitParams,
    feet: np.ndarray,
    psi: np.ndarray,
    blocked: int,
    start: tuple[float, float],
    robot: bert.Robot,
    other_than: int = -1,
) -> Iterator[tuple[int, float, planner.MovePlan, np.ndarray]]:
    """The re-placements of :func:`candidates` for ``blocked`` (but of the leg ``other_than``)
    that have a plan, in order: each leg, shift (m), its plan and the stance it predicts
    (:func:`_replaced`)."""
    for leg, shift in candidates(blocked, params.replan_shifts):
        step = None if leg == other_than else _replaced(params, feet, psi, leg, shift, start, robot)
        if step is not None:
            yield leg, shift, step[0], step[1]


def find_replacement(
    params: GaitParams,
    feet: np.ndarray,
    psi: np.ndarray,
    blocked: int,
    start: tuple[float, float],
    blocked_nominal: Nominal,
    robot: bert.Robot = bert.THESIS,
) -> Replacement | None:
    """A plan for the leg ``blocked`` that :func:`search_move` found none for.

    ``feet``, ``psi`` are the re-estimated map, ``start`` the body (x, z) now (m) and
    ``blocked_nominal`` where ``blocked``'s swing would land (Fig. 4.22). First ``blocked``
    itself at the pitches of :func:`replan_pitches` (a :class:`Replacement` of ``blocked`` by
    0 m: its own step); then a re-placement of :func:`candidates` that :func:`search_wide`
    plans and on whose stance (the trunk at the plan's target) :func:`search_wide` plans
    ``blocked``'s step too: the first such with ``replan_search`` "first", the one that
    leaves ``blocked`` the largest margin (then the widest band of Alg. 3) with "deep"
    (:func:`_best_replacement`). None when nothing does (error code 1)."""
    pitches = replan_pitches(params, feet)
    if pitches:
        found = search_move(params, feet, psi, blocked, start, blocked_nominal, robot, pitches)
        if found is not None:
            return Replacement(blocked, 0.0, found[0], blocked)
    steps = _replacements(params, feet, psi, blocked, start, robot)
    if params.replan_search == "deep":
        return _best_replacement(params, list(steps), psi, blocked, blocked_nominal, robot)
    for leg, shift, plan, after in steps:
        if search_wide(params, after, psi, blocked, (plan.x, plan.z), blocked_nominal, robot):
            return Replacement(leg, shift, plan, blocked)
    return None


def _best_replacement(
    params: GaitParams,
    steps: list[tuple[int, float, planner.MovePlan, np.ndarray]],
    psi: np.ndarray,
    blocked: int,
    blocked_nominal: Nominal,
    robot: bert.Robot,
) -> Replacement | None:
    """``replan_search`` "deep": of the planned re-placements ``steps`` (:func:`_replacements`;
    the other arguments as :func:`find_replacement`) after which ``blocked`` has a plan, the
    one whose plan has the largest margin (to 0.1 mm), then the widest band of Alg. 3: the
    first that works is often one that leaves the stance a few mm from closing again. Where
    none works, the first re-placement after which a second one (of another foot) gives
    ``blocked`` a plan: the next Next leg, planning ``blocked`` again, finds that second one."""
    best: Replacement | None = None
    score = (-math.inf, -math.inf)
    for leg, shift, plan, after in steps:
        found = search_wide(params, after, psi, blocked, (plan.x, plan.z), blocked_nominal, robot)
        if found is None:
            continue
        target = found[0]
        key = (round(target.margin, 4), target.limits.z_max - target.limits.z_min)
        if key > score:
            best, score = Replacement(leg, shift, plan, blocked), key
    if best is not None:
        return best
    for leg, shift, plan, after in steps:
        start2 = (plan.x, plan.z)
        for _, _, plan2, after2 in _replacements(params, after, psi, blocked, start2, robot, leg):
            start3 = (plan2.x, plan2.z)
            if search_wide(params, after2, psi, blocked, start3, blocked_nominal, robot):
                return Replacement(leg, shift, plan, blocked)
    return None
