"""A stance foot that slid off an edge, found from the sensors, and the map re-anchored on the
three feet that did not move (issue 25).

Move CoG (§4.4.4) and Unload (§4.4.5) hold the trunk for the feet where the stance
re-estimation (§4.4.2) put them in Next leg. A foot placed near the edge of a tile or block
can slide off it while the CoG moves: on the sparse blocks of frontier seed 9082 the rear
right foot dropped 13.6 mm off a block 1 s before the front right one lifted, and the map
still had it on the block. The virtual equilibrium then holds the trunk 5 deg off the planned
roll, the CoG (14 cm up) moves 10-15 mm sideways, and the leg lifts at 2.21 cm instead of the
planned 3.0 cm (``docs/thesis-notes.md``, "A foot that slid off an edge, and the map
re-anchored").

The encoders and the IMU see it (:func:`slid_foot`): each stance foot, placed in F where the
map says and measured relative to B in the heading frame, gives its own estimate of B's
height; the feet that stand where the map says agree, and a foot that dropped or rose off an
edge gives another. Only the height is compared: along x the feet roll and slide a few mm in
every Move CoG on flat ground too (up to 6 mm, docs/thesis-notes.md "The short contact
losses"), whereas their heights agree within 0.14 mm over 60 s of flat walking (seed 0, every
control step of Move CoG and Unload). The leg that unloads is left out in Unload, and in Move
CoG once the overlapped unload ramp runs (``unload_overlap``): its foot rises as its load
goes (up to 2.2 mm on flat ground).

:func:`reanchored` then re-estimates only that foot, through B as the other three estimate
it (:func:`policies.crawl.stance.reestimated`), which is the recovery the earlier slip guard
lacked: it re-estimated every foot, trusting the slid one as much as the others.

With ``GaitParams.slide_threshold`` > 0 (the default, 3 mm; 0 is the thesis' map) the
controller looks in every control step of Move CoG and Unload and, where a foot slid, plans
Move CoG again from where the trunk is, on the re-anchored map, at most :data:`MAX_REANCHORS`
times per step. Measured on 50 held-out seeds (9150-9199, ``benchmarks/frontier.py --rows
mixed,sparse``): every lift-off at >= 2.5 cm on 48/50 of the 5-20 mm tiles and 50/50 of the
sparse blocks, against 47/50 and 45/50 on the thesis' map, at the same speed. Two feet that
slide at once are not told apart; the map is then kept.
"""

from __future__ import annotations

from typing import Final, NamedTuple

import numpy as np

from bert_gym import kinematics as kin
from bert_gym import robot as bert
from policies.crawl import equilibrium as ve
from policies.crawl import stance
from policies.crawl.params import GaitParams
from policies.crawl.sensors import Sensors

# Re-anchorings per step at most: both front feet can slide off their tiles in one Move CoG
# (12 mm tiles, frontier seed 9102: Fl 6 mm, then Fr 10 mm, 0.6 s apart); a bound, so that a
# foot that keeps sliding cannot restart Move CoG for ever.
MAX_REANCHORS: Final[int] = 2


def watches(params: GaitParams) -> bool:
    """Whether the controller looks for slides: ``slide_threshold`` > 0 and no overlapped Load
    (``load_overlap`` 0). An overlapped Load ends before the landed foot has settled, and it
    can still bounce in the air in the next Move CoG (flat ground, ``unload_overlap`` and
    ``load_overlap`` 1: Fr 1-3.5 mm up with no load for 0.4 s after Load, Rr 7 mm up), which
    its height alone cannot tell from a slide."""
    return params.slide_threshold > 0.0 and not params.load_overlap > 0.0


def body_heights(s: Sensors, feet: np.ndarray, psi: np.ndarray, robot: bert.Robot) -> np.ndarray:
    """Each foot's estimate of B's height in F (m, (4,)): its map height ``feet`` (4, 3; m in
    F, rolled to the shank angle it has now from ``psi``) less its height relative to B
    measured by the encoders and the IMU (heading frame, §4.4.2)."""
    rel = kin.feet_heading(s.q, s.roll, s.pitch, robot)
    anchored = ve.rolled_feet(feet, psi, s.q, s.pitch, robot)
    return anchored[:, 2] - rel[:, 2]


def slid_foot(heights: np.ndarray, legs: list[int], threshold: float) -> int | None:
    """The foot among ``legs`` (at least three stance feet) whose estimate of B's height
    (:func:`body_heights`, m) lies more than ``threshold`` m from the mean of the others', the
    others agreeing within half of it; of several, the farthest. None: no foot slid (or more
    than one did, and which ones cannot be told)."""
    found, farthest = None, threshold
    for k in legs:
        others = heights[[j for j in legs if j != k]]
        centre = float(np.mean(others))
        if float(np.max(np.abs(others - centre))) >= threshold / 2:
            continue
        off = abs(float(heights[k]) - centre)
        if off > farthest:
            found, farthest = k, off
    return found


class Reanchored(NamedTuple):
    """The ``leg`` that slid and the map with it measured again: ``feet`` (4, 3; m in F) and
    shank angles ``psi`` (rad)."""

    leg: int
    feet: np.ndarray
    psi: np.ndarray


def reanchored(
    s: Sensors,
    feet: np.ndarray,
    psi: np.ndarray,
    unloading: int | None,
    threshold: float,
    robot: bert.Robot = bert.THESIS,
) -> Reanchored | None:
    """The map ``(feet, psi)`` (four feet down; m in F, rad) with the foot that slid by more
    than ``threshold`` m (:func:`slid_foot`) measured again, placed through B as the other
    compared feet estimate it (§4.4.2). ``unloading`` is the leg left out of the comparison
    (the one Unload, or Move CoG's overlapped ramp, unloads), or None. None: no foot slid; the
    map passed in is not changed."""
    legs = [k for k in range(bert.N_LEGS) if k != unloading]
    leg = slid_foot(body_heights(s, feet, psi, robot), legs, threshold)
    if leg is None:
        return None
    compared, one = np.zeros(bert.N_LEGS, dtype=bool), np.zeros(bert.N_LEGS, dtype=bool)
    compared[legs], one[leg] = True, True
    return Reanchored(leg, *stance.reestimated(s, feet, psi, compared, one, robot))
