"""One control step of ``BertCrawl-v0``'s physics: ``frame_skip`` MuJoCo steps and the
readings' ``mj_forward``, with the work that step need not do left out, bit for bit
(``tests/test_env_speed_paths.py``)."""

from __future__ import annotations

import operator

import mujoco
import numpy as np

_NO_SENSORS = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
_NOT_FORWARDED = (b"", b"")  # no qpos, qvel bytes can match these
_CALLBACK_NAMES = ("control", "passive", "contactfilter", "sensor")  # global MuJoCo callbacks
_CALLBACKS = tuple(getattr(mujoco, f"get_mjcb_{name}") for name in _CALLBACK_NAMES)


class PhysicsStep:
    """``frame_skip`` physics steps with the servo commands of an action, then ``mj_forward``
    (mj_step leaves sensors, contacts and constraint forces at the start of its last substep;
    the readings describe the state reached), for less work:

    * The sensors are off during the substeps (``mjDSBL_SENSOR``): they feed nothing in the
      dynamics, and the final ``mj_forward`` computes them all for the state reached.
    * That ``mj_forward`` has also done the next step's first substep up to its velocity stage
      (kinematics, collision, inertia, passive and bias forces: nothing there depends on the
      controls; the solver's warm start is left by the integrator), so that substep is
      ``mj_step2`` alone, after the checks of ``mj_step1``. This holds while ``qpos`` and
      ``qvel`` keep the bytes :meth:`forwarded` recorded (any write between steps changes them)
      and the model is the one forwarded: :meth:`invalidate` says it changed (the env's
      ``set_heightfield`` does); after editing the model by hand between steps, call
      ``mujoco.mj_forward``.

    With a global MuJoCo callback set (control, passive, contact filter, sensor): plain
    ``mj_step``, which calls those in every substep.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        frame_skip: int,
        actuators: slice | np.ndarray,
    ) -> None:
        self._model, self._data, self._opt = model, data, model.opt  # live views, fetched once
        self._qpos, self._qvel, self._ctrl = data.qpos, data.qvel, data.ctrl
        self._warning_number = data.warning.number
        self._frame_skip = frame_skip
        self._actuators = actuators  # where the action's eight commands go in ctrl
        self._forwarded = _NOT_FORWARDED  # bytes of qpos, qvel at the last mj_forward

    def forwarded(self) -> None:
        """The state was just forwarded (``mj_forward`` after the last write to it)."""
        self._forwarded = self._qpos.tobytes(), self._qvel.tobytes()

    def invalidate(self) -> None:
        """The model or the state changed since the last forward: the next step starts afresh."""
        self._forwarded = _NOT_FORWARDED

    def __call__(self, action: np.ndarray, warning_counts: list[int] | None) -> None:
        """Step with the servo commands ``action``; ``warning_counts`` are MuJoCo's warning
        counters the env last saw (another count means MuJoCo reset the state)."""
        m, d, opt = self._model, self._data, self._opt
        self._ctrl[self._actuators] = action
        n = self._frame_skip
        if any(map(operator.call, _CALLBACKS)):
            mujoco.mj_step(m, d, nstep=n)
            mujoco.mj_forward(m, d)
            return
        flags = opt.disableflags
        opt.disableflags = flags | _NO_SENSORS
        try:
            qpos, qvel = self._forwarded
            if qpos == self._qpos.tobytes() and qvel == self._qvel.tobytes():
                mujoco.mj_checkPos(m, d)
                mujoco.mj_checkVel(m, d)
                if self._warning_number.tolist() == warning_counts:  # else: a reset
                    mujoco.mj_step2(m, d)
                    n -= 1
            if n:
                mujoco.mj_step(m, d, nstep=n)
        finally:
            opt.disableflags = flags
        mujoco.mj_forward(m, d)
