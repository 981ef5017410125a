"""The nonuniform game of section 5 (equilibrium.nonuniform, equilibrium.nonuniform_solver).

Independent references: the backward recursions of equilibrium.riccati.track, forward simulation of
the feedback laws, the uniform solver (equilibrium.Game.fixed_points), Monte Carlo rollouts of
sampled agents, brute-force evaluation of the discrete bounds and the continuous-time formulas.
"""

import numpy as np
import pytest

from equilibrium import AgentType, Empirical, Game, Gaussian, GaussianMixture, NonuniformGame
from equilibrium.fixed_points import NoFixedPointError
from equilibrium.nonuniform import NonuniformEquilibrium
from equilibrium.riccati import riccati_gains, track

EYE = np.eye(2)
TARGETS = np.array([[-20.0, 0.0], [20.0, 0.0]])
POP = Gaussian([0.5, 5.0], 15.0 * EYE)
STEPS = 30


def two_types(steps=STEPS, M_left=(0.5, 50.0)):
    """paper_binary with 30% left-leaning agents (quadric basins) and 70% with a shear (half-space)."""
    types = [AgentType(A=EYE, B=EYE, M=list(M_left), weight=0.3, name="left"),
             AgentType(A=[[1.0, 0.1], [0.0, 1.0]], B=EYE, M=50.0, weight=0.7)]
    return NonuniformGame(types, TARGETS, q=1.0, r=1.0, T=1.0, steps=steps)


@pytest.fixture(scope="module")
def game():
    return two_types()


@pytest.fixture(scope="module")
def gaussian_eqs(game):
    return game.fixed_points(POP, uniform_starts=False, lattice=2)


# ---------------------------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------------------------
def test_validation_names_the_argument_and_the_type():
    ok = AgentType(A=EYE, B=EYE, M=1.0)
    with pytest.raises(ValueError, match="M must hold terminal weights > 0"):
        AgentType(A=EYE, B=EYE, M=[1.0, -1.0])
    with pytest.raises(ValueError, match="A must be square"):
        AgentType(A=np.ones((2, 3)), B=EYE, M=1.0)
    with pytest.raises(ValueError, match=r"types\[1\]\.A must have shape \(2, 2\)"):
        NonuniformGame([ok, AgentType(A=np.eye(3), B=np.eye(3), M=1.0)], TARGETS)
    with pytest.raises(ValueError, match=r"types\[1\]\.B must have shape \(2, 2\)"):
        NonuniformGame([ok, AgentType(A=EYE, B=[[1.0], [0.0]], M=1.0)], TARGETS)
    with pytest.raises(ValueError, match=r"types\[0\]\.M must have 2 entries"):
        NonuniformGame([AgentType(A=EYE, B=EYE, M=[1.0, 2.0, 3.0])], TARGETS)
    with pytest.raises(TypeError, match=r"types\[0\] must be an AgentType"):
        NonuniformGame([{"A": EYE}], TARGETS)
    with pytest.raises(ValueError, match="weights must not all be 0"):
        NonuniformGame([AgentType(A=EYE, B=EYE, M=1.0, weight=0.0)], TARGETS)
    with pytest.warns(UserWarning, match=r"types\[0\]: \(A, B\) is not controllable"):
        NonuniformGame([AgentType(A=np.zeros((2, 2)), B=[[1.0], [0.0]], M=1.0)], TARGETS)
    g = NonuniformGame([ok, ok], TARGETS, steps=5)
    with pytest.raises(ValueError, match="agent_types is required"):
        g.check_agent_types(None, 3)
    with pytest.raises(ValueError, match=r"agent_types must be in 0\.\.1"):
        g.check_agent_types([0, 2, 1], 3)
    with pytest.raises(ValueError, match="agent_types is only for Empirical"):
        g.fixed_points(POP, agent_types=[0, 1])
    with pytest.raises(AttributeError, match="per-type, per-target"):
        _ = g.gains


