"""Terrain generators: pure functions ``(rng, **params) -> HeightMap`` on the default grid.

Each kind declares its parameters once (unit, allowed range, value at difficulty 0 and 1), and
one shared pipeline runs every kind: validate all parameters (``params.resolve`` and the kind's
cross-checks), then build the heights, then apply the start pad, then wrap them in a read-only
``HeightMap``. Nothing is generated before validation has passed.

Difficulty scales what makes a kind hard for Bert (legs 0.16 m, statically stable crawl, thesis
ch. 4): difficulty 1 is about the edge of feasible (step 3 cm, tiles 2.5 cm, slope 10 deg, stair
rise 2 cm, noise 2 cm), difficulty 0 is nearly flat (2 mm features, 1 deg). The thesis' own cases
are in ``terrains.suites``.

Every map is a *course*: level ground (height 0) up to the pad's front edge x = PAD_X, the
obstacles, then level ground again at the course's final level from ``course_end`` on, to the end
of the grid. Each kind states where its obstacles end (``Kind.end``, public as
``terrains.course_end(spec)``); kinds without a natural end (flat, tiles, noise) take a ``length``
(m of obstacles from the pad edge, default COURSE_LENGTH). The start pad (|x| <= PAD_X,
|y| <= PAD_Y) is exactly 0.0 for every kind. Smooth kinds (noise) fade in and out over PAD_BLEND
inside the course; kinds whose feature is an edge (step, tiles, stairs) keep the edge sharp; slope
starts with a kink, not a cliff. A node on a course's end already has the final level.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from terrains import heightmap as hm
from terrains.heightmap import HEIGHT_MAX, NOMINAL_TRUNK_HEIGHT, HeightMap
from terrains.noise import NOISE_MIN_WAVELENGTH, build_noise, check_noise
from terrains.params import Param, check_number, check_seed, range_error, resolve

MIN_SIZE: Final[float] = 2 * hm.GRID_RESOLUTION  # m, smallest feature size the grid resolves
MAX_LENGTH: Final[float] = hm.GRID_X_MAX - hm.PAD_X  # m, 2.65: the path ahead of the pad
# m of obstacles from the pad edge for kinds without a natural end (flat, tiles, noise): each foot
# crosses 0.4 m of them, four 0.1 m tiles, about eight steps of the 5 cm gait (thesis Tab. 4.2)
COURSE_LENGTH: Final[float] = 0.4

# Where a feature starts along the path: beyond the pad's front edge, inside the grid; by default
# 5 cm past it, so the front feet (0.2 m behind the edge at reset) reach it after 0.25 m.
_X = Param("x", "m", hm.PAD_X, hm.GRID_X_MAX, 0.4, lo_open=True)
# Course length of the kinds without a natural end: obstacles on PAD_X < x < PAD_X + length.
_LENGTH = Param("length", "m", MIN_SIZE, MAX_LENGTH, COURSE_LENGTH)


@dataclass(frozen=True)
class Kind:
    """A terrain kind: its parameters, cross-checks, height builder and course end.

    ``end(values)`` is the world x (m) from which the map is level at its final height, computed
    from the validated parameters alone (nothing generated)."""

    name: str
    params: tuple[Param, ...]
    build: Callable[[np.random.Generator, dict[str, Any]], np.ndarray]
    end: Callable[[dict[str, Any]], float]
    check: Callable[[Kind, dict[str, Any], frozenset[str]], None] | None = None

    def param(self, name: str) -> Param:
        """The declaration of parameter ``name``."""
        return next(p for p in self.params if p.name == name)

    def validate(self, params: Mapping[str, Any]) -> dict[str, Any]:
        """All parameters, checked and completed from the difficulty; ValueError if invalid."""
        values = resolve(self.name, self.params, params)
        if self.check is not None:
            self.check(self, values, frozenset(params))
        return values

    def course_end(self, params: Mapping[str, Any]) -> float:
        """World x where the obstacles of a map with ``params`` end, m (to the nanometre, so
        that 0.35 + 0.1 reads 0.45); ValueError if invalid."""
        return round(float(self.end(self.validate(params))), 9)

    def generate(self, rng: np.random.Generator, params: Mapping[str, Any]) -> HeightMap:
        """Validate ``params``, then build the map (the shared pipeline of every kind)."""
        values = self.validate(params)
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"{self.name}: rng must be a numpy.random.Generator, got {rng!r}")
        heights = self.build(rng, values)
        heights[hm.pad_mask()] = 0.0
        return HeightMap(heights)


# --- shared helpers -------------------------------------------------------------------------------
def _profile(levels_x: np.ndarray) -> np.ndarray:
    """A height map constant along y from a profile over the grid's x nodes, m, writable."""
    return np.repeat(levels_x[np.newaxis, :], hm.GRID_NY, axis=0)


