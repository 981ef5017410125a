"""``collective_choice_v0``: the N-agent collective-choice game of Salhab, Malhamé and Le Ny (IEEE TAC 2018).

## Description

N agents with linear dynamics each pick one of l targets p_1 … p_l and steer towards it, while a
social cost pulls every agent towards the population mean (the paper's eq: agents dynamics,
eq:sysinde). The environment simulates the project's exact discrete-time game
(``shared/docs/design.md`` §1): dt = T / K, (Ad, Bd) the zero-order-hold discretization of (A, B),

    x_{i,k+1} = Ad x_{i,k} + Bd u_{i,k},    k = 0 … K−1,
    J_i = Σ_k dt (q/2 |x_{i,k} − x̄_k|² + r/2 |u_{i,k}|²) + M/2 min_j |x_{i,K} − p_j|²,

with x̄_k the mean of all N agents (the agent itself included). With an ``equilibrium.NonuniformGame``
(paper section 5, eq:nonuniformdyna, eq:sysininitial) agent i has its own type θ_i: dynamics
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
choice (the agent's basin, eq:da, fixed at reset), and then ``nearest_target`` holds the nearest one.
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
* ``agent_types``: NonuniformGame only: None (the Empirical equilibrium's types if given, else
  ``proportional_types(game.weights, N)``), an (N,) integer array (required for an Empirical
  population with several types), or "sample" (redrawn at every reset). ``env.agent_types`` holds them.

``env(**kw)`` is the AEC version (``parallel_to_aec`` + ``OrderEnforcingWrapper``); ``raw_env(**kw)``
the AEC version without wrappers. ``envs.collective_choice.save_episode(env_or_frames, path)`` writes
a GIF (no ffmpeg needed) or an MP4.

## Version History

* v0: initial version (uniform and nonuniform games).
"""

from __future__ import annotations

import inspect

import numpy as np
from pettingzoo.utils import wrappers
from pettingzoo.utils.conversions import parallel_to_aec

from .collective_choice import (
    CollectiveChoiceCore,
    CollectiveChoiceEnv,
    TypeTable,
    equilibrium_control_bound,
    proportional_types,
    save_episode,
)

__all__ = [
    "CollectiveChoiceCore",
    "CollectiveChoiceEnv",
    "TypeTable",
    "env",
    "equilibrium_control_bound",
    "parallel_env",
    "proportional_types",
    "raw_env",
    "save_episode",
]


def parallel_env(n_agents: int | None = None, *, game=None, preset: str | None = None, population=None,
                 observation: str = "local", dtype=np.float32, max_cycles: int | None = None,
                 render_mode: str | None = None, equilibrium=None, clip_actions: bool = True, action_bound=None,
                 agent_types=None, record: bool = False, render_max_agents: int = 2000) -> CollectiveChoiceEnv:
    """The ParallelEnv (module docstring for the arguments)."""
    return CollectiveChoiceEnv(n_agents, game=game, preset=preset, population=population, observation=observation,
                               dtype=dtype, max_cycles=max_cycles, render_mode=render_mode, equilibrium=equilibrium,
                               clip_actions=clip_actions, action_bound=action_bound, agent_types=agent_types,
                               record=record, render_max_agents=render_max_agents)


def raw_env(*args, **kwargs):
    """The AEC version without wrappers: ``parallel_to_aec(parallel_env(...))`` (same arguments)."""
    return parallel_to_aec(parallel_env(*args, **kwargs))


def env(*args, **kwargs):
    """The AEC version with PettingZoo's usual wrapper (OrderEnforcingWrapper); same arguments as ``parallel_env``.

    Clipping of out-of-bounds actions is done (vectorized) by the parallel env itself when
    ``clip_actions=True``, so ClipOutOfBoundsWrapper, which would warn on each clipped action, is not added.
    """
    return wrappers.OrderEnforcingWrapper(raw_env(*args, **kwargs))


# raw_env and env take exactly parallel_env's arguments: inspect.signature shows them (one list, one place)
raw_env.__signature__ = inspect.signature(parallel_env).replace(return_annotation=inspect.Signature.empty)
env.__signature__ = raw_env.__signature__
