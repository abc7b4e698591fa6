"""The state machine of Fig. 4.13 as data: phases, events, error codes and the transition table.

:class:`policies.crawl.gait.CrawlController` runs one handler per phase; a handler returns an
event (or None to stay), and :data:`TRANSITIONS` alone decides the next phase. The test
``test_transition_table_is_fig_4_13`` walks the table along :data:`FIG_4_13_CYCLE`.
"""

from __future__ import annotations

from enum import IntEnum
from types import MappingProxyType
from typing import Final


class Phase(IntEnum):
    """Locomotion phases of Fig. 4.13 (telemetry codes)."""

    INIT = 0  # §4.4.1
    STANCE = 1  # §4.4.2
    NEXT_LEG = 2  # §4.4.3, Alg. 1; one tick, in which Move CoG is also planned (eq. 4.4, Alg. 3)
    MOVE_COG = 3  # §4.4.4
    UNLOAD = 4  # §4.4.5
    STEP = 5  # §4.4.6, Fig. 4.21, eq. 4.5
    LOAD = 6  # §4.4.7
    STOP = 7  # holds the last equilibrium after an error (§4.4.4's "give an error code and stop")
    BALANCE = 8  # a transition asked for through ``CrawlController.balance`` (Sims. 1-2)


class Error(IntEnum):
    """Error codes (telemetry), each explained in docs/thesis-notes.md ("Error codes")."""

    NONE = 0
    HEIGHT_LIMITS = 1  # §4.4.4: Alg. 3's band is closed for every margin >= sm_min, step, pitch
    NO_GROUND = 2  # the swing foot found no ground, not even back where it lifted off
    EQUILIBRIUM = 3  # the virtual equilibrium has no solution (singular, unreachable)


# (phase, event) -> next phase. Events are what a phase's handler reports.
TRANSITIONS: Final = MappingProxyType(
    {
        Phase.INIT: {"posed": Phase.STANCE},
        Phase.STANCE: {"go": Phase.NEXT_LEG, "balance": Phase.BALANCE},
        Phase.BALANCE: {"done": Phase.STANCE},
        Phase.NEXT_LEG: {"planned": Phase.MOVE_COG, "no_band": Phase.STOP},
        Phase.MOVE_COG: {"reached": Phase.UNLOAD, "slid": Phase.MOVE_COG},
        Phase.UNLOAD: {"unloaded": Phase.STEP, "short": Phase.MOVE_COG, "slid": Phase.MOVE_COG},
        Phase.STEP: {"contact": Phase.LOAD, "retry": Phase.STEP, "no_ground": Phase.STOP},
        Phase.LOAD: {"loaded": Phase.STANCE},
        Phase.STOP: {},
    }
)
# Any phase but STOP: the virtual equilibrium of this tick has no solution.
NO_EQUILIBRIUM: Final[str] = "no_equilibrium"
# The error code a transition to STOP carries.
ERROR_OF_EVENT: Final = MappingProxyType(
    {
        "no_band": Error.HEIGHT_LIMITS,
        "no_ground": Error.NO_GROUND,
        NO_EQUILIBRIUM: Error.EQUILIBRIUM,
    }
)
# Fig. 4.13's main path: the events of one step and the phases they lead through.
FIG_4_13_CYCLE: Final[tuple[tuple[str, Phase], ...]] = (
    ("posed", Phase.STANCE),
    ("go", Phase.NEXT_LEG),
    ("planned", Phase.MOVE_COG),
    ("reached", Phase.UNLOAD),
    ("unloaded", Phase.STEP),
    ("contact", Phase.LOAD),
    ("loaded", Phase.STANCE),
)


def next_phase(phase: Phase, event: str) -> Phase:
    """The phase ``event`` leads to from ``phase`` (KeyError if the table has no such arrow)."""
    if event == NO_EQUILIBRIUM and phase != Phase.STOP:
        return Phase.STOP
    return TRANSITIONS[phase][event]
