"""RL Baselines3 Zoo trains the gait residual from ``policies/learning/zoo/ppo.yml`` unmodified
(``python -m rl_zoo3.train ... --gym-packages policies``), as docs/residual-rl.md documents."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import yaml
from stable_baselines3 import PPO

import policies  # noqa: F401  (registers BertCrawlResidual-v0)

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "policies" / "learning" / "zoo" / "ppo.yml"
ENV_ID = "BertCrawlResidual-v0"


def _hyperparameters() -> dict:
    return yaml.safe_load(CONF.read_text())[ENV_ID]


def test_the_zoo_file_builds_the_gait_residual_env() -> None:
    hp = _hyperparameters()
    env = gym.make(ENV_ID, **hp["env_kwargs"])
    assert env.action_space.shape == (4,)  # pace, margin target, stride, overlap
    env.close()


def _python_literal(value: object) -> str:
    return repr(value)  # the Zoo evaluates every --env-kwargs value as a Python expression


def test_rl_zoo_trains_the_residual_from_the_file(tmp_path: Path) -> None:
    # --env-kwargs replaces the file's env_kwargs as a whole: repeat every key, change one
    kwargs = {**_hyperparameters()["env_kwargs"], "time_limit": 1.0}
    command = [
        sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", ENV_ID,
        "--gym-packages", "policies", "--conf-file", str(CONF), "--eval-freq", "-1",
        "-f", str(tmp_path), "-n", "128", "--seed", "0", "--env-kwargs",
        *(f"{k}:{_python_literal(v)}" for k, v in kwargs.items()),
        "-params", "n_envs:1",
    ]  # fmt: skip
    env = {**os.environ, "MUJOCO_GL": "egl"}
    done = subprocess.run(command, capture_output=True, text=True, cwd=ROOT, env=env, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    run = tmp_path / "ppo" / f"{ENV_ID}_1"
    with (run / "0.monitor.csv").open() as f:
        next(f)  # the Monitor's JSON header line
        episodes = list(csv.DictReader(f))
    assert len(episodes) >= 2 and all(int(e["l"]) == 50 for e in episodes)  # 1 s at 50 Hz
    model = PPO.load(run / f"{ENV_ID}.zip", device="cpu")
    assert model.action_space.shape == (4,)
    assert model.num_timesteps == 128
