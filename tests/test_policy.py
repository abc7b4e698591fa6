"""The thesis controller in BertCrawl-v0: each test reproduces a result of thesis ch. 5-6."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import bert_gym  # noqa: F401
from bert_gym import robot
from policies import CrawlController, CrawlPolicy, Error, GaitParams, Phase
from policies.crawl import equilibrium as ve
from policies.crawl import fsm
from policies.crawl.hermite import hermite_coefficients, quintic, quintic_derivatives
from policies.crawl.swing import SwingPlan, reach_radius, retry_plan, swing_point
from policies.harness import Trajectory, run_episode

WEIGHT = robot.M_TOTAL * robot.GRAVITY


class Standing:
    """The env and a controller acting on its last observation."""

    def __init__(self, env: gym.Env, ctl: CrawlController, obs: np.ndarray) -> None:
        self.env, self.ctl, self.obs = env, ctl, obs

    def run(self, seconds: float) -> dict:
        """Act for ``seconds``; the info of the last step."""
        info: dict = {}
        for _ in range(round(seconds / self.env.unwrapped.dt)):
            self.obs, _, terminated, _, info = self.env.step(self.ctl.act(self.obs))
            assert not terminated
        return info


@pytest.fixture
def standing():
    env = gym.make("BertCrawl-v0", command_velocity=0.0, reset_noise_scale=0.0)
    obs, _ = env.reset(seed=0)
    robot_ = Standing(env, CrawlController(), obs)
    robot_.run(2.0)  # Init
    yield robot_
    env.close()


# --- §3.4 ---------------------------------------------------------------------------------
def test_quintic_matches_the_hermite_system_of_eq_3_17() -> None:
    coeffs = hermite_coefficients(1.0, 3.0, 0.2, 0.5)
    t = np.linspace(1.0, 3.0, 21)
    np.testing.assert_allclose(quintic(t, 1.0, 3.0, 0.2, 0.5), np.polyval(coeffs, t), atol=1e-12)
    for t_end in (1.0, 3.0):
        vel, acc = quintic_derivatives(t_end, 1.0, 3.0, 0.2, 0.5)
        assert vel == pytest.approx(0.0, abs=1e-12) and acc == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError, match="t1"):
        quintic(0.0, 1.0, 1.0, 0.0, 1.0)


# --- ch. 3, statics ---------------------------------------------------------------------------
def test_equilibrium_forces_balance_the_weight_and_honour_a() -> None:
    feet = robot.SHOULDER_POSITIONS + [0.01, 0.0, robot.FOOT_RADIUS]
    pose = ve.Pose(-0.02, 0.13, 0.02, -0.01)  # CoG towards the rear: Fr can be unloaded
    for a in (-1.0, -0.5, 0.0):
        sol = ve.solve(pose, feet, np.ones(4, bool), selected=0, a=a)
        assert sol.ok
        np.testing.assert_allclose(sol.forces.sum(axis=0), [0, 0, WEIGHT], atol=1e-9)
        moment = np.cross(sol.feet - [0, 0, robot.FOOT_RADIUS] - sol.cog, sol.forces).sum(axis=0)
        np.testing.assert_allclose(moment, 0.0, atol=1e-9)
        assert ve.load_coordinate(sol.forces[:, 2], 0) == pytest.approx(a, abs=1e-9)
    # at a = -1 the four-contact solution is the three-contact one (Fig. 4.20)
    four = ve.solve(pose, feet, np.ones(4, bool), selected=0, a=-1.0)
    three_feet = feet.copy()
    three_feet[0] = four.feet[0]
    three = ve.solve(pose, three_feet, np.array([False, True, True, True]))
    np.testing.assert_allclose(three.command, four.command, atol=1e-4)


def test_equilibrium_reports_singular_and_unreachable_requests() -> None:
    feet = np.zeros((4, 3))
    feet[:, 0] = [0.15, 0.15, -0.15, -0.15]
    feet[:, 1] = [-0.09, 0.09, 0.09, -0.09]
    sol = ve.solve(ve.Pose(0.0, 0.4), feet, np.ones(4, bool))  # legs far too short
    assert sol.status == ve.UNREACHABLE and np.all(np.isfinite(sol.command))
    collinear = feet.copy()
    collinear[:, 1] = 0.0
    sol = ve.solve(ve.Pose(0.0, 0.13), collinear, np.array([True, False, True, True]))
    assert sol.status == ve.SINGULAR and np.all(np.isfinite(sol.command))


# --- Sim. 1: goal reaching (Figs. 5.1-5.2) ----------------------------------------------------
@pytest.mark.parametrize(
    "displacement",
    [
        (0.02, 0.0, 0.0, 0.0),
        (0.0, -0.015, 0.0, 0.0),
        (0.0, 0.0, math.radians(3.0), 0.0),
        (0.0, 0.0, 0.0, math.radians(-3.0)),
        (-0.015, 0.01, math.radians(-2.0), math.radians(2.0)),
    ],
)
def test_sim1_goal_reaching_within_3_mm_and_1_degree(standing, displacement) -> None:
    start_pos = standing.env.unwrapped.data.qpos[:3].copy()
    standing.run(0.1)
    standing.ctl.balance(displacement, duration=1.5)
    info = standing.run(4.0)
    dx, dz, droll, dpitch = displacement
    pos = info["trunk_position"]
    assert pos[0] - start_pos[0] == pytest.approx(dx, abs=3e-3)
    assert pos[2] - start_pos[2] == pytest.approx(dz, abs=3e-3)
    assert math.degrees(info["trunk_rpy"][0] - droll) == pytest.approx(0.0, abs=1.0)
    assert math.degrees(info["trunk_rpy"][1] - dpitch) == pytest.approx(0.0, abs=1.0)
    assert info["contact"].all()


# --- Sim. 2: unload and load the front-right leg (Fig. 5.3) -------------------------------------
def test_sim2_unloading_and_loading_the_front_right_leg(standing) -> None:
    ctl = standing.ctl
    ctl.balance((-0.04, 0.0, 0.0, 0.0), duration=1.5)  # CoG away from Fr first
    before = standing.run(2.5)
    ctl.balance(leg=0, a=-1.0, duration=2.0)  # t = 2 s .. 4 s in Fig. 5.3
    unloaded = standing.run(3.0)
    forces = unloaded["contact_forces"]
    assert forces[0] < 0.03 * WEIGHT
    assert forces.sum() == pytest.approx(WEIGHT, rel=0.01)
    assert max(abs(unloaded["trunk_rpy"][:2])) < math.radians(1.0)  # no tipping
    # diagonal coupling: unloading Fr unloads its diagonal partner Rl (i + 2) too, and loads
    # the other diagonal, Fl and Rr
    assert forces[2] < before["contact_forces"][2] - 1.0
    assert forces[1] > before["contact_forces"][1] + 1.0
    assert forces[3] > before["contact_forces"][3] + 1.0
    ctl.balance(leg=0, a=0.0, duration=2.0)  # t = 6 s .. 8 s
    loaded = standing.run(3.0)
    share = loaded["contact_forces"] / loaded["contact_forces"].sum()
    f = loaded["contact_forces"]
    assert f[0] == pytest.approx((f[1] + f[2] + f[3]) / 3.0, rel=0.05)  # a = 0, eq. 3.14
    assert share.min() > 0.1


# --- Alg. 1 and Fig. 4.20: continuous motor angles ----------------------------------------------
def test_motor_commands_have_no_jumps_at_leg_and_framework_switches() -> None:
    """Figs. 4.15-4.16, 4.20: at every phase switch (leg switch with Alg. 1, 4CP <-> 3CP) the
    servo commands change no more than in the ticks around it: no step in theta."""
    env = gym.make("BertCrawl-v0", time_limit=40.0)
    obs, _ = env.reset(seed=0)
    policy = CrawlPolicy()
    state = None
    commands, phases = [], []
    truncated = False
    while not truncated:
        cmd, state = policy.predict(obs, state)
        commands.append(cmd)
        phases.append(policy.telemetry[0].phase)
        obs, _, terminated, truncated, _ = env.step(cmd)
        assert not terminated
    env.close()
    assert policy.telemetry[0].step_count >= 6  # every kind of switch happened
    change = np.abs(np.diff(np.array(commands, dtype=np.float64), axis=0)).max(axis=1)
    phases = np.array(phases)
    switches = np.flatnonzero(phases[1:] != phases[:-1])  # change[k] is the switch tick's
    assert len(switches) >= 30
    bound = math.radians(0.05)  # 0.05 deg on top of the neighbours' motion
    for k in switches:
        if k == 0 or k + 1 >= len(change):
            continue
        neighbours = max(change[k - 1], change[k + 1])
        assert change[k] <= 1.5 * neighbours + bound, (k, phases[k], phases[k + 1])
    # without Alg. 1 a leg switch would move the commands by degrees (Fig. 4.15)
    leg_switches = [k for k in switches if phases[k + 1] in (Phase.MOVE_COG, Phase.NEXT_LEG)]
    assert max(change[k] for k in leg_switches) < math.radians(0.1)
    # every phase of Fig. 4.13 shows in telemetry, NEXT_LEG for one tick, and every change of
    # phase is an arrow of the transition table
    seen = set(phases.tolist())
    assert seen >= {p for p in Phase if p not in (Phase.STOP, Phase.BALANCE)}
    for k in switches:
        assert Phase(phases[k + 1]) in fsm.TRANSITIONS[Phase(phases[k])].values()
    next_leg = phases == Phase.NEXT_LEG
    assert not np.any(next_leg[1:] & next_leg[:-1])  # one tick each


def test_transition_table_is_fig_4_13() -> None:
    """Fig. 4.13 read as data: Init -> Stance -> Next leg -> Move CoG -> Unload -> Step -> Load
    -> Stance; Stop only through an error event, each with its code; one handler per phase."""
    phase = Phase.INIT
    for event, expected in fsm.FIG_4_13_CYCLE:
        phase = fsm.next_phase(phase, event)
        assert phase == expected
    assert set(fsm.TRANSITIONS) == set(Phase)
    targets = {p for arrows in fsm.TRANSITIONS.values() for p in arrows.values()}
    assert targets | {Phase.INIT} == set(Phase)  # every phase is reachable
    to_stop = {e for arrows in fsm.TRANSITIONS.values() for e, p in arrows.items() if p == 7}
    assert to_stop | {fsm.NO_EQUILIBRIUM} == set(fsm.ERROR_OF_EVENT)
    assert sorted(fsm.ERROR_OF_EVENT.values()) == [1, 2, 3] == sorted(e for e in Error if e)
    assert fsm.next_phase(Phase.STEP, "retry") == Phase.STEP  # Fig. 4.21's shorter retry
    assert fsm.next_phase(Phase.LOAD, fsm.NO_EQUILIBRIUM) == Phase.STOP
    with pytest.raises(KeyError):
        fsm.next_phase(Phase.UNLOAD, "contact")  # no such arrow in Fig. 4.13


def test_swing_keeps_extending_and_comes_back_along_x_fig_4_21() -> None:
    """Fig. 4.21: past its landing depth the foot searches down; at the reach circle it keeps
    extending while coming back along x, and the search ends at the leg's reach."""
    p = GaitParams()
    shoulder = np.array([0.15, -0.09, 0.13])
    start = np.array([0.12, -0.09, 0.01])
    plan = SwingPlan(start, 0.035, 0.22, 0.005, 0.01 - p.max_descent, shoulder)
    ts = np.arange(0.0, p.step_time + 3.0, 0.02)
    points = [swing_point(plan, t, p) for t in ts]
    feet = np.array([pt.foot for pt in points])
    reach = np.hypot(feet[:, 0] - shoulder[0], feet[:, 2] - shoulder[2])
    assert reach.max() <= reach_radius(p) + 1e-12
    assert feet[ts <= p.swing_lift_end * p.step_time, 0].max() < 0.15  # lifts before moving
    searching = ts > p.step_time
    assert np.all(np.diff(feet[searching, 2]) <= 1e-12)  # always on down
    x_back = feet[searching, 0]
    assert x_back[0] > x_back[-1] + 0.01 and np.all(np.diff(x_back) <= 1e-12)  # back along x
    assert not points[0].may_land and points[-1].exhausted
    first = next(k for k, pt in enumerate(points) if pt.exhausted)
    lowest = max(plan.floor_z, shoulder[2] - reach_radius(p))  # max_descent or the leg's reach
    assert feet[first, 2] == pytest.approx(lowest, abs=2e-3)
    # the retry goes back towards the lift-off point from where the foot is
    retry = retry_plan(plan, feet[-1], 0.0)
    assert retry.target_x == pytest.approx(start[0]) and retry.top_z == plan.top_z
    assert swing_point(retry, 0.0, p).foot == pytest.approx(feet[-1])


