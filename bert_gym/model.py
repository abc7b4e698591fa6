"""Build Bert's MuJoCo model (MJCF text) from :mod:`bert_gym.robot`.

The model (see ``docs/model.md`` for every choice):

* a free trunk (box, 2.2 kg, thesis §1.3) with an IMU site;
* four planar legs, hinges about +y: ``hip_<leg>`` (q1) and ``knee_<leg>`` (q2 - q1), limits of
  thesis Tab. 4.1, spherical feet;
* ``actuation="sea"`` (default): per servo a rotor hinge ``motor{1,2}_<leg>`` in the trunk with
  the reflected rotor inertia as armature and back-EMF damping (linear torque-speed line of the
  Savox SV-1270TG), driven by a torque-limited position servo ``servo{1,2}_<leg>``, and a fixed
  tendon ``spring{1,2}_<leg>`` of stiffness k = 1.75 Nm/rad and spring length 0 between the rotor
  and its output: spring 1 spans ``motor1 - hip``, spring 2 spans ``motor2 - hip - knee``, i.e.
  it acts on ``q2 = q1 + knee`` (the belt coupling of §1.3);
* ``actuation="ideal"``: no rotors; a position actuator with ``kp = k`` on the hip and one on the
  tendon ``q2_<leg> = hip + knee`` (an ideal motor behind each spring);
* a heightfield floor ``terrain`` whose elevation data the environment fills at reset;
* contact as in thesis ch. 5: a 1e6 N/m, 2000 N s/m spring-damper and friction 0.3 per contact
  (:func:`contact_parameters`; derivation and measurements in docs/model.md);
* numerical settings (timestep, cone, solver) from a named physics preset, :data:`PHYSICS`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from types import MappingProxyType
from typing import Final, Literal

import mujoco
import numpy as np

import terrains
from bert_gym import kinematics, robot, terrain_boxes
from bert_gym.robot import GRAVITY, N_LEGS, THESIS, Robot

Actuation = Literal["sea", "ideal"]
ACTUATIONS: tuple[str, ...] = ("sea", "ideal")
ASSETS_DIR = Path(__file__).parent / "assets"
SHANK_RADIUS_FRACTION: Final[float] = 0.8  # shank capsule radius / the thigh's (choice)
# MuJoCo's torsional and rolling friction of the robot's geoms; condim 3 (sliding only) leaves
# them unused, they are MuJoCo's defaults written out
SPIN_ROLL_FRICTION: Final[str] = "0.005 0.0001"
# solimp's width, midpoint and power: with dmin = dmax the impedance is the constant d and these
# shape nothing (contact_parameters)
SOLIMP_SHAPE: Final[tuple[float, float, float]] = (0.001, 0.5, 2.0)
TRACK_CAMERA: Final[tuple[tuple[float, float, float], tuple[float, float, float]]] = (
    (0.55, -0.75, 0.25),  # m, position relative to the trunk's CoM (the camera tracks it)
    (0.0, 0.0, -0.05),  # m, the point it looks at
)


@dataclass(frozen=True)
class HeightfieldGrid:
    """Placement of the terrain heightfield: a regular grid of ``nx`` x ``ny`` samples.

    Sample ``[iy, ix]`` is at ``x = x_min + ix * resolution``, ``y = y_min + iy * resolution``.
    A map's heights may span at most ``height_span`` m (the hfield's elevation size): at reset
    the environment places the hfield at the map's lowest height and normalises the rest.
    """

    nx: int = 401
    ny: int = 121
    resolution: float = 0.01  # m
    x_min: float = -1.0  # m
    y_min: float = -0.6  # m
    height_span: float = 0.5  # m

    @property
    def half_size(self) -> tuple[float, float]:
        """Hfield ``size[0:2]`` (half extents), m."""
        return (0.5 * (self.nx - 1) * self.resolution, 0.5 * (self.ny - 1) * self.resolution)

    @property
    def center(self) -> tuple[float, float]:
        """Centre of the grid in the world, m."""
        hx, hy = self.half_size
        return (self.x_min + hx, self.y_min + hy)

    def write(
        self, model: mujoco.MjModel, hfield: int, geom: int, heightmap: terrains.HeightMap
    ) -> np.ndarray:
        """Write ``heightmap`` (on this grid, else ``ValueError``) into the heightfield
        ``hfield`` of ``model`` (no recompile): heights relative to the map's lowest point,
        which becomes the z of the hfield's geom ``geom``. Returns the heights (m, float64)."""
        same_grid = (heightmap.nx, heightmap.ny) == (self.nx, self.ny) and np.allclose(
            [heightmap.resolution, heightmap.x_min, heightmap.y_min],
            [self.resolution, self.x_min, self.y_min],
            rtol=0.0,
            atol=1e-12,
        )
        if not same_grid:
            raise ValueError(
                f"heightmap: grid {heightmap.ny}x{heightmap.nx} at {heightmap.resolution} m from "
                f"({heightmap.x_min}, {heightmap.y_min}) does not match the model's "
                f"{self.ny}x{self.nx} at {self.resolution} m from ({self.x_min}, {self.y_min})"
            )
        h = np.asarray(heightmap.heights, dtype=np.float64)
        low = float(h.min())
        span = self.height_span
        if float(h.max()) - low > span + 1e-12:
            raise ValueError(f"terrain height range exceeds the heightfield's {span} m")
        adr = model.hfield_adr[hfield]
        model.hfield_data[adr : adr + h.size] = ((h - low) / span).ravel()
        model.geom_pos[geom, 2] = low
        return h


