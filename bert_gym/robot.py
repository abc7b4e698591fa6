"""Bert's physical parameters: the single source of truth.

Every number the model, the kinematics, the environment and the controller use lives here,
with its unit and its source. The robot is a value: :class:`Robot`, a frozen dataclass of every
physical parameter, whose default instance :data:`THESIS` is the thesis' Bert; the module-level
names below (``M_TRUNK``, ``SPRING_STIFFNESS``, ...) are that instance's numbers, kept for the
code that reads the nominal robot. :data:`PRESETS` names the robots the env's ``robot=`` takes,
:func:`resolve` turns such an argument into a :class:`Robot`. Sources:

* thesis: Y. Federigi, *Balancing and Static Walking Control for a Compliantly Actuated
  Quadruped Exploiting System Inherent Elasticities*, DLR-IB-RM-OP-2017-229 (2017).
* datasheet: Savox SV-1270TG servo at 7.4 V (about 3.43 Nm stall, 0.11 s/60°).
* probe: a feasibility probe of this model made while planning it (its findings and the tests
  that hold them: ``docs/model.md``).
* choice: a modelling decision of this project, explained in ``docs/model.md``.
* raffin2023: A. Raffin, D. Seidel, J. Kober, A. Albu-Schäffer, J. Silvério, F. Stulp,
  *Learning to Exploit Elastic Actuators for Quadruped Locomotion*, ICRA 2023
  (arXiv:2209.07171), on the later hardware of DLR's bert.

Conventions (thesis Tab. 2.1-2.2, checked against MuJoCo in ``tests/test_kinematics_sim.py``):
the body frame B sits at the centre of the shoulder/hip rectangle, x forward, y left, z up.
All leg joints are hinges about +y. ``q1`` is the hip angle of the thigh relative to the trunk,
``q2 = q1 + knee`` is the shank angle relative to the trunk (the belt coupling of §1.3).
A positive angle swings the foot backwards (towards -x). Legs are ordered as in the thesis:
Fr, Fl, Rl, Rr (front-right, front-left, rear-left, rear-right), and vectors of joint or motor
angles are ``[q1_Fr, q2_Fr, q1_Fl, q2_Fl, q1_Rl, q2_Rl, q1_Rr, q2_Rr]`` (thesis §2.1).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from types import MappingProxyType
from typing import Any, Final

import numpy as np

from terrains.params import check_number

# --- legs and joint limits (the mechanism: the same in every preset) ------------------------
LEG_NAMES: Final[tuple[str, ...]] = ("Fr", "Fl", "Rl", "Rr")  # thesis §2.1 order
N_LEGS: Final[int] = 4
N_JOINTS: Final[int] = 8  # two output shafts (q1, q2) per leg
IS_FRONT: Final[tuple[bool, ...]] = (True, True, False, False)
GRAVITY: Final[float] = 9.81  # m/s^2

# Joint limits, thesis Tab. 4.1 (rad). The knee is q2 - q1. Under this project's sign
# convention the inner knee limit of a front leg is the negative one (Tab. 4.2 prints it with the
# opposite sign, see docs/thesis-notes.md); the knee range is symmetric, so Tab. 4.1's numbers
# hold unchanged. They bound the action space, so they are not per-robot parameters.
HIP_RANGE_FRONT: Final[tuple[float, float]] = (math.radians(-120.0), math.radians(60.0))
HIP_RANGE_REAR: Final[tuple[float, float]] = (math.radians(-60.0), math.radians(120.0))
KNEE_RANGE: Final[tuple[float, float]] = (math.radians(-120.0), math.radians(120.0))
# Knee-inside configuration (thesis ch. 6): sign of the knee angle q2 - q1 per leg.
KNEE_INSIDE_SIGN: Final[tuple[int, ...]] = (-1, -1, +1, +1)
KNEES: Final[tuple[str, ...]] = ("inside", "outside")  # Robot.knee (thesis ch. 6, Tab. 2.3)

# --- nominal stance (probe, thesis ch. 6) -------------------------------------------------------
NOMINAL_SHOULDER_HEIGHT: Final[float] = 0.12  # m, shoulders above the foot centres at reset


def hip_range(leg: int) -> tuple[float, float]:
    """Hip joint range [min, max] of leg ``leg`` (0..3, thesis order), rad (Tab. 4.1)."""
    return HIP_RANGE_FRONT if IS_FRONT[leg] else HIP_RANGE_REAR


def _param(
    default: Any, unit: str, source: str, low: float, high: float, geometry: bool = False
) -> Any:
    """A :class:`Robot` field: its default (the thesis' Bert), unit, source and allowed range
    ``[low, high]`` (per component for vectors). ``geometry``: changing it changes the MJCF's
    bodies and sites, so a compiled model cannot be edited in place (``bert_gym.randomize``)."""
    meta = {"unit": unit, "source": source, "range": (low, high), "geometry": geometry}
    return field(default=default, metadata=MappingProxyType(meta))


@dataclass(frozen=True)
class Robot:
    """Every physical parameter of Bert, with unit, source and allowed range (field metadata).

    The default instance, :data:`THESIS`, is the thesis' robot (§1.3, ch. 5, the servo
    datasheet and this project's documented choices). A Robot is validated when it is made: a
    value outside its range raises ``ValueError`` naming the field and the range. Vectors
    (``com_offset``, ``trunk_size``) are stored as tuples of floats.
    """

    # --- series-elastic actuation, thesis §1.3 and the servo datasheet -----------------------
    spring_stiffness: float = _param(1.75, "Nm/rad", "thesis §1.3", 0.1, 50.0)
    spring_damping: float = _param(0.03, "Nm s/rad", "choice (probe: 0.02-0.05)", 0.0, 1.0)
    servo_kp: float = _param(40.0, "Nm/rad", "choice: not published", 1.0, 2000.0)
    servo_stall_torque: float = _param(3.43, "Nm", "datasheet, Savox SV-1270TG 7.4 V", 0.1, 50.0)
    servo_no_load_speed: float = _param(
        math.radians(60.0) / 0.11, "rad/s", "datasheet: 0.11 s/60 deg", 0.5, 100.0
    )
    servo_rotor_inertia: float = _param(2e-4, "kg m^2", "choice: reflected rotor", 1e-7, 1e-2)
    servo_rotor_mass: float = _param(1e-4, "kg", "choice: token, taken off the trunk", 1e-6, 0.01)
    joint_friction: float = _param(0.0, "Nm", "choice: Coulomb, output shafts", 0.0, 1.0)
    joint_damping: float = _param(0.002, "Nm s/rad", "choice: shaft bearings", 0.0, 1.0)
    joint_armature: float = _param(1e-5, "kg m^2", "choice: shaft and pulley", 1e-8, 1e-2)
    # --- masses, thesis §1.3 ------------------------------------------------------------------
    trunk_mass: float = _param(2.2, "kg", "thesis §1.3 (incl. servos, electronics)", 0.2, 20.0)
    thigh_mass: float = _param(0.05, "kg", "thesis §1.3, per thigh", 0.001, 2.0)
    shank_mass: float = _param(0.03, "kg", "thesis §1.3, per shank incl. foot", 0.001, 2.0)
    com_offset: tuple[float, float, float] = _param(
        (0.0, 0.0, 0.0), "m", "choice: the trunk's CoM at B", -0.05, 0.05
    )
    # --- contact, thesis ch. 5 ------------------------------------------------------------------
    friction: float = _param(0.3, "1", "thesis ch. 5: foot-ground Coulomb", 0.01, 3.0)
    contact_stiffness: float = _param(1e6, "N/m", "thesis ch. 5, per foot", 1e3, 1e8)
    contact_damping: float = _param(2000.0, "N s/m", "thesis ch. 5, per foot", 0.0, 1e5)
    # --- geometry, thesis §1.3 (a changed value needs a rebuilt model) -------------------------
    thigh_length: float = _param(0.08, "m", "thesis §1.3, l1", 0.04, 0.2, geometry=True)
    shank_length: float = _param(0.08, "m", "thesis §1.3, l2", 0.04, 0.2, geometry=True)
    body_length: float = _param(0.30, "m", "thesis §1.3, hip to shoulder", 0.1, 1.0, True)
    body_width: float = _param(0.18, "m", "thesis §1.3, hip to hip", 0.05, 0.6, geometry=True)
    foot_radius: float = _param(
        0.010, "m", "choice: the thesis' feet are points", 0.001, 0.03, True
    )
    leg_radius: float = _param(0.007, "m", "choice: leg capsules", 0.001, 0.03, geometry=True)
    trunk_size: tuple[float, float, float] = _param(
        (0.34, 0.14, 0.05), "m", "choice: trunk box", 0.01, 1.0, geometry=True
    )
    knee: str = field(
        default="inside",
        metadata=MappingProxyType(
            {"unit": "", "source": "thesis ch. 6", "choices": KNEES, "geometry": True}
        ),
    )

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, _checked(f, getattr(self, f.name)))
        reach = self.thigh_length + self.shank_length
        if reach < NOMINAL_SHOULDER_HEIGHT + 0.005:
            raise ValueError(
                f"robot: thigh_length + shank_length must be at least "
                f"{NOMINAL_SHOULDER_HEIGHT + 0.005:g} m (the nominal stance stands the shoulders "
                f"{NOMINAL_SHOULDER_HEIGHT} m above the feet), got {reach:g} m"
            )

    def __reduce__(self) -> tuple[Any, tuple[tuple[Any, ...]]]:
        """Pickle and copy by value, and a copy of the thesis' Bert is :data:`THESIS` itself:
        the nominal robot's fast paths (``robot is THESIS``) survive ``copy.deepcopy`` and the
        evaluation's process pools."""
        return (_rebuilt, (tuple(getattr(self, name) for name in FIELDS),))

    def validate(self) -> Robot:
        """This robot, checked again (every field in its range); ``ValueError`` otherwise."""
        return dataclasses.replace(self)

    def with_overrides(self, overrides: Mapping[str, Any]) -> Robot:
        """A copy with the fields in ``overrides`` (plain JSON values) replaced. A misspelt
        field raises ``ValueError`` naming it and listing the known ones."""
        if not isinstance(overrides, Mapping):
            raise ValueError(f"robot overrides must be a dict, got {overrides!r}")
        unknown = [k for k in overrides if k not in FIELDS]
        if unknown:
            raise ValueError(f"robot: unknown field(s) {unknown}; known: {list(FIELDS)}")
        return dataclasses.replace(self, **overrides)

    def to_dict(self) -> dict[str, Any]:
        """Every field as a plain JSON value (vectors as lists), by name in field order."""
        return {
            name: list(value) if isinstance(value, tuple) else value
            for name, value in ((n, getattr(self, n)) for n in FIELDS)
        }

    # --- derived quantities ---------------------------------------------------------------------
    @property
    def total_mass(self) -> float:
        """kg: trunk plus four thighs and shanks (2.52 kg for the thesis' Bert)."""
        return self.trunk_mass + N_LEGS * (self.thigh_mass + self.shank_mass)

    @property
    def servo_damping(self) -> float:
        """Nm s/rad: the rotor damping of the servo's linear torque-speed line (stall torque /
        no-load speed; 0.360 for the Savox SV-1270TG)."""
        return self.servo_stall_torque / self.servo_no_load_speed

    @property
    def spawn_penetration(self) -> float:
        """m: the feet's initial overlap with the ground, the static depth of the contact spring
        under M g / 4, so that the contacts exist from the first step (6.2e-6 m)."""
        return self.total_mass * GRAVITY / N_LEGS / self.contact_stiffness

    @property
    def knee_signs(self) -> tuple[int, ...]:
        """Sign of the knee angle ``q2 - q1`` per leg in leg order (thesis Tab. 2.3 under this
        project's convention): knee inside, the knees pointing into the space between the legs,
        is ``(-1, -1, +1, +1)``; knee outside is its mirror."""
        if self.knee == "inside":
            return KNEE_INSIDE_SIGN
        return tuple(-s for s in KNEE_INSIDE_SIGN)

    @cached_property
    def shoulder_positions(self) -> tuple[tuple[float, float, float], ...]:
        """Shoulder/hip positions ``(x, y, z)`` in the body frame, thesis Tab. 2.1, m, one row per
        leg in leg order."""
        x, y = self.body_length / 2, self.body_width / 2
        return ((+x, -y, 0.0), (+x, +y, 0.0), (-x, +y, 0.0), (-x, -y, 0.0))


FIELDS: Final[Mapping[str, dataclasses.Field]] = MappingProxyType(
    {f.name: f for f in dataclasses.fields(Robot)}
)
GEOMETRY_FIELDS: Final[tuple[str, ...]] = tuple(
    name for name, f in FIELDS.items() if f.metadata["geometry"]
)


def _checked(f: dataclasses.Field, value: Any) -> Any:
    """``value`` of the field ``f`` as stored (floats, tuples of floats), or ``ValueError`` naming
    the field and its range (:func:`terrains.params.check_number`, the project's validator)."""
    meta = f.metadata
    if "choices" in meta:
        if value not in meta["choices"]:
            raise ValueError(f"robot: {f.name} must be one of {meta['choices']}, got {value!r}")
        return value
    low, high = meta["range"]
    if type(value) is float and low <= value <= high:  # the common case, checked fast
        return value
    unit = "" if meta["unit"] == "1" else meta["unit"]
    if isinstance(f.default, tuple):
        n = len(f.default)
        if isinstance(value, (str, bytes, Mapping)) or not _is_sequence(value, n):
            raise ValueError(
                f"robot: {f.name} must be a list of {n} numbers in [{low:g}, {high:g}] {unit}, "
                f"got {value!r}"
            )
        if all(type(v) is float and low <= v <= high for v in value):
            return tuple(value)
        name = f"robot: each of {f.name}'s {n} numbers"
        return tuple(float(check_number(name, v, low, high, unit=unit)) for v in value)
    return float(check_number(f"robot: {f.name}", value, low, high, unit=unit))


def _is_sequence(value: Any, n: int) -> bool:
    try:
        return len(value) == n
    except TypeError:
        return False


THESIS: Final[Robot] = Robot()


def _rebuilt(values: tuple[Any, ...]) -> Robot:
    """The robot of the field values ``values`` (field order): :data:`THESIS` if it is the
    thesis' Bert (unpickling and copying, :meth:`Robot.__reduce__`)."""
    robot = Robot(*values)
    return THESIS if robot == THESIS else robot


@dataclass(frozen=True)
class Preset:
    """A named robot: a description, its source, and its fields that differ from THESIS."""

    description: str
    source: str
    overrides: Mapping[str, Any]

    @cached_property
    def robot(self) -> Robot:
        return THESIS.with_overrides(self.overrides)


PRESETS: Final[Mapping[str, Preset]] = MappingProxyType(
    {
        "thesis": Preset(
            description="the thesis' Bert: springs 1.75 Nm/rad, 2.52 kg, Savox servos at 3.43 Nm",
            source="thesis §1.3, ch. 5; servo datasheet",
            overrides=MappingProxyType({}),
        ),
        "hardware_2023": Preset(
            description="the later hardware: 3.1 kg in all, springs 2.75 Nm/rad, servos of about "
            "4 Nm; the extra 0.58 kg is put in the trunk (legs as in the thesis); everything not "
            "published (geometry, servo gain and speed, damping, friction, contact) stays at the "
            "thesis' values",
            source="raffin2023 (arXiv:2209.07171), its description of the robot",
            overrides=MappingProxyType(
                {
                    "trunk_mass": 3.1 - N_LEGS * (THESIS.thigh_mass + THESIS.shank_mass),
                    "spring_stiffness": 2.75,
                    "servo_stall_torque": 4.0,
                }
            ),
        ),
    }
)
DEFAULT_PRESET: Final[str] = "thesis"


def preset(name: str) -> Robot:
    """The robot of preset ``name`` (one of :data:`PRESETS`); ``ValueError`` names the choices."""
    if not isinstance(name, str) or name not in PRESETS:
        raise ValueError(f"robot must be one of the presets {tuple(PRESETS)}, got {name!r}")
    return PRESETS[name].robot


def resolve(value: Robot | str | Mapping[str, Any] | None) -> Robot:
    """The env's ``robot=`` argument as a :class:`Robot`: None (:data:`THESIS`), a preset name, a
    dict of field overrides (plain JSON; its optional ``"preset"`` key names the base, default
    ``"thesis"``) or a Robot. Anything else, a misspelt field or a value out of range raises
    ``ValueError`` naming it."""
    if value is None:
        return THESIS
    if isinstance(value, Robot):
        return value
    if isinstance(value, str):
        return preset(value)
    if isinstance(value, Mapping):
        overrides = dict(value)
        return preset(overrides.pop("preset", DEFAULT_PRESET)).with_overrides(overrides)
    raise ValueError(
        f"robot must be None, a preset name {tuple(PRESETS)}, a dict of field overrides or a "
        f"Robot, got {type(value).__name__}"
    )


# --- the thesis' numbers under their module-level names (the nominal robot's readers) ----------
L_HS: Final[float] = THESIS.body_length  # m, hip-to-shoulder distance along x (thesis §1.3)
L_HH: Final[float] = THESIS.body_width  # m, hip-to-hip distance along y (§1.3)
L_THIGH: Final[float] = THESIS.thigh_length  # m, l1, shoulder to knee (thesis §1.3)
L_SHANK: Final[float] = THESIS.shank_length  # m, l2, knee to foot centre (thesis §1.3)
FOOT_RADIUS: Final[float] = THESIS.foot_radius  # m, spherical foot
LEG_RADIUS: Final[float] = THESIS.leg_radius  # m, capsule radius of thigh and shank
SHOULDER_POSITIONS: Final[np.ndarray] = np.array(THESIS.shoulder_positions)  # m, Tab. 2.1, B
SHOULDER_POSITIONS.setflags(write=False)
M_TRUNK: Final[float] = THESIS.trunk_mass  # kg, trunk incl. servos and electronics
M_THIGH: Final[float] = THESIS.thigh_mass  # kg per thigh
M_SHANK: Final[float] = THESIS.shank_mass  # kg per shank incl. foot
M_TOTAL: Final[float] = THESIS.total_mass  # kg, 2.52
TRUNK_SIZE: Final[tuple[float, float, float]] = THESIS.trunk_size  # m, box
SPRING_STIFFNESS: Final[float] = THESIS.spring_stiffness  # Nm/rad, every torsional spring
SPRING_DAMPING: Final[float] = THESIS.spring_damping  # Nm s/rad, spring/belt damping
JOINT_DAMPING: Final[float] = THESIS.joint_damping  # Nm s/rad, output-shaft bearings
JOINT_ARMATURE: Final[float] = THESIS.joint_armature  # kg m^2, output shaft and pulley
SERVO_STALL_TORQUE: Final[float] = THESIS.servo_stall_torque  # Nm
SERVO_NO_LOAD_SPEED: Final[float] = THESIS.servo_no_load_speed  # rad/s, 9.52
SERVO_DAMPING: Final[float] = THESIS.servo_damping  # Nm s/rad, 0.360
SERVO_KP: Final[float] = THESIS.servo_kp  # Nm/rad, servo position gain
SERVO_ROTOR_INERTIA: Final[float] = THESIS.servo_rotor_inertia  # kg m^2, reflected rotor
SERVO_ROTOR_MASS: Final[float] = THESIS.servo_rotor_mass  # kg, token mass of each rotor body
CONTACT_STIFFNESS: Final[float] = THESIS.contact_stiffness  # N/m, ground spring per foot
CONTACT_DAMPING: Final[float] = THESIS.contact_damping  # N s/m, ground damper per foot
FRICTION: Final[float] = THESIS.friction  # Coulomb friction coefficient (thesis ch. 5)
SPAWN_PENETRATION: Final[float] = THESIS.spawn_penetration  # m, 6.2e-6
