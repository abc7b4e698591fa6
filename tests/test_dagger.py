"""DAgger with the expert as the labeller (``policies.learning.dagger``), at a tiny size: the
data set grows by every visited state, the labels are the expert's, the mixture executes the
learner's actions at the rate 1 - beta, and the result loads in ``bert-crawl evaluate``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from bert_gym.wrappers import make_suite_env
from policies import CrawlPolicy, saved
from policies.evaluation import evaluate as ev
from policies.harness import run_episode
from policies.learning import bc, dagger

TIME_LIMIT = 1.0  # s per roll-out: 50 control steps
STEPS = 50


def test_expert_roll_out_labels_are_the_expert_walk() -> None:
    env = make_suite_env(terrain="flat", time_limit=TIME_LIMIT, history=2)
    obs, labels, stats = dagger.rollout(
        env, CrawlPolicy(), None, 1.0, np.random.default_rng(0), seed=3
    )
    assert obs.shape == (STEPS, 2 * 38) and labels.shape == (STEPS, 8)
    assert stats["learner_share"] == 0.0 and not stats["fell"]
    # the newest frame comes first: the first frame's history is the reset observation twice
    np.testing.assert_array_equal(obs[0, :38], obs[0, 38:])
    np.testing.assert_array_equal(obs[1, 38:], obs[0, :38])
    plain = make_suite_env(terrain="flat", time_limit=TIME_LIMIT)
    traj = run_episode(plain, CrawlPolicy(), seed=3)
    np.testing.assert_allclose(obs[1:, :38][:, 0:8], traj.motor_angles[:-1], atol=0)
    env.close()
    plain.close()


def _tiny_dagger(**kwargs):
    """Two iterations of one roll-out each on the smoke suite, history 2, 2 epochs per fit."""
    return dagger.train_dagger(
        suite="smoke",
        iterations=2,
        episodes=1,
        time_limit=TIME_LIMIT,
        history=2,
        epochs=2,
        **kwargs,
    )


def test_dagger_grows_the_data_and_mixes_at_one_minus_beta(tmp_path: Path) -> None:
    model, stats = _tiny_dagger(decay=0.5)
    assert [s.samples for s in stats] == [STEPS, 2 * STEPS]
    assert stats[0].learner_share == 0.0 and np.isnan(stats[0].new_state_rms)
    assert 0.25 <= stats[1].learner_share <= 0.75  # beta = 0.5 over 50 draws
    assert np.isfinite(stats[1].new_state_rms) and all(s.fit_mse >= 0 for s in stats)
    path = bc.save_bc(model, tmp_path / "dagger")
    summary = ev.evaluate(
        "smoke", policy=str(path), time_limit=TIME_LIMIT, workers=1, out=tmp_path / "e", plots=False
    )
    assert summary["config"]["env_id"] == "BertCrawlSuite-v0"
    assert summary["config"]["env_kwargs"]["history"] == 2
    assert all(e["sim_time"] == pytest.approx(TIME_LIMIT) for e in summary["episodes"])


def test_bad_arguments_name_the_parameter() -> None:
    with pytest.raises(ValueError, match="iterations"):
        dagger.train_dagger(iterations=0)
    with pytest.raises(ValueError, match="decay"):
        dagger.train_dagger(decay=1.5)
    with pytest.raises(ValueError, match="history"):
        make_suite_env(terrain="flat", history=0)


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "policies.cli", "imitate", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
        env={**os.environ, "MUJOCO_GL": "egl"},
    )


def test_imitate_cli_writes_a_loadable_model_stats_and_a_plot(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = _cli(
        *("--suite", "smoke", "--iterations", "2", "--episodes", "1", "--time-limit", "1"),
        *("--epochs", "1", "--history", "2", "--out", str(out)),
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = json.loads((out / "dagger.json").read_text())
    assert [r["samples"] for r in rows] == [STEPS, 2 * STEPS]
    assert (out / "dagger.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    model, sidecar = saved.load_model(out / "model.zip")
    assert sidecar["env_kwargs"]["history"] == 2
    assert model.observation_space.shape == (2 * 38,)


def test_imitate_cli_bad_option_is_one_line(tmp_path: Path) -> None:
    proc = _cli("--iterations", "0", cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "iterations" in proc.stderr


def test_imitate_runs_torch_on_one_thread(tmp_path: Path) -> None:
    """Like ``bert-crawl train``: with torch's default threads on a loaded two-core machine, a
    learner's roll-out step and each refit were over ten times slower."""
    import torch

    from policies import cli

    torch.set_num_threads(2)
    try:
        argv = ["imitate", "--suite", "smoke", "--iterations", "1", "--episodes", "1"]
        argv += ["--time-limit", "1", "--epochs", "1", "--out", str(tmp_path / "run")]
        assert cli.main(argv) == 0
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(1)


