"""The command line's one convention for bad input, shared by every ``bert-crawl`` subcommand.

A user's mistake (a bad option, an unreadable file) prints one line to stderr and exits with
:data:`EXIT_USAGE`; it never prints a traceback.
"""

from __future__ import annotations

import json
import sys
from typing import Any

from terrains.params import check_number

EXIT_OK = 0  # the command did what it was asked
EXIT_USAGE = 2  # bad input: one line on stderr, nothing written


def usage_error(command: str, message: str) -> int:
    """Print ``"<command>: error: <message>"`` on stderr and return :data:`EXIT_USAGE`."""
    print(f"{command}: error: {message}", file=sys.stderr)
    return EXIT_USAGE


class UsageError(ValueError):
    """Bad input from a user (an option, a file): the CLI prints it as one line, exit 2."""


def check_int(name: str, value: Any, minimum: int) -> int:
    """``value`` as an int >= ``minimum``; else :class:`UsageError` naming ``name``
    (:func:`terrains.params.check_number`, the project's one validator)."""
    try:
        return int(check_number(name, value, minimum, integer=True))
    except ValueError as err:
        raise UsageError(str(err)) from None


def check_positive(name: str, value: Any) -> float:
    """``value`` as a finite float > 0; else :class:`UsageError` naming ``name``."""
    try:
        return float(check_number(name, value, 0.0, lo_open=True))
    except ValueError as err:
        raise UsageError(str(err)) from None


# set per episode by the evaluation, the collector and training, never by --env-kwargs
EPISODE_ARGUMENTS: tuple[str, ...] = ("terrain", "time_limit")


def check_env_kwargs(env_kwargs: Any, option: str = "--env-kwargs") -> dict[str, Any]:
    """Env arguments for every episode: a dict of names (the env checks the values when it is
    built), without the per-episode ones; UsageError otherwise."""
    if not isinstance(env_kwargs, dict) or not all(isinstance(k, str) for k in env_kwargs):
        raise UsageError(f"{option}: must be a JSON object of env arguments, got {env_kwargs!r}")
    clash = [k for k in env_kwargs if k in EPISODE_ARGUMENTS]
    if clash:
        raise UsageError(
            f"{option}: {clash} are set per episode (use --suite/--terrain and --time-limit)"
        )
    return dict(env_kwargs)


def parse_env_kwargs(text: str | None, option: str = "--env-kwargs") -> dict[str, Any]:
    """``--env-kwargs JSON`` (None: no arguments) as checked by :func:`check_env_kwargs`."""
    if text is None:
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError as err:
        raise UsageError(f"{option}: not JSON ({err.msg}): {text!r}") from None
    return check_env_kwargs(value, option)
