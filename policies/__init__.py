"""The thesis controller for Bert, and what is built on it: evaluation, learning, the CLI.

    from policies import CrawlPolicy
    policy = CrawlPolicy()                   # thesis defaults, e.g. SM threshold 0.03 m
    action, state = policy.predict(obs, state=None, episode_start=None, deterministic=True)

Subpackages, arrows one way (``docs/architecture.md``): :mod:`policies.crawl` (the controller:
numpy and ``bert_gym.{robot, kinematics, observation}`` only), :mod:`policies.harness` (one
episode of any policy), :mod:`policies.evaluation`, :mod:`policies.learning`,
:mod:`policies.cli`. Importing this package registers ``BertCrawlResidual-v0``.
"""

import gymnasium

from policies.crawl.gait import CrawlController, Error, GaitParams, Phase, Telemetry
from policies.crawl.policy import CrawlPolicy

if "BertCrawlResidual-v0" not in gymnasium.registry:  # the expert inside, a residual on top
    gymnasium.register(
        id="BertCrawlResidual-v0", entry_point="policies.learning.residual:make_residual_env"
    )

__all__ = ["CrawlController", "CrawlPolicy", "Error", "GaitParams", "Phase", "Telemetry"]
