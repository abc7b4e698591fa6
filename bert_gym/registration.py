"""Gymnasium registration of the environments of :mod:`bert_gym`."""

from __future__ import annotations

import gymnasium


def register_envs() -> None:
    """Register ``BertCrawl-v0`` and ``BertCrawlSuite-v0`` (a suite terrain every episode);
    idempotent. Envs with a controller inside are registered by the package of that controller.
    """
    if "BertCrawl-v0" not in gymnasium.registry:
        gymnasium.register(id="BertCrawl-v0", entry_point="bert_gym.env:BertCrawlEnv")
    if "BertCrawlSuite-v0" not in gymnasium.registry:
        gymnasium.register(id="BertCrawlSuite-v0", entry_point="bert_gym.wrappers:make_suite_env")
