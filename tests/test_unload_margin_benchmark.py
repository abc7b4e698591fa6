"""``benchmarks/unload_margin.py``: on sparse blocks the margin falls in Unload, after Move CoG
reached it, and the foot leaves before Unload ends (issue 25; docs/thesis-notes.md, "The
lift-off margin from the sensors")."""

from __future__ import annotations

from pathlib import Path

import pytest
from benchmark_loader import load_benchmark

unload_margin = load_benchmark("unload_margin")


def test_the_margin_falls_in_unload_and_the_foot_leaves_early(tmp_path: Path, capsys) -> None:
    out = tmp_path / "unload.png"
    assert unload_margin.main(["--out", str(out)]) == 0
    assert out.is_file() and out.stat().st_size > 10_000
    assert "least in Unload" in capsys.readouterr().out
    w = unload_margin.walk()
    assert w["margin"] < 0.025  # measured: 2.48 cm, Fl at t = 133.62 s
    assert w["at_move_end"] > 0.029  # measured 2.94 cm: Move CoG reached the margin
    assert w["least_in_unload"] < w["margin"] - 0.003  # measured 2.09 cm
    assert w["early"] > 0.0  # measured: 0.08 s before Unload's end


def test_a_bad_param_is_refused() -> None:
    with pytest.raises(SystemExit):
        unload_margin.main(["--param", "no-equals-sign"])
