"""All fixed points of F (finite populations) and F_s (Gaussian), self-replication, social costs.

Independent references: brute force over every split (Empirical), agent-by-agent argmin of the
costs-to-go along the independently computed fixed-point path (conftest.fixed_point_path); for
Gaussian l = 2 a closed-form F_s (one half-plane) scanned on a dense grid and refined by brentq;
for Gaussian l = 3 scipy.optimize.root started from a dense lattice of the simplex; Monte Carlo
for the Gaussian social cost.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import optimize, special

from equilibrium import Empirical, Game, Gaussian, GaussianMixture, NoFixedPointError
from equilibrium.presets import preset
from tests.equilibrium.conftest import (
    choice_loop,
    compositions,
    cost_to_go_loop,
    fixed_point_path,
    random_game,
)


def _triangle_game(q: float, steps: int = 20) -> Game:
    ang = np.pi / 2 + np.arange(3) * 2 * np.pi / 3
    return Game(np.zeros((2, 2)), np.eye(2), 3 * np.stack([np.cos(ang), np.sin(ang)], axis=1),
                q=q, r=1.0, M=20.0, T=1.0, steps=steps)


def _binary_game(steps: int = 20, q: float = 1.0) -> Game:
    """The paper's binary set-up A = B = I_2, p = (∓20, 0), with q = r = 1, M = 50, T = 1."""
    return Game(np.eye(2), np.eye(2), [[-20.0, 0.0], [20.0, 0.0]], q=q, r=1.0, M=50.0, T=1.0, steps=steps)


def _binary_sample(seed: int, N: int, steps: int = 20):
    X0 = Gaussian([0.5, 5.0], 15 * np.eye(2)).sample(N, np.random.default_rng(seed))
    return _binary_game(steps), X0


# ---------------------------------------------------------------------- self-replication (acceptance)
def _assert_self_replicating(game, X0, eqs):
    assert len(eqs) >= 1
    for eq in eqs:
        X, U = eq.rollout(X0)
        assert X.shape == (game.steps + 1, len(X0), game.n) and U.shape == (game.steps, len(X0), game.m)
        mean = X.mean(axis=1)
        np.testing.assert_allclose(mean, eq.mean_path, rtol=0, atol=1e-10 * np.abs(eq.mean_path).max())
        np.testing.assert_array_equal(np.bincount(eq.choice(X0), minlength=game.l), eq.counts)
        np.testing.assert_array_equal(eq.split, eq.counts / len(X0))
        assert eq.counts.sum() == len(X0) and eq.residual == 0.0
        np.testing.assert_allclose(X[0], X0)


@pytest.mark.parametrize("seed,N", [(0, 20), (1, 60), (2, 200), (3, 501)])
def test_self_replication_binary(seed, N):
    game, X0 = _binary_sample(seed, N, steps=50)
    _assert_self_replicating(game, X0, game.fixed_points(Empirical(X0)))


@pytest.mark.parametrize("seed,N", [(0, 12), (1, 30), (2, 45)])
def test_self_replication_three_targets(seed, N):
    game = _triangle_game(q=2.0)
    X0 = np.random.default_rng(seed).normal(0, 1.0, (N, 2))
    _assert_self_replicating(game, X0, game.fixed_points(Empirical(X0)))


def test_self_replication_paper_three_targets():
    p = preset("paper_three_targets")
    game = p.game(steps=40)
    X0 = p.population().sample(40, np.random.default_rng(5))
    _assert_self_replicating(game, X0, game.fixed_points(Empirical(X0)))


@pytest.mark.parametrize("seed", [0, 1])
def test_self_replication_random_systems(seed):
    rng = np.random.default_rng(seed)
    game = random_game(rng, 3, 3, steps=15, m=2)
    X0 = rng.normal(0, 2, (25, 3))
    _assert_self_replicating(game, X0, game.fixed_points(Empirical(X0)))


