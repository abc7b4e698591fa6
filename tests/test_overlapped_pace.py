"""The overlapped pace on even ground (issue 25, goal 4; ``flat_overlap=True``, off by
default): above the fastest anchor a command walks the fastest anchor with the overlapped
phases and a dwell in Stance, only where the mapped soles are even; the rough cap and the
anchors are as before elsewhere."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from policies.crawl import pace, pace_tables
from policies.crawl.command import PaceFollower
from policies.crawl.pace import OVERLAPPED, OverlappedPace
from policies.crawl.pace_tables import THESIS_TABLE, PaceTable
from policies.crawl.params import GaitParams

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

EVEN = np.zeros(4)  # mapped sole heights, m
UNEVEN = np.array([0.0, 0.006, 0.0, 0.0])  # spread 6 mm > rough_height (3 mm)


def test_up_to_the_fastest_anchor_it_is_the_pace_of_before() -> None:
    for v in np.concatenate([[-1.0, 0.0, 1e-4], np.linspace(5e-4, pace.MAX_SPEED, 30)]):
        assert pace.overlapped_pace(float(v)) == pace.pace(float(v))


def test_above_it_the_overlapped_gait_with_a_dwell_walks_the_command() -> None:
    top = pace.pace_values(pace.pace(pace.MAX_SPEED))
    commands = np.linspace(pace.MAX_SPEED * 1.001, OVERLAPPED.speed, 20)
    dwells = []
    for v in commands:
        p = pace.overlapped_pace(float(v))
        assert p.walking and not p.clamped and math.isclose(p.planned, v, rel_tol=1e-12)
        values = pace.pace_values(p)
        assert {k: values[k] for k in pace.OVERLAP_FIELDS} == OVERLAPPED.overlaps
        for name in pace.PACE_FIELDS:  # the fastest anchor's gait but for the dwell
            if name != "stance_time":
                assert values[name] == top[name]
        dwell = values["stance_time"] - top["stance_time"]
        # v = V P / (P + dwell), the speed of a step period longer by the dwell
        expected = OVERLAPPED.period * (OVERLAPPED.speed / v - 1.0)
        assert dwell == pytest.approx(expected, abs=2e-6)
        dwells.append(dwell)
    assert np.all(np.diff(dwells) < 0) and dwells[-1] == pytest.approx(0.0, abs=1e-6)
    fast = pace.overlapped_pace(0.02)
    assert fast.clamped and fast.planned == OVERLAPPED.speed and fast.command == 0.02


def test_overlapped_pace_checks_its_values() -> None:
    with pytest.raises(ValueError, match="speed"):
        OverlappedPace(0.0, 1.8, {"unload_overlap": 0.8})
    with pytest.raises(ValueError, match="period"):
        OverlappedPace(0.011, math.nan, {"unload_overlap": 0.8})
    with pytest.raises(ValueError, match="overlaps take"):
        OverlappedPace(0.011, 1.8, {"step_length": 0.08})
    with pytest.raises(ValueError, match=r"unload_overlap must be in \(0, 1\]"):
        OverlappedPace(0.011, 1.8, {"unload_overlap": 1.5})
    slow = OverlappedPace(0.005, 1.8, {"unload_overlap": 0.8})
    with pytest.raises(ValueError, match="above the fastest anchor"):
        PaceTable(pace.PACES, pace.SLOW_PERIOD, overlapped=slow)


def test_the_thesis_table_has_it_and_round_trips_through_json(tmp_path: Path) -> None:
    assert THESIS_TABLE.overlapped == OVERLAPPED
    assert THESIS_TABLE.top_speed == OVERLAPPED.speed > THESIS_TABLE.max_speed
    doc = THESIS_TABLE.as_dict()
    path = tmp_path / "table.json"
    path.write_text(json.dumps(doc))
    assert pace_tables.load(str(path)) == THESIS_TABLE
    assert THESIS_TABLE.pace(0.01, even=True) == pace.overlapped_pace(0.01)
    assert THESIS_TABLE.pace(0.01) == pace.pace(0.01)
    plain = PaceTable(pace.PACES, pace.SLOW_PERIOD)  # a table without one
    assert "overlapped" not in plain.as_dict() and plain.top_speed == plain.max_speed
    assert plain.pace(0.01, even=True) == pace.pace(0.01)


def test_the_follower_overlaps_only_where_the_soles_are_even() -> None:
    follower = PaceFollower(GaitParams(flat_overlap=True))
    even = follower.follow(0.01, EVEN)
    assert not even.rough and even.planned_speed == pytest.approx(0.01) and not even.clamped
    assert (even.params.unload_overlap, even.params.load_overlap) == (0.8, 0.5)
    rough = follower.follow(0.01, UNEVEN)
    assert rough.rough and rough.planned_speed == GaitParams().rough_max_speed
    assert (rough.params.unload_overlap, rough.params.load_overlap) == (0.0, 0.0)
    slow = follower.follow(0.006, EVEN)  # below the fastest anchor: the anchors
    assert slow.params.unload_overlap == 0.0 and slow.planned_speed == pytest.approx(0.006)
    off = PaceFollower(GaitParams()).follow(0.01, EVEN)  # the default: the anchors only
    assert off.clamped and off.planned_speed == pace.MAX_SPEED
    assert off.params.unload_overlap == off.params.load_overlap == 0.0
    # overlaps given to the controller are raised, never lowered; on rough ground they stay
    mine = PaceFollower(GaitParams(unload_overlap=0.9, load_overlap=0.2, flat_overlap=True))
    assert (mine.follow(0.01, EVEN).params.load_overlap, mine.base.unload_overlap) == (0.5, 0.9)
    assert mine.follow(0.01, EVEN).params.unload_overlap == 0.9
    assert mine.follow(0.01, UNEVEN).params.load_overlap == 0.2
    with pytest.raises(ValueError, match="flat_overlap must be True or False"):
        GaitParams(flat_overlap=1)  # type: ignore[arg-type]


def test_it_walks_the_command_on_flat_ground_at_3_cm() -> None:
    """Goal 4's flat bar in MuJoCo: ``CrawlPolicy(flat_overlap=True)`` at the env's default
    10 mm/s walks it within 2 % (steady speed over whole gait cycles in t = 20-60 s; measured
    9.97 mm/s) with the true SM >= 3 cm at every lift-off (measured 3.07 cm), and 1.2x the
    default, the anchors alone (8.14 mm/s)."""
    import gait_speed

    on = {"follow_command": True, "flat_overlap": True}
    row = gait_speed.measure(on, t0=20.0, t1=60.0, command=0.01)
    anchors = gait_speed.measure({"follow_command": True}, t0=20.0, t1=60.0, command=0.01)
    assert row["error"] == 0 and not row["fell"]
    assert row["speed"] == pytest.approx(0.01, rel=0.02)
    assert row["min_sm"] >= 0.030
    assert row["speed"] >= 1.2 * anchors["speed"]
