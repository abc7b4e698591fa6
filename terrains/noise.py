"""The ``noise`` kind's field: smooth fractal value noise on a course, and its slope bound.

Pure functions of ``(rng, parameters)``; the kind's parameters are declared with the others in
``terrains.generators``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Final

import numpy as np

from terrains import heightmap as hm
from terrains.params import range_error

if TYPE_CHECKING:
    from terrains.generators import Kind

NOISE_MIN_WAVELENGTH: Final[float] = 4 * hm.GRID_RESOLUTION  # m, finest octave (no aliasing)
NOISE_LACUNARITY: Final[float] = 2.0  # wavelength ratio between successive noise octaves
# The noise field is scaled up to reach its amplitude on the course, by at most this factor (the
# weighted octave sum peaks at 0.3-0.6 of its bound on a 0.4 m course, measured over 20 seeds).
NOISE_MAX_GAIN: Final[float] = 4.0
_FADE_MAX_SLOPE: Final[float] = 15.0 / 8.0  # max derivative of the quintic fade on [0, 1]


def check_noise(kind: Kind, v: dict[str, Any], given: frozenset[str]) -> None:
    """The finest octave must stay >= NOISE_MIN_WAVELENGTH (4 grid cells), else ValueError."""
    finest = v["wavelength"] / NOISE_LACUNARITY ** (v["octaves"] - 1)
    if finest >= NOISE_MIN_WAVELENGTH * (1.0 - 1e-12):
        return
    ratio = v["wavelength"] / NOISE_MIN_WAVELENGTH
    max_octaves = 1 + math.floor(math.log(ratio, NOISE_LACUNARITY) + 1e-9)
    why = f"for wavelength {v['wavelength']:g} m (finest octave >= {NOISE_MIN_WAVELENGTH:g} m)"
    raise range_error(kind.name, kind.param("octaves"), max_octaves, why, v["octaves"])


def noise_slope_bound(
    amplitude: float, wavelength: float, octaves: int, persistence: float
) -> float:
    """Upper bound on |grad h| of a ``noise`` map (dimensionless, rise over run).

    Octave k has wavelength ``wavelength / 2^k`` and weight ``persistence^k``; each is value noise
    with lattice values in [-1, 1] and a quintic fade (slope <= 15/8 per lattice cell), so its
    gradient is at most ``sqrt(2) * 2 * 15/8 / wavelength_k``. The sum is scaled by
    ``1 / sum(persistence^k)``, the course window (fade in from the pad, out at the course end)
    adds at most ``2 * BLEND_MAX_SLOPE`` (each fade one; they overlap on courses shorter than
    ``2 * PAD_BLEND``), and the gain that brings the peak to ``amplitude`` is at most
    ``amplitude * NOISE_MAX_GAIN``. A worst case: measured slopes are several times lower.
    """
    weights = persistence ** np.arange(octaves)
    per_octave = math.sqrt(2.0) * 2.0 * _FADE_MAX_SLOPE * NOISE_LACUNARITY ** np.arange(octaves)
    field = float(np.sum(weights * per_octave)) / (wavelength * float(np.sum(weights)))
    return amplitude * NOISE_MAX_GAIN * (field + 2.0 * hm.BLEND_MAX_SLOPE)


def _lattice_weights(
    coords: np.ndarray, wavelength: float, phase: float
) -> tuple[np.ndarray, np.ndarray]:
    """Lattice cell index and quintic fade (in [0, 1]) of every coordinate, for the
    interpolation ``(1 - fade) V[cell] + fade V[cell + 1]``."""
    u = (coords - coords[0]) / wavelength + phase
    cell = np.floor(u).astype(np.intp)
    return cell, hm.smootherstep(u - cell)


def build_noise(rng: np.random.Generator, v: dict[str, Any]) -> np.ndarray:
    """Heights (GRID_NY, GRID_NX), m: the octave sum on the course window, peak ``amplitude``."""
    total = np.zeros((hm.GRID_NY, hm.GRID_NX))
    weight_sum = 0.0
    for k in range(v["octaves"]):
        wavelength = v["wavelength"] / NOISE_LACUNARITY**k
        phase_x, phase_y = rng.random(2)
        cx, fx = _lattice_weights(hm.grid_xs(), wavelength, phase_x)
        cy, fy = _lattice_weights(hm.grid_ys(), wavelength, phase_y)
        lattice = rng.uniform(-1.0, 1.0, size=(int(cy.max()) + 2, int(cx.max()) + 2))
        # separable interpolation by gathers, along x on the lattice rows, then along y (no
        # BLAS, whose threads made a matrix product 20-45 ms instead of 0.6 ms on 2 busy cores)
        along_x = lattice[:, cx] * (1.0 - fx) + lattice[:, cx + 1] * fx
        octave = along_x[cy] * (1.0 - fy)[:, None] + along_x[cy + 1] * fy[:, None]
        weight = v["persistence"] ** k
        total += weight * octave
        weight_sum += weight
    # in [-1, 1], faded in and out, then scaled so that the course's peak |height| is amplitude
    unit = np.clip(total / weight_sum, -1.0, 1.0) * hm.course_window(
        hm.PAD_X, hm.PAD_X + v["length"]
    )
    peak = float(np.abs(unit).max())
    gain = v["amplitude"] * min(NOISE_MAX_GAIN, 1.0 / peak if peak > 0.0 else 0.0)
    return unit * gain + 0.0  # + 0.0: level ground is +0.0, not -0.0
