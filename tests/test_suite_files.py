"""The suite files shipped in ``benchmarks/suites`` load as ``bert-crawl evaluate --suite FILE``
reads them: valid terrain specs, unique names, every crossing goal on the map."""

from __future__ import annotations

from pathlib import Path

import pytest

import terrains
from policies.evaluation.courses import MAX_GOAL, crossing_goal, load_suite

SUITES = Path(__file__).resolve().parents[1] / "benchmarks" / "suites"
FILES = sorted(SUITES.glob("*.json"))


def test_the_documented_suite_files_are_shipped() -> None:
    names = {p.name for p in FILES}
    assert {"heldout_crossing.json", "heldout40.json", "heldout_slopes.json"} <= names
    assert {f"fresh_crossing_{s}.json" for s in (9201, 9301, 9401, 9501)} <= names


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_a_shipped_suite_file_loads(path: Path) -> None:
    label, specs = load_suite(str(path))
    assert label == str(path) and specs
    assert len({s["name"] for s in specs}) == len(specs)
    for spec in specs:
        assert terrains.course_end(spec) < crossing_goal(spec) <= MAX_GOAL


def test_the_held_out_slopes_are_nine_to_eleven_degrees() -> None:
    """docs/evaluate.md's held-out slopes: 9-11 deg, none of them the frontier's layout (the
    slope kind's default length, top and start, which benchmarks/frontier.py walks at 8 and
    10 deg)."""
    _, specs = load_suite(str(SUITES / "heldout_slopes.json"))
    assert {s["kind"] for s in specs} == {"slope"}
    assert all(9.0 <= s["angle_deg"] <= 11.0 for s in specs)
    for spec in specs:
        params = {k: v for k, v in spec.items() if k not in ("name", "kind", "seed")}
        layout = terrains.validate("slope", **params)
        frontier = terrains.validate("slope", angle_deg=layout["angle_deg"])
        assert layout["angle_deg"] not in (8.0, 10.0) or layout != frontier
