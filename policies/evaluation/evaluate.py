"""``bert-crawl evaluate``: a policy over a terrain suite, as a table, ``summary.json``, a report
and plots.

    bert-crawl evaluate                              # expert, thesis suite, ~1 min on 2 cores
    bert-crawl evaluate --suite rough --episodes 3 --workers 4 --out runs/rough
    bert-crawl evaluate --policy models/ppo.zip      # a saved stable-baselines3 model
    bert-crawl evaluate --ray auto                   # spread the episodes over a Ray cluster

For every terrain spec of the suite and every episode it builds
``gym.make(env_id, terrain=spec, time_limit=..., **env_kwargs)``, runs the policy with
:func:`policies.harness.run_episode` until the goal distance is reached (or a fall, a controller
stop, the time limit), and records the outcome. Episode seeds derive from ``--seed``, the terrain
index and the episode index (:func:`episode_seed`), so every record in ``summary.json`` holds
what it takes to replay it (:func:`replay`). Results are appended to ``episodes.jsonl`` as they
arrive and ``summary.json`` is rewritten after each one, so an interrupted run loses nothing and
``--resume`` finishes it. The schema of ``summary.json`` is :data:`SUMMARY_SCHEMA`, documented in
``docs/evaluate.md``.

Python API: :func:`evaluate` (what the CLI calls), :func:`replay`, :func:`episode_seed`,
:func:`load_trajectory`.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import math
import multiprocessing
import os
import shutil
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

import numpy as np

import terrains
from policies.crawl.gait import Error, Phase
from policies.harness import Trajectory, run_episode

SCHEMA_VERSION = 1  # of summary.json; bump on incompatible changes
DEFAULT_SUITE = "thesis"  # the thesis' flat, uneven, rough and step cases (5 terrains)
DEFAULT_EPISODES = 1  # per terrain
DEFAULT_TIME_LIMIT = 90.0  # s of simulated time per episode (the expert needs ~70 s to the goal)
DEFAULT_GOAL = 0.35  # m along +x that count as a success: the front feet start 0.2 m before the
# end of the terrains' level start pad (terrains.heightmap.PAD_X), so 0.35 m puts them 0.15 m
# into the features (onto the Exp. 1 step at x = 0.4 m; over it: --goal 0.6 --time-limit 200)
DEFAULT_WORKERS = 2  # parallel episode processes (1: in this process)
DEFAULT_OUT = "evaluation"  # output folder
DEFAULT_ENV_ID = "BertCrawl-v0"  # env of the expert
VIDEO_SIZE = (320, 240)  # pixels, width x height of --video
VIDEO_FPS = 25  # frames per second of the MP4
VIDEO_SPEEDUP = 5.0  # simulated seconds per second of video (Bert walks ~3 mm/s)
EPISODES_FILE = "episodes.jsonl"  # one JSON record per finished episode, in arrival order
RUN_FILE = "run.json"  # the run's configuration, checked by --resume
CRASH_ENV = "BERT_GYM_EVAL_CRASH"  # test hook (CLI): "TERRAIN_INDEX:EPISODE" kills its worker
DIVERGE_ENV = "BERT_GYM_EVAL_DIVERGE"  # test hook (CLI): "TERRAIN_INDEX:EPISODE" diverges
_DIVERGE_STEP = 5  # control step at which the divergence hook corrupts the velocities
_DIVERGE_QVEL = 1e12  # rad/s or m/s written by the hook, far beyond MuJoCo's mjMAXVAL (1e10)
_RAD2DEG = 180.0 / math.pi

STATUSES = ("success", "timeout", "fall", "stop", "diverged", "crashed", "error")
"""Episode outcomes: ``success`` goal reached without fall or stop; ``timeout`` time limit
first; ``fall`` the env terminated (trunk on the ground or tilted); ``stop`` the controller
stopped with an error code; ``diverged`` the physics diverged (``info["physics_warning"]``);
``crashed`` the worker process died; ``error`` the episode raised an exception."""

# --- summary.json schema -----------------------------------------------------------------------
_NUM = {"type": "number"}
_NUM_OR_NULL = {"type": ["number", "null"]}
_INT = {"type": "integer", "minimum": 0}
_EPISODE_SCHEMA: dict[str, Any] = {
    "type": "object",
    "required": [
        "terrain",
        "terrain_index",
        "episode",
        "seed",
        "env_id",
        "env_kwargs",
        "policy",
        "goal",
        "status",
        "success",
        "reason",
        "distance",
        "sim_time",
        "speed",
        "liftoffs",
        "margins",
        "sm_min",
        "sm_median",
        "fall",
        "stop",
        "error_code",
        "error_name",
        "physics_warning",
        "spring_deflection_mean",
        "wall_time",
        "real_time_factor",
    ],
    "properties": {
        "terrain": {"type": "string"},
        "terrain_index": _INT,
        "episode": _INT,
        "seed": _INT,
        "env_id": {"type": "string"},
        "env_kwargs": {"type": "object", "required": ["terrain", "time_limit"]},
        "policy": {"type": "string"},
        "goal": _NUM,
        "status": {"enum": list(STATUSES)},
        "success": {"type": "boolean"},
        "reason": {"type": "string"},
        "distance": _NUM_OR_NULL,
        "sim_time": _NUM_OR_NULL,
        "speed": _NUM_OR_NULL,
        "liftoffs": _INT,
        "margins": {"type": "array", "items": _NUM},
        "sm_min": _NUM_OR_NULL,
        "sm_median": _NUM_OR_NULL,
        "fall": {"type": "boolean"},
        "stop": {"type": "boolean"},
        "error_code": {"type": "integer"},
        "error_name": {"type": "string"},
        "physics_warning": {"type": "boolean"},
        "spring_deflection_mean": _NUM_OR_NULL,
        "gait_steps": _INT,
        "reward": _NUM_OR_NULL,
        "wall_time": _NUM_OR_NULL,
        "real_time_factor": _NUM_OR_NULL,
        "trajectory": {"type": ["string", "null"]},
        "video": {"type": ["string", "null"]},
    },
}
_TERRAIN_SCHEMA: dict[str, Any] = {
    "type": "object",
    "required": [
        "name",
        "index",
        "spec",
        "episodes",
        "successes",
        "success_rate",
        "distance_mean",
        "speed_mean",
        "sm_min",
        "sm_median",
        "falls",
        "stops",
        "stop_errors",
        "failures",
        "spring_deflection_mean",
        "wall_time_mean",
        "real_time_factor_mean",
    ],
    "properties": {
        "name": {"type": "string"},
        "index": _INT,
        "spec": {"type": "object", "required": ["kind"]},
        "episodes": _INT,
        "successes": _INT,
        "success_rate": _NUM_OR_NULL,
        "distance_mean": _NUM_OR_NULL,
        "speed_mean": _NUM_OR_NULL,
        "sm_min": _NUM_OR_NULL,
        "sm_median": _NUM_OR_NULL,
        "falls": _INT,
        "stops": _INT,
        "stop_errors": {"type": "object", "additionalProperties": _INT},
        "failures": _INT,
        "spring_deflection_mean": _NUM_OR_NULL,
        "wall_time_mean": _NUM_OR_NULL,
        "real_time_factor_mean": _NUM_OR_NULL,
    },
}
SUMMARY_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "bert-crawl evaluate summary.json",
    "type": "object",
    "required": ["schema_version", "config", "execution", "complete", "terrains", "episodes"],
    "properties": {
        "schema_version": {"const": SCHEMA_VERSION},
        "config": {
            "type": "object",
            "required": [
                "suite",
                "policy",
                "env_id",
                "env_kwargs",
                "episodes",
                "seed",
                "time_limit",
                "goal",
            ],
            "properties": {
                "suite": {"type": "string"},
                "policy": {"type": "string"},
                "env_id": {"type": "string"},
                "env_kwargs": {"type": "object"},
                "episodes": _INT,
                "seed": _INT,
                "time_limit": _NUM,
                "goal": _NUM,
            },
        },
        "execution": {
            "type": "object",
            "required": ["backend", "workers", "wall_time"],
            "properties": {
                "backend": {"enum": ["serial", "processes", "ray"]},
                "workers": _INT,
                "wall_time": _NUM,
            },
        },
        "complete": {"type": "boolean"},
        "terrains": {"type": "array", "items": _TERRAIN_SCHEMA},
        "episodes": {"type": "array", "items": _EPISODE_SCHEMA},
    },
}
"""JSON schema (draft 2020-12) of ``summary.json``; see ``docs/evaluate.md``."""

WALL_TIME_FIELDS = ("wall_time", "real_time_factor", "wall_time_mean", "real_time_factor_mean")
"""Fields that depend on the machine, not on the simulation (ignore them when comparing runs)."""


class EvaluationError(ValueError):
    """Bad input to :func:`evaluate` (the CLI prints it as one line)."""


# --- policies -------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class PolicySpec:
    """What to run: ``"expert"`` or a saved stable-baselines3 model and its sidecar JSON."""

    name: str  # "expert" or the model path
    algo: str | None = None  # "ppo" | "sac" for a saved model
    env_id: str = DEFAULT_ENV_ID
    env_kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)

    @property
    def is_expert(self) -> bool:
        return self.algo is None


_SB3_ALGOS = ("ppo", "sac")


def resolve_policy(policy: str) -> PolicySpec:
    """``"expert"`` or a path to an SB3 ``.zip`` with a sidecar ``.json``
    (``{"algo": "ppo"|"sac", "env_id": ..., "env_kwargs": {...}}``) -> :class:`PolicySpec`.

    Raises :class:`EvaluationError` (one line) if the files are missing or unreadable."""
    if policy == "expert":
        return PolicySpec("expert")
    path = Path(policy)
    if not path.is_file():
        raise EvaluationError(f"policy file {policy!r} does not exist (or use 'expert')")
    sidecar = path.with_suffix(".json")
    if not sidecar.is_file():
        raise EvaluationError(f"policy {policy!r} has no sidecar {sidecar.name!r}")
    try:
        meta = json.loads(sidecar.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise EvaluationError(f"cannot read policy sidecar {str(sidecar)!r}: {err}") from None
    if not isinstance(meta, dict) or meta.get("algo") not in _SB3_ALGOS:
        raise EvaluationError(f"policy sidecar {str(sidecar)!r} needs 'algo' in {_SB3_ALGOS}")
    env_id = meta.get("env_id", DEFAULT_ENV_ID)
    env_kwargs = meta.get("env_kwargs", {})
    if not isinstance(env_id, str) or not isinstance(env_kwargs, dict):
        raise EvaluationError(
            f"policy sidecar {str(sidecar)!r}: 'env_id' must be a string, 'env_kwargs' a dict"
        )
    import gymnasium

    import bert_gym  # noqa: F401  (registers the envs)

    if env_id not in gymnasium.registry:
        raise EvaluationError(f"policy sidecar {str(sidecar)!r}: unknown env_id {env_id!r}")
    spec = PolicySpec(str(path.resolve()), meta["algo"], env_id, dict(env_kwargs))
    try:
        _load_policy(spec)
    except ImportError as err:
        raise EvaluationError(f"cannot load policy {policy!r}: {err}") from None
    except Exception as err:  # a corrupt zip raises anything from zipfile to torch
        reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise EvaluationError(f"cannot load policy {policy!r}: {reason}") from None
    return spec


def _load_policy(spec: PolicySpec) -> Any:
    """The policy object (``predict`` with stable-baselines3's signature)."""
    if spec.is_expert:
        from policies import CrawlPolicy

        return CrawlPolicy()
    return _load_sb3(spec.name, spec.algo)


@functools.lru_cache(maxsize=4)
def _load_sb3(path: str, algo: str) -> Any:
    """A saved stable-baselines3 model, loaded once per process (on the CPU, one thread)."""
    import stable_baselines3
    import torch

    torch.set_num_threads(1)
    cls = {"ppo": stable_baselines3.PPO, "sac": stable_baselines3.SAC}[algo]
    return cls.load(path, device="cpu")


# --- episodes -------------------------------------------------------------------------------------
def episode_seed(seed: int, terrain_index: int, episode: int) -> int:
    """Reset seed of one episode: a deterministic hash of the run seed and the two indices."""
    state = np.random.SeedSequence([int(seed), int(terrain_index), int(episode)])
    return int(state.generate_state(1, dtype=np.uint32)[0])


@dataclasses.dataclass(frozen=True)
class EpisodeTask:
    """Everything a worker needs to run one episode (picklable, JSON-friendly)."""

    terrain: str
    terrain_index: int
    episode: int
    seed: int
    env_id: str
    env_kwargs: dict[str, Any]
    policy: PolicySpec
    goal: float  # m
    keep_trajectory: bool
    video: bool
    marker_dir: str | None = None  # the process pool marks running episodes here
    crash: bool = False  # test hook: the worker process exits with status 1
    origin_pid: int = 0  # the evaluating process (the crash hook never kills it)
    diverge: bool = False  # test hook: the physics is made to diverge

    @property
    def key(self) -> str:
        return f"{self.terrain_index}:{self.episode}"


@dataclasses.dataclass
class EpisodeResult:
    """A worker's answer: the JSON record, and the trajectory / MP4 bytes if asked for."""

    record: dict[str, Any]
    trajectory: Trajectory | None = None
    video: bytes | None = None


class _DivergeHook:
    """Test hook: after a few steps, write absurd velocities so that MuJoCo diverges."""

    def __init__(self, env: Any) -> None:
        self.env = env
        self.steps = 0

    def __getattr__(self, name: str) -> Any:
        return getattr(self.env, name)

    def reset(self, **kwargs: Any) -> Any:
        self.steps = 0
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> Any:
        self.steps += 1
        if self.steps == _DIVERGE_STEP:
            self.env.unwrapped.data.qvel[:] = _DIVERGE_QVEL
        return self.env.step(action)


def _finite_or_none(x: float) -> float | None:
    return float(x) if x is not None and math.isfinite(float(x)) else None


def _failed_record(task: EpisodeTask, status: str, reason: str) -> dict[str, Any]:
    rec = _base_record(task)
    rec.update(status=status, reason=reason)
    return rec


def _base_record(task: EpisodeTask) -> dict[str, Any]:
    return {
        "terrain": task.terrain,
        "terrain_index": task.terrain_index,
        "episode": task.episode,
        "seed": task.seed,
        "env_id": task.env_id,
        "env_kwargs": task.env_kwargs,
        "policy": task.policy.name,
        "goal": task.goal,
        "status": "error",
        "success": False,
        "reason": "",
        "distance": None,
        "sim_time": None,
        "speed": None,
        "liftoffs": 0,
        "margins": [],
        "sm_min": None,
        "sm_median": None,
        "fall": False,
        "stop": False,
        "error_code": 0,
        "error_name": "NONE",
        "physics_warning": False,
        "spring_deflection_mean": None,
        "gait_steps": 0,
        "reward": None,
        "wall_time": None,
        "real_time_factor": None,
        "trajectory": None,
        "video": None,
    }


def classify(traj: Trajectory, goal: float) -> tuple[str, str]:
    """Status (one of :data:`STATUSES`) and a one-line reason for a finished episode."""
    stopped = traj.error != 0 or (traj.phase.size > 0 and traj.phase[-1] == Phase.STOP)
    if traj.physics_warning and traj.terminated:
        return "diverged", f"physics diverged at t = {traj.sim_time:.2f} s"
    if traj.terminated:
        return "fall", f"terminated (trunk down or tilted) at t = {traj.sim_time:.2f} s"
    if stopped:
        name = Error(traj.error).name if traj.error in Error._value2member_map_ else "?"
        return "stop", f"controller stopped with error {traj.error} ({name})"
    if traj.distance >= goal:
        return "success", f"goal {goal:g} m reached at t = {traj.sim_time:.2f} s"
    return "timeout", f"{traj.distance:.3f} m of {goal:g} m in {traj.sim_time:.1f} s"


def episode_record(task: EpisodeTask, traj: Trajectory) -> dict[str, Any]:
    """The JSON record of one finished episode (units m, s, rad)."""
    status, reason = classify(traj, task.goal)
    margins = [float(m) for m in traj.margins if math.isfinite(m)]
    if traj.motor_angles.size:
        deflection = float(np.mean(np.abs(traj.motor_angles - traj.joint_angles)))
    else:
        deflection = float("nan")
    rec = _base_record(task)
    rec.update(
        status=status,
        success=status == "success",
        reason=reason,
        distance=_finite_or_none(traj.distance),
        sim_time=_finite_or_none(traj.sim_time),
        speed=_finite_or_none(traj.speed),
        liftoffs=len(traj.liftoffs),
        margins=margins,
        sm_min=min(margins) if margins else None,
        sm_median=float(np.median(margins)) if margins else None,
        fall=status == "fall",
        stop=status == "stop",
        error_code=int(traj.error),
        error_name=Error(traj.error).name if traj.error in Error._value2member_map_ else "?",
        physics_warning=bool(traj.physics_warning),
        spring_deflection_mean=_finite_or_none(deflection),
        gait_steps=int(traj.steps),
        reward=_finite_or_none(traj.reward),
        wall_time=float(traj.wall_time),
        real_time_factor=traj.sim_time / traj.wall_time if traj.wall_time > 0 else None,
    )
    return rec


def make_env(env_id: str, env_kwargs: dict[str, Any], **extra: Any) -> Any:
    """``gym.make(env_id, **env_kwargs, **extra)`` (``import bert_gym`` registers the envs)."""
    import gymnasium as gym

    import bert_gym  # noqa: F401

    return gym.make(env_id, **env_kwargs, **extra)


def _stop_condition(policy: Any, goal: float) -> Callable[[dict[str, Any]], bool]:
    """``until`` for run_episode: the goal is reached, or the expert stopped for good."""
    expert = hasattr(policy, "telemetry")

    def until(info: dict[str, Any]) -> bool:
        if info["distance"] >= goal:
            return True
        return bool(expert and policy.telemetry and policy.telemetry[0].phase == Phase.STOP)

    return until


def run_task(task: EpisodeTask) -> EpisodeResult:
    """Run one episode (in a worker or in this process) and describe it."""
    if task.marker_dir is not None:
        Path(task.marker_dir, task.key.replace(":", "_")).touch()
    if task.crash and os.getpid() != task.origin_pid:
        os._exit(1)  # test hook: the worker process dies
    try:
        policy = _load_policy(task.policy)
        frames: list[np.ndarray] = []
        extra = {}
        if task.video:
            extra = dict(render_mode="rgb_array", width=VIDEO_SIZE[0], height=VIDEO_SIZE[1])
        env = make_env(task.env_id, task.env_kwargs, **extra)
        if task.diverge:
            env = _DivergeHook(env)
        until = _stop_condition(policy, task.goal)
        if task.video:
            until = _recording(env, until, frames)
        try:
            traj = run_episode(env, policy, seed=task.seed, until=until)
        finally:
            env.close()
        record = episode_record(task, traj)
        video = _encode_mp4(frames) if task.video else None
        return EpisodeResult(record, traj if task.keep_trajectory else None, video)
    except Exception as err:
        if task.crash:
            reason = "test hook: simulated crash (in-process run)"
        else:
            reason = f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}"
        return EpisodeResult(_failed_record(task, "error", reason))