def _piecewise_constant(edges: list[float], levels: list[float]) -> np.ndarray:
    """Profile over the grid's x nodes: ``levels[k]`` between ``edges[k-1]`` and ``edges[k]``.

    A node on an edge (within COORD_TOL) belongs to the level after it, so edges stay one node
    sharp. ``len(levels) == len(edges) + 1``.
    """
    index = np.searchsorted(np.asarray(edges), hm.grid_xs() + hm.COORD_TOL, side="right")
    return np.asarray(levels, dtype=np.float64)[index]


def _beyond(end: float) -> np.ndarray:
    """Mask of the grid's x nodes at or beyond ``end`` (within COORD_TOL), shape (GRID_NX,)."""
    return hm.grid_xs() >= end - hm.COORD_TOL


def _padded_end(v: dict[str, Any]) -> float:
    """Course end of the kinds that take a ``length``: the pad edge plus ``length``, m."""
    return hm.PAD_X + v["length"]


def _blame(given: frozenset[str], names: tuple[str, ...]) -> tuple[str, ...]:
    """``names`` reordered so that the explicitly given ones come first (whom an error blames)."""
    return tuple(sorted(names, key=lambda name: name not in given))


def _check_fits_path(
    kind: Kind, v: dict[str, Any], given: frozenset[str], lengths: dict[str, float], extra: str = ""
) -> None:
    """The feature must end inside the grid: ``x + sum(factor * v[name]) <= GRID_X_MAX``.

    ``lengths`` maps each length parameter to how often it occurs along x. The error names the
    first explicitly given parameter whose range can still be met, with the range the others
    leave for it.
    """
    terms = {**{name: f for name, f in lengths.items() if f > 0.0}, "x": 1.0}
    end = sum(factor * v[name] for name, factor in terms.items())
    if end <= hm.GRID_X_MAX + hm.COORD_TOL:
        return
    candidates = _blame(given, tuple(terms))
    for name in candidates:
        allowed = (hm.GRID_X_MAX - (end - terms[name] * v[name])) / terms[name]
        if allowed > kind.param(name).lo:
            break
    else:
        name = candidates[0]
        allowed = (hm.GRID_X_MAX - (end - terms[name] * v[name])) / terms[name]
    others = ", ".join(f"{other} {v[other]:g} m" for other in terms if other != name) + extra
    why = f"for {others} (the {kind.name} must end by x = {hm.GRID_X_MAX:g} m)"
    raise range_error(kind.name, kind.param(name), allowed, why, v[name])


# --- flat -----------------------------------------------------------------------------------------
def _build_flat(rng: np.random.Generator, v: dict[str, Any]) -> np.ndarray:
    return np.zeros((hm.GRID_NY, hm.GRID_NX))  # the course is PAD_X < x < PAD_X + length


# --- step: one obstacle across the path, thesis Exp. 1 --------------------------------------------
def _check_step(kind: Kind, v: dict[str, Any], given: frozenset[str]) -> None:
    if "height_fraction" in given:
        if "height" in given:
            raise ValueError(
                f"step: give either height (in {kind.param('height').range_text()}) or "
                f"height_fraction (in {kind.param('height_fraction').range_text()}, of the trunk "
                f"height {NOMINAL_TRUNK_HEIGHT:g} m), not both"
            )
        v["height"] = v["height_fraction"] * NOMINAL_TRUNK_HEIGHT


def _step_end(v: dict[str, Any]) -> float:
    """Down again at ``x + depth``; a step that stays up ends at its edge ``x``."""
    return v["x"] if math.isinf(v["depth"]) else v["x"] + v["depth"]


def _build_step(rng: np.random.Generator, v: dict[str, Any]) -> np.ndarray:
    x0, depth, h = v["x"], v["depth"], v["height"]
    if math.isinf(depth):
        return _profile(_piecewise_constant([x0], [0.0, h]))
    return _profile(_piecewise_constant([x0, x0 + depth], [0.0, h, 0.0]))


# --- tiles: random blocks, thesis Sim. 5 / Exp. 2 -------------------------------------------------
def _check_tiles(kind: Kind, v: dict[str, Any], given: frozenset[str]) -> None:
    low, high = v["min_height"], v["max_height"]
    if low > high:
        raise range_error(kind.name, kind.param("min_height"), high, "(<= max_height)", low)


