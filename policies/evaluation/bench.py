"""``bert-crawl bench``: how fast the environment, the expert and terrain regeneration are,
measured side by side in one run, with Gymnasium's Ant-v5 as the reference for env overhead.

    bert-crawl bench            # about 1.5 min
    bert-crawl bench --quick    # about 20 s (smoke test; numbers are noisy)

Measured (each as the best of ``--rounds`` interleaved rounds, which filters out the other
processes of a shared machine):

* raw ``mj_step``: MuJoCo alone on BertCrawl-v0's model and a second ``MjData``, ``frame_skip``
  substeps per control step, replaying the servo commands of a recorded expert walk
  (``--steps`` control steps from ``reset(seed=0)`` on the held-out rough tiles of the thesis
  suite, :data:`TERRAIN`); the collision and constraint-solver shares of ``mj_step`` from
  MuJoCo's own timers (``data.timer``);
* env steps/s: ``env.step`` of ``gym.make("BertCrawl-v0")`` replaying the same commands, and the
  env overhead = time of an env step / time of its ``frame_skip`` raw substeps;
* expert in the loop: ``CrawlPolicy.predict`` + ``env.step``, the expert's share of that time and
  its tick cost as a fraction of one env step (:data:`MAX_EXPERT_TICK_FRACTION` is the budget);
* real-time factor: simulated time / wall time, of the env alone and with the expert in the
  loop; the latter divided by Ant-v5's thousands of env steps per second in the same run (the
  machine-independent figure of merit);
* terrain regeneration + reset: ``env.reset(seed=i)`` with a new ``tiles`` map each time;
* the robot drawn at reset: the same resets with ``randomize="default"`` (a new robot written
  into the model each time), and both again on a fixed terrain (``fixed_terrain=True``), where
  the draw is what a reset costs besides the state; and the env step of a drawn robot against
  the nominal one's, standing (:class:`_Draws`), each as a ratio to its twin in the same run;
* Ant-v5: ``gym.make("Ant-v5")`` steps/s against raw ``mj_step`` at its frame skip (5);
* evaluation: ``bert-crawl evaluate``'s speed-up with 2 worker processes over 1 (smoke suite);
* training throughput: env steps/s of SB3's ``SubprocVecEnv`` of BertCrawl-v0 with random
  actions at 1, 2 and 4 envs (:data:`VEC_ENVS`).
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
WARMUP_SECONDS = 60.0  # s of simulated walking before the recorded walk: the front feet leave
# the level start pad (0.2 m ahead of them) after about 50 s at the expert's 4 mm/s
DEFAULT_ROUNDS = 3  # interleaved rounds; the best is reported
DEFAULT_SECONDS = 1.0  # s of wall time per round for the Ant-v5 and reset measurements
QUICK_SECONDS = 0.2  # with --quick
MAX_EXPERT_TICK_FRACTION = 0.25  # expert tick / env step time the controller must stay under
RESET_TERRAIN = "tiles"  # terrain kind regenerated at every reset of the reset benchmark
TERRAIN = "thesis_sim5_rough"  # held-out suite entry the expert walk is recorded on
VEC_ENVS = (1, 2, 4)  # SubprocVecEnv sizes of the training-throughput measurement
VEC_STEPS = 200  # vectorised steps per size (QUICK: 20)
EVAL_TIME_LIMIT = 60.0  # s simulated per evaluation episode, long against worker start-up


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
    in the loop on the same walk, so that all three measure the same physics. The expert first
    walks ``warmup`` s of simulated time unrecorded (off the level start pad onto the tiles);
    every measurement starts from the state it reached."""

    def __init__(self, n_steps: int, warmup: float) -> None:
        import copy

        import gymnasium as gym
        import mujoco

        import bert_gym  # noqa: F401
        import terrains
        from policies.crawl.policy import CrawlPolicy

        self.mujoco = mujoco
        policy = CrawlPolicy()
        self.env = gym.make("BertCrawl-v0", terrain=terrains.suite_entry(TERRAIN), time_limit=1e6)
        obs, _ = self.env.reset(seed=0)
        u = self.env.unwrapped
        self.frame_skip = u.frame_skip
        self.dt = u.dt
        state = None
        for _ in range(round(warmup / self.dt)):
            action, state = policy.predict(obs, state=state, deterministic=True)
            obs, *_ = self.env.step(action)
        spec = mujoco.mjtState.mjSTATE_INTEGRATION
        self.state_spec = spec
        self.initial = np.empty(mujoco.mj_stateSize(u.model, spec))
        mujoco.mj_getState(u.model, u.data, self.initial, spec)
        self.start = copy.deepcopy((policy, state, obs))  # the expert where the walk starts
        self.actuators = u._actuator_ids
        self.actions = []
        for _ in range(n_steps):  # the walk that every measurement replays
            action, state = policy.predict(obs, state=state, deterministic=True)
            self.actions.append(action)
            obs, *_ = self.env.step(action)
        self.raw_model = u.model
        self.raw_data = mujoco.MjData(u.model)
        self.reset_env = gym.make("BertCrawl-v0", terrain=RESET_TERRAIN)
        self.reset_seed = 0

    def _restart(self) -> None:
        """Put the environment back where the recorded walk starts (physics state only)."""
        u = self.env.unwrapped
        self.mujoco.mj_setState(u.model, u.data, self.initial, self.state_spec)
        self.mujoco.mj_forward(u.model, u.data)

    def raw_pass(self) -> tuple[float, float, float]:
        """Wall time per step of ``frame_skip`` raw substeps with the recorded commands (s),
        and the collision and constraint shares of ``mj_step`` by MuJoCo's timers."""
        mj = self.mujoco
        m, d = self.raw_model, self.raw_data
        mj.mj_setState(m, d, self.initial, self.state_spec)
        for timer in d.timer:
            timer.duration, timer.number = 0.0, 0
        start = time.perf_counter()
        for action in self.actions:
            d.ctrl[self.actuators] = action
            mj.mj_step(m, d, nstep=self.frame_skip)
        wall = (time.perf_counter() - start) / len(self.actions)
        total = d.timer[mj.mjtTimer.mjTIMER_STEP].duration
        collision = d.timer[mj.mjtTimer.mjTIMER_POS_COLLISION].duration / total
        solver = d.timer[mj.mjtTimer.mjTIMER_CONSTRAINT].duration / total
        return wall, collision, solver

    def env_pass(self) -> float:
        """Wall time per ``env.step`` replaying the recorded commands, s."""
        self._restart()
        start = time.perf_counter()
        for action in self.actions:
            self.env.step(action)
        return (time.perf_counter() - start) / len(self.actions)

    def expert_pass(self) -> tuple[float, float]:
        """Wall time per step of expert + ``env.step``, and of the expert's tick alone, s."""
        import copy

        self._restart()
        policy, state, obs = copy.deepcopy(self.start)
        tick = 0.0
        start = time.perf_counter()
        for _ in self.actions:
            t = time.perf_counter()
            action, state = policy.predict(obs, state=state, deterministic=True)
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


