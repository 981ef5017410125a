"""PettingZoo / Gymnasium environments of the collective-choice game.

>>> from envs import collective_choice_v0
>>> env = collective_choice_v0.parallel_env()
"""

from . import collective_choice_v0

__all__ = ["collective_choice_v0"]
