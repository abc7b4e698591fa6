"""Faults injected into evaluation workers through ``evaluate(runner=...)``: a worker process
that dies, an episode whose physics diverges. Module-level functions (used through
``functools.partial``) so that the process pool and Ray can pickle them."""

from __future__ import annotations

import os
from typing import Any

from policies.evaluation import episodes
from policies.evaluation.records import EpisodeResult, EpisodeTask

DIVERGE_STEP = 5  # control step at which the physics is corrupted
DIVERGE_QVEL = 1e12  # rad/s or m/s, far beyond MuJoCo's mjMAXVAL (1e10)


class _Diverging:
    """Env proxy that writes absurd velocities at step ``DIVERGE_STEP``, so MuJoCo diverges."""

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
        if self.steps == DIVERGE_STEP:
            self.env.unwrapped.data.qvel[:] = DIVERGE_QVEL
        return self.env.step(action)


def faulty(
    task: EpisodeTask, crash: str | None = None, diverge: str | None = None, parent: int = 0
) -> EpisodeResult:
    """:func:`episodes.run_task`, except that episode ``crash`` (``"TERRAIN:EPISODE"``) kills
    its worker process (never the process ``parent``) and episode ``diverge`` diverges."""
    if task.key == crash and os.getpid() != parent:
        os._exit(1)
    if task.key != diverge:
        return episodes.run_task(task)
    make_env = episodes.make_env
    episodes.make_env = lambda *a, **k: _Diverging(make_env(*a, **k))
    try:
        return episodes.run_task(task)
    finally:
        episodes.make_env = make_env
