"""Every ``bert-crawl`` command runs torch on one thread per process unless the user set
``OMP_NUM_THREADS`` (the networks are small; the simulators need the cores)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from policies import cli

PROBE = "import torch; print(torch.get_num_threads())"


def _child_threads() -> int:
    return int(subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                              check=True).stdout)  # fmt: skip


def test_a_command_sets_one_thread_for_itself_and_its_workers(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    assert cli.main(["terrain", "flat", "--out", str(tmp_path / "flat.png")]) == 0
    assert os.environ["OMP_NUM_THREADS"] == "1"
    assert _child_threads() == 1  # a worker process inherits it
    import torch

    assert torch.get_num_threads() == 1


def test_the_users_choice_is_kept(monkeypatch: pytest.MonkeyPatch) -> None:
    import torch

    before = torch.get_num_threads()
    monkeypatch.setenv("OMP_NUM_THREADS", "2")
    try:
        assert cli.one_thread_per_process() == 2
        assert torch.get_num_threads() == 2
        assert _child_threads() == 2
    finally:
        torch.set_num_threads(before)
