"""The thesis controller for Bert: virtual-equilibrium balance and the static crawl gait."""
