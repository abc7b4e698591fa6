"""What the walking controller reads of one observation (:mod:`bert_gym.observation`): the
motor and joint encoders, the IMU's roll and pitch and the speed command."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bert_gym import observation

_STRUCT = observation.STRUCTURE


@dataclass(frozen=True)
class Sensors:
    """One observation as the controller reads it (rad, m/s)."""

    theta: np.ndarray
    q: np.ndarray
    roll: float
    pitch: float
    command: float

    @classmethod
    def read(cls, obs: np.ndarray) -> Sensors:
        """The sensors of ``obs`` (the observation vector of :mod:`bert_gym.observation`)."""
        o = np.asarray(obs, dtype=np.float64)
        imu, command = _STRUCT["imu"].start, _STRUCT["command"].start
        return cls(
            o[_STRUCT["motor_angles"]],
            o[_STRUCT["joint_angles"]],
            o.item(imu),
            o.item(imu + 1),
            o.item(command),
        )
