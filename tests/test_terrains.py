"""Tests of the pure-numpy terrains package (issue 3): no MuJoCo, fast.

Every feature a kind promises is measured on the generated map, not taken from its parameters.
"""

from __future__ import annotations

import itertools
import json
import math
import re

import numpy as np
import pytest

import terrains
from policies.terrain_cli import terrain_command
from terrains import generators
from terrains.heightmap import grid_xs, grid_ys, pad_mask

RANDOM_KINDS = ("tiles", "noise")
DIFFICULTIES = (0.0, 0.25, 0.5, 0.75, 1.0)
ALL_SUITE_ENTRIES = [entry for name in terrains.SUITES for entry in terrains.suite(name)]
ENTRY_IDS = [entry["name"] for entry in ALL_SUITE_ENTRIES]


def profile(hm: terrains.HeightMap) -> np.ndarray:
    """Heights along y = 0, m."""
    row = int(np.argmin(np.abs(hm.ys)))
    assert abs(hm.ys[row]) < 1e-9
    return hm.heights[row]


def max_slope(hm: terrains.HeightMap) -> float:
    """Largest |finite-difference gradient| over the map (rise over run)."""
    gx = np.diff(hm.heights, axis=1) / hm.resolution
    gy = np.diff(hm.heights, axis=0) / hm.resolution
    return float(max(np.abs(gx).max(), np.abs(gy).max()))


# --- grid and HeightMap ---------------------------------------------------------------------------
def test_default_grid_is_401_by_121_at_1cm() -> None:
    hm = terrains.generate("flat")
    assert hm.heights.shape == (hm.ny, hm.nx) == (121, 401) == (terrains.GRID_NY, terrains.GRID_NX)
    assert hm.heights.dtype == np.float64
    assert hm.resolution == 0.01
    assert np.allclose(hm.extent, (-1.0, 3.0, -0.6, 0.6), atol=1e-12)
    assert np.allclose(hm.xs, grid_xs()) and np.allclose(hm.ys, grid_ys())


def test_heights_are_read_only_and_private() -> None:
    source = np.zeros((121, 401))
    hm = terrains.HeightMap(source)
    source[0, 0] = 0.1  # the map took a copy
    assert hm.heights[0, 0] == 0.0
    with pytest.raises(ValueError):
        hm.heights[0, 0] = 1.0
    with pytest.raises(AttributeError):
        hm.resolution = 0.02  # type: ignore[misc]


def test_heightmap_rejects_heights_outside_the_span() -> None:
    with pytest.raises(ValueError, match=r"heights must be in \[-0.25, 0.25\] m"):
        terrains.HeightMap(np.full((3, 3), 0.3))
    with pytest.raises(ValueError, match="resolution"):
        terrains.HeightMap(np.zeros((3, 3)), resolution=0.0)


def test_height_at_is_bilinear_vectorised_and_clamped() -> None:
    heights = np.array([[0.0, 0.01, 0.02], [0.03, 0.04, 0.05]])  # rows = y
    hm = terrains.HeightMap(heights, resolution=0.1, x_min=1.0, y_min=2.0)
    assert hm.x_max == pytest.approx(1.2) and hm.y_max == pytest.approx(2.1)
    assert hm.height_at(1.1, 2.0) == 0.01  # a node, exactly
    assert isinstance(hm.height_at(1.1, 2.0), float)
    assert hm.height_at(1.05, 2.05) == pytest.approx((0.0 + 0.01 + 0.03 + 0.04) / 4)
    assert hm.height_at(-5.0, -5.0) == 0.0 and hm.height_at(9.0, 9.0) == 0.05  # clamped
    xs = np.array([[1.0, 1.2], [1.1, 1.15]])
    out = hm.height_at(xs, 2.1)
    assert out.shape == (2, 2)
    assert np.allclose(out, [[0.03, 0.05], [0.04, 0.045]])
    with pytest.raises(ValueError):
        hm.height_at(math.nan, 0.0)


# --- reproducibility ------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", terrains.KINDS)
def test_same_seed_gives_bit_identical_heights(kind: str) -> None:
    a = terrains.generate(kind, seed=11, difficulty=0.8)
    b = terrains.generate(kind, seed=11, difficulty=0.8)
    c = terrains.generate(kind, rng=np.random.default_rng(11), difficulty=0.8)
    assert a.heights.tobytes() == b.heights.tobytes() == c.heights.tobytes()


