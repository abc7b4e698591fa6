"""The classifier of ``benchmarks/contact_losses.py`` (issue 25) on a hand-made walk.

One record of 60 control steps (50 Hz) and its 1 kHz substeps holds one loss of each kind:
a landing bounce that really lifts, a foot sliding at the friction cone that hops for one
substep, a loss of neither kind, a short loss soon after another short one (not a landing: no
swing before it), and losses the classifier must leave out (before the first contact, still
open at the end)."""

from __future__ import annotations

import numpy as np
import pytest
from benchmark_loader import load_benchmark

from policies.crawl.fsm import Phase

DT, SUB = 0.02, 0.001  # s: control period, substep
N = 60  # control steps


def _bench():
    return load_benchmark("contact_losses", "contact_losses_bench")


@pytest.fixture(scope="module")
def cl():
    return _bench()


def _sub(k: int) -> int:
    """The substep at control sample ``k`` (the state at ``time[k] = (k + 1) DT``)."""
    return round((k + 1) * DT / SUB)


def _walk(cl):
    contact = np.ones((N, 4), dtype=bool)
    normal = np.full((N, 4), 5.0)
    tangential = np.full((N, 4), 0.5)  # 0.1 of the normal force: sticking
    n_sub = round(N * DT / SUB) + 20
    gap = np.full((n_sub, 4), -1e-5)  # in contact, 10 µm deep
    vz = np.zeros((n_sub, 4))
    force = np.full((n_sub, 4), 5.0)
    # Fr (0): a swing (steps 5-19, 0.3 s), touch-down at substep 406, then a bounce at steps
    # 23-24 during which the foot is off for 41 ms at the substeps
    contact[5:20, 0] = False
    gap[_sub(4) + 1 : 406, 0] = np.nan
    vz[406, 0], force[406:409, 0] = -0.4, 12.0
    gap[_sub(23) - 10 : _sub(23) + 31, 0] = np.nan
    contact[23:25, 0] = False
    # Fr again at step 50, 1 s after touch-down: no landing, not at the cone
    contact[50, 0] = False
    gap[_sub(50), 0] = np.nan
    # Fl (1): at the cone in the three steps before a one-step loss, a 1-substep hop
    tangential[37:40, 1] = 0.3 * normal[37:40, 1]
    contact[40, 1] = False
    gap[_sub(40), 1] = np.nan
    # Fl again at step 44, 0.08 s after that short loss: no swing before it, not at the cone
    contact[44, 1] = False
    gap[_sub(44), 1] = np.nan
    # Rl (2): a short loss, sticking before it
    contact[30, 2] = False
    gap[_sub(30), 2] = np.nan
    # Rr (3): no contact before step 3 (not a loss), and a loss still open at the end
    contact[:3, 3] = False
    contact[55:, 3] = False
    phase = np.full(N, int(Phase.STANCE))
    phase[5:20] = int(Phase.STEP)
    phase[21:36] = int(Phase.LOAD)
    time = (np.arange(N) + 1) * DT
    return cl.Walk(
        time=time,
        contact=contact,
        normal=normal,
        tangential=tangential,
        phase=phase,
        leg=np.zeros(N, dtype=int),
        sub_time=np.arange(n_sub) * SUB,
        sub_z=np.full((n_sub, 4), 0.01),
        sub_vz=vz,
        sub_gap=gap,
        sub_force=force,
        sub_shoulder=np.full((n_sub, 4), 0.14),
        liftoff_margins=np.array([0.03, 0.029]),
        distance=0.012,
        sim_time=1.2,
    )


def test_contact_runs_leave_out_the_first_and_the_open_loss(cl) -> None:
    runs = cl.contact_runs(_walk(cl).contact)
    assert runs == [(0, 5, 15), (0, 23, 2), (2, 30, 1), (1, 40, 1), (1, 44, 1), (0, 50, 1)]


def test_classify_each_kind(cl) -> None:
    losses = {(x.leg, x.start): x for x in cl.classify(_walk(cl))}
    assert sorted(losses) == [(0, 23), (0, 50), (1, 40), (1, 44), (2, 30)]  # the swing is long
    bounce = losses[(0, 23)]
    assert (bounce.kind, bounce.steps, bounce.phase) == ("landing", 2, int(Phase.LOAD))
    assert bounce.air == pytest.approx(0.041) and bounce.lift
    sliding = losses[(1, 40)]
    assert sliding.kind == "sliding" and sliding.air == pytest.approx(0.001)
    assert not sliding.lift  # a numerical hop
    assert losses[(1, 44)].kind == "other"  # soon after a short loss, but no swing before it
    assert losses[(0, 50)].kind == "other"  # 0.6 s after the touch-down
    assert losses[(2, 30)].kind == "other"


def test_a_loss_just_below_the_cone_is_not_sliding(cl) -> None:
    walk = _walk(cl)
    walk.tangential[37:40, 1] = 0.28 * walk.normal[37:40, 1]
    kinds = {(x.leg, x.start): x.kind for x in cl.classify(walk)}
    assert kinds[(1, 40)] == "other"


def test_table_counts_the_classes_and_the_lifts(cl) -> None:
    walk = _walk(cl)
    row = cl.table(walk, cl.classify(walk))
    assert (row["liftoffs"], row["short_losses"]) == (2, 5)
    assert (row["sliding"], row["landing"], row["other"]) == (1, 1, 3)
    assert (row["sliding_lifts"], row["landing_lifts"], row["other_lifts"]) == (0, 1, 0)
    assert row["landing_by_phase"] == {"LOAD": 1}
    assert row["walk_speed"] == pytest.approx(0.01)
    assert row["min_liftoff_sm"] == pytest.approx(0.029)


def test_landing_is_measured_at_the_substeps(cl) -> None:
    walk = _walk(cl)
    (landing,) = cl.landings(walk, cl.classify(walk))
    assert landing.leg == 0 and landing.time == pytest.approx(0.406)
    assert landing.speed == pytest.approx(-0.4)
    assert landing.peak_force == pytest.approx(12.0)
    assert landing.penetration == pytest.approx(1e-5)
    assert landing.detection == pytest.approx(0.44 - DT - 0.406)  # Load's first action
    assert landing.lifts == 1
    summary = cl.landing_summary([landing])
    assert (summary["landings"], summary["bounced"]) == (1, 1)


def test_without_substeps_nothing_is_a_lift(cl) -> None:
    walk = _walk(cl)
    walk.sub_time = np.zeros(0)
    losses = cl.classify(walk)
    assert all(np.isnan(x.air) and not x.lift for x in losses)
    assert cl.landings(walk, losses) == []
