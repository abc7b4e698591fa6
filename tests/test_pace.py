"""The speed command -> gait mapping (policies.crawl.pace, issue 10) and the natural frequencies
of the SEA model it is bounded by; the walks go through the command the controller reads
(the env's ``command_velocity``, m/s)."""

from __future__ import annotations

import math
import sys
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import pytest

from policies.crawl import pace
from policies.crawl.params import GaitParams

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

COMMANDS = np.concatenate([[0.0, 1e-4, 2e-4], np.linspace(5e-4, 0.02, 80)])


def test_zero_and_negative_commands_stand() -> None:
    for v in (0.0, -0.01, pace.DEADBAND):
        p = pace.pace(v)
        assert not p.walking and p.planned == 0.0 and not p.clamped


def test_pace_is_monotone_in_the_command() -> None:
    paces = [pace.pace(v) for v in COMMANDS]
    planned = np.array([p.planned for p in paces])
    assert np.all(np.diff(planned) >= -1e-12)
    values = [GaitParams(**p.overrides) for p in paces if p.walking]
    step = np.array([g.step_length for g in values])
    cog = np.array([g.cog_speed for g in values])
    period = np.array(
        [g.stance_time + g.unload_time + g.load_time + g.step_time for g in values]
    )  # the transitions' share of a step, s
    assert np.all(np.diff(step) >= -1e-12)
    assert np.all(np.diff(cog) >= -1e-12)
    assert np.all(np.diff(period) <= 1e-12)


def test_planned_speed_is_the_command_in_range() -> None:
    for v in np.linspace(0.001, pace.MAX_SPEED, 25):
        p = pace.pace(float(v))
        assert p.walking and not p.clamped and math.isclose(p.planned, v, rel_tol=1e-12)


def test_clamps_above_the_feasible_maximum() -> None:
    top = pace.pace(pace.MAX_SPEED)
    for v in (pace.MAX_SPEED * 1.01, 0.01, 0.2):
        p = pace.pace(v)
        assert p.clamped and p.planned == pace.MAX_SPEED and p.command == v
        assert p.overrides == top.overrides


def test_anchors_are_reproduced_and_valid() -> None:
    for speed, overrides in pace.PACES:
        params = GaitParams(**overrides)  # a valid parameter set
        expected = {name: getattr(params, name) for name in pace.PACE_FIELDS}
        assert pace.pace_values(pace.pace(speed)) == expected
    assert pace.PACES[0][1] == {}  # the slowest walking pace is the thesis gait


def test_pace_fields_are_gait_params_and_the_slowest_pace_is_the_thesis_gait() -> None:
    defaults = asdict(GaitParams())
    assert set(pace.PACE_FIELDS) <= set(defaults)
    slowest = pace.pace_values(pace.pace(pace.PACES[0][0]))
    assert slowest == {name: defaults[name] for name in pace.PACE_FIELDS}


def test_natural_frequencies_derived() -> None:
    trunk = pace.trunk_modes()
    # measured in the simulator by benchmarks/trunk_modes.py: 1.83, 3.41, 5.79, 1.76 Hz
    for name, measured in (("surge", 1.83), ("heave", 3.41), ("pitch", 5.79), ("roll", 1.76)):
        assert trunk[name] == pytest.approx(measured, rel=0.1)
    legs = pace.leg_modes()
    assert 5.0 < legs["leg_slow"] < legs["leg_fast"] < 50.0


def test_quintic_residual_bound() -> None:
    for duration in (0.5, 1.0, 2.0):
        exact = pace.quintic_residual(duration, 1.8, 0.1)
        envelope = 120 * 0.1 / (2 * math.pi * 1.8 * duration) ** 3
        assert exact <= envelope * 1.01
    t = pace.min_transition_time(0.1, 1.8, 0.002)
    assert 120 * 0.1 / (2 * math.pi * 1.8 * t) ** 3 == pytest.approx(0.002)


def test_surge_mode_measured_in_the_simulator() -> None:
    import trunk_modes

    assert trunk_modes.measure_mode("surge", settle=2.5, window=1.5) == pytest.approx(
        pace.trunk_modes()["surge"], rel=0.1
    )