@pytest.mark.parametrize("kind", RANDOM_KINDS)
def test_different_seeds_give_different_heights(kind: str) -> None:
    maps = [terrains.generate(kind, seed=seed).heights for seed in range(5)]
    for i in range(len(maps)):
        for j in range(i + 1, len(maps)):
            assert not np.array_equal(maps[i], maps[j])


def test_seed_and_rng_are_exclusive_and_checked() -> None:
    with pytest.raises(ValueError, match="seed or rng"):
        terrains.generate("tiles", seed=1, rng=np.random.default_rng(1))
    with pytest.raises(ValueError, match=r"seed must be None or an integer in \[0, inf\)"):
        terrains.generate("tiles", seed=-3)
    with pytest.raises(ValueError, match="seed must be None or an integer"):
        terrains.generate("tiles", seed=1.5)


# --- each kind's feature, measured ----------------------------------------------------------------
@pytest.mark.parametrize(
    ("params", "expected"),
    [
        ({"height": 0.017}, 0.017),
        ({"height_fraction": 0.08}, 0.08 * 0.13),  # thesis Exp. 1
        ({"difficulty": 1.0}, 0.03),
    ],
)
def test_step_height_at_the_obstacle(params: dict, expected: float) -> None:
    hm = terrains.generate("step", seed=0, x=0.6, depth=0.3, **params)
    xs, z = hm.xs, profile(hm)
    on = (xs > 0.6 - 1e-9) & (xs < 0.9 - 1e-9)
    assert np.all(np.abs(z[on] - expected) <= 1e-12)
    assert np.all(z[xs < 0.6 - 1e-9] == 0.0)  # level before the step
    assert np.all(z[xs > 0.9 - 1e-9] == 0.0)  # and down again after depth
    assert np.all(hm.heights == z[np.newaxis, :])  # across the whole width
    assert hm.height_at(0.6, 0.05) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("depth", [None, math.inf])
def test_step_without_depth_stays_up(depth: float | None) -> None:
    z = profile(terrains.generate("step", height=0.02, x=1.0, depth=depth))
    xs = grid_xs()
    assert np.all(z[xs >= 1.0 - 1e-9] == 0.02) and np.all(z[xs < 1.0 - 1e-9] == 0.0)


def on_course(spec: dict) -> np.ndarray:
    """Mask of the default grid's nodes on the course of ``spec``: PAD_X < x < course_end."""
    xs = np.broadcast_to(grid_xs(), (terrains.GRID_NY, terrains.GRID_NX))
    return (xs > terrains.PAD_X + 1e-9) & (xs < terrains.course_end(spec) - 1e-9)


def test_tiles_heights_in_range_and_random() -> None:
    low, high, size = 0.004, 0.018, 0.1
    spec = {"kind": "tiles", "min_height": low, "max_height": high, "tile_size": size, "length": 2}
    hm = terrains.generate(
        "tiles", seed=5, min_height=low, max_height=high, tile_size=size, length=2
    )
    outside = hm.heights[on_course(spec)]
    assert outside.min() >= low and outside.max() <= high
    assert np.all(hm.heights[~on_course(spec)] == 0.0)  # level off the course
    assert len(np.unique(outside)) > 20  # many distinct tile heights
    # Blocks: constant over a tile's interior (tiles are aligned on x = 0.35 m).
    xs = grid_xs()
    tile = (xs > 0.35 + 1e-9) & (xs < 0.45 + 1e-9)
    row = profile(hm)[tile]
    assert np.all(row == row[0])
    assert profile(hm)[np.searchsorted(xs, 0.36 - 1e-9)] != 0.0  # sharp, just outside the pad


def test_tiles_coverage_raises_that_fraction_of_tiles() -> None:
    params = {"min_height": 0.01, "max_height": 0.02, "coverage": 0.25, "length": 2.0}
    hm = terrains.generate("tiles", seed=2, **params)
    raised = np.mean(hm.heights[on_course({"kind": "tiles", **params})] > 0.0)
    assert 0.15 < raised < 0.35
    none = terrains.generate("tiles", seed=2, max_height=0.02, coverage=0.0)
    assert np.all(none.heights == 0.0)


@pytest.mark.parametrize("angle", [2.0, 7.5, 10.0, 20.0])
def test_slope_angle_measured_from_the_gradient(angle: float) -> None:
    hm = terrains.generate("slope", angle_deg=angle, length=0.5, plateau=0.4, x=0.7)
    gradient = np.diff(profile(hm)) / hm.resolution
    up, down = math.degrees(math.atan(gradient.max())), math.degrees(math.atan(-gradient.min()))
    assert up == pytest.approx(angle, abs=0.2) and down == pytest.approx(angle, abs=0.2)
    top = 0.5 * math.tan(math.radians(angle))
    assert profile(hm).max() == pytest.approx(top, abs=1e-12)
    plateau = (hm.xs > 1.2 + 1e-9) & (hm.xs < 1.6 - 1e-9)
    assert np.allclose(profile(hm)[plateau], top, atol=1e-12)
    assert profile(hm)[-1] == 0.0  # back down


