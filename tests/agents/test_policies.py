"""Policies: MFG feedback law, baselines, adapters. Checked against independent computations."""

from __future__ import annotations

import numpy as np
import pytest

from agents.policies import (
    MajorityPolicy,
    MFGPolicy,
    NoSocialPolicy,
    ObservationLayout,
    RandomPolicy,
)
from equilibrium import Empirical, Game
from equilibrium.presets import preset


@pytest.fixture(scope="module")
def setup():
    p = preset("paper_binary")
    game = p.game(steps=40)
    X0 = p.population().sample(12, np.random.default_rng(3))
    eq = game.fixed_points(Empirical(X0))[0]
    return game, X0, eq


def open_loop_lqr(game: Game, x0: np.ndarray, target: np.ndarray):
    """q = 0 LQR by least squares over the whole control sequence (independent of any Riccati).

    x_K = Ad^K x0 + Σ_k Ad^{K−1−k} Bd u_k = Φ x0 + G u; minimize Σ dt r/2 |u_k|² + M/2 |x_K − p|².
    Returns the controls (K, m) and the optimal cost.
    """
    K, n, m = game.steps, game.n, game.m
    Ad, Bd = game.Ad, game.Bd
    powers = [np.eye(n)]
    for _ in range(K):
        powers.append(Ad @ powers[-1])
    G = np.hstack([powers[K - 1 - k] @ Bd for k in range(K)])  # (n, K m)
    rd = game.r * game.dt
    resid0 = powers[K] @ x0 - target
    u = -np.linalg.solve(rd * np.eye(K * m) + game.M * G.T @ G, game.M * G.T @ resid0)
    xK = resid0 + G @ u
    return u.reshape(K, m), 0.5 * rd * u @ u + 0.5 * game.M * xK @ xK


def test_mfg_rollout_matches_equilibrium(setup):
    game, X0, eq = setup
    X, U = eq.rollout(X0)
    X2, U2 = MFGPolicy(eq).rollout(X0, game=game)
    np.testing.assert_allclose(X2, X, rtol=0, atol=1e-12)
    np.testing.assert_allclose(U2, U, rtol=0, atol=1e-12)


def test_mfg_choice_remembered_and_fallback_on_path(setup):
    game, X0, eq = setup
    X, _ = eq.rollout(X0)
    pol = MFGPolicy(eq)
    pol.control(0, X0)
    np.testing.assert_array_equal(pol.choice(5, X[5]), eq.choice(X0))
    fresh = MFGPolicy(eq)  # never saw k = 0: argmin of the cost-to-go at (k, x_k) on the path
    for k in (1, 17, game.steps - 1):
        fresh.reset()
        np.testing.assert_array_equal(fresh.choice(k, X[k]), eq.choice(X0))


def test_no_social_equals_open_loop_lqr(setup):
    game, X0, _ = setup
    _, Up = NoSocialPolicy(game).rollout(X0, game=game)
    for i in range(X0.shape[0]):
        sols = [open_loop_lqr(game, X0[i], p) for p in game.targets]
        j = int(np.argmin([c for _, c in sols]))
        np.testing.assert_allclose(Up[:, i], sols[j][0], rtol=1e-8, atol=1e-8)
    # and it ignores the others: the same agent alone gets the same controls
    _, U1 = NoSocialPolicy(game).rollout(X0[:1], game=game)
    np.testing.assert_allclose(U1[:, 0], Up[:, 0], rtol=0, atol=1e-12)


def test_majority_heads_for_the_crowd(setup):
    game = setup[0]
    # three agents nearer p_2 = (20, 0), one nearer p_1 = (-20, 0): everybody goes to p_2
    X0 = np.array([[5.0, 1.0], [3.0, -2.0], [8.0, 0.0], [-6.0, 0.0]])
    X, U = MajorityPolicy(game).rollout(X0, game=game)
    for i in range(4):
        u_ref, _ = open_loop_lqr(game, X0[i], game.targets[1])
        np.testing.assert_allclose(U[:, i], u_ref, rtol=1e-8, atol=1e-8)
    assert np.all(np.argmin(game.terminal_distance2(X[-1]), axis=1) == 1)
    # the other way round
    X, _ = MajorityPolicy(game).rollout(-X0, game=game)
    assert np.all(np.argmin(game.terminal_distance2(X[-1]), axis=1) == 0)


def test_random_policy_uniform_seeded(setup):
    game = setup[0]
    low, high = np.array([-3.0, 1.0]), np.array([2.0, 5.0])
    a = RandomPolicy(game, low, high, seed=7).control(0, np.zeros((4000, 2)))
    b = RandomPolicy(game, low, high, seed=7).control(0, np.zeros((4000, 2)))
    c = RandomPolicy(game, low, high, seed=8).control(0, np.zeros((4000, 2)))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    from scipy import stats

    for col in range(2):
        assert np.all((a[:, col] >= low[col]) & (a[:, col] <= high[col]))
        assert stats.kstest(a[:, col], stats.uniform(low[col], high[col] - low[col]).cdf).pvalue > 1e-3


