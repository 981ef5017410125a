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

from agents.fictitious_play import DeviatorTypeObservation, PolicyResidual, rl_fictitious_play
from agents.policies import MFGPolicy, NoSocialPolicy, rollout_env
from agents.population import ClosedLoopTracking, PolicyOthers, policy_of, with_types
from agents.shared import SharedLearner, SharedTask, train_shared
from equilibrium.oracle.policy import policy_best_responses, policy_rollout
from equilibrium.presets import preset


@pytest.mark.parametrize("task,algo", [
    (SharedTask(4, steps=12), "ppo"),
    (SharedTask(4, steps=12, observation="mean"), "sac"),
    (SharedTask(4, preset="paper_binary_preferences", steps=12, shaping=None, observation="mean"), "ppo"),
    (SharedTask(4, steps=12, residual="mfg"), "ppo"),
    (SharedTask(4, preset="paper_binary_preferences", steps=12, residual="mfg"), "ppo"),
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
    for bad in (0.0, -0.1, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="residual_scale"):
            SharedTask(3, residual=law, residual_scale=bad)
    with pytest.raises(TypeError, match="residual_scale"):  # a bool is not a number (the project's scalar check)
        SharedTask(3, residual=law, residual_scale=True)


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
    # a base law of a nonuniform game needs the rows' types; a plain callable cannot be re-typed
    base = SharedTask(3, preset="paper_binary_preferences", steps=8, residual="no_social").residual_base()
    X = np.zeros((3, 2))
    with pytest.raises(ValueError, match="agent_types"):
        base(0, X, X.mean(axis=0))
    with pytest.raises(TypeError, match="with_types"):
        with_types(lambda k, X, xbar: X, np.zeros(3, dtype=int))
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


@pytest.mark.parametrize("name", ["paper_binary", "paper_binary_preferences"])
def test_policy_residual_zero_action_replays_the_population(name):
    """The deviator's zero correction replays π̄⁰ with its own type: its cost is the env's own
    ``equilibrium_cost`` (the deviator playing the others' policy); nonuniform: the type one-hot ends the
    observation."""
    from envs.deviation import CollectiveChoiceDeviationEnv

    p = preset(name)
    game = p.game(steps=15)
    X0 = p.population().sample(5, np.random.default_rng(2))
    types = np.array([0, 1, 1, 0, 1]) if game.n_types > 1 else None
    kw = {} if types is None else {"agent_types": types}
    base = ClosedLoopTracking(NoSocialPolicy(game), **kw)
    env = PolicyResidual(CollectiveChoiceDeviationEnv(5, game=game, population=p.population(),
                                                      initial_states="fixed", X0=X0, others=PolicyOthers(base, game),
                                                      **kw), base, 0.3)
    if types is not None:
        env = DeviatorTypeObservation(env)
    seen = set()
    for seed in range(10):
        obs, _ = env.reset(seed=seed)
        d = env.unwrapped.deviator
        seen.add(int(env.unwrapped.deviator_type))
        if types is not None:
            np.testing.assert_array_equal(obs[-2:], np.eye(2)[types[d]])
            assert env.observation_space.contains(obs)
        done, info = False, {}
        while not done:
            _, _, term, trunc, info = env.step(np.zeros(2, dtype=np.float32))
            done = term or trunc
        assert info["deviator_cost"] == pytest.approx(info["equilibrium_cost"], rel=1e-9)
    if types is not None:
        assert seen == {0, 1}


def test_nonuniform_no_social_policy_is_each_types_q0_lqr():
    """Typed NoSocialPolicy = per type θ and target j, the q = 0 LQR of the uniform game (A_θ, B_θ, M_θj)
    solved by least squares over the whole control sequence (no Riccati), at the cheapest target."""
    from tests.agents.test_policies import open_loop_lqr

    p = preset("paper_binary_preferences")
    game = p.game(steps=8)
    X0 = p.population().sample(6, np.random.default_rng(4))
    types = np.array([0, 1, 0, 1, 0, 1])
    _, U = NoSocialPolicy(game, agent_types=types).rollout(X0)
    picked = []
    for i, (x, th) in enumerate(zip(X0, types, strict=True)):
        sols = [open_loop_lqr(game.type_game(int(th), M=float(game.M[th, j])), x, game.targets[j])
                for j in range(game.l)]
        j = int(np.argmin([c for _, c in sols]))
        picked.append(j)
        np.testing.assert_allclose(U[:, i], sols[j][0], rtol=0, atol=1e-9 * np.abs(sols[j][0]).max())
        V = NoSocialPolicy(game).values(0, x[None], agent_types=[th])[0]
        np.testing.assert_allclose(V, [c for _, c in sols], rtol=1e-10)
    assert set(picked) == {0, 1}  # both targets are chosen on this draw (the comparison covers both)
    # the uniform case is unchanged: the one-type game
    g1 = preset("paper_binary").game(steps=8)
    np.testing.assert_array_equal(NoSocialPolicy(g1).rollout(X0)[1],
                                  NoSocialPolicy(g1, agent_types=np.zeros(6, dtype=int)).rollout(X0)[1])


@pytest.mark.parametrize("law", ["mfg", "no_social"])
def test_nonuniform_zero_residual_plays_the_typed_base_law(law):
    """u = base law of each agent's type (the env's types, redrawn at the reset): the start-choice
    MFGPolicy / NoSocialPolicy rollout with those types (an independent law: target fixed at k = 0)."""
    task = SharedTask(6, preset="paper_binary_preferences", steps=12, residual=law)
    env = task.make_env()
    X0 = task.population().sample(6, np.random.default_rng(3))
    env.reset(seed=1, options={"X0": X0})
    base = env.unwrapped
    types = np.array(base.agent_types)
    assert 0 < types.sum() < 6  # both types present
    Xs = [np.array(base.states)]
    while env.agents:
        env.step({a: np.zeros(2, dtype=np.float32) for a in env.agents})
        Xs.append(np.array(base.states))
    game = base.game
    ref = (MFGPolicy(game.fixed_points(task.population())[0], agent_types=types) if law == "mfg"
           else NoSocialPolicy(game, agent_types=types))
    X_ref, _ = ref.rollout(X0)
    np.testing.assert_allclose(np.stack(Xs), X_ref, rtol=0, atol=1e-9 * np.abs(X_ref).max())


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


def test_rl_fictitious_play_nonuniform_plumbing():
    """Nonuniform preset: the population's types enter the others' rollout, the deviator's observation and
    every policy; π̄⁰'s ε is that of the typed q = 0 LQR (start-choice NoSocialPolicy, an independent law)."""
    types = np.array([0, 1, 1, 0])
    r = rl_fictitious_play(4, preset="paper_binary_preferences", iterations=1, profile="test", timesteps=128,
                           steps=10, agent_types=types)
    np.testing.assert_array_equal(r.agent_types, types)
    game = preset("paper_binary_preferences").game(steps=10)
    c = r.curve
    assert list(c["iteration"]) == [0, 1] and c["train_steps"][-1] > 0
    lqr = policy_best_responses(game, policy_of(NoSocialPolicy(game, agent_types=types)), r.X0, agent_types=types)
    assert c["mean_eps"][0] == pytest.approx(lqr.mean_eps, rel=1e-9)
    again = policy_best_responses(game, r.policy, r.X0, agent_types=types)
    assert again.mean_eps == pytest.approx(c["mean_eps"][-1], rel=1e-12)
    # re-typing is idempotent and the policy applies to other populations
    assert with_types(r.policy, types) is r.policy
    other = np.array([1, 1, 1, 1])
    f = r.policy.with_types(other)
    assert policy_best_responses(game, f, r.X0, agent_types=other).mean_eps >= 0
    with pytest.raises(ValueError, match="agent_types"):
        rl_fictitious_play(4, iterations=1, profile="test", timesteps=64, steps=10, agent_types=types)


@pytest.mark.parametrize("name", ["paper_binary", "paper_binary_preferences"])
def test_residual_task_native_route_equals_supersuit(name):
    """ResidualActions declares its array form: the native N·E adapter plays the SuperSuit episodes
    (nonuniform: each copy's base law and shaping with that copy's types, redrawn at every reset)."""
    from agents.shared import make_shared_vec_env
    from agents.vector import SharedSB3VecEnv
    from tests.agents.test_vector import assert_same_route

    task = SharedTask(n_agents=3, preset=name, steps=6, residual="mfg")
    native = make_shared_vec_env(task, 2, seed=3, normalize=False)
    assert isinstance(native.venv, SharedSB3VecEnv)
    ss = make_shared_vec_env(task, 2, seed=3, normalize=False, vectorization="supersuit")
    native.action_space.seed(0)
    assert_same_route(native, ss, 18, rtol=1e-9)
    if name != "paper_binary":  # the copies' types differ (so a wrong copy's types would be caught)
        t = [np.array(e.agent_types) for e in native.venv.envs]
        assert not np.array_equal(t[0], t[1]) and 0 < np.concatenate(t).sum() < 6


def test_mappo_actor_ignores_the_mean_and_critic_sees_it(tmp_path):
    """``algo="mappo"``: the actor's output does not change when the x̄ columns change (so the population
    policy ignores x̄ and the oracle's ε is exact), the critic's does; save / load keeps both."""
    import torch

    task = SharedTask(4, steps=10, observation="mean")
    learner = train_shared(task, "test", seed=0, algo="mappo", timesteps=256)
    layout = learner.policy().layout
    cols = list(range(layout.mean_start, layout.mean_start + layout.n))
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(64, layout.size)).astype(np.float32)
    obs2 = obs.copy()
    obs2[:, cols] += rng.normal(scale=3.0, size=(64, len(cols))).astype(np.float32)
    pol = learner.model.policy
    with torch.no_grad():
        a1 = pol.get_distribution(torch.as_tensor(obs)).distribution.mean
        a2 = pol.get_distribution(torch.as_tensor(obs2)).distribution.mean
        v1, v2 = pol.predict_values(torch.as_tensor(obs)), pol.predict_values(torch.as_tensor(obs2))
    assert torch.equal(a1, a2)
    assert not torch.allclose(v1, v2)
    X0 = task.population().sample(4, np.random.default_rng(1))
    r = policy_best_responses(task.game(), learner.population_policy(), X0)
    assert r.exact  # detected by probing x̄: the learned policy ignores it
    learner.save(tmp_path / "m")
    back = SharedLearner.load(tmp_path / "m")
    with torch.no_grad():
        b1 = back.model.policy.get_distribution(torch.as_tensor(obs)).distribution.mean
    assert back.algo == "mappo" and torch.equal(a1, b1)
    with pytest.raises(ValueError, match="mean"):
        train_shared(SharedTask(3, steps=6), "test", algo="mappo", timesteps=64)
