"""Issue 12's comparison of learners on the held-out crossing courses: a markdown table and a
figure of learning curves, from the output folders of ``bert-crawl evaluate`` and of training.

    python benchmarks/compare_learners.py \\
        --row "expert=runs/cmp/eval_expert" --row "joint residual=runs/cmp/eval_joint" ... \\
        --curve "joint residual=runs/cmp/joint" --curve "from scratch=runs/cmp/scratch" \\
        --gait-curve "gait residual=runs/gait" --dagger "4 x 4=runs/cmp/dagger" \\
        --figure docs/img/crossing-comparison-curves.png

Each ``--row NAME=DIR`` is an evaluation folder (its ``summary.json``, as
:func:`policies.evaluation.report.build_summary` writes it). Per row the table gives the courses
crossed, the mean speed over the courses (m/s of trunk travel per episode, as ``bert-crawl
evaluate`` reports it, averaged over every episode that ran), the minimum and median *true*
stability margin (thesis Def. 4.3) over every lift-off of every episode (cm), how many
lift-offs were below 2 cm, and the falls. A second table says per course how each episode
ended (status, distance of the goal, time). ``--curve NAME=DIR`` draws a PPO run's distance per
episode against env steps from its ``monitor.csv``; ``--gait-curve`` the same for a gait-level
run (x axis: decisions, one per gait step); ``--dagger NAME=DIR`` the roll-out distance per
DAgger iteration from ``dagger.json``.

The rows of ``docs/residual-rl.md`` ("Results on the held-out crossing courses") were measured
at commit 04d5930 from a worktree of it (``git worktree add /work/cmp HEAD``, then the fixes
905f338 and adaeae1 to ``policies/learning`` cherry-picked; every command run as
``PYTHONPATH=/work/cmp python -m policies.cli ...`` there), one job at a time:

    train --algo ppo --residual --suite crossing --time-limit 120 --envs 1 \\
        --timesteps 2000000 --max-minutes 14 --eval-entries 0 --no-progress --out runs/cmp/joint005
    train --algo ppo --residual --suite crossing --time-limit 120 --envs 1 \\
        --timesteps 2000000 --max-minutes 14 --eval-entries 0 --residual-scale 0.15 \\
        --no-progress --out runs/cmp/joint     # evaluated: checkpoints/step_300000.zip
    train --algo ppo --no-residual --suite crossing --time-limit 120 --envs 1 \\
        --timesteps 2000000 --max-minutes 14 --eval-entries 0 --no-progress --out runs/cmp/scratch
    collect --suite crossing --episodes 7 --tier expert --workers 1 --no-progress \\
        --out runs/cmp/minari
    python benchmarks/compare_learners.py --fit-bc bert/crawl-crossing/expert-v0 \\
        --minari runs/cmp/minari --bc-out runs/cmp/bc/model    # BC, history 3 as DAgger's
    imitate --suite crossing --iterations 4 --episodes 4 --time-limit 120 --history 3 \\
        --out runs/cmp/dagger
    imitate --suite crossing --iterations 8 --episodes 4 --time-limit 120 --history 3 \\
        --decay 0.8 --out runs/cmp/dagger8
    evaluate --suite benchmarks/suites/heldout_crossing.json --policy P --out runs/cmp/eval_X \\
        --workers 1
      # P: expert, policies/pretrained/gait_residual_ppo.zip,
      #    runs/cmp/scratch/model.zip, runs/cmp/bc/model.zip, runs/cmp/dagger/model.zip,
      #    runs/cmp/joint005/model.zip, runs/cmp/joint/checkpoints/step_300000.zip,
      #    runs/cmp/dagger8/model.zip
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from bert_gym.wrappers import stack_history  # the ObservationHistory rows of an episode
from policies.evaluation.schema import FAILED_STATUSES  # left out of the means
from policies.learning.train import read_monitor

LOW_MARGIN = 0.02  # m: a lift-off below this counts as a low-margin lift-off


def load_summary(folder: str | Path) -> dict[str, Any]:
    """The ``summary.json`` of an evaluation folder."""
    path = Path(folder) / "summary.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: not an evaluation folder (no summary.json)")
    return json.loads(path.read_text())


def row_stats(summary: dict[str, Any]) -> dict[str, Any]:
    """One table row from a ``summary.json``: ``crossed``/``courses`` (episodes), ``speed``
    (m/s, mean over the episodes that ran; ``speed_crossed`` over those that crossed),
    ``sm_min``/``sm_median`` (m, over every lift-off), ``low`` (lift-offs below
    :data:`LOW_MARGIN`), ``liftoffs``, ``falls``, ``distance`` (m, mean) and
    ``courses_detail`` (per episode: terrain, status, distance, goal, sim time)."""
    episodes = sorted(summary["episodes"], key=lambda e: (e["terrain_index"], e["episode"]))
    ran = [e for e in episodes if e["status"] not in FAILED_STATUSES]
    margins = [float(m) for e in ran for m in e["margins"]]
    speeds = [e["speed"] for e in ran if e["speed"] is not None]
    crossed_speeds = [e["speed"] for e in ran if e["success"] and e["speed"] is not None]
    distances = [e["distance"] for e in ran if e["distance"] is not None]
    return {
        "crossed": sum(bool(e["success"]) for e in episodes),
        "courses": len(episodes),
        "speed": float(np.mean(speeds)) if speeds else None,
        "speed_crossed": float(np.mean(crossed_speeds)) if crossed_speeds else None,
        "distance": float(np.mean(distances)) if distances else None,
        "sm_min": min(margins) if margins else None,
        "sm_median": float(np.median(margins)) if margins else None,
        "low": sum(m < LOW_MARGIN for m in margins),
        "liftoffs": len(margins),
        "falls": sum(bool(e["fall"]) for e in episodes),
        "complete": bool(summary.get("complete", True)),
        "courses_detail": [
            {
                "terrain": e["terrain"],
                "status": e["status"],
                "distance": e["distance"],
                "goal": e["goal"],
                "sim_time": e["sim_time"],
                "error_name": e.get("error_name", ""),
            }
            for e in episodes
        ],
    }


def _num(value: float | None, scale: float, digits: int) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value * scale:.{digits}f}"


def markdown_table(rows: dict[str, dict[str, Any]], reference: str | None = None) -> str:
    """The comparison table (markdown) of :func:`row_stats` rows; speeds relative to row
    ``reference`` (default: the first)."""
    names = list(rows)
    ref = rows[reference or names[0]]["speed"] if names else None
    lines = [
        "| policy | crossed | mean speed (mm/s) | speed on the courses crossed (mm/s) "
        "| min SM (cm) | median SM (cm) | lift-offs < 2 cm | falls |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, r in rows.items():
        speed = _num(r["speed"], 1e3, 2)
        if ref and r["speed"] is not None and name != (reference or names[0]):
            speed += f" ({r['speed'] / ref:.2f}×)"
        lines.append(
            f"| {name} | {r['crossed']}/{r['courses']} | {speed} "
            f"| {_num(r['speed_crossed'], 1e3, 2)} | {_num(r['sm_min'], 100, 2)} "
            f"| {_num(r['sm_median'], 100, 2)} | {r['low']} / {r['liftoffs']} | {r['falls']} |"
        )
    return "\n".join(lines)


def _cell(c: dict[str, Any]) -> str:
    dist, goal, t = c["distance"], c["goal"], c["sim_time"]
    where = f"{_num(dist, 1, 2)}/{_num(goal, 1, 2)} m"
    if c["status"] == "success":
        return f"✓ {_num(t, 1, 0)} s"
    if c["status"] == "stop":
        return f"stop ({c['error_name']}) {where}"
    return f"{c['status']} {where}, {_num(t, 1, 0)} s"


def course_table(rows: dict[str, dict[str, Any]]) -> str:
    """Per course (columns) and policy (rows): ``✓ time`` for a crossing, else how the episode
    ended and where (trunk travel / crossing goal, m)."""
    courses: list[str] = []
    for r in rows.values():
        for c in r["courses_detail"]:
            if c["terrain"] not in courses:
                courses.append(c["terrain"])
    short = [c.removeprefix("heldout_") for c in courses]
    lines = ["| policy | " + " | ".join(short) + " |", "|---" * (len(courses) + 1) + "|"]
    for name, r in rows.items():
        by = {c["terrain"]: _cell(c) for c in r["courses_detail"]}
        lines.append(f"| {name} | " + " | ".join(by.get(c, "-") for c in courses) + " |")
    return "\n".join(lines)


def _smooth(x: np.ndarray, window: int) -> np.ndarray:
    if len(x) < window:
        return x
    return np.convolve(x, np.ones(window) / window, mode="valid")


def _distance_curves(ax: Any, runs: dict[str, str | Path], window: int) -> None:
    """Each run's distance per episode (points) and its moving mean over ``window`` episodes."""
    for name, run in runs.items():
        m = read_monitor(run)
        (line,) = ax.plot(m["steps"], m["distance"], "o", ms=3, alpha=0.35)
        sm = _smooth(m["distance"], window)
        ax.plot(m["steps"][len(m["steps"]) - len(sm) :], sm, color=line.get_color(), label=name)


