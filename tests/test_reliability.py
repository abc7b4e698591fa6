"""Nothing lost, nothing silent (issue 14): an existing ``--out`` is untouched until a run can
start, corrupt resume files are named in one line, a torn last line is recovered, and bad
arguments to the env and the CLI are rejected naming the argument."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from policies.evaluation import evaluate as ev
from policies.evaluation import resume
from policies.evaluation.episodes import run_task
from policies.usage import EXIT_USAGE

SUITE = "smoke"  # two terrains
TIME_LIMIT = 1.0  # s per episode: 50 control steps


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "policies.cli", *args],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "MUJOCO_GL": "egl"},
    )


def _snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` with its bytes."""
    return {
        p.relative_to(folder).as_posix(): p.read_bytes() for p in folder.rglob("*") if p.is_file()
    }


@pytest.fixture(scope="module")
def earlier(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished evaluation over the smoke suite (the earlier run a user may lose)."""
    out = tmp_path_factory.mktemp("earlier")
    summary = ev.evaluate(SUITE, time_limit=TIME_LIMIT, workers=1, out=out, plots=False)
    assert summary["complete"]
    return out


@pytest.fixture
def run_dir(earlier: Path, tmp_path: Path) -> Path:
    """A private copy of the earlier run."""
    return Path(shutil.copytree(earlier, tmp_path / "run"))


def _resume_cli(run_dir: Path) -> subprocess.CompletedProcess:
    """``bert-crawl evaluate --resume`` on the smoke run in ``run_dir``."""
    return _cli(
        "evaluate", "--suite", SUITE, "--time-limit", str(TIME_LIMIT), "--workers", "1",
        "--out", str(run_dir), "--resume",
    )  # fmt: skip


def _one_line_error(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode == EXIT_USAGE, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    return lines[0]


# --- F2: an unreachable Ray address destroyed the earlier run ------------------------------------
@pytest.mark.parametrize("address", ["bogus:1", "bogus:1234", "127.0.0.1:1", "no-port"])
def test_unreachable_ray_exits_2_and_leaves_the_earlier_run_untouched(
    run_dir: Path, address: str
) -> None:
    before = _snapshot(run_dir)
    proc = _cli("evaluate", "--suite", SUITE, "--ray", address, "--out", str(run_dir))
    line = _one_line_error(proc)
    assert "--ray" in line and address in line
    assert _snapshot(run_dir) == before  # episodes.jsonl byte-identical, nothing else touched


def test_unreachable_ray_creates_no_output_folder(tmp_path: Path) -> None:
    with pytest.raises(ev.EvaluationError, match="--ray"):
        ev.evaluate(SUITE, ray_address="bogus:1", out=tmp_path / "new")
    assert not (tmp_path / "new").exists()


def test_resume_with_other_settings_touches_nothing(run_dir: Path) -> None:
    before = _snapshot(run_dir)
    with pytest.raises(ev.EvaluationError, match="other settings"):
        ev.evaluate(SUITE, time_limit=2.0, workers=1, out=run_dir, resume=True)
    assert _snapshot(run_dir) == before


# --- F3: corrupt resume files -------------------------------------------------------------------
def test_truncated_run_json_is_named_in_one_line(run_dir: Path) -> None:
    run = run_dir / resume.RUN_FILE
    run.write_bytes(run.read_bytes()[:40])
    before = _snapshot(run_dir)
    line = _one_line_error(_resume_cli(run_dir))
    assert f"{run}, line " in line and "not valid JSON" in line
    assert _snapshot(run_dir) == before


@pytest.mark.parametrize("content", ["[1, 2]", '"suite"', "null"])
def test_run_json_that_is_not_a_configuration_is_named(run_dir: Path, content: str) -> None:
    (run_dir / resume.RUN_FILE).write_text(content)
    before = _snapshot(run_dir)
    with pytest.raises(ev.EvaluationError, match=resume.RUN_FILE):
        ev.evaluate(SUITE, time_limit=TIME_LIMIT, workers=1, out=run_dir, resume=True)
    assert _snapshot(run_dir) == before


@pytest.mark.parametrize(
    "foreign",
    [
        '{"hello": "world"}',  # JSON, not a record (was a KeyError)
        "[1, 2, 3]",  # JSON, not an object
        "not json at all",  # garbage in the middle: not what a kill leaves
        "",  # an empty line in the middle
    ],
)
def test_foreign_line_in_episodes_is_named_with_its_number(run_dir: Path, foreign: str) -> None:
    jsonl = run_dir / resume.EPISODES_FILE
    lines = jsonl.read_text().splitlines(keepends=True)
    jsonl.write_text(lines[0] + foreign + "\n" + "".join(lines[1:]))
    before = _snapshot(run_dir)
    line = _one_line_error(_resume_cli(run_dir))
    assert f"{jsonl}, line 2" in line
    assert _snapshot(run_dir) == before


def test_record_of_another_run_is_named(run_dir: Path) -> None:
    jsonl = run_dir / resume.EPISODES_FILE
    lines = jsonl.read_text().splitlines(keepends=True)
    rec = json.loads(lines[1])
    rec["seed"] += 1  # not the seed this run gives that episode
    jsonl.write_text(lines[0] + json.dumps(rec) + "\n")
    before = _snapshot(run_dir)
    with pytest.raises(ev.EvaluationError, match=r"line 2: .*seed"):
        ev.evaluate(SUITE, time_limit=TIME_LIMIT, workers=1, out=run_dir, resume=True)
    assert _snapshot(run_dir) == before


def test_half_written_last_line_is_recovered_and_its_episode_rerun(run_dir: Path) -> None:
    jsonl = run_dir / resume.EPISODES_FILE
    lines = jsonl.read_text().splitlines(keepends=True)
    torn = lines[1][: len(lines[1]) // 2]  # as a kill during the append leaves it
    jsonl.write_text(lines[0] + torn)
    calls: list[str] = []

    def counting(task: Any) -> Any:
        calls.append(task.key)
        return run_task(task)

    done = ev.evaluate(
        SUITE, time_limit=TIME_LIMIT, workers=1, out=run_dir, resume=True, plots=False,
        runner=counting,
    )  # fmt: skip
    assert calls == ["1:0"] and done["complete"]

    def strip(line: str) -> dict[str, Any]:
        return {k: v for k, v in json.loads(line).items() if k not in ev.WALL_TIME_FIELDS}

    assert [strip(ln) for ln in jsonl.read_text().splitlines()] == [strip(ln) for ln in lines]


# --- F5: a directory given as --policy ----------------------------------------------------------
def test_policy_directory_is_called_a_directory(tmp_path: Path) -> None:
    proc = _cli("evaluate", "--suite", SUITE, "--policy", str(tmp_path), "--out", str(tmp_path))
    line = _one_line_error(proc)
    assert "is a directory" in line and "does not exist" not in line
    assert list(tmp_path.iterdir()) == []