def _tile_index(coords: np.ndarray, origin: float, size: float) -> np.ndarray:
    """Index of the tile each node falls in, tiles of ``size`` m aligned on ``origin`` (>= 0)."""
    index = np.floor((coords - origin - hm.COORD_TOL) / size).astype(np.intp)
    return index - index.min()


def _build_tiles(rng: np.random.Generator, v: dict[str, Any]) -> np.ndarray:
    size, low, high = v["tile_size"], v["min_height"], v["max_height"]
    # Tile edges are aligned on the pad's front (x = PAD_X) and right (y = -PAD_Y) edges.
    ix = _tile_index(hm.grid_xs(), hm.PAD_X, size)
    iy = _tile_index(hm.grid_ys(), -hm.PAD_Y, size)
    shape = (int(iy.max()) + 1, int(ix.max()) + 1)
    block = np.clip(low + rng.random(shape) * (high - low), low, high)
    block[rng.random(shape) >= v["coverage"]] = 0.0
    heights = block[iy[:, np.newaxis], ix[np.newaxis, :]]
    heights[:, (hm.grid_xs() <= hm.PAD_X + hm.COORD_TOL) | _beyond(_padded_end(v))] = 0.0
    return heights


# --- slope: up, plateau, down ---------------------------------------------------------------------
def _check_slope(kind: Kind, v: dict[str, Any], given: frozenset[str]) -> None:
    _check_fits_path(kind, v, given, {"length": 2.0, "plateau": 1.0})
    tangent = math.tan(math.radians(v["angle_deg"]))
    if v["length"] * tangent <= HEIGHT_MAX:
        return
    if _blame(given, ("angle_deg", "length"))[0] == "length":
        why = f"for angle_deg {v['angle_deg']:g} (plateau height <= {HEIGHT_MAX:g} m)"
        raise range_error(kind.name, kind.param("length"), HEIGHT_MAX / tangent, why, v["length"])
    why = f"for length {v['length']:g} m (plateau height <= {HEIGHT_MAX:g} m)"
    max_angle = math.degrees(math.atan(HEIGHT_MAX / v["length"]))
    raise range_error(kind.name, kind.param("angle_deg"), max_angle, why, v["angle_deg"])


def _slope_end(v: dict[str, Any]) -> float:
    return v["x"] + 2.0 * v["length"] + v["plateau"]


def _build_slope(rng: np.random.Generator, v: dict[str, Any]) -> np.ndarray:
    x0, length, plateau = v["x"], v["length"], v["plateau"]
    top = length * math.tan(math.radians(v["angle_deg"]))
    knots = [x0, x0 + length, x0 + length + plateau, x0 + 2 * length + plateau]
    return _profile(np.interp(hm.grid_xs(), knots, [0.0, top, top, 0.0]))


# --- stairs: n steps up, a landing, n steps down --------------------------------------------------
def _check_stairs(kind: Kind, v: dict[str, Any], given: frozenset[str]) -> None:
    n, rise = v["n_steps"], v["rise"]
    if n * rise > HEIGHT_MAX:
        top = f"(top n_steps * rise <= {HEIGHT_MAX:g} m)"
        if _blame(given, ("rise", "n_steps"))[0] == "n_steps":
            raise range_error(
                kind.name,
                kind.param("n_steps"),
                HEIGHT_MAX // rise,
                f"for rise {rise:g} m {top}",
                n,
            )
        raise range_error(
            kind.name, kind.param("rise"), HEIGHT_MAX / n, f"for n_steps {n} {top}", rise
        )
    extra = f" and n_steps {n}"
    _check_fits_path(kind, v, given, {"run": 2.0 * (n - 1), "landing": 1.0}, extra)


def _stairs_end(v: dict[str, Any]) -> float:
    """The last step down: n - 1 treads up, the landing, n - 1 treads down."""
    return v["x"] + 2.0 * (v["n_steps"] - 1) * v["run"] + v["landing"]


def _build_stairs(rng: np.random.Generator, v: dict[str, Any]) -> np.ndarray:
    x0, run, rise, n, landing = v["x"], v["run"], v["rise"], v["n_steps"], v["landing"]
    up = [x0 + k * run for k in range(n)]  # step k+1 starts here; the last one is the landing
    down = [up[-1] + landing + k * run for k in range(n)]
    levels = [k * rise for k in range(n + 1)] + [k * rise for k in range(n - 1, -1, -1)]
    return _profile(_piecewise_constant(up + down, levels))