def plot_comparison(
    path: str | Path,
    curves: dict[str, str | Path],
    gait_curves: dict[str, str | Path] | None = None,
    dagger: dict[str, str | Path] | None = None,
    rows: dict[str, dict[str, Any]] | None = None,
    window: int = 5,
) -> Path:
    """The figure: PPO distance per episode against env steps (``curves``), the gait-level
    run against decisions (``gait_curves``), DAgger's roll-out distance per iteration
    (``dagger``: name -> output folder), and per row the held-out courses crossed and the
    speed (``rows``)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    panels = [bool(curves), bool(gait_curves), bool(dagger), bool(rows)]
    n = sum(panels)
    if n == 0:
        raise ValueError("nothing to plot")
    cols = 2 if n > 1 else 1
    nrows = math.ceil(n / cols)
    fig = Figure(figsize=(6 * cols, 3.8 * nrows))
    FigureCanvasAgg(fig)
    axes = iter(fig.add_subplot(nrows, cols, i + 1) for i in range(n))
    if curves:
        ax = next(axes)
        _distance_curves(ax, curves, window)
        ax.xaxis.set_major_formatter(lambda v, _: f"{v / 1e3:.0f}k")
        ax.set(
            xlabel="env steps (50 Hz ticks)",
            ylabel="distance per 120 s episode (m)",
            title=f"PPO on the crossing suite (mean over {window} episodes)",
        )
        ax.legend()
        ax.grid(alpha=0.3)
    if gait_curves:
        ax = next(axes)
        _distance_curves(ax, gait_curves, window)
        ax.set(
            xlabel="decisions (one per gait step)",
            ylabel="distance per 120 s episode (m)",
            title="gait-level residual (shipped run)",
        )
        ax.legend()
        ax.grid(alpha=0.3)
    if dagger:
        ax = next(axes)
        longest: list[int] = []
        for name, folder in dagger.items():
            stats = json.loads((Path(folder) / "dagger.json").read_text())
            it = [s["iteration"] for s in stats]
            longest = max(longest, it, key=len)
            ax.plot(it, [s["distance"] for s in stats], "o-", label=name)
            for s in stats:
                ax.annotate(
                    f"β {s['beta']:.2f}\n{s['falls']} falls"
                    if s["falls"]
                    else f"β {s['beta']:.2f}",
                    (s["iteration"], s["distance"]),
                    textcoords="offset points",
                    xytext=(0, 6),
                    ha="center",
                    fontsize=6,
                )
        ax.set(
            xlabel="DAgger iteration (0: BC on expert roll-outs)",
            ylabel="mean mixture roll-out distance (m, 120 s)",
            title="DAgger on the crossing suite",
            xticks=longest,
        )
        ax.legend(fontsize=8)
        lo, hi = ax.get_ylim()
        ax.set_ylim(lo, hi + 0.25 * (hi - lo))
        ax.grid(alpha=0.3)
    if rows:
        ax = next(axes)
        names = list(rows)
        x = np.arange(len(names))
        crossed = [r["crossed"] for r in rows.values()]
        total = max(r["courses"] for r in rows.values())
        ax.bar(x - 0.2, crossed, 0.4, label="courses crossed", color="tab:green")
        for xi, c in zip(x, crossed, strict=True):
            ax.annotate(f"{c}/{total}", (xi - 0.2, c), ha="center", va="bottom", fontsize=8)
        ax.set_ylabel("held-out courses crossed")
        ax.set_ylim(0, 1.35 * total)
        ax2 = ax.twinx()
        speed = [1e3 * r["speed"] if r["speed"] is not None else 0.0 for r in rows.values()]
        ax2.bar(x + 0.2, speed, 0.4, label="mean speed (mm/s)", color="tab:blue", alpha=0.8)
        ax2.set_ylabel("mean speed (mm/s)")
        lo = min(0.0, *speed)
        ax2.set_ylim(1.35 * lo, 1.35 * max(1e-3, *speed))
        ax.set_ylim(1.35 * total * lo / (1.35 * max(1e-3, *speed)) if lo < 0 else 0, 1.35 * total)
        ax2.axhline(0, color="k", lw=0.5)
        ax.set_xticks(x, names, rotation=20, ha="right", fontsize=8)
        ax.set_title("held-out crossing courses (420 s each)")
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, fontsize=8, loc="upper center", ncol=2)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    return path


def fit_bc_history(
    dataset_id: str,
    minari_root: str | Path | None,
    out: str | Path,
    history: int = 3,
    seed: int = 0,
    **overrides: Any,
) -> Path:
    """Behavioural cloning on Minari dataset ``dataset_id`` with the learner seeing the last
    ``history`` observations, newest first, the episode's first repeated (as
    :class:`bert_gym.wrappers.ObservationHistory` and DAgger feed it); saved with
    :func:`policies.learning.bc.save_bc` at ``out`` (``out.zip`` + sidecar)."""
    import os

    if minari_root is not None:
        os.environ["MINARI_DATASETS_PATH"] = str(Path(minari_root).resolve())
    import minari

    from policies.learning import bc

    dataset = minari.load_dataset(dataset_id)
    xs, ys = [], []
    for episode in dataset.iterate_episodes():
        obs = np.asarray(episode.observations[:-1], dtype=np.float32)
        xs.append(stack_history(obs, history))
        ys.append(np.asarray(episode.actions, dtype=np.float32))
    meta = dict(dataset.storage.metadata["bert_gym"])
    time_limit = float(meta.get("env_kwargs", {}).get("time_limit", 120.0))
    model = bc.fit_bc(
        np.concatenate(xs),
        np.concatenate(ys),
        seed=seed,
        time_limit=time_limit,
        history=history,
        **overrides,
    )
    return bc.save_bc(model, out)


def _pairs(values: list[str] | None, option: str) -> dict[str, str]:
    out: dict[str, str] = {}
    for v in values or []:
        name, sep, folder = v.partition("=")
        if not sep or not name or not folder:
            raise SystemExit(f"{option} wants NAME=FOLDER, got {v!r}")
        out[name] = folder
    return out


def main(argv: list[str] | None = None) -> int:
    """Print the tables (and draw the figure) for the ``--row`` evaluation folders."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--row", action="append", help="NAME=evaluation folder (summary.json)")
    p.add_argument("--curve", action="append", help="NAME=PPO run folder (monitor.csv)")
    p.add_argument("--gait-curve", action="append", help="NAME=gait-level run folder")
    p.add_argument("--dagger", action="append", help="NAME=DAgger output folder (dagger.json)")
    p.add_argument("--figure", help="PNG to draw")
    p.add_argument("--json", help="write the rows as JSON here")
    p.add_argument("--fit-bc", metavar="DATASET_ID", help="fit BC (history 3) on this dataset")
    p.add_argument("--minari", help="Minari root of --fit-bc's dataset")
    p.add_argument("--bc-out", default="runs/cmp/bc/model", help="--fit-bc's model path")
    args = p.parse_args(argv)
    if args.fit_bc:
        print(f"BC model: {fit_bc_history(args.fit_bc, args.minari, args.bc_out)}")
    rows = {name: row_stats(load_summary(d)) for name, d in _pairs(args.row, "--row").items()}
    if rows:
        print(markdown_table(rows))
        print()
        print(course_table(rows))
        incomplete = [n for n, r in rows.items() if not r["complete"]]
        if incomplete:
            print(f"\nincomplete evaluations: {', '.join(incomplete)}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    if args.figure:
        path = plot_comparison(
            args.figure,
            _pairs(args.curve, "--curve"),
            _pairs(args.gait_curve, "--gait-curve"),
            _pairs(args.dagger, "--dagger"),
            rows,
        )
        print(f"\nfigure: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
