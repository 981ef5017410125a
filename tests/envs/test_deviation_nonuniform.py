"""The single-deviator env (envs.deviation) on the nonuniform game of section 5.

Independent references: ``NonuniformGame.cost`` of joint trajectories assembled here (the others'
per-type equilibrium rollout with the deviator's column replaced by what was played through the
env), per-type rollouts of many sampled agents for the action bound, and the ε oracle (itself
checked against brute-force least squares in tests/equilibrium/test_exploitability_nonuniform.py).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from stable_baselines3.common.env_checker import check_env

from envs.deviation import CollectiveChoiceDeviationEnv
from equilibrium import AgentType, Empirical, NonuniformGame
from equilibrium.presets import preset
from equilibrium.presets_nonuniform import nonuniform_preset


def play(env, policy):
    """One episode from the current reset: (summed reward, final info, X_dev (K+1, n), U_dev (K, m))."""
    K = env.game.steps
    xs, us = [env.state], []
    total, info = 0.0, None
    for k in range(K):
        a = policy(env)
        us.append(np.clip(np.asarray(a, dtype=np.float64), -1, 1) * env.action_scale)
        _, r, terminated, truncated, info = env.step(a)
        total += r
        xs.append(env.state)
        assert terminated == (k == K - 1) and not truncated
    return total, info, np.array(xs), np.array(us).reshape(K, env.game.m)


def joint_cost(env, Xd, Ud):
    """J_d from NonuniformGame.cost with the others' per-type equilibrium trajectories and column d replaced."""
    game, d, types = env.game, env.deviator, env.episode_types
    X, U = env.equilibrium.rollout(env._episode["X"][0], agent_types=types)
    X2, U2 = X.copy(), U.copy()
    X2[:, d], U2[:, d] = Xd, Ud
    return game.cost(X2, U2, agent_types=types)[d]


def two_type_game(steps=25):
    """Two types with different dynamics and terminal weights (one quadric, one half-space type)."""
    types = [AgentType(A=[[0.0, 1.0], [0.0, 0.0]], B=[[0.0], [1.0]], M=[2.0, 20.0], weight=0.4),
             AgentType(A=[[-0.5, 0.0], [1.0, 0.0]], B=[[1.0], [0.0]], M=10.0, weight=0.6)]
    return NonuniformGame(types, [[-1.5, 0.0], [1.5, 0.5]], q=1.5, r=1.0, T=1.0, steps=steps)


@pytest.mark.parametrize("initial_states", ["resample", "fixed"])
def test_check_env_nonuniform_preset(initial_states):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = CollectiveChoiceDeviationEnv(n_agents=12, preset="scalar_preferences", initial_states=initial_states,
                                           observation="full")
        check_env(env, warn=True)
        obs, info = env.reset(seed=3)
        assert env.observation_space.contains(obs) and info["deviator_type"] in (0, 1)


@pytest.mark.parametrize("initial_states", ["resample", "fixed"])
def test_equilibrium_and_best_response_replay_per_type(initial_states):
    """For deviators of each type: equilibrium play realizes equilibrium_cost, the oracle's controls
    realize best_response_cost, and both equal NonuniformGame.cost of the joint trajectory."""
    game = two_type_game()
    pop = nonuniform_preset("three_targets_preferences").population()   # N((0.2, 0.5), I)
    seen = set()
    for theta in (0, 1):
        env = CollectiveChoiceDeviationEnv(n_agents=9, game=game, population=pop, initial_states=initial_states,
                                           deviator_type=theta, observation="mean")
        for seed in range(2):
            _, info0 = env.reset(seed=seed)
            assert info0["deviator_type"] == theta == env.episode_types[env.deviator] == env.deviator_type
            seen.add(theta)
            total, info, Xd, Ud = play(env, lambda e: e.equilibrium_action())
            scale = max(1.0, info["equilibrium_cost"])
            assert info["deviator_cost"] == pytest.approx(info["equilibrium_cost"], rel=1e-9, abs=1e-12)
            assert -total == pytest.approx(info["deviator_cost"], rel=1e-12)
            assert joint_cost(env, Xd, Ud) == pytest.approx(info["deviator_cost"], rel=1e-10)
            br = env.best_response_actions()
            env.reset(seed=seed)
            it = iter(br)
            _, info, Xd, Ud = play(env, lambda e, it=it: next(it))
            assert np.all(np.abs(br) <= 1.0)   # inside the default action box: replayed exactly
            assert info["deviator_cost"] == pytest.approx(info["best_response_cost"], rel=1e-9, abs=1e-12)
            assert joint_cost(env, Xd, Ud) == pytest.approx(info["deviator_cost"], rel=1e-10)
            assert info["exact_gain"] >= -1e-9 * scale
            assert info["exact_gain"] == pytest.approx(info["equilibrium_cost"] - info["best_response_cost"],
                                                       abs=1e-9 * scale)
    assert seen == {0, 1}


def test_resampled_types_follow_the_seed_and_the_weights():
    env = CollectiveChoiceDeviationEnv(n_agents=400, preset="scalar_preferences")
    env.reset(seed=5)
    a = env.episode_types.copy()
    env.reset(seed=5)
    np.testing.assert_array_equal(env.episode_types, a)
    env.reset(seed=6)
    assert not np.array_equal(env.episode_types, a)
    # weights (0.3, 0.7): 400 draws, 5 binomial standard deviations
    assert abs(np.mean(a == 0) - 0.3) <= 5 * np.sqrt(0.3 * 0.7 / 400)
    _, info = env.reset(seed=7, options={"agent_types": np.ones(400, dtype=int), "deviator": 3})
    assert info["deviator_type"] == 1 and np.all(env.episode_types == 1)


