"""Numerical validity of the exact ε oracle (docs/numerics.md), against an independent solver.

The independent solver is brute-force least squares on the stacked controls u = (u_0 … u_{K−1}) of
one agent: with x_k = Ad^k x_0 + Σ_{s<k} Ad^{k−1−s} Bd u_s, agent i's cost for target j is
J_j(u) = ‖G u − h_j‖² (G and h_j stack √(dt q'/2)(x_k − z_k), √(dt r/2) u_k and √(M/2)(x_K − p_j),
q' = q(1 − 1/N)², z the others' mean), minimized by a Householder QR of G (no Riccati recursion).
With r_eq = G u_eq − h_{j_T} the residual of the played controls,
    ε_bf = ‖Q₁ᵀ r_eq‖² + (min_u J_{j_T} − min_j min_u J_j),
the first term a sum of squares (no cancellation), as the oracle's own completed square.

On the grid M ∈ {1e-3, 1, 1e3, 1e6} × T ∈ {0.01, 1, 50} × steps ∈ {1, 10, 1000} for a stable and an
unstable A, each point must either agree (|ε − ε_bf| ≤ 1e-8 ε_bf + 64 u J, u the float64 unit
roundoff and J the agent's cost: ε is a difference of costs, so its absolute accuracy can never be
better than the rounding of the costs themselves; and best-response costs within 1e-8 relative), or
the oracle must emit a PrecisionWarning. The well-conditioned points must not warn (no blanket
warning). The game is scalar (n = m = 1, N = 3) so the K = 1000 least-squares problems stay small.
"""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest

from equilibrium import Empirical, Game, best_responses
from equilibrium.oracle.precision import PrecisionWarning

U_ROUND = np.finfo(float).eps / 2
X0 = np.array([[-0.3], [0.5], [0.1]])
TARGETS = np.array([[-2.0], [2.0]])
AS = {"stable": -1.0, "unstable": 1.0}
MS, TS, KS = (1e-3, 1.0, 1e3, 1e6), (0.01, 1.0, 50.0), (1, 10, 1000)


def brute_force(game, X, U):
    """(ε, best-response cost) of every agent by least squares on its stacked controls."""
    K1, N, n = X.shape
    K, m, dt = K1 - 1, game.m, game.dt
    Ad, Bd = game.Ad, game.Bd
    qe = game.q * (1.0 - 1.0 / N) ** 2
    Phi = np.zeros((K + 1, n, K * m))           # x_k = Ad^k x_0 + Phi[k] u
    free = np.zeros((K + 1, n, n))
    free[0] = np.eye(n)
    for k in range(1, K + 1):
        Phi[k] = Ad @ Phi[k - 1]
        Phi[k][:, (k - 1) * m:k * m] += Bd
        free[k] = Ad @ free[k - 1]
    G = np.vstack([np.sqrt(dt * qe / 2) * Phi[:K].reshape(K * n, K * m), np.sqrt(dt * game.r / 2) * np.eye(K * m),
                   np.sqrt(game.M / 2) * Phi[K]])
    Q, _ = np.linalg.qr(G)
    xbar = X.mean(axis=1)
    eps, best = np.empty(N), np.empty(N)
    for i in range(N):  # a handful of agents: the test's own loop
        z = (N * xbar - X[:, i]) / (N - 1)
        fx = free @ X[0, i]
        u_eq = U[:, i].ravel()
        j_star, j_eq, r_eq = [], [], []
        for p in game.targets:
            h = np.concatenate([np.sqrt(dt * qe / 2) * (z[:K] - fx[:K]).ravel(), np.zeros(K * m),
                                np.sqrt(game.M / 2) * (p - fx[K])])
            r = G @ u_eq - h
            r_eq.append(r)
            j_eq.append(r @ r)
            j_star.append(h @ h - np.sum((Q.T @ h) ** 2))
        jT = int(np.argmin(j_eq))
        eps[i] = np.sum((Q.T @ r_eq[jT]) ** 2) + j_star[jT] - min(j_star)
        best[i] = min(j_star)
    return eps, best


def evaluate(a, M, T, K):
    game = Game(A=[[a]], B=[[1.0]], targets=TARGETS, q=1.75, r=1.0, M=M, T=T, steps=K)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        eq = game.fixed_points(Empirical(X0))[0]
        X, U = eq.rollout(X0)
        res = best_responses(game, trajectories=(X, U))
    warned = any(issubclass(w.category, PrecisionWarning) for w in caught)
    eps_bf, best_bf = brute_force(game, X, U)
    J = np.maximum(np.abs(res.equilibrium_cost), np.abs(best_bf))
    agree = (np.all(np.abs(res.eps - eps_bf) <= 1e-8 * np.abs(eps_bf) + 64 * U_ROUND * J)
             and np.all(np.abs(res.best_response_cost - best_bf) <= 1e-8 * np.abs(best_bf)))
    return agree, warned, res, eps_bf


GRID = list(itertools.product(AS, MS, TS, KS))


@pytest.mark.parametrize("a_name,M,T,K", GRID, ids=[f"{a}-M{M:g}-T{T:g}-K{K}" for a, M, T, K in GRID])
def test_eps_agrees_with_least_squares_or_warns(a_name, M, T, K):
    agree, warned, res, eps_bf = evaluate(AS[a_name], M, T, K)
    assert agree or warned, f"silent disagreement: eps {res.eps} vs least squares {eps_bf}"
    if a_name == "stable" or T <= 1.0:  # ‖e^(AT)‖ ≤ e: inside the supported range, no warning
        assert not warned and agree


def test_issue_uncontrollable_unstable_mode_warns():
    """Issue example: A = I₂, B = e₁, T = 50: the uncontrolled coordinate grows like e^50."""
    game = Game(A=np.eye(2), B=[[1.0], [0.0]], targets=[[-20.0, 0.0], [20.0, 0.0]], q=1.75, r=1.0, M=50.0, T=50.0,
                steps=100, check_controllable=False)
    X0 = np.random.default_rng(0).normal(size=(6, 2))
    with pytest.warns(PrecisionWarning, match=r"e\^\(A T\)"):
        best_responses(game, game.fixed_points(Empirical(X0))[0], X0)


def test_issue_one_step_long_horizon_warns():
    """Issue example: steps = 1, T = 50 (‖Ad‖ ≈ 5e21): warned, never a silent ε."""
    game = Game(A=[[1.0]], B=[[1.0]], targets=TARGETS, q=1.75, r=1.0, M=50.0, T=50.0, steps=1)
    with pytest.warns(PrecisionWarning):
        best_responses(game, game.fixed_points(Empirical(X0))[0], X0)


def test_inconsistent_costs_warn():
    """The a-posteriori check: a result whose costs do not add up warns (ExploitabilityResult)."""
    from equilibrium.oracle.sweep import ExploitabilityResult

    with pytest.warns(PrecisionWarning, match="equilibrium_cost − best_response_cost − eps"):
        ExploitabilityResult(agents=np.arange(1), eps=np.zeros(1), equilibrium_cost=np.ones(1),
                             best_response_cost=np.full(1, 0.5), best_response_target=np.zeros(1, int),
                             target_costs=np.zeros((1, 2)), n_agents=2, q_effective=1.0)
