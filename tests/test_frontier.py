"""benchmarks/frontier.py: the ci size end to end (a real, tiny evaluation), and the aggregation
(crossing rate, the 95 % / 2.5 cm bar, the frontier, stops by error code) on synthetic records
shaped like ``episodes.jsonl``'s."""

from __future__ import annotations

import json
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest
from benchmark_loader import load_benchmark

import terrains

ROOT = Path(__file__).resolve().parents[1]

CELL_FIELDS = {
    "row",
    "size",
    "value",
    "params",
    "n",
    "crossed",
    "clean",
    "crossing_rate",
    "clean_rate",
    "sm_min",
    "sm_median",
    "worst_episode_sm",
    "speed_median",
    "stops",
    "falls",
    "timeouts",
    "failed",
    "ends",
    "passes",
}
ROW_FIELDS = {
    "name",
    "title",
    "unit",
    "target",
    "cells",
    "frontier",
    "frontier_value",
    "meets_target",
}


@pytest.fixture(scope="module")
def fr() -> ModuleType:
    return load_benchmark("frontier")


def _record(
    terrain: str,
    status: str = "success",
    margins: tuple[float, ...] = (0.03, 0.028),
    distance: float = 0.95,
    error: tuple[int, str] = (0, "NONE"),
) -> dict[str, Any]:
    """An episode record with the fields the aggregation reads (as records.episode_record)."""
    return {
        "terrain": terrain,
        "status": status,
        "success": status == "success",
        "margins": list(margins),
        "distance": distance,
        "sim_time": 190.0,
        "speed": distance / 190.0,
        "error_code": error[0],
        "error_name": error[1],
    }


def _row(fr: ModuleType, sizes: tuple[float, ...], target: float) -> Any:
    return fr._sized("step", "step", "height", sizes, target, kind="step", depth=0.3)


def test_ci_size_end_to_end(fr: ModuleType, tmp_path: Path) -> None:
    """Two kinds x one size x one seed, through evaluate(): a readable frontier.json with the
    documented fields, the table and the heat map; --resume then runs nothing new."""
    out = tmp_path / "ci"
    assert fr.main(["--size", "ci", "--out", str(out)]) == 0
    doc = json.loads((out / "frontier.json").read_text())
    assert doc["bar"] == {"sm": 0.025, "rate": 0.95}
    assert doc["config"]["size"] == "ci" and doc["config"]["seeds"] == 1
    assert doc["episodes"] == 2
    assert [row["name"] for row in doc["rows"]] == ["tiles", "noise"]
    for row in doc["rows"]:
        assert set(row) == ROW_FIELDS
        (cell,) = row["cells"]
        assert set(cell) == CELL_FIELDS
        assert cell["n"] == 1 and 0 <= cell["crossed"] <= 1
        assert cell["crossed"] + len(cell["ends"]) == 1
        if cell["crossed"]:
            assert 0.0 < cell["sm_min"] <= cell["sm_median"] and cell["speed_median"] > 0
    assert (out / "frontier.png").stat().st_size > 10_000
    assert "| kind | size | crossed |" in (out / "frontier.md").read_text()
    lines = (out / "episodes.jsonl").read_text().splitlines()
    assert fr.main(["--size", "ci", "--out", str(out), "--resume"]) == 0
    assert (out / "episodes.jsonl").read_text().splitlines() == lines
    assert doc["config"]["policy_params"] == {}


def test_param_makes_the_expert_with_those_keywords(fr: ModuleType, tmp_path: Path) -> None:
    """--param reaches every episode's expert (its record and the run's config) and is checked
    as CrawlPolicy checks it."""
    out = tmp_path / "p"
    argv = ["--size", "ci", "--seeds", "1", "--out", str(out), "--param", "max_replaces=0"]
    assert fr.main(argv) == 0
    doc = json.loads((out / "frontier.json").read_text())
    assert doc["config"]["policy_params"] == {"max_replaces": 0}
    records = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert records and all(r["policy_params"] == {"max_replaces": 0} for r in records)
    with pytest.raises(ValueError, match="max_replaces"):
        fr.main(["--size", "ci", "--out", str(tmp_path / "bad"), "--param", "max_replaces=-1"])


def test_specs_are_seed_major_unique_and_held_out(fr: ModuleType) -> None:
    specs = fr.specs(fr.ROWS, 3)
    cells = sum(len(row.cells) for row in fr.ROWS)
    assert len(specs) == 3 * cells and len({s["name"] for s in specs}) == len(specs)
    assert [s["seed"] for s in specs] == [fr.SEED0 + j for j in range(3) for _ in range(cells)]
    for s in specs:
        terrains.course_end(s)  # every spec is valid
        assert fr.cell_key(s["name"]) in {c.key for row in fr.ROWS for c in row.cells}
    used = {e["seed"] for name in terrains.SUITES for e in terrains.suite(name)}
    fresh: set[int] = set()  # the fresh-seed files of the learners (issue 23): 9200 and up
    for path in (ROOT / "benchmarks" / "suites").glob("*.json"):
        seeds = {e.get("seed", 0) for e in json.loads(path.read_text())}
        (fresh if path.name.startswith("fresh_crossing_") else used).update(seeds)
    assert max(used) < fr.SEED0 and min(fresh) >= fr.SEED0 + 200  # the frontier's: 9000-9199
    later = fr.specs(fr.ROWS, 2, first=9010)
    assert [s["seed"] for s in later] == [9010 + j for j in range(2) for _ in range(cells)]
    assert {s["name"] for s in later}.isdisjoint(s["name"] for s in specs)
    with pytest.raises(SystemExit):
        fr.main(["--size", "ci", "--first-seed", "-1"])


