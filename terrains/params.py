"""Terrain parameters: their units, allowed ranges and difficulty mapping, and their validation.

Each generator declares its parameters once, as ``Param`` records; ``resolve`` checks the caller's
values against them (name, type, range) and fills the rest from ``difficulty``, before anything is
generated. Errors are ``ValueError`` messages that name the kind, the parameter and its allowed
range, e.g. ``"tiles: max_height must be in [0, 0.25] m, got -0.01"``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

DIFFICULTY_DEFAULT: Final[float] = 0.5  # 0 = nearly flat, 1 = about the edge of what Bert can walk


@dataclass(frozen=True)
class Param:
    """One generator parameter.

    Attributes:
        name: keyword name.
        unit: unit for messages and docs ("m", "deg", "" for dimensionless).
        lo, hi: allowed range (``hi`` may be ``math.inf``).
        easy, hard: value at difficulty 0 and 1 (linear in between); ``easy == hard`` for
            parameters that do not depend on the difficulty; ``None`` for parameters that only
            take effect when given explicitly.
        integer: the value must be an integer.
        lo_open: ``lo`` itself is not allowed.
        none_is_inf: ``None`` is accepted and means ``math.inf``.
    """

    name: str
    unit: str
    lo: float
    hi: float
    easy: float | None
    hard: float | None = None
    integer: bool = False
    lo_open: bool = False
    none_is_inf: bool = False

    def range_text(self) -> str:
        """The allowed range as it appears in messages and docstrings, e.g. ``[0, 0.25] m``."""
        left = "(" if self.lo_open else "["
        return f"{left}{self.lo:g}, {self.hi:g}]" + (f" {self.unit}" if self.unit else "")

    def at_difficulty(self, difficulty: float) -> float | int | None:
        """The value this parameter takes at ``difficulty`` when not given explicitly."""
        if self.easy is None:
            return None
        hard = self.easy if self.hard is None else self.hard
        value = self.easy + difficulty * (hard - self.easy)
        return round(value) if self.integer else value

    def check(self, kind: str | None, value: Any) -> float | int:
        """``value`` as a plain float/int if it has the right type and range, else ValueError
        naming ``kind`` (if given), the parameter and its range."""
        prefix = f"{kind}: " if kind else ""
        what = "an integer" if self.integer else "a number"
        if value is None and self.none_is_inf:
            return math.inf
        ok_type = isinstance(value, numbers.Integral if self.integer else numbers.Real)
        if not ok_type or isinstance(value, bool):
            raise ValueError(
                f"{prefix}{self.name} must be {what} in {self.range_text()}, got {value!r}"
            )
        number = int(value) if self.integer else float(value)
        too_low = number <= self.lo if self.lo_open else number < self.lo
        if math.isnan(number) or too_low or number > self.hi:
            raise ValueError(f"{prefix}{self.name} must be in {self.range_text()}, got {value!r}")
        return number


def check_seed(seed: Any) -> int | None:
    """A seed: None, or an integer >= 0 (a NumPy integer too, as a Python int). A bool
    (``True`` would be seed 1), a float or a string raises ``ValueError``. The one check of the
    terrains' seeds and of ``BertCrawl-v0``'s ``reset(seed=...)``."""
    if seed is None:
        return None
    if isinstance(seed, int | np.integer) and not isinstance(seed, bool | np.bool_) and seed >= 0:
        return int(seed)
    raise ValueError(f"seed must be None or an integer in [0, inf), got {seed!r}")


def check_number(
    name: str,
    value: Any,
    lo: float,
    hi: float = math.inf,
    *,
    integer: bool = False,
    lo_open: bool = False,
    unit: str = "",
) -> float | int:
    """The project's one argument validator: ``value`` as a float (int if ``integer``) in
    ``[lo, hi]`` (``(lo, hi]`` if ``lo_open``), else ValueError naming ``name`` and the range,
    e.g. ``"time_limit must be in (0, inf] s, got -1"``. Rejects bools, NaN and complex."""
    param = Param(name, unit, lo, hi, None, integer=integer, lo_open=lo_open)
    number = param.check(None, value)
    if math.isinf(number):
        raise ValueError(f"{name} must be a finite number in {param.range_text()}, got {value!r}")
    return number


DIFFICULTY: Final[Param] = Param("difficulty", "", 0.0, 1.0, DIFFICULTY_DEFAULT)


def resolve(kind: str, params: tuple[Param, ...], given: Mapping[str, Any]) -> dict[str, Any]:
    """Check the explicit parameters ``given`` of ``kind`` and complete them from the difficulty.

    Returns every parameter by name (``difficulty`` included); a parameter without a default that
    was not given is ``None``. Raises ValueError on an unknown name, a wrong type or a value out
    of range. Explicit values override the difficulty mapping.
    """
    known = {p.name: p for p in (DIFFICULTY, *params)}
    for name in given:
        if name not in known:
            raise ValueError(
                f"{kind}: unknown parameter {name!r}; allowed parameters: {', '.join(known)}"
            )
    values = {name: known[name].check(kind, value) for name, value in given.items()}
    difficulty = values.setdefault("difficulty", DIFFICULTY.easy)
    for p in params:
        if p.name not in values:
            values[p.name] = p.at_difficulty(difficulty)
    return values


def range_error(kind: str, param: Param, allowed_hi: float, why: str, got: float) -> ValueError:
    """The usual range error for ``param``, with an upper bound narrowed by other parameters.

    For limits that depend on other parameters (``why`` says which), e.g. a slope whose plateau
    would leave the height span: "slope: angle_deg must be in [0, 22.6199] deg for length 0.6 m
    (plateau height <= 0.25 m), got 30".
    """
    narrowed = Param(param.name, param.unit, param.lo, allowed_hi, None, lo_open=param.lo_open)
    return ValueError(f"{kind}: {param.name} must be in {narrowed.range_text()} {why}, got {got:g}")