def _recording(
    env: Any, until: Callable[[dict[str, Any]], bool], frames: list[np.ndarray]
) -> Callable[[dict[str, Any]], bool]:
    """Wrap ``until`` so that it also grabs a frame every ``VIDEO_SPEEDUP / VIDEO_FPS`` s."""
    every = max(1, round(VIDEO_SPEEDUP / VIDEO_FPS / env.unwrapped.dt))
    count = [0]

    def wrapped(info: dict[str, Any]) -> bool:
        if count[0] % every == 0:
            frames.append(env.render())
        count[0] += 1
        return until(info)

    return wrapped


def _encode_mp4(frames: list[np.ndarray]) -> bytes | None:
    if not frames:
        return None
    import imageio.v2 as imageio

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp, "episode.mp4")
        imageio.mimwrite(path, frames, fps=VIDEO_FPS, macro_block_size=8)
        return path.read_bytes()


def replay(record: dict[str, Any], policy: Any | None = None) -> Trajectory:
    """Re-run the episode of a ``summary.json`` record from its env id, kwargs, seed and goal.

    ``policy`` defaults to the record's (the expert, or the model file it names)."""
    if policy is None:
        policy = (
            _load_policy(PolicySpec("expert"))
            if record["policy"] == "expert"
            else _load_policy(resolve_policy(record["policy"]))
        )
    env = make_env(record["env_id"], record["env_kwargs"])
    try:
        return run_episode(
            env, policy, seed=record["seed"], until=_stop_condition(policy, record["goal"])
        )
    finally:
        env.close()


