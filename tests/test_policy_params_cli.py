"""``--param KEY=VALUE`` on ``bert-crawl evaluate`` and ``robustness``: the expert's
``CrawlPolicy`` keywords, ``robot=env`` telling it the env's robot (issue 22, item 1)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from bert_gym.robot import THESIS, resolve
from policies.saved import PolicySpec, expert_params, load_policy, parse_policy_params
from policies.usage import UsageError

ROOT = Path(__file__).resolve().parents[1]
TERRAIN = '{"kind": "flat", "length": 0.05}'


def _cli(*args: str) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "policies.cli", *args]
    return subprocess.run(command, capture_output=True, text=True, cwd=ROOT, timeout=600)


def test_values_are_json_where_they_are_json_else_strings() -> None:
    params = parse_policy_params(
        ["sm_threshold=0.035", "robot=hardware_2023", 'robot2={"knee": "outside"}', "x=true"]
    )
    assert params == {
        "sm_threshold": 0.035,
        "robot": "hardware_2023",
        "robot2": {"knee": "outside"},
        "x": True,
    }
    with pytest.raises(UsageError, match="KEY=VALUE"):
        parse_policy_params(["sm_threshold"])


def test_robot_env_is_the_env_s_robot_and_the_expert_is_made_with_it() -> None:
    expert = PolicySpec("expert")
    told = expert_params(expert, {"robot": "env"}, {"robot": {"knee": "outside"}})
    assert told == {"robot": {"knee": "outside"}}
    assert load_policy(PolicySpec("expert", params=told)).robot == resolve({"knee": "outside"})
    assert expert_params(expert, {"robot": "env"}, {}) == {"robot": "thesis"}
    assert load_policy(PolicySpec("expert")).robot is THESIS  # the default: nothing told
    with pytest.raises(UsageError, match="unknown CrawlPolicy parameter"):
        expert_params(expert, {"sm_treshold": 0.03}, {})
    with pytest.raises(UsageError, match="robot"):
        expert_params(expert, {"robot": {"knee": "sideways"}}, {})
    with pytest.raises(UsageError, match="takes none"):
        expert_params(PolicySpec("model.zip", algo="ppo"), {"robot": "env"}, {})


def test_evaluate_tells_the_expert_and_records_it(tmp_path: Path) -> None:
    done = _cli(
        "evaluate", "--terrain", TERRAIN, "--time-limit", "0.5", "--workers", "1",
        "--env-kwargs", '{"robot": "hardware_2023"}', "--param", "robot=env",
        "--param", "sm_threshold=0.029", "--out", str(tmp_path),
    )  # fmt: skip
    assert done.returncode in (0, 1), done.stderr  # 1: ran, did not cross in 0.5 s
    told = {"robot": "hardware_2023", "sm_threshold": 0.029}
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["config"]["policy_params"] == told
    (record,) = summary["episodes"]
    assert record["policy_params"] == told and record["status"] == "timeout"  # 0.5 s: ran
    run = json.loads((tmp_path / "run.json").read_text())
    assert run["policy_params"] == told  # --resume holds a run to it


def test_evaluate_without_param_records_no_policy_params(tmp_path: Path) -> None:
    done = _cli(
        "evaluate", "--terrain", TERRAIN, "--time-limit", "0.5", "--workers", "1",
        "--out", str(tmp_path),
    )  # fmt: skip
    assert done.returncode in (0, 1), done.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert "policy_params" not in summary["config"]
    assert "policy_params" not in summary["episodes"][0]


def test_a_bad_param_is_one_line_and_exit_2(tmp_path: Path) -> None:
    done = _cli(
        "evaluate", "--terrain", TERRAIN, "--time-limit", "0.5", "--param", "robot=nosuch",
        "--out", str(tmp_path),
    )  # fmt: skip
    assert done.returncode == 2
    assert "robot must be one of the presets" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_robustness_tells_each_cell_its_robot(tmp_path: Path) -> None:
    suite = tmp_path / "suite.json"
    suite.write_text(json.dumps([{"name": "flat", "kind": "flat", "length": 0.05}]))
    done = _cli(
        "robustness", "--suite", str(suite), "--params", "spring_stiffness", "--scales",
        "1.3", "--time-limit", "0.5", "--workers", "1", "--no-progress", "--param",
        "robot=env", "--out", str(tmp_path / "sweep"),
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    document = json.loads((tmp_path / "sweep" / "robustness.json").read_text())
    assert document["config"]["policy_params"] == {"robot": "env"}
    (cell,) = (tmp_path / "sweep" / "runs").iterdir()
    run = json.loads((cell / "run.json").read_text())
    assert run["policy_params"] == {"robot": run["env_kwargs"]["robot"]}
    assert resolve(run["policy_params"]["robot"]).spring_stiffness == pytest.approx(1.3 * 1.75)
