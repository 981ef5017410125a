"""Parameter sharing on N = 4 end to end (tiny budget: nothing is expected to be learned)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("supersuit")

from agents.policies import rollout_env
from agents.shared import SharedLearner, SharedTask, evaluate_shared, make_shared_vec_env, train_shared
from equilibrium.oracle import best_responses


@pytest.fixture(scope="module")
def learner():
    return train_shared(SharedTask(n_agents=4), "test", seed=0)


def test_shared_vec_env_layout_and_seeding():
    venv = make_shared_vec_env(SharedTask(n_agents=4), n_envs=2, seed=5, normalize=False)
    assert venv.num_envs == 8  # 2 copies × 4 agents
    a = venv.reset()
    venv.seed(5)
    b = venv.reset()
    venv.seed(6)
    c = venv.reset()
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_shared_end_to_end(learner, tmp_path):
    assert learner.timesteps >= 2048
    res = evaluate_shared(learner, n_episodes=3, seed=1)
    assert res.n_agents == 4 and res.n_episodes == 3
    assert res.learned_split.shape == (2,) and res.learned_split.sum() == pytest.approx(1.0)
    assert res.mfg_split.sum() == pytest.approx(1.0)
    assert np.isfinite(res.mean_path_rms) and res.mean_path_max >= res.mean_path_rms - 1e-12
    assert res.exploitability_ci_low <= res.exploitability_mean <= res.exploitability_ci_high
    assert np.all(res.per_episode["eps_mean"] >= -1e-9)
    # independent check of one episode's learned cost: the env's rewards
    env = learner.task.make_env(scaled=False)
    X0 = learner.task.population().sample(4, np.random.default_rng(0))
    X, U, R = rollout_env(learner.policy(env), env, X0)
    br = best_responses(env.unwrapped.game, trajectories=(X, U))
    np.testing.assert_allclose(br.equilibrium_cost, -R.sum(axis=0), rtol=1e-9)
    # the Policy's own rollout (Game.step, float32 observations encoded by the layout) is the env's
    Xr, _Ur = learner.policy(env).rollout(X0, game=env.unwrapped.game)
    np.testing.assert_allclose(Xr, X, rtol=0, atol=1e-9)


def test_shared_save_load_identical_actions(learner, tmp_path):
    learner.save(tmp_path / "shared")
    back = SharedLearner.load(tmp_path / "shared")
    assert back.task == learner.task and back.timesteps == learner.timesteps
    X = np.random.default_rng(2).normal(0, 8, size=(16, 2))
    for k in (0, 50, 99):
        np.testing.assert_array_equal(back.policy().control(k, X), learner.policy().control(k, X))


def _shaped_random_episode(task, N: int, seed: int):
    """One episode of ``task``'s shaped env under small random actions: (Σ_k shaped rewards (N,), J (N,), X0, types)."""
    env = task.make_env()
    env.reset(seed=seed)
    base = env.unwrapped
    game = base.game
    types = np.array(base.agent_types) if game.n_types > 1 else None
    X0 = np.array(base.states)
    rng = np.random.default_rng(1)
    total = np.zeros(N)
    X, U = [X0], []
    while env.agents:
        acts = {a: rng.uniform(-0.3, 0.3, size=2) for a in env.agents}
        U.append(np.stack([task.action_scale * acts[a] for a in base.possible_agents]))
        _, rew, _, _, _ = env.step(acts)
        total += np.array([rew[a] for a in base.possible_agents])
        X.append(np.array(base.states))
    kw = {} if types is None else {"agent_types": types}
    return total, game.cost(np.stack(X), np.stack(U), **kw), X0, types


def test_shared_shaping_telescopes():
    """Σ_k shaped rewards = −J_i + min_j V⁰_0(x_i0), V⁰ the q = 0 LQR cost by least squares (independent)."""
    from tests.agents.test_policies import open_loop_lqr

    task = SharedTask(n_agents=3, steps=20, shaping="no_social")
    total, J, X0, _ = _shaped_random_episode(task, 3, seed=4)
    game = task.game()
    V0 = np.array([min(open_loop_lqr(game, x, p)[1] for p in game.targets) for x in X0])
    np.testing.assert_allclose(total, -J + V0, rtol=1e-9, atol=1e-8)


def test_nonuniform_shaping_telescopes():
    """Typed no-social shaping: Σ_k shaped rewards = −J_i + min_j V_{θ_i j}(x_i0), V by least squares (per type)."""
    from tests.agents.test_policies import open_loop_lqr

    task = SharedTask(n_agents=4, preset="paper_binary_preferences", steps=10, shaping="no_social")
    total, J, X0, types = _shaped_random_episode(task, 4, seed=5)
    assert 0 < types.sum() < 4
    game = task.game()
    V0 = np.array([min(open_loop_lqr(game.type_game(int(th), M=float(game.M[th, j])), x, game.targets[j])[1]
                       for j in range(game.l)) for x, th in zip(X0, types, strict=True)])
    np.testing.assert_allclose(total, -J + V0, rtol=1e-9, atol=1e-8 * np.abs(J).max())
