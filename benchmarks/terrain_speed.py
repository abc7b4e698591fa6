"""Benchmark: terrain generation against BertCrawl-v0's reset, per terrain kind.

    python benchmarks/terrain_speed.py [--resets 300] [--width 160 --height 120]

Prints, measured in this one run, for each kind of ``terrains.KINDS`` at its default parameters:

* ``generate``: ``terrains.generate(kind, seed=i)`` alone;
* ``reset``: ``env.reset(seed=i)`` of an env built with ``terrain=kind`` (generation from the
  drawn seed, the heightfield write, the state reset and the first observation and info);
* ``reset+ctx``: the same with an open ``rgb_array`` render context, so that the heightfield's
  re-upload (``mjr_uploadHField``) is included; ``upload`` is the difference of the two;
* the ratios reset / generate and reset+ctx / generate.

Times are medians over ``--resets`` calls with a new seed each (so each reset draws a new map),
in ms; the columns and kinds are measured interleaved, seed by seed. The upload is timed as the
CPU sees it: MuJoCo builds the hfield's vertex data on the CPU and hands it to OpenGL, which may
finish the transfer to the GPU later.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering unless the user chose a backend

import gymnasium as gym

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
import terrains


def timed(call: Callable[..., object], *args: object, **kwargs: object) -> float:
    """Wall time of one ``call(*args, **kwargs)``, s."""
    t = time.perf_counter()
    call(*args, **kwargs)
    return time.perf_counter() - t


def measure(kinds: list[str], n: int, width: int, height: int) -> dict[str, dict[str, float]]:
    """Median ms of generation, reset, and reset with a render context, per kind.

    The three measurements (and the kinds) are interleaved seed by seed, so that a transient load
    on the machine (other processes) shifts all of them alike rather than one column.
    """
    plain = {k: gym.make("BertCrawl-v0", terrain=k) for k in kinds}
    shown = {
        k: gym.make("BertCrawl-v0", terrain=k, render_mode="rgb_array", width=width, height=height)
        for k in kinds
    }
    for k in kinds:  # warm up; open the render context: every later reset re-uploads
        terrains.generate(k, seed=0)
        plain[k].reset(seed=0)
        shown[k].reset(seed=0)
        shown[k].render()
        assert shown[k].unwrapped.mujoco_renderer._viewers, "no render context is open"
    times = {k: {"generate": [], "reset": [], "reset_ctx": []} for k in kinds}
    for seed in range(1, n + 1):  # a new seed each time, so every reset draws a new map
        for k in kinds:
            times[k]["generate"].append(timed(terrains.generate, k, seed=seed))
            times[k]["reset"].append(timed(plain[k].reset, seed=seed))
            times[k]["reset_ctx"].append(timed(shown[k].reset, seed=seed))
    for env in (*plain.values(), *shown.values()):
        env.close()
    return {
        k: {name: statistics.median(ts) * 1e3 for name, ts in by_name.items()}
        for k, by_name in times.items()
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--resets", type=int, default=300, help="timed calls per kind and mode")
    parser.add_argument("--width", type=int, default=160, help="render context width, pixels")
    parser.add_argument("--height", type=int, default=120, help="render context height, pixels")
    parser.add_argument("--kinds", nargs="+", default=list(terrains.KINDS), choices=terrains.KINDS)
    args = parser.parse_args()
    if args.resets < 1:
        parser.error("--resets must be >= 1")

    grid = f"{terrains.GRID_NX}x{terrains.GRID_NY} grid at {terrains.GRID_RESOLUTION * 100:g} cm"
    print(
        f"terrain kinds at default parameters, {grid}, median of {args.resets} calls, ms "
        f"(render context {args.width}x{args.height}, MUJOCO_GL={os.environ['MUJOCO_GL']})"
    )
    header = (
        f"{'kind':<8} {'generate':>9} {'reset':>9} {'reset+ctx':>10} {'upload':>8} "
        f"{'reset/gen':>10} {'ctx/gen':>8}"
    )
    print(header)
    print("-" * len(header))
    load = os.getloadavg()[0]
    results = measure(args.kinds, args.resets, args.width, args.height)
    for kind, r in results.items():
        print(
            f"{kind:<8} {r['generate']:9.3f} {r['reset']:9.3f} {r['reset_ctx']:10.3f} "
            f"{r['reset_ctx'] - r['reset']:8.3f} {r['reset'] / r['generate']:10.2f} "
            f"{r['reset_ctx'] / r['generate']:8.2f}"
        )
    print(f"load average (1 min) before / after: {load:.2f} / {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
