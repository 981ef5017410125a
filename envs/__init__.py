"""PettingZoo / Gymnasium environments of the collective-choice game.

>>> from envs import collective_choice_v0
>>> env = collective_choice_v0.parallel_env()

Importing this package also registers the single-deviator Gymnasium environment
``collective_choice/Deviation-v0`` (:mod:`envs.deviation`), so ``gymnasium.make`` finds it.
"""

from . import collective_choice_v0, deviation

__all__ = ["collective_choice_v0", "deviation"]
