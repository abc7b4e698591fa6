"""The long soak of ``tests/test_soak.py`` with a wall-time budget, logged as it goes.

    python benchmarks/soak.py --steps 1000000 --budget-minutes 45 --log soak.jsonl

Random actions over every terrain kind at difficulty 1, as ``test_a_million_random_steps_over_
every_kind``, but in rounds: each round runs ``--chunk`` steps on every kind (seed
``100 + 6 * round + kind index``, a fresh env each time), and the run stops after ``--steps``
steps in all or when the budget is spent, whichever comes first. Every chunk's counts are one JSON
line in ``--log``, so a run cut short still records exactly what ran.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
from pathlib import Path
from typing import Any

import terrains

_TEST = Path(__file__).resolve().parent.parent / "tests" / "test_soak.py"


def _soak_function() -> Any:
    """``soak`` of ``tests/test_soak.py`` (the one definition of what a soak checks)."""
    spec = importlib.util.spec_from_file_location("test_soak", _TEST)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module.soak


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=10**6, help="steps in all")
    parser.add_argument("--chunk", type=int, default=10_000, help="steps per kind and round")
    parser.add_argument("--budget-minutes", type=float, default=45.0)
    parser.add_argument("--log", type=Path, default=Path("soak.jsonl"))
    args = parser.parse_args(argv)
    soak = _soak_function()
    start = time.perf_counter()
    total = {"steps": 0, "episodes": 0, "airborne": 0, "warnings": 0, "bad": 0}
    round_ = 0
    with open(args.log, "a") as log:
        while total["steps"] < args.steps:
            for i, kind in enumerate(terrains.KINDS):
                elapsed = time.perf_counter() - start
                if total["steps"] >= args.steps or elapsed > 60 * args.budget_minutes:
                    break
                seed = 100 + 6 * round_ + i
                seen = soak(kind, min(args.chunk, args.steps - total["steps"]), seed=seed)
                for key in ("steps", "episodes", "airborne", "warnings"):
                    total[key] += getattr(seen, key)
                total["bad"] += len(seen.bad)
                line = {"round": round_, "kind": kind, "seed": seed, "steps": seen.steps}
                line |= {"episodes": seen.episodes, "airborne": seen.airborne}
                line |= {"warnings": seen.warnings, "bad": seen.bad}
                line["wall"] = round(time.perf_counter() - start, 1)
                log.write(json.dumps(line) + "\n")
                log.flush()
            else:
                round_ += 1
                continue
            break
    total["wall"] = round(time.perf_counter() - start, 1)
    print(json.dumps(total))
    return 0 if total["bad"] == 0 and total["warnings"] == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