class _Draws:
    """Resets and steps of BertCrawl-v0 with and without ``randomize="default"``: resets with a
    new :data:`RESET_TERRAIN` map each time and on a fixed terrain, and env steps standing."""

    def __init__(self) -> None:
        import gymnasium as gym

        import bert_gym  # noqa: F401

        def make(**kwargs: Any) -> Any:
            return gym.make("BertCrawl-v0", terrain=RESET_TERRAIN, **kwargs)

        self.envs = {
            "plain": make(),
            "drawn": make(randomize="default"),
            "plain_fixed": make(fixed_terrain=True),
            "drawn_fixed": make(fixed_terrain=True, randomize="default"),
        }
        self.seeds = dict.fromkeys(self.envs, 0)
        for env in self.envs.values():
            env.reset(seed=0)
        self.commands = {k: env.unwrapped.last_action for k, env in self.envs.items()}

    def reset(self, key: str) -> None:
        self.seeds[key] += 1
        self.envs[key].reset(seed=self.seeds[key])

    def step(self, key: str) -> None:
        _, _, terminated, truncated, _ = self.envs[key].step(self.commands[key])
        if terminated or truncated:
            self.envs[key].reset()
            self.commands[key] = self.envs[key].unwrapped.last_action

    def close(self) -> None:
        for env in self.envs.values():
            env.close()


