"""Completeness diagnostic of the multi-start Newton search for Gaussian nonuniform populations.

The Gaussian search is not certified (``complete`` is False); these families have their answer
known by other means, and the default starts must find all of it:

* identical types, equal or unequal weights: the uniform game's equilibria (equilibrium.Game,
  a dense scan of the split map bracketed and refined by Brent's method);
* two quadric types: the certified exhaustive search on large Empirical populations placed at the
  Gaussian's quantiles (types interleaved, independent of the state), whose equilibria converge
  to the Gaussian's. A Gaussian equilibrium missed by the starts would leave an Empirical cluster
  with no Gaussian counterpart. (Finite-N equilibria need not exist near an unstable mean-field
  equilibrium, so only the stable Gaussian ones are required to have an Empirical counterpart.)
"""

import numpy as np
import pytest
from scipy import special

from equilibrium import AgentType, Empirical, Game, Gaussian, NonuniformGame

POP = Gaussian([0.1], [[0.25]])
TARGETS = [[-1.0], [1.0]]


def _dist(a, b):
    return float(np.max(np.abs(a.mean_path - b.mean_path)))


def _coverage_is_consistent(eqs):
    cov = eqs.coverage
    assert eqs.complete is False and cov is not None
    assert len(cov.hits) == len(eqs) and all(h >= 1 for h in cov.hits)
    assert cov.n_reached == sum(cov.hits) <= cov.n_starts
    assert "not certified complete" in eqs.message and "Good-Turing" in eqs.message


@pytest.mark.parametrize("q", [2.0, 4.0, 6.0])
@pytest.mark.parametrize("weights", [(0.5, 0.5), (0.2, 0.8)])
def test_identical_types_default_starts_find_the_uniform_games_equilibria(q, weights):
    ug = Game([[0.0]], [[1.0]], TARGETS, q=q, r=1.0, M=20.0, T=1.0, steps=20)
    truth = ug.fixed_points(POP)
    types = [AgentType(A=[[0.0]], B=[[1.0]], M=20.0, weight=w) for w in weights]
    ng = NonuniformGame(types, TARGETS, q=q, r=1.0, T=1.0, steps=20)
    for options in ({}, {"uniform_starts": False}):   # the lattice starts alone too, not only the answer
        found = ng.fixed_points(POP, **options)
        _coverage_is_consistent(found)
        assert len(found) == len(truth)
        for e in truth:
            assert min(_dist(e, f) for f in found) <= 1e-7 * max(1.0, float(np.max(np.abs(e.mean_path))))
    assert len(truth) in (1, 3)


@pytest.mark.parametrize("q", [4.0, 5.0])
def test_quadric_types_default_starts_match_the_large_N_exhaustive_search(q):
    types = [AgentType(A=[[0.0]], B=[[1.0]], M=[0.5, 20.0], weight=0.3),
             AgentType(A=[[0.0]], B=[[1.0]], M=[20.0, 8.0], weight=0.7)]
    game = NonuniformGame(types, TARGETS, q=q, r=1.0, T=1.0, steps=20)
    gauss = game.fixed_points(POP)
    _coverage_is_consistent(gauss)
    assert len(gauss) == 3
    N = 80
    X0 = (0.1 + 0.5 * special.ndtri((np.arange(N) + 0.5) / N))[:, None]
    a = np.where(np.arange(N) % 10 < 3, 0, 1)
    emp = game.fixed_points(Empirical(X0), agent_types=a, allow_empty=True)
    assert emp.complete is True and len(emp) >= 2
    for e in emp:                         # no Empirical cluster without a Gaussian counterpart
        assert min(_dist(e, f) for f in gauss) <= 0.05
    for f in gauss:
        if f.stability < 1:
            assert min(_dist(e, f) for e in emp) <= 0.05