# --- Sims. 3-5 and Exp. 1: walking ----------------------------------------------------------------
def walk(terrain, seconds: float, seed: int = 0, until=None, **params) -> Trajectory:
    env = gym.make("BertCrawl-v0", terrain=terrain, time_limit=seconds)
    out = run_episode(env, CrawlPolicy(**params), seed=seed, until=until)
    env.close()
    return out


def test_sim3_walks_on_flat_ground_ci_size() -> None:
    out = walk("flat", 60.0)
    assert not out.terminated and out.error == Error.NONE
    assert out.distance >= 0.15  # 0.3 m per 120 s
    assert len(out.margins) >= 12 and out.margins.min() >= 0.02
    assert np.median(out.margins) == pytest.approx(0.03, abs=0.002)  # the thesis' 3 cm
    assert {lo["leg"] for lo in out.liftoffs} == {0, 1, 2, 3}
    np.testing.assert_allclose([lo["planned"] for lo in out.liftoffs], 0.03, atol=1e-3)


@pytest.mark.slow
def test_sim3_walks_on_flat_ground_full() -> None:
    out = walk("flat", 120.0)
    assert not out.terminated and out.error == Error.NONE
    assert out.distance >= 0.3
    assert out.margins.min() >= 0.02


THESIS_ROUGH = ["thesis_sim4_uneven", "thesis_sim5_rough", "thesis_exp2_rough"]
SIZES = [pytest.param(60.0, id="ci"), pytest.param(120.0, id="full", marks=pytest.mark.slow)]


