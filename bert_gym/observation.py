"""Layout of BertCrawl-v0's observation: one definition for the environment and the controller.

The controller reads observations the way Bert's computer reads its sensors; both sides take the
slices from here, so the layout cannot drift between them.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np

MAX_JOINT_SPEED: Final[float] = 400.0  # rad/s, bound of joint velocities (clipped beyond)
MAX_TRUNK_RATE: Final[float] = 100.0  # rad/s, bound of the gyro readings (clipped beyond)
MAX_COMMAND: Final[float] = 0.2  # m/s, bound of the forward speed command
# Hz, observations (and actions) per second of simulated time by default: the env's
# control_frequency and the controller's, which must match it
CONTROL_FREQUENCY: Final[float] = 50.0

# name -> per-element symmetric bound, in observation order
BOUNDS: Final[dict[str, tuple[float, ...]]] = {
    "motor_angles": (4 * math.pi,) * 8,  # rad
    "joint_angles": (2 * math.pi,) * 8,  # rad
    "joint_velocities": (MAX_JOINT_SPEED,) * 8,  # rad/s
    "imu": (math.pi / 2, math.pi, MAX_TRUNK_RATE, MAX_TRUNK_RATE, MAX_TRUNK_RATE),
    "task_coordinates": (1.0, 1.0, math.pi / 2, math.pi, 1.0, 1.0, 1.0, 1.0),  # m, rad
    "command": (MAX_COMMAND,),  # m/s
}


def _structure() -> dict[str, slice]:
    out, start = {}, 0
    for name, bound in BOUNDS.items():
        out[name] = slice(start, start + len(bound))
        start += len(bound)
    return out


STRUCTURE: Final[dict[str, slice]] = _structure()
SIZE: Final[int] = sum(len(b) for b in BOUNDS.values())
HIGH: Final[np.ndarray] = np.concatenate([np.asarray(b, dtype=np.float32) for b in BOUNDS.values()])
HIGH.setflags(write=False)
