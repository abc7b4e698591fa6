"""What makes one ``BertCrawl-v0`` episode's robot differ from the nominal one: the robot drawn
at reset (:mod:`bert_gym.randomize`, written into the model by :mod:`bert_gym.model_edit`), the
sensors' noise (:mod:`bert_gym.sensors`), the command latency and the pushes
(:mod:`bert_gym.disturbances`). The env holds one :class:`Variations` and asks it at reset and at
every step; with the defaults it draws nothing and changes nothing.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from bert_gym import model as bert_model
from bert_gym.disturbances import NO_FORCE, ActionDelay, Pushes, PushSpec
from bert_gym.model_edit import ModelEditor
from bert_gym.randomize import Randomizer
from bert_gym.robot import GEOMETRY_FIELDS, Robot
from bert_gym.sensors import SensorNoise


class Variations:
    """The nominal robot (``robot=``), how it is varied per episode, and the robot in force."""

    def __init__(
        self,
        nominal: Robot,
        randomizer: Randomizer | None = None,
        noise: SensorNoise | None = None,
        delay: int = 0,
        push: PushSpec | None = None,
    ) -> None:
        self.nominal = nominal
        self.randomizer = randomizer
        self.noise = noise if noise is not None and noise.active else None
        self.delay = ActionDelay(delay) if delay else None
        self.pushes = Pushes(push) if push is not None else None
        self._editor: ModelEditor | None = None
        self._set_robot(nominal)

    def bind(
        self,
        model: mujoco.MjModel,
        actuation: str,
        physics_name: str,
        grid: bert_model.HeightfieldGrid,
    ) -> None:
        """Edit ``model`` (compiled from :attr:`nominal` on ``grid``) when a robot is drawn."""
        self._grid, self._physics = grid, physics_name
        if self.randomizer is not None:
            self._editor = ModelEditor(model, self.nominal, actuation, physics_name)

    def _set_robot(self, robot: Robot) -> None:
        self.robot = robot
        self._info = robot.to_dict()

    def draw(
        self, data: mujoco.MjData, rng: np.random.Generator, actuation: str
    ) -> tuple[bert_model.StandingPose, np.ndarray, bool] | None:
        """At reset: draw a robot from ``rng``, write it into the model and return its standing
        pose, ``home`` qpos (also written into the model's keyframe) and whether the model was
        copied in anew (other geometry: place the terrain again); None without randomisation.
        ``data`` is scratch: set the state afterwards."""
        if self.randomizer is None:
            return None
        robot = self.randomizer.draw(rng, self.nominal)
        return self._apply(data, robot, actuation)

    def _apply(
        self, data: mujoco.MjData, robot: Robot, actuation: str
    ) -> tuple[bert_model.StandingPose, np.ndarray, bool]:
        editor = self._editor
        if any(getattr(robot, n) != getattr(self.nominal, n) for n in GEOMETRY_FIELDS):
            editor.rebuild(robot, self._grid, self._physics)
            copied = True
        else:
            copied = editor.apply(data, robot)
        self._set_robot(robot)
        pose = bert_model.standing_pose(robot=robot)
        qpos, ctrl = bert_model.home_state(pose, actuation)
        home = editor.model.key("home")
        home.qpos[:] = qpos
        home.ctrl[:] = ctrl
        return pose, np.array(qpos), copied

    def start(self, command: np.ndarray, rng: np.random.Generator, time: float) -> None:
        """At reset, after the state is set: the servos' first commands are ``command``, the
        pushes are scheduled from ``time`` (s), the sensors draw from ``rng``."""
        if self.noise is not None:
            self.noise.rng = rng
        if self.delay is not None:
            self.delay.reset(command)
        if self.pushes is not None:
            self.pushes.reset(rng, time)

    def push(
        self, data: mujoco.MjData, rng: np.random.Generator, trunk: int
    ) -> tuple[float, float, float]:
        """The push (N, world) over the control step starting now, written into ``data``'s
        ``xfrc_applied`` of the body ``trunk``; zero, with no write, without ``push=``."""
        if self.pushes is None:
            return NO_FORCE
        force = self.pushes.force(rng, float(data.time))
        data.xfrc_applied[trunk, :3] = force
        return force

    def info(self) -> dict[str, Any]:
        """``info["robot"]``: the parameters in force (plain JSON, a fresh dict)."""
        info = dict(self._info)
        info["com_offset"] = list(info["com_offset"])
        info["trunk_size"] = list(info["trunk_size"])
        return info

    # --- pickling -------------------------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        """The robot in force, the commands in flight and the push schedule."""
        return {
            "robot": self.robot.to_dict(),
            "delay": None if self.delay is None else self.delay.state(),
            "pushes": None if self.pushes is None else self.pushes.state(),
        }

    def set_state(self, state: dict[str, Any], data: mujoco.MjData, actuation: str) -> None:
        """Restore :meth:`state` (the robot into the bound model; then place the terrain and
        set the physics state)."""
        robot = self.nominal.with_overrides(state["robot"])
        if robot != self.nominal:
            self._apply(data, robot, actuation)
        if self.delay is not None:
            self.delay.set_state(state["delay"])
        if self.pushes is not None:
            self.pushes.set_state(state["pushes"])
