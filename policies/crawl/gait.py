"""The static walking algorithm of thesis ch. 4 (Fig. 4.13) on top of the virtual equilibrium.

Phases: Init (§4.4.1) -> Stance (§4.4.2) -> Next leg (§4.4.3, Alg. 1, and the plan of Move
CoG: eq. 4.4, Algs. 2-3) -> Move CoG (§4.4.4) -> Unload (§4.4.5) -> Step (§4.4.6, Fig. 4.21,
eq. 4.5) -> Load (§4.4.7) -> Stance ... in the gait sequence Rr-Fr-Rl-Fl (§4.2). ``Stop``
holds the last equilibrium after an error. The machine is data (:mod:`policies.crawl.fsm`):
one handler per phase returns an event, the transition table picks the next phase.

The controller reads only what Bert's sensors give (motor and joint encoders, IMU roll and
pitch, the speed command), through the observation layout of :mod:`bert_gym.observation`.
It keeps its own map of the feet in a ground frame F (z along gravity, x along the heading),
fixed between re-estimations; all plans are relative to the feet.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Collection
from dataclasses import replace

import numpy as np

from bert_gym import kinematics as kin
from bert_gym import robot as bert
from policies.crawl import drift, landing, margin_gate, overlap, planner, replan, slide, stance
from policies.crawl import equilibrium as ve
from policies.crawl.command import PaceFollower
from policies.crawl.fsm import ERROR_OF_EVENT, NO_EQUILIBRIUM, Error, Phase, next_phase
from policies.crawl.hermite import quintic_launched
from policies.crawl.motion import (
    BalanceRequest,
    MapBlend,
    StepPlan,
    Transition,
    UnloadRamp,
    move_cog_step,
)
from policies.crawl.pace_tables import THESIS_TABLE, PaceTable
from policies.crawl.params import GaitParams
from policies.crawl.sensors import Sensors as _Sensors
from policies.crawl.swing import SwingPlan, retry_plan, swing_point
from policies.crawl.telemetry import Telemetry

__all__ = ["CrawlController", "Error", "GaitParams", "Phase", "Telemetry"]

_ALL = np.ones(bert.N_LEGS, dtype=bool)


class CrawlController:
    """One Bert's walking controller; :meth:`act` maps an observation to servo commands.

    ``params`` are the gait's parameters. With ``params.follow_command`` (the default) the
    speed command of the observation sets the pace (issue 10, :func:`policies.crawl.pace.pace`):
    in every Stance the controller reads ``command_velocity`` (m/s) and, if the pace it asks
    for differs from the one in use, takes the pace's values of the timing and stride
    parameters (:data:`policies.crawl.pace.PACE_FIELDS`) for the next step, except those named
    in ``pinned`` (kept as ``params`` has them). A command at or below
    :data:`policies.crawl.pace.DEADBAND` stands still in the four-foot stance; one above
    :data:`policies.crawl.pace.MAX_SPEED` is clamped (``telemetry.pace_clamped``). The pace
    changes only in Stance (all four feet down, no transition running), so a new command is
    followed from the next step on. Without ``follow_command`` the parameters stay as given
    and any command > 0 walks.

    ``robot`` (a :class:`bert_gym.robot.Robot`, the thesis' Bert by default) is the robot the
    controller's model is of: its kinematics, virtual equilibrium, planner and swing read its
    geometry, knees, masses, feet and springs. The servo gain of the equilibrium's compliance
    correction is ``params.servo_kp`` (``CrawlPolicy`` sets it from the robot). The pace
    follows ``pace_table`` (:mod:`policies.crawl.pace_tables`; the thesis' Bert's by default).
    """

    def __init__(
        self,
        params: GaitParams | None = None,
        pinned: Collection[str] = (),
        robot: bert.Robot = bert.THESIS,
        pace_table: PaceTable = THESIS_TABLE,
    ) -> None:
        self.robot = robot
        self.pace_table = pace_table
        self._shoulders = kin.constants(robot).shoulders  # (4, 3) m in B
        self._foot_radius = robot.foot_radius  # m
        self.base_params = GaitParams() if params is None else params
        self.pinned = frozenset(pinned)  # reset()'s PaceFollower checks them (ValueError)
        self.dt = 1.0 / self.base_params.control_frequency
        self._handlers: dict[Phase, Callable[[float, _Sensors], str | None]] = {
            Phase.INIT: self._init_tick,
            Phase.STANCE: self._stance_tick,
            Phase.BALANCE: self._balance_tick,
            Phase.NEXT_LEG: self._next_leg_tick,
            Phase.MOVE_COG: self._move_cog_tick,
            Phase.UNLOAD: self._unload_tick,
            Phase.STEP: self._step_tick,
            Phase.LOAD: self._load_tick,
            Phase.STOP: self._stop_tick,
        }
        self._on_enter: dict[Phase, Callable[[_Sensors], None]] = {
            Phase.STEP: self._enter_step,
            Phase.LOAD: self._enter_load,
        }
        self.reset()

    def _use_params(self, params: GaitParams) -> None:
        """Walk with ``params`` from now on; the foot pattern of Fig. 4.22 follows its stride
        (``planner.feasible_landing_offsets``, cached per stride)."""
        self.params = params
        self._landing_offsets, self.pattern_margin = planner.feasible_landing_offsets(
            params.step_length,
            params.sm_threshold,
            min(params.sm_min, params.sm_threshold),
            params.reach_fraction,
            params.joint_margin,
            self.robot,
        )

    def _follow_command(self, command: float) -> bool:
        """The pace for ``command`` (m/s) on the ground under the feet
        (:meth:`policies.crawl.command.PaceFollower.follow`), taken in Stance; True if it
        walks."""
        paced = self._pacer.follow(command, self._feet[:, 2])
        t = self.telemetry
        t.command, t.rough = command, paced.rough
        t.planned_speed, t.pace_clamped = paced.planned_speed, paced.clamped
        if paced.params != self.params:  # also when a request went back to neutral
            self._use_params(paced.params)
        return paced.walking

    def request_gait(self, **factors: float) -> None:
        """Scale the gait from the next Stance on (a gait-level residual, issue 12): factors of
        :data:`policies.crawl.pace.GAIT_REQUEST_FIELDS` (see :func:`pace.requested_values`)
        that hold until the next request; 1 (or an empty request) is the expert, bit for bit."""
        self._pacer.request(**factors)

    def reset(self) -> None:
        """Forget everything: the next :meth:`act` runs Init."""
        self._pacer = PaceFollower(self.base_params, self.pinned, self.pace_table)
        self._use_params(self.base_params)
        self.telemetry = Telemetry()
        self._t = 0.0
        self._phase = Phase.INIT
        self._phase_t0 = 0.0
        self._started = False
        self._feet = np.zeros((bert.N_LEGS, 3))
        self._psi = np.zeros(bert.N_LEGS)
        self._stance = _ALL.copy()
        self._selected = planner.FL
        self._a = 0.0
        self._pose = ve.Pose(0.0, self.params.body_height)
        self._motion = Transition(self._pose, self._pose, self.params.init_time)  # Init, Balance
        self._step: StepPlan | None = None  # from Next leg to Load: plan, unload ramp, swing
        self._map_blend: MapBlend | None = None
        self._replaces_in_row = 0  # foot re-placements since the last step planned at once
        self._replans_in_row = 0  # re-placements of other feet (replan) since then
        self._resume: int | None = None  # the leg after a replan's step, instead of the next
        self._load_motion: Transition | None = None  # Load's trunk motion (landing.load_plan)
        self._load_to = 0.0  # the load coordinate Load ends at (landing.load_plan)
        self._last: ve.Solution | None = None
        self._error = Error.NONE
        self._pending: BalanceRequest | None = None
        p = self.base_params
        mode = p.drift_compensation
        self._attitude = (
            drift.AttitudeReference(p.attitude_gain, p.attitude_limit)
            if drift.uses_attitude(mode)
            else None
        )
        self._friction_ff = drift.uses_friction(mode) and p.model_friction > 0.0

    @property
    def phase(self) -> Phase:
        """The phase the controller is in."""
        return self._phase

    @property
    def equilibrium(self) -> ve.Solution | None:
        """The virtual equilibrium (ch. 3) the last tick commanded, in the controller's model of
        its robot: joint angles, motor angles, spring torques ``tau`` (Nm), ground forces (N in
        F), feet and CoG (m in F). None before the first tick."""
        return self._last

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
        self._pending = BalanceRequest.checked(displacement, leg, a, duration)

    # --- the tick ---------------------------------------------------------------------------
    def act(self, obs: np.ndarray) -> np.ndarray:
        """One control tick: servo commands (8, rad) for this observation."""
        s = _Sensors.read(obs)
        if not self._started:
            self._start_init(s)
        self._t += self.dt
        event = self._slid(s) if self._phase in (Phase.MOVE_COG, Phase.UNLOAD) else None
        if event is None:
            event = self._handlers[self._phase](self._t - self._phase_t0, s)
        if event is not None:
            self._transition(event, s)
        self._apply_map_blend()
        if self._attitude is not None:  # ch. 6: the attitude reference, four feet down
            four = bool(self._stance.all()) and self._phase not in (Phase.INIT, Phase.STOP)
            pose = self._pose
            self._attitude.update(pose.roll, pose.pitch, s.roll, s.pitch, four, self.dt)
        sol = self._solve()
        if not sol.ok and self._phase != Phase.STOP and self._last is not None:
            self._transition(NO_EQUILIBRIUM, s)
            sol = self._last
        if sol.ok:
            self._last = sol
        t = self.telemetry
        t.phase = int(self._phase)
        t.selected_leg = int(self._selected)
        t.a_des = float(self._a) if all(self._stance.tolist()) else -1.0
        t.error = int(self._error)
        t.pose_des = self._pose.as_array()
        rolled = self._feet if self._last is None else self._last.feet  # the observation's (§3.1)
        t.task_des = stance.desired_task_coordinates(self._pose, rolled, self.robot)
        out = self._last if self._last is not None else sol
        if self._friction_ff:  # ch. 6: the friction in the model
            p = self.params
            return out.command + drift.friction_feedforward(
                out.q, s.q, p.model_friction, self.robot.spring_stiffness, p.servo_kp
            )
        return out.command.copy()

    def _transition(self, event: str, s: _Sensors) -> None:
        """Follow the table (:data:`policies.crawl.fsm.TRANSITIONS`) and run the entry action."""
        phase = next_phase(self._phase, event)
        if phase == Phase.STOP:
            self._error = ERROR_OF_EVENT[event]
        self._phase = phase
        self._phase_t0 = self._t
        enter = self._on_enter.get(phase)
        if enter is not None:
            enter(s)

    # --- phase handlers (one per phase of Fig. 4.13) ------------------------------------------
    def _init_tick(self, elapsed: float, s: _Sensors) -> str | None:
        self._pose = self._motion.pose(elapsed)
        return "posed" if elapsed >= self._motion.duration else None

    def _stance_tick(self, elapsed: float, s: _Sensors) -> str | None:
        if self._pending is not None:
            self._start_balance(self._pending)
            return "balance"
        walking = self._follow_command(s.command)
        if elapsed >= self.params.stance_time and walking:
            return "go"
        return None

    def _balance_tick(self, elapsed: float, s: _Sensors) -> str | None:
        self._pose = self._motion.pose(elapsed)
        self._a = self._motion.a(elapsed)
        return "done" if elapsed >= self._motion.duration else None

    def _next_leg_tick(self, elapsed: float, s: _Sensors) -> str | None:
        """Next leg (§4.4.3) with Alg. 1, then the stance re-estimation (§4.4.2) and the plan
        of Move CoG on it (§4.4.4); the measured map is blended in while the CoG moves. Where
        no plan exists for the next leg, the leg that stepped last is re-placed
        ``replace_shift`` further forward first (at most ``max_replaces`` times in a row; with
        ``replan_search`` "deep" only where that moves the next leg's critical edge,
        :func:`policies.crawl.replan.replaces_last`); where that has none either, the re-plan
        of :meth:`_replan` (issue 25; at most ``max_replans`` in a row) comes before error
        code 1. After a re-plan's re-placement the leg that had no plan comes next, planned at
        the re-plan's pitches too."""
        p = self.params
        previous = self._selected
        resume, self._resume = self._resume, None
        leg = planner.next_leg(previous) if resume is None else resume
        self._switch_leg(leg)  # Alg. 1 on the map in use
        measured = self._reestimated(s, _ALL)
        plan = self._plan_step(measured, wide=resume is not None)
        if plan is not None:
            self._replaces_in_row = self._replans_in_row = 0
        elif self._replaces_in_row < p.max_replaces and replan.replaces_last(p, previous, leg):
            self._switch_leg(previous)  # Alg. 1 back, on the map in use
            self._replaces_in_row += 1
            plan = self._plan_step(measured, extra=self._replaces_in_row * p.replace_shift)
            if plan is not None:
                self.telemetry.foot_replacements += 1
        if plan is None and self._replans_in_row < p.max_replans:
            plan = self._replan(measured, leg)
        if plan is None:
            return "no_band"
        self._take(plan, measured)
        return "planned"

    def _take(self, plan: StepPlan, measured: tuple[np.ndarray, np.ndarray]) -> None:
        """Walk the step ``plan``, made on the map ``measured`` (feet, psi), which the map in
        use blends to while the CoG moves."""
        self._step = plan
        t = self.telemetry
        t.planned_sm = float(plan.target.margin)
        t.z_max, t.z_min = plan.target.limits.z_max, plan.target.limits.z_min
        self._blend_map(measured, plan.move.duration)

    def _slid(self, s: _Sensors) -> str | None:
        """Move CoG and Unload with ``slide_threshold``: a stance foot the sensors find off the
        map's height slid off an edge; the map is re-anchored on the other feet and Move CoG
        planned again from here (:mod:`policies.crawl.slide`), at most ``MAX_REANCHORS`` times
        per step. None: no foot slid, or the new map has no plan (the step goes on as planned)."""
        step, threshold = self._step, self.params.slide_threshold
        if not slide.watches(self.params) or step is None or step.reanchors >= slide.MAX_REANCHORS:
            return None
        blend = self._map_blend
        feet, psi = (self._feet, self._psi) if blend is None else blend.end()
        elapsed, moving = self._t - self._phase_t0, self._phase == Phase.MOVE_COG
        ramp = overlap.unload_running(elapsed, step.move.duration, step.unload_lead)
        unloading = self._selected if not moving or ramp else None  # it rises as it unloads
        found = slide.reanchored(s, feet, psi, unloading, threshold, self.robot)
        if found is None:
            return None
        measured = found.feet, found.psi
        extra = self._replaces_in_row * self.params.replace_shift  # as Next leg planned it
        plan = self._plan_step(measured, extra=extra)
        self._step = replace(step if plan is None else plan, reanchors=step.reanchors + 1)
        if plan is None:
            return None
        self.telemetry.slides += 1
        self.telemetry.slid_leg = found.leg
        self._take(self._step, measured)
        return "slid"

    def _move_cog_tick(self, elapsed: float, s: _Sensors) -> str | None:
        """Move CoG (§4.4.4); with ``unload_overlap`` the unload ramp starts before its end
        (:mod:`policies.crawl.overlap`)."""
        assert self._step is not None
        move, lead = self._step.move, self._step.unload_lead
        self._pose = move.pose(elapsed)
        self.telemetry.unloading = overlap.unload_running(elapsed, move.duration, lead)
        a_move, self._a = overlap.move_cog_load(
            elapsed, move.duration, move.a_from, move.a_to, lead, self.params.unload_time
        )
        if elapsed >= move.duration:
            ran = overlap.unload_start(elapsed, move.duration, lead)
            self._step = replace(self._step, unload=UnloadRamp(a_move, ran))
            return "reached"
        return None

    def _unload_tick(self, elapsed: float, s: _Sensors) -> str | None:
        """Unload (§4.4.5); at its end the lift-off gate (``margin_gate``) may ask for one more
        Move CoG, on the same map (:mod:`policies.crawl.margin_gate`)."""
        step = self._step
        assert step is not None and step.unload is not None
        p, ramp = self.params, step.unload
        self._a = overlap.unload_load(elapsed, ramp.ran, p.unload_time, ramp.a_start)
        if elapsed + ramp.ran < p.unload_time:
            return None
        gated = margin_gate.gated_step(
            step, s, self._pose, self._feet, self._psi, self._selected, p, self.robot
        )
        if gated is None:
            return "unloaded"
        self.telemetry.gated_liftoffs += 1
        self._step = gated
        return "short"

    def _step_tick(self, elapsed: float, s: _Sensors) -> str | None:
        """Step (§4.4.6): the swing of Fig. 4.21; contact from eq. 4.5 ends it. A swing that
        finds no ground is retried shorter (``retry_scales``, the last back to the lift-off
        point, where there was ground) before error code 2.

        Contact is the force rising above what the leg read in the air: eq. 4.5's ``f_z`` less
        the least ``f_z`` since the foot began to lower, where that is positive. Coulomb
        friction in the joints makes a leg in the air read 0.3-0.6 N (0.02 Nm per shaft), the
        thesis' threshold: without this every landing was detected 17-27 mm above the ground
        (docs/thesis-notes.md). A frictionless leg reads at most 0 N in the air, and nothing
        changes."""
        step = self._step
        assert step is not None and step.swing is not None
        leg = self._selected
        point = swing_point(step.swing, elapsed, self.params, self.robot)
        self._feet[leg] = point.foot
        f = kin.ground_forces(s.theta, s.q, s.roll, s.pitch, self.robot)[leg]  # eq. 4.5
        f_x, force = float(f[0]), float(f[2])  # N, heading frame
        self.telemetry.contact_force = force
        p = self.params
        if point.may_land:
            if step.air_force is None or force < step.air_force:
                self._step = step = replace(step, air_force=force)
            force -= max(step.air_force, 0.0)
            edge = math.hypot(f_x, force) > p.edge_threshold  # a corner pushes it sideways
            if force > p.contact_threshold or edge:
                return "contact"
        if point.exhausted:
            retries = step.swing_retries
            if retries < len(p.retry_scales):
                # a stance foot may have slid (off an edge): re-estimate the stance (§4.4.2)
                # and blend the map in during the retry, which is planned on it
                self._blend_map(self._reestimated(s, self._stance), p.step_time)
                swing = retry_plan(step.swing, point.foot, p.retry_scales[retries])
                self._step = replace(step, swing=swing, swing_retries=retries + 1, air_force=None)
                self.telemetry.swing_retries += 1
                return "retry"
            return "no_ground"
        return None

    def _load_tick(self, elapsed: float, s: _Sensors) -> str | None:
        """Load (§4.4.7); with ``load_overlap`` it ends early and the next Move CoG completes
        the landed leg's load (:mod:`policies.crawl.overlap`); ``load_start_slope`` > 0 loads
        from contact on (issue 25)."""
        p = self.params
        self._a = quintic_launched(
            elapsed, 0.0, p.load_time, -1.0, self._load_to, p.load_start_slope
        )
        if self._load_motion is not None:  # the landed leg out of reach: the trunk comes down
            self._pose = self._load_motion.pose(elapsed)
        if elapsed >= overlap.load_end(p):
            self.telemetry.step_count += 1
            return "loaded"
        return None

    def _stop_tick(self, elapsed: float, s: _Sensors) -> str | None:
        return None

    # --- sensing ----------------------------------------------------------------------------
    def _reestimated(self, s: _Sensors, legs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Stance re-estimation (§4.4.2) of the feet ``legs`` on the map in use
        (:func:`policies.crawl.stance.reestimated`)."""
        return stance.reestimated(s, self._feet, self._psi, self._stance, legs, self.robot)

    # --- the map and the equilibrium ----------------------------------------------------------
    def _blend_map(self, measured: tuple[np.ndarray, np.ndarray], duration: float) -> None:
        """Move the feet map from what it is to ``measured`` (feet, psi) over ``duration`` s
        (quintic), so that a re-estimation does not step theta (Figs. 4.16, 4.20)."""
        self._map_blend = MapBlend.between((self._feet, self._psi), measured, self._t, duration)

    def _apply_map_blend(self) -> None:
        """The map blend of :meth:`_blend_map` at this tick."""
        if self._map_blend is None:
            return
        self._feet, self._psi = self._map_blend.at(self._t)
        if self._map_blend.ended(self._t):
            self._map_blend = None

    def _solve(self) -> ve.Solution:
        if self._phase == Phase.STOP and self._last is not None:
            return self._last
        pose = self._pose
        if self._attitude is None:
            return self._solve_at(pose)
        # ch. 6: the planned attitude offset by the reference, as much of it as can be held
        return self._attitude.solve(pose, self._solve_at)

    def _solve_at(self, pose: ve.Pose) -> ve.Solution:
        # the selected leg counts only with four feet down (ve.solve's Four-Contact-Points)
        return ve.solve(
            pose,
            self._feet,
            self._stance,
            self._psi,
            self._selected,
            self._a,
            self.params.servo_kp,
            self.robot,
        )

    # --- entry actions and planning -------------------------------------------------------------
    def _start_init(self, s: _Sensors) -> None:
        """Init (§4.4.1): four feet down, a = 0, selected leg Fl; F has its origin under B at the
        mean sole height, and the trunk moves to the nominal height with zero attitude."""
        self._started = True
        self._feet, self._psi, z_b = stance.initial_map(s, self.robot)
        self._stance = _ALL.copy()
        self._selected = planner.FL
        self._a = 0.0
        ground = float(np.mean(self._feet[:, 2])) - self._foot_radius
        self._motion = Transition(
            ve.Pose(0.0, z_b, s.roll, s.pitch),
            ve.Pose(0.0, ground + self.params.body_height, 0.0, 0.0),
            self.params.init_time,
        )
        self._pose = self._motion.pose_from
        self._phase, self._phase_t0 = Phase.INIT, 0.0

    def _start_balance(self, request: BalanceRequest) -> None:
        self._pending = None
        if request.leg is not None and request.leg != self._selected:  # Alg. 1, theta continuous
            self._switch_leg(request.leg)
        target = ve.Pose(*map(float, self._pose.as_array() + request.displacement))
        a_to = self._a if request.a is None else float(request.a)
        self._motion = Transition(self._pose, target, request.duration, self._a, a_to)

    def _switch_leg(self, new: int) -> None:
        """Alg. 1: the new leg's a^des is the load share it has now, so the motor angles do not
        move when the selection flags change (Figs. 4.15-4.16)."""
        current = ve.solve(
            self._pose,
            self._feet,
            _ALL,
            self._psi,
            self._selected,
            self._a,
            self.params.servo_kp,
            self.robot,
        )
        self._a = ve.load_coordinate(current.forces[:, 2], new)
        self._selected = new

    def _plan_step(
        self, measured: tuple[np.ndarray, np.ndarray], extra: float = 0.0, wide: bool = False
    ) -> StepPlan | None:
        """Move CoG (§4.4.4): the CoG target for lifting the selected leg, planned on the
        re-estimated map ``measured`` (feet, psi) in the order of
        :func:`policies.crawl.replan.search_move`, its swing to land ``extra`` m beyond the
        pattern of Fig. 4.22; ``wide`` also at the re-plan's pitches (the leg a re-placement
        was planned for, :func:`policies.crawl.replan.search_wide`). None: no plan (error
        code 1 unless a foot can be re-placed)."""
        p, leg = self.params, self._selected
        feet, psi = measured
        nominal = replan.on_pattern(
            float(self._shoulders[leg, 0]), float(self._landing_offsets[leg]) + extra
        )
        search = replan.search_wide if wide else replan.search_move
        found = search(p, feet, psi, leg, (self._pose.x, self._pose.z), nominal, self.robot)
        if found is None:
            return None
        target, fallback = found
        if fallback:
            self.telemetry.fallback_plans += 1
        return self._step_to(target, feet, psi)

    def _replan(self, measured: tuple[np.ndarray, np.ndarray], blocked: int) -> StepPlan | None:
        """Neither the next leg ``blocked`` nor the last one re-placed has a plan: re-place
        another stance foot first (:func:`policies.crawl.replan.find_replacement`, issue 25),
        after which ``blocked`` comes next. None: no re-placement helps (error code 1)."""
        feet, psi = measured
        nominal = replan.on_pattern(
            float(self._shoulders[blocked, 0]), float(self._landing_offsets[blocked])
        )
        found = replan.find_replacement(
            self.params, feet, psi, blocked, (self._pose.x, self._pose.z), nominal, self.robot
        )
        if found is None:
            return None
        self._switch_leg(found.leg)  # Alg. 1, on the map in use
        self._resume = None if found.leg == blocked else blocked
        self._replans_in_row += 1
        self.telemetry.replans += 1
        return self._step_to(found.plan, feet, psi)

    def _step_to(self, target: planner.MovePlan, feet: np.ndarray, psi: np.ndarray) -> StepPlan:
        """The step that moves the CoG from where it is to ``target`` on the map ``feet``,
        ``psi`` (:func:`policies.crawl.motion.move_cog_step`)."""
        return move_cog_step(
            self._pose, self._a, target, feet, psi, self._selected, self.params, self.robot
        )

    def _enter_step(self, s: _Sensors) -> None:
        """Step (§4.4.6): switch to three contacts (the leg carries nothing now, Fig. 4.20) and
        plan the swing of Fig. 4.21: up by ``step_height``, forward to the landing x planned
        with Move CoG (where the periodic gait of ``step_length`` puts this foot relative to its
        shoulder, Fig. 4.22 with one S per leg), down to ``landing_depth`` below the lift-off
        height, then on downwards until contact."""
        assert self._last is not None and self._step is not None
        if self._step.swing_retries > 0 and not self._stance.all():
            return  # a retry: ``_step_tick`` has set the shorter swing already
        leg = self._selected
        start = self._last.feet[leg].copy()  # where the rolled foot is now
        self._feet[leg] = start
        self._stance = _ALL.copy()
        self._stance[leg] = False
        rot = kin.trunk_rotation(self._pose.roll, self._pose.pitch)
        shoulder = self._last.body + rot @ self._shoulders[leg]
        swing = SwingPlan.lift_off(start, self._step.target.landing_x, shoulder, self.params)
        self._step = replace(self._step, swing=swing, swing_retries=0)

    def _enter_load(self, s: _Sensors) -> None:
        """Contact: Load (§4.4.7). The foot's measured position becomes its anchor; the map
        moves there from the commanded swing point (a few mm below, where the ground stopped
        the foot) during Load, so that theta stays continuous at the framework switch."""
        leg = self._selected
        legs = np.zeros(bert.N_LEGS, dtype=bool)
        legs[leg] = True
        measured = self._reestimated(s, legs)
        self._psi[leg] = measured[1][leg]  # roll from the measured shank angle on
        self._blend_map(measured, self.params.load_time)
        self._stance = _ALL.copy()
        self._a = -1.0
        self._step = None  # the step is done: its plan goes, with its swing
        # the trunk lowered where the landed foot is out of reach, and the share Load ends at
        load = landing.load_plan(self.params, self._pose, *measured, leg, self.robot)
        self._load_motion, self._load_to = load.motion, load.a_to
        self.telemetry.load_lowerings += load.motion is not None
        self.telemetry.load_shares += load.shared
