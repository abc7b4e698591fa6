"""Offline RL (``policies.learning.offline``, ``bert-crawl offline``): the transitions of a Minari
dataset line up with what the env returned, the two learners do what their papers say on a
one-step problem whose answer is known, and a fitted model saves, loads and evaluates."""

from __future__ import annotations

import json
import os
from pathlib import Path

import gymnasium as gym
import minari
import numpy as np
import pytest
import torch

import bert_gym  # noqa: F401  (registers the envs)
from bert_gym.wrappers import ObservationHistory
from policies import cli, saved
from policies.learning import offline
from policies.learning.features import Standardise

SMALL = {"net_arch": [32, 32], "batch_size": 64, "learning_rate": 1e-3}  # fast on a busy core
DATASET = "bert/offline-smoke/expert-v0"
STEPS = 20  # control steps of the collected episode (0.4 s)


@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Path:
    """A Minari root with one 20-step expert episode on the smoke suite (not a crossing)."""
    path = tmp_path_factory.mktemp("minari")
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(path)
    argv = ["collect", "--suite", "smoke", "--episodes", "1", "--time-limit", "0.4"]
    assert cli.main(argv + ["--no-progress", "--no-only-crossed", "--dataset-id", DATASET]) == 0
    yield path
    if old is None:
        del os.environ["MINARI_DATASETS_PATH"]
    else:
        os.environ["MINARI_DATASETS_PATH"] = old


def test_history_stacking_is_the_wrappers() -> None:
    """Row t of ``stack_history`` is what ``ObservationHistory`` returned at step t."""
    env = ObservationHistory(gym.make("BertCrawl-v0", time_limit=1.0), 3)
    obs, _ = env.reset(seed=1)
    raw, wrapped = [obs[:38]], [obs]
    rng = np.random.default_rng(0)
    low, high = env.action_space.low, env.action_space.high
    for _ in range(6):
        obs, *_ = env.step((low + rng.random(8) * (high - low)).astype(np.float32))
        raw.append(obs[:38])
        wrapped.append(obs)
    env.close()
    np.testing.assert_array_equal(offline.stack_history(np.array(raw), 3), np.array(wrapped))
    with pytest.raises(ValueError, match="history"):
        offline.stack_history(np.array(raw), 0)


def test_transitions_of_a_dataset_line_up(root: Path) -> None:
    data, meta = offline.load_transitions(DATASET, history=2)
    (ep,) = minari.load_dataset(DATASET).iterate_episodes()
    assert len(data) == len(ep) == STEPS
    assert data.obs.shape == data.next_obs.shape == (STEPS, 76)
    np.testing.assert_array_equal(data.obs[:, :38], ep.observations[:-1])
    np.testing.assert_array_equal(data.obs[1:, 38:], ep.observations[:-2])  # the older frame
    np.testing.assert_array_equal(data.next_obs[:-1], data.obs[1:])
    np.testing.assert_array_equal(data.next_obs[-1, :38], ep.observations[-1])
    np.testing.assert_array_equal(data.actions, ep.actions)
    np.testing.assert_array_equal(data.rewards, ep.rewards.astype(np.float32))
    assert not data.terminated.any()  # the time limit truncates: the last step bootstraps
    assert meta["env_kwargs"]["time_limit"] == pytest.approx(0.4)


def _bandit(n: int = 512) -> offline.Transitions:
    """One state; half the data act -0.5, half +0.5 (scaled units, every motor), and only +0.5
    is rewarded (1); every step terminates, so Q(s, a) is the reward."""
    rng = np.random.default_rng(0)
    obs = np.tile(rng.normal(size=38).astype(np.float32), (n, 1))
    space = gym.make("BertCrawl-v0").action_space
    sign = np.where(np.arange(n) % 2 == 0, -1.0, 1.0)[:, None]
    actions = space.low + (sign * 0.5 + 1.0) / 2.0 * (space.high - space.low)
    rewards = (sign[:, 0] > 0).astype(np.float32)
    return offline.Transitions(obs, actions.astype(np.float32), rewards, obs, np.ones(n, bool))


