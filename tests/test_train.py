"""``bert-crawl train``: short PPO and SAC runs train, save with a sidecar, load, predict and
evaluate through ``bert-crawl evaluate``; bad arguments fail with one line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from policies import cli, saved
from policies.learning import train

TINY = {
    "ppo": {"n_steps": 256, "batch_size": 128, "n_epochs": 1, "net_arch": [16]},
    "sac": {"batch_size": 64, "learning_starts": 200, "buffer_size": 5000, "net_arch": [16]},
}
STEPS = {"ppo": 1024, "sac": 600}


def _train(out: Path, algo: str, *extra: str) -> int:
    return cli.main(
        [
            "train",
            "--algo",
            algo,
            "--suite",
            "smoke",
            "--timesteps",
            str(STEPS[algo]),
            "--time-limit",
            "3",
            "--checkpoint-every",
            "512",
            "--eval-entries",
            "1",
            "--hp",
            json.dumps(TINY[algo]),
            "--out",
            str(out),
            "--no-progress",
            *extra,
        ]
    )


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_short_run_trains_saves_loads_predicts_and_evaluates(algo: str, tmp_path: Path) -> None:
    out = tmp_path / algo
    # PPO: one env and the curriculum; SAC: two envs in subprocesses
    extra = ("--curriculum",) if algo == "ppo" else ("--envs", "2")
    assert _train(out, algo, *extra) == 0
    sidecar = json.loads((out / "model.json").read_text())
    assert sidecar == {
        "algo": algo,
        "env_id": "BertCrawlResidual-v0",
        "env_kwargs": train.env_kwargs_for(True, 3.0),
    }
    assert (out / "checkpoints" / "step_512.json").is_file()
    progress = (out / "progress.csv").read_text().splitlines()
    assert len(progress) >= 2 and "time/total_timesteps" in progress[0]
    assert ("train/max_difficulty" in progress[0]) == (algo == "ppo")
    assert len((out / "monitor.csv").read_text().splitlines()) > 2  # header + episodes
    evaluation = json.loads((out / "eval.json").read_text())
    assert set(evaluation["summary"]) == {"expert", f"{algo} residual"}

    model, meta = saved.load_model(out / "model.zip")
    env = gym.make(meta["env_id"], terrain="flat", **meta["env_kwargs"])
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (8,) and env.action_space.contains(action)

    if algo == "ppo":  # one evaluation through the other CLI is enough for both algorithms
        result = subprocess.run(
            [
                sys.executable,
                "-m",
                "policies.cli",
                "evaluate",
                "--policy",
                str(out / "model.zip"),
                "--suite",
                "smoke",
                "--time-limit",
                "2",
                "--out",
                str(tmp_path / "eval"),
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert result.returncode == 0, result.stderr[-2000:]
        summary = json.loads((tmp_path / "eval" / "summary.json").read_text())
        assert summary["config"]["policy"] == str((out / "model.zip").resolve())
        assert summary["config"]["env_id"] == "BertCrawlResidual-v0" and summary["complete"]
        episodes = summary["episodes"]
        assert len(episodes) == 2 and all(e["sim_time"] > 0 for e in episodes)
        assert all(e["status"] in ("success", "timeout") for e in episodes)


def test_end_of_training_check_counts_crossings_as_the_evaluation_does() -> None:
    """One definition of success: ``evaluate_on_suite`` stops an episode when its course is
    crossed and classifies it with ``policies.evaluation.records.classify``."""
    near = {"name": "near", "kind": "flat", "seed": 0, "goal": 0.001}  # reached in 10 s
    far = {"name": "far", "kind": "flat", "seed": 0, "length": 0.1}  # 0.65 m: not in 10 s
    rows = train.evaluate_on_suite(None, "BertCrawl-v0", {"time_limit": 10.0}, [near, far])
    assert [r["success"] for r in rows] == [True, False]
    assert [r["goal_m"] for r in rows] == [0.001, pytest.approx(0.65)]
    assert rows[0]["distance_m"] < 0.01  # stopped at the goal, not at the time limit
    assert not rows[1]["fell"] and 0.0 < rows[1]["distance_m"] < 0.65
    summary = train.summarise(rows)
    assert summary["success"] == 0.5 and summary["episodes"] == 2
    assert "| crossed |" in train.markdown_table({"expert": summary})


def test_residual_policy_starts_at_zero_and_plain_policy_at_the_standing_pose() -> None:
    for residual, env_id in ((True, "BertCrawlResidual-v0"), (False, "BertCrawl-v0")):
        vec = train.make_vec_env(env_id, train.env_kwargs_for(residual, 1.0), "smoke", 1, 0)
        try:
            for algo in ("ppo", "sac"):
                model = train.build_model(
                    algo, vec, residual, 0, {"learning_starts": 0} if algo == "sac" else None
                )
                obs = vec.reset()
                action, _ = model.predict(obs, deterministic=True)
                target = np.zeros(8) if residual else train._standing_command()
                np.testing.assert_allclose(action[0], target, atol=2e-3)
        finally:
            vec.close()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--timesteps", "0"], "--timesteps"),
        (["--suite", "nope"], "unknown terrain suite"),
        (["--hp", "not json"], "--hp"),
        (["--hp", '{"bogus": 1}'], "unknown ppo setting"),
        (["--algo", "dqn"], "invalid choice"),
        (["--envs", "0"], "--envs"),
        (["--margin-weight", "-1"], "--margin-weight"),
    ],
)
def test_bad_arguments_fail_with_one_line(argv, message, tmp_path, capsys) -> None:
    try:
        code = cli.main(["train", "--out", str(tmp_path / "x"), *argv])
    except SystemExit as exit_:  # argparse's own errors
        code = exit_.code
    err = capsys.readouterr().err
    assert code == cli.EXIT_USAGE
    assert message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_final_evaluation_scales_with_the_run() -> None:
    # a 2048-step smoke run (41 s simulated) evaluates one entry, not the whole suite
    assert train.eval_entries(None, 16, 2048, 30.0) == 1
    # 120k steps at 50 Hz = 2400 s; a quarter of it is 600 s = 10 entries of 2 x 30 s
    assert train.eval_entries(None, 16, 120_000, 30.0) == 10
    assert train.eval_entries(None, 16, 10_000_000, 30.0) == 16
    assert train.eval_entries(3, 16, 2048, 30.0) == 3
    assert train.eval_entries(0, 16, 10**6, 30.0) == 0
    assert train.eval_entries(99, 16, 2048, 30.0) == 16


def test_gait_only_residual_trains_per_gait_step_and_saves_the_tick_env(tmp_path: Path) -> None:
    """``--gait only``: PPO gets one decision per gait step (GaitStepWrapper) and the sidecar
    names the tick-rate env with the gait-level residual alone, whose action has 3 entries."""
    out = tmp_path / "gait"
    code = cli.main(
        [
            "train",
            "--gait",
            "only",
            "--suite",
            "smoke",
            "--timesteps",
            "16",
            "--time-limit",
            "20",
            "--eval-entries",
            "0",
            "--hp",
            json.dumps(
                {"n_steps": 8, "batch_size": 8, "n_epochs": 1, "net_arch": [16], "log_std_init": -1}
            ),
            "--margin-weight",
            "20",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert code == 0
    sidecar = json.loads((out / "model.json").read_text())
    expected = train.env_kwargs_for(True, 20.0, gait="only") | {"margin_weight": 20.0}
    assert sidecar["env_kwargs"] == expected
    assert sidecar["env_kwargs"]["gait_residual"] and not sidecar["env_kwargs"]["joint_residual"]
    monitor = (out / "monitor.csv").read_text().splitlines()
    model, meta = saved.load_model(out / "model.zip")
    env = gym.make(meta["env_id"], terrain="flat", **meta["env_kwargs"])
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (3,) and env.action_space.contains(action)
    assert model.policy.log_std.detach().numpy() == pytest.approx(-1.0, abs=0.05)
    env.close()
    assert len(monitor) >= 2  # the header (and episodes, when one ended)


def test_gait_needs_the_residual(tmp_path: Path, capsys) -> None:
    code = cli.main(["train", "--gait", "only", "--no-residual", "--out", str(tmp_path / "x")])
    assert code == 2
    assert "--gait needs the residual" in capsys.readouterr().err


def test_gait_step_wrapper_spans_one_gait_step_and_sums_the_rewards() -> None:
    """One action of the per-gait-step env runs the tick env until the expert has finished a
    step: the step count grows by one per action, the ticks are those of a step (1-4 s at
    50 Hz) and the reward is the rate of the tick rewards of the same walk (per RATE_TICKS
    ticks) plus their margin terms."""
    from policies.learning.residual import RATE_TICKS, make_residual_env

    kwargs = {"terrain": "flat", "time_limit": 30.0, "gait_residual": True}
    stepper = make_residual_env(joint_residual=False, per_gait_step=True, **kwargs)
    ticker = make_residual_env(joint_residual=False, **kwargs)
    action = np.array([0.3, 0.0, 0.0], dtype=np.float32)
    stepper.reset(seed=2)
    ticker.reset(seed=2)
    for k in range(1, 4):
        _, reward, terminated, truncated, info = stepper.step(action)
        assert not (terminated or truncated)
        assert stepper.env.expert_controller.telemetry.step_count == k
        ticks = info["ticks"]
        assert (50 if k > 1 else 20) <= ticks <= 200
        steps = [ticker.step(action) for _ in range(ticks)]
        total = sum(r for _, r, *_ in steps)
        margin = sum(i["reward_margin"] for *_, i in steps)
        assert info["reward_sum"] == pytest.approx(total, rel=1e-12)
        assert reward == pytest.approx(RATE_TICKS * (total - margin) / ticks + margin, rel=1e-12)
    stepper.close()
    ticker.close()


def test_max_minutes_caps_the_training(tmp_path: Path, capsys) -> None:
    """``--max-minutes`` stops the run at the wall-clock cap (it was parsed but never applied)."""
    out = tmp_path / "capped"
    argv = [
        "train",
        "--algo",
        "ppo",
        "--suite",
        "smoke",
        "--timesteps",
        "4096",
        "--time-limit",
        "3",
        "--eval-entries",
        "0",
        "--hp",
        json.dumps(TINY["ppo"]),
        "--max-minutes",
        "0.0001",
        "--out",
        str(out),
        "--no-progress",
    ]
    assert cli.main(argv) == 0
    assert "wall-clock cap reached" in capsys.readouterr().out
    config = json.loads((out / "config.json").read_text())
    assert config["trained_timesteps"] < 4096
    assert (out / "model.zip").is_file()