# --- trajectories on disk -------------------------------------------------------------------------
def save_trajectory(traj: Trajectory, path: Path) -> None:
    """Write ``traj`` as a compressed ``.npz``: its array fields as arrays, the other fields
    (lift-offs, outcome) as one JSON string."""
    arrays, meta = {}, {}
    for f in dataclasses.fields(traj):
        value = getattr(traj, f.name)
        if isinstance(value, np.ndarray):
            arrays[f.name] = value
        else:
            meta[f.name] = value
    np.savez_compressed(path, **arrays, meta=np.array(json.dumps(meta)))


def load_trajectory(path: str | Path) -> Trajectory:
    """Read a trajectory written by :func:`save_trajectory` (fields it lacks are left empty)."""
    known = {f.name for f in dataclasses.fields(Trajectory)}
    with np.load(path) as data:
        kwargs: dict[str, Any] = json.loads(str(data["meta"]))
        kwargs.update({k: data[k] for k in data.files if k != "meta"})
    kwargs = {k: v for k, v in kwargs.items() if k in known}
    for f in dataclasses.fields(Trajectory):
        if f.name not in kwargs and f.default is dataclasses.MISSING:
            if f.default_factory is dataclasses.MISSING:
                kwargs[f.name] = np.empty((0,))
    return Trajectory(**kwargs)