# ---------------------------------------------------------------------- Empirical: all fixed points
def _brute_force_empirical(game, X0) -> set[tuple[int, ...]]:
    N, xbar0 = len(X0), X0.mean(axis=0)
    fixed = set()
    for comp in compositions(N, game.l):
        lam = np.asarray(comp) / N
        path = fixed_point_path(game, xbar0, lam @ game.targets)
        if tuple(np.bincount(choice_loop(game, path, X0), minlength=game.l)) == comp:
            fixed.add(tuple(int(c) for c in comp))
    return fixed


@pytest.mark.parametrize("seed,N", [(0, 40), (2, 30), (3, 25)])
def test_empirical_binary_all_fixed_points_vs_brute_force(seed, N):
    game, X0 = _binary_sample(seed, N, steps=15)
    eqs = game.fixed_points(Empirical(X0))
    found = {tuple(int(c) for c in e.counts) for e in eqs}
    assert found == _brute_force_empirical(game, X0)
    assert len(found) == len(eqs)


def test_empirical_binary_several_equilibria_exist():
    game, X0 = _binary_sample(2, 60, steps=15)
    assert len(_brute_force_empirical(game, X0)) >= 3  # the instance is not trivial
    assert len(game.fixed_points(Empirical(X0))) == len(_brute_force_empirical(game, X0))


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_empirical_three_targets_lattice_vs_brute_force(seed):
    game = _triangle_game(q=2.0, steps=10)
    X0 = np.random.default_rng(seed).normal(0, 1.0, (12, 2))
    eqs = game.fixed_points(Empirical(X0))
    found = {tuple(int(c) for c in e.counts) for e in eqs}
    brute = _brute_force_empirical(game, X0)
    assert len(brute) >= 2
    assert found == brute and len(eqs) == len(found)


@pytest.mark.parametrize("seed", [0, 1])
def test_empirical_random_l3_l4_vs_brute_force(seed):
    rng = np.random.default_rng(40 + seed)
    for l, N in [(3, 10), (4, 6)]:
        game = random_game(rng, 2, l, steps=8, q=rng.uniform(2.0, 6.0))
        X0 = rng.normal(0, 1.5, (N, 2))
        eqs = game.fixed_points(Empirical(X0), allow_empty=True)
        assert {tuple(int(c) for c in e.counts) for e in eqs} == _brute_force_empirical(game, X0)


