"""``CrawlPolicy``: the thesis controller behind stable-baselines3's ``predict`` signature."""

from __future__ import annotations

from dataclasses import asdict, replace
from typing import Any

import numpy as np

from bert_gym import observation
from bert_gym import robot as bert
from policies.crawl import pace_tables
from policies.crawl.gait import CrawlController, GaitParams, Telemetry
from policies.crawl.pace import PACE_FIELDS
from policies.crawl.pace_tables import PaceTable


class CrawlPolicy:
    """Deterministic reference policy: the static crawl gait of thesis ch. 4 on the virtual
    equilibrium of ch. 3, acting on BertCrawl-v0 observations only.

    ``predict(obs, state, episode_start, deterministic)`` follows stable-baselines3, so
    ``evaluate_policy`` and dataset collectors take it as it is. ``obs`` may be one observation
    ``(38,)`` or a batch ``(n, 38)``. The policy is stateful by itself: with ``state=None`` it
    uses its own per-environment controllers (made at the first call, made anew when the batch
    size changes), so the plain loop ``action, _ = policy.predict(obs)`` walks. ``state``, the
    list of controllers a previous call returned, may be passed back instead (as SB3's
    ``evaluate_policy`` does). ``episode_start`` (n bools) resets the controllers of
    environments that just reset; :meth:`reset` resets them all (call it, or pass
    ``episode_start``, when a new episode begins). The returned state is the list of
    controllers used, updated in place. Telemetry of the last call: :attr:`telemetry` (one
    :class:`Telemetry` per env).

    Keyword arguments override :class:`policies.crawl.gait.GaitParams` (thesis defaults, e.g.
    ``sm_threshold=0.03`` m); ``actuation="ideal"`` drops the servo-compliance correction for
    ``BertCrawl-v0(actuation="ideal")``.

    **Robot.** ``robot`` takes what ``BertCrawl-v0``'s ``robot=`` takes
    (:func:`bert_gym.robot.resolve`: None or ``"thesis"`` for the thesis' Bert, another preset
    name such as ``"hardware_2023"``, a dict of field overrides, or a
    :class:`bert_gym.robot.Robot`) and is the robot the controller's model is of: its leg
    lengths, shoulders, knee configuration (Tab. 2.3), masses, foot radius and springs enter the
    kinematics (ch. 2), the virtual equilibrium (ch. 3, eq. 3.9), the planner (eq. 4.4, Algs.
    2-3) and the swing (Fig. 4.21); its ``servo_kp`` is the servo-compliance correction's gain
    unless ``servo_kp`` is given (or ``actuation="ideal"``). The default is today's controller
    bit for bit. :attr:`robot` is the resolved value.

    **Pace.** The observation's speed command (``command_velocity``, m/s) sets the gait's timing
    and stride (:func:`policies.crawl.pace.pace`): 0 stands still, up to
    :data:`policies.crawl.pace.MAX_SPEED` (8.1 mm/s on flat ground) the planned speed is the
    command, above it the pace is clamped; ``telemetry[i].planned_speed`` and ``.pace_clamped``
    report it. A pace parameter (:data:`policies.crawl.pace.PACE_FIELDS`) given as a keyword is
    pinned to that value; ``follow_command=False`` keeps all parameters as given (the thesis
    gait at the defaults, walking whenever the command is > 0). ``pace_table`` (what
    :func:`policies.crawl.pace_tables.load` takes: None for the thesis' Bert's table, a shipped
    table's name, a JSON path or a :class:`policies.crawl.pace_tables.PaceTable`) is the table
    the command is read on; a table measured on another robot than ``robot`` raises
    ``ValueError``, and the keywords it was measured with (``PaceTable.params``) apply unless
    given here. :attr:`pace_table` is the loaded table.
    """

    def __init__(
        self,
        actuation: str = "sea",
        robot: bert.Robot | str | dict[str, Any] | None = None,
        pace_table: PaceTable | str | dict[str, Any] | None = None,
        **params: Any,
    ) -> None:
        if actuation not in ("sea", "ideal"):
            raise ValueError(f"actuation must be 'sea' or 'ideal', got {actuation!r}")
        resolved = bert.resolve(robot)
        # a robot equal to the thesis' is the thesis' object: the nominal fast paths and caches
        self.robot: bert.Robot = bert.THESIS if resolved == bert.THESIS else resolved
        self.pace_table = pace_tables.load(pace_table)
        if pace_table is not None and bert.resolve(self.pace_table.robot) != self.robot:
            raise ValueError(
                f"pace_table was measured on robot {self.pace_table.robot!r}; this policy's "
                "robot differs (pass the same robot=)"
            )
        base = GaitParams()
        if actuation == "ideal":
            base = replace(base, servo_kp=None)
        elif self.robot is not bert.THESIS:
            base = replace(base, servo_kp=self.robot.servo_kp)
        unknown = set(params) - set(asdict(base))
        if unknown:
            raise ValueError(
                f"unknown CrawlPolicy parameter(s) {sorted(unknown)}; known: {sorted(asdict(base))}"
            )
        self.params = replace(base, **{**self.pace_table.params, **params})
        self.actuation = actuation
        self.pinned = frozenset(params) & frozenset(PACE_FIELDS)
        self.new_controller()  # a gait must exist for them (ValueError)
        self.telemetry: list[Telemetry] = []
        self._controllers: list[CrawlController] = []  # used when predict gets no state

    def reset(self) -> None:
        """Start a new episode in every environment of the policy's own controllers."""
        for controller in self._controllers:
            controller.reset()

    def new_controller(self) -> CrawlController:
        """A fresh controller with this policy's parameters and robot."""
        return CrawlController(self.params, self.pinned, self.robot, self.pace_table)

    def predict(
        self,
        observation_: np.ndarray,
        state: list[CrawlController] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, list[CrawlController]]:
        """Servo commands for ``observation_`` (rad, float32, same batch shape) and the state."""
        obs = np.asarray(observation_, dtype=np.float64)
        single = obs.ndim == 1
        batch = obs[None] if single else obs
        if batch.ndim != 2 or batch.shape[1] != observation.SIZE:
            raise ValueError(
                f"observation must have shape ({observation.SIZE},) or (n, {observation.SIZE}), "
                f"got {obs.shape}"
            )
        n = batch.shape[0]
        if state is None:
            if len(self._controllers) != n:
                self._controllers = [self.new_controller() for _ in range(n)]
            state = self._controllers
        if len(state) != n:
            raise ValueError(f"state holds {len(state)} controllers for a batch of {n}")
        if episode_start is not None:
            for i, start in enumerate(np.asarray(episode_start, dtype=bool).reshape(-1)):
                if start:
                    state[i].reset()
        if n == 1:  # the common case: one env, no stacking
            action = state[0].act(batch[0]).astype(np.float32)
            self.telemetry = [state[0].telemetry]
            return (action if single else action[None]), state
        actions = np.stack([ctl.act(o) for ctl, o in zip(state, batch, strict=True)])
        self.telemetry = [ctl.telemetry for ctl in state]
        return actions.astype(np.float32), state