@pytest.mark.parametrize(("rise", "n_steps"), [(0.012, 3), (0.02, 4), (0.005, 1)])
def test_stairs_rise_measured(rise: float, n_steps: int) -> None:
    hm = terrains.generate("stairs", rise=rise, n_steps=n_steps, run=0.2, landing=0.5)
    z = profile(hm)
    jumps = np.diff(z)[np.abs(np.diff(z)) > 1e-12]
    assert len(jumps) == 2 * n_steps  # n up, n down, each one node sharp
    assert np.allclose(jumps[:n_steps], rise, atol=1e-12)
    assert np.allclose(jumps[n_steps:], -rise, atol=1e-12)
    assert z.max() == pytest.approx(n_steps * rise, abs=1e-12)
    # Run: the first step's tread is 0.2 m long (20 nodes).
    first = np.flatnonzero(np.abs(z - rise) < 1e-12)
    if n_steps > 1:
        assert len(first) == 2 * 20  # once going up, once coming down


@pytest.mark.parametrize(
    "params",
    [
        {"amplitude": 0.02, "wavelength": 0.4, "octaves": 3, "persistence": 0.5},
        {"amplitude": 0.05, "wavelength": 0.2, "octaves": 2, "persistence": 1.0},
        {"amplitude": 0.01, "wavelength": 1.0, "octaves": 5, "persistence": 0.7},
    ],
)
def test_noise_is_smooth_and_bounded(params: dict) -> None:
    bound = terrains.noise_slope_bound(**params)
    for seed in range(3):
        hm = terrains.generate("noise", seed=seed, **params)
        peak = float(np.abs(hm.heights).max())
        assert peak == pytest.approx(params["amplitude"], rel=1e-12)  # the course's peak
        assert max_slope(hm) <= bound


def test_noise_slopes_measured() -> None:
    """What a user walks on: 1 cm noise (difficulty 0.44) stays below 12 deg, 2 cm (difficulty 1)
    below 25 deg, over ten seeds."""
    for amplitude, degrees in ((0.01, 12.0), (0.02, 25.0)):
        slopes = [
            max_slope(terrains.generate("noise", seed=s, amplitude=amplitude)) for s in range(10)
        ]
        assert math.degrees(math.atan(max(slopes))) < degrees


def test_flat_is_zero_everywhere() -> None:
    assert np.all(terrains.generate("flat", difficulty=1.0).heights == 0.0)


# --- courses --------------------------------------------------------------------------------------
COURSES = [
    ({"kind": "flat"}, 0.75),
    ({"kind": "flat", "length": 0.1}, 0.45),
    ({"kind": "step", "x": 0.5, "depth": 0.2, "height": 0.01}, 0.7),
    ({"kind": "step", "x": 0.5, "depth": None, "height": 0.01}, 0.5),  # stays up
    ({"kind": "tiles", "min_height": 0.005, "max_height": 0.02}, 0.75),
    ({"kind": "tiles", "min_height": 0.005, "max_height": 0.02, "length": 0.25}, 0.6),
    ({"kind": "tiles", "min_height": 0.005, "tile_size": 0.15, "length": 0.2}, 0.55),  # cut tile
    ({"kind": "slope", "angle_deg": 6.0, "length": 0.3, "plateau": 0.1, "x": 0.4}, 1.1),
    ({"kind": "stairs", "rise": 0.01, "n_steps": 3, "run": 0.1, "landing": 0.3, "x": 0.4}, 1.1),
    ({"kind": "stairs", "rise": 0.01, "n_steps": 1, "landing": 0.2, "x": 0.45}, 0.65),
    ({"kind": "noise", "amplitude": 0.01}, 0.75),
    ({"kind": "noise", "amplitude": 0.01, "length": 0.6}, 0.95),
]


