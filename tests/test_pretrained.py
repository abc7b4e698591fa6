"""The shipped pretrained gait-level residuals (``policies/pretrained``): each loads through the
sidecar like any trained model, acts on the gait only, and crosses the CI-size courses through
``bert-crawl evaluate --policy``."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from policies import cli, saved

PRETRAINED = Path(__file__).resolve().parents[1] / "policies" / "pretrained"
# the shipped models and the gait requests their actions make
MODELS = {
    "gait_residual_ppo": {"speed", "sm_threshold", "step_length"},
    "gait_overlap_ppo": {"speed", "sm_threshold", "step_length", "overlap"},
}


@pytest.mark.parametrize("name", sorted(MODELS))
def test_shipped_model_loads_and_acts_on_the_gait_only(name: str) -> None:
    model, meta = saved.load_model(PRETRAINED / f"{name}.zip")
    assert meta["env_id"] == "BertCrawlResidual-v0"
    assert meta["env_kwargs"]["gait_residual"] and not meta["env_kwargs"]["joint_residual"]
    env = gym.make(meta["env_id"], terrain="flat", **meta["env_kwargs"])
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (len(MODELS[name]),) and np.all(np.abs(action) <= 1.0 + 1e-6)
    factors = env.get_wrapper_attr("gait_factors")(action)
    assert set(factors) == MODELS[name]
    env.close()


@pytest.mark.parametrize("name", sorted(MODELS))
def test_shipped_model_crosses_the_smoke_courses(name: str, tmp_path: Path) -> None:
    out = tmp_path / "eval"
    policy = str(PRETRAINED / f"{name}.zip")
    code = cli.main(
        ["evaluate", "--suite", "smoke", "--policy", policy, "--out", str(out)] + ["--workers", "1"]
    )
    assert code == 0
    episodes = json.loads((out / "summary.json").read_text())["episodes"]
    assert len(episodes) == 2 and all(e["success"] for e in episodes)
    assert all(e["sm_min"] > 0.01 for e in episodes)


PHASE_STUDENT = PRETRAINED / "phase_student.zip"  # the learned policy with no expert inside


def _expert_unavailable(monkeypatch: pytest.MonkeyPatch) -> None:
    """Any construction or call of the thesis controller fails the test."""
    from policies.crawl.gait import CrawlController
    from policies.crawl.policy import CrawlPolicy

    def refuse(*args, **kwargs):
        raise AssertionError("the expert ran")

    monkeypatch.setattr(CrawlPolicy, "__init__", refuse)
    monkeypatch.setattr(CrawlPolicy, "predict", refuse)
    monkeypatch.setattr(CrawlController, "act", refuse)


PHASE_DAGGER = PRETRAINED / "phase_dagger.zip"  # the same, with two DAgger iterations on top
LEARNED = [(PHASE_STUDENT, 42), (PHASE_DAGGER, 56)]  # model, episodes it was fitted on


@pytest.mark.parametrize(("path", "episodes"), LEARNED, ids=["phase_student", "phase_dagger"])
def test_phase_student_runs_on_the_plain_env(path: Path, episodes: int) -> None:
    """Its sidecar names ``BertCrawl-v0`` (no residual env, no expert inside) and the model is
    the recurrent phase student, fitted on 21 expert and 21 medium-tier episodes (and, for the
    DAgger model, 2 x 7 roll-outs)."""
    from policies.sequence import SequencePolicy

    model, meta = saved.load_model(path)
    assert meta["algo"] == "sequence" and meta["env_id"] == "BertCrawl-v0"
    assert isinstance(model, SequencePolicy)
    assert model.config.learner == "phase" and model.config.target == "motor"
    assert model.training_log["episodes"] == episodes


@pytest.mark.parametrize("path", [m for m, _ in LEARNED], ids=["phase_student", "phase_dagger"])
def test_phase_student_walks_with_the_expert_unavailable(
    path: Path, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """``bert-crawl evaluate --policy`` runs it with every entry to the expert refusing: it
    walks 0.15 m on both smoke courses, without a fall and with every lift-off at SM >= 2 cm."""
    _expert_unavailable(monkeypatch)
    out = tmp_path / "eval"
    argv = ["evaluate", "--suite", "smoke", "--policy", str(path), "--goal", "0.15"]
    code = cli.main(argv + ["--time-limit", "60", "--workers", "1", "--out", str(out)])
    assert code == 0
    episodes = json.loads((out / "summary.json").read_text())["episodes"]
    assert len(episodes) == 2 and all(e["success"] and not e["fall"] for e in episodes)
    assert all(e["liftoffs"] > 0 and e["sm_min"] >= 0.02 for e in episodes)
