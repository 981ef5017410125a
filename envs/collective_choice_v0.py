"""``collective_choice_v0``: the N-agent collective-choice game of Salhab, Malhamé and Le Ny (IEEE TAC 2018).

The PettingZoo entry points (``parallel_env``, ``env``, ``raw_env``) of
:class:`envs.collective_choice.CollectiveChoiceEnv`, whose docstring is the environment's
documentation (Description, Action Space, Observation Space, Rewards, Starting State, Episode End,
Arguments, Version History).
"""

from __future__ import annotations

import inspect

import numpy as np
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


def parallel_env(n_agents: int | None = None, *, game=None, preset: str | None = None, population=None,
                 observation: str = "local", dtype=np.float32, max_cycles: int | None = None,
                 render_mode: str | None = None, equilibrium=None, clip_actions: bool = True, action_bound=None,
                 agent_types=None, record: bool = False, render_max_agents: int = 2000) -> CollectiveChoiceEnv:
    """The ParallelEnv (module docstring for the arguments)."""
    return CollectiveChoiceEnv(n_agents, game=game, preset=preset, population=population, observation=observation,
                               dtype=dtype, max_cycles=max_cycles, render_mode=render_mode, equilibrium=equilibrium,
                               clip_actions=clip_actions, action_bound=action_bound, agent_types=agent_types,
                               record=record, render_max_agents=render_max_agents)


def raw_env(*args, **kwargs):
    """The AEC version without wrappers: ``parallel_to_aec(parallel_env(...))`` (same arguments)."""
    return parallel_to_aec(parallel_env(*args, **kwargs))


def env(*args, **kwargs):
    """The AEC version with PettingZoo's usual wrapper (OrderEnforcingWrapper); same arguments as ``parallel_env``.

    Clipping of out-of-bounds actions is done (vectorized) by the parallel env itself when
    ``clip_actions=True``, so ClipOutOfBoundsWrapper, which would warn on each clipped action, is not added.
    """
    return wrappers.OrderEnforcingWrapper(raw_env(*args, **kwargs))


# raw_env and env take exactly parallel_env's arguments: inspect.signature shows them (one list, one place)
raw_env.__signature__ = inspect.signature(parallel_env).replace(return_annotation=inspect.Signature.empty)
env.__signature__ = raw_env.__signature__
