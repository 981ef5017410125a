"""Tests of the one-step ceiling (equilibrium.oracle.ceiling) against an independent brute-force solve.

Reference: agent i keeps its given controls u_0 … u_{k0−1}; its remaining controls u_{k0} … u_{K−1}
are stacked into one vector, the trajectory x_k = Ad^k x_0 + Σ_{t<k} Ad^{k−1−t} Bd u_t is linear in
them, and the cost written from its definition (x̄ the realized mean *including* agent i's own
trajectory, terminal cost M/2 |x_K − p_j|² for a fixed target j) is a linear least-squares problem,
solved by numpy.linalg.lstsq for each target; the ceiling is the best over targets, evaluated with
``Game.cost`` on the modified joint trajectory (no Riccati recursion anywhere in the reference).
"""

from __future__ import annotations

import numpy as np
import pytest

from equilibrium import Game, Gaussian, NonuniformGame, best_responses, controllability_rank
from equilibrium.oracle import one_step_ceiling
from equilibrium.presets import preset


def _random_game(rng, n, m, l, steps):
    while True:
        A = rng.normal(size=(n, n))
        B = rng.normal(size=(n, m))
        if controllability_rank(A, B) == n:
            break
    return Game(A, B, 3.0 * rng.normal(size=(l, n)), q=float(rng.uniform(0.5, 5.0)), r=float(rng.uniform(0.3, 2.0)),
                M=float(rng.uniform(5.0, 50.0)), T=float(rng.uniform(0.5, 1.5)), steps=steps)


def _equilibrium_paths(game, N, rng):
    pop = Gaussian(np.zeros(game.n), np.eye(game.n))
    eq = game.fixed_points(pop)[0]
    X0 = rng.normal(size=(N, game.n)) * 1.5
    return eq.rollout(X0)


def restricted_brute_force(game, X, U, i, k0):
    """min over targets and u_{k0..K−1} of agent i's cost with u_0..u_{k0−1} = U[:k0, i]; returns (cost, target)."""
    K, N, n, m = game.steps, X.shape[1], game.n, game.m
    dt, Ad, Bd = game.dt, game.Ad, game.Bd
    S = X.sum(axis=1) - X[:, i]                        # the others' sum (fixed)
    free = K - k0
    # x_k = c_k + G_k v, v = (u_{k0}, …, u_{K−1}) stacked
    c = np.empty((K + 1, n))
    G = np.zeros((K + 1, n, free * m))
    c[0] = X[0, i]
    for k in range(K):
        c[k + 1] = Ad @ c[k] + (Bd @ U[k, i] if k < k0 else 0.0)
        G[k + 1] = Ad @ G[k]
        if k >= k0:
            G[k + 1][:, (k - k0) * m:(k - k0 + 1) * m] += Bd
    w = 1.0 - 1.0 / N                                  # x − x̄ = (1 − 1/N) x − S/N
    best = (np.inf, -1)
    for j in range(game.l):
        rows, rhs = [], []
        for k in range(K):
            s = np.sqrt(dt * game.q)
            rows.append(s * w * G[k])
            rhs.append(-s * (w * c[k] - S[k] / N))
            if k >= k0:
                E = np.zeros((m, free * m))
                E[:, (k - k0) * m:(k - k0 + 1) * m] = np.eye(m)
                rows.append(np.sqrt(dt * game.r) * E)
                rhs.append(np.zeros(m))
        rows.append(np.sqrt(game.M) * G[K])
        rhs.append(-np.sqrt(game.M) * (c[K] - game.targets[j]))
        v = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]
        Ui = U[:, i].copy()
        Ui[k0:] = v.reshape(free, m)
        Xi = np.empty((K + 1, n))
        Xi[0] = X[0, i]
        for k in range(K):
            Xi[k + 1] = Ad @ Xi[k] + Bd @ Ui[k]
        mean = (S + Xi) / N
        cost = float(game.cost(Xi[:, None], Ui[:, None], mean=mean)[0])
        if cost < best[0] - 1e-12 * abs(cost):
            best = (cost, j)
    return best


@pytest.mark.parametrize("seed,n,m,l,k0", [(0, 1, 1, 2, 1), (1, 2, 1, 3, 1), (2, 2, 2, 2, 3), (3, 1, 1, 3, 0)])
def test_matches_restricted_brute_force(seed, n, m, l, k0):
    rng = np.random.default_rng(seed)
    game = _random_game(rng, n, m, l, steps=8)
    N = 4
    X, U = _equilibrium_paths(game, N, rng)
    res = one_step_ceiling(game, trajectories=(X, U), commit_steps=k0)
    for i in range(N):
        cost, j = restricted_brute_force(game, X, U, i, k0)
        scale = abs(cost) + abs(res.exploitability.equilibrium_cost[i])
        assert abs(res.ceiling_cost[i] - cost) <= 1e-8 * scale
        gain = res.exploitability.equilibrium_cost[i] - cost
        assert abs(res.ceiling_gain[i] - gain) <= 1e-8 * scale
        assert res.ceiling_target[i] == j


