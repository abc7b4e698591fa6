"""Nothing of the user's is lost in ``bert-crawl evaluate --out`` (issue 24, items 1, 2, 5): only
the files an evaluation wrote and recorded are ever removed, terrain names cannot leave the
folder, and one run at a time writes there."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from policies.evaluation import evaluate as ev
from policies.evaluation import outdir
from policies.usage import EXIT_USAGE

SUITE = "smoke"  # two terrains
TIME_LIMIT = 1.0  # s per episode: 50 control steps
USER_FILES = {"plots/figure1_final.png": b"\x89PNG mine", "trajectories/field_test.csv": b"t,x\n"}


def _run(out: Path, **kwargs) -> dict:
    return ev.evaluate(SUITE, time_limit=TIME_LIMIT, workers=1, out=out, plots=False, **kwargs)


ROOT = Path(__file__).resolve().parent.parent  # this checkout's code, whatever the cwd
ENV = {**os.environ, "MUJOCO_GL": "egl", "PYTHONPATH": str(ROOT)}


def _cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "policies.cli", *args],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
        env=ENV,
    )


def _user_folder(folder: Path) -> Path:
    for rel, data in USER_FILES.items():
        (folder / rel).parent.mkdir(parents=True, exist_ok=True)
        (folder / rel).write_bytes(data)
    return folder


def _user_files_intact(folder: Path) -> bool:
    return all((folder / rel).read_bytes() == data for rel, data in USER_FILES.items())


@pytest.fixture(scope="module")
def earlier(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished evaluation over the smoke suite."""
    out = tmp_path_factory.mktemp("earlier")
    assert _run(out)["complete"]
    return out


# --- 1: --out deleted plots/ and trajectories/ whoever made them ----------------------------------
def test_a_folder_with_the_users_files_is_refused_and_left_alone(tmp_path: Path) -> None:
    _user_folder(tmp_path)
    with pytest.raises(ev.EvaluationError, match=r"did not write.*figure1_final\.png"):
        _run(tmp_path)
    assert _user_files_intact(tmp_path)
    assert sorted(outdir.contents(tmp_path)) == sorted(USER_FILES)  # nothing added


def test_cli_out_dot_in_a_project_folder_exits_2_and_keeps_everything(tmp_path: Path) -> None:
    _user_folder(tmp_path)
    proc = _cli(
        "evaluate", "--suite", SUITE, "--time-limit", "1", "--workers", "1", "--out", ".",
        cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == EXIT_USAGE, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "--overwrite" in proc.stderr
    assert _user_files_intact(tmp_path)


def test_a_rerun_without_resume_does_not_discard_the_earlier_run(
    earlier: Path, tmp_path: Path
) -> None:
    run = Path(shutil.copytree(earlier, tmp_path / "run"))
    before = (run / "episodes.jsonl").read_bytes()
    with pytest.raises(ev.EvaluationError, match=r"earlier evaluation.*--resume"):
        _run(run)
    assert (run / "episodes.jsonl").read_bytes() == before


def test_overwrite_removes_the_earlier_runs_files_only_and_says_what_it_kept(
    earlier: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = _user_folder(Path(shutil.copytree(earlier, tmp_path / "run")))
    stale = run / "trajectories" / "smoke_flat_ep0.npz"
    stale.write_bytes(b"the earlier run's")  # listed in the manifest: the tool's to replace
    summary = _run(run, overwrite=True)
    assert summary["complete"]
    assert _user_files_intact(run)
    assert stale.read_bytes() != b"the earlier run's"
    err = capsys.readouterr().err
    assert "kept 2 files" in err and "figure1_final.png" in err
    assert set(USER_FILES) <= set(outdir.contents(run))
    assert not set(USER_FILES) & outdir.read_manifest(run)


# --- 2: terrain names became file paths unchecked -------------------------------------------------
@pytest.mark.parametrize("name", ["../../../escaped", "a/b", "x" * 300, ".hidden", ""])
def test_unsafe_terrain_names_are_refused_before_any_episode(tmp_path: Path, name: str) -> None:
    out = tmp_path / "a" / "b" / "c"
    with pytest.raises(ev.EvaluationError, match="name must be"):
        ev.evaluate([{"name": name, "kind": "flat", "length": 0.1}], out=out, workers=1)
    assert not out.exists() and not any(tmp_path.rglob("*escaped*"))


def test_every_suite_entry_name_is_a_safe_file_name() -> None:
    import terrains
    from terrains.suites import check_name

    for suite in terrains.SUITES:
        for entry in terrains.suite(suite):
            assert check_name(entry["name"]) == entry["name"]


# --- 5: no lock on --out --------------------------------------------------------------------------
def test_a_folder_another_live_run_holds_is_refused(tmp_path: Path) -> None:
    (tmp_path / outdir.LOCK_FILE).write_text(f"{os.getppid()}\n")  # a live process
    with pytest.raises(ev.EvaluationError, match=rf"in use by another.*pid {os.getppid()}"):
        _run(tmp_path)
    assert not (tmp_path / "episodes.jsonl").exists()


def test_a_stale_lock_is_taken_over_with_a_message(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (tmp_path / outdir.LOCK_FILE).write_text(f"{dead.pid}\n")
    assert _run(tmp_path)["complete"]
    assert f"stale lock of {str(tmp_path)!r} (pid {dead.pid} is gone)" in capsys.readouterr().err
    assert not (tmp_path / outdir.LOCK_FILE).exists()  # released at the end


def test_two_runs_into_one_folder_one_is_refused(tmp_path: Path) -> None:
    """Started together, one run writes the folder and the other exits 2, its records nowhere."""
    args = ["evaluate", "--suite", SUITE, "--time-limit", "2", "--workers", "1"]
    procs = [
        subprocess.Popen(
            [sys.executable, "-m", "policies.cli", *args, "--out", str(tmp_path)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=ENV,
        )
        for _ in range(2)
    ]
    codes = sorted(p.wait(timeout=300) for p in procs)
    assert codes == [0, EXIT_USAGE] or codes == [1, EXIT_USAGE], codes
    lines = (tmp_path / "episodes.jsonl").read_text().splitlines()
    assert len(lines) == 2  # one run's two episodes, not interleaved with the other's
