"""Action bounds large enough for every equilibrium control: derivation and computation.

Equilibrium controls are affine in the data. Along any mean-field equilibrium of the discrete game
the anticipated path is x̂ = y_λ = R1 x̄_0 + R2 p_λ (eq:fixpoint) with p_λ = Σ_j λ_j p_j, and an agent
that starts at x_0 and heads to target p_j applies u_k = −K_k x_k − k_k^j (eq. (8) eq:ctr) where the
feedforward k_k^j = S_k⁻¹Bdᵀβ_{k+1}^j and β^j (eq. (6b) eq:abd-2) are linear in (x̂, p_j) and the closed-loop
state x_k is linear in (x_0, k^j). Hence (``control_maps``)

    u_k = G_k x_0 + H_k x̄_0 + P_k p_λ + Q_k p_j,          G, H, P, Q: (K, m, n),

with β_k = Cx_k x̄_0 + Cp_k p_λ + Cj_k p_j, Cx_K = Cp_K = 0, Cj_K = −M I,
Cx_k = −Qd R1_k + Acl_kᵀ Cx_{k+1}, Cp_k = −Qd R2_k + Acl_kᵀ Cp_{k+1}, Cj_k = Acl_kᵀ Cj_{k+1}, and
x_k = Sx0_k x_0 + Sx_k x̄_0 + Sp_k p_λ + Sj_k p_j propagated by x_{k+1} = Ad x_k + Bd u_k.

Bound (``equilibrium_control_bound``). |u_{k,c}| is convex in (x_0, x̄_0, p_λ, p_j), so its maximum
over p_λ in the convex hull of the targets (every split λ, i.e. every equilibrium) and p_j among the
targets is attained at a pair of targets (p_a, p_b). Over ellipsoids x_0 ∈ {c_0 + L_0 z : |z| ≤ 1},
x̄_0 ∈ {c_1 + L_1 z : |z| ≤ 1} it equals

    |G_k c_0 + H_k c_1 + P_k p_a + Q_k p_b|_c + |(G_k L_0)_c| + |(H_k L_1)_c|       (row norms).

The regions come from the population:

* ``Gaussian(μ, Σ)``: c_0 = c_1 = μ, L_0 = ρ F (F Fᵀ = Σ), ρ² the χ²_rank quantile of 1 − 10⁻⁹ (so each
  initial state lies inside with probability 1 − 10⁻⁹), L_1 = L_0 / √N (the sample mean of N draws
  is N(μ, Σ/N); the distribution's own equilibria use x̄_0 = μ, inside as well).
* ``GaussianMixture``: the union over components for x_0 (c_0 = μ_c, L_0 = ρ F_c), and x̄_0 in the
  mixture's mean ± ρ/√N times its overall covariance factor (central limit theorem).
* ``Empirical(X0)``: x_0 over the N given points exactly (the max and min of G_k x_0 over the agents),
  x̄_0 = the mean of X0.

The action bound is ``margin`` (1.5 by default) times the largest of these over k = 0 … K−1, per
control component; a component whose bound is 0 (it never acts) gets 10⁻³ of the largest bound.

Nonuniform games (section 5, ``nonuniform_control_bound``). The fixed point x̂ is no longer an affine
function of (x̄_0, λ), so the bound is taken over the equilibria themselves (those found by
``game.fixed_points`` for the population, and the one given to the env): for each equilibrium, type
θ and target j the control u_k = −K_{j,k}^θ x_k − f_{j,k}^θ (eq. (31) eq:ctrinit) along the closed loop is
affine in x_0, u_k = L_k x_0 + g_k, and its magnitude is maximized over the same regions of initial
states as above (every type and target, whatever the agent's own basin), times ``margin``.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import chi2

__all__ = ["control_bound", "control_maps", "equilibrium_control_bound", "nonuniform_control_bound"]

P_OUTSIDE = 1e-9
"""Probability that one Gaussian initial state lies outside the ellipsoid used for the bound."""


def control_maps(game) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(G, H, P, Q), each (K, m, n): u_k = G_k x_0 + H_k x̄_0 + P_k p_λ + Q_k p_j (module docstring)."""
    gains, mpm = game.gains, game.mean_path_map
    Ad, Bd = game.Ad, game.Bd
    K, n, m = game.steps, game.n, game.m
    Qd = game.q * game.dt
    # backward: β_k coefficients; C[k] holds β_k's (Cx, Cp, Cj)
    Cx = np.empty((K + 1, n, n))
    Cp = np.empty((K + 1, n, n))
    Cj = np.empty((K + 1, n, n))
    Cx[K], Cp[K], Cj[K] = 0.0, 0.0, -game.M * np.eye(n)
    for k in range(K - 1, -1, -1):
        At = gains.Acl[k].T
        Cx[k] = -Qd * mpm.R1[k] + At @ Cx[k + 1]
        Cp[k] = -Qd * mpm.R2[k] + At @ Cp[k + 1]
        Cj[k] = At @ Cj[k + 1]
    G = np.empty((K, m, n))
    H = np.empty((K, m, n))
    P = np.empty((K, m, n))
    Q = np.empty((K, m, n))
    S0, Sx, Sp, Sj = np.eye(n), np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    for k in range(K):
        Kk, SB = gains.K[k], gains.SinvBT[k]
        G[k] = -Kk @ S0
        H[k] = -Kk @ Sx - SB @ Cx[k + 1]
        P[k] = -Kk @ Sp - SB @ Cp[k + 1]
        Q[k] = -Kk @ Sj - SB @ Cj[k + 1]
        S0 = Ad @ S0 + Bd @ G[k]
        Sx = Ad @ Sx + Bd @ H[k]
        Sp = Ad @ Sp + Bd @ P[k]
        Sj = Ad @ Sj + Bd @ Q[k]
    return G, H, P, Q