# ---------------------------------------------------------------------------------------------
# per-type tracking: closed forms vs the recursions and vs simulation
# ---------------------------------------------------------------------------------------------
def test_closed_form_coefficients_match_the_riccati_recursions(game):
    rng = np.random.default_rng(0)
    path = 5.0 * rng.standard_normal((STEPS + 1, 2))
    coef = game.coefficients(path)
    Qd, Rd = game.q * game.dt, game.r * game.dt
    for th in range(game.n_types):
        for j in range(game.l):
            M = game.M[th, j]
            gains = riccati_gains(game.Ad[th], game.Bd[th], Qd, Rd, M, STEPS)
            tr = track(gains, path, TARGETS[[j]], Qd, M)
            assert np.allclose(coef.beta[th, j], tr.beta[0, 0], rtol=1e-11, atol=1e-9)
            assert abs(coef.delta[th, j] - tr.delta[0, 0]) <= 1e-11 * abs(tr.delta[0, 0])
            assert np.allclose(game.type_gains(th, j).Gamma[0], gains.Gamma[0], rtol=1e-13)
            # the optimal state from x0 in basin j, by forward simulation of the feedback law
            x0 = rng.standard_normal(2)
            x = [x0]
            for k in range(STEPS):
                u = -gains.K[k] @ x[-1] - tr.feedforward[k, 0]
                x.append(game.Ad[th] @ x[-1] + game.Bd[th] @ u)
            predicted = np.einsum("tab,b->ta", game.closed_loop_transitions[th, j], x0) + coef.offsets[th, j]
            assert np.allclose(np.array(x), predicted, rtol=1e-10, atol=1e-9)
    # target-dependent Γ for the first type, shared Γ for the second
    assert not game.halfspace_type(0) and game.halfspace_type(1)
    assert not np.allclose(game.type_gains(0, 0).Gamma[0], game.type_gains(0, 1).Gamma[0])
    assert game.type_gains(1, 0) is game.type_gains(1, 1)


def test_control_and_tracking_agree_with_the_recursions(game, gaussian_eqs):
    eq = gaussian_eqs[0]
    rng = np.random.default_rng(1)
    X = 4.0 * rng.standard_normal((6, 2))
    a = np.array([0, 1, 0, 1, 1, 0])
    ch = np.array([0, 0, 1, 1, 0, 1])
    k = 7
    U = eq.control(k, X, choice=ch, agent_types=a)
    Qd = game.q * game.dt
    for i in range(6):
        gains = game.type_gains(a[i], ch[i])
        tr = track(gains, eq.mean_path, TARGETS[[ch[i]]], Qd, game.M[a[i], ch[i]])
        assert np.allclose(U[i], -gains.K[k] @ X[i] - tr.feedforward[k, 0], rtol=1e-12, atol=1e-12)
    V = eq.cost_to_go(X, agent_types=a)
    assert np.array_equal(eq.choice(X, agent_types=a), np.argmin(V, axis=1))
    with pytest.raises(ValueError, match="agent_types is required"):
        eq.choice(X)


# ---------------------------------------------------------------------------------------------
# every type equal: the uniform game
# ---------------------------------------------------------------------------------------------
def _equal_types(weights=(0.3, 0.7)):
    g = Game(EYE, EYE, TARGETS, q=1.0, r=1.0, M=50.0, T=1.0, steps=STEPS)
    types = [AgentType(A=EYE, B=EYE, M=[50.0, 50.0], weight=w) for w in weights]
    return g, NonuniformGame(types, TARGETS, q=1.0, r=1.0, T=1.0, steps=STEPS)


def _match(uniform, nonuniform, by_type: bool):
    assert len(uniform) == len(nonuniform)
    for ue in uniform:
        dist = [max(np.max(np.abs(e.split - ue.split)), np.max(np.abs(e.mean_path - ue.mean_path)))
                for e in nonuniform]
        e = nonuniform[int(np.argmin(dist))]
        assert min(dist) <= 1e-8, (ue.split, min(dist))
        if by_type:  # a distribution: every type splits like the whole population
            assert np.allclose(e.split_by_type, ue.split[None, :], atol=1e-8)
        assert abs(e.social_cost - ue.social_cost) <= 1e-8 * abs(ue.social_cost)


def test_equal_types_reproduce_the_uniform_gaussian_equilibria():
    g, ng = _equal_types()
    uniform = g.fixed_points(POP)
    assert len(uniform) == 3  # inside S(Σ0): three equilibria, one unstable
    found = ng.fixed_points(POP, uniform_starts=False)  # found from split starts, not from the answer
    _match(uniform, found, by_type=True)
    assert all(isinstance(e, NonuniformEquilibrium) and e.residual < 1e-9 for e in found)


