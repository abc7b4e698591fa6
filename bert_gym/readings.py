"""What ``BertCrawl-v0`` reads from MuJoCo after every step, in as few passes as it can.

With the physics at about 0.6 ms per control step, every numpy call of the env's bookkeeping
(about a microsecond each, several after ``mj_step`` has flushed the caches) shows in the env
overhead (``bert-crawl bench``). So each reading here touches MuJoCo's arrays once (one gather of
the sensors, one ``tolist`` per contact field) and then works on Python floats, through the same
formulas as everywhere else (:func:`bert_gym.kinematics.task_coordinate_values`,
:func:`bert_gym.support.support_margin`); ``tests/test_env_speed_paths.py`` holds every value
to the general, vectorised functions within 1e-12 on a walk. Nothing here changes the simulation.

All readings describe ``data`` as it is: call them after ``mj_forward`` (the env does), when
sensors, contacts and constraint forces belong to the current state.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import mujoco
import numpy as np

from bert_gym import kinematics
from bert_gym.robot import LEG_NAMES, N_LEGS, THESIS, Robot
from bert_gym.sensors import SensorNoise
from bert_gym.support import support_margin

_ELLIPTIC = int(mujoco.mjtCone.mjCONE_ELLIPTIC)  # an int: comparing with the enum costs us


class Contacts(NamedTuple):
    """The simulator's contacts, per foot in leg order, and whether the trunk touches anything.

    ``in_contact`` (4 bools), ``forces`` (4 total normal forces, N), ``points`` (4 mean contact
    points ``[x, y, z]``, m, world, Python floats; zeros for a foot without contact), ``trunk``
    (bool),
    ``support`` (``[x, y]`` of the feet in contact, m, Python floats, leg order),
    ``shank`` (4 bools: the leg's thigh or shank, not its foot, touches the terrain, e.g. a
    shank resting on a block's edge).
    """

    in_contact: np.ndarray
    forces: np.ndarray
    points: list[list[float]]
    trunk: bool
    support: list[list[float]]
    shank: np.ndarray


class StepReadings(NamedTuple):
    """One step's readings (:meth:`Readings.read`): the ``observation``, the trunk's ``rpy``
    (rad), per foot ``in_contact`` (bools) and normal ``forces`` (N), whether the trunk touches
    anything (``trunk_contact``), how many feet are in contact (``support_feet``), the true
    stability ``margin`` (m, thesis Def. 4.3) and per leg whether its thigh or shank touches the
    terrain (``shank_contact``)."""

    observation: np.ndarray
    rpy: tuple[float, float, float]
    in_contact: np.ndarray
    forces: np.ndarray
    trunk_contact: bool
    support_feet: int
    margin: float
    shank_contact: np.ndarray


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
        robot: whose kinematics the task coordinates use (the nominal robot: under
            randomisation the robot's own computer keeps its nominal model).
        noise: the sensors' noise (:class:`bert_gym.sensors.SensorNoise`), None for none.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        actuation: str,
        low: np.ndarray,
        high: np.ndarray,
        robot: Robot = THESIS,
        noise: SensorNoise | None = None,
    ) -> None:
        self._robot = robot
        self._noise = noise
        legs = LEG_NAMES

        def adr(name: str) -> int:
            return int(model.sensor(name).adr[0])

        # one gather, in this order: [hip, knee] per leg, [hip_vel, knee_vel] per leg, gyro (3),
        # motors (8)
        order = [adr(f"{kind}_{leg}") for leg in legs for kind in ("hip", "knee")]
        order += [adr(f"{kind}_{leg}") for leg in legs for kind in ("hip_vel", "knee_vel")]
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
        geom_to_foot[self._foot_geoms] = np.arange(N_LEGS)
        self._geom_to_foot: list[int] = geom_to_foot.tolist()
        geom_to_segment = -np.ones(model.ngeom, dtype=int)  # thigh and shank geoms: their leg
        for i, leg in enumerate(legs):
            geom_to_segment[[model.geom(f"{part}_{leg}").id for part in ("thigh", "shank")]] = i
        self._geom_to_segment: list[int] = geom_to_segment.tolist()
        self._opt = model.opt  # a live view
        self._data: mujoco.MjData | None = None  # the data the views below look into

    def _bind(self, data: mujoco.MjData) -> None:
        """Views into ``data``'s fixed-size arrays (MjData never reallocates them)."""
        self._data = data
        self._sensordata = data.sensordata
        self._ctrl = data.ctrl
        self._imu_quat = data.sensordata[self._quat]
        self._trunk_xmat = data.xmat[self._trunk_body]
        self._cog = data.subtree_com[self._trunk_body]

    # --- observation ------------------------------------------------------------------------
    def observation(self, data: mujoco.MjData, command: float) -> np.ndarray:
        """The 38 observation values (``bert_gym.observation.STRUCTURE``), float32, clipped to
        the box; the commanded speed ``command`` in m/s."""
        if data is not self._data:
            self._bind(data)
        # hip and knee encoders, their speeds: [q1, q2 = q1 + knee] per leg and its derivative
        h0, k0, h1, k1, h2, k2, h3, k3, v0, w0, v1, w1, v2, w2, v3, w3, *gyro_motors = (
            self._sensordata[self._gather].tolist()
        )
        q = [h0, h0 + k0, h1, h1 + k1, h2, h2 + k2, h3, h3 + k3]
        dq = [v0, v0 + w0, v1, v1 + w1, v2, v2 + w2, v3, v3 + w3]
        gyro = gyro_motors[:3]
        theta = gyro_motors[3:] if self._sea else self._ctrl[self._actuators].tolist()
        mujoco.mju_quat2Mat(self._mat, self._imu_quat)
        roll, pitch = kinematics.roll_pitch_from_gravity(self._mat.tolist()[6:9])
        if self._noise is not None:  # bert_gym.sensors
            theta, q, roll, pitch, gyro = self._noise(theta, q, roll, pitch, gyro)
        task = kinematics.task_coordinate_values(q, roll, pitch, self._robot)
        obs = np.array([*theta, *q, *dq, roll, pitch, *gyro, *task, command], np.float32)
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
        forces, xs, ys, zs, counts, trunk, shank = self._contact_sums(model, data)
        points = [
            [x / c, y / c, z / c] if c else [0.0, 0.0, 0.0]
            for x, y, z, c in zip(xs, ys, zs, counts, strict=True)
        ]
        support = [p[:2] for p, c in zip(points, counts, strict=True) if c]
        in_contact = np.array(counts, dtype=bool)
        return Contacts(in_contact, np.array(forces), points, trunk, support, np.array(shank))

    def _contact_sums(
        self, model: mujoco.MjModel, data: mujoco.MjData
    ) -> tuple[list[float], list[float], list[float], list[float], list[int], bool, list[bool]]:
        """Per foot the sums of the normal forces and of the contact points' x, y, z, and the
        number of contacts; whether the trunk touches anything; per leg whether its thigh or
        shank touches anything (the terrain: legs and trunk do not collide with each other).
        Python floats, in contact order."""
        n = N_LEGS
        forces, xs, ys, zs, counts = [0.0] * n, [0.0] * n, [0.0] * n, [0.0] * n, [0] * n
        trunk, shank = False, [False] * n
        if data.ncon:
            con = data.contact
            geoms, pos = con.geom.tolist(), con.pos.tolist()
            if self._opt.cone == _ELLIPTIC:
                efc_force = data.efc_force.tolist()
                normals = [efc_force[i] if i >= 0 else 0.0 for i in con.efc_address.tolist()]
            else:  # pyramidal: MuJoCo decodes the pyramid's edges
                normals = self._pyramidal_normals(model, data, len(geoms))
            foot, trunk_geom, segment = self._geom_to_foot, self._trunk_geom, self._geom_to_segment
            for (g0, g1), (px, py, pz), normal in zip(geoms, pos, normals, strict=True):
                if g0 == trunk_geom or g1 == trunk_geom:
                    trunk = True
                leg0, leg1 = foot[g0], foot[g1]
                leg = leg0 if leg0 > leg1 else leg1  # -1: no foot
                if leg < 0:
                    leg0, leg1 = segment[g0], segment[g1]
                    if leg0 >= 0 or leg1 >= 0:
                        shank[leg0 if leg0 > leg1 else leg1] = True
                else:
                    forces[leg] += normal
                    xs[leg] += px
                    ys[leg] += py
                    zs[leg] += pz
                    counts[leg] += 1
        return forces, xs, ys, zs, counts, trunk, shank

    # --- everything a step reports ----------------------------------------------------------
    def read(self, model: mujoco.MjModel, data: mujoco.MjData, command: float) -> StepReadings:
        """One step's readings in one pass: the observation (:meth:`observation`), the trunk's
        roll, pitch and yaw (:meth:`trunk_rpy`), per foot in contact and normal force
        (:meth:`contacts`), whether the trunk touches anything, how many feet are in contact,
        the stability margin (:meth:`stability_margin`) and per leg whether its thigh or shank
        touches the terrain (:attr:`Contacts.shank`), the same values as those methods.
        """
        obs = self.observation(data, command)
        rpy = self.trunk_rpy(data)
        forces, xs, ys, _, counts, trunk, shank = self._contact_sums(model, data)
        support = [[x / c, y / c] for x, y, c in zip(xs, ys, counts, strict=True) if c]
        margin = self.stability_margin(data, support)
        in_contact = np.array(counts, dtype=bool)
        return StepReadings(
            obs, rpy, in_contact, np.array(forces), trunk, len(support), margin, np.array(shank)
        )

    @staticmethod
    def _pyramidal_normals(model: mujoco.MjModel, data: mujoco.MjData, n: int) -> list[float]:
        """The normal force of each of the ``n`` contacts under the pyramidal cone, N."""
        f6 = np.zeros(6)
        normals = []
        for i in range(n):
            mujoco.mj_contactForce(model, data, i, f6)
            normals.append(float(f6[0]))
        return normals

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
        return support_margin(px, py, support)
