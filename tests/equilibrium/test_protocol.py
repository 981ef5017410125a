"""The game / equilibrium protocol (equilibrium.protocol): one surface for both kinds of game.

The uniform game must behave as the one-type nonuniform game at the boundary, which is checked
against an independent construction: a NonuniformGame with the single AgentType (A, B, M) of the
uniform game gives the same costs, steps and equilibrium controls.
"""

import numpy as np
import pytest

from agents import MFGPolicy
from equilibrium import AgentType, Empirical, Game, Gaussian, NonuniformGame
from equilibrium.presets import preset
from equilibrium.protocol import GameMismatchError, check_same_game


@pytest.fixture(scope="module")
def pair():
    p = preset("scalar_binary")
    game = p.game(steps=20)
    one = NonuniformGame([AgentType(game.A, game.B, M=game.M)], game.targets, q=game.q, r=game.r, T=game.T,
                         steps=game.steps)
    pop = Gaussian(p.population().mean, p.population().cov)
    return game, one, pop


def test_uniform_game_is_the_one_type_game(pair):
    game, one, pop = pair
    assert game.n_types == one.n_types == 1
    np.testing.assert_array_equal(game.weights, one.weights)
    for a, b in zip(game.type_arrays, one.type_arrays, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-14)
    rng = np.random.default_rng(0)
    X0 = pop.sample(7, rng)
    zeros = np.zeros(7, dtype=int)
    np.testing.assert_array_equal(game.check_agent_types(None, 7), zeros)
    eq, eq1 = game.fixed_points(pop)[0], one.fixed_points(pop)[0]
    X, U = eq.rollout(X0)
    X1, U1 = eq1.rollout(X0, agent_types=zeros)
    np.testing.assert_allclose(X, X1, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(U, U1, rtol=1e-9, atol=1e-12)
    # the uniform game takes the same keyword arguments (types all 0) and computes the same numbers
    np.testing.assert_array_equal(game.cost(X, U, agent_types=zeros), game.cost(X, U))
    np.testing.assert_allclose(game.cost(X, U, agent_types=zeros), one.cost(X, U, agent_types=zeros), rtol=1e-12)
    np.testing.assert_array_equal(game.step(X0, U[0], agent_types=zeros), game.step(X0, U[0]))
    np.testing.assert_array_equal(eq.choice(X0, agent_types=zeros), eq1.choice(X0, agent_types=zeros))
    np.testing.assert_array_equal(eq.rollout(X0, agent_types=zeros)[0], X)
    with pytest.raises(ValueError, match="single type 0"):
        game.check_agent_types(np.ones(7, dtype=int), 7)
    with pytest.raises(ValueError, match="single type 0"):
        eq.rollout(X0, agent_types=np.ones(7, dtype=int))


@pytest.mark.parametrize("kind", ["uniform", "one_type"])
def test_choice_and_types_are_keyword_only(pair, kind):
    game, one, pop = pair
    g = game if kind == "uniform" else one
    eq = g.fixed_points(pop)[0]
    X0 = pop.sample(5, np.random.default_rng(1))
    types = np.zeros(5, dtype=int)
    choice = eq.choice(X0)
    with pytest.raises(TypeError):
        eq.rollout(X0, types)            # type indices passed positionally are not taken as choices
    with pytest.raises(TypeError):
        eq.rollout(X0, choice, types)
    with pytest.raises(TypeError):
        eq.control(0, X0, choice)
    with pytest.raises(TypeError):
        eq.choice(X0, types)
    with pytest.raises(TypeError):
        eq.cost_to_go(X0, types)
    with pytest.raises(TypeError):
        g.fixed_points(Empirical(X0), types)
    with pytest.raises(TypeError):
        g.cost(*eq.rollout(X0), None)
    pol = MFGPolicy(eq)
    with pytest.raises(TypeError):
        pol.control(0, X0, types)
    with pytest.raises(TypeError):
        pol.rollout(g, X0)               # Policy.rollout has Equilibrium.rollout's signature
    X, U = pol.rollout(X0, agent_types=types)
    Xe, Ue = eq.rollout(X0, choice=choice, agent_types=types)
    np.testing.assert_array_equal(X, Xe)
    np.testing.assert_array_equal(U, Ue)


def test_same_game_is_one_check(pair):
    game, one, _ = pair
    assert game.same_game(preset("scalar_binary").game(steps=20))
    assert not game.same_game(preset("scalar_binary").game(steps=21))
    assert not game.same_game(one) and not one.same_game(game)
    check_same_game(game, preset("scalar_binary").game(steps=20))
    with pytest.raises(ValueError, match="different game"):
        check_same_game(game, preset("scalar_binary").game(steps=21))
    with pytest.raises(GameMismatchError, match="NonuniformGame"):
        check_same_game(game, one)
    assert issubclass(GameMismatchError, TypeError) and issubclass(GameMismatchError, ValueError)


def test_game_protocol_members_exist_on_both(pair):
    game, one, _ = pair
    for name in ("n", "m", "l", "steps", "dt", "times", "n_types", "weights", "type_arrays", "check_agent_types",
                 "check_type_index", "step", "cost", "cost_parts", "terminal_distance2", "fixed_points", "same_game"):
        assert hasattr(game, name) and hasattr(one, name), name
    assert isinstance(game, Game)
