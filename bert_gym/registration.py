"""Gymnasium registration of the bert-gym environments."""

from __future__ import annotations

import gymnasium


def register_envs() -> None:
    """Register ``BertCrawl-v0`` (idempotent)."""
    if "BertCrawl-v0" not in gymnasium.registry:
        gymnasium.register(id="BertCrawl-v0", entry_point="bert_gym.env:BertCrawlEnv")
