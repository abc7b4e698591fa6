"""What ``BertCrawlEnv`` says when it is used after ``close()`` or rendered without a mode."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from gymnasium import error


def check_open(env: Any, method: str) -> None:
    """``gymnasium.error.ClosedEnvironmentError`` if ``env`` was closed: after ``close()`` its
    GL contexts are gone (a render would be a black frame) and it must not step on."""
    if getattr(env, "_closed", False):
        raise error.ClosedEnvironmentError(
            f"{type(env).__name__}: {method}() after close(); make a new env"
        )


def check_render_mode(render_mode: str | None, modes: Sequence[str]) -> None:
    """``ValueError`` saying what to pass, for an env made with ``render_mode=None``."""
    if render_mode is None:
        raise ValueError(
            f"render_mode is None: pass render_mode= one of {', '.join(map(repr, modes))} to "
            "gym.make to render (e.g. gym.make('BertCrawl-v0', render_mode='rgb_array'))"
        )
