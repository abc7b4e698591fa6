"""Benchmark: the crossing frontier of the expert, kind x obstacle size -> crossing rate.

    python benchmarks/frontier.py [--size ci|full] [--seeds 10] [--out runs/frontier] [--resume]
                                  [--param KEY=VALUE ...]   # the expert's keywords
                                  [--rows random | --rows step,tiles,...]
                                  [--figure docs/img/frontier.png]
    python benchmarks/frontier.py --out runs/frontier --from-records   # aggregate, plot again
    python benchmarks/frontier.py --out runs/frontier --render stairs_12mm_s9000 [--camera track]

Issue 25, goal 1: does *any* seed cross? Every kind of the ``crossing`` suite (``terrains.
suite("crossing")``: tiles, 5-20 mm tiles, sparse blocks, a step up and down, stairs, a slope up
and down, noise) is walked at several obstacle sizes (:data:`ROWS`), each on ``--seeds`` terrain
seeds from :data:`SEED0` on (9000+, a range no suite, held-out file or test uses), by the default
expert (``CrawlPolicy()``, the env's default command of 10 mm/s) through
:func:`policies.evaluation.evaluate.evaluate` (420 s limit, 2 workers). The benchmark reads the
records that run writes (``episodes.jsonl``) and walks nothing itself, except ``--render``, which
replays one recorded episode (:func:`render_end`) to draw where it ended.

Step, stairs and slope have no random part: on them the seed index changes only the reset (the
evaluation's reset seed depends on the course's index in the run, :func:`episode_seed`), tiles,
sparse blocks and noise are new terrain per seed too. ``--rows random`` walks only those
(:data:`RANDOM_ROWS`, 80 of the 210 episodes): what a new ``--first-seed`` adds. Their reset
seeds then follow their own indices, so they are not the full run's walks of the same seeds.

A cell **passes** (:func:`passes`) when at least :data:`RATE_BAR` of its episodes crossed with
every lift-off at a true stability margin of at least :data:`SM_BAR` (thesis Def. 4.3; the
thesis' own threshold is 3 cm). The **frontier** of a kind (:func:`frontier`) is the largest size
such that it and every smaller size of the row pass. Courses are walked seed-major (all cells
of seed 0, then of seed 1, ...), so that a run cut short still has the same seeds in every cell.

Written to ``--out``: the evaluation's own files (``episodes.jsonl``, ``summary.json``, ...),
``frontier.json`` (:func:`aggregate`: per cell crossed k of n, the lift-off SM, speed, stops by
error code, falls, where the episodes that did not cross ended), ``frontier.md`` (the table) and
``frontier.png`` (the heat map with the frontier line).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering unless the user chose a backend

SEED0: Final[int] = 9000  # first terrain seed; suites use 0-627, tests up to 1000
RUN_SEED: Final[int] = 9000  # evaluate()'s run seed, from which the reset seeds derive
SM_BAR: Final[float] = 0.025  # m, least true SM at every lift-off of a passing episode (issue 25)
RATE_BAR: Final[float] = 0.95  # share of a cell's episodes that must cross at SM_BAR to pass
TIME_LIMIT: Final[float] = 420.0  # s of simulated time per episode, evaluate's default
WORKERS: Final[int] = 2  # the machine's two cores
DEFAULT_SEEDS: Final[int] = 10  # per cell
MM: Final[float] = 1e-3  # m per mm


@dataclass(frozen=True)
class Cell:
    """One obstacle size of a row: ``label`` (column text), ``value`` (in the row's unit, for
    ordering) and the terrain parameters of its courses (``kind`` included)."""

    row: str
    label: str
    value: float
    params: Mapping[str, Any]

    @property
    def key(self) -> str:
        """The cell's id, the prefix of its courses' names (``step_11mm``)."""
        return f"{self.row}_{self.label.replace(' ', '').replace('-', '_')}"


@dataclass(frozen=True)
class Row:
    """A crossing kind at several sizes: ``title`` (the heat map's row label), the sizes and
    ``target``, the largest size issue 25's goal 1 asks to pass (in the row's unit)."""

    name: str
    title: str
    cells: tuple[Cell, ...]
    target: float
    unit: str = field(default="mm")


def _sized(
    name: str,
    title: str,
    param: str,
    sizes: Iterable[float],
    target: float,
    unit: str = "mm",
    scale: float = MM,
    **base: Any,
) -> Row:
    """A row whose size is parameter ``param`` = size * ``scale``, the rest of ``base`` fixed."""
    cells = tuple(
        Cell(name, f"{size:g} {unit}", float(size), {**base, param: round(size * scale, 9)})
        for size in sizes
    )
    return Row(name, title, cells, target, unit)


# The crossing suite's kinds (terrains/suites.py, _CROSSING) with its parameters, at its size and
# below and above: the issue's bar is the thesis' 8 % obstacle (10.4 mm) plus a margin.
ROWS: Final[tuple[Row, ...]] = (
    _sized(
        "step", "step up, down 0.3 m on", "height", (8, 10, 11, 12, 15), 12, kind="step", depth=0.3
    ),
    _sized(
        "stairs", "two stairs up, two down", "rise", (8, 10, 12, 15), 12, kind="stairs", n_steps=2
    ),
    _sized("tiles", "tiles 0-max", "max_height", (8, 10, 12, 15), 12, kind="tiles"),
    Row(
        "mixed",
        "tiles 5-20 mm",
        (
            Cell(
                "mixed", "5-20 mm", 20.0, {"kind": "tiles", "min_height": 0.005, "max_height": 0.02}
            ),
        ),
        20.0,
    ),
    Row(
        "sparse",
        "sparse blocks, 25 %",
        (
            Cell(
                "sparse",
                "8-15 mm",
                15.0,
                {"kind": "tiles", "min_height": 0.008, "max_height": 0.015, "coverage": 0.25},
            ),
        ),
        15.0,
    ),
    _sized(
        "slope",
        "slope up, down",
        "angle_deg",
        (4, 6, 8, 10),
        6,
        unit="deg",
        scale=1.0,
        kind="slope",
    ),
    _sized("noise", "noise amplitude", "amplitude", (10, 15), 10, kind="noise"),
)

# CI size: two kinds, one small size each, on 0.1 m courses (the trunk walks 0.65 m)
CI_ROWS: Final[tuple[Row, ...]] = (
    _sized("tiles", "tiles 0-max", "max_height", (5,), 5, kind="tiles", length=0.1),
    _sized("noise", "noise amplitude", "amplitude", (5,), 5, kind="noise", length=0.1),
)


# The rows with a random part: on step, stairs and slope the terrain seed changes nothing, and
# every seed set walks the same walks again (only the reset differs with the course's index).
RANDOM_ROWS: Final[tuple[str, ...]] = ("tiles", "mixed", "sparse", "noise")


def rows_of(size: str, names: Iterable[str] | None = None) -> tuple[Row, ...]:
    """The rows of benchmark size ``"ci"`` or ``"full"``; only those ``names`` (a row's
    ``name``, e.g. :data:`RANDOM_ROWS`) if given."""
    if size not in ("ci", "full"):
        raise ValueError(f"size must be 'ci' or 'full', got {size!r}")
    rows = CI_ROWS if size == "ci" else ROWS
    if names is None:
        return rows
    wanted, known = set(names), [r.name for r in rows]
    if not wanted or wanted - set(known):
        raise ValueError(f"rows must name rows of size {size!r} {known}, got {sorted(wanted)}")
    return tuple(r for r in rows if r.name in wanted)


def specs(rows: Iterable[Row], seeds: int, first: int = SEED0) -> list[dict[str, Any]]:
    """The suite: every cell of ``rows`` on terrain seeds ``first .. first + seeds - 1``,
    seed-major, named ``<cell key>_s<seed>``."""
    rows = tuple(rows)
    return [
        {"name": f"{cell.key}_s{first + j}", "seed": first + j, **cell.params}
        for j in range(seeds)
        for row in rows
        for cell in row.cells
    ]


def run(
    rows: tuple[Row, ...],
    seeds: int,
    out: Path,
    resume: bool = False,
    params: Mapping[str, Any] | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
    first: int = SEED0,
) -> list[dict]:
    """Walk the grid with :func:`policies.evaluation.evaluate.evaluate`, the expert made with
    ``params`` (``CrawlPolicy`` keywords; None: its defaults), every env with ``env_kwargs``
    (e.g. ``{"robot": ...}``; None: Bert); its episode records."""
    from policies.evaluation.evaluate import evaluate

    evaluate(
        suite=specs(rows, seeds, first),
        seed=RUN_SEED,
        out=out,
        workers=WORKERS,
        time_limit=TIME_LIMIT,
        resume=resume,
        progress=True,
        plots=False,
        policy_params=dict(params) if params else None,
        env_kwargs=dict(env_kwargs) if env_kwargs else None,
    )
    return read_records(out)


def read_records(out: Path) -> list[dict[str, Any]]:
    """The episode records of run folder ``out`` (``episodes.jsonl``; a torn last line, from an
    interrupted run, is skipped)."""
    records = []
    for line in (out / "episodes.jsonl").read_text().splitlines():
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return records


def cell_key(terrain: str) -> str:
    """The cell of a course name ``<cell key>_s<seed>``."""
    return terrain.rsplit("_s", 1)[0]


def clean(record: Mapping[str, Any], sm_bar: float = SM_BAR) -> bool:
    """Crossed with every lift-off at a true SM of at least ``sm_bar`` (m)."""
    margins = record.get("margins") or []
    return bool(record["success"]) and bool(margins) and min(margins) >= sm_bar


def passes(cell: Mapping[str, Any], rate_bar: float = RATE_BAR) -> bool:
    """A cell's aggregate meets the bar: episodes, and >= ``rate_bar`` of them clean."""
    return cell["n"] > 0 and cell["clean"] >= rate_bar * cell["n"] - 1e-9


