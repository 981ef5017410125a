"""``collective_choice/Deviation-v0``: one agent of the N-agent collective-choice game deviates.

## Description

The N-agent game of ``collective_choice_v0`` (``shared/docs/design.md`` §1) seen by a single agent,
the *deviator* d, while the other N − 1 agents play fixed policies: by default the mean-field
equilibrium's feedback laws u_j = −K_k x_j − k_k^{c_j} (eq:ctr), which react only to their own
states. Their trajectories therefore do not depend on the deviator and are computed once at
``reset``; the realized mean the deviator is scored against is x̄_k = (Σ_{j≠d} x_{j,k} + x_{d,k}) / N,
its own influence included, so a step costs O(n), not O(N).

Every episode reports, for the same initial states (common random numbers), the deviator's realized
cost, the cost it would have had playing the equilibrium policy, and its exact best-response cost
from the ε oracle (:func:`equilibrium.best_responses`), so the gain of a learned deviator is measured
paired and its share of the exact gain is known (Theorem ``theorem:nash`` made quantitative).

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
target (its basin, eq:da; with ``others``, the target nearest to where that policy would take it).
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

With ``oracle=False`` the three oracle keys (``best_response_target``, ``best_response_cost``,
``exact_gain``) and ``recovery`` are absent and :func:`equilibrium.best_responses` is not called at
reset: for training envs, where the oracle's backward sweep (O(K) small products, about 9 ms per
episode at K = 100) would cost as much as the episode's steps. ``best_response_actions()`` still works.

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
                             agent_types=None, deviator_type=None, oracle=True)
```

* ``n_agents``: N ≥ 2 (default the preset's, or ``len(X0)``).
* ``game`` or ``preset`` (default ``DEFAULT_PRESET``); ``population`` (default the preset's).
* ``initial_states``: "resample" or "fixed" (Starting State); default "fixed" for Empirical
  populations, else "resample".
* ``X0``, ``x0_seed``: the fixed initial states, or the seed of their draw.
* ``deviator``: index in 0 … N−1, or None for a fresh uniform draw every episode.
* ``equilibrium``: an ``Equilibrium`` of ``game`` whose laws the others play; else
  ``selection`` indexes the fixed points sorted by social cost (0: the lowest social cost).
* ``others``: optional object with ``rollout(game, X0) -> (X, U)`` (e.g. an ``agents.Policy``) played
  by the others instead of the equilibrium; ``equilibrium_cost`` is then the deviator's cost had it
  played that policy too. The others' trajectories are precomputed: for policies that react to x̄
  (which contains the deviator) this ignores their O(1/N) reaction, and the oracle's values are
  first-order (see :mod:`equilibrium.oracle`).
* ``observation``: a mode of the table; ``action_scale``: (m,) or scalar b; ``dtype``: of the spaces.
* ``agent_types``, ``deviator_type``: NonuniformGame only (Nonuniform populations).
* ``oracle``: compute the exact best response of every episode at reset (Rewards; False for training).

## Nonuniform populations (paper section 5)

``game`` may be an :class:`equilibrium.NonuniformGame` (or ``preset`` a name of
``equilibrium.presets_nonuniform``, e.g. "scalar_preferences"): each agent has a type θ (its own
(Ad_θ, Bd_θ) and terminal weights M_θj). The others play their per-type laws u = −K_{j,k}^θ x − f_{j,k}^θ
(eq:ctrinit) of the nonuniform equilibrium; the deviator has a type too: its dynamics, terminal cost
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
case. ``others`` must then have ``rollout(game, X0, agent_types=...)``.

## Version History

* v0: initial version; NonuniformGame (section 5) support added without changing the uniform behaviour.
"""

from __future__ import annotations

from typing import ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from scipy.stats import chi2

from equilibrium import Empirical, Equilibrium, Game, Gaussian, GaussianMixture, NonuniformGame, best_responses
from equilibrium.presets import DEFAULT_PRESET
from equilibrium.presets import preset as get_preset
from equilibrium.presets_nonuniform import NONUNIFORM_PRESETS, nonuniform_preset

from .collective_choice.bounds import P_OUTSIDE, equilibrium_control_bound
from .collective_choice.core import CollectiveChoiceCore, TypeTable

