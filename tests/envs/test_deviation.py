"""Tests of the single-deviator environment (envs.deviation).

Independent references: ``Game.cost`` of joint trajectories assembled here (the others'
equilibrium rollout with the deviator's column replaced by what was played through the env), and
the ε oracle (itself checked against brute-force least squares in tests/equilibrium).
"""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.env_checker import check_env

from envs.deviation import ENV_ID, MODES, CollectiveChoiceDeviationEnv
from equilibrium import Empirical, Game, Gaussian
from equilibrium.presets import preset
from tests.envs.open_loop_others import OpenLoopOthers


def play(env, actions=None, policy=None):
    """Play one episode from the current reset; returns (summed reward, final info, X_dev, U_dev)."""
    base = env.unwrapped
    K, m = base.game.steps, base.game.m
    xs, us = [base.state], []
    total, info = 0.0, None
    for k in range(K):
        a = actions[k] if actions is not None else policy(base)
        us.append(np.clip(np.asarray(a, dtype=np.float64), -1, 1) * base.action_scale)
        _, r, terminated, truncated, info = env.step(a)
        total += r
        xs.append(base.state)
        assert not truncated
        assert terminated == (k == K - 1)
    return total, info, np.array(xs), np.array(us).reshape(K, m)


def joint_cost(game, X, U, d, Xd, Ud):
    """The deviator's J_d (Game.cost) with the others' trajectories fixed and column d replaced."""
    X2, U2 = X.copy(), U.copy()
    X2[:, d], U2[:, d] = Xd, Ud
    return game.cost(X2, U2)[d]


# ---------------------------------------------------------------------------- check_env
@pytest.mark.parametrize("observation", MODES)
@pytest.mark.parametrize("initial_states", ["resample", "fixed"])
def test_check_env_without_warnings(observation, initial_states):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = CollectiveChoiceDeviationEnv(n_agents=20, preset="paper_binary", initial_states=initial_states,
                                           observation=observation)
        check_env(env, warn=True)
        obs, _ = env.reset(seed=3)
        assert env.observation_space.contains(obs)


def test_gym_make_registered():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make(ENV_ID, n_agents=10, preset="scalar_binary")
        obs, info = env.reset(seed=0)
        assert obs.shape == (2,) and 0 <= info["deviator"] < 10
        check_env(env.unwrapped)


# ---------------------------------------------------------------------------- exact costs
@pytest.mark.parametrize("name", ["paper_binary", "paper_three_targets", "scalar_binary"])
def test_equilibrium_and_best_response_replay(name):
    """Equilibrium play realizes equilibrium_cost (1e-9); the oracle's controls realize best_response_cost."""
    p = preset(name)
    game = p.game(steps=40)
    env = CollectiveChoiceDeviationEnv(n_agents=25, game=game, population=p.population())
    for seed in range(3):
        _, info0 = env.reset(seed=seed)
        total, info, _, _ = play(env, policy=lambda b: b.equilibrium_action())
        assert info["deviator_cost"] == pytest.approx(info["equilibrium_cost"], rel=1e-9)
        assert -total == pytest.approx(info["deviator_cost"], rel=1e-12)
        assert abs(info["gain"]) <= 1e-9 * info["equilibrium_cost"]
        assert info0["equilibrium_cost"] == info["equilibrium_cost"]
        env.reset(seed=seed)
        A = env.best_response_actions()
        assert np.abs(A).max() <= 1.0
        _, info, _, _ = play(env, actions=A)
        assert info["deviator_cost"] == pytest.approx(info["best_response_cost"], rel=1e-8)
        # exact_gain = J_eq − J_br is a difference of costs ~1e3: the tolerance scales with the costs
        cost = max(abs(info["equilibrium_cost"]), abs(info["best_response_cost"]))
        assert info["exact_gain"] == pytest.approx(info["equilibrium_cost"] - info["best_response_cost"],
                                                   rel=1e-6, abs=1e-10 * cost)
        assert info["exact_gain"] >= 0
        assert info["recovery"] == pytest.approx(1.0, abs=1e-4 + 1e-10 * cost / max(info["exact_gain"], 1e-300))