def test_motor_delta_actions_command_the_expert_walk_and_zero_holds_the_motors() -> None:
    """Through :class:`bert_gym.wrappers.MotorDeltaAction` the expert's labels (``delta`` of its
    commands) walk it as in the plain env (trunk within 0.1 mm after 8 s), ``a = 0`` commands
    the motor angles just read, and a bad scale names ``motor_delta``."""
    from bert_gym.wrappers import MotorDeltaAction

    env = make_suite_env(terrain="flat", time_limit=8.0, history=2, motor_delta=0.25)
    _, labels, stats = dagger.rollout(
        env, CrawlPolicy(), None, 1.0, np.random.default_rng(0), seed=3
    )
    assert np.abs(labels).max() < 1.0  # no label clipped at this scale
    plain = make_suite_env(terrain="flat", time_limit=8.0)
    traj = run_episode(plain, CrawlPolicy(), seed=3)
    assert stats["distance"] == pytest.approx(traj.distance, abs=1e-4)
    assert traj.distance > 0.01  # it walked
    inner = make_suite_env(terrain="flat", time_limit=1.0, motor_delta=0.25)
    o, _ = inner.reset(seed=0)
    sent = []
    base_step = inner.env.step
    inner.env.step = lambda a: (sent.append(np.array(a)), base_step(a))[1]
    o1 = inner.step(np.zeros(8))[0]
    np.testing.assert_allclose(sent[0], o[:8], atol=1e-6)  # float32 observation
    inner.step(np.full(8, 2.0))  # clipped to 1: theta + scale, within the action bounds
    low, high = plain.action_space.low, plain.action_space.high
    np.testing.assert_allclose(sent[1], np.clip(o1[:8] + 0.25, low, high), atol=1e-6)
    with pytest.raises(ValueError, match="motor_delta"):
        MotorDeltaAction(plain, 0.0)
    for e in (env, plain, inner):
        e.close()


def test_dagger_with_motor_delta_saves_a_sidecar_that_rebuilds_its_env(tmp_path: Path) -> None:
    model, stats = _tiny_dagger(motor_delta=0.25)
    assert np.isfinite(stats[1].new_state_rms)
    path = bc.save_bc(model, tmp_path / "delta")
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["env_kwargs"]["motor_delta"] == 0.25 and meta["env_kwargs"]["history"] == 2
    policy = saved.load_policy(saved.resolve_policy(str(path)))
    env = make_suite_env(terrain="flat", **meta["env_kwargs"])
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs, deterministic=True)
    assert action.shape == (8,) and env.action_space.contains(np.clip(action, -1, 1))
    env.close()


