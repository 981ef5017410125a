"""Discretization, Riccati recursions, tracking solutions and the fixed-point path.

Independent references: scipy.linalg.solve_discrete_are, scipy.integrate.solve_ivp, the matrix
exponential's power series, brute-force least squares over the whole control sequence, and the
mean-field operator T_λ written as an explicit affine map (tests/equilibrium/conftest.py).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import solve_discrete_are

from equilibrium import Game, zoh
from tests.equilibrium.conftest import brute_force_lq, fixed_point_path, random_game, random_split, random_system

SEEDS = [0, 1, 2, 3]


# ---------------------------------------------------------------------- zero-order hold
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n,m", [(1, 1), (2, 1), (3, 2)])
def test_zoh_matches_ode_with_constant_input(seed, n, m):
    rng = np.random.default_rng(seed)
    A, B = rng.uniform(-1.5, 1.5, (n, n)), rng.uniform(-1, 1, (n, m))
    dt = rng.uniform(0.05, 0.8)
    Ad, Bd = zoh(A, B, dt)
    x0, u = rng.normal(0, 1, n), rng.normal(0, 1, m)
    sol = solve_ivp(lambda t, x: A @ x + B @ u, (0.0, dt), x0, method="DOP853", rtol=1e-13, atol=1e-14)
    np.testing.assert_allclose(Ad @ x0 + Bd @ u, sol.y[:, -1], rtol=0, atol=1e-11)


@pytest.mark.parametrize("seed", SEEDS)
def test_zoh_matches_power_series(seed):
    rng = np.random.default_rng(seed)
    n, m = 3, 2
    A, B = rng.uniform(-1, 1, (n, n)), rng.uniform(-1, 1, (n, m))
    dt = 0.7
    Ad_s, Bd_s = np.zeros((n, n)), np.zeros((n, m))
    term = np.eye(n)  # (A dt)^k / k!
    for k in range(60):
        Ad_s += term
        Bd_s += term @ B * dt / (k + 1)  # A^k dt^{k+1}/(k+1)! B
        term = term @ A * dt / (k + 1)
    Ad, Bd = zoh(A, B, dt)
    np.testing.assert_allclose(Ad, Ad_s, rtol=0, atol=1e-13)
    np.testing.assert_allclose(Bd, Bd_s, rtol=0, atol=1e-13)


def test_game_uses_zoh_with_dt_T_over_steps():
    A, B = np.array([[0.0, 1.0], [-0.5, -0.2]]), np.array([[0.0], [1.0]])
    game = Game(A, B, [[1.0, 0.0], [-1.0, 0.0]], T=2.0, steps=40)
    assert game.dt == pytest.approx(0.05)
    np.testing.assert_allclose(game.times, np.linspace(0.0, 2.0, 41), atol=1e-14)
    Ad, Bd = zoh(A, B, 0.05)
    np.testing.assert_array_equal(game.Ad, Ad)
    np.testing.assert_array_equal(game.Bd, Bd)
    X, U = np.ones((3, 2)), np.full((3, 1), 2.0)
    np.testing.assert_allclose(game.step(X, U), X @ Ad.T + U @ Bd.T, atol=1e-15)


# ---------------------------------------------------------------------- Riccati
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n", [1, 2, 3])
def test_riccati_converges_to_dare(seed, n):
    rng = np.random.default_rng(seed)
    A, B = random_system(rng, n, m=max(1, n - 1))
    q, r = rng.uniform(0.5, 2.0), rng.uniform(0.5, 2.0)
    game = Game(A, B, np.outer([1.0, -1.0], np.ones(n)), q=q, r=r, M=10.0, T=60.0, steps=3000)
    dt = game.dt
    X = solve_discrete_are(game.Ad, game.Bd, q * dt * np.eye(n), r * dt * np.eye(game.m))
    K_dare = np.linalg.solve(r * dt * np.eye(game.m) + game.Bd.T @ X @ game.Bd, game.Bd.T @ X @ game.Ad)
    G = game.gains
    np.testing.assert_allclose(G.Gamma[0], X, rtol=1e-8, atol=1e-10 * np.abs(X).max())
    np.testing.assert_allclose(G.K[0], K_dare, rtol=1e-8, atol=1e-10 * np.abs(K_dare).max())
    # and the recursion's own identities
    np.testing.assert_allclose(G.Gamma[-1], game.M * np.eye(n))
    np.testing.assert_allclose(G.Acl[0], game.Ad - game.Bd @ G.K[0], atol=1e-13)


# ---------------------------------------------------------------------- tracking (Lemma lemma: tracking)
def _closed_loop(game, x0, j, tr):
    """Roll one agent out under u = −K_k x − k_k^j; returns X (K+1, n), U (K, m)."""
    K = game.steps
    X, U = np.empty((K + 1, game.n)), np.empty((K, game.m))
    X[0] = x0
    for k in range(K):
        U[k] = -game.gains.K[k] @ X[k] - tr.feedforward[k, j]
        X[k + 1] = game.Ad @ X[k] + game.Bd @ U[k]
    return X, U


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n,l", [(1, 2), (2, 3), (3, 4)])
def test_tracking_value_equals_closed_loop_cost_and_brute_force(seed, n, l):
    rng = np.random.default_rng(100 * seed + 10 * n + l)
    game = random_game(rng, n, l, steps=int(rng.integers(5, 25)))
    path = rng.normal(0, 2, (game.steps + 1, n))
    tr = game.track(path)
    G0 = game.gains.Gamma[0]
    for x0 in rng.normal(0, 2, (3, n)):
        for j in range(l):
            value = 0.5 * x0 @ G0 @ x0 + tr.beta[0, j] @ x0 + tr.delta[0, j]
            X, U = _closed_loop(game, x0, j, tr)
            parts = game.cost_parts(X[:, None, :], U[:, None, :], mean=path)
            cl_cost = parts["social"][0] + parts["control"][0] + 0.5 * game.M * np.sum((X[-1] - game.targets[j]) ** 2)
            U_bf, X_bf, bf_cost = brute_force_lq(game, x0, path, game.targets[j])
            scale = max(1.0, abs(bf_cost))
            assert abs(value - bf_cost) < 1e-9 * scale
            assert abs(cl_cost - bf_cost) < 1e-9 * scale
            np.testing.assert_allclose(U, U_bf, rtol=0, atol=1e-8 * max(1.0, np.abs(U_bf).max()))
            np.testing.assert_allclose(X, X_bf, rtol=0, atol=1e-8 * max(1.0, np.abs(X_bf).max()))


def test_tracking_with_q_zero_and_per_target_weights_vs_brute_force():
    rng = np.random.default_rng(7)
    game = random_game(rng, 2, 3, steps=12, q=0.0)
    path = rng.normal(0, 1, (13, 2))
    tr = game.track(path)
    x0 = rng.normal(0, 1, 2)
    for j in range(3):
        value = 0.5 * x0 @ game.gains.Gamma[0] @ x0 + tr.beta[0, j] @ x0 + tr.delta[0, j]
        assert value == pytest.approx(brute_force_lq(game, x0, path, game.targets[j])[2], rel=1e-10)


def test_tracking_solution_shapes():
    rng = np.random.default_rng(8)
    game = random_game(rng, 3, 4, steps=9, m=2)
    tr = game.track(np.zeros((10, 3)))
    assert tr.beta.shape == (10, 4, 3)
    assert tr.delta.shape == (10, 4)
    assert tr.feedforward.shape == (9, 4, 2)
    assert game.gains.K.shape == (9, 2, 3)
    assert game.gains.Gamma.shape == (10, 3, 3)


# ---------------------------------------------------------------------- fixed-point path (Lemma lemma:existance1)
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("n,l", [(1, 2), (2, 3), (3, 3)])
def test_mean_path_is_the_fixed_point_of_T_lambda(seed, n, l):
    rng = np.random.default_rng(1000 + 100 * seed + 10 * n + l)
    game = random_game(rng, n, l, steps=int(rng.integers(5, 30)))
    xbar0, lam = rng.normal(0, 2, n), random_split(rng, l)
    ours = game.mean_path(xbar0, lam)
    ref = fixed_point_path(game, xbar0, lam @ game.targets)
    np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-10 * max(1.0, np.abs(ref).max()))
    # Lemma lemma:existance1: the fixed point is the optimal state of the q = 0 LQR
    _, X_q0, _ = brute_force_lq(game, xbar0, np.zeros_like(ours), lam @ game.targets, q=0.0)
    np.testing.assert_allclose(ours, X_q0, rtol=0, atol=1e-10 * max(1.0, np.abs(X_q0).max()))


def test_mean_path_affine_structure_R1_R2():
    rng = np.random.default_rng(11)
    game = random_game(rng, 2, 2, steps=15)
    mpm = game.mean_path_map
    for _ in range(3):
        x, p = rng.normal(0, 1, 2), rng.normal(0, 1, 2)
        ref = fixed_point_path(game, x, p)
        np.testing.assert_allclose(np.einsum("kij,j->ki", mpm.R1, x) + np.einsum("kij,j->ki", mpm.R2, p), ref,
                                   atol=1e-10)
    np.testing.assert_allclose(mpm.R1[0], np.eye(2))
    np.testing.assert_allclose(mpm.R2[0], 0.0)


def test_mean_path_is_self_replicating_under_tracking():
    """Tracking y_λ, the mean of the optimal trajectories (split λ) is y_λ again (a second route)."""
    rng = np.random.default_rng(12)
    game = random_game(rng, 2, 3, steps=20)
    X0 = rng.normal(0, 1.5, (7, 2))
    lam_counts = np.array([3, 1, 3])
    choice = np.repeat(np.arange(3), lam_counts)
    path = game.mean_path(X0.mean(axis=0), lam_counts / 7)
    trajs = [brute_force_lq(game, x0, path, game.targets[j])[1] for x0, j in zip(X0, choice, strict=True)]
    np.testing.assert_allclose(np.mean(trajs, axis=0), path, atol=1e-10 * max(1.0, np.abs(path).max()))