@dataclass(frozen=True)
class StandingPose:
    """A statically balanced stance on level ground (feet under the shoulders).

    ``q`` joint angles ``[q1, q2]`` per leg (8, rad); ``knee`` the knee angles (4, rad);
    ``theta`` motor angles that make it an equilibrium with equal loads M g / 4 per foot
    (eq. 3.9, ``theta = q + K^-1 tau``); ``servo_command`` the servo set-points that hold those
    motor angles against the spring torque (``theta + tau / kp``); ``trunk_height`` the height
    of B above the ground (m; the feet overlap the ground by ``Robot.spawn_penetration`` so
    that their contacts exist from the start); ``spring_torque`` the torques ``K (theta - q)``, Nm.
    """

    q: np.ndarray
    knee: np.ndarray
    theta: np.ndarray
    servo_command: np.ndarray
    trunk_height: float
    spring_torque: np.ndarray


def standing_pose(
    shoulder_height: float = robot.NOMINAL_SHOULDER_HEIGHT, robot: Robot = THESIS
) -> StandingPose:
    """Stance of ``robot`` (its knees as ``robot.knee_signs`` says, Tab. 2.3: knee inside for
    the thesis' Bert) with the feet under the shoulders, ``shoulder_height`` m
    above the foot centres (in (0.02, 0.97 (l1 + l2)) m: 0.155 m for the thesis' legs), springs
    pre-loaded for the weight on each foot (:func:`foot_loads`) and the legs' own weight."""
    top = 0.97 * (robot.thigh_length + robot.shank_length)
    if not 0.02 < shoulder_height < top:
        raise ValueError(f"shoulder_height must be in (0.02, {top:.4g}) m, got {shoulder_height}")
    feet = np.array(robot.shoulder_positions) + np.array([0.0, 0.0, -shoulder_height])
    q = kinematics.feet_ik(feet, robot=robot)
    force = np.zeros((N_LEGS, 2))
    force[:, 1] = foot_loads(robot)
    tau = kinematics.torques_from_foot_forces(q, force, robot=robot)
    tau = tau + kinematics.leg_gravity_torques(q, robot=robot)
    theta, command = kinematics.motor_angles(q, tau, robot.servo_kp, robot=robot)
    ql = q.reshape(4, 2)
    return StandingPose(
        q=q,
        knee=ql[:, 1] - ql[:, 0],
        theta=theta,
        servo_command=command,
        trunk_height=shoulder_height + robot.foot_radius - robot.spawn_penetration,
        spring_torque=tau,
    )


