"""Named, seeded terrain suites: lists of JSON-serialisable specs for ``terrains.from_spec``.

Each entry is a plain dict ``{"name": ..., "kind": ..., "seed": ..., **params}``; names are unique
across all suites, so an entry can be looked up by name alone (``suite_entry``). Every entry is a
*course* (``terrains.course_end``): level ground to the pad's front edge x = 0.35 m, obstacles,
level ground again. The evaluation counts a course as crossed when the trunk has gone past its
end far enough for the rear feet to be past the last obstacle too.

How the thesis' terrains are read (Federigi 2017, ch. 5-6). The thesis gives the obstacles only
as pictures (Figs. 5.10, 5.14, 6.6) without dimensions, except Exp. 1's 8 %; the heights below
are read from the text's wording and scaled to what a 0.16 m leg walking statically can do. The
lengths are ours: the figures show the robot walking over obstacles with all four feet, so every
course is long enough that each foot climbs on and off obstacles (the seeds are chosen so that
the feet's tracks, y = +-0.09 m, both cross blocks), and short enough for a few-minute walk.

* Sim. 3 (Figs. 5.4-5.6) "locomotion on even terrain" and the "preliminary walking on flat floor"
  of Exp. 1 (Fig. 6.1): ``flat``, crossed over the same 0.4 m as the rough courses.
* Sim. 4 (Figs. 5.7-5.10) "climbed over a set of obstacles of which it was completely not aware":
  a few low blocks, read as sparse ``tiles`` (15 % of the 0.1 m tiles raised) of 8-12 mm, i.e.
  about 1 cm, over 0.4 m.
* Sim. 5 (Figs. 5.11-5.14) "a more rough set of obstacles ... far more demanding of the structural
  joints limits" (joint limits were disabled): dense ``tiles`` (every 0.1 m tile) of 5-20 mm over
  0.4 m.
* Exp. 1 (Figs. 6.2-6.5) "an obstacle which is 8 % the distance between the trunk and the floor":
  a ``step`` of ``height_fraction`` 0.08 of the nominal trunk height 0.13 m (10.4 mm), 0.3 m deep,
  across the whole path, 5 cm past the start pad, with a flat approach: every foot steps up onto
  it and down off it.
* Exp. 2 (Figs. 6.6-6.10) "a number of obstacles in a random disposition along the path",
  covered by a rubber carpet: ``tiles`` of 0.15 m, half of them raised, 5-15 mm, over three tile
  columns (0.45 m). The carpet, which rounded the sharp tile edges, is not modelled: the edges
  stay sharp.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any, Final

from terrains.generators import KINDS

_Spec = dict[str, Any]

# an entry's name becomes file names (evaluation: plots/<name>_joints.png, trajectories/
# <name>_ep0.npz): letters, digits, "_", "-" and "." (not first), at most NAME_MAX_LENGTH long
NAME_MAX_LENGTH: Final[int] = 100
_NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9_.-]*")


def check_name(name: Any) -> str:
    """``name`` if it can be a suite entry's name, safe as part of a file name on every system
    (no ``/``, no ``..``, no leading ``.``, at most :data:`NAME_MAX_LENGTH` characters); else
    ValueError saying what is allowed."""
    if not isinstance(name, str):
        raise ValueError(f"name must be a string, got {name!r}")
    if len(name) > NAME_MAX_LENGTH or _NAME.fullmatch(name) is None:
        shown = name if len(name) <= 40 else name[:37] + "..."
        raise ValueError(
            f"name must be 1-{NAME_MAX_LENGTH} letters, digits, '_', '-' or '.' (not first), "
            f"got {shown!r} ({len(name)} characters)"
        )
    return name


_THESIS: Final[tuple[_Spec, ...]] = (
    {"name": "thesis_sim3_flat", "kind": "flat", "seed": 3, "length": 0.4},
    {
        "name": "thesis_sim4_uneven",
        "kind": "tiles",
        "seed": 7,
        "min_height": 0.008,
        "max_height": 0.012,
        "tile_size": 0.1,
        "coverage": 0.15,
        "length": 0.4,
    },
    {
        "name": "thesis_sim5_rough",
        "kind": "tiles",
        "seed": 5,
        "min_height": 0.005,
        "max_height": 0.02,
        "tile_size": 0.1,
        "coverage": 1.0,
        "length": 0.4,
    },
    {
        "name": "thesis_exp1_step",
        "kind": "step",
        "seed": 1,
        "height_fraction": 0.08,
        "x": 0.4,
        "depth": 0.3,
    },
    {
        "name": "thesis_exp2_rough",
        "kind": "tiles",
        "seed": 10,
        "min_height": 0.005,
        "max_height": 0.015,
        "tile_size": 0.15,
        "coverage": 0.5,
        "length": 0.45,
    },
)

ROUGH_DIFFICULTIES: Final[tuple[float, ...]] = (0.2, 0.4, 0.6, 0.8)  # graded, below the frontier
HARD_DIFFICULTY: Final[float] = 1.0  # about the edge of what Bert's 0.16 m legs can walk


def _graded(prefix: str, difficulties: tuple[float, ...], seed0: int) -> tuple[_Spec, ...]:
    """Every kind but flat at each of ``difficulties``, at the kinds' default course lengths."""
    entries: list[_Spec] = []
    for kind in KINDS:
        if kind == "flat":
            continue
        for difficulty in difficulties:
            entries.append(
                {
                    "name": f"{prefix}_{kind}_d{round(difficulty * 100):03d}",
                    "kind": kind,
                    "seed": seed0 + len(entries),
                    "difficulty": difficulty,
                }
            )
    return tuple(entries)