def test_equal_types_reproduce_the_uniform_empirical_equilibria():
    g, ng = _equal_types()
    rng = np.random.default_rng(3)
    X0 = POP.sample(60, rng)
    idx = rng.integers(0, 2, 60)
    uniform = g.fixed_points(Empirical(X0))
    assert len(uniform) >= 2
    found = ng.fixed_points(Empirical(X0), agent_types=idx)
    assert found.method.startswith("exhaustive")
    _match(uniform, found, by_type=False)
    assert sorted(e.counts.tolist() for e in found) == sorted(u.counts.tolist() for u in uniform)
    for e in found:
        assert np.array_equal(e.counts_by_type.sum(axis=0), e.counts) and e.residual < 1e-10
        assert np.array_equal(e.counts_by_type.sum(axis=1), np.bincount(idx, minlength=2))


def test_single_type_three_targets_empirical_matches_the_uniform_lattice_search():
    Z = np.zeros((2, 2))
    targets = np.array([[-2.0, 0.0], [2.0, 0.0], [0.0, 2.0]])
    g = Game(Z, EYE, targets, q=1.0, r=1.0, M=5.0, T=1.0, steps=20)
    ng = NonuniformGame([AgentType(A=Z, B=EYE, M=5.0)], targets, q=1.0, r=1.0, T=1.0, steps=20)
    X0 = np.random.default_rng(1).standard_normal((25, 2))
    uniform, found = g.fixed_points(Empirical(X0)), ng.fixed_points(Empirical(X0))
    assert len(uniform) >= 2
    assert sorted(e.counts.tolist() for e in found) == sorted(e.counts.tolist() for e in uniform)
    _match(uniform, found, by_type=True)  # one type: its split is the split


# ---------------------------------------------------------------------------------------------
# different M: rollouts reproduce the anticipated mean path
# ---------------------------------------------------------------------------------------------
def test_empirical_rollout_reproduces_the_mean_path_and_the_anticipated_costs(game):
    rng = np.random.default_rng(4)
    N = 120
    X0 = POP.sample(N, rng)
    idx = rng.integers(0, 2, N)
    eqs = game.fixed_points(Empirical(X0), agent_types=idx)
    assert eqs.complete and eqs.method.startswith("exhaustive lifted-partition")  # quadric basins, certified
    for eq in eqs:
        X, U = eq.rollout(X0)  # the population's own types are used (N rows)
        X2, _ = eq.rollout(X0, agent_types=idx)
        assert np.array_equal(X, X2)
        rel = np.max(np.abs(X.mean(axis=1) - eq.mean_path)) / np.max(np.abs(eq.mean_path))
        assert rel <= 1e-10
        ch = eq.choice(X0)
        for th in range(2):
            assert np.array_equal(np.bincount(ch[idx == th], minlength=2), eq.counts_by_type[th])
        # realized mean = x̂, so every realized cost is the anticipated optimal cost-to-go
        J = game.cost(X, U, agent_types=idx)
        assert np.allclose(J, eq.anticipated_cost(X0), rtol=1e-9)
        assert abs(J.mean() - eq.social_cost) <= 1e-9 * abs(eq.social_cost)


def test_gaussian_rollout_error_shrinks_like_one_over_sqrt_n(game, gaussian_eqs):
    eq = gaussian_eqs[0]
    assert eq.residual < 1e-9 and not game.halfspace_type(0)
    rng = np.random.default_rng(5)
    errors, zs = {}, []
    for N, seeds in ((1_000, 12), (100_000, 3)):
        e = []
        for _ in range(seeds):
            X0 = POP.sample(N, rng)
            a = rng.choice(2, size=N, p=game.weights)
            X, _ = eq.rollout(X0, agent_types=a)
            dev = np.abs(X.mean(axis=1) - eq.mean_path)
            se = X.std(axis=1) / np.sqrt(N)
            zs.append(np.max(dev / np.maximum(se, 1e-300)))
            e.append(np.max(dev))
        errors[N] = np.sqrt(np.mean(np.square(e)))
    # each sample mean is within a few standard errors of x̂ (sup over 2 × 31 correlated coordinates)
    assert max(zs) < 5.0, zs
    ratio = errors[1_000] / errors[100_000]
    assert 10 / 3 < ratio < 10 * 3, ratio


