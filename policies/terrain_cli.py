"""terrain: render a terrain kind, a suite entry or a whole suite to a PNG.

    terrain KIND|SUITE_ENTRY_NAME [--seed S] [--difficulty D] [--param key=value ...]
            [--suite NAME] --out file.png
    terrain --suite NAME --out file.png          # every terrain of the suite in one picture

``bert-crawl`` mounts it as its ``terrain`` subcommand through ``add_arguments`` and ``run``;
``terrain_command`` runs it standalone. Bad input prints one line to stderr and returns 2.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any, NoReturn

from policies.usage import EXIT_OK, EXIT_USAGE
from terrains.generators import KINDS
from terrains.render import render_image, render_suite
from terrains.suites import SUITES, suite_entry


class _UsageError(Exception):
    """An argparse error, to be reported in one line instead of exiting."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise _UsageError(message)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``terrain`` command's arguments to ``parser``."""
    parser.add_argument(
        "target",
        nargs="?",
        metavar="KIND|SUITE_ENTRY_NAME",
        help=f"a terrain kind ({', '.join(KINDS)}) or the name of a suite entry",
    )
    parser.add_argument("--seed", type=int, help="random seed (default: the entry's, or 0)")
    parser.add_argument("--difficulty", type=float, help="difficulty in [0, 1]")
    parser.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a generator parameter (repeatable), e.g. --param max_height=0.012",
    )
    parser.add_argument(
        "--suite",
        help=f"suite to look the entry up in, or to render whole ({', '.join(SUITES)})",
    )
    parser.add_argument("--out", required=True, help="PNG file to write")


def parse_value(text: str) -> Any:
    """A --param value: int, float (also 'inf'), None ('none'/'null'), bool, else the string."""
    lowered = text.strip().lower()
    if lowered in ("none", "null"):
        return None
    if lowered in ("true", "false"):
        return lowered == "true"
    for convert in (int, float):
        try:
            return convert(text)
        except ValueError:
            pass
    return text


def _spec(args: argparse.Namespace) -> dict[str, Any]:
    """The terrain spec the arguments describe (ValueError on bad input)."""
    if args.target in KINDS:
        spec: dict[str, Any] = {"kind": args.target, "seed": 0}
    elif args.suite is not None:
        spec = suite_entry(args.target, args.suite)
    else:
        try:
            spec = suite_entry(args.target)
        except ValueError:
            raise ValueError(
                f"{args.target!r} is neither a terrain kind ({', '.join(KINDS)}) nor the name "
                f"of an entry of the suites {', '.join(SUITES)}"
            ) from None
    for item in args.param:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--param must be KEY=VALUE, got {item!r}")
        spec[key.strip()] = parse_value(value)
    if args.difficulty is not None:
        spec["difficulty"] = args.difficulty
    if args.seed is not None:
        spec["seed"] = args.seed
    return spec


def run(args: argparse.Namespace) -> int:
    """Render what ``args`` asks for; 0 on success, 2 (one line on stderr) on bad input."""
    try:
        if args.target is None:
            if args.suite is None:
                raise ValueError("give a KIND or SUITE_ENTRY_NAME, or --suite NAME")
            if args.param or args.difficulty is not None or args.seed is not None:
                raise ValueError("--seed, --difficulty and --param need a KIND or SUITE_ENTRY_NAME")
            path = render_suite(args.suite, args.out)
            what = f"suite {args.suite}"
        else:
            spec = _spec(args)
            path = render_image(spec, args.out)
            what = spec.get("name", spec["kind"])
    except (ValueError, OSError) as exc:
        print(f"terrain: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    print(f"terrain: wrote {what} to {path}")
    return EXIT_OK


def terrain_command(argv: list[str] | None = None) -> int:
    """Run ``terrain`` with ``argv`` (default: sys.argv[1:]); returns the exit code."""
    parser = _Parser(prog="terrain", description=__doc__.splitlines()[0])
    add_arguments(parser)
    try:
        args = parser.parse_args(argv)
    except _UsageError as exc:
        print(f"terrain: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    return run(args)


if __name__ == "__main__":
    sys.exit(terrain_command())
