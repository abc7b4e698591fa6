"""benchmarks/imitation_curve.py: the collection blocks behind each point, the commands it runs
(and skips when their output exists), and the curve it aggregates from evaluation folders made
by the evaluation's own code."""

from __future__ import annotations

import json

import pytest
from benchmark_loader import fake_tool, load_benchmark
from test_compare_learners import SPECS, _evaluation, _traj


@pytest.fixture(scope="module")
def ic():
    return load_benchmark("imitation_curve")


def test_points_are_nested_blocks_of_consecutive_seeds(ic) -> None:
    assert ic.blocks([7, 21, 70]) == [(0, 7), (7, 14), (21, 49)]
    assert ic.datasets_of(7, [7, 21]) == [
        "bert/crawl-crossing/expert-v0",
        "bert/crawl-crossing/medium-v0",
    ]
    assert ic.datasets_of(21, [7, 21]) == [
        "bert/crawl-crossing/expert-v0",
        "bert/crawl-crossing/medium-v0",
        "bert/crawl-crossing/expert-s7-v0",
        "bert/crawl-crossing/medium-s7-v0",
    ]
    assert ic.run_label(1, 21, 2) == "phase-n21-s2"
    assert ic.run_label(10, 7, 0) == "phase-h10-n7-s0"
    for bad in ([], [21, 7], [0, 7], [7, 7]):
        with pytest.raises(ValueError, match="points must be ascending ints >= 1"):
            ic.blocks(bad)


def test_run_collects_fits_and_evaluates_only_what_is_missing(ic, tmp_path, monkeypatch):
    calls: list[list[str]] = []

    monkeypatch.setattr(ic, "_tool", fake_tool(calls, tmp_path))
    args = ic.argparse.Namespace(points=[7, 21], seeds=[0], horizon=10, out=str(tmp_path))
    ic.run(args)
    kinds = [c[0] for c in calls]
    assert kinds == ["collect"] * 4 + ["imitate", "evaluate"] * 2
    collect = calls[1]
    assert collect[collect.index("--seed") + 1] == "7" and "expert-s7-v0" in " ".join(collect)
    assert collect[collect.index("--episodes") + 1] == "14"
    fit = calls[6]
    assert fit[fit.index("--horizon") + 1] == "10"
    assert fit[fit.index("--dataset") + 1 :] == ic.datasets_of(21, [7, 21])
    assert json.loads((tmp_path / "collect.json").read_text())["bert/crawl-crossing/medium-v0"]
    calls.clear()
    ic.run(args)  # everything exists: nothing runs again
    assert calls == []


def test_curve_counts_crossings_and_clean_crossings_per_seed(ic, tmp_path) -> None:
    from policies.evaluation.courses import goals

    g_step, _ = goals(SPECS, None)
    _evaluation(
        tmp_path / "phase-n7-s0" / "eval",
        "a.zip",
        [_traj(g_step + 0.001, 100.0, [0.03, 0.019]), _traj(0.5, 420.0, [0.03])],
    )
    _evaluation(
        tmp_path / "phase-n21-s1" / "eval",
        "b.zip",
        [_traj(g_step + 0.001, 100.0, [0.03, 0.021]), _traj(0.1, 30.0, [], terminated=True)],
    )
    _evaluation(tmp_path / "other" / "eval", "c.zip", [_traj(0.1, 9.0, []), _traj(0.1, 9.0, [])])
    curve = ic.aggregate(tmp_path)
    runs = curve["runs"]["phase"]
    assert set(runs) == {"7", "21"}
    a, b = runs["7"]["0"], runs["21"]["1"]
    assert (a["crossed"], a["clean"], a["falls"], a["low"]) == (1, 0, 0, 1)
    assert (b["crossed"], b["clean"], b["falls"]) == (1, 1, 1)
    assert a["fit_seconds"] is None  # no model in the folder
    assert ic.main(["--out", str(tmp_path), "--from-records"]) == 0
    table = (tmp_path / "curve.md").read_text()
    assert "| phase | 7 | 0 | 1/2 | 0 | 0 | 1.90 | 1 / 3 |" in table
    assert (tmp_path / "curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    written = json.loads((tmp_path / "curve.json").read_text())
    assert written["runs"]["phase"]["21"]["1"]["seed"] == 1
