"""collective_choice_v0 against the equilibrium module and brute force: rollouts, costs, bounds, the core."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
from scipy.linalg import expm

from envs import collective_choice_v0 as cc
from envs.collective_choice import CollectiveChoiceCore, TypeTable, control_maps
from equilibrium import Empirical
from equilibrium.presets import preset


def play(env, U, seed=None, X0=None):
    """Play the controls U (K, N, m) through the env; return states (K+1, N, n) from obs, summed rewards (N,)."""
    options = None if X0 is None else {"X0": X0}
    obs, _ = env.reset(seed=seed, options=options)
    n = env.game.n
    agents = list(env.possible_agents)
    states = [np.stack([obs[a][:n] for a in agents])]
    total = np.zeros(len(agents))
    for k in range(U.shape[0]):
        obs, rew, term, trunc, _ = env.step(dict(zip(agents, U[k], strict=True)))
        states.append(np.stack([obs[a][:n] for a in agents]))
        total += np.array([rew[a] for a in agents])
        assert all(term.values()) == (k == U.shape[0] - 1) and not any(trunc.values())
    return np.stack(states), total


def _check_rollout(env, eq, seed):
    env.reset(seed=seed)
    X0 = np.array(env.states)
    X, U = eq.rollout(X0)
    assert np.all(np.abs(U) <= env.action_bound)  # clipping (on by default) is a no-op on equilibrium play
    S, total = play(env, U, seed=seed)
    np.testing.assert_allclose(S, X, rtol=0, atol=1e-12 * max(1.0, np.abs(X).max()))
    J = env.game.cost(X, U)
    np.testing.assert_allclose(total, -J, rtol=1e-9, atol=0)
    return X0


@pytest.mark.parametrize("name, N", [("paper_binary", 200), ("paper_three_targets", 150), ("scalar_binary", 50)])
def test_rollout_reproduced_gaussian_population(name, N):
    p = preset(name)
    game, pop = p.game(), p.population()
    for eq in game.fixed_points(pop):
        env = cc.parallel_env(game=game, population=pop, n_agents=N, dtype=np.float64, equilibrium=eq,
                              observation="full")
        X0 = _check_rollout(env, eq, seed=11)
        # the env drew a fresh sample of the population, not the mean or a fixed set
        assert np.std(X0[:, 0]) > 0.5 * np.sqrt(pop.cov[0, 0])


@pytest.mark.parametrize("name, N", [("paper_binary", 120), ("paper_three_targets", 45)])
def test_rollout_reproduced_empirical_population(name, N):
    p = preset(name)
    game = p.game()
    X0 = p.population().sample(N, np.random.default_rng(4))
    pop = Empirical(X0)
    eqs = game.fixed_points(pop)
    assert len(eqs) >= 1
    for eq in eqs:
        env = cc.parallel_env(game=game, population=pop, dtype=np.float64, equilibrium=eq, observation="paper")
        X0b = _check_rollout(env, eq, seed=None)
        np.testing.assert_array_equal(X0b, X0)


def test_rollout_through_aec_env_and_float32_observations():
    p = preset("paper_binary")
    game = p.game(steps=20)
    eq = game.fixed_points(p.population())[0]
    env = cc.env(game=game, population=p.population(), n_agents=6, equilibrium=eq)
    env.reset(seed=0)
    X0 = np.array(env.unwrapped.states)
    X, U = eq.rollout(X0)
    total = dict.fromkeys(env.possible_agents, 0.0)
    k = 0
    for agent in env.agent_iter():
        _, reward, term, trunc, _ = env.last()
        total[agent] += reward
        if term or trunc:
            env.step(None)
            continue
        i = env.possible_agents.index(agent)
        env.step(U[k, i])  # float64 actions are used at full precision by the float32 env
        if i == len(env.possible_agents) - 1:
            k += 1
            np.testing.assert_allclose(env.unwrapped.states, X[k], rtol=0, atol=1e-12 * np.abs(X).max())
            obs = env.observe("agent_0")
            assert obs.dtype == np.float32
            np.testing.assert_allclose(obs[:2], X[k, 0], rtol=1e-6, atol=1e-5)
    assert k == game.steps
    np.testing.assert_allclose([total[a] for a in env.possible_agents], -game.cost(X, U), rtol=1e-9)


def test_equilibrium_actions_helper_matches_rollout():
    p = preset("paper_three_targets")
    game = p.game(steps=30)
    eq = game.fixed_points(p.population())[0]
    env = cc.parallel_env(game=game, population=p.population(), n_agents=25, equilibrium=eq, dtype=np.float64)
    env.reset(seed=9)
    X, U = eq.rollout(np.array(env.states))
    while env.agents:
        k = env.core.k
        np.testing.assert_allclose(env.equilibrium_controls(), U[k], rtol=0, atol=1e-11)
        env.step(env.equilibrium_actions())
    np.testing.assert_allclose(env.states, X[-1], rtol=0, atol=1e-10)


def test_record_option_keeps_history():
    env = cc.parallel_env(n_agents=5, record=True, dtype=np.float64, **dict(
        game=preset("scalar_binary").game(steps=6), population=preset("scalar_binary").population()))
    env.reset(seed=1)
    rng = np.random.default_rng(2)
    Us, Xs = [], [np.array(env.states)]
    while env.agents:
        U = rng.normal(size=(5, 1))
        env.step(dict(zip(env.agents, U, strict=True)))
        Us.append(U)
        Xs.append(np.array(env.states))
    Xh, Uh = env.core.history
    np.testing.assert_array_equal(Xh, np.stack(Xs))
    np.testing.assert_array_equal(Uh, np.stack(Us))
    with pytest.raises(RuntimeError, match="record=True"):
        _ = cc.parallel_env(n_agents=2).core.history


def test_single_agent_game():
    env = cc.parallel_env(n_agents=1, observation="full", dtype=np.float64)
    obs, _ = env.reset(seed=0)
    x0 = np.array(env.states[0])
    np.testing.assert_array_equal(obs["agent_0"][3:5], x0)  # x̄_0 = own state
    np.testing.assert_array_equal(obs["agent_0"][5:7], x0)  # no others: z = own initial state
    _, rew, *_ = env.step({"agent_0": np.zeros(2)})
    assert rew["agent_0"] == 0.0  # alone: no social cost, zero control


# ---------------------------------------------------------------------- action bounds
@pytest.mark.parametrize("name", ["paper_binary", "paper_binary_outside", "paper_three_targets", "scalar_binary"])
def test_equilibrium_controls_within_action_bounds(name):
    p = preset(name)
    game, pop = p.game(), p.population()
    N = 400
    env = cc.parallel_env(game=game, population=pop, n_agents=N)
    bound = env.action_bound
    eqs = list(game.fixed_points(pop))
    worst = 0.0
    for seed in range(3):
        X0 = pop.sample(N, np.random.default_rng(100 + seed))
        sample_eqs = eqs + (list(game.fixed_points(Empirical(X0))) if game.l == 2 else [])
        for eq in sample_eqs:
            _, U = eq.rollout(X0)
            worst = max(worst, float(np.max(np.abs(U) / bound)))
    assert worst <= 1.0
    # not absurdly loose: the bound covers every split λ (not only this game's equilibria) with margin 1.5
    assert worst > 0.1


def test_control_maps_reproduce_rollout_controls():
    for name in ("paper_binary", "paper_three_targets"):
        p = preset(name)
        game, pop = p.game(), p.population()
        G, H, P, Q = control_maps(game)
        X0 = pop.sample(30, np.random.default_rng(0))
        for eq in game.fixed_points(pop):
            _, U = eq.rollout(X0)
            pj = game.targets[eq.choice(X0)]
            Um = (np.einsum("kcn,in->kic", G, X0) + (H @ eq.xbar0)[:, None, :]
                  + (P @ (eq.split @ game.targets))[:, None, :] + np.einsum("kcn,in->kic", Q, pj))
            np.testing.assert_allclose(Um, U, rtol=0, atol=1e-10 * np.abs(U).max())


def test_empirical_bound_is_attained_up_to_margin():
    """For Empirical populations the bound is exact over all splits: some equilibrium-like play reaches
    bound / 1.5 when the split sits at a vertex (everyone anticipating all agents at one target)."""
    p = preset("paper_binary")
    game = p.game()
    X0 = p.population().sample(50, np.random.default_rng(3))
    env = cc.parallel_env(game=game, population=Empirical(X0))
    G, H, P, Q = control_maps(game)
    best = np.zeros(game.m)
    for a in range(game.l):
        for b in range(game.l):
            U = (np.einsum("kcn,in->kic", G, X0) + (H @ X0.mean(0))[:, None, :]
                 + (P @ game.targets[a])[:, None, :] + (Q @ game.targets[b])[:, None, :])
            best = np.maximum(best, np.abs(U).max(axis=(0, 1)))
    np.testing.assert_allclose(env.action_bound, 1.5 * best, rtol=1e-6)


# ---------------------------------------------------------------------- vectorized core
def _zoh(A, B, dt):
    n, m = B.shape
    blk = np.zeros((n + m, n + m))
    blk[:n, :n], blk[:n, n:] = A, B
    E = expm(blk * dt)
    return E[:n, :n], E[:n, n:]


def test_core_heterogeneous_types_against_per_agent_loop():
    game = preset("paper_binary").game(steps=8)
    rng = np.random.default_rng(0)
    As = [np.array([[0.0, 1.0], [-1.0, -0.2]]), np.eye(2)]
    Bs = [np.array([[0.0, 0.5], [1.0, 0.0]]), np.array([[1.0, 0.0], [0.3, 1.0]])]
    Ms = np.array([[10.0, 50.0], [50.0, 20.0]])
    Ads, Bds = zip(*(_zoh(A, B, game.dt) for A, B in zip(As, Bs, strict=True)), strict=True)
    types = TypeTable(Ad=np.stack(Ads), Bd=np.stack(Bds), M=Ms)
    N = 9
    tau = rng.integers(0, 2, size=N)
    core = CollectiveChoiceCore(game, N, types=types, agent_types=tau)
    X0 = rng.normal(scale=5, size=(N, 2))
    core.reset(X0)
    X = X0.copy()
    total = np.zeros(N)
    for k in range(game.steps):
        U = rng.normal(scale=3, size=(N, 2))
        out = core.step(U)
        xbar = X.mean(axis=0)
        Xn = np.empty_like(X)
        for i in range(N):  # brute force, one agent at a time
            t = tau[i]
            total[i] -= game.dt * (game.q / 2 * np.sum((X[i] - xbar) ** 2) + game.r / 2 * np.sum(U[i] ** 2))
            Xn[i] = Ads[t] @ X[i] + Bds[t] @ U[i]
        X = Xn
        np.testing.assert_allclose(out.X, X, rtol=1e-13, atol=1e-12)
        assert out.done == (k == game.steps - 1)
        if out.done:
            for i in range(N):
                total[i] -= min(Ms[tau[i], j] / 2 * np.sum((X[i] - p) ** 2) for j, p in enumerate(game.targets))
        np.testing.assert_allclose(core.mean, X.mean(axis=0), rtol=1e-13, atol=1e-13)
        if k == 0:
            acc = out.rewards.copy()
        else:
            acc += out.rewards
    np.testing.assert_allclose(acc, total, rtol=1e-12)
    nearest = [int(np.argmin([Ms[tau[i], j] * np.sum((X[i] - p) ** 2) for j, p in enumerate(game.targets)]))
               for i in range(N)]
    assert core.nearest_target(X).tolist() == nearest


def test_core_uniform_matches_game_step_and_cost():
    p = preset("paper_three_targets")
    game = p.game(steps=12)
    N = 64
    rng = np.random.default_rng(1)
    X0 = p.population().sample(N, rng)
    U = rng.normal(scale=4, size=(game.steps, N, 1))
    core = CollectiveChoiceCore(game, N, record=True)
    core.reset(X0)
    acc = np.zeros(N)
    for k in range(game.steps):
        acc += core.step(U[k]).rewards
    X = np.empty((game.steps + 1, N, 2))
    X[0] = X0
    for k in range(game.steps):
        X[k + 1] = game.step(X[k], U[k])
    np.testing.assert_array_equal(core.history[0], X)  # same arithmetic: bit for bit
    np.testing.assert_allclose(acc, -game.cost(X, U), rtol=1e-12)
    parts = game.cost_parts(X, U)
    np.testing.assert_allclose(core.terminal_cost(X[-1]), parts["terminal"], rtol=1e-12)


def test_core_memory_is_linear_in_n():
    game = preset("paper_binary").game(steps=3)
    N = 200_000
    rng = np.random.default_rng(0)
    X0 = rng.normal(size=(N, 2))
    U = rng.normal(size=(N, 2))
    core = CollectiveChoiceCore(game, N)
    tracemalloc.start()
    core.reset(X0)
    for _ in range(3):
        core.step(U)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    # O(N (n + m + l)) with a small constant: far below any (N, N) array (3.2e11 bytes here)
    assert peak < 4 * 8 * N * (game.n + game.m + game.l)  # measured: about 2 N (n + m + l) doubles


def test_core_errors():
    game = preset("paper_binary").game(steps=2)
    core = CollectiveChoiceCore(game, 3)
    with pytest.raises(RuntimeError, match="reset"):
        core.step(np.zeros((3, 2)))
    with pytest.raises(RuntimeError, match="reset"):
        _ = core.X
    with pytest.raises(ValueError, match="X0 must have shape"):
        core.reset(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="finite"):
        core.reset(np.full((3, 2), np.nan))
    core.reset(np.zeros((3, 2)))
    with pytest.raises(ValueError, match=r"U must have shape \(3, 2\)"):
        core.step(np.zeros((3, 1)))
    with pytest.raises(ValueError, match=r"agents \[1\]"):
        core.step(np.array([[0.0, 0.0], [np.nan, 0.0], [0.0, 0.0]]))
    core.step(np.zeros((3, 2)))
    assert not core.done
    assert core.step(np.zeros((3, 2))).done
    with pytest.raises(RuntimeError, match="ended"):
        core.step(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="n_agents"):
        CollectiveChoiceCore(game, 0)
    two = TypeTable(Ad=np.stack([game.Ad] * 2), Bd=np.stack([game.Bd] * 2), M=np.ones((2, 2)))
    with pytest.raises(ValueError, match=r"agent_types .* required"):
        CollectiveChoiceCore(game, 3, types=two)
    with pytest.raises(ValueError, match="lie in 0"):
        CollectiveChoiceCore(game, 3, types=two, agent_types=np.array([0, 1, 2]))
    with pytest.raises(ValueError, match="integer array of shape"):
        CollectiveChoiceCore(game, 3, types=two, agent_types=np.array([0.0, 1.0, 0.0]))
    with pytest.raises(ValueError, match="M must be > 0"):
        TypeTable(Ad=game.Ad[None], Bd=game.Bd[None], M=np.array([[1.0, 0.0]]))
    with pytest.raises(ValueError, match="Bd must have shape"):
        TypeTable(Ad=game.Ad[None], Bd=np.zeros((1, 3, 2)), M=np.ones((1, 2)))
    with pytest.raises(ValueError, match="types must have"):
        CollectiveChoiceCore(game, 3, types=TypeTable(Ad=game.Ad[None], Bd=game.Bd[None], M=np.ones((1, 3))))
