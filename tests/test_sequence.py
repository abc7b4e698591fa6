"""The recurrent learners (``policies.sequence``, ``policies.learning.sequence``) at a tiny size:
shapes, the GRU's state carried across steps and reset at an episode's start, the phase
student's auxiliary heads, a save/load round trip and the errors that name bad arguments."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from bert_gym import observation
from policies.learning import sequence
from policies.learning.sequence import Demonstration, fit_sequence
from policies.saved import load_policy, resolve_policy
from policies.sequence import MOTORS, N_PHASES, SequencePolicy

TINY = {"hidden": 8, "head": 8, "epochs": 1, "segment": 12, "chunk": 5, "streams": 2}


def _demos(n: int = 2, steps: int = 30, seed: int = 0, labelled: bool = True):
    """Random demonstrations near the expert's scale: the phase is 1 where the first
    observation entry is positive, else 3; the leg cycles through the four."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        obs = rng.normal(0.0, 0.3, size=(steps, observation.SIZE)).astype(np.float32)
        actions = obs[:, MOTORS] + rng.normal(0.0, 0.01, size=(steps, 8)).astype(np.float32)
        phase = np.where(obs[:, 0] > 0, 1, 3) if labelled else None
        leg = np.arange(steps) % 4 if labelled else None
        out.append(Demonstration(obs, actions, phase, leg))
    return out


@pytest.fixture(scope="module")
def phase_policy() -> SequencePolicy:
    torch.manual_seed(0)
    return fit_sequence(_demos(), "phase", **TINY)


def test_predict_shapes_and_bounds(phase_policy: SequencePolicy) -> None:
    obs = _demos(1, 3)[0].obs
    action, state = phase_policy.predict(obs[0])
    assert action.shape == (8,) and state.shape == (1, 1, 8)
    assert phase_policy.action_space.contains(action.astype(np.float32))
    actions, states = phase_policy.predict(obs, state=None)
    assert actions.shape == (3, 8) and states.shape == (1, 3, 8)
    log = phase_policy.training_log
    assert log["samples"] == 60 and len(log["action_mse"]) == 1 and log["learner"] == "phase"


def test_stepping_equals_the_sequence_forward(phase_policy: SequencePolicy) -> None:
    """predict, step by step with the state carried, gives the actions of one forward pass of
    the whole sequence: the state is carried, not recomputed or dropped."""
    obs = _demos(1, 20, seed=3)[0].obs
    state, stepped = None, []
    for t, o in enumerate(obs):
        action, state = phase_policy.predict(o, state=state, episode_start=np.array([t == 0]))
        stepped.append(action)
    with torch.no_grad():
        x = torch.from_numpy(obs)[None]
        whole = phase_policy.net.command(x, phase_policy.net(x)["target"])[0].numpy()
    whole = np.clip(whole, phase_policy.action_space.low, phase_policy.action_space.high)
    np.testing.assert_allclose(np.array(stepped), whole, atol=1e-5)


def test_episode_start_resets_only_its_row(phase_policy: SequencePolicy) -> None:
    obs = _demos(1, 5, seed=4)[0].obs
    _, state = phase_policy.predict(obs[:2])  # two envs, one step in
    for o in obs[2:4]:
        _, state = phase_policy.predict(np.stack([o, o]), state=state)
    fresh, _ = phase_policy.predict(obs[4])
    carried, _ = phase_policy.predict(obs[4], state=state[:, 1:])
    both, _ = phase_policy.predict(
        np.stack([obs[4], obs[4]]), state=state, episode_start=np.array([True, False])
    )
    np.testing.assert_allclose(both[0], fresh, atol=1e-6)  # batched: float rounding only
    np.testing.assert_allclose(both[1], carried, atol=1e-6)
    assert not np.allclose(fresh, carried)  # the state matters


def test_phase_student_acts_on_its_own_phase_prediction(phase_policy: SequencePolicy) -> None:
    """The action head reads the embedding of the predicted phase: changing that embedding
    changes the action, and the phase and leg heads have 9 and 4 classes."""
    net = phase_policy.net
    assert net.phase_head.out_features == N_PHASES and net.leg_head.out_features == 4
    obs = _demos(1, 1, seed=5)[0].obs[0]
    before, _ = phase_policy.predict(obs)
    saved = net.phase_embed.weight.detach().clone()
    try:
        with torch.no_grad():
            net.phase_embed.weight.add_(1.0)
        after, _ = phase_policy.predict(obs)
    finally:
        with torch.no_grad():
            net.phase_embed.weight.copy_(saved)
    assert not np.allclose(before, after)


