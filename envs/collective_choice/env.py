"""The PettingZoo ParallelEnv of the collective-choice game; documented in ``envs.collective_choice_v0``."""

from __future__ import annotations

from collections.abc import Mapping
from math import isfinite
from typing import ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from equilibrium import Empirical, Equilibrium, Game, Gaussian, GaussianMixture, NonuniformGame
from equilibrium.presets import DEFAULT_PRESET, PRESETS
from equilibrium.presets import preset as get_preset
from equilibrium.presets_nonuniform import NONUNIFORM_PRESETS, nonuniform_preset

from .bounds import equilibrium_control_bound, nonuniform_control_bound
from .core import CollectiveChoiceCore
from .observations import MODES, NEEDS_EQUILIBRIUM, ObservationBuilder, make_space

__all__ = ["CollectiveChoiceEnv", "proportional_types"]


def _same_game(a, b) -> bool:
    """Same game by value: dynamics, targets, weights, horizon (a Game never equals a NonuniformGame)."""
    if a is b:
        return True
    if type(a) is not type(b):
        return False
    return (all(np.array_equal(getattr(a, f), getattr(b, f)) for f in ("A", "B", "targets", "M"))
            and all(getattr(a, f) == getattr(b, f) for f in ("q", "r", "T", "steps")))


def _lookup_preset(name):
    if not isinstance(name, str):
        raise TypeError(f"preset must be a preset name (str), got {type(name).__name__}")
    if name in NONUNIFORM_PRESETS and name not in PRESETS:
        return nonuniform_preset(name)
    try:
        return get_preset(name)
    except ValueError:
        raise ValueError(f"unknown preset {name!r}; known presets: {sorted(PRESETS)}, nonuniform presets "
                         f"(section 5): {sorted(NONUNIFORM_PRESETS)}") from None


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