def test_basin_statistics_agree_with_monte_carlo(game, gaussian_eqs):
    eq = gaussian_eqs[0]
    st = game.basin_statistics(eq.mean_path, POP, second=True)
    assert np.allclose(st.prob.sum(axis=1), 1.0, atol=1e-10)
    assert np.allclose(st.prob, eq.split_by_type, atol=1e-12)
    # type 1 has one M: with second moments requested its cells go through the quadric quadrature,
    # otherwise through the exact polytope formulas; the two agree
    exact = game.basin_statistics(eq.mean_path, POP)
    assert exact.methods[1].startswith("half-space") and st.methods[1].startswith("quadric")
    assert np.allclose(st.prob[1], exact.prob[1], atol=1e-10)
    assert np.allclose(st.first[1], exact.first[1], atol=1e-9)
    full = POP.cov + np.outer(POP.mean, POP.mean)
    assert np.allclose(st.second.sum(axis=1), full[None], rtol=1e-9)
    rng = np.random.default_rng(6)
    X0 = POP.sample(1_000_000, rng)
    social, var = 0.0, 0.0
    for th in range(2):
        V = game.cost_to_go(X0, eq.mean_path, agent_types=np.full(X0.shape[0], th))
        social += game.weights[th] * V.min(axis=1).mean()
        var += game.weights[th] ** 2 * V.min(axis=1).var() / X0.shape[0]
        ind = np.argmin(V, axis=1)[:, None] == np.arange(2)
        P = ind.mean(axis=0)
        seP = np.sqrt(P * (1 - P) / X0.shape[0])
        m1 = np.einsum("nj,ni->ji", ind, X0) / X0.shape[0]
        se1 = np.sqrt((np.einsum("nj,ni->ji", ind, X0**2) / X0.shape[0] - m1**2) / X0.shape[0])
        assert np.all(np.abs(st.prob[th] - P) <= 4 * seP + 1e-12)
        assert np.all(np.abs(st.first[th] - m1) <= 4 * se1 + 1e-12)
    assert abs(eq.social_cost - social) <= 4 * np.sqrt(var)


def test_several_equilibria_with_preferences_and_their_structure(game, gaussian_eqs):
    assert len(gaussian_eqs) == 3
    costs = [e.social_cost for e in gaussian_eqs]
    assert costs == sorted(costs)
    for e in gaussian_eqs:
        assert np.allclose(e.split, game.weights @ e.split_by_type, atol=1e-14)
        assert np.allclose(e.mean_path[0], POP.mean, atol=1e-9)
        assert np.max(np.abs(game.path_map(e.mean_path, POP) - e.mean_path)) <= 1e-9 * 20
    # the left-leaning type goes left more often than the other type in every equilibrium
    assert all(e.split_by_type[0, 0] > e.split_by_type[1, 0] for e in gaussian_eqs)
    assert sum(e.stability > 1 for e in gaussian_eqs) == 1  # the middle one repels Picard iteration


def test_three_targets_and_a_gaussian_mixture():
    targets = np.array([[-2.0, 0.0], [2.0, 0.0], [0.0, 2.0]])
    Z = np.zeros((2, 2))
    types = [AgentType(A=Z, B=EYE, M=[1.0, 5.0, 3.0], weight=0.4), AgentType(A=Z, B=EYE, M=5.0, weight=0.6)]
    g = NonuniformGame(types, targets, q=1.0, r=1.0, T=1.0, steps=20)
    pop = GaussianMixture([0.5, 0.5], [[0.0, 0.5], [0.5, 0.0]], [0.8 * EYE, 0.6 * EYE])
    eqs = g.fixed_points(pop, uniform_starts=False, lattice=1)
    assert len(eqs) >= 1
    eq = eqs[0]
    assert eq.residual < 1e-9 and eq.split_by_type.shape == (2, 3)
    rng = np.random.default_rng(8)
    N = 200_000
    X0 = pop.sample(N, rng)
    a = rng.choice(2, size=N, p=g.weights)
    X, _ = eq.rollout(X0, agent_types=a)
    se = X.std(axis=1) / np.sqrt(N)
    assert np.max(np.abs(X.mean(axis=1) - eq.mean_path) / se) < 5.0
    ch = eq.choice(X0, agent_types=a)
    for th in range(2):
        P = np.bincount(ch[a == th], minlength=3) / np.sum(a == th)
        assert np.all(np.abs(P - eq.split_by_type[th]) <= 4 * np.sqrt(P * (1 - P) / np.sum(a == th)) + 1e-12)


def test_failure_is_reported_clearly(game):
    with pytest.raises(NoFixedPointError, match="best relative residual"):
        game.fixed_points(POP, uniform_starts=False, lattice=1, tol=1e-300, max_iter=2)
    assert len(game.fixed_points(POP, uniform_starts=False, lattice=1, tol=1e-300, max_iter=2,
                                 allow_empty=True)) == 0


# ---------------------------------------------------------------------------------------------
# Assumption bounds and the continuous-time limit
# ---------------------------------------------------------------------------------------------
def _scalar(T=1.0, steps=40):
    t = AgentType(A=[[0.0]], B=[[1.0]], M=[2.0, 20.0])
    return NonuniformGame([t], [[-1.0], [1.0]], q=2.0, r=1.0, T=T, steps=steps)


