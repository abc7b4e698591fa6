"""``bert-crawl robustness``: which value every cell gives the env, bad input refused before any
episode, and a small sweep end to end (JSON, table, plot, --resume)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from bert_gym import robot
from policies.evaluation import robustness as rb
from policies.evaluation.evaluate import evaluate
from policies.usage import UsageError

ROOT = Path(__file__).resolve().parents[1]
TINY = [{"name": "flat_short", "kind": "flat", "length": 0.05, "seed": 0}]


def test_a_scale_multiplies_the_nominal_of_the_robot_in_force() -> None:
    params = rb.sweepable()
    kwargs, value = rb.cell_env_kwargs(params["friction"], 0.5, {})
    assert kwargs == {"robot": {"friction": 0.15}} and value == pytest.approx(0.15)
    kwargs, value = rb.cell_env_kwargs(params["spring_stiffness"], 1.2, {"robot": "hardware_2023"})
    hardware = robot.resolve("hardware_2023")
    assert value == pytest.approx(1.2 * hardware.spring_stiffness)
    built = robot.resolve(kwargs["robot"])  # the preset's other fields are kept
    assert built.trunk_mass == hardware.trunk_mass != robot.THESIS.trunk_mass
    assert built.spring_stiffness == pytest.approx(1.2 * hardware.spring_stiffness)


def test_a_zero_nominal_scales_its_reference() -> None:
    params = rb.sweepable()
    assert rb.cell_env_kwargs(params["joint_friction"], 1.0, {})[1] == pytest.approx(0.02)
    assert rb.cell_env_kwargs(params["joint_friction"], 0.0, {}) == ({}, 0.0)  # the nominal
    assert rb.cell_env_kwargs(params["friction"], 1.0, {}) == ({}, 0.3)  # no robot argument
    kwargs, value = rb.cell_env_kwargs(params["encoder_noise"], 1.0, {"seed_unused": 1})
    assert value == pytest.approx(math.radians(0.5)) and kwargs["encoder_noise"] == value
    assert rb.cell_env_kwargs(params["action_delay"], 1.3, {})[1] == 1  # whole steps
    assert rb.cell_env_kwargs(params["action_delay"], 2.0, {})[1] == 2


def test_geometry_vectors_and_names_outside_the_robot_are_not_sweepable() -> None:
    params = rb.sweepable()
    assert "com_offset" not in params and "knee" not in params  # a vector, a choice
    assert {"spring_stiffness", "trunk_mass", "friction", "servo_kp", "joint_friction"} <= set(
        params
    )


@pytest.mark.parametrize(
    ("params", "scales", "message"),
    [
        (["spring_stifness"], [1.0], "unknown parameter"),
        ([], [1.0], "at least one parameter"),
        (["friction"], [], "at least one scale"),
        (["friction"], [-1.0], "finite number >= 0"),
        (["friction"], [float("nan")], "finite number >= 0"),
        (["friction"], [1.0, 1.0], "repeated"),
        (["trunk_mass"], [100.0], "trunk_mass at scale 100"),  # 220 kg: outside its range
    ],
)
def test_bad_input_is_refused_before_any_episode(
    params: list[str], scales: list[float], message: str, tmp_path: Path
) -> None:
    with pytest.raises(UsageError, match=message):
        rb.robustness(TINY, params, scales, out=tmp_path / "r", workers=1, time_limit=1.0)
    assert not (tmp_path / "r").exists()


def test_env_kwargs_reach_every_episode_and_per_episode_ones_are_refused(tmp_path: Path) -> None:
    summary = evaluate(
        TINY, out=tmp_path / "e", workers=1, time_limit=0.5, env_kwargs={"robot": {"friction": 0.2}}
    )
    assert summary["config"]["env_kwargs"] == {"robot": {"friction": 0.2}}
    assert summary["episodes"][0]["env_kwargs"]["robot"] == {"friction": 0.2}
    with pytest.raises(UsageError, match="set per episode"):
        evaluate(
            TINY, out=tmp_path / "f", workers=1, time_limit=0.5, env_kwargs={"terrain": "flat"}
        )


def test_a_small_sweep_end_to_end_and_resumed(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    command = [
        sys.executable, "-m", "policies.cli", "robustness", "--suite", "smoke",
        "--params", "friction,joint_friction", "--scales", "0.5,1", "--time-limit", "1",
        "--workers", "1", "--no-progress", "--out", str(out),
    ]  # fmt: skip
    done = subprocess.run(command, capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert done.returncode == 0, done.stderr
    document = json.loads((out / "robustness.json").read_text())
    assert document["complete"] and len(document["rows"]) == 4
    assert sorted(p.name for p in (out / "runs").iterdir()) == [
        "friction@0.5", "friction@1", "joint_friction@0.5", "joint_friction@1",
    ]  # fmt: skip
    row = document["rows"][0]
    assert set(row) == {
        "param", "scale", "value", "unit", "crossed", "episodes", "speed", "sm_min", "falls",
        "stops", "errors",
    }  # fmt: skip
    assert (row["param"], row["scale"], row["value"], row["episodes"]) == ("friction", 0.5, 0.15, 2)
    cell = json.loads((out / "runs" / "friction@0.5" / "summary.json").read_text())
    assert all(e["env_kwargs"]["robot"] == {"friction": 0.15} for e in cell["episodes"])
    assert (out / "robustness.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| friction | 0.5 | 0.15 | 0/2 |" in (out / "robustness.md").read_text()
    walls = [e["wall_time"] for e in cell["episodes"]]
    again = subprocess.run([*command, "--resume"], capture_output=True, text=True, cwd=ROOT)
    assert again.returncode == 0, again.stderr
    cell = json.loads((out / "runs" / "friction@0.5" / "summary.json").read_text())
    assert [e["wall_time"] for e in cell["episodes"]] == walls  # kept, not run again
