"""One pace table per robot (issue 22): the measured anchors that turn a speed command into a
gait.

The thesis' Bert's table is :data:`policies.crawl.pace.PACES` (``benchmarks/gait_speed.py``,
flat ground, docs/gait-speed.md). Another robot walks other strides and timings at other
speeds: ``benchmarks/pace_table.py`` measures its anchors the same way (flat ground, the steady
speed over whole gait cycles, the least true margin at every lift-off) and writes a JSON table,
which ``CrawlPolicy(pace_table=...)`` takes by path or, for the tables shipped in
``policies/crawl/paces/``, by name. A table names the robot it was measured on and the
controller keywords it was measured with (``params``, e.g. the margin a long stride needs);
a policy refuses a table of another robot.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any, Final

from bert_gym import robot as bert
from policies.crawl import pace as pacing
from policies.crawl.params import BOUNDS, GaitParams

SCHEMA: Final[int] = 1
TABLE_DIR: Final[Path] = Path(__file__).parent / "paces"
_GAIT_FIELDS: Final[frozenset[str]] = frozenset(f.name for f in fields(GaitParams))


@dataclass(frozen=True)
class PaceTable:
    """A robot's pace anchors: ``anchors`` are ``(speed, overrides)`` pairs, the planned
    speed in m/s (flat ground, strictly increasing) and the :data:`policies.crawl.pace.
    PACE_FIELDS` overrides that walk it (s, m, m/s); ``slow_period`` (s) is the step period of
    the slowest anchor (the pace below it dwells longer in Stance); ``params`` are the other
    ``CrawlPolicy`` keywords the anchors were measured with (never pace fields); ``robot`` is
    what ``robot=`` took when they were measured (None: the thesis' Bert); ``description`` says
    how; ``overlapped`` (optional) is the fastest anchor with the overlapped phases, walked
    only where the ground is even (:class:`policies.crawl.pace.OverlappedPace`; it must be
    faster than the fastest anchor). Invalid values raise ``ValueError`` naming the entry."""

    anchors: tuple[tuple[float, Mapping[str, Any]], ...]
    slow_period: float
    params: Mapping[str, Any] = field(default_factory=dict)
    robot: str | Mapping[str, Any] | None = None
    description: str = ""
    overlapped: pacing.OverlappedPace | None = None

    def __post_init__(self) -> None:
        if not self.anchors:
            raise ValueError("a pace table needs at least one anchor")
        previous = 0.0
        for k, (speed, overrides) in enumerate(self.anchors):
            if not (isinstance(speed, (int, float)) and math.isfinite(speed) and speed > previous):
                raise ValueError(
                    f"anchor {k}: speeds must be finite, > 0 and increasing (m/s), got {speed!r}"
                )
            previous = float(speed)
            for name, value in overrides.items():
                if name not in pacing.PACE_FIELDS:
                    raise ValueError(
                        f"anchor {k}: {name!r} is not a pace field {pacing.PACE_FIELDS}"
                    )
                lo, hi = BOUNDS.get(name, (0.0, math.inf))
                if not (isinstance(value, (int, float)) and lo <= value <= hi and value > 0):
                    raise ValueError(f"anchor {k}: {name} must be in ({lo}, {hi}], got {value!r}")
        if not (isinstance(self.slow_period, (int, float)) and self.slow_period > 0):
            raise ValueError(f"slow_period must be > 0 s, got {self.slow_period!r}")
        wrong = set(self.params) - (_GAIT_FIELDS - set(pacing.PACE_FIELDS))
        if wrong:
            raise ValueError(
                f"params must be GaitParams fields other than the pace's, got {sorted(wrong)}"
            )
        if self.overlapped is not None and not self.overlapped.speed > previous:
            raise ValueError(
                f"overlapped speed must be above the fastest anchor's {previous} m/s, "
                f"got {self.overlapped.speed!r}"
            )
        bert.resolve(self.robot)  # a misspelt robot field raises here

    @property
    def max_speed(self) -> float:
        """The fastest anchor's speed (m/s): faster commands are clamped to it."""
        return float(self.anchors[-1][0])

    def pace(self, command: float, even: bool = False) -> pacing.Pace:
        """:func:`policies.crawl.pace.pace` of ``command`` (m/s) on this table; where the
        ground is ``even`` and the table has an ``overlapped`` pace,
        :func:`policies.crawl.pace.overlapped_pace`."""
        if even and self.overlapped is not None:
            return pacing.overlapped_pace(command, self.anchors, self.slow_period, self.overlapped)
        return pacing.pace(command, self.anchors, self.slow_period)

    @property
    def top_speed(self) -> float:
        """The fastest speed a command walks on even ground (m/s): the ``overlapped`` pace's
        where the table has one, else :attr:`max_speed`."""
        return self.max_speed if self.overlapped is None else float(self.overlapped.speed)

    def as_dict(self) -> dict[str, Any]:
        """The table as the JSON object :func:`load` reads back."""
        return {
            "schema": SCHEMA,
            "description": self.description,
            "robot": self.robot,
            "params": dict(self.params),
            "slow_period": self.slow_period,
            "anchors": [{"speed": s, "overrides": dict(o)} for s, o in self.anchors],
        } | ({} if self.overlapped is None else {"overlapped": asdict(self.overlapped)})

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> PaceTable:
        """The table of a JSON object written by :meth:`as_dict`."""
        if doc.get("schema") != SCHEMA:
            raise ValueError(f"pace table schema must be {SCHEMA}, got {doc.get('schema')!r}")
        try:
            anchors = tuple((a["speed"], dict(a["overrides"])) for a in doc["anchors"])
            over = doc.get("overlapped")
            overlapped = (
                None
                if over is None
                else pacing.OverlappedPace(over["speed"], over["period"], dict(over["overlaps"]))
            )
            return cls(
                anchors,
                doc["slow_period"],
                dict(doc.get("params", {})),
                doc.get("robot"),
                doc.get("description", ""),
                overlapped,
            )
        except (KeyError, TypeError) as err:
            raise ValueError(f"not a pace table: {err!r}") from None


THESIS_TABLE: Final[PaceTable] = PaceTable(
    pacing.PACES,
    pacing.SLOW_PERIOD,
    description="the thesis' Bert on flat ground (benchmarks/gait_speed.py, docs/gait-speed.md)",
    overlapped=pacing.OVERLAPPED,
)


def shipped() -> tuple[str, ...]:
    """Names of the tables shipped in ``policies/crawl/paces/``."""
    return tuple(sorted(p.stem for p in TABLE_DIR.glob("*.json")))


def load(value: PaceTable | Mapping[str, Any] | str | Path | None) -> PaceTable:
    """``CrawlPolicy``'s ``pace_table=``: None (the thesis' Bert's), a :class:`PaceTable`, its
    JSON object, the name of a shipped table (:func:`shipped`) or the path of a JSON file."""
    if value is None:
        return THESIS_TABLE
    if isinstance(value, PaceTable):
        return value
    if isinstance(value, Mapping):
        return PaceTable.from_dict(value)
    if isinstance(value, (str, Path)):
        path = TABLE_DIR / f"{value}.json" if str(value) in shipped() else Path(value)
        if not path.is_file():
            raise ValueError(
                f"pace_table must be a shipped table {shipped()} or a JSON file, got {value!r}"
            )
        return PaceTable.from_dict(json.loads(path.read_text()))
    kind = type(value).__name__
    raise ValueError(f"pace_table must be None, a PaceTable, a dict, a name or a path, got {kind}")
