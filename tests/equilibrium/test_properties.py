"""Property tests (hypothesis) on random controllable systems, n ∈ {1, 2, 3}, l ∈ {2, 3, 4}."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from equilibrium import Empirical, Game, Gaussian, controllability_rank
from tests.equilibrium.conftest import _ctrb_cond, brute_force_lq

SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])


def _entries(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False, width=64)


@st.composite
def games(draw, n=None, l=None, max_steps: int = 12):
    """A well-conditioned controllable (A, B) with entries in [−1, 1], l distinct targets."""
    n = draw(st.sampled_from([1, 2, 3])) if n is None else n
    l = draw(st.sampled_from([2, 3, 4])) if l is None else l
    m = draw(st.integers(1, n))
    A = draw(arrays(np.float64, (n, n), elements=_entries(-1.0, 1.0)))
    B = draw(arrays(np.float64, (n, m), elements=_entries(-1.0, 1.0)))
    assume(controllability_rank(A, B) == n and _ctrb_cond(A, B) < 1e3)
    P = draw(arrays(np.float64, (l, n), elements=_entries(-3.0, 3.0)))
    dist = np.linalg.norm(P[:, None] - P[None], axis=-1) + np.eye(l) * 1e9
    assume(dist.min() > 0.3)
    return Game(A, B, P, q=draw(_entries(0.0, 4.0)), r=draw(_entries(0.2, 2.0)), M=draw(_entries(2.0, 30.0)),
                T=draw(_entries(0.3, 2.0)), steps=draw(st.integers(2, max_steps)))


@st.composite
def gaussians(draw, n: int, singular: bool = True):
    mean = draw(arrays(np.float64, (n,), elements=_entries(-2.0, 2.0)))
    rank = draw(st.integers(1 if singular else n, n))
    L = draw(arrays(np.float64, (n, rank), elements=_entries(-2.0, 2.0)))
    cov = L @ L.T + (0.0 if rank < n else 0.05) * np.eye(n)
    return Gaussian(mean, cov)


def _splits(l: int):
    return arrays(np.float64, (l,), elements=_entries(0.01, 1.0)).map(lambda v: v / v.sum())


@settings(max_examples=80, **SETTINGS)
@given(data=st.data())
def test_F_s_is_in_the_simplex(data):
    game = data.draw(games())
    pop = data.draw(gaussians(game.n))
    lam = data.draw(_splits(game.l))
    F = pop.basin_probabilities(game.basins, lam)
    assert F.shape == (game.l,)
    assert np.all(F >= 0.0) and np.all(F <= 1.0)
    assert abs(F.sum() - 1.0) < 1e-9


@settings(max_examples=30, **SETTINGS)
@given(data=st.data())
def test_cost_to_go_identity(data):
    """½x0ᵀΓ_0x0 + β_0^jᵀx0 + δ_0^j = cost of the closed loop = brute-force optimum."""
    game = data.draw(games())
    path = data.draw(arrays(np.float64, (game.steps + 1, game.n), elements=_entries(-3.0, 3.0)))
    x0 = data.draw(arrays(np.float64, (game.n,), elements=_entries(-3.0, 3.0)))
    j = data.draw(st.integers(0, game.l - 1))
    tr = game.track(path)
    value = 0.5 * x0 @ game.gains.Gamma[0] @ x0 + tr.beta[0, j] @ x0 + tr.delta[0, j]
    X, U = np.empty((game.steps + 1, 1, game.n)), np.empty((game.steps, 1, game.m))
    X[0, 0] = x0
    for k in range(game.steps):
        U[k, 0] = -game.gains.K[k] @ X[k, 0] - tr.feedforward[k, j]
        X[k + 1, 0] = game.Ad @ X[k, 0] + game.Bd @ U[k, 0]
    parts = game.cost_parts(X, U, mean=path)
    closed = parts["social"][0] + parts["control"][0] + 0.5 * game.M * np.sum((X[-1, 0] - game.targets[j]) ** 2)
    best = brute_force_lq(game, x0, path, game.targets[j])[2]
    tol = 1e-8 * max(1.0, abs(best))
    assert abs(value - best) <= tol and abs(closed - best) <= tol


@settings(max_examples=60, **SETTINGS)
@given(data=st.data())
def test_empirical_equilibria_self_replicate(data):
    game = data.draw(games())
    N = data.draw(st.integers(1, {2: 40, 3: 14, 4: 7}[game.l]))
    X0 = data.draw(arrays(np.float64, (N, game.n), elements=_entries(-3.0, 3.0)))
    eqs = game.fixed_points(Empirical(X0), allow_empty=True)
    costs = [e.social_cost for e in eqs]
    assert costs == sorted(costs)
    for eq in eqs:
        assert eq.counts.sum() == N and np.all(eq.counts >= 0)
        np.testing.assert_array_equal(np.bincount(eq.choice(X0), minlength=game.l), eq.counts)
        X, _ = eq.rollout(X0)
        scale = max(1.0, np.abs(eq.mean_path).max())
        np.testing.assert_allclose(X.mean(axis=1), eq.mean_path, rtol=0, atol=1e-10 * scale)


@settings(max_examples=30, **SETTINGS)
@given(data=st.data())
def test_empirical_counts_sum_to_N(data):
    game = data.draw(games())
    N = data.draw(st.integers(1, 50))
    X0 = data.draw(arrays(np.float64, (N, game.n), elements=_entries(-3.0, 3.0)))
    lam = data.draw(_splits(game.l))
    c = Empirical(X0).counts(game.basins, lam)
    assert c.sum() == N and np.all(c >= 0)


def _check_gaussian_fixed_points(game: Game, pop: Gaussian, **options):
    eqs = game.fixed_points(pop, **options)  # F_s is continuous on the simplex: Brouwer, ≥ 1 point
    assert len(eqs) >= 1
    costs = [e.social_cost for e in eqs]
    assert costs == sorted(costs)
    for e in eqs:
        r = np.max(np.abs(pop.basin_probabilities(game.basins, e.split) - e.split))
        assert r <= 1e-10 and e.residual <= 1e-10
        assert abs(e.split.sum() - 1) < 1e-12 and np.all(e.split >= 0.0)
    for a in range(len(eqs)):
        for b in range(a):
            assert np.max(np.abs(eqs[a].split - eqs[b].split)) > 1e-7


@settings(max_examples=40, **SETTINGS)
@given(data=st.data())
def test_gaussian_fixed_points_have_small_residual(data):
    n, l = data.draw(st.sampled_from([(1, 2), (2, 2), (3, 2), (1, 3), (2, 3), (3, 3), (1, 4), (2, 4)]))
    game = data.draw(games(n=n, l=l))
    pop = data.draw(gaussians(n, singular=False))
    _check_gaussian_fixed_points(game, pop, starts=3, fine=12)


@settings(max_examples=4, **SETTINGS)
@given(data=st.data())
def test_gaussian_fixed_points_n3_l4(data):
    game = data.draw(games(n=3, l=4, max_steps=4))
    pop = data.draw(gaussians(3, singular=False))
    _check_gaussian_fixed_points(game, pop, starts=2, fine=6)