@pytest.mark.parametrize("where", ["file", "file/run"])
def test_imitate_checks_its_out_before_the_roll_outs(
    where: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    """Issue 24, item 4: an --out that is a file, or under one, failed after all the work."""
    from policies import cli
    from policies.learning import dagger

    (tmp_path / "file").write_text("mine")
    monkeypatch.setattr(dagger, "train_dagger", lambda **kw: pytest.fail("rolled out first"))
    argv = ["imitate", "--suite", "smoke", "--out", str(tmp_path / where)]
    assert cli.main(argv) == cli.EXIT_USAGE
    err = capsys.readouterr().err
    assert "--out" in err and len(err.strip().splitlines()) == 1
    assert (tmp_path / "file").read_text() == "mine"


class _StatefulProbe:
    """A learner that answers the expert's reset pose and counts its calls in its state."""

    def __init__(self) -> None:
        self.seen: list[tuple[object, bool]] = []

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        self.seen.append((None if state is None else int(state), bool(episode_start[0])))
        count = 0 if state is None or episode_start[0] else int(state)
        return np.asarray(obs[:8], dtype=np.float32), count + 1


def test_roll_outs_carry_a_recurrent_state_and_record_the_expert_phase_and_leg() -> None:
    """The mixture roll-out hands the learner its own state back at every step (a fresh
    episode flagged once), and the expert's (phase, selected leg) of every label are those of
    its telemetry."""
    env = make_suite_env(terrain="flat", time_limit=TIME_LIMIT)
    probe, tel = _StatefulProbe(), []
    expert = CrawlPolicy()
    obs, _, _ = dagger.rollout(env, expert, probe, 0.0, np.random.default_rng(0), 3, tel)
    env.close()
    assert probe.seen[0] == (None, True)
    assert probe.seen[1:] == [(t, False) for t in range(1, STEPS)]
    assert len(tel) == len(obs) == STEPS
    replay, phases = CrawlPolicy(), []
    for o in obs:
        replay.predict(o)
        phases.append((int(replay.telemetry[0].phase), int(replay.telemetry[0].selected_leg)))
    assert tel == phases


def test_dagger_refits_a_phase_student_on_whole_episodes(tmp_path: Path) -> None:
    """DAgger with a sequence learner: episodes of one observation each, the phase and leg
    labels beside the actions, and a model that evaluates on the plain env."""
    model, stats = dagger.train_dagger(
        suite="smoke",
        iterations=2,
        episodes=1,
        time_limit=TIME_LIMIT,
        learner="phase",
        epochs=1,
        hidden=8,
        head=8,
    )
    assert [s.samples for s in stats] == [STEPS, 2 * STEPS]
    assert 0.25 <= stats[1].learner_share <= 0.75 and np.isfinite(stats[1].new_state_rms)
    assert model.training_log["episodes"] == 2 and model.training_log["phase_accuracy"][0] > 0
    path = dagger.save_learner(model, tmp_path / "phase")
    summary = ev.evaluate(
        "smoke", policy=str(path), time_limit=TIME_LIMIT, workers=1, out=tmp_path / "e", plots=False
    )
    assert summary["config"]["env_id"] == "BertCrawl-v0"
    assert all(e["sim_time"] == pytest.approx(TIME_LIMIT) for e in summary["episodes"])


def test_sequence_learners_refuse_a_history_and_bc_a_dataset() -> None:
    with pytest.raises(ValueError, match="history must be 1 and motor_delta None"):
        dagger.train_dagger(learner="gru", history=3)
    with pytest.raises(ValueError, match="history must be 1 and motor_delta None"):
        dagger.train_dagger(learner="phase", motor_delta=0.25)
    with pytest.raises(ValueError, match="dataset needs a sequence learner"):
        dagger.train_dagger(learner="bc", dataset="bert/x-v0")
    with pytest.raises(ValueError, match="learner must be one of"):
        dagger.train_dagger(learner="lstm")


def test_imitate_cli_with_a_missing_dataset_is_one_line(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "policies.cli", "imitate", "--learner", "gru"]
        + ["--dataset", "bert/none-v0", "--out", str(tmp_path / "run")],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
        env={**os.environ, "MINARI_DATASETS_PATH": str(tmp_path / "minari")},
    )
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert proc.stderr.strip().count("\n") == 0 and "bert/none-v0" in proc.stderr


def test_a_dataset_is_iteration_zeros_data(monkeypatch: pytest.MonkeyPatch) -> None:
    """With ``dataset`` iteration 0 fits on the datasets' episodes (no roll-out) and iteration
    1 adds its roll-out to them."""
    from policies.learning import sequence

    env = make_suite_env(terrain="flat", time_limit=TIME_LIMIT)
    tel: list[tuple[int, int]] = []
    obs, labels, _ = dagger.rollout(env, CrawlPolicy(), None, 1.0, np.random.default_rng(0), 1, tel)
    env.close()
    phase, leg = np.array(tel).T
    demo = sequence.Demonstration(obs, labels, phase, leg)
    asked = []
    monkeypatch.setattr(
        sequence, "load_demonstrations", lambda ids: (asked.append(ids) or [demo, demo], {})
    )
    _, stats = dagger.train_dagger(
        suite="smoke",
        iterations=2,
        episodes=1,
        time_limit=TIME_LIMIT,
        learner="gru",
        dataset=["bert/a-v0", "bert/b-v0"],
        epochs=1,
        hidden=8,
        head=8,
    )
    assert asked == [["bert/a-v0", "bert/b-v0"]]
    assert [s.samples for s in stats] == [2 * STEPS, 3 * STEPS]
    assert np.isnan(stats[0].distance) and stats[0].learner_share == 0.0
    assert np.isfinite(stats[1].distance)


