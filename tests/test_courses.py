"""Courses and crossings: where a course's obstacles end, the goal that crosses it, the one
definition of success, a suite file of the user's own and ``--terrain``, and the expert
crossing a CI-size course of every kind through ``bert-crawl evaluate``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import pytest

import terrains
from bert_gym import robot
from policies.crawl.gait import Phase
from policies.evaluation import courses
from policies.evaluation import evaluate as ev
from policies.evaluation.records import classify
from policies.harness import Trajectory

SHORT = 10.0  # s of simulated time: enough for the trunk to move a few mm forward


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "policies.cli", "evaluate", *args],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "MUJOCO_GL": "egl"},
    )


# --- the goal ------------------------------------------------------------------------------------
def test_rear_feet_offset_is_the_robots_half_body() -> None:
    assert courses.HALF_BODY == pytest.approx(robot.L_HS / 2) == pytest.approx(0.15)
    assert courses.TRUNK_START_X == 0.0
    assert 0.0 < courses.CROSSING_MARGIN <= 0.1


@pytest.mark.parametrize("kind", terrains.KINDS)
def test_crossing_goal_puts_the_rear_feet_past_the_course(kind: str) -> None:
    spec = {"kind": kind, "seed": 0}
    goal = courses.crossing_goal(spec)
    # the rear shoulders (trunk - L_HS / 2) end a margin past the last obstacle
    rear = courses.TRUNK_START_X + goal - robot.L_HS / 2
    assert rear == pytest.approx(terrains.course_end(spec) + courses.CROSSING_MARGIN)
    assert goal <= courses.MAX_GOAL


def test_a_specs_own_goal_overrides_the_crossing() -> None:
    assert courses.crossing_goal({"kind": "flat", "goal": 0.3}) == 0.3
    assert courses.goals([{"kind": "flat"}, {"kind": "flat", "goal": 0.3}], None) == [
        pytest.approx(0.95),
        0.3,
    ]
    assert courses.goals([{"kind": "flat"}, {"kind": "flat", "goal": 0.3}], 0.5) == [0.5, 0.5]


def test_every_suite_course_is_crossable_on_the_map() -> None:
    for name in terrains.SUITES:
        for entry in terrains.suite(name):
            assert 0.0 < courses.crossing_goal(entry) <= courses.MAX_GOAL, entry["name"]
    thesis = [courses.crossing_goal(e) for e in terrains.suite("thesis")]
    assert thesis == pytest.approx([0.95, 0.95, 0.95, 0.9, 1.0])  # 0.9-1 m of trunk travel


# --- the one definition of success --------------------------------------------------------------
def _trajectory(distance: float, **outcome: Any) -> Trajectory:
    empty = np.empty((0,))
    return Trajectory(
        time=np.array([1.0]),
        phase=np.array([outcome.pop("phase", Phase.STANCE)]),
        task=empty,
        pose_des=empty,
        task_des=empty,
        trunk_position=empty,
        joint_angles=empty,
        motor_angles=empty,
        contact_forces=empty,
        distance=distance,
        sim_time=100.0,
        **outcome,
    )


@pytest.mark.parametrize(
    ("distance", "outcome", "status"),
    [
        (0.95, {}, "success"),
        (1.2, {}, "success"),
        (0.94, {}, "timeout"),
        (0.94, {"truncated": True}, "timeout"),
        (0.95, {"terminated": True}, "fall"),  # past the goal, but fell on the way
        (0.95, {"error": 3}, "stop"),
        (0.5, {"phase": Phase.STOP}, "stop"),
        (0.95, {"terminated": True, "physics_warning": True}, "diverged"),
    ],
)
def test_classify_counts_a_crossing_only(distance: float, outcome: dict, status: str) -> None:
    got, reason = classify(_trajectory(distance, **outcome), goal=0.95)
    assert got == status
    assert reason and "\n" not in reason
    if status == "success":
        assert "crossed" in reason


# --- per-entry goals, --goal, suite files, --terrain --------------------------------------------
NEAR = {"name": "near", "kind": "flat", "seed": 0, "goal": 0.001}  # reached within SHORT s
FAR = {"name": "far", "kind": "flat", "seed": 0, "length": 0.1}  # 0.65 m: not in SHORT s


def test_each_entry_has_its_own_goal_and_goal_overrides_all(tmp_path: Path) -> None:
    summary = ev.evaluate([NEAR, FAR], time_limit=SHORT, workers=1, out=tmp_path, plots=False)
    jsonschema.validate(summary, ev.SUMMARY_SCHEMA)
    assert summary["config"]["goal"] is None and summary["config"]["suite"] == "custom"
    near, far = summary["terrains"]
    assert (near["goal"], far["goal"]) == (0.001, pytest.approx(0.65))
    assert far["course_end"] == pytest.approx(0.45)
    assert (near["successes"], far["successes"]) == (1, 0)
    episodes = {e["terrain"]: e for e in summary["episodes"]}
    assert episodes["near"]["status"] == "success" and episodes["near"]["goal"] == 0.001
    assert episodes["near"]["sim_time"] < SHORT  # stopped when crossed
    assert episodes["far"]["status"] == "timeout" and episodes["far"]["course_end"] == 0.45
    table = ev.format_table(summary)
    assert "goal [m]" in table and "crossed" in table and "0.65" in table
    every = ev.evaluate(
        [NEAR, FAR], time_limit=SHORT, goal=0.001, workers=1, out=tmp_path / "g", plots=False
    )
    assert every["config"]["goal"] == 0.001
    assert [t["successes"] for t in every["terrains"]] == [1, 1]


def test_cli_runs_a_suite_file_and_a_single_terrain(tmp_path: Path) -> None:
    path = tmp_path / "my_courses.json"
    path.write_text(json.dumps([NEAR, {"kind": "step", "height": 0.005, "goal": 0.002}]))
    proc = _cli("--suite", str(path), "--time-limit", str(SHORT), "--out", str(tmp_path / "a"))
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["config"]["suite"] == str(path)
    assert [t["name"] for t in summary["terrains"]] == ["near", "step_1"]  # default name
    assert [t["goal"] for t in summary["terrains"]] == [0.001, 0.002]
    assert summary["terrains"][1]["spec"]["seed"] == 0  # a default seed: replayable
    assert all(e["success"] for e in summary["episodes"])
    proc = _cli(
        "--terrain",
        '{"kind": "step", "height": 0.011}',
        "--time-limit",
        "2",
        "--workers",
        "1",
        "--out",
        str(tmp_path / "b"),
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / "b" / "summary.json").read_text())
    (terrain,) = summary["terrains"]
    assert terrain["name"] == "step" and terrain["goal"] == pytest.approx(0.9)
    assert terrain["course_end"] == pytest.approx(0.7)
    assert "step" in proc.stdout and "0.90" in proc.stdout


BAD_FILES = [
    ("missing", None, "cannot read it"),
    ("notjson", "[{'kind': 'flat'}]", "not JSON"),
    ("object", '{"kind": "flat"}', "must be a non-empty JSON list of specs, got a JSON object"),
    ("empty", "[]", "got an empty list"),
    ("entry", '[{"kind": "flat"}, 3]', "entry 1: must be a JSON object"),
    ("kind", '[{"name": "x", "kind": "lava"}]', "entry 0 ('x'): unknown terrain kind 'lava'"),
    ("nokind", '[{"name": "x", "seed": 1}]', "entry 0 ('x'): a terrain spec needs a 'kind'"),
    (
        "param",
        '[{"kind": "flat"}, {"name": "t", "kind": "tiles", "max_height": -0.01}]',
        r"entry 1 ('t'): tiles: max_height must be in [0, 0.25] m, got -0.01",
    ),
    ("unknown", '[{"kind": "tiles", "height": 0.01}]', "tiles: unknown parameter 'height'"),
    ("goal", '[{"kind": "flat", "goal": -1}]', "goal must be in (0, inf] m"),
    ("far", '[{"kind": "flat", "goal": 5}]', "beyond the map"),
    (
        "duplicate",
        '[{"name": "a", "kind": "flat"}, {"name": "a", "kind": "step"}]',
        "entry 1 ('a'): duplicate name 'a' (also entry 0)",
    ),
]


@pytest.mark.parametrize(("case", "text", "message"), BAD_FILES, ids=[c[0] for c in BAD_FILES])
def test_a_bad_suite_file_is_one_line_and_exit_2(
    case: str, text: str | None, message: str, tmp_path: Path
) -> None:
    path = tmp_path / f"{case}.json"
    if text is not None:
        path.write_text(text)
    proc = _cli("--suite", str(path), "--out", str(tmp_path / "out"))
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert f"suite file {path}" in lines[0] and message in lines[0], lines[0]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--terrain", '{"kind": "step"'], "--terrain: not JSON"),
        (["--terrain", "[1]"], "--terrain: must be a JSON object"),
        (["--terrain", '{"kind": "step", "height": 1}'], "step: height must be in [0, 0.25] m"),
        (["--terrain", '{"kind": "flat"}', "--suite", "smoke"], "not allowed with"),
        (["--suite", "nope"], "unknown terrain suite 'nope'"),
        (["--goal", "0"], "goal must be"),
    ],
)
def test_bad_terrain_or_goal_is_one_line_and_exit_2(
    args: list[str], message: str, tmp_path: Path
) -> None:
    proc = _cli(*args, "--out", str(tmp_path / "out"))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert "Traceback" not in proc.stderr and message in lines[-1], proc.stderr
    assert len(lines) == 1 or lines[0].startswith("usage:"), proc.stderr  # argparse's usage line


# --- the expert crosses a CI-size course of every kind, as the evaluation counts it ------------
# Realistic, short: obstacles from just past the start pad, each foot climbs on and off; the
# trunk goes 0.6-0.8 m (about 200 s at the expert's 3-4 mm/s).
CI_COURSES: list[dict[str, Any]] = [
    {"name": "ci_flat", "kind": "flat", "seed": 0, "length": 0.05},
    {"name": "ci_step", "kind": "step", "seed": 1, "height": 0.0104, "x": 0.36, "depth": 0.1},
    {
        "name": "ci_tiles",
        "kind": "tiles",
        "seed": 2,
        "min_height": 0.005,
        "max_height": 0.01,
        "length": 0.1,
    },
    {
        "name": "ci_slope",
        "kind": "slope",
        "seed": 3,
        "angle_deg": 6.0,
        "length": 0.1,
        "plateau": 0.05,
        "x": 0.36,
    },
    {
        "name": "ci_stairs",
        "kind": "stairs",
        "seed": 4,
        "rise": 0.008,
        "n_steps": 2,
        "run": 0.06,
        "landing": 0.1,
        "x": 0.36,
    },
    {"name": "ci_noise", "kind": "noise", "seed": 5, "amplitude": 0.008, "length": 0.15},
]
CI_TIME_LIMIT = 300.0  # s


@pytest.fixture(scope="module")
def ci_crossings(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, Any]]:
    """One evaluation of the expert over the CI courses (two workers); records by name."""
    out = tmp_path_factory.mktemp("ci_courses")
    summary = ev.evaluate(CI_COURSES, time_limit=CI_TIME_LIMIT, workers=2, out=out, plots=False)
    return {e["terrain"]: e for e in summary["episodes"]}


@pytest.mark.parametrize("kind", terrains.KINDS)
def test_expert_crosses_a_ci_course_of_every_kind(kind: str, ci_crossings: dict) -> None:
    entry = next(e for e in CI_COURSES if e["kind"] == kind)
    assert {e["kind"] for e in CI_COURSES} == set(terrains.KINDS)
    rec = ci_crossings[entry["name"]]
    assert rec["goal"] == pytest.approx(terrains.course_end(entry) + 0.2)
    assert rec["status"] == "success", rec["reason"]
    assert rec["distance"] >= rec["goal"] and rec["sim_time"] <= CI_TIME_LIMIT


def test_sparse_blocks_course_puts_blocks_under_both_feet_lines() -> None:
    """The crossing suite's sparse-blocks course has blocks where Bert's feet walk (y = +-9 cm,
    a 2.4 cm band) on both sides within the course, so that crossing it means stepping on them
    (its earlier seed, 302, had none there and measured a flat walk)."""
    import numpy as np

    import terrains
    from bert_gym import robot

    spec = terrains.suite_entry("crossing_sparse_blocks")
    hm = terrains.from_spec(spec)
    xs = hm.x_min + hm.resolution * np.arange(hm.heights.shape[1])
    ys = hm.y_min + hm.resolution * np.arange(hm.heights.shape[0])
    inside = (xs > 0.35) & (xs < terrains.course_end(spec))
    for y in (robot.SHOULDER_POSITIONS[0, 1], robot.SHOULDER_POSITIONS[1, 1]):
        band = hm.heights[np.abs(ys - y) < 0.012][:, inside].max(axis=0)
        assert 0.1 < (band > 0.005).mean() < 0.9
