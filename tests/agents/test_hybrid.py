"""Tests of the hybrid deviator (agents.hybrid) and the ppo_hybrid recipe.

Independent references: the equilibrium's own cost (Game.cost of the joint rollout, through the env's
``equilibrium_cost``), a replay of the same controls in the bare deviation env, and the one-step
ceiling of equilibrium.oracle.ceiling (itself tested against a brute-force least-squares solve).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env

from agents.deviators import HYBRID_FORM, DeviationTask
from agents.hybrid import HybridTargetResidual


def _task(N, **kw):
    return DeviationTask(n_agents=N, steps=30, **{**HYBRID_FORM, **kw})


@pytest.mark.parametrize("plan", [False, True])
@pytest.mark.parametrize("decision_step", [0, 1])
def test_zero_action_is_the_equilibrium(plan, decision_step):
    env = _task(5, hybrid_plan=plan, hybrid_decision_step=decision_step).make_env(dtype=np.float64)
    for seed in range(3):
        env.reset(seed=seed)
        total, done, steps = 0.0, False, 0
        while not done:
            _, r, done, _, info = env.step(np.zeros(env.action_space.shape))
            total += r
            steps += 1
        assert steps == (1 if plan else -(-(30 - decision_step) // 10))
        scale = abs(info["equilibrium_cost"])
        assert abs(info["gain"]) <= 1e-9 * scale
        assert abs(total) <= 1e-9 * scale          # returns are gains: 0 for the equilibrium
        assert info["option"] == info["equilibrium_target"]


def test_return_is_the_gain():
    """Σ rewards = J_eq − J_dev (the env's own costs) for random actions, and the gain ≤ ε."""
    env = _task(3, hybrid_hold=4).make_env(dtype=np.float64)
    rng = np.random.default_rng(0)
    for seed in range(4):
        env.reset(seed=seed)
        total, done = 0.0, False
        while not done:
            _, r, done, _, info = env.step(rng.uniform(-1, 1, size=env.action_space.shape))
            total += r
        scale = info["equilibrium_cost"]
        assert total == pytest.approx(info["equilibrium_cost"] - info["deviator_cost"], abs=1e-9 * scale)
        assert info["gain"] <= info["exact_gain"] + 1e-9 * scale


def test_spaces_and_checkers():
    for plan in (False, True):
        env = _task(4, hybrid_plan=plan).make_env()
        gym_check_env(env, skip_render_check=True)  # it warns that a wrapper is checked
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            check_env(env, warn=True)
        assert env.action_space.shape == ((2 + 2 * 3) if plan else 4,)


def test_switch_by_scores_and_scale():
    env = _task(2, hybrid_plan=False).make_env(dtype=np.float64)
    _, info = env.reset(seed=1)
    c = info["equilibrium_target"]
    a = np.zeros(4)
    a[1 - c] = 1.0                        # score 1 beats the stay bias 0.5
    env.step(a)
    assert env._target == 1 - c
    assert env.rho == pytest.approx(0.1 / np.sqrt(1))
    env10 = _task(10).make_env()
    assert env10.rho == pytest.approx(0.1 / 3)


def test_validation():
    from envs.deviation import CollectiveChoiceDeviationEnv

    base = CollectiveChoiceDeviationEnv(2, preset="paper_binary")
    with pytest.raises(ValueError, match="scale"):
        HybridTargetResidual(base, scale=0)
    with pytest.raises(ValueError, match="hold"):
        HybridTargetResidual(base, hold=0)
    with pytest.raises(ValueError, match="decision_step"):
        HybridTargetResidual(base, decision_step=2)
    w = HybridTargetResidual(base)
    with pytest.raises(RuntimeError, match="reset"):
        w.step(np.zeros(4))
    w.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        w.step(np.zeros(3))
    with pytest.raises(ValueError, match="hybrid=True"):
        DeviationTask(n_agents=2, hybrid=True)  # residual and shaping defaults are on


def test_vector_plan_env_matches_the_single_wrapper():
    """HybridPlanVecEnv batch b = the single wrapper's episode seeded seed + b: same observations, same gains."""
    from agents.hybrid_vec import HybridPlanVecEnv

    task = _task(5)
    B = 4
    venv = HybridPlanVecEnv(task, B, seed=11)
    obs = venv.reset()
    single = task.make_env(oracle=False, dtype=np.float64)
    rng = np.random.default_rng(3)
    actions = rng.uniform(-1, 1, size=(B, *venv.action_space.shape))
    venv.step_async(actions)
    _, rewards, dones, infos = venv.step_wait()
    assert dones.all()
    for b in range(B):
        o, _ = single.reset(seed=11 + b)
        np.testing.assert_allclose(obs[b], o, rtol=1e-6, atol=1e-6)
        _, _, done, _, info = single.step(actions[b])
        assert done
        assert rewards[b] == pytest.approx(info["gain"], rel=1e-5, abs=1e-6 * info["equilibrium_cost"])
        assert infos[b]["option"] == info["option"]


def test_ppo_hybrid_recipe_learns_half_the_ceiling_at_n2():
    """The ppo_hybrid recipe (quick profile's hyper-parameters, a tiny budget: K = 30, 8192 decisions)
    reaches at least half of the one-step ceiling at N = 2 on 200 paired evaluation episodes."""
    from agents.deviators import evaluate_deviator
    from agents.methods import train_method

    dev = train_method("ppo_hybrid", DeviationTask(n_agents=2, steps=30), "quick", seed=0, timesteps=8192)
    ev = evaluate_deviator(dev, n_episodes=200, eval_seed=10**6)
    assert ev.ceiling_gain_mean > 0
    assert ev.gain_mean >= 0.5 * ev.ceiling_gain_mean, str(ev)
