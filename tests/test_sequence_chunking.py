"""Action chunking of the recurrent learners (``horizon`` > 1): the targets are the next steps'
actions, each offset normalised on its own, and the policy executes the overlapping chunks with
ACT's temporal ensembling (weights ``exp(-m i)``, i = 0 the oldest prediction)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from test_sequence import TINY, _demos, assert_steps_alike

from bert_gym import observation
from policies.learning import sequence
from policies.learning.sequence import fit_sequence
from policies.saved import load_policy, resolve_policy
from policies.sequence import MOTORS, SequenceConfig, SequencePolicy

H = 3
M = 0.2  # large enough that a wrong weighting shows


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    """Tiny networks: torch's threads only fight whatever else runs for the cores."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def chunk_policy() -> SequencePolicy:
    torch.manual_seed(0)
    settings = {**TINY, "horizon": H, "ensemble_decay": M, "target": "motor"}
    return fit_sequence(_demos(), "phase", **settings)


def test_chunk_targets_are_the_next_actions_past_the_end_unknown(
    chunk_policy: SequencePolicy,
) -> None:
    d = _demos(1, 6, seed=1)[0]
    got = sequence._unnormalised_target(chunk_policy.net, d, 2, 6).reshape(4, H, 8)
    for t in range(2, 6):
        for k in range(H):
            row = got[t - 2, k]
            if t + k < 6:
                np.testing.assert_allclose(row, d.actions[t + k] - d.obs[t, MOTORS], atol=1e-6)
            else:
                assert np.isnan(row).all()


def test_each_offset_is_normalised_on_its_own(chunk_policy: SequencePolicy) -> None:
    demos = _demos()
    change = {
        k: np.concatenate([d.actions[k:] - d.obs[: len(d) - k, MOTORS] for d in demos])
        for k in range(H)
    }
    mean = chunk_policy.net.target_mean.numpy().reshape(H, 8)
    std = chunk_policy.net.target_std.numpy().reshape(H, 8)
    for k in range(H):
        np.testing.assert_allclose(mean[k], change[k].mean(axis=0), atol=1e-6)
        np.testing.assert_allclose(std[k], change[k].std(axis=0), rtol=1e-4)


def test_stepping_executes_acts_temporal_ensemble(chunk_policy: SequencePolicy) -> None:
    """The command of step t is sum_a w(a) c_{t-a}[a] / sum_a w(a) over the chunks c predicted
    a = 0 .. H-1 steps before (as far back as the episode goes), w(a) = exp(m a): ACT's
    exp(-m i) with i = 0 the oldest."""
    obs = _demos(1, 12, seed=3)[0].obs
    with torch.no_grad():
        x = torch.from_numpy(obs)[None]
        chunks = chunk_policy.net.command(x, chunk_policy.net(x)["target"])[0].numpy()
    assert chunks.shape == (12, H, 8)
    state = None
    for t, o in enumerate(obs):
        action, state = chunk_policy.predict(o, state=state, episode_start=np.array([t == 0]))
        ages = range(min(t, H - 1) + 1)
        w = np.array([np.exp(M * a) for a in ages])
        expected = sum(w[a] * chunks[t - a, a] for a in ages) / w.sum()
        low, high = chunk_policy.action_space.low, chunk_policy.action_space.high
        np.testing.assert_allclose(action, np.clip(expected, low, high), atol=1e-5)
    assert state.shape == (1, 1, 8 + H * 9)
    # without the ensemble (the newest chunk's first command) the actions differ
    assert not np.allclose(action, np.clip(chunks[-1, 0], low, high))


def test_an_episode_start_clears_the_pending_chunks(chunk_policy: SequencePolicy) -> None:
    obs = _demos(1, 5, seed=4)[0].obs
    state = None
    for o in obs[:4]:
        _, state = chunk_policy.predict(o, state=state)
    fresh, fresh_state = chunk_policy.predict(obs[4])
    again, again_state = chunk_policy.predict(obs[4], state=state, episode_start=np.array([True]))
    np.testing.assert_array_equal(fresh, again)
    np.testing.assert_array_equal(fresh_state, again_state)


def test_horizon_one_is_the_plain_learner() -> None:
    """The default (no chunking) keeps the plain learner's state and weights bit for bit."""
    assert SequenceConfig(hidden=8).state_size == 8
    torch.manual_seed(0)
    plain = fit_sequence(_demos(), "gru", **TINY)
    torch.manual_seed(0)
    one = fit_sequence(_demos(), "gru", **{**TINY, "horizon": 1})
    for key, value in plain.net.state_dict().items():
        torch.testing.assert_close(one.net.state_dict()[key], value, rtol=0, atol=0)


def test_chunking_learns_the_future_actions() -> None:
    """Motor angles on sine waves (a random phase per episode): the next steps' angles follow
    from the ones seen, and the fit of the whole chunk (every offset) ends well below its first
    epoch's error."""
    rng = np.random.default_rng(0)
    demos = []
    steps = np.arange(60)[:, None]
    for _ in range(4):
        obs = np.zeros((60, observation.SIZE), np.float32)
        obs[:, MOTORS] = 0.3 * np.sin(0.3 * steps + rng.uniform(0, 2 * np.pi) + np.arange(8))
        demos.append(sequence.Demonstration(obs, obs[:, MOTORS].copy()))
    torch.manual_seed(0)
    log = fit_sequence(demos, "gru", **{**TINY, "epochs": 60, "horizon": 2}).training_log
    assert log["action_mse"][-1] < 0.5 * log["action_mse"][0]


def test_save_load_round_trip_keeps_the_chunking(
    chunk_policy: SequencePolicy, tmp_path: Path
) -> None:
    path = sequence.save_sequence(chunk_policy, tmp_path / "model")
    loaded = load_policy(resolve_policy(str(path)))
    assert loaded.config == chunk_policy.config and loaded.config.horizon == H
    assert_steps_alike(chunk_policy, loaded)


def test_bad_chunking_settings_raise_value_errors_naming_them(
    chunk_policy: SequencePolicy,
) -> None:
    with pytest.raises(ValueError, match="horizon must be an int >= 1"):
        fit_sequence(_demos(), "gru", **{**TINY, "horizon": 0})
    with pytest.raises(ValueError, match=r"ensemble_decay must be a number in \[-1, 1\]"):
        fit_sequence(_demos(), "gru", **{**TINY, "horizon": 2, "ensemble_decay": 1.5})
    with pytest.raises(ValueError, match=r"state must have shape \(1, 1, 35\)"):
        chunk_policy.predict(np.zeros(observation.SIZE), state=np.zeros((1, 1, 8)))
