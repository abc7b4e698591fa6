"""Domain randomisation: a new robot drawn at every reset, from the env's RNG.

``BertCrawl-v0``'s ``randomize=`` takes None (the nominal robot every episode), ``"default"``
(:data:`DEFAULT`, justified against MuJoCo Playground, Isaac Lab and legged_gym in
``docs/randomization.md``) or a dict ``{field: [low, high]}`` (an absolute range, in the
field's unit) or ``{field: {"scale": [low, high]}}`` (a factor on the nominal value, the one of
``robot=``). Every draw starts from the nominal robot, never from the last draw, so draws do not
compound. Fields are drawn in :class:`bert_gym.robot.Robot`'s field order, one uniform number
each (three for ``com_offset``), so ``reset(seed=s)`` fixes the robot with the terrain and the
initial state. Only the fields a compiled model can take in place may be randomised
(:mod:`bert_gym.model_edit`) and the geometry: a geometric field (link lengths, body and foot
sizes) makes every reset build the drawn robot's model and copy it into the env's (about
35 ms instead of 1 ms).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Final

import numpy as np

from bert_gym.robot import FIELDS, GEOMETRY_FIELDS, Robot

RANDOMIZABLE: Final[tuple[str, ...]] = tuple(n for n in FIELDS if "range" in FIELDS[n].metadata)


@dataclass(frozen=True)
class Range:
    """Where a field is drawn from: uniform in ``[low, high]``, absolute (the field's unit) or,
    when ``relative``, as a factor on the nominal value. Vectors take a number (every
    component) or one bound per component."""

    low: float | tuple[float, ...]
    high: float | tuple[float, ...]
    relative: bool = False

    def to_spec(self) -> Any:
        """This range as ``randomize=`` takes it (plain JSON)."""
        bounds = [_plain(self.low), _plain(self.high)]
        return {"scale": bounds} if self.relative else bounds


def _plain(value: float | tuple[float, ...]) -> float | list[float]:
    return list(value) if isinstance(value, tuple) else value


# randomize="default": ranges a static crawl should survive (docs/randomization.md)
DEFAULT: Final[Mapping[str, Range]] = MappingProxyType(
    {
        "spring_stiffness": Range(0.8, 1.2, relative=True),
        "spring_damping": Range(0.8, 1.2, relative=True),
        "servo_kp": Range(0.8, 1.2, relative=True),
        "servo_stall_torque": Range(0.9, 1.1, relative=True),
        "joint_friction": Range(0.0, 0.01),  # Nm
        "joint_damping": Range(0.8, 1.2, relative=True),
        "trunk_mass": Range(0.9, 1.2, relative=True),
        "thigh_mass": Range(0.9, 1.1, relative=True),
        "shank_mass": Range(0.9, 1.1, relative=True),
        "com_offset": Range((-0.003, -0.003, 0.0), (0.003, 0.003, 0.0)),  # m
        "friction": Range(2 / 3, 2.0, relative=True),  # 0.2-0.6 for the thesis' 0.3
    }
)


@dataclass(frozen=True)
class Randomizer:
    """The ranges of ``randomize=``, checked against a nominal robot, by field in field order."""

    ranges: Mapping[str, Range]

    @property
    def geometry(self) -> bool:
        """Whether a draw can change the model's geometry (a rebuilt model at every reset)."""
        return any(name in GEOMETRY_FIELDS for name in self.ranges)

    def __post_init__(self) -> None:
        lows, highs, relative, sizes = [], [], [], []
        for name, r in self.ranges.items():
            n = len(FIELDS[name].default) if isinstance(FIELDS[name].default, tuple) else 1
            lows += np.broadcast_to(r.low, n).tolist()
            highs += np.broadcast_to(r.high, n).tolist()
            relative += [r.relative] * n
            sizes.append(n)
        object.__setattr__(self, "_bounds", (np.array(lows), np.array(highs)))
        object.__setattr__(self, "_relative", np.array(relative, dtype=bool))
        object.__setattr__(self, "_sizes", sizes)

    def draw(self, rng: np.random.Generator, nominal: Robot) -> Robot:
        """A robot drawn from ``rng``, one uniform number per randomised scalar (in field order,
        in one call): each randomised field of ``nominal`` replaced."""
        x = rng.uniform(*self._bounds)
        nominal_values = [v for name in self.ranges for v in np.ravel(getattr(nominal, name))]
        x = np.where(self._relative, x * np.array(nominal_values), x).tolist()
        values, i = {}, 0
        for name, n in zip(self.ranges, self._sizes, strict=True):
            values[name] = x[i : i + n] if n > 1 else x[i]
            i += n
        return nominal.with_overrides(values)

    def to_spec(self) -> dict[str, Any]:
        """The ranges as ``randomize=`` takes them (plain JSON)."""
        return {name: r.to_spec() for name, r in self.ranges.items()}


def parse(spec: str | Mapping[str, Any] | None, nominal: Robot) -> Randomizer | None:
    """``randomize=`` as a :class:`Randomizer` (None: no randomisation). Raises ``ValueError``
    naming the field for an unknown or geometric field, a malformed range, or a range that
    reaches outside the field's allowed range (for ``scale``, times ``nominal``'s value)."""
    if spec is None:
        return None
    if spec == "default":
        ranges = dict(DEFAULT)
    elif isinstance(spec, Mapping):
        ranges = {name: _parse_range(name, value) for name, value in spec.items()}
    else:
        raise ValueError(f"randomize must be None, 'default' or a dict of ranges, got {spec!r}")
    for name, r in ranges.items():
        _check_reach(name, r, nominal)
    randomizer = Randomizer(MappingProxyType({n: ranges[n] for n in RANDOMIZABLE if n in ranges}))
    _check_corners(randomizer, nominal)
    return randomizer


def _check_corners(randomizer: Randomizer, nominal: Robot) -> None:
    """The robots at the lowest and at the highest ends of every range are valid (the limits
    that join fields, e.g. the legs' reach, grow with each field)."""
    for end in ("low", "high"):
        values = {}
        for name, r in randomizer.ranges.items():
            bound = np.asarray(getattr(r, end), dtype=float)
            if r.relative:
                bound = bound * np.asarray(getattr(nominal, name), dtype=float)
            values[name] = bound.tolist()
        try:
            nominal.with_overrides(values)
        except ValueError as err:
            raise ValueError(f"randomize: at the {end} ends of the ranges, {err}") from None


def _parse_range(name: str, value: Any) -> Range:
    """One entry of a ``randomize=`` dict: ``[low, high]`` or ``{"scale": [low, high]}``."""
    if name not in FIELDS:
        raise ValueError(f"randomize: unknown field {name!r}; randomisable: {list(RANDOMIZABLE)}")
    if name not in RANDOMIZABLE:
        raise ValueError(
            f"randomize: {name!r} is not a number to draw (set it with robot=); randomisable: "
            f"{list(RANDOMIZABLE)}"
        )
    relative = isinstance(value, Mapping)
    if relative:
        if set(value) != {"scale"}:
            raise ValueError(f"randomize: {name} takes {{'scale': [low, high]}}, got {value!r}")
        value = value["scale"]
    form = "{'scale': [low, high]}" if relative else "[low, high]"
    if isinstance(value, (str, bytes)) or not _pair(value):
        raise ValueError(f"randomize: {name} must be {form}, got {value!r}")
    vector = isinstance(FIELDS[name].default, tuple)
    low, high = (_bound(name, v, vector, form) for v in value)
    if np.any(np.asarray(low) > np.asarray(high)):
        raise ValueError(f"randomize: {name} needs low <= high, got {value!r}")
    return Range(low, high, relative)


def _pair(value: Any) -> bool:
    try:
        return len(value) == 2
    except TypeError:
        return False


def _bound(name: str, value: Any, vector: bool, form: str) -> float | tuple[float, ...]:
    """A bound as stored: a float, or for a vector field three floats (a number: each)."""
    numbers = value if vector and _is_list(value) else [value]
    ok = (not vector or len(numbers) in (1, 3)) and all(_is_number(v) for v in numbers)
    if not ok:
        raise ValueError(f"randomize: {name} must be {form} of numbers, got {value!r}")
    floats = [float(v) for v in numbers]
    if not vector:
        return floats[0]
    return tuple(floats * 3 if len(floats) == 1 else floats)


def _is_list(value: Any) -> bool:
    return isinstance(value, (list, tuple, np.ndarray))


def _is_number(value: Any) -> bool:
    number = isinstance(value, (int, float, np.integer, np.floating))
    return number and not isinstance(value, (bool, np.bool_)) and bool(np.isfinite(value))


def _check_reach(name: str, r: Range, nominal: Robot) -> None:
    """Every value the range can draw is inside the field's allowed range."""
    lo, hi = (np.asarray(b, dtype=float) for b in (r.low, r.high))
    if r.relative:
        base = np.asarray(getattr(nominal, name), dtype=float)
        lo, hi = np.minimum(lo * base, hi * base), np.maximum(lo * base, hi * base)
    meta = FIELDS[name].metadata
    low, high = meta["range"]
    if np.any(lo < low) or np.any(hi > high):
        raise ValueError(
            f"randomize: {name} would draw from [{lo.min():g}, {hi.max():g}], outside its range "
            f"[{low:g}, {high:g}] {meta['unit']}"
        )
