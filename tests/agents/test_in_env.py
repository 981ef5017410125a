"""Policies inside ``collective_choice_v0``: MFG reproduces the equilibrium, baselines run through the dicts."""

from __future__ import annotations

import numpy as np
import pytest

from agents.policies import MajorityPolicy, MFGPolicy, NoSocialPolicy, ObservationLayout, RandomPolicy, rollout_env
from envs import collective_choice_v0
from equilibrium import Empirical
from equilibrium.presets import preset


@pytest.fixture(scope="module")
def setup():
    p = preset("paper_binary")
    game = p.game()
    X0 = p.population().sample(30, np.random.default_rng(11))
    eq = game.fixed_points(Empirical(X0))[0]
    return game, X0, eq


@pytest.mark.parametrize("mode", ["local", "mean", "paper", "full"])
def test_mfg_policy_reproduces_rollout_float64(setup, mode):
    game, X0, eq = setup
    env = collective_choice_v0.parallel_env(equilibrium=eq, population=Empirical(X0), observation=mode,
                                            dtype=np.float64)
    pol = MFGPolicy(eq, layout=ObservationLayout.from_env(env))
    X, U, R = rollout_env(pol, env)
    Xr, Ur = eq.rollout(X0)
    np.testing.assert_allclose(X, Xr, rtol=0, atol=1e-12)
    np.testing.assert_allclose(U, Ur, rtol=0, atol=1e-12)
    J = game.cost(Xr, Ur)
    np.testing.assert_allclose(-R.sum(axis=0), J, rtol=1e-9)


def test_mfg_policy_gaussian_population_resets(setup):
    """Gaussian population, a fresh draw each reset: the policy re-chooses at every k = 0."""
    game, _, _eq0 = setup
    p = preset("paper_binary")
    eq = game.fixed_points(p.population())[0]
    env = collective_choice_v0.parallel_env(n_agents=25, equilibrium=eq, observation="local", dtype=np.float64)
    pol = MFGPolicy(eq, layout=ObservationLayout.from_env(env))
    for seed in (0, 1):
        X, _U, _ = rollout_env(pol, env, seed=seed)
        Xr, _Ur = eq.rollout(X[0])
        np.testing.assert_allclose(X, Xr, rtol=0, atol=1e-12)


def test_baselines_through_dicts_match_rollout(setup):
    """Dict adapter (env) and the direct rollout (Game.step) give the same trajectories."""
    game, X0, _ = setup
    env = collective_choice_v0.parallel_env(game=game, population=Empirical(X0), dtype=np.float64)
    b = env.action_bound
    for make in (lambda: NoSocialPolicy(game), lambda: MajorityPolicy(game),
                 lambda: RandomPolicy(game, -b, b, seed=3)):
        Xe, Ue, _ = rollout_env(make(), env)
        Xr, Ur = make().rollout(X0, game=game)
        np.testing.assert_allclose(Xe, Xr, rtol=0, atol=1e-9)
        np.testing.assert_allclose(Ue, Ur, rtol=0, atol=1e-12)