@pytest.mark.parametrize("seed", range(6))
def test_empirical_l3_search_equals_canonical_count_of_every_lattice_point(seed):
    """The l = 3 search (screened) equals counting every lattice point with Empirical.counts."""
    rng = np.random.default_rng(60 + seed)
    game = random_game(rng, 1 + seed % 3, 3, steps=8, q=rng.uniform(0.5, 8.0))
    N = int(rng.integers(20, 90))
    X0 = rng.normal(0, 1.5, (N, game.n))
    if seed % 2:
        X0 = np.repeat(X0[: N // 3], 3, axis=0)
        N = len(X0)
    pop = Empirical(X0)
    lattice = np.array(list(compositions(N, 3)))
    ref = {tuple(int(c) for c in r) for r in lattice[np.all(pop.counts(game.basins, lattice / N) == lattice, axis=1)]}
    eqs = game.fixed_points(pop, allow_empty=True)
    assert {tuple(int(c) for c in e.counts) for e in eqs} == ref


def test_empirical_duplicate_agents_and_ties():
    """Repeated initial states (exact ties in the counting) must not hide a fixed point."""
    game, X0 = _binary_sample(1, 10, steps=10)
    X0 = np.repeat(X0, 3, axis=0)
    eqs = game.fixed_points(Empirical(X0))
    assert {tuple(int(c) for c in e.counts) for e in eqs} == _brute_force_empirical(game, X0)


def test_empirical_social_cost_and_order():
    game, X0 = _binary_sample(0, 60, steps=15)
    eqs = game.fixed_points(Empirical(X0))
    costs = [e.social_cost for e in eqs]
    assert costs == sorted(costs)
    for e in eqs:
        V = cost_to_go_loop(game, fixed_point_path(game, X0.mean(axis=0), e.split @ game.targets), X0)
        assert e.social_cost == pytest.approx(np.mean(V.min(axis=1)), rel=1e-10)
        np.testing.assert_allclose(e.cost_to_go(X0), V, rtol=1e-10, atol=1e-10 * np.abs(V).max())
        np.testing.assert_allclose(e.anticipated_cost(X0), V.min(axis=1), rtol=1e-10)


# ---------------------------------------------------------------------- Gaussian l = 2
def _halfplane_F(game, pop):
    """F_s(α)_1 = Φ((−g·μ − h(α))/√(gᵀΣg)) with V_1 − V_2 = g·x + h(α), h affine in α.

    g and h come from the tracking recursion along the independently computed path at α = 0, 1.
    """
    h, gs = [], []
    for a in (0.0, 1.0):
        lam = np.array([a, 1 - a])
        path = fixed_point_path(game, pop.mean, lam @ game.targets)
        tr = game.track(path)
        gs.append(tr.beta[0, 0] - tr.beta[0, 1])
        h.append(tr.delta[0, 0] - tr.delta[0, 1])
    g = gs[0]
    np.testing.assert_allclose(gs[1], g, atol=1e-9 * np.abs(g).max())
    s = np.sqrt(g @ pop.cov @ g)

    def F1(alpha):
        return special.ndtr((-(g @ pop.mean) - (h[0] + (h[1] - h[0]) * alpha)) / s)

    return F1


def _roots_l2(F1, grid: int = 20001):
    a = np.linspace(0, 1, grid)
    f = F1(a) - a
    roots = list(a[f == 0])
    for i in np.flatnonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0):
        roots.append(optimize.brentq(lambda t: F1(t) - t, a[i], a[i + 1], xtol=1e-14))
    return sorted(roots)


@pytest.mark.parametrize("name,expected", [("paper_binary", None), ("paper_binary_outside", 1),
                                           ("scalar_binary", None)])
def test_gaussian_binary_roots_vs_dense_scan(name, expected):
    p = preset(name)
    game, pop = p.game(), p.population()
    F1 = _halfplane_F(game, pop)
    ref = _roots_l2(F1)
    eqs = game.fixed_points(pop)
    ours = sorted(e.split[0] for e in eqs)
    assert len(ours) == len(ref)
    np.testing.assert_allclose(ours, ref, atol=1e-9)
    for e in eqs:
        assert e.residual <= 1e-10
        assert abs(F1(e.split[0]) - e.split[0]) < 1e-9  # a fixed point of the independent map
    if expected is not None:
        assert len(ours) == expected


def test_paper_binary_several_inside_one_outside():
    """Acceptance (section 6): μ0 = (0.5, 5) several equilibria, μ0 = (18, 5) one, with the q, r, M, T
    the presets document (the paper states none of them)."""
    for name, check in [("paper_binary", lambda k: k >= 2), ("paper_binary_outside", lambda k: k == 1)]:
        p = preset(name)
        game, pop = p.game(), p.population()
        np.testing.assert_array_equal(game.A, np.eye(2))
        np.testing.assert_array_equal(game.B, np.eye(2))
        np.testing.assert_array_equal(game.targets, [[-20.0, 0.0], [20.0, 0.0]])
        np.testing.assert_array_equal(pop.cov, 15 * np.eye(2))
        for sym, val in [("q", game.q), ("r", game.r), ("M", game.M), ("T", game.T)]:
            assert f"{sym} = {val:g}" in p.description, (name, sym, val)
        eqs = game.fixed_points(pop)
        assert check(len(eqs)), (name, eqs)
        assert check(len(_roots_l2(_halfplane_F(game, pop))))
    np.testing.assert_array_equal(preset("paper_binary").population().mean, [0.5, 5.0])
    np.testing.assert_array_equal(preset("paper_binary_outside").population().mean, [18.0, 5.0])


@pytest.mark.parametrize("mu,count", [((0.5, 5.0), 3), ((18.0, 5.0), 1)])
def test_binary_q1_r1_M50_T1(mu, count):
    """The same statement for the originally documented q = r = 1, M = 50, T = 1."""
    game, pop = _binary_game(steps=100), Gaussian(mu, 15 * np.eye(2))
    ref = _roots_l2(_halfplane_F(game, pop))
    assert len(ref) == count
    np.testing.assert_allclose(sorted(e.split[0] for e in game.fixed_points(pop)), ref, atol=1e-9)


def test_gaussian_l2_random_vs_dense_scan():
    rng = np.random.default_rng(21)
    for _ in range(4):
        game = random_game(rng, 2, 2, steps=15, q=rng.uniform(1, 8))
        pop = Gaussian(rng.normal(0, 0.5, 2), np.diag(rng.uniform(0.2, 2, 2)))
        ref = _roots_l2(_halfplane_F(game, pop))
        ours = sorted(e.split[0] for e in game.fixed_points(pop))
        np.testing.assert_allclose(ours, ref, atol=1e-9)


# ---------------------------------------------------------------------- Gaussian l = 3
def _root_scan_l3(game, pop, res: int = 16, tol: float = 1e-10):
    def full(y):
        return np.array([y[0], y[1], 1 - y[0] - y[1]])

    def g(y):
        return pop.basin_probabilities(game.basins, full(y))[:2] - y

    found = []
    for i in range(res + 1):
        for j in range(res + 1 - i):
            sol = optimize.root(g, [i / res, j / res], method="hybr", tol=1e-14)
            lam = full(sol.x)
            if np.max(np.abs(pop.basin_probabilities(game.basins, lam) - lam)) <= tol and not any(
                    np.max(np.abs(lam - f)) < 1e-7 for f in found):
                found.append(lam)
    return found


def _match(a, b, tol=1e-7):
    return all(any(np.max(np.abs(x - y)) < tol for y in b) for x in a)


@pytest.mark.parametrize("q,sigma,at_least,res", [(2.0, 1.0, 5, 16), (2.0, 0.5, 7, 16), (0.5, 1.0, 1, 16),
                                                   (20.0, 1.0, 7, 24)])
def test_gaussian_three_targets_all_fixed_points_vs_root_scan(q, sigma, at_least, res):
    game = _triangle_game(q)
    pop = Gaussian([0.05, -0.03], sigma**2 * np.eye(2))
    eqs = game.fixed_points(pop)
    ours = [e.split for e in eqs]
    for e in eqs:
        r = np.max(np.abs(pop.basin_probabilities(game.basins, e.split) - e.split))
        assert r <= 1e-10 and e.residual <= 1e-10
        assert abs(e.split.sum() - 1) < 1e-12 and np.all(e.split >= 0.0)
    ref = _root_scan_l3(game, pop, res=res)
    assert len(ref) >= at_least
    assert _match(ref, ours), "a fixed point found by the independent scan is missing"
    assert _match(ours, ref), "a returned fixed point is not found by the independent scan"
    assert len(ours) == len(ref)


def test_gaussian_social_cost_vs_monte_carlo_and_order():
    game = _triangle_game(2.0)
    pop = Gaussian([0.05, -0.03], np.eye(2))
    eqs = game.fixed_points(pop)
    costs = [e.social_cost for e in eqs]
    assert costs == sorted(costs)
    rng = np.random.default_rng(0)
    X = rng.multivariate_normal(pop.mean, pop.cov, size=400_000)
    for e in eqs:
        path = fixed_point_path(game, pop.mean, e.split @ game.targets)
        tr = game.track(path)
        G0 = game.gains.Gamma[0]
        v = (0.5 * np.einsum("ni,ij,nj->n", X, G0, X)[:, None] + X @ tr.beta[0].T + tr.delta[0]).min(axis=1)
        se = v.std() / np.sqrt(len(v))
        assert abs(e.social_cost - v.mean()) <= 4 * se, (e.social_cost, v.mean(), se)


def test_mixture_fixed_points_and_social_cost():
    game = preset("paper_binary").game(steps=30)
    pop = GaussianMixture([0.6, 0.4], [[-6.0, 5.0], [8.0, 5.0]], [15 * np.eye(2), 10 * np.eye(2)])
    eqs = game.fixed_points(pop)
    assert len(eqs) >= 1
    rng = np.random.default_rng(1)
    comp = rng.random(400_000) < 0.6
    X = np.where(comp[:, None], rng.multivariate_normal([-6.0, 5.0], 15 * np.eye(2), 400_000),
                 rng.multivariate_normal([8.0, 5.0], 10 * np.eye(2), 400_000))
    for e in eqs:
        assert e.residual <= 1e-10
        path = fixed_point_path(game, pop.mean, e.split @ game.targets)
        tr = game.track(path)
        v = (0.5 * np.einsum("ni,ij,nj->n", X, game.gains.Gamma[0], X)[:, None] + X @ tr.beta[0].T
             + tr.delta[0]).min(axis=1)
        assert abs(e.social_cost - v.mean()) <= 4 * v.std() / np.sqrt(len(v))
        # the fixed point of the mixture's F_s, by Monte Carlo of the basins
        ch = np.argmin(X @ tr.beta[0].T + tr.delta[0], axis=1)
        frac = np.mean(ch == 0)
        assert abs(frac - e.split[0]) <= 4 * np.sqrt(e.split[0] * (1 - e.split[0]) / len(X)) + 1e-12


# ---------------------------------------------------------------------- reporting
def test_result_reports_method_and_evaluations():
    p = preset("scalar_binary")
    eqs = p.game().fixed_points(p.population())
    assert eqs.n_evaluations > 0 and "fixed point" in eqs.message and eqs.method
    assert all(e.method == eqs.method for e in eqs)


def test_complete_flag_is_true_exactly_for_the_exhaustive_empirical_search():
    p = preset("scalar_binary")
    game, pop = p.game(), p.population()
    gaussian = game.fixed_points(pop)
    assert gaussian.complete is False and "not certified" in gaussian.message
    X0 = pop.sample(30, np.random.default_rng(0))
    empirical = game.fixed_points(Empirical(X0))
    assert empirical.complete is True and "exhaustive" in empirical.message


def test_population_dimension_mismatch():
    game = preset("paper_binary").game(steps=5)
    with pytest.raises(ValueError, match="dimension"):
        game.fixed_points(Empirical(np.zeros((3, 1))))
    with pytest.raises(TypeError, match="population"):
        game.fixed_points(np.zeros((3, 2)))


def test_no_fixed_point_error_is_a_runtime_error():
    assert issubclass(NoFixedPointError, RuntimeError)


def test_single_target_is_the_trivial_fixed_point():
    game = Game(np.eye(2), np.eye(2), [[1.0, -2.0]], steps=10)
    X0 = np.random.default_rng(0).normal(0, 1, (9, 2))
    eqs = game.fixed_points(Empirical(X0))
    assert len(eqs) == 1 and eqs[0].counts.tolist() == [9]
    _assert_self_replicating(game, X0, eqs)
    eqs = game.fixed_points(Gaussian([0.0, 0.0], np.eye(2)))
    assert len(eqs) == 1 and eqs[0].split.tolist() == [1.0]
    np.testing.assert_allclose(eqs[0].mean_path, fixed_point_path(game, np.zeros(2), game.targets[0]), atol=1e-10)
