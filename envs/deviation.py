"""``collective_choice/Deviation-v0``: one agent of the N-agent collective-choice game deviates.

Documented (Description, Action Space, Observation Space, Rewards, Starting State, Episode End,
Arguments, Version History) in the docstring of :class:`CollectiveChoiceDeviationEnv`. Importing
this module registers the id with Gymnasium.
"""

from __future__ import annotations

from typing import ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from equilibrium import Empirical, Equilibrium, Game, NonuniformGame, best_responses
from equilibrium._validation import _to_float, as_options, as_seed
from equilibrium.oracle import one_step_ceiling

from .collective_choice.bounds import control_bound
from .collective_choice.core import CollectiveChoiceCore, TypeTable
from .collective_choice.observations import LAYOUTS, check_representable, field_slices, observation_bounds
from .collective_choice.setup import agent_types_for, check_bound, check_dtype, resolve_setup

__all__ = ["ENV_ID", "MODES", "CollectiveChoiceDeviationEnv"]

ENV_ID = "collective_choice/Deviation-v0"
MODES = tuple(LAYOUTS)  # local, mean, paper, full, target

def fill_observations(obs: np.ndarray, slices: dict[str, slice], *, x, tau, mean=None, z0=None, split=None,
                      anticipated=None, target=None) -> np.ndarray:
    """Fill the rows of ``obs`` (B, size) with B deviation observations laid out by ``slices``
    (``envs.collective_choice.observations.field_slices`` of the mode: the one layout table).

    The single env (B = 1) and :mod:`envs.deviation_vector` both build their observations here.

    Args:
        x: (B, n) the deviators' states; tau: k/K (scalar or (B,)); mean: (B, n) x̄_k; z0: (B, n) the
            others' initial mean; split: (l,) λ; anticipated: (n,) x̂_k; target: (B,) integer equilibrium
            targets (mode "target"). Fields the layout does not have are ignored.
    """
    check_representable(np.asarray(x), obs.dtype)
    obs[:, slices["x"]] = x
    obs[:, slices["tau"]] = np.reshape(tau, (-1, 1))
    if "mean" in slices:
        obs[:, slices["mean"]] = mean
    if "others0" in slices:
        obs[:, slices["others0"]] = z0
        obs[:, slices["split"]] = split
    if "anticipated" in slices:
        obs[:, slices["anticipated"]] = anticipated
    if "target" in slices:
        obs[:, slices["target"]] = 0.0
        obs[np.arange(obs.shape[0]), slices["target"].start + np.asarray(target)] = 1.0
    return obs


def check_reward_scale(reward_scale) -> float:
    """``reward_scale`` as a positive finite float (rewards are −reward_scale × the step's cost)."""
    if isinstance(reward_scale, bool) or not isinstance(reward_scale, int | float | np.floating | np.integer) \
            or not np.isfinite(reward_scale) or reward_scale <= 0:
        raise ValueError(f"reward_scale must be a positive finite number, got {reward_scale!r}")
    return float(reward_scale)


