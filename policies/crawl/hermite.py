"""Smooth transitions between task coordinates: quintic Hermite interpolation (thesis §3.4)."""

from __future__ import annotations

import numpy as np


def quintic(
    t: float | np.ndarray,
    t0: float,
    t1: float,
    z0: float | np.ndarray,
    z1: float | np.ndarray,
) -> float | np.ndarray:
    """Value at time ``t`` of the quintic from ``z0`` at ``t0`` to ``z1`` at ``t1``.

    The unique degree-5 polynomial with zero velocity and acceleration at both ends (eqs.
    3.16-3.19, ``n = 2`` points, ``m = 2`` derivatives, ``d = 5``); in normalised time
    ``s = (t - t0) / (t1 - t0)`` it is ``z0 + (z1 - z0) (10 s^3 - 15 s^4 + 6 s^5)``. Before
    ``t0`` it holds ``z0``, after ``t1`` it holds ``z1``. ``z0`` and ``z1`` may be arrays; with
    floats throughout the result is a float (a few hundred ns, the controller's every tick).
    """
    blend = quintic_blend(t, t0, t1)
    if isinstance(z0, float | int) and isinstance(z1, float | int):
        return z0 + (z1 - z0) * blend
    z0 = np.asarray(z0, dtype=float)
    return z0 + (np.asarray(z1, dtype=float) - z0) * blend


def quintic_blend(t: float | np.ndarray, t0: float, t1: float) -> float | np.ndarray:
    """The weight of ``z1`` in :func:`quintic` at ``t``: ``10 s^3 - 15 s^4 + 6 s^5`` of the
    normalised time ``s`` clipped to [0, 1] (eq. 3.16's polynomial from 0 to 1)."""
    if not t1 > t0:
        raise ValueError(f"quintic: t1 must be greater than t0, got t0={t0}, t1={t1}")
    if isinstance(t, float | int):
        s = (t - t0) / (t1 - t0)
        s = 0.0 if s < 0.0 else 1.0 if s > 1.0 else s  # np.clip's, nan stays nan
    else:
        s = np.clip((np.asarray(t, dtype=float) - t0) / (t1 - t0), 0.0, 1.0)
    return s**3 * (10.0 + s * (-15.0 + 6.0 * s))


def quintic_launched(t: float, t0: float, t1: float, z0: float, z1: float, slope: float) -> float:
    """Value at time ``t`` of the quintic from ``z0`` at ``t0`` to ``z1`` at ``t1`` that leaves
    ``z0`` with the velocity ``slope (z1 - z0) / (t1 - t0)`` (units of z per s): ``slope`` 1
    is a linear ramp's velocity, 0 is :func:`quintic`, bit for bit. Zero acceleration at
    ``t0``, rest (zero velocity and acceleration) at ``t1``: eqs. 3.16-3.19 with the start
    velocity given. In normalised time ``s`` it is ``z0 + (z1 - z0) (b(s) + slope h(s))``
    with :func:`quintic_blend`'s ``b`` and ``h = s - 6 s^3 + 8 s^4 - 3 s^5`` (``h(0) = h(1)
    = 0``, ``h'(0) = 1``); its velocity ``(z1 - z0) (1 - s)^2 (slope + 2 slope s + (30 - 15
    slope) s^2) / (t1 - t0)`` keeps its sign for ``slope`` in [0, 2.5] (no overshoot). Holds
    ``z0`` before ``t0`` and ``z1`` after ``t1``. Load's ramp of ``a`` (§4.4.7, issue 25)."""
    if slope == 0.0:
        return float(quintic(t, t0, t1, z0, z1))
    blend = float(quintic_blend(t, t0, t1))
    s = (t - t0) / (t1 - t0)
    s = 0.0 if s < 0.0 else 1.0 if s > 1.0 else s
    h = s * (1.0 + s * s * (-6.0 + s * (8.0 - 3.0 * s)))
    return z0 + (z1 - z0) * (blend + slope * h)


def quintic_derivatives(
    t: float, t0: float, t1: float, z0: float | np.ndarray, z1: float | np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """First and second time derivatives of :func:`quintic` at ``t`` (units of z per s, s^2)."""
    if not t1 > t0:
        raise ValueError(f"quintic: t1 must be greater than t0, got t0={t0}, t1={t1}")
    T = t1 - t0
    s = float(np.clip((t - t0) / T, 0.0, 1.0))
    dz = np.asarray(z1, dtype=float) - np.asarray(z0, dtype=float)
    vel = dz * (30.0 * s**2 - 60.0 * s**3 + 30.0 * s**4) / T
    acc = dz * (60.0 * s - 180.0 * s**2 + 120.0 * s**3) / T**2
    return vel, acc


def hermite_coefficients(t0: float, t1: float, z0: float, z1: float, degree: int = 5) -> np.ndarray:
    """Solve eq. 3.17-3.19 ``H(t0, t1) p = c(z0, z1)`` for the polynomial coefficients
    ``[p_d, ..., p_0]`` literally, as the thesis writes it (used to test :func:`quintic`)."""
    if degree != 5:
        raise ValueError(f"degree must be 5 (two points, two derivatives each), got {degree}")
    powers = np.arange(degree, -1, -1)

    def rows(t: float) -> np.ndarray:
        value = t**powers
        d1 = np.where(powers >= 1, powers * t ** np.maximum(powers - 1, 0), 0.0)
        d2 = np.where(powers >= 2, powers * (powers - 1) * t ** np.maximum(powers - 2, 0), 0.0)
        return np.stack([value, d1, d2])

    H = np.vstack([rows(t0), rows(t1)])
    c = np.array([z0, 0.0, 0.0, z1, 0.0, 0.0])
    return np.linalg.solve(H, c)
