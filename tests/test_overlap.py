"""Overlapped phases of the crawl gait (issue 10, item 2; policies.crawl.overlap): off, the
controller is the thesis gait bit for bit; on, it walks faster on flat ground with the true
stability margin held at every lift-off; the options are validated."""

from __future__ import annotations

import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
from bert_gym import robot
from policies.crawl import equilibrium as ve
from policies.crawl import gait, overlap, pace, planner
from policies.crawl.hermite import quintic
from policies.crawl.params import GaitParams
from policies.crawl.policy import CrawlPolicy

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

SM_TOLERANCE = 0.029  # m, the true margin every lift-off of the overlapped gait must keep


def _commands(policy: CrawlPolicy, seconds: float) -> np.ndarray:
    """The motor commands (rad) of ``policy`` walking ``seconds`` s on flat ground."""
    env = gym.make("BertCrawl-v0", time_limit=seconds, command_velocity=0.01)
    obs, _ = env.reset(seed=0)
    out, done = [], False
    while not done:
        action, _ = policy.predict(obs)
        out.append(action)
        obs, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated
    env.close()
    return np.array(out)


class _ThesisRamps:
    """The thesis' ramps of ``a`` (§4.4.4-4.4.7) as gait.py had them before the overlaps."""

    @staticmethod
    def move_cog_load(elapsed, move_time, a_from, a_to, lead, unload_time):
        a = float(quintic(elapsed, 0.0, move_time, a_from, a_to))
        return a, a

    @staticmethod
    def unload_running(elapsed, move_time, lead):
        return False

    @staticmethod
    def unload_start(elapsed, move_time, lead):
        return 0.0

    @staticmethod
    def unload_load(elapsed, started, unload_time, a_start):
        return float(quintic(elapsed, 0.0, unload_time, a_start, -1.0))

    @staticmethod
    def load_end(params):
        return params.load_time

    @staticmethod
    def feasible_unload_lead(*args):
        return 0.0


@pytest.mark.parametrize("overrides", [{}, dict(pace.PACES[3][1])], ids=["thesis", "anchor4"])
def test_zero_overlap_is_the_thesis_gait_bit_for_bit(monkeypatch, overrides) -> None:
    """With both overlaps 0 the motor commands over 25 s equal those of the thesis' ramps."""
    params = {"follow_command": False, "unload_overlap": 0.0, "load_overlap": 0.0} | overrides
    walked = _commands(CrawlPolicy(**params), 25.0)
    monkeypatch.setattr(gait, "overlap", _ThesisRamps)
    thesis = _commands(CrawlPolicy(**params), 25.0)
    assert np.array_equal(walked, thesis)
    monkeypatch.undo()  # the comparison can fail: an overlap changes the commands
    overlapped = _commands(CrawlPolicy(**(params | {"unload_overlap": 0.5})), 25.0)
    assert not np.array_equal(overlapped[: len(thesis)], thesis[: len(overlapped)])


def test_overlapped_gait_walks_faster_on_flat_with_the_margin_held() -> None:
    """Anchor 4 of the pace table with and without overlaps (flat, 40 s, steady from 15 s):
    overlapped, it walks > 25 % faster and keeps the true SM >= 2.9 cm at every lift-off,
    those in Move CoG included (docs/gait-speed.md: 11.4 vs 8.1 mm/s over 60 s)."""
    import gait_speed

    plain = dict(pace.PACES[3][1])  # anchor 4 of the pace table: Q, S = 8 cm
    top = plain | {"unload_overlap": 0.8, "load_overlap": 0.5}
    fast = gait_speed.measure(top, t0=15.0, t1=40.0)
    slow = gait_speed.measure(plain, t0=15.0, t1=40.0)
    assert not (fast["fell"] or fast["error"] or slow["fell"] or slow["error"])
    assert fast["speed"] > 1.25 * slow["speed"]
    assert fast["liftoffs"] >= 12
    assert fast["min_sm"] >= SM_TOLERANCE