# --- the registry ---------------------------------------------------------------------------------
_KIND_LIST: Final[tuple[Kind, ...]] = (
    Kind("flat", (_LENGTH,), _build_flat, _padded_end),
    Kind(
        "step",
        (
            Param("height", "m", 0.0, HEIGHT_MAX, 0.002, 0.03),
            Param("height_fraction", "", 0.0, HEIGHT_MAX / NOMINAL_TRUNK_HEIGHT, None),
            _X,
            Param("depth", "m", 0.0, math.inf, 0.3, lo_open=True, none_is_inf=True),
        ),
        _build_step,
        _step_end,
        _check_step,
    ),
    Kind(
        "tiles",
        (
            Param("min_height", "m", 0.0, HEIGHT_MAX, 0.0),
            Param("max_height", "m", 0.0, HEIGHT_MAX, 0.002, 0.025),
            Param("tile_size", "m", MIN_SIZE, hm.GRID_Y_MAX - hm.GRID_Y_MIN, 0.1),
            Param("coverage", "", 0.0, 1.0, 1.0),
            _LENGTH,
        ),
        _build_tiles,
        _padded_end,
        _check_tiles,
    ),
    Kind(
        "slope",
        (
            Param("angle_deg", "deg", 0.0, 30.0, 1.0, 10.0),
            Param("length", "m", MIN_SIZE, MAX_LENGTH, 0.3),
            Param("plateau", "m", 0.0, MAX_LENGTH, 0.2),
            _X,
        ),
        _build_slope,
        _slope_end,
        _check_slope,
    ),
    Kind(
        "stairs",
        (
            Param("rise", "m", 0.0, HEIGHT_MAX, 0.002, 0.02),
            Param("run", "m", MIN_SIZE, MAX_LENGTH, 0.1),
            Param("n_steps", "", 1, 25, 2, integer=True),
            Param("landing", "m", MIN_SIZE, MAX_LENGTH, 0.3),
            _X,
        ),
        _build_stairs,
        _stairs_end,
        _check_stairs,
    ),
    Kind(
        "noise",
        (
            Param("amplitude", "m", 0.0, HEIGHT_MAX, 0.002, 0.02),
            Param("wavelength", "m", NOISE_MIN_WAVELENGTH, hm.GRID_X_MAX - hm.GRID_X_MIN, 0.4),
            Param("octaves", "", 1, 8, 3, integer=True),
            Param("persistence", "", 0.0, 1.0, 0.5, lo_open=True),
            _LENGTH,
        ),
        build_noise,
        _padded_end,
        check_noise,
    ),
)
KINDS_BY_NAME: Final[Mapping[str, Kind]] = {k.name: k for k in _KIND_LIST}
KINDS: Final[tuple[str, ...]] = tuple(KINDS_BY_NAME)


# --- public generators ----------------------------------------------------------------------------
def flat(rng: np.random.Generator, **params: Any) -> HeightMap:
    """Level ground, height 0 everywhere (thesis Sim. 3, Fig. 5.4; Exp. 1's flat part, Fig. 6.1).

    The course is the ``length`` m after the pad's front edge (a crossing of flat ground as long
    as the rough courses'): ``course_end`` is ``0.35 + length``.

    Parameters:
        difficulty: accepted for uniformity, no effect, in [0, 1].
        length: course length from the pad edge x = 0.35 m, in [0.02, 2.65] m, default 0.4 m.
    """
    return KINDS_BY_NAME["flat"].generate(rng, params)


def step(rng: np.random.Generator, **params: Any) -> HeightMap:
    """One obstacle across the whole width of the path (thesis Exp. 1, Fig. 6.2: 8 % of the trunk
    height). Height 0 before ``x``, ``height`` from ``x`` to ``x + depth``, then 0 again; both
    edges are sharp (one grid node). ``course_end`` is ``x + depth``, or ``x`` for a step that
    stays up (the map is level at ``height`` from there on).

    Parameters:
        difficulty: in [0, 1]; maps height from 0.002 m (0) to 0.03 m (1).
        height: obstacle height, in [0, 0.25] m.
        height_fraction: obstacle height as a fraction of the nominal trunk height
            NOMINAL_TRUNK_HEIGHT = 0.13 m, in [0, 1.92308]; excludes ``height``.
        x: where the obstacle starts, in (0.35, 3] m (beyond the start pad), default 0.4 m.
        depth: obstacle length along x, in (0, inf] m, default 0.3 m; ``None`` or ``inf`` for a
            step that stays up.
    """
    return KINDS_BY_NAME["step"].generate(rng, params)


