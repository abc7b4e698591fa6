"""Load a script of ``benchmarks/`` (not a package) as a module for its tests."""

from __future__ import annotations

import importlib.util
import json
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def load_benchmark(stem: str, name: str | None = None) -> ModuleType:
    """``benchmarks/<stem>.py`` as module ``name`` (default ``stem``), registered in
    ``sys.modules`` first so that its dataclasses resolve their annotations there."""
    name = name or stem
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{stem}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def fake_tool(calls: list[list[str]], root: Path) -> Callable[..., float]:
    """A stand-in for a benchmark's ``_tool(args, log, env)`` runner: records each command in
    ``calls`` and writes what the real tool would leave behind (a dataset folder under ``root /
    "minari"``, a ``model.zip``, a complete evaluation's ``summary.json``)."""

    def tool(args: list[str], log: Path, env: dict[str, str]) -> float:
        calls.append(args)
        assert env["MINARI_DATASETS_PATH"] == str(root / "minari")
        if args[0] == "collect":
            (root / "minari" / args[args.index("--dataset-id") + 1]).mkdir(parents=True)
        if args[0] in ("imitate", "offline"):
            (Path(args[args.index("--out") + 1]) / "model.zip").write_bytes(b"")
        if args[0] == "evaluate":
            folder = Path(args[args.index("--out") + 1])
            folder.mkdir()
            (folder / "summary.json").write_text(json.dumps({"complete": True}))
        return 1.5

    return tool
