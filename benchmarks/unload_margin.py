"""Benchmark: the stability margin through Move CoG and Unload, read from the sensors (issue 25).

    python benchmarks/unload_margin.py [--param KEY=VALUE ...] [--out docs/img/unload_margin.png]

Walks the crossing frontier's sparse 8-15 mm blocks of terrain seed 9006 (with the reset seed
the frontier gave that episode, ``--first-seed 9000 --seeds 50 --rows mixed,sparse``) with the
expert (defaults, or ``--param`` overrides of :class:`policies.crawl.params.GaitParams`) and
plots, around the lift-off with the least true margin, the margin read from the encoders and
the IMU (:func:`policies.crawl.margin_gate.sensed_margin`) for that leg at every control step,
with the controller's phase, the leg's ground force and the true margin at the lift-off. Prints
the margin at Move CoG's end, its least value in Unload, and the lift-off's true margin and time
before Unload's end. About 10 s of wall time. docs/thesis-notes.md ("The lift-off margin from
the sensors") reads the figure.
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
from policies.crawl import margin_gate
from policies.crawl.fsm import Phase
from policies.harness import run_episode

BLOCKS = {"kind": "tiles", "seed": 9006, "min_height": 0.008, "max_height": 0.015, "coverage": 0.25}
RESET = 3559447434  # the frontier's reset seed of sparse_8_15mm_s9006 (first seed 9000, 50 seeds)
GOAL = 0.95  # m of trunk travel, the course's goal
WINDOW = 60  # control steps (1.2 s) before the lift-off that are plotted


def walk(**params: Any) -> dict[str, Any]:
    """The walk with ``CrawlPolicy(**params)`` and, around its lift-off of least true margin:
    time (s), phase, sensed margin of that leg (m), its ground force (N), the lift-off's time
    (s), leg and true margin (m), the sensed margin at Move CoG's end and its least in Unload
    (m), and how long before Unload's end the foot left (s; 0 if it left at the end)."""
    env = gym.make("BertCrawl-v0", terrain=BLOCKS, time_limit=420.0)
    traj = run_episode(
        env, CrawlPolicy(**params), seed=RESET, until=lambda i: i["trunk_position"][0] >= GOAL
    )
    env.close()
    worst = min(traj.liftoffs, key=lambda lo: lo["margin"])
    leg, end = worst["leg"], int(np.searchsorted(traj.time, worst["time"]))
    start = max(0, end - WINDOW)
    while start > 0 and not (traj.phase[start:end] == Phase.MOVE_COG).any():  # a long Unload
        start = max(0, start - WINDOW)
    rows = slice(start, min(len(traj.time), end + 10))
    sensed = np.array(
        [
            margin_gate.sensed_margin(traj.joint_angles[k], traj.task[k, 2], traj.task[k, 3], leg)
            for k in range(rows.start, rows.stop)
        ]
    )
    phase = traj.phase[rows]
    unload = np.flatnonzero(phase == Phase.UNLOAD)
    move = np.flatnonzero(phase == Phase.MOVE_COG)
    unload_end = rows.start + unload[-1] if len(unload) else end
    return {
        "time": traj.time[rows],
        "phase": phase,
        "sensed": sensed,
        "force": traj.contact_forces[rows, leg],
        "liftoff_time": worst["time"],
        "leg": leg,
        "margin": worst["margin"],
        "at_move_end": float(sensed[move[move < unload[0]][-1]]) if len(unload) else np.nan,
        "least_in_unload": float(sensed[unload].min()) if len(unload) else np.nan,
        "early": max(0.0, float(traj.time[unload_end] - worst["time"])),
    }


def plot(w: dict[str, Any], out: Path) -> None:
    """Sensed margin and the leg's ground force around the lift-off of ``w``."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    t = w["time"]
    for phase, colour, name in (
        (Phase.MOVE_COG, "tab:green", "Move CoG"),
        (Phase.UNLOAD, "tab:orange", "Unload"),
    ):
        on = w["phase"] == phase
        top.fill_between(
            t,
            0,
            1,
            where=on,
            transform=top.get_xaxis_transform(),
            color=colour,
            alpha=0.15,
            label=name,
        )
    top.plot(t, 100 * w["sensed"], lw=1.2, color="k", label="SM from encoders + IMU")
    top.plot(
        [w["liftoff_time"]], [100 * w["margin"]], "o", color="tab:red", label="true SM at lift-off"
    )
    top.axhline(2.5, color="k", ls="--", lw=0.8)
    top.set_ylabel("SM of the three other feet [cm]")
    top.set_ylim(0.0, 4.0)
    top.legend(loc="lower left", fontsize=8)
    bottom.plot(t, w["force"], lw=1.0)
    bottom.axvline(w["liftoff_time"], color="tab:red", lw=0.8)
    bottom.set_ylabel(f"leg {w['leg']} ground force [N]")
    bottom.set_xlabel("time [s]")
    fig.suptitle("sparse 8-15 mm blocks, seed 9006: the margin through Move CoG and Unload")
    walk_cli.save(fig, out)


def main(argv: list[str] | None = None) -> int:
    params, out = walk_cli.parse(__doc__.split("\n")[0], "runs/unload_margin.png", argv)
    w = walk(**params)
    print(
        f"least lift-off: leg {w['leg']} at t {w['liftoff_time']:.2f} s, true SM "
        f"{100 * w['margin']:.2f} cm, {w['early']:.2f} s before Unload's end"
    )
    print(
        f"sensed SM at Move CoG's end {100 * w['at_move_end']:.2f} cm, "
        f"least in Unload {100 * w['least_in_unload']:.2f} cm"
    )
    plot(w, out)
    print(f"figure: {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
