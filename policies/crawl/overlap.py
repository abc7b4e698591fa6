"""Overlapped phases of the crawl gait (issue 10, item 2): Unload begun while Move CoG
finishes, and the next Move CoG begun during Load. Both are off by default
(:class:`policies.crawl.params.GaitParams` ``unload_overlap = load_overlap = 0``: the thesis
gait of Fig. 4.13, bit for bit).

**Unload during Move CoG** (``unload_overlap`` u, a fraction of ``unload_time`` U). Thesis:
Move CoG (§4.4.4) takes the CoG to its target in ``T`` s (a quintic, §3.4), then Unload
(§4.4.5) ramps the selected leg's load coordinate ``a`` (eq. 3.14) from its value there to -1
in U s. Overlapped, the unload ramp starts ``lead = u U`` s before the CoG arrives, and the two
ramps of ``a`` add up while both run (:func:`move_cog_load`); Unload runs the rest of its ramp
(:func:`unload_load`). ``a`` reaches -1 U s after its ramp began, i.e. ``(1 - u) U`` s after
the CoG reached its target: the commanded lift-off always happens with the CoG at target,
``(1 - u) U`` s earlier than in the thesis gait. Where static stability does not permit the
whole lead, it is shortened (:func:`feasible_unload_lead`): along the overlapped trajectory
every foot but the unloading one must carry at least :data:`MIN_SUPPORT_SHARE` of the weight
in the Four-Contact-Points equilibrium (eq. 3.15), i.e. the CoG, less the unloading leg's share,
stays inside the other three feet's triangle.

**Move CoG during Load** (``load_overlap`` l, a fraction of ``load_time`` L). Thesis: Load
(§4.4.7) ramps the landed leg's ``a`` from -1 to 0 in L s, then Stance, Next leg and Move CoG
follow. Overlapped, Load ends after ``(1 - l) L`` s (:func:`load_end`) with the landed leg not
yet at its share. Next leg's Alg. 1 gives the next leg its load share of that moment (theta
continuous), and Move CoG's ramp of the next leg's ``a`` to the most even share at the target
also brings the landed leg to its share there, while the CoG moves. The CoG starts from the
last target, inside the triangle of the three feet the swing stood on, so any share of the
landed leg is statically feasible; along Move CoG the forces are the interpolation of two
feasible distributions.

Pure functions on numbers (no simulator), called by :class:`policies.crawl.gait.CrawlController`.
"""

from __future__ import annotations

from typing import Final

import numpy as np

from bert_gym import robot as bert
from policies.crawl import equilibrium as ve
from policies.crawl.hermite import quintic
from policies.crawl.params import GaitParams

# Of the robot's weight: the least normal force a support foot may be asked for while the
# unloading ramp runs before the CoG has reached its target (feasible_unload_lead).
MIN_SUPPORT_SHARE: Final[float] = 0.05
_LEAD_STEPS: Final[int] = 10  # leads tried, from the whole one down in tenths
_SAMPLES: Final[int] = 12  # ticks of the overlapped trajectory checked per lead
_ALL = np.ones(bert.N_LEGS, dtype=bool)


def move_cog_load(
    elapsed: float, move_time: float, a_from: float, a_to: float, lead: float, unload_time: float
) -> tuple[float, float]:
    """``(a of Move CoG's own ramp, a commanded)`` at ``elapsed`` s into Move CoG (§4.4.4).

    Move CoG ramps ``a`` from ``a_from`` to ``a_to`` over ``move_time`` s (a quintic); with
    ``lead`` > 0 s the unload ramp (``a_to`` to -1 over ``unload_time`` s, §4.4.5) starts
    ``lead`` s before Move CoG ends and is added. ``lead`` 0: both values are the thesis'.
    """
    a_move = float(quintic(elapsed, 0.0, move_time, a_from, a_to))
    if lead <= 0.0:
        return a_move, a_move
    start = move_time - lead
    return a_move, a_move + float(quintic(elapsed - start, 0.0, unload_time, 0.0, -1.0 - a_to))


def unload_running(elapsed: float, move_time: float, lead: float) -> bool:
    """Whether the overlapped unload ramp runs ``elapsed`` s into Move CoG: from ``lead`` s
    before its end at ``move_time`` s on; never without a lead (the thesis)."""
    return lead > 0.0 and elapsed >= move_time - lead


def unload_start(elapsed: float, move_time: float, lead: float) -> float:
    """How long (s) the unload ramp has run when Move CoG ends at ``elapsed`` s (a tick at or
    after ``move_time``): 0 without a ``lead`` (the thesis: Unload starts the ramp)."""
    return elapsed - (move_time - lead) if lead > 0.0 else 0.0


def unload_load(elapsed: float, started: float, unload_time: float, a_start: float) -> float:
    """``a`` at ``elapsed`` s into Unload (§4.4.5): the quintic from ``a_start`` (Move CoG's
    target value) to -1 over ``unload_time`` s, ``started`` s of which ran in Move CoG."""
    return float(quintic(elapsed + started, 0.0, unload_time, a_start, -1.0))


def load_end(params: GaitParams) -> float:
    """When Load ends (s after contact, §4.4.7): ``load_time`` less its ``load_overlap``
    fraction, which the next Move CoG completes."""
    return params.load_time * (1.0 - params.load_overlap)


def feasible_unload_lead(
    pose_from: ve.Pose,
    pose_to: ve.Pose,
    feet: np.ndarray,
    psi: np.ndarray,
    leg: int,
    a_from: float,
    a_to: float,
    move_time: float,
    params: GaitParams,
    robot: bert.Robot = bert.THESIS,
) -> float:
    """The longest unload lead (s), at most ``unload_overlap * unload_time`` and ``move_time``,
    in tenths of it, that static stability permits: at :data:`_SAMPLES` instants of the
    overlap (pose by Move CoG's quintic from ``pose_from`` to ``pose_to``, ``a`` by
    :func:`move_cog_load`) the equilibrium on ``feet`` (4, 3, m in F; ``psi`` rad) with ``leg``
    selected exists and each other foot carries at least :data:`MIN_SUPPORT_SHARE` of the
    weight. 0 when none does, or ``unload_overlap`` is 0. After Move CoG the CoG is at its
    target (margin planned), where ``a`` from its value then to -1 is feasible as in the thesis.
    The equilibria and the weight are ``robot``'s.
    """
    whole = min(params.unload_overlap * params.unload_time, move_time)
    if whole <= 0.0:
        return 0.0
    others = [i for i in range(bert.N_LEGS) if i != leg]
    least = MIN_SUPPORT_SHARE * ve.statics(robot).weight  # N
    start, end = pose_from.as_array(), pose_to.as_array()
    for k in range(_LEAD_STEPS, 0, -1):
        lead = whole * k / _LEAD_STEPS
        ok = True
        for t in np.linspace(move_time - lead, move_time, _SAMPLES).tolist():
            pose = ve.Pose(*map(float, quintic(t, 0.0, move_time, start, end)))
            _, a = move_cog_load(t, move_time, a_from, a_to, lead, params.unload_time)
            sol = ve.solve(pose, feet, _ALL, psi, leg, a, params.servo_kp, robot)
            if not sol.ok or sol.forces[others, 2].min() < least:
                ok = False
                break
        if ok:
            return lead
    return 0.0
