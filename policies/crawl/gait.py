"""The static walking algorithm of thesis ch. 4 (Fig. 4.13) on top of the virtual equilibrium.

Phases: Init (§4.4.1) -> Stance (§4.4.2) -> Next leg (§4.4.3, Alg. 1) -> Move CoG (§4.4.4,
eq. 4.4, Algs. 2-3) -> Unload (§4.4.5) -> Step (§4.4.6, eq. 4.5) -> Load (§4.4.7) -> Stance ...
in the gait sequence Rr-Fr-Rl-Fl (§4.2). ``Stop`` holds the last equilibrium after an error.

The controller reads only what Bert's sensors give (motor and joint encoders, IMU roll and
pitch, the speed command), through the observation layout of :mod:`bert_gym.observation`.
It keeps its own map of the feet in a ground frame F (z along gravity, x along the heading),
fixed between re-estimations; all plans are relative to the feet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from bert_gym import kinematics as kin
from bert_gym import observation, robot
from policies.crawl import equilibrium as ve
from policies.crawl import planner
from policies.crawl.hermite import quintic

_STRUCT = observation.STRUCTURE
_ALL = np.ones(robot.N_LEGS, dtype=bool)


class Phase(IntEnum):
    """Locomotion phases of Fig. 4.13 (telemetry codes)."""

    INIT = 0
    STANCE = 1
    NEXT_LEG = 2
    MOVE_COG = 3
    UNLOAD = 4
    STEP = 5
    LOAD = 6
    STOP = 7
    BALANCE = 8  # a transition asked for through :meth:`CrawlController.balance` (Sims. 1-2)


class Error(IntEnum):
    """Error codes (telemetry)."""

    NONE = 0
    HEIGHT_LIMITS = 1  # §4.4.4: z_max == z_min, the SM threshold cannot be reached here
    NO_GROUND = 2  # the swing foot found no ground within ``max_descent``
    EQUILIBRIUM = 3  # the virtual equilibrium has no solution (singular, unreachable)


@dataclass(frozen=True)
class GaitParams:
    """Parameters of the walking controller, with thesis-derived defaults.

    Times in s, lengths in m, forces in N, angles in rad. ``step_length`` (S: the swing foot
    lands S ahead of where it lifted off; Fig. 4.22 measures S from the shoulder instead, see
    docs/thesis-notes.md), ``sm_threshold`` and ``body_height`` come from the workspace
    analysis (``benchmarks/workspace.py``).
    """

    control_frequency: float = 50.0  # Hz, must match the environment's
    sm_threshold: float = 0.03  # m, SM_threshold of §4.4.4 (thesis: 3 cm)
    sm_min: float = 0.02  # m, lowest margin accepted where Alg. 3's band is closed at 3 cm
    step_length: float = 0.05  # m, how far a swing foot moves forward (S, Fig. 4.22)
    step_height: float = 0.025  # m, swing foot clearance above its lift-off height
    body_height: float = 0.14  # m, z_b after Init, above the mean sole height
    init_time: float = 1.0  # s, Init transition to the nominal pose
    stance_time: float = 0.2  # s, settling in Stance before the next leg
    cog_speed: float = 0.1  # m/s, Move CoG speed (Fig. 3.1 uses 2 cm/s)
    min_move_time: float = 0.8  # s, shortest Move CoG transition
    unload_time: float = 0.6  # s, a: a_k -> -1 (§4.4.5; Sim. 2 uses 2 s)
    load_time: float = 0.6  # s, a: -1 -> 0 (§4.4.7)
    step_time: float = 0.8  # s, nominal swing duration (lift, forward, lower)
    contact_threshold: float = 0.3  # N, f_z of eq. 4.5 that ends the step
    landing_depth: float = 0.005  # m, the swing ends this far below the lift-off height
    max_descent: float = 0.04  # m, how far below its lift-off height the foot searches
    descent_speed: float = 0.03  # m/s, speed of the search below the lift-off height
    reach_fraction: float = 0.97  # of l1 + l2, the longest leg Alg. 3 allows
    joint_margin: float = math.radians(3.0)  # rad, kept from the Tab. 4.1 limits
    servo_kp: float | None = robot.SERVO_KP  # Nm/rad; None for actuation="ideal"

    def __post_init__(self) -> None:
        checks = {
            "control_frequency": (1.0, 2000.0),
            "sm_threshold": (0.0, 0.09),
            "sm_min": (0.0, 0.09),
            "step_length": (0.0, 0.1),
            "step_height": (0.0, 0.06),
            "body_height": (0.05, 0.16),
            "contact_threshold": (0.0, 20.0),
            "reach_fraction": (0.5, 1.0),
        }
        for name, (lo, hi) in checks.items():
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and lo <= value <= hi):
                raise ValueError(f"{name} must be in [{lo}, {hi}], got {value!r}")
        for name in (
            "init_time",
            "stance_time",
            "min_move_time",
            "unload_time",
            "load_time",
            "step_time",
            "cog_speed",
            "descent_speed",
            "max_descent",
        ):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0):
                raise ValueError(f"{name} must be > 0, got {value!r}")


@dataclass
class Telemetry:
    """What the controller did in its last tick (thesis Figs. 5.3-5.6, 6.4)."""

    phase: int = int(Phase.INIT)
    selected_leg: int = planner.FL
    a_des: float = 0.0
    planned_sm: float = float("nan")
    z_max: float = float("nan")
    z_min: float = float("nan")
    error: int = int(Error.NONE)
    step_count: int = 0
    contact_force: float = 0.0  # N, eq. 4.5 estimate on the swing leg
    pose_des: np.ndarray = field(default_factory=lambda: np.zeros(4))
    task_des: np.ndarray = field(default_factory=lambda: np.zeros(4))  # [x_b, z_b, roll, pitch]


class CrawlController:
    """One Bert's walking controller; :meth:`act` maps an observation to servo commands."""

    def __init__(self, params: GaitParams | None = None) -> None:
        self.params = GaitParams() if params is None else params
        self.dt = 1.0 / self.params.control_frequency
        p = self.params
        # where the feet land (Fig. 4.22): the periodic gait's pattern, computed once (cached)
        self._landing_offsets, self.pattern_margin = planner.feasible_landing_offsets(
            p.step_length,
            p.sm_threshold,
            min(p.sm_min, p.sm_threshold),
            p.reach_fraction,
            p.joint_margin,
        )
        self.reset()

    def reset(self) -> None:
        """Forget everything: the next :meth:`act` runs Init."""
        self.telemetry = Telemetry()
        self._t = 0.0
        self._phase = Phase.INIT
        self._phase_t0 = 0.0
        self._feet = np.zeros((robot.N_LEGS, 3))
        self._psi = np.zeros(robot.N_LEGS)
        self._stance = _ALL.copy()
        self._selected = planner.FL
        self._a = 0.0
        self._pose = ve.Pose(0.0, self.params.body_height)
        self._pose_from = self._pose
        self._pose_to = self._pose
        self._move_time = 1.0
        self._a_from = 0.0
        self._a_to = 0.0
        self._map_blend: tuple | None = None
        self._swing: dict[str, np.ndarray | float] = {}
        self._last: ve.Solution | None = None
        self._error = Error.NONE
        self._pending: tuple[np.ndarray, int | None, float | None, float] | None = None

    def balance(
        self,
        displacement: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
        leg: int | None = None,
        a: float | None = None,
        duration: float = 1.5,
    ) -> None:
        """Ask for a balancing transition without stepping (thesis Sims. 1 and 2).

        ``displacement`` moves the desired ``[x_b, z_b, roll, pitch]`` (m, m, rad, rad) from
        where they are; ``leg`` and ``a`` drive the load coordinate of that leg (eq. 3.14) to
        ``a`` (``-1`` unloads it, ``0`` gives it its balanced share). The transition is a
        quintic of ``duration`` s (§3.4) and starts at the next tick in Stance, i.e. after
        Init and while the speed command is zero.
        """
        if not duration > 0:
            raise ValueError(f"duration must be > 0 s, got {duration!r}")
        if leg is not None and leg not in range(robot.N_LEGS):
            raise ValueError(f"leg must be in 0..3 (Fr, Fl, Rl, Rr), got {leg!r}")
        if a is not None and not -1.0 <= a <= 1.0:
            raise ValueError(f"a must be in [-1, 1], got {a!r}")
        self._pending = (np.asarray(displacement, dtype=float), leg, a, float(duration))

    def _start_balance(
        self, displacement: np.ndarray, leg: int | None, a: float | None, duration: float
    ) -> None:
        self._pending = None
        if leg is not None and leg != self._selected:  # Alg. 1: switch with theta continuous
            self._switch_leg(leg)
        self._pose_from = self._pose
        self._pose_to = ve.Pose(*map(float, self._pose.as_array() + displacement))
        self._a_from = self._a
        self._a_to = self._a if a is None else float(a)
        self._move_time = duration
        self._enter(Phase.BALANCE)

    # --- sensing ----------------------------------------------------------------------------
    @staticmethod
    def _read(obs: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, float, float]:
        o = np.asarray(obs, dtype=np.float64)
        theta = o[_STRUCT["motor_angles"]]
        q = o[_STRUCT["joint_angles"]]
        imu = o[_STRUCT["imu"]]
        return theta, q, float(imu[0]), float(imu[1]), float(o[_STRUCT["command"]][0])

    def _body_estimate(
        self, q: np.ndarray, roll: float, pitch: float, legs: np.ndarray
    ) -> np.ndarray:
        """B in F from the feet of ``legs`` that stand where the map says (§4.4.2, Fig. 4.14)."""
        rel = kin.feet_heading(q, roll, pitch)
        anchored = ve.rolled_feet(self._feet, self._psi, q, pitch)
        return np.mean(anchored[legs] - rel[legs], axis=0)

    def _reestimate(self, q: np.ndarray, roll: float, pitch: float, legs: np.ndarray) -> None:
        """Stance re-estimation (§4.4.2): feet of ``legs`` from kinematics and the IMU, placed in F
        through B as estimated from the other stance feet (or all of them)."""
        rel = kin.feet_heading(q, roll, pitch)
        body = self._body_estimate(
            q, roll, pitch, self._stance & ~legs if (self._stance & ~legs).any() else self._stance
        )
        self._feet[legs] = body + rel[legs]
        self._psi[legs] = q[1::2][legs] + pitch

    # --- the tick ---------------------------------------------------------------------------
    def act(self, obs: np.ndarray) -> np.ndarray:
        """One control tick: servo commands (8, rad) for this observation."""
        theta, q, roll, pitch, command = self._read(obs)
        p = self.params
        if self._phase == Phase.INIT and self._t == 0.0:
            self._start_init(q, roll, pitch)
        self._t += self.dt
        elapsed = self._t - self._phase_t0
        phase = self._phase

        if phase == Phase.INIT:
            self._pose = self._interp_pose(elapsed, p.init_time)
            if elapsed >= p.init_time:
                self._enter(Phase.STANCE)
        elif phase == Phase.STANCE:
            if self._pending is not None:
                self._start_balance(*self._pending)
            elif elapsed >= p.stance_time and command > 0.0:
                feet, psi = self._feet.copy(), self._psi.copy()
                self._switch_leg(planner.next_leg(self._selected))  # Alg. 1 on the map in use
                self._reestimate(q, roll, pitch, _ALL.copy())
                self._plan_move()  # plans on the re-estimated map
                if self._phase == Phase.MOVE_COG:  # and blends into it while the CoG moves
                    measured = self._feet.copy(), self._psi.copy()
                    self._feet, self._psi = feet, psi
                    self._blend_map(*measured, self._move_time)
        elif phase == Phase.BALANCE:
            self._pose = self._interp_pose(elapsed, self._move_time)
            self._a = float(quintic(elapsed, 0.0, self._move_time, self._a_from, self._a_to))
            if elapsed >= self._move_time:
                self._enter(Phase.STANCE)
        elif phase == Phase.MOVE_COG:
            self._pose = self._interp_pose(elapsed, self._move_time)
            self._a = float(quintic(elapsed, 0.0, self._move_time, self._a_from, self._a_to))
            if elapsed >= self._move_time:
                self._enter(Phase.UNLOAD)
                self._a_from = self._a
        elif phase == Phase.UNLOAD:
            self._a = float(quintic(elapsed, 0.0, p.unload_time, self._a_from, -1.0))
            if elapsed >= p.unload_time:
                self._start_step()
        elif phase == Phase.STEP:
            self._swing_tick(elapsed, theta, q, roll, pitch)
        elif phase == Phase.LOAD:
            self._a = float(quintic(elapsed, 0.0, p.load_time, -1.0, 0.0))

            if elapsed >= p.load_time:
                self.telemetry.step_count += 1
                self._enter(Phase.STANCE)

        self._apply_map_blend()
        sol = self._solve()
        if not sol.ok and self._phase != Phase.STOP:
            if self._last is not None:
                self._stop(Error.EQUILIBRIUM)
                sol = self._last
        if sol.ok:
            self._last = sol
        t = self.telemetry
        t.phase = int(self._phase)
        t.selected_leg = int(self._selected)
        t.a_des = float(self._a) if self._stance.all() else -1.0
        t.error = int(self._error)
        t.pose_des = self._pose.as_array()
        t.task_des = self._task_coordinates_des()
        return (self._last if self._last is not None else sol).command.copy()

    def _blend_map(self, feet: np.ndarray, psi: np.ndarray, duration: float) -> None:
        """Move the feet map from what it is to ``feet``/``psi`` over ``duration`` s (quintic),
        so that a re-estimation does not step theta (Figs. 4.16, 4.20)."""
        self._map_blend = (
            self._feet.copy(),
            self._psi.copy(),
            feet.copy(),
            psi.copy(),
            self._t,
            duration,
        )

    def _apply_map_blend(self) -> None:
        if self._map_blend is None:
            return
        feet0, psi0, feet1, psi1, t0, duration = self._map_blend
        self._feet = quintic(self._t, t0, t0 + duration, feet0, feet1)
        self._psi = quintic(self._t, t0, t0 + duration, psi0, psi1)
        if self._t >= t0 + duration:
            self._map_blend = None

    def _task_coordinates_des(self) -> np.ndarray:
        """Desired ``[x_b, z_b, roll, pitch]`` as the observation defines them (§3.1): x_b from
        the diagonal intersection W of the mapped feet, z_b above their mean sole height."""
        feet = self._feet if self._last is None else self._last.feet  # rolled centres
        w = kin.diagonal_intersection(feet[:, :2])
        ground = float(np.mean(feet[:, 2])) - robot.FOOT_RADIUS
        pose = self._pose
        return np.array([pose.x - w[0], pose.z - ground, pose.roll, pose.pitch])

    def _solve(self) -> ve.Solution:
        if self._phase == Phase.STOP and self._last is not None:
            return self._last
        selected = self._selected if self._stance.all() else None
        return ve.solve(
            self._pose, self._feet, self._stance, self._psi, selected, self._a, self.params.servo_kp
        )

    # --- phases -----------------------------------------------------------------------------
    def _enter(self, phase: Phase) -> None:
        self._phase = phase
        self._phase_t0 = self._t

    def _stop(self, error: Error) -> None:
        self._error = error
        self._enter(Phase.STOP)

    def _interp_pose(self, elapsed: float, duration: float) -> ve.Pose:
        v = quintic(elapsed, 0.0, duration, self._pose_from.as_array(), self._pose_to.as_array())
        return ve.Pose(*map(float, v))

    def _start_init(self, q: np.ndarray, roll: float, pitch: float) -> None:
        """Init (§4.4.1): four feet down, a = 0, selected leg Fl; F has its origin under B at the
        mean sole height, and the trunk moves to the nominal height with zero attitude."""
        rel = kin.feet_heading(q, roll, pitch)
        z_b = -float(np.mean(rel[:, 2] - robot.FOOT_RADIUS))
        body = np.array([0.0, 0.0, z_b])
        self._feet = body + rel
        self._psi = q[1::2] + pitch
        self._stance = _ALL.copy()
        self._selected = planner.FL
        self._a = 0.0
        self._pose_from = ve.Pose(0.0, z_b, roll, pitch)
        ground = float(np.mean(self._feet[:, 2])) - robot.FOOT_RADIUS
        self._pose_to = ve.Pose(0.0, ground + self.params.body_height, 0.0, 0.0)
        self._pose = self._pose_from
        self._enter(Phase.INIT)

    def _switch_leg(self, new: int) -> None:
        """Next leg (§4.4.3), Alg. 1: the new leg's a^des is the load share it has now, so the
        motor angles do not move when the selection flags change (Figs. 4.15-4.16)."""
        self._enter(Phase.NEXT_LEG)
        current = ve.solve(
            self._pose, self._feet, _ALL, self._psi, self._selected, self._a, self.params.servo_kp
        )
        self._a = ve.load_coordinate(current.forces[:, 2], new)
        self._selected = new

    def _plan_move(self) -> None:
        """Move CoG (§4.4.4): the CoG target for lifting the selected leg."""
        p = self.params
        new = self._selected
        # Move CoG: the x that gives SM_threshold, at a body height inside Alg. 3's band. Where
        # the band is closed (uneven ground) the margin is lowered in 5 mm steps down to
        # ``sm_min`` before giving up with error code 1 (docs/thesis-notes.md)
        plan = None
        threshold = p.sm_threshold
        while plan is None and threshold >= p.sm_min - 1e-12:
            plan = self._plan_shift(new, threshold)
            threshold -= 0.005
        if plan is None:
            self._stop(Error.HEIGHT_LIMITS)
            return
        x_target, z_target, sm = plan
        self.telemetry.planned_sm = float(sm)
        self._pose_from = self._pose
        self._pose_to = ve.Pose(x_target, z_target, 0.0, 0.0)
        # a at the target: the most even load share there (Alg. 1's a_{k+1} is only right for
        # the CoG where the switch happened; held fixed while the CoG moves it could ask a
        # foot to pull)
        target = ve.solve(self._pose_to, self._feet, _ALL, self._psi, None, 0.0, p.servo_kp)
        self._a_from, self._a_to = self._a, ve.load_coordinate(target.forces[:, 2], new)
        distance = math.hypot(x_target - self._pose.x, z_target - self._pose.z)
        self._move_time = max(p.min_move_time, distance / p.cog_speed)
        self._enter(Phase.MOVE_COG)

    def _plan_shift(self, leg: int, threshold: float) -> tuple[float, float, float] | None:
        """Move CoG target for lifting ``leg`` with margin ``threshold`` (eq. 4.4, Alg. 3):
        ``(x, z, margin planned)``, or None when Alg. 3's band is closed (z_max == z_min)."""
        p = self.params
        x_target, _ = planner.shift_for_margin(
            self._feet, leg, self._pose.x, self._pose.z, threshold, self._psi
        )
        limits = planner.body_height_limits(
            self._feet, x_target, reach_fraction=p.reach_fraction, joint_margin=p.joint_margin
        )
        self.telemetry.z_max, self.telemetry.z_min = limits.z_max, limits.z_min
        if not limits.feasible:
            return None
        z_target = limits.middle
        x_target, sm = planner.shift_for_margin(
            self._feet, leg, x_target, z_target, threshold, self._psi
        )
        return x_target, z_target, sm

    def _start_step(self) -> None:
        """Step (§4.4.6): switch to three contacts (the leg carries nothing now, Fig. 4.20) and
        plan the swing: up by ``step_height``, forward to where the periodic gait of
        ``step_length`` puts this foot relative to its shoulder (Fig. 4.22 with one S per leg,
        :func:`policies.crawl.planner.landing_offsets`), down to the lift-off height, then on
        downwards until contact."""
        leg = self._selected
        assert self._last is not None
        start = self._last.feet[leg].copy()  # where the rolled foot is now
        self._feet[leg] = start
        self._stance = _ALL.copy()
        self._stance[leg] = False
        offsets = self._landing_offsets
        target_x = self._pose.x + robot.SHOULDER_POSITIONS[leg, 0] + offsets[leg]
        self._swing = {"start": start, "target_x": target_x}
        self._enter(Phase.STEP)

    def _swing_tick(
        self, elapsed: float, theta: np.ndarray, q: np.ndarray, roll: float, pitch: float
    ) -> None:
        p = self.params
        leg = self._selected
        start = self._swing["start"]
        t_lift, t_fwd = 0.3 * p.step_time, 0.7 * p.step_time
        foot = start.copy()
        foot[0] = float(
            quintic(
                elapsed, 0.15 * p.step_time, 0.85 * p.step_time, start[0], self._swing["target_x"]
            )
        )
        if elapsed < t_lift:
            foot[2] = float(quintic(elapsed, 0.0, t_lift, start[2], start[2] + p.step_height))
        elif elapsed < p.step_time:
            low = start[2] - p.landing_depth
            foot[2] = float(quintic(elapsed, t_fwd, p.step_time, start[2] + p.step_height, low))
        else:  # no ground where it was: search downwards (Fig. 4.21), slowly
            foot[2] = start[2] - p.landing_depth - p.descent_speed * (elapsed - p.step_time)
        self._feet[leg] = foot
        # contact detection from the spring torques, eq. 4.5 (after the foot has left)
        force = self._leg_force(theta, q, roll, pitch, leg)
        self.telemetry.contact_force = force
        if elapsed > t_fwd and force > p.contact_threshold:
            self._touchdown(q, roll, pitch)
        elif foot[2] < start[2] - p.max_descent:
            self._stop(Error.NO_GROUND)

    def _leg_force(
        self, theta: np.ndarray, q: np.ndarray, roll: float, pitch: float, leg: int
    ) -> float:
        """Vertical ground force on ``leg`` (N) from its spring torques, eq. 4.5."""
        tau = kin.spring_torques(theta, q) - kin.leg_gravity_torques(q, roll, pitch)
        f_body = kin.foot_forces_from_torques(q, tau, roll, pitch)[leg]
        f = kin.trunk_rotation(roll, pitch) @ np.array([f_body[0], 0.0, f_body[1]])
        return float(f[2])

    def _touchdown(self, q: np.ndarray, roll: float, pitch: float) -> None:
        """Contact: Load (§4.4.7). The foot's measured position becomes its anchor; the map
        moves there from the commanded swing point (a few mm below, where the ground stopped
        the foot) during Load, so that theta stays continuous at the framework switch."""
        leg = self._selected
        feet, psi = self._feet.copy(), self._psi.copy()
        legs = np.zeros(robot.N_LEGS, dtype=bool)
        legs[leg] = True
        self._reestimate(q, roll, pitch, legs)
        measured = self._feet.copy(), self._psi.copy()
        self._feet, self._psi = feet, psi
        self._psi[leg] = measured[1][leg]  # roll from the measured shank angle on
        self._blend_map(*measured, self.params.load_time)
        self._stance = _ALL.copy()
        self._a = -1.0
        self._enter(Phase.LOAD)