def test_rows_pick_the_random_kinds(fr: ModuleType) -> None:
    """``--rows random``: only the rows a new seed set changes (tiles, 5-20 mm tiles, sparse
    blocks, noise: 8 of the 21 cells); a row of another size or an unknown one is refused."""
    rows = fr.rows_of("full", fr.RANDOM_ROWS)
    assert [r.name for r in rows] == list(fr.RANDOM_ROWS)
    assert sum(len(r.cells) for r in rows) == 8
    assert all(s["kind"] in ("tiles", "noise") for s in fr.specs(rows, 2))
    assert fr.rows_of("full") == fr.ROWS and fr.rows_of("ci", ["noise"]) == fr.CI_ROWS[1:]
    for names in (["steps"], [], ["sparse", "nope"]):
        with pytest.raises(ValueError, match="rows must name rows"):
            fr.rows_of("full", names)
    with pytest.raises(SystemExit):
        fr.main(["--size", "ci", "--rows", "step"])  # the ci size has no step row


def test_crossing_rate_and_the_bar(fr: ModuleType) -> None:
    """Ten seeds crossed at >= 2.5 cm pass; one lift-off at 2.49 cm fails the bar though all
    ten crossed (9/10 < 95 %); 19 of 20 is exactly 95 % and passes."""
    (cell,) = _row(fr, (11,), 11).cells
    good = [_record(f"step_11mm_s{9000 + j}", margins=(0.03, 0.026)) for j in range(10)]
    agg = fr.aggregate_cell(cell, good)
    assert (agg["n"], agg["crossed"], agg["clean"], agg["crossing_rate"]) == (10, 10, 10, 1.0)
    assert agg["passes"] and agg["sm_min"] == pytest.approx(0.026)
    assert agg["sm_median"] == pytest.approx(0.028) and agg["ends"] == []

    low = [*good[:9], _record("step_11mm_s9009", margins=(0.03, 0.0249))]
    agg = fr.aggregate_cell(cell, low)
    assert (agg["crossed"], agg["clean"], agg["crossing_rate"], agg["clean_rate"]) == (
        10,
        9,
        1.0,
        0.9,
    )
    assert not agg["passes"] and agg["worst_episode_sm"] == pytest.approx(0.0249)

    twenty = good * 2
    twenty[0] = _record("step_11mm_s9000", "timeout", distance=0.6)
    agg = fr.aggregate_cell(cell, twenty)
    assert (agg["clean"], agg["n"], agg["passes"]) == (19, 20, True)
    assert not fr.aggregate_cell(cell, [])["passes"]  # no episodes: no pass
    # a crossing without a single lift-off has no margin to show: not clean
    assert not fr.clean(_record("step_11mm_s9000", margins=()))


def test_stops_falls_and_where_they_ended(fr: ModuleType) -> None:
    (cell,) = _row(fr, (15,), 12).cells
    records = [
        _record("step_15mm_s9000", "stop", distance=0.55, error=(1, "HEIGHT_LIMITS")),
        _record("step_15mm_s9001", "stop", distance=0.56, error=(1, "HEIGHT_LIMITS")),
        _record("step_15mm_s9002", "stop", distance=0.40, error=(2, "NO_GROUND")),
        _record("step_15mm_s9003", "fall", distance=0.30),
        _record("step_15mm_s9004", "timeout", distance=0.70),
        _record("step_15mm_s9005", "crashed", margins=(), distance=0.0),
        _record("step_15mm_s9006"),
    ]
    agg = fr.aggregate_cell(cell, records)
    assert agg["stops"] == {"1 HEIGHT_LIMITS": 2, "2 NO_GROUND": 1}
    assert (agg["falls"], agg["timeouts"], agg["failed"], agg["crossed"]) == (1, 1, 1, 1)
    assert [e["distance"] for e in agg["ends"]] == [0.55, 0.56, 0.40, 0.30, 0.70, 0.0]
    assert agg["ends"][0]["error"] == "1 HEIGHT_LIMITS" and agg["ends"][3]["error"] is None
    assert agg["crossing_rate"] == pytest.approx(1 / 7) and not agg["passes"]


def test_frontier_is_the_largest_size_passed_with_every_smaller_one(fr: ModuleType) -> None:
    """8 and 10 mm pass, 11 mm fails, 12 mm passes: the frontier is 10 mm (a pass beyond a
    failure does not extend it), short of a 12 mm target; records of other courses are ignored."""
    row = _row(fr, (8, 10, 11, 12), 12)
    records = [_record(f"step_{s}mm_s{9000 + j}") for s in (8, 10, 12) for j in range(10)]
    records += [_record(f"step_11mm_s{9000 + j}") for j in range(9)]
    records += [_record("step_11mm_s9009", "stop", distance=0.55, error=(1, "HEIGHT_LIMITS"))]
    records += [_record("tiles_8mm_s9000", "fall")]
    doc = fr.aggregate([row], records)
    (r,) = doc["rows"]
    assert [c["passes"] for c in r["cells"]] == [True, True, False, True]
    assert (r["frontier"], r["frontier_value"], r["meets_target"]) == ("10 mm", 10.0, False)
    assert doc["episodes"] == 40
    records = [x for x in records if x["terrain"].startswith("step_8mm")] + [
        _record("step_8mm_s9010", margins=(0.02,))
    ]
    (r,) = fr.aggregate([row], records)["rows"]
    assert r["frontier"] is None and not r["meets_target"]  # 10 of 11 clean at 8 mm
    assert "frontier none" in fr.frontier_lines({"rows": [r]})
