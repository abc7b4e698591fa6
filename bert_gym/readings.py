"""What ``BertCrawl-v0`` reads from MuJoCo after every step, in as few passes as it can.

With the physics at about 0.6 ms per control step, every numpy call of the env's bookkeeping
(about a microsecond each, several after ``mj_step`` has flushed the caches) shows in the env
overhead (``bert-crawl bench``). So each reading here touches MuJoCo's arrays once (one gather of
the sensors, one ``tolist`` per contact field) and then works on Python floats, through the same
formulas as everywhere else (:func:`bert_gym.kinematics.task_coordinate_values`,
:func:`bert_gym.kinematics.support_margin`); ``tests/test_env_speed_paths.py`` holds every value
to the general, vectorised functions within 1e-12 on a walk. Nothing here changes the simulation.

All readings describe ``data`` as it is: call them after ``mj_forward`` (the env does), when
sensors, contacts and constraint forces belong to the current state.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import mujoco
import numpy as np

from bert_gym import kinematics, robot

_ELLIPTIC = int(mujoco.mjtCone.mjCONE_ELLIPTIC)  # an int: comparing with the enum costs us


class Contacts(NamedTuple):
    """The simulator's contacts, per foot in leg order, and whether the trunk touches anything.

    ``in_contact`` (4 bools), ``forces`` (4 total normal forces, N), ``points`` (``(4, 3)``
    mean contact point, m, world; zeros for a foot without contact), ``trunk`` (bool),
    ``support`` (``[x, y]`` of the feet in contact, m, Python floats, leg order).
    """

    in_contact: np.ndarray
    forces: np.ndarray
    points: np.ndarray
    trunk: bool
    support: list[list[float]]


class Readings:
    """Per-step readings of one BertCrawl-v0 model (addresses looked up once).

    Args:
        model: the env's compiled model (sensors ``hip_<leg>``, ``knee_<leg>``,
            ``hip_vel_<leg>``, ``knee_vel_<leg>``, ``imu_quat``, ``imu_gyro`` and, under
            ``"sea"``, ``motor<s>_<leg>``; body and geom ``trunk``, geoms ``foot_<leg>``,
            actuators ``servo<s>_<leg>``).
        actuation: ``"sea"`` (motor angles from the rotor sensors) or ``"ideal"`` (from the
            servo commands).
        low, high: the observation box (float32, :data:`bert_gym.observation.HIGH`).
    """

    def __init__(
        self, model: mujoco.MjModel, actuation: str, low: np.ndarray, high: np.ndarray
    ) -> None:
        legs = robot.LEG_NAMES

        def adr(name: str) -> int:
            return int(model.sensor(name).adr[0])

        # one gather, in this order: hip, knee, hip_vel, knee_vel (4 each), gyro (3), motors (8)
        kinds = ("hip", "knee", "hip_vel", "knee_vel")
        order = [adr(f"{kind}_{leg}") for kind in kinds for leg in legs]
        order += [adr("imu_gyro") + i for i in range(3)]
        self._sea = actuation == "sea"
        if self._sea:
            order += [adr(f"motor{s}_{leg}") for leg in legs for s in (1, 2)]
        self._gather = np.array(order, dtype=np.intp)
        self._quat = slice(adr("imu_quat"), adr("imu_quat") + 4)
        self._mat = np.empty(9)  # the IMU's rotation matrix, reused
        self._actuators = np.array(
            [model.actuator(f"servo{s}_{leg}").id for leg in legs for s in (1, 2)], dtype=np.intp
        )
        self._low = np.asarray(low, dtype=np.float32)
        self._high = np.asarray(high, dtype=np.float32)
        self._trunk_body = model.body("trunk").id
        self._trunk_geom = model.geom("trunk").id
        self._foot_geoms = np.array([model.geom(f"foot_{leg}").id for leg in legs])
        geom_to_foot = -np.ones(model.ngeom, dtype=int)
        geom_to_foot[self._foot_geoms] = np.arange(robot.N_LEGS)
        self._geom_to_foot: list[int] = geom_to_foot.tolist()
        self._data: mujoco.MjData | None = None  # the data the views below look into

    def _bind(self, data: mujoco.MjData) -> None:
        """Views into ``data``'s fixed-size arrays (MjData never reallocates them)."""
        self._data = data
        self._imu_quat = data.sensordata[self._quat]
        self._trunk_xmat = data.xmat[self._trunk_body]
        self._cog = data.subtree_com[self._trunk_body]

    # --- observation ------------------------------------------------------------------------
    def observation(self, data: mujoco.MjData, command: float) -> np.ndarray:
        """The 38 observation values (``bert_gym.observation.STRUCTURE``), float32, clipped to
        the box; the commanded speed ``command`` in m/s."""
        if data is not self._data:
            self._bind(data)
        s = data.sensordata[self._gather].tolist()
        q: list[float] = []  # [q1, q2 = q1 + knee] per leg
        dq: list[float] = []
        for i in range(robot.N_LEGS):
            h, hv = s[i], s[8 + i]
            q += (h, h + s[4 + i])
            dq += (hv, hv + s[12 + i])
        theta = s[19:27] if self._sea else data.ctrl[self._actuators].tolist()
        mujoco.mju_quat2Mat(self._mat, self._imu_quat)
        roll, pitch = kinematics.roll_pitch_from_gravity(self._mat.tolist()[6:9])
        task = kinematics.task_coordinate_values(q, roll, pitch)
        obs = np.array(theta + q + dq + [roll, pitch, *s[16:19]] + task + [command], np.float32)
        np.maximum(obs, self._low, out=obs)  # np.clip(obs, low, high), a few us cheaper
        np.minimum(obs, self._high, out=obs)
        return obs

    # --- trunk ------------------------------------------------------------------------------
    def trunk_rpy(self, data: mujoco.MjData) -> tuple[float, float, float]:
        """Roll, pitch (Tab. 2.1: R = R_z(yaw) R_x(roll) R_y(pitch)) and yaw of the trunk, rad."""
        if data is not self._data:
            self._bind(data)
        mat = self._trunk_xmat.tolist()
        roll, pitch = kinematics.roll_pitch_from_gravity(mat[6:9])
        return roll, pitch, math.atan2(-mat[1], mat[4])

    # --- contacts ---------------------------------------------------------------------------
    def contacts(self, model: mujoco.MjModel, data: mujoco.MjData) -> Contacts:
        """Per foot: in contact, total normal force (N), mean contact point (m, world); and
        whether any contact involves the trunk. The normal force is ``mj_contactForce``'s first
        component: under the elliptic cone the contact's first ``efc_force`` row itself."""
        in_contact = [False] * robot.N_LEGS
        forces = [0.0] * robot.N_LEGS
        sums = [[0.0, 0.0, 0.0] for _ in range(robot.N_LEGS)]
        counts = [0] * robot.N_LEGS
        trunk = False
        n = data.ncon
        if n:
            con = data.contact
            geoms, pos, efc_adr = con.geom.tolist(), con.pos.tolist(), con.efc_address.tolist()
            elliptic = model.opt.cone == _ELLIPTIC
            efc_force = data.efc_force.tolist() if elliptic else None
            f6 = None if elliptic else np.zeros(6)
            foot, trunk_geom = self._geom_to_foot, self._trunk_geom
            for i in range(n):
                g0, g1 = geoms[i]
                trunk = trunk or g0 == trunk_geom or g1 == trunk_geom
                leg = max(foot[g0], foot[g1])
                if leg < 0:
                    continue
                if efc_force is not None:
                    normal = efc_force[efc_adr[i]] if efc_adr[i] >= 0 else 0.0
                else:  # pyramidal: MuJoCo decodes the pyramid's edges
                    mujoco.mj_contactForce(model, data, i, f6)
                    normal = float(f6[0])
                in_contact[leg] = True
                forces[leg] += normal
                point, total = pos[i], sums[leg]
                total[0] += point[0]
                total[1] += point[1]
                total[2] += point[2]
                counts[leg] += 1
        points = [[v / c for v in t] if c else t for t, c in zip(sums, counts, strict=True)]
        support = [p[:2] for p, c in zip(points, counts, strict=True) if c]
        return Contacts(np.array(in_contact), np.array(forces), np.array(points), trunk, support)

    def stability_margin(self, data: mujoco.MjData, support: list[list[float]]) -> float:
        """Thesis Def. 4.3 with the true CoG and the support points ``support`` (``[x, y]`` of
        the feet in contact, m: :attr:`Contacts.support`), m. With no foot in contact, minus the
        horizontal distance from the CoG to the nearest foot centre: finite, and continuous with
        the one-foot case."""
        if data is not self._data:
            self._bind(data)
        if not support:
            cog = self._cog[:2]
            feet = data.geom_xpos[self._foot_geoms, :2]
            return -float(np.sqrt(np.min(np.sum((feet - cog) ** 2, axis=1))))
        px, py, _ = self._cog.tolist()
        return kinematics.support_margin(px, py, support)