def _run(command: float, seconds: float, terrain="flat", policy=None, change=None, state=None):
    """Walk ``CrawlPolicy()`` (or ``policy``, with its controllers ``state`` if given) with the
    env's ``command_velocity`` = ``command`` (m/s); ``change(t)``, if given, is the command at
    time t (s), set through the env's ``set_command_velocity`` (the observation at t reports
    it). Returns the trajectory and the telemetry of every tick."""
    import gymnasium as gym

    from policies.crawl.policy import CrawlPolicy

    env = gym.make("BertCrawl-v0", terrain=terrain, command_velocity=command, time_limit=seconds)
    policy = CrawlPolicy() if policy is None else policy
    obs, info = env.reset(seed=0)
    ticks, infos, t = [], [], 0.0
    done = False
    while not done:
        action, _ = policy.predict(obs, state)
        ticks.append(replace(policy.telemetry[0]))
        infos.append(info)
        t += env.unwrapped.dt
        if change is not None:  # what the next observation reports
            env.get_wrapper_attr("set_command_velocity")(change(t))
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    env.close()
    return ticks, infos, terminated


def test_command_zero_stands_still() -> None:
    """Issue 10: command 0 stands in a four-foot stance: no lift-off, under 5 mm of drift in
    30 s (after Init, which poses the trunk, at 1.5 s)."""
    import gymnasium as gym

    from policies.crawl.policy import CrawlPolicy
    from policies.harness import run_episode

    env = gym.make("BertCrawl-v0", command_velocity=0.0, time_limit=31.5)
    policy = CrawlPolicy()
    traj = run_episode(env, policy, seed=0)
    env.close()
    assert not traj.liftoffs and not traj.terminated and traj.error == 0
    after_init = traj.trunk_position[traj.time >= 1.5]
    drift = np.linalg.norm(after_init[:, :2] - after_init[0, :2], axis=1).max()
    assert drift < 0.005
    t = policy.telemetry[0]
    assert t.planned_speed == 0.0 and t.phase == 1 and t.step_count == 0  # Stance


def _walk(command: float, t0: float, t1: float) -> dict:
    """``gait_speed.measure`` through the command: ``CrawlPolicy()`` reads ``command`` (m/s)."""
    import gait_speed

    return gait_speed.measure({"follow_command": True}, t0=t0, t1=t1, command=command)


def test_doubling_the_command_doubles_the_speed_and_tracks_it() -> None:
    """4 and 8 mm/s (issue 10's bar): ratio 1.5-2.5, each within 20 % of the command; short
    walks (40 s, the steady window from 10 s: two gait cycles at 4 mm/s)."""
    slow, fast = _walk(0.004, 10.0, 40.0), _walk(0.008, 10.0, 40.0)
    assert slow["error"] == fast["error"] == 0 and not (slow["fell"] or fast["fell"])
    assert 1.5 <= fast["speed"] / slow["speed"] <= 2.5
    assert slow["speed"] == pytest.approx(0.004, rel=0.2)
    assert fast["speed"] == pytest.approx(0.008, rel=0.2)


def test_clamped_command_meets_the_flat_bar_and_reports_its_pace() -> None:
    """Issue 10's bar: a 10 mm/s command, clamped to the fastest pace (reported in telemetry),
    walks >= 7.5 mm/s with the true SM >= 2.9 cm at every lift-off (60 s, steady from 20 s)."""
    row = _walk(0.01, 20.0, 60.0)
    assert row["error"] == 0 and not row["fell"]
    assert row["speed"] >= 0.0075
    assert row["min_sm"] >= 0.029
    ticks, _, _ = _run(0.01, 6.0)
    walking = [t for t in ticks if t.step_count >= 1]  # after the first step
    assert all(t.pace_clamped and t.planned_speed == pace.MAX_SPEED for t in walking)
    assert all(t.command == pytest.approx(0.01) for t in walking)


