"""Odd input to ``bert-crawl evaluate`` is one line and exit 2 before any episode (issue 24, items
6, 7, 8, 10): a model that does not fit its env, a sidecar the env refuses, a goal off the map,
unreadable or endless suite files; a run whose every episode failed does not exit 0; and the
summary stays cheap as a run grows (item 9)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest

import bert_gym  # noqa: F401  (registers BertCrawl-v0)
from policies.cli import build_parser
from policies.evaluation import episodes
from policies.evaluation import evaluate as ev
from policies.evaluation.report import build_summary
from policies.evaluation.running import RunningSummary
from policies.usage import EXIT_USAGE

SUITE = "smoke"
ROOT = Path(__file__).resolve().parent.parent
ENV = {**os.environ, "MUJOCO_GL": "egl", "PYTHONPATH": str(ROOT)}


def _cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "policies.cli", "evaluate", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=ENV,
    )


def _one_line(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode == EXIT_USAGE, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    return lines[0]


def _model(tmp_path: Path, env_id: str, sidecar: dict, algo: str = "ppo") -> str:
    """An untrained SB3 model of ``env_id`` with ``sidecar`` beside it."""
    from stable_baselines3 import PPO, SAC

    env = gym.make(env_id)
    model = {"ppo": PPO, "sac": SAC}[algo]("MlpPolicy", env, seed=0, device="cpu")
    env.close()
    path = tmp_path / f"{algo}_{env_id}.zip"
    model.save(path)
    path.with_suffix(".json").write_text(json.dumps(sidecar))
    return str(path)


# --- 6: mismatched models exited 0 ------------------------------------------------------------
def test_a_model_of_another_env_is_refused_before_any_episode(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")
    policy = _model(tmp_path, "Pendulum-v1", {"algo": "ppo", "env_id": "BertCrawl-v0"})
    line = _one_line(_cli("--suite", SUITE, "--policy", policy, "--out", str(tmp_path / "o")))
    assert "does not fit BertCrawl-v0" in line and "observation_space" in line
    assert not (tmp_path / "o" / "episodes.jsonl").exists()


@pytest.mark.parametrize(
    ("sidecar", "message"),
    [
        ({"env_kwargs": {"bogus": 1}}, "bogus"),
        ({"env_id": "Pendulum-v1"}, "cannot make Pendulum-v1"),
    ],
)
def test_a_sidecar_the_env_refuses_is_one_line(tmp_path: Path, sidecar: dict, message: str) -> None:
    pytest.importorskip("stable_baselines3")
    policy = _model(tmp_path, "BertCrawl-v0", {"algo": "ppo", "env_id": "BertCrawl-v0", **sidecar})
    line = _one_line(_cli("--suite", SUITE, "--policy", policy, "--out", str(tmp_path / "o")))
    assert message in line


def test_a_time_limit_the_env_refuses_is_one_line(tmp_path: Path) -> None:
    line = _one_line(_cli("--suite", SUITE, "--time-limit", "2e6", "--out", str(tmp_path / "o")))
    assert "time_limit" in line
    assert not (tmp_path / "o").exists()


def test_sac_sidecar_on_a_ppo_zip_says_so(tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")
    policy = _model(tmp_path, "BertCrawl-v0", {"algo": "sac", "env_id": "BertCrawl-v0"})
    line = _one_line(_cli("--suite", SUITE, "--policy", policy, "--out", str(tmp_path / "o")))
    assert "as 'sac'" in line and "another algorithm" in line


def test_a_run_whose_every_episode_failed_exits_non_zero(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def broken(*args, **kwargs):
        raise RuntimeError("no env today")

    monkeypatch.setattr(episodes, "make_env", broken)  # every episode an ``error`` record
    args = build_parser("evaluate").parse_args(
        ["evaluate", "--suite", SUITE, "--time-limit", "1", "--workers", "1"]
        + ["--out", str(tmp_path / "o")]
    )
    assert ev.run(args) == ev.EXIT_FAILED
    assert "every episode failed" in capsys.readouterr().err


# --- 7, 10: options named as typed, a goal on the map --------------------------------------------
@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--seed", "-1"], "--seed must be"),
        (["--episodes", "0"], "--episodes must be"),
        (["--workers", "0"], "--workers must be"),
        (["--goal", "5"], "--goal must be at most 2.8"),
    ],
)
def test_option_errors_name_the_option(tmp_path: Path, args: list[str], message: str) -> None:
    line = _one_line(_cli("--suite", SUITE, *args, "--out", str(tmp_path / "o")))
    assert message in line


# --- 8: tracebacks and hangs on odd input ---------------------------------------------------------
def test_a_suite_file_that_is_not_utf8_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / "latin1.json"
    path.write_bytes('[{"name": "caf\xe9", "kind": "flat"}]'.encode("latin-1"))
    assert "not UTF-8" in _one_line(_cli("--suite", str(path), "--out", str(tmp_path / "o")))


@pytest.mark.parametrize("where", ["--suite", "--terrain"])
def test_deeply_nested_json_is_one_line(tmp_path: Path, where: str) -> None:
    text = "[" * 50_000 + "]" * 50_000  # under the 128 kB of one argument
    if where == "--suite":
        (tmp_path / "deep.json").write_text(text)
        text = str(tmp_path / "deep.json")
    assert "nested too deeply" in _one_line(_cli(where, text, "--out", str(tmp_path / "o")))


def test_a_fifo_as_suite_is_refused_rather_than_read(tmp_path: Path) -> None:
    fifo = tmp_path / "suite.json"
    os.mkfifo(fifo)
    line = _one_line(_cli("--suite", str(fifo), "--out", str(tmp_path / "o"), timeout=60))
    assert "not a regular file" in line


def test_a_huge_episode_count_is_refused_at_once(tmp_path: Path) -> None:
    line = _one_line(_cli("--suite", SUITE, "--episodes", "100000000", timeout=60))
    assert "at most 100000" in line


# --- 9: the summary was rebuilt in full after every episode ---------------------------------------
def _record(ti: int, ep: int, name: str) -> dict:
    rec = episodes.failed_record(_task(ti, ep, name), "timeout", "synthetic")
    rec.update(distance=0.1 * ep, sim_time=1.0, speed=0.1, margins=[0.02, 0.03], sm_min=0.02)
    rec.update(sm_median=0.025, spring_deflection_mean=0.01, wall_time=0.5, real_time_factor=2.0)
    return rec


def _task(ti: int, ep: int, name: str):
    from policies.evaluation.records import EpisodeTask
    from policies.saved import PolicySpec

    kwargs = {"terrain": {"kind": "flat"}, "time_limit": 1.0}
    return EpisodeTask(
        name, ti, ep, ep, "BertCrawl-v0", kwargs, PolicySpec("expert"), 0.65, False, False
    )


def test_running_summary_is_the_full_summary(tmp_path: Path) -> None:
    import terrains

    specs = terrains.suite(SUITE)
    config = {"goal": None, "episodes": 3}
    records = [_record(ti, ep, s["name"]) for ep in range(3) for ti, s in enumerate(specs)]
    execution = {"backend": "serial", "workers": 1, "wall_time": 1.0}
    running = RunningSummary(config, specs, records[:2])
    for rec in records[2:]:
        running.add(rec)
    expected = build_summary(config, specs, records, execution, complete=True)
    assert running.document(execution, complete=True) == expected
    running.write(tmp_path / "summary.json", execution, complete=True)
    assert json.loads((tmp_path / "summary.json").read_text()) == expected
    assert not running.write_interim(tmp_path / "summary.json", execution)  # just written
