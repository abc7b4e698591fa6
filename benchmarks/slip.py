"""Benchmark: what a stance foot's slip costs the next lift-off (issue 25, goals 1 and 5).

    python benchmarks/slip.py [--param KEY=VALUE ...] [--out docs/img/slip_roll.png]

Walks the crossing frontier's 5-20 mm tiles of terrain seed 9024 (with the reset seed the
frontier gave that episode, first seed 9020) with the expert on the thesis' map
(:data:`THESIS_MAP`: ``slide_threshold=0``, the slid foot is not re-anchored, so that the walk
shows the slide's cost; ``--param slide_threshold=0.003`` is the default expert, which
re-anchors it, :mod:`policies.crawl.slide`), or other ``--param`` overrides of
:class:`policies.crawl.params.GaitParams`, up to 0.8 m of trunk travel, and
plots the trunk's roll and pitch errors against the plan (IMU - planned, deg) and every
lift-off's true stability margin (cm) over time. Prints the least margin and, for each
lift-off below 2.5 cm, its roll and pitch errors at lift-off. About 10 s of wall time.
docs/thesis-notes.md ("What a slide costs") reads the figure.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import walk_cli

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
from policies import CrawlPolicy
from policies.harness import run_episode

TILES = {"kind": "tiles", "seed": 9024, "min_height": 0.005, "max_height": 0.02}
RESET = 4092888920  # the frontier's reset seed of mixed_5_20mm_s9024 (first seed 9020)
UNTIL = 0.8  # m of trunk travel
BAR = 0.025  # m, goal 1's lift-off margin
THESIS_MAP = {"slide_threshold": 0.0}  # the map held from Next leg to Next leg (§4.4.2)


def walk(**params: Any) -> dict[str, Any]:
    """One walk of the tiles with ``CrawlPolicy(**THESIS_MAP, **params)`` (``params`` win):
    time (s), roll and pitch errors against the plan (rad), lift-off times (s) and true
    margins (m)."""
    env = gym.make("BertCrawl-v0", terrain=TILES, time_limit=420.0)
    policy = CrawlPolicy(**{**THESIS_MAP, **params})
    traj = run_episode(env, policy, seed=RESET, until=lambda i: i["trunk_position"][0] >= UNTIL)
    env.close()
    return {
        "time": traj.time,
        "roll_error": traj.task[:, 2] - traj.task_des[:, 2],
        "pitch_error": traj.task[:, 3] - traj.task_des[:, 3],
        "liftoff_time": np.array([lo["time"] for lo in traj.liftoffs]),
        "margins": traj.margins,
    }


def plot(w: dict[str, Any], out: Path) -> None:
    """Attitude errors and lift-off margins of the walk ``w``, one above the other."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    top.plot(w["time"], np.degrees(w["roll_error"]), lw=0.8, label="roll")
    top.plot(w["time"], np.degrees(w["pitch_error"]), lw=0.8, label="pitch")
    top.set_ylabel("IMU - planned [deg]")
    top.legend(loc="upper left")
    weak = w["margins"] < BAR
    bottom.plot(w["liftoff_time"][~weak], 100 * w["margins"][~weak], "o", ms=3, color="tab:blue")
    bottom.plot(w["liftoff_time"][weak], 100 * w["margins"][weak], "o", ms=5, color="tab:red")
    bottom.axhline(100 * BAR, color="k", ls="--", lw=0.8)
    bottom.set_ylabel("true SM at lift-off [cm]")
    bottom.set_xlabel("time [s]")
    fig.suptitle("5-20 mm tiles, seed 9024: Fr slides off a tile edge in Move CoG (119.56 s)")
    walk_cli.save(fig, out)


def main(argv: list[str] | None = None) -> int:
    params, out = walk_cli.parse(__doc__.split("\n")[0], "runs/slip_roll.png", argv)
    w = walk(**params)
    m = w["margins"]
    weak = int((m < BAR).sum())
    print(f"{len(m)} lift-offs, least SM {100 * m.min():.2f} cm, {weak} below 2.5 cm")
    for t, sm in zip(w["liftoff_time"], m, strict=True):
        if sm < BAR:
            i = int(np.searchsorted(w["time"], t)) - 1
            roll, pitch = np.degrees(w["roll_error"][i]), np.degrees(w["pitch_error"][i])
            print(f"  t {t:.2f} s: SM {100 * sm:.2f} cm, roll error {roll:.2f}, pitch {pitch:.2f}")
    plot(w, out)
    print(f"figure: {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