def _radius(rank: int) -> float:
    return float(np.sqrt(chi2.ppf(1.0 - P_OUTSIDE, df=max(rank, 1))))


def _factor(cov: np.ndarray) -> np.ndarray:
    vals, vecs = np.linalg.eigh(np.asarray(cov, dtype=float))
    keep = vals > 1e-12 * max(1.0, float(vals.max(initial=0.0)))
    return vecs[:, keep] * np.sqrt(vals[keep])


def _rownorm(A: np.ndarray) -> np.ndarray:
    """(K, m) Euclidean norms of the rows of A (K, m, ρ)."""
    return np.sqrt(np.einsum("kcr,kcr->kc", A, A)) if A.shape[-1] else np.zeros(A.shape[:2])


def _finish(bound: np.ndarray, margin: float) -> np.ndarray:
    bound = margin * bound
    top = float(bound.max())
    floor = 1e-3 * top if top > 0 else 1.0
    return np.maximum(bound, floor)


def _affine_max(L: np.ndarray, g: np.ndarray, population) -> np.ndarray:
    """(m,) max over k, s and the population's region of |L[k, s] x_0 + g[k, s]| (L (K, S, m, n), g (K, S, m))."""
    from equilibrium import Empirical, Gaussian, GaussianMixture

    if isinstance(population, Empirical):
        X0 = population.X0
        K, S, m, n = L.shape
        out = np.zeros(m)
        for k in range(K):  # loop over steps; (N, S m) per step
            v = X0 @ L[k].reshape(S * m, n).T
            hi = v.max(axis=0).reshape(S, m) + g[k]
            lo = v.min(axis=0).reshape(S, m) + g[k]
            out = np.maximum(out, np.maximum(np.abs(hi), np.abs(lo)).max(axis=0))
        return out
    if isinstance(population, Gaussian | GaussianMixture):
        comps = population.components if isinstance(population, GaussianMixture) else (population,)
        out = np.zeros(L.shape[2])
        for comp in comps:  # loop over mixture components
            F0 = _factor(comp.cov)
            s0 = _radius(F0.shape[1]) * _rownorm(np.einsum("kscn,nr->kscr", L, F0).reshape(-1, L.shape[2],
                                                                                        F0.shape[1]))
            a = np.abs(np.einsum("kscn,n->ksc", L, comp.mean) + g).reshape(-1, L.shape[2])
            out = np.maximum(out, (a + s0).max(axis=0))
        return out
    raise TypeError("population must be Empirical, Gaussian or GaussianMixture, got "
                    f"{type(population).__name__}")


