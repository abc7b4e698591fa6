"""The command line's one convention for bad input, shared by every ``bert-crawl`` subcommand.

A user's mistake (a bad option, an unreadable file) prints one line to stderr and exits with
:data:`EXIT_USAGE`; it never prints a traceback.
"""

from __future__ import annotations

import math
import sys
from typing import Any

EXIT_OK = 0  # the command did what it was asked
EXIT_USAGE = 2  # bad input: one line on stderr, nothing written


def usage_error(command: str, message: str) -> int:
    """Print ``"<command>: error: <message>"`` on stderr and return :data:`EXIT_USAGE`."""
    print(f"{command}: error: {message}", file=sys.stderr)
    return EXIT_USAGE


class UsageError(ValueError):
    """Bad input from a user (an option, a file): the CLI prints it as one line, exit 2."""


def check_int(name: str, value: Any, minimum: int) -> int:
    """``value`` as an int >= ``minimum``; else :class:`UsageError` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        try:
            import numpy as np

            if isinstance(value, np.integer) and value >= minimum:
                return int(value)
        except ImportError:  # pragma: no cover - numpy is a dependency
            pass
        raise UsageError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def check_positive(name: str, value: Any) -> float:
    """``value`` as a finite float > 0; else :class:`UsageError` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise UsageError(f"{name} must be a positive number, got {value!r}")
    if not math.isfinite(value) or value <= 0:
        raise UsageError(f"{name} must be a positive number, got {value!r}")
    return float(value)