@pytest.mark.parametrize("name", ["unload_overlap", "load_overlap"])
@pytest.mark.parametrize("bad", [-0.1, 1.5, "half", None])
def test_overlaps_are_validated(name: str, bad: object) -> None:
    with pytest.raises(ValueError, match=rf"{name} must be in \[0.0, 1.0\], got"):
        GaitParams(**{name: bad})
    with pytest.raises(ValueError, match=name):
        CrawlPolicy(**{name: bad})
    GaitParams(**{name: 1.0})  # the bounds are allowed


def _lifting_rear_right(unload_time: float) -> tuple:
    """A Move CoG on the rectangular stance: lifting Rr from 7 cm behind its target."""
    feet = robot.SHOULDER_POSITIONS.copy()
    feet[:, 2] = robot.FOOT_RADIUS
    psi, z, leg, four = np.zeros(4), 0.14, planner.RR, np.ones(4, dtype=bool)
    x, _ = planner.shift_for_margin(feet, leg, -0.07, z, 0.03, psi)
    start, target = ve.Pose(-0.07, z), ve.Pose(x, z)
    shares = [ve.solve(p, feet, four, psi, None, 0.0).forces[:, 2] for p in (start, target)]
    a_from, a_to = (ve.load_coordinate(f, leg) for f in shares)
    params = GaitParams(unload_overlap=1.0, unload_time=unload_time)
    return start, target, feet, psi, leg, a_from, a_to, 1.3, params


def _least_support(lead: float, case: tuple) -> float:
    """The least normal force (share of the weight) on a support foot along the overlap."""
    start, target, feet, psi, leg, a_from, a_to, move_time, params = case
    least = 1.0
    for t in np.linspace(move_time - lead, move_time, 50):
        pose = ve.Pose(*map(float, quintic(t, 0.0, move_time, start.as_array(), target.as_array())))
        _, a = overlap.move_cog_load(t, move_time, a_from, a_to, lead, params.unload_time)
        forces = ve.solve(pose, feet, np.ones(4, dtype=bool), psi, leg, a).forces[:, 2]
        least = min(least, float(np.delete(forces, leg).min()) / (robot.M_TOTAL * robot.GRAVITY))
    return least


def test_the_lead_is_shortened_where_static_stability_does_not_permit(monkeypatch) -> None:
    case = _lifting_rear_right(unload_time=1.2)
    assert overlap.feasible_unload_lead(*case) == pytest.approx(1.2)  # the whole lead
    assert overlap.feasible_unload_lead(*(case[:-1] + (GaitParams(),))) == 0.0  # overlap off
    monkeypatch.setattr(overlap, "MIN_SUPPORT_SHARE", 0.15)
    lead = overlap.feasible_unload_lead(*case)
    assert 0.0 < lead < 1.2
    assert _least_support(lead, case) >= 0.15 - 0.005  # between the checked instants
    assert _least_support(1.2, case) < 0.15


def test_ramps_of_a_join_and_lift_off_with_the_cog_at_target() -> None:
    """The overlapped ramp of a is the sum of Move CoG's and Unload's; Unload continues it;
    a reaches -1 only when the CoG has reached its target (``lead <= unload_time``)."""
    move_time, unload_time, lead, a_from, a_to = 1.0, 0.6, 0.45, 0.2, -0.3
    ticks = np.arange(0.0, move_time + 1e-9, 0.02)
    values = [overlap.move_cog_load(t, move_time, a_from, a_to, lead, unload_time) for t in ticks]
    assert values[0] == (a_from, a_from)
    assert all(total > -1.0 for _, total in values)
    started = overlap.unload_start(ticks[-1], move_time, lead)
    assert started == pytest.approx(lead)
    rest = overlap.unload_load(0.0, started, unload_time, values[-1][0])
    assert rest == pytest.approx(values[-1][1])
    assert overlap.unload_load(unload_time - started, started, unload_time, a_to) == -1.0
    assert overlap.load_end(GaitParams(load_time=0.3, load_overlap=0.5)) == pytest.approx(0.15)
