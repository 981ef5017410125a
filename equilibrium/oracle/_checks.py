"""Argument checks of the ε oracle (:mod:`equilibrium.oracle`)."""

from __future__ import annotations

import numpy as np

from ..protocol import check_same_game


def _check_n_agents(n_agents) -> int:
    if isinstance(n_agents, bool) or not isinstance(n_agents, int | np.integer) or n_agents < 1:
        raise ValueError(f"n_agents must be a positive integer, got {n_agents!r}")
    return int(n_agents)


def _check_agents(agents, N: int) -> np.ndarray:
    if agents is None:
        return np.arange(N)
    a = np.atleast_1d(np.asarray(agents))
    if a.ndim != 1 or a.size == 0 or not np.issubdtype(a.dtype, np.integer):
        raise ValueError(f"agents must be a non-empty 1-D array of integer indices, got {agents!r}")
    if a.min() < 0 or a.max() >= N:
        raise ValueError(f"agents must be indices in [0, {N}), got min {a.min()} max {a.max()}")
    return a.astype(np.int64)


def _check_equilibrium(game, eq) -> None:
    eg = getattr(eq, "game", None)
    if eg is None or not hasattr(eq, "rollout"):
        raise TypeError(f"eq must be an Equilibrium, got {type(eq).__name__}")
    check_same_game(game, eg, what="eq")


def _check_dynamics(game, X, U, idx, types) -> None:
    """Each evaluated agent's given trajectory must satisfy x_{k+1} = Ad_θ x_k + Bd_θ u_k (its type's)."""
    Ad, Bd, _ = game.type_arrays
    pred = np.empty_like(X[1:])
    for th in np.unique(types):  # loop over types (one for a uniform game)
        s = np.flatnonzero(types == th)
        pred[:, s] = X[:-1, s] @ Ad[th].T + U[:, s] @ Bd[th].T
    err = np.abs(X[1:] - pred)
    scale = 1.0 + np.abs(X[1:]).max(initial=0.0) + np.abs(pred).max(initial=0.0)
    worst = float(err.max(initial=0.0))
    if worst > 1e-9 * scale:
        k, a, _ = np.unravel_index(int(np.argmax(err)), err.shape)
        agent = idx.start + int(a) if isinstance(idx, slice) else int(idx[a])
        raise ValueError("trajectories: X must follow the dynamics X[k+1] = X[k] Adᵀ + U[k] Bdᵀ for the "
                         f"evaluated agents; agent {agent} at step {k} is off by {worst:.3g}")


def _check_episodes(game, X, U, others_sum, n_agents, agent_types=None):
    """The inputs of the batched deviator problems (C independent episodes, one deviator each):
    N ≥ 2, X (K+1, C, n) and U (K, C, m) that follow the deviators' dynamics, ``others_sum`` of X's
    shape. Returns (N, X, U, others_sum, agent_types (C,))."""
    N = _check_n_agents(n_agents)
    if N < 2:
        raise ValueError(f"n_agents must be >= 2 (a deviator and its others), got {N}")
    X, U = game._check_trajectory(X, U)
    others_sum = np.asarray(others_sum, dtype=np.float64)
    if others_sum.shape != X.shape:
        raise ValueError(f"others_sum must have the shape of X {X.shape}, got {others_sum.shape}")
    C = X.shape[1]
    a = game.check_agent_types(agent_types, C)
    _check_dynamics(game, X, U, np.arange(C), a)
    return N, X, U, others_sum, a
