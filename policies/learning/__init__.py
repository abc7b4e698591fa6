"""Learning on top of the expert: the residual env, SB3 training, imitation and Minari
demonstrations (``bert-crawl train``, ``bert-crawl collect``)."""
