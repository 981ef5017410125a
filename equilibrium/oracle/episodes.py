"""Exact best responses of the deviators of many independent episodes at once (:mod:`equilibrium.oracle`).

The batched form of :func:`~equilibrium.oracle.best_responses` with ``agents=[d]``: C episodes, each with one
deviator d_c whose others (N − 1 agents, fixed policies) enter only through their sum Σ_{j≠d} x_{j,k}.
Used by the natively vectorized deviation env (:mod:`envs.deviation_vector`), which never forms the
episodes' N-agent trajectories.
"""

from __future__ import annotations

import numpy as np

from ..nonuniform import NonuniformGame
from ._checks import _check_dynamics, _check_n_agents
from .gains import deviation_gains
from .sweep import ExploitabilityResult, _finish, _forward, _sweep, _sweep_types

__all__ = ["deviator_best_responses"]


def deviator_best_responses(game, X, U, others_sum, n_agents: int, *, agent_types=None,
                            return_trajectories: bool = False) -> ExploitabilityResult:
    """Exact best responses of C deviators of C independent episodes, each against its own others.

    The batched form of :func:`best_responses` with ``agents=[d]`` for many episodes at once (the
    deviation vector env, :mod:`envs.deviation_vector`): deviator c plays the trajectory X[:, c],
    U[:, c] under the given policy and the other N − 1 agents of its episode sum to
    ``others_sum[:, c]``; their mean z_c = others_sum_c / (N − 1) is tracked with weight
    q (1 − 1/N)² (:mod:`equilibrium.oracle`), and ``equilibrium_cost`` is ``Game.cost`` of X[:, c] against
    its episode's realized mean x̄_c = (others_sum_c + x_c) / N. No N-agent trajectory is needed.

    Args:
        X: (K+1, C, n), U: (K, C, m) the deviators' own trajectories (must satisfy the dynamics).
        others_sum: (K+1, C, n) Σ_{j≠d} x_{j,k} in each deviator's episode.
        n_agents: N ≥ 2.
        agent_types: NonuniformGame only: (C,) the deviators' types.

    Returns:
        :class:`ExploitabilityResult` over the C deviators (``agents`` = arange(C)).
    """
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
    xbar = (others_sum + X) / N
    z = others_sum / (N - 1)
    gains = deviation_gains(game, N)
    eq_cost = game.cost(X, U, mean=xbar, agent_types=a)
    typed = isinstance(game, NonuniformGame)  # section 5: per-type recursions (the mathematics differs)
    if typed:
        q_eff = gains[0][0].q_effective
        V, reg, jT, Xb, Ub = _sweep_types(game, gains, X, U, a, lambda Xs, sel: (lambda k: z[k, sel]),
                                          return_trajectories)
    else:
        q_eff = gains.q_effective
        V, reg, jT, hist = _sweep(game, gains, X, U, lambda k: z[k], return_trajectories)
        Xb, Ub = _forward(game, gains, X[0], np.argmin(V, axis=1), hist) if return_trajectories else (None, None)
    eps, best, target = _finish(V, reg, jT)
    return ExploitabilityResult(
        agents=np.arange(C), eps=eps, equilibrium_cost=eq_cost, best_response_cost=best,
        best_response_target=target, target_costs=V, n_agents=N, q_effective=q_eff, setting="realized",
        best_response_states=Xb, best_response_controls=Ub, agent_types=a if typed else None,
        message=f"exact best responses of {C} deviators of independent {N}-agent episodes; q' = {q_eff:.6g}")