def _tiny_fit(tmp_path: Path, *options: str) -> tuple[Any, dict[str, Any]]:
    """``bert-crawl imitate OPTIONS`` for one 1 s roll-out on ``smoke`` and one epoch; the
    saved model and its sidecar."""
    out = tmp_path / "run"
    proc = _cli(
        *options,
        *("--suite", "smoke", "--iterations", "1", "--episodes", "1", "--time-limit", "1"),
        *("--epochs", "1", "--out", str(out)),
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return saved.load_model(out / "model.zip")


def test_imitate_cli_trains_a_recurrent_learner_with_its_target(tmp_path: Path) -> None:
    model, sidecar = _tiny_fit(tmp_path, "--learner", "gru", "--target", "motor")
    assert sidecar["algo"] == "sequence" and sidecar["env_id"] == "BertCrawl-v0"
    assert model.config.learner == "gru" and model.config.target == "motor"
    proc = _cli("--target", "motor", "--out", str(tmp_path / "bc"), cwd=tmp_path)
    assert proc.returncode == 2 and "--target is for the gru and phase" in proc.stderr


def test_imitate_cli_trains_an_action_chunking_learner(tmp_path: Path) -> None:
    model, _ = _tiny_fit(
        tmp_path, "--learner", "phase", "--horizon", "4", "--ensemble-decay", "0.05"
    )
    assert model.config.horizon == 4 and model.config.ensemble_decay == 0.05
    assert model.initial_state().shape == (1, 1, model.config.hidden + 4 * 9)
    for bad, message in (
        (("--horizon", "0"), "--horizon"),
        (("--horizon", "2", "--ensemble-decay", "3"), "--ensemble-decay must be in [-1, 1]"),
    ):
        proc = _cli("--learner", "gru", *bad, "--out", str(tmp_path / "x"), cwd=tmp_path)
        assert proc.returncode == 2 and message in proc.stderr, proc.stderr
    proc = _cli("--horizon", "3", "--out", str(tmp_path / "bc"), cwd=tmp_path)
    assert proc.returncode == 2 and "--horizon is for the gru and phase" in proc.stderr


def test_one_iteration_on_a_dataset_is_the_plain_fit(monkeypatch: pytest.MonkeyPatch) -> None:
    """``imitate --iterations 1 --dataset ...`` fits exactly what
    :func:`policies.learning.sequence.fit_sequence` fits on the same episodes (same seed)."""
    import torch

    from policies.learning import sequence

    env = make_suite_env(terrain="flat", time_limit=TIME_LIMIT)
    tel: list[tuple[int, int]] = []
    obs, labels, _ = dagger.rollout(env, CrawlPolicy(), None, 1.0, np.random.default_rng(0), 2, tel)
    env.close()
    phase, leg = np.array(tel).T
    demos = [sequence.Demonstration(obs, labels, phase, leg)]
    meta = {"env_kwargs": {"time_limit": 420.0}}  # the dataset's episodes' limit
    monkeypatch.setattr(sequence, "load_demonstrations", lambda ids: (demos, meta))
    tiny = {"epochs": 2, "hidden": 8, "head": 8, "segment": 20, "chunk": 10}
    model, _ = dagger.train_dagger(
        suite="smoke",
        iterations=1,
        episodes=1,
        time_limit=TIME_LIMIT,
        learner="phase",
        dataset=["bert/a-v0"],
        **tiny,
    )
    direct = sequence.fit_sequence(demos, "phase", seed=0, time_limit=TIME_LIMIT, **tiny)
    ours, theirs = model.net.state_dict(), direct.net.state_dict()
    assert ours.keys() == theirs.keys()
    assert all(torch.equal(ours[k], theirs[k]) for k in ours)
    assert model.sequence_env == ("BertCrawl-v0", {"time_limit": 420.0})  # not the roll-outs'
