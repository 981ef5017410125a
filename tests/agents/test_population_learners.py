"""Learned populations: the SB3 → f(k, X, xbar) adapter, shared PPO/SAC, nonuniform presets, RL fictitious play.

Tiny budgets (plumbing, nothing is expected to be learned). Independent references: the
PettingZoo env's own rollout of the learned policy (``rollout_env``) for the adapter, the
start-choice ``NoSocialPolicy`` rollout for the closed-loop base, and the deviation env's own
``equilibrium_cost`` (the deviator replaying the others' policy) for the residual wrapper.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("supersuit")

from agents.fictitious_play import PolicyResidual, rl_fictitious_play
from agents.policies import NoSocialPolicy, rollout_env
from agents.population import ClosedLoopTracking, PolicyOthers, policy_of
from agents.shared import SharedLearner, SharedTask, train_shared
from equilibrium.oracle.policy import policy_best_responses, policy_rollout
from equilibrium.presets import preset


@pytest.mark.parametrize("task,algo", [
    (SharedTask(4, steps=12), "ppo"),
    (SharedTask(4, steps=12, observation="mean"), "sac"),
    (SharedTask(4, preset="paper_binary_preferences", steps=12, shaping=None, observation="mean"), "ppo"),
    (SharedTask(4, steps=12, residual="mfg"), "ppo"),
])
def test_adapter_reproduces_the_env_rollout(task, algo, tmp_path):
    learner = train_shared(task, "test", seed=0, algo=algo, timesteps=300)
    env = task.make_env(scaled=False)
    base = env.unwrapped
    X0 = task.population().sample(4, np.random.default_rng(1))
    X, U, _ = rollout_env(learner.policy(env), env, X0)
    types = base.agent_types if task.n_types > 1 else None
    kw = {"agent_types": types} if task.n_types > 1 else {}
    f = learner.population_policy(agent_types=types)
    X2, U2 = policy_rollout(base.game, f, X0, **kw)
    # the env path decodes float32 observations (the residual base sees float32 states): 1e-5 relative
    tol = 1e-5 if task.residual else 1e-9
    np.testing.assert_allclose(X2, X, rtol=0, atol=tol * (1 + np.abs(X).max()))
    np.testing.assert_allclose(U2, U, rtol=0, atol=tol * (1 + np.abs(U).max()))
    r = policy_best_responses(base.game, f, X0, **kw)
    assert r.exact == (task.observation == "local")
    assert np.all(r.eps >= 0)
    # save / load keeps the algorithm
    learner.save(tmp_path / "l")
    back = SharedLearner.load(tmp_path / "l")
    assert back.algo == algo
    np.testing.assert_array_equal(policy_rollout(base.game, back.population_policy(agent_types=types), X0, **kw)[1],
                                  U2)


@pytest.mark.parametrize("law", ["mfg", "no_social"])
def test_residual_actions_zero_correction_plays_the_base(law):
    task = SharedTask(5, steps=12, residual=law)
    env = task.make_env()
    X0 = task.population().sample(5, np.random.default_rng(3))
    env.reset(options={"X0": X0})
    base = env.unwrapped
    Xs = [np.array(base.states)]
    while env.agents:
        env.step({a: np.zeros(2, dtype=np.float32) for a in env.agents})
        Xs.append(np.array(base.states))
    X_ref, _ = policy_rollout(base.game, task.residual_base(), X0)
    np.testing.assert_allclose(np.stack(Xs), X_ref, atol=1e-9 * np.abs(X_ref).max())
    if law == "no_social":  # independent reference: the q = 0 LQR's own start-choice rollout
        X_lqr, _ = NoSocialPolicy(base.game).rollout(X0)
        np.testing.assert_allclose(np.stack(Xs), X_lqr, atol=1e-9 * np.abs(X_lqr).max())
    with pytest.raises(ValueError, match="residual"):
        SharedTask(3, residual="nash")
    for bad in (0.0, -0.1, float("nan"), float("inf"), True):
        with pytest.raises(ValueError, match="residual_scale"):
            SharedTask(3, residual=law, residual_scale=bad)


def test_residual_task_explores_with_the_profiles_residual_std():
    """The residual form's PPO starts with the profile's ``shared_residual_kwargs`` (log std −3), the
    from-scratch form with ``shared_kwargs``' own."""
    from agents.profiles import profile

    prof = profile("test")
    res = train_shared(SharedTask(3, steps=6, residual="mfg"), prof, seed=0, timesteps=64)
    plain = train_shared(SharedTask(3, steps=6), prof, seed=0, timesteps=64)
    want_res = prof.shared_residual_kwargs["policy_kwargs"]["log_std_init"]
    want_plain = prof.shared_kwargs["policy_kwargs"].get("log_std_init", 0.0)
    assert want_res != want_plain
    # one PPO update moves log_std by at most ~lr·epochs; the initial values are far apart
    assert abs(float(res.model.policy.log_std.detach().mean()) - want_res) < 0.05
    assert abs(float(plain.model.policy.log_std.detach().mean()) - want_plain) < 0.05