@pytest.mark.parametrize("seconds", SIZES)
@pytest.mark.parametrize("entry", THESIS_ROUGH)
def test_sims_4_5_walk_over_unknown_obstacles(entry: str, seconds: float) -> None:
    """Sims. 4-5, Exp. 2: obstacles the controller knows nothing about; 0.3 m per 120 s."""
    import terrains

    out = walk(terrains.suite_entry(entry), seconds)
    assert not out.terminated and out.error == Error.NONE
    assert out.distance >= 0.3 * seconds / 120.0  # 0.3 m per 120 s, as on flat ground
    if entry == "thesis_sim4_uneven":
        assert out.margins.min() >= 0.02


def test_exp1_crosses_a_step_of_8_percent_of_the_trunk_height() -> None:
    step = {"kind": "step", "height_fraction": 0.08, "x": 0.4, "depth": None}
    rear_feet_up = 0.4 + robot.L_HS / 2 + 0.05  # trunk x once the rear feet stand on top

    out = walk(step, 240.0, until=lambda info: info["trunk_position"][0] > rear_feet_up)
    assert not out.terminated and out.error == Error.NONE
    assert out.trunk_position[-1, 0] > rear_feet_up
    assert out.trunk_position[-1, 2] > 0.13 + 0.0104 - 0.01  # the trunk climbed with it