@pytest.mark.parametrize(("spec", "end"), COURSES, ids=[json.dumps(c[0]) for c in COURSES])
def test_course_end_is_where_the_map_becomes_level(spec: dict, end: float) -> None:
    """Measured on the generated map: from course_end on the whole width is level at the final
    height, and just before it (one node) it is not, except on flat ground."""
    assert terrains.course_end(spec) == pytest.approx(end, abs=1e-12)
    hm = terrains.from_spec({**spec, "seed": 4})
    after = hm.heights[:, hm.xs >= end - 1e-9]
    final = after[0, 0]
    assert np.all(after == final)
    if spec["kind"] == "step" and spec["depth"] is None:
        assert final == spec["height"]
    else:
        assert final == 0.0
    before = hm.heights[:, np.searchsorted(hm.xs, end - 1e-9) - 1]
    assert np.all(before == final) == (spec["kind"] == "flat")
    assert np.all(hm.heights[:, hm.xs <= terrains.PAD_X + 1e-9] == 0.0)  # level before it


@pytest.mark.parametrize("kind", terrains.KINDS)
@pytest.mark.parametrize("difficulty", DIFFICULTIES)
def test_every_default_course_ends_where_its_map_is_level(kind: str, difficulty: float) -> None:
    end = terrains.course_end({"kind": kind, "difficulty": difficulty})
    assert terrains.PAD_X < end <= terrains.GRID_X_MAX - 1.0  # room to walk off it, on the map
    hm = terrains.generate(kind, seed=2, difficulty=difficulty)
    assert np.all(hm.heights[:, hm.xs >= end - 1e-9] == 0.0)


def test_course_end_validates_without_generating() -> None:
    with pytest.raises(ValueError, match=r"tiles: length must be in \[0.02, 2.65\] m"):
        terrains.course_end({"kind": "tiles", "length": 5})
    with pytest.raises(ValueError, match="unknown terrain kind 'lava'"):
        terrains.course_end({"kind": "lava"})
    # the spec's evaluation keys are not parameters
    assert terrains.course_end({"kind": "flat", "name": "a", "seed": 1, "goal": 2.0}) == 0.75


@pytest.mark.parametrize("goal", [0, -1.0, "far", True, math.inf])
def test_spec_goal_must_be_a_positive_number(goal: object) -> None:
    with pytest.raises(
        ValueError, match=r"terrain spec: goal must be (a (finite )?number )?in \(0, inf\] m"
    ):
        terrains.from_spec({"kind": "flat", "goal": goal})


# --- start pad and span ---------------------------------------------------------------------------
@pytest.mark.parametrize("difficulty", DIFFICULTIES)
@pytest.mark.parametrize("kind", terrains.KINDS)
def test_start_pad_is_exactly_zero_and_heights_in_span(kind: str, difficulty: float) -> None:
    hm = terrains.generate(kind, seed=3, difficulty=difficulty)
    xs, ys = np.meshgrid(hm.xs, hm.ys)
    pad = (np.abs(xs) <= terrains.PAD_X + 1e-9) & (np.abs(ys) <= terrains.PAD_Y + 1e-9)
    assert pad.sum() == 71 * 61
    assert np.all(hm.heights[pad] == 0.0)
    assert not np.any(np.signbit(hm.heights[pad]))  # +0.0, not -0.0
    assert terrains.HEIGHT_MIN <= hm.heights.min() and hm.heights.max() <= terrains.HEIGHT_MAX


@pytest.mark.parametrize("entry", ALL_SUITE_ENTRIES, ids=ENTRY_IDS)
def test_suite_entries_have_a_flat_pad_and_stay_in_span(entry: dict) -> None:
    hm = terrains.from_spec(entry)
    assert np.all(hm.heights[pad_mask()] == 0.0)
    assert terrains.HEIGHT_MIN <= hm.heights.min() and hm.heights.max() <= terrains.HEIGHT_MAX
    # The robot's stance (feet at x = +-0.15 m, y = +-0.09 m) is on the pad.
    assert np.all(hm.height_at([0.15, 0.15, -0.15, -0.15], [-0.09, 0.09, 0.09, -0.09]) == 0.0)


def test_noise_blends_into_the_pad_without_a_cliff() -> None:
    hm = terrains.generate("noise", seed=0, amplitude=0.05)
    assert max_slope(hm) <= terrains.noise_slope_bound(0.05, 0.4, 3, 0.5)
    z = profile(hm)
    i = np.searchsorted(hm.xs, terrains.PAD_X + 0.011)
    assert abs(z[i]) < 1e-4  # just outside the pad it is still nearly level
    end = terrains.course_end({"kind": "noise"})
    j = np.searchsorted(hm.xs, end - 0.011)
    assert 0.0 < abs(z[j]) < 1e-4  # and it fades out again before the course end