def foot_loads(robot: Robot = THESIS) -> np.ndarray:
    """Normal forces (4, N) on feet under the shoulders that carry ``robot``'s weight ``W`` with
    its centre of mass ``c`` (the trunk's ``com_offset``; the legs are symmetric) in force and
    moment balance: ``W / 4 (1 + c_x / a + c_y / b)`` with the signs of each shoulder's
    ``(x, y) = (+-a, +-b)``. The diagonal pattern a rectangle leaves free is taken as zero (the
    smallest loads' spread). ``W / 4`` on each foot for the thesis' Bert."""
    weight = robot.total_mass * GRAVITY / N_LEGS
    cx, cy, _ = (robot.trunk_mass / robot.total_mass * c for c in robot.com_offset)
    return np.array([weight * (1.0 + cx / x + cy / y) for x, y, _ in robot.shoulder_positions])


def _fmt(values: object) -> str:
    return " ".join(f"{float(v):.10g}" for v in np.atleast_1d(values))


def _camera_xyaxes(position: np.ndarray, target: np.ndarray) -> str:
    """``xyaxes`` of a camera at ``position`` looking at ``target`` with z up."""
    forward = (target - position) / np.linalg.norm(target - position)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return _fmt(np.concatenate([right, up]))


@dataclass(frozen=True)
class Physics:
    """Numerical settings of a physics preset; the physical contact law is the same in all.

    ``timestep`` s; ``contact_mass`` kg, the numerical inertia each contact carries along its
    normal (MuJoCo's regulariser, see :func:`contact_parameters`): it must grow with the
    timestep for the 2000 N s/m damper to stay stable; ``cone`` MuJoCo's friction cone;
    ``impratio`` friction-to-normal impedance ratio (friction creeps at ``F_t / (impratio *
    CONTACT_DAMPING)`` m/s under a tangential load ``F_t`` below the cone); ``iterations``,
    ``ls_iterations`` and ``tolerance`` of the Newton solver.
    """

    description: str
    timestep: float
    contact_mass: float
    cone: Literal["elliptic", "pyramidal"] = "elliptic"
    impratio: float = 100.0
    iterations: int = 100
    ls_iterations: int = 50
    tolerance: float = 1e-8
    terrain_boxes: bool = True  # piecewise-flat terrains as boxes (bert_gym.terrain_boxes)


PHYSICS: Final[Mapping[str, Physics]] = MappingProxyType(
    {
        "thesis": Physics(
            description="the thesis' contact at the project's original 0.5 ms step, MuJoCo's "
            "default solver settings, level terrain as boxes (one contact per foot)",
            timestep=0.0005,
            contact_mass=1.0,
        ),
        "fast": Physics(
            description="the same contact law at 1 ms (the largest step that leaves the "
            "expert's walk unchanged) with softer friction regularisation (impratio 10, half the "
            "solver time; docs/model.md)",
            timestep=0.001,
            contact_mass=1.75,
            impratio=10.0,
        ),
    }
)
DEFAULT_PHYSICS: Final[str] = "fast"


def physics(name: str) -> Physics:
    """The preset ``name`` (one of :data:`PHYSICS`); ``ValueError`` names the choices."""
    if name not in PHYSICS:
        raise ValueError(f"physics must be one of {tuple(PHYSICS)}, got {name!r}")
    return PHYSICS[name]


def contact_parameters(
    inverse_mass: float,
    contact_mass: float,
    stiffness: float = THESIS.contact_stiffness,
    damping: float = THESIS.contact_damping,
) -> tuple[list[float], list[float]]:
    """MuJoCo ``solref`` (direct form) and ``solimp`` that make a contact the thesis' ground.

    MuJoCo's soft contact with a constant impedance ``d`` obeys, along the normal (penetration
    ``r``, its rate ``v`` and acceleration ``a``; docs/model.md derives it from MuJoCo's
    ``R f = a_ref - a``, ``R = (1 - d) / d * A``, ``a_ref = -(b v + k r)``):

        f = K r + C v + M a,   K = s / ((1 - d) A),  C = c / ((1 - d) A),  M = d / ((1 - d) A)

    with ``solref = (-s, -c)`` and ``A`` (1/kg) MuJoCo's approximate inverse inertia of the
    contact, ``inverse_mass`` (``body_invweight0`` of the colliding body). So ``d`` is chosen
    for the numerical contact mass ``M = contact_mass`` kg, then ``s`` and ``c`` for the
    ground's ``K = stiffness`` (N/m) and ``C = damping`` (N s/m), the thesis' 1e6 N/m and
    2000 N s/m by default (``Robot.contact_stiffness``, ``contact_damping``).
    """
    ma = contact_mass * inverse_mass
    d = ma / (1.0 + ma)
    scale = (1.0 - d) * inverse_mass
    solref = [-stiffness * scale, -damping * scale]
    solimp = [d, d, *SOLIMP_SHAPE]
    return solref, solimp