def test_the_same_seed_gives_the_same_walk_to_the_bit() -> None:
    a = walk({"kind": "tiles", "max_height": 0.01}, 15.0, seed=3)
    b = walk({"kind": "tiles", "max_height": 0.01}, 15.0, seed=3)
    np.testing.assert_array_equal(a.motor_angles, b.motor_angles)
    np.testing.assert_array_equal(a.trunk_position, b.trunk_position)
    assert a.distance == b.distance


def test_an_unreachable_step_stops_with_error_1_and_keeps_standing() -> None:
    """A 3 cm step without the re-plan of issue 25 (``replan_shifts`` and ``replan_pitches``
    empty, the thesis' planner): with the trunk pitched with the feet's plane the front feet
    climb it, but a rear foot cannot follow within Bert's joint limits at any margin down to
    ``sm_min``, any step length or re-placement of the last leg: the planner must stop (Alg. 3,
    error code 1, thesis §4.4.4) and hold a stable stance instead of falling. With the re-plan
    the same step is climbed (``tests/test_replan.py``)."""
    wall = {"kind": "step", "height": 0.03, "x": 0.4, "depth": None}
    out = walk(wall, 250.0, replan_shifts=(), replan_pitches=())
    assert out.error == Error.HEIGHT_LIMITS
    assert not out.terminated
    stopped = out.phase == Phase.STOP
    assert stopped.sum() * 0.02 > 10.0  # stood for more than 10 s after the stop
    assert np.all(out.contact_forces[stopped].min(axis=1) > 0.5)  # on all four feet
    assert np.ptp(out.trunk_position[stopped], axis=0).max() < 2e-3  # and still


