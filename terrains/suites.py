"""Named, seeded terrain suites: lists of JSON-serialisable specs for ``terrains.from_spec``.

Each entry is a plain dict ``{"name": ..., "kind": ..., "seed": ..., **params}``; names are unique
across all suites, so an entry can be looked up by name alone (``suite_entry``).

How the thesis' terrains are read (Federigi 2017, ch. 5-6). The thesis gives the obstacles only
as pictures (Figs. 5.10, 5.14, 6.6) without dimensions, except Exp. 1's 8 %; the heights below
are read from the text's wording and scaled to what a 0.16 m leg walking statically can do.

* Sim. 3 (Figs. 5.4-5.6) "locomotion on even terrain" and the "preliminary walking on flat floor"
  of Exp. 1 (Fig. 6.1): ``flat``.
* Sim. 4 (Figs. 5.7-5.10) "climbed over a set of obstacles of which it was completely not aware":
  a few low blocks, read as sparse ``tiles`` (15 % of the 0.1 m tiles raised) of 8-12 mm, i.e.
  about 1 cm.
* Sim. 5 (Figs. 5.11-5.14) "a more rough set of obstacles ... far more demanding of the structural
  joints limits" (joint limits were disabled): dense ``tiles`` (every 0.1 m tile) of 5-20 mm.
* Exp. 1 (Figs. 6.2-6.5) "an obstacle which is 8 % the distance between the trunk and the floor":
  a ``step`` of ``height_fraction`` 0.08 of the nominal trunk height 0.13 m (10.4 mm), 0.3 m deep,
  across the whole path, 5 cm past the start pad so that the front feet meet it within a
  120 s episode (the expert walks about 3.3 mm/s), with a flat approach.
* Exp. 2 (Figs. 6.6-6.10) "a number of obstacles in a random disposition along the path",
  covered by a rubber carpet: ``tiles`` of 0.15 m, half of them raised, 5-15 mm. The carpet,
  which rounded the sharp tile edges, is not modelled: the edges stay sharp.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Any, Final

from terrains.generators import KINDS

_Spec = dict[str, Any]

_THESIS: Final[tuple[_Spec, ...]] = (
    {"name": "thesis_sim3_flat", "kind": "flat", "seed": 3},
    {
        "name": "thesis_sim4_uneven",
        "kind": "tiles",
        "seed": 4,
        "min_height": 0.008,
        "max_height": 0.012,
        "tile_size": 0.1,
        "coverage": 0.15,
    },
    {
        "name": "thesis_sim5_rough",
        "kind": "tiles",
        "seed": 5,
        "min_height": 0.005,
        "max_height": 0.02,
        "tile_size": 0.1,
        "coverage": 1.0,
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
        "seed": 2,
        "min_height": 0.005,
        "max_height": 0.015,
        "tile_size": 0.15,
        "coverage": 0.5,
    },
)

ROUGH_DIFFICULTIES: Final[tuple[float, ...]] = (0.25, 0.5, 1.0)  # easy, medium, edge of feasible


def _graded() -> tuple[_Spec, ...]:
    """Flat ground once, then every other kind at each of ROUGH_DIFFICULTIES."""
    entries: list[_Spec] = [{"name": "rough_flat", "kind": "flat", "seed": 100}]
    for kind in KINDS:
        if kind == "flat":
            continue
        for difficulty in ROUGH_DIFFICULTIES:
            entries.append(
                {
                    "name": f"rough_{kind}_d{round(difficulty * 100):03d}",
                    "kind": kind,
                    "seed": 100 + len(entries),
                    "difficulty": difficulty,
                }
            )
    return tuple(entries)


_SMOKE: Final[tuple[_Spec, ...]] = (
    {"name": "smoke_flat", "kind": "flat", "seed": 0},
    {"name": "smoke_tiles", "kind": "tiles", "seed": 1, "max_height": 0.005, "tile_size": 0.1},
)

_REGISTRY: Final[Mapping[str, tuple[_Spec, ...]]] = MappingProxyType(
    {"thesis": _THESIS, "rough": _graded(), "smoke": _SMOKE}
)

SUITES: Final[Mapping[str, str]] = MappingProxyType(
    {
        "thesis": "the thesis' cases: flat (Sim. 3), uneven (Sim. 4), rough (Sim. 5, Exp. 2), "
        "the 8 % step of Exp. 1",
        "rough": "graded set: flat, then step, tiles, slope, stairs, noise at difficulty "
        + ", ".join(f"{d:g}" for d in ROUGH_DIFFICULTIES),
        "smoke": "two quick terrains for CI: flat and 5 mm tiles",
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