# --- backends -------------------------------------------------------------------------------------
def _run_isolated(task: EpisodeTask) -> EpisodeResult:
    """Run ``task`` in a process of its own; a crash becomes a ``crashed`` record."""
    ctx = multiprocessing.get_context("forkserver")
    receiver, sender = ctx.Pipe(duplex=False)
    process = ctx.Process(target=_isolated_entry, args=(task, sender), daemon=True)
    process.start()
    sender.close()
    try:
        result = receiver.recv()
    except EOFError:
        result = None
    process.join()
    if result is None:
        reason = f"worker process died (exit code {process.exitcode})"
        return EpisodeResult(_failed_record(task, "crashed", reason))
    return result


def _isolated_entry(task: EpisodeTask, sender: Any) -> None:
    sender.send(run_task(task))
    sender.close()


_WATCHDOG_PERIOD = 1.0  # s between a pool worker's checks that the evaluating process lives


def _worker_init(parent_pid: int) -> None:
    """Pool worker start-up: exit when the evaluating process is gone (killed, say), instead of
    waiting forever for work that will not come."""

    def watch() -> None:
        while True:
            time.sleep(_WATCHDOG_PERIOD)
            try:
                os.kill(parent_pid, 0)
            except ProcessLookupError:
                os._exit(1)

    threading.Thread(target=watch, name="parent-watchdog", daemon=True).start()


