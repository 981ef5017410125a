"""The natively vectorized ``collective_choice/Deviation-v0``: B deviation episodes stepped as arrays.

```python
import gymnasium as gym
import envs  # registers the id
venv = gym.make_vec("collective_choice/Deviation-v0", num_envs=4096, vectorization_mode="vector_entry_point",
                    preset="paper_binary", n_agents=100, oracle=False)
obs, info = venv.reset(seed=0)                       # obs (B, d)
obs, rewards, terminated, truncated, info = venv.step(venv.unwrapped.equilibrium_action())   # (B, m)
```

(``vectorization_mode`` may be omitted: Gymnasium then uses the registered vector entry point; ``"sync"``
gives a ``SyncVectorEnv`` of single envs, which plays the same episodes.) Same keyword arguments, spaces,
rewards and infos as the single env :class:`envs.deviation.CollectiveChoiceDeviationEnv`
(its module docstring is the reference; this one states only what differs), plus ``num_envs`` = B ≥ 1 and
``autoreset_mode``.

## What is computed, and how

The other N − 1 agents of an episode play fixed laws that react only to their own states (the
equilibrium's u = −K_k x − k_k^c, eq. (8) eq:ctr; per type u = −K_{j,k}^θ x − f_{j,k}^θ, eq. (31) eq:ctrinit), so they
enter the deviator's problem only through their sum S_k = Σ_{j≠d} x_{j,k}, and each of them is affine in
its initial state, x_{j,k} = Φ_c^θ(k) x_{j,0} + o_c^θ(k) for an agent of type θ in basin c (one type in a
uniform Game: Φ_k x_{j,0} + g^c_k). At every (auto)reset the sums of all B episodes are computed in one pass
(:func:`equilibrium.oracle.population_sum_paths`),

    Σ_j x_{j,k} = Σ_{(θ, c)} [Φ_c^θ(k) Σ_{j ∈ (θ, c)} x_{j,0} + n_{θc} o_c^θ(k)]   (n_{θc}: agents in the cell),

from the B × N initial states, their types and basins only: O(B N n) work and memory at reset, O(B K n)
kept, never a (K, B, N, n) trajectory. The deviator's own equilibrium path (its paired ``equilibrium_cost``,
the oracle's input) is one rollout of B states. Each step is then O(B (n + m)) array arithmetic: the
realized mean x̄_k = (S_k + x_{d,k}) / N, the costs and the transition from the single-env simulator
:class:`envs.collective_choice.CollectiveChoiceCore` (here with B rows, one deviator per episode: the
single source of the reward formula). ``equilibrium_cost`` is ``Game.cost`` of the deviator's path
against its episode's mean; with ``oracle=True`` the exact best responses of the B deviators come from one
batched backward sweep (:func:`equilibrium.oracle.deviator_best_responses`). With ``others=`` (any
policy with ``rollout``) the others' trajectories are rolled out episode by episode at reset (N × K memory
at a time, Python loop over episodes), as in the single env.

## Seeding (the same episodes as ``SyncVectorEnv``)

Episode slot b has its own numpy Generator, seeded exactly as Gymnasium seeds sub-env b of a
``SyncVectorEnv`` of single envs: ``reset(seed=s)`` seeds slot b with s + b (``seed`` may also be a list of
B seeds, or None: fresh entropy on first use, then each slot's generator continues). Each slot draws its
deviator, X0 and types from it in the single env's order (``CollectiveChoiceDeviationEnv.draw_episode``).
Hence ``make_vec(..., vectorization_mode="vector_entry_point")`` and ``make_vec(..., vectorization_mode=
"sync")`` play the same episodes, reset after reset (the equality is tested to 1e-12 relative): episode b of
a ``reset(seed=s)`` is the single env's ``reset(seed=s + b)``. The draws are one Python call per slot
(generators cannot be batched); everything after them is batched.

## Autoreset and episode end

Every episode lasts exactly K steps (``terminated`` at k = K, never truncated), so the B episodes run in
lockstep: they start at the same reset and end on the same step. ``autoreset_mode`` (stated in
``metadata["autoreset_mode"]``, Gymnasium 1.x semantics):

* ``AutoresetMode.NEXT_STEP`` (default, as ``SyncVectorEnv``): the step after the final one resets every
  episode, ignores the actions and returns the reset observations, zero rewards and the reset infos;
* ``AutoresetMode.SAME_STEP``: the final step resets at once; its ``info`` holds ``final_obs`` (an object
  array of the final observations) and ``final_info`` (the final step's info dict, with masks), merged with
  the reset info (the mode the SB3 adapter :class:`agents.vector.DeviationSB3VecEnv` uses);
* ``AutoresetMode.DISABLED``: ``step`` after the end raises ``RuntimeError`` until ``reset()``.

## Infos

Gymnasium's convention: a dict of (B,) arrays, each key ``key`` with a boolean mask ``_key`` marking the
episodes that have it, with exactly the keys and dtypes that a ``SyncVectorEnv`` of single envs returns.
Every step: ``social_cost``, ``control_cost``, ``terminal_cost``. The final step (and, for what is known at
the start, the reset): ``deviator``, ``equilibrium_target``, ``equilibrium_cost``, ``deviator_cost``,
``gain``, ``nearest_target``; with the oracle ``best_response_target``, ``best_response_cost``,
``exact_gain``, ``recovery`` (and in a uniform game ``ceiling_cost``, ``ceiling_gain``); ``deviator_type``
(0 in a uniform game).

## Errors

``num_envs`` < 1, actions not of shape (B, m) and NaN/inf actions raise ``ValueError`` naming the argument.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from equilibrium import NonuniformGame
from equilibrium._blas import single_threaded_blas
from equilibrium._validation import _to_float, as_options, as_seed, check_magnitude
from equilibrium.oracle import deviator_best_responses, deviator_ceiling, population_sum_paths

from .collective_choice.core import CollectiveChoiceCore
from .deviation import CollectiveChoiceDeviationEnv, fill_observations

__all__ = ["DeviationVectorEnv", "population_sum_paths"]


def _oracle_keys(res, rows=None) -> dict[str, np.ndarray]:
    """The oracle's info keys (the single env's names) of an ExploitabilityResult, optionally at ``rows``."""
    sel = slice(None) if rows is None else rows
    return {"best_response_target": np.asarray(res.best_response_target[sel]).astype(int),
            "best_response_cost": np.array(res.best_response_cost[sel], dtype=float),
            "exact_gain": np.array(res.eps[sel], dtype=float)}


def _ceiling_keys(ceil, rows=None) -> dict[str, np.ndarray]:
    """The one-step ceiling's info keys (``ceiling_cost``, ``ceiling_gain``) of a CeilingResult."""
    sel = slice(None) if rows is None else rows
    return {"ceiling_cost": np.array(ceil.ceiling_cost[sel], dtype=float),
            "ceiling_gain": np.array(ceil.ceiling_gain[sel], dtype=float)}