def test_dict_adapter_and_predict(setup):
    game, X0, eq = setup
    layout = ObservationLayout(n=2, steps=game.steps, mean_start=3)
    pol = MFGPolicy(eq, layout=layout)
    obs = layout.encode(0, X0)
    names = [f"agent_{i}" for i in range(len(X0))]
    acts = pol({a: obs[i] for i, a in enumerate(names)})
    assert list(acts) == names
    np.testing.assert_allclose(np.stack([acts[a] for a in names]), eq.control(0, X0, choice=eq.choice(X0)), atol=1e-12)
    # SB3-style predict: one observation and a batch of rows at different steps
    X, _ = eq.rollout(X0)
    single, state = pol.predict(layout.encode(3, X[3])[0])
    assert state is None and single.shape == (game.m,)
    rows = np.stack([layout.encode(k, X[k])[i] for i, k in enumerate([0, 4, 9, 0, 2, 7, 1, 1, 3, 5, 6, 8])])
    pol2 = MFGPolicy(eq, layout=layout)
    got, _ = pol2.predict(rows)
    ks = [0, 4, 9, 0, 2, 7, 1, 1, 3, 5, 6, 8]
    want = np.stack([eq.control(k, X[k][i:i + 1], choice=eq.choice(X0)[i:i + 1])[0] for i, k in enumerate(ks)])
    np.testing.assert_allclose(got, want, atol=1e-9)


def test_action_clipping_and_errors(setup):
    game, X0, eq = setup
    pol = MFGPolicy(eq, action_low=-1.0, action_high=1.0)
    _, U = pol.rollout(X0, game=game)
    assert np.all(np.abs(U) <= 1.0)
    with pytest.raises(ValueError, match="observations must have shape"):
        MFGPolicy(eq).act(np.zeros((3, 7)))
    with pytest.raises(TypeError, match="game must be"):
        NoSocialPolicy("not a game")
    with pytest.raises(ValueError, match="low < high"):
        RandomPolicy(game, 1.0, 1.0)
    with pytest.raises(ValueError, match="k must be an int"):
        MajorityPolicy(game).control(np.array([0, 1]), X0[:2])


def _values_by_rows(pol, k, X, types):
    """V_{j,k}^θ(x) = ½xᵀΓx + βᵀx + δ row by row from the stored coefficients, with the operands' magnitude."""
    V = np.empty((X.shape[0], pol.game.l))
    scale = np.empty_like(V)
    for i, (x, t) in enumerate(zip(X, types, strict=True)):
        kk = int(np.broadcast_to(k, (X.shape[0],))[i])
        for j in range(pol.game.l):
            q = 0.5 * x @ pol.Gamma[t, kk, j] @ x
            b = pol.beta[t, kk, j] @ x
            d = pol.delta[t, kk, j]
            V[i, j] = q + b + d
            scale[i, j] = abs(q) + abs(b) + abs(d)
    return V, scale


@pytest.mark.parametrize("kind", ["no_social", "mfg"])
def test_one_type_values_fast_path_equals_gathered_coefficients(setup, kind):
    """The one-type, one-step path of TrackingPolicy.values (feature matrix per k) against the per-row gathered
    einsum (a per-row k array takes it) and a row-by-row evaluation, to 1e-12 of the operands; a row's value does
    not depend on the batch it is evaluated in (the shared routes evaluate E N and N rows)."""
    game, X0, eq = setup
    pol = NoSocialPolicy(game) if kind == "no_social" else MFGPolicy(eq)
    rng = np.random.default_rng(5)
    X = np.concatenate([X0, 30.0 * rng.normal(size=(40, game.n)), np.zeros((1, game.n))])
    N = X.shape[0]
    for k in (0, 1, game.steps // 2, game.steps):
        fast = pol.values(k, X)
        gathered = pol.values(np.full(N, k), X)  # the general path
        ref, scale = _values_by_rows(pol, k, X, np.zeros(N, dtype=int))
        assert fast.shape == (N, game.l)
        assert np.all(np.abs(fast - gathered) <= 1e-12 * scale)
        assert np.all(np.abs(fast - ref) <= 1e-12 * scale)
        for n in (1, 2, 7, N // 2):
            np.testing.assert_array_equal(pol.values(k, X[:n]), fast[:n])
            np.testing.assert_array_equal(pol.values(k, X[n:2 * n]), fast[n:2 * n])
    with pytest.raises(ValueError, match="k must be in"):
        pol.values(game.steps + 1, X)
    with pytest.raises(ValueError, match=r"X must have shape \(N, 2\)"):
        pol.values(0, np.zeros((3, game.n + 1)))


def test_values_of_a_two_type_policy_take_the_gathered_path():
    """A nonuniform (two-type) equilibrium's values at one step, against the row-by-row evaluation."""
    from equilibrium.presets_nonuniform import nonuniform_preset

    p = nonuniform_preset("scalar_preferences")
    game = p.game(steps=10)
    X0 = p.population().sample(12, np.random.default_rng(2))
    types = np.arange(12) % 2
    eq = game.fixed_points(Empirical(X0), agent_types=types)[0]
    pol = MFGPolicy(eq, agent_types=types)
    assert pol.Gamma.shape[0] == 2
    for k in (0, 4):
        ref, scale = _values_by_rows(pol, k, X0, types)
        assert np.all(np.abs(pol.values(k, X0) - ref) <= 1e-12 * scale)
