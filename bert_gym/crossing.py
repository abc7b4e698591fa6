"""What crossing a course means: the one definition of success in the project.

A terrain spec is a *course* (:func:`terrains.course_end`): level ground, obstacles up to world
x = ``course_end``, level ground again. A course is **crossed** when the trunk has travelled
:func:`crossing_goal` metres along +x. The goal puts the rear feet past the last obstacle: the
trunk starts at x = 0 (the model's home pose), the rear shoulders are half the hip-to-shoulder
distance behind it (``robot.L_HS / 2`` = 0.15 m) and the rear feet stand under them, so the trunk
must reach ``course_end + L_HS / 2`` plus a margin of one gait step (CROSSING_MARGIN), which
keeps a rear foot that lags its shoulder past the end too.

``BertCrawl-v0`` reports it as ``info["is_success"]`` (what SB3's ``EvalCallback`` and
``evaluate_policy`` read) and ends the episode there with ``terminate_on_success=True``;
``bert-crawl evaluate``, ``collect`` and ``train`` use the same goal, and add that the walk
must not fall or stop before it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Final

import terrains
from bert_gym import robot

CROSSING_MARGIN: Final[float] = 0.05  # m past course_end for the rear feet: one 5 cm gait step
HALF_BODY: Final[float] = robot.L_HS / 2  # m, trunk centre to the rear shoulders (thesis §1.3)
TRUNK_START_X: Final[float] = 0.0  # m, world x of the trunk at reset (home pose over the pad)


def crossing_goal(spec: Mapping[str, Any]) -> float:
    """Metres of trunk travel along +x that cross course ``spec``: its ``"goal"`` if it has one,
    else ``course_end - TRUNK_START_X + HALF_BODY + CROSSING_MARGIN`` (0.95 m for a default
    0.4 m course, 0.9 m for the thesis' Exp. 1 step). ValueError for an invalid spec."""
    end = terrains.course_end(spec)  # validates the spec, its goal included
    if spec.get("goal") is not None:
        return float(spec["goal"])
    return round(end - TRUNK_START_X + HALF_BODY + CROSSING_MARGIN, 9)  # m, to the nanometre