def _check_num_envs(num_envs) -> int:
    if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer) or num_envs < 1:
        raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
    return int(num_envs)


class DeviationVectorEnv(VectorEnv):
    """B deviation episodes of ``collective_choice/Deviation-v0`` stepped as arrays (module docstring).

    Args:
        num_envs: B ≥ 1.
        n_agents, **kwargs: the single env's arguments (:class:`~envs.deviation.CollectiveChoiceDeviationEnv`).
        autoreset_mode: ``gymnasium.vector.AutoresetMode`` (or its value string); default NEXT_STEP.
        render_mode: None or "rgb_array" (draws episode 0 with the single env's renderer).

    Attributes:
        single_env: the single env built from the same arguments (its validation, equilibrium, action
            scale and spaces are this env's; it also replays episode 0 for rendering).
    """

    metadata: ClassVar[dict] = {"render_modes": ["rgb_array"], "render_fps": 10,
                                "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, n_agents: int | None = None, *,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, render_mode: str | None = None,
                 **kwargs):
        B = _check_num_envs(num_envs)
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(f"autoreset_mode must be a gymnasium.vector.AutoresetMode, got {autoreset_mode!r}"
                             ) from None
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        single = CollectiveChoiceDeviationEnv(n_agents, render_mode=render_mode, **kwargs)
        self.single_env = single
        self.num_envs = B
        self.render_mode = render_mode
        self.metadata = {**type(self).metadata, "autoreset_mode": mode}
        self.autoreset_mode = mode
        self.single_observation_space = single.observation_space
        self.single_action_space = single.action_space
        self.observation_space = batch_space(single.observation_space, B)
        self.action_space = batch_space(single.action_space, B)
        for name in ("game", "population", "equilibrium", "others", "n_agents", "initial_states", "observation_mode",
                     "dtype", "oracle", "action_scale", "reward_scale", "fixed_deviator",
                     "agent_types", "fixed_deviator_type"):
            setattr(self, name, getattr(single, name))
        game = self.game
        # every game follows equilibrium.protocol: a uniform Game is the one-type game (all types 0)
        self._slices = single._slices
        self._K, self._n, self._m = game.steps, game.n, game.m
        self.core = CollectiveChoiceCore(game, B, agent_types=np.zeros(B, dtype=np.intp), check=False)
        self._rngs: list[np.random.Generator | None] = [None] * B
        self._X0 = (np.empty((B, self.n_agents, self._n)) if self.initial_states == "resample" else None)
        self._ep: dict[str, Any] | None = None
        self._k = 0
        self._x: np.ndarray | None = None
        self._cost = np.zeros(B)
        self._ended = False
        self._render_episode = None

    # ---------------------------------------------------------------- seeding and reset
    def _seed(self, seed) -> None:
        B = self.num_envs
        if seed is None:
            seeds = [None] * B
        elif isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            seeds = [as_seed(seed) + b for b in range(B)]
        elif isinstance(seed, list | tuple | np.ndarray):
            seeds = [as_seed(s) for s in seed]
            if len(seeds) != B:
                raise ValueError(f"seed must be None, an int or a list of {B} seeds, got {len(seeds)} seeds")
        else:
            as_seed(seed)  # raises: not None, not an integer >= 0
        for b, s in enumerate(seeds):  # one Generator per episode slot (SyncVectorEnv's seeding)
            if s is not None or self._rngs[b] is None:
                self._rngs[b] = seeding.np_random(s)[0]
        if isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            self._np_random, self._np_random_seed = seeding.np_random(int(seed))

    def reset(self, *, seed=None, options: dict | None = None):
        """Start B new episodes; returns (observations (B, d), info dict of arrays)."""
        self._seed(seed)
        options = as_options(options)
        allowed = ("deviator", "X0", "agent_types")  # the single env's options
        unknown = set(options) - set(allowed)
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; allowed: "
                             f"{', '.join(repr(a) for a in allowed)}")
        self._new_episodes(options)
        return self._observations(), self._info(final=False)

    def _option(self, options: dict, key: str, shape: tuple, dtype):
        if key not in options:
            return None
        v = np.asarray(options[key])
        if v.dtype.kind not in "biuf":  # complex or text: refused, never cast
            raise TypeError(f"options[{key!r}] must be an array of real numbers, got dtype {v.dtype}")
        if v.shape == shape[1:] and key != "deviator":
            v = np.broadcast_to(v, shape)
        elif key == "deviator" and v.ndim == 0:
            v = np.full(self.num_envs, v)
        if v.shape != shape:
            raise ValueError(f"options[{key!r}] must have shape {shape}, got {v.shape}")
        return v.astype(dtype)

    def _new_episodes(self, options: dict) -> None:
        # the reset's products have inner dimension n or l (e.g. (B N, n) @ (n, l) basin scores): one OpenBLAS
        # thread is faster, and on a loaded machine several times faster, than spinning up its thread pool
        with single_threaded_blas():
            self._draw_and_solve(options)

    def _draw_and_solve(self, options: dict) -> None:
        """The B new episodes: per-slot draws, then every batched pass (module docstring)."""
        B, N, n, K = self.num_envs, self.n_agents, self._n, self._K
        single, game, eq = self.single_env, self.game, self.equilibrium
        dev_opt = options.get("deviator", self.fixed_deviator)
        if dev_opt is not None:
            dv = np.asarray(dev_opt)
            if dv.ndim == 0:
                dv = np.full(B, dv)
            if dv.shape != (B,) or not np.issubdtype(dv.dtype, np.integer) or dv.min() < 0 or dv.max() >= N:
                raise ValueError(f"options['deviator'] must be an integer or ({B},) integers in [0, {N}), "
                                 f"got {dev_opt!r}")
        X0_opt = self._option(options, "X0", (B, N, n), np.float64)
        types_opt = self._option(options, "agent_types", (B, N), np.int64)
        if self.initial_states == "fixed" and (X0_opt is not None or types_opt is not None):
            raise ValueError("options['X0'] and options['agent_types'] are only allowed with "
                             "initial_states='resample'; build a new env for other fixed initial states")
        if X0_opt is not None and not np.all(np.isfinite(X0_opt)):
            raise ValueError("options['X0'] must be finite (no NaN or inf)")
        if X0_opt is not None:
            check_magnitude(X0_opt, "options['X0']")
        d = np.empty(B, dtype=np.int64)
        ar = np.arange(B)
        if self.initial_states == "fixed":
            X, U, total, res, costs = single.fixed_episode_data()
            types_fixed = self.agent_types
            for b in range(B):  # loop over episode slots: one draw from each slot's generator
                db = None if dev_opt is None else int(dv[b])
                d[b] = single._pick_deviator(db, types_fixed, False, self._rngs[b])
            types_d = types_fixed[d]
            Xd, Ud = X[:, d], U[:, d]
            others_sum = total[:, None, :] - Xd
            X0d = X[0, d]
            z0 = (X[0].sum(axis=0) - X0d) / (N - 1)
            eq_cost = costs[d]
            br = None if res is None else _oracle_keys(res, d)
            if br is not None and single._fixed_ceiling is not None:
                br.update(_ceiling_keys(single._fixed_ceiling, d))
            types_all = None
        else:
            X0 = self._X0
            types_all = np.empty((B, N), dtype=np.int64)
            for b in range(B):  # loop over episode slots: the single env's draws, from each slot's generator
                db = None if dev_opt is None else int(dv[b])
                tb = self.agent_types if types_opt is None else game.check_agent_types(types_opt[b], N)
                d[b], X0[b], types_all[b] = single.draw_episode(self._rngs[b], db, tb,
                                                                None if X0_opt is None else X0_opt[b])
            X0d = X0[ar, d]
            types_d = types_all[ar, d]
            if self.others is None:
                choice = eq.choice(X0.reshape(B * N, n), agent_types=types_all.ravel()).reshape(B, N)
                total = population_sum_paths(eq, X0, choice=choice, agent_types=types_all)
                Xd, Ud = eq.rollout(X0d, choice=choice[ar, d], agent_types=types_d)
                others_sum = total - Xd
            else:
                others_sum = np.empty((K + 1, B, n))
                Xd = np.empty((K + 1, B, n))
                Ud = np.empty((K, B, self._m))
                for b in range(B):  # loop over episodes: a general policy is rolled out per episode
                    Xb, Ub = single._population_trajectories(X0[b], types_all[b])
                    others_sum[:, b] = Xb.sum(axis=1) - Xb[:, d[b]]
                    Xd[:, b], Ud[:, b] = Xb[:, d[b]], Ub[:, d[b]]
            z0 = (X0.sum(axis=1) - X0d) / (N - 1)
            # one sweep: best responses and the one-step ceiling (implemented for uniform games only)
            if self.oracle and not isinstance(game, NonuniformGame):
                c = deviator_ceiling(game, Xd, Ud, others_sum, N)
                eq_cost, br = c.exploitability.equilibrium_cost, _oracle_keys(c.exploitability)
                br.update(_ceiling_keys(c))
            elif self.oracle:
                r = deviator_best_responses(game, Xd, Ud, others_sum, N, agent_types=types_d)
                eq_cost, br = r.equilibrium_cost, _oracle_keys(r)
            else:  # J_d of the joint trajectory against its own episode's mean (Game.cost)
                eq_cost = game.cost(Xd, Ud, mean=(others_sum + Xd) / N, agent_types=types_d)
                br = None
        self.core.set_agent_types(types_d)
        if self.others is not None:
            eq_target = self.core.nearest_target(Xd[-1])
        else:
            eq_target = eq.choice(X0d, agent_types=types_d)
        self._ep = {"deviator": d, "others_sum": others_sum, "z0": z0, "equilibrium_target": eq_target,
                    "equilibrium_cost": np.asarray(eq_cost, dtype=np.float64), "types_d": types_d, "Ud": Ud,
                    "Xd": Xd, "types": types_all, "br": br, "br_controls": None}
        self._render_episode = None
        self._k = 0
        self._x = X0d.copy()
        self._hist0 = np.empty((K + 1, n))  # episode 0's deviator states, for render()
        self._hist0[0] = self._x[0]
        self._cost = np.zeros(B)
        self._ended = False

    # ---------------------------------------------------------------- step
    def step(self, actions):
        """Step the B episodes with ``actions`` (B, m) in [−1, 1] units (module docstring for autoreset)."""
        if self._ep is None:
            raise RuntimeError("step() called before reset()")
        B, K = self.num_envs, self._K
        if self._ended:
            if self.autoreset_mode == AutoresetMode.NEXT_STEP:
                self._new_episodes({})
                zeros = np.zeros(B, dtype=bool)
                return self._observations(), np.zeros(B), zeros, zeros.copy(), self._info(final=False)
            raise RuntimeError("step() called after the episodes ended (k = K); call reset()")
        try:
            a = _to_float(actions, "actions")
        except TypeError:
            raise TypeError(f"actions must be a real array of shape ({B}, {self._m}), got {actions!r:.80}") from None
        if a.shape != (B, self._m):
            raise ValueError(f"actions must have shape ({B}, {self._m}) (num_envs, m), got shape {np.shape(actions)}")
        if not np.isfinite(a).all():
            bad = np.flatnonzero(~np.isfinite(a).all(axis=1))
            raise ValueError(f"actions must be finite: episodes {bad[:10].tolist()} have NaN or inf actions")
        u = np.clip(a, -1.0, 1.0)
        u *= self.action_scale
        ep, k, x = self._ep, self._k, self._x
        mean = ep["others_sum"][k] + x
        mean /= self.n_agents
        core = self.core
        social, control = core.stage_cost(x, u, mean)
        x_next = core.transition(x, u)
        k += 1
        cost = social + control
        terminated = k >= K
        terminal = core.terminal_cost(x_next) if terminated else np.zeros(B)
        cost += terminal
        self._cost += cost
        self._k, self._x = k, x_next
        self._hist0[k] = x_next[0]
        rewards = cost * (-self.reward_scale)
        info = _masked({"social_cost": social, "control_cost": control, "terminal_cost": terminal}, B)
        term = np.full(B, terminated)
        obs = self._observations()
        if terminated:
            info.update(self._info(final=True))
            self._ended = True
            if self.autoreset_mode == AutoresetMode.SAME_STEP:
                final_obs = np.empty(B, dtype=object)
                final_obs[:] = list(obs)
                final_info = info
                self._new_episodes({})
                obs = self._observations()
                info = {"final_obs": final_obs, "_final_obs": np.ones(B, dtype=bool),
                        "final_info": final_info, "_final_info": np.ones(B, dtype=bool)}
                info.update(self._info(final=False))
        return obs, rewards, term, np.zeros(B, dtype=bool), info

    # ---------------------------------------------------------------- observations and infos
    def _observations(self) -> np.ndarray:
        ep, k, sl = self._ep, self._k, self._slices
        obs = np.empty((self.num_envs, *self.single_observation_space.shape), dtype=self.dtype)
        mean = (ep["others_sum"][k] + self._x) / self.n_agents if "mean" in sl else None
        return fill_observations(obs, sl, x=self._x, tau=k / self._K, mean=mean, z0=ep["z0"],
                                 split=self.equilibrium.split,
                                 anticipated=self.equilibrium.mean_path[k] if "anticipated" in sl else None,
                                 target=ep["equilibrium_target"])

    def _info(self, final: bool) -> dict:
        """The single env's summary keys (``CollectiveChoiceDeviationEnv._summary``) as masked arrays."""
        ep, B = self._ep, self.num_envs
        info = {"deviator": ep["deviator"].astype(int), "equilibrium_target": ep["equilibrium_target"].astype(int),
                "equilibrium_cost": ep["equilibrium_cost"].copy()}
        if ep["br"] is not None:
            info.update({k: v.copy() for k, v in ep["br"].items()})
        info["deviator_type"] = ep["types_d"].astype(int)
        if final:
            gain = ep["equilibrium_cost"] - self._cost
            info["deviator_cost"] = self._cost.copy()
            info["gain"] = gain
            if ep["br"] is not None:
                with np.errstate(divide="ignore", invalid="ignore"):
                    info["recovery"] = np.where(info["exact_gain"] > 0, gain / info["exact_gain"], np.nan)
            info["nearest_target"] = self.core.nearest_target(self._x).astype(int)
        return _masked(info, B)

    # ---------------------------------------------------------------- reference policies and state
    def _require(self) -> dict:
        if self._ep is None:
            raise RuntimeError("call reset() first")
        return self._ep

    @property
    def k(self) -> int:
        """The current step k (0 … K), common to the B episodes."""
        return self._k

    @property
    def state(self) -> np.ndarray:
        """(B, n) the deviators' current states (float64)."""
        self._require()
        return self._x.copy()

    @property
    def deviator(self) -> np.ndarray:
        """(B,) the episodes' deviator indices."""
        return self._require()["deviator"].copy()

    @property
    def deviator_type(self) -> np.ndarray:
        """(B,) the deviators' types (zeros in a uniform game)."""
        return self._require()["types_d"].astype(np.int64)

    @property
    def episode_initial_states(self) -> np.ndarray:
        """(B, N, n) every agent's initial state in each episode (read-only; fixed mode: one X0 broadcast)."""
        self._require()
        if self._X0 is None:
            X0 = np.broadcast_to(self.single_env.fixed_initial_states, (self.num_envs, self.n_agents, self._n))
        else:
            X0 = self._X0.view()
        X0.setflags(write=False)
        return X0

    @property
    def episode_types(self) -> np.ndarray:
        """(B, N) the agents' types of each episode (all 0 in a one-type game)."""
        ep = self._require()
        if ep["types"] is None:
            return np.broadcast_to(self.agent_types, (self.num_envs, self.n_agents))
        return ep["types"].copy()

    @property
    def others_sum(self) -> np.ndarray:
        """(K+1, B, n) Σ_{j≠d} x_{j,k} of each episode (read-only)."""
        s = self._require()["others_sum"].view()
        s.setflags(write=False)
        return s

    def equilibrium_action(self, target=None) -> np.ndarray:
        """(B, m) float64 action of the deviators' equilibrium laws at the current states, in [−1, 1] units.

        As the single env's ``equilibrium_action``: ``target=None`` the deviator's own law (with ``others``
        its action along that policy's precomputed path), ``target`` (int or (B,) ints) the equilibrium's
        tracking law towards that target.
        """
        ep = self._require()
        k = min(self._k, self._K - 1)
        if target is not None:
            t = np.asarray(target)
            if t.ndim == 0:
                t = np.full(self.num_envs, t)
            if t.shape != (self.num_envs,) or not np.issubdtype(t.dtype, np.integer) or t.min() < 0 \
                    or t.max() >= self.game.l:
                raise ValueError(f"target must be None, an integer or ({self.num_envs},) integers in "
                                 f"[0, {self.game.l}), got {target!r}")
        if self.others is None or target is not None:
            j = ep["equilibrium_target"] if target is None else t
            u = self.equilibrium.control(k, self._x, choice=j, agent_types=ep["types_d"])
        else:
            u = ep["Ud"][k]
        return u / self.action_scale

    def best_response_actions(self) -> np.ndarray:
        """(K, B, m) float64 the oracle's exact open-loop best-response controls of the B episodes, scaled to
        [−1, 1] (computed on first call per episode, even with ``oracle=False``)."""
        ep = self._require()
        if ep["br_controls"] is None:
            r = deviator_best_responses(self.game, ep["Xd"], ep["Ud"], ep["others_sum"], self.n_agents,
                                        agent_types=ep["types_d"], return_trajectories=True)
            ep["br_controls"] = r.best_response_controls / self.action_scale
        return ep["br_controls"].copy()

    def render(self):
        """``rgb_array``: a frame of episode 0 (the single env's drawing; its others are rolled out on the first
        call of each episode)."""
        if self.render_mode is None:
            return None
        ep = self._require()
        if self._render_episode is None:
            if self.initial_states == "fixed":
                X = self.single_env.fixed_episode_data()[0]
            else:
                X = self.single_env._population_trajectories(self._X0[0], ep["types"][0])[0]
            self._render_episode = X
        return self.single_env.render_frame(self._render_episode, int(ep["deviator"][0]),
                                            self._hist0[: self._k + 1])

    def close(self, **kwargs):
        self.single_env.close()


def _masked(info: dict, B: int) -> dict:
    """Add Gymnasium's ``_key`` masks (every episode has every key)."""
    out = {}
    for key, v in info.items():
        out[key] = v
        out[f"_{key}"] = np.ones(B, dtype=bool)
    return out
