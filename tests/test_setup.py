"""What a fresh machine needs: every third-party import is declared in ``pyproject.toml``, and
``.ci/run`` runs exactly the README's two set-up commands (into a fresh virtualenv).

A package that only arrives as some other package's dependency, or that the CI machine happens
to have, passes locally and fails for a new user (as ``scipy`` once did for
``tests/test_env_speed_paths.py``); these tests fail instead.
"""

from __future__ import annotations

import ast
import importlib.metadata as metadata
import re
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOURCE_DIRS = ("bert_gym", "policies", "terrains", "tests", "benchmarks", "notebooks")
LOCAL_PACKAGES = {"bert_gym", "policies", "terrains"}


def _requirement_name(requirement: str) -> str:
    """``"gymnasium[mujoco]>=1.4.0"`` -> ``"gymnasium"`` (PEP 503 normalised)."""
    name = re.match(r"[A-Za-z0-9._-]+", requirement.strip()).group(0)
    return re.sub(r"[-_.]+", "-", name).lower()


def _declared() -> set[str]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    requirements = list(project["dependencies"])
    for extra in project["optional-dependencies"].values():
        requirements += extra
    return {_requirement_name(r) for r in requirements}


def _local_modules() -> set[str]:
    """Packages and the plain modules that tests and benchmarks import by file name."""
    names = set(LOCAL_PACKAGES)
    for folder in ("tests", "benchmarks"):
        names |= {p.stem for p in (ROOT / folder).glob("*.py")}
    return names


def _python_sources() -> list[Path]:
    return [p for d in SOURCE_DIRS for p in sorted((ROOT / d).rglob("*.py"))]


def _notebook_sources() -> list[str]:
    import nbformat

    cells = []
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        notebook = nbformat.read(path, as_version=4)
        code = [c.source for c in notebook.cells if c.cell_type == "code"]
        cells += [
            "\n".join(line for line in c.splitlines() if not line.startswith(("%", "!")))
            for c in code
        ]
    return cells


def _imports(source: str) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def _undeclared(sources: list[str], declared: set[str]) -> dict[str, object]:
    """Third-party modules imported by ``sources`` that no distribution in ``declared``
    provides, with the distributions that do (or "not installed")."""
    imported = set().union(*(_imports(s) for s in sources))
    third_party = imported - set(sys.stdlib_module_names) - _local_modules()
    distributions = metadata.packages_distributions()
    missing: dict[str, object] = {}
    for module in sorted(third_party):
        provided_by = {_requirement_name(d) for d in distributions.get(module, [])}
        if not provided_by & declared:
            missing[module] = sorted(provided_by) or "not installed"
    return missing


def test_every_third_party_import_is_declared_directly() -> None:
    sources = [p.read_text() for p in _python_sources()] + _notebook_sources()
    missing = _undeclared(sources, _declared())
    assert not missing, f"imported but not declared in pyproject.toml: {missing}"


def test_the_check_finds_an_undeclared_import() -> None:
    # what 52a2d59 had: scipy imported by a test, installed, but in no extra
    source = "import numpy\nfrom scipy.spatial import ConvexHull\nimport bert_gym, json\n"
    assert _undeclared([source], _declared() - {"scipy"}) == {"scipy": ["scipy"]}
    assert _undeclared([source], _declared()) == {}
    assert _undeclared(["import no_such_module_here"], _declared()) == {
        "no_such_module_here": "not installed"
    }
    assert _requirement_name("Minari[hdf5]>=0.5.4") == "minari"


def _readme_setup_commands() -> list[str]:
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Set up", 1)[1]
    block = re.search(r"```bash\n(.*?)```", section, re.S).group(1)
    return [line for line in block.splitlines() if line.strip()]


def test_ci_runs_the_readme_setup_commands_verbatim() -> None:
    commands = _readme_setup_commands()
    assert len(commands) == 2, commands  # one installs, one runs the test suite
    install, test = commands
    assert "python3 -m venv" in install  # a fresh virtualenv, nothing from the host
    assert "pytest" in test
    ci = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert install in ci and test in ci
    assert ci.index(install) < ci.index(test)


def test_the_test_command_runs_in_the_virtualenv_it_installed() -> None:
    # a test run from another interpreter would test the host's packages, not the install
    install, _ = _readme_setup_commands()
    venv = re.search(r"python3 -m venv (\S+)", install).group(1)
    assert f". {venv}/bin/activate" in install


def _commit_msg_hook(message: str, tmp_path: Path) -> int:
    path = tmp_path / "COMMIT_EDITMSG"
    path.write_text(message)
    hook = ROOT / ".githooks" / "commit-msg"
    return subprocess.run(["bash", str(hook), str(path)], capture_output=True).returncode


def test_commit_msg_hook_holds_the_subject_to_72_characters(tmp_path: Path) -> None:
    assert _commit_msg_hook("Env: info['is_success'] on crossing\n\nWhy.\n", tmp_path) == 0
    assert _commit_msg_hook("x" * 72 + "\n", tmp_path) == 0
    assert _commit_msg_hook("x" * 73 + "\n", tmp_path) == 1
    assert _commit_msg_hook("Subject\nbody without a blank line\n", tmp_path) == 1
    assert _commit_msg_hook("# only a comment\n", tmp_path) == 1