def _stop_name(record: Mapping[str, Any]) -> str:
    return f"{record.get('error_code')} {record.get('error_name')}"


def aggregate_cell(cell: Cell, records: list[Mapping[str, Any]]) -> dict[str, Any]:
    """Per cell: ``n``, ``crossed``, ``clean`` (crossed at every lift-off SM >= SM_BAR), their
    rates, ``passes``, ``sm_min`` / ``sm_median`` (m, over every lift-off of the crossed
    episodes), ``worst_episode_sm`` (m, the least per-episode minimum among them),
    ``speed_median`` (m/s, course goal over time to cross, start pad included), ``stops`` by
    ``"<code> <NAME>"``, ``falls``, ``timeouts``, ``failed`` (crashed, diverged, error) and
    ``ends``: where each episode that did not cross ended (trunk x, m, and why)."""
    crossed = [r for r in records if r["success"]]
    margins = [m for r in crossed for m in r.get("margins") or []]
    episode_minima = [min(r["margins"]) for r in crossed if r.get("margins")]
    stops = Counter(_stop_name(r) for r in records if r["status"] == "stop")
    n = len(records)
    out = {
        "row": cell.row,
        "size": cell.label,
        "value": cell.value,
        "params": dict(cell.params),
        "n": n,
        "crossed": len(crossed),
        "clean": sum(clean(r) for r in records),
        "crossing_rate": len(crossed) / n if n else None,
        "clean_rate": sum(clean(r) for r in records) / n if n else None,
        "sm_min": min(margins) if margins else None,
        "sm_median": statistics.median(margins) if margins else None,
        "worst_episode_sm": min(episode_minima) if episode_minima else None,
        "speed_median": statistics.median(r["speed"] for r in crossed) if crossed else None,
        "stops": dict(sorted(stops.items())),
        "falls": sum(r["status"] == "fall" for r in records),
        "timeouts": sum(r["status"] == "timeout" for r in records),
        "failed": sum(r["status"] in ("crashed", "diverged", "error") for r in records),
        "ends": [
            {
                "terrain": r["terrain"],
                "status": r["status"],
                "error": _stop_name(r) if r["status"] == "stop" else None,
                "distance": r["distance"],
                "sim_time": r["sim_time"],
            }
            for r in records
            if not r["success"]
        ],
    }
    out["passes"] = passes(out)
    return out


