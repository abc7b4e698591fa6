"""Run one evaluation episode: build the env, run the policy until the goal, a fall, a stop or the
time limit, optionally record a video; and :func:`replay` a ``summary.json`` record."""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from policies.crawl.gait import Phase
from policies.evaluation.records import (
    EpisodeResult,
    EpisodeTask,
    episode_record,
    failed_record,
)
from policies.harness import Trajectory, run_episode
from policies.saved import PolicySpec, load_policy, resolve_policy

VIDEO_SIZE = (320, 240)  # pixels, width x height of --video
VIDEO_FPS = 25  # frames per second of the MP4
VIDEO_SPEEDUP = 5.0  # simulated seconds per second of video (Bert walks ~3 mm/s)


def make_env(env_id: str, env_kwargs: dict[str, Any], **extra: Any) -> Any:
    """``gym.make(env_id, **env_kwargs, **extra)`` (``import bert_gym`` registers the envs)."""
    import gymnasium as gym

    import bert_gym  # noqa: F401

    return gym.make(env_id, **env_kwargs, **extra)


def stop_condition(policy: Any, goal: float) -> Callable[[dict[str, Any]], bool]:
    """``until`` for run_episode: the goal is reached, or the expert stopped for good (the
    policy itself, or the expert inside a residual env, ``info["expert_phase"]``)."""
    expert = hasattr(policy, "telemetry")

    def until(info: dict[str, Any]) -> bool:
        if info["distance"] >= goal or info.get("expert_phase") == Phase.STOP:
            return True
        return bool(expert and policy.telemetry and policy.telemetry[0].phase == Phase.STOP)

    return until


def run_task(task: EpisodeTask) -> EpisodeResult:
    """Run one episode (in a worker or in this process) and describe it; an exception becomes
    an ``error`` record."""
    if task.marker_dir is not None:
        Path(task.marker_dir, task.key.replace(":", "_")).touch()
    try:
        policy = load_policy(task.policy)
        frames: list[np.ndarray] = []
        extra = {}
        if task.video:
            extra = dict(render_mode="rgb_array", width=VIDEO_SIZE[0], height=VIDEO_SIZE[1])
        env = make_env(task.env_id, task.env_kwargs, **extra)
        until = stop_condition(policy, task.goal)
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
        reason = f"{type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}"
        return EpisodeResult(failed_record(task, "error", reason))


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

    ``policy`` defaults to the record's (the expert with its ``policy_params``, or the model
    file it names)."""
    if policy is None:
        policy = (
            load_policy(PolicySpec("expert", params=record.get("policy_params", {})))
            if record["policy"] == "expert"
            else load_policy(resolve_policy(record["policy"]))
        )
    env = make_env(record["env_id"], record["env_kwargs"])
    try:
        return run_episode(
            env, policy, seed=record["seed"], until=stop_condition(policy, record["goal"])
        )
    finally:
        env.close()
