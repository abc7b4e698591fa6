"""``benchmarks/slip.py``: the smallest case of a slide off a tile's edge (issue 25). The
expert on the thesis' map (the benchmark's default) shows it: a lift-off below 2.5 cm right
after the slide, with the trunk's roll more than 2 deg off the plan (docs/thesis-notes.md,
"What a slide costs"); the default expert re-anchors the slid foot (tests/test_slide.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from benchmark_loader import load_benchmark

slip = load_benchmark("slip")


def test_the_slide_costs_the_next_lift_off_its_margin(tmp_path: Path, capsys) -> None:
    out = tmp_path / "slip.png"
    assert slip.main(["--out", str(out)]) == 0
    assert out.is_file() and out.stat().st_size > 10_000
    printed = capsys.readouterr().out
    assert "below 2.5 cm" in printed and "roll error" in printed
    w = slip.walk()
    weak = np.flatnonzero(w["margins"] < slip.BAR)
    assert len(weak) == 1  # measured: one lift-off, 2.21 cm at t = 120.46 s
    t = w["liftoff_time"][weak[0]]
    assert 119.6 < t < 121.0
    i = int(np.searchsorted(w["time"], t)) - 1
    assert abs(np.degrees(w["roll_error"][i])) > 2.0  # measured 2.78 deg


def test_a_bad_param_is_refused() -> None:
    with pytest.raises(SystemExit):
        slip.main(["--param", "no-equals-sign"])