# --- predict() -----------------------------------------------------------------------------------
def test_predict_is_batched_and_resets_per_environment() -> None:
    envs = gym.vector.SyncVectorEnv([lambda: gym.make("BertCrawl-v0")] * 2)
    obs, _ = envs.reset(seed=[0, 1])
    policy = CrawlPolicy()
    single = CrawlPolicy()
    actions, state = policy.predict(obs)
    assert actions.shape == (2, 8) and actions.dtype == np.float32 and len(state) == 2
    solo, _ = single.predict(obs[1])
    np.testing.assert_array_equal(actions[1], solo)
    for _ in range(5):
        obs, *_ = envs.step(actions)
        actions, state = policy.predict(obs, state, episode_start=np.array([False, True]))
    assert state[1].telemetry.phase == Phase.INIT  # the reset controller starts over
    assert len(policy.telemetry) == 2
    with pytest.raises(ValueError, match="shape"):
        policy.predict(np.zeros(7))
    with pytest.raises(ValueError, match="sm_threshold"):
        CrawlPolicy(sm_threshold=-1.0)
    with pytest.raises(ValueError, match="unknown"):
        CrawlPolicy(speed=3)
    envs.close()


def test_gait_params_reject_bad_values() -> None:
    with pytest.raises(ValueError, match="step_time"):
        GaitParams(step_time=0.0)
    with pytest.raises(ValueError, match="swing_forward_start"):
        GaitParams(swing_forward_start=0.9)
    with pytest.raises(ValueError, match="retry_scales"):
        GaitParams(retry_scales=(1.5,))


def test_a_margin_beyond_the_periodic_gait_falls_back_or_is_refused() -> None:
    """4 cm has no periodic gait at S = 5 cm (workspace map: 3.95 cm): the landing pattern falls
    back to the largest feasible margin in ``margin_step`` steps (3.9 cm) instead of failing
    mid-walk; 8 cm is refused."""
    controller = CrawlPolicy(sm_threshold=0.04).new_controller()
    assert controller.pattern_margin == pytest.approx(0.039)
    with pytest.raises(ValueError, match="no periodic gait"):
        CrawlPolicy(sm_threshold=0.08, sm_min=0.08)
