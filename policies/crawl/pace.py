"""The speed command sets the pace (issue 10): commanded speed -> gait settings, and the SEA
model's natural frequencies that bound how short a transition may be.

Pure functions on numbers only (no simulator). :func:`pace` maps ``command_velocity`` (m/s) to
a :class:`Pace`: the :class:`policies.crawl.params.GaitParams` overrides of one measured pace
table (:data:`PACES`, from ``benchmarks/gait_speed.py``, flat ground, ``docs/gait-speed.md``)
interpolated so that the planned speed equals the command, 0 (or less) standing still, and the
command clamped to the fastest pace that holds the margin.

Natural frequencies (:func:`trunk_modes`, :func:`leg_modes`): a linearisation of the model of
``bert_gym/bert.py`` (thesis §1.3, eq. 3.9). Each joint has a spring ``k`` in series with the
servo's position loop ``kp`` (``k_s = k kp / (k + kp)``). With the feet pinned, a small trunk
motion ``g = (x, z, pitch)`` moves shoulder i by ``A_i g`` in its leg plane, and the leg
resists with the Cartesian stiffness ``K_i = J_i^-T k_s J_i^-1`` (``J_i`` the leg Jacobian of
Tab. 2.2, eq. 4.5's transpose) plus the geometric stiffness of the preload ``M g / 4`` per foot
(``-dJ^-T/dq tau``: the bent leg under load is softer; computed by differences of eq. 4.5, see
:func:`trunk_modes`). The trunk's stiffness is ``K = sum A_i^T K_i A_i`` and its modes solve
``det(K - w^2 M) = 0`` with ``M = diag(m, m, I_pitch)`` (the legs' masses lumped at the
shoulders); roll rocks about the ground line. The contact spring (1e6 N/m) is far stiffer and
left out. ``benchmarks/trunk_modes.py`` measures the modes in the simulator (within 5 %:
``docs/gait-speed.md``).

A quintic transition of amplitude ``D`` and duration ``T`` (§3.4) leaves a mode of angular
frequency ``w`` ringing with amplitude :func:`quintic_residual` ``<= 120 D / (w T)^3`` (the jump
of the quintic's jerk, ``60 D / T^3``, at both ends; exact value by the Duhamel integral). The
shortest transition that keeps the residual below a tolerance is :func:`min_transition_time`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np

from bert_gym import kinematics as kin
from bert_gym import robot as bert
from policies.crawl.params import BOUNDS, GaitParams

# --- natural frequencies -----------------------------------------------------------------------


def series_stiffness(k: float = bert.SPRING_STIFFNESS, kp: float | None = bert.SERVO_KP) -> float:
    """Joint stiffness of the spring ``k`` in series with the servo gain ``kp`` (Nm/rad)."""
    return k if kp is None else k * kp / (k + kp)


def nominal_leg(height: float, robot: bert.Robot = bert.THESIS) -> tuple[float, float]:
    """``(q1, q2)`` (rad) of a front leg of ``robot`` (its knee as ``robot.knee_signs`` says) with
    its foot centre ``height`` m below the shoulder (leg IK, eqs. 2.9-2.15). Rear legs mirror it
    (same stiffness)."""
    q = kin.leg_ik(0.0, -height, robot.knee_signs[0], robot)
    return float(q[0]), float(q[1])


def _leg_plane_forces(
    g: np.ndarray, height: float, theta: np.ndarray, ratio: float, robot: bert.Robot = bert.THESIS
) -> np.ndarray:
    """Net ground wrench ``[F_x, F_z, M_pitch]`` (N, N, Nm about B, world) on the trunk of pose
    ``g = (x, z, pitch)`` (m, m, rad; 0 = nominal) with the feet pinned under ``robot``'s nominal
    shoulders ``height`` m below them and the motors at ``theta`` (8, rad). The motors give way
    by ``1 - ratio`` of each joint's motion (the servo in series with the spring)."""
    x, z, pitch = g
    c, s = math.cos(pitch), math.sin(pitch)
    rot = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])  # R_y(pitch)
    body = np.array([x, 0.0, z])
    shoulders = kin.constants(robot).shoulders
    feet = shoulders + np.array([0.0, 0.0, -height])  # world, pinned
    rel_body = (feet - body) @ rot  # rows: R^T (p - B)
    q = kin.feet_ik(rel_body, robot=robot)
    q0 = kin.feet_ik(shoulders + np.array([0.0, 0.0, -height]), robot=robot)
    motors = theta + (1.0 - ratio) * (q - q0)
    forces = kin.ground_forces(motors, q, 0.0, pitch, robot)  # heading frame
    total = forces.sum(axis=0)
    arms = feet - body
    moment_y = float(np.sum(arms[:, 2] * forces[:, 0] - arms[:, 0] * forces[:, 2]))
    return np.array([total[0], total[2], moment_y])


