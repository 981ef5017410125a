"""The PettingZoo ParallelEnv of the collective-choice game (its documentation is the class docstring)."""

from __future__ import annotations

from collections.abc import Mapping
from math import isfinite
from typing import ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from equilibrium import Empirical, Equilibrium, Game, NonuniformGame
from equilibrium._validation import MAX_MAGNITUDE, _to_float, as_options, as_seed, as_states, check_magnitude

from .bounds import control_bound
from .core import CollectiveChoiceCore
from .observations import MODES, NEEDS_EQUILIBRIUM, ObservationBuilder, make_space
from .setup import agent_types_for, check_bound, check_dtype, proportional_types, resolve_setup

__all__ = ["CollectiveChoiceEnv", "proportional_types"]


class CollectiveChoiceEnv(ParallelEnv):
    """ParallelEnv ``collective_choice_v0``: the N-agent collective-choice game of Salhab, Malhamé and
    Le Ny (IEEE TAC 2018).

    ## Description

    N agents with linear dynamics each pick one of l targets p_1 … p_l and steer towards it, while a
    social cost pulls every agent towards the population mean (the paper's eq: agents dynamics,
    eq. (2) eq:sysinde). The environment simulates the project's exact discrete-time game
    (docs/conventions.md §1): dt = T / K, (Ad, Bd) the zero-order-hold discretization of (A, B),

        x_{i,k+1} = Ad x_{i,k} + Bd u_{i,k},    k = 0 … K−1,
        J_i = Σ_k dt (q/2 |x_{i,k} − x̄_k|² + r/2 |u_{i,k}|²) + M/2 min_j |x_{i,K} − p_j|²,

    with x̄_k the mean of all N agents (the agent itself included). With an ``equilibrium.NonuniformGame``
    (paper section 5, eq:nonuniformdyna, eq. (30) eq:sysininitial) agent i has its own type θ_i: dynamics
    (Ad_θ, Bd_θ) and terminal weights M_θj, so the terminal cost is min_j M_{θ_i j}/2 |x_{i,K} − p_j|².
    The same game is solved exactly by
    :mod:`equilibrium`: playing ``Equilibrium.rollout``'s controls through this environment reproduces
    its states (to rounding) and each agent's summed rewards equal −``Game.cost`` (``NonuniformGame.cost``
    with the agents' types).

    ```python
    from envs import collective_choice_v0
    env = collective_choice_v0.parallel_env(preset="paper_binary", n_agents=100)
    observations, infos = env.reset(seed=0)
    while env.agents:
        actions = {a: env.action_space(a).sample() for a in env.agents}
        observations, rewards, terminations, truncations, infos = env.step(actions)
    ```

    Agents are named ``agent_0 … agent_{N−1}``. For N ≥ 10⁵, or whole-population arrays without dicts,
    use the vectorized core :class:`envs.collective_choice.CollectiveChoiceCore` (``env.core``).

    ## Action Space

    ``Box(-b, b, (m,), dtype)``: the control u_i in physical units. The bound b (per control component)
    is derived so that it contains every equilibrium control with a margin (``envs.collective_choice.bounds``):
    along any equilibrium the control is affine, u_k = G_k x_0 + H_k x̄_0 + P_k p_λ + Q_k p_j, so its
    largest magnitude over all splits λ (p_λ in the targets' convex hull), all targets p_j, and the
    initial states of the population (Empirical: the given points; Gaussian: the ellipsoid holding each
    state with probability 1 − 10⁻⁹, and the sample mean's ellipsoid) is computed exactly; b is 1.5 times
    that. For a NonuniformGame the fixed point is not affine in λ, so the maximum is taken over the
    equilibria ``game.fixed_points(population)`` finds (and the one given), every type and target, and the
    same regions of initial states (this solves the fixed point at construction: pass ``action_bound`` to
    skip it). ``action_bound=`` overrides it. With ``clip_actions=True`` (default) finite out-of-bounds
    actions are clipped to [−b, b] component-wise, silently and vectorized; with ``clip_actions=False``
    they are applied unchanged. Actions given as float64 arrays are used at full precision even when the
    space's dtype is float32. NaN/inf, a wrong shape, a missing or an unknown agent key raise
    ``ValueError`` naming the agent (a non-numeric action raises ``TypeError``).

    ## Observation Space

    ``Box`` of ``dtype`` (float32 by default, float64 for exact comparisons), one space object per agent,
    the same object at every call. τ = k/K is the normalized time, x̄_k the realized mean of all agents,
    z_i = (N x̄_0 − x_{i,0})/(N − 1) the mean of the others' initial states, λ the equilibrium split and
    x̂_k the equilibrium's anticipated mean (``equilibrium=``, or the lowest-social-cost fixed point of
    ``game.fixed_points(population)`` computed once at construction when a mode needs it):

    | ``observation`` | vector                    | size        | information                            |
    |-----------------|---------------------------|-------------|----------------------------------------|
    | ``"local"``     | (x_i, τ)                  | n + 1       | own state and time (default)           |
    | ``"mean"``      | (x_i, τ, x̄_k)             | 2n + 1      | + the realized mean, a mean-field obs. |
    | ``"paper"``     | (x_i, τ, z_i, λ)          | 2n + l + 1  | what the paper's agents know (sec. 3)  |
    | ``"full"``      | (x_i, τ, x̄_k, z_i, λ, x̂_k)| 4n + l + 1  | everything                             |

    For a NonuniformGame with T > 1 types every mode appends the one-hot of the agent's type θ_i
    (T entries; the paper's agents know their own parameters). States and means are unbounded (±inf);
    τ, λ and the one-hot lie in [0, 1]. ``state()`` returns the global state
    (all N states flattened, then τ) with ``state_space``.

    ## Rewards

    At step k every agent receives minus its k-th stage cost,
    r_{i,k} = −dt (q/2 |x_{i,k} − x̄_k|² + r/2 |u_{i,k}|²), evaluated at the state *before* the step;
    at the game's last step k = K − 1 the terminal cost M/2 min_j |x_{i,K} − p_j|² is subtracted as well.
    Σ_k r_{i,k} = −J_i exactly. ``infos[agent]`` after a step holds ``social_cost``, ``control_cost`` and
    ``terminal_cost`` (the three parts of this step's cost, so reward = −their sum; terminal_cost is 0
    before the last step) and ``target``, the target the agent is heading to: without an equilibrium, the
    nearest target argmin_j M/2 |x_{i,k+1} − p_j|² (the target whose terminal cost the agent would pay
    from where it is now, ties to the lowest index); when the env has an equilibrium, the equilibrium's
    choice (the agent's basin, eq. (7) eq:da, fixed at reset), and then ``nearest_target`` holds the nearest one.
    ``reset`` returns infos with the same keys as ``step`` (the three costs 0.0, no step having been taken), so
    that wrappers that stack infos into fixed specs (torchrl's ``PettingZooWrapper``) see one layout.

    ## Starting State

    At every reset the initial states are drawn from ``population`` with the env's numpy Generator
    (``Gaussian`` / ``GaussianMixture``: N i.i.d. draws, so seeded resets are reproducible bit for bit),
    or, for ``Empirical(X0)`` (``n_agents = len(X0)``), agent i starts at ``X0[i]`` at every reset.
    ``reset(options={"X0": X0})`` starts from given states (N, n); other option keys are ignored.
    NonuniformGame: the agents' types are fixed (``agent_types``, by default contiguous blocks in
    proportion to the type weights, ``proportional_types``) or, with ``agent_types="sample"``, drawn i.i.d.
    with the type weights at every reset (independent of the initial states, as in section 5).

    ## Episode End

    All agents end together. The game ends at the fixed horizon T (k = K), which is part of the MDP:
    the normalized time τ is in every observation and the terminal cost is paid on that step, so the
    value after it is exactly zero. Gymnasium's definition therefore makes it a **termination**
    (``terminations`` all True, ``truncations`` all False): a learner must not bootstrap past it.
    (A horizon that is not in the observation, cut off for convenience, would be a truncation.)
    ``max_cycles`` (default K) can end an episode earlier: at k = max_cycles < K every agent is
    **truncated** (``truncations`` True, ``terminations`` False), no terminal cost is charged (the game
    has not ended) and bootstrapping is correct. ``max_cycles > K`` is rejected (the game has no
    dynamics or costs past step K; build the Game with more steps instead); if the attribute is changed
    after construction, the episode still ends at min(max_cycles, K). After the last step ``env.agents``
    is empty and ``step`` raises ``RuntimeError`` until ``reset``.

    ## Arguments

    ```python
    collective_choice_v0.parallel_env(n_agents=None, *, game=None, preset=None, population=None,
                                      observation="local", dtype=np.float32, max_cycles=None,
                                      render_mode=None, equilibrium=None, clip_actions=True,
                                      action_bound=None, agent_types=None, record=False,
                                      render_max_agents=2000)
    ```

    * ``n_agents``: N; default the preset's ``n_agents``, or ``len(X0)`` for ``Empirical(X0)``.
    * ``game``: an ``equilibrium.Game`` or ``equilibrium.NonuniformGame``; or ``preset``: a name from
      ``equilibrium.presets`` (default ``DEFAULT_PRESET``, "paper_binary") or
      ``equilibrium.presets_nonuniform`` (e.g. "scalar_preferences"). Not both. With ``equilibrium``
      alone, its game is used.
    * ``population``: ``Gaussian``, ``GaussianMixture`` or ``Empirical``; default the equilibrium's or the
      preset's population (required with a custom ``game``).
    * ``observation``: "local", "mean", "paper" or "full" (above).
    * ``dtype``: float32 or float64, the dtype of the observation and action spaces (the simulation itself
      is always float64).
    * ``max_cycles``: steps per episode, 1 ≤ max_cycles ≤ K (Episode End).
    * ``render_mode``: None, "human" or "rgb_array".
    * ``equilibrium``: an ``equilibrium.Equilibrium`` of this game: rendered (anticipated x̂), used for the
      "paper"/"full" observations, for ``infos["target"]`` and for ``env.equilibrium_actions()``.
    * ``clip_actions``, ``action_bound``: Action Space.
    * ``record``: keep the whole trajectory in ``env.core.history`` (O(K N n) memory).
    * ``render_max_agents``: at most this many agents are drawn.
    * ``agent_types``: None (all 0 in a one-type game; the Empirical equilibrium's types if given, else
      ``proportional_types(game.weights, N)``), an (N,) integer array (required for an Empirical
      population with several types), or "sample" (redrawn at every reset). ``env.agent_types`` holds them.

    ``env(**kw)`` is the AEC version (``parallel_to_aec`` + ``OrderEnforcingWrapper``); ``raw_env(**kw)``
    the AEC version without wrappers. ``envs.collective_choice.save_episode(env_or_frames, path)`` writes
    a GIF (no ffmpeg needed) or an MP4.

    ## Version History

    * v0: initial version (uniform and nonuniform games).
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
        self._sample_types = isinstance(agent_types, str)

        def types_of(inputs):  # section 5
            if not self._sample_types:
                return agent_types_for(inputs, agent_types, default=lambda g, N: proportional_types(g.weights, N))
            if agent_types != "sample":
                raise ValueError(f"agent_types must be None, an (N,) integer array or 'sample', got {agent_types!r}")
            if isinstance(inputs.population, Empirical):
                raise ValueError("agent_types='sample' redraws the types at every reset, which an Empirical "
                                 "population (fixed agents) does not allow; give its (N,) agent_types")
            return proportional_types(inputs.game.weights, inputs.n_agents)  # replaced at every reset

        setup = resolve_setup(n_agents, game=game, preset=preset, population=population, equilibrium=equilibrium,
                              agent_types=types_of)
        game, population, n_agents, types = setup.game, setup.population, setup.n_agents, setup.agent_types
        eq = setup.given_equilibrium
        # ---------------------------------------------------------------- options
        if observation not in MODES:
            raise ValueError(f"observation must be one of {MODES}, got {observation!r}")
        dtype = check_dtype(dtype)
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
        if observation in NEEDS_EQUILIBRIUM:
            eq = setup.equilibrium  # the given one, else the lowest-social-cost fixed point (solved here)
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
            def equilibria():  # only a nonuniform game's bound needs them (bounds.control_bound)
                return [*setup.equilibria, *([eq] if eq is not None else [])]

            bound = control_bound(game, population, n_agents, equilibria)
        else:
            bound = check_bound(action_bound, game.m, "action_bound")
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
        self.core = CollectiveChoiceCore(game, n_agents, agent_types=types, record=record, check=False)
        n_onehot = game.n_types if game.n_types > 1 else 0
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
        seed = as_seed(seed)
        options = as_options(options)
        N, n = self.num_agents_max, self.game.n
        X0 = options.get("X0")
        if X0 is not None:
            X0 = as_states(X0, "options['X0']", n)
            if X0.shape != (N, n):
                raise ValueError(f"options['X0'] must be a finite array of shape ({N}, {n}), got shape {X0.shape}")
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        elif self._rng is None:
            self._rng = np.random.default_rng()
        if X0 is None:
            X0 = self.population.X0 if isinstance(self.population, Empirical) else self.population.sample(N, self._rng)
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
        else:
            self._choice = self.equilibrium.choice(X, agent_types=self.core.agent_types)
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
            U = np.array(rows)
        except (TypeError, ValueError):
            U = None
        if U is not None and U.dtype.kind in "fiu" and U.dtype != np.float64:
            U = U.astype(np.float64)
        if U is None or U.dtype != np.float64 or U.shape != (len(agents), m):
            for a, act in zip(agents, rows, strict=True):
                try:
                    arr = np.asarray(act)
                    if arr.dtype.kind not in "fiub":
                        raise TypeError
                    arr = arr.astype(np.float64)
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
        if not self.clip_actions and np.abs(U).max(initial=0.0) > MAX_MAGNITUDE:
            i = int(np.argmax(np.abs(U).max(axis=1)))
            raise ValueError(f"action of agent {agents[i]!r} must have entries of magnitude <= {MAX_MAGNITUDE:g} "
                             f"with clip_actions=False (the squared costs would overflow float64), got {rows[i]!r}")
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
        U = _to_float(U, "U")  # complex or text refused, never cast
        N, m = self.num_agents_max, self.game.m
        if U.shape != (N, m):
            raise ValueError(f"U must have shape ({N}, {m}) (agents, m), got {U.shape}")
        if not np.isfinite(U).all():
            bad = np.flatnonzero(~np.isfinite(U).all(axis=1))
            raise ValueError(f"U must be finite: agents {bad[:10].tolist()} have NaN or inf controls")
        if not self.clip_actions:
            check_magnitude(U, "U (with clip_actions=False)")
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
        """(N,) the agents' type indices (all 0 in a one-type game)."""
        return self.core.agent_types

    def equilibrium_controls(self) -> np.ndarray:
        """(N, m) the equilibrium feedback u_k = −K_k x_k − k_k^j at the current states (eq. (8) eq:ctr)."""
        if self.equilibrium is None:
            raise RuntimeError("no equilibrium: pass equilibrium=... to the constructor")
        if not self.agents:
            raise RuntimeError("no live agents: call reset() first (or the episode has ended)")
        return self.equilibrium.control(self.core.k, self.core.X, choice=self._choice,
                                        agent_types=self.core.agent_types)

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