def _make_bert() -> Any:
    """BertCrawl-v0 with its defaults (a module-level factory, picklable for subprocesses)."""
    import gymnasium as gym

    return gym.make("bert_gym:BertCrawl-v0")


def vec_throughput(n_envs: int, steps: int) -> float:
    """Env steps per second of SB3's ``SubprocVecEnv`` of ``n_envs`` BertCrawl-v0 stepping
    random actions, over ``steps`` vectorised steps after a short warm-up."""
    from stable_baselines3.common.vec_env import SubprocVecEnv

    vec = SubprocVecEnv([_make_bert] * n_envs)
    try:
        vec.seed(0)
        vec.reset()
        rng = np.random.default_rng(0)
        low, high = vec.action_space.low, vec.action_space.high
        mid, half = (low + high) / 2, (high - low) / 2

        # small random motions about the standing pose's range centre keep the robot upright-ish
        def actions() -> np.ndarray:
            return (mid + 0.05 * half * rng.uniform(-1, 1, (n_envs, len(low)))).astype(np.float32)

        for _ in range(5):
            vec.step(actions())
        start = time.perf_counter()
        for _ in range(steps):
            vec.step(actions())
        return n_envs * steps / (time.perf_counter() - start)
    finally:
        vec.close()


def eval_speedup(time_limit: float) -> tuple[float, float]:
    """Wall time of ``bert-crawl evaluate --suite smoke`` with 1 and with 2 workers, s."""
    import tempfile

    from policies.evaluation.evaluate import evaluate

    walls = []
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            evaluate(suite="smoke", workers=workers, out=out, time_limit=time_limit, plots=False)
            walls.append(time.perf_counter() - start)
    return walls[0], walls[1]