def trunk_modes(
    body_height: float = 0.14, robot: bert.Robot = bert.THESIS, actuation: str = "sea"
) -> dict[str, float]:
    """Natural frequencies (Hz) of ``robot``'s trunk on its four leg springs, feet under the
    shoulders.

    ``body_height`` (m): shoulders above the soles (``GaitParams.body_height``). Returns
    ``{"surge", "heave", "pitch", "roll"}``. Surge, heave and pitch: the planar model of the
    module docstring, its stiffness by central differences of the legs' ground forces (eq. 4.5,
    so the load's geometric stiffness is in it: it halves the surge stiffness) with the trunk's
    CoG at B. Roll: the legs are planar (stiff sideways), so the trunk rocks about the ground
    line on the vertical leg stiffness ``k_z`` (from the heave row):
    ``K = 4 k_z (L_HH/2)^2 - m g h`` against ``I_roll + m h^2`` (``h``: B above the soles).
    The joints are ``robot``'s springs ``k`` in series with its servos ``servo_kp``
    (``actuation="ideal"``: the springs alone).
    """
    k, kp = robot.spring_stiffness, _servo_kp(robot, actuation)
    height = body_height - robot.foot_radius  # shoulder to foot centre
    ratio = series_stiffness(k, kp) / k
    feet_rel = kin.constants(robot).shoulders + np.array([0.0, 0.0, -height])
    q0 = kin.feet_ik(feet_rel, robot=robot)
    weight = np.zeros((bert.N_LEGS, 2))
    mass = robot.total_mass
    weight[:, 1] = mass * bert.GRAVITY / bert.N_LEGS  # f_z on every foot
    tau = kin.torques_from_foot_forces(q0, weight, robot=robot)
    tau = tau + kin.leg_gravity_torques(q0, robot=robot)
    theta0 = q0 + tau / k
    steps = np.array([1e-5, 1e-5, 1e-4])
    stiffness = np.zeros((3, 3))
    for j in range(3):
        d = np.zeros(3)
        d[j] = steps[j]
        plus = _leg_plane_forces(d, height, theta0, ratio, robot)
        minus = _leg_plane_forces(-d, height, theta0, ratio, robot)
        stiffness[:, j] = -(plus - minus) / (2 * steps[j])
    m_leg = robot.thigh_mass + robot.shank_mass
    lx, ly, lz = robot.trunk_size
    half_length, half_width = robot.body_length / 2, robot.body_width / 2
    i_pitch = robot.trunk_mass * (lx**2 + lz**2) / 12 + 4 * m_leg * half_length**2
    i_roll = robot.trunk_mass * (ly**2 + lz**2) / 12 + 4 * m_leg * half_width**2
    w2 = np.linalg.eigvals(np.linalg.solve(np.diag([mass, mass, i_pitch]), stiffness)).real
    hz = np.sqrt(np.maximum(w2, 0.0)) / (2 * math.pi)
    # name the modes by the axis that dominates each eigenvector's kinetic energy
    _, vectors = np.linalg.eig(np.linalg.solve(np.diag([mass, mass, i_pitch]), stiffness))
    energy = np.abs(vectors.real) ** 2 * np.array([mass, mass, i_pitch])[:, None]
    names = ("surge", "heave", "pitch")
    out = {names[int(np.argmax(energy[:, i]))]: float(hz[i]) for i in range(3)}
    k_z = stiffness[1, 1] / bert.N_LEGS
    h = height + robot.foot_radius
    k_roll = bert.N_LEGS * k_z * half_width**2 - mass * bert.GRAVITY * h
    out["roll"] = math.sqrt(max(k_roll, 0.0) / (i_roll + mass * h**2)) / (2 * math.pi)
    return {name: out.get(name, float("nan")) for name in ("surge", "heave", "pitch", "roll")}