def test_costs_against_joint_game_cost():
    """equilibrium_cost and any played cost agree with Game.cost on the assembled joint trajectory."""
    p = preset("paper_binary")
    game, pop = p.game(steps=30), p.population()
    env = CollectiveChoiceDeviationEnv(n_agents=12, game=game, population=pop)
    eq = env.equilibrium
    X0 = pop.sample(12, np.random.default_rng(5))
    X, U = eq.rollout(X0)
    J = game.cost(X, U)
    rng = np.random.default_rng(9)
    for d in (0, 7, 11):
        _, info0 = env.reset(seed=1, options={"X0": X0, "deviator": d})
        assert env.unwrapped.deviator == d
        assert info0["equilibrium_cost"] == pytest.approx(J[d], rel=1e-12)
        acts = rng.uniform(-1.2, 1.2, size=(game.steps, game.m))  # partly out of range: clipped
        total, info, Xd, Ud = play(env, actions=acts)
        ref = joint_cost(game, X, U, d, Xd, Ud)
        assert -total == pytest.approx(ref, rel=1e-10)
        assert info["deviator_cost"] == pytest.approx(ref, rel=1e-10)
        assert info["gain"] == pytest.approx(J[d] - ref, rel=1e-8, abs=1e-10 * max(abs(J[d]), abs(ref)))
        assert info["deviator_cost"] >= info["best_response_cost"] - 1e-9 * ref


def test_fixed_initial_states_section3():
    """Fixed X0: the equilibrium is recomputed from Empirical(X0); deviators redrawn per episode."""
    p = preset("paper_binary")
    game = p.game(steps=30)
    X0 = p.population().sample(15, np.random.default_rng(2))
    env = CollectiveChoiceDeviationEnv(game=game, population=Empirical(X0))
    assert env.initial_states == "fixed" and env.n_agents == 15
    ref = game.fixed_points(Empirical(X0))[0]
    np.testing.assert_array_equal(env.equilibrium.counts, ref.counts)
    X, U = ref.rollout(X0)
    J = game.cost(X, U)
    devs = set()
    for seed in range(12):
        obs, info = env.reset(seed=seed)
        d = info["deviator"]
        devs.add(d)
        np.testing.assert_allclose(obs[:2], X0[d].astype(np.float32))
        assert info["equilibrium_cost"] == pytest.approx(J[d], rel=1e-12)
    assert len(devs) > 3
    # the same with a Gaussian population drawn once, and a fixed deviator
    env2 = CollectiveChoiceDeviationEnv(n_agents=15, game=game, population=p.population(),
                                        initial_states="fixed", x0_seed=4, deviator=3)
    X0b = p.population().sample(15, np.random.default_rng(4))
    for seed in (0, 1):
        obs, info = env2.reset(seed=seed)
        assert info["deviator"] == 3
        np.testing.assert_allclose(obs[:2], X0b[3].astype(np.float32))
    with pytest.raises(ValueError, match="X0"):
        env2.reset(options={"X0": X0b})


def test_resample_seeding_and_draws():
    env = CollectiveChoiceDeviationEnv(n_agents=30, preset="paper_binary", observation="mean")
    a, ia = env.reset(seed=7)
    b, ib = env.reset(seed=7)
    np.testing.assert_array_equal(a, b)
    assert ia == ib
    c, _ = env.reset()
    assert not np.array_equal(a, c)


def test_observation_modes_content():
    p = preset("paper_three_targets")
    game, pop = p.game(steps=20), p.population()
    N, n, l = 9, game.n, game.l
    X0 = pop.sample(N, np.random.default_rng(1))
    envs_ = {mode: CollectiveChoiceDeviationEnv(n_agents=N, game=game, population=pop, observation=mode,
                                                dtype=np.float64) for mode in MODES}
    eq = envs_["full"].equilibrium
    X, _ = eq.rollout(X0)
    d = 4
    z0 = (X0.sum(axis=0) - X0[d]) / (N - 1)
    onehot = np.eye(l)[eq.choice(X0)[d]]
    for mode, env in envs_.items():
        env.reset(seed=0, options={"X0": X0, "deviator": d})
        for k in range(3):
            obs = env._observation()
            xbar = X[k].mean(axis=0)
            np.testing.assert_allclose(obs[:n], X[k, d], rtol=1e-12, atol=1e-12)
            assert obs[n] == k / game.steps
            expected = {"local": [], "mean": [xbar], "paper": [z0, eq.split],
                        "full": [xbar, z0, eq.split, eq.mean_path[k]], "target": [xbar, onehot]}[mode]
            rest = np.concatenate(expected) if expected else np.zeros(0)
            np.testing.assert_allclose(obs[n + 1:], rest, rtol=1e-10, atol=1e-10)
            env.step(env.equilibrium_action())


def test_action_scaling_and_clipping():
    p = preset("scalar_binary")
    env = CollectiveChoiceDeviationEnv(n_agents=5, preset="scalar_binary", action_scale=2.5)
    np.testing.assert_array_equal(env.action_scale, [2.5])
    assert env.action_space.low[0] == -1 and env.action_space.high[0] == 1
    env.reset(seed=0)
    x = env.state
    env.step(np.array([7.0]))  # clipped to 1 → u = 2.5
    game = p.game()
    np.testing.assert_allclose(env.state, game.Ad @ x + game.Bd @ [2.5])
    # the default scale contains every equilibrium control of the episode
    env = CollectiveChoiceDeviationEnv(n_agents=50, preset="paper_binary")
    for seed in range(3):
        env.reset(seed=seed)
        while env.k < env.game.steps:
            a = env.equilibrium_action()
            assert np.all(np.abs(a) <= 1)
            env.step(a)


