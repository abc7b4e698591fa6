"""Load's ramp of the load coordinate (thesis §4.4.7, issue 25): ``load_start_slope`` gives
the quintic from a = -1 to 0 a nonzero slope at contact (:func:`hermite.quintic_launched`).
0 is the thesis' quintic bit for bit; a stays continuous at the Step -> Load switch; the
bound names the field; in the sim the just-landed leg takes its ground force sooner."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
from bert_gym.substeps import SubstepRecorder
from policies.crawl.fsm import Phase
from policies.crawl.hermite import quintic, quintic_launched
from policies.crawl.params import GaitParams
from policies.crawl.policy import CrawlPolicy

T = 0.3  # s, the load_time of the default command's pace
EARLY = 60  # substeps (1 ms): the first 60 ms of Load, where the landing lifts were


def _ramp(t: float, slope: float) -> float:
    return quintic_launched(t, 0.0, T, -1.0, 0.0, slope)


@pytest.mark.parametrize("slope", [0.0, 0.5, 1.0, 2.0, 2.5])
def test_the_ramp_runs_from_minus_one_to_zero_with_the_slope_given(slope: float) -> None:
    """a(0) = -1 (the value Step leaves, Alg. 1), a(T) = 0, da/dt(0) = slope / T, rest at T,
    held outside [0, T] and monotone in between (no overshoot of the balanced share)."""
    h = 1e-6
    assert _ramp(0.0, slope) == -1.0 and _ramp(-0.1, slope) == -1.0
    assert _ramp(T, slope) == 0.0 and _ramp(T + 0.1, slope) == 0.0
    assert (_ramp(h, slope) - _ramp(0.0, slope)) / h == pytest.approx(slope / T, rel=1e-3, abs=1e-3)
    assert abs(_ramp(T, slope) - _ramp(T - h, slope)) / h < 1e-3
    values = np.array([_ramp(t, slope) for t in np.linspace(0.0, T, 301)])
    assert np.all(np.diff(values) >= 0.0) and values.min() >= -1.0 and values.max() <= 0.0
    # continuous: neighbouring 1 ms samples differ by at most the ramp's top speed times 1 ms
    assert np.abs(np.diff(values)).max() <= max(slope, 1.875) / T * 1e-3 + 1e-9


def test_zero_slope_is_the_thesis_quintic_bit_for_bit() -> None:
    for t in np.linspace(-0.05, T + 0.05, 97).tolist():
        assert quintic_launched(t, 0.0, T, -1.0, 0.0, 0.0) == float(quintic(t, 0.0, T, -1.0, 0.0))


@pytest.mark.parametrize("value", [-0.1, 2.6])
def test_the_bound_names_the_field(value: float) -> None:
    with pytest.raises(ValueError, match="load_start_slope"):
        GaitParams(load_start_slope=value)


def _early_load_forces(slope: float, **params: float) -> list[tuple[int, float, np.ndarray]]:
    """Per Load of a 12 s walk on flat ground (seed 0): the landed leg, the time (s) and its
    measured normal ground force (N) over the first :data:`EARLY` substeps of Load."""
    env = gym.make("BertCrawl-v0", terrain="flat", time_limit=12.0)
    hook = SubstepRecorder.install(env.unwrapped)
    policy = CrawlPolicy(load_start_slope=slope, **params)
    obs, _ = env.reset(seed=0)
    starts, previous, done = [], None, False
    while not done:
        action, _ = policy.predict(obs)
        tel = policy.telemetry[0]
        if tel.phase == Phase.LOAD and previous != Phase.LOAD:
            starts.append((len(hook.time), tel.selected_leg))
        previous = tel.phase
        obs, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated
    env.close()
    assert tel.error == 0
    force = np.array(hook.force)
    return [(leg, hook.time[n], force[n : n + EARLY, leg]) for n, leg in starts]


def test_the_landed_leg_takes_its_force_sooner_in_the_sim() -> None:
    """Same landings (leg, time within 0.1 s), each with more ground force on the landed leg
    over the first 60 ms of Load and at 60 ms than the thesis' ramp (measured 0.4-0.9 N mean
    by default, 0.7-1.4 N at slope 1; Fr's 0 N, its lift, at 30 ms becomes 0.65 N at 60 ms)."""
    thesis = _early_load_forces(0.0)
    fast = _early_load_forces(1.0)
    assert len(thesis) >= 3 and len(fast) == len(thesis)
    for (leg0, t0, f0), (leg1, t1, f1) in zip(thesis, fast, strict=True):
        assert leg1 == leg0 and abs(t1 - t0) < 0.1
        assert f1.mean() > f0.mean() and f1[-1] > f0[-1]


def test_the_option_keeps_load_overlap_working() -> None:
    """With ``load_overlap`` Load ends early on the faster ramp and the walk goes on."""
    loads = _early_load_forces(1.0, load_overlap=0.5)
    assert len(loads) >= 3
