"""The thesis controller for Bert: virtual-equilibrium balance and the static crawl gait.

from policies import CrawlPolicy
policy = CrawlPolicy()                       # thesis defaults, e.g. SM threshold 0.03 m
action, state = policy.predict(obs, state=None, episode_start=None, deterministic=True)
"""

from policies.gait import CrawlController, Error, GaitParams, Phase, Telemetry
from policies.policy import CrawlPolicy

__all__ = ["CrawlController", "CrawlPolicy", "Error", "GaitParams", "Phase", "Telemetry"]