def test_empirical_population_types_from_the_equilibrium():
    """Section 3 with types: an Empirical equilibrium carries the agents' types; the env uses them and
    reproduces the oracle's costs for every agent."""
    game = two_type_game(steps=20)
    rng = np.random.default_rng(4)
    X0 = rng.normal(size=(8, 2))
    types = np.array([0, 1, 1, 0, 1, 0, 1, 1])
    eq = game.fixed_points(Empirical(X0), agent_types=types)[0]
    env = CollectiveChoiceDeviationEnv(equilibrium=eq)
    assert env.initial_states == "fixed"
    np.testing.assert_array_equal(env.agent_types, types)
    for d in range(8):
        _, info0 = env.reset(options={"deviator": d})
        assert info0["deviator_type"] == types[d]
        _, info, Xd, Ud = play(env, lambda e: e.equilibrium_action())
        assert info["deviator_cost"] == pytest.approx(info["equilibrium_cost"], rel=1e-9)
        assert joint_cost(env, Xd, Ud) == pytest.approx(info["deviator_cost"], rel=1e-10)
    # a fixed type restricts the random deviator
    env = CollectiveChoiceDeviationEnv(equilibrium=eq, deviator_type=0)
    for seed in range(6):
        env.reset(seed=seed)
        assert types[env.deviator] == 0


def test_default_action_scale_covers_the_equilibrium_controls():
    """Sampled agents of every type heading to every target stay inside the default action box."""
    game = two_type_game()
    pop = nonuniform_preset("three_targets_preferences").population()
    env = CollectiveChoiceDeviationEnv(n_agents=10, game=game, population=pop)
    eq = env.equilibrium
    X0 = pop.sample(4000, np.random.default_rng(9))
    worst = np.zeros(game.m)
    for theta in range(game.n_types):
        for j in range(game.l):
            _, U = eq.rollout(X0, choice=np.full(len(X0), j), agent_types=np.full(len(X0), theta))
            worst = np.maximum(worst, np.abs(U).max(axis=(0, 1)))
    assert np.all(worst <= env.action_scale / 1.5)
    assert np.all(env.action_scale / 1.5 <= 3.0 * worst)   # and not absurdly loose


def test_validation_nonuniform():
    p = preset("scalar_binary")
    with pytest.raises(ValueError, match="a uniform Game has the single type 0"):
        CollectiveChoiceDeviationEnv(n_agents=5, game=p.game(steps=10), population=p.population(),
                                     agent_types=np.ones(5, dtype=int))
    game = two_type_game(steps=10)
    X0 = np.random.default_rng(0).normal(size=(5, 2))
    with pytest.raises(ValueError, match=r"agent_types \(N,\) is required"):
        CollectiveChoiceDeviationEnv(game=game, population=Empirical(X0))
    with pytest.raises(ValueError, match="not deviator_type"):
        CollectiveChoiceDeviationEnv(game=game, population=Empirical(X0), agent_types=[0, 1, 1, 0, 1],
                                     deviator=1, deviator_type=0)
    with pytest.raises(ValueError, match="type index"):
        CollectiveChoiceDeviationEnv(game=game, population=Empirical(X0), agent_types=[0, 1, 1, 0, 1],
                                     deviator_type=2)
    env = CollectiveChoiceDeviationEnv(n_agents=5, game=game,
                                       population=nonuniform_preset("three_targets_preferences").population())
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"types": [0] * 5})
    with pytest.raises(ValueError, match=r"agent_types must have shape \(5,\)"):
        env.reset(options={"agent_types": [0, 1]})


def test_others_policy_with_agent_types():
    """``others`` with rollout(game, X0, agent_types=...): here the equilibrium laws again (through a
    wrapper), so every exact cost equals the one without ``others``."""
    game = two_type_game(steps=15)
    pop = nonuniform_preset("three_targets_preferences").population()
    env = CollectiveChoiceDeviationEnv(n_agents=6, game=game, population=pop)

    class Others:
        calls = 0

        def rollout(self, X0, *, agent_types=None):
            Others.calls += 1
            assert agent_types.shape == (6,)
            return env.equilibrium.rollout(X0, agent_types=agent_types)

    env2 = CollectiveChoiceDeviationEnv(n_agents=6, game=game, population=pop, equilibrium=env.equilibrium,
                                        others=Others())
    for seed in range(3):
        _, a = env.reset(seed=seed)
        _, b = env2.reset(seed=seed)
        np.testing.assert_array_equal(env.episode_types, env2.episode_types)
        for key in ("deviator", "deviator_type", "equilibrium_cost", "best_response_cost", "exact_gain"):
            assert a[key] == pytest.approx(b[key], rel=1e-12), key
        # with others, equilibrium_action replays the deviator's column of their rollout
        _, info, _, _ = play(env2, lambda e: e.equilibrium_action())
        assert info["deviator_cost"] == pytest.approx(b["equilibrium_cost"], rel=1e-9)
    assert Others.calls == 3
