"""The command line's one convention for bad input, shared by every ``bert-crawl`` subcommand.

A user's mistake (a bad option, an unreadable file) prints one line to stderr and exits with
:data:`EXIT_USAGE`; it never prints a traceback.
"""

from __future__ import annotations

import sys

EXIT_OK = 0  # the command did what it was asked
EXIT_USAGE = 2  # bad input: one line on stderr, nothing written


def usage_error(command: str, message: str) -> int:
    """Print ``"<command>: error: <message>"`` on stderr and return :data:`EXIT_USAGE`."""
    print(f"{command}: error: {message}", file=sys.stderr)
    return EXIT_USAGE
