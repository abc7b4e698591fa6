"""Parameters of the walking controller (thesis ch. 4): one home for every number it uses.

The planner's defaults (:mod:`policies.crawl.planner`) and :class:`GaitParams` read the module
constants below, so each number lives here once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Final

from bert_gym import observation, robot
from policies.crawl import drift

# Alg. 3 / Fig. 4.19: the longest leg the planner allows, as a fraction of l1 + l2 (the leg
# "must not reach" full extension, §1.3; at 1.0 the Jacobian of eq. 4.5 is singular).
REACH_FRACTION: Final[float] = 0.97
# Alg. 3's HitJointsLimits: distance kept from the Tab. 4.1 limits, rad.
JOINT_MARGIN: Final[float] = math.radians(3.0)
# Alg. 3's z_min (not in the thesis): every knee this far above the ground under its foot,
# m (the thigh's capsule; a knee on the floor carries the trunk, docs/thesis-notes.md)
KNEE_CLEARANCE: Final[float] = 0.005
# §4.4.4 recovery: where Alg. 3's band is closed the SM threshold is lowered in steps of this, m.
MARGIN_STEP: Final[float] = 0.001
# GaitParams.replan_search: how far Next leg's re-plan looks (policies.crawl.replan)
REPLAN_SEARCHES: Final[tuple[str, ...]] = ("first", "deep")

# The range [low, high] of each bounded GaitParams field (its units), checked at construction.
BOUNDS: Final[dict[str, tuple[float, float]]] = {
    "control_frequency": (1.0, 2000.0),
    "sm_threshold": (0.0, 0.09),
    "sm_min": (0.0, 0.09),
    "margin_step": (1e-4, 0.09),
    "step_length": (0.0, 0.3),
    "step_height": (0.0, 0.06),
    "body_height": (0.05, 0.16),
    "height_fraction": (-0.8, 0.8),
    "contact_threshold": (0.0, 20.0),
    "edge_threshold": (0.0, 20.0),
    "search_reserve": (0.0, 0.04),
    "approach_height": (0.0, 0.03),
    "reach_fraction": (0.5, 1.0),
    "swing_lift_end": (0.0, 1.0),
    "swing_forward_start": (0.0, 1.0),
    "swing_forward_end": (0.0, 1.0),
    "swing_lower_start": (0.0, 1.0),
    "pitch_gain": (0.0, 1.0),
    "max_pitch": (0.0, math.radians(30.0)),
    "replace_shift": (0.0, 0.05),
    "rough_max_speed": (0.0, 0.2),
    "rough_height": (0.0, 0.1),
    "max_replaces": (0, 10),
    "max_replans": (0, 10),
    "unload_overlap": (0.0, 1.0),
    "load_overlap": (0.0, 1.0),
    "load_start_slope": (0.0, 2.5),
    "attitude_gain": (0.0, 20.0),
    "attitude_limit": (0.0, math.radians(20.0)),
    "model_friction": (0.0, 1.0),
    "margin_gate": (0.0, 0.1),
    "slide_threshold": (0.0, 0.02),
}


@dataclass(frozen=True)
class GaitParams:
    """Parameters of the walking controller, with thesis-derived defaults.

    Times in s, lengths in m, forces in N, angles in rad. ``step_length`` (S: the swing foot
    lands S ahead of where it lifted off; Fig. 4.22 measures S from the shoulder instead, see
    docs/thesis-notes.md), ``sm_threshold`` and ``body_height`` come from the workspace
    analysis (``python -m policies.crawl.workspace``). The ``swing_*`` fractions shape the
    step trajectory of Fig. 4.21 as fractions of ``step_time``.
    """

    control_frequency: float = observation.CONTROL_FREQUENCY  # Hz, must match the env's
    sm_threshold: float = 0.03  # m, SM_threshold of §4.4.4 (thesis: 3 cm)
    sm_min: float = 0.026  # m, lowest margin accepted where Alg. 3's band is closed at 3 cm
    margin_step: float = MARGIN_STEP  # m, how the margin is lowered towards sm_min
    step_length: float = 0.05  # m, how far a swing foot moves forward (S, Fig. 4.22)
    step_height: float = 0.025  # m, swing foot clearance above its lift-off height
    body_height: float = 0.14  # m, z_b after Init, above the mean sole height
    # Where in Alg. 3's band (§4.4.4) Move CoG puts the body, in [-0.8, 0.8]: 0 the middle
    # (the thesis), +1 would be z_max, -1 z_min; height = middle + fraction (z_max - z_min) / 2
    height_fraction: float = 0.0
    init_time: float = 1.0  # s, Init transition to the nominal pose
    stance_time: float = 0.2  # s, settling in Stance before the next leg
    cog_speed: float = 0.1  # m/s, Move CoG speed (Fig. 3.1 uses 2 cm/s)
    min_move_time: float = 0.8  # s, shortest Move CoG transition
    unload_time: float = 0.6  # s, a: a_k -> -1 (§4.4.5; Sim. 2 uses 2 s)
    load_time: float = 0.6  # s, a: -1 -> 0 (§4.4.7)
    # Load's initial slope da/dt at contact, in units of 1 / load_time (a linear ramp's slope;
    # policies.crawl.hermite.quintic_launched): 0 the thesis' quintic (zero slope, §4.4.7); up
    # to 2.5 the ramp stays monotone; a stays -1 at the Step -> Load switch (issue 25)
    load_start_slope: float = 0.0
    step_time: float = 0.8  # s, nominal swing duration (lift, forward, lower)
    swing_lift_end: float = 0.3  # of step_time: the foot has risen by step_height
    swing_forward_start: float = 0.15  # of step_time: the foot starts moving along x
    swing_forward_end: float = 0.85  # of step_time: the foot is above its landing x
    swing_lower_start: float = 0.7  # of step_time: the foot starts down to its landing depth
    contact_threshold: float = 0.3  # N, f_z of eq. 4.5 that ends the step
    edge_threshold: float = 1.0  # N, |f| of eq. 4.5 that ends it on an edge (f mostly along x)
    landing_depth: float = 0.005  # m, the swing ends this far below the lift-off height
    search_reserve: float = 0.012  # m, below landing_depth Alg. 3 keeps the landing reachable
    max_descent: float = 0.04  # m, how far below its lift-off height the foot searches
    descent_speed: float = 0.03  # m/s, speed of the search below the lift-off height
    # m, Fig. 4.21's lowering ends this far above landing_depth, at rest, and the foot goes on
    # down at descent_speed (0: the thesis' swing; landing_depth: it stops at the lift-off
    # height, where level ground is, and touches down at descent_speed, issue 25)
    approach_height: float = 0.0
    retry_scales: tuple[float, ...] = (0.5, 0.0)  # of the step, for swings that found no ground
    rough_max_speed: float = 0.0045  # m/s, the fastest pace where the mapped ground is uneven
    rough_height: float = 0.003  # m, spread of the mapped soles' heights that counts as uneven
    replace_shift: float = 0.02  # m, how much further a foot is re-placed when the next has no plan
    max_replaces: int = 2  # re-placements in a row before error code 1
    # Where re-placing the last leg does not help either (issue 25, policies.crawl.replan): the
    # shifts (m along x, from where the foot stands) by which another stance foot may be
    # re-placed first, tried in order; () stops with error code 1 as the thesis does.
    replan_shifts: tuple[float, ...] = (-0.02, 0.02, -0.04, 0.04)
    max_replans: int = 3  # such re-placements in a row before error code 1
    # How far that search looks (REPLAN_SEARCHES, policies.crawl.replan): "first" re-places the
    # last leg further forward wherever the next has no plan, then takes the first re-placement
    # after which the blocked leg has one; "deep" re-places the last leg so only where it is
    # on the blocked leg's critical edge (Tab. 4.3), takes the re-placement that leaves the
    # blocked leg the largest margin, and looks two re-placements ahead where one does not do
    replan_search: str = "first"
    # and before any of them, the trunk pitches (rad, offsets from the feet's plane) a re-plan
    # tries for the leg that has no plan
    replan_pitches: tuple[float, ...] = tuple(math.radians(d) for d in (-3, 3, -6, 6, -9, 9))
    pitch_gain: float = 1.0  # trunk pitch / pitch of the stance feet's plane (0: level trunk)
    max_pitch: float = math.radians(12.0)  # rad, bound on the planned trunk pitch
    reach_fraction: float = REACH_FRACTION  # of l1 + l2, the longest leg Alg. 3 allows
    joint_margin: float = JOINT_MARGIN  # rad, kept from the Tab. 4.1 limits
    servo_kp: float | None = robot.SERVO_KP  # Nm/rad; None for actuation="ideal"
    follow_command: bool = True  # the speed command sets the pace (policies.crawl.pace)
    # where the mapped soles are even (spread <= rough_height), a command above the fastest
    # anchor walks the pace table's overlapped pace (issue 25, docs/gait-speed.md: 10 mm/s on
    # flat ground at SM >= 3 cm, but it costs margin on stairs and blocks; False: the anchors)
    flat_overlap: bool = False
    # Overlapped phases (policies.crawl.overlap; 0 = the thesis' Fig. 4.13 sequence):
    unload_overlap: float = 0.0  # of unload_time, in [0, 1]: Unload's ramp (§4.4.5) starts
    # this early, while Move CoG (§4.4.4) finishes; lift-off still with the CoG at its target
    load_overlap: float = 0.0  # of load_time, in [0, 1]: Load (§4.4.7) ends this early, the
    # next Move CoG (§4.4.4) brings the landed leg to its share while the CoG moves
    # Drift compensation for joint friction (thesis ch. 6, policies.crawl.drift): one of
    # "none", "attitude" (an attitude reference from the IMU), "friction" (the friction in the
    # controller's model) or "both"
    drift_compensation: str = "none"
    attitude_gain: float = 6.0  # 1/s, rate of the attitude offset per rad of IMU error
    attitude_limit: float = math.radians(6.0)  # rad, bound on each attitude offset
    model_friction: float = 0.0  # Nm, Coulomb friction per output shaft in the model
    # m: below this stability margin read from the sensors at Unload's end, the CoG moves once
    # more before the lift-off (policies.crawl.margin_gate, issue 25); 0: the thesis, no gate
    margin_gate: float = 0.0
    # m: a stance foot whose height the sensors put this far from the map in Move CoG or Unload
    # slid off an edge; it is re-estimated from the other feet and Move CoG planned again
    # (policies.crawl.slide, issue 25; 3 mm is about twenty times the largest difference on
    # flat ground, 0.14 mm, where it never fires); 0: the thesis, the map holds until the
    # next Next leg
    slide_threshold: float = 0.003

    def __post_init__(self) -> None:
        for name, (lo, hi) in BOUNDS.items():
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and lo <= value <= hi):
                raise ValueError(f"{name} must be in [{lo}, {hi}], got {value!r}")
        for name in (
            "init_time",
            "stance_time",
            "min_move_time",
            "unload_time",
            "load_time",
            "step_time",
            "cog_speed",
            "descent_speed",
            "max_descent",
        ):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0):
                raise ValueError(f"{name} must be > 0, got {value!r}")
        if not self.swing_forward_start < self.swing_forward_end:
            raise ValueError("swing_forward_start must be < swing_forward_end")
        if not self.swing_lift_end <= self.swing_lower_start < 1.0:
            raise ValueError("need swing_lift_end <= swing_lower_start < 1")
        for name in ("follow_command", "flat_overlap"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if self.replan_search not in REPLAN_SEARCHES:
            raise ValueError(
                f"replan_search must be one of {REPLAN_SEARCHES}, got {self.replan_search!r}"
            )
        if self.drift_compensation not in drift.COMPENSATIONS:
            raise ValueError(
                f"drift_compensation must be one of {drift.COMPENSATIONS}, "
                f"got {self.drift_compensation!r}"
            )
        if not all(isinstance(s, (int, float)) and abs(s) <= 0.1 for s in self.replan_shifts):
            raise ValueError(f"replan_shifts must be in [-0.1, 0.1] m, got {self.replan_shifts!r}")
        if not all(isinstance(a, (int, float)) and abs(a) <= 0.5 for a in self.replan_pitches):
            raise ValueError(
                f"replan_pitches must be in [-0.5, 0.5] rad, got {self.replan_pitches!r}"
            )
        if not all(0.0 <= s < 1.0 for s in self.retry_scales):
            raise ValueError(f"retry_scales must be in [0, 1), got {self.retry_scales!r}")
