"""Benchmark: offline RL (TD3+BC, IQL) from the crossing demonstrations, on the held-out file.

    python benchmarks/offline_rl.py [--point 21] [--steps 50000] [--variants td3bc iql ...]
                                    [--out runs/offline_rl]
                                    [--figure docs/img/offline_rl.png]

Issue 23, item 1's offline-RL rows. The data are the phase student's (``imitation_curve.py``'s
blocks up to ``--point`` episodes per tier: at 21, the expert and medium tiers of the
``crossing`` suite's seeds 0-20, 453,720 transitions). Each variant (:data:`VARIANTS`) is fitted
by ``bert-crawl offline`` (history 3, fit seed 0) and evaluated on the held-out crossing file
(420 s, run seed 0, one worker), nothing of the expert inside. ``td3bc-alpha0`` is TD3+BC
without its Q term: behavioural cloning on the same network, inputs and data, the control that
tells what the RL terms add. Every step is its command-line tool in a subprocess and is skipped
if its output exists, so a run cut short goes on where it stopped.

Written to ``--out``: ``minari/``, ``collect.json``, ``<variant>/`` (``model.zip``,
``offline.json``, ``offline.png``, ``fit.log``, ``eval/``), ``offline_rl.md`` (:func:`markdown`)
and the figure (:func:`plot`: the mean Q of the data's actions and the critics' loss of every
variant against the gradient step).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any, Final

sys.path.insert(0, str(Path(__file__).resolve().parent))
import imitation_curve as curve  # the data's blocks, the tool runner, the held-out statistics

# variant -> its `bert-crawl offline` options beyond the data, history, steps and seed
VARIANTS: Final[dict[str, list[str]]] = {
    "td3bc": ["--algo", "td3bc"],
    "td3bc-ln": ["--algo", "td3bc", "--critic-layer-norm"],
    "td3bc-alpha0": ["--algo", "td3bc", "--alpha", "0"],
    "td3bc-gamma0.95": ["--algo", "td3bc", "--gamma", "0.95"],
    "iql": ["--algo", "iql"],
}
HISTORY: Final[int] = 3  # observations seen, newest first (BC's and DAgger's default)


def run(args: argparse.Namespace) -> None:
    """Collect, fit and evaluate whatever of ``args.variants`` is missing in ``args.out``."""
    from tqdm import tqdm

    out = Path(args.out).resolve()
    env = curve.tool_env(out)
    points = [p for p in (7, 21, 70) if p < args.point] + [args.point]
    curve.collect_blocks(out, points, env)
    for name in tqdm(args.variants, desc="fit + evaluate", unit="variant"):
        folder = out / name
        folder.mkdir(exist_ok=True)
        if not (folder / "model.zip").is_file():
            cmd = ["offline", *VARIANTS[name], "--history", str(HISTORY), "--seed", "0"]
            cmd += ["--steps", str(args.steps), "--out", str(folder)]
            cmd += ["--dataset", *curve.datasets_of(args.point, points)]
            curve._tool(cmd, folder / "fit.log", env)
        curve.evaluate_missing(folder, env)


def data_return(dataset_ids: list[str], gamma: float) -> float:
    """The mean over every recorded step of the datasets of its discounted return to the
    episode's end, ``sum_k gamma^k r_(t+k)``: what a critic of the data's own actions should
    find (a truncated episode's tail is left out, a few per cent at gamma 0.99)."""
    import minari
    import numpy as np

    total, count = 0.0, 0
    for dataset_id in dataset_ids:
        for ep in minari.load_dataset(dataset_id).iterate_episodes():
            acc, returns = 0.0, []
            for reward in np.asarray(ep.rewards, dtype=float)[::-1].tolist():
                acc = reward + gamma * acc
                returns.append(acc)
            total += sum(returns)
            count += len(returns)
    return total / max(count, 1)


def variant_stats(folder: Path) -> dict[str, Any]:
    """One variant's held-out figures (:func:`imitation_curve.eval_stats`), its fit's wall time
    (s), its final mean Q of the data's actions and its loss log."""
    record = json.loads((folder / "offline.json").read_text())
    stats = curve.eval_stats(folder / "eval")
    stats.pop("courses_detail", None)
    stats["fit_seconds"] = record["fit_seconds"]
    stats["q_final"] = record["log"]["q_mean"][-1]
    stats["samples"] = record["samples"]
    stats["gamma"] = record["settings"]["gamma"]
    stats["datasets"] = record["datasets"]
    stats["log"] = record["log"]
    return stats


def summarise(out: Path, variants: list[str]) -> dict[str, dict[str, Any]]:
    """:func:`variant_stats` of every variant of ``variants`` evaluated under ``out``."""
    done = [v for v in variants if (out / v / "eval" / "summary.json").is_file()]
    return {v: variant_stats(out / v) for v in done}


def markdown(rows: dict[str, dict[str, Any]]) -> str:
    """The comparison table: crossed, crossed with every lift-off at SM >= 2 cm, falls, least
    SM (cm), lift-offs below 2 cm, mean speed (mm/s), fit wall time (s), final mean Q; a
    variant whose evaluation has not run every course is marked incomplete."""

    def num(value: float | None, scale: float, digits: int) -> str:
        return "-" if value is None else f"{value * scale:.{digits}f}"

    lines = [
        "| variant | crossed | clean | falls | min SM (cm) | lift-offs < 2 cm | mean speed (mm/s) "
        "| fit (s) | final mean Q |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in rows.items():
        label = name if r["complete"] else f"{name} (incomplete)"
        lines.append(
            f"| {label} | {r['crossed']}/{r['courses']} | {r['clean']} | {r['falls']} "
            f"| {num(r['sm_min'], 100, 2)} | {r['low']} / {r['liftoffs']} "
            f"| {num(r['speed'], 1000, 2)} | {r['fit_seconds']:.0f} | {r['q_final']:.4g} |"
        )
    return "\n".join(lines)


def plot(
    rows: dict[str, dict[str, Any]], path: Path, returns: dict[float, float] | None = None
) -> Path:
    """Mean Q of the data's actions (symmetric log scale) and the critics' loss (log) of every
    variant against the gradient step, with the data's mean discounted return per discount
    ``returns`` (:func:`data_return`) as dashed lines (PNG)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 3.6))
    FigureCanvasAgg(fig)
    q_ax, loss_ax = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    for name, r in rows.items():
        log = r["log"]
        q_ax.plot(log["steps"], log["q_mean"], label=name)
        loss_ax.plot(log["steps"], log["critic_loss"], label=name)
    for gamma, value in sorted((returns or {}).items()):
        q_ax.axhline(value, color="0.4", ls="--", lw=0.8, label=f"data's return, gamma {gamma:g}")
    q_ax.set_yscale("symlog", linthresh=10.0)
    q_ax.set(xlabel="gradient step", ylabel="mean Q(s, a) of the data", title="critics' value")
    loss_ax.set_yscale("log")
    loss_ax.set(xlabel="gradient step", ylabel="critic loss (TD error^2)", title="critics' loss")
    q_ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    return path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--point", type=int, default=21, help="crossing episodes per tier")
    p.add_argument("--steps", type=int, default=50_000, help="gradient steps per fit")
    p.add_argument("--variants", nargs="+", choices=sorted(VARIANTS), default=list(VARIANTS))
    p.add_argument("--out", default="runs/offline_rl")
    p.add_argument("--figure", help="PNG to draw (default: <out>/offline_rl.png)")
    p.add_argument("--from-records", action="store_true", help="only summarise what is in --out")
    args = p.parse_args(argv)
    try:
        curve.blocks([args.point])
    except ValueError:
        p.error(f"--point must be an integer >= 1, got {args.point}")
    if args.steps < 1:
        p.error(f"--steps must be an integer >= 1, got {args.steps}")
    out = Path(args.out).resolve()
    if not args.from_records:
        run(args)
    rows = summarise(out, args.variants)
    if not rows:
        sys.stderr.write(f"no evaluated variant under {out}\n")
        return 1
    table = markdown(rows)
    (out / "offline_rl.md").write_text(table + "\n")
    print(table)
    returns = {}
    if (out / "minari").is_dir():
        os.environ["MINARI_DATASETS_PATH"] = str(out / "minari")
        for r in rows.values():
            if r["gamma"] not in returns:
                returns[r["gamma"]] = data_return(r["datasets"], r["gamma"])
                print(
                    f"data's mean discounted return at gamma {r['gamma']:g}: "
                    f"{returns[r['gamma']]:.1f}"
                )
    figure = plot(rows, Path(args.figure) if args.figure else out / "offline_rl.png", returns)
    print(f"\nfigure: {figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
