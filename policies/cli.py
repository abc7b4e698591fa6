"""The ``bert-crawl`` command line.

    bert-crawl evaluate [--suite thesis] ...   the expert (or a saved policy) over a suite
    bert-crawl bench                           env, expert and terrain speed, side by side
    bert-crawl collect ...                     Minari dataset of expert crossings
    bert-crawl train ...                       residual (or plain) RL with stable-baselines3
    bert-crawl imitate ...                     BC, GRU or phase student of the expert, DAgger
    bert-crawl offline ...                     TD3+BC or IQL from Minari datasets
    bert-crawl terrain KIND|ENTRY --out f.png  render a terrain or a suite

Every subcommand has ``--help``. Each lives in its own module, which provides
``add_arguments(parser)`` and ``run(args) -> int``; it is imported only when used, so that
``bert-crawl terrain`` does not pay for torch. Bad input prints one line to stderr and exits
with status 2.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from policies.usage import EXIT_USAGE

# name -> (module providing add_arguments/run, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "evaluate": (
        "policies.evaluation.evaluate",
        "run a policy over a terrain suite: table, JSON, plots",
    ),
    "bench": ("policies.evaluation.bench", "benchmark env, expert and terrain regeneration speed"),
    "collect": ("policies.learning.collect", "Minari dataset of expert crossings, in tiers"),
    "train": ("policies.learning.train", "train a residual or plain policy with stable-baselines3"),
    "imitate": (
        "policies.learning.dagger",
        "BC, recurrent BC or a phase student from datasets or roll-outs, then DAgger",
    ),
    "offline": (
        "policies.learning.offline_cli",
        "offline RL (TD3+BC, IQL) from Minari datasets",
    ),
    "terrain": ("policies.terrain_cli", "render a terrain kind, suite entry or suite to PNG"),
    "robustness": (
        "policies.evaluation.robustness",
        "a suite with one robot or sensor parameter scaled at a time: JSON, table, plot",
    ),
}


class _OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line on stderr and exit status 2."""

    def error(self, message: str):  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(EXIT_USAGE)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The ``bert-crawl`` parser; only ``command``'s module is imported (none for ``None``)."""
    parser = _OneLineParser(
        prog="bert-crawl",
        description="Bert, DLR's series-elastic quadruped: evaluation, data, training, terrains.",
    )
    sub = parser.add_subparsers(dest="command", parser_class=_OneLineParser, required=True)
    for name, (module, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == command:
            importlib.import_module(module).add_arguments(p)
    return parser


# Threads of torch (and OpenMP) per process unless the user set OMP_NUM_THREADS: the networks are
# small and share two cores with the simulators (SB3's SAC on two busy cores ran 9x slower with
# torch's default of one thread per core, DAgger's refits over 10x).
DEFAULT_TORCH_THREADS = 1


def one_thread_per_process() -> int:
    """Set ``OMP_NUM_THREADS`` to :data:`DEFAULT_TORCH_THREADS` unless it is set (inherited by
    every worker process), and torch's threads to it if torch is loaded; returns the count."""
    threads = int(os.environ.setdefault("OMP_NUM_THREADS", str(DEFAULT_TORCH_THREADS)))
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(threads)
    return threads


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``bert-crawl`` console script; returns the exit status."""
    one_thread_per_process()
    argv = sys.argv[1:] if argv is None else list(argv)
    command = next((a for a in argv if a in COMMANDS), None)
    args = build_parser(command).parse_args(argv)
    return int(importlib.import_module(COMMANDS[args.command][0]).run(args))


if __name__ == "__main__":
    raise SystemExit(main())
