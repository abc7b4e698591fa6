"""The speed command and the gait residual's request -> the parameters the controller walks with.

:class:`PaceFollower` is what :class:`policies.crawl.gait.CrawlController` asks in every
Stance: the pace of the command (issue 10, :func:`policies.crawl.pace.pace`) with the gait
residual's request on top (issue 12, :func:`policies.crawl.pace.requested_values`). Pure
numbers, no simulator.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from policies.crawl import pace as pacing
from policies.crawl.pace_tables import THESIS_TABLE, PaceTable
from policies.crawl.params import GaitParams


class Paced(NamedTuple):
    """What the command asks for: the ``params`` to walk with, whether it walks (``walking``),
    whether the mapped ground is uneven (``rough``), the speed the pace is planned for
    (``planned_speed``, m/s; NaN without ``follow_command``) and whether the command was
    clamped (``clamped``)."""

    params: GaitParams
    walking: bool
    rough: bool
    planned_speed: float
    clamped: bool


class PaceFollower:
    """The pace of ``base`` (a :class:`GaitParams`) for a speed command on the pace ``table``
    (the thesis' Bert's by default), with the pace parameters named in ``pinned`` kept as
    ``base`` has them, and the gait request in force (:meth:`request`) applied on top."""

    def __init__(
        self,
        base: GaitParams,
        pinned: Collection[str] = (),
        table: PaceTable = THESIS_TABLE,
    ) -> None:
        unknown = set(pinned) - set(pacing.PACE_FIELDS)
        if unknown:
            raise ValueError(
                f"pinned must name pace parameters {pacing.PACE_FIELDS}, got {sorted(unknown)}"
            )
        self.base = base
        self.pinned = frozenset(pinned)
        self.table = table
        self._request: dict[str, float] = {}
        self._paced_for: tuple[float, bool] | None = None  # (command, even) of the pace in use
        self._pace = table.pace(0.0)

    def request(self, **factors: float) -> None:
        """Hold the gait request ``factors`` (:func:`policies.crawl.pace.check_request`) until
        the next one; an empty or neutral request is the expert, bit for bit."""
        self._request = pacing.check_request(factors)

    def follow(self, command: float, soles: np.ndarray) -> Paced:
        """The pace for ``command`` (m/s) on the ground whose mapped sole heights are ``soles``
        (m). Where they spread more than ``rough_height`` the command is clamped to
        ``rough_max_speed`` (docs/gait-speed.md: the fastest pace's 8 cm stride and short
        transitions stop on 12 mm tiles, a 6 degree slope and Exp. 2). Where they do not and
        ``flat_overlap`` is on, a command above the fastest anchor walks the table's
        overlapped pace (:meth:`PaceTable.pace` ``even``; issue 25, docs/gait-speed.md), whose
        overlaps raise ``base``'s, never lower them."""
        base = self.base
        rough = float(soles.max() - soles.min()) > base.rough_height
        values: dict[str, float] = {}
        if base.follow_command:
            key = min(command, base.rough_max_speed) if rough else command
            key *= self._request.get("speed", 1.0)
            even = base.flat_overlap and not rough
            if (key, even) != self._paced_for:
                self._paced_for, self._pace = (key, even), self.table.pace(key, even)
            values = pacing.pace_values(self._pace, self.pinned)
            for name in pacing.OVERLAP_FIELDS:
                if name in values:
                    values[name] = max(values[name], getattr(base, name))
            walking = self._pace.walking
            planned = self._pace.planned
            clamped = self._pace.clamped or (rough and command > base.rough_max_speed)
        else:
            walking = command > 0.0
            planned, clamped = float("nan"), False
        params = replace(base, **pacing.requested_values(values, base, self._request))
        return Paced(params, walking, rough, planned, clamped)