# --- difficulty -----------------------------------------------------------------------------------
def severity(hm: terrains.HeightMap) -> float:
    """max |height| plus max slope: grows with every kind's difficulty."""
    return float(np.abs(hm.heights).max()) + max_slope(hm)


@pytest.mark.parametrize("kind", [k for k in terrains.KINDS if k != "flat"])
def test_difficulty_is_monotonic(kind: str) -> None:
    heights = [terrains.generate(kind, seed=4, difficulty=d) for d in DIFFICULTIES]
    peaks = [float(np.abs(h.heights).max()) for h in heights]
    slopes = [max_slope(h) for h in heights]
    assert all(b > a for a, b in itertools.pairwise(peaks)), peaks
    assert all(b >= a for a, b in itertools.pairwise(slopes)), slopes


@pytest.mark.parametrize(
    ("kind", "params", "maximum"),
    [
        ("step", {}, 0.03),  # about the edge of feasible for 0.16 m legs
        ("tiles", {}, 0.025),
        ("stairs", {"n_steps": 1}, 0.02),
        ("noise", {}, 0.02),
    ],
)
def test_difficulty_range_ends(kind: str, params: dict, maximum: float) -> None:
    hard = terrains.generate(kind, seed=0, difficulty=1.0, **params)
    easy = terrains.generate(kind, seed=0, difficulty=0.0, **params)
    assert np.abs(hard.heights).max() == pytest.approx(maximum, rel=0.25)
    assert np.abs(easy.heights).max() <= 0.003  # nearly flat


def test_slope_difficulty_range() -> None:
    def angle(d: float) -> float:
        hm = terrains.generate("slope", difficulty=d)
        return math.degrees(math.atan(max_slope(hm)))

    assert angle(1.0) == pytest.approx(10.0, abs=0.2) and angle(0.0) == pytest.approx(1.0, abs=0.2)


def test_explicit_parameters_override_difficulty() -> None:
    a = terrains.generate("tiles", seed=1, difficulty=0.0, max_height=0.02)
    b = terrains.generate("tiles", seed=1, difficulty=1.0, max_height=0.02)
    assert np.array_equal(a.heights, b.heights)
    assert terrains.validate("tiles", difficulty=1.0)["max_height"] == pytest.approx(0.025)


# --- validation -----------------------------------------------------------------------------------
BAD = [
    ("tiles", {"max_height": -0.01}, r"tiles: max_height must be in \[0, 0.25\] m, got -0.01"),
    ("step", {"height": -0.01}, r"step: height must be in \[0, 0.25\] m"),
    ("step", {"height": 0.3}, r"height must be in \[0, 0.25\] m"),
    ("step", {"height": math.nan}, r"height must be in"),
    ("step", {"difficulty": 1.5}, r"step: difficulty must be in \[0, 1\], got 1.5"),
    ("noise", {"difficulty": -0.1}, r"difficulty must be in \[0, 1\]"),
    ("flat", {"difficulty": 2}, r"difficulty must be in \[0, 1\]"),
    ("noise", {"amplitude": "big"}, r"amplitude must be a number in \[0, 0.25\] m, got 'big'"),
    ("noise", {"amplitude": None}, r"amplitude must be a number"),
    ("tiles", {"tile_size": 0.0}, r"tile_size must be in \[0.02, 1.2\] m"),
    ("tiles", {"tile_size": -1}, r"tile_size must be in"),
    ("tiles", {"coverage": 1.5}, r"coverage must be in \[0, 1\]"),
    (
        "tiles",
        {"min_height": 0.02, "max_height": 0.01},
        r"min_height must be in \[0, 0.01\] m \(<= max_height\)",
    ),
    ("tiles", {"max_heigth": 0.01}, r"unknown parameter 'max_heigth'.*max_height"),
    ("flat", {"height": 0.01}, r"flat: unknown parameter 'height'"),
    ("stairs", {"n_steps": 2.5}, r"n_steps must be an integer in \[1, 25\]"),
    ("stairs", {"n_steps": True}, r"n_steps must be an integer"),
    ("stairs", {"n_steps": 0}, r"n_steps must be in \[1, 25\]"),
    ("stairs", {"rise": 0.1, "n_steps": 3}, r"rise must be in \[0, 0.0833333\] m for n_steps 3"),
    ("stairs", {"rise": 0.02, "n_steps": 20}, r"rise must be in \[0, 0.0125\] m"),
    ("stairs", {"run": 1.2}, r"run must be in \[0.02, 1.15\] m .*must end by x = 3 m"),
    ("stairs", {"run": 0}, r"run must be in \[0.02, 2.65\] m"),
    (
        "slope",
        {"angle_deg": 30, "length": 0.6},
        r"angle_deg must be in \[0, 22.6199\] deg for length 0.6 m",
    ),
    ("slope", {"angle_deg": -1}, r"angle_deg must be in \[0, 30\] deg"),
    ("slope", {"length": 2.0}, r"slope: length must be in \[0.02, 1.2\] m"),
    ("slope", {"x": 2.9}, r"x must be in \(0.35, 2.2\] m"),
    ("tiles", {"length": 3.0}, r"tiles: length must be in \[0.02, 2.65\] m, got 3.0"),
    ("noise", {"length": 0.0}, r"noise: length must be in \[0.02, 2.65\] m"),
    ("flat", {"length": -1}, r"flat: length must be in \[0.02, 2.65\] m"),
    ("step", {"x": 0.2}, r"step: x must be in \(0.35, 3\] m, got 0.2"),
    ("step", {"x": 0.35}, r"x must be in \(0.35, 3\] m"),
    ("step", {"depth": 0}, r"depth must be in \(0, inf\] m"),
    ("step", {"height": 0.01, "height_fraction": 0.08}, r"height.*height_fraction"),
    ("step", {"height_fraction": 2.0}, r"height_fraction must be in \[0, 1.92308\]"),
    ("noise", {"octaves": 8}, r"octaves must be in \[1, 4\] for wavelength 0.4 m"),
    ("noise", {"persistence": 0}, r"persistence must be in \(0, 1\]"),
    ("noise", {"wavelength": 0.01}, r"wavelength must be in \[0.04, 4\] m"),
]


