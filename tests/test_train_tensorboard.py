"""``bert-crawl train --tensorboard DIR`` writes SB3's TensorBoard run there, as
``tensorboard_log`` would (``DIR/PPO_1``, then ``DIR/PPO_2``)."""

from __future__ import annotations

from pathlib import Path

from policies import cli


def _train(out: Path, tensorboard: Path) -> int:
    return cli.main(
        [
            "train", "--suite", "smoke", "--timesteps", "32", "--time-limit", "1",
            "--hp", '{"n_steps": 16, "batch_size": 16, "n_epochs": 1}', "--eval-entries", "0",
            "--no-progress", "--tensorboard", str(tensorboard), "--out", str(out),
        ]
    )  # fmt: skip


def test_tensorboard_events_are_written_per_run(tmp_path: Path) -> None:
    tb = tmp_path / "tb"
    assert _train(tmp_path / "a", tb) == 0
    assert _train(tmp_path / "b", tb) == 0
    assert sorted(p.name for p in tb.iterdir()) == ["PPO_1", "PPO_2"]
    events = list((tb / "PPO_1").glob("events.out.tfevents.*"))
    assert len(events) == 1
    data = events[0].read_bytes()
    assert b"train/value_loss" in data and b"time/fps" in data  # SB3's scalars
    assert (tmp_path / "a" / "progress.csv").exists()  # the CSV log as before
