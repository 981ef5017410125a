"""collective_choice_v0 with heterogeneous agents (paper section 5, equilibrium.NonuniformGame)."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

from envs import collective_choice_v0 as cc
from envs.collective_choice.env import proportional_types
from equilibrium import AgentType, Empirical, Game, Gaussian, NonuniformGame
from equilibrium.presets_nonuniform import nonuniform_preset

pytestmark = pytest.mark.filterwarnings("ignore:Agent's m.* observation space value is")


@pytest.fixture(scope="module")
def scalar():
    p = nonuniform_preset("scalar_preferences")
    game = p.game(steps=20)
    return p, game, game.fixed_points(p.population())


def _play(env, U):
    agents = list(env.possible_agents)
    total = np.zeros(len(agents))
    states = [np.array(env.states)]
    for k in range(U.shape[0]):
        _, rew, term, _, _ = env.step(dict(zip(agents, U[k], strict=True)))
        total += np.array([rew[a] for a in agents])
        states.append(np.array(env.states))
        assert all(term.values()) == (k == U.shape[0] - 1)
    return np.stack(states), total


def test_preset_by_name_and_defaults():
    env = cc.parallel_env(preset="scalar_preferences", n_agents=10)
    assert isinstance(env.game, NonuniformGame)
    # default: contiguous blocks in proportion to the weights (0.3, 0.7)
    np.testing.assert_array_equal(env.agent_types, [0, 0, 0, 1, 1, 1, 1, 1, 1, 1])
    obs, _ = env.reset(seed=0)
    assert env.observation_space("agent_0").shape == (1 + 1 + 2,)  # x, τ, one-hot of 2 types
    np.testing.assert_array_equal(obs["agent_0"][2:], [1, 0])
    np.testing.assert_array_equal(obs["agent_9"][2:], [0, 1])
    np.testing.assert_array_equal(cc.parallel_env(n_agents=3).agent_types, [0, 0, 0])  # one type


def test_proportional_types_counts():
    for w, N in (([0.3, 0.7], 10), ([0.2, 0.5, 0.3], 7), ([1.0], 4), ([0.5, 0.5], 1)):
        t = proportional_types(w, N)
        counts = np.bincount(t, minlength=len(w))
        assert t.shape == (N,) and counts.sum() == N
        assert np.all(np.abs(counts - np.asarray(w) * N) < 1)
        assert np.all(np.diff(t) >= 0)


def test_rollout_reproduced_empirical_with_types(scalar):
    p, game, _ = scalar
    rng = np.random.default_rng(3)
    N = 24
    X0 = p.population().sample(N, rng)
    at = rng.integers(0, 2, size=N)
    pop = Empirical(X0)
    eqs = game.fixed_points(pop, agent_types=at)
    for eq in eqs:
        env = cc.parallel_env(game=game, population=pop, agent_types=at, equilibrium=eq, dtype=np.float64,
                              observation="full")
        env.reset()
        X, U = eq.rollout(X0, agent_types=at)
        assert np.all(np.abs(U) <= env.action_bound)
        S, total = _play(env, U)
        np.testing.assert_allclose(S, X, rtol=0, atol=1e-12 * max(1.0, np.abs(X).max()))
        np.testing.assert_allclose(total, -game.cost(X, U, agent_types=at), rtol=1e-9)
    # the Empirical equilibrium's own agent types are used when none are given
    env = cc.parallel_env(game=game, population=pop, equilibrium=eqs[0])
    np.testing.assert_array_equal(env.agent_types, at)


@pytest.mark.parametrize("agent_types", [None, "sample"])
def test_rollout_reproduced_gaussian_with_types(scalar, agent_types):
    p, game, eqs = scalar
    N = 60
    for eq in eqs:
        env = cc.parallel_env(game=game, population=p.population(), n_agents=N, agent_types=agent_types,
                              equilibrium=eq, dtype=np.float64)
        env.reset(seed=5)
        at = np.array(env.agent_types)
        X, U = eq.rollout(np.array(env.states), agent_types=at)
        assert np.all(np.abs(U) <= env.action_bound)
        S, total = _play(env, U)
        np.testing.assert_allclose(S, X, rtol=0, atol=1e-12 * max(1.0, np.abs(X).max()))
        np.testing.assert_allclose(total, -game.cost(X, U, agent_types=at), rtol=1e-9)


def test_rollout_reproduced_two_dimensional_preset():
    p = nonuniform_preset("paper_binary_preferences")
    game = p.game(steps=25)
    eq = game.fixed_points(p.population())[0]
    env = cc.parallel_env(game=game, population=p.population(), n_agents=40, equilibrium=eq, dtype=np.float64,
                          observation="paper")
    env.reset(seed=1)
    at = np.array(env.agent_types)
    X, U = eq.rollout(np.array(env.states), agent_types=at)
    S, total = _play(env, U)
    np.testing.assert_allclose(S, X, rtol=0, atol=1e-12 * np.abs(X).max())
    np.testing.assert_allclose(total, -game.cost(X, U, agent_types=at), rtol=1e-9)


def test_sampled_types_redrawn_each_reset_and_seeded(scalar):
    p, game, _ = scalar
    env = cc.parallel_env(game=game, population=p.population(), n_agents=2000, agent_types="sample")
    obs, _ = env.reset(seed=0)
    t0 = np.array(env.agent_types)
    assert abs(np.mean(t0 == 0) - game.weights[0]) < 0.05
    np.testing.assert_array_equal(obs["agent_7"][2:], np.eye(2)[t0[7]])
    env.reset(seed=1)
    assert not np.array_equal(t0, env.agent_types)
    env.reset(seed=0)
    np.testing.assert_array_equal(t0, env.agent_types)
    fixed = cc.parallel_env(game=game, population=p.population(), n_agents=2000)
    fixed.reset(seed=0)
    t1 = np.array(fixed.agent_types)
    fixed.reset(seed=1)
    np.testing.assert_array_equal(t1, fixed.agent_types)


def test_single_type_nonuniform_game_equals_uniform_game():
    p = nonuniform_preset("paper_binary_preferences")
    A, B, tg = np.asarray(p.A), np.asarray(p.B), np.asarray(p.targets)
    uni = Game(A, B, tg, q=p.q, r=p.r, M=p.M, T=p.T, steps=15)
    non = NonuniformGame([AgentType(A=A, B=B, M=[p.M, p.M])], tg, q=p.q, r=p.r, T=p.T, steps=15)
    pop = p.population()
    e1 = cc.parallel_env(game=uni, population=pop, n_agents=30, dtype=np.float64, action_bound=100.0)
    e2 = cc.parallel_env(game=non, population=pop, n_agents=30, dtype=np.float64, action_bound=100.0)
    assert e2.observation_space("agent_0").shape == e1.observation_space("agent_0").shape  # no one-hot for 1 type
    e1.reset(seed=4)
    e2.reset(seed=4)
    rng = np.random.default_rng(0)
    while e1.agents:
        acts = dict(zip(e1.agents, rng.normal(scale=20, size=(30, 2)), strict=True))
        _, r1, *_ = e1.step(acts)
        _, r2, *_ = e2.step(acts)
        np.testing.assert_allclose(e2.states, e1.states, rtol=1e-13, atol=1e-12)
        np.testing.assert_allclose([r2[a] for a in r1], list(r1.values()), rtol=1e-12, atol=1e-12)


def test_terminal_cost_uses_the_agents_own_weights(scalar):
    _, game, _ = scalar
    N = 6
    at = np.array([0, 1, 0, 1, 0, 1])
    X0 = np.linspace(-0.5, 0.5, N)[:, None]
    env = cc.parallel_env(game=game, population=Empirical(X0), agent_types=at, dtype=np.float64)
    env.reset()
    while env.agents:
        _, _, _, _, info = env.step({a: np.zeros(1) for a in env.agents})
    XK = np.array(env.states)[:, 0]
    for i in range(N):
        expect = min(game.M[at[i], j] / 2 * (XK[i] - game.targets[j, 0]) ** 2 for j in range(game.l))
        assert info[f"agent_{i}"]["terminal_cost"] == pytest.approx(expect, rel=1e-12)
        nearest = int(np.argmin([game.M[at[i], j] * (XK[i] - game.targets[j, 0]) ** 2 for j in range(game.l)]))
        assert info[f"agent_{i}"]["target"] == nearest


def test_equilibrium_controls_within_bounds_for_fresh_samples(scalar):
    p, game, eqs = scalar
    env = cc.parallel_env(game=game, population=p.population(), n_agents=300, agent_types="sample")
    worst = 0.0
    for seed in range(4):
        env.reset(seed=seed)
        for eq in eqs:
            _, U = eq.rollout(np.array(env.states), agent_types=np.array(env.agent_types))
            worst = max(worst, float(np.max(np.abs(U) / env.action_bound)))
    assert 0.1 < worst <= 1.0


def test_pettingzoo_tests_nonuniform(scalar):
    p, game, _ = scalar
    kw = dict(game=game, population=p.population())
    parallel_api_test(cc.parallel_env(n_agents=120, agent_types="sample", observation="mean", **kw), num_cycles=100)
    parallel_seed_test(lambda: cc.parallel_env(n_agents=10, agent_types="sample", **kw))
    api_test(cc.env(n_agents=8, observation="full", **kw), num_cycles=100)


@pytest.mark.parametrize("kwargs, exc, match", [
    (dict(agent_types="random"), ValueError, "'sample'"),
    (dict(agent_types=np.zeros(3, int)), ValueError, r"shape \(5,\)"),
    (dict(agent_types=np.full(5, 2)), ValueError, "agent_types must be in 0..1"),
])
def test_agent_type_errors(scalar, kwargs, exc, match):
    p, game, _ = scalar
    with pytest.raises(exc, match=match):
        cc.parallel_env(game=game, population=p.population(), n_agents=5, **kwargs)


def test_empirical_population_needs_types(scalar):
    _, game, _ = scalar
    pop = Empirical(np.zeros((4, 1)))
    with pytest.raises(ValueError, match=r"agent_types .* required"):
        cc.parallel_env(game=game, population=pop)
    with pytest.raises(ValueError, match="'sample'"):
        cc.parallel_env(game=game, population=pop, agent_types="sample")


def test_equilibrium_of_the_uniform_game_rejected(scalar):
    p, game, _ = scalar
    uni = p.uniform_game(steps=20)
    eq = uni.fixed_points(Gaussian(p.population().mean, p.population().cov))[0]
    with pytest.raises(ValueError, match="different game"):
        cc.parallel_env(game=game, population=p.population(), n_agents=4, equilibrium=eq)
