"""One episode of an evaluation: the task a worker runs, the record it returns, its outcome
(:func:`classify`, the project's one definition of success: a course crossed) and the trajectory
it may keep on disk (``.npz``). Units m, s, rad."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from policies.crawl.gait import Error, Phase
from policies.harness import Trajectory
from policies.saved import PolicySpec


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
    goal: float  # m of trunk travel along +x that cross the course (courses.crossing_goal)
    keep_trajectory: bool
    video: bool
    marker_dir: str | None = None  # the process pool marks running episodes here
    course_end: float | None = None  # world x where the course's obstacles end, m

    @property
    def key(self) -> str:
        return f"{self.terrain_index}:{self.episode}"


@dataclasses.dataclass
class EpisodeResult:
    """A worker's answer: the JSON record, and the trajectory / MP4 bytes if asked for."""

    record: dict[str, Any]
    trajectory: Trajectory | None = None
    video: bytes | None = None


def _finite_or_none(x: float) -> float | None:
    return float(x) if x is not None and math.isfinite(float(x)) else None


def failed_record(task: EpisodeTask, status: str, reason: str) -> dict[str, Any]:
    """The record of an episode that did not finish (``crashed``, ``error``)."""
    rec = _base_record(task)
    rec.update(status=status, reason=reason)
    return rec


def _base_record(task: EpisodeTask) -> dict[str, Any]:
    # the expert's parameters (``--param``) only when there are any: records stay as they were
    told = {"policy_params": task.policy.params} if task.policy.params else {}
    return {
        "terrain": task.terrain,
        "terrain_index": task.terrain_index,
        "episode": task.episode,
        "seed": task.seed,
        "env_id": task.env_id,
        "env_kwargs": task.env_kwargs,
        "policy": task.policy.name,
        **told,
        "goal": task.goal,
        "course_end": task.course_end,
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
        "other_losses": 0,
        "other_sm_min": None,
        "shank_contacts": 0,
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
    """Status (one of :data:`STATUSES`) and a one-line reason for a finished episode.

    ``success`` is a crossing: the trunk travelled ``goal`` m along +x (for a course,
    :func:`policies.evaluation.courses.crossing_goal`) within the episode's time limit, without a
    fall (the env terminated), a physics divergence or a controller stop. Every success rate in
    the project (``bert-crawl evaluate``, ``bert-crawl train``'s end-of-training check, the
    collector's crossings) is this one; an env made with ``terminate_on_success`` ends the
    episode there itself (terminated, ``info["is_success"]``), which is a success too."""
    stopped = traj.error != 0 or (traj.phase.size > 0 and traj.phase[-1] == Phase.STOP)
    if traj.physics_warning and traj.terminated:
        return "diverged", f"physics diverged at t = {traj.sim_time:.2f} s"
    crossed_here = traj.is_success and traj.distance >= goal  # the env ended it on the goal
    if traj.terminated and not crossed_here:
        return "fall", f"terminated (trunk down or tilted) at t = {traj.sim_time:.2f} s"
    if stopped:
        name = Error(traj.error).name if traj.error in Error._value2member_map_ else "?"
        return "stop", f"controller stopped with error {traj.error} ({name})"
    if traj.distance >= goal:
        return "success", f"crossed: {goal:.3f} m of trunk travel at t = {traj.sim_time:.1f} s"
    return "timeout", f"{traj.distance:.3f} m of the {goal:.3f} m goal in {traj.sim_time:.1f} s"


def episode_record(task: EpisodeTask, traj: Trajectory) -> dict[str, Any]:
    """The JSON record of one finished episode (units m, s, rad)."""
    status, reason = classify(traj, task.goal)
    margins = [float(m) for m in traj.margins if math.isfinite(m)]
    # the expert's losses of contact that were not its step's lift-off (a foot slipping off an
    # edge, or leaving before it was unloaded): true SM then, m
    others = [
        float(r["margin"]) for r in traj.unplanned_contact_losses if math.isfinite(r["margin"])
    ]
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
        other_losses=len(others),
        other_sm_min=min(others) if others else None,
        shank_contacts=len(traj.shank_contacts),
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
