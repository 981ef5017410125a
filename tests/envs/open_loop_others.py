"""An ``others=`` policy for the deviation envs' tests: fixed open-loop random controls (any fixed policy)."""

from __future__ import annotations

import numpy as np


class OpenLoopOthers:
    """``rollout(X0, *, agent_types=None) -> (X, U)`` with U (K, N, m) drawn once from N(0, 1) (``seed``) and X
    the game's own steps from X0 (the signature of :meth:`Equilibrium.rollout`)."""

    def __init__(self, game, n_agents: int, seed: int):
        self.game = game
        self.U = np.random.default_rng(seed).normal(size=(game.steps, n_agents, game.m))

    def rollout(self, X0, *, game=None, agent_types=None):
        game = self.game if game is None else game
        X = np.empty((game.steps + 1, X0.shape[0], game.n))
        X[0] = X0
        for k in range(game.steps):
            X[k + 1] = game.step(X[k], self.U[k])
        return X, self.U
