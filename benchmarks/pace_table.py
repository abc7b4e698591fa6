"""Benchmark: measure a robot's pace table (issue 22), as the thesis' Bert's was measured.

    python benchmarks/pace_table.py --robot '{"thigh_length": 0.1125, ...}' \\
        --params '{"sm_threshold": 0.05, "sm_min": 0.04}' \\
        --candidates '[{}, {"step_length": 0.12, "step_time": 1.0}, ...]' \\
        --min-sm 0.04 --out policies/crawl/paces/NAME.json [--description "..."]

Each candidate (a dict of :data:`policies.crawl.pace.PACE_FIELDS` overrides, from the slowest
to the fastest) is walked on flat ground by ``CrawlPolicy(robot=ROBOT, **PARAMS, **candidate)``
with the env's robot the same, for ``--t1`` s (``benchmarks/gait_speed.py``'s
:func:`measure`): the steady speed over whole gait cycles after ``--t0`` s and the least true
margin (Def. 4.3) at every lift-off. A candidate becomes an anchor when it walks without an
error or a fall, keeps every lift-off at ``--min-sm`` or more and is faster than the anchor
before it (the pace interpolates between neighbours, so speeds must rise). The first anchor's
step period is the table's ``slow_period``. The table is written as JSON
(:class:`policies.crawl.pace_tables.PaceTable`); ``CrawlPolicy(robot=ROBOT,
pace_table=PATH)`` then reads the command on it. Every candidate's row is printed, kept or not.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from gait_speed import T0, T1, measure

from bert_gym import robot as bert
from policies.crawl.pace_tables import PaceTable


def anchors_of(rows: Sequence[Mapping[str, Any]], min_sm: float) -> list[Mapping[str, Any]]:
    """The rows that become anchors: no error or fall, every lift-off at ``min_sm`` (m) or
    more, each faster than the one kept before it (rows in the candidates' order)."""
    kept: list[Mapping[str, Any]] = []
    for row in rows:
        ok = row["error"] == 0 and not row["fell"] and row["min_sm"] >= min_sm
        if ok and (not kept or row["speed"] > kept[-1]["speed"]):
            kept.append(row)
    return kept


def table_of(
    rows: Sequence[Mapping[str, Any]],
    min_sm: float,
    robot: Any,
    params: Mapping[str, Any],
    description: str,
) -> PaceTable:
    """The pace table of the measured ``rows`` (``ValueError`` when none is an anchor)."""
    kept = anchors_of(rows, min_sm)
    if not kept:
        raise ValueError(f"no candidate walked with every lift-off >= {min_sm} m")
    return PaceTable(
        tuple((round(float(r["speed"]), 6), dict(r["overrides"])) for r in kept),
        round(float(kept[0]["step_period"]), 3),
        dict(params),
        robot,
        description,
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robot", type=json.loads, default=None, help="robot= JSON")
    parser.add_argument("--params", type=json.loads, default={}, help="CrawlPolicy JSON")
    parser.add_argument("--candidates", type=json.loads, required=True, help="JSON list")
    parser.add_argument("--min-sm", type=float, default=0.029, help="m, the anchors' bar")
    parser.add_argument("--t0", type=float, default=T0, help="s, start of the steady window")
    parser.add_argument("--t1", type=float, default=T1, help="s, end of the walk")
    parser.add_argument("--out", type=Path, required=True, help="the table's JSON file")
    parser.add_argument("--description", default="", help="what the table is of")
    args = parser.parse_args(argv)
    if not isinstance(args.candidates, list) or not args.candidates:
        parser.error("--candidates must be a non-empty JSON list of dicts")
    try:
        bert.resolve(args.robot)
    except ValueError as err:
        parser.error(str(err))
    from tqdm import tqdm

    rows = []
    for candidate in tqdm(args.candidates, desc="pace candidates", unit="walk"):
        row = measure({**args.params, **candidate}, args.t0, args.t1, robot=args.robot)
        row["overrides"] = dict(candidate)
        rows.append(row)
        tqdm.write(
            f"{json.dumps(candidate)}: {1e3 * row['speed']:.2f} mm/s, min SM "
            f"{1e2 * row['min_sm']:.2f} cm, error {row['error']}, fell {row['fell']}"
        )
    try:
        table = table_of(rows, args.min_sm, args.robot, args.params, args.description)
    except ValueError as err:
        print(err, file=sys.stderr)
        return 1
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(table.as_dict(), indent=1) + "\n")
    kept = ", ".join(f"{1e3 * s:.2f}" for s, _ in table.anchors)
    print(f"wrote {args.out}: {len(table.anchors)} anchors ({kept} mm/s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
