"""Drift compensation for joint friction (thesis ch. 6): policies.crawl.drift, benchmarks/drift.py.

The sim tests walk flat ground with Coulomb friction on the output shafts and hold the
compensated expert's attitude and load errors against the uncompensated one's, as
``benchmarks/drift.py`` measures them."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from benchmark_loader import load_benchmark

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
from policies.crawl import drift
from policies.crawl.gait import GaitParams
from policies.crawl.policy import CrawlPolicy
from policies.harness import run_episode


def _bench():
    return load_benchmark("drift", "drift_bench")


def test_feedforward_is_zero_at_the_equilibrium() -> None:
    q = np.linspace(-0.5, 0.5, 8)
    assert np.array_equal(drift.friction_feedforward(q, q, 0.03, 1.75, 40.0), np.zeros(8))


def test_feedforward_pushes_each_shaft_by_the_friction() -> None:
    """A hip that must move forward, its knee held: the hip spring gets +f, and because the
    knee's angle is q2 - q1, the shank spring must hold the knee with +f too (virtual work)."""
    f, k, kp = 0.03, 1.75, 40.0
    q = np.zeros(8)
    q_des = q.copy()
    q_des[0] = q_des[1] = 0.1  # leg Fr: q1 and q2 up by 0.1, the knee q2 - q1 unchanged
    delta = drift.friction_feedforward(q_des, q, f, k, kp)
    compliance = 1 / k + 1 / kp
    assert delta[0] == pytest.approx(f * compliance)  # tau_1 = f_h - f_k = f
    assert delta[1] == pytest.approx(0.0)  # tau_2 = f_k = 0: the knee does not move
    assert np.array_equal(delta[2:], np.zeros(6))
    q_des = q.copy()
    q_des[1] = -0.1  # only the knee bends back: f_k = -f
    delta = drift.friction_feedforward(q_des, q, f, k, None)
    assert delta[:2] == pytest.approx([f / k, -f / k])


def test_feedforward_sign_is_smoothed_inside_the_band() -> None:
    q_des = np.zeros(8)
    q_des[0] = q_des[1] = drift.FRICTION_BAND / 2
    delta = drift.friction_feedforward(q_des, np.zeros(8), 0.02, 2.0, None)
    assert delta[0] == pytest.approx(0.5 * 0.02 / 2.0)


def test_attitude_reference_integrates_only_on_four_feet_and_is_bounded() -> None:
    ref = drift.AttitudeReference(gain=2.0, limit=math.radians(1.0))
    assert ref.update(0.0, 0.0, 0.01, -0.01, four_feet=True, dt=0.5) == pytest.approx((-0.01, 0.01))
    assert ref.update(0.0, 0.0, 0.5, 0.5, four_feet=False, dt=0.5) == pytest.approx((-0.01, 0.01))
    for _ in range(100):
        ref.update(0.0, 0.0, -1.0, 1.0, four_feet=True, dt=0.1)
    assert (ref.roll, ref.pitch) == pytest.approx((math.radians(1.0), -math.radians(1.0)))
    ref.reset()
    assert (ref.roll, ref.pitch) == (0.0, 0.0)


def test_an_offset_the_equilibrium_cannot_hold_is_halved_then_dropped() -> None:
    ref = drift.AttitudeReference(gain=2.0, limit=math.radians(6.0))
    assert ref.candidates() == [(1.0, 0.0, 0.0)]  # no offset: one solve, as without it
    ref.roll, ref.pitch = 0.04, -0.02
    assert ref.candidates() == [(1.0, 0.04, -0.02), (0.5, 0.02, -0.01), (0.0, 0.0, 0.0)]
    ref.keep(0.5)
    assert (ref.roll, ref.pitch) == pytest.approx((0.02, -0.01))


def test_the_attitude_reference_never_stops_the_walk_with_error_3() -> None:
    """5-20 mm tiles, seed 9003, the frontier's reset seed (``--first-seed 9000 --seeds 50``):
    with the offset always applied in full the equilibrium failed at 38.7 s (error 3, a foot
    would pull); with the fallback it walks on (measured: crosses at 207 s, SM >= 2.72 cm)."""
    terrain = {"kind": "tiles", "seed": 9003, "min_height": 0.005, "max_height": 0.02}
    env = gym.make("BertCrawl-v0", terrain=terrain, time_limit=45.0)
    traj = run_episode(env, CrawlPolicy(drift_compensation="attitude"), seed=1496515524)
    env.close()
    assert traj.error == 0 and traj.sim_time >= 44.9


def test_unknown_compensation_names_the_choices() -> None:
    with pytest.raises(ValueError, match="drift_compensation must be one of"):
        GaitParams(drift_compensation="imu")
    with pytest.raises(ValueError, match="attitude_gain must be in"):
        CrawlPolicy(drift_compensation="attitude", attitude_gain=-1.0)


@pytest.fixture(scope="module")
def walks() -> dict[str, dict]:
    """20 s of flat ground with 0.03 Nm of joint friction (five steps), per compensation."""
    bench = _bench()
    modes = {
        "none": {},
        "attitude": {"drift_compensation": "attitude"},
        "friction": {"drift_compensation": "friction", "model_friction": 0.03},
    }
    return {name: bench.walk(0.03, 20.0, kw) for name, kw in modes.items()}


def _stance_error(run: dict, columns: tuple[int, ...]) -> float:
    """Median sum of ``|measured - desired|`` of the task coordinates ``columns`` (1: z_b in m,
    2: roll, 3: pitch in rad) over the Stance ticks after the first step."""
    phase, time = np.asarray(run["phase"]), np.asarray(run["time"])
    err = np.abs(np.asarray(run["task"]) - np.asarray(run["task_des"]))
    sel = (phase == 1) & (time > 3.0)
    assert sel.sum() > 20
    return float(np.median(err[sel][:, list(columns)].sum(axis=1)))


ATTITUDE, HEIGHT = (2, 3), (1,)


def test_joint_friction_holds_the_trunk_off_its_planned_attitude(walks) -> None:
    """The thesis' ch. 6 effect: with 0.03 Nm the trunk stands more than a degree off."""
    assert _stance_error(walks["none"], ATTITUDE) > math.radians(1.5)
    assert _stance_error(walks["none"], HEIGHT) > 0.001  # m


@pytest.mark.parametrize(
    ("mode", "columns"), [("attitude", ATTITUDE), ("friction", HEIGHT)], ids=["imu", "model"]
)
def test_compensation_brings_the_trunk_to_its_planned_pose(walks, mode, columns) -> None:
    """The attitude reference halves the attitude error; the friction in the model leaves the
    attitude as it is (docs/design-study.md) and halves the height's (measured over 20 s:
    4.4 -> 2.1 deg and 1.37 -> 0.66 mm); neither slows the walk."""
    none, comp = _stance_error(walks["none"], columns), _stance_error(walks[mode], columns)
    assert comp < (0.67 if mode == "attitude" else 0.6) * none, (mode, comp, none)
    assert walks[mode]["distance"] > 0.85 * walks["none"]["distance"]
    assert walks[mode]["margins"].min() > 0.025  # every lift-off at SM >= 2.5 cm
    assert not walks[mode]["terminated"]
