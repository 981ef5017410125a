"""A MAPPO-style actor-critic for parameter sharing: local actor, critic that also sees the mean field.

Centralized training, decentralized execution (Yu et al. 2022, MAPPO; the mean field as the global
state, as in mean-field MARL): every agent's observation is (x_i, τ, x̄_k) (``collective_choice_v0``'s
"mean" mode, with the type one-hot in a nonuniform game), and

* the **actor** π(a | x_i, τ) sees the agent's own columns only: the x̄ columns are multiplied by 0
  before its network (:class:`MaskedFlatten`), so the learned policy ignores x̄ exactly and its
  exploitability is the oracle's exact value (no first-order approximation);
* the **critic** V(x_i, τ, x̄_k) sees everything: the realized mean path, which differs from episode
  to episode with the draw X0 ~ P0, explains part of each agent's return (the social cost
  q/2 |x_i − x̄_k|²) that a critic of (x_i, τ) alone must treat as noise.

Everything else is SB3's ``ActorCriticPolicy`` with separate (non-shared) feature extractors.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.preprocessing import get_flattened_obs_dim
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

__all__ = ["MaskedFlatten", "MeanCriticPolicy"]


class MaskedFlatten(BaseFeaturesExtractor):
    """Flattened observations with the columns ``hidden`` set to 0 (same width, so the networks after it
    have the critic's input size; the zeroed inputs carry no information)."""

    def __init__(self, observation_space: spaces.Box, hidden: Sequence[int] = ()):
        dim = get_flattened_obs_dim(observation_space)
        super().__init__(observation_space, dim)
        hidden = [int(c) for c in hidden]
        if any(not 0 <= c < dim for c in hidden):
            raise ValueError(f"hidden columns must lie in 0..{dim - 1}, got {hidden}")
        mask = th.ones(dim)
        mask[hidden] = 0.0
        self.register_buffer("mask", mask)
        self.flatten = th.nn.Flatten()

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return self.flatten(observations) * self.mask


class MeanCriticPolicy(ActorCriticPolicy):
    """``ActorCriticPolicy`` whose actor does not see the observation columns ``actor_hidden`` (the x̄
    columns of the "mean" layout) and whose critic sees all of them (module docstring).

    Args:
        actor_hidden: the observation columns hidden from the actor (required, non-empty).
        Everything else: as ``ActorCriticPolicy`` (``share_features_extractor`` is forced to False).
    """

    def __init__(self, observation_space, action_space, lr_schedule, *, actor_hidden: Sequence[int], **kwargs):
        if not len(actor_hidden):
            raise ValueError("actor_hidden must name at least one observation column (the x̄ columns)")
        self.actor_hidden = [int(c) for c in actor_hidden]
        kwargs["share_features_extractor"] = False
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)
        # the actor's extractor: no parameters, so the optimizer built by super().__init__ is unchanged
        self.pi_features_extractor = MaskedFlatten(observation_space, self.actor_hidden)
        self.features_extractor = self.pi_features_extractor

    def _get_constructor_parameters(self) -> dict:
        data = super()._get_constructor_parameters()
        data.pop("share_features_extractor", None)
        data["actor_hidden"] = self.actor_hidden
        return data
