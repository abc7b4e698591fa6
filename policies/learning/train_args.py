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

from policies.usage import UsageError, check_int, check_positive
from policies.writable import check_folder, listing
from terrains.params import check_number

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
