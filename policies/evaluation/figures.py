"""The README's figures: the expert in BertCrawl-v0, drawn like the thesis' Figs. 5.4-5.6.

    python -m policies.evaluation.figures [--out docs/img] [--seconds 60]

Runs the thesis controller on flat ground (Sim. 3) and on the unknown tiles of Sim. 5, and
writes for each the trunk task coordinates, the joint and motor angles, the true stability
margin at every lift-off, and a rendered frame.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym

import terrains
from policies.evaluation import plots
from policies.harness import run_episode

CASES: dict[str, str | dict] = {
    "sim3_flat": "flat",
    "sim5_rough": "thesis_sim5_rough",
}


def make_figures(out: Path, seconds: float = 60.0, seed: int = 0) -> list[Path]:
    """Run every case for ``seconds`` of simulated time and write its PNGs into ``out``."""
    import imageio.v3 as iio

    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for name, terrain in CASES.items():
        spec = terrain if terrain == "flat" else terrains.suite_entry(str(terrain))
        env = gym.make(
            "BertCrawl-v0",
            terrain=spec,
            time_limit=seconds,
            render_mode="rgb_array",
            width=640,
            height=400,
        )
        traj = run_episode(env, seed=seed)
        frame = env.render()
        env.close()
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
            f"{name}: {traj.distance:.3f} m in {traj.sim_time:.0f} s, "
            f"{len(traj.margins)} lift-offs, min SM {100 * traj.margins.min():.2f} cm"
        )
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/img"), help="folder for PNGs")
    parser.add_argument("--seconds", type=float, default=60.0, help="simulated time per case")
    parser.add_argument("--seed", type=int, default=0, help="episode seed")
    args = parser.parse_args(argv)
    for path in make_figures(args.out, args.seconds, args.seed):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