@pytest.mark.parametrize(("kind", "params", "match"), BAD, ids=[f"{k}-{p}" for k, p, _ in BAD])
def test_bad_parameters_raise_before_generating(kind: str, params: dict, match: str) -> None:
    rng = np.random.default_rng(0)
    state = rng.bit_generator.state
    with pytest.raises(ValueError, match=match):
        terrains.generate(kind, rng=rng, **params)
    assert rng.bit_generator.state == state  # nothing drawn: nothing half-built
    with pytest.raises(ValueError, match=match):
        terrains.from_spec({"kind": kind, "seed": 1, **params})
    with pytest.raises(ValueError, match=match):
        terrains.validate_spec({"kind": kind, **params})


def test_unknown_kind_names_the_kinds() -> None:
    with pytest.raises(ValueError, match=r"unknown terrain kind 'lava'.*flat, step, tiles"):
        terrains.generate("lava")
    with pytest.raises(ValueError, match="kind"):
        terrains.from_spec({"seed": 1})
    with pytest.raises(ValueError, match="name must be a string"):
        terrains.from_spec({"kind": "flat", "name": 3})


def test_wrong_rng_type() -> None:
    with pytest.raises(ValueError, match=r"rng must be a numpy\.random\.Generator"):
        terrains.tiles(np.random.RandomState(0))  # type: ignore[arg-type]


@pytest.mark.parametrize("kind", terrains.KINDS)
def test_docstrings_state_every_parameter_with_its_range(kind: str) -> None:
    doc = getattr(terrains, kind).__doc__
    spec = generators.KINDS_BY_NAME[kind]
    assert "difficulty: " in doc and "[0, 1]" in doc
    for param in spec.params:
        assert f"{param.name}: " in doc, param.name
        assert param.range_text() in doc, (param.name, param.range_text())


def test_nominal_trunk_height_matches_the_robot() -> None:
    from bert_gym import robot  # the test may import it; terrains itself must not

    expected = robot.NOMINAL_SHOULDER_HEIGHT + robot.FOOT_RADIUS
    assert terrains.NOMINAL_TRUNK_HEIGHT == pytest.approx(expected, abs=1e-12)


# --- suites ---------------------------------------------------------------------------------------
def test_suites_are_listed_and_known_ones_exist() -> None:
    assert {"thesis", "rough", "hard", "crossing", "smoke"} <= set(terrains.SUITES)
    assert all(isinstance(text, str) and text for text in terrains.SUITES.values())
    with pytest.raises(
        ValueError, match=r"unknown terrain suite 'nope'.*thesis, rough, hard, crossing, smoke"
    ):
        terrains.suite("nope")


def test_suite_entries_are_unique_seeded_and_json() -> None:
    names = [entry["name"] for entry in ALL_SUITE_ENTRIES]
    assert len(names) == len(set(names))  # unique across all suites
    for entry in ALL_SUITE_ENTRIES:
        assert isinstance(entry["seed"], int) and entry["kind"] in terrains.KINDS
        assert json.loads(json.dumps(entry)) == entry