COLLIDING_BODIES: Final[tuple[str, ...]] = ("trunk",) + tuple(
    f"{part}_{leg}" for leg in robot.LEG_NAMES for part in ("thigh", "shank")
)  # the bodies whose geoms touch the terrain (each geom's contact is its body's)


@lru_cache(maxsize=64)  # robots drawn with new geometry at every reset pass through
def _inverse_masses(actuation: Actuation, fixed_base: bool, bot: Robot) -> dict[str, float]:
    """MuJoCo's translational ``body_invweight0`` (1/kg) of every colliding body, by name."""
    m = mujoco.MjModel.from_xml_string(
        f"<mujoco>{_robot_xml(actuation, fixed_base, DEFAULT_PHYSICS, None, bot)}</mujoco>"
    )
    return {name: float(m.body_invweight0[m.body(name).id, 0]) for name in COLLIDING_BODIES}


def robot_xml(
    actuation: Actuation = "sea",
    fixed_base: bool = False,
    physics_name: str = DEFAULT_PHYSICS,
    robot: Robot = THESIS,
) -> str:
    """The ``<mujoco>`` body of ``robot`` (options, defaults, trunk, legs, tendons, actuators,
    sensors) under the physics preset ``physics_name``.

    ``fixed_base=True`` welds the trunk to the world at its home height (for servo tests).
    Every colliding geom gets the contact of :func:`contact_parameters` for its own body.
    """
    if actuation not in ACTUATIONS:
        raise ValueError(f"actuation must be one of {ACTUATIONS}, got {actuation!r}")
    physics(physics_name)
    masses = _inverse_masses(actuation, fixed_base, robot)
    return _robot_xml(actuation, fixed_base, physics_name, masses, robot)


def trunk_inertial(bot: Robot, actuation: Actuation) -> tuple[float, list[float]]:
    """The trunk body's mass (kg: ``trunk_mass`` less the rotors' token masses under ``"sea"``)
    and its diagonal inertia (kg m^2, a solid box of ``trunk_size``)."""
    sx, sy, sz = bot.trunk_size
    m_trunk = bot.trunk_mass - (8 * bot.servo_rotor_mass if actuation == "sea" else 0.0)
    inertia = [
        m_trunk / 12.0 * (sy**2 + sz**2),
        m_trunk / 12.0 * (sx**2 + sz**2),
        m_trunk / 12.0 * (sx**2 + sy**2),
    ]
    return m_trunk, inertia


def home_state(
    pose: StandingPose, actuation: Actuation, fixed_base: bool = False
) -> tuple[list[float], np.ndarray]:
    """The ``home`` keyframe of ``pose``: ``qpos`` (the free joint at the trunk height, level;
    then per leg the rotor angles under ``"sea"``, hip and knee) and ``ctrl`` (servo set-points
    under ``"sea"``, motor angles under ``"ideal"``)."""
    sea = actuation == "sea"
    qpos = [] if fixed_base else [0.0, 0.0, pose.trunk_height, 1.0, 0.0, 0.0, 0.0]
    theta, q, knee = pose.theta.tolist(), pose.q.tolist(), pose.knee.tolist()
    for i in range(N_LEGS):
        if sea:
            qpos += [theta[2 * i], theta[2 * i + 1]]
        qpos += [q[2 * i], knee[i]]
    return qpos, pose.servo_command if sea else pose.theta


