"""The batched pieces of the vector deviation env against their one-population references.

* ``deviator_best_responses`` (C deviators of C independent episodes, given only the others' sums) against
  ``best_responses(trajectories=(X, U), agents=[d])`` on each episode's full N-agent trajectories;
* ``Game.cost`` / ``NonuniformGame.cost`` with one mean path per agent against the (K+1, n) form per agent;
* ``population_sum_paths`` (closed form) against the sums of ``Equilibrium.rollout``.
"""

from __future__ import annotations

import numpy as np
import pytest

from equilibrium.oracle import best_responses, deviator_best_responses, population_sum_paths
from equilibrium.presets import preset
from equilibrium.presets_nonuniform import nonuniform_preset


def episodes(nonuniform: bool, C=5, N=7, steps=15, seed=0):
    p = nonuniform_preset("scalar_preferences") if nonuniform else preset("paper_three_targets")
    game, pop = p.game(steps=steps), p.population()
    eq = game.fixed_points(pop)[0]
    rng = np.random.default_rng(seed)
    X0 = np.stack([pop.sample(N, rng) for _ in range(C)])
    types = rng.choice(game.n_types, size=(C, N), p=game.weights) if nonuniform else None
    d = rng.integers(N, size=C)
    return game, eq, X0, types, d


@pytest.mark.parametrize("nonuniform", [False, True])
def test_batched_oracle_equals_the_per_episode_oracle(nonuniform):
    game, eq, X0, types, d = episodes(nonuniform)
    C, N = X0.shape[:2]
    rng = np.random.default_rng(1)
    Xd, Ud, S, ref = [], [], [], []
    for c in range(C):  # reference: each episode's whole population, the deviator perturbed
        kw = {} if types is None else {"agent_types": types[c]}
        X, U = eq.rollout(X0[c], **kw)
        U = U.copy()
        U[:, d[c]] += rng.normal(scale=0.5, size=U[:, d[c]].shape)  # the deviator plays something else
        Xn = X.copy()
        for k in range(game.steps):  # its own trajectory under those controls
            step = game.step(Xn[k], U[k]) if types is None else game.step(Xn[k], U[k], agent_types=types[c])
            Xn[k + 1, d[c]] = step[d[c]]
        ref.append(best_responses(game, trajectories=(Xn, U), agents=[d[c]], **kw))
        Xd.append(Xn[:, d[c]])
        Ud.append(U[:, d[c]])
        S.append(Xn.sum(axis=1) - Xn[:, d[c]])
    Xd, Ud, S = np.stack(Xd, 1), np.stack(Ud, 1), np.stack(S, 1)
    tkw = {} if types is None else {"agent_types": types[np.arange(C), d]}
    got = deviator_best_responses(game, Xd, Ud, S, N, **tkw)
    for c, r in enumerate(ref):
        scale = abs(r.equilibrium_cost[0])
        assert got.equilibrium_cost[c] == pytest.approx(r.equilibrium_cost[0], rel=1e-12)
        assert got.best_response_cost[c] == pytest.approx(r.best_response_cost[0], rel=1e-12)
        assert abs(got.eps[c] - r.eps[0]) <= 1e-12 * scale
        assert got.best_response_target[c] == r.best_response_target[0]
    assert np.all(got.eps > 0)  # the perturbed deviators can gain: the comparison is not of zeros
    with pytest.raises(ValueError, match="others_sum"):
        deviator_best_responses(game, Xd, Ud, S[:-1], N, **tkw)


@pytest.mark.parametrize("nonuniform", [False, True])
def test_cost_with_one_mean_path_per_agent(nonuniform):
    game, eq, X0, types, _ = episodes(nonuniform, C=1, N=6)
    kw = {} if types is None else {"agent_types": types[0]}
    X, U = eq.rollout(X0[0], **kw)
    means = np.random.default_rng(2).normal(size=X.shape)
    batched = game.cost(X, U, mean=means, **kw)
    for i in range(X.shape[1]):
        one = {} if types is None else {"agent_types": types[0][i:i + 1]}
        assert batched[i] == pytest.approx(game.cost(X[:, i:i + 1], U[:, i:i + 1], mean=means[:, i], **one)[0],
                                           rel=1e-13)
    with pytest.raises(ValueError, match="per-agent mean"):
        game.cost(X, U, mean=means[:, :-1], **kw)


@pytest.mark.parametrize("nonuniform", [False, True])
def test_population_sums_in_closed_form(nonuniform):
    _, eq, X0, types, _ = episodes(nonuniform, C=4, N=9)
    C, N, n = X0.shape
    flat = X0.reshape(C * N, n)
    choice = (eq.choice(flat) if types is None else eq.choice(flat, agent_types=types.ravel())).reshape(C, N)
    got = population_sum_paths(eq, X0, choice=choice, agent_types=types)
    for c in range(C):
        X, _ = eq.rollout(X0[c]) if types is None else eq.rollout(X0[c], agent_types=types[c])
        ref = X.sum(axis=1)
        np.testing.assert_allclose(got[:, c], ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