def tiles(rng: np.random.Generator, **params: Any) -> HeightMap:
    """Random square blocks of random height outside the start pad (thesis Sim. 5, Fig. 5.14;
    Exp. 2, Fig. 6.6; Sim. 4's few low obstacles, Fig. 5.10, with a low ``coverage``).

    Tile edges are aligned on the pad's front edge x = 0.35 m and on y = -0.3 m, and stay sharp.
    Each tile is raised with probability ``coverage`` to a height drawn uniformly from
    [min_height, max_height], otherwise it stays at 0. Tiles cover the course
    0.35 m < x < 0.35 m + ``length`` across the whole width (the last column is cut there);
    ``course_end`` is ``0.35 + length`` and the map is 0 everywhere else.

    Parameters:
        difficulty: in [0, 1]; maps max_height from 0.002 m (0) to 0.025 m (1).
        min_height: lowest block height, in [0, 0.25] m, default 0; at most ``max_height``.
        max_height: highest block height, in [0, 0.25] m.
        tile_size: block edge length, in [0.02, 1.2] m, default 0.1 m.
        coverage: probability that a tile is raised, in [0, 1], default 1.
        length: course length from the pad edge, in [0.02, 2.65] m, default 0.4 m.
    """
    return KINDS_BY_NAME["tiles"].generate(rng, params)


def slope(rng: np.random.Generator, **params: Any) -> HeightMap:
    """A ramp up, a plateau and a ramp down, across the whole width (constant along y).

    The ramps are ``length`` long (horizontal), so the plateau is ``length * tan(angle_deg)``
    high, which must stay <= HEIGHT_MAX = 0.25 m; the whole feature must end inside the grid.
    ``course_end`` is ``x + 2 * length + plateau``.

    Parameters:
        difficulty: in [0, 1]; maps angle_deg from 1 deg (0) to 10 deg (1).
        angle_deg: ramp inclination, in [0, 30] deg.
        length: horizontal length of each ramp, in [0.02, 2.65] m, default 0.3 m (the feet are
            0.3 m apart along x: all four on the ramp at once).
        plateau: length of the level top, in [0, 2.65] m, default 0.2 m.
        x: where the ramp starts, in (0.35, 3] m (beyond the start pad), default 0.4 m.
    """
    return KINDS_BY_NAME["slope"].generate(rng, params)


def stairs(rng: np.random.Generator, **params: Any) -> HeightMap:
    """``n_steps`` sharp steps up of ``rise`` each, a landing, and the same steps down.

    Steps 1..n-1 are ``run`` long, the top step is ``landing`` long; the top (n_steps * rise)
    must stay <= HEIGHT_MAX = 0.25 m and the staircase must end inside the grid.
    ``course_end`` is ``x + 2 * (n_steps - 1) * run + landing``.

    Parameters:
        difficulty: in [0, 1]; maps rise from 0.002 m (0) to 0.02 m (1).
        rise: height of each step, in [0, 0.25] m.
        run: length of each step along x, in [0.02, 2.65] m, default 0.1 m (two 5 cm steps).
        n_steps: number of steps up (and down), in [1, 25], default 2.
        landing: length of the top step, in [0.02, 2.65] m, default 0.3 m (room for all four
            feet: they are 0.3 m apart along x).
        x: where the first step starts, in (0.35, 3] m (beyond the start pad), default 0.4 m.
    """
    return KINDS_BY_NAME["stairs"].generate(rng, params)


def noise(rng: np.random.Generator, **params: Any) -> HeightMap:
    """Smooth fractal value noise (Perlin-like) on the course 0.35 m < x < 0.35 m + ``length``.

    Octave k (0..octaves-1) has wavelength ``wavelength / 2^k`` and weight ``persistence^k``;
    each is a random lattice in [-1, 1] interpolated with a quintic fade. The field fades in from
    the pad edge and out at ``course_end = 0.35 + length`` over PAD_BLEND = 0.25 m each
    (``heightmap.course_window``), so the map is C2 and 0 outside the course, and is then scaled
    so that its peak |height| is ``amplitude`` (by a gain of at most NOISE_MAX_GAIN = 4: a draw
    flatter than a quarter of its bound stays lower). Its gradient is bounded by
    ``noise_slope_bound(...)``.

    Parameters:
        difficulty: in [0, 1]; maps amplitude from 0.002 m (0) to 0.02 m (1).
        amplitude: peak |height| on the course, in [0, 0.25] m.
        wavelength: lattice spacing of the coarsest octave, in [0.04, 4] m, default 0.4 m.
        octaves: number of octaves, in [1, 8], default 3; the finest wavelength must be
            >= 0.04 m (4 grid cells).
        persistence: weight ratio between successive octaves, in (0, 1], default 0.5.
        length: course length from the pad edge, in [0.02, 2.65] m, default 0.4 m.
    """
    return KINDS_BY_NAME["noise"].generate(rng, params)