def _robot_xml(
    actuation: Actuation,
    fixed_base: bool,
    physics_name: str,
    inverse_masses: dict[str, float] | None,
    bot: Robot,
) -> str:
    """:func:`robot_xml`; without ``inverse_masses`` (the first pass) no contact parameters."""
    preset = PHYSICS[physics_name]

    def contact(body: str) -> str:
        if inverse_masses is None:
            return ""
        solref, solimp = contact_parameters(
            inverse_masses[body], preset.contact_mass, bot.contact_stiffness, bot.contact_damping
        )
        return f' solref="{_fmt(solref)}" solimp="{_fmt(solimp)}"'

    sea = actuation == "sea"
    pose = standing_pose(robot=bot)
    sx, sy, sz = bot.trunk_size
    m_trunk, inertia = trunk_inertial(bot, actuation)
    r_leg = bot.leg_radius  # m, thigh and shank capsules (visual and collision)
    l1, l2 = bot.thigh_length, bot.shank_length

    def seg_inertia(m: float, length: float) -> str:
        ixx = m * (3 * r_leg**2 + length**2) / 12.0
        return _fmt([ixx, ixx, 0.5 * m * r_leg**2])

    legs = []
    tendons = []
    actuators = []
    sensors = []
    for i, leg in enumerate(robot.LEG_NAMES):
        lo, hi = robot.hip_range(i)
        kmin, kmax = robot.KNEE_RANGE
        shoulder = _fmt(bot.shoulder_positions[i])
        rotors = ""
        if sea:
            for s in (1, 2):
                rotors += (
                    f'      <body name="rotor{s}_{leg}" pos="{shoulder}">\n'
                    f'        <joint name="motor{s}_{leg}" class="rotor"/>\n'
                    f'        <inertial pos="0 0 0" mass="{bot.servo_rotor_mass}" diaginertia="1e-8 1e-8 1e-8"/>\n'
                    f"      </body>\n"
                )
        legs.append(
            rotors + f'      <body name="thigh_{leg}" pos="{shoulder}">\n'
            f'        <joint name="hip_{leg}" class="output" range="{_fmt([lo, hi])}"/>\n'
            f'        <inertial pos="0 0 {-l1 / 2}" mass="{bot.thigh_mass}" '
            f'diaginertia="{seg_inertia(bot.thigh_mass, l1)}"/>\n'
            f'        <geom name="thigh_{leg}" class="leg" fromto="0 0 0 0 0 {-l1}" size="{r_leg}"'
            f"{contact(f'thigh_{leg}')}/>\n"
            f'        <body name="shank_{leg}" pos="0 0 {-l1}">\n'
            f'          <joint name="knee_{leg}" class="output" range="{_fmt([kmin, kmax])}"/>\n'
            f'          <inertial pos="0 0 {-l2 / 2}" mass="{bot.shank_mass}" '
            f'diaginertia="{seg_inertia(bot.shank_mass, l2)}"/>\n'
            f'          <geom name="shank_{leg}" class="leg" fromto="0 0 0 0 0 {-l2 + bot.foot_radius}" '
            f'size="{r_leg * SHANK_RADIUS_FRACTION}"{contact(f"shank_{leg}")}/>\n'
            f'          <geom name="foot_{leg}" class="foot" pos="0 0 {-l2}" size="{bot.foot_radius}"'
            f"{contact(f'shank_{leg}')}/>\n"
            f'          <site name="foot_{leg}" pos="0 0 {-l2}" size="0.004"/>\n'
            f"        </body>\n"
            f"      </body>\n"
        )
        if sea:
            tendons.append(
                f'    <fixed name="spring1_{leg}" class="spring">\n'
                f'      <joint joint="motor1_{leg}" coef="1"/>\n'
                f'      <joint joint="hip_{leg}" coef="-1"/>\n'
                f"    </fixed>\n"
                f'    <fixed name="spring2_{leg}" class="spring">\n'
                f'      <joint joint="motor2_{leg}" coef="1"/>\n'
                f'      <joint joint="hip_{leg}" coef="-1"/>\n'
                f'      <joint joint="knee_{leg}" coef="-1"/>\n'
                f"    </fixed>\n"
            )
            for s in (1, 2):
                actuators.append(
                    f'    <position name="servo{s}_{leg}" class="bert" joint="motor{s}_{leg}"/>\n'
                )
                sensors.append(f'    <jointpos name="motor{s}_{leg}" joint="motor{s}_{leg}"/>\n')
        else:
            tendons.append(
                f'    <fixed name="q2_{leg}">\n'
                f'      <joint joint="hip_{leg}" coef="1"/>\n'
                f'      <joint joint="knee_{leg}" coef="1"/>\n'
                f"    </fixed>\n"
            )
            actuators.append(
                f'    <position name="servo1_{leg}" class="bert" joint="hip_{leg}"/>\n'
            )
            actuators.append(
                f'    <position name="servo2_{leg}" class="bert" tendon="q2_{leg}"/>\n'
            )
        for j in ("hip", "knee"):
            sensors.append(f'    <jointpos name="{j}_{leg}" joint="{j}_{leg}"/>\n')
        for j in ("hip", "knee"):
            sensors.append(f'    <jointvel name="{j}_vel_{leg}" joint="{j}_{leg}"/>\n')

    if sea:
        position_default = (
            f'      <position kp="{bot.servo_kp}" forcerange="{_fmt([-bot.servo_stall_torque, bot.servo_stall_torque])}" '
            f'ctrlrange="{_fmt([-2 * math.pi, 2 * math.pi])}"/>\n'
        )
    else:
        position_default = (
            f'      <position kp="{bot.spring_stiffness}" kv="{bot.spring_damping}" '
            f'ctrlrange="{_fmt([-2 * math.pi, 2 * math.pi])}"/>\n'
        )
    root = "" if fixed_base else '      <freejoint name="root"/>\n'
    body_z = pose.trunk_height
    home_qpos, home_ctrl = home_state(pose, actuation, fixed_base)
    return f"""  <compiler angle="radian" autolimits="true"/>
  <option timestep="{preset.timestep}" integrator="implicitfast" cone="{preset.cone}"
          impratio="{preset.impratio}" iterations="{preset.iterations}"
          ls_iterations="{preset.ls_iterations}" tolerance="{preset.tolerance}"/>
  <default>
    <default class="bert">
      <joint type="hinge" axis="0 1 0"/>
      <geom contype="1" conaffinity="0" condim="3" friction="{bot.friction} {SPIN_ROLL_FRICTION}"
            priority="1" group="3"/>
      <site group="4" rgba="1 0.3 0.1 1"/>
{position_default}      <default class="rotor">
        <joint damping="{bot.servo_damping:.10g}" armature="{bot.servo_rotor_inertia}"/>
      </default>
      <default class="output">
        <joint damping="{bot.joint_damping}" armature="{bot.joint_armature}" frictionloss="{bot.joint_friction}"/>
      </default>
      <default class="leg">
        <geom type="capsule" rgba="0.25 0.27 0.30 1" group="2"/>
      </default>
      <default class="foot">
        <geom type="sphere" rgba="0.1 0.1 0.1 1" group="2"/>
      </default>
    </default>
    <default class="spring">
      <tendon stiffness="{bot.spring_stiffness}" springlength="0" damping="{bot.spring_damping}"/>
    </default>
  </default>
  <worldbody>
    <body name="trunk" pos="0 0 {body_z:.10g}" childclass="bert">
{root}      <inertial pos="{_fmt(bot.com_offset)}" mass="{m_trunk:.10g}" diaginertia="{_fmt(inertia)}"/>
      <geom name="trunk" type="box" size="{_fmt([sx / 2, sy / 2, sz / 2])}" rgba="0.80 0.82 0.85 1" group="2"{contact("trunk")}/>
      <site name="imu" pos="0 0 0" size="0.01"/>
      <camera name="track" mode="trackcom" pos="{_fmt(TRACK_CAMERA[0])}" xyaxes="{_camera_xyaxes(*map(np.array, TRACK_CAMERA))}"/>
      <camera name="side" mode="trackcom" pos="0 -0.9 0.0" xyaxes="1 0 0 0 0 1"/>
{"".join(legs)}    </body>
  </worldbody>
  <tendon>
{"".join(tendons)}  </tendon>
  <actuator>
{"".join(actuators)}  </actuator>
  <sensor>
{"".join(sensors)}    <framequat name="imu_quat" objtype="site" objname="imu"/>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_acc" site="imu"/>
    <framepos name="trunk_pos" objtype="site" objname="imu"/>
  </sensor>
  <keyframe>
    <key name="home" qpos="{_fmt(home_qpos)}" ctrl="{_fmt(home_ctrl)}"/>
  </keyframe>
"""