def leg_modes(
    body_height: float = 0.14, robot: bert.Robot = bert.THESIS, actuation: str = "sea"
) -> dict[str, float]:
    """Natural frequencies (Hz) of a swing leg of ``robot`` on its two springs, trunk and servos
    held.

    Thigh and shank are uniform rods (masses of §1.3, the foot's mass in the shank) with the
    output shafts' armature; the coordinates are ``(q1, q2)`` of the belt coupling, each on its
    own spring (``K = k_s I``, the spring in series with the servo as in :func:`trunk_modes`).
    Returns ``{"leg_slow", "leg_fast"}``.
    """
    q1, q2 = nominal_leg(body_height - robot.foot_radius, robot)
    l1, l2, m1, m2 = robot.thigh_length, robot.shank_length, robot.thigh_mass, robot.shank_mass
    arm = robot.joint_armature
    m11 = m1 * l1**2 / 3 + m2 * l1**2 + arm
    m22 = m2 * l2**2 / 3 + arm
    m12 = m2 * l1 * l2 / 2 * math.cos(q1 - q2)
    inertia = np.array([[m11, m12], [m12, m22]])
    k_s = series_stiffness(robot.spring_stiffness, _servo_kp(robot, actuation))
    w2 = np.linalg.eigvals(np.linalg.solve(inertia, k_s * np.eye(2))).real
    hz = np.sort(np.sqrt(w2)) / (2 * math.pi)
    return {"leg_slow": float(hz[0]), "leg_fast": float(hz[1])}


def _servo_kp(robot: bert.Robot, actuation: str) -> float | None:
    """``robot``'s servo gain (Nm/rad) under ``actuation`` ("sea"; "ideal": None, no servo)."""
    if actuation not in ("sea", "ideal"):
        raise ValueError(f"actuation must be 'sea' or 'ideal', got {actuation!r}")
    return robot.servo_kp if actuation == "sea" else None


def quintic_residual(duration: float, frequency: float, amplitude: float = 1.0) -> float:
    """Amplitude (units of ``amplitude``) an undamped mode of ``frequency`` Hz rings with after
    a quintic transition (§3.4, rest to rest) of ``amplitude`` in ``duration`` s.

    Duhamel: for ``e'' + w^2 e = -u''``, the free oscillation after the transition has amplitude
    ``|int_0^T u''(t) exp(i w t) dt| / w``.
    """
    w = 2 * math.pi * frequency
    tau = np.linspace(0.0, 1.0, 4001)
    acc = amplitude / duration**2 * (60 * tau - 180 * tau**2 + 120 * tau**3)
    phase = np.exp(1j * w * duration * tau)
    integral = np.trapezoid(acc * phase, dx=duration / (len(tau) - 1))
    return float(abs(integral) / w)


def min_transition_time(amplitude: float, frequency: float, tolerance: float) -> float:
    """Shortest quintic duration (s) whose residual ringing, bounded by its envelope
    ``120 amplitude / (w T)^3``, stays within ``tolerance`` (same unit as ``amplitude``)."""
    if amplitude <= 0 or tolerance <= 0 or frequency <= 0:
        raise ValueError("amplitude, tolerance and frequency must be > 0")
    return (120.0 * amplitude / tolerance) ** (1.0 / 3.0) / (2 * math.pi * frequency)