@pytest.mark.parametrize("entry", ALL_SUITE_ENTRIES, ids=ENTRY_IDS)
def test_suite_entries_regenerate_bit_identically(entry: dict) -> None:
    a = terrains.from_spec(entry)
    b = terrains.from_spec(json.loads(json.dumps(entry)))
    assert a.heights.tobytes() == b.heights.tobytes()


def test_suite_returns_fresh_copies() -> None:
    first = terrains.suite("thesis")
    first[0]["kind"] = "noise"
    first.append({"kind": "flat"})
    again = terrains.suite("thesis")
    assert again[0]["kind"] == "flat" and len(again) == len(first) - 1


def test_thesis_suite_contents() -> None:
    entries = {entry["name"]: entry for entry in terrains.suite("thesis")}
    assert entries["thesis_sim3_flat"]["kind"] == "flat"
    exp1 = terrains.from_spec(entries["thesis_exp1_step"])
    assert profile(exp1).max() == pytest.approx(0.08 * 0.13, abs=1e-12)  # 8 % of the trunk height
    for name in ("thesis_sim4_uneven", "thesis_sim5_rough", "thesis_exp2_rough"):
        hm = terrains.from_spec(entries[name])
        assert 0.008 <= hm.heights.max() <= 0.02  # about 1-2 cm
    sim4 = terrains.from_spec(entries["thesis_sim4_uneven"])
    assert np.mean(sim4.heights[~pad_mask()] > 0) < 0.3  # a few obstacles, not a carpet


def test_rough_suite_covers_every_kind_and_grades_difficulty() -> None:
    entries = terrains.suite("rough")
    assert {entry["kind"] for entry in entries} == set(terrains.KINDS)
    for kind in terrains.KINDS:
        if kind == "flat":
            continue
        graded = [e for e in entries if e["kind"] == kind]
        assert len(graded) == 4
        levels = [severity(terrains.from_spec(e)) for e in graded]
        assert levels == sorted(levels)


def foot_track_edges(spec: dict, y: float) -> int:
    """Height changes of more than 2 mm along a foot's track (line at ``y``) over the course."""
    hm = terrains.from_spec(spec)
    row = hm.heights[int(np.argmin(np.abs(hm.ys - y)))]
    course = (hm.xs > terrains.PAD_X - 1e-9) & (hm.xs < terrains.course_end(spec) + 0.011)
    return int(np.sum(np.abs(np.diff(row[course])) > 0.002))


@pytest.mark.parametrize("entry", terrains.suite("thesis"), ids=lambda e: e["name"])
def test_thesis_courses_put_obstacles_under_every_foot(entry: dict) -> None:
    """Sim. 4, Sim. 5, Exp. 1 (up and down) and Exp. 2: both feet tracks (y = +-0.09 m) climb on
    and off at least one obstacle before the course ends."""
    if entry["kind"] == "flat":
        return
    for y in (-0.09, 0.09):
        assert foot_track_edges(entry, y) >= 2, (entry["name"], y)


def test_thesis_suite_is_five_courses_of_the_thesis_cases() -> None:
    entries = terrains.suite("thesis")
    assert [e["name"] for e in entries] == [
        "thesis_sim3_flat",
        "thesis_sim4_uneven",
        "thesis_sim5_rough",
        "thesis_exp1_step",
        "thesis_exp2_rough",
    ]
    exp1 = terrains.from_spec(entries[3])
    z = profile(exp1)
    assert np.sum(np.diff(z) > 0) == 1 and np.sum(np.diff(z) < 0) == 1  # up and down again
    for entry in entries:  # short enough to cross in a few minutes: at most 0.5 m of obstacles
        assert terrains.course_end(entry) - terrains.PAD_X <= 0.5


def test_hard_suite_is_every_kind_at_difficulty_one() -> None:
    entries = terrains.suite("hard")
    assert sorted(e["kind"] for e in entries) == sorted(k for k in terrains.KINDS if k != "flat")
    assert all(e["difficulty"] == 1.0 for e in entries)
    rough = {e["kind"]: e for e in terrains.suite("rough") if e.get("difficulty") == 0.8}
    for entry in entries:  # higher than rough's hardest
        hard = np.abs(terrains.from_spec(entry).heights).max()
        assert hard > np.abs(terrains.from_spec(rough[entry["kind"]]).heights).max()