def _act(model, data: offline.Transitions) -> np.ndarray:
    """The model's action in the bandit's state, in the actor's [-1, 1] units."""
    action, _ = model.predict(data.obs[0], deterministic=True)
    return model.policy.scale_action(action)


def test_td3bc_without_its_q_term_is_behavioural_cloning() -> None:
    data = _bandit()
    model, log = offline.fit_offline(data, "td3bc", steps=400, alpha=0.0, **SMALL)
    np.testing.assert_allclose(_act(model, data), 0.0, atol=0.1)  # the data's mean action
    assert log.steps[-1] == 400 and np.isnan(log.value_loss).all()


@pytest.mark.parametrize(("algo", "low", "high"), [("td3bc", 0.3, 1.0), ("iql", 0.3, 0.5)])
def test_both_learners_prefer_the_rewarded_action(algo: str, low: float, high: float) -> None:
    """BC's answer is 0, the data's mean. TD3+BC climbs Q against its BC term (balanced near
    0.6 here: the spread is 0.5, lambda = 2.5 / |Q| = 5, dQ/da 1/8 per motor); IQL's advantage
    weights exp(3 (Q - V)) put the regression's mean between 0 and the rewarded +0.5 (about
    0.45 at V = 0.5). Every motor moves to the rewarded side; their mean lies in (low, high]."""
    data = _bandit()
    model, log = offline.fit_offline(data, algo, steps=600, **SMALL)
    action = _act(model, data)
    assert action.min() > 0.1 and low < action.mean() <= high + 1e-6, action
    assert log.q_mean[-1] == pytest.approx(0.5, abs=0.15)  # the data's mean reward


def test_layer_norm_critics_learn_the_values_and_reload(tmp_path: Path) -> None:
    """``critic_layer_norm``: each hidden layer of both critics is normalised, the critics still
    fit the bandit's values (Q 1 for the rewarded action, 0 for the other), and a saved model
    loads with the same class and the same Q."""
    data = _bandit()
    model, _ = offline.fit_offline(data, "td3bc", steps=600, critic_layer_norm=True, **SMALL)
    for net in (*model.critic.q_networks, *model.critic_target.q_networks):
        kinds = [type(layer).__name__ for layer in net]
        assert kinds == ["Linear", "LayerNorm", "ReLU"] * 2 + ["Linear"]
    assert not any(isinstance(m, torch.nn.LayerNorm) for m in model.actor.modules())
    obs = torch.as_tensor(data.obs[:1])
    sides = torch.tensor([[0.5] * 8, [-0.5] * 8])
    with torch.no_grad():
        q = model.critic.q1_forward(obs.repeat(2, 1), sides).ravel()
    np.testing.assert_allclose(q.numpy(), [1.0, 0.0], atol=0.15)
    loaded, _ = saved.load_model(offline.save_offline(model, tmp_path / "model"))
    assert type(loaded.policy) is type(model.policy)
    with torch.no_grad():
        again = loaded.critic.q1_forward(obs.repeat(2, 1), sides).ravel()
    torch.testing.assert_close(again, q, rtol=0, atol=0)


def test_expectile_loss_is_least_at_the_expectile() -> None:
    """IQL's eq. 5: over values 0 and 1 (equally often) the tau-expectile is tau."""
    values = torch.tensor([0.0, 1.0])
    grid = torch.linspace(0.0, 1.0, 101)
    for tau in (0.5, 0.7, 0.9):
        losses = torch.stack([offline.expectile_loss(values - v, tau) for v in grid])
        assert float(grid[int(losses.argmin())]) == pytest.approx(tau, abs=0.011)


