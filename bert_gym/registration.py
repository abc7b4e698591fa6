"""Gymnasium registration of the environments of :mod:`bert_gym`."""

from __future__ import annotations

import gymnasium


def register_envs() -> None:
    """Register ``BertCrawl-v0`` and ``BertCrawlSuite-v0`` (a suite terrain every episode);
    idempotent. ``BertCrawlResidual-v0`` (the expert inside) is registered by ``import policies``.
    """
    if "BertCrawl-v0" not in gymnasium.registry:
        gymnasium.register(id="BertCrawl-v0", entry_point="bert_gym.env:BertCrawlEnv")
    if "BertCrawlSuite-v0" not in gymnasium.registry:
        gymnasium.register(id="BertCrawlSuite-v0", entry_point="bert_gym.wrappers:make_suite_env")