def nonuniform_control_bound(game, population, equilibria, margin: float = 1.5) -> np.ndarray:
    """(m,) bound on the equilibrium controls of a NonuniformGame over the given equilibria (module docstring)."""
    equilibria = list(equilibria)
    if not equilibria:
        raise ValueError("nonuniform_control_bound needs at least one equilibrium")
    Ad, Bd = game.Ad, game.Bd  # (T, n, n), (T, n, m)
    T, K, l, n, m = game.n_types, game.steps, game.l, game.n, game.m
    bound = np.zeros(m)
    for eq in equilibria:
        tr = eq.tracking
        gain, ff = tr.gain, tr.feedforward  # (T, K, l, m, n), (T, K, l, m)
        Phi = np.broadcast_to(np.eye(n), (T, l, n, n)).copy()
        c = np.zeros((T, l, n))
        L = np.empty((K, T * l, m, n))
        g = np.empty((K, T * l, m))
        for k in range(K):  # loop over steps, all types and targets at once
            Lk = -np.einsum("tjmn,tjnp->tjmp", gain[:, k], Phi)
            gk = -np.einsum("tjmn,tjn->tjm", gain[:, k], c) - ff[:, k]
            L[k], g[k] = Lk.reshape(T * l, m, n), gk.reshape(T * l, m)
            Phi = np.einsum("tnp,tjpq->tjnq", Ad, Phi) + np.einsum("tnm,tjmq->tjnq", Bd, Lk)
            c = np.einsum("tnp,tjp->tjn", Ad, c) + np.einsum("tnm,tjm->tjn", Bd, gk)
        bound = np.maximum(bound, _affine_max(L, g, population))
    return _finish(bound, margin)


def equilibrium_control_bound(game, population, n_agents: int, margin: float = 1.5) -> np.ndarray:
    """(m,) a bound b with |u_{k,c}| ≤ b_c for the equilibrium controls (module docstring)."""
    from equilibrium import Empirical, Gaussian, GaussianMixture

    G, H, P, Q = control_maps(game)
    tg = game.targets
    # affine parts of every pair (a, b) of targets: (K, l, l, m)
    Pp = np.einsum("kcn,an->kac", P, tg)
    Qp = np.einsum("kcn,bn->kbc", Q, tg)
    pair = Pp[:, :, None, :] + Qp[:, None, :, :]
    if isinstance(population, Empirical):
        X0 = population.X0
        xbar0 = X0.mean(axis=0)
        base = np.einsum("kcn,n->kc", H, xbar0)
        hi = np.empty((game.steps, game.m))
        lo = np.empty((game.steps, game.m))
        for k in range(game.steps):  # loop over steps; (N, m) per step
            g = X0 @ G[k].T
            hi[k], lo[k] = g.max(axis=0), g.min(axis=0)
        up = (base + hi)[:, None, None, :] + pair
        dn = (base + lo)[:, None, None, :] + pair
        bound = np.maximum(np.abs(up), np.abs(dn)).max(axis=(0, 1, 2))
    elif isinstance(population, Gaussian | GaussianMixture):
        comps = population.components if isinstance(population, GaussianMixture) else (population,)
        F1 = _factor(population.cov)
        rho1 = _radius(F1.shape[1]) / np.sqrt(n_agents)
        c1 = np.asarray(population.mean, dtype=float)
        s1 = rho1 * _rownorm(np.einsum("kcn,nr->kcr", H, F1))
        bound = np.zeros(game.m)
        for comp in comps:  # loop over mixture components
            F0 = _factor(comp.cov)
            s0 = _radius(F0.shape[1]) * _rownorm(np.einsum("kcn,nr->kcr", G, F0))
            a = (np.einsum("kcn,n->kc", G, comp.mean) + np.einsum("kcn,n->kc", H, c1))[:, None, None, :] + pair
            b = (np.abs(a) + (s0 + s1)[:, None, None, :]).max(axis=(0, 1, 2))
            bound = np.maximum(bound, b)
    else:
        raise TypeError("population must be Empirical, Gaussian or GaussianMixture, got "
                        f"{type(population).__name__}")
    return _finish(bound, margin)


def control_bound(game, population, n_agents: int, equilibria, margin: float = 1.5) -> np.ndarray:
    """(m,) the default action bound of both envs: :func:`equilibrium_control_bound` for a uniform
    game (``equilibria`` unused), :func:`nonuniform_control_bound` over ``equilibria`` (a sequence, or
    a callable returning one, called only when needed) for a NonuniformGame (module docstring)."""
    # Why the mathematics differs: a uniform game's equilibrium controls are affine in (x_0, x̄_0, p_λ, p_j)
    # (eq:fixpoint), so one bound holds over every split λ; a nonuniform fixed point x̂ is not affine in
    # anything, so the bound is taken along the equilibria themselves.
    if hasattr(game, "mean_path_map"):
        return equilibrium_control_bound(game, population, n_agents, margin)
    return nonuniform_control_bound(game, population, equilibria() if callable(equilibria) else equilibria, margin)