# --- the pace table ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Pace:
    """The gait a speed command asks for.

    ``command`` the speed asked for and ``planned`` the one this pace is expected to walk (m/s,
    flat ground; ``planned < command`` when clamped); ``walking`` False means stand still in a
    four-foot stance; ``overrides`` are :class:`GaitParams` overrides for ``CrawlPolicy``.
    """

    command: float
    planned: float
    walking: bool
    clamped: bool
    overrides: dict[str, Any] = field(default_factory=dict)


# Measured anchors (benchmarks/gait_speed.py, flat, seed 0, steady speed over whole gait cycles
# in t = 20-60 s, min true SM at every lift-off; docs/gait-speed.md): (m/s, overrides), sorted
# by speed, each parameter monotone along the list. Move CoG, bound by the surge mode (1.8 Hz),
# is shortened last and least; Unload (ends at lift-off) is kept at 0.6 s; the stride grows
# within what Alg. 3 plans (the workspace allows S = 8 cm at a 3.5 cm pattern margin). A 0.4 s
# swing ends its forward motion before it lowers (``swing_forward_end`` 0.7): decelerating
# the leg while it comes down loads the springs by up to 0.3 N, which eq. 4.5 reads as ground
# contact 1-2 cm above it (measured: 7 of 25 landings at 0.85; none at 0.7).
_FAST = {"stance_time": 0.1, "load_time": 0.3, "step_time": 0.4, "swing_forward_end": 0.7}
PACES: Final[tuple[tuple[float, dict[str, Any]], ...]] = (
    (0.00393, {}),  # thesis defaults: min SM 3.01 cm
    (0.00586, _FAST | {"step_length": 0.06}),  # min SM 2.99 cm
    (0.00700, _FAST | {"step_length": 0.07}),  # min SM 2.92 cm
    (0.00814, _FAST | {"step_length": 0.08}),  # min SM 2.98 cm
)  # cog_speed 0.12 on top: 8.28 mm/s at 2.89 cm, below the 2.9 cm the pace must hold
# The settings the speed-margin picture marks (the anchors of the mapping).
CANDIDATES: Final[tuple[dict[str, Any], ...]] = tuple(o for _, o in PACES)
MAX_SPEED: Final[float] = PACES[-1][0]  # m/s, the fastest pace that holds SM >= 2.9 cm
DEADBAND: Final[float] = 1e-4  # m/s, commands at or below this stand still
# The GaitParams fields a pace sets.
PACE_FIELDS: Final[tuple[str, ...]] = (
    "stance_time",
    "step_length",
    "cog_speed",
    "min_move_time",
    "unload_time",
    "load_time",
    "step_time",
    "swing_forward_end",
)
_THESIS: Final[GaitParams] = GaitParams()
_DEFAULTS: Final[dict[str, Any]] = {name: getattr(_THESIS, name) for name in PACE_FIELDS}
SLOW_PERIOD: Final[float] = 3.30  # s, the measured step period of the slowest anchor


def _filled(overrides: dict[str, Any]) -> dict[str, float]:
    return {name: float(overrides.get(name, value)) for name, value in _DEFAULTS.items()}