def test_phase_head_learns_the_labels() -> None:
    """With the phase a function of the current observation, the auxiliary head gets it right
    on most steps after a short fit (chance: about a half)."""
    torch.manual_seed(0)
    policy = fit_sequence(_demos(4, 60), "phase", **{**TINY, "epochs": 40})
    assert policy.training_log["phase_accuracy"][-1] > 0.9
    assert policy.training_log["phase_accuracy"][0] < policy.training_log["phase_accuracy"][-1]


def test_gru_learner_has_no_phase_heads_and_needs_no_labels() -> None:
    policy = fit_sequence(_demos(labelled=False), "gru", **TINY)
    assert not hasattr(policy.net, "phase_head")
    assert policy.training_log["phase_accuracy"] == [0.0]


def test_motor_target_is_relative_to_the_observed_motor_angles() -> None:
    """With ``target="motor"`` the output is the change of the motor angles: the reference is
    the observation's motor angles (zeros for the default absolute target), and the normalised
    targets the fit sees have zero mean and unit spread."""
    demos = _demos()
    policy = fit_sequence(demos, "gru", **{**TINY, "target": "motor"})
    net = policy.net
    obs = torch.from_numpy(demos[0].obs)
    np.testing.assert_array_equal(net.reference(obs).numpy(), demos[0].obs[:, MOTORS])
    change = np.concatenate([d.actions - d.obs[:, MOTORS] for d in demos])
    np.testing.assert_allclose(net.target_mean.numpy(), change.mean(axis=0), atol=1e-7)
    np.testing.assert_allclose(net.target_std.numpy(), change.std(axis=0), rtol=1e-5)
    absolute = fit_sequence(demos, "gru", **TINY).net
    assert not absolute.reference(obs).any()


def test_save_load_round_trip_gives_identical_actions(
    phase_policy: SequencePolicy, tmp_path: Path
) -> None:
    path = sequence.save_sequence(phase_policy, tmp_path / "model")
    sidecar = json.loads(path.with_suffix(".json").read_text())
    assert sidecar["algo"] == "sequence" and sidecar["env_id"] == "BertCrawl-v0"
    loaded = load_policy(resolve_policy(str(path)))
    assert isinstance(loaded, SequencePolicy) and loaded.config == phase_policy.config
    assert loaded.training_log["samples"] == phase_policy.training_log["samples"]
    assert_steps_alike(phase_policy, loaded)


def assert_steps_alike(a: SequencePolicy, b: SequencePolicy) -> None:
    """``a`` and ``b`` give the same actions and states, step by step, state carried."""
    s1 = s2 = None
    for o in _demos(1, 6, seed=6)[0].obs:
        a1, s1 = a.predict(o, state=s1)
        a2, s2 = b.predict(o, state=s2)
        np.testing.assert_array_equal(a1, a2)
    np.testing.assert_array_equal(s1, s2)


def test_bad_arguments_raise_value_errors_naming_them(phase_policy: SequencePolicy) -> None:
    with pytest.raises(ValueError, match="learner must be one of"):
        fit_sequence(_demos(), "lstm", **TINY)
    with pytest.raises(ValueError, match=r"unknown sequence setting\(s\) \['epoch'\]"):
        fit_sequence(_demos(), "gru", epoch=3)
    with pytest.raises(ValueError, match="chunk must be an int >= 1"):
        fit_sequence(_demos(), "gru", **{**TINY, "chunk": 0})
    with pytest.raises(ValueError, match="expert_phase' and 'expert_leg'"):
        fit_sequence(_demos(labelled=False), "phase", **TINY)
    with pytest.raises(ValueError, match="target must be one of"):
        fit_sequence(_demos(), "gru", **{**TINY, "target": "delta"})
    with pytest.raises(ValueError, match="at least one demonstration"):
        fit_sequence([], "gru", **TINY)
    with pytest.raises(ValueError, match=r"state must have shape \(1, 1, 8\)"):
        phase_policy.predict(np.zeros(observation.SIZE), state=np.zeros((1, 2, 8)))
