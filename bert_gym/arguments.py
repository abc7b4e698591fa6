"""The checks of ``BertCrawl-v0``'s input: constructor arguments, ``reset``'s seed and options.

Each bad value raises ``ValueError`` naming the argument and its allowed values; nothing is
silently converted (a bool is not a number, a float is not a seed)."""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import terrains
from bert_gym import model, observation, randomize
from bert_gym import robot as bert_robot
from bert_gym.disturbances import PushSpec
from bert_gym.randomize import Randomizer
from bert_gym.sensors import SensorNoise
from terrains.params import check_number

RESET_OPTIONS: tuple[str, ...] = ()  # keys BertCrawl-v0's reset(options=...) accepts: none
CAMERAS: tuple[str, ...] = ("track", "side")
MAX_SENSOR_NOISE = 0.2  # rad (rad/s on rates), std: beyond it a reading says nothing
MAX_ACTION_DELAY = 50  # control steps (1 s at 50 Hz)
MAX_PUSH_FORCE = 100.0  # N: 4 times Bert's weight
PUSH_KEYS: tuple[str, ...] = ("force", "duration", "interval")


def normalize_terrain(terrain: str | dict[str, Any] | None) -> dict[str, Any]:
    """Terrain argument -> spec dict ``{"kind": ..., **params}`` (validated by ``terrains``)."""
    if terrain is None:
        return {"kind": "flat"}
    if isinstance(terrain, str):
        return {"kind": terrain}
    if isinstance(terrain, dict):
        if "kind" not in terrain:
            raise ValueError(
                f"terrain dict needs a 'kind' (one of {terrains.KINDS}), got {terrain}"
            )
        return copy.deepcopy(terrain)
    raise ValueError(
        f"terrain must be a kind name {terrains.KINDS}, a dict with 'kind', or a suite entry; "
        f"got {type(terrain).__name__}"
    )


@dataclasses.dataclass(frozen=True)
class Checked:
    """What the constructor's checks derive from its arguments."""

    terrain_spec: dict[str, Any]
    probe_map: terrains.HeightMap  # the terrain drawn with seed 0: the heightfield's grid
    frame_skip: int  # physics steps per control step
    weights: dict[str, float]  # reward weights, defaults overridden
    robot: bert_robot.Robot  # the nominal robot (robot=)
    randomizer: Randomizer | None  # randomize=
    noise: SensorNoise  # encoder_noise=, imu_noise=
    action_delay: int  # control steps
    push: PushSpec | None


def check_command(command_velocity: Any) -> float:
    """``command_velocity`` (m/s forward) as a float, or a ValueError naming its range
    [-MAX_COMMAND, MAX_COMMAND] (``bert_gym.observation``, the observation's bound)."""
    bound = observation.MAX_COMMAND
    check_number("command_velocity", command_velocity, -bound, bound)
    return float(command_velocity)


def check_constructor(
    args: Mapping[str, Any], default_weights: Mapping[str, float], metadata: Mapping[str, Any]
) -> Checked:
    """Check every ``BertCrawlEnv`` argument (``args``, by name) before anything is built;
    ``metadata`` is the env's (its ``render_modes``)."""
    render_modes = list(metadata["render_modes"])
    terrain_spec = normalize_terrain(args["terrain"])
    try:
        probe_map = terrains.from_spec(terrain_spec, seed=0)
    except ValueError as err:
        raise ValueError(f"terrain: {err}") from None
    if not isinstance(args["fixed_terrain"], bool):
        raise ValueError(f"fixed_terrain must be a bool, got {args['fixed_terrain']!r}")
    check_command(args["command_velocity"])
    physics = args["physics"]
    if physics not in model.PHYSICS:
        raise ValueError(f"physics must be one of {tuple(model.PHYSICS)}, got {physics!r}")
    timestep = model.PHYSICS[physics].timestep  # s
    frequency = args["control_frequency"]
    check_number("control_frequency", frequency, 1.0, 1.0 / timestep)
    frame_skip = round(1.0 / (float(frequency) * timestep))
    if abs(frame_skip * float(frequency) * timestep - 1.0) > 1e-9:
        raise ValueError(
            f"control_frequency must divide the physics rate {1 / timestep:.0f} Hz "
            f"(e.g. 25, 50, 100, 200), got {frequency!r}"
        )
    if args["actuation"] not in model.ACTUATIONS:
        raise ValueError(f"actuation must be one of {model.ACTUATIONS}, got {args['actuation']!r}")
    weights = dict(default_weights)
    reward_weights = args["reward_weights"]
    if reward_weights is not None:
        if not isinstance(reward_weights, dict):
            raise ValueError(f"reward_weights must be a dict, got {reward_weights!r}")
        for key, value in reward_weights.items():
            if key not in default_weights:
                raise ValueError(f"reward_weights: unknown term {key!r}, known {tuple(weights)}")
            check_number(f"reward_weights[{key!r}]", value, 0.0, 1e6)
            weights[key] = float(value)
    check_number("reset_noise_scale", args["reset_noise_scale"], 0.0, 0.5)
    check_number("time_limit", args["time_limit"], 0.0, 1e6, lo_open=True, unit="s")
    check_number("max_tilt", args["max_tilt"], 0.0, math.pi)
    if not isinstance(args["terminate_on_success"], bool):
        raise ValueError(
            f"terminate_on_success must be a bool, got {args['terminate_on_success']!r}"
        )
    mode = args["render_mode"]
    if mode is not None and mode not in render_modes:
        raise ValueError(f"render_mode must be None or one of {render_modes}, got {mode!r}")
    check_number("width", args["width"], 1, 8192, integer=True)
    check_number("height", args["height"], 1, 8192, integer=True)
    if args["camera_name"] not in CAMERAS:
        raise ValueError(f"camera_name must be one of {CAMERAS}, got {args['camera_name']!r}")
    robot = bert_robot.resolve(args["robot"])
    randomizer = randomize.parse(args["randomize"], robot)
    noise = check_sensor_noise(args["encoder_noise"], args["imu_noise"])
    delay = int(
        check_number("action_delay", args["action_delay"], 0, MAX_ACTION_DELAY, integer=True)
    )
    push = check_push(args["push"])
    return Checked(
        terrain_spec, probe_map, frame_skip, weights, robot, randomizer, noise, delay, push
    )


