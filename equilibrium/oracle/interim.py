"""Interim ε (section 4): exact closed form over the others' initial-state distribution (:mod:`equilibrium.oracle`)."""

from __future__ import annotations

import numpy as np

from ..nonuniform import NonuniformGame
from ..populations import Empirical, Gaussian, GaussianMixture
from ._checks import _check_equilibrium, _check_n_agents
from .gains import deviation_gains
from .sweep import ExploitabilityResult, _closed_loop_affine, _finish, _forward, _sweep, _sweep_types


def _basin_moments(population, basins, split, xbar0):
    """P_j (l,), E[x_0 1_{D_j}] (l, n), E[x_0 x_0ᵀ] (n, n) for a Gaussian or a Gaussian mixture."""
    if isinstance(population, Gaussian):
        P, M1 = population.basin_moments(basins, split, xbar0=xbar0)
        S2 = population.cov + np.outer(population.mean, population.mean)
        return P, M1, S2
    if isinstance(population, GaussianMixture):
        P = 0.0
        M1 = 0.0
        S2 = 0.0
        for w, comp in zip(population.weights, population.components, strict=True):
            p, m1, s2 = _basin_moments(comp, basins, split, xbar0)
            P, M1, S2 = P + w * p, M1 + w * m1, S2 + w * s2
        return P, M1, S2
    raise TypeError("population must be Gaussian or GaussianMixture for the exact interim "
                    f"expectation, got {type(population).__name__}")


def interim_exploitability(game, eq, x0, n_agents: int, *, agent_types=None, population=None, others_mean=None,
                           return_trajectories: bool = False) -> ExploitabilityResult:
    """Interim ε (section 4): agent i knows its own initial state and P0, not the others' states.

    The others' initial states are i.i.d. from P0 and they play ``eq``'s laws (eq. (8) eq:ctr). Agent i
    commits to a plan given x_{i,0}; E[J_i] is the tracking cost of m_k = E z_k with weight
    q(1 − 1/N)² plus Q'/2 Σ_k tr Cov(z_k) (independent of the plan), so (:mod:`equilibrium.oracle`)

        ε_i^int(x_{i,0}) = E[J_i(u*_i) | x_{i,0}] − min_{u_i} E[J_i(u_i) | x_{i,0}]

    is exact: m_k = Φ_k μ0 + Σ_j P_j g^j_k with P_j the exact basin probabilities, and
    Cov(z_k) = Cov(x_k)/(N − 1) from the basin first moments.

    Args:
        game: the Game.
        eq: an Equilibrium of ``game`` (normally computed for ``population``).
        x0: (P, n) own initial states to evaluate (or (n,)).
        n_agents: N, the population size including agent i (N ≥ 2).
        population: P0 (default ``eq.population``): Gaussian or GaussianMixture.
        others_mean: optional (K+1, n) m_k = E[mean of the others] for others playing any policies
            independent of agent i (e.g. a Monte Carlo estimate for learned policies). Then the
            variance term is unknown and the two expected costs are NaN; ε is still exact given m.
        return_trajectories: also return the interim best-response plans.
        agent_types: :class:`~equilibrium.nonuniform.NonuniformGame` only: (P,) the type of each own
            state (agent i knows its type; default type 0 in a single-type game, else required).

    Returns:
        :class:`ExploitabilityResult` with setting "interim"; ``agents`` indexes the rows of x0.

    Nonuniform game (section 5): each other agent draws its type θ with the game's weights w_θ and
    x_0 from P0 independently, and plays its per-type law (eq. (31) eq:ctrinit), so in basin D_j^θ it is at
    x_k = Φ_j^θ(k) x_0 + o_j^θ(k) (``closed_loop_transitions``, offsets of ``coefficients``). With
    the basin statistics P_j^θ, E_θ[x_0 1_{D_j^θ}], E_θ[x_0x_0ᵀ 1_{D_j^θ}] (``basin_statistics``;
    second moments only for quadric types, a half-space type has one Φ^θ for all targets and uses
    E[x_0x_0ᵀ]):

        m_k    = Σ_θ w_θ Σ_j [Φ_j^θ(k) E_θ[x_0 1_D] + P_j^θ o_j^θ(k)]      (= G_p(x̂)_k),
        E|x_k|² = Σ_θ w_θ Σ_j [tr(Φ_j^θ E_θ[x_0x_0ᵀ1_D] Φ_j^θᵀ) + 2 o_j^θ·Φ_j^θ E_θ[x_0 1_D] + P_j^θ |o_j^θ|²],

    and agent i (type θ_i) tracks m with its own dynamics and terminal weights. Exact up to the
    accuracy of the basin statistics (exact polytope formulas for half-space types, the stated
    error bound of :mod:`equilibrium.nonuniform_quadric` for quadric ones).
    """
    _check_equilibrium(game, eq)
    N = _check_n_agents(n_agents)
    if N < 2:
        raise ValueError(f"n_agents must be >= 2 for the interim setting (agent i plus others), got {N}")
    x0 = game._check_states(np.atleast_2d(np.asarray(x0, dtype=float)), "x0")
    a = game.check_agent_types(agent_types, x0.shape[0])
    typed = isinstance(game, NonuniformGame)  # section 5: per-type recursions and basin statistics
    K = game.steps
    gains = deviation_gains(game, N)
    q_eff = gains[0][0].q_effective if typed else gains.q_effective
    if others_mean is not None:
        mpath = np.asarray(others_mean, dtype=float)
        if mpath.shape != (K + 1, game.n) or not np.all(np.isfinite(mpath)):
            raise ValueError(f"others_mean must be a finite ({K + 1}, {game.n}) array, got shape {mpath.shape}")
        var_term = float("nan")
        how = "given expected others' mean"
    else:
        pop = eq.population if population is None else population
        if isinstance(pop, Empirical):
            raise TypeError("the interim setting needs a distribution P0 (Gaussian or GaussianMixture), got "
                            "Empirical; for known initial states use best_responses(game, eq, X0)")
        if not isinstance(pop, Gaussian | GaussianMixture):
            raise TypeError("population must be Gaussian or GaussianMixture for the exact interim "
                            f"expectation, got {type(pop).__name__}")
        mpath, Ex2, how = (_moments_nonuniform if typed else _moments_uniform)(game, eq, pop)
        tr_cov = np.maximum(Ex2 - np.einsum("ki,ki->k", mpath, mpath), 0.0)
        var_term = 0.5 * q_eff * game.dt * float(np.sum(tr_cov[:K])) / (N - 1)
    Xe, Ue = eq.rollout(x0, agent_types=a)
    # E[J_i(eq plan)] = tracking cost of m with weight q' (completed square) + variance term
    if typed:
        V, reg, jT, Xb, Ub = _sweep_types(game, gains, Xe, Ue, a, lambda Xs, sel: (lambda k: mpath[k]),
                                          return_trajectories)
    else:
        V, reg, jT, hist = _sweep(game, gains, Xe, Ue, lambda k: mpath[k], return_trajectories)
        Xb, Ub = _forward(game, gains, x0, np.argmin(V, axis=1), hist) if return_trajectories else (None, None)
    eps, best, target = _finish(V, reg, jT)
    eq_cost = V[np.arange(V.shape[0]), jT] + reg + var_term
    section = f"section 5) best responses of {x0.shape[0]} own state(s) of {game.n_types} type(s)" if typed else \
        f"section 4) best responses of {x0.shape[0]} own state(s)"
    return ExploitabilityResult(
        agents=np.arange(x0.shape[0]), eps=eps, equilibrium_cost=eq_cost, best_response_cost=best + var_term,
        best_response_target=target, target_costs=V + var_term, n_agents=N, q_effective=q_eff,
        setting="interim", best_response_states=Xb, best_response_controls=Ub,
        message=f"interim ({section}, N = {N}; {how}", agent_types=a if typed else None)


