"""``bert-crawl evaluate``: outputs, schema, replay, parallel/Ray backends, failures, resume and
bad input. Small on purpose: the two-terrain ``smoke`` suite, 10 s episodes, 1 episode each."""

from __future__ import annotations

import functools
import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Any

import faults
import jsonschema
import pytest

from policies.evaluation import evaluate as ev
from policies.evaluation.episodes import run_task

TIME_LIMIT = 10.0  # s of simulated time per test episode
SUITE = "smoke"  # two terrains: flat and 5 mm tiles
N_TERRAINS = 2


def _cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "policies.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
        env={**os.environ, "MUJOCO_GL": "egl"},
    )


def _strip(summary: dict[str, Any]) -> dict[str, Any]:
    """The summary without what depends on the machine (wall times) or on the backend."""

    def clean(obj: Any) -> Any:
        if isinstance(obj, dict):
            return {
                k: clean(v)
                for k, v in obj.items()
                if k not in ev.WALL_TIME_FIELDS and k != "execution"
            }
        if isinstance(obj, list):
            return [clean(v) for v in obj]
        return obj

    return clean(summary)


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One serial CLI run over the smoke suite; its output folder."""
    out = tmp_path_factory.mktemp("eval_cli")
    proc = _cli(
        "evaluate",
        "--suite",
        SUITE,
        "--time-limit",
        str(TIME_LIMIT),
        "--workers",
        "1",
        "--out",
        str(out),
    )
    assert proc.returncode in (0, 1), proc.stderr
    assert "Traceback" not in proc.stderr
    assert "smoke_flat" in proc.stdout and "SM min [mm]" in proc.stdout
    return out


def test_cli_writes_valid_summary_report_and_plots(cli_run: Path) -> None:
    summary = json.loads((cli_run / "summary.json").read_text())
    jsonschema.validate(summary, ev.SUMMARY_SCHEMA)
    assert summary["complete"]
    assert [t["name"] for t in summary["terrains"]] == ["smoke_flat", "smoke_tiles"]
    assert len(summary["episodes"]) == N_TERRAINS
    for rec in summary["episodes"]:
        assert rec["env_id"] == "BertCrawl-v0"
        assert rec["env_kwargs"]["time_limit"] == TIME_LIMIT
        assert rec["status"] in ev.STATUSES
        assert rec["distance"] > 0.0 and rec["liftoffs"] >= 1
    report = (cli_run / "report.md").read_text()
    assert "| terrain |" in report and "smoke_tiles" in report
    images = [line.split("](")[1].rstrip(")") for line in report.splitlines() if "![" in line]
    assert len(images) == 3 * N_TERRAINS + 1
    for image in images:
        png = cli_run / image
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    lines = (cli_run / ev.EPISODES_FILE).read_text().splitlines()
    assert len(lines) == N_TERRAINS


def test_replay_reproduces_distance_exactly(cli_run: Path) -> None:
    summary = json.loads((cli_run / "summary.json").read_text())
    rec = summary["episodes"][1]
    traj = ev.replay(rec)
    assert traj.distance == rec["distance"]
    assert [lo["margin"] for lo in traj.liftoffs] == rec["margins"]


def test_workers_and_ray_give_the_serial_summary(cli_run: Path, tmp_path: Path) -> None:
    serial = _strip(json.loads((cli_run / "summary.json").read_text()))
    parallel = ev.evaluate(SUITE, time_limit=TIME_LIMIT, workers=2, out=tmp_path / "p", plots=False)
    assert parallel["execution"]["backend"] == "processes"
    assert _strip(parallel) == serial
    try:
        import ray
    except ImportError:
        pytest.skip("ray is not installed (optional extra bert-gym[ray])")
    try:
        remote = ev.evaluate(
            SUITE,
            time_limit=TIME_LIMIT,
            workers=2,
            ray_address="local",
            out=tmp_path / "r",
            plots=False,
        )
    except Exception as err:  # pragma: no cover - depends on the machine
        if "ray" in type(err).__module__:
            pytest.skip(f"a local Ray instance cannot start here: {err}")
        raise
    assert remote["execution"]["backend"] == "ray"
    assert _strip(remote) == serial
    import ray

    ray.cloudpickle.register_pickle_by_value(faults)  # Ray's workers cannot import tests/
    crashed = ev.evaluate(
        SUITE,
        time_limit=2.0,
        workers=2,
        ray_address="local",
        out=tmp_path / "rc",
        plots=False,
        runner=functools.partial(faults.faulty, crash="1:0", parent=os.getpid()),
    )
    assert [e["status"] for e in crashed["episodes"]][1] == "crashed"
    assert crashed["complete"] and crashed["episodes"][0]["status"] in ("success", "timeout")


def test_killed_worker_and_diverging_episode_are_reported(tmp_path: Path) -> None:
    summary = ev.evaluate(
        SUITE,
        episodes=2,
        time_limit=3.0,
        workers=2,
        out=tmp_path,
        plots=False,
        runner=functools.partial(faults.faulty, crash="1:0", diverge="0:1", parent=os.getpid()),
    )
    jsonschema.validate(summary, ev.SUMMARY_SCHEMA)
    assert summary["complete"]
    status = {(e["terrain_index"], e["episode"]): e for e in summary["episodes"]}
    assert status[1, 0]["status"] == "crashed"
    assert "exit code 1" in status[1, 0]["reason"]
    assert status[0, 1]["status"] == "diverged" and status[0, 1]["physics_warning"]
    for key in ((0, 0), (1, 1)):  # the others ran normally
        assert status[key]["status"] in ("success", "timeout")
    assert [t["failures"] for t in summary["terrains"]] == [1, 1]
    assert len((tmp_path / ev.EPISODES_FILE).read_text().splitlines()) == 4


def test_resume_finishes_without_redoing_episodes(cli_run: Path, tmp_path: Path) -> None:
    partial = ev.evaluate(
        SUITE, time_limit=TIME_LIMIT, workers=1, out=tmp_path, plots=False, max_episodes=1
    )
    assert not partial["complete"] and len(partial["episodes"]) == 1
    with open(tmp_path / ev.EPISODES_FILE, "a") as f:
        f.write('{"terrain": "smoke_tiles", "cut sho')  # a line torn by the interruption
    calls = []

    def counting(task: Any) -> Any:
        calls.append(task.key)
        return run_task(task)

    done = ev.evaluate(
        SUITE, time_limit=TIME_LIMIT, workers=1, out=tmp_path, resume=True, runner=counting
    )
    assert len(calls) == N_TERRAINS - 1
    assert done["complete"]
    serial = json.loads((cli_run / "summary.json").read_text())
    assert _strip(done) == _strip(serial)
    with pytest.raises(ev.EvaluationError, match="other settings"):
        ev.evaluate(SUITE, time_limit=5.0, out=tmp_path, resume=True)


def test_saved_sb3_policy(tmp_path: Path) -> None:
    import gymnasium as gym
    from stable_baselines3 import PPO

    import bert_gym  # noqa: F401

    env = gym.make("BertCrawl-v0", time_limit=2.0)
    model = PPO("MlpPolicy", env, n_steps=128, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=256)
    path = tmp_path / "tiny_ppo.zip"
    model.save(path)
    env.close()
    path.with_suffix(".json").write_text(
        json.dumps({"algo": "ppo", "env_id": "BertCrawl-v0", "env_kwargs": {}})
    )
    proc = _cli(
        "evaluate",
        "--suite",
        SUITE,
        "--policy",
        str(path),
        "--time-limit",
        "2",
        "--workers",
        "1",
        "--out",
        str(tmp_path / "out"),
    )
    assert proc.returncode in (0, 1), proc.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    jsonschema.validate(summary, ev.SUMMARY_SCHEMA)
    assert summary["config"]["policy"] == str(path.resolve())
    assert all(e["status"] != "error" for e in summary["episodes"]), summary["episodes"]


def _garbage_policy(tmp_path: Path) -> str:
    path = tmp_path / "broken.zip"
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("data", "not a model")
    path.with_suffix(".json").write_text('{"algo": "ppo", "env_id": "BertCrawl-v0"}')
    return str(path)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--suite", "nope"], "unknown terrain suite"),
        (["--episodes", "-1"], "episodes must be"),
        (["--policy", "/nonexistent/model.zip"], "does not exist"),
        (["--policy", "GARBAGE"], "cannot load policy"),
        (["--time-limit", "abc"], "invalid float"),
    ],
)
def test_bad_arguments_one_line_error(tmp_path: Path, args: list[str], message: str) -> None:
    args = [_garbage_policy(tmp_path) if a == "GARBAGE" else a for a in args]
    proc = _cli("evaluate", *args, "--out", str(tmp_path / "out"))
    assert proc.returncode != 0
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert message in lines[0]


def test_video_writes_a_readable_mp4(tmp_path: Path) -> None:
    import imageio.v3 as iio

    summary = ev.evaluate(SUITE, time_limit=2.0, workers=1, out=tmp_path, plots=False, video=True)
    videos = [e["video"] for e in summary["episodes"] if e["video"]]
    assert len(videos) == 1  # the first episode only
    frames = iio.imread(tmp_path / videos[0])
    assert frames.ndim == 4 and frames.shape[0] >= 2 and frames.shape[-1] == 3
    assert frames.std() > 5  # a picture, not a blank frame


def test_other_losses_of_contact_are_reported_beside_the_lift_offs() -> None:
    """The expert's losses of contact that were not its step's lift-off (here appended to a
    real walk's trajectory) are counted per episode and per terrain, with their least true SM,
    and shown in the table; the SM columns keep the step's lift-offs only."""
    import gymnasium as gym

    from policies.evaluation.records import EpisodeTask, episode_record
    from policies.evaluation.report import table_rows, terrain_summary
    from policies.harness import run_episode
    from policies.saved import PolicySpec

    traj = run_episode(gym.make("BertCrawl-v0", time_limit=12.0), None, seed=0)
    assert len(traj.liftoffs) >= 2
    traj.unplanned_contact_losses = [
        {"time": 5.0, "leg": 1, "margin": 0.0123, "planned": 0.03},
        {"time": 9.0, "leg": 2, "margin": 0.0208, "planned": 0.03},
    ]
    task = EpisodeTask(
        "flat", 0, 0, 0, "BertCrawl-v0", {"terrain": "flat", "time_limit": 12.0},
        PolicySpec("expert"), 0.5, False, False,
    )  # fmt: skip
    record = episode_record(task, traj)
    assert record["other_losses"] == 2 and record["other_sm_min"] == pytest.approx(0.0123)
    assert record["sm_min"] == pytest.approx(traj.margins.min())
    summary = terrain_summary(0, {"name": "flat", "kind": "flat"}, [record, record], 0.5)
    assert summary["other_losses"] == 4 and summary["other_sm_min"] == pytest.approx(0.0123)
    row = table_rows({"terrains": [summary]})[0]
    assert "4 (12.3)" in row


def test_an_episode_ends_when_the_expert_inside_a_residual_env_stops() -> None:
    """A residual policy's episode ends at the inner expert's stop, as the expert's does, so
    that its speed is its distance over the time to the stop, not over the time limit."""
    from policies.crawl.gait import Phase
    from policies.evaluation.episodes import stop_condition

    until = stop_condition(object(), goal=0.9)  # a policy without telemetry (an SB3 model)
    assert until({"distance": 0.2, "expert_phase": int(Phase.STOP)})
    assert not until({"distance": 0.2, "expert_phase": int(Phase.MOVE_COG)})
    assert not until({"distance": 0.2})  # a plain env: no expert inside
    assert until({"distance": 0.95})