class CollectiveChoiceEnv(ParallelEnv):
    """ParallelEnv ``collective_choice_v0``: N agents choosing among targets (see the module
    :mod:`envs.collective_choice_v0` for the full documentation: spaces, rewards, episode end,
    arguments).
    """

    metadata: ClassVar[dict] = {
        "name": "collective_choice_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 10,
        "is_parallelizable": True,
    }

    def __init__(self, n_agents: int | None = None, *, game: Game | NonuniformGame | None = None,
                 preset: str | None = None,
                 population=None, observation: str = "local", dtype=np.float32, max_cycles: int | None = None,
                 render_mode: str | None = None, equilibrium: Equilibrium | None = None,
                 clip_actions: bool = True, action_bound=None, agent_types=None, record: bool = False,
                 render_max_agents: int = 2000):
        eq = equilibrium
        # ---------------------------------------------------------------- game
        if game is not None and preset is not None:
            raise ValueError(f"give either game or preset, not both (got game={game!r}, preset={preset!r})")
        if game is not None and not isinstance(game, Game | NonuniformGame):
            raise TypeError(f"game must be an equilibrium.Game or equilibrium.NonuniformGame, got "
                            f"{type(game).__name__}")
        if eq is not None and not isinstance(eq, Equilibrium):
            raise TypeError(f"equilibrium must be an equilibrium.Equilibrium, got {type(eq).__name__}")
        pre = None
        if game is None:
            if eq is not None and preset is None:
                game = eq.game
            else:
                pre = _lookup_preset(DEFAULT_PRESET if preset is None else preset)
                game = pre.game()
        if eq is not None and not _same_game(eq.game, game):
            raise ValueError("equilibrium was computed for a different game than the one given "
                             "(compare A, B, targets, q, r, M, T, steps)")
        nonuniform = isinstance(game, NonuniformGame)
        # ---------------------------------------------------------------- population
        if population is None:
            if eq is not None:
                population = eq.population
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
        # ---------------------------------------------------------------- n_agents
        if n_agents is not None and (isinstance(n_agents, bool) or not isinstance(n_agents, int | np.integer)
                                     or n_agents < 1):
            raise ValueError(f"n_agents must be an integer >= 1, got {n_agents!r}")
        if isinstance(population, Empirical):
            if n_agents is not None and n_agents != population.size:
                raise ValueError(f"n_agents = {n_agents} but the Empirical population holds {population.size} "
                                 "agents; Empirical(X0) starts agent i at X0[i], so n_agents must equal len(X0)")
            n_agents = population.size
        elif n_agents is None:
            if pre is None:
                raise ValueError("n_agents is required unless the game comes from a preset or the population "
                                 "is Empirical")
            n_agents = pre.n_agents
        n_agents = int(n_agents)
        # ---------------------------------------------------------------- agent types (section 5)
        self._sample_types = False
        if not nonuniform:
            if agent_types is not None:
                raise ValueError("agent_types needs an equilibrium.NonuniformGame (per-type A, B, M of section 5); "
                                 f"the game is a uniform {type(game).__name__}")
            types = None
        elif isinstance(agent_types, str):
            if agent_types != "sample":
                raise ValueError(f"agent_types must be None, an (N,) integer array or 'sample', got {agent_types!r}")
            if isinstance(population, Empirical):
                raise ValueError("agent_types='sample' redraws the types at every reset, which an Empirical "
                                 "population (fixed agents) does not allow; give its (N,) agent_types")
            self._sample_types = True
            types = proportional_types(game.weights, n_agents)  # replaced at every reset
        elif agent_types is None:
            eq_types = getattr(eq, "agent_types", None)
            if eq_types is not None and eq_types.size == n_agents:
                types = np.asarray(eq_types)
            elif game.n_types == 1:
                types = np.zeros(n_agents, dtype=int)
            elif isinstance(population, Empirical):
                raise ValueError(f"agent_types (N,) is required for an Empirical population of a game with "
                                 f"{game.n_types} types")
            else:
                types = proportional_types(game.weights, n_agents)
        else:
            types = game.check_agent_types(agent_types, n_agents)
            eq_types = getattr(eq, "agent_types", None)
            if eq_types is not None and not np.array_equal(eq_types, types):
                raise ValueError("agent_types differ from those of the (Empirical) equilibrium given")
        # ---------------------------------------------------------------- options
        if observation not in MODES:
            raise ValueError(f"observation must be one of {MODES}, got {observation!r}")
        dtype = np.dtype(dtype)
        if dtype not in (np.dtype(np.float32), np.dtype(np.float64)):
            raise ValueError(f"dtype must be float32 or float64, got {dtype}")
        if max_cycles is None:
            max_cycles = game.steps
        if isinstance(max_cycles, bool) or not isinstance(max_cycles, int | np.integer) or max_cycles < 1:
            raise ValueError(f"max_cycles must be an integer >= 1, got {max_cycles!r}")
        if max_cycles > game.steps:
            raise ValueError(f"max_cycles = {max_cycles} exceeds the game's horizon of {game.steps} steps: the game "
                             "has no dynamics or costs past step K; build the Game with more steps instead")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, "
                             f"got {render_mode!r}")
        fp_types = types if isinstance(population, Empirical) else None
        found = None
        if eq is None and observation in NEEDS_EQUILIBRIUM:
            found = game.fixed_points(population, fp_types) if nonuniform else game.fixed_points(population)
            eq = found[0]
        self.game = game
        self.population = population
        self.equilibrium = eq
        self.observation_mode = observation
        self.dtype = dtype
        self.max_cycles = int(max_cycles)
        self.render_mode = render_mode
        self.clip_actions = bool(clip_actions)
        self.render_max_agents = int(render_max_agents)
        # ---------------------------------------------------------------- spaces
        if action_bound is None:
            if nonuniform:
                if found is None:
                    found = game.fixed_points(population, fp_types, allow_empty=eq is not None)
                bound = nonuniform_control_bound(game, population, list(found) + ([eq] if eq is not None else []))
            else:
                bound = equilibrium_control_bound(game, population, n_agents)
        else:
            bound = np.broadcast_to(np.asarray(action_bound, dtype=np.float64), (game.m,)).copy()
            if not np.all(np.isfinite(bound)) or np.any(bound <= 0):
                raise ValueError(f"action_bound must be positive and finite (scalar or ({game.m},)), got "
                                 f"{action_bound!r}")
        # the float64 bound actually applied equals the space's (possibly float32) bound
        self.action_bound = bound.astype(dtype).astype(np.float64)
        self.action_bound.setflags(write=False)
        self._neg_bound = -self.action_bound
        self._act_low = (-self.action_bound).astype(dtype)
        self._act_high = self.action_bound.astype(dtype)
        self.possible_agents = [f"agent_{i}" for i in range(n_agents)]
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self._obs_spaces: dict[str, spaces.Box] = {}
        self._act_spaces: dict[str, spaces.Box] = {}
        self.agents: list[str] = []
        # ---------------------------------------------------------------- simulation
        self.nonuniform = nonuniform
        self.core = CollectiveChoiceCore(game, n_agents, agent_types=types, record=record, check=False)
        n_onehot = game.n_types if nonuniform and game.n_types > 1 else 0
        self._obs = ObservationBuilder(observation, game.n, game.l, game.steps, dtype,
                                       split=None if eq is None else eq.split,
                                       anticipated=None if eq is None else eq.mean_path, n_types=n_onehot)
        self._obs.set_types(self.core.agent_types)
        self._rng: np.random.Generator | None = None
        self._choice: np.ndarray | None = None
        self._choice_list: list[int] | None = None
        self._end = self.max_cycles
        self._renderer = None
        self._state_space = None

    # ------------------------------------------------------------------ spaces
    def _check_agent(self, agent) -> None:
        if agent not in self._index:
            raise ValueError(f"unknown agent {agent!r}: agents are 'agent_0' … 'agent_{self.num_agents_max - 1}'")

    @property
    def num_agents_max(self) -> int:
        return len(self.possible_agents)

    def observation_space(self, agent) -> spaces.Box:
        try:
            return self._obs_spaces[agent]
        except KeyError:
            self._check_agent(agent)
            sp = make_space(self.observation_mode, self.game.n, self.game.l, self.dtype, self._obs.n_types)
            self._obs_spaces[agent] = sp
            return sp

    def action_space(self, agent) -> spaces.Box:
        try:
            return self._act_spaces[agent]
        except KeyError:
            self._check_agent(agent)
            sp = spaces.Box(low=self._act_low, high=self._act_high, dtype=self.dtype)
            self._act_spaces[agent] = sp
            return sp

    @property
    def state_space(self) -> spaces.Box:
        """Box of :meth:`state`: all states (N n values) then τ."""
        if self._state_space is None:
            N, n = self.num_agents_max, self.game.n
            low = np.full(N * n + 1, -np.inf, dtype=self.dtype)
            high = np.full(N * n + 1, np.inf, dtype=self.dtype)
            low[-1], high[-1] = 0, 1
            self._state_space = spaces.Box(low=low, high=high, dtype=self.dtype)
        return self._state_space

    def state(self) -> np.ndarray:
        """The global state: (N n + 1,) the flattened states X_k (agents in order) and τ = k / K."""
        X = self.core.X
        out = np.empty(X.size + 1, dtype=self.dtype)
        out[:-1] = X.ravel()
        out[-1] = self.core.k / self.game.steps
        return out

    # ------------------------------------------------------------------ episode
    def reset(self, seed: int | None = None, options: dict | None = None):
        """Draw (or copy) the initial states; ``options={"X0": X0}`` starts from given states (N, n).

        Seeding: ``seed`` re-creates the environment's numpy Generator; without a seed the stream of the
        last seeded reset continues (fresh OS entropy if never seeded). Other option keys are ignored.
        """
        X = self.reset_arrays(seed=seed, options=options)
        obs = self._obs.build(X, 0, self.core.mean)
        observations = dict(zip(self.agents, obs, strict=True))
        nearest = self.core.nearest_target(X).tolist()
        # the step infos' keys, with zero costs (no step taken): reset and step infos have the same keys
        if self._choice_list is None:
            infos = {a: {"social_cost": 0.0, "control_cost": 0.0, "terminal_cost": 0.0, "target": j}
                     for a, j in zip(self.agents, nearest, strict=True)}
        else:
            infos = {a: {"social_cost": 0.0, "control_cost": 0.0, "terminal_cost": 0.0, "target": t,
                         "nearest_target": j}
                     for a, t, j in zip(self.agents, self._choice_list, nearest, strict=True)}
        if self.render_mode == "human":
            self.render()
        return observations, infos

    def reset_arrays(self, seed: int | None = None, options: dict | None = None) -> np.ndarray:
        """:meth:`reset` without the dicts (same draws): returns the (N, n) initial states (read-only);
        :meth:`observe` gives the (N, d) observations. For array-level learners (``agents.vector``)."""
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        elif self._rng is None:
            self._rng = np.random.default_rng()
        N, n = self.num_agents_max, self.game.n
        X0 = None if options is None else options.get("X0")
        if X0 is not None:
            X0 = np.asarray(X0, dtype=np.float64)
            if X0.shape != (N, n) or not np.all(np.isfinite(X0)):
                raise ValueError(f"options['X0'] must be a finite array of shape ({N}, {n}), got shape {X0.shape}")
        elif isinstance(self.population, Empirical):
            X0 = self.population.X0
        else:
            X0 = self.population.sample(N, self._rng)
        if self._sample_types:
            self.core.set_agent_types(self._rng.choice(self.game.n_types, size=N, p=self.game.weights))
            self._obs.set_types(self.core.agent_types)
        X = self.core.reset(X0)
        self._obs.reset(X)
        self._end = min(int(self.max_cycles), self.game.steps)
        self.agents = self.possible_agents[:]
        self._all_false = dict.fromkeys(self.agents, False)
        if self.equilibrium is None:
            self._choice = None
        elif self.nonuniform:
            self._choice = self.equilibrium.choice(X, self.core.agent_types)
        else:
            self._choice = self.equilibrium.choice(X)
        self._choice_list = None if self._choice is None else self._choice.tolist()
        return X

    @property
    def observation_builder(self):
        """The :class:`~envs.collective_choice.observations.ObservationBuilder` of this env (its mode, split,
        anticipated path and type one-hot), for array-level adapters that build observations of many rows."""
        return self._obs

    def observe(self) -> np.ndarray:
        """(N, d) every agent's observation at the current step (the arrays of the observation dicts)."""
        return self._obs.build(self.core.X, self.core.k, self.core.mean)

    def _actions_array(self, actions) -> np.ndarray:
        """Validated (N, m) float64 controls from the actions dict (clear errors naming the agent)."""
        agents = self.agents
        if not isinstance(actions, Mapping):
            raise TypeError(f"actions must be a dict {{agent: action}}, got {type(actions).__name__}")
        m = self.game.m
        try:
            rows = list(map(actions.__getitem__, agents))
        except KeyError:
            rows = None
        if rows is None or len(actions) != len(agents):
            unknown = [a for a in actions if a not in self._index]
            if unknown:
                raise ValueError(f"actions has unknown agent key(s) {unknown[:5]}; agents are "
                                 f"'agent_0' … 'agent_{self.num_agents_max - 1}'") from None
            missing = [a for a in agents if a not in actions]
            raise ValueError(f"actions is missing agent(s) {missing[:5]} ({len(missing)} missing): every live "
                             "agent must act at every step") from None
        try:
            U = np.array(rows, dtype=np.float64)
        except (TypeError, ValueError):
            U = None
        if U is None or U.shape != (len(agents), m):
            for a, act in zip(agents, rows, strict=True):
                try:
                    arr = np.asarray(act, dtype=np.float64)
                except (TypeError, ValueError):
                    raise TypeError(f"action of agent {a!r} must be a real array of shape ({m},), got "
                                    f"{act!r}") from None
                if arr.shape != (m,):
                    raise ValueError(f"action of agent {a!r} must have shape ({m},), got shape {arr.shape}")
            raise ValueError(f"actions must stack to shape ({len(agents)}, {m})")  # pragma: no cover
        if not isfinite(np.add.reduce(U, axis=None)):  # one pass; overflow to inf falls to the exact check
            bad = np.flatnonzero(~np.isfinite(U).all(axis=1))
        else:
            bad = ()
        if len(bad):
            names = [agents[i] for i in bad[:5]]
            raise ValueError(f"action of agent {names[0]!r} is not finite ({rows[bad[0]]!r}); "
                             f"{len(bad)} agent(s) with NaN/inf actions: {names}")
        if self.clip_actions:
            np.minimum(U, self.action_bound, out=U)
            np.maximum(U, self._neg_bound, out=U)
        return U

    def step(self, actions):
        agents = self.agents
        if not agents:
            if self.core._X is None:
                raise RuntimeError("step() called before reset()")
            raise RuntimeError("step() called after the episode ended (all agents are done); call reset()")
        U = self._actions_array(actions)
        out, obs, truncated = self._advance(U)
        X, rewards, social, control, terminal, _, terminated = out
        observations = dict(zip(agents, obs, strict=False))
        false = self._all_false
        terminations = dict.fromkeys(agents, True) if terminated else false.copy()
        truncations = dict.fromkeys(agents, True) if truncated else false.copy()
        nearest = self.core.nearest_target(X).tolist()
        if self._choice_list is None:
            infos = {a: {"social_cost": s, "control_cost": c, "terminal_cost": t, "target": j}
                     for a, s, c, t, j in zip(agents, social.tolist(), control.tolist(), terminal.tolist(), nearest,
                                              strict=False)}
        else:
            infos = {a: {"social_cost": s, "control_cost": c, "terminal_cost": t, "target": j, "nearest_target": jn}
                     for a, s, c, t, j, jn in zip(agents, social.tolist(), control.tolist(), terminal.tolist(),
                                                  self._choice_list, nearest, strict=False)}
        rewards = dict(zip(agents, rewards.tolist(), strict=False))
        return observations, rewards, terminations, truncations, infos

    def _advance(self, U: np.ndarray):
        """One step of the core with validated (N, m) float64 controls: (CoreStep, (N, d) observations,
        truncated); ends the episode (``agents`` emptied) at termination or truncation."""
        core = self.core
        out = core.step(U)
        obs = self._obs.build(out.X, out.k, core._mean_path[out.k])
        truncated = (not out.done) and out.k >= self._end
        if out.done or truncated:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return out, obs, truncated

    def step_arrays(self, U):
        """:meth:`step` without the dicts: U (N, m) controls (same validation and clipping) → (observations
        (N, d), rewards (N,), terminated, truncated, the :class:`~envs.collective_choice.CoreStep`)."""
        if not self.agents:
            if self.core._X is None:
                raise RuntimeError("step() called before reset()")
            raise RuntimeError("step() called after the episode ended (all agents are done); call reset()")
        U = np.array(U, dtype=np.float64)
        N, m = self.num_agents_max, self.game.m
        if U.shape != (N, m):
            raise ValueError(f"U must have shape ({N}, {m}) (agents, m), got {U.shape}")
        if not np.isfinite(U).all():
            bad = np.flatnonzero(~np.isfinite(U).all(axis=1))
            raise ValueError(f"U must be finite: agents {bad[:10].tolist()} have NaN or inf controls")
        if self.clip_actions:
            np.minimum(U, self.action_bound, out=U)
            np.maximum(U, self._neg_bound, out=U)
        out, obs, truncated = self._advance(U)
        return obs, out.rewards, out.done, truncated, out

    # ------------------------------------------------------------------ helpers
    @property
    def states(self) -> np.ndarray:
        """(N, n) the current states x_k (float64, read-only)."""
        return self.core.X

    @property
    def agent_types(self) -> np.ndarray | None:
        """(N,) the agents' type indices (NonuniformGame), None for a uniform game."""
        return self.core.agent_types if self.nonuniform else None

    def equilibrium_controls(self) -> np.ndarray:
        """(N, m) the equilibrium feedback u_k = −K_k x_k − k_k^j at the current states (eq:ctr)."""
        if self.equilibrium is None:
            raise RuntimeError("no equilibrium: pass equilibrium=... to the constructor")
        if not self.agents:
            raise RuntimeError("no live agents: call reset() first (or the episode has ended)")
        if self.nonuniform:
            return self.equilibrium.control(self.core.k, self.core.X, self._choice, self.core.agent_types)
        return self.equilibrium.control(self.core.k, self.core.X, self._choice)

    def equilibrium_actions(self) -> dict:
        """The equilibrium controls as an actions dict {agent: (m,) array of the space's dtype}.

        With dtype float32 the controls are rounded to float32; use :meth:`equilibrium_controls` (float64)
        for exact comparisons.
        """
        return dict(zip(self.agents, self.equilibrium_controls().astype(self.dtype), strict=False))

    # ------------------------------------------------------------------ rendering
    def render(self):
        if self.render_mode is None:
            import warnings

            warnings.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'",
                          stacklevel=2)
            return None
        if self.core._X is None:
            raise RuntimeError("render() called before reset()")
        if self._renderer is None:
            from .render import Renderer

            self._renderer = Renderer(self)
        return self._renderer.render(self.render_mode)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __str__(self) -> str:
        return "collective_choice_v0"
