"""benchmarks/compare_learners.py on small synthetic evaluations: records made by the evaluation's
own code (``episode_record`` on trajectories, ``build_summary``, the summary schema), so the
table reads the real format."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from benchmark_loader import load_benchmark

from policies.evaluation.records import EpisodeTask, episode_record
from policies.evaluation.report import build_summary, write_json
from policies.evaluation.schema import SUMMARY_SCHEMA
from policies.harness import Trajectory
from policies.saved import PolicySpec

SPECS = [
    {"name": "heldout_step_11mm", "kind": "step", "seed": 503, "height": 0.011, "depth": 0.3},
    {"name": "heldout_slope_6deg", "kind": "slope", "seed": 505, "angle_deg": 6.0},
]


@pytest.fixture(scope="module")
def cl():
    return load_benchmark("compare_learners")


def _traj(distance, sim_time, margins, terminated=False, error=0) -> Trajectory:
    empty = np.empty((0,))
    return Trajectory(
        time=empty,
        phase=np.empty((0,), dtype=int),
        task=empty,
        pose_des=empty,
        task_des=empty,
        trunk_position=empty,
        joint_angles=empty,
        motor_angles=empty,
        contact_forces=empty,
        liftoffs=[{"margin": m} for m in margins],
        distance=distance,
        sim_time=sim_time,
        terminated=terminated,
        error=error,
        wall_time=1.0,
    )


def _evaluation(folder: Path, name: str, trajs: list[Trajectory]) -> Path:
    """An evaluation folder as ``bert-crawl evaluate`` writes it (summary.json)."""
    from policies.evaluation.courses import goals

    folder.mkdir(parents=True)
    records = []
    for i, (spec, goal, traj) in enumerate(zip(SPECS, goals(SPECS, None), trajs, strict=True)):
        task = EpisodeTask(
            terrain=spec["name"],
            terrain_index=i,
            episode=0,
            seed=i,
            env_id="BertCrawl-v0",
            env_kwargs={"terrain": spec, "time_limit": 420.0},
            policy=PolicySpec(name=name),
            goal=goal,
            keep_trajectory=False,
            video=False,
        )
        records.append(episode_record(task, traj))
    config = {
        "suite": "heldout.json",
        "policy": name,
        "env_id": "BertCrawl-v0",
        "env_kwargs": {},
        "episodes": 1,
        "seed": 0,
        "time_limit": 420.0,
        "goal": None,
        "specs": SPECS,
    }
    summary = build_summary(
        config, SPECS, records, {"backend": "serial", "workers": 1, "wall_time": 1.0}, True
    )
    jsonschema.validate(summary, SUMMARY_SCHEMA)
    write_json(folder / "summary.json", summary)
    return folder


@pytest.fixture(scope="module")
def folders(tmp_path_factory, cl):
    from policies.evaluation.courses import goals

    g_step, g_slope = goals(SPECS, None)
    root = tmp_path_factory.mktemp("cmp")
    expert = _evaluation(
        root / "expert",
        "expert",
        [
            _traj(g_step + 0.001, 100.0, [0.03, 0.025, 0.031]),  # crossed, 9 mm/s
            _traj(0.5, 420.0, [0.019, 0.028]),  # timeout
        ],
    )
    learner = _evaluation(
        root / "learner",
        "learner.zip",
        [
            _traj(-0.2, 40.0, [0.01, -0.005], terminated=True),  # backwards, then fell
            _traj(0.1, 50.0, [], error=1),  # controller stop, no lift-off
        ],
    )
    return expert, learner, g_step, g_slope


def test_row_stats_and_tables(cl, folders):
    expert, learner, g_step, g_slope = folders
    e = cl.row_stats(cl.load_summary(expert))
    assert (e["crossed"], e["courses"], e["falls"]) == (1, 2, 0)
    assert e["speed"] == pytest.approx(((g_step + 0.001) / 100.0 + 0.5 / 420.0) / 2)
    assert e["sm_min"] == pytest.approx(0.019)
    assert e["sm_median"] == pytest.approx(0.028)
    assert (e["low"], e["liftoffs"]) == (1, 5)
    assert [c["status"] for c in e["courses_detail"]] == ["success", "timeout"]

    lr = cl.row_stats(cl.load_summary(learner))
    assert (lr["crossed"], lr["falls"], lr["low"], lr["liftoffs"]) == (0, 1, 2, 2)
    assert lr["speed"] == pytest.approx((-0.2 / 40.0 + 0.1 / 50.0) / 2)
    assert lr["sm_min"] == pytest.approx(-0.005)
    assert [c["status"] for c in lr["courses_detail"]] == ["fall", "stop"]

    table = cl.markdown_table({"expert": e, "learner": lr})
    lines = table.splitlines()
    speed_e = 1e3 * e["speed"]
    crossed_e = 1e3 * (g_step + 0.001) / 100.0
    assert e["speed_crossed"] == pytest.approx(crossed_e / 1e3)
    assert lines[2] == (
        f"| expert | 1/2 | {speed_e:.2f} | {crossed_e:.2f} | 1.90 | 2.80 | 1 / 5 | 0 |"
    )
    assert lines[3].startswith("| learner | 0/2 | -1.50 (")
    assert lines[3].endswith("| - | -0.50 | 0.25 | 2 / 2 | 1 |")

    courses = cl.course_table({"expert": e, "learner": lr}).splitlines()
    assert courses[0] == "| policy | step_11mm | slope_6deg |"
    assert courses[2] == f"| expert | ✓ 100 s | timeout 0.50/{g_slope:.2f} m, 420 s |"
    assert courses[3] == (
        f"| learner | fall -0.20/{g_step:.2f} m, 40 s | stop (HEIGHT_LIMITS) 0.10/{g_slope:.2f} m |"
    )


def test_main_prints_and_draws(cl, folders, tmp_path, capsys):
    expert, learner, *_ = folders
    run = tmp_path / "run"
    run.mkdir()
    (run / "monitor.csv").write_text(
        '#{"t_start": 0, "env_id": "None"}\nr,l,t,distance\n'
        + "".join(f"{i},6000,{i},{0.1 * i}\n" for i in range(8))
    )
    dag = tmp_path / "dagger"
    dag.mkdir()
    (dag / "dagger.json").write_text(
        json.dumps(
            [
                {
                    "iteration": i,
                    "beta": 0.5**i,
                    "distance": 0.3 - 0.1 * i,
                    "falls": i % 2,
                    "learner_share": 0.1,
                }
                for i in range(3)
            ]
        )
    )
    fig = tmp_path / "fig.png"
    out_json = tmp_path / "rows.json"
    assert (
        cl.main(
            [
                "--row",
                f"expert={expert}",
                "--row",
                f"learner={learner}",
                "--curve",
                f"scratch={run}",
                "--gait-curve",
                f"gait={run}",
                "--dagger",
                f"4 x 4={dag}",
                "--figure",
                str(fig),
                "--json",
                str(out_json),
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "| expert | 1/2 |" in text and "| learner | 0/2 |" in text
    assert fig.stat().st_size > 10_000
    assert json.loads(out_json.read_text())["learner"]["falls"] == 1


def test_stack_history(cl):
    obs = np.arange(6, dtype=np.float32).reshape(3, 2)  # frames [0 1], [2 3], [4 5]
    stacked = cl.stack_history(obs, 3)
    np.testing.assert_array_equal(stacked[0], [0, 1, 0, 1, 0, 1])
    np.testing.assert_array_equal(stacked[2], [4, 5, 2, 3, 0, 1])


def test_stack_history_matches_the_wrapper(cl):
    """BC's stacked demonstrations equal what ObservationHistory feeds the policy."""
    import gymnasium as gym

    from bert_gym.wrappers import ObservationHistory

    class Counter(gym.Env):
        observation_space = gym.spaces.Box(-100, 100, (2,), np.float32)
        action_space = gym.spaces.Box(-1, 1, (1,), np.float32)

        def reset(self, *, seed=None, options=None):
            self.t = 0
            return np.array([0, 0.5], np.float32), {}

        def step(self, action):
            self.t += 1
            return np.array([self.t, self.t + 0.5], np.float32), 0.0, False, False, {}

    env = ObservationHistory(Counter(), 3)
    seen = [env.reset()[0]] + [env.step(np.zeros(1))[0] for _ in range(4)]
    frames = np.array([[t, t + 0.5] for t in range(5)], np.float32)
    np.testing.assert_array_equal(cl.stack_history(frames, 3), np.array(seen))
