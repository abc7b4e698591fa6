"""Benchmark: ``bert-crawl bench`` as a script (env, expert, reset and Ant-v5 speed, one run).

    python benchmarks/bench.py [--quick] [--steps 1500] [--rounds 3]

See :mod:`policies.evaluation.bench` for what is measured.
"""

from __future__ import annotations

import argparse

from policies.evaluation import bench


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    bench.add_arguments(parser)
    return bench.run(parser.parse_args())


if __name__ == "__main__":
    raise SystemExit(main())
