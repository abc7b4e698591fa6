"""Actuation as on a robot: commands that arrive late and pushes on the trunk (the env's
``action_delay=`` and ``push=``), drawn from the env's RNG.

* :class:`ActionDelay`: the servos receive the command of ``steps`` control steps ago (a
  bus and servo latency of whole control steps); until then, the command the episode started
  with.
* :class:`Pushes`: a horizontal force of ``force`` N on the trunk's centre of mass, in a direction
  drawn uniformly, for ``duration`` s, starting after a pause drawn uniformly in ``interval``
  s (from the reset, then from each push's start), as legged_gym's and Isaac Lab's
  ``push_robot`` (which set a velocity instead of a force). The force acts over whole control
  steps: those that start within ``duration`` of the push's start.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

NO_FORCE = (0.0, 0.0, 0.0)  # N, what info["push"] reports without a push


class ActionDelay:
    """A FIFO of ``steps`` commands between the agent and the servos."""

    def __init__(self, steps: int) -> None:
        self.steps = steps
        self._queue: deque[np.ndarray] = deque()

    def reset(self, command: np.ndarray) -> None:
        """Start an episode: the first ``steps`` applied commands are ``command``."""
        self._queue = deque([np.array(command, dtype=float)] * self.steps)

    def __call__(self, action: np.ndarray) -> np.ndarray:
        """The command to apply now, when ``action`` is the agent's."""
        self._queue.append(action)
        return self._queue.popleft()

    def state(self) -> list[list[float]]:
        """The commands in flight (oldest first), for pickling."""
        return [a.tolist() for a in self._queue]

    def set_state(self, queue: list[list[float]]) -> None:
        self._queue = deque(np.array(a, dtype=float) for a in queue)


@dataclass(frozen=True)
class PushSpec:
    """``push=``: ``force`` N, ``duration`` s, ``interval`` [lo, hi] s between push starts."""

    force: float
    duration: float
    interval: tuple[float, float]


class Pushes:
    """The push schedule of one episode."""

    def __init__(self, spec: PushSpec) -> None:
        self.spec = spec
        self._next = math.inf  # s, start of the next push
        self._end = -math.inf  # s, end of the push acting
        self._force = NO_FORCE

    def reset(self, rng: np.random.Generator, time: float) -> None:
        """Start an episode at ``time`` (s): the first push after a pause drawn in ``interval``."""
        self._next = time + float(rng.uniform(*self.spec.interval))
        self._end = -math.inf
        self._force = NO_FORCE

    def force(self, rng: np.random.Generator, time: float) -> tuple[float, float, float]:
        """The force (N, world ``[x, y, z]``) over the control step that starts at ``time`` (s);
        a push starting now draws its direction, then the pause before the next one."""
        if time >= self._next - 1e-9:
            angle = float(rng.uniform(0.0, 2.0 * math.pi))
            f = self.spec.force
            self._force = (f * math.cos(angle), f * math.sin(angle), 0.0)
            self._end = self._next + self.spec.duration
            self._next += float(rng.uniform(*self.spec.interval))
        if time < self._end - 1e-9:
            return self._force
        return NO_FORCE

    def state(self) -> list[float]:
        """The schedule, for pickling."""
        return [self._next, self._end, *self._force]

    def set_state(self, state: list[float]) -> None:
        self._next, self._end, *force = state
        self._force = tuple(force)