def test_ceiling_below_exact_gain_every_episode():
    """A restricted deviation: 0 ≤ ceiling gain ≤ ε in every episode (paper_binary, many X0 draws)."""
    p = preset("paper_binary")
    game = p.game(steps=30)
    eq = game.fixed_points(p.population())[0]
    rng = np.random.default_rng(5)
    for N in (2, 5, 10):
        for _ in range(20):
            X, U = eq.rollout(p.population().sample(N, rng))
            res = one_step_ceiling(game, trajectories=(X, U))
            ref = best_responses(game, trajectories=(X, U))
            np.testing.assert_allclose(res.exploitability.eps, ref.eps, rtol=1e-12, atol=0)
            assert np.all(res.ceiling_gain >= 0.0)
            assert np.all(res.ceiling_gain <= ref.eps)


def test_commit_zero_is_exact_and_commit_all_is_zero():
    rng = np.random.default_rng(7)
    game = _random_game(rng, 2, 1, 2, steps=6)
    X, U = _equilibrium_paths(game, 3, rng)
    ref = best_responses(game, trajectories=(X, U))
    r0 = one_step_ceiling(game, trajectories=(X, U), commit_steps=0)
    np.testing.assert_allclose(r0.ceiling_gain, ref.eps, rtol=1e-9, atol=1e-12 * np.abs(ref.equilibrium_cost).max())
    rK = one_step_ceiling(game, trajectories=(X, U), commit_steps=game.steps)
    assert np.all(rK.ceiling_gain <= 1e-9 * np.abs(ref.equilibrium_cost).max())


def test_paper_binary_sanity_share():
    """The ceiling is most of the exact gain on paper_binary (≈ 0.9 at N = 2, ≈ 0.8 at N = 10)."""
    p = preset("paper_binary")
    game = p.game()
    eq = game.fixed_points(p.population())[0]
    rng = np.random.default_rng(0)
    for N, lo in ((2, 0.8), (10, 0.6)):
        num = den = 0.0
        for _ in range(200):
            X, U = eq.rollout(p.population().sample(N, rng))
            d = int(rng.integers(N))
            res = one_step_ceiling(game, trajectories=(X, U), agents=[d])
            num += res.ceiling_gain[0]
            den += res.exploitability.eps[0]
        assert lo <= num / den <= 1.0


def test_validation():
    rng = np.random.default_rng(0)
    game = _random_game(rng, 1, 1, 2, steps=4)
    X, U = _equilibrium_paths(game, 2, rng)
    with pytest.raises(ValueError, match="commit_steps"):
        one_step_ceiling(game, trajectories=(X, U), commit_steps=5)
    with pytest.raises(ValueError, match="commit_steps"):
        one_step_ceiling(game, trajectories=(X, U), commit_steps=True)
    with pytest.raises(TypeError, match="pair"):
        one_step_ceiling(game, trajectories=X)
    with pytest.raises(TypeError, match="uniform"):
        one_step_ceiling(NonuniformGame.__new__(NonuniformGame), trajectories=(X, U))


def test_batched_deviator_ceiling_equals_the_single_episode_one():
    """deviator_ceiling (C episodes, others as sums) = one_step_ceiling of each episode's deviator."""
    from equilibrium.oracle import deviator_ceiling

    rng = np.random.default_rng(4)
    game = _random_game(rng, 2, 1, 3, steps=7)
    N, C = 4, 5
    Xd, Ud, S, ref = [], [], [], []
    for _ in range(C):
        X, U = _equilibrium_paths(game, N, rng)
        d = int(rng.integers(N))
        Xd.append(X[:, d])
        Ud.append(U[:, d])
        S.append(X.sum(axis=1) - X[:, d])
        ref.append(one_step_ceiling(game, trajectories=(X, U), agents=[d]))
    got = deviator_ceiling(game, np.stack(Xd, 1), np.stack(Ud, 1), np.stack(S, 1), N)
    for c, r in enumerate(ref):
        scale = abs(r.exploitability.equilibrium_cost[0])
        assert got.ceiling_cost[c] == pytest.approx(r.ceiling_cost[0], rel=1e-12)
        assert abs(got.ceiling_gain[c] - r.ceiling_gain[0]) <= 1e-10 * scale
        assert got.ceiling_target[c] == r.ceiling_target[0]
