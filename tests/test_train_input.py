"""``bert-crawl train`` loses nothing and takes nothing silently (issue 24, items 3 and 7): Ctrl-C
saves the model, checkpoints come every few minutes, one folder holds one run, and every option,
``--hp`` setting and ``--gait-init`` entry is checked before a file is written. The residual env
refuses what the base env refuses."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from policies import cli, saved
from policies.usage import EXIT_USAGE

ROOT = Path(__file__).resolve().parent.parent
TINY = {"n_steps": 64, "batch_size": 64, "n_epochs": 1, "net_arch": [8]}


def _argv(out: Path, *extra: str, steps: int = 128) -> list[str]:
    return [
        "train", "--algo", "ppo", "--suite", "smoke", "--timesteps", str(steps),
        "--time-limit", "3", "--eval-entries", "0", "--hp", json.dumps(TINY),
        "--no-progress", "--out", str(out), *extra,
    ]  # fmt: skip


def _one_line(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    try:
        code = cli.main(argv)
    except SystemExit as exit_:  # argparse's own errors
        code = exit_.code
    err = capsys.readouterr().err
    assert code == EXIT_USAGE, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    return err.strip()


# --- 3: Ctrl-C lost the model; a reused --out mixed two runs -------------------------------------
def test_ctrl_c_saves_the_model_and_says_where(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "policies.cli", *_argv(out, steps=10**6)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT), "PYTHONUNBUFFERED": "1"},
    )
    try:
        for line in proc.stdout:  # SB3's logger prints a table after each rollout
            if "total_timesteps" in line:
                break
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and f"saved {out / 'model.zip'}" in err
    model, sidecar = saved.load_model(out / "model.zip")
    assert sidecar["env_id"] == "BertCrawlResidual-v0" and model.num_timesteps >= 64
    assert json.loads((out / "config.json").read_text())["interrupted"] is True


def test_checkpoints_come_every_few_minutes_too(tmp_path: Path) -> None:
    argv = _argv(tmp_path / "run", "--checkpoint-minutes", "1e-6", "--checkpoint-every", "10000")
    assert cli.main(argv) == 0
    assert sorted((tmp_path / "run" / "checkpoints").glob("step_*.zip"))


def test_a_used_out_is_refused_and_overwrite_keeps_what_train_did_not_write(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / "model.zip").write_bytes(b"an earlier run's model")
    (out / "notes.txt").write_text("mine")
    line = _one_line(_argv(out), capsys)
    assert "holds files" in line and "--overwrite" in line
    assert (out / "model.zip").read_bytes() == b"an earlier run's model"
    assert sorted(p.name for p in out.iterdir()) == ["model.zip", "notes.txt"]
    assert cli.main([*_argv(out), "--overwrite"]) == 0
    assert (out / "notes.txt").read_text() == "mine"
    assert saved.load_model(out / "model.zip")[0].num_timesteps >= 128


# --- 7: options, --hp and --gait-init unchecked --------------------------------------------------
@pytest.mark.parametrize(
    "hp",
    [
        '{"n_steps": "64"}',
        '{"learning_rate": NaN}',
        '{"gamma": 2}',
        '{"net_arch": [0]}',
        '{"batch_size": 1.5}',
        '{"n_epochs": true}',
        '{"log_std_init": Infinity}',
    ],
)
def test_bad_hp_values_are_one_line_before_anything_is_written(
    hp: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = _argv(tmp_path / "run")
    argv[argv.index("--hp") + 1] = hp
    assert "--hp" in _one_line(argv, capsys)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--seed", "-1"], "--seed must be"),
        (["--time-limit", "inf"], "--time-limit must be"),
        (["--time-limit", "2e6"], "--time-limit must be"),
        (["--eval-entries", "-5"], "--eval-entries must be"),
        (["--checkpoint-minutes", "0"], "--checkpoint-minutes must be"),
        (["--gait", "with", "--gait-init", '"0000"'], "--gait-init must be"),
        (["--gait", "with", "--gait-init", '{"a": 1}'], "--gait-init must be"),
        (["--gait", "with", "--gait-init", "[true, false, true]"], "--gait-init must be"),
        (["--gait", "with", "--gait-init", "[0, 0, NaN]"], "--gait-init must be"),
    ],
)
def test_bad_options_are_one_line(
    extra: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert message in _one_line(_argv(tmp_path / "run", *extra), capsys)
    assert not (tmp_path / "run").exists()


def test_an_out_that_cannot_be_a_folder_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "file").write_text("")
    assert "cannot create it" in _one_line(_argv(tmp_path / "file" / "run"), capsys)
    assert "is a file" in _one_line(_argv(tmp_path / "file"), capsys)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_an_unwritable_out_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "ro").mkdir(mode=0o500)
    assert "not writable" in _one_line(_argv(tmp_path / "ro"), capsys)


# --- 7: the residual env took bools and complex numbers ------------------------------------------
@pytest.fixture(scope="module")
def residual_env():
    import policies  # noqa: F401  (registers BertCrawlResidual-v0)

    env = gym.make("BertCrawlResidual-v0", terrain={"kind": "flat"}, time_limit=1.0)
    env.reset(seed=0)
    yield env
    env.close()


@pytest.mark.parametrize("dtype", [bool, complex])
def test_the_residual_env_refuses_bool_and_complex_actions(residual_env, dtype) -> None:
    with pytest.raises(ValueError, match="real numbers"):
        residual_env.step(np.zeros(8, dtype=dtype))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"residual_scale": True},
        {"residual_scale": [True] * 8},
        {"terrain_suite": "smoke", "max_difficulty": True},
    ],
)
def test_the_residual_env_refuses_true_for_a_number(kwargs) -> None:
    import policies  # noqa: F401

    with pytest.raises(ValueError, match=r"residual_scale|max_difficulty"):
        gym.make("BertCrawlResidual-v0", time_limit=1.0, **kwargs)


def test_true_is_not_terrain_index_1() -> None:
    import policies  # noqa: F401

    env = gym.make("BertCrawlResidual-v0", terrain_suite="smoke", time_limit=1.0)
    with pytest.raises(ValueError, match="terrain_index"):
        env.reset(seed=0, options={"terrain_index": True})
    env.close()
