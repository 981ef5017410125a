"""The one-step ceiling: the best deviation that plays the given control for the first steps.

The exact ε of :mod:`equilibrium.oracle` is a hindsight quantity: the oracle knows every
agent's initial state, so its best response already deviates at k = 0. A *causal* deviator (one that
observes the realized mean x̄_k, not the others' states) cannot do that in general, but the others
follow known linear laws (eq. (8) eq:ctr), so one observation of x̄ reveals what it needs. The **one-step
ceiling** is the cost of the deviation that

* plays the given (equilibrium) control u_{i,0} at k = 0, then
* the exact best response from k = 1 on against the realized path of the others,

a restricted deviation, so ε_i ≥ ceiling gain ≥ 0. More generally ``commit_steps`` = k₀ ∈ {0, …, K}
keeps the given controls for k < k₀ (k₀ = 0 is the exact best response, k₀ = K the given policy).

Mathematics (module docstring of :mod:`equilibrium.oracle`, same notation)
--------------------------------------------------------------------------------
With the deviator's value functions V^j_k(x) of target j (weight q' = q (1 − 1/N)², tracking the
others' mean z_i), the one-step identity

    V^j_k(x_k) = ℓ_k(x_k, u_k) + V^j_{k+1}(x_{k+1}) − ½ (u_k − μ^j_k)ᵀ S'_k (u_k − μ^j_k),
    μ^j_k = −K'_k x_k − S'_k⁻¹ Bdᵀ (b^j_{k+1} + c_{i,k+1}),

holds for every u_k (completion of the square in the Bellman equation; ℓ_k the stage cost). Summed
over k < k₀ along the given trajectory, the cost of "given controls for k < k₀, then the best
response towards p_j" is

    J^j_{k₀} = Σ_{k<k₀} ℓ_k + V^j_{k₀}(x_{k₀}) = V^j_0(x_{i,0}) + Σ_{k<k₀} ½ |L'ᵀ_k (u_{i,k} − μ^j_{i,k})|²,

and the ceiling cost is min_j J^j_{k₀} (ties → lowest index). Every quantity is one the oracle's
backward sweep already computes (``_sweep`` with the c history): no second Riccati recursion. The
gain is computed as ε_i − (min_j J^j_{k₀} − min_j V^j_0) with both terms sums of non-negative parts
(accurate when the gain is a tiny difference of large costs), clipped to [0, ε_i].

Uniform games only (:class:`~equilibrium.game.Game`); a NonuniformGame raises ``TypeError``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..nonuniform import NonuniformGame
from ._checks import _check_agents, _check_dynamics, _check_episodes
from .gains import deviation_gains
from .sweep import ExploitabilityResult, _finish, _others_mean, _sweep

__all__ = ["CeilingResult", "deviator_ceiling", "one_step_ceiling"]


@dataclass(frozen=True, eq=False)
class CeilingResult:
    """The one-step ceiling of the evaluated agents (module docstring).

    Attributes (A agents evaluated, l targets):
        exploitability: the :class:`~equilibrium.oracle.ExploitabilityResult` of the same sweep
            (equilibrium cost, exact best response, ε).
        commit_steps: k₀, the number of given controls kept.
        ceiling_cost: (A,) min_j J^j_{k₀}.
        ceiling_gain: (A,) equilibrium cost − ceiling cost, in [0, ε].
        ceiling_target: (A,) the minimizing target (ties → lowest index).
        ceiling_target_costs: (A, l) J^j_{k₀}.
    """

    exploitability: ExploitabilityResult
    commit_steps: int
    ceiling_cost: np.ndarray
    ceiling_gain: np.ndarray
    ceiling_target: np.ndarray
    ceiling_target_costs: np.ndarray


def _check_ceiling(game, commit_steps, name: str) -> None:
    """A uniform game (the ceiling's sweep has one recursion) and k₀ = ``commit_steps`` in {0, …, K}."""
    if isinstance(game, NonuniformGame):
        raise TypeError(f"{name} supports a uniform Game only, got a NonuniformGame")
    K = game.steps
    if isinstance(commit_steps, bool) or not isinstance(commit_steps, int | np.integer) \
            or not 0 <= commit_steps <= K:
        raise ValueError(f"commit_steps must be an integer in [0, {K}], got {commit_steps!r}")


def one_step_ceiling(game, *, trajectories, agents=None, commit_steps: int = 1) -> CeilingResult:
    """The cost of keeping the given controls for k < ``commit_steps`` and best-responding after.

    Args:
        game: a uniform :class:`~equilibrium.game.Game`.
        trajectories: (X (K+1, N, n), U (K, N, m)) what every agent does (as in
            :func:`~equilibrium.oracle.best_responses`; the others' trajectories must not react
            to agent i for the result to be exact).
        agents: indices of the agents to evaluate (default all N).
        commit_steps: k₀ in {0, …, K}; 1 is the one-step ceiling of a causal deviator.
    """
    _check_ceiling(game, commit_steps, "one_step_ceiling")
    k0 = int(commit_steps)
    if not isinstance(trajectories, tuple | list) or len(trajectories) != 2:
        raise TypeError(f"trajectories must be a pair (X, U), got {type(trajectories).__name__}")
    Xf, Uf = game._check_trajectory(*trajectories)
    N = Xf.shape[1]
    idx = _check_agents(agents, N)
    xbar = Xf.mean(axis=1)
    Xc, Uc = Xf[:, idx], Uf[:, idx]
    _check_dynamics(game, Xc, Uc, idx, np.zeros(idx.size, dtype=np.int64))
    dg = deviation_gains(game, N)
    V, reg, jT, hist = _sweep(game, dg, Xc, Uc, _others_mean(Xc, xbar, N), keep_c=True)
    eps, best, target = _finish(V, reg, jT)
    eq_cost = game.cost(Xc, Uc, mean=xbar)
    res = ExploitabilityResult(
        agents=idx, eps=eps, equilibrium_cost=eq_cost, best_response_cost=best, best_response_target=target,
        target_costs=V, n_agents=N, q_effective=dg.q_effective, setting="realized",
        message=f"exact best responses and the {k0}-step ceiling of {idx.size} of N = {N} agents")
    return _ceiling(dg, Xc, Uc, res, hist, k0)


def deviator_ceiling(game, X, U, others_sum, n_agents: int, *, commit_steps: int = 1) -> CeilingResult:
    """:func:`one_step_ceiling` of C deviators of C independent episodes (the batched form, as
    :func:`~equilibrium.oracle.deviator_best_responses`: deviator c plays X[:, c], U[:, c] and its N − 1
    others sum to ``others_sum[:, c]``, (K+1, C, n)); uniform games only."""
    _check_ceiling(game, commit_steps, "deviator_ceiling")
    N, X, U, others_sum, _ = _check_episodes(game, X, U, others_sum, n_agents)
    C = X.shape[1]
    z = others_sum / (N - 1)
    dg = deviation_gains(game, N)
    V, reg, jT, hist = _sweep(game, dg, X, U, lambda k: z[k], keep_c=True)
    eps, best, target = _finish(V, reg, jT)
    res = ExploitabilityResult(
        agents=np.arange(C), eps=eps, equilibrium_cost=game.cost(X, U, mean=(others_sum + X) / N),
        best_response_cost=best, best_response_target=target, target_costs=V, n_agents=N,
        q_effective=dg.q_effective, setting="realized",
        message=f"exact best responses and the {int(commit_steps)}-step ceiling of {C} deviators")
    return _ceiling(dg, X, U, res, hist, int(commit_steps))


def _ceiling(dg, X, U, res: ExploitabilityResult, hist: np.ndarray, k0: int) -> CeilingResult:
    """The ceiling from the sweep's target costs V and c history (module docstring)."""
    V, best, eps = res.target_costs, res.best_response_cost, res.eps
    g = dg.gains
    extra = np.zeros_like(V)
    for k in range(k0):  # loop over the committed steps (k0 = 1 by default)
        du = U[k] + X[k] @ g.K[k].T + hist[k + 1] @ g.SinvBT[k].T       # (A, m), target part below
        du = du[:, None, :] + dg.bS[k][None, :, :]                        # (A, l, m)
        y = du @ dg.S_chol[k]
        extra += 0.5 * np.einsum("cja,cja->cj", y, y)
    costs = V + extra
    ctarget = np.argmin(costs, axis=1)
    rows = np.arange(V.shape[0])
    above_best = np.min((V - best[:, None]) + extra, axis=1)  # min_j J^j − min_j V^j ≥ 0
    gain = np.clip(eps - above_best, 0.0, eps)
    return CeilingResult(exploitability=res, commit_steps=k0, ceiling_cost=costs[rows, ctarget],
                         ceiling_gain=gain, ceiling_target=ctarget, ceiling_target_costs=costs)
