"""Gymnasium registration of the bert-gym environments."""

from __future__ import annotations

import gymnasium


def register_envs() -> None:
    """Register ``BertCrawl-v0``, ``BertCrawlSuite-v0`` and ``BertCrawlResidual-v0``
    (idempotent).

    The residual env (the expert inside, a residual action on top) lives in
    :mod:`policies.residual`; the string entry point imports it only when it is made.
    """
    if "BertCrawl-v0" not in gymnasium.registry:
        gymnasium.register(id="BertCrawl-v0", entry_point="bert_gym.env:BertCrawlEnv")
    if "BertCrawlSuite-v0" not in gymnasium.registry:  # a new suite terrain every episode
        gymnasium.register(id="BertCrawlSuite-v0", entry_point="policies.residual:make_suite_env")
    if "BertCrawlResidual-v0" not in gymnasium.registry:
        gymnasium.register(
            id="BertCrawlResidual-v0", entry_point="policies.residual:make_residual_env"
        )