def test_nonuniform_adapter_needs_types():
    task = SharedTask(3, preset="paper_binary_preferences", steps=8, shaping=None)
    learner = train_shared(task, "test", seed=0, timesteps=128)
    with pytest.raises(ValueError, match="agent_types"):
        learner.population_policy()
    with pytest.raises(ValueError, match="shaping"):
        SharedTask(3, preset="paper_binary_preferences")
    with pytest.raises(ValueError, match="algo"):
        train_shared(SharedTask(3, steps=8), "test", algo="dqn")


def test_closed_loop_tracking_equals_start_choice_law_on_path():
    game = preset("paper_binary").game(steps=30)
    X0 = preset("paper_binary").population().sample(20, np.random.default_rng(0))
    X_ref, U_ref = NoSocialPolicy(game).rollout(X0)
    _, U = policy_rollout(game, ClosedLoopTracking(NoSocialPolicy(game)), X0)
    np.testing.assert_allclose(U, U_ref, atol=1e-9 * np.abs(U_ref).max())
    X3, _ = policy_rollout(game, policy_of(NoSocialPolicy(game)), X0)
    np.testing.assert_allclose(X3, X_ref, atol=1e-12 * np.abs(X_ref).max())


def test_policy_residual_zero_action_replays_the_population():
    from envs.deviation import CollectiveChoiceDeviationEnv

    p = preset("paper_binary")
    game = p.game(steps=15)
    X0 = p.population().sample(5, np.random.default_rng(2))
    base = ClosedLoopTracking(NoSocialPolicy(game))
    env = PolicyResidual(CollectiveChoiceDeviationEnv(5, game=game, population=p.population(),
                                                      initial_states="fixed", X0=X0, others=PolicyOthers(base, game)),
                         base, 0.3)
    env.reset(seed=0)
    done, info = False, {}
    while not done:
        _, _, term, trunc, info = env.step(np.zeros(2, dtype=np.float32))
        done = term or trunc
    assert info["deviator_cost"] == pytest.approx(info["equilibrium_cost"], rel=1e-9)


def test_rl_fictitious_play_plumbing():
    r = rl_fictitious_play(4, iterations=2, profile="test", timesteps=256, steps=12)
    c = r.curve
    assert list(c["iteration"]) == [0, 1, 2]
    assert np.all(np.diff(c["train_steps"]) > 0) and c["train_steps"][0] == 0
    assert c["split"].shape == (3, 2) and np.allclose(c["split"].sum(axis=1), 1.0)
    assert np.all(c["mean_eps"] >= 0) and np.all(np.isnan(c["mean_eps_lower"]))
    game = preset("paper_binary").game(steps=12)
    again = policy_best_responses(game, r.policy, r.X0)
    assert again.mean_eps == pytest.approx(c["mean_eps"][-1], rel=1e-12)
    m = rl_fictitious_play(4, iterations=1, profile="test", timesteps=128, steps=12, observation="mean")
    assert not m.exact and np.all(np.isfinite(m.curve["mean_eps_lower"]))


def test_residual_task_native_route_equals_supersuit():
    """ResidualActions declares its array form: the native N·E adapter plays the SuperSuit episodes."""
    from agents.shared import make_shared_vec_env
    from agents.vector import SharedSB3VecEnv
    from tests.agents.test_vector import assert_same_route

    task = SharedTask(n_agents=3, steps=6, residual="mfg")
    native = make_shared_vec_env(task, 2, seed=3, normalize=False)
    assert isinstance(native.venv, SharedSB3VecEnv)
    ss = make_shared_vec_env(task, 2, seed=3, normalize=False, vectorization="supersuit")
    native.action_space.seed(0)
    assert_same_route(native, ss, 18, rtol=1e-9)
