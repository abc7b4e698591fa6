"""The layout of docs/architecture.md: imports run one way, the controller stays light, no file
is too long, and nothing cites a file outside the repository."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MAX_LINES = 600  # a source file longer than this is several files

# layer of each module prefix, left to right: a module may import only layers <= its own
LAYERS = (
    ("terrains",),
    ("bert_gym",),
    ("policies.crawl",),
    (
        "policies.harness",
        "policies.saved",
        "policies.sequence",
        "policies.usage",
        "policies.writable",
    ),
    ("policies.evaluation",),
    ("policies.learning",),
    ("policies.cli", "policies.terrain_cli", "policies"),
)
CRAWL_ALLOWED = {"bert_gym.robot", "bert_gym.kinematics", "bert_gym.observation", "bert_gym"}


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _layer(module: str) -> int | None:
    best = None
    for i, prefixes in enumerate(LAYERS):
        for p in prefixes:
            if (module == p or module.startswith(p + ".")) and (
                best is None or len(p) > len(best[1])
            ):
                best = (i, p)
    return None if best is None else best[0]


def _project_imports(path: Path) -> set[str]:
    """Project modules ``path`` imports (at any depth of the file, lazy imports included)."""
    tree = ast.parse(path.read_text())
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        else:
            continue
        found |= {n for n in names if n.split(".")[0] in ("terrains", "bert_gym", "policies")}
    return found


SOURCES = sorted(p for d in ("terrains", "bert_gym", "policies") for p in (ROOT / d).rglob("*.py"))


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_run_one_way(path: Path) -> None:
    own = _layer(_module_name(path))
    assert own is not None
    for imported in _project_imports(path):
        layer = _layer(imported)
        if layer is None:
            continue
        assert layer <= own, f"{_module_name(path)} (layer {own}) imports {imported} ({layer})"


@pytest.mark.parametrize("path", [p for p in SOURCES if "crawl" in p.parts], ids=lambda p: p.name)
def test_controller_imports_only_numpy_and_bert_gym_basics(path: Path) -> None:
    for imported in _project_imports(path):
        if imported.startswith("bert_gym"):
            assert imported in CRAWL_ALLOWED, f"{path.name} imports {imported}"
        elif imported.startswith("policies"):
            assert imported.startswith("policies.crawl"), f"{path.name} imports {imported}"


def test_bert_gym_and_terrains_never_name_policies() -> None:
    for d in ("bert_gym", "terrains"):
        for path in (ROOT / d).rglob("*.py"):
            assert "policies" not in path.read_text(), f"{path} names policies"


def test_importing_the_controller_loads_neither_mujoco_nor_the_env() -> None:
    code = (
        "import sys, policies.crawl.gait, policies.crawl.planner, policies.crawl.policy;"
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'mujoco' "
        "or m == 'bert_gym.env'))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_source_file_is_longer_than_600_lines(path: Path) -> None:
    assert len(path.read_text().splitlines()) <= MAX_LINES


def test_nothing_cites_a_file_outside_the_repository() -> None:
    tracked = subprocess.run(
        ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    needles = ("shared/", "DESIGN", "STYLE.md")
    for name in tracked:
        path = ROOT / name
        if path == Path(__file__).resolve():
            continue
        if path.suffix not in (".py", ".md", ".ipynb", ".toml", ".txt") or not path.is_file():
            continue
        text = path.read_text(errors="replace")
        for needle in needles:
            assert needle not in text, f"{name} cites {needle!r}"
