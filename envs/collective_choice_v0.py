"""``collective_choice_v0``: the N-agent collective-choice game of Salhab, Malhamé and Le Ny (IEEE TAC 2018).

The PettingZoo entry points (``parallel_env``, ``env``, ``raw_env``) of
:class:`envs.collective_choice.CollectiveChoiceEnv`, whose docstring is the environment's
documentation (Description, Action Space, Observation Space, Rewards, Starting State, Episode End,
Arguments, Version History).
"""

from __future__ import annotations

from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec

from .collective_choice import (
    CollectiveChoiceCore,
    CollectiveChoiceEnv,
    TypeTable,
    equilibrium_control_bound,
    proportional_types,
    save_episode,
)

__all__ = [
    "CollectiveChoiceCore",
    "CollectiveChoiceEnv",
    "TypeTable",
    "env",
    "equilibrium_control_bound",
    "parallel_env",
    "proportional_types",
    "raw_env",
    "save_episode",
]


def parallel_env(**kwargs) -> CollectiveChoiceEnv:
    """The ParallelEnv (module docstring for the arguments)."""
    return CollectiveChoiceEnv(**kwargs)


def raw_env(**kwargs):
    """The AEC version without wrappers: ``parallel_to_aec(parallel_env(**kwargs))``."""
    return parallel_to_aec(CollectiveChoiceEnv(**kwargs))


def env(**kwargs):
    """The AEC version with PettingZoo's usual wrapper (OrderEnforcingWrapper).

    Clipping of out-of-bounds actions is done (vectorized) by the parallel env itself when
    ``clip_actions=True``, so ClipOutOfBoundsWrapper, which would warn on each clipped action, is not added.
    """
    return wrappers.OrderEnforcingWrapper(raw_env(**kwargs))