def pace(
    command: float,
    anchors: tuple[tuple[float, dict[str, Any]], ...] = PACES,
    slow_period: float = SLOW_PERIOD,
) -> Pace:
    """The gait for ``command`` (m/s forward, the observation's ``command_velocity``) from the
    pace table ``anchors`` (the thesis' Bert's :data:`PACES` by default; another robot's:
    :class:`policies.crawl.pace_tables.PaceTable`) whose slowest anchor has the step period
    ``slow_period`` (s).

    * ``command <= DEADBAND``: stand (``walking`` False, ``planned`` 0; ``overrides`` are the
      slowest pace's, so that a later command changes only what it must).
    * up to the slowest anchor (3.9 mm/s in :data:`PACES`): its gait with a longer dwell in
      Stance (``stance_time``), which adds a settled pause and keeps the margin; speed
      ``v0 P0 / (P0 + dwell)`` with the measured step period ``P0`` (``slow_period``).
    * between anchors: every parameter interpolated linearly at the fraction of the speed
      interval the command lies at (planned speed = command).
    * above the fastest anchor (:data:`MAX_SPEED` in :data:`PACES`): clamped to it
      (``clamped``; ``planned`` = that anchor's speed).

    The overrides hold only parameters that differ from the thesis defaults' values.
    """
    v = float(command)
    if not math.isfinite(v):
        raise ValueError(f"command must be finite, got {command!r}")
    if v <= DEADBAND:
        return Pace(v, 0.0, False, False, _trimmed(_filled(anchors[0][1])))
    speeds = [s for s, _ in anchors]
    top = speeds[-1]
    if v >= top:
        return Pace(v, top, True, v > top, _trimmed(_filled(anchors[-1][1])))
    if v <= speeds[0]:
        values = _filled(anchors[0][1])
        values["stance_time"] += slow_period * (speeds[0] / v - 1.0)
        return Pace(v, v, True, False, _trimmed(values))
    i = int(np.searchsorted(speeds, v)) - 1
    lam = (v - speeds[i]) / (speeds[i + 1] - speeds[i])
    lo, hi = _filled(anchors[i][1]), _filled(anchors[i + 1][1])
    values = {name: (1.0 - lam) * lo[name] + lam * hi[name] for name in _DEFAULTS}
    return Pace(v, v, True, False, _trimmed(values))


# The overlapped phases' GaitParams fields (policies.crawl.overlap), which a pace sets only on
# even ground (OverlappedPace).
OVERLAP_FIELDS: Final[tuple[str, ...]] = ("unload_overlap", "load_overlap")


@dataclass(frozen=True)
class OverlappedPace:
    """A table's fastest anchor with the overlapped phases (:mod:`policies.crawl.overlap`),
    walked only where the mapped ground is even (``GaitParams.flat_overlap``).

    ``speed`` (m/s) and ``period`` (s, one step) are what the fastest anchor walks on flat
    ground with ``overlaps`` (:data:`OVERLAP_FIELDS` -> fraction in (0, 1]). The overlaps are
    never interpolated from 0: between the fastest anchor and ``speed`` the pace is this gait
    with a longer dwell in Stance (docs/gait-speed.md: the margin is not monotone in the
    overlap, a dwell keeps it). Invalid values raise ``ValueError`` naming the entry.
    """

    speed: float
    period: float
    overlaps: dict[str, float]

    def __post_init__(self) -> None:
        for name, value in (("speed", self.speed), ("period", self.period)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"overlapped {name} must be finite and > 0, got {value!r}")
        for name, value in self.overlaps.items():
            if name not in OVERLAP_FIELDS:
                raise ValueError(f"overlapped overlaps take {OVERLAP_FIELDS}, got {name!r}")
            if not (isinstance(value, (int, float)) and 0.0 < value <= 1.0):
                raise ValueError(f"overlapped {name} must be in (0, 1], got {value!r}")


# Measured (benchmarks/gait_speed.py --grid overlap, flat, seed 0, steady in t = 20-60 s;
# docs/gait-speed.md): the fastest anchor with Unload begun 0.8 of its time early and Load
# ended 0.5 early walks 11.42 mm/s, one step in 1.81 s, min SM 3.08 cm at every lift-off.
OVERLAPPED: Final[OverlappedPace] = OverlappedPace(
    0.01142, 1.81, {"unload_overlap": 0.8, "load_overlap": 0.5}
)


