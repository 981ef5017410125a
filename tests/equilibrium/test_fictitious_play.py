"""Tests of model-based fictitious play (equilibrium.fictitious_play).

References: the exhaustive fixed points of ``fixed_points`` (Theorem theorem:fixed1 counting) for the
mean-field best response; for the finite-N best response, an independent least-squares solve of
each agent's best response against the others' final trajectories (its gain must vanish).
"""

from __future__ import annotations

import numpy as np
import pytest

from equilibrium import Empirical, Game
from equilibrium.fictitious_play import fictitious_play
from equilibrium.presets import preset
from equilibrium.presets_nonuniform import nonuniform_preset


def assert_on_fixed_point(game, X0, eq, **kw):
    eqs = game.fixed_points(Empirical(X0), **kw)
    d = [max(np.max(np.abs(e.split - eq.split)), np.max(np.abs(e.mean_path - eq.mean_path))) for e in eqs]
    assert min(d) <= 1e-6, f"FP split {eq.split} is not a fixed point: {[e.split for e in eqs]}"


@pytest.mark.parametrize("N,seed", [(10, 0), (40, 1), (100, 0)])
def test_mean_field_fp_lands_on_an_equilibrium(N, seed):
    p = preset("paper_binary")
    game = p.game(steps=40)
    X0 = p.population().sample(N, np.random.default_rng(seed))
    r = fictitious_play(game, X0, iterations=60)
    assert r.equilibrium is not None, r.message
    assert_on_fixed_point(game, X0, r.equilibrium)
    # the landed policy is the equilibrium law: its exploitability is the equilibrium's
    from equilibrium import exploitability
    np.testing.assert_allclose(r.final.eps, exploitability(game, r.equilibrium, X0),
                               atol=1e-10 * r.final.mean_cost)
    c = r.curve
    assert c["mean_eps"].shape == c["iteration"].shape == (r.landed_iteration,)
    assert c["br_split"].shape == (r.landed_iteration, 2)
    assert np.all(c["mean_eps"] >= 0)


def test_mean_field_fp_lands_from_other_beliefs_on_other_equilibria():
    """Three equilibria at N = 100 on this draw; beliefs aimed at each target land on equilibria."""
    p = preset("paper_binary")
    game = p.game(steps=40)
    X0 = p.population().sample(100, np.random.default_rng(0))
    splits = set()
    for side in (-1.0, 1.0):
        init = game.mean_path(X0.mean(axis=0), np.array([0.5 - side / 2, 0.5 + side / 2]))
        r = fictitious_play(game, X0, iterations=60, initial_path=init)
        assert r.equilibrium is not None, r.message
        assert_on_fixed_point(game, X0, r.equilibrium)
        splits.add(tuple(r.equilibrium.split))
    assert len(splits) == 2


def test_mean_field_fp_nonuniform():
    p = nonuniform_preset("paper_binary_preferences")
    game = p.game(steps=25)
    rng = np.random.default_rng(2)
    X0 = p.population().sample(30, rng)
    types = rng.choice(game.n_types, size=30, p=game.weights)
    r = fictitious_play(game, X0, iterations=60, agent_types=types)
    assert r.equilibrium is not None, r.message
    eqs = game.fixed_points(Empirical(X0), agent_types=types)
    d = [max(np.max(np.abs(e.split - r.equilibrium.split)), np.max(np.abs(e.mean_path - r.equilibrium.mean_path)))
         for e in eqs]
    assert min(d) <= 1e-6


def test_finite_n_fp_reaches_a_nash_equilibrium_brute_force():
    A = np.array([[0.2, 1.0], [-0.5, 0.1]])
    B = np.array([[0.0], [1.0]])
    game = Game(A, B, targets=[[-2.0, 0.0], [2.0, 0.5]], q=3.0, r=0.7, M=20.0, T=1.0, steps=8)
    X0 = np.random.default_rng(4).normal(size=(5, 2))
    r = fictitious_play(game, X0, iterations=80, best_response="finite_n")
    assert r.landed_iteration is not None, r.message
    X = r.final.states
    K, m, N = game.steps, game.m, X0.shape[0]
    for i in range(N):
        # least squares over agent i's controls with the others' final trajectories fixed
        S = X.sum(axis=1) - X[:, i]
        cols = np.zeros((K + 1, 2, K * m))
        for c in range(K * m):
            s, a = divmod(c, m)
            v = game.Bd[:, a]
            for k in range(s + 1, K + 1):
                cols[k, :, c] = v
                v = game.Ad @ v
        free = [X0[i]]
        for _ in range(K):
            free.append(game.Ad @ free[-1])
        free = np.array(free)
        w = np.sqrt(0.5 * game.q * game.dt)
        best = np.inf
        for p in game.targets:
            rows = [w * (1 - 1 / N) * cols[k] for k in range(K)]
            rhs = [-w * ((1 - 1 / N) * free[k] - S[k] / N) for k in range(K)]
            rows += [np.sqrt(0.5 * game.r * game.dt) * np.eye(K * m), np.sqrt(0.5 * game.M) * cols[K]]
            rhs += [np.zeros(K * m), -np.sqrt(0.5 * game.M) * (free[K] - p)]
            Am, b = np.vstack(rows), np.concatenate(rhs)
            u, *_ = np.linalg.lstsq(Am, b, rcond=None)
            best = min(best, float(np.sum((Am @ u - b) ** 2)))
        J = r.final.realized_cost[i]
        assert J - best <= 1e-9 * J


def test_bad_input():
    p = preset("paper_binary")
    game = p.game(steps=10)
    X0 = p.population().sample(5, np.random.default_rng(0))
    with pytest.raises(ValueError, match="best_response"):
        fictitious_play(game, X0, best_response="exact")
    with pytest.raises(ValueError, match="iterations"):
        fictitious_play(game, X0, iterations=0)
    with pytest.raises(ValueError, match="initial_path"):
        fictitious_play(game, X0, initial_path=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="N >= 2"):
        fictitious_play(game, X0[:1])
