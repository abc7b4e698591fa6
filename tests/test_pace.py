"""The speed command -> gait mapping (policies.crawl.pace, issue 10) and the natural frequencies
of the SEA model it is bounded by; the walks use ``CrawlPolicy(**pace_overrides(v))`` directly
(the controller does not read the command's magnitude yet)."""

from __future__ import annotations

import math
import sys
from dataclasses import asdict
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
        assert pace.pace(speed).overrides == pace._trimmed(pace._filled(overrides))
        GaitParams(**overrides)  # a valid parameter set
    assert pace.PACES[0][1] == {}  # the slowest walking pace is the thesis gait


def test_defaults_match_gait_params() -> None:
    defaults = asdict(GaitParams())
    for name, value in pace._DEFAULTS.items():
        assert defaults[name] == value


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


def test_command_zero_stands_still() -> None:
    """Issue 10: command 0 stands in a four-foot stance: no lift-off, under 5 mm of drift in
    30 s (after Init, which poses the trunk, at 1.5 s)."""
    import gymnasium as gym

    from policies.crawl.policy import CrawlPolicy
    from policies.harness import run_episode

    assert not pace.pace(0.0).walking
    env = gym.make("BertCrawl-v0", command_velocity=pace.pace(0.0).planned, time_limit=31.5)
    traj = run_episode(env, CrawlPolicy(**pace.pace_overrides(0.0)), seed=0)
    env.close()
    assert not traj.liftoffs and not traj.terminated and traj.error == 0
    after_init = traj.trunk_position[traj.time >= 1.5]
    drift = np.linalg.norm(after_init[:, :2] - after_init[0, :2], axis=1).max()
    assert drift < 0.005


def _walk(command: float, t0: float, t1: float) -> dict:
    import gait_speed

    return gait_speed.measure(pace.pace_overrides(command), t0=t0, t1=t1)


def test_doubling_the_command_doubles_the_speed_and_tracks_it() -> None:
    """4 and 8 mm/s (issue 10's bar): ratio 1.5-2.5, each within 20 % of the command; short
    walks (40 s, the steady window from 10 s: two gait cycles at 4 mm/s)."""
    slow, fast = _walk(0.004, 10.0, 40.0), _walk(0.008, 10.0, 40.0)
    assert slow["error"] == fast["error"] == 0 and not (slow["fell"] or fast["fell"])
    assert 1.5 <= fast["speed"] / slow["speed"] <= 2.5
    assert slow["speed"] == pytest.approx(0.004, rel=0.2)
    assert fast["speed"] == pytest.approx(0.008, rel=0.2)


@pytest.mark.slow
def test_clamped_command_meets_the_flat_bar() -> None:
    """Issue 10's bar: a 10 mm/s command, clamped to the fastest pace, walks >= 7.5 mm/s with
    the true SM >= 2.9 cm at every lift-off (60 s, steady from 20 s)."""
    row = _walk(0.01, 20.0, 60.0)
    assert row["error"] == 0 and not row["fell"]
    assert row["speed"] >= 0.0075
    assert row["min_sm"] >= 0.029