def scene_xml(
    actuation: Actuation = "sea",
    grid: HeightfieldGrid | None = None,
    fixed_base: bool = False,
    physics_name: str = DEFAULT_PHYSICS,
    robot: Robot = THESIS,
) -> str:
    """Complete MJCF of ``robot`` on the terrain heightfield (flat: every sample at height 0)."""
    grid = HeightfieldGrid() if grid is None else grid
    hx, hy = grid.half_size
    cx, cy = grid.center
    boxes = ""
    if physics(physics_name).terrain_boxes:  # a pool the environment places at reset
        boxes = terrain_boxes.pool_xml(grid.x_min, grid.y_min, grid.resolution, grid.nx, grid.ny)
    return f"""<mujoco model="bert_scene">
{robot_xml(actuation, fixed_base, physics_name, robot)}  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.35 0.35 0.35" specular="0 0 0"/>
    <global offwidth="1280" offheight="960" azimuth="120" elevation="-20"/>
    <map znear="0.01" zfar="20"/>
  </visual>
  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.55 0.7 0.9" rgb2="0.95 0.95 1" width="64" height="64"/>
    <texture name="ground" type="2d" builtin="checker" rgb1="0.62 0.57 0.48" rgb2="0.55 0.50 0.42"
             width="256" height="256" mark="edge" markrgb="0.35 0.32 0.27"/>
    <material name="ground" texture="ground" texrepeat="{2 * hx / 0.4:.6g} {2 * hy / 0.4:.6g}" texuniform="false"/>
    <hfield name="terrain" nrow="{grid.ny}" ncol="{grid.nx}" size="{_fmt([hx, hy, grid.height_span, 0.05])}"/>
  </asset>
  <worldbody>
    <light name="sun" pos="0 -1 3" dir="0 0.3 -1" directional="true" diffuse="0.5 0.5 0.5"/>
    <geom name="terrain" type="hfield" hfield="terrain" pos="{_fmt([cx, cy, 0.0])}"
          material="ground" contype="0" conaffinity="1" condim="3"/>
{boxes}  </worldbody>
</mujoco>
"""


