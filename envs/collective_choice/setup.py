"""What both environments are built from: (game, population, N, X0, agent types, equilibrium), resolved once.

``collective_choice_v0`` and ``collective_choice/Deviation-v0`` take the same arguments for the
game (``game=`` or ``preset=``, else the equilibrium's game or ``DEFAULT_PRESET``), the population
(default: the equilibrium's, else the preset's), N, the initial states and the agents' types; both
may need the equilibria of the population. Each constructor makes one :func:`resolve_setup` call,
which returns an :class:`EnvSetup` holding all of them; the fixed points are solved on the first
access to ``setup.equilibrium`` / ``setup.equilibria`` (only when the env needs them), never inline
in a constructor. Every game follows :mod:`equilibrium.protocol`, so nothing below asks whether the
game is uniform (a uniform game is the one-type game).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cached_property
from typing import NamedTuple

import numpy as np

from equilibrium import Empirical, Equilibrium, Gaussian, GaussianMixture
from equilibrium._validation import _to_float
from equilibrium.game import Game
from equilibrium.nonuniform import NonuniformGame
from equilibrium.presets import DEFAULT_PRESET
from equilibrium.presets import preset as get_preset
from equilibrium.protocol import check_same_game

__all__ = ["EnvInputs", "EnvSetup", "agent_types_for", "check_bound", "check_dtype", "proportional_types",
           "resolve_setup", "solve_equilibria"]


class EnvInputs(NamedTuple):
    """The game, the population, N, the preset the game came from (or None), the equilibrium given to
    the env (checked to be of ``game``, or None) and the fixed initial states (X0 given, or an Empirical
    population's; else None): what :func:`resolve_setup` resolves before the agents' types."""

    game: Game | NonuniformGame
    population: Empirical | Gaussian | GaussianMixture
    n_agents: int
    preset: object | None
    equilibrium: Equilibrium | None
    X0: np.ndarray | None


class EnvSetup:
    """Everything an env is built from (:func:`resolve_setup`).

    Attributes:
        game, population, n_agents, preset: as in :class:`EnvInputs`.
        initial_states: "fixed" (X0 given, an Empirical population's, or drawn once) or "resample".
        X0: (N, n) the fixed initial states, or None ("resample").
        agent_types: (N,) read-only types, or None (drawn at every reset).
        given_equilibrium: the equilibrium given to the env (checked to be of ``game``), or None.
        equilibrium_population: the population the equilibria are solved for (``Empirical(X0)`` for fixed
            states, else ``population``).
        equilibria: (lazy) ``solve_equilibria`` of that population, sorted by social cost (may be empty
            when an equilibrium was given).
        equilibrium: (lazy) the given equilibrium, else ``equilibria[selection]``.
    """

    def __init__(self, inputs: EnvInputs, *, initial_states: str, X0, agent_types, equilibrium_population,
                 selection):
        self.game, self.population, self.n_agents, self.preset = inputs[:4]
        self.given_equilibrium = inputs.equilibrium
        self.initial_states = initial_states
        self.X0 = X0
        self.agent_types = agent_types
        self.equilibrium_population = equilibrium_population
        self.selection = selection

    @cached_property
    def equilibria(self):
        """``game.fixed_points`` of :attr:`equilibrium_population`, sorted by social cost (solved once)."""
        return solve_equilibria(self.game, self.equilibrium_population, agent_types=self.agent_types,
                                allow_empty=self.given_equilibrium is not None)

    @cached_property
    def equilibrium(self) -> Equilibrium:
        """The given equilibrium, else the fixed point of index ``selection`` (0: the lowest social cost)."""
        if self.given_equilibrium is not None:
            return self.given_equilibrium
        eqs, selection = self.equilibria, self.selection
        if isinstance(selection, bool) or not isinstance(selection, int | np.integer) or \
                not -len(eqs) <= selection < len(eqs):
            raise ValueError(f"selection must index the {len(eqs)} equilibria (sorted by social cost), "
                             f"got {selection!r}")
        return eqs[selection]


def resolve_setup(n_agents=None, *, game=None, preset=None, population=None, equilibrium=None, X0=None,
                  initial_states: str | None = None, x0_seed: int = 0,
                  agent_types: Callable[[EnvInputs], np.ndarray | None] | None = None, selection: int = 0,
                  min_agents: int = 1) -> EnvSetup:
    """The one resolver of both envs: (game, population, N, X0, agent types, equilibrium) from their arguments.

    N is ``n_agents``, else ``len(X0)`` (fixed initial states; an Empirical population's X0), else
    the preset's; ``n_agents`` must agree with X0 / the Empirical population when both are given.
    ``initial_states`` None is "fixed" for an Empirical population or a given X0, else "resample";
    "fixed" without X0 draws X0 once with ``numpy.random.default_rng(x0_seed)``. ``agent_types`` maps
    the resolved :class:`EnvInputs` to the (N,) types or None (default :func:`agent_types_for` of it).
    The equilibria are those of ``Empirical(X0)`` for fixed states (the population itself when it is
    that Empirical), else of the population, solved on first use (:class:`EnvSetup`).
    """
    inputs = _resolve_inputs(n_agents, game=game, preset=preset, population=population, equilibrium=equilibrium,
                             X0=X0, min_agents=min_agents)
    population, N, X0_fixed = inputs.population, inputs.n_agents, inputs.X0
    if initial_states is None:
        initial_states = "fixed" if isinstance(population, Empirical) or X0_fixed is not None else "resample"
    if initial_states == "fixed" and X0_fixed is None:
        X0_fixed = population.sample(N, np.random.default_rng(x0_seed))
        inputs = inputs._replace(X0=X0_fixed)
    if initial_states != "fixed":
        eq_population = population
    elif isinstance(population, Empirical) and X0 is None:
        eq_population = population
    else:
        eq_population = Empirical(X0_fixed)
    types = agent_types_for(inputs) if agent_types is None else agent_types(inputs)
    return EnvSetup(inputs, initial_states=initial_states, X0=X0_fixed, agent_types=types,
                    equilibrium_population=eq_population, selection=selection)


def _resolve_inputs(n_agents=None, *, game=None, preset=None, population=None, equilibrium=None,
                    X0=None, min_agents: int = 1) -> EnvInputs:
    """The game, the population and N (:func:`resolve_setup`)."""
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
    return EnvInputs(game, population, int(n_agents), pre, equilibrium, X0)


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


def agent_types_for(setup: EnvInputs, agent_types=None, *, default=None) -> np.ndarray | None:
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
