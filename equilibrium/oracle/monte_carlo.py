"""Interim ε by Monte Carlo over the others' draws, the check of the closed form (:mod:`equilibrium.oracle`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validation import as_scalar
from ..nonuniform import NonuniformGame
from ._checks import _check_n_agents
from .interim import interim_exploitability


@dataclass(frozen=True, eq=False)
class InterimEstimate:
    """Monte Carlo estimates over the others' initial states (common random numbers).

    Attributes (P own states):
        equilibrium_cost, equilibrium_cost_se: (P,) mean and standard error of J_i(eq plan).
        best_response_cost, best_response_cost_se: (P,) of J_i(interim best-response plan).
        gain, gain_se: (P,) of the paired difference J_i(eq plan) − J_i(best-response plan), an
            unbiased estimate of the interim ε.
        samples: number of draws of the N − 1 others.
    """

    equilibrium_cost: np.ndarray
    equilibrium_cost_se: np.ndarray
    best_response_cost: np.ndarray
    best_response_cost_se: np.ndarray
    gain: np.ndarray
    gain_se: np.ndarray
    samples: int


def interim_monte_carlo(game, eq, x0, n_agents: int, rng: np.random.Generator, *, samples: int = 1000,
                        population=None, others_mean=None, agent_types=None) -> InterimEstimate:
    """Monte Carlo version of :func:`interim_exploitability` (independent of its closed form).

    Each sample draws the N − 1 others' initial states from P0 (``population.sample``), rolls them
    out under ``eq``'s laws, and evaluates agent i's cost with ``Game.cost_parts`` against the
    realized mean (agent i included) for two plans fixed beforehand: the equilibrium plan and the
    interim best-response plan of :func:`interim_exploitability`. Both use the same draws (common
    random numbers), so ``gain`` has a small standard error. ``population`` (default
    ``eq.population``) must have a ``sample(size, rng)`` method; ``others_mean`` is passed on to
    :func:`interim_exploitability` (for populations without exact basin moments).

    NonuniformGame: ``agent_types`` (P,) are the own states' types; each sample also draws the
    others' types i.i.d. with the game's weights (``rng.choice``, before their states), they play
    their per-type laws and agent i's cost uses its own type's terminal weights.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    samples = as_scalar(samples, "samples", low=2, integer=True)
    N = _check_n_agents(n_agents)
    pop = eq.population if population is None else population
    if not hasattr(pop, "sample"):
        raise TypeError(f"population must have a sample(size, rng) method, got {type(pop).__name__}")
    res = interim_exploitability(game, eq, x0, N, population=population, others_mean=others_mean,
                                 return_trajectories=True, agent_types=agent_types)
    x0 = res.best_response_states[0]
    Xe, Ue = eq.rollout(x0, agent_types=res.agent_types)
    nonuniform = isinstance(game, NonuniformGame)  # only then are the others' types drawn (rng stream)
    plans = [(Xe, Ue), (res.best_response_states, res.best_response_controls)]
    P = x0.shape[0]
    costs = np.empty((2, samples, P))
    for s in range(samples):
        types_o = rng.choice(game.n_types, size=N - 1, p=game.weights) if nonuniform else None
        Xo, _ = eq.rollout(pop.sample(N - 1, rng), agent_types=types_o)
        S = Xo.sum(axis=1)
        for a, (Xp, Up) in enumerate(plans):
            for p in range(P):
                mean = (S + Xp[:, p]) / N
                own = None if res.agent_types is None else res.agent_types[p:p + 1]
                parts = game.cost_parts(Xp[:, p:p + 1], Up[:, p:p + 1], mean=mean, agent_types=own)
                costs[a, s, p] = parts["social"][0] + parts["control"][0] + parts["terminal"][0]
    gain = costs[0] - costs[1]
    se = np.sqrt(samples)
    return InterimEstimate(
        equilibrium_cost=costs[0].mean(0), equilibrium_cost_se=costs[0].std(0, ddof=1) / se,
        best_response_cost=costs[1].mean(0), best_response_cost_se=costs[1].std(0, ddof=1) / se,
        gain=gain.mean(0), gain_se=gain.std(0, ddof=1) / se, samples=samples)