def _serial(tasks: list[EpisodeTask]) -> Iterator[EpisodeResult]:
    for task in tasks:
        yield run_task(task)


def _processes(tasks: list[EpisodeTask], workers: int, out: Path) -> Iterator[EpisodeResult]:
    """A process pool (forkserver); when a worker dies, the episodes it may have been running
    (marked in ``out/.running``) are retried each in a process of its own, the others are
    resubmitted to a fresh pool."""
    marker_dir = out / ".running"
    pending = list(tasks)
    while pending:
        shutil.rmtree(marker_dir, ignore_errors=True)
        marker_dir.mkdir(parents=True)
        marked = [dataclasses.replace(t, marker_dir=str(marker_dir)) for t in pending]
        broken: list[EpisodeTask] = []
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["policies.evaluation.evaluate"])  # workers start with it imported
        with ProcessPoolExecutor(
            max_workers=workers,
            mp_context=ctx,
            initializer=_worker_init,
            initargs=(os.getpid(),),
        ) as pool:
            futures = {pool.submit(run_task, t): t for t in marked}
            remaining = set(futures)
            while remaining:
                done, remaining = wait(remaining, return_when=FIRST_COMPLETED)
                for future in done:
                    try:
                        yield future.result()
                    except BrokenProcessPool:
                        broken.append(futures[future])
        started = {p.name for p in marker_dir.iterdir()}
        shutil.rmtree(marker_dir, ignore_errors=True)
        suspects = [t for t in broken if t.key.replace(":", "_") in started]
        pending = [dataclasses.replace(t, marker_dir=None) for t in broken if t not in suspects]
        for task in suspects:
            yield _run_isolated(dataclasses.replace(task, marker_dir=None))


def _ray(tasks: list[EpisodeTask], workers: int, address: str) -> Iterator[EpisodeResult]:
    """Ray tasks (one CPU each, no retries); a lost worker becomes a ``crashed`` record."""
    import ray

    if address == "local":
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    elif address == "auto":
        try:
            ray.init(address="auto", log_to_driver=False)
        except ConnectionError:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    else:
        ray.init(address=address, log_to_driver=False)
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(run_task)
        refs = {remote.remote(t): t for t in tasks}
        remaining = list(refs)
        while remaining:
            done, remaining = ray.wait(remaining, num_returns=1)
            ref = done[0]
            try:
                yield ray.get(ref)
            except Exception as err:
                crash = isinstance(err, ray.exceptions.WorkerCrashedError) or "died" in str(err)
                reason = f"ray: {type(err).__name__}: {str(err).splitlines()[0][:200]}"
                yield EpisodeResult(
                    _failed_record(refs[ref], "crashed" if crash else "error", reason)
                )
    finally:
        ray.shutdown()


_FAILED = ("diverged", "crashed", "error")  # statuses left out of the per-terrain means


# --- aggregation and output -----------------------------------------------------------------------
def _mean(values: list[float | None]) -> float | None:
    xs = [v for v in values if v is not None]
    return float(np.mean(xs)) if xs else None


def terrain_summary(index: int, spec: dict[str, Any], episodes: list[dict]) -> dict[str, Any]:
    """Aggregate one terrain's episode records (units m, m/s, rad, s)."""
    failed = [e for e in episodes if e["status"] in _FAILED]
    ran = [e for e in episodes if e["status"] not in _FAILED]  # means over valid episodes
    margins = [m for e in ran for m in e["margins"]]
    stop_errors: dict[str, int] = {}
    for e in episodes:
        if e["stop"]:
            label = f"{e['error_code']} {e['error_name']}"
            stop_errors[label] = stop_errors.get(label, 0) + 1
    mins = [e["sm_min"] for e in ran if e["sm_min"] is not None]
    return {
        "name": spec["name"],
        "index": index,
        "spec": spec,
        "episodes": len(episodes),
        "successes": sum(e["success"] for e in episodes),
        "success_rate": (sum(e["success"] for e in episodes) / len(episodes)) if episodes else None,
        "distance_mean": _mean([e["distance"] for e in ran]),
        "speed_mean": _mean([e["speed"] for e in ran]),
        "sm_min": min(mins) if mins else None,
        "sm_median": float(np.median(margins)) if margins else None,
        "falls": sum(e["fall"] for e in episodes),
        "stops": sum(e["stop"] for e in episodes),
        "stop_errors": stop_errors,
        "failures": len(failed),
        "spring_deflection_mean": _mean([e["spring_deflection_mean"] for e in ran]),
        "wall_time_mean": _mean([e["wall_time"] for e in ran]),
        "real_time_factor_mean": _mean([e["real_time_factor"] for e in ran]),
    }


