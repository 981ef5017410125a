"""Logic of the ``collective_choice_v0`` environment (the public entry point is :mod:`envs.collective_choice_v0`).

* :mod:`.core` — :class:`CollectiveChoiceCore`, the vectorized N-agent simulator (arrays in, arrays out),
  and :class:`TypeTable` for nonuniform populations (paper section 5).
* :mod:`.env` — :class:`CollectiveChoiceEnv`, the PettingZoo ParallelEnv built on the core.
* :mod:`.observations` — the observation modes.
* :mod:`.bounds` — the derivation of the action bounds from the equilibrium feedback laws.
* :mod:`.render` — matplotlib rendering and :func:`save_episode`.
"""

from .bounds import control_maps, equilibrium_control_bound, nonuniform_control_bound
from .core import CollectiveChoiceCore, CoreStep, TypeTable
from .env import CollectiveChoiceEnv, proportional_types
from .observations import MODES as OBSERVATION_MODES
from .render import save_episode

VectorizedCore = CollectiveChoiceCore

__all__ = [
    "OBSERVATION_MODES",
    "CollectiveChoiceCore",
    "CollectiveChoiceEnv",
    "CoreStep",
    "TypeTable",
    "VectorizedCore",
    "control_maps",
    "equilibrium_control_bound",
    "nonuniform_control_bound",
    "proportional_types",
    "save_episode",
]