def _moments_uniform(game, eq, pop):
    """m_k = E x_k, E|x_k|² of an agent playing eq's laws from x_0 ~ P0 (exact Gaussian basin moments)."""
    P, M1, S2 = _basin_moments(pop, game.basins, eq.split, eq.xbar0)
    Phi, g = _closed_loop_affine(game, eq)
    mpath = Phi @ np.asarray(pop.mean, dtype=float) + np.einsum("j,kji->ki", P, g)
    # E|x_k|² = tr(Φ S2 Φᵀ) + 2 Σ_j g_jᵀ Φ M1_j + Σ_j P_j |g_j|²
    Ex2 = (np.einsum("kia,ab,kib->k", Phi, S2, Phi) + 2.0 * np.einsum("kji,kia,ja->k", g, Phi, M1)
           + np.einsum("j,kji,kji->k", P, g, g))
    how = (f"exact Gaussian basin moments of {type(pop).__name__} P0 (max |F_s(λ) − λ| = "
           f"{float(np.max(np.abs(P - eq.split))):.2e})")
    return mpath, Ex2, how


def _moments_nonuniform(game, eq, pop):
    """m_k, E|x_k|² over the types and basins (interim_exploitability's docstring, section 5)."""
    K, n, l = game.steps, game.n, game.l
    quadric = [l > 1 and not game.halfspace_type(th) for th in range(game.n_types)]
    st1 = game.basin_statistics(eq.mean_path, pop) if not all(quadric) else None
    st2 = game.basin_statistics(eq.mean_path, pop, second=True) if any(quadric) else None
    Phi = game.closed_loop_transitions                       # (types, l, K+1, n, n)
    off = game.coefficients(eq.mean_path).offsets           # (types, l, K+1, n)
    S2 = pop.cov + np.outer(pop.mean, pop.mean)
    mpath = np.zeros((K + 1, n))
    Ex2 = np.zeros(K + 1)
    err = 0.0
    for th in range(game.n_types):  # loop over types
        w = float(game.weights[th])
        if w == 0.0:
            continue
        st = st2 if quadric[th] else st1
        P, M1 = st.prob[th], st.first[th]
        err = max(err, float(st.error[th]))
        Ph, o = Phi[th], off[th]
        mpath += w * (np.einsum("jkab,jb->ka", Ph, M1) + np.einsum("j,jka->ka", P, o))
        if quadric[th]:
            quad = np.einsum("jkab,jbc,jkac->k", Ph, st.second[th], Ph)
        else:
            quad = np.einsum("kab,bc,kac->k", Ph[0], S2, Ph[0])
        Ex2 += w * (quad + 2.0 * np.einsum("jka,jkab,jb->k", o, Ph, M1) + np.einsum("j,jka,jka->k", P, o, o))
    how = (f"basin statistics of {type(pop).__name__} P0 (error estimate {err:.1e}; max |G_p(x̂) − x̂| = "
           f"{float(np.max(np.abs(mpath - eq.mean_path))):.2e})")
    return mpath, Ex2, how
