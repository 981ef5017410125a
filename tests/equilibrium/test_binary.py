"""Binary case: closed-form F_s, the region S(Σ0) and the uniqueness theorems (section 4)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import optimize

from equilibrium import Empirical, Game, Gaussian
from equilibrium.binary import BinaryAnalysis, binary_analysis
from equilibrium.presets import preset


@pytest.fixture(scope="module")
def paper():
    p = preset("paper_binary")
    return p, p.game()


def _roots_closed_form(ba, mu0, grid=20001):
    """Fixed points of α ↦ F_s(α)_1 from the closed form, found independently by a dense scan."""
    a = np.linspace(0, 1, grid)
    f = ba.fs1(a, mu0) - a
    roots = list(a[f == 0])
    for i in np.flatnonzero(np.sign(f[:-1]) * np.sign(f[1:]) < 0):
        roots.append(optimize.brentq(lambda t: ba.fs1(t, mu0) - t, a[i], a[i + 1], xtol=1e-14))
    return np.sort(roots)


def test_closed_form_fs_matches_population_split_map(paper):
    p, game = paper
    pop = p.population()
    ba = binary_analysis(game, pop)
    alphas = np.linspace(0, 1, 11)
    lam = np.stack([alphas, 1 - alphas], axis=1)
    np.testing.assert_allclose(pop.basin_probabilities(game.basins, lam)[:, 0], ba.fs1(alphas, pop.mean),
                               atol=1e-14)


@pytest.mark.parametrize("mu0", [(0.5, 5.0), (18.0, 5.0), (-1.0, 0.0), (1.2, -3.0), (6.0, 5.0)])
def test_solver_finds_exactly_the_closed_form_roots(paper, mu0):
    p, game = paper
    pop = p.population(mean=mu0)
    ba = binary_analysis(game, pop)
    expected = _roots_closed_form(ba, np.asarray(mu0))
    found = np.sort([e.split[0] for e in game.fixed_points(pop)])
    assert found.shape == expected.shape
    np.testing.assert_allclose(found, expected, atol=1e-9)


def test_paper_binary_multiplicity_inside_S_uniqueness_outside(paper):
    p, game = paper
    ba = binary_analysis(game, p.population())
    assert ba.slope > 0 and not ba.flat
    inside, outside = (0.5, 5.0), (18.0, 5.0)
    assert ba.in_S(inside) and not ba.in_S(outside)
    assert len(game.fixed_points(p.population(mean=inside))) >= 2
    assert len(game.fixed_points(p.population(mean=outside))) == 1
    assert ba.unique_guaranteed(outside) and not ba.unique_guaranteed(inside)


def test_S_interval_matches_the_slope_bound(paper):
    """At the ends of S the maximal slope of F_s over α ∈ [0,1] equals 1 (Theorem Flat's proof)."""
    p, game = paper
    pop = p.population()
    ba = binary_analysis(game, pop)
    n = ba.normal
    for end in (ba.a, ba.b):
        mu = n * end / (n @ n)  # a mean whose projection is exactly the end point
        alphas = np.linspace(0, 1, 200001)
        slope = np.gradient(ba.fs1(alphas, mu), alphas)
        assert slope.max() == pytest.approx(1.0, rel=1e-4)


@settings(max_examples=25, deadline=None)
@given(x1=st.floats(-40, 40), x2=st.floats(-10, 10))
def test_unique_outside_S(paper, x1, x2):
    p, game = paper
    ba = binary_analysis(game, p.population())
    if ba.in_S((x1, x2)):
        return
    assert len(game.fixed_points(p.population(mean=(x1, x2)))) == 1


def test_flat_condition_gives_uniqueness():
    """A spread σ² ≥ s²/(2π) (Theorem Flat, 1) gives one fixed point for every mean."""
    p = preset("paper_binary")
    game = p.game()
    ba0 = binary_analysis(game, p.population())
    scale = 1.01 * ba0.slope**2 / (2 * np.pi) / ba0.sigma2
    wide = p.population(cov=15 * scale * np.eye(2))
    ba = binary_analysis(game, wide)
    assert ba.flat and ba.a is None
    for x1 in np.linspace(-5, 5, 11):
        assert len(game.fixed_points(p.population(mean=(x1, 5.0), cov=wide.cov))) == 1


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), N=st.integers(1, 60))
def test_finite_population_always_has_a_fixed_point_when_slope_nonnegative(seed, N):
    """Theorem fixed1 (2): s ≥ 0 ⇒ some α ∈ {0..N} satisfies eq:ineq."""
    p = preset("paper_binary")
    game = p.game()
    assert binary_analysis(game).slope >= 0
    rng = np.random.default_rng(seed)
    X0 = p.population(mean=(rng.uniform(-3, 3), 5.0)).sample(N, rng)
    assert len(game.fixed_points(Empirical(X0))) >= 1


def test_negative_slope_branch_reports_uniqueness():
    ba = BinaryAnalysis(beta12=np.ones(1), delta12=0.0, theta12=np.zeros(1), xi12=-np.ones(1), slope=-2.0,
                        p1=np.array([1.0]), p2=np.array([-1.0]), sigma2=1.0)
    assert ba.unique_guaranteed() and ba.flat and not ba.in_S([0.0])


def test_scalar_games_have_nonnegative_slope():
    """Remark after Theorem fixed1: for n = 1, ξ_12(p_1 − p_2) ≥ 0."""
    rng = np.random.default_rng(3)
    for _ in range(50):
        game = Game([[rng.normal()]], [[rng.normal()]], [[-1.0], [rng.uniform(0, 3)]], q=rng.uniform(0.1, 5),
                    r=rng.uniform(0.1, 3), M=rng.uniform(1, 50), T=rng.uniform(0.2, 3), steps=40)
        assert binary_analysis(game).slope >= 0


def test_errors():
    game3 = preset("paper_three_targets").game()
    with pytest.raises(ValueError, match="l = 2"):
        binary_analysis(game3)
    game = preset("paper_binary").game()
    with pytest.raises(ValueError, match="dimension"):
        binary_analysis(game, Gaussian([0.0], [[1.0]]))


def test_continuous_region_is_the_limit_of_the_discrete_one():
    """S(Σ0) from the paper's continuous formulas vs the discrete game as dt → 0 (first order)."""
    from equilibrium.continuous import from_game

    p = preset("paper_binary")
    pop = p.population()
    cont = binary_analysis(from_game(p.game()), pop)
    errs = []
    for steps in (100, 200, 400):
        disc = binary_analysis(p.game(steps=steps), pop)
        errs.append(abs(disc.b / disc.normal[0] - cont.b / cont.normal[0]))
    assert errs[0] > errs[1] > errs[2]
    order = np.log2(errs[0] / errs[1]), np.log2(errs[1] / errs[2])
    assert all(0.8 < o < 1.2 for o in order), order