def test_bad_settings_name_the_parameter() -> None:
    data = _bandit(8)
    cases = [
        ({"algo": "cql"}, "algo"),
        ({"steps": 0}, "steps"),
        ({"expectile": 1.0}, "expectile"),
        ({"gamma": 1.0}, "gamma"),
        ({"alpha": -1.0}, "alpha"),
        ({"batch_size": 0}, "batch_size"),
        ({"dropout": 0.1}, "dropout"),
        ({"critic_layer_norm": 1}, "critic_layer_norm"),
    ]
    for kwargs, name in cases:
        with pytest.raises(ValueError, match=name):
            offline.fit_offline(data, **kwargs)
    space = gym.spaces.Box(-1.0, 1.0, (3,))
    with pytest.raises(ValueError, match="3 entries"):
        Standardise(space, [0.0, 0.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="std must be > 0"):
        Standardise(space, [0.0] * 3, [1.0, 0.0, 1.0])


def test_cli_fits_saves_and_evaluates(root: Path, tmp_path: Path) -> None:
    """``bert-crawl offline`` writes a model that loads with its standardisation (the same
    actions after the load), its log and plot; ``bert-crawl evaluate --policy`` runs it."""
    out = tmp_path / "iql"
    argv = ["offline", "--algo", "iql", "--dataset", DATASET, "--steps", "30", "--history", "2"]
    assert cli.main(argv + ["--batch-size", "16", "--out", str(out)]) == 0
    record = json.loads((out / "offline.json").read_text())
    assert record["samples"] == STEPS and record["log"]["steps"][-1] == 30
    assert record["settings"]["batch_size"] == 16
    assert record["settings"]["critic_layer_norm"] is False
    assert (out / "offline.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    model, sidecar = saved.load_model(out / "model.zip")
    assert sidecar == {
        "algo": "td3",
        "env_id": "BertCrawlSuite-v0",
        "env_kwargs": {"time_limit": pytest.approx(0.4), "history": 2},
    }
    data, _ = offline.load_transitions(DATASET, history=2)
    extractor = model.actor.features_extractor
    np.testing.assert_allclose(extractor.mean.numpy(), data.obs.mean(axis=0), rtol=1e-6)
    refit, _ = offline.fit_offline(data, "iql", steps=30, history=2, batch_size=16)
    np.testing.assert_array_equal(
        model.predict(data.obs[:5], deterministic=True)[0],
        refit.predict(data.obs[:5], deterministic=True)[0],
    )  # the CLI's fit is the function's, and the load restores it exactly
    evaluation = tmp_path / "eval"
    argv = ["evaluate", "--suite", "smoke", "--policy", str(out / "model.zip"), "--workers", "1"]
    assert cli.main(argv + ["--time-limit", "1", "--out", str(evaluation)]) == 0
    episodes = json.loads((evaluation / "summary.json").read_text())["episodes"]
    assert len(episodes) == 2


def test_cli_errors_are_one_line(root: Path, tmp_path: Path, capsys) -> None:
    out = str(tmp_path / "run")
    cases = [
        (["--dataset", DATASET, "--steps", "0"], "--steps"),
        (["--dataset", DATASET, "--expectile", "1.5"], "expectile"),
        (["--dataset", DATASET, "--history", "65"], "--history"),
        (["--dataset", "bert/none-v0"], "bert/none-v0"),
    ]
    for args, name in cases:
        assert cli.main(["offline", *args, "--out", out]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and name in err, err


def test_cli_layer_norm_flag(root: Path, tmp_path: Path) -> None:
    """``--critic-layer-norm`` reaches the fit, its record and the saved model's class."""
    out = tmp_path / "ln"
    argv = ["offline", "--dataset", DATASET, "--steps", "4", "--batch-size", "8"]
    assert cli.main(argv + ["--critic-layer-norm", "--out", str(out)]) == 0
    record = json.loads((out / "offline.json").read_text())
    assert record["settings"]["critic_layer_norm"] is True
    model, _ = saved.load_model(out / "model.zip")
    assert type(model.policy).__name__ == "LayerNormCriticPolicy"
