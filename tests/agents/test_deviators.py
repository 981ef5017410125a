"""RL deviators end to end (tiny budgets) and the paired evaluation against independent computations."""

from __future__ import annotations

import numpy as np
import pytest

from agents.deviators import (
    DeviationTask,
    Deviator,
    PotentialShaping,
    ResidualAction,
    evaluate_deviator,
    evaluate_policy_deviation,
    train_deviator,
)
from agents.policies import MFGPolicy, NoSocialPolicy
from equilibrium.presets import preset

TASK = DeviationTask(n_agents=3, preset="paper_binary", steps=30)


@pytest.fixture(scope="module")
def ppo():
    return train_deviator(TASK, "ppo", "test", seed=0)


def test_ppo_trains_and_reports_paired_fields(ppo):
    assert ppo.timesteps >= 2048 and ppo.wall_time > 0
    ev = evaluate_deviator(ppo, n_episodes=6)
    assert ev.n_episodes == 6
    for name in ("deviator_cost", "equilibrium_cost", "best_response_cost", "gain", "exact_gain"):
        assert getattr(ev, name).shape == (6,)
    np.testing.assert_allclose(ev.gain, ev.equilibrium_cost - ev.deviator_cost)
    assert np.all(ev.exact_gain >= -1e-9)
    # no deviator beats the exact best response
    assert np.all(ev.deviator_cost >= ev.best_response_cost - 1e-8)
    s = ev.summary()
    for key in ("gain_mean", "gain_ci_low", "gain_ci_high", "exact_gain_mean", "recovery", "recovery_ci_low",
                "recovery_ci_high", "algo", "n_agents", "timesteps", "wall_time"):
        assert key in s
    assert s["algo"] == "ppo" and s["n_agents"] == 3


def test_save_load_identical_actions(ppo, tmp_path):
    ppo.save(tmp_path / "dev")
    back = Deviator.load(tmp_path / "dev")
    assert back.task == ppo.task and back.algo == "ppo" and back.timesteps == ppo.timesteps
    env = TASK.make_env()
    obs = []
    o, _ = env.reset(seed=3)
    for _ in range(10):
        obs.append(o)
        o, *_ = env.step(env.action_space.sample())
    obs = np.stack(obs)
    np.testing.assert_array_equal(back.predict(obs)[0], ppo.predict(obs)[0])
    np.testing.assert_array_equal(back.vecnorm.obs_rms.mean, ppo.vecnorm.obs_rms.mean)


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_off_policy_algorithms_run(algo):
    dev = train_deviator(TASK, algo, "test", seed=1, timesteps=300)
    ev = evaluate_deviator(dev, n_episodes=3)
    assert ev.n_episodes == 3 and np.all(np.isfinite(ev.gain))


@pytest.mark.parametrize("base", ["feedback", "closed_loop", "nominal"])
def test_residual_zero_correction_is_the_equilibrium(base):
    env = DeviationTask(n_agents=3, steps=30, residual=base, shaping=False).make_env(dtype=np.float64)
    assert isinstance(env, ResidualAction)
    for seed in (0, 1, 2):
        env.reset(seed=seed)
        done = False
        while not done:
            _, _, term, trunc, info = env.step(np.zeros(2))
            done = term or trunc
        assert info["deviator_cost"] == pytest.approx(info["equilibrium_cost"], rel=1e-10)


def test_potential_shaping_telescopes():
    """Σ shaped rewards = −J_dev + min_j V_0^j(x_0), V from Equilibrium.cost_to_go (another code path)."""
    env = DeviationTask(n_agents=3, steps=30, residual=None, shaping=True).make_env(dtype=np.float64)
    assert isinstance(env, PotentialShaping)
    rng = np.random.default_rng(0)
    for seed in (0, 1):
        env.reset(seed=seed)
        base = env.unwrapped
        v0 = base.equilibrium.cost_to_go(base.state[None]).min()
        total, done = 0.0, False
        while not done:
            _, r, term, trunc, info = env.step(rng.uniform(-0.2, 0.2, size=2))
            total += r
            done = term or trunc
        scale = max(abs(info["deviator_cost"]), abs(v0))  # total is a difference of costs
        assert total == pytest.approx(-info["deviator_cost"] + v0, rel=1e-9, abs=1e-10 * scale)


def test_policy_deviation_against_manual_joint_rollout():
    """No-social deviator: its gain equals a hand-built joint trajectory's cost difference."""
    game = TASK.game()
    pol = NoSocialPolicy(game)
    ev = evaluate_policy_deviation(pol, TASK, n_episodes=4, eval_seed=7)
    mfg = evaluate_policy_deviation(MFGPolicy(TASK.make_env().unwrapped.equilibrium), TASK, n_episodes=4,
                                    eval_seed=7)
    np.testing.assert_allclose(mfg.gain, 0.0, atol=1e-10 * np.abs(mfg.equilibrium_cost).max())  # cost differences
    # rebuild episode 0 by hand: same seed → same X0 and deviator
    env = TASK.make_env(learner_action=False, dtype=np.float64)
    env.reset(seed=7)
    base = env.unwrapped
    d = base.deviator
    X0 = base._episode["X"][0]
    eq = base.equilibrium
    X, U = eq.rollout(X0)
    Xd, Ud = NoSocialPolicy(game).rollout(X0[d:d + 1], game=game)
    X, U = X.copy(), U.copy()
    X[:, d], U[:, d] = Xd[:, 0], Ud[:, 0]
    J = game.cost(X, U)[d]
    assert ev.deviator_cost[0] == pytest.approx(J, rel=1e-9)
    J_eq = game.cost(*eq.rollout(X0))[d]
    assert ev.gain[0] == pytest.approx(J_eq - J, rel=1e-7, abs=1e-10 * max(abs(J_eq), abs(J)))
    assert preset("paper_binary").n_agents > 0  # the preset the task names exists


def test_tensorboard_and_progress_bar_switchable(tmp_path, monkeypatch):
    import agents._sb3 as sb3

    dev = train_deviator(TASK, "ppo", "test", seed=2, timesteps=256, tensorboard_log=str(tmp_path / "tb"),
                         progress_bar=True)
    assert any(p.name.startswith("events.out.tfevents") for p in (tmp_path / "tb").rglob("*"))
    assert dev.timesteps >= 256
    # without the optional packages: a warning, and training goes on without them
    monkeypatch.setattr(sb3, "_available", lambda *mods: False)
    with pytest.warns(UserWarning, match="tensorboard is not installed"):
        assert sb3.tensorboard_log_dir(str(tmp_path / "tb2")) is None
    with pytest.warns(UserWarning, match="progress bar disabled"):
        assert sb3.progress_bar_enabled(True) is False


def test_task_validation():
    with pytest.raises(ValueError, match="n_agents"):
        DeviationTask(n_agents=1)
    with pytest.raises(ValueError, match="residual must be"):
        DeviationTask(n_agents=2, residual="other")
    with pytest.raises(ValueError, match="algo must be one of"):
        train_deviator(TASK, "dqn", "test")
    with pytest.raises(ValueError, match="unknown training profile"):
        train_deviator(TASK, "ppo", "huge")


def test_load_checks_what_the_directory_holds(ppo, tmp_path):
    from agents.shared import SharedLearner

    with pytest.raises(FileNotFoundError, match=r"meta\.json"):
        Deviator.load(tmp_path / "nothing")
    ppo.save(tmp_path / "dev")
    with pytest.raises(ValueError, match="'deviator', not 'shared'"):
        SharedLearner.load(tmp_path / "dev")