def test_others_given_policy():
    """Others playing open-loop random controls (any fixed policies)."""

    game = Game(np.eye(2), np.eye(2), [[-5.0, 0.0], [5.0, 0.0]], q=2.0, steps=15)
    pop = Gaussian([0.0, 1.0], np.eye(2))
    others = OpenLoopOthers(game, 8, 0)
    env = CollectiveChoiceDeviationEnv(n_agents=8, game=game, population=pop, others=others, action_scale=50.0)
    X0 = pop.sample(8, np.random.default_rng(3))
    X, U = others.rollout(X0, game=game)
    _, info0 = env.reset(seed=0, options={"X0": X0, "deviator": 2})
    assert info0["equilibrium_cost"] == pytest.approx(game.cost(X, U)[2], rel=1e-12)
    _, info, _, _ = play(env, policy=lambda b: b.equilibrium_action())
    assert info["deviator_cost"] == pytest.approx(info["equilibrium_cost"], rel=1e-9)
    env.reset(seed=0, options={"X0": X0, "deviator": 2})
    _, info, Xd, Ud = play(env, actions=env.best_response_actions())
    assert info["deviator_cost"] == pytest.approx(info["best_response_cost"], rel=1e-8)
    assert info["best_response_cost"] == pytest.approx(joint_cost(game, X, U, 2, Xd, Ud), rel=1e-10)


def test_validation():
    with pytest.raises(ValueError, match="n_agents"):
        CollectiveChoiceDeviationEnv(n_agents=1)
    with pytest.raises(ValueError, match="deviator"):
        CollectiveChoiceDeviationEnv(n_agents=5, deviator=5)
    with pytest.raises(ValueError, match="observation"):
        CollectiveChoiceDeviationEnv(n_agents=5, observation="pixels")
    with pytest.raises(ValueError, match="resample"):
        CollectiveChoiceDeviationEnv(population=Empirical(np.zeros((4, 2))), initial_states="resample")
    with pytest.raises(ValueError, match="render_mode"):
        CollectiveChoiceDeviationEnv(n_agents=5, render_mode="human")
    with pytest.raises(ValueError, match="selection"):
        CollectiveChoiceDeviationEnv(n_agents=5, selection=99)
    with pytest.raises(ValueError, match="different game"):
        eq = preset("paper_binary").game(q=2.0).fixed_points(preset("paper_binary").population())[0]
        CollectiveChoiceDeviationEnv(n_agents=5, preset="paper_binary", equilibrium=eq)
    env = CollectiveChoiceDeviationEnv(n_agents=5, preset="scalar_binary")
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(1))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan]))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"seed": 1})
    with pytest.raises(ValueError, match="deviator"):
        env.reset(options={"deviator": -1})
    env.reset(seed=0)
    for _ in range(env.game.steps):
        env.step(np.zeros(1))
    with pytest.raises(RuntimeError, match="ended"):
        env.step(np.zeros(1))


@pytest.mark.parametrize("initial_states", ["resample", "fixed"])
def test_ceiling_in_final_info_matches_restricted_brute_force(initial_states):
    """ceiling_cost / ceiling_gain of the env's info = the brute-force restricted deviation (u_0 kept)."""
    from tests.equilibrium.test_ceiling import restricted_brute_force

    p = preset("paper_binary")
    game = p.game(steps=12)
    env = CollectiveChoiceDeviationEnv(n_agents=3, game=game, population=p.population(),
                                       initial_states=initial_states)
    for seed in range(3):
        _, info0 = env.reset(seed=seed)
        X, U = env.unwrapped.trajectories
        cost, _ = restricted_brute_force(game, X, U, env.unwrapped.deviator, 1)
        _, info, _, _ = play(env, policy=lambda b: b.equilibrium_action())
        scale = abs(info["equilibrium_cost"])
        assert info["ceiling_cost"] == pytest.approx(cost, rel=1e-9)
        assert info["ceiling_gain"] == pytest.approx(info["equilibrium_cost"] - cost, abs=1e-9 * scale)
        assert 0.0 <= info["ceiling_gain"] <= info["exact_gain"]
        assert info0["ceiling_gain"] == info["ceiling_gain"]
    env = CollectiveChoiceDeviationEnv(n_agents=3, game=game, population=p.population(), oracle=False)
    _, info0 = env.reset(seed=0)
    assert "ceiling_gain" not in info0
