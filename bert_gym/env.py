"""``BertCrawl-v0``: Bert on procedurally generated terrain, commanded through its motor angles."""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Mapping
from typing import Any, ClassVar

import mujoco
import numpy as np
from gymnasium import error, spaces
from gymnasium.envs.mujoco.mujoco_env import MujocoEnv
from gymnasium.envs.registration import EnvSpec

import terrains
from bert_gym import env_state, model, observation, rewards, terrain_boxes
from bert_gym.arguments import check_command, check_constructor, check_options
from bert_gym.crossing import crossing_goal
from bert_gym.disturbances import NO_FORCE
from bert_gym.lifecycle import check_open, check_render_mode
from bert_gym.readings import Readings, StepReadings
from bert_gym.registration import CONTROL_FREQUENCY, max_episode_steps
from bert_gym.robot import KNEE_RANGE, LEG_NAMES, N_JOINTS, N_LEGS, hip_range
from bert_gym.stepping import PhysicsStep
from bert_gym.variations import Variations
from terrains.params import check_seed

DEFAULT_CONTROL_FREQUENCY = CONTROL_FREQUENCY  # Hz, policy steps per second of simulated time
DEFAULT_TIME_LIMIT = 120.0  # s of simulated time before truncation (thesis Sims. 3-5 scale)
DEFAULT_MAX_TILT = math.radians(35.0)  # rad, |roll| or |pitch| beyond this terminates
DEFAULT_REWARD_WEIGHTS = rewards.DEFAULT_WEIGHTS  # the terms of bert_gym.rewards, by name
_MIN_TRUNK_CLEARANCE = 0.005  # m, trunk bottom this close to the terrain under it terminates
_ACTION_SHAPE = (N_JOINTS,)
_W = mujoco.mjtWarning
_DIVERGENCE_WARNINGS = (_W.mjWARN_BADQACC, _W.mjWARN_BADQVEL, _W.mjWARN_BADQPOS)  # end episode


def _course_goal(spec: dict[str, Any] | None) -> float | None:
    """The crossing goal (m of trunk travel) of a terrain spec that is a course, else None (a
    height map the user set without a spec of a known kind)."""
    if spec is None or spec.get("kind") not in terrains.KINDS:
        return None
    return crossing_goal(spec)


