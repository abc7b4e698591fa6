"""``summary.json`` kept up to date while a run goes on, at a cost that does not grow with the run.

:func:`policies.evaluation.report.build_summary` aggregates every record of every terrain and
serialises them all; calling it after each episode made a run quadratic (0.65 s per episode at
800 records, 6.2 s at 10,000, issue 24). :class:`RunningSummary` keeps each record's JSON text
and each terrain's aggregate, recomputes only the terrains that changed, and rewrites the file
only when the last rewrite is old enough (:data:`MIN_INTERVAL`, and never more than
1 / :data:`MAX_SHARE` of the time between two rewrites), so that the summary costs a bounded
share of the run. Its :meth:`~RunningSummary.document` is ``build_summary``'s document.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from policies.evaluation.courses import goals as course_goals
from policies.evaluation.report import terrain_summary
from policies.evaluation.schema import SCHEMA_VERSION

MIN_INTERVAL = 2.0  # s between two interim rewrites of summary.json at least
MAX_SHARE = 0.05  # of the wall time that interim rewrites may take


class RunningSummary:
    """The records of a run so far and their aggregates, written as ``summary.json``."""

    def __init__(
        self,
        config: dict[str, Any],
        specs: list[dict[str, Any]],
        records: list[dict[str, Any]],
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        """``records`` the run's so far; ``clock`` (s) times the rewrites."""
        self._clock = clock
        self._config = config
        self._specs = specs
        self._goals = course_goals(specs, config["goal"])
        self._records: list[dict[int, dict[str, Any]]] = [{} for _ in specs]
        self._texts: dict[tuple[int, int], str] = {}  # each record as compact JSON
        self._terrains: list[dict[str, Any] | None] = [None] * len(specs)  # None: stale
        self._terrain_texts: list[str] = [""] * len(specs)
        self._config_text = json.dumps(config, allow_nan=False)
        self._written_at = -float("inf")
        self._write_cost = 0.0
        for rec in records:
            self.add(rec)

    def __len__(self) -> int:
        return len(self._texts)

    def add(self, rec: dict[str, Any]) -> None:
        """Take one episode record (a later record of the same episode replaces it)."""
        ti, ep = rec["terrain_index"], rec["episode"]
        self._records[ti][ep] = rec
        self._texts[ti, ep] = json.dumps(rec, allow_nan=False)
        self._terrains[ti] = None

    def records(self) -> list[dict[str, Any]]:
        """The records, sorted by (terrain index, episode)."""
        return [by_ep[ep] for by_ep in self._records for ep in sorted(by_ep)]

    def terrains(self) -> list[dict[str, Any]]:
        """The per-terrain aggregates, recomputed for the terrains that changed only."""
        for i, cached in enumerate(self._terrains):
            if cached is None:
                episodes = [self._records[i][ep] for ep in sorted(self._records[i])]
                self._terrains[i] = terrain_summary(i, self._specs[i], episodes, self._goals[i])
                self._terrain_texts[i] = json.dumps(self._terrains[i], allow_nan=False)
        return list(self._terrains)  # type: ignore[arg-type]

    def document(self, execution: dict[str, Any], complete: bool) -> dict[str, Any]:
        """The ``summary.json`` document (what ``build_summary`` returns for these records)."""
        return {
            "schema_version": SCHEMA_VERSION,
            "config": self._config,
            "execution": execution,
            "complete": complete,
            "terrains": self.terrains(),
            "episodes": self.records(),
        }

    def write(self, path: Path, execution: dict[str, Any], complete: bool) -> None:
        """Write ``summary.json`` atomically from the kept JSON texts of the configuration, the
        terrains and the records (one a line)."""
        start = self._clock()
        self.terrains()
        keys = [(ti, ep) for ti, by_ep in enumerate(self._records) for ep in sorted(by_ep)]
        parts = [
            f'{{\n "schema_version": {SCHEMA_VERSION},\n "config": {self._config_text},\n',
            f' "execution": {json.dumps(execution, allow_nan=False)},\n',
            f' "complete": {json.dumps(bool(complete))},\n',
            ' "terrains": [\n' + ",\n".join(self._terrain_texts) + "\n ],\n",
            ' "episodes": [\n' + ",\n".join(self._texts[k] for k in keys) + "\n ]\n}\n",
        ]
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text("".join(parts))
        os.replace(tmp, path)
        self._written_at = self._clock()
        self._write_cost = self._written_at - start

    def write_interim(self, path: Path, execution: dict[str, Any]) -> bool:
        """Rewrite ``summary.json`` (``"complete": false``) if the last rewrite is old enough;
        whether it did."""
        since = self._clock() - self._written_at
        if since < max(MIN_INTERVAL, self._write_cost / MAX_SHARE):
            return False
        self.write(path, execution, complete=False)
        return True