def validate(kind: str, **params: Any) -> dict[str, Any]:
    """Every parameter of ``kind`` as it would be used (checked, completed from the difficulty).

    Raises the same ValueError as ``generate`` would, without generating anything.
    """
    return _kind(kind).validate(params)


def generate(
    kind: str, seed: int | None = None, rng: np.random.Generator | None = None, **params: Any
) -> HeightMap:
    """A terrain of ``kind`` (one of KINDS) with ``params``, drawn from ``seed`` or ``rng``.

    Give at most one of ``seed`` (an int >= 0; the same seed gives bit-identical heights) and
    ``rng``; with neither, fresh OS entropy is used. See the generator of each kind (``flat``,
    ``step``, ...) for its parameters. Raises ValueError, naming the parameter and its allowed
    range, before anything is generated.
    """
    spec = _kind(kind)
    if rng is not None and seed is not None:
        raise ValueError(f"{kind}: give either seed or rng, not both")
    if rng is None:
        rng = np.random.default_rng(check_seed(seed))
    return spec.generate(rng, params)


# Spec keys that are not parameters; "goal" (m of trunk travel along +x that count as a
# crossing, for the evaluation) is carried along and only checked here.
SPEC_KEYS: Final[tuple[str, ...]] = ("kind", "seed", "name", "goal")


def validate_spec(spec: Mapping[str, Any]) -> dict[str, Any]:
    """Check a terrain spec without generating it; returns its parameters as they would be used."""
    kind, _, params = _split_spec(spec)
    return kind.validate(params)


def course_end(spec: Mapping[str, Any]) -> float:
    """World x (m) where the obstacles of terrain ``spec`` end: from there on to the end of the
    grid the map is level at its final height (0, or a step's height for a step that stays up).

    Computed from the parameters alone, nothing is generated; ValueError for an invalid spec.
    ``{"kind": "flat"}`` ends 0.4 m past the pad (its course length), a default step at 0.7 m.
    """
    kind, _, params = _split_spec(spec)
    return kind.course_end(params)


def from_spec(spec: Mapping[str, Any], seed: int | None = None) -> HeightMap:
    """The terrain of a JSON-style spec ``{"kind": ..., "seed": ..., "name": ..., **params}``.

    ``"seed"`` (int >= 0), ``"name"`` (str, a label) and ``"goal"`` (a number > 0, m, for the
    evaluation) are optional. The ``seed`` argument, when
    not None, overrides the spec's own seed; without it a spec from ``terrains.suite``
    regenerates bit-identically.
    """
    kind, spec_seed, params = _split_spec(spec)
    chosen = check_seed(seed) if seed is not None else spec_seed
    return generate(kind.name, seed=chosen, **params)


def _split_spec(spec: Any) -> tuple[Kind, int | None, dict[str, Any]]:
    if not isinstance(spec, Mapping):
        raise ValueError(f"a terrain spec must be a dict with a 'kind', got {spec!r}")
    if "kind" not in spec:
        raise ValueError(
            f"a terrain spec needs a 'kind' (one of: {', '.join(KINDS)}), got {spec!r}"
        )
    name = spec.get("name")
    if name is not None and not isinstance(name, str):
        raise ValueError(f"terrain spec: name must be a string, got {name!r}")
    if spec.get("goal") is not None:
        try:
            check_number("goal", spec["goal"], 0.0, lo_open=True, unit="m")
        except ValueError as err:
            raise ValueError(f"terrain spec: {err}") from None
    params = {key: value for key, value in spec.items() if key not in SPEC_KEYS}
    return _kind(spec["kind"]), check_seed(spec.get("seed")), params


def _kind(kind: Any) -> Kind:
    if not isinstance(kind, str) or kind not in KINDS_BY_NAME:
        raise ValueError(f"unknown terrain kind {kind!r}; kind must be one of: {', '.join(KINDS)}")
    return KINDS_BY_NAME[kind]