def measure(
    steps: int = DEFAULT_STEPS,
    rounds: int = DEFAULT_ROUNDS,
    seconds: float = DEFAULT_SECONDS,
    vec_steps: int = VEC_STEPS,
    eval_time_limit: float = EVAL_TIME_LIMIT,
    warmup_seconds: float | None = None,
) -> dict[str, float]:
    """Run the benchmarks: the expert walk of ``steps`` control steps (after ``warmup_seconds``
    of unrecorded walking, default :data:`WARMUP_SECONDS`) replayed ``rounds`` times by each
    Bert measurement, ``seconds`` per round for Ant-v5 and the resets, ``vec_steps`` per
    ``SubprocVecEnv`` size and ``eval_time_limit`` s per evaluation episode. Times in s per
    call (best of the rounds), rates per s."""
    warmup = WARMUP_SECONDS if warmup_seconds is None else warmup_seconds
    bert, ant, draws = _Bert(steps, warmup), _Ant(), _Draws()
    best: dict[str, float] = {}
    shares = []
    timer_shares: list[tuple[float, float]] = []
    try:
        for _ in range(rounds):
            expert_step, expert_tick = bert.expert_pass()
            raw, collision, solver = bert.raw_pass()
            times = {
                "raw": raw,
                "step": bert.env_pass(),
                "expert_step": expert_step,
                "expert_tick": expert_tick,
                "ant_raw": _timed(ant.raw, seconds),
                "ant_step": _timed(ant.step, seconds),
                "reset": _timed(bert.reset, seconds),
                **{
                    f"reset_{key}": _timed(lambda key=key: draws.reset(key), seconds)
                    for key in draws.envs
                },
                "stand_plain": _timed(lambda: draws.step("plain"), seconds),
                "stand_drawn": _timed(lambda: draws.step("drawn"), seconds),
            }
            shares.append(expert_tick / expert_step)
            timer_shares.append((collision, solver))
            for key, value in times.items():
                best[key] = min(best.get(key, np.inf), value)
    finally:
        bert.close()
        ant.close()
        draws.close()
    serial, parallel = eval_speedup(eval_time_limit)
    vec = {n: vec_throughput(n, vec_steps) for n in VEC_ENVS}
    ant_k = 1e-3 / best["ant_step"]  # Ant-v5 env steps per second / 1000
    rtf = bert.dt / best["expert_step"]
    return {
        "collision_share": float(np.median([c for c, _ in timer_shares])),
        "solver_share": float(np.median([s for _, s in timer_shares])),
        "env_real_time_factor": bert.dt / best["step"],
        "raw_real_time_factor": bert.dt / best["raw"],
        "rtf_per_ant_ksps": rtf / ant_k,
        "eval_serial_s": serial,
        "eval_parallel_s": parallel,
        "eval_speedup": serial / parallel,
        **{f"vec{n}_steps_per_s": v for n, v in vec.items()},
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
        "real_time_factor": rtf,
        "reset_time": best["reset"],
        **{f"reset_{key}_time": best[f"reset_{key}"] for key in draws.envs},
        "stand_step_time": best["stand_plain"],
        "stand_drawn_step_time": best["stand_drawn"],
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
            f"  sim s per wall s          {r['raw_real_time_factor']:10.1f} raw mj_step, "
            f"{r['env_real_time_factor']:.1f} env, {r['real_time_factor']:.1f} env + expert",
            f"  real-time factor          {r['real_time_factor']:10.1f} (expert in the loop)",
            f"  mj_step shares            {r['collision_share'] * 100:10.1f} % collision, "
            f"{r['solver_share'] * 100:.1f} % constraint solver (MuJoCo timers)",
            f"  terrain regen + reset     {r['reset_time'] * 1e3:10.2f} ms ({RESET_TERRAIN})",
            f"  reset, robot drawn        {r['reset_drawn_time'] * 1e3:10.2f} ms "
            f'(randomize="default", new {RESET_TERRAIN}) = '
            f"{r['reset_drawn_time'] / r['reset_plain_time']:.2f} x "
            f"{r['reset_plain_time'] * 1e3:.2f} ms nominal",
            f"  reset, same terrain       {r['reset_plain_fixed_time'] * 1e3:10.2f} ms nominal, "
            f"{r['reset_drawn_fixed_time'] * 1e3:.2f} ms robot drawn "
            f"(+{(r['reset_drawn_fixed_time'] - r['reset_plain_fixed_time']) * 1e3:.2f} ms)",
            f"  env step, robot drawn     {1.0 / r['stand_drawn_step_time']:10,.0f} steps/s = "
            f"{r['stand_step_time'] / r['stand_drawn_step_time']:.2f} x nominal "
            f"({1.0 / r['stand_step_time']:,.0f} steps/s, standing)",
            f"Ant-v5 (reference): frame_skip {afs}",
            f"  raw mj_step x{afs}           {r['ant_raw_steps_per_s']:10,.0f} steps/s",
            f"  env steps/s               {r['ant_env_steps_per_s']:10,.0f} steps/s",
            f"  env overhead              {r['ant_env_overhead']:10.2f} x raw mj_step",
            f"RTF / Ant-v5 ksteps/s       {r['rtf_per_ant_ksps']:10.2f} (expert RTF on "
            f"{TERRAIN} / Ant-v5's thousands of env steps per second)",
            f"evaluate --suite smoke      {r['eval_speedup']:10.2f} x speed-up with 2 workers "
            f"({r['eval_serial_s']:.1f} s serial, {r['eval_parallel_s']:.1f} s with 2)",
            "SubprocVecEnv steps/s      "
            + ", ".join(f"{n} envs {r[f'vec{n}_steps_per_s']:,.0f}" for n in VEC_ENVS),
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
    vec_steps = VEC_STEPS // 10 if args.quick else VEC_STEPS
    eval_time_limit = EVAL_TIME_LIMIT / 10 if args.quick else EVAL_TIME_LIMIT
    for name, value in (("--steps", steps), ("--rounds", rounds)):
        if value < 1:
            print(f"bert-crawl bench: error: {name} must be >= 1, got {value}", file=sys.stderr)
            return 2
    warmup = 0.0 if args.quick else WARMUP_SECONDS
    print(format_results(measure(steps, rounds, seconds, vec_steps, eval_time_limit, warmup)))
    return 0