class CollectiveChoiceDeviationEnv(gym.Env):
    """one agent of the N-agent collective-choice game deviates.

    ## Description

    The N-agent game of ``collective_choice_v0`` (docs/conventions.md §1) seen by a single agent,
    the *deviator* d, while the other N − 1 agents play fixed policies: by default the mean-field
    equilibrium's feedback laws u_j = −K_k x_j − k_k^{c_j} (eq. (8) eq:ctr), which react only to their own
    states. Their trajectories therefore do not depend on the deviator and are computed once at
    ``reset``; the realized mean the deviator is scored against is x̄_k = (Σ_{j≠d} x_{j,k} + x_{d,k}) / N,
    its own influence included, so a step costs O(n), not O(N).

    Every episode reports, for the same initial states (common random numbers), the deviator's realized
    cost, the cost it would have had playing the equilibrium policy, and its exact best-response cost
    from the ε oracle (:func:`equilibrium.best_responses`), so the gain of a learned deviator is measured
    paired and its share of the exact gain is known (Theorem 9 (``theorem:nash``) made quantitative).

    ```python
    import gymnasium as gym
    import envs.deviation  # registers the id
    env = gym.make("collective_choice/Deviation-v0", preset="paper_binary", n_agents=100)
    obs, info = env.reset(seed=0)
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(env.unwrapped.equilibrium_action())
        done = terminated or truncated
    info["deviator_cost"], info["equilibrium_cost"], info["best_response_cost"]  # first two equal
    ```

    ## Action Space

    ``Box(-1, 1, (m,), float32)``. The physical control is u = b ⊙ clip(a, −1, 1) with b = ``action_scale``
    (m,), by default ``envs.collective_choice.equilibrium_control_bound(game, population, N)``: 1.5 times the
    largest equilibrium control over every split, target and (with probability 1 − 10⁻⁹ for Gaussian
    populations) initial state, the same bound as ``collective_choice_v0``'s action box. Out-of-range
    finite actions are clipped; NaN/inf or a wrong shape raise ``ValueError``. float64 actions are used at
    full precision (``equilibrium_action()`` returns float64 so that replaying the equilibrium is exact).

    ## Observation Space

    ``Box`` of float32 (``dtype=np.float64`` for exact comparisons). With x the deviator's state, τ = k/K,
    x̄_k the realized mean of all N agents, z = the mean of the others' initial states, λ the equilibrium
    split, x̂_k the equilibrium's anticipated mean and e_c the one-hot vector of the deviator's equilibrium
    target (its basin, eq. (7) eq:da; with ``others``, the target nearest to where that policy would take it).
    The first four modes have the layout of ``collective_choice_v0`` (and of
    ``agents.ObservationLayout.for_mode``); "target" has x̄_k at the same place as "mean":

    | ``observation`` | vector                      | size        |
    |-----------------|-----------------------------|-------------|
    | ``"local"``     | (x, τ)                      | n + 1       |
    | ``"mean"``      | (x, τ, x̄_k)                 | 2n + 1      |
    | ``"paper"``     | (x, τ, z, λ)                | 2n + l + 1  |
    | ``"full"``      | (x, τ, x̄_k, z, λ, x̂_k)      | 4n + l + 1  |
    | ``"target"``    | (x, τ, x̄_k, e_c)            | 2n + l + 1  |

    States and means are in physical units, unbounded (±inf); τ, λ and e_c lie in [0, 1].

    Why unbounded: the states of a linear system have no hard limits, and a deviator may go anywhere its
    controls take it. As in Gymnasium's MuJoCo envs, the box states what is possible (−inf … inf) rather
    than a guessed range that a learner could leave; Gymnasium's and SB3's checkers then warn "Box
    observation space minimum value is -infinity": expected here. For learning, normalize the
    observations (the project's learners use SB3's ``VecNormalize``, or Gymnasium's
    ``NormalizeObservation``); their typical scale is the population's (the targets at ±20 on paper_binary).

    ## Rewards

    Minus the deviator's stage cost r_k = −dt (q/2 |x_{d,k} − x̄_k|² + r/2 |u_k|²) at the state before the
    step, and at k = K − 1 also −M/2 min_j |x_{d,K} − p_j|² (computed by ``CollectiveChoiceCore``, the
    simulator of ``collective_choice_v0``, the single source of the reward formula): Σ_k r_k = −J_d.

    Info keys after every step: ``social_cost``, ``control_cost``, ``terminal_cost`` (this step's parts).
    The final step's info (and, where already known, the reset info) also has:

    * ``deviator``: d; ``equilibrium_target``: its equilibrium target; ``best_response_target``;
    * ``deviator_cost``: Σ of its step costs = −Σ rewards (final step only);
    * ``equilibrium_cost``: J_d had it played the equilibrium (others') policy too, exactly (``Game.cost``
      of the joint trajectory);
    * ``best_response_cost``: min over the deviator's controls of J_d, exact (the ε oracle);
    * ``exact_gain`` = equilibrium_cost − best_response_cost = ε_d ≥ 0; ``gain`` = equilibrium_cost −
      deviator_cost (final step only); ``recovery`` = gain / exact_gain (NaN if exact_gain = 0).
    * ``ceiling_cost``, ``ceiling_gain`` (uniform games): the one-step ceiling
      (:func:`equilibrium.oracle.one_step_ceiling`), the cost of playing the equilibrium control at k = 0
      and the exact best response from k = 1 on (what a causal deviator can reach once x̄ is observed),
      and equilibrium_cost − ceiling_cost ∈ [0, ε_d].

    Scales: rewards are −dt × cost per step (−J summed) and the terminal cost is paid at once, so a
    reward is O(1)–O(10³) on the presets; ``reward_scale=c`` multiplies every reward by c (infos stay in
    cost units); the project's learners instead normalize rewards with ``VecNormalize(norm_reward=True)``
    (γ = 1, finite horizon).

    With ``oracle=False`` the oracle keys (``best_response_target``, ``best_response_cost``, ``exact_gain``,
    ``ceiling_cost``, ``ceiling_gain``) and ``recovery`` are absent and :func:`equilibrium.best_responses`
    is not called at reset: for training envs, where the oracle's backward sweep (O(K) small products,
    about 9 ms per episode at K = 100) would cost as much as the episode's steps.
    ``best_response_actions()`` still works.

    ## Starting State

    ``initial_states="resample"`` (section 4, default for distributions): at every reset X0 is drawn
    i.i.d. from the population (``self.np_random``, seeded by ``reset(seed=...)``) and the others play the
    laws of the distribution's equilibrium (``game.fixed_points(population)[selection]``, or
    ``equilibrium=``); the oracle is exact for the realized X0. ``initial_states="fixed"`` (section 3,
    forced for ``Empirical(X0)``): one X0 for all episodes (the Empirical population's, ``X0=``, or a draw
    with ``numpy.random.default_rng(x0_seed)`` at construction) and the equilibrium recomputed from
    ``Empirical(X0)`` (or ``equilibrium=``); the others' trajectories and every agent's exact costs are
    then computed once. The deviator is ``deviator`` (fixed index) or, if None, drawn uniformly at every
    reset. ``reset(options={"deviator": i})`` picks it for one episode; ``options={"X0": X0}`` (resample
    mode only) starts from given states.

    ## Episode End

    The game ends at k = K: ``terminated=True`` (the horizon is part of the MDP: τ is observed and the
    terminal cost is paid on that step); never truncated. ``step`` after the end raises ``RuntimeError``.

    ## Arguments

    ```python
    CollectiveChoiceDeviationEnv(n_agents=None, *, game=None, preset=None, population=None,
                                 initial_states=None, X0=None, x0_seed=0, deviator=None,
                                 equilibrium=None, selection=0, others=None, observation="local",
                                 action_scale=None, dtype=np.float32, render_mode=None,
                                 agent_types=None, deviator_type=None, oracle=True, reward_scale=1.0)
    ```

    * ``n_agents``: N ≥ 2 (default the preset's, or ``len(X0)``).
    * ``game`` or ``preset`` (default ``DEFAULT_PRESET``); ``population`` (default the preset's).
    * ``initial_states``: "resample" or "fixed" (Starting State); default "fixed" for Empirical
      populations, else "resample".
    * ``X0``, ``x0_seed``: the fixed initial states, or the seed of their draw.
    * ``deviator``: index in 0 … N−1, or None for a fresh uniform draw every episode.
    * ``equilibrium``: an ``Equilibrium`` of ``game`` whose laws the others play; else
      ``selection`` indexes the fixed points sorted by social cost (0: the lowest social cost).
    * ``others``: optional object with ``rollout(X0, *, agent_types=None) -> (X, U)`` (an ``agents.Policy``, or
      another ``Equilibrium`` of the game: the protocol of :mod:`equilibrium.protocol`) played
      by the others instead of the equilibrium; ``equilibrium_cost`` is then the deviator's cost had it
      played that policy too. The others' trajectories are precomputed: for policies that react to x̄
      (which contains the deviator) this ignores their O(1/N) reaction, and the oracle's values are
      first-order (see :mod:`equilibrium.oracle`).
    * ``observation``: a mode of the table; ``action_scale``: (m,) or scalar b; ``dtype``: of the spaces.
    * ``agent_types``, ``deviator_type``: the agents' types (Nonuniform populations; a uniform game has
      the single type 0).
    * ``oracle``: compute the exact best response of every episode at reset (Rewards; False for training).
    * ``reward_scale``: c > 0, rewards are −c × the step's cost (default 1: Σ rewards = −J_d exactly); the
      costs in ``info`` are never scaled.

    ## Nonuniform populations (paper section 5)

    ``game`` may be an :class:`equilibrium.NonuniformGame` (or ``preset`` a name of
    ``equilibrium.presets_nonuniform``, e.g. "scalar_preferences"): each agent has a type θ (its own
    (Ad_θ, Bd_θ) and terminal weights M_θj). The others play their per-type laws u = −K_{j,k}^θ x − f_{j,k}^θ
    (eq. (31) eq:ctrinit) of the nonuniform equilibrium; the deviator has a type too: its dynamics, terminal cost
    (reward) and equilibrium law are its type's, and the oracle's best response uses them
    (:func:`equilibrium.best_responses` with ``agent_types``). Agent types:

    * ``agent_types`` (N,): fixed types for every episode. Default: the equilibrium's own (an Empirical
      equilibrium of these N agents); with ``initial_states="fixed"`` and a Gaussian population, drawn once
      with ``numpy.random.default_rng([x0_seed, 1])`` from the game's type weights; required for an
      Empirical population with several types.
    * otherwise (``"resample"``): drawn i.i.d. with the game's weights at every reset (``self.np_random``,
      after the deviator index and X0), independent of the initial states, as in section 5.
    * ``deviator_type``: the deviator's type. Drawn types: the deviator's entry is set to it. Fixed or
      given types: the deviator is drawn among the agents of that type (a fixed ``deviator`` must have it).
    * ``reset(options={"agent_types": ...})`` (resample mode): the types of one episode.

    The observation layouts are unchanged and do not include the type (fix ``deviator_type`` to train a
    learner for one type); ``info["deviator_type"]``, ``env.deviator_type`` and ``env.episode_types``
    report them. The default ``action_scale`` is 1.5 times the largest equilibrium control of every type
    and target over the population's initial states (probability 1 − 10⁻⁹ for Gaussians, exact for
    Empirical) *along this equilibrium* (its path is fixed), not over every split as in the uniform
    case.

    ## Rendering

    ``render_mode="rgb_array"`` (the mode SB3's ``make_vec_env`` passes): an (H, W, 3) uint8 frame with the
    deviator (red diamond), the others (coloured by the target their path ends nearest to), the targets, the
    realized mean x̄_0 … x̄_k (the deviator included) and the anticipated x̂ (matplotlib, Agg; drawn by
    ``envs.collective_choice.render``).

    ## Vectorized

    ``gymnasium.make_vec(ENV_ID, num_envs=B, vectorization_mode="vector_entry_point", **same kwargs)`` gives
    :class:`envs.deviation_vector.DeviationVectorEnv`: B episodes as (B, ·) arrays, episode b of
    ``reset(seed=s)`` being this env's ``reset(seed=s + b)`` (as in a ``SyncVectorEnv``).

    ## Version History

    * v0: initial version; NonuniformGame (section 5) support added without changing the uniform behaviour.
    """

    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, n_agents: int | None = None, *, game: Game | NonuniformGame | None = None,
                 preset: str | None = None, population=None, initial_states: str | None = None, X0=None,
                 x0_seed: int = 0, deviator: int | None = None, equilibrium: Equilibrium | None = None,
                 selection: int = 0, others=None, observation: str = "local", action_scale=None,
                 dtype=np.float32, render_mode: str | None = None, agent_types=None,
                 deviator_type: int | None = None, oracle: bool = True, reward_scale: float = 1.0):
        try:
            x0_seed = as_seed(x0_seed)
        except (TypeError, ValueError) as exc:
            raise type(exc)(str(exc).replace("seed must", "x0_seed must", 1)) from None
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self._renderer = None
        reward_scale = check_reward_scale(reward_scale)
        # ------------------------------------------------------------ game, population, N, fixed X0
        if initial_states not in (None, "resample", "fixed"):
            raise ValueError(f"initial_states must be 'resample' or 'fixed', got {initial_states!r}")
        if initial_states == "resample" and isinstance(population, Empirical):
            raise ValueError("initial_states='resample' needs a distribution (Gaussian or GaussianMixture); "
                             "an Empirical population has fixed initial states")
        if initial_states == "resample" and X0 is not None:
            raise ValueError("X0 is only used with initial_states='fixed'")

        def types_of(inputs):  # section 5; None: drawn at every reset
            N = inputs.n_agents
            if deviator is not None and (isinstance(deviator, bool) or not isinstance(deviator, int | np.integer)
                                         or not 0 <= deviator < N):
                raise ValueError(f"deviator must be None or an integer in [0, {N}), got {deviator!r}")
            if deviator_type is not None:
                inputs.game.check_type_index(deviator_type)
            draw = None
            if inputs.X0 is not None:  # fixed types, drawn once from the weights (independent of X0)
                def draw(g, n):
                    return np.random.default_rng([x0_seed, 1]).choice(g.n_types, size=n, p=g.weights)
            return agent_types_for(inputs, agent_types, default=draw)

        setup = resolve_setup(n_agents, game=game, preset=preset, population=population, equilibrium=equilibrium,
                              X0=X0, initial_states=initial_states, x0_seed=x0_seed, agent_types=types_of,
                              selection=selection, min_agents=2)
        game, population, N, X0 = setup.game, setup.population, setup.n_agents, setup.X0
        initial_states, types_fixed = setup.initial_states, setup.agent_types
        if deviator_type is not None:
            deviator_type = game.check_type_index(deviator_type)
        if types_fixed is not None and deviator_type is not None:
            if not np.any(types_fixed == deviator_type):
                raise ValueError(f"deviator_type = {deviator_type}: no agent has this type")
            if deviator is not None and types_fixed[deviator] != deviator_type:
                raise ValueError(f"deviator {deviator} has type {types_fixed[deviator]}, not deviator_type "
                                 f"= {deviator_type}")
        if observation not in MODES:
            raise ValueError(f"observation must be one of {MODES}, got {observation!r}")
        if not isinstance(oracle, bool | np.bool_):
            raise TypeError(f"oracle must be a bool, got {type(oracle).__name__}")
        dtype = check_dtype(dtype)
        # ------------------------------------------------------------ equilibrium
        eq_population = setup.equilibrium_population
        equilibrium = setup.equilibrium  # the given one, else the fixed points' [selection] (solved here)
        if others is not None and not callable(getattr(others, "rollout", None)):
            raise TypeError(f"others must have a rollout(X0, *, agent_types=None) method, got {type(others).__name__}")
        # ------------------------------------------------------------ spaces
        scale = (control_bound(game, eq_population, N, [equilibrium]) if action_scale is None
                 else check_bound(action_scale, game.m, "action_scale"))
        self.action_scale = np.asarray(scale, dtype=np.float64)
        self.action_scale.setflags(write=False)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(game.m,), dtype=np.float32)
        low, high = observation_bounds(observation, game.n, game.l)
        self._slices = field_slices(observation, game.n, game.l)
        self.observation_space = spaces.Box(low.astype(dtype), high.astype(dtype), dtype=dtype)
        # ------------------------------------------------------------ state
        self.game = game
        self.population = population
        self.equilibrium = equilibrium
        self.others = others
        self.n_agents = N
        self.initial_states = initial_states
        self.observation_mode = observation
        self.dtype = dtype
        self.fixed_deviator = None if deviator is None else int(deviator)
        self.agent_types = types_fixed
        self.fixed_deviator_type = deviator_type
        self.oracle = bool(oracle)
        self.reward_scale = reward_scale
        Ad, Bd, M = game.type_arrays  # one single-agent simulator per type (its dynamics and terminal weights)
        self._cores = [CollectiveChoiceCore(game, 1, types=TypeTable(Ad[t:t + 1], Bd[t:t + 1], M[t:t + 1]), check=False)
                       for t in range(game.n_types)]
        self.core = self._cores[0]
        self._X0_fixed = X0
        self._fixed_cache = None  # (X, U, total, choice, oracle result) for fixed X0
        self._fixed_ceiling = None  # the one-step ceiling of the fixed X0 (uniform game, oracle on)
        self._episode = None
        self._k = 0
        self._x = None

    # ---------------------------------------------------------------- episode set-up
    def _population_trajectories(self, X0, types):
        """(X, U) of every agent playing the others' policy (the equilibrium's laws, or ``others``)."""
        if self.others is None:
            return self.equilibrium.rollout(X0, agent_types=types)
        X, U = self.others.rollout(X0, agent_types=types)
        return self.game._check_trajectory(np.asarray(X, dtype=np.float64), np.asarray(U, dtype=np.float64))

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode (Starting State); returns (observation, info)."""
        super().reset(seed=as_seed(seed))
        options = as_options(options)
        allowed = ("deviator", "X0", "agent_types")
        unknown = set(options) - set(allowed)
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; allowed: "
                             f"{', '.join(repr(a) for a in allowed)}")
        N = self.n_agents
        d = options.get("deviator", self.fixed_deviator)
        if d is not None and (isinstance(d, bool) or not isinstance(d, int | np.integer) or not 0 <= d < N):
            raise ValueError(f"options['deviator'] must be an integer in [0, {N}), got {d!r}")
        types = self.agent_types
        if self.initial_states == "fixed":
            if "X0" in options or "agent_types" in options:
                raise ValueError("options['X0'] and options['agent_types'] are only allowed with "
                                 "initial_states='resample'; build a new env for other fixed initial states")
            d = self._pick_deviator(d, types, drawn=False)
            X, U, total, res, costs = self.fixed_episode_data()
            ceil = self._fixed_ceiling
            row = d
        else:
            if "agent_types" in options:
                types = self.game.check_agent_types(options["agent_types"], N)
            X0 = None
            if "X0" in options:
                X0 = self.game._check_states(options["X0"], "options['X0']")
                if X0.shape[0] != N:
                    raise ValueError(f"options['X0'] must have shape ({N}, {self.game.n}), got {X0.shape}")
            d, X0, types = self.draw_episode(self.np_random, d, types, X0)
            X, U = self._population_trajectories(X0, types)
            total = X.sum(axis=1)
            if self.oracle:
                res, ceil = self._oracle(X, U, [d], types)
                costs = res.equilibrium_cost
            else:  # J_d of the joint trajectory, as the oracle computes it (same arithmetic)
                res = ceil = None
                costs = self.game.cost(X[:, d:d + 1], U[:, d:d + 1], mean=X.mean(axis=1), agent_types=types[d:d + 1])
            row = 0
        others_sum = total - X[:, d]
        theta = int(types[d])
        self.core = self._cores[theta]
        if self.others is not None:
            eq_target = int(self.core.nearest_target(X[-1, d:d + 1])[0])
        else:
            eq_target = int(self.equilibrium.choice(X[0, d:d + 1], agent_types=types[d:d + 1])[0])
        X0 = X[0]
        z0 = (X0.sum(axis=0) - X0[d]) / (N - 1)
        self._episode = ep = {
            "deviator": d, "X": X, "U": U, "others_sum": others_sum, "z0": z0,
            "equilibrium_target": eq_target,
            "equilibrium_cost": float(costs[row]),
            "cost": 0.0,
            "br_controls": None,
            "types": types,
            "deviator_type": theta,
        }
        if res is not None:
            ep.update(best_response_cost=float(res.best_response_cost[row]),
                      best_response_target=int(res.best_response_target[row]), exact_gain=float(res.eps[row]))
        if ceil is not None:
            ep.update(ceiling_cost=float(ceil.ceiling_cost[row]), ceiling_gain=float(ceil.ceiling_gain[row]))
        self._k = 0
        self._x = X0[d].copy()
        ep["x_hist"] = np.empty((self.game.steps + 1, self.game.n))
        ep["x_hist"][0] = self._x
        return self._observation(), self._summary(final=False)

    def draw_episode(self, rng: np.random.Generator, d=None, types=None, X0=None):
        """``initial_states="resample"``: an episode's (deviator, X0 (N, n), types (N,)), drawn from ``rng``
        in this order (each only if not given): the deviator index, X0 ~ P0 (N i.i.d. draws), and, when
        the types are not fixed, the types (i.i.d. with the game's weights, section 5)."""
        drawn = types is None
        d = self._pick_deviator(d, types, drawn, rng)
        if X0 is None:
            X0 = self.population.sample(self.n_agents, rng)
        if drawn:  # section 5: types i.i.d. with the game's weights, independent of X0
            types = rng.choice(self.game.n_types, size=self.n_agents, p=self.game.weights)
            if self.fixed_deviator_type is not None:
                types[d] = self.fixed_deviator_type
        return d, X0, types

    def _oracle(self, X, U, agents, types):
        """(ExploitabilityResult, CeilingResult or None) of ``agents`` (None: all) from one backward sweep:
        the exact best response and, in a uniform game, the one-step ceiling (:mod:`equilibrium.oracle.ceiling`)."""
        if isinstance(self.game, NonuniformGame):  # the one-step ceiling is implemented for uniform games only
            return best_responses(self.game, trajectories=(X, U), agents=agents, agent_types=types), None
        ceil = one_step_ceiling(self.game, trajectories=(X, U), agents=agents)
        return ceil.exploitability, ceil

    def fixed_episode_data(self):
        """``initial_states="fixed"``: (X, U, Σ_j x_j, oracle result or None, (N,) equilibrium costs) of the
        fixed initial states, every agent playing the others' policy (computed once, then cached)."""
        if self._fixed_cache is None:
            types = self.agent_types
            X, U = self._population_trajectories(self._X0_fixed, types)
            res, self._fixed_ceiling = self._oracle(X, U, None, types) if self.oracle else (None, None)
            costs = (res.equilibrium_cost if res is not None
                     else self.game.cost(X, U, mean=X.mean(axis=1), agent_types=types))
            self._fixed_cache = (X, U, X.sum(axis=1), res, costs)
        return self._fixed_cache

    def _pick_deviator(self, d, types, drawn: bool, rng: np.random.Generator | None = None) -> int:
        """The episode's deviator: d if given, else uniform over all agents. With ``deviator_type`` and
        types that are not drawn for this episode (fixed or given), the deviator must have that type
        (drawn uniformly among the agents of that type); drawn types get the deviator's type set.
        ``rng``: the generator of the draw (default ``self.np_random``)."""
        rng = self.np_random if rng is None else rng
        check = self.fixed_deviator_type is not None and types is not None and not drawn
        if d is not None:
            if check and types[d] != self.fixed_deviator_type:
                raise ValueError(f"deviator {d} has type {types[d]}, not deviator_type = {self.fixed_deviator_type}")
            return int(d)
        if check:
            pool = np.flatnonzero(types == self.fixed_deviator_type)
            if pool.size == 0:
                raise ValueError(f"deviator_type = {self.fixed_deviator_type}: no agent has this type")
            return int(pool[rng.integers(pool.size)])
        return int(rng.integers(self.n_agents))

    # ---------------------------------------------------------------- step
    def step(self, action):
        ep = self._episode
        if ep is None:
            raise RuntimeError("step() called before reset()")
        K = self.game.steps
        if self._k >= K:
            raise RuntimeError("step() called after the episode ended (k = K); call reset()")
        try:
            a = _to_float(action, "action")
        except TypeError:
            raise TypeError(f"action must be a real array of shape ({self.game.m},), got {action!r}") from None
        if a.shape != (self.game.m,):
            a = a.reshape(-1) if a.size == self.game.m else a
            if a.shape != (self.game.m,):
                raise ValueError(f"action must have shape ({self.game.m},), got shape {np.shape(action)}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {action!r}")
        u = np.clip(a, -1.0, 1.0) * self.action_scale
        k = self._k
        x = self._x[None]
        uu = u[None]
        mean = (ep["others_sum"][k] + self._x) / self.n_agents
        social, control = self.core.stage_cost(x, uu, mean)
        x_next = self.core.transition(x, uu)
        k += 1
        terminated = k >= K
        terminal = float(self.core.terminal_cost(x_next)[0]) if terminated else 0.0
        cost = float(social[0]) + float(control[0]) + terminal
        ep["cost"] += cost
        self._k = k
        self._x = x_next[0]
        ep["x_hist"][k] = self._x
        info = {"social_cost": float(social[0]), "control_cost": float(control[0]), "terminal_cost": terminal}
        if terminated:
            info.update(self._summary(final=True))
        return self._observation(), -cost * self.reward_scale, terminated, False, info

    # ---------------------------------------------------------------- observations and infos
    def _observation(self) -> np.ndarray:
        ep, k, sl = self._episode, self._k, self._slices
        obs = np.empty((1, *self.observation_space.shape), dtype=self.dtype)
        mean = (ep["others_sum"][k] + self._x)[None] / self.n_agents if "mean" in sl else None
        fill_observations(obs, sl, x=self._x[None], tau=k / self.game.steps, mean=mean, z0=ep["z0"][None],
                          split=self.equilibrium.split,
                          anticipated=self.equilibrium.mean_path[k] if "anticipated" in sl else None,
                          target=[ep["equilibrium_target"]])
        return obs[0]

    def _summary(self, final: bool) -> dict:
        ep = self._episode
        info = {k: ep[k] for k in ("deviator", "equilibrium_target", "best_response_target",
                                   "equilibrium_cost", "best_response_cost", "exact_gain", "ceiling_cost",
                                   "ceiling_gain") if k in ep}
        info["deviator_type"] = ep["deviator_type"]
        if final:
            gain = ep["equilibrium_cost"] - ep["cost"]
            info["deviator_cost"] = ep["cost"]
            info["gain"] = gain
            if "exact_gain" in ep:
                info["recovery"] = gain / ep["exact_gain"] if ep["exact_gain"] > 0 else float("nan")
            info["nearest_target"] = int(self.core.nearest_target(self._x[None])[0])
        return info

    # ---------------------------------------------------------------- rendering
    def render(self):
        """``render_mode="rgb_array"``: an (H, W, 3) uint8 frame of the current step (:meth:`render_frame`)."""
        if self.render_mode is None:
            import warnings

            warnings.warn("render() called without a render_mode; pass render_mode='rgb_array'", stacklevel=2)
            return None
        ep = self._episode
        if ep is None:
            raise RuntimeError("render() called before reset()")
        return self.render_frame(ep["X"], ep["deviator"], ep["x_hist"][: self._k + 1])

    def render_frame(self, X: np.ndarray, deviator: int, x_hist: np.ndarray) -> np.ndarray:
        """(H, W, 3) uint8 frame at step k = len(x_hist) − 1 (drawn by ``envs.collective_choice.render``).

        Args:
            X: (K+1, N, n) the others' trajectories (column ``deviator`` ignored).
            deviator: d; x_hist: (k+1, n) the deviator's states so far.

        Drawn: the others (coloured by the target their path ends nearest to), the deviator (red diamond),
        the targets, the realized mean x̄_0 … x̄_k (the deviator's own influence included) and the
        equilibrium's anticipated mean x̂ with its current point.
        """
        from .collective_choice.render import Renderer

        k, N = x_hist.shape[0] - 1, self.n_agents
        Xk = X[k].copy()
        Xk[deviator] = x_hist[k]
        mean_path = (X[: k + 1].sum(axis=1) - X[: k + 1, deviator] + x_hist) / N
        tgt = self.game.terminal_distance2(X[-1]).argmin(axis=1)
        tgt[deviator] = self.game.terminal_distance2(x_hist[k][None]).argmin(axis=1)[0]
        if self._renderer is None:
            self._renderer = Renderer(n_agents=N, fps=self.metadata["render_fps"])
        scene = {"game": self.game, "k": k, "X": Xk, "targets_of": tgt, "mean_path": mean_path,
                 "equilibrium": self.equilibrium, "highlight": int(deviator), "highlight_label": "deviator",
                 "title": f"Deviation-v0 (deviator {deviator} of N = {N})"}
        return self._renderer.render("rgb_array", scene)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # ---------------------------------------------------------------- reference policies
    @property
    def deviator(self) -> int:
        """Index of this episode's deviator."""
        if self._episode is None:
            raise RuntimeError("call reset() first")
        return self._episode["deviator"]

    @property
    def deviator_type(self) -> int:
        """This episode's deviator's type (0 in a uniform game)."""
        if self._episode is None:
            raise RuntimeError("call reset() first")
        return self._episode["deviator_type"]

    @property
    def episode_types(self) -> np.ndarray | None:
        """(N,) this episode's agent types (all 0 in a one-type game)."""
        if self._episode is None:
            raise RuntimeError("call reset() first")
        return self._episode["types"]

    @property
    def state(self) -> np.ndarray:
        """(n,) the deviator's current state (float64)."""
        if self._episode is None:
            raise RuntimeError("call reset() first")
        return self._x.copy()

    @property
    def k(self) -> int:
        """The current step k (0 … K)."""
        return self._k

    @property
    def fixed_initial_states(self) -> np.ndarray | None:
        """(N, n) the initial states of every episode with ``initial_states="fixed"``, else None."""
        if self._X0_fixed is None:
            return None
        X0 = self._X0_fixed.view()
        X0.setflags(write=False)
        return X0

    @property
    def trajectories(self) -> tuple[np.ndarray, np.ndarray]:
        """(X (K+1, N, n), U (K, N, m)) float64, read-only: this episode's joint trajectories of the others'
        policies, the deviator's column being its own path under its equilibrium (or ``others``) law;
        the input of :func:`equilibrium.best_responses` (``trajectories=``)."""
        ep = self._episode
        if ep is None:
            raise RuntimeError("call reset() first")
        X, U = ep["X"].view(), ep["U"].view()
        X.setflags(write=False)
        U.setflags(write=False)
        return X, U

    def equilibrium_action(self, target: int | None = None) -> np.ndarray:
        """(m,) float64 action of the equilibrium law at the current state (eq. (8) eq:ctr), scaled to [−1, 1].

        ``target=None``: the deviator's equilibrium law, u = −K_k x − k_k^c with c its equilibrium target
        (with ``others``: the deviator's action of that policy's precomputed trajectory at step k).
        ``target=j``: the equilibrium's tracking law towards p_j instead, u = −K_k x − k_k^j (the
        optimal control of an agent heading to p_j against the anticipated mean x̂; eq. (31) eq:ctrinit with the
        deviator's type in a NonuniformGame), whatever ``others`` is.
        """
        ep = self._episode
        if ep is None:
            raise RuntimeError("call reset() first")
        if target is not None and (isinstance(target, bool) or not isinstance(target, int | np.integer)
                                   or not 0 <= target < self.game.l):
            raise ValueError(f"target must be None or an integer in [0, {self.game.l}), got {target!r}")
        k = min(self._k, self.game.steps - 1)
        if self.others is None or target is not None:
            j = ep["equilibrium_target"] if target is None else int(target)
            u = self.equilibrium.control(k, self._x[None], choice=np.array([j]),
                                         agent_types=np.array([ep["deviator_type"]]))[0]
        else:
            u = ep["U"][k, ep["deviator"]]
        return u / self.action_scale

    def best_response_actions(self) -> np.ndarray:
        """(K, m) float64 the oracle's exact best-response controls of this episode, scaled to [−1, 1].

        Open loop against the others' fixed trajectories; played from the episode start they realize
        ``best_response_cost`` (if they fit in the action box, i.e. |a| ≤ 1, which holds with the
        default scale unless the best response is far from the equilibrium).
        """
        ep = self._episode
        if ep is None:
            raise RuntimeError("call reset() first")
        if ep["br_controls"] is None:
            res = best_responses(self.game, trajectories=(ep["X"], ep["U"]), agents=[ep["deviator"]],
                                 return_trajectories=True, agent_types=ep["types"])
            ep["br_controls"] = res.best_response_controls[:, 0] / self.action_scale
        return ep["br_controls"].copy()


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="envs.deviation:CollectiveChoiceDeviationEnv",
                 vector_entry_point="envs.deviation_vector:DeviationVectorEnv")
