"""Realized ε (initial states known, section 3): exact best responses of every agent (:mod:`equilibrium.oracle`)."""

from __future__ import annotations

import numpy as np

from ..nonuniform import NonuniformGame
from ._checks import _check_agents, _check_dynamics, _check_equilibrium
from .gains import deviation_gains
from .sweep import (
    ExploitabilityResult,
    _agent_blocks,
    _closed_loop_affine,
    _finish,
    _forward,
    _others_mean,
    _sweep,
    _sweep_types,
)

_DEFAULT_CHUNK_BYTES = 2**27  # X and U of one chunk of agents (128 MB)


def best_responses(game, eq=None, X0=None, *, trajectories=None, agents=None, agent_types=None,
                   return_trajectories: bool = False, chunk_size: int | None = None) -> ExploitabilityResult:
    """Exact best responses and ε_i of the agents of a finite population (:mod:`equilibrium.oracle`).

    Give either an equilibrium and the initial states (every agent plays ``eq``'s feedback laws
    u = −K_k x − k_k^{c(x_0)}, eq. (8) eq:ctr), or the joint trajectories of any fixed policies.

    Args:
        game: the :class:`~equilibrium.game.Game`.
        eq: an :class:`~equilibrium.result.Equilibrium` of ``game`` (computed for Empirical(X0)
            — section 3 — or for a distribution, the others then playing its laws from X0).
        X0: (N, n) initial states, with ``eq``.
        trajectories: (X, U), X (K+1, N, n), U (K, N, m): what every agent does. Each agent's own
            trajectory must satisfy the dynamics; exact if the others' trajectories do not react
            to agent i (otherwise first-order, see :mod:`equilibrium.oracle`).
        agents: indices of the agents to evaluate (default: all N). The others' mean always uses
            all N agents.
        agent_types: :class:`~equilibrium.nonuniform.NonuniformGame` only: (N,) type index of each
            agent (section 5). Default: the equilibrium's own ``agent_types`` (an Empirical
            equilibrium of these N agents) or type 0 in a single-type game; otherwise required.
        return_trajectories: also return the best-response states and controls of ``agents``.
        chunk_size: agents per block (memory O(chunk_size K (n + m))); default: 128 MB blocks.

    Returns:
        :class:`ExploitabilityResult` (setting "realized").

    Cost: O(N K n (n + m + l)) time. With ``eq`` and N > ``chunk_size`` the rollout is streamed in
    blocks, and the realized mean is obtained from the closed-loop affine form
    x_{i,k} = Φ_k x_{i,0} + g^{c_i}_k, x̄_k = Φ_k x̄_0 + Σ_j (counts_j / N) g^j_k (equal to the mean of
    the rollout up to rounding, ~1e-15 relative).

    Nonuniform game (section 5): agent i of type θ tracks z_i with (Ad_θ, Bd_θ) and terminal weight
    M_θj for target j; one recursion per type and distinct M_θj (:func:`deviation_gains`), the agent
    part c_i per such group (:func:`_sweep_types`); the others play their per-type laws
    (eq. (31) eq:ctrinit) from X0, or the given trajectories. The streamed mean uses
    x_{i,k} = Φ_{c_i}^{θ_i}(k) x_{i,0} + o_{c_i}^{θ_i}(k) (``closed_loop_transitions``, offsets of
    ``coefficients``). Cost O(N K n (n + m + l) · groups per type).
    """
    K, n, m = game.steps, game.n, game.m
    if chunk_size is None:
        chunk_size = max(1, _DEFAULT_CHUNK_BYTES // (8 * (K + 1) * (n + m)))
    elif isinstance(chunk_size, bool) or not isinstance(chunk_size, int | np.integer) or chunk_size < 1:
        raise ValueError(f"chunk_size must be a positive integer, got {chunk_size!r}")
    if (trajectories is None) == (eq is None):
        raise ValueError("give exactly one of eq (with X0) or trajectories=(X, U); got "
                         f"eq={'given' if eq is not None else None}, "
                         f"trajectories={'given' if trajectories is not None else None}")
    if eq is not None:
        _check_equilibrium(game, eq)
        if X0 is None:
            raise ValueError("X0 (N, n) must be given with eq")
        X0 = game._check_states(X0)
    typed = isinstance(game, NonuniformGame)  # section 5: per-type recursions (the mathematics differs)
    if eq is not None:
        N = X0.shape[0]
        a = eq._types(agent_types, N)
        choice = eq.choice(X0, agent_types=a)
        if N <= chunk_size:
            Xf, Uf = eq.rollout(X0, choice=choice, agent_types=a)
            xbar = Xf.mean(axis=1)

            def block(idx):
                return Xf[:, idx], Uf[:, idx]
        else:
            xbar = _streamed_mean(game, eq, X0, choice, a)

            def block(idx):
                return eq.rollout(X0[idx], choice=choice[idx], agent_types=a[idx])
        source = ("per-type equilibrium feedback laws (eq. (31) eq:ctrinit)" if typed
                  else "equilibrium feedback laws (eq. (8) eq:ctr)")
    else:
        if X0 is not None:
            raise ValueError("X0 must not be given with trajectories (X[0] holds the initial states)")
        if not isinstance(trajectories, tuple | list) or len(trajectories) != 2:
            raise TypeError(f"trajectories must be a pair (X, U), got {type(trajectories).__name__}")
        Xf, Uf = game._check_trajectory(*trajectories)
        N = Xf.shape[1]
        a = game.check_agent_types(agent_types, N)
        xbar = Xf.mean(axis=1)

        def block(idx):
            Xc, Uc = Xf[:, idx], Uf[:, idx]
            _check_dynamics(game, Xc, Uc, idx, a[idx])
            return Xc, Uc
        source = "given trajectories"
    agents = _check_agents(agents, N)
    gains = deviation_gains(game, N)
    q_eff = gains[0][0].q_effective if typed else gains.q_effective
    A = agents.size
    eq_cost = np.empty(A)
    V = np.empty((A, game.l))
    reg = np.empty(A)
    jT = np.empty(A, dtype=np.int64)
    Xb = np.empty((K + 1, A, n)) if return_trajectories else None
    Ub = np.empty((K, A, m)) if return_trajectories else None
    for sl, idx in _agent_blocks(agents, chunk_size):
        Xc, Uc = block(idx)
        eq_cost[sl] = game.cost(Xc, Uc, mean=xbar, agent_types=a[idx])
        if typed:
            V[sl], reg[sl], jT[sl], xb, ub = _sweep_types(game, gains, Xc, Uc, a[idx],
                                                          lambda Xs, sel: _others_mean(Xs, xbar, N),
                                                          return_trajectories)
            if return_trajectories:
                Xb[:, sl], Ub[:, sl] = xb, ub
            continue
        V[sl], reg[sl], jT[sl], hist = _sweep(game, gains, Xc, Uc, _others_mean(Xc, xbar, N), return_trajectories)
        if return_trajectories:
            Xb[:, sl], Ub[:, sl] = _forward(game, gains, Xc[0], np.argmin(V[sl], axis=1), hist)
    eps, best, target = _finish(V, reg, jT)
    of = f" agents of {game.n_types} type(s)" if typed else " agents"
    return ExploitabilityResult(
        agents=agents, eps=eps, equilibrium_cost=eq_cost, best_response_cost=best,
        best_response_target=target, target_costs=V, n_agents=N, q_effective=q_eff,
        setting="realized", best_response_states=Xb, best_response_controls=Ub,
        message=(f"exact unilateral best responses of {A} of N = {N}{of} against the others' realized "
                 f"trajectories ({source}); q' = q(1-1/N)^2 = {q_eff:.6g}"),
        agent_types=np.asarray(a[agents]) if typed else None)


def _streamed_mean(game, eq, X0: np.ndarray, choice: np.ndarray, a: np.ndarray) -> np.ndarray:
    """(K+1, n) the realized mean without a first rollout pass: each agent's path is affine in its x_0."""
    K, n, l = game.steps, game.n, game.l
    N = X0.shape[0]
    if not isinstance(game, NonuniformGame):  # x_k = Φ_k x_0 + g^c_k (one closed loop for all agents)
        Phi, g = _closed_loop_affine(game, eq)
        counts = np.bincount(choice, minlength=l)
        return Phi @ X0.mean(axis=0) + np.einsum("j,kji->ki", counts / N, g)
    # x_{i,k} = Φ_c^θ(k) x_{i,0} + o_c^θ(k): sums of x_0 and counts per (type, basin) cell
    Tl = game.n_types * l
    cell = a * l + choice
    counts = np.bincount(cell, minlength=Tl).astype(float)
    S0 = np.stack([np.bincount(cell, weights=X0[:, i], minlength=Tl) for i in range(n)], axis=1)
    Phi = game.closed_loop_transitions.reshape(Tl, K + 1, n, n)
    off = game.coefficients(eq.mean_path).offsets.reshape(Tl, K + 1, n)
    return (np.einsum("ckab,cb->ka", Phi, S0) + np.einsum("c,cka->ka", counts, off)) / N


def exploitability(game, eq=None, X0=None, *, trajectories=None, agent_types=None) -> np.ndarray:
    """(N,) ε_i = J_i(all play the given policies) − min_{u_i} J_i(u_i, others unchanged) ≥ 0.

    ``exploitability(game, eq, X0)`` for the equilibrium laws from known initial states (exact),
    or ``exploitability(game, trajectories=(X, U))`` for any fixed policies (see
    :func:`best_responses`; ``agent_types`` (N,) for a NonuniformGame).
    """
    return best_responses(game, eq, X0, trajectories=trajectories, agent_types=agent_types).eps