def frontier(cells: list[Mapping[str, Any]]) -> Mapping[str, Any] | None:
    """The largest-size cell of a row such that it and every smaller one pass (None if the
    smallest fails). Cells without episodes end the search."""
    best = None
    for cell in sorted(cells, key=lambda c: c["value"]):
        if not passes(cell):
            break
        best = cell
    return best


def aggregate(rows: Iterable[Row], records: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
    """The ``frontier.json`` document of ``records`` over ``rows`` (records of other courses are
    ignored): ``bar`` (``sm``, m; ``rate``), ``episodes`` and ``rows``, each with ``name``,
    ``title``, ``unit``, ``target``, ``cells`` (:func:`aggregate_cell`), ``frontier`` (the
    frontier's size label or None) and ``meets_target`` (the frontier reaches the target)."""
    by_cell: dict[str, list[Mapping[str, Any]]] = {}
    for r in records:
        by_cell.setdefault(cell_key(r["terrain"]), []).append(r)
    doc_rows = []
    for row in rows:
        cells = [aggregate_cell(c, by_cell.get(c.key, [])) for c in row.cells]
        edge = frontier(cells)
        doc_rows.append(
            {
                "name": row.name,
                "title": row.title,
                "unit": row.unit,
                "target": row.target,
                "cells": cells,
                "frontier": None if edge is None else edge["size"],
                "frontier_value": None if edge is None else edge["value"],
                "meets_target": edge is not None and edge["value"] >= row.target,
            }
        )
    return {
        "bar": {"sm": SM_BAR, "rate": RATE_BAR},
        "episodes": sum(c["n"] for row in doc_rows for c in row["cells"]),
        "rows": doc_rows,
    }


def _cm(x: float | None) -> str:
    return "-" if x is None else f"{x * 100:.2f}"


def table(doc: Mapping[str, Any]) -> str:
    """A Markdown table of a ``frontier.json`` document (cm, mm/s, m)."""
    lines = [
        "| kind | size | crossed | at SM >= 2.5 cm | min SM cm | median SM cm | speed mm/s "
        "| stops (error) | falls | timeouts | ended at trunk x [m] | pass |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in doc["rows"]:
        for c in row["cells"]:
            stops = ", ".join(f"{k}: {v}" for k, v in c["stops"].items()) or "0"
            ended = Counter(f"{e['distance']:.2f}" for e in c["ends"])
            ends = ", ".join(f"{x} (x{k})" if k > 1 else x for x, k in sorted(ended.items()))
            speed = "-" if c["speed_median"] is None else f"{c['speed_median'] * 1e3:.2f}"
            lines.append(
                f"| {row['title']} | {c['size']} | {c['crossed']}/{c['n']} | "
                f"{c['clean']}/{c['n']} | {_cm(c['sm_min'])} | {_cm(c['sm_median'])} | {speed} | "
                f"{stops} | {c['falls']} | {c['timeouts']} | {ends or '-'} | "
                f"{'yes' if c['passes'] else '**no**'} |"
            )
    return "\n".join(lines)


def frontier_lines(doc: Mapping[str, Any]) -> str:
    """One line per row: its frontier against its target."""
    lines = []
    for row in doc["rows"]:
        edge = row["frontier"] or "none (the smallest size fails)"
        target = f"{row['target']:g} {row['unit']}"
        verdict = "meets" if row["meets_target"] else "misses"
        lines.append(f"- {row['title']}: frontier {edge}; {verdict} the target {target}")
    return "\n".join(lines)


def plot(doc: Mapping[str, Any], out: Path) -> None:
    """The heat map of a ``frontier.json`` document to ``out`` (PNG).

    Rows are kinds, columns their sizes from small to large (each cell names its size);
    colour is the crossing rate, each cell reads crossed k/n, how many of them with every
    lift-off SM >= SM_BAR, and the least lift-off SM (cm) of the crossed episodes, red when
    under SM_BAR. The black line is the frontier: the right edge
    of the largest size that it and every smaller one pass; a dashed box is the issue's target.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.patches import Rectangle

    rows = doc["rows"]
    bar_cm = doc["bar"]["sm"] * 100
    width = max(len(row["cells"]) for row in rows)
    rate = np.full((len(rows), width), np.nan)
    for i, row in enumerate(rows):
        for j, c in enumerate(row["cells"]):
            rate[i, j] = np.nan if c["crossing_rate"] is None else c["crossing_rate"]
    # at least 8 in wide, so that a row of one size still has room for the title
    fig, ax = plt.subplots(figsize=(max(8.0, 2.0 + 1.9 * width), 1.0 + 1.0 * len(rows)))
    cmap = plt.get_cmap("RdYlGn").with_extremes(bad="#eeeeee")  # grey: cells not run
    image = ax.imshow(np.ma.masked_invalid(rate), cmap=cmap, vmin=0.0, vmax=1.0, aspect="auto")
    for i, row in enumerate(rows):
        for j, c in enumerate(row["cells"]):
            low = c["sm_min"] is not None and c["sm_min"] < doc["bar"]["sm"]
            sm = "no crossing" if c["sm_min"] is None else f"SM {c['sm_min'] * 100:.2f} cm"
            sm = "not run" if c["n"] == 0 else sm
            ax.text(j, i - 0.3, c["size"], ha="center", va="center", fontsize=9, fontweight="bold")
            ax.text(
                j,
                i - 0.02,
                f"{c['crossed']}/{c['n']} crossed\n{c['clean']}/{c['n']} at SM >= {bar_cm:g} cm",
                ha="center",
                va="center",
                fontsize=8.5,
            )
            ax.text(
                j,
                i + 0.3,
                sm,
                ha="center",
                va="center",
                fontsize=8.5,
                color="#b00000" if low else "black",
            )
            if c["value"] == row["target"]:
                ax.add_patch(
                    Rectangle(
                        (j - 0.47, i - 0.47), 0.94, 0.94, fill=False, ls="--", lw=1.2, ec="#333333"
                    )
                )
    xs, ys = [], []
    for i, row in enumerate(rows):
        values = [c["value"] for c in row["cells"]]
        edge = -0.5 if row["frontier_value"] is None else values.index(row["frontier_value"]) + 0.5
        xs += [edge, edge]
        ys += [i - 0.5, i + 0.5]
    ax.plot(xs, ys, color="black", lw=3, solid_capstyle="butt", label="frontier")
    ax.set_yticks(range(len(rows)), [row["title"] for row in rows])
    ax.set_xticks([])
    ax.set_xlabel("obstacle size, small to large (each cell names its own)")
    bar = doc["bar"]
    ax.set_title(
        f"Expert crossing frontier: a cell passes when >= {bar['rate']:.0%} of seeds cross with "
        f"every lift-off SM >= {bar['sm'] * 100:g} cm\n(black line: frontier; dashed: issue 25 "
        f"target; {doc['episodes']} episodes)",
        fontsize=10,
    )
    fig.colorbar(image, ax=ax, fraction=0.03, pad=0.02, label="crossing rate")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def render_end(record: Mapping[str, Any], out: Path, camera: str = "side") -> list[Path]:
    """Replay episode ``record`` (its env id, kwargs, seed and goal, as
    :func:`policies.evaluation.evaluate.replay` does, rendering with ``camera``) and write the
    frame where it ended, its trunk task coordinates and its lift-off margins to ``out``."""
    import imageio.v3 as iio

    from policies.crawl.policy import CrawlPolicy
    from policies.evaluation import plots
    from policies.evaluation.episodes import make_env, stop_condition
    from policies.harness import run_episode

    env = make_env(
        record["env_id"],
        record["env_kwargs"],
        render_mode="rgb_array",
        width=800,
        height=450,
        camera_name=camera,
    )
    policy = CrawlPolicy(**record.get("policy_params", {}))
    try:
        traj = run_episode(
            env, policy, seed=record["seed"], until=stop_condition(policy, record["goal"])
        )
        frame = env.render()
    finally:
        env.close()
    if traj.distance != record["distance"]:
        raise RuntimeError(
            f"{record['terrain']}: the replay walked {traj.distance} m, the "
            f"record says {record['distance']} m"
        )
    out.mkdir(parents=True, exist_ok=True)
    name = record["terrain"]
    paths = [out / f"{name}_end.png", out / f"{name}_task.png", out / f"{name}_margins.png"]
    iio.imwrite(paths[0], frame)
    plots.plot_task_coordinates(traj, paths[1], title=f"{name}: task coordinates")
    plots.plot_margins(traj, paths[2], title=f"{name}: SM at lift-off")
    return paths


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", choices=("ci", "full"), default="full")
    parser.add_argument("--seeds", type=int, default=None, help="per cell (ci 1, full 10)")
    parser.add_argument(
        "--first-seed",
        type=int,
        default=SEED0,
        help=f"first terrain seed (default {SEED0}; e.g. 9010 for ten seeds not walked before)",
    )
    parser.add_argument(
        "--rows",
        default=None,
        help="comma-separated rows to walk (default all; 'random' = "
        f"{','.join(RANDOM_ROWS)}, the rows a new seed set changes)",
    )
    parser.add_argument("--out", type=Path, default=Path("runs/frontier"))
    parser.add_argument("--resume", action="store_true", help="finish a partial run in --out")
    parser.add_argument(
        "--from-records", action="store_true", help="only aggregate and plot --out's records"
    )
    parser.add_argument("--figure", type=Path, default=None, help="also save the heat map here")
    parser.add_argument(
        "--render",
        metavar="COURSE",
        default=None,
        help="replay the episode of this course name from --out's records and render its end",
    )
    parser.add_argument("--camera", choices=("side", "track"), default="side", help="for --render")
    parser.add_argument(
        "--param",
        action="append",
        metavar="KEY=VALUE",
        help="a keyword of the expert (CrawlPolicy), VALUE as JSON; repeatable",
    )
    parser.add_argument(
        "--env-kwargs",
        type=json.loads,
        default=None,
        metavar="JSON",
        help='env arguments for every episode, e.g. \'{"robot": {"knee": "outside"}}\'; with '
        "--param robot=env the expert is told that robot",
    )
    args = parser.parse_args(argv)
    from policies.saved import parse_policy_params

    if args.first_seed < 0:
        parser.error(f"--first-seed must be >= 0, got {args.first_seed}")
    params = parse_policy_params(args.param)
    if args.render is not None:
        (record,) = [r for r in read_records(args.out) if r["terrain"] == args.render]
        for path in render_end(record, args.out / "render", camera=args.camera):
            print(f"wrote {path}")
        return 0
    names = None if args.rows is None else args.rows.split(",")
    if names == ["random"]:  # those of this size
        names = [r.name for r in rows_of(args.size) if r.name in RANDOM_ROWS]
    try:
        rows = rows_of(args.size, names)
    except ValueError as err:
        parser.error(str(err))
    seeds = args.seeds if args.seeds is not None else (1 if args.size == "ci" else DEFAULT_SEEDS)
    if args.from_records:
        records = read_records(args.out)
    else:
        records = run(
            rows,
            seeds,
            args.out,
            resume=args.resume,
            params=params,
            env_kwargs=args.env_kwargs,
            first=args.first_seed,
        )
    doc = aggregate(rows, records)
    doc["config"] = {
        "size": args.size,
        "rows": [r.name for r in rows],
        "seeds": seeds,
        "seed0": args.first_seed,
        "run_seed": RUN_SEED,
        "time_limit": TIME_LIMIT,
        "policy": "expert",
        "policy_params": params,
        "env_kwargs": args.env_kwargs,
    }
    (args.out / "frontier.json").write_text(json.dumps(doc, indent=1) + "\n")
    text = table(doc) + "\n\n" + frontier_lines(doc) + "\n"
    (args.out / "frontier.md").write_text(text)
    plot(doc, args.out / "frontier.png")
    if args.figure is not None:
        plot(doc, args.figure)
    sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