def check_sensor_noise(encoder_noise: Any, imu_noise: Any) -> SensorNoise:
    """``encoder_noise`` (rad, std) and ``imu_noise`` (a number: rad on roll and pitch and the
    same in rad/s on the rates; or ``{"angle": rad, "rate": rad/s}``), each in [0, 0.2]."""
    top = MAX_SENSOR_NOISE
    encoder = float(check_number("encoder_noise", encoder_noise, 0.0, top, unit="rad"))
    if isinstance(imu_noise, Mapping):
        unknown = sorted(str(k) for k in imu_noise if k not in ("angle", "rate"))
        if unknown:
            raise ValueError(f"imu_noise: unknown key(s) {unknown}; known: ['angle', 'rate']")
        angle = check_number("imu_noise['angle']", imu_noise.get("angle", 0.0), 0.0, top)
        rate = check_number("imu_noise['rate']", imu_noise.get("rate", 0.0), 0.0, top)
    else:
        angle = rate = check_number("imu_noise", imu_noise, 0.0, top, unit="rad")
    return SensorNoise(encoder, float(angle), float(rate))


def check_push(push: Any) -> PushSpec | None:
    """``push``: None, or ``{"force": N in [0, 100], "duration": s in (0, 10], "interval":
    [lo, hi] s with duration < lo <= hi <= 1e4}``."""
    if push is None:
        return None
    if not isinstance(push, Mapping) or set(push) != set(PUSH_KEYS):
        raise ValueError(f"push must be None or a dict with keys {list(PUSH_KEYS)}, got {push!r}")
    force = check_number("push['force']", push["force"], 0.0, MAX_PUSH_FORCE, unit="N")
    duration = check_number("push['duration']", push["duration"], 0.0, 10.0, lo_open=True, unit="s")
    interval = push["interval"]
    if (
        isinstance(interval, (str, bytes))
        or not isinstance(interval, (list, tuple))
        or len(interval) != 2
    ):
        raise ValueError(f"push['interval'] must be [lo, hi] s, got {interval!r}")
    lo = check_number("push['interval'][0]", interval[0], duration, 1e4, lo_open=True, unit="s")
    hi = check_number("push['interval'][1]", interval[1], lo, 1e4, unit="s")
    return PushSpec(float(force), float(duration), (float(lo), float(hi)))


def check_options(options: Any) -> None:
    """``reset``'s options: None or a dict of the keys in :data:`RESET_OPTIONS` (none)."""
    if options is None or (isinstance(options, dict) and not options):
        return
    if not isinstance(options, dict):
        raise ValueError(
            f"options must be None or a dict (allowed keys: {list(RESET_OPTIONS) or 'none'}), "
            f"got {options!r}"
        )
    unknown = sorted(str(k) for k in options if k not in RESET_OPTIONS)
    if unknown:
        raise ValueError(
            f"options: unknown key(s) {unknown}; BertCrawl-v0's reset takes none (allowed: "
            f"{list(RESET_OPTIONS)}; the terrain suite wrapper, BertCrawlSuite-v0, adds "
            "'terrain_index')"
        )
