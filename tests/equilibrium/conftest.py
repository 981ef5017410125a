"""Independent reference computations for the equilibrium tests.

Everything here is written from the definition of the discrete game (docs/conventions.md §1)
without using the solver's Riccati recursions, basins or fixed-point code:

* :func:`stacked_dynamics` writes the whole trajectory as x = Φ x_0 + Ψ u (block matrices);
* :func:`brute_force_lq` minimizes the quadratic cost over the whole control sequence by linear
  least squares (numpy), for a tracked path x̂ and a fixed target p;
* :func:`fixed_point_path` builds the mean-field operator T_λ (x̂ ↦ mean of the optimal
  trajectories) as an explicit affine map on R^{(K+1)n} and solves (I − T) x̂ = c;
* :func:`cost_to_go_loop` / :func:`choice_loop` evaluate the agents' costs-to-go agent by agent
  (plain Python loop) from the tracking recursion ``game.track`` (itself checked against
  :func:`brute_force_lq` in test_riccati.py);
* :func:`random_system` draws a well-conditioned controllable (A, B).
"""

from __future__ import annotations

import numpy as np

from equilibrium import Game, controllability_rank


# ---------------------------------------------------------------------- random instances
def random_system(rng: np.random.Generator, n: int, m: int | None = None, scale: float = 1.0):
    """(A, B) with entries in [−scale, scale], controllable with a well-conditioned Gramian."""
    m = n if m is None else m
    while True:
        A = rng.uniform(-scale, scale, (n, n))
        B = rng.uniform(-1.0, 1.0, (n, m))
        if controllability_rank(A, B) == n and _ctrb_cond(A, B) < 1e4:
            return A, B


def _ctrb_cond(A, B) -> float:
    blocks = [B]
    for _ in range(A.shape[0] - 1):
        blocks.append(A @ blocks[-1])
    sv = np.linalg.svd(np.hstack(blocks), compute_uv=False)
    return float(sv[0] / sv[-1])


def random_game(rng: np.random.Generator, n: int, l: int, steps: int = 20, **kw) -> Game:
    A, B = random_system(rng, n, m=kw.pop("m", None))
    targets = rng.uniform(-3.0, 3.0, (l, n))
    params = dict(q=rng.uniform(0.2, 3.0), r=rng.uniform(0.3, 2.0), M=rng.uniform(5.0, 30.0),
                  T=rng.uniform(0.5, 1.5), steps=steps)
    params.update(kw)
    return Game(A, B, targets, **params)


def random_split(rng: np.random.Generator, l: int) -> np.ndarray:
    return rng.dirichlet(np.ones(l))


# ---------------------------------------------------------------------- brute-force LQ
def stacked_dynamics(game: Game) -> tuple[np.ndarray, np.ndarray]:
    """Φ ((K+1)n, n) and Ψ ((K+1)n, Km) with vec(x_0..x_K) = Φ x_0 + Ψ vec(u_0..u_{K−1})."""
    K, n, m = game.steps, game.n, game.m
    Ad, Bd = game.Ad, game.Bd
    powers = [np.eye(n)]
    for _ in range(K):
        powers.append(Ad @ powers[-1])
    Phi = np.vstack(powers)
    Psi = np.zeros(((K + 1) * n, K * m))
    for k in range(1, K + 1):
        for i in range(k):
            Psi[k * n:(k + 1) * n, i * m:(i + 1) * m] = powers[k - 1 - i] @ Bd
    return Phi, Psi


def _weights(game: Game, q: float) -> np.ndarray:
    K, n = game.steps, game.n
    return np.concatenate([np.full(K * n, q * game.dt), np.full(n, game.M)])


def brute_force_lq(game: Game, x0, path, target, q: float | None = None):
    """argmin over u_0..u_{K−1} of Σ dt(q/2|x_k − x̂_k|² + r/2|u_k|²) + M/2|x_K − p|².

    Solved as one linear least-squares problem (numpy.linalg.lstsq).

    Returns:
        U (K, m), X (K+1, n), optimal cost.
    """
    K, n, m = game.steps, game.n, game.m
    q = game.q if q is None else q
    Phi, Psi = stacked_dynamics(game)
    ref = np.concatenate([np.asarray(path, dtype=float)[:K].ravel(), np.asarray(target, dtype=float)])
    sw = np.sqrt(_weights(game, q))
    lhs = np.vstack([sw[:, None] * Psi, np.sqrt(game.r * game.dt) * np.eye(K * m)])
    rhs = np.concatenate([sw * (ref - Phi @ x0), np.zeros(K * m)])
    u, *_ = np.linalg.lstsq(lhs, rhs, rcond=None)
    cost = 0.5 * np.sum((lhs @ u - rhs) ** 2)
    X = (Phi @ x0 + Psi @ u).reshape(K + 1, n)
    return u.reshape(K, m), X, float(cost)