class BertCrawlEnv(MujocoEnv):
    r"""Bert, DLR's series-elastic quadruped, walking statically over rough ground.

    Bert (thesis §1.3) has a 2.2 kg trunk and four planar two-joint legs. Each joint is driven
    by a servo *through a torsional spring* (k = 1.75 Nm/rad); spring 2 of each leg acts on the
    shank angle ``q2 = q1 + knee`` through a belt. The agent commands the servos' desired angles
    and so only the equilibrium of the springs, as in the thesis' virtual-equilibrium control.
    The terrain is drawn anew at every reset from the episode's seed (see :mod:`terrains`).

    **Action** (``Box(8,)``, float32, rad): desired motor angles ``theta_des`` in the leg order
    Fr, Fl, Rl, Rr, two per leg:

    ==== ============ ============================================= =========================
    idx  name         meaning                                       range (rad)
    ==== ============ ============================================= =========================
    2i   servo1_<leg> set-point of the servo whose spring acts on q1 hip range of Tab. 4.1
    2i+1 servo2_<leg> set-point of the servo whose spring acts on q2 hip + knee ranges
    ==== ============ ============================================= =========================

    Front hips span [-120°, 60°], rear hips [-60°, 120°], knees [-120°, 120°] (Tab. 4.1), so
    the servo-2 ranges are their sums. Out-of-range actions are clipped to the box (the reward
    sees the clipped action); NaN, inf or a wrong shape raise ``ValueError``.

    **Observation** (``Box(38,)``, float32); ``observation_structure`` maps names to slices:

    ================== ===== ============================================================ ======
    name               size  content                                                      unit
    ================== ===== ============================================================ ======
    motor_angles       8     servo output angles theta (encoders on the motor side)        rad
    joint_angles       8     q = [q1, q2] per leg (encoders on the output shafts)          rad
    joint_velocities   8     dq/dt of the same                                             rad/s
    imu                5     roll, pitch (Tab. 2.1 convention), angular velocity in B      rad,
                                                                                           rad/s
    task_coordinates   8     [x_b, z_b, roll, pitch, d1..d4] of thesis §3.1, from the       m, rad
                             joint angles and the IMU alone (all four feet assumed down;
                             :func:`bert_gym.kinematics.task_coordinates`)
    command            1     desired forward speed ``command_velocity``                    m/s
    ================== ===== ============================================================ ======

    Everything is what Bert's own sensors give or derives from it (thesis §1.3): no contact
    sensors, no terrain, no world position. The box is finite: motor angles ±4π, joint
    angles ±2π, joint speeds ±400 rad/s, roll ±π/2, pitch ±π, gyro ±100 rad/s, x_b, z_b and
    d_i ±1 m; readings beyond (only ever seen after a crash) are clipped to it.

    **Reward** (every term is in ``info["reward_<name>"]``; their sum is the reward):

    .. math::

        r = w_f \, \dot x_{trunk} + w_h \,[\text{alive}] - w_o (\varphi^2 + \vartheta^2)
            - w_a \lVert a_t - a_{t-1} \rVert^2

    with ``reward_weights`` ``forward`` (s/m, default 100), ``healthy`` (default 0.05),
    ``orientation`` (1/rad^2, default 1) and ``action_rate`` (1/rad^2, default 1); the forward
    speed is the trunk's displacement along +x over the step divided by ``dt``.

    **Episode end**: *terminated* when the trunk touches the terrain (a contact, or its
    underside within 5 mm of the terrain height under its centre), when ``|roll|`` or
    ``|pitch|`` exceeds ``max_tilt``, or when the physics diverges (then
    ``info["physics_warning"]`` is True and the observation is the last valid one; MuJoCo's
    own silent reset is never passed on); with ``terminate_on_success`` also when the trunk has
    crossed the course (``info["is_success"]``, no fall). *Truncated* after ``time_limit`` s of
    simulated time: ``env.spec.max_episode_steps`` is that limit in steps
    (``time_limit * control_frequency``), so that tools reading the spec (Minari's
    ``recover_environment``, d3rlpy, RL Zoo) truncate where the env does.

    **Robot**: ``robot=`` (a preset of :data:`bert_gym.robot.PRESETS` or a dict of
    :class:`bert_gym.robot.Robot` fields) is the nominal robot; ``randomize=`` draws a new one
    from it at every reset (:mod:`bert_gym.randomize`, written into the model in place, rebuilt
    for geometry) and ``info["robot"]`` reports the one in force. The observation's task
    coordinates use the nominal robot's kinematics, as its own computer would.
    ``encoder_noise``/``imu_noise`` (:mod:`bert_gym.sensors`), ``action_delay`` and ``push``
    (:mod:`bert_gym.disturbances`, ``info["push"]`` the force on the trunk, N) draw from the
    env's RNG too; with the defaults nothing is drawn and the env is the nominal one bit for bit.

    **Starting State**: the model's ``home`` keyframe (:func:`bert_gym.model.standing_pose` of
    the robot in force): trunk level over the origin, feet under the shoulders, springs
    pre-loaded for the weight on each foot, velocities zero; plus uniform noise in
    ``±reset_noise_scale`` rad on the eight servo commands (under ``"sea"`` on the rotor
    angles too). The terrain is drawn from the episode's RNG unless its spec fixes a ``seed``
    or ``fixed_terrain`` is set; then the robot (``randomize=``). ``reset`` takes ``seed``
    None or an int >= 0 and no ``options`` (else ``ValueError``); ``step`` before ``reset``
    raises ``gymnasium.error.ResetNeeded``; ``step``, ``reset`` and ``render`` after ``close``
    raise ``gymnasium.error.ClosedEnvironmentError``.

    **Info** (same keys at reset and every step, arrays in leg order, every value finite):
    ``trunk_position`` (m, world), ``trunk_rpy`` (rad), ``contact`` (4 bools, the simulator's
    contacts of the feet), ``shank_contact`` (4 bools: the leg's thigh or shank touches the
    terrain, e.g. a shank on a block's edge that holds its foot up), ``support_feet`` (how
    many, 0-4), ``contact_forces`` (4 normal forces, N), ``stability_margin`` (m, thesis Def.
    4.3 from the true CoG and the feet in contact: > 0 inside their polygon, else minus the
    distance to their hull; with no foot down, minus the horizontal distance to the nearest
    foot), ``terrain_height`` (m, under the trunk),
    ``height_above_terrain`` (m), ``distance`` (m along +x since reset), ``reward_<term>``,
    ``physics_warning`` (bool), ``terrain`` (the spec used), ``robot`` (the parameters in
    force, plain JSON), ``push`` (3 floats, N, world), ``is_success`` (bool: the trunk has
    travelled the course's crossing goal, :func:`bert_gym.crossing.crossing_goal`, at some step
    of this episode; never on a terrain given by :meth:`set_heightfield` without a spec, which
    has no course). At a divergence the readings are the last valid step's (as the
    observation) and the reward terms 0.

    **Arguments** (plain JSON values; a bad one raises ``ValueError`` naming it, before any build):

    ========================== ============== =============== ===================================
    argument                   type           default         range / meaning
    ========================== ============== =============== ===================================
    ``terrain``                str | dict     ``"flat"``      a kind of :data:`terrains.KINDS`,
                                                              a dict ``{"kind", **params}`` or a
                                                              suite entry
    ``fixed_terrain``          bool           False           keep the first episode's terrain
    ``command_velocity``       float          0.01            m/s in [-0.2, 0.2] (observed)
    ``control_frequency``      float          50              Hz, must divide the physics rate
                                                              (1000 Hz under ``"fast"``)
    ``actuation``              str            ``"sea"``       ``"sea"`` rotor + spring; ``"ideal"``
                                                              position source behind a spring
    ``physics``                str            ``"fast"``      :data:`bert_gym.model.PHYSICS`:
                                                              ``"fast"`` (1 ms) or ``"thesis"``
                                                              (0.5 ms)
    ``robot``                  str | dict     ``"thesis"``    a preset (``"thesis"``,
                                                              ``"hardware_2023"``) or overrides
    ``randomize``              str|dict|None  None            ``"default"`` or ``{field: [lo, hi]
                                                              | {"scale": [lo, hi]}}``, per reset
    ``encoder_noise``          float          0               rad std in [0, 0.2], motor and
                                                              joint angles
    ``imu_noise``              float|dict     0               rad std in [0, 0.2] on roll, pitch
                                                              (rad/s on rates); ``{"angle",
                                                              "rate"}``
    ``action_delay``           int            0               control steps in [0, 50] before a
                                                              command reaches the servos
    ``push``                   dict | None    None            ``{"force": N in [0, 100],
                                                              "duration": s, "interval": [lo, hi]
                                                              s}``
    ``reward_weights``         dict | None    None            terms overriding the defaults,
                                                              [0, 1e6]
    ``reset_noise_scale``      float          0.01            rad in [0, 0.5] (Starting State)
    ``time_limit``             float          120             s of simulated time in (0, 1e6]
    ``max_tilt``               float          0.611 (35°)     rad in [0, π]
    ``terminate_on_success``   bool           False           end the episode (terminated) on
                                                              crossing (``info['is_success']``)
    ``render_mode``            str | None     None            human, rgb_array or depth_array
    ``width``                  int            640             pixels in [1, 8192]
    ``height``                 int            480             pixels in [1, 8192]
    ``camera_name``            str            ``"track"``     ``"track"`` (follows) or ``"side"``
    ========================== ============== =============== ===================================

    **Version history**: v0, initial release.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["human", "rgb_array", "depth_array"]}
    _spec: EnvSpec | None = None  # set by gym.make (the spec property)

    def __init__(
        self,
        terrain: str | dict[str, Any] | None = "flat",
        fixed_terrain: bool = False,
        command_velocity: float = 0.01,
        control_frequency: float = DEFAULT_CONTROL_FREQUENCY,
        actuation: str = "sea",
        physics: str = model.DEFAULT_PHYSICS,
        robot: str | dict[str, Any] | None = "thesis",
        randomize: str | dict[str, Any] | None = None,
        encoder_noise: float = 0.0,
        imu_noise: float | dict[str, float] = 0.0,
        action_delay: int = 0,
        push: dict[str, Any] | None = None,
        reward_weights: dict[str, float] | None = None,
        reset_noise_scale: float = 0.01,
        time_limit: float = DEFAULT_TIME_LIMIT,
        max_tilt: float = DEFAULT_MAX_TILT,
        terminate_on_success: bool = False,
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
        camera_name: str = "track",
    ) -> None:
        # the constructor's arguments, by name and in order (spec, pickling, check_constructor)
        args = {k: v for k, v in locals().items() if k not in ("self", "__class__")}
        self._kwargs = copy.deepcopy(args)
        # --- check every argument before building anything (bert_gym.arguments) -------------
        checked = check_constructor(self._kwargs, DEFAULT_REWARD_WEIGHTS, self.metadata)
        self._terrain_spec = checked.terrain_spec
        probe_map, frame_skip, weights = checked.probe_map, checked.frame_skip, checked.weights

        self._fixed_terrain = fixed_terrain
        self._command = check_command(command_velocity)
        self._actuation = actuation
        self._physics = physics
        self._weights = weights
        self._noise = float(reset_noise_scale)
        self._time_limit = float(time_limit)
        self._max_tilt = float(max_tilt)
        self._terminate_on_success = terminate_on_success
        self._max_episode_steps = max_episode_steps(self._time_limit, control_frequency)
        self._variations = Variations(
            checked.robot, checked.randomizer, checked.noise, checked.action_delay, checked.push
        )
        self._trunk_half_height = 0.5 * checked.robot.trunk_size[2]  # m
        self._grid = model.HeightfieldGrid(
            nx=probe_map.nx,
            ny=probe_map.ny,
            resolution=probe_map.resolution,
            x_min=probe_map.x_min,
            y_min=probe_map.y_min,
            height_span=terrains.HEIGHT_MAX - terrains.HEIGHT_MIN,
        )
        self.metadata = dict(self.metadata, render_fps=round(control_frequency))

        self.observation_structure: dict[str, slice] = dict(observation.STRUCTURE)
        observation_space = spaces.Box(-observation.HIGH, observation.HIGH, dtype=np.float32)

        super().__init__(
            str(model.ASSETS_DIR / "scene.xml"),
            frame_skip,
            observation_space=observation_space,
            render_mode=render_mode,
            width=int(width),
            height=int(height),
            camera_name=camera_name,
        )
        self._closed = False
        self._lookup_ids()
        self._pose = model.standing_pose(robot=checked.robot)
        self._heightmap = None
        self._terrain_used: dict[str, Any] = {}
        self._goal: float | None = None  # m of trunk travel that cross the terrain's course
        self._crossed = False  # info["is_success"]: the goal reached in this episode
        self._prev_action = np.zeros(N_JOINTS)
        self._last_obs = np.zeros(observation.SIZE, dtype=np.float32)
        self._warning_counts: list[int] | None = None  # None until the first reset
        self._last_info: dict[str, Any] = {}  # the last valid step's readings
        self._x0 = 0.0
        self._x_prev = 0.0

    # --- construction helpers -------------------------------------------------------------
    def _initialize_simulation(self) -> tuple[mujoco.MjModel, mujoco.MjData]:
        nominal = self._variations.nominal
        mj_model = model.build_model(self._actuation, self._grid, False, self._physics, nominal)
        mj_model.vis.global_.offwidth = max(mj_model.vis.global_.offwidth, self.width)
        mj_model.vis.global_.offheight = max(mj_model.vis.global_.offheight, self.height)
        return mj_model, mujoco.MjData(mj_model)

    def _set_action_space(self) -> spaces.Box:
        low, high = [], []
        for i in range(N_LEGS):
            h_lo, h_hi = hip_range(i)
            k_lo, k_hi = KNEE_RANGE
            low += [h_lo, h_lo + k_lo]
            high += [h_hi, h_hi + k_hi]
        self.action_space = spaces.Box(
            np.array(low, dtype=np.float32), np.array(high, dtype=np.float32), dtype=np.float32
        )
        self._action_low = self.action_space.low.astype(np.float64)
        self._action_high = self.action_space.high.astype(np.float64)
        self._action_bounds = self._action_low.tolist(), self._action_high.tolist()
        return self.action_space

    def _lookup_ids(self) -> None:
        m = self.model
        legs = LEG_NAMES
        self._terrain_geom = m.geom("terrain").id
        self._hfield = m.hfield("terrain").id
        pool = model.PHYSICS[self._physics].terrain_boxes
        self._boxes = terrain_boxes.BoxTerrain(m, self._terrain_geom) if pool else None
        variations = self._variations
        box = self.observation_space.low, self.observation_space.high
        self._readings = Readings(m, self._actuation, *box, variations.nominal, variations.noise)
        variations.bind(m, self._actuation, self._physics, self._grid)
        self._trunk_body = m.body("trunk").id
        self._opt = m.opt  # live views: fetched once, a few us a step saved
        d = self.data
        self._warning_number = d.warning.number
        self._qpos, self._qvel, self._ctrl = d.qpos, d.qvel, d.ctrl
        self._actuator_ids = np.array(
            [m.actuator(f"servo{s}_{leg}").id for leg in legs for s in (1, 2)]
        )
        ordered = self._actuator_ids.tolist() == list(range(m.nu))  # a slice writes faster
        self._ctrl_index = slice(None) if ordered else self._actuator_ids
        self._physics_step = PhysicsStep(m, d, self.frame_skip, self._ctrl_index)
        root = m.joint("root")
        self._root_qpos = int(root.qposadr[0])
        self._root_qvel = int(root.dofadr[0])
        self._home_qpos = m.key("home").qpos.copy()
        if self._actuation == "sea":
            self._motor_qpos = np.array(
                [int(m.joint(f"motor{s}_{leg}").qposadr[0]) for leg in legs for s in (1, 2)]
            )

    # --- terrain --------------------------------------------------------------------------
    def _draw_terrain(self) -> None:
        if self._fixed_terrain and self._heightmap is not None:
            return
        spec = dict(self._terrain_spec)
        if spec.get("seed") is None:  # a seed of its own, drawn from the episode's RNG
            spec["seed"] = int(self.np_random.integers(0, 2**31 - 1))
        self.set_heightfield(terrains.from_spec(spec), spec)

    def set_heightfield(
        self, heightmap: terrains.HeightMap, spec: dict[str, Any] | None = None
    ) -> None:
        """Write a height map into the MuJoCo heightfield (no recompile) and re-upload it to
        every open render context. Heights (m) are stored relative to the map's lowest point,
        which becomes the hfield geom's z position. The map must be on the model's grid.
        ``spec`` is what ``info["terrain"]`` reports (default ``{"kind": "custom"}``)."""
        g = self._grid
        h = g.write(self.model, self._hfield, self._terrain_geom, heightmap)
        if self._boxes is not None:  # level patches as boxes: one contact per foot (model.md)
            kind = None if spec is None else spec.get("kind")
            flat = kind in terrain_boxes.PIECEWISE_FLAT_KINDS
            self._boxes.place(h if flat else None, g.x_min, g.y_min, g.resolution)
        mujoco.mj_kinematics(self.model, self.data)  # geom_xpos of the moved hfield
        self._physics_step.invalidate()  # the state's collision no longer holds
        self._heightmap = heightmap
        self._terrain_used = dict(spec) if spec is not None else {"kind": "custom"}
        self._goal = _course_goal(spec)
        renderer = getattr(self, "mujoco_renderer", None)
        for viewer in getattr(renderer, "_viewers", {}).values():
            viewer.make_context_current()
            mujoco.mjr_uploadHField(self.model, viewer.con, self._hfield)

    @property
    def heightmap(self) -> terrains.HeightMap:
        """The current episode's terrain."""
        return self._heightmap

    @property
    def last_action(self) -> np.ndarray:
        """The motor-angle command the servos got last (rad, 8, clipped to the box); after
        ``reset`` the home pose's servo commands: stepping it holds the pose."""
        return self._prev_action.copy()

    @property
    def command_velocity(self) -> float:
        """The forward speed command the observation reports (m/s)."""
        return self._command

    def set_command_velocity(self, command_velocity: float) -> None:
        """Command ``command_velocity`` (m/s, in [-0.2, 0.2]) from the next observation on, also
        across resets; the expert's pace follows it from its next Stance (``docs/gait-speed.md``).
        Reachable through wrappers (``env.get_wrapper_attr``) and ``VecEnv.env_method``."""
        self._command = check_command(command_velocity)

    # --- gymnasium API ---------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        check_open(self, "reset")
        check_options(options)  # none allowed; seed None or an int >= 0 (Starting State)
        return super().reset(seed=check_seed(seed), options=options)

    def reset_model(self) -> np.ndarray:
        self._draw_terrain()
        rng, sea = self.np_random, self._actuation == "sea"
        noise = None
        if self._noise > 0.0:
            noise = rng.uniform(-self._noise, self._noise, size=N_JOINTS)
        pose, qpos = self._pose, self._home_qpos  # the nominal robot's, or a drawn one's:
        drawn = self._variations.draw(self.data, rng, self._actuation)  # (model edited)
        if drawn is not None:
            pose, qpos, copied = drawn
            if copied:  # a model of other geometry copied in: its terrain is flat
                self.set_heightfield(self._heightmap, self._terrain_used)
        qpos = qpos.copy()
        ctrl = (pose.servo_command if sea else pose.theta).copy()
        if noise is not None:
            ctrl += noise
            if sea:
                qpos[self._motor_qpos] += noise
        self.data.ctrl[self._actuator_ids] = ctrl
        self.data.xfrc_applied[self._trunk_body] = 0.0
        self.set_state(qpos, np.zeros(self.model.nv))  # with mj_forward
        self._physics_step.forwarded()
        self._variations.start(ctrl, rng, float(self.data.time))
        self._warning_counts = self._warning_number.tolist()  # MuJoCo's, by mjtWarning
        self._prev_action = ctrl
        self._x0 = self._x_prev = float(self.data.qpos[self._root_qpos])
        self._crossed = False
        self._last_obs = self._get_obs()
        return self._last_obs.copy()

    def _get_reset_info(self) -> dict[str, Any]:
        position = self.data.qpos[self._root_qpos : self._root_qpos + 3].tolist()
        readings = self._readings.read(self.model, self.data, self._command)
        return self._info(position, readings, self._terrain_under_trunk(), False)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        check_open(self, "step")
        if self._warning_counts is None:
            raise error.ResetNeeded("BertCrawlEnv: call reset() before step()")
        a = np.asarray(action)
        if a.dtype.kind not in "fiu":  # complex, bool, str, object: never cast silently
            raise ValueError(f"action must be real numbers (rad), got dtype {a.dtype}")
        a = a.astype(np.float64, copy=False)
        if a.shape != _ACTION_SHAPE:
            raise ValueError(f"action must have shape (8,) (desired motor angles), got {a.shape}")
        values = a.tolist()
        if not math.isfinite(sum(values)) and not np.isfinite(a).all():  # (a sum may overflow)
            raise ValueError(f"action must be finite (no NaN or inf), got {values}")
        box = zip(values, *self._action_bounds, strict=True)
        values = [lo if v < lo else hi if v > hi else v for v, lo, hi in box]
        a = np.array(values)  # np.clip(a, low, high) in floats, cheaper
        push = self._variations.push(self.data, self.np_random, self._trunk_body)
        delay = self._variations.delay
        self._simulate(a if delay is None else delay(a))  # the servos' command: maybe late

        counts = self._warning_number.tolist()
        physics_warning = counts != self._warning_counts
        diverged = False
        if physics_warning:  # a new warning (or a reset elsewhere): which kind
            new = [n - old for n, old in zip(counts, self._warning_counts, strict=True)]
            self._warning_counts = counts
            diverged = any(new[w] > 0 for w in _DIVERGENCE_WARNINGS)
        qpos = self._qpos.tolist()
        if not (diverged or math.isfinite(sum(qpos) + sum(self._qvel.tolist()))):  # rare: each
            diverged = not (np.isfinite(self._qpos).all() and np.isfinite(self._qvel).all())
        if diverged:  # the state is garbage: the last valid step's readings, as for the obs
            self._physics_step.invalidate()
            info = {k: copy.copy(v) for k, v in self._last_info.items()}
            info["physics_warning"] = True
            info.update(rewards.ZERO)
            return self._last_obs.copy(), 0.0, True, False, info
        self._physics_step.forwarded()

        readings = self._readings.read(self.model, self.data, self._command)
        obs = readings.observation
        position = x, y, z = qpos[self._root_qpos : self._root_qpos + 3]
        roll, pitch, _ = readings.rpy
        ground = self._heightmap.height_at(x, y)  # finite: the state is
        fallen = (
            readings.trunk_contact
            or max(abs(roll), abs(pitch)) > self._max_tilt
            or z - ground - self._trunk_half_height < _MIN_TRUNK_CLEARANCE
        )
        if not (self._crossed or fallen or self._goal is None):
            self._crossed = x - self._x0 >= self._goal
        terminated = fallen or (self._terminate_on_success and self._crossed)
        dt = self._opt.timestep * self.frame_skip
        previous = self._prev_action.tolist()
        step = rewards.Step(x - self._x_prev, dt, fallen, roll, pitch, values, previous)
        terms = rewards.terms(self._weights, step)
        self._x_prev = x
        self._prev_action = a
        self._last_obs = obs
        truncated = (not terminated) and self.data.time >= self._time_limit - 1e-9
        info = self._info(position, readings, ground, physics_warning, terms, push)
        if self.render_mode == "human":
            self.render()
        return obs.copy(), float(sum(terms.values())), bool(terminated), bool(truncated), info

    def _simulate(self, action: np.ndarray) -> None:
        """The physics of one control step under the servo commands ``action``
        (:class:`bert_gym.stepping.PhysicsStep`: ``frame_skip`` MuJoCo steps and the readings'
        ``mj_forward``)."""
        self._physics_step(action, self._warning_counts)

    # --- readings ---------------------------------------------------------------------------
    def _get_obs(self) -> np.ndarray:
        return self._readings.observation(self.data, self._command)  # bert_gym.readings

    def _terrain_under_trunk(self) -> float:
        """Terrain height under the trunk's centre, m (0 if the state is not finite)."""
        x, y = self.data.qpos[self._root_qpos : self._root_qpos + 2]
        if not (math.isfinite(x) and math.isfinite(y)):
            return 0.0
        return float(self._heightmap.height_at(float(x), float(y)))

    def foot_contacts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per foot: in contact (bool), total normal force (N), mean contact point (m, world)."""
        in_contact, forces, points, *_ = self._readings.contacts(self.model, self.data)
        return in_contact, forces, np.array(points)

    @property
    def spec(self) -> EnvSpec | None:
        """The spec ``gym.make`` gave, with ``max_episode_steps`` this env's own step limit
        (``time_limit * control_frequency``) where the registry left it None: the env truncates
        there itself, and so do tools that wrap it from its spec (Minari, d3rlpy)."""
        return self._spec

    @spec.setter
    def spec(self, value: EnvSpec | None) -> None:
        if value is not None and value.max_episode_steps is None:
            value = dataclasses.replace(value, max_episode_steps=self._max_episode_steps)
        self._spec = value

    def _info(
        self,
        position: list[float],
        readings: StepReadings,
        ground: float,
        physics_warning: bool,
        terms: Mapping[str, float] = rewards.ZERO,
        push: tuple[float, float, float] = NO_FORCE,
    ) -> dict[str, Any]:
        """The info of a valid state (Info in the class docstring) from ``readings``
        (:meth:`bert_gym.readings.Readings.read`); ``terms`` the weighted reward terms by info key
        (:func:`bert_gym.rewards.terms`; zeros at reset). Kept as the last valid readings
        (``_last_info``), which a divergence reports again."""
        x, _, z = position
        r = readings
        self._last_info = info = {
            "trunk_position": np.array(position),
            "trunk_rpy": np.array(r.rpy),
            "contact": r.in_contact,
            "shank_contact": r.shank_contact,
            "contact_forces": r.forces,
            "stability_margin": r.margin,
            "support_feet": r.support_feet,
            "terrain_height": ground,
            "height_above_terrain": z - ground,
            "distance": x - self._x0,
            "physics_warning": physics_warning,
            "terrain": dict(self._terrain_used),
            "robot": self._variations.info(),
            "push": np.array(push),
            "is_success": self._crossed,
            **terms,
        }
        return info

    def render(self) -> np.ndarray | None:
        """Render in ``render_mode``; this env's GL context is made current first, so that
        several environments in one process each show their own terrain (after ``close``, or
        without a render mode: :mod:`bert_gym.lifecycle`)."""
        check_open(self, "render")
        check_render_mode(self.render_mode, self.metadata["render_modes"])
        viewer = self.mujoco_renderer._get_viewer(self.render_mode)
        if hasattr(viewer, "make_context_current"):
            viewer.make_context_current()
        return super().render()

    # --- lifecycle ----------------------------------------------------------------------------
    def close(self) -> None:
        if getattr(self, "_closed", True):
            return
        self._closed = True
        # Gymnasium's viewers destroy their GL context but keep their MjrContext, whose garbage
        # collection frees GL ids in the then current context, another env's (docs/reliability.md)
        for viewer in getattr(self.mujoco_renderer, "_viewers", {}).values():
            viewer.make_context_current()
            viewer.con.free()
        super().close()

    def __getstate__(self) -> dict[str, Any]:
        return env_state.snapshot(self)

    def __setstate__(self, state: dict[str, Any]) -> None:
        env_state.restore(self, state)
