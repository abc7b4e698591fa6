"""The README's figures: the expert crossing thesis courses, drawn like the thesis' Figs. 5.4-5.6.

    python -m policies.evaluation.figures [--out docs/img] [--seconds 420]

Runs the thesis controller over the ``thesis`` suite's flat course (Sim. 3), the unknown tiles of
Sim. 5 and the 8 % step up and down of Exp. 1, each until it is crossed
(:func:`policies.evaluation.courses.crossing_goal`, the rear feet past the last obstacle) or for
at most ``seconds``, and writes for each the trunk task coordinates, the joint and motor angles,
the true stability margin at every lift-off, and a frame rendered as the trunk passes the
course's end (the rear feet still on the obstacles).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import numpy as np

import terrains
from policies.crawl.policy import CrawlPolicy
from policies.evaluation import plots
from policies.evaluation.courses import TRUNK_START_X, crossing_goal
from policies.evaluation.episodes import stop_condition
from policies.evaluation.records import classify
from policies.harness import run_episode

CASES: dict[str, str] = {  # figure name: thesis suite entry
    "sim3_flat": "thesis_sim3_flat",
    "sim5_rough": "thesis_sim5_rough",
    "exp1_step": "thesis_exp1_step",
}


def make_figures(out: Path, seconds: float = 420.0, seed: int = 0) -> list[Path]:
    """Run every case until crossed (at most ``seconds`` of simulated time) and write its PNGs
    into ``out``."""
    import imageio.v3 as iio

    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for name, entry in CASES.items():
        spec = terrains.suite_entry(entry, "thesis")
        goal = crossing_goal(spec)
        on_course = terrains.course_end(spec) - TRUNK_START_X  # m of travel: trunk at the end
        env = gym.make(
            "BertCrawl-v0",
            terrain=spec,
            time_limit=seconds,
            render_mode="rgb_array",
            width=640,
            height=400,
        )
        policy = CrawlPolicy()
        crossed = stop_condition(policy, goal)
        frames: list[np.ndarray] = []

        def until(info: dict, crossed=crossed, frames=frames, env=env, at=on_course) -> bool:
            if not frames and info["distance"] >= at:
                frames.append(env.render())
            return crossed(info)

        traj = run_episode(env, policy, seed=seed, until=until)
        frame = frames[0] if frames else env.render()
        env.close()
        status, reason = classify(traj, goal)
        label = name.replace("_", " ")
        for kind, fn in (
            ("task", plots.plot_task_coordinates),
            ("joints", plots.plot_joint_angles),
            ("margins", plots.plot_margins),
        ):
            path = out / f"{name}_{kind}.png"
            fn(traj, path, title=f"{label}: {kind.replace('_', ' ')}")
            written.append(path)
        frame_path = out / f"{name}_frame.png"
        iio.imwrite(frame_path, frame)
        written.append(frame_path)
        print(
            f"{name} ({entry}): {status}, {reason}; {traj.distance:.3f} m in "
            f"{traj.sim_time:.0f} s, {len(traj.margins)} lift-offs, min SM "
            f"{100 * traj.margins.min():.2f} cm"
        )
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/img"), help="folder for PNGs")
    parser.add_argument(
        "--seconds", type=float, default=420.0, help="at most this simulated time per case"
    )
    parser.add_argument("--seed", type=int, default=0, help="episode seed")
    args = parser.parse_args(argv)
    for path in make_figures(args.out, args.seconds, args.seed):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
