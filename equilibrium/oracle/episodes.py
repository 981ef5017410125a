"""Many independent episodes at once (:mod:`equilibrium.oracle`): population sums and exact best responses.

The batched form of :func:`~equilibrium.oracle.best_responses` with ``agents=[d]``: C episodes, each with one
deviator d_c whose others (N − 1 agents, fixed policies) enter only through their sum Σ_{j≠d} x_{j,k}, and
those sums in closed form when the others play an equilibrium's laws (:func:`population_sum_paths`).
Used by the natively vectorized deviation env (:mod:`envs.deviation_vector`), which never forms the
episodes' N-agent trajectories.
"""

from __future__ import annotations

import numpy as np

from ..nonuniform import NonuniformGame
from ._checks import _check_episodes
from .gains import deviation_gains
from .sweep import ExploitabilityResult, _finish, _forward, _sweep, _sweep_types

__all__ = ["deviator_best_responses", "population_sum_paths"]


def population_sum_paths(eq, X0, *, choice, agent_types=None) -> np.ndarray:
    """(K+1, C, n) Σ_i x_{i,k} over the N agents of each of C episodes, every agent playing ``eq``'s laws.

    Closed form: an agent of type θ in basin c is at x_{i,k} = Φ_c^θ(k) x_{i,0} + o_c^θ(k)
    (``eq.closed_loop_affine``, :mod:`equilibrium.protocol`; one type: Φ(k) for every basin and
    o_c(k) = g^c_k, eq. (8) eq:ctr; section 5: eq. (31) eq:ctrinit), so per episode

        Σ_i x_{i,k} = Σ_{(θ, c)} [Φ_c^θ(k) Σ_{i ∈ (θ, c)} x_{i,0} + n_{θc} o_c^θ(k)],

    from the counts n_{θc} and the initial-state sums of each (type, basin) cell: O(C N n) work for
    the sums, then one (C, T l (1 + n)) @ (T l (1 + n), (K+1) n) product; no trajectory is formed.

    Args:
        eq: an :class:`~equilibrium.Equilibrium` or ``NonuniformEquilibrium``.
        X0: (C, N, n) initial states.
        choice: (C, N) the agents' basins (``eq.choice``).
        agent_types: (C, N) the agents' types (None: all type 0, a one-type game).
    """
    X0 = np.asarray(X0, dtype=np.float64)
    C, _, n = X0.shape
    Phi, off = eq.closed_loop_affine
    T, l, K1 = Phi.shape[:3]
    cells = T * l
    cell = np.asarray(choice) if agent_types is None else np.asarray(agent_types) * l + np.asarray(choice)
    flat = (np.arange(C)[:, None] * cells + cell).ravel()
    counts = np.bincount(flat, minlength=C * cells).reshape(C, cells)
    sums = [np.bincount(flat, weights=X0[..., i].ravel(), minlength=C * cells) for i in range(n)]  # loop over n
    S0 = np.stack(sums, axis=-1).reshape(C, cells * n)
    # rows (cell, j) of Φ_cell(k)_{ij} and rows cell of o_cell(k), columns (k, i)
    maps = np.concatenate([off.reshape(cells, K1 * n),
                           Phi.reshape(cells, K1, n, n).transpose(0, 3, 1, 2).reshape(cells * n, K1 * n)])
    out = np.concatenate([counts, S0], axis=1) @ maps
    return np.ascontiguousarray(out.reshape(C, K1, n).transpose(1, 0, 2))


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
    N, X, U, others_sum, a = _check_episodes(game, X, U, others_sum, n_agents, agent_types)
    C = X.shape[1]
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
