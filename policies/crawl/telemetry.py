"""What the walking controller did in its last tick (:class:`Telemetry`, thesis Figs. 5.3-5.6,
6.4): its phase and leg, the load coordinate, the margin and Alg. 3's band it planned, its error
code, counters and the pace. :mod:`policies.crawl.gait` re-exports it."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from policies.crawl.fsm import Error, Phase
from policies.crawl.planner import FL


@dataclass
class Telemetry:
    """What the controller did in its last tick (thesis Figs. 5.3-5.6, 6.4)."""

    phase: int = int(Phase.INIT)
    selected_leg: int = FL
    a_des: float = 0.0
    planned_sm: float = float("nan")
    z_max: float = float("nan")
    z_min: float = float("nan")
    error: int = int(Error.NONE)
    step_count: int = 0  # steps completed (Load ended)
    swing_retries: int = 0  # swings re-planned shorter because no ground was found (Fig. 4.21)
    slides: int = 0  # stance feet re-estimated in Move CoG or Unload: they slid off an edge
    slid_leg: int = -1  # the last of them (-1: none yet)
    gated_liftoffs: int = 0  # lift-offs after which the margin gate moved the CoG once more
    # Move CoG plans not at the SM threshold with the first trunk pitch: at a lower margin, a
    # level trunk or a shorter step (§4.4.4)
    fallback_plans: int = 0
    foot_replacements: int = 0  # feet stepped again further forward: the next leg had no plan
    load_lowerings: int = 0  # Loads that lowered the trunk: the landed foot was out of reach
    load_shares: int = 0  # Loads that ended at the most even share: a = 0 needed a pull
    replans: int = 0  # other stance feet re-placed first (policies.crawl.replan): neither had one
    contact_force: float = 0.0  # N, eq. 4.5 estimate on the swing leg
    command: float = 0.0  # m/s, the speed command read in the last Stance
    planned_speed: float = 0.0  # m/s, the pace planned for it (flat ground; 0: standing)
    pace_clamped: bool = False  # the command was above the fastest pace that holds the margin
    rough: bool = False  # the mapped ground is uneven: the pace is at most rough_max_speed
    unloading: bool = False  # in Move CoG: the overlapped unload ramp runs (unload_overlap)
    pose_des: np.ndarray = field(default_factory=lambda: np.zeros(4))
    task_des: np.ndarray = field(default_factory=lambda: np.zeros(4))  # [x_b, z_b, roll, pitch]