def overlapped_pace(
    command: float,
    anchors: tuple[tuple[float, dict[str, Any]], ...] = PACES,
    slow_period: float = SLOW_PERIOD,
    overlapped: OverlappedPace = OVERLAPPED,
) -> Pace:
    """The gait for ``command`` (m/s) on even ground: :func:`pace` up to the fastest of
    ``anchors`` (``slow_period``: the slowest one's step period, s); above it the fastest
    anchor with ``overlapped``'s overlaps and a dwell in Stance that walks ``command``
    (``v P / (P + dwell)``, as below the slowest anchor), clamped at ``overlapped.speed``. The
    overlaps are in the returned overrides."""
    top = anchors[-1][0]
    v = float(command)
    if not (math.isfinite(v) and v > top):
        return pace(v, anchors, slow_period)
    values = _filled(anchors[-1][1])
    planned = min(v, overlapped.speed)
    values["stance_time"] += overlapped.period * (overlapped.speed / planned - 1.0)
    overrides = _trimmed(values) | dict(overlapped.overlaps)
    return Pace(v, planned, True, v > overlapped.speed, overrides)


def _trimmed(values: dict[str, float]) -> dict[str, Any]:
    """``values`` without the entries equal to the defaults, rounded to 1e-6 (s, m, m/s)."""
    return {
        name: round(value, 6)
        for name, value in values.items()
        if abs(value - _DEFAULTS[name]) > 1e-9
    }


def pace_values(chosen: Pace, pinned: frozenset[str] = frozenset()) -> dict[str, float]:
    """Every :data:`PACE_FIELDS` value of ``chosen`` (s, m, m/s) but those in ``pinned``: its
    overrides on top of the thesis defaults. What :class:`policies.crawl.gait.CrawlController`
    walks with; the overlaps of an :func:`overlapped_pace` too (:data:`OVERLAP_FIELDS`)."""
    values = {name: v for name, v in _filled(chosen.overrides).items() if name not in pinned}
    overlaps = {k: float(chosen.overrides[k]) for k in OVERLAP_FIELDS if k in chosen.overrides}
    return values | overlaps


# --- the gait-level residual's requests (CrawlController.request_gait) ---------------------------


@dataclass(frozen=True)
class GaitRequest:
    """One entry of a gait request (:meth:`policies.crawl.gait.CrawlController.request_gait`)
    and of the gait-level residual's action (``policies.learning.residual``).

    ``name`` is the request's keyword, ``fields`` the :class:`GaitParams` fields it changes
    (none: the speed the pace is planned for). A *factor* (``exponent`` set) scales them by a
    request in ``(0, high]`` (neutral 1); the residual's entry ``g`` in [-1, 1] asks for
    ``2^(exponent g)``. A *fraction* (``exponent`` None) is a request in ``[low, high]``
    (neutral 0); the residual asks for ``g`` clipped to that range. ``optional``: the residual
    env has the entry only with ``gait_<name>=True``.
    """

    name: str
    fields: tuple[str, ...]
    exponent: float | None
    low: float
    high: float
    optional: bool = False

    @property
    def neutral(self) -> float:
        """The request that leaves the gait as it is: 1 for a factor, 0 for a fraction."""
        return 0.0 if self.exponent is None else 1.0

    def of_action(self, g: float) -> float:
        """The request a residual action entry ``g`` (in [-1, 1]) asks for."""
        if self.exponent is None:
            return float(min(max(g, self.low), self.high))
        return float(2.0 ** (self.exponent * g))