def build_summary(
    config: dict[str, Any],
    specs: list[dict[str, Any]],
    records: list[dict[str, Any]],
    execution: dict[str, Any],
    complete: bool,
) -> dict[str, Any]:
    """The ``summary.json`` document (validates against :data:`SUMMARY_SCHEMA`)."""
    records = sorted(records, key=lambda r: (r["terrain_index"], r["episode"]))
    terrains_ = [
        terrain_summary(i, spec, [r for r in records if r["terrain_index"] == i])
        for i, spec in enumerate(specs)
    ]
    return {
        "schema_version": SCHEMA_VERSION,
        "config": config,
        "execution": execution,
        "complete": complete,
        "terrains": terrains_,
        "episodes": records,
    }


def _write_json(path: Path, data: Any) -> None:
    """Write atomically (a reader never sees half a file)."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(data, indent=1, allow_nan=False))
    os.replace(tmp, path)


def _fmt(value: float | None, scale: float = 1.0, digits: int = 1) -> str:
    return "-" if value is None else f"{value * scale:.{digits}f}"


TABLE_COLUMNS = (
    "terrain",
    "success",
    "dist [m]",
    "speed [mm/s]",
    "SM min [mm]",
    "SM med [mm]",
    "falls",
    "stops (error)",
    "failed",
    "defl [deg]",
    "wall [s]",
    "RTF",
)


def table_rows(summary: dict[str, Any]) -> list[list[str]]:
    """One row of strings per terrain, in :data:`TABLE_COLUMNS` order."""
    rows = []
    for t in summary["terrains"]:
        stops = str(t["stops"])
        if t["stop_errors"]:
            stops += " (" + ", ".join(f"{k}: {n}" for k, n in t["stop_errors"].items()) + ")"
        rows.append(
            [
                t["name"],
                f"{t['successes']}/{t['episodes']}",
                _fmt(t["distance_mean"], 1.0, 3),
                _fmt(t["speed_mean"], 1e3, 2),
                _fmt(t["sm_min"], 1e3, 1),
                _fmt(t["sm_median"], 1e3, 1),
                str(t["falls"]),
                stops,
                str(t["failures"]),
                _fmt(t["spring_deflection_mean"], _RAD2DEG, 1),
                _fmt(t["wall_time_mean"], 1.0, 1),
                _fmt(t["real_time_factor_mean"], 1.0, 1),
            ]
        )
    return rows


def format_table(summary: dict[str, Any], markdown: bool = False) -> str:
    """The per-terrain table as aligned text (or a Markdown table)."""
    rows = [list(TABLE_COLUMNS), *table_rows(summary)]
    if markdown:
        lines = ["| " + " | ".join(r) + " |" for r in rows]
        lines.insert(1, "|" + "|".join("---" for _ in TABLE_COLUMNS) + "|")
        return "\n".join(lines)
    widths = [max(len(r[i]) for r in rows) for i in range(len(TABLE_COLUMNS))]
    lines = [
        "  ".join(
            c.ljust(w) if i == 0 else c.rjust(w)
            for i, (c, w) in enumerate(zip(r, widths, strict=True))
        )
        for r in rows
    ]
    lines.insert(1, "-" * len(lines[0]))
    return "\n".join(lines)


def write_outputs(summary: dict[str, Any], out: Path) -> list[Path]:
    """PNG plots and ``report.md`` from ``summary`` and the saved trajectories; their paths."""
    from policies.evaluation import plots

    paths: list[Path] = []
    plot_dir = out / "plots"
    plot_dir.mkdir(exist_ok=True)
    sections = []
    for t in summary["terrains"]:
        rec = next(
            (e for e in summary["episodes"] if e["terrain"] == t["name"] and e["trajectory"]),
            None,
        )
        if rec is None:
            continue
        traj = load_trajectory(out / rec["trajectory"])
        title = f"{t['name']} (episode {rec['episode']}, seed {rec['seed']})"
        figs = {
            "margins": plots.plot_margins,
            "task": plots.plot_task_coordinates,
            "joints": plots.plot_joint_angles,
        }
        made = []
        for kind, fn in figs.items():
            path = plot_dir / f"{t['name']}_{kind}.png"
            fn(traj, path, title=title)
            paths.append(path)
            made.append(path)
        sections.append((t["name"], rec, made))
    bars = plot_dir / "terrains.png"
    plots.plot_terrain_bars(summary, bars)
    paths.append(bars)

    cfg = summary["config"]
    lines = [
        "# bert-crawl evaluate",
        "",
        f"Policy `{cfg['policy']}` on `{cfg['env_id']}`, suite `{cfg['suite']}`, "
        f"{cfg['episodes']} episode(s) per terrain, seed {cfg['seed']}, time limit "
        f"{cfg['time_limit']:g} s, goal {cfg['goal']:g} m. "
        f"Backend {summary['execution']['backend']} with {summary['execution']['workers']} "
        f"worker(s), {summary['execution']['wall_time']:.1f} s wall time"
        + ("." if summary["complete"] else " (**incomplete run**: use `--resume`)."),
        "",
        "Success: the goal distance reached without a fall or a controller stop. SM: the true "
        "stability margin at lift-off (thesis Def. 4.3). defl: mean |motor - joint angle| "
        "(spring deflection). RTF: simulated / wall time.",
        "",
        format_table(summary, markdown=True),
        "",
        f"![across terrains]({bars.relative_to(out).as_posix()})",
        "",
    ]
    failed = [e for e in summary["episodes"] if e["status"] != "success"]
    if failed:
        lines += ["## Episodes that did not succeed", ""]
        lines += [
            f"- `{e['terrain']}` episode {e['episode']} (seed {e['seed']}): "
            f"**{e['status']}**, {e['reason']}"
            for e in failed
        ]
        lines.append("")
    for name, rec, made in sections:
        lines += [
            f"## {name}",
            "",
            f"Episode {rec['episode']}, seed {rec['seed']}: {rec['status']}, {rec['reason']}.",
            "",
        ]
        lines += [f"![{p.stem}]({p.relative_to(out).as_posix()})" for p in made]
        lines.append("")
    videos = [e["video"] for e in summary["episodes"] if e["video"]]
    if videos:
        lines += ["## Video", "", *[f"[{v}]({v})" for v in videos], ""]
    report = out / "report.md"
    report.write_text("\n".join(lines))
    paths.append(report)
    return paths


# --- the run --------------------------------------------------------------------------------------
def _check_positive_int(name: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise EvaluationError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _check_positive_float(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise EvaluationError(f"{name} must be a positive number, got {value!r}")
    if not math.isfinite(value) or value <= 0:
        raise EvaluationError(f"{name} must be a positive number, got {value!r}")
    return float(value)


def evaluate(
    suite: str = DEFAULT_SUITE,
    policy: str = "expert",
    episodes: int = DEFAULT_EPISODES,
    seed: int = 0,
    out: str | Path = DEFAULT_OUT,
    workers: int = DEFAULT_WORKERS,
    ray_address: str | None = None,
    time_limit: float = DEFAULT_TIME_LIMIT,
    goal: float = DEFAULT_GOAL,
    video: bool = False,
    resume: bool = False,
    progress: bool = False,
    plots: bool = True,
    _max_episodes: int | None = None,
    _crash_episode: str | None = None,
    _diverge_episode: str | None = None,
) -> dict[str, Any]:
    """Evaluate ``policy`` over terrain suite ``suite``; returns the ``summary.json`` document.

    ``time_limit`` in s of simulated time, ``goal`` in m. ``workers`` 1 runs in this process,
    more use a process pool; ``ray_address`` (``"local"``, ``"auto"`` or a cluster address)
    uses Ray instead. ``resume`` keeps the episodes already in ``out/episodes.jsonl``.
    Test hooks: ``_max_episodes`` stops after that many new episodes, like an interruption;
    ``_crash_episode`` / ``_diverge_episode`` (``"TERRAIN_INDEX:EPISODE"``, also read from the
    environment variables :data:`CRASH_ENV` / :data:`DIVERGE_ENV`) make that episode's worker
    process die (``os._exit(1)``; in-process runs record an error instead) or its physics
    diverge.
    Raises :class:`EvaluationError` on bad input."""
    try:
        specs = terrains.suite(suite)
    except ValueError as err:
        raise EvaluationError(str(err)) from None
    episodes = _check_positive_int("episodes", episodes, 1)
    seed = _check_positive_int("seed", seed, 0)
    workers = _check_positive_int("workers", workers, 1)
    time_limit = _check_positive_float("time_limit", time_limit)
    goal = _check_positive_float("goal", goal)
    if ray_address is not None:
        try:
            import ray  # noqa: F401
        except ImportError:
            raise EvaluationError(
                "--ray needs Ray: pip install 'bert-gym[ray]' (or pip install 'ray>=2.60')"
            ) from None
    spec = resolve_policy(policy)
    out = Path(out).resolve()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise EvaluationError(f"cannot create output folder {str(out)!r}: {err.strerror}") from None
    config = {
        "suite": suite,
        "policy": spec.name,
        "env_id": spec.env_id,
        "env_kwargs": spec.env_kwargs,
        "episodes": episodes,
        "seed": seed,
        "time_limit": time_limit,
        "goal": goal,
    }
    jsonl = out / EPISODES_FILE
    records: list[dict[str, Any]] = []
    if resume:
        records = _read_partial(out, config)
    else:
        jsonl.write_text("")
        for old in (out / "trajectories", out / "plots"):
            shutil.rmtree(old, ignore_errors=True)
    _write_json(out / RUN_FILE, config)
    (out / "trajectories").mkdir(exist_ok=True)

    crash_key = _crash_episode or os.environ.get(CRASH_ENV)
    diverge_key = _diverge_episode or os.environ.get(DIVERGE_ENV)
    done = {(r["terrain_index"], r["episode"]) for r in records}
    tasks = []
    for ti, terrain in enumerate(specs):
        for ep in range(episodes):
            if (ti, ep) in done:
                continue
            tasks.append(
                EpisodeTask(
                    terrain=terrain["name"],
                    terrain_index=ti,
                    episode=ep,
                    seed=episode_seed(seed, ti, ep),
                    env_id=spec.env_id,
                    env_kwargs={**spec.env_kwargs, "terrain": terrain, "time_limit": time_limit},
                    policy=spec,
                    goal=goal,
                    keep_trajectory=ep == 0,
                    video=video and ti == 0 and ep == 0,
                    crash=crash_key == f"{ti}:{ep}",
                    origin_pid=os.getpid(),
                    diverge=diverge_key == f"{ti}:{ep}",
                )
            )
    if _max_episodes is not None:
        tasks = tasks[:_max_episodes]
    total = len(specs) * episodes
    if ray_address is not None:
        backend, results = "ray", _ray(tasks, workers, ray_address)
    elif workers > 1 and len(tasks) > 1:
        backend, results = "processes", _processes(tasks, workers, out)
    else:
        backend, results = "serial", _serial(tasks)

    start = time.perf_counter()
    execution = {"backend": backend, "workers": workers, "wall_time": 0.0}
    bar = _progress(total, len(records), progress)
    try:
        for result in results:
            records.append(_store(result, out))
            bar.update(1)
            bar.set_postfix_str(f"{result.record['terrain']}: {result.record['status']}")
            execution["wall_time"] = time.perf_counter() - start
            _write_json(
                out / "summary.json",
                build_summary(config, specs, records, execution, complete=False),
            )
    finally:
        bar.close()
    complete = len(records) == total
    summary = build_summary(config, specs, records, execution, complete=complete)
    _write_json(out / "summary.json", summary)
    if plots:
        write_outputs(summary, out)
    return summary


def _progress(total: int, initial: int, enabled: bool) -> Any:
    from tqdm import tqdm

    return tqdm(
        total=total,
        initial=initial,
        unit="episode",
        disable=not enabled,
        file=sys.stderr,
        desc="evaluate",
        dynamic_ncols=True,
    )


def _store(result: EpisodeResult, out: Path) -> dict[str, Any]:
    """Save a result's trajectory and video, append its record to ``episodes.jsonl``."""
    rec = dict(result.record)
    stem = f"{rec['terrain']}_ep{rec['episode']}"
    if result.trajectory is not None:
        path = out / "trajectories" / f"{stem}.npz"
        save_trajectory(result.trajectory, path)
        rec["trajectory"] = path.relative_to(out).as_posix()
    if result.video is not None:
        path = out / f"{stem}.mp4"
        path.write_bytes(result.video)
        rec["video"] = path.name
    with open(out / EPISODES_FILE, "a") as f:
        f.write(json.dumps(rec, allow_nan=False) + "\n")
        f.flush()
        os.fsync(f.fileno())
    return rec


