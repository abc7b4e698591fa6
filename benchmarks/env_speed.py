"""Benchmark: BertCrawl-v0 steps per second against raw ``mj_step`` at the same frame skip.

    python benchmarks/env_speed.py [--steps 3000] [--terrain tiles]

Prints, measured in this one run: raw MuJoCo substeps per second, the env's steps per second,
the env-overhead ratio (time of an env step / time of ``frame_skip`` raw substeps), the
real-time factor, and terrain generation + reset time.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import mujoco

import bert_gym  # noqa: F401


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--terrain", default="tiles")
    args = parser.parse_args()

    env = gym.make("BertCrawl-v0", terrain=args.terrain)
    u = env.unwrapped
    env.reset(seed=0)
    action = u._prev_action.copy()

    # raw mj_step on a copy of the same model and state, same number of substeps
    m, d = u.model, mujoco.MjData(u.model)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    n_raw = args.steps * u.frame_skip
    t = time.perf_counter()
    mujoco.mj_step(m, d, nstep=n_raw)
    raw = time.perf_counter() - t

    t = time.perf_counter()
    for _ in range(args.steps):
        env.step(action)
    stepped = time.perf_counter() - t

    n_resets = 200
    t = time.perf_counter()
    for i in range(n_resets):
        env.reset(seed=i)
    reset = (time.perf_counter() - t) / n_resets
    env.close()

    print(f"frame_skip {u.frame_skip}, dt {u.dt * 1e3:.1f} ms, terrain {args.terrain}")
    print(f"raw mj_step        {n_raw / raw:12,.0f} substeps/s  ({raw / n_raw * 1e6:.1f} us)")
    print(
        f"env.step           {args.steps / stepped:12,.0f} steps/s     "
        f"({stepped / args.steps * 1e3:.3f} ms)"
    )
    print(f"env overhead ratio {stepped / raw:12.3f}  (env step time / raw substeps time)")
    print(f"real-time factor   {args.steps * u.dt / stepped:12.1f}")
    print(f"terrain + reset    {reset * 1e3:12.2f} ms")
    print(f"raw substeps/env-step-equivalent: {n_raw / raw / u.frame_skip:,.0f} per s")


if __name__ == "__main__":
    main()
