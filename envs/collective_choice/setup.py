"""What both environments are built from: (game, population, N, agent types, equilibrium), resolved once.

``collective_choice_v0`` and ``collective_choice/Deviation-v0`` take the same arguments for the
game (``game=`` or ``preset=``, else the equilibrium's game or ``DEFAULT_PRESET``), the population
(default: the equilibrium's, else the preset's), N and the agents' types; both may need the
equilibria of the population. The constructors call the functions here instead of solving fixed
points inline; every game follows :mod:`equilibrium.protocol`, so nothing below asks whether the
game is uniform (a uniform game is the one-type game).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from equilibrium import Empirical, Equilibrium, Gaussian, GaussianMixture
from equilibrium._validation import _to_float
from equilibrium.game import Game
from equilibrium.nonuniform import NonuniformGame
from equilibrium.presets import DEFAULT_PRESET
from equilibrium.presets import preset as get_preset
from equilibrium.protocol import check_same_game

__all__ = ["EnvSetup", "agent_types_for", "check_bound", "check_dtype", "proportional_types", "resolve_setup",
           "solve_equilibria"]


class EnvSetup(NamedTuple):
    """The resolved inputs of an env: the game, the population, N, the preset the game came from (or
    None), the equilibrium given to the env (checked to be of ``game``, or None) and the fixed initial
    states (X0 given, or an Empirical population's; else None)."""

    game: Game | NonuniformGame
    population: Empirical | Gaussian | GaussianMixture
    n_agents: int
    preset: object | None
    equilibrium: Equilibrium | None
    X0: np.ndarray | None


def resolve_setup(n_agents=None, *, game=None, preset=None, population=None, equilibrium=None,
                  X0=None, min_agents: int = 1) -> EnvSetup:
    """Resolve the game, the population and N from the env arguments (module docstring).

    N is ``n_agents``, else ``len(X0)`` (fixed initial states; an Empirical population's X0), else
    the preset's; ``n_agents`` must agree with X0 / the Empirical population when both are given.
    """
    if game is not None and preset is not None:
        raise ValueError(f"give either game or preset, not both (got game={game!r}, preset={preset!r})")
    if equilibrium is not None and not isinstance(equilibrium, Equilibrium):
        raise TypeError(f"equilibrium must be an equilibrium.Equilibrium, got {type(equilibrium).__name__}")
    pre = None
    if game is None:
        if equilibrium is not None and preset is None:
            game = equilibrium.game
        else:
            pre = get_preset(DEFAULT_PRESET if preset is None else preset)
            game = pre.game()
    if not isinstance(game, Game | NonuniformGame):
        raise TypeError(f"game must be an equilibrium.Game or equilibrium.NonuniformGame, got {type(game).__name__}")
    if equilibrium is not None:
        check_same_game(game, equilibrium.game)
    if population is None:
        if equilibrium is not None:
            population = equilibrium.population
        elif pre is not None:
            population = pre.population()
        else:
            raise ValueError("population is required with a custom game (e.g. equilibrium.Gaussian(mean, cov) "
                             "or equilibrium.Empirical(X0))")
    if not isinstance(population, Empirical | Gaussian | GaussianMixture):
        raise TypeError("population must be equilibrium.Empirical, Gaussian or GaussianMixture, got "
                        f"{type(population).__name__}")
    if population.n != game.n:
        raise ValueError(f"population has state dimension {population.n}, the game has n = {game.n}")
    def bad_n(n):
        return ValueError(f"n_agents must be an integer >= {min_agents}"
                          + (" (the deviator and the others)" if min_agents > 1 else "") + f", got {n!r}")
    if n_agents is not None and (isinstance(n_agents, bool) or not isinstance(n_agents, int | np.integer)
                                 or n_agents < min_agents):
        raise bad_n(n_agents)
    if X0 is None and isinstance(population, Empirical):
        X0 = population.X0
    if X0 is not None:
        X0 = game._check_states(X0)
        if n_agents is not None and n_agents != X0.shape[0]:
            where = "the Empirical population holds" if isinstance(population, Empirical) else "X0 holds"
            raise ValueError(f"n_agents = {n_agents} but {where} {X0.shape[0]} agents; agent i starts at X0[i], "
                             "so n_agents must equal len(X0)")
        n_agents = X0.shape[0]
    if n_agents is None:
        if pre is None:
            raise ValueError("n_agents is required unless the game comes from a preset or the population "
                             "is Empirical (or X0 is given)")
        n_agents = pre.n_agents
    if n_agents < min_agents:
        raise bad_n(n_agents)
    return EnvSetup(game, population, int(n_agents), pre, equilibrium, X0)


def proportional_types(weights, n_agents: int) -> np.ndarray:
    """(N,) type indices in contiguous blocks with counts N·w_θ rounded by largest remainders.

    The default assignment of a NonuniformGame's types to the env's agents: agents 0 … c_0 − 1 are of
    type 0, the next c_1 of type 1, …, with Σ c_θ = N and |c_θ − N w_θ| < 1.
    """
    w = np.asarray(weights, dtype=float)
    raw = w * n_agents
    counts = np.floor(raw).astype(int)
    rest = n_agents - counts.sum()
    order = np.argsort(-(raw - counts), kind="stable")
    counts[order[:rest]] += 1
    return np.repeat(np.arange(w.size), counts)


def agent_types_for(setup: EnvSetup, agent_types=None, *, default=None) -> np.ndarray | None:
    """(N,) the agents' types, read-only, or None when they are drawn at every reset.

    Given ``agent_types`` are checked (and must equal an Empirical equilibrium's own). Else: the
    equilibrium's own types of these N agents; all 0 in a one-type game; required for an Empirical
    population of several types; else ``default(game, N)`` (None: drawn per episode).
    """
    game, N, eq = setup.game, setup.n_agents, setup.equilibrium
    eq_types = getattr(eq, "agent_types", None)
    if agent_types is not None:
        types = game.check_agent_types(agent_types, N)
        if eq_types is not None and eq_types.size == N and not np.array_equal(eq_types, types):
            raise ValueError("agent_types differ from those of the (Empirical) equilibrium given")
    elif eq_types is not None and eq_types.size == N:
        types = np.array(eq_types, dtype=np.int64)
    elif game.n_types == 1:
        types = np.zeros(N, dtype=np.int64)
    elif isinstance(setup.population, Empirical):
        raise ValueError(f"agent_types (N,) is required with an Empirical population of a game with {game.n_types} "
                         "types (each agent's type is part of the population)")
    elif default is None:
        return None
    else:
        types = np.asarray(default(game, N), dtype=np.int64)
    types.setflags(write=False)
    return types


def solve_equilibria(game, population, *, agent_types=None, allow_empty: bool = False):
    """``game.fixed_points(population)``, sorted by social cost (the types count for an Empirical
    population only: a distribution's equilibrium does not depend on which agent has which type)."""
    types = agent_types if isinstance(population, Empirical) else None
    return game.fixed_points(population, agent_types=types, allow_empty=allow_empty)


def check_dtype(dtype) -> np.dtype:
    """The spaces' dtype: float32 or float64 (the simulation itself is always float64)."""
    dtype = np.dtype(dtype)
    if dtype not in (np.dtype(np.float32), np.dtype(np.float64)):
        raise ValueError(f"dtype must be float32 or float64, got {dtype}")
    return dtype


def check_bound(value, m: int, name: str) -> np.ndarray:
    """(m,) float64 from a positive finite scalar or (m,) array (an action bound or scale)."""
    arr = _to_float(value, name)
    if arr.shape not in ((), (1,), (m,)):
        raise ValueError(f"{name} must be positive and finite (scalar or ({m},)), got shape {arr.shape}")
    bound = np.broadcast_to(arr, (m,)).copy()
    if not np.all(np.isfinite(bound)) or np.any(bound <= 0):
        raise ValueError(f"{name} must be positive and finite (scalar or ({m},)), got {value!r}")
    return bound
