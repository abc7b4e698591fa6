"""``bert-crawl bench --quick`` runs and prints every field (no timing assertions)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

FIELDS = (
    "raw mj_step x20",
    "env steps/s",
    "env overhead",
    "expert-in-the-loop",
    "expert share of the loop",
    "expert tick",
    "real-time factor",
    "terrain regen + reset",
    "reset, robot drawn",
    "reset, same terrain",
    "env step, robot drawn",
    "Ant-v5 (reference)",
    "raw mj_step x5",
    "sim s per wall s",
    "mj_step shares",
    "RTF / Ant-v5 ksteps/s",
    "speed-up with 2 workers",
    "SubprocVecEnv steps/s",
)
ROOT = Path(__file__).resolve().parents[1]


def _run(*cmd: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": "egl"}
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)


def test_cli_bench_quick_prints_all_fields() -> None:
    proc = _run(sys.executable, "-m", "policies.cli", "bench", "--quick")
    assert proc.returncode == 0, proc.stderr
    for field in FIELDS:
        assert field in proc.stdout, field
    assert proc.stdout.count("env overhead") == 2  # Bert and the Ant-v5 reference


def test_benchmark_script_and_bad_input() -> None:
    script = str(ROOT / "benchmarks" / "bench.py")
    proc = _run(sys.executable, script, "--quick", "--steps", "20", "--rounds", "1")
    assert proc.returncode == 0, proc.stderr
    assert "expert tick" in proc.stdout
    bad = _run(sys.executable, "-m", "policies.cli", "bench", "--rounds", "0")
    assert bad.returncode == 2
    assert len(bad.stderr.strip().splitlines()) == 1 and "Traceback" not in bad.stderr
