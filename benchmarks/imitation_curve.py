"""Benchmark: how much data does imitation need? Held-out crossings against demonstrations.

    python benchmarks/imitation_curve.py [--points 7 21] [--seeds 0 1 2] [--horizon 1]
                                         [--out runs/imitation_curve] [--expert DIR]
                                         [--figure docs/img/imitation_curve.png]
    python benchmarks/imitation_curve.py --out runs/imitation_curve --from-records

Issue 23, item 2. A point N is the shipped recipe's data at N crossing-suite episodes per tier:
N episodes of the expert tier and N of the medium tier (0.03 rad of action noise, labelled by
the expert's clean commands), collected by ``bert-crawl collect --suite crossing`` in blocks of
consecutive seeds (:func:`blocks`: the point 7 is seeds 0-6, the point 21 adds 7-20, ...), so a
larger point holds every episode of a smaller one. At each point the phase student (``bert-crawl
imitate --learner phase --target motor --iterations 1``, ``--horizon`` for action chunking) is
fitted once per training seed and evaluated on the held-out crossing file
(``benchmarks/suites/heldout_crossing.json``, 420 s, run seed 0, one worker each), nothing of
the expert inside. Every step runs as its command-line tool in a subprocess and is skipped if
its output exists, so a run cut short goes on where it stopped.

Written to ``--out``: ``minari/`` (the datasets), ``collect.json`` (each block's wall time, s),
``<label>-n<N>-s<seed>/`` (``model.zip``, ``fit.log``, ``eval/``), ``curve.json``
(:func:`aggregate`: per run crossed, crossed with every lift-off at SM >= 2 cm, falls, least SM,
lift-offs below 2 cm, mean speed, fit wall time), ``curve.md`` and the figure (:func:`plot`).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Final

sys.path.insert(0, str(Path(__file__).resolve().parent))
from compare_learners import LOW_MARGIN, load_summary, row_stats

HELDOUT: Final[str] = "benchmarks/suites/heldout_crossing.json"
TIERS: Final[tuple[str, ...]] = ("expert", "medium")  # the shipped recipe's data
DEFAULT_POINTS: Final[tuple[int, ...]] = (7, 21)  # episodes per tier
DEFAULT_SEEDS: Final[tuple[int, ...]] = (0, 1, 2)  # training seeds per point
ROOT: Final[Path] = Path(__file__).resolve().parents[1]


def blocks(points: list[int]) -> list[tuple[int, int]]:
    """(first seed, episodes) of the collection blocks behind ``points`` (ascending): the
    first block is seeds 0 .. points[0] - 1, each next one the seeds up to the next point."""
    if not points or any(p < 1 for p in points) or sorted(set(points)) != list(points):
        raise ValueError(f"points must be ascending ints >= 1, got {points!r}")
    starts = [0, *points[:-1]]
    return [(a, b - a) for a, b in zip(starts, points, strict=True)]


def dataset_id(tier: str, first_seed: int) -> str:
    """The block's Minari id: ``bert/crawl-crossing/<tier>-v0`` for the block from seed 0
    (``bert-crawl collect``'s default), ``<tier>-s<first seed>-v0`` for the others."""
    suffix = "" if first_seed == 0 else f"-s{first_seed}"
    return f"bert/crawl-crossing/{tier}{suffix}-v0"


def datasets_of(point: int, points: list[int]) -> list[str]:
    """Every dataset id of the point's blocks, block-major (expert, medium of the first block,
    then of the next), the order the fit sees their episodes in."""
    chosen = [b for b in blocks(points) if b[0] < point]
    return [dataset_id(tier, first) for first, _ in chosen for tier in TIERS]


def run_label(horizon: int, point: int, seed: int) -> str:
    """A run's folder: ``phase-n21-s0``, ``phase-h10-n7-s1`` with chunking."""
    learner = "phase" if horizon == 1 else f"phase-h{horizon}"
    return f"{learner}-n{point}-s{seed}"


def _tool(args: list[str], log: Path, env: dict[str, str]) -> float:
    """Run ``bert-crawl ARGS`` with its output in ``log``; its wall time (s)."""
    start = time.perf_counter()
    with log.open("w") as out:
        cmd = [sys.executable, "-m", "policies.cli", *args]
        proc = subprocess.run(cmd, stdout=out, stderr=subprocess.STDOUT, env=env, cwd=ROOT)
    # collect exits 1 when fewer episodes crossed than asked: it wrote them, they are kept
    ok = (0, 1) if args[0] == "collect" else (0,)
    if proc.returncode not in ok:
        raise RuntimeError(f"bert-crawl {' '.join(args[:1])} failed, see {log}")
    return time.perf_counter() - start


def tool_env(out: Path) -> dict[str, str]:
    """The environment of the tools: this checkout first on the path, the datasets under
    ``out / "minari"``, one thread per process."""
    env = {**os.environ, "MINARI_DATASETS_PATH": str(out / "minari"), "OMP_NUM_THREADS": "1"}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def collect_blocks(out: Path, points: list[int], env: dict[str, str]) -> None:
    """Collect every block of ``points`` missing under ``out / "minari"``; each block's wall
    time (s) goes to ``out / "collect.json"``."""
    from tqdm import tqdm

    out.mkdir(parents=True, exist_ok=True)
    times_path = out / "collect.json"
    times = json.loads(times_path.read_text()) if times_path.is_file() else {}
    todo = [(t, first, n) for t in TIERS for first, n in blocks(points)]
    for tier, first, n in tqdm(todo, desc="collect", unit="block"):
        ident = dataset_id(tier, first)
        if (out / "minari" / ident).is_dir():
            continue
        cmd = ["collect", "--suite", "crossing", "--tier", tier, "--episodes", str(n)]
        cmd += ["--seed", str(first), "--dataset-id", ident, "--workers", "2", "--no-progress"]
        times[ident] = _tool(cmd, out / f"collect-{tier}-s{first}.log", env)
        times_path.write_text(json.dumps(times, indent=1))


def evaluate_missing(folder: Path, env: dict[str, str]) -> None:
    """Evaluate ``folder / "model.zip"`` on the held-out crossing file into ``folder / "eval"``
    unless a complete evaluation is there."""
    summary = folder / "eval" / "summary.json"
    if not (summary.is_file() and json.loads(summary.read_text()).get("complete")):
        cmd = ["evaluate", "--suite", HELDOUT, "--policy", str(folder / "model.zip")]
        cmd += ["--workers", "1", "--out", str(folder / "eval"), "--overwrite"]
        _tool(cmd, folder / "eval.log", env)


def run(args: argparse.Namespace) -> None:
    """Collect, fit and evaluate whatever of the curve is missing in ``args.out``."""
    from tqdm import tqdm

    out = Path(args.out).resolve()
    env = tool_env(out)
    collect_blocks(out, args.points, env)
    runs = [(p, s) for p in args.points for s in args.seeds]
    for point, seed in tqdm(runs, desc="fit + evaluate", unit="run"):
        folder = out / run_label(args.horizon, point, seed)
        folder.mkdir(exist_ok=True)
        if not (folder / "model.zip").is_file():
            cmd = ["imitate", "--learner", "phase", "--target", "motor", "--iterations", "1"]
            cmd += ["--seed", str(seed), "--horizon", str(args.horizon), "--out", str(folder)]
            cmd += ["--dataset", *datasets_of(point, args.points)]
            _tool(cmd, folder / "fit.log", env)
        evaluate_missing(folder, env)


def clean_crossings(summary: dict[str, Any]) -> int:
    """Courses crossed with every lift-off at a true SM of at least 2 cm (issue 23's bar)."""
    return sum(
        bool(e["success"]) and min(e["margins"], default=1.0) >= LOW_MARGIN
        for e in summary["episodes"]
    )


def eval_stats(folder: str | Path) -> dict[str, Any]:
    """:func:`compare_learners.row_stats` of an evaluation folder, with ``clean``
    (:func:`clean_crossings`)."""
    summary = load_summary(folder)
    return {**row_stats(summary), "clean": clean_crossings(summary)}


def run_stats(folder: Path) -> dict[str, Any]:
    """One run's held-out figures: :func:`eval_stats` of its evaluation and the fit's wall
    time (``fit_seconds``, s)."""
    stats = eval_stats(folder / "eval")
    fit = folder / "model.zip"
    stats["fit_seconds"] = None
    if fit.is_file():
        from policies.sequence import SequencePolicy

        stats["fit_seconds"] = SequencePolicy.load(fit).training_log.get("fit_seconds")
    return stats


RUN = re.compile(r"^(?P<label>phase(?:-h\d+)?)-n(?P<point>\d+)-s(?P<seed>\d+)$")


def aggregate(out: Path) -> dict[str, Any]:
    """Every evaluated run under ``out`` by learner label, point and seed, and the blocks'
    collection times (s)."""
    runs: dict[str, dict[str, dict[str, Any]]] = {}
    for folder in sorted(out.iterdir()):
        match = RUN.match(folder.name)
        if not match or not (folder / "eval" / "summary.json").is_file():
            continue
        stats = run_stats(folder)
        stats.pop("courses_detail")
        stats["seed"] = int(match["seed"])
        runs.setdefault(match["label"], {}).setdefault(match["point"], {})[match["seed"]] = stats
    times_path = out / "collect.json"
    times = json.loads(times_path.read_text()) if times_path.is_file() else {}
    return {"runs": runs, "collect_seconds": times}


def markdown(curve: dict[str, Any], expert: dict[str, Any] | None) -> str:
    """Per learner and point: each seed's crossed and clean counts, falls, least SM."""
    lines = [
        "| learner | episodes per tier | training seed | crossed | crossed, all lift-offs "
        ">= 2 cm | falls | min SM (cm) | lift-offs < 2 cm | mean speed (mm/s) | fit (s) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    if expert is not None:
        lines.append(_line("expert", "", "", expert))
    for label, points in curve["runs"].items():
        for point in sorted(points, key=int):
            for seed in sorted(points[point], key=int):
                lines.append(_line(label, point, seed, points[point][seed]))
    return "\n".join(lines)


def _line(label: str, point: Any, seed: Any, r: dict[str, Any]) -> str:
    def num(value: float | None, scale: float, digits: int) -> str:
        return "-" if value is None else f"{value * scale:.{digits}f}"

    return (
        f"| {label} | {point} | {seed} | {r['crossed']}/{r['courses']} | {r['clean']} "
        f"| {r['falls']} | {num(r['sm_min'], 100, 2)} | {r['low']} / {r['liftoffs']} "
        f"| {num(r['speed'], 1e3, 2)} | {num(r.get('fit_seconds'), 1, 0)} |"
    )


def _title(label: str) -> str:
    """A run label's learner in words: ``phase-h10`` -> ``phase student, chunks of 10``."""
    horizon = label.partition("-h")[2]
    return "phase student" + (f", chunks of {horizon}" if horizon else "")


def plot(curve: dict[str, Any], expert: dict[str, Any] | None, path: Path) -> Path:
    """Held-out courses crossed (all, and with every lift-off at SM >= 2 cm) against the
    episodes per tier: one dot per training seed, the mean as a line, per learner."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 3.4))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2, sharey=True)
    ticks = sorted({int(x) for points in curve["runs"].values() for x in points})
    for ax, key, title in zip(
        axes, ("crossed", "clean"), ("crossed", "crossed, every lift-off SM >= 2 cm"), strict=True
    ):
        for k, (label, points) in enumerate(curve["runs"].items()):
            xs = sorted(points, key=int)
            means = []
            for x in xs:
                runs = [points[x][seed] for seed in sorted(points[x], key=int)]
                ys = [r[key] for r in runs]
                # seeds side by side (and learners apart), so that equal counts stay visible
                spread = [
                    int(x) * (1 + 0.05 * (j - (len(ys) - 1) / 2) + 0.2 * k) for j in range(len(ys))
                ]
                ax.plot(spread, ys, "o", alpha=0.7, color=f"C{k}")
                means.append(sum(ys) / len(ys))
            ax.plot(
                [int(x) * (1 + 0.2 * k) for x in xs],
                means,
                "-",
                color=f"C{k}",
                marker="_",
                markersize=14,
                label=f"{_title(label)} (dots: seeds; line: mean)",
            )
        if expert is not None:
            ax.axhline(expert[key], color="k", ls="--", lw=1, label="expert")
        ax.set_xscale("log")
        ax.set_xticks(ticks, [str(t) for t in ticks])
        ax.minorticks_off()
        ax.set_xlabel("demonstrations per tier (expert + medium)")
        ax.set_title(title, fontsize=10)
        ax.set_ylim(-0.3, 7.3)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("held-out courses (of 7)")
    axes[0].legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--points", type=int, nargs="+", default=list(DEFAULT_POINTS))
    parser.add_argument("--seeds", type=int, nargs="+", default=list(DEFAULT_SEEDS))
    parser.add_argument("--horizon", type=int, default=1, help="action chunking (1: none)")
    parser.add_argument("--out", default="runs/imitation_curve")
    parser.add_argument("--expert", default=None, help="evaluation folder of the expert")
    parser.add_argument("--figure", default=None, help="PNG path (default OUT/curve.png)")
    parser.add_argument("--from-records", action="store_true", help="aggregate only")
    args = parser.parse_args(argv)
    try:
        blocks(args.points)
        if args.horizon < 1:
            raise ValueError(f"--horizon must be >= 1, got {args.horizon}")
    except ValueError as err:
        parser.error(str(err))
    out = Path(args.out)
    if not args.from_records:
        run(args)
    curve = aggregate(out)
    expert = None if args.expert is None else eval_stats(args.expert)
    (out / "curve.json").write_text(json.dumps({**curve, "expert": expert}, indent=1))
    table = markdown(curve, expert)
    (out / "curve.md").write_text(table + "\n")
    print(table)
    figure = plot(curve, expert, Path(args.figure) if args.figure else out / "curve.png")
    print(f"figure: {figure}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
