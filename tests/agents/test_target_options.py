"""Target options (agents.target_options): one decision per episode, checked against independent costs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from agents.deviators import DeviationTask, Deviator, ResidualAction, evaluate_deviator, train_deviator
from agents.target_options import TargetOptions, option_costs, switching_ceiling
from envs.deviation import CollectiveChoiceDeviationEnv

TASK = DeviationTask(n_agents=2, steps=30, target_options=True, residual=None, shaping=False)


def _env(**kw):
    return CollectiveChoiceDeviationEnv(2, preset="paper_binary", dtype=np.float64, **kw)


def test_equilibrium_option_reproduces_the_equilibrium_cost():
    env = TargetOptions(_env())
    for seed in range(5):
        _, info0 = env.reset(seed=seed)
        _, reward, terminated, truncated, info = env.step(info0["equilibrium_target"])
        assert terminated and not truncated and info["env_steps"] == env.unwrapped.game.steps
        # rewards summed step by step (core) vs Game.cost of the equilibrium rollout (oracle side)
        assert -reward == pytest.approx(info["equilibrium_cost"], rel=1e-12)
        assert info["gain"] == pytest.approx(0.0, abs=1e-10 * abs(info["equilibrium_cost"]))  # a cost difference


def test_option_cost_matches_an_independent_simulation():
    """Option j: x_{k+1} = Ad x + Bd u, u = −K_k x − k_k^j, simulated here and costed with Game.cost."""
    base = _env()
    env = TargetOptions(base)
    game, eq = base.game, base.equilibrium
    for seed in range(4):
        env.reset(seed=seed)
        d, X = base.deviator, base.trajectories[0]
        for j in range(game.l):
            env.reset(seed=seed)
            _, reward, *_ , info = env.step(j)
            x = X[0, d].copy()
            Xd, Ud = [x], []
            for k in range(game.steps):
                u = -game.gains.K[k] @ x - eq.tracking.feedforward[k, j]
                u = np.clip(u / base.action_scale, -1, 1) * base.action_scale
                x = game.Ad @ x + game.Bd @ u
                Xd.append(x)
                Ud.append(u)
            XX = X.copy()
            XX[:, d] = np.array(Xd)
            mean = XX.mean(axis=1)
            J = game.cost(np.array(Xd)[:, None], np.array(Ud)[:, None], mean=mean)[0]
            assert -reward == pytest.approx(J, rel=1e-10)
            assert info["deviator_cost"] == pytest.approx(J, rel=1e-10)


def test_no_option_beats_the_exact_best_response_and_the_ceiling_is_consistent():
    env = _env()
    c = option_costs(env, 12, seed=100)
    assert c["option"].shape == (12, env.game.l)
    # the oracle minimizes over every control sequence; an option is one of them
    assert np.all(c["option"] >= c["best_response"][:, None] - 1e-8 * np.abs(c["best_response"][:, None]))
    # the equilibrium target's option is the equilibrium
    assert np.all(np.min(np.abs(c["option"] - c["equilibrium"][:, None]), axis=1)
                  <= 1e-10 * np.abs(c["equilibrium"]))
    ceil = switching_ceiling(env, 12, seed=100)
    best = c["option"].min(axis=1)
    assert ceil["gain"] == pytest.approx(np.mean(c["equilibrium"] - best))
    assert 0.0 <= ceil["gain"] <= ceil["exact_gain"] + 1e-9
    assert ceil["share"] == pytest.approx(ceil["gain"] / ceil["exact_gain"])


def test_oracle_off_gives_the_same_episode_without_the_oracle_keys():
    a, b = _env(), _env(oracle=False)
    for seed in range(3):
        oa, ia = a.reset(seed=seed)
        ob, ib = b.reset(seed=seed)
        np.testing.assert_array_equal(oa, ob)
        assert ia["equilibrium_cost"] == ib["equilibrium_cost"]
        assert not {"best_response_cost", "best_response_target", "exact_gain"} & set(ib)
        done = False
        while not done:
            act = a.equilibrium_action()
            np.testing.assert_array_equal(act, b.equilibrium_action())
            oa, ra, done, _, fa = a.step(act)
            ob, rb, _, _, fb = b.step(act)
            assert ra == rb
        assert fa["deviator_cost"] == fb["deviator_cost"] and "recovery" not in fb and "recovery" in fa
    with pytest.raises(TypeError, match="oracle"):
        _env(oracle="yes")


def test_equilibrium_action_towards_a_target():
    env = _env()
    _, info = env.reset(seed=1)
    c = info["equilibrium_target"]
    np.testing.assert_array_equal(env.equilibrium_action(target=c), env.equilibrium_action())
    other = 1 - c
    assert not np.allclose(env.equilibrium_action(target=other), env.equilibrium_action())
    for bad in (2, -1, 0.5, True):
        with pytest.raises(ValueError, match="target"):
            env.equilibrium_action(target=bad)


def test_bad_use_raises():
    env = TargetOptions(_env())
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)
    env.reset(seed=0)
    for bad in (2, -1, 0.5, np.array([0, 1])):
        with pytest.raises(ValueError, match="action"):
            env.step(bad)
    env.step(np.int64(1))
    with pytest.raises(RuntimeError):
        env.step(0)
    with pytest.raises(ValueError, match="action wrapper"):
        TargetOptions(ResidualAction(_env(), 0.3))
    with pytest.raises(TypeError, match="CollectiveChoiceDeviationEnv"):
        TargetOptions(gym.make("Pendulum-v1"))
    with pytest.raises(ValueError, match="target_options"):
        DeviationTask(n_agents=2, target_options=True)  # default residual and shaping
    with pytest.raises(ValueError, match="ppo"):
        train_deviator(TASK, "sac", "test")


@pytest.mark.parametrize("oracle", [True, False])
def test_gymnasium_and_sb3_checkers_pass(oracle):
    import warnings

    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    check_env(TargetOptions(_env(oracle=oracle)), skip_render_check=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(TargetOptions(CollectiveChoiceDeviationEnv(2, preset="paper_binary", observation="target",
                                                                 oracle=oracle)), warn=True)


def test_ppo_options_trains_end_to_end_and_round_trips(tmp_path):
    dev = train_deviator(TASK, "ppo", "test", seed=0)
    assert dev.timesteps >= 64
    ev = evaluate_deviator(dev, n_episodes=6)
    assert np.all(ev.deviator_cost >= ev.best_response_cost - 1e-8)
    assert ev.summary()["algo"] == "ppo"
    dev.save(tmp_path / "opt")
    back = Deviator.load(tmp_path / "opt")
    assert back.task.target_options
    env = TASK.make_env()
    assert isinstance(env, TargetOptions)
    obs = np.stack([env.reset(seed=s)[0] for s in range(8)])
    np.testing.assert_array_equal(back.predict(obs)[0], dev.predict(obs)[0])


def test_ppo_options_learns_to_switch_at_n2():
    """The learning claim itself, on a shorter horizon (K = 30): 4096 decisions (≈ 30 s) of PPO over target
    options recover at least half of the exact mean gain at N = 2 (measured 0.68–0.70 for seeds 0–3; the
    switching ceiling of these episodes is ≈ 0.71), and no more than the ceiling."""
    from agents.profiles import profile

    dev = train_deviator(TASK, "ppo", profile("quick"), seed=1, timesteps=4096)
    ev = evaluate_deviator(dev, n_episodes=100, eval_seed=10**6)
    ceiling = switching_ceiling(TASK.make_env(learner_action=False), 100, 10**6)
    assert ev.recovery >= 0.5, str(ev)
    assert ev.gain_mean <= ceiling["gain"] + 1e-9
    assert 0.0 < ev.extra["switch_rate"] < 0.5


def test_options_in_a_nonuniform_game():
    """Section 5: the deviator's type sets its law towards each target; its equilibrium option is the equilibrium,
    and no option beats the oracle's best response for its type."""
    env = TargetOptions(CollectiveChoiceDeviationEnv(3, preset="scalar_preferences", dtype=np.float64))
    for seed in range(4):
        _, info0 = env.reset(seed=seed)
        costs = []
        for j in range(env.n_targets):
            env.reset(seed=seed)
            _, reward, _, _, info = env.step(j)
            costs.append(-reward)
            assert -reward >= info["best_response_cost"] - 1e-8 * abs(info["best_response_cost"])
        assert costs[info0["equilibrium_target"]] == pytest.approx(info0["equilibrium_cost"], rel=1e-12)
