"""``BertCrawl-v0``'s reward: named terms, each a small function of one step, weighted and summed
(as Gymnasium's Ant-v5 ``_get_rew`` returns its terms).

:data:`TERMS` is the one table: a term's name, its default weight and the function of the step
(:class:`Step`) it weighs. The env reports every term as ``info["reward_<name>"]`` and the reward
is their sum, so adding a term is one row here (and its line in the env's docstring).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Final, NamedTuple


class Step(NamedTuple):
    """What a reward term may read of one control step: ``dx`` m of trunk travel along +x in
    ``dt`` s, whether the robot ``fell`` (terminated other than by crossing), the trunk's
    ``roll`` and ``pitch`` (rad) after it, the clipped ``action`` and the ``previous`` one
    (rad, lists of 8)."""

    dx: float
    dt: float
    fell: bool
    roll: float
    pitch: float
    action: list[float]
    previous: list[float]


def _forward(w: float, s: Step) -> float:
    """``w`` per m/s of trunk speed along +x."""
    return w * s.dx / s.dt


def _healthy(w: float, s: Step) -> float:
    """``w`` while the robot has not fallen."""
    return 0.0 if s.fell else w


def _orientation(w: float, s: Step) -> float:
    """Minus ``w`` per rad^2 of the trunk's squared tilt."""
    return -w * (s.roll**2 + s.pitch**2)


def _action_rate(w: float, s: Step) -> float:
    """Minus ``w`` per rad^2 of the squared change of the motor-angle command."""
    return -w * squared_change(s.action, s.previous)


def squared_change(a: list[float], b: list[float]) -> float:
    """``float(np.add.reduce((a - b) ** 2))`` of two actions of eight floats, bit for bit: numpy
    sums eight values pairwise, ``((0 + 1) + (2 + 3)) + ((4 + 5) + (6 + 7))``."""
    a0, a1, a2, a3, a4, a5, a6, a7 = a
    b0, b1, b2, b3, b4, b5, b6, b7 = b
    d0, d1, d2, d3, d4, d5, d6, d7 = (
        a0 - b0,
        a1 - b1,
        a2 - b2,
        a3 - b3,
        a4 - b4,
        a5 - b5,
        a6 - b6,
        a7 - b7,
    )
    return ((d0 * d0 + d1 * d1) + (d2 * d2 + d3 * d3)) + ((d4 * d4 + d5 * d5) + (d6 * d6 + d7 * d7))


class Term(NamedTuple):
    weight: float  # default weight
    value: Callable[[float, Step], float]  # (weight, step) -> the weighted term


TERMS: Final[Mapping[str, Term]] = MappingProxyType(
    {
        "forward": Term(100.0, _forward),  # per m/s of trunk speed along +x (1.0 per cm/s)
        "healthy": Term(0.05, _healthy),  # per step while not fallen
        "orientation": Term(1.0, _orientation),  # per rad^2 of roll^2 + pitch^2
        "action_rate": Term(1.0, _action_rate),  # per rad^2 of |a_t - a_{t-1}|^2
    }
)
DEFAULT_WEIGHTS: Final[Mapping[str, float]] = MappingProxyType(
    {name: term.weight for name, term in TERMS.items()}
)
INFO_KEYS: Final[tuple[str, ...]] = tuple(f"reward_{name}" for name in TERMS)  # info, in order
ZERO: Final[Mapping[str, float]] = MappingProxyType(dict.fromkeys(INFO_KEYS, 0.0))


def terms(weights: Mapping[str, float], step: Step) -> dict[str, float]:
    """Every term, weighted, as ``{"reward_<name>": value}`` in :data:`TERMS` order."""
    pairs = zip(INFO_KEYS, TERMS.items(), strict=True)
    return {key: term.value(weights[name], step) for key, (name, term) in pairs}
