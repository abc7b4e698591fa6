"""What keeping ``summary.json`` current costs per episode, as a run grows (issue 24, item 9).

    python benchmarks/summary_cost.py --records 800 10000

Synthetic records of a run over as many one-episode courses as records (each a ``timeout``
with 20 lift-off margins, about a real record's size). *Rebuilt*: what ``bert-crawl evaluate``
did after every episode before, ``build_summary`` over all records and ``write_json`` of the
whole document, timed once at each size. *Running*: what it does now,
:class:`policies.evaluation.running.RunningSummary`'s ``add`` and ``write_interim`` per
episode, averaged over the last 1,000 episodes added to reach each size, with episodes arriving
``--episode-seconds`` apart (the summary's clock is advanced, nothing sleeps), and one full
``write`` (the final one) at that size.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any

from policies.evaluation import running
from policies.evaluation.records import EpisodeTask, failed_record
from policies.evaluation.report import build_summary, write_json
from policies.saved import PolicySpec

EXECUTION = {"backend": "serial", "workers": 1, "wall_time": 1.0}


def _specs(n: int) -> list[dict[str, Any]]:
    return [{"name": f"flat_{i}", "kind": "flat", "seed": i, "length": 0.4} for i in range(n)]


def _record(i: int, spec: dict[str, Any]) -> dict[str, Any]:
    kwargs = {"terrain": spec, "time_limit": 420.0}
    task = EpisodeTask(
        spec["name"], i, 0, i, "BertCrawl-v0", kwargs, PolicySpec("expert"), 0.95, False, False
    )
    rec = failed_record(task, "timeout", "0.500 m of the 0.950 m goal in 420.0 s")
    margins = [0.02 + 1e-4 * k for k in range(20)]
    rec.update(distance=0.5, sim_time=420.0, speed=0.5 / 420, margins=margins, sm_min=0.02)
    rec.update(sm_median=0.021, spring_deflection_mean=0.01, wall_time=60.0, real_time_factor=7.0)
    return rec


def rebuilt(n: int, folder: Path) -> float:
    """s for one rebuild-and-rewrite at ``n`` records (the old per-episode cost)."""
    specs = _specs(n)
    records = [_record(i, s) for i, s in enumerate(specs)]
    config = {"goal": None, "episodes": 1, "specs": specs}
    start = time.perf_counter()
    write_json(folder / "summary.json", build_summary(config, specs, records, EXECUTION, False))
    return time.perf_counter() - start


def incremental(n: int, folder: Path, episode_seconds: float) -> tuple[float, float]:
    """s per episode (add + write_interim, over the last 1,000 of ``n``) and s of one full
    write at ``n`` records."""
    specs = _specs(n)
    records = [_record(i, s) for i, s in enumerate(specs)]
    config = {"goal": None, "episodes": 1, "specs": specs}
    last = min(1000, n)
    offset = [0.0]  # s: the episodes arrive episode_seconds apart, without sleeping

    def clock() -> float:
        return time.perf_counter() + offset[0]

    summary = running.RunningSummary(config, specs, records[: n - last], clock)
    path = folder / "summary.json"
    summary.write(path, EXECUTION, False)
    spent = 0.0
    for rec in records[n - last :]:
        offset[0] += episode_seconds
        start = time.perf_counter()
        summary.add(rec)
        summary.write_interim(path, EXECUTION)
        spent += time.perf_counter() - start
    start = time.perf_counter()
    summary.write(path, EXECUTION, True)
    return spent / last, time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--records", type=int, nargs="+", default=[800, 10_000])
    parser.add_argument("--episode-seconds", type=float, default=1.0)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for n in args.records:
            old = rebuilt(n, folder)
            per_episode, final = incremental(n, folder, args.episode_seconds)
            print(
                f"{n:6d} records: rebuilt {old:.3f} s per episode; running "
                f"{1e3 * per_episode:.2f} ms per episode (final write {final:.3f} s)"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
