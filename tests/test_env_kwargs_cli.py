"""``--env-kwargs JSON`` on ``bert-crawl evaluate`` and ``train``: the arguments reach every env
(and the sidecar); bad JSON and the per-episode arguments are refused with exit 2."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _cli(*args: str) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "policies.cli", *args]
    return subprocess.run(command, capture_output=True, text=True, cwd=ROOT, timeout=600)


def test_train_saves_the_env_kwargs_in_the_sidecar(tmp_path: Path) -> None:
    done = _cli(
        "train", "--gait", "only", "--suite", "smoke", "--timesteps", "16", "--time-limit", "5",
        "--hp", '{"n_steps": 16, "batch_size": 16, "n_epochs": 1}', "--eval-entries", "0",
        "--no-progress", "--env-kwargs", '{"robot": {"friction": 0.5}}', "--out", str(tmp_path),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    sidecar = json.loads((tmp_path / "model.json").read_text())
    assert sidecar["env_kwargs"]["robot"] == {"friction": 0.5}


def test_evaluate_passes_them_to_every_episode(tmp_path: Path) -> None:
    terrain = '{"kind": "flat", "length": 0.05}'
    done = _cli(
        "evaluate", "--terrain", terrain, "--time-limit", "0.5", "--workers", "1",
        "--env-kwargs", '{"robot": "hardware_2023", "encoder_noise": 0.001}',
        "--out", str(tmp_path),
    )  # fmt: skip
    assert done.returncode in (0, 1), done.stderr  # 1: ran, did not cross in 0.5 s
    summary = json.loads((tmp_path / "summary.json").read_text())
    kwargs = summary["episodes"][0]["env_kwargs"]
    assert kwargs["robot"] == "hardware_2023" and kwargs["encoder_noise"] == 0.001


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("{not json", "not JSON"),
        ("[1, 2]", "JSON object"),
        ('{"time_limit": 3}', "set per episode"),
    ],
)
@pytest.mark.parametrize("command", ["evaluate", "train"])
def test_bad_env_kwargs_exit_2(command: str, value: str, message: str, tmp_path: Path) -> None:
    extra = "--no-progress" if command == "train" else "--workers=1"
    done = _cli(command, "--env-kwargs", value, "--out", str(tmp_path / "o"), extra)
    assert done.returncode == 2 and message in done.stderr, done.stderr
    assert "Traceback" not in done.stderr


def test_collect_stores_them_with_the_dataset(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import minari

    done = _cli(
        "collect", "--suite", "smoke", "--episodes", "1", "--tier", "medium", "--time-limit",
        "1", "--no-progress", "--env-kwargs", '{"robot": {"friction": 0.5}}',
        "--out", str(tmp_path), "--dataset-id", "bert/kwargs-test-v0",
    )  # fmt: skip
    assert done.returncode in (0, 1), done.stderr  # 1: it did not cross in 1 s
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    dataset = minari.load_dataset("bert/kwargs-test-v0")
    assert dataset.storage.metadata["bert_gym"]["env_kwargs"]["robot"] == {"friction": 0.5}
    env = dataset.recover_environment()
    _, info = env.reset(seed=0)
    assert info["robot"]["friction"] == 0.5
    env.close()


def test_collect_refuses_its_own_arguments(tmp_path: Path) -> None:
    done = _cli(
        "collect", "--env-kwargs", '{"terminate_on_success": false}', "--out", str(tmp_path)
    )
    assert done.returncode == 2 and "collector's own" in done.stderr, done.stderr
