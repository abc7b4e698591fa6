"""The command line's one convention for bad input, shared by every ``bert-crawl`` subcommand.

A user's mistake (a bad option, an unreadable file) prints one line to stderr and exits with
:data:`EXIT_USAGE`; it never prints a traceback.
"""

from __future__ import annotations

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
