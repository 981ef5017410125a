"""MFGPolicy playing a nonuniform equilibrium (section 5) through collective_choice_v0 and Policy.rollout."""

import numpy as np
import pytest

from agents.policies import MFGPolicy, ObservationLayout, rollout_env
from envs import collective_choice_v0
from equilibrium import Empirical
from equilibrium.presets_nonuniform import nonuniform_preset

PRESETS = ["scalar_preferences", "three_targets_preferences"]


def _setup(name):
    p = nonuniform_preset(name)
    game = p.game(steps=20)
    rng = np.random.default_rng(3)
    N = 30
    X0 = p.population().sample(N, rng)
    idx = (np.arange(N) % 3 == 0).astype(np.int64)  # 10 agents of type 1, 20 of type 0 (different M)
    rng.shuffle(idx)
    eqs = game.fixed_points(Empirical(X0), agent_types=idx)
    eq = max(eqs, key=lambda e: int(np.count_nonzero(e.split)))  # one that uses the most targets
    return p, game, X0, idx, eq


@pytest.fixture(scope="module", params=PRESETS)
def setup(request):
    return _setup(request.param)


def _independent_rollout(game, eq, X0, idx):
    """Agent-by-agent reference: each agent's own type's Riccati/tracking arrays, its own Ad, Bd."""
    tr = eq.tracking
    V = np.stack([game.cost_to_go(X0[i:i + 1], eq.mean_path, agent_types=idx[i:i + 1])[0] for i in range(len(X0))])
    ch = np.argmin(V, axis=1)
    K = game.steps
    X = np.empty((K + 1, *X0.shape))
    X[0] = X0
    for i in range(len(X0)):
        th, j = idx[i], ch[i]
        for k in range(K):
            u = -tr.gain[th, k, j] @ X[k, i] - tr.feedforward[th, k, j]
            X[k + 1, i] = game.Ad[th] @ X[k, i] + game.Bd[th] @ u
    return X


@pytest.mark.parametrize("mode", ["local", "full"])
def test_env_rollout_matches_equilibrium_rollout(setup, mode):
    _p, game, X0, idx, eq = setup
    assert game.n_types == 2 and not np.allclose(game.M[0], game.M[1])
    env = collective_choice_v0.parallel_env(game=game, equilibrium=eq, population=Empirical(X0), agent_types=idx,
                                            observation=mode, dtype=np.float64, action_bound=1e6)
    layout = ObservationLayout.from_env(env)
    assert layout.n_types == 2
    pol = MFGPolicy(eq, layout=layout)
    X, U, _R = rollout_env(pol, env, X0=X0)
    Xr, Ur = eq.rollout(X0, agent_types=idx)
    np.testing.assert_allclose(X, Xr, rtol=0, atol=1e-12)
    np.testing.assert_allclose(U, Ur, rtol=0, atol=1e-12)
    np.testing.assert_allclose(Xr, _independent_rollout(game, eq, X0, idx), rtol=0, atol=1e-10)


def test_policy_rollout_equals_equilibrium_rollout(setup):
    _p, game, X0, idx, eq = setup
    Xr, Ur = eq.rollout(X0, agent_types=idx)
    for pol in (MFGPolicy(eq), MFGPolicy(eq, agent_types=idx)):  # types from eq / given
        X, U = pol.rollout(X0, game=game)
        np.testing.assert_array_equal(X, Xr)
        np.testing.assert_array_equal(U, Ur)
    # other types (a permutation): the policy follows the types it is given, not the equilibrium's
    perm = idx[::-1].copy()
    X, _ = MFGPolicy(eq, agent_types=perm).rollout(X0, game=game)
    np.testing.assert_allclose(X, _independent_rollout(game, eq, X0, perm), rtol=0, atol=1e-10)
    assert not np.allclose(X, Xr)


def test_types_decoded_from_one_hot_gaussian_env():
    """Gaussian equilibrium (no agent types of its own): the policy reads θ_i from the observation."""
    p = nonuniform_preset("scalar_preferences")
    game = p.game(steps=20)
    eq = game.fixed_points(p.population())[0]
    idx = np.random.default_rng(1).permutation(np.r_[np.zeros(12, int), np.ones(18, int)])
    env = collective_choice_v0.parallel_env(n_agents=30, game=game, equilibrium=eq, population=p.population(),
                                            agent_types=idx, observation="local", dtype=np.float64,
                                            action_bound=1e6)
    pol = MFGPolicy(eq, layout=ObservationLayout.from_env(env))
    assert pol.agent_types is None
    for seed in (0, 1):
        X, _U, _ = rollout_env(pol, env, seed=seed)
        Xr, _ = eq.rollout(X[0], agent_types=idx)
        np.testing.assert_allclose(X, Xr, rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="agent_types"):
        MFGPolicy(eq).rollout(X[0], game=game)  # two types, none known


def test_mid_episode_rows_and_per_row_steps(setup):
    """A batch of independent rows at different steps (VecEnv-like): per-row k, types and fallback choice."""
    _p, game, X0, idx, eq = setup
    Xr, Ur = eq.rollout(X0, agent_types=idx)
    ks = np.arange(len(X0)) % game.steps
    rows = np.arange(len(X0))
    Xk = Xr[ks, rows]
    # k = 0 cost-to-go of the policy (backward recursion of track) equals the closed form of the game
    pol = MFGPolicy(eq, agent_types=idx)
    np.testing.assert_allclose(pol.values(0, X0), game.cost_to_go(X0, eq.mean_path, agent_types=idx),
                               rtol=1e-9, atol=1e-9)
    # a policy created mid-episode: the dynamic-programming fallback recovers the start choices on-path
    U = pol.control(ks, Xk)
    np.testing.assert_allclose(U, Ur[ks, rows], rtol=0, atol=1e-10)
    obs = pol.layout.encode(0, Xk, agent_types=idx)
    obs[:, game.n] = ks / game.steps
    pol2 = MFGPolicy(eq)
    np.testing.assert_allclose(pol2.act(obs), Ur[ks, rows], rtol=0, atol=1e-10)


def test_layouts_and_validation(setup):
    _p, game, X0, idx, eq = setup
    lay = ObservationLayout.for_mode("paper", game.n, game.l, game.steps, n_types=2)
    assert (lay.size, lay.type_start) == (2 * game.n + game.l + 1 + 2, 2 * game.n + game.l + 1)
    assert ObservationLayout.for_game(game).size == game.n + 1 + 2
    assert ObservationLayout.for_mode("paper", game.n, game.l, game.steps).n_types == 0
    obs = lay.encode(3, X0, agent_types=idx)
    np.testing.assert_array_equal(lay.decode_types(obs), idx)
    obs[0, lay.type_start:] = 0.5
    with pytest.raises(ValueError, match="one-hot"):
        lay.decode_types(obs)
    with pytest.raises(ValueError, match="agent_types"):
        MFGPolicy(eq, agent_types=np.full(len(X0), 5))
    pol = MFGPolicy(eq, agent_types=idx)
    with pytest.raises(ValueError, match="agent_types"):
        pol.control(0, X0[:5])