def test_a_new_command_is_followed_from_the_next_step() -> None:
    """The command changes during the episode: 0 (stand) for 6 s, then 8 mm/s, then 0 again
    from 20 s: the controller starts stepping after the change, and after the second change
    finishes the step it is in and stands (no further lift-off)."""

    def command(t: float) -> float:
        return 0.008 if 6.0 <= t < 20.0 else 0.0

    ticks, infos, fell = _run(0.0, 30.0, change=command)
    assert not fell
    steps = np.array([t.step_count for t in ticks])
    time = np.arange(len(ticks)) * 0.02
    assert steps[time < 6.0].max() == 0  # stood
    assert steps[time < 20.0].max() >= 4  # walked once commanded
    last = ticks[int(20.0 / 0.02)]
    # at most the step under way when the command dropped is finished
    assert steps[-1] - last.step_count <= 1
    assert ticks[-1].phase == 1 and ticks[-1].planned_speed == 0.0
    x = np.array([i["trunk_position"][0] for i in infos])
    assert x[time < 6.0].max() - x[0] < 0.005 and x[-1] - x[int(6.0 / 0.02)] > 0.04


def test_the_fast_swing_lands_only_on_the_ground() -> None:
    """At the fastest pace (0.4 s swing) contact (eq. 4.5, > 0.3 N) must mean the foot is on
    the ground: every switch Step -> Load happens with the swing foot's centre within 1.5 mm
    of its resting height (the foot radius, 1 cm, above flat ground). With the forward motion
    decelerating while the foot lowers (``swing_forward_end`` 0.85) 7 of 25 did 1-3 cm up."""
    import gymnasium as gym
    import mujoco

    from bert_gym import robot
    from policies.crawl.policy import CrawlPolicy

    env = gym.make("BertCrawl-v0", command_velocity=0.01, time_limit=40.0)
    obs, _ = env.reset(seed=0)
    u = env.unwrapped
    sites = [
        mujoco.mj_name2id(u.model, mujoco.mjtObj.mjOBJ_SITE, f"foot_{n}")
        for n in ("Fr", "Fl", "Rl", "Rr")
    ]
    policy = CrawlPolicy()
    heights, previous, done = [], None, False
    while not done:
        action, _ = policy.predict(obs)
        t = policy.telemetry[0]
        if previous == 5 and t.phase == 6:
            heights.append(u.data.site_xpos[sites[t.selected_leg], 2])
        previous = t.phase
        obs, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated
    env.close()
    assert len(heights) >= 12
    np.testing.assert_allclose(heights, robot.FOOT_RADIUS, atol=1.5e-3)


def test_uneven_ground_clamps_the_pace_and_pinned_parameters_stay() -> None:
    """On tiles the mapped soles spread more than ``rough_height``: the pace is at most
    ``rough_max_speed``. A pace parameter given to ``CrawlPolicy`` is pinned at any command,
    and ``follow_command=False`` keeps the thesis gait."""
    from policies.crawl.gait import CrawlController
    from policies.crawl.params import GaitParams
    from policies.crawl.policy import CrawlPolicy

    tiles = {"kind": "tiles", "seed": 3, "max_height": 0.012}
    ticks, _, fell = _run(0.01, 40.0, terrain=tiles)
    assert not fell
    rough = [t for t in ticks if t.rough]
    assert rough and all(t.planned_speed <= GaitParams().rough_max_speed for t in rough)
    assert any(t.planned_speed == pace.MAX_SPEED for t in ticks if not t.rough)

    policy = CrawlPolicy(step_length=0.06)
    state = [policy.new_controller()]
    _run(0.01, 4.0, policy=policy, state=state)
    assert state[0].params.step_length == 0.06 and state[0].params.step_time == 0.4
    thesis = CrawlPolicy(follow_command=False)
    state = [thesis.new_controller()]
    _run(0.01, 4.0, policy=thesis, state=state)
    assert state[0].params == GaitParams(follow_command=False)
    with pytest.raises(ValueError, match="pinned"):
        CrawlController(pinned=("sm_threshold",))