__all__ = ["ENV_ID", "MODES", "CollectiveChoiceDeviationEnv"]

ENV_ID = "collective_choice/Deviation-v0"
MODES = ("local", "mean", "paper", "full", "target")


def _obs_size(mode: str, n: int, l: int) -> int:
    return {"local": n + 1, "mean": 2 * n + 1, "paper": 2 * n + l + 1, "full": 4 * n + l + 1,
            "target": 2 * n + l + 1}[mode]


class CollectiveChoiceDeviationEnv(gym.Env):
    """Single-deviator Gymnasium env of the collective-choice game (module docstring)."""

    metadata: ClassVar[dict] = {"render_modes": [], "render_fps": 10}

    def __init__(self, n_agents: int | None = None, *, game: Game | NonuniformGame | None = None,
                 preset: str | None = None, population=None, initial_states: str | None = None, X0=None,
                 x0_seed: int = 0, deviator: int | None = None, equilibrium: Equilibrium | None = None,
                 selection: int = 0, others=None, observation: str = "local", action_scale=None,
                 dtype=np.float32, render_mode: str | None = None, agent_types=None,
                 deviator_type: int | None = None, oracle: bool = True):
        if render_mode is not None:
            raise ValueError(f"render_mode must be None (this env does not render), got {render_mode!r}")
        self.render_mode = None
        # ------------------------------------------------------------ game and population
        if game is not None and preset is not None:
            raise ValueError(f"give either game or preset, not both (got game={game!r}, preset={preset!r})")
        if equilibrium is not None and not isinstance(equilibrium, Equilibrium):
            raise TypeError(f"equilibrium must be an equilibrium.Equilibrium, got {type(equilibrium).__name__}")
        pre = None
        if game is None:
            if equilibrium is not None and preset is None:
                game = equilibrium.game
            else:
                name = DEFAULT_PRESET if preset is None else preset
                pre = nonuniform_preset(name) if name in NONUNIFORM_PRESETS else get_preset(name)
                game = pre.game()
        if not isinstance(game, Game | NonuniformGame):
            raise TypeError(f"game must be an equilibrium.Game or NonuniformGame, got {type(game).__name__}")
        nonuniform = isinstance(game, NonuniformGame)
        if not nonuniform and (agent_types is not None or deviator_type is not None):
            raise ValueError("agent_types and deviator_type are only for a NonuniformGame (section 5); got "
                             f"agent_types={agent_types!r}, deviator_type={deviator_type!r}")
        if population is None:
            if equilibrium is not None:
                population = equilibrium.population
            elif pre is not None:
                population = pre.population()
            else:
                raise ValueError("population is required with a custom game")
        if not isinstance(population, Empirical | Gaussian | GaussianMixture):
            raise TypeError("population must be Empirical, Gaussian or GaussianMixture, got "
                            f"{type(population).__name__}")
        if population.n != game.n:
            raise ValueError(f"population has state dimension {population.n}, the game has n = {game.n}")
        if initial_states is None:
            initial_states = "fixed" if isinstance(population, Empirical) or X0 is not None else "resample"
        if initial_states not in ("resample", "fixed"):
            raise ValueError(f"initial_states must be 'resample' or 'fixed', got {initial_states!r}")
        if initial_states == "resample" and isinstance(population, Empirical):
            raise ValueError("initial_states='resample' needs a distribution (Gaussian or GaussianMixture); "
                             "an Empirical population has fixed initial states")
        if initial_states == "resample" and X0 is not None:
            raise ValueError("X0 is only used with initial_states='fixed'")
        # ------------------------------------------------------------ N and fixed X0
        if X0 is None and isinstance(population, Empirical):
            X0 = population.X0
        if X0 is not None:
            X0 = game._check_states(X0)
            if n_agents is not None and n_agents != X0.shape[0]:
                raise ValueError(f"n_agents = {n_agents} but X0 holds {X0.shape[0]} agents")
            n_agents = X0.shape[0]
        if n_agents is None:
            if pre is None:
                raise ValueError("n_agents is required unless it follows from a preset or X0")
            n_agents = pre.n_agents
        if isinstance(n_agents, bool) or not isinstance(n_agents, int | np.integer) or n_agents < 2:
            raise ValueError(f"n_agents must be an integer >= 2 (the deviator and the others), got {n_agents!r}")
        N = int(n_agents)
        if initial_states == "fixed" and X0 is None:
            X0 = population.sample(N, np.random.default_rng(x0_seed))
        if deviator is not None and (isinstance(deviator, bool) or not isinstance(deviator, int | np.integer)
                                     or not 0 <= deviator < N):
            raise ValueError(f"deviator must be None or an integer in [0, {N}), got {deviator!r}")
        types_fixed = None
        if nonuniform:
            if deviator_type is not None:
                deviator_type = game._check_type_index(deviator_type)
            if agent_types is None and equilibrium is not None and getattr(equilibrium, "agent_types", None) \
                    is not None and equilibrium.agent_types.size == N:
                agent_types = equilibrium.agent_types
            if agent_types is None and initial_states == "fixed":
                if isinstance(population, Empirical) and game.n_types > 1:
                    raise ValueError("agent_types (N,) is required with an Empirical population of a NonuniformGame "
                                     f"with {game.n_types} types (each agent's type is part of the population)")
                agent_types = np.random.default_rng([x0_seed, 1]).choice(game.n_types, size=N, p=game.weights)
            if agent_types is not None:
                types_fixed = game.check_agent_types(agent_types, N)
                types_fixed.setflags(write=False)
                if deviator_type is not None:
                    if not np.any(types_fixed == deviator_type):
                        raise ValueError(f"deviator_type = {deviator_type}: no agent has this type")
                    if deviator is not None and types_fixed[deviator] != deviator_type:
                        raise ValueError(f"deviator {deviator} has type {types_fixed[deviator]}, not deviator_type "
                                         f"= {deviator_type}")
        if observation not in MODES:
            raise ValueError(f"observation must be one of {MODES}, got {observation!r}")
        if not isinstance(oracle, bool | np.bool_):
            raise TypeError(f"oracle must be a bool, got {type(oracle).__name__}")
        dtype = np.dtype(dtype)
        if dtype not in (np.dtype(np.float32), np.dtype(np.float64)):
            raise ValueError(f"dtype must be float32 or float64, got {dtype}")
        # ------------------------------------------------------------ equilibrium
        eq_population = Empirical(X0) if initial_states == "fixed" else population
        if equilibrium is None:
            eqs = (game.fixed_points(eq_population, types_fixed) if nonuniform and initial_states == "fixed"
                   else game.fixed_points(eq_population))
            if isinstance(selection, bool) or not isinstance(selection, int | np.integer) or \
                    not -len(eqs) <= selection < len(eqs):
                raise ValueError(f"selection must index the {len(eqs)} equilibria (sorted by social cost), "
                                 f"got {selection!r}")
            equilibrium = eqs[selection]
        elif equilibrium.game is not game:
            eg = equilibrium.game
            if isinstance(eg, NonuniformGame) != nonuniform:
                raise ValueError(f"equilibrium was computed for a {type(eg).__name__}, the game is a "
                                 f"{type(game).__name__}")
            same = (eg.steps == game.steps and np.array_equal(eg.A, game.A) and np.array_equal(eg.B, game.B)
                    and np.array_equal(eg.targets, game.targets) and np.array_equal(eg.M, game.M)
                    and (eg.q, eg.r, eg.T) == (game.q, game.r, game.T))
            if not same:
                raise ValueError("equilibrium was computed for a different game than the one given")
        if others is not None and not callable(getattr(others, "rollout", None)):
            raise TypeError(f"others must have a rollout(game, X0) method, got {type(others).__name__}")
        # ------------------------------------------------------------ spaces
        if action_scale is None:
            scale = (_nonuniform_control_bound(equilibrium, eq_population) if nonuniform
                     else equilibrium_control_bound(game, eq_population, N))
        else:
            scale = np.broadcast_to(np.asarray(action_scale, dtype=np.float64), (game.m,)).copy()
            if not np.all(np.isfinite(scale)) or np.any(scale <= 0):
                raise ValueError(f"action_scale must be positive and finite (scalar or ({game.m},)), "
                                 f"got {action_scale!r}")
        self.action_scale = np.asarray(scale, dtype=np.float64)
        self.action_scale.setflags(write=False)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(game.m,), dtype=np.float32)
        n, l = game.n, game.l
        size = _obs_size(observation, n, l)
        low, high = np.full(size, -np.inf), np.full(size, np.inf)
        low[n], high[n] = 0.0, 1.0
        if observation in ("paper", "full"):
            s = 2 * n + 1 if observation == "paper" else 3 * n + 1
            low[s:s + l], high[s:s + l] = 0.0, 1.0
        elif observation == "target":
            low[2 * n + 1:], high[2 * n + 1:] = 0.0, 1.0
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
        self.nonuniform = nonuniform
        self.agent_types = types_fixed
        self.fixed_deviator_type = deviator_type
        self.oracle = bool(oracle)
        if nonuniform:  # one single-agent simulator per type (the deviator's dynamics and terminal weights)
            self._cores = [CollectiveChoiceCore(game, 1, types=TypeTable(game.Ad[t:t + 1], game.Bd[t:t + 1],
                                                                         game.M[t:t + 1]), check=False)
                           for t in range(game.n_types)]
        else:
            self._cores = [CollectiveChoiceCore(game, 1, check=False)]
        self.core = self._cores[0]
        self._X0_fixed = X0
        self._fixed_cache = None  # (X, U, total, choice, oracle result) for fixed X0
        self._episode = None
        self._k = 0
        self._x = None

    # ---------------------------------------------------------------- episode set-up
    def _population_trajectories(self, X0, types=None):
        if not self.nonuniform:
            if self.others is None:
                X, U = self.equilibrium.rollout(X0)
            else:
                X, U = self.others.rollout(self.game, X0)
                X, U = self.game._check_trajectory(X, U)
            return X, U
        if self.others is None:
            return self.equilibrium.rollout(X0, agent_types=types)
        X, U = self.others.rollout(self.game, X0, agent_types=types)
        X, U = np.asarray(X, dtype=np.float64), np.asarray(U, dtype=np.float64)
        K, N = self.game.steps, X0.shape[0]
        if X.shape != (K + 1, N, self.game.n) or U.shape != (K, N, self.game.m):
            raise ValueError(f"others.rollout must return X ({K + 1}, {N}, {self.game.n}) and U ({K}, {N}, "
                             f"{self.game.m}), got {X.shape} and {U.shape}")
        return X, U

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode (Starting State); returns (observation, info)."""
        super().reset(seed=seed)
        options = {} if options is None else dict(options)
        allowed = ("deviator", "X0", "agent_types") if self.nonuniform else ("deviator", "X0")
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
            if self._fixed_cache is None:
                X, U = self._population_trajectories(self._X0_fixed, types)
                res = (best_responses(self.game, trajectories=(X, U), **self._types_kw(types)) if self.oracle
                       else None)
                costs = (res.equilibrium_cost if res is not None
                         else self.game.cost(X, U, mean=X.mean(axis=1), **self._types_kw(types)))
                self._fixed_cache = (X, U, X.sum(axis=1), res, costs)
            X, U, total, res, costs = self._fixed_cache
            row = d
        else:
            if self.nonuniform and "agent_types" in options:
                types = self.game.check_agent_types(options["agent_types"], N)
            drawn = self.nonuniform and types is None
            d = self._pick_deviator(d, types, drawn)
            if "X0" in options:
                X0 = self.game._check_states(options["X0"], "options['X0']")
                if X0.shape[0] != N:
                    raise ValueError(f"options['X0'] must have shape ({N}, {self.game.n}), got {X0.shape}")
            else:
                X0 = self.population.sample(N, self.np_random)
            if drawn:  # section 5: types i.i.d. with the game's weights, independent of X0
                types = self.np_random.choice(self.game.n_types, size=N, p=self.game.weights)
                if self.fixed_deviator_type is not None:
                    types[d] = self.fixed_deviator_type
            X, U = self._population_trajectories(X0, types)
            total = X.sum(axis=1)
            if self.oracle:
                res = best_responses(self.game, trajectories=(X, U), agents=[d], **self._types_kw(types))
                costs = res.equilibrium_cost
            else:  # J_d of the joint trajectory, as the oracle computes it (same arithmetic)
                res = None
                costs = self.game.cost(X[:, d:d + 1], U[:, d:d + 1], mean=X.mean(axis=1), **self._types_kw(types, d))
            row = 0
        others_sum = total - X[:, d]
        theta = int(types[d]) if self.nonuniform else 0
        self.core = self._cores[theta]
        if self.others is not None:
            eq_target = int(self.core.nearest_target(X[-1, d:d + 1])[0])
        elif self.nonuniform:
            eq_target = int(self.equilibrium.choice(X[0, d:d + 1], agent_types=types[d:d + 1])[0])
        else:
            eq_target = int(self.equilibrium.choice(X[0, d:d + 1])[0])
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
        self._k = 0
        self._x = X0[d].copy()
        return self._observation(), self._summary(final=False)

    def _types_kw(self, types, d: int | None = None) -> dict:
        """``agent_types=`` for NonuniformGame calls: of every agent, or of agent d only."""
        if not self.nonuniform:
            return {}
        return {"agent_types": types if d is None else types[d:d + 1]}

    def _pick_deviator(self, d, types, drawn: bool) -> int:
        """The episode's deviator: d if given, else uniform over all agents. With ``deviator_type`` and
        types that are not drawn for this episode (fixed or given), the deviator must have that type
        (drawn uniformly among the agents of that type); drawn types get the deviator's type set."""
        check = self.fixed_deviator_type is not None and types is not None and not drawn
        if d is not None:
            if check and types[d] != self.fixed_deviator_type:
                raise ValueError(f"deviator {d} has type {types[d]}, not deviator_type = {self.fixed_deviator_type}")
            return int(d)
        if check:
            pool = np.flatnonzero(types == self.fixed_deviator_type)
            if pool.size == 0:
                raise ValueError(f"deviator_type = {self.fixed_deviator_type}: no agent has this type")
            return int(pool[self.np_random.integers(pool.size)])
        return int(self.np_random.integers(self.n_agents))

    # ---------------------------------------------------------------- step
    def step(self, action):
        ep = self._episode
        if ep is None:
            raise RuntimeError("step() called before reset()")
        K = self.game.steps
        if self._k >= K:
            raise RuntimeError("step() called after the episode ended (k = K); call reset()")
        a = np.asarray(action, dtype=np.float64)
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
        info = {"social_cost": float(social[0]), "control_cost": float(control[0]), "terminal_cost": terminal}
        if terminated:
            info.update(self._summary(final=True))
        return self._observation(), -cost, terminated, False, info

    # ---------------------------------------------------------------- observations and infos
    def _observation(self) -> np.ndarray:
        ep, n, k, mode = self._episode, self.game.n, self._k, self.observation_mode
        obs = np.empty(self.observation_space.shape, dtype=self.dtype)
        obs[:n] = self._x
        obs[n] = k / self.game.steps
        if mode == "local":
            return obs
        mean = (ep["others_sum"][k] + self._x) / self.n_agents
        if mode == "mean":
            obs[n + 1:] = mean
        elif mode == "paper":
            obs[n + 1:2 * n + 1] = ep["z0"]
            obs[2 * n + 1:] = self.equilibrium.split
        elif mode == "full":
            s = n + 1
            obs[s:s + n] = mean
            obs[s + n:s + 2 * n] = ep["z0"]
            obs[s + 2 * n:s + 2 * n + self.game.l] = self.equilibrium.split
            obs[s + 2 * n + self.game.l:] = self.equilibrium.mean_path[k]
        else:  # target
            obs[n + 1:2 * n + 1] = mean
            obs[2 * n + 1:] = 0.0
            obs[2 * n + 1 + ep["equilibrium_target"]] = 1.0
        return obs

    def _summary(self, final: bool) -> dict:
        ep = self._episode
        info = {k: ep[k] for k in ("deviator", "equilibrium_target", "best_response_target",
                                   "equilibrium_cost", "best_response_cost", "exact_gain") if k in ep}
        if self.nonuniform:
            info["deviator_type"] = ep["deviator_type"]
        if final:
            gain = ep["equilibrium_cost"] - ep["cost"]
            info["deviator_cost"] = ep["cost"]
            info["gain"] = gain
            if "exact_gain" in ep:
                info["recovery"] = gain / ep["exact_gain"] if ep["exact_gain"] > 0 else float("nan")
            info["nearest_target"] = int(self.core.nearest_target(self._x[None])[0])
        return info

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
        """(N,) this episode's agent types (NonuniformGame), else None."""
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
        """(m,) float64 action of the equilibrium law at the current state (eq:ctr), scaled to [−1, 1].

        ``target=None``: the deviator's equilibrium law, u = −K_k x − k_k^c with c its equilibrium target
        (with ``others``: the deviator's action of that policy's precomputed trajectory at step k).
        ``target=j``: the equilibrium's tracking law towards p_j instead, u = −K_k x − k_k^j (the
        optimal control of an agent heading to p_j against the anticipated mean x̂; eq:ctrinit with the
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
            kw = {"agent_types": np.array([ep["deviator_type"]])} if self.nonuniform else {}
            u = self.equilibrium.control(k, self._x[None], np.array([j]), **kw)[0]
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
                                 return_trajectories=True, **self._types_kw(ep["types"]))
            ep["br_controls"] = res.best_response_controls[:, 0] / self.action_scale
        return ep["br_controls"].copy()


def _nonuniform_control_bound(eq, population, margin: float = 1.5) -> np.ndarray:
    """(m,) b with |u_{k,c}| ≤ b_c for the controls of a nonuniform equilibrium, every type and target.

    Along the equilibrium (its anticipated path x̂ is fixed) an agent of type θ heading to target j
    from x_0 plays u_k = −K_{j,k}^θ x_k − f_{j,k}^θ (eq:ctrinit) with x_k = Φ_j^θ(k) x_0 + o_j^θ(k), so
    u_k = G x_0 + h is affine in x_0. Its maximum over the population's region of initial states is
    |G c + h|_c + |(G L)_c| over an ellipsoid {c + L z : |z| ≤ 1} (each Gaussian component, radius
    the χ² quantile of 1 − P_OUTSIDE, as in ``envs.collective_choice.bounds``), or the exact maximum
    over the agents of an Empirical population. Taken over every type θ and target j (a deviator of
    any type may head anywhere), times ``margin``; a component whose bound is 0 gets 10⁻³ of the
    largest. Unlike the uniform bound it holds for this equilibrium, not every split.
    """
    game = eq.game
    K = game.steps
    gain = np.moveaxis(eq.tracking.gain, 2, 1)                      # (types, l, K, m, n)
    ff = np.moveaxis(eq.tracking.feedforward, 2, 1)                 # (types, l, K, m)
    Phi = game.closed_loop_transitions[:, :, :K]                    # (types, l, K, n, n)
    off = game.coefficients(eq.mean_path).offsets[:, :, :K]         # (types, l, K, n)
    G = -np.einsum("tjkmn,tjkna->tjkma", gain, Phi)
    h = -np.einsum("tjkmn,tjkn->tjkm", gain, off) - ff
    bound = np.zeros(game.m)
    if isinstance(population, Empirical):
        X0 = population.X0
        for t in range(game.n_types):  # loop over types and targets; (K, N, m) each
            for j in range(game.l):
                u = np.einsum("kma,na->knm", G[t, j], X0) + h[t, j][:, None, :]
                bound = np.maximum(bound, np.abs(u).max(axis=(0, 1)))
    else:
        comps = population.components if isinstance(population, GaussianMixture) else (population,)
        for comp in comps:  # loop over mixture components
            vals, vecs = np.linalg.eigh(np.asarray(comp.cov, dtype=float))
            keep = vals > 1e-12 * max(1.0, float(vals.max(initial=0.0)))
            F = vecs[:, keep] * np.sqrt(vals[keep])
            rho = float(np.sqrt(chi2.ppf(1.0 - P_OUTSIDE, df=max(int(keep.sum()), 1))))
            GF = np.einsum("tjkma,ar->tjkmr", G, F)
            spread = rho * np.sqrt(np.einsum("tjkmr,tjkmr->tjkm", GF, GF))
            centre = np.abs(np.einsum("tjkma,a->tjkm", G, comp.mean) + h)
            bound = np.maximum(bound, (centre + spread).max(axis=(0, 1, 2)))
    bound = margin * bound
    top = float(bound.max())
    return np.maximum(bound, 1e-3 * top if top > 0 else 1.0)


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="envs.deviation:CollectiveChoiceDeviationEnv")
