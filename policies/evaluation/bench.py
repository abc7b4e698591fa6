"""``bert-crawl bench``: how fast the environment, the expert and terrain regeneration are,
measured side by side in one run, with Gymnasium's Ant-v5 as the reference for env overhead.

    bert-crawl bench            # about 45 s
    bert-crawl bench --quick    # a few seconds (smoke test; numbers are noisy)

Measured (each as the best of ``--rounds`` interleaved rounds, which filters out the other
processes of a shared machine):

* raw ``mj_step``: MuJoCo alone on BertCrawl-v0's model and a second ``MjData``, ``frame_skip``
  substeps per control step, replaying the servo commands of a recorded expert walk
  (``--steps`` control steps from ``reset(seed=0)`` on flat ground);
* env steps/s: ``env.step`` of ``gym.make("BertCrawl-v0")`` replaying the same commands, and the
  env overhead = time of an env step / time of its ``frame_skip`` raw substeps;
* expert in the loop: ``CrawlPolicy.predict`` + ``env.step``, the expert's share of that time and
  its tick cost as a fraction of one env step (:data:`MAX_EXPERT_TICK_FRACTION` is the budget);
* real-time factor: simulated time / wall time with the expert in the loop;
* terrain regeneration + reset: ``env.reset(seed=i)`` with a new ``tiles`` map each time;
* Ant-v5: ``gym.make("Ant-v5")`` steps/s against raw ``mj_step`` at its frame skip (5).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

DEFAULT_STEPS = 1500  # control steps (30 s simulated) of the recorded expert walk
QUICK_STEPS = 100  # with --quick
DEFAULT_ROUNDS = 3  # interleaved rounds; the best is reported
DEFAULT_SECONDS = 1.0  # s of wall time per round for the Ant-v5 and reset measurements
QUICK_SECONDS = 0.2  # with --quick
MAX_EXPERT_TICK_FRACTION = 0.25  # expert tick / env step time the controller must stay under
RESET_TERRAIN = "tiles"  # terrain kind regenerated at every reset of the reset benchmark


def _timed(fn: Callable[[], Any], seconds: float) -> float:
    """Mean wall time of one ``fn()`` call (s), calling it for about ``seconds``."""
    fn()  # warm-up
    n, start = 0, time.perf_counter()
    while True:
        fn()
        n += 1
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return elapsed / n


class _Bert:
    """BertCrawl-v0 and its raw MuJoCo twin replaying one recorded expert walk, and the expert
    in the loop on the same walk, so that all three measure the same physics."""

    def __init__(self, n_steps: int) -> None:
        import gymnasium as gym
        import mujoco

        import bert_gym  # noqa: F401
        from policies import CrawlPolicy

        self.mujoco = mujoco
        self.policy = CrawlPolicy()
        self.env = gym.make("BertCrawl-v0", time_limit=1e6)
        obs, _ = self.env.reset(seed=0)
        u = self.env.unwrapped
        self.frame_skip = u.frame_skip
        self.dt = u.dt
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        self.state_spec = spec
        self.initial = np.empty(mujoco.mj_stateSize(u.model, spec))
        mujoco.mj_getState(u.model, u.data, self.initial, spec)
        self.actuators = u._actuator_ids
        self.actions = []
        state = None
        for _ in range(n_steps):  # the walk that every measurement replays
            action, state = self.policy.predict(obs, state=state, deterministic=True)
            self.actions.append(action)
            obs, *_ = self.env.step(action)
        self.raw_model = u.model
        self.raw_data = mujoco.MjData(u.model)
        self.reset_env = gym.make("BertCrawl-v0", terrain=RESET_TERRAIN)
        self.reset_seed = 0

    def raw_pass(self) -> float:
        """Wall time per step of ``frame_skip`` raw substeps with the recorded commands, s."""
        m, d = self.raw_model, self.raw_data
        self.mujoco.mj_setState(m, d, self.initial, self.state_spec)
        start = time.perf_counter()
        for action in self.actions:
            d.ctrl[self.actuators] = action
            self.mujoco.mj_step(m, d, nstep=self.frame_skip)
        return (time.perf_counter() - start) / len(self.actions)

    def env_pass(self) -> float:
        """Wall time per ``env.step`` replaying the recorded commands, s."""
        self.env.reset(seed=0)
        start = time.perf_counter()
        for action in self.actions:
            self.env.step(action)
        return (time.perf_counter() - start) / len(self.actions)

    def expert_pass(self) -> tuple[float, float]:
        """Wall time per step of expert + ``env.step``, and of the expert's tick alone, s."""
        obs, _ = self.env.reset(seed=0)
        state = None
        tick = 0.0
        start = time.perf_counter()
        for _ in self.actions:
            t = time.perf_counter()
            action, state = self.policy.predict(obs, state=state, deterministic=True)
            tick += time.perf_counter() - t
            obs, *_ = self.env.step(action)
        n = len(self.actions)
        return (time.perf_counter() - start) / n, tick / n

    def reset(self) -> None:
        self.reset_seed += 1
        self.reset_env.reset(seed=self.reset_seed)

    def close(self) -> None:
        self.env.close()
        self.reset_env.close()


