"""What ``bert-crawl train`` accepts: its options, ``--hp`` and ``--gait-init`` checked before any
file is written, and the output folder, which never holds two runs.

Every check raises :class:`~policies.usage.UsageError` naming the option as typed; the command
prints it as one line and exits 2 (:mod:`policies.usage`).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from policies.learning.residual import DEFAULT_MARGIN_WEIGHT, DEFAULT_RESIDUAL_SCALE
from policies.learning.train_eval import EVAL_FRACTION
from policies.saved import ALGOS
from policies.usage import UsageError, check_int, check_positive
from policies.writable import check_folder, listing
from terrains.params import check_number

DEFAULT_CHECKPOINT_MINUTES = 10.0  # wall-clock minutes between checkpoints

MAX_TIME_LIMIT = 1e6  # s, the env's own bound on time_limit (bert_gym.arguments)

# the files a training run writes in --out (train's module docstring); --overwrite removes these
RUN_FILES = (
    "model.zip",
    "model.json",
    "config.json",
    "progress.csv",
    "monitor.csv",
    "eval.json",
    "eval.md",
)
CHECKPOINT_DIR = "checkpoints"  # step_<N>.zip + .json


def _number(lo: float, hi: float = math.inf, lo_open: bool = False) -> Callable[[str, Any], Any]:
    return lambda name, v: check_number(name, v, lo, hi, lo_open=lo_open)


def _integer(lo: int) -> Callable[[str, Any], Any]:
    return lambda name, v: check_number(name, v, lo, integer=True)


def _net_arch(name: str, value: Any) -> list[int]:
    if not isinstance(value, list) or not value:
        raise ValueError(f"{name} must be a non-empty list of layer sizes, got {value!r}")
    return [int(check_number(f"{name}[{i}]", v, 1, integer=True)) for i, v in enumerate(value)]


def _log_std(name: str, value: Any) -> float | None:
    return None if value is None else check_number(name, value, -20.0, 2.0)


# --hp setting -> its check: what stable-baselines3 would otherwise refuse late, or take
_HP_CHECKS: dict[str, Callable[[str, Any], Any]] = {
    "n_steps": _integer(2),
    "batch_size": _integer(2),
    "n_epochs": _integer(1),
    "learning_rate": _number(0.0, lo_open=True),
    "gamma": _number(0.0, 1.0, lo_open=True),
    "gae_lambda": _number(0.0, 1.0),
    "clip_range": _number(0.0, lo_open=True),
    "ent_coef": _number(0.0),
    "net_arch": _net_arch,
    "log_std_init": _log_std,
    "buffer_size": _integer(1),
    "tau": _number(0.0, 1.0, lo_open=True),
    "train_freq": _integer(1),
    "gradient_steps": _integer(1),
    "learning_starts": _integer(0),
}


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a number")


def check_hp(text: str, defaults: dict[str, Any], algo: str) -> dict[str, Any]:
    """``--hp``: a JSON object of settings of ``defaults``, each checked (NaN refused)."""
    try:
        overrides = json.loads(text, parse_constant=_no_constant)
    except (ValueError, RecursionError):
        overrides = None
    if not isinstance(overrides, dict):
        raise UsageError(f"--hp must be a JSON object, got {text!r}")
    unknown = set(overrides) - set(defaults)
    if unknown:
        raise UsageError(f"--hp: unknown {algo} setting(s) {sorted(unknown)}")
    try:
        return {k: _HP_CHECKS[k](f"--hp {k}", v) for k, v in overrides.items()}
    except ValueError as err:
        raise UsageError(str(err)) from None


def check_gait_init(text: str | None, n_gait: int, gait: str, algo: str) -> list[float] | None:
    """``--gait-init``: a JSON list of ``n_gait`` numbers in [-1, 1] (no strings, objects or
    bools), for ``--gait with|only`` and PPO."""
    if text is None:
        return None
    wanted = f"--gait-init must be a JSON list of {n_gait} numbers in [-1, 1] (with --gait)"
    try:
        values = json.loads(text, parse_constant=_no_constant)
    except (ValueError, RecursionError):
        values = None
    if gait == "off" or not isinstance(values, list) or len(values) != n_gait:
        raise UsageError(f"{wanted}, got {text!r}")
    try:
        numbers = [float(check_number("--gait-init", v, -1.0, 1.0)) for v in values]
    except ValueError:
        raise UsageError(f"{wanted}, got {text!r}") from None
    if algo != "ppo":
        raise UsageError("--gait-init is for --algo ppo")
    return numbers


def check_options(args: argparse.Namespace) -> None:
    """The numeric options, by their command-line names."""
    check_int("--timesteps", args.timesteps, 1)
    check_int("--envs", args.envs, 1)
    check_int("--seed", args.seed, 0)
    check_int("--checkpoint-every", args.checkpoint_every, 1)
    try:
        check_number("--residual-scale", args.residual_scale, 0.0, lo_open=True, unit="rad")
        check_number("--time-limit", args.time_limit, 0.0, MAX_TIME_LIMIT, lo_open=True, unit="s")
    except ValueError as err:
        raise UsageError(str(err)) from None
    for name in ("margin_weight", "stop_penalty"):
        if not (math.isfinite(getattr(args, name)) and getattr(args, name) >= 0):
            flag = "--" + name.replace("_", "-")
            raise UsageError(f"{flag} must be a number >= 0, got {getattr(args, name)}")
    if args.eval_entries is not None:
        check_int("--eval-entries", args.eval_entries, 0)
    for name in ("max_minutes", "checkpoint_minutes"):
        if getattr(args, name) is not None:
            check_positive("--" + name.replace("_", "-"), getattr(args, name))


def prepare_out(out: Path, overwrite: bool) -> list[str]:
    """Make ``out`` a writable folder for one run: refuse one that holds files unless
    ``overwrite``, which removes an earlier training run's files (:data:`RUN_FILES`, the
    checkpoints) and nothing else; returns the files kept."""
    check_folder(out, "--out")
    found = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    if found and not overwrite:
        raise UsageError(
            f"--out {str(out)!r} holds files ({listing(found)}); one folder holds one run: use "
            "another --out, or --overwrite to replace an earlier run's files (others are kept)"
        )
    for name in RUN_FILES:
        (out / name).unlink(missing_ok=True)
    checkpoints = out / CHECKPOINT_DIR
    for path in checkpoints.glob("step_*"):
        if path.suffix in (".zip", ".json") and path.is_file():
            path.unlink()
    with contextlib.suppress(OSError):
        checkpoints.rmdir()  # only if it is empty now
    return sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``bert-crawl train``."""
    add = parser.add_argument
    parser.add_argument("--algo", choices=ALGOS, default="ppo", help="SB3 algorithm")
    parser.add_argument(
        "--residual",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="residual on the thesis controller (default) or raw motor angles from scratch",
    )
    parser.add_argument("--suite", default="rough", help="terrain suite (default rough)")
    parser.add_argument("--timesteps", type=int, default=200_000, help="env steps in total")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--envs", type=int, default=1, help="parallel envs (subprocesses if >1)")
    parser.add_argument("--seed", type=int, default=0, help="training seed")
    parser.add_argument("--curriculum", action="store_true", help="difficulty curriculum")
    parser.add_argument(
        "--residual-scale",
        type=float,
        default=DEFAULT_RESIDUAL_SCALE,
        help=f"rad per unit residual (default {DEFAULT_RESIDUAL_SCALE:g})",
    )
    add("--time-limit", type=float, default=30.0, help="episode length, s (default 30)")
    parser.add_argument(
        "--checkpoint-every", type=int, default=50_000, help="env steps between checkpoints"
    )
    parser.add_argument(
        "--eval-entries",
        type=int,
        default=None,
        help="evaluate on the first N suite entries (0 skips; default: as many as keep the "
        f"evaluation's simulated time within {EVAL_FRACTION:g} of the training's, at least 1)",
    )
    parser.add_argument(
        "--hp", default="{}", help="JSON overrides of the defaults, e.g. '{\"n_steps\": 64}'"
    )
    parser.add_argument(
        "--max-minutes", type=float, default=None, help="wall-clock cap on training, min"
    )
    add(
        "--checkpoint-minutes",
        type=float,
        default=DEFAULT_CHECKPOINT_MINUTES,
        help=f"wall-clock minutes between checkpoints (default {DEFAULT_CHECKPOINT_MINUTES:g})",
    )
    add(
        "--overwrite",
        action="store_true",
        help="train into an --out that holds files: replace an earlier run's, keep the others",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "--env-kwargs",
        metavar="JSON",
        default=None,
        help='env arguments for every env, saved in the sidecar, e.g. \'{"randomize": "default"}\'',
    )
    parser.add_argument(
        "--margin-weight",
        type=float,
        default=DEFAULT_MARGIN_WEIGHT,
        help=f"reward per cm of SM short of the threshold at a lift-off (default "
        f"{DEFAULT_MARGIN_WEIGHT})",
    )
    parser.add_argument(
        "--gait",
        choices=("off", "with", "only"),
        default="off",
        help="gait-level residual (pace, margin target, stride): off, with the joint residual, "
        "or only (one action per gait step while training)",
    )
    add("--gait-overlap", action="store_true", help="a 4th gait entry: overlapped phases")
    add("--gait-height", action="store_true", help="a gait entry after those: body height")
    add("--stop-penalty", type=float, default=0.0, help="--gait only: cost of a controller stop")
    add("--gait-init", help="JSON list: the gait entries' initial mean, e.g. '[0, 0, 0, 0.5]'")
    add(
        "--tensorboard",
        metavar="DIR",
        default=None,
        help="also log to TensorBoard, in DIR/PPO_1, DIR/PPO_2, ... (tensorboard --logdir DIR)",
    )