# The entries in the residual action's order. ``overlap`` o > 0 puts the overlaps of GaitParams
# (policies.crawl.overlap) on the plateau measured on flat ground (OVERLAP_PLATEAU), at least
# what the pace has; 0 leaves them as the pace has them. ``height`` h sets where in Alg. 3's band
# Move CoG puts the body (GaitParams.height_fraction = HEIGHT_REQUEST_RANGE h; 0, the band's
# middle, is the thesis).
GAIT_REQUESTS: Final[tuple[GaitRequest, ...]] = (
    GaitRequest("speed", (), exponent=1.0, low=0.0, high=4.0),
    GaitRequest("sm_threshold", ("sm_threshold",), exponent=0.2, low=0.0, high=4.0),
    GaitRequest("step_length", ("step_length",), exponent=0.25, low=0.0, high=4.0),
    GaitRequest("overlap", ("unload_overlap", "load_overlap"), None, 0.0, 1.0, optional=True),
    GaitRequest("height", ("height_fraction",), None, -1.0, 1.0, optional=True),
)
GAIT_REQUEST_FIELDS: Final[tuple[str, ...]] = tuple(r.name for r in GAIT_REQUESTS)
_REQUESTS: Final[dict[str, GaitRequest]] = {r.name: r for r in GAIT_REQUESTS}
# (low, high) of each overlap at o -> 0 and o = 1 (docs/gait-speed.md: unload 0.75-0.9 with
# load 0.5 hold SM >= 2.98 cm, unload 0.25-0.65 lose margin)
OVERLAP_PLATEAU: Final[dict[str, tuple[float, float]]] = {
    "unload_overlap": (0.75, 0.9),
    "load_overlap": (0.5, 0.5),
}
HEIGHT_REQUEST_RANGE: Final[float] = BOUNDS["height_fraction"][1]  # height_fraction at h = 1


def check_request(factors: dict[str, Any]) -> dict[str, float]:
    """``factors`` validated against :data:`GAIT_REQUESTS` (a factor in ``(0, high]``, a
    fraction in ``[low, high]``); the neutral ones dropped, so that a neutral request leaves
    the gait exactly as it is."""
    unknown = set(factors) - set(GAIT_REQUEST_FIELDS)
    if unknown:
        raise ValueError(f"request_gait takes {GAIT_REQUEST_FIELDS}, got unknown {sorted(unknown)}")
    out = {}
    for name, value in factors.items():
        entry = _REQUESTS[name]
        lo, hi = entry.low, entry.high
        fraction = entry.exponent is None
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        if not (number and (lo <= value <= hi if fraction else lo < value <= hi)):
            bounds = f"[{lo:g}, {hi:g}]" if fraction else f"({lo:g}, {hi:g}]"
            raise ValueError(f"request_gait {name} must be in {bounds}, got {value!r}")
        if value != entry.neutral:
            out[name] = float(value)
    return out


def requested_values(values: dict[str, float], base: Any, request: dict[str, float]) -> dict:
    """``values`` (GaitParams overrides) with ``request`` applied to the fields of its entries
    (:data:`GAIT_REQUESTS`), each from its value in ``values`` or else ``base``'s (a
    GaitParams): a factor scales its field, rounded to 1 mm so that the foot pattern of each
    is planned once (``planner.feasible_landing_offsets`` is cached) and capped at GaitParams'
    bound, and ``sm_min`` follows a lower threshold down; an ``overlap`` ``o`` > 0 raises each
    overlap to at least ``low + o (high - low)`` of :data:`OVERLAP_PLATEAU`; a ``height``
    ``h`` sets ``height_fraction`` to ``HEIGHT_REQUEST_RANGE h`` (not a pace field: the pace
    neither pins nor resets it). ``speed`` has no field: it scales the pace's command."""
    out = dict(values)
    for entry in GAIT_REQUESTS:
        if entry.name in request:
            for name in entry.fields:
                current = out.get(name, getattr(base, name))
                out[name] = _requested(entry, name, current, request[entry.name])
    if "sm_threshold" in out:
        out["sm_min"] = min(base.sm_min, out["sm_threshold"])
    return out


def _requested(entry: GaitRequest, name: str, current: float, value: float) -> float:
    """The GaitParams field ``name`` at ``current`` with the request ``value`` of ``entry``."""
    if entry.exponent is not None:  # a factor
        return round(min(current * value, BOUNDS[name][1]), 3)
    if name in OVERLAP_PLATEAU:
        low, high = OVERLAP_PLATEAU[name]
        return round(max(current, low + value * (high - low)), 6)
    return BOUNDS[name][1] * value  # the field's range, symmetric, scaled