class _Ant:
    """Gymnasium's Ant-v5 with zero actions and its raw MuJoCo twin."""

    def __init__(self) -> None:
        import gymnasium as gym
        import mujoco

        self.mujoco = mujoco
        self.env = gym.make("Ant-v5")
        self.env.reset(seed=0)
        u = self.env.unwrapped
        self.frame_skip = u.frame_skip
        self.action = np.zeros(self.env.action_space.shape)
        self.raw_model = u.model
        self.raw_data = mujoco.MjData(u.model)
        self.raw_data.qpos[:] = u.data.qpos

    def raw(self) -> None:
        self.mujoco.mj_step(self.raw_model, self.raw_data, nstep=self.frame_skip)

    def step(self) -> None:
        _, _, terminated, truncated, _ = self.env.step(self.action)
        if terminated or truncated:
            self.env.reset()

    def close(self) -> None:
        self.env.close()


def measure(
    steps: int = DEFAULT_STEPS, rounds: int = DEFAULT_ROUNDS, seconds: float = DEFAULT_SECONDS
) -> dict[str, float]:
    """Run the benchmarks: the expert walk of ``steps`` control steps replayed ``rounds`` times
    by each Bert measurement, ``seconds`` per round for Ant-v5 and the resets. Times in s per
    call (best of the rounds), rates per s."""
    bert, ant = _Bert(steps), _Ant()
    best: dict[str, float] = {}
    shares = []
    try:
        for _ in range(rounds):
            expert_step, expert_tick = bert.expert_pass()
            times = {
                "raw": bert.raw_pass(),
                "step": bert.env_pass(),
                "expert_step": expert_step,
                "expert_tick": expert_tick,
                "ant_raw": _timed(ant.raw, seconds),
                "ant_step": _timed(ant.step, seconds),
                "reset": _timed(bert.reset, seconds),
            }
            shares.append(expert_tick / expert_step)
            for key, value in times.items():
                best[key] = min(best.get(key, np.inf), value)
    finally:
        bert.close()
        ant.close()
    return {
        "steps": steps,
        "rounds": rounds,
        "frame_skip": bert.frame_skip,
        "dt": bert.dt,
        "raw_steps_per_s": 1.0 / best["raw"],
        "env_steps_per_s": 1.0 / best["step"],
        "env_overhead": best["step"] / best["raw"],
        "expert_steps_per_s": 1.0 / best["expert_step"],
        "expert_share": float(np.median(shares)),
        "expert_tick_fraction": best["expert_tick"] / best["step"],
        "expert_tick": best["expert_tick"],
        "real_time_factor": bert.dt / best["expert_step"],
        "reset_time": best["reset"],
        "ant_frame_skip": ant.frame_skip,
        "ant_raw_steps_per_s": 1.0 / best["ant_raw"],
        "ant_env_steps_per_s": 1.0 / best["ant_step"],
        "ant_env_overhead": best["ant_step"] / best["ant_raw"],
    }


def format_results(r: dict[str, float]) -> str:
    """The benchmark's lines, as printed by ``bert-crawl bench``."""
    ok = "ok" if r["expert_tick_fraction"] <= MAX_EXPERT_TICK_FRACTION else "OVER BUDGET"
    fs, afs = int(r["frame_skip"]), int(r["ant_frame_skip"])
    return "\n".join(
        [
            f"BertCrawl-v0: frame_skip {fs}, dt {r['dt'] * 1e3:.1f} ms, an expert walk of "
            f"{int(r['steps'])} steps replayed, best of {int(r['rounds'])} rounds",
            f"  raw mj_step x{fs}          {r['raw_steps_per_s']:10,.0f} steps/s",
            f"  env steps/s               {r['env_steps_per_s']:10,.0f} steps/s",
            f"  env overhead              {r['env_overhead']:10.2f} x raw mj_step",
            f"  expert-in-the-loop        {r['expert_steps_per_s']:10,.0f} steps/s",
            f"  expert share of the loop  {r['expert_share'] * 100:10.1f} %",
            f"  expert tick               {r['expert_tick'] * 1e3:10.3f} ms = "
            f"{r['expert_tick_fraction']:.3f} env steps (budget "
            f"{MAX_EXPERT_TICK_FRACTION:g}: {ok})",
            f"  real-time factor          {r['real_time_factor']:10.1f} (expert in the loop)",
            f"  terrain regen + reset     {r['reset_time'] * 1e3:10.2f} ms ({RESET_TERRAIN})",
            f"Ant-v5 (reference): frame_skip {afs}",
            f"  raw mj_step x{afs}           {r['ant_raw_steps_per_s']:10,.0f} steps/s",
            f"  env steps/s               {r['ant_env_steps_per_s']:10,.0f} steps/s",
            f"  env overhead              {r['ant_env_overhead']:10.2f} x raw mj_step",
        ]
    )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``bert-crawl bench``."""
    parser.add_argument(
        "--quick", action="store_true", help="a few seconds in all (noisy; for tests)"
    )
    parser.add_argument(
        "--steps",
        type=int,
        default=None,
        help=f"control steps of the replayed expert walk (default {DEFAULT_STEPS})",
    )
    parser.add_argument(
        "--rounds", type=int, default=None, help=f"rounds, best reported ({DEFAULT_ROUNDS})"
    )


def run(args: argparse.Namespace) -> int:
    """``bert-crawl bench``: print the measurements; 2 on bad input."""
    steps = args.steps if args.steps is not None else (QUICK_STEPS if args.quick else DEFAULT_STEPS)
    rounds = args.rounds if args.rounds is not None else (1 if args.quick else DEFAULT_ROUNDS)
    seconds = QUICK_SECONDS if args.quick else DEFAULT_SECONDS
    for name, value in (("--steps", steps), ("--rounds", rounds)):
        if value < 1:
            print(f"bert-crawl bench: error: {name} must be >= 1, got {value}", file=sys.stderr)
            return 2
    print(format_results(measure(steps, rounds, seconds)))
    return 0