def fixed_point_path(game: Game, xbar0, p_lambda) -> np.ndarray:
    """The fixed point of the mean-field operator T_λ, by one dense linear solve.

    The optimal trajectory tracking x̂ from x_0 towards p is x = (I − H)Φ x_0 + H ref with
    H = Ψ(ΨᵀWΨ + r dt I)⁻¹ΨᵀW and ref = (x̂_0, …, x̂_{K−1}, p): affine in (x_0, x̂, p). The mean
    over a population with split λ is the trajectory from x̄_0 towards p_λ, so T_λ(x̂) =
    (I − H)Φ x̄_0 + H(S x̂ + E p_λ) and the fixed point solves (I − HS) x̂ = (I − H)Φ x̄_0 + H E p_λ.
    """
    K, n, m = game.steps, game.n, game.m
    Phi, Psi = stacked_dynamics(game)
    W = _weights(game, game.q)
    G = Psi.T @ (W[:, None] * Psi) + game.r * game.dt * np.eye(K * m)
    H = Psi @ np.linalg.solve(G, Psi.T * W[None, :])
    N = (K + 1) * n
    S = np.eye(N)
    S[K * n:, K * n:] = 0.0  # x̂_K enters no cost
    E = np.zeros((N, n))
    E[K * n:] = np.eye(n)
    rhs = (np.eye(N) - H) @ (Phi @ np.asarray(xbar0, dtype=float)) + H @ (E @ np.asarray(p_lambda, dtype=float))
    return np.linalg.solve(np.eye(N) - H @ S, rhs).reshape(K + 1, n)


# ---------------------------------------------------------------------- agent-by-agent loops
def value_coefficients(game: Game, path):
    """(Γ_0, β_0 (l, n), δ_0 (l,)) of V_j(x) = ½xᵀΓ_0x + β_0^jᵀx + δ_0^j for tracking ``path``."""
    tr = game.track(path)
    return game.gains.Gamma[0], tr.beta[0], tr.delta[0]


def cost_to_go_loop(game: Game, path, X0) -> np.ndarray:
    """(N, l) costs-to-go, one agent at a time."""
    G0, beta, delta = value_coefficients(game, path)
    out = np.empty((len(X0), game.l))
    for i, x in enumerate(np.asarray(X0, dtype=float)):
        for j in range(game.l):
            out[i, j] = 0.5 * x @ G0 @ x + beta[j] @ x + delta[j]
    return out


def choice_loop(game: Game, path, X0) -> np.ndarray:
    """(N,) argmin_j V_j(x_i) per agent, ties to the lowest index."""
    V = cost_to_go_loop(game, path, X0)
    return np.array([int(np.argmin(row)) for row in V], dtype=int)


def mc_split(game: Game, X: np.ndarray, xbar0, split) -> np.ndarray:
    """Fractions of samples X (S, n) whose argmin cost-to-go (tracking recursion) is each target."""
    path = fixed_point_path(game, xbar0, np.asarray(split) @ game.targets)
    _G0, beta, delta = value_coefficients(game, path)
    V = X @ beta.T + delta  # ½xᵀΓ_0x is common to all targets
    return np.bincount(np.argmin(V, axis=1), minlength=game.l) / X.shape[0]


def compositions(N: int, l: int):
    """All (l,) non-negative integer vectors summing to N (plain recursion)."""
    if l == 1:
        yield (N,)
        return
    for a in range(N + 1):
        for rest in compositions(N - a, l - 1):
            yield (a, *rest)


def within_se(p_exact, p_mc, n_samples: int, k: float = 4.0) -> bool:
    """|p_exact − p_mc| ≤ k standard errors of a Bernoulli(p_exact) mean of n_samples draws."""
    p_exact, p_mc = np.asarray(p_exact), np.asarray(p_mc)
    se = np.sqrt(np.clip(p_exact * (1 - p_exact), 0, None) / n_samples)
    return bool(np.all(np.abs(p_exact - p_mc) <= k * se + 1e-12))
