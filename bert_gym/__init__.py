"""bert-gym: DLR's series-elastic quadruped Bert in MuJoCo, as a Gymnasium environment.

Importing this package registers ``BertCrawl-v0``.
"""

from bert_gym.registration import register_envs

__version__ = "0.1.0"

register_envs()

__all__ = ["__version__"]
