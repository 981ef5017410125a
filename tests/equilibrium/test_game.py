"""Costs, basins (eq:da, eq:de0) and the split maps F (Empirical) and F_s (Gaussian, mixtures).

Independent references: plain loops over agents and time steps for the costs; brute-force least
squares (conftest.brute_force_lq) and the tracking recursion along the independently computed
fixed-point path for the costs-to-go and basins; Monte Carlo with 10^6 samples (4 standard errors)
for F_s.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from equilibrium import Empirical, Game, Gaussian, GaussianMixture
from tests.equilibrium.conftest import (
    brute_force_lq,
    choice_loop,
    cost_to_go_loop,
    fixed_point_path,
    mc_split,
    random_game,
    random_split,
    within_se,
)

N_MC = 1_000_000


# ---------------------------------------------------------------------- costs
def test_cost_matches_loop_with_realized_mean_including_the_agent():
    rng = np.random.default_rng(0)
    game = random_game(rng, 2, 3, steps=6, m=1)
    N = 4
    X = rng.normal(0, 1, (7, N, 2))
    U = rng.normal(0, 1, (6, N, 1))
    J = game.cost(X, U)
    for i in range(N):
        ref = 0.0
        for k in range(6):
            xbar = sum(X[k, a] for a in range(N)) / N
            ref += game.dt * (0.5 * game.q * np.sum((X[k, i] - xbar) ** 2) + 0.5 * game.r * np.sum(U[k, i] ** 2))
        ref += 0.5 * game.M * min(np.sum((X[6, i] - p) ** 2) for p in game.targets)
        assert J[i] == pytest.approx(ref, rel=1e-13)


def test_cost_parts_with_given_mean_and_terminal_distance():
    rng = np.random.default_rng(1)
    game = random_game(rng, 3, 2, steps=5)
    X, U = rng.normal(0, 1, (6, 3, 3)), rng.normal(0, 1, (5, 3, 3))
    mean = rng.normal(0, 1, (6, 3))
    parts = game.cost_parts(X, U, mean=mean)
    for i in range(3):
        soc = sum(game.dt * 0.5 * game.q * np.sum((X[k, i] - mean[k]) ** 2) for k in range(5))
        ctl = sum(game.dt * 0.5 * game.r * np.sum(U[k, i] ** 2) for k in range(5))
        d2 = [np.sum((X[5, i] - p) ** 2) for p in game.targets]
        assert parts["social"][i] == pytest.approx(soc, rel=1e-13)
        assert parts["control"][i] == pytest.approx(ctl, rel=1e-13)
        assert parts["terminal"][i] == pytest.approx(0.5 * game.M * min(d2), rel=1e-13)
        np.testing.assert_allclose(game.terminal_distance2(X[5])[i], d2, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(game.cost(X, U, mean=mean), parts["social"] + parts["control"] + parts["terminal"])


# ---------------------------------------------------------------------- basins (eq:da, eq:de0)
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("n,l", [(1, 2), (2, 3), (3, 4), (2, 5)])
def test_scores_reproduce_cost_to_go_differences(seed, n, l):
    rng = np.random.default_rng(10 * seed + 100 * n + l)
    game = random_game(rng, n, l, steps=int(rng.integers(5, 30)))
    X = rng.normal(0, 2, (50, n))
    xbar0, lam = rng.normal(0, 1, n), random_split(rng, l)
    path = fixed_point_path(game, xbar0, lam @ game.targets)
    V = cost_to_go_loop(game, path, X)
    S = game.basins.scores(X, xbar0, lam)
    scale = np.abs(V).max()
    np.testing.assert_allclose(S - S[:, :1], V - V[:, :1], rtol=0, atol=1e-10 * scale)
    np.testing.assert_array_equal(game.basins.choice(X, xbar0, lam), choice_loop(game, path, X))


def test_scores_vs_brute_force_costs():
    rng = np.random.default_rng(3)
    game = random_game(rng, 2, 3, steps=12)
    xbar0, lam = rng.normal(0, 1, 2), random_split(rng, 3)
    path = fixed_point_path(game, xbar0, lam @ game.targets)
    for x in rng.normal(0, 2, (4, 2)):
        bf = np.array([brute_force_lq(game, x, path, p)[2] for p in game.targets])
        s = game.basins.scores(x[None], xbar0, lam)[0]
        np.testing.assert_allclose(s - s[0], bf - bf[0], rtol=0, atol=1e-9 * np.abs(bf).max())


@pytest.mark.parametrize("seed", [0, 1])
def test_paper_basin_coefficients(seed):
    """β_jk = MΦ(0,T)(p_k − p_j), and D_j = {β_jkᵀx ≤ δ_jk + θ_jkᵀx̄_0 + ξ_jkᵀp_λ} (eq:de0, theta1/2)."""
    rng = np.random.default_rng(seed)
    n, l = 2, 3
    game = random_game(rng, n, l, steps=15)
    bc = game.basins
    # Φ(0,T)ᵀ = ∂x_K/∂x_0 of the optimal closed loop: brute force, exact by linearity
    path = rng.normal(0, 1, (16, n))
    base = brute_force_lq(game, np.zeros(n), path, game.targets[0])[1][-1]
    dxK = np.stack([brute_force_lq(game, e, path, game.targets[0])[1][-1] - base for e in np.eye(n)], axis=1)
    Phi0 = dxK.T
    for j in range(l):
        for k in range(l):
            np.testing.assert_allclose(bc.beta[j, k], game.M * Phi0 @ (game.targets[k] - game.targets[j]),
                                       atol=1e-9 * game.M)
    # antisymmetry and zero diagonals
    for arr in (bc.beta, bc.delta, bc.theta, bc.xi):
        np.testing.assert_allclose(arr, -np.swapaxes(arr, 0, 1), atol=1e-12)
        np.testing.assert_allclose(np.diagonal(arr, axis1=0, axis2=1), 0.0, atol=1e-12)
    # the right-hand sides: V_k(0) − V_j(0) along y_λ, for several (x̄_0, λ)
    for _ in range(4):
        xbar0, lam = rng.normal(0, 2, n), random_split(rng, l)
        p_lam = lam @ game.targets
        V0 = cost_to_go_loop(game, fixed_point_path(game, xbar0, p_lam), np.zeros((1, n)))[0]
        for j in range(l):
            for k in range(l):
                rhs = bc.delta[j, k] + bc.theta[j, k] @ xbar0 + bc.xi[j, k] @ p_lam
                assert rhs == pytest.approx(V0[k] - V0[j], abs=1e-9 * np.abs(V0).max())


def test_ties_go_to_the_lowest_index():
    """Duplicated targets give exactly equal scores: every agent must pick the first copy.

    Game refuses duplicate targets (their basin probabilities would sum to 2), so the copy is set
    on the frozen instance directly, before the basins are computed, to test the argmin rule alone."""
    rng = np.random.default_rng(4)
    A, B = np.array([[0.2, 1.0], [0.0, -0.1]]), np.array([[0.0], [1.0]])
    p = np.array([[1.0, 0.5], [-2.0, 0.3], [1.0, 0.5]])
    with pytest.raises(ValueError, match="targets must be distinct"):
        Game(A, B, p, steps=10)
    game = Game(A, B, p + np.array([[0.0, 0.0], [0.0, 0.0], [9.0, 9.0]]), steps=10)
    object.__setattr__(game, "targets", p)
    X0 = rng.normal(0, 2, (400, 2))
    pop = Empirical(X0)
    counts = pop.counts(game.basins, np.array([0.3, 0.3, 0.4]))
    assert counts[2] == 0 and counts.sum() == 400 and counts[0] > 0
    assert not np.any(game.basins.choice(X0, pop.mean, np.array([0.3, 0.3, 0.4])) == 2)


# ---------------------------------------------------------------------- F (Empirical)
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("n,l", [(1, 2), (2, 3), (3, 4)])
def test_empirical_counts_vs_agent_loop(seed, n, l):
    rng = np.random.default_rng(1000 + 10 * seed + n * l)
    game = random_game(rng, n, l, steps=15)
    X0 = rng.normal(0, 2, (60, n))
    pop = Empirical(X0)
    lams = np.stack([random_split(rng, l) for _ in range(4)])
    counts = pop.counts(game.basins, lams)
    assert counts.shape == (4, l)
    for lam, c in zip(lams, counts, strict=True):
        path = fixed_point_path(game, X0.mean(axis=0), lam @ game.targets)
        np.testing.assert_array_equal(c, np.bincount(choice_loop(game, path, X0), minlength=l))
        np.testing.assert_allclose(pop.basin_probabilities(game.basins, lam), c / 60)


# ---------------------------------------------------------------------- F_s (Gaussian) vs Monte Carlo
def _cov(rng, n, rank):
    L = rng.normal(0, 1, (n, rank)) * rng.uniform(0.5, 2.0)
    return L @ L.T


INSTANCES = [(n, l, rank) for n in (1, 2, 3) for l in (2, 3, 4) for rank in sorted({n, max(n - 1, 1)})]


@pytest.mark.parametrize("n,l,rank", INSTANCES)
def test_gaussian_F_s_vs_monte_carlo(n, l, rank):
    """Acceptance: F_s agrees with Monte Carlo (10^6 samples) within 4 standard errors."""
    rng = np.random.default_rng(7 * n + 11 * l + 13 * rank)
    for _attempt in range(20):  # draw until the instance is not trivial (two basins with mass)
        game = random_game(rng, n, l, steps=10)
        pop = Gaussian(rng.normal(0, 1, n), _cov(rng, n, rank))
        lam = random_split(rng, l)
        F = pop.basin_probabilities(game.basins, lam)
        if np.sum(F > 0.02) >= 2:
            break
    else:
        pytest.fail("no non-trivial instance drawn")
    X = stats.multivariate_normal(pop.mean, pop.cov, allow_singular=True).rvs(N_MC, random_state=rng)
    X = X.reshape(N_MC, n)
    mc = mc_split(game, X, pop.mean, lam)
    assert abs(F.sum() - 1) < 1e-12
    assert within_se(F, mc, N_MC), (F, mc)


def test_gaussian_point_mass_is_the_basin_indicator():
    rng = np.random.default_rng(5)
    game = random_game(rng, 2, 3, steps=10)
    mu = rng.normal(0, 1, 2)
    pop = Gaussian(mu, np.zeros((2, 2)))
    for _ in range(5):
        lam = random_split(rng, 3)
        path = fixed_point_path(game, mu, lam @ game.targets)
        j = choice_loop(game, path, mu[None])[0]
        np.testing.assert_array_equal(pop.basin_probabilities(game.basins, lam), np.eye(3)[j])


def test_gaussian_F_s_batched_over_splits():
    rng = np.random.default_rng(6)
    game = random_game(rng, 2, 3, steps=10)
    pop = Gaussian([0.1, -0.2], np.diag([2.0, 1.0]))
    lams = np.stack([random_split(rng, 3) for _ in range(6)]).reshape(2, 3, 3)
    F = pop.basin_probabilities(game.basins, lams)
    assert F.shape == (2, 3, 3)
    for i in range(2):
        for j in range(3):
            np.testing.assert_allclose(F[i, j], pop.basin_probabilities(game.basins, lams[i, j]), atol=1e-15)


@pytest.mark.parametrize("n,l", [(1, 2), (2, 3), (2, 4)])
def test_mixture_F_s_vs_monte_carlo(n, l):
    rng = np.random.default_rng(100 + 10 * n + l)
    game = random_game(rng, n, l, steps=10)
    w = np.array([0.5, 0.3, 0.2])
    means = rng.normal(0, 1.5, (3, n))
    covs = np.stack([_cov(rng, n, n) for _ in range(3)])
    pop = GaussianMixture(w, means, covs)
    lam = random_split(rng, l)
    F = pop.basin_probabilities(game.basins, lam)
    comp = rng.choice(3, size=N_MC, p=w)
    X = np.empty((N_MC, n))
    for c in range(3):
        sel = comp == c
        X[sel] = means[c] + rng.standard_normal((sel.sum(), n)) @ np.linalg.cholesky(covs[c]).T
    mc = mc_split(game, X, w @ means, lam)
    np.testing.assert_allclose(pop.mean, w @ means)
    assert abs(F.sum() - 1) < 1e-12
    assert within_se(F, mc, N_MC), (F, mc)


def test_gaussian_sample_uses_the_generator_and_the_distribution():
    pop = Gaussian([1.0, -2.0, 0.5], np.array([[2.0, 0.5, 0.0], [0.5, 1.0, 0.0], [0.0, 0.0, 0.0]]))
    a = pop.sample(200_000, np.random.default_rng(9))
    b = pop.sample(200_000, np.random.default_rng(9))
    np.testing.assert_array_equal(a, b)
    assert a.shape == (200_000, 3)
    np.testing.assert_allclose(a.mean(axis=0), pop.mean, atol=5 * np.sqrt(2.0 / 200_000))
    np.testing.assert_allclose(np.cov(a.T), pop.cov, atol=0.03)
    assert np.all(a[:, 2] == 0.5)  # zero-variance coordinate stays at its mean
    with pytest.raises(TypeError, match="rng"):
        pop.sample(10, 0)
