"""Procedural terrains for bert-gym: height maps (pure numpy) and named, seeded suites.

Bert walks without any knowledge of the ground (thesis §1.1, ch. 5-6); these generators give it
ground worth walking on, different for every seed and exactly reproducible from it::

    import terrains
    hm = terrains.generate("tiles", seed=3, max_height=0.012)  # a HeightMap, heights in m
    hm.height_at(0.6, 0.0)                                      # m, bilinear, clamped
    terrains.suite("thesis")                                    # seeded specs, see suites.py
    terrains.from_spec(terrains.suite("thesis")[1])             # regenerates bit-identically
    terrains.render_image({"kind": "noise", "seed": 1}, "noise.png")
    terrains.course_end({"kind": "step", "x": 0.4, "depth": 0.3})  # 0.7: world x, m

Kinds (``KINDS``): flat, step (thesis Exp. 1), tiles (Sim. 4, Sim. 5, Exp. 2), slope, stairs,
noise; each takes ``difficulty`` in [0, 1] and explicit parameters that override it. All maps share
the default grid (x in [-1, 3] m, y in [-0.6, 0.6] m, 0.01 m), stay inside [HEIGHT_MIN,
HEIGHT_MAX] = [-0.25, 0.25] m and are exactly 0 on the start pad |x| <= 0.35 m, |y| <= 0.3 m.
Every map is a course: level up to the pad's front edge, obstacles, then level from
``course_end(spec)`` on (flat, tiles and noise take a ``length``, default COURSE_LENGTH = 0.4 m).
No MuJoCo here: ``bert_gym.env`` writes the heights into its heightfield (relative to the map's
lowest point, which becomes the heightfield's z position).
"""

from terrains.generators import (
    COURSE_LENGTH,
    KINDS,
    course_end,
    flat,
    from_spec,
    generate,
    noise,
    slope,
    stairs,
    step,
    tiles,
    validate,
    validate_spec,
)
from terrains.heightmap import (
    GRID_NX,
    GRID_NY,
    GRID_RESOLUTION,
    GRID_X_MAX,
    GRID_X_MIN,
    GRID_Y_MAX,
    GRID_Y_MIN,
    HEIGHT_MAX,
    HEIGHT_MIN,
    NOMINAL_TRUNK_HEIGHT,
    PAD_BLEND,
    PAD_X,
    PAD_Y,
    HeightMap,
)
from terrains.noise import noise_slope_bound
from terrains.params import DIFFICULTY_DEFAULT
from terrains.render import render_image, render_suite
from terrains.suites import SUITES, suite, suite_entry

__all__ = [
    "COURSE_LENGTH",
    "DIFFICULTY_DEFAULT",
    "GRID_NX",
    "GRID_NY",
    "GRID_RESOLUTION",
    "GRID_X_MAX",
    "GRID_X_MIN",
    "GRID_Y_MAX",
    "GRID_Y_MIN",
    "HEIGHT_MAX",
    "HEIGHT_MIN",
    "KINDS",
    "NOMINAL_TRUNK_HEIGHT",
    "PAD_BLEND",
    "PAD_X",
    "PAD_Y",
    "SUITES",
    "HeightMap",
    "course_end",
    "flat",
    "from_spec",
    "generate",
    "noise",
    "noise_slope_bound",
    "render_image",
    "render_suite",
    "slope",
    "stairs",
    "step",
    "suite",
    "suite_entry",
    "tiles",
    "validate",
    "validate_spec",
]