_ROUGH: Final[tuple[_Spec, ...]] = (
    {"name": "rough_flat", "kind": "flat", "seed": 100},
    *_graded("rough", ROUGH_DIFFICULTIES, 101),
)

_HARD: Final[tuple[_Spec, ...]] = _graded("hard", (HARD_DIFFICULTY,), 200)

# One course of each obstacle a crossing expert must manage, at sizes the thesis' robot walks:
# tiles, sparse blocks, a step up and down, stairs, a slope up and down, smooth noise.
_CROSSING: Final[tuple[_Spec, ...]] = (
    {"name": "crossing_tiles_12mm", "kind": "tiles", "seed": 300, "max_height": 0.012},
    {
        "name": "crossing_tiles_5_20mm",
        "kind": "tiles",
        "seed": 301,
        "min_height": 0.005,
        "max_height": 0.02,
    },
    {
        "name": "crossing_sparse_blocks",
        "kind": "tiles",
        "seed": 322,  # blocks on both feet's lines (302 put none there: the walk was flat)
        "min_height": 0.008,
        "max_height": 0.015,
        "coverage": 0.25,
    },
    {"name": "crossing_step_11mm", "kind": "step", "seed": 303, "height": 0.011, "depth": 0.3},
    {"name": "crossing_stairs_10mm", "kind": "stairs", "seed": 304, "rise": 0.01, "n_steps": 2},
    {"name": "crossing_slope_6deg", "kind": "slope", "seed": 305, "angle_deg": 6.0},
    {"name": "crossing_noise_10mm", "kind": "noise", "seed": 306, "amplitude": 0.01},
)

# CI-sized: 0.1 m courses, so that a crossing is a short walk (the trunk goes 0.65 m).
_SMOKE: Final[tuple[_Spec, ...]] = (
    {"name": "smoke_flat", "kind": "flat", "seed": 0, "length": 0.1},
    {
        "name": "smoke_tiles",
        "kind": "tiles",
        "seed": 1,
        "max_height": 0.005,
        "tile_size": 0.1,
        "length": 0.1,
    },
)

_REGISTRY: Final[Mapping[str, tuple[_Spec, ...]]] = MappingProxyType(
    {
        "thesis": _THESIS,
        "rough": _ROUGH,
        "hard": _HARD,
        "crossing": _CROSSING,
        "smoke": _SMOKE,
    }
)

SUITES: Final[Mapping[str, str]] = MappingProxyType(
    {
        "thesis": "the thesis' cases as courses: flat (Sim. 3), sparse 8-12 mm blocks (Sim. 4), "
        "5-20 mm tiles (Sim. 5), the 8 % step up and down (Exp. 1), 5-15 mm tiles (Exp. 2)",
        "rough": "graded set: flat, then step, tiles, slope, stairs, noise at difficulty "
        + ", ".join(f"{d:g}" for d in ROUGH_DIFFICULTIES),
        "hard": "the frontier: step, tiles, slope, stairs, noise at difficulty "
        f"{HARD_DIFFICULTY:g}",
        "crossing": "one course per obstacle: 12 mm and 5-20 mm tiles, sparse blocks, an 11 mm "
        "step, two 10 mm stairs, a 6 deg slope, 10 mm noise (each up and down)",
        "smoke": "two quick terrains for CI: flat and 5 mm tiles, 0.1 m courses",
    }
)


def suite(name: str) -> list[dict[str, Any]]:
    """The seeded terrain specs of suite ``name`` (one of SUITES), as fresh copies."""
    if name not in _REGISTRY:
        raise ValueError(
            f"unknown terrain suite {name!r}; suite must be one of: {', '.join(SUITES)}"
        )
    return [dict(entry) for entry in _REGISTRY[name]]


def suite_entry(name: str, suite_name: str | None = None) -> dict[str, Any]:
    """The spec called ``name``, from suite ``suite_name`` or, if None, from any suite (a copy)."""
    names = [suite_name] if suite_name is not None else list(SUITES)
    for candidate in names:
        for entry in suite(candidate):
            if entry["name"] == name:
                return entry
    where = f"suite {suite_name!r}" if suite_name is not None else "any suite"
    known = ", ".join(entry["name"] for n in names for entry in _REGISTRY[n])
    raise ValueError(f"no terrain named {name!r} in {where}; names: {known}")