def test_bounds_match_a_brute_force_evaluation_of_their_definition():
    g = _scalar()
    K, Qd, dt = g.steps, g.q * g.dt, g.dt
    pop = Empirical(np.array([[0.3], [-1.2], [0.5]]))
    b = g.assumption_bounds(pop)
    s1 = s2 = s3 = 0.0
    for j in range(2):
        gains = riccati_gains(g.Ad[0], g.Bd[0], Qd, g.r * dt, g.M[0, j], K)
        tr = track(gains, np.zeros((K + 1, 1)), g.targets[[j]], Qd, g.M[0, j])
        phi, x = 1.0, 0.0
        m1, m2 = 1.0, 0.0
        for k in range(K):
            phi = gains.Acl[k, 0, 0] * phi
            x = g.Ad[0, 0, 0] * x + g.Bd[0, 0, 0] * (-gains.K[k, 0, 0] * x - tr.feedforward[k, 0, 0])
            m1, m2 = max(m1, abs(phi)), max(m2, abs(x))
        m3 = 0.0
        for s in range(K):
            for t in range(s + 1, K + 1):
                for tau in range(s + 1, K):
                    a = np.prod(gains.Acl[s + 1:t, 0, 0])
                    c = np.prod(gains.Acl[s + 1:tau, 0, 0])
                    m3 = max(m3, abs(a * gains.W[s, 0, 0] * c))
        s1, s2, s3 = s1 + m1, s2 + m2, s3 + m3
    assert np.isclose(b.k1, np.mean(np.abs(pop.X0)) * s1, rtol=1e-12)
    assert np.isclose(b.k2, s2, rtol=1e-10)
    assert np.isclose(b.k3, Qd * s3 / dt**2, rtol=1e-10)
    assert b.lhs == pytest.approx(np.sqrt(max(b.k1 + b.k2, b.k3)) * g.T)
    assert not b.measure_support and not b.mean_norm_is_bound


def test_bounds_hold_for_short_horizons_only():
    pop = Gaussian([0.1], [[0.25]])
    short, long = _scalar(T=0.2, steps=20).assumption_bounds(pop), _scalar(T=3.0).assumption_bounds(pop)
    assert short.holds and not long.holds and short.measure_support and short.mean_norm_is_bound
    assert "holds" in str(short)


def test_discrete_k3_and_gamma_converge_to_the_continuous_formulas():
    """k3 → q/r max ‖Ψ‖ (eq. bounds) and Γ_j(0) → the Riccati ODE (eq:abd-1init) as dt → 0."""
    g_fine = _scalar(steps=400)
    k3 = g_fine.assumption_bounds(Gaussian([0.0], [[1.0]])).k3
    cont = 0.0
    s = np.linspace(0.0, 1.0, 41)
    S, Tt, U = np.meshgrid(s, s, s, indexing="ij")
    keep = (S <= Tt) & (S <= U)
    for j in range(2):
        cg = g_fine.continuous(0, j)
        psi = cg.Psi(S[keep], Tt[keep], S[keep], U[keep])
        cont += g_fine.q / g_fine.r * np.max(np.abs(psi))
    assert abs(k3 - cont) <= 0.02 * cont, (k3, cont)
    errs = []
    for steps in (50, 200):
        g = _scalar(steps=steps)
        errs.append(abs(g.type_gains(0, 0).Gamma[0, 0, 0] - g.continuous(0, 0).gamma(0.0)[0, 0]))
    assert errs[1] < errs[0] / 3  # first order in dt


# ---------------------------------------------------------------------------------------------
# the worked example
# ---------------------------------------------------------------------------------------------
def test_worked_example_preferences_change_the_split():
    from equilibrium.presets_nonuniform import NONUNIFORM_PRESETS, nonuniform_preset, report

    p = nonuniform_preset("scalar_preferences")
    uniform = p.uniform_game().fixed_points(p.population())
    found = p.game().fixed_points(p.population())
    assert len(uniform) == len(found) == 1
    assert found[0].split[0] - uniform[0].split[0] > 0.1
    text = report(p, mc_agents=2_000)
    assert "preferences move the split" in text and "Assumption 'bounds'" in text
    assert set(NONUNIFORM_PRESETS) >= {"scalar_preferences", "paper_binary_preferences"}
    with pytest.raises(ValueError, match="unknown nonuniform preset"):
        nonuniform_preset("nope")
