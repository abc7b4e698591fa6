"""Which courses an evaluation walks and what crossing one means.

A course is **crossed** when the trunk has travelled :func:`crossing_goal` metres along +x
(:mod:`bert_gym.crossing`, where the goal is defined and why; the env's ``info["is_success"]``)
within the time limit, without a fall or a controller stop (the one definition of success,
:func:`policies.evaluation.records.classify`).

Suites come from :func:`terrains.suite` by name, or from a JSON file of the user's own
(:func:`load_suite`), or as one spec (:func:`parse_terrain`). Bad input raises
:class:`~policies.usage.UsageError` with one line naming the file and entry.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Final

import terrains
from bert_gym.crossing import CROSSING_MARGIN, HALF_BODY, TRUNK_START_X, crossing_goal
from policies.usage import UsageError, check_positive
from terrains.suites import check_name

# the front feet are HALF_BODY ahead of the trunk: at the largest goal they still stand on the map
MAX_GOAL: Final[float] = terrains.GRID_X_MAX - HALF_BODY - CROSSING_MARGIN - TRUNK_START_X


def load_suite(suite: str) -> tuple[str, list[dict[str, Any]]]:
    """``(label, specs)`` of a suite name (one of ``terrains.SUITES``) or of a JSON suite file.

    A file holds a JSON list of specs ``{"name", "kind", "seed", **params, "goal"?}``; a missing
    ``name`` becomes ``"<kind>_<index>"``, a missing ``seed`` 0 (so that every episode can be
    replayed). The label is the suite name or the file's path as given."""
    if suite in terrains.SUITES:
        return suite, terrains.suite(suite)
    path = Path(suite)
    if path.suffix.lower() != ".json" and not path.exists():
        raise UsageError(
            f"unknown terrain suite {suite!r}: give one of {', '.join(terrains.SUITES)} "
            "or a JSON file of terrain specs"
        )
    data = _parse_json(_read_suite_file(path, suite), f"suite file {suite}")
    if not isinstance(data, list) or not data:
        kinds = {dict: "object", str: "string", int: "number", float: "number", bool: "boolean"}
        got = "an empty list" if data == [] else f"a JSON {kinds.get(type(data), 'null')}"
        raise UsageError(f"suite file {suite}: must be a non-empty JSON list of specs, got {got}")
    return suite, check_specs(data, f"suite file {suite}")


def _read_suite_file(path: Path, suite: str) -> str:
    """The text of suite file ``path``: a regular file (a FIFO or a device would block the
    read), in UTF-8; else UsageError."""
    if path.exists() and not path.is_file():
        what = "a directory" if path.is_dir() else "not a regular file"
        raise UsageError(f"suite file {suite}: {what}; give a JSON file of terrain specs")
    try:
        return path.read_text(encoding="utf-8")
    except OSError as err:
        raise UsageError(f"suite file {suite}: cannot read it ({err.strerror})") from None
    except UnicodeDecodeError as err:
        raise UsageError(
            f"suite file {suite}: not UTF-8 text (byte {err.start}: {err.reason})"
        ) from None


def _parse_json(text: str, where: str) -> Any:
    """``text`` as JSON; UsageError naming ``where`` for invalid or too deeply nested JSON."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        raise UsageError(f"{where}: not JSON ({err.msg} at line {err.lineno})") from None
    except RecursionError:
        raise UsageError(f"{where}: JSON nested too deeply to be a terrain spec") from None


def resolve_suite(suite: str | list[dict[str, Any]]) -> tuple[str, list[dict[str, Any]]]:
    """``(label, specs)`` of ``suite``: a suite name, a JSON suite file's path
    (:func:`load_suite`), or a list of specs (label ``"custom"``, checked like a file)."""
    if isinstance(suite, str):
        return load_suite(suite)
    if isinstance(suite, list) and suite:
        return "custom", check_specs(suite, "suite")
    raise UsageError(f"suite must be a suite name, a JSON file or a list of specs, got {suite!r}")


def parse_terrain(text: str) -> list[dict[str, Any]]:
    """The one-spec suite of ``--terrain '{"kind": ...}'`` (a JSON object, defaults as in a
    suite file, the name defaulting to the kind)."""
    spec = _parse_json(text, "--terrain")
    if not isinstance(spec, dict):
        raise UsageError(f"--terrain: must be a JSON object with a 'kind', got {text!r}")
    spec.setdefault("name", spec.get("kind") if isinstance(spec.get("kind"), str) else "terrain")
    return check_specs([spec], "--terrain")


def check_specs(specs: list[Any], where: str) -> list[dict[str, Any]]:
    """``specs`` checked (a dict each, valid for ``terrains``, a goal on the map, unique names)
    and completed with default names and seeds; UsageError naming ``where`` and the entry."""
    out: list[dict[str, Any]] = []
    names: dict[str, int] = {}
    for index, spec in enumerate(specs):
        label = f"{where}: entry {index}"
        if not isinstance(spec, dict):
            raise UsageError(f"{label}: must be a JSON object with a 'kind', got {spec!r}")
        if isinstance(spec.get("name"), str):
            label += f" ({spec['name']!r})"
        entry = dict(spec)
        entry.setdefault("seed", 0)
        try:
            goal = crossing_goal(entry)
            if "name" in entry:  # a default name, <kind>_<index>, is safe
                check_name(entry["name"])
        except ValueError as err:
            raise UsageError(f"{label}: {err}") from None
        if entry.setdefault("name", f"{entry['kind']}_{index}") in names:
            raise UsageError(
                f"{label}: duplicate name {entry['name']!r} (also entry {names[entry['name']]})"
            )
        if not goal <= MAX_GOAL:
            raise UsageError(
                f"{label}: the goal {goal:g} m of trunk travel is beyond the map (at most "
                f"{MAX_GOAL:g} m: the map ends at x = {terrains.GRID_X_MAX:g} m)"
            )
        names[entry["name"]] = index
        out.append(entry)
    return out


def goals(
    specs: list[Mapping[str, Any]], override: float | None, name: str = "goal"
) -> list[float]:
    """The goal of every spec, m of trunk travel: ``override`` for all if given (a number > 0),
    else each spec's :func:`crossing_goal`."""
    if override is not None:
        goal = check_positive(name, override)
        if goal > MAX_GOAL:  # as a suite file's goal: the front feet must stay on the map
            raise UsageError(
                f"{name} must be at most {MAX_GOAL:g} m of trunk travel (the map ends at "
                f"x = {terrains.GRID_X_MAX:g} m), got {override!r}"
            )
        return [goal] * len(specs)
    return [crossing_goal(spec) for spec in specs]
