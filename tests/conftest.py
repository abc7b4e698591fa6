"""Shared test settings: headless rendering and the ``--run-slow`` flag for long scenarios."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--run-slow",
        action="store_true",
        default=False,
        help="also run the long scenarios marked slow (full-length walks, long rollouts)",
    )


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if config.getoption("--run-slow"):
        return
    skip = pytest.mark.skip(reason="long scenario: run with --run-slow")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)