def test_crossing_suite_has_one_course_per_obstacle() -> None:
    entries = terrains.suite("crossing")
    assert {e["kind"] for e in entries} == set(terrains.KINDS) - {"flat"}
    assert len(entries) == 7


def test_smoke_suite_is_two_small_terrains() -> None:
    entries = terrains.suite("smoke")
    assert [e["kind"] for e in entries] == ["flat", "tiles"]
    assert terrains.from_spec(entries[1]).heights.max() <= 0.005
    assert [terrains.course_end(e) for e in entries] == pytest.approx([0.45, 0.45])


def test_from_spec_seed_argument_overrides_the_spec_seed() -> None:
    spec = {"kind": "tiles", "seed": 1, "max_height": 0.01}
    assert np.array_equal(
        terrains.from_spec(spec, seed=2).heights,
        terrains.generate("tiles", seed=2, max_height=0.01).heights,
    )
    assert np.array_equal(
        terrains.from_spec(spec).heights, terrains.from_spec(spec, seed=1).heights
    )


def test_suite_entry_lookup() -> None:
    assert terrains.suite_entry("smoke_tiles")["kind"] == "tiles"
    assert terrains.suite_entry("thesis_exp1_step", "thesis")["height_fraction"] == 0.08
    with pytest.raises(ValueError, match="no terrain named 'x'"):
        terrains.suite_entry("x")


# --- pictures and command line --------------------------------------------------------------------
def test_render_image_writes_a_png(tmp_path) -> None:
    from matplotlib.image import imread

    path = terrains.render_image(terrains.suite_entry("thesis_exp1_step"), tmp_path / "step.png")
    image = imread(path)
    assert path.stat().st_size > 10_000
    assert image.ndim == 3 and image.shape[2] in (3, 4)
    assert image.shape[0] > 300 and image.shape[1] > 600
    assert image[..., :3].std() > 0.05  # not blank
    hm_path = terrains.render_image(
        terrains.generate("noise", seed=1), tmp_path / "n.png", title="x"
    )
    assert imread(hm_path).shape == image.shape


def test_render_suite_tiles_every_entry(tmp_path) -> None:
    from matplotlib.image import imread

    one = imread(terrains.render_image(terrains.suite("smoke")[0], tmp_path / "one.png"))
    both = imread(terrains.render_suite("smoke", tmp_path / "smoke.png"))
    assert both.shape[1] == 2 * one.shape[1]  # two panels side by side
    with pytest.raises(ValueError, match="unknown terrain suite"):
        terrains.render_suite("nope", tmp_path / "x.png")


def test_cli_bad_kind_returns_2_with_one_line(tmp_path, capsys) -> None:
    out = tmp_path / "bad.png"
    assert terrain_command(["lava", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "lava" in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (
            ["tiles", "--param", "max_height=-0.01", "--out", "OUT"],
            r"max_height must be in \[0, 0.25",
        ),
        (["tiles", "--param", "max_height", "--out", "OUT"], "KEY=VALUE"),
        (["tiles", "--difficulty", "3", "--out", "OUT"], r"difficulty must be in \[0, 1\]"),
        (["tiles", "--seed", "x", "--out", "OUT"], "--seed"),
        (["tiles"], "--out"),
        (["--out", "OUT"], "KIND"),
        (["smoke_flat", "--suite", "thesis", "--out", "OUT"], "no terrain named 'smoke_flat'"),
        (["--suite", "nope", "--out", "OUT"], "unknown terrain suite 'nope'"),
    ],
)
def test_cli_bad_input_returns_2(argv: list[str], match: str, tmp_path, capsys) -> None:
    out = tmp_path / "out.png"
    assert terrain_command([str(out) if a == "OUT" else a for a in argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert re.search(match, err), err
    assert not out.exists()


def test_cli_good_kind_entry_and_suite(tmp_path, capsys) -> None:
    out = tmp_path / "tiles.png"
    argv = ["tiles", "--seed", "3", "--difficulty", "0.5", "--param", "tile_size=0.15", "--out"]
    assert terrain_command([*argv, str(out)]) == 0
    assert out.stat().st_size > 0
    entry = tmp_path / "sub" / "exp1.png"
    assert terrain_command(["thesis_exp1_step", "--suite", "thesis", "--out", str(entry)]) == 0
    assert entry.exists()
    whole = tmp_path / "smoke.png"
    assert terrain_command(["--suite", "smoke", "--out", str(whole)]) == 0
    assert whole.exists()
    assert "wrote" in capsys.readouterr().out
