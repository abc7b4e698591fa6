"""The ``bert-crawl`` command line.

    bert-crawl terrain KIND|ENTRY [--suite S] --out file.png   render a terrain or a suite

Every subcommand has ``--help``. Bad input prints one line to stderr and exits with status 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

from terrains import cli as terrain_cli

EXIT_USAGE = 2


class _OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line on stderr and exit status 2."""

    def error(self, message: str):  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(EXIT_USAGE)


def build_parser() -> argparse.ArgumentParser:
    """The ``bert-crawl`` parser with one subparser per command."""
    parser = _OneLineParser(
        prog="bert-crawl",
        description="Bert, DLR's series-elastic quadruped: terrains, evaluation, benchmarks.",
    )
    sub = parser.add_subparsers(dest="command", parser_class=_OneLineParser, required=True)
    commands: dict[str, Callable[[argparse.Namespace], int]] = {}

    terrain = sub.add_parser("terrain", help="render a terrain kind, suite entry or suite to PNG")
    terrain_cli.add_arguments(terrain)
    commands["terrain"] = terrain_cli.run

    parser.set_defaults(_commands=commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``bert-crawl`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    return int(args._commands[args.command](args))


if __name__ == "__main__":
    raise SystemExit(main())
