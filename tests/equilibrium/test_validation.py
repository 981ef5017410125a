"""Bad input raises ValueError / TypeError naming the argument; uncontrollable (A, B) warns."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from equilibrium import Empirical, Game, Gaussian, GaussianMixture, UncontrollableWarning
from equilibrium.presets import preset

A2, B2 = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
P2 = np.array([[-1.0, 0.0], [1.0, 0.0]])
GOOD = dict(A=A2, B=B2, targets=P2, q=1.0, r=1.0, M=10.0, T=1.0, steps=5)


def _game(**kw):
    return Game(**{**GOOD, **kw})


@pytest.mark.parametrize("kw,exc,name", [
    (dict(A=np.zeros((2, 3))), ValueError, "A"),
    (dict(A=np.zeros((2, 2, 1))), ValueError, "A"),
    (dict(A=[[np.nan, 0.0], [0.0, 0.0]]), ValueError, "A"),
    (dict(A=[[np.inf, 0.0], [0.0, 0.0]]), ValueError, "A"),
    (dict(A="matrix"), TypeError, "A"),
    (dict(A=[[0.0, 1.0], [0.0]]), TypeError, "A"),
    (dict(B=np.zeros((3, 1))), ValueError, "B"),
    (dict(B=[[0.0], [1.0, 2.0]]), TypeError, "B"),
    (dict(B="b"), TypeError, "B"),
    (dict(targets=[[0.0, 1.0], [2.0]]), TypeError, "targets"),
    (dict(targets=[["x", 1.0], [2.0, 0.0]]), TypeError, "targets"),
    (dict(B=np.zeros((2, 0))), ValueError, "B"),
    (dict(B=[[0.0], [np.nan]]), ValueError, "B"),
    (dict(targets=np.zeros((2, 3))), ValueError, "targets"),
    (dict(targets=np.zeros((0, 2))), ValueError, "targets"),
    (dict(targets=[]), ValueError, "targets"),
    (dict(targets=[[0.0, np.inf], [1.0, 0.0]]), ValueError, "targets"),
    (dict(q=-0.1), ValueError, "q"),
    (dict(q=np.nan), ValueError, "q"),
    (dict(q="1"), TypeError, "q"),
    (dict(r=0.0), ValueError, "r"),
    (dict(r=-1.0), ValueError, "r"),
    (dict(r=np.inf), ValueError, "r"),
    (dict(M=0.0), ValueError, "M"),
    (dict(M=-3.0), ValueError, "M"),
    (dict(T=0.0), ValueError, "T"),
    (dict(T=-1.0), ValueError, "T"),
    (dict(T=np.nan), ValueError, "T"),
    (dict(steps=0), ValueError, "steps"),
    (dict(steps=-4), ValueError, "steps"),
    (dict(steps=2.5), ValueError, "steps"),
    (dict(steps="10"), TypeError, "steps"),
    (dict(steps=True), TypeError, "steps"),
    (dict(steps=None), TypeError, "steps"),
])
def test_game_rejects_bad_arguments(kw, exc, name):
    with pytest.raises(exc, match=rf"\b{name}\b"):
        _game(**kw)


def test_game_accepts_boundary_values_and_integral_floats():
    g = _game(q=0.0, steps=5.0)
    assert g.steps == 5 and isinstance(g.steps, int) and g.q == 0.0
    g = Game(0.5, 1.0, [-1.0, 1.0], steps=3)  # scalar system, 1-D targets for n = 1
    assert (g.n, g.m, g.l) == (1, 1, 2)


def test_game_is_frozen():
    g = _game()
    with pytest.raises(AttributeError):
        g.q = 2.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        g.A[0, 0] = 5.0


def test_uncontrollable_warns_and_controllable_does_not():
    with pytest.warns(UncontrollableWarning, match="controllab"):
        Game(np.eye(2), [[1.0], [1.0]], P2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _game()
        Game(np.eye(2), [[1.0], [1.0]], P2, check_controllable=False)


@pytest.mark.parametrize("call,exc,name", [
    (lambda g: g.mean_path([0.0, 0.0], [0.5, 0.3, 0.2]), ValueError, "split"),
    (lambda g: g.mean_path([0.0, 0.0], [np.nan, 1.0]), ValueError, "split"),
    (lambda g: g.mean_path([0.0, 0.0, 0.0], [0.5, 0.5]), ValueError, "xbar0"),
    (lambda g: g.track(np.zeros((5, 2))), ValueError, "path"),
    (lambda g: g.track(np.zeros((6, 3))), ValueError, "path"),
    (lambda g: g.track(np.full((6, 2), np.nan)), ValueError, "path"),
    (lambda g: g.cost(np.zeros((6, 3, 2)), np.zeros((4, 3, 1))), ValueError, "U"),
    (lambda g: g.cost(np.zeros((6, 3, 2)), np.zeros((5, 2, 1))), ValueError, "U"),
    (lambda g: g.cost(np.zeros((6, 3, 2)), np.zeros((5, 3, 2))), ValueError, "U"),
    (lambda g: g.cost(np.zeros((5, 3, 2)), np.zeros((5, 3, 1))), ValueError, "X"),
    (lambda g: g.cost(np.zeros((6, 3, 3)), np.zeros((5, 3, 1))), ValueError, "X"),
    (lambda g: g.cost(np.zeros((6, 2)), np.zeros((5, 1))), ValueError, "X"),
    (lambda g: g.cost(np.full((6, 3, 2), np.nan), np.zeros((5, 3, 1))), ValueError, "X"),
    (lambda g: g.cost(np.zeros((6, 3, 2)), np.zeros((5, 3, 1)), mean=np.zeros((5, 2))), ValueError, "mean"),
    (lambda g: g.cost_parts(np.zeros((6, 3, 2)), np.zeros((5, 3, 1)), mean=np.zeros((6, 1))), ValueError, "mean"),
])
def test_game_methods_reject_bad_arguments(call, exc, name):
    with pytest.raises(exc, match=rf"\b{name}\b"):
        call(_game())


@pytest.mark.parametrize("make,exc,name", [
    (lambda: Gaussian([0.0, np.nan], np.eye(2)), ValueError, "mean"),
    (lambda: Gaussian([[0.0, 1.0]], np.eye(2)), ValueError, "mean"),
    (lambda: Gaussian([0.0, 0.0], [[1.0, 0.5], [0.0, 1.0]]), ValueError, "cov"),
    (lambda: Gaussian([0.0, 0.0], [[1.0, 2.0], [2.0, 1.0]]), ValueError, "cov"),
    (lambda: Gaussian([0.0, 0.0], -np.eye(2)), ValueError, "cov"),
    (lambda: Gaussian([0.0, 0.0], np.eye(3)), ValueError, "cov"),
    (lambda: Gaussian([0.0, 0.0], [[np.inf, 0.0], [0.0, 1.0]]), ValueError, "cov"),
    (lambda: Empirical(np.zeros(3)), ValueError, "X0"),
    (lambda: Empirical(np.zeros((0, 2))), ValueError, "X0"),
    (lambda: Empirical([[0.0, np.nan]]), ValueError, "X0"),
    (lambda: GaussianMixture([0.5, 0.6], np.zeros((2, 2)), np.stack([np.eye(2)] * 2)), ValueError, "weights"),
    (lambda: GaussianMixture([-0.5, 1.5], np.zeros((2, 2)), np.stack([np.eye(2)] * 2)), ValueError, "weights"),
    (lambda: GaussianMixture([0.5, 0.5], np.zeros((3, 2)), np.stack([np.eye(2)] * 2)), ValueError, "means"),
    (lambda: GaussianMixture([0.5, 0.5], np.zeros((2, 2)), np.stack([np.eye(2)] * 3)), ValueError, "covs"),
    (lambda: GaussianMixture([0.5, 0.5], np.zeros((2, 2)), np.stack([np.eye(2), -np.eye(2)])), ValueError, "cov"),
])
def test_populations_reject_bad_arguments(make, exc, name):
    with pytest.raises(exc, match=rf"\b{name}\b"):
        make()


def test_scalar_covariance_and_psd_tolerance():
    g = Gaussian([0.0, 1.0], 2.0)
    np.testing.assert_array_equal(g.cov, 2.0 * np.eye(2))
    Gaussian([0.0, 0.0], [[1.0, 1.0], [1.0, 1.0]])  # singular PSD is fine


def test_population_dimension_mismatch_names_the_dimension():
    game = _game()
    with pytest.raises(ValueError, match="dimension"):
        game.fixed_points(Gaussian([0.0, 0.0, 0.0], np.eye(3)))
    with pytest.raises(ValueError, match="dimension"):
        game.fixed_points(Empirical(np.zeros((4, 1))))
    with pytest.raises(TypeError, match="population"):
        game.fixed_points([[0.0, 0.0]])


def test_equilibrium_methods_reject_bad_states():
    p = preset("scalar_binary")
    game = p.game()
    eq = game.fixed_points(p.population())[0]
    with pytest.raises(ValueError, match="X0"):
        eq.choice(np.zeros((3, 2)))
    with pytest.raises(ValueError, match="X0"):
        eq.rollout(np.zeros(3))


def test_preset_errors_name_the_problem():
    with pytest.raises(ValueError, match="unknown preset"):
        preset("paper_binray")
    with pytest.raises(ValueError, match="override"):
        preset("paper_binary").game(bogus=1)