def build_model(
    actuation: Actuation = "sea",
    grid: HeightfieldGrid | None = None,
    fixed_base: bool = False,
    physics_name: str = DEFAULT_PHYSICS,
    robot: Robot = THESIS,
) -> mujoco.MjModel:
    """Compile the scene of ``robot`` (:class:`bert_gym.robot.Robot`, the thesis' Bert by
    default) under the physics preset ``physics_name`` (:data:`PHYSICS`); the heightfield
    starts flat at height 0 (all samples 0)."""
    xml = scene_xml(actuation, grid, fixed_base, physics_name, robot)
    return mujoco.MjModel.from_xml_string(xml)


def export_assets(directory: Path | str = ASSETS_DIR) -> tuple[Path, Path]:
    """Write ``bert.xml`` (robot) and ``scene.xml`` (robot + flat heightfield), menagerie style.

    ``scene.xml`` includes ``bert.xml``; loading it gives the same model as :func:`build_model`
    with a flat terrain (``tests/test_model.py`` checks it).
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    header = (
        "<!-- Generated by bert_gym.model.export_assets() from bert_gym/robot.py; do not edit.\n"
        "     Bert, DLR's series-elastic quadruped (Federigi 2017). See docs/model.md. -->\n"
    )
    robot_path = directory / "bert.xml"
    robot_path.write_text(header + f'<mujoco model="bert">\n{robot_xml()}</mujoco>\n')
    scene = scene_xml().replace(robot_xml(), '  <include file="bert.xml"/>\n', 1)
    scene_path = directory / "scene.xml"
    scene_path.write_text(header + scene)
    return robot_path, scene_path
