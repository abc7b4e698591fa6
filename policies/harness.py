"""Run a policy in BertCrawl-v0 and record what the thesis' figures show.

One episode gives a :class:`Trajectory`: time, the controller's phase, the task coordinates
(measured from the observation and desired by the controller), joint and motor angles, contact
forces, the true stability margin at every lift-off (Def. 4.3, Figs. 5.6, 5.9, 5.13) and the
episode's outcome. Used by the tests, the figure script (:mod:`policies.evaluation.plots`) and
evaluation.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
from bert_gym import observation
from policies.crawl.gait import Phase
from policies.crawl.policy import CrawlPolicy

LIFTOFF_DEBOUNCE = 0.1  # s a foot must stay off the ground for its lift-off to count


def _inner_expert(env: gym.Env) -> Any:
    """The expert controller inside ``env`` (the residual env's), or None."""
    try:
        return env.get_wrapper_attr("expert_controller")
    except (AttributeError, TypeError):  # no such wrapper, or not reset yet
        return None


class ExpertGait(NamedTuple):
    """What the expert does while an action runs, as far as the lift-off count needs it: its
    ``phase`` (:class:`policies.crawl.fsm.Phase`), ``selected_leg``, whether the overlapped
    unload ramp runs (``unloading``) and the stability margin it planned (``planned_sm``, m)."""

    phase: int
    selected_leg: int
    unloading: bool
    planned_sm: float

    @classmethod
    def of(cls, telemetry: Any) -> ExpertGait:
        """The gait of a :class:`policies.crawl.gait.Telemetry`."""
        t = telemetry
        return cls(t.phase, t.selected_leg, t.unloading, t.planned_sm)

    def steps_with(self, leg: int) -> bool:
        """Whether ``leg`` leaving the ground is this gait's step: the selected leg in Unload or
        Step, or in Move CoG once the overlapped unload ramp runs."""
        phase = self.phase
        unloading = phase == Phase.MOVE_COG and self.unloading
        return (phase in (Phase.UNLOAD, Phase.STEP) or unloading) and self.selected_leg == leg


def touching(info: dict[str, Any]) -> np.ndarray:
    """Per leg: its foot, thigh or shank touches the terrain (4 bools)."""
    return np.asarray(info["contact"], dtype=bool) | np.asarray(info["shank_contact"], dtype=bool)


@dataclass
class Trajectory:
    """Recorded episode. Arrays have one row per control step; units m, rad, N, s."""

    time: np.ndarray
    phase: np.ndarray
    task: np.ndarray  # measured task coordinates [x_b, z_b, roll, pitch, d1..d4]
    pose_des: np.ndarray  # controller's desired [x, z, roll, pitch] in its ground frame
    task_des: np.ndarray  # controller's desired [x_b, z_b, roll, pitch] as in ``task``
    trunk_position: np.ndarray  # true, world
    joint_angles: np.ndarray
    motor_angles: np.ndarray
    contact_forces: np.ndarray
    liftoffs: list[dict[str, Any]] = field(default_factory=list)
    distance: float = 0.0
    terminated: bool = False
    truncated: bool = False
    is_success: bool = False  # the env's info["is_success"] at the end: the course crossed
    physics_warning: bool = False
    error: int = 0
    steps: int = 0
    wall_time: float = 0.0
    sim_time: float = 0.0
    reward: float = 0.0
    # expert only: feet that left the ground outside their own step (records as liftoffs)
    unplanned_contact_losses: list[dict[str, Any]] = field(default_factory=list)
    # a thigh or shank began to touch the terrain: time, leg, whether its foot was down then
    shank_contacts: list[dict[str, Any]] = field(default_factory=list)

    @property
    def margins(self) -> np.ndarray:
        """True stability margins at lift-off, m."""
        return np.array([lo["margin"] for lo in self.liftoffs])

    @property
    def speed(self) -> float:
        """Mean forward speed, m/s."""
        return self.distance / self.sim_time if self.sim_time > 0 else 0.0


def run_episode(
    env: gym.Env,
    policy: Any | None = None,
    seed: int | None = 0,
    until: Callable[[dict[str, Any]], bool] | None = None,
) -> Trajectory:
    """Run ``policy`` (default: the expert :class:`CrawlPolicy`) for one episode of ``env``.

    ``until(info)`` may end the episode early (e.g. a goal distance reached). A lift-off is a
    control step in which a leg that touched the ground has left it while the three others
    stay down, and which stays up for ``LIFTOFF_DEBOUNCE`` s (an unloaded foot chatters on the
    ground). A leg touches the ground with its foot (``info["contact"]``) or its thigh or
    shank (``info["shank_contact"]``): a foot held up by its shank on a block's edge has not
    lifted off (its load is on the shank), and each time a thigh or shank begins to touch the
    terrain is recorded in ``shank_contacts``. All is read from ``info`` alone so that any
    policy is measured alike, except that
    for the expert only the leg it is stepping with counts, in Unload or Step, or in Move CoG
    once its overlapped unload ramp runs (``GaitParams.unload_overlap``); other losses of
    contact (a foot slipping off an edge, a foot that leaves before it is unloaded) are
    counted in ``unplanned_contact_losses``. A policy on an env with the expert inside
    (``BertCrawlResidual-v0``: its ``expert_controller``) is counted by that expert's phases
    alike, so that a residual and the expert are measured the same way. Its record holds the
    time, the leg, the true margin then (Def. 4.3) and, for the expert, the planned one.
    """
    policy = CrawlPolicy() if policy is None else policy
    expert = isinstance(policy, CrawlPolicy)
    obs, info = env.reset(seed=seed)
    inner = None if expert else _inner_expert(env)  # the expert inside a residual env
    sim = env.unwrapped
    rows = _Rows()
    contacts = _ContactLog(info, max(1, round(LIFTOFF_DEBOUNCE / sim.dt)))
    state = None
    terminated = truncated = False
    total_reward = 0.0
    start = time.perf_counter()
    t = 0.0
    first = np.array([True])  # the policy's first call of the episode: it starts over
    while not (terminated or truncated):
        action, state = policy.predict(obs, state=state, episode_start=first, deterministic=True)
        first = np.array([False])
        tel = policy.telemetry[0] if expert else None
        # what the (inner) expert does while this action runs, for the lift-off count
        source = tel if expert else (None if inner is None else inner.telemetry)
        gait = None if source is None else ExpertGait.of(source)
        obs, reward, terminated, truncated, info = env.step(action)
        total_reward += float(reward)
        t += sim.dt
        rows.add(t, obs, info, tel)
        contacts.update(t, info, gait)
        if until is not None and until(info):
            break
    wall = time.perf_counter() - start
    last = policy.telemetry[0] if expert else None
    return Trajectory(
        **rows.arrays(),
        liftoffs=contacts.liftoffs,
        distance=float(info["distance"]),
        terminated=bool(terminated),
        truncated=bool(truncated),
        is_success=bool(info.get("is_success", False)),
        physics_warning=bool(info["physics_warning"]),
        error=int(info.get("expert_error", 0)) if last is None else int(last.error),
        steps=0 if last is None else int(last.step_count),
        wall_time=wall,
        sim_time=t,
        reward=total_reward,
        unplanned_contact_losses=contacts.unplanned,
        shank_contacts=contacts.shank_contacts,
    )


_ARRAYS = (
    "time",
    "phase",
    "task",
    "pose_des",
    "task_des",
    "trunk_position",
    "joint_angles",
    "motor_angles",
    "contact_forces",
)  # Trajectory's per-step arrays


class _Rows:
    """The per-step rows of a :class:`Trajectory`'s arrays."""

    _TASK = observation.STRUCTURE["task_coordinates"]
    _JOINTS = observation.STRUCTURE["joint_angles"]
    _MOTORS = observation.STRUCTURE["motor_angles"]

    def __init__(self) -> None:
        self._rows: dict[str, list] = {name: [] for name in _ARRAYS}

    def add(self, t: float, obs: np.ndarray, info: dict[str, Any], tel: Any | None) -> None:
        """One control step: the observation and info after it, the expert's telemetry (None:
        not the expert) of the action that led there."""
        rows = self._rows
        rows["time"].append(t)
        rows["phase"].append(-1 if tel is None else tel.phase)
        rows["task"].append(obs[self._TASK].copy())
        rows["pose_des"].append(np.full(4, np.nan) if tel is None else tel.pose_des.copy())
        rows["task_des"].append(np.full(4, np.nan) if tel is None else tel.task_des.copy())
        rows["trunk_position"].append(info["trunk_position"].copy())
        rows["joint_angles"].append(obs[self._JOINTS].copy())
        rows["motor_angles"].append(obs[self._MOTORS].copy())
        rows["contact_forces"].append(info["contact_forces"].copy())

    def arrays(self) -> dict[str, np.ndarray]:
        """The rows as :class:`Trajectory`'s arrays, by field name."""
        return {name: np.array(rows) for name, rows in self._rows.items()}


class _ContactLog:
    """Lift-offs, other losses of contact and shank contacts, from each step's ``info`` (see
    :func:`run_episode`): a leg that left the ground while the three others stay down is a
    candidate lift-off, which counts once it stayed up ``debounce`` control steps."""

    def __init__(self, info: dict[str, Any], debounce: int) -> None:
        self._debounce = debounce
        self._in_contact = touching(info)
        self._shank = np.asarray(info["shank_contact"], dtype=bool)
        self._off_steps = np.full(len(self._in_contact), -1)  # steps since it left, -1: down
        self._pending: dict[int, dict[str, Any]] = {}
        self.liftoffs: list[dict[str, Any]] = []
        self.unplanned: list[dict[str, Any]] = []
        self.shank_contacts: list[dict[str, Any]] = []

    def update(self, t: float, info: dict[str, Any], gait: ExpertGait | None) -> None:
        """The step that ended at ``t`` s with ``info``, the expert doing ``gait`` (None: no
        expert, any leg's lift-off counts)."""
        contact = touching(info)
        for leg in np.flatnonzero(info["shank_contact"] & ~self._shank):
            down = bool(info["contact"][leg])
            self.shank_contacts.append({"time": t, "leg": int(leg), "foot_down": down})
        self._shank = np.asarray(info["shank_contact"], dtype=bool)
        left = self._in_contact & ~contact
        leg = int(np.flatnonzero(left)[0]) if left.sum() == 1 else -1
        if leg >= 0 and contact.sum() == 3:  # a candidate lift-off
            self._pending[leg] = {
                "time": t,
                "leg": leg,
                "margin": float(info["stability_margin"]),
                "planned": float("nan") if gait is None else float(gait.planned_sm),
                "stepping": gait is None or gait.steps_with(leg),
            }
            self._off_steps[leg] = 0
        off = self._off_steps
        self._off_steps = np.where(contact, -1, np.where(off >= 0, off + 1, -1))
        for leg_up in np.flatnonzero(self._off_steps >= self._debounce):
            record = self._pending.pop(int(leg_up), None)  # stayed up: a step, not chatter
            if record is not None and record.pop("stepping"):
                self.liftoffs.append(record)
            elif record is not None:  # the expert did not lift it (a foot slipping off an edge)
                self.unplanned.append(record)
        for leg_down in np.flatnonzero(contact):
            self._pending.pop(int(leg_down), None)
        self._in_contact = contact