def _read_partial(out: Path, config: dict[str, Any]) -> list[dict[str, Any]]:
    """Records of a previous run in ``out`` with the same configuration (for --resume)."""
    run_file = out / RUN_FILE
    if not run_file.is_file():
        return []
    previous = json.loads(run_file.read_text())
    if previous != config:
        changed = sorted(k for k in config if previous.get(k) != config[k])
        raise EvaluationError(
            f"--resume: {out} holds a run with other settings ({', '.join(changed)}); "
            "use the same arguments or another --out"
        )
    records = {}
    jsonl = out / EPISODES_FILE
    if jsonl.is_file():
        for line in jsonl.read_text().splitlines():
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue  # a line cut short by the interruption
            records[(rec["terrain_index"], rec["episode"])] = rec
    # rewrite without the torn line, so appends start on a clean line
    jsonl.write_text("".join(json.dumps(r) + "\n" for r in records.values()))
    return list(records.values())


# --- command line --------------------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``bert-crawl evaluate``."""
    parser.add_argument(
        "--suite",
        default=DEFAULT_SUITE,
        help=f"terrain suite, one of {', '.join(terrains.SUITES)} (default {DEFAULT_SUITE})",
    )
    parser.add_argument(
        "--policy",
        default="expert",
        help="'expert' (the thesis controller) or a stable-baselines3 .zip with a sidecar .json",
    )
    parser.add_argument("--episodes", type=int, default=DEFAULT_EPISODES, help="per terrain")
    parser.add_argument("--seed", type=int, default=0, help="run seed (>= 0)")
    parser.add_argument("--out", default=DEFAULT_OUT, help=f"output folder ({DEFAULT_OUT})")
    parser.add_argument(
        "--workers", type=int, default=DEFAULT_WORKERS, help="parallel processes (1: serial)"
    )
    parser.add_argument(
        "--ray",
        metavar="ADDRESS",
        default=None,
        help="run on Ray: 'local' starts a local instance, 'auto' joins a running one "
        "(or starts one), else a cluster address",
    )
    parser.add_argument(
        "--time-limit",
        type=float,
        default=DEFAULT_TIME_LIMIT,
        help=f"simulated seconds per episode ({DEFAULT_TIME_LIMIT:g})",
    )
    parser.add_argument(
        "--goal", type=float, default=DEFAULT_GOAL, help=f"success distance, m ({DEFAULT_GOAL:g})"
    )
    parser.add_argument("--video", action="store_true", help="save an MP4 of the first episode")
    parser.add_argument(
        "--resume", action="store_true", help="continue a partial run in the same --out"
    )


def run(args: argparse.Namespace) -> int:
    """``bert-crawl evaluate``: returns the exit status (2 on bad input)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        summary = evaluate(
            suite=args.suite,
            policy=args.policy,
            episodes=args.episodes,
            seed=args.seed,
            out=args.out,
            workers=args.workers,
            ray_address=args.ray,
            time_limit=args.time_limit,
            goal=args.goal,
            video=args.video,
            resume=args.resume,
            progress=True,
        )
    except EvaluationError as err:
        print(f"bert-crawl evaluate: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            f"bert-crawl evaluate: interrupted; finished episodes are in {args.out}/"
            f"{EPISODES_FILE}, rerun with --resume",
            file=sys.stderr,
        )
        return 130
    print(format_table(summary))
    out = Path(args.out)
    print(f"\nsummary: {out / 'summary.json'}  report: {out / 'report.md'}")
    return 0 if summary["complete"] else 1
