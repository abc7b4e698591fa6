"""The env's physics one MuJoCo substep at a time, recorded (issue 25's contact losses).

The env samples contact at its control rate (50 Hz); what a foot does between two samples
(an impact, a 1 ms hop on the stiff contact) needs every 1 ms substep.
:class:`SubstepRecorder` runs the physics exactly as the env does and records the feet;
:func:`foot_forces` sums each foot's contact forces. ``benchmarks/contact_losses.py`` uses
both.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import mujoco
import numpy as np

from bert_gym.robot import LEG_NAMES, N_LEGS

_ELLIPTIC = int(mujoco.mjtCone.mjCONE_ELLIPTIC)


class SubstepRecorder:
    """Runs a ``BertCrawlEnv``'s physics substep by substep and records each foot's height
    (m, world), vertical speed (m/s), deepest contact distance (m, < 0 penetration, NaN
    without contact), normal force (N) and each hip axis' height (m) at the start of every
    MuJoCo step. The physics is the env's, bit for bit: ``frame_skip`` calls of ``mj_step``
    with the sensors off, then the readings' ``mj_forward``
    (:class:`bert_gym.stepping.PhysicsStep`; ``tests/test_substeps.py``). :meth:`install`
    puts one in place of the env's physics step."""

    def __init__(self, env: Any) -> None:
        self._env = env
        m = env.model
        self._m, self._d = m, env.data
        self._foot_of = _foot_geoms(m)
        self._feet = list(self._foot_of)  # geom ids in leg order
        self._hips = [m.joint(f"hip_{name}").id for name in LEG_NAMES]
        self._elliptic = int(m.opt.cone) == _ELLIPTIC
        self._n = env.frame_skip
        self._actuators = env._ctrl_index
        self.time: list[float] = []
        self.z: list[list[float]] = []
        self.vz: list[list[float]] = []
        self.gap: list[list[float]] = []
        self.force: list[list[float]] = []
        self.shoulder: list[list[float]] = []
        self._vel = np.zeros(6)
        self._wrench = np.zeros(6)

    @classmethod
    def install(cls, env: Any) -> SubstepRecorder:
        """A recorder that runs ``env``'s physics from now on (``env`` the unwrapped
        ``BertCrawlEnv``)."""
        recorder = cls(env)
        env._simulate = recorder
        return recorder

    def __call__(self, action: np.ndarray) -> None:
        """The env's physics step for servo commands ``action`` (rad), recorded."""
        m, d = self._m, self._d
        d.ctrl[self._actuators] = action
        flags = m.opt.disableflags
        m.opt.disableflags = flags | int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        try:
            for _ in range(self._n):
                mujoco.mj_step(m, d)  # leaves kinematics and contacts of the step's start
                self._record()
        finally:
            m.opt.disableflags = flags
        mujoco.mj_forward(m, d)

    def _record(self) -> None:
        m, d = self._m, self._d
        self.time.append(float(d.time) - m.opt.timestep)
        self.z.append([float(d.geom_xpos[g, 2]) for g in self._feet])
        self.shoulder.append([float(d.xanchor[j, 2]) for j in self._hips])
        vz = []
        for g in self._feet:
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_GEOM, g, self._vel, 0)
            vz.append(float(self._vel[5]))
        self.vz.append(vz)
        gap = [np.nan] * N_LEGS
        force = [0.0] * N_LEGS
        for leg, i, c in _foot_contacts(d, self._foot_of):
            gap[leg] = min(gap[leg], float(c.dist)) if gap[leg] == gap[leg] else float(c.dist)
            if self._elliptic:
                force[leg] += float(d.efc_force[c.efc_address])
            else:
                mujoco.mj_contactForce(m, d, i, self._wrench)
                force[leg] += float(self._wrench[0])
        self.gap.append(gap)
        self.force.append(force)


def foot_forces(env: Any) -> tuple[np.ndarray, np.ndarray]:
    """Per foot the normal and the tangential contact force (N, sums over its contacts) of the
    forwarded state of ``env`` (its ``BertCrawlEnv``)."""
    m, d = env.model, env.data
    normal, tangential = np.zeros(N_LEGS), np.zeros(N_LEGS)
    wrench = np.zeros(6)
    for leg, i, _ in _foot_contacts(d, _foot_geoms(m)):
        mujoco.mj_contactForce(m, d, i, wrench)
        normal[leg] += wrench[0]
        tangential[leg] += float(np.hypot(wrench[1], wrench[2]))
    return normal, tangential


def _foot_geoms(model: mujoco.MjModel) -> dict[int, int]:
    """Geom id -> leg index of the four feet (``foot_<leg>``, leg order of ``LEG_NAMES``)."""
    return {model.geom(f"foot_{name}").id: i for i, name in enumerate(LEG_NAMES)}


def _foot_contacts(data: mujoco.MjData, foot_of: dict[int, int]) -> Iterator[tuple[int, int, Any]]:
    """``(leg, contact index, contact)`` of every active contact of a foot (one with a
    constraint row) in ``data``, ``foot_of`` mapping the feet's geom ids to their legs."""
    for i in range(data.ncon):
        c = data.contact[i]
        leg = foot_of.get(int(c.geom[0]), foot_of.get(int(c.geom[1]), -1))
        if leg >= 0 and c.efc_address >= 0:
            yield leg, i, c
