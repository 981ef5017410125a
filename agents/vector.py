"""Array-level stable-baselines3 VecEnvs: the native training route of the deviators and shared learners.

Two adapters, both one array step per call (no per-episode env objects, no per-agent dicts):

* :class:`DeviationSB3VecEnv`: an SB3 ``VecEnv`` over the natively vectorized deviation env
  (:class:`envs.deviation_vector.DeviationVectorEnv`, built with ``autoreset_mode=DISABLED``). SB3's
  semantics: when the episodes end (they end together, every episode lasts K steps) the adapter stores
  ``terminal_observation`` in each info, resets at once and returns the first observations of the next
  episodes (``TimeLimit.truncated`` is False: the horizon is a termination). Infos are a list of dicts
  (the vector env's masked arrays split per episode). :func:`make_native_vec_env` puts the learner forms of
  a :class:`~agents.deviators.DeviationTask` between the two as Gymnasium vector wrappers (residual action,
  equilibrium features, potential shaping, target options) computed for all B episodes at once with the
  single-env wrappers' own functions (``closed_loop_control``, ``target_features``, ``value_potential``).
  The route is the default of :func:`agents.deviators.make_vec_env`; seeded with s it plays the episodes of
  the ``DummyVecEnv`` route (env b reset with s + b), which stays as the tested fallback.
* :class:`SharedSB3VecEnv`: parameter sharing. E copies of ``collective_choice_v0`` exposed as N · E
  sub-envs (copy c, agent i at index c N + i), stepped as one (E N, ·) array per call: the copies' envs draw
  the initial states (``reset_arrays``), the step uses the vectorized core's cost and transition functions
  on all E N rows with each row's copy mean, the env's observation builder, action clipping and truncation,
  and the task's action scaling and reward shaping on whole arrays. Default of
  :func:`agents.shared.make_shared_vec_env`; the SuperSuit route there (the standard PettingZoo recipe) plays
  the same episodes with the same observations, rewards and dones. Infos are empty dicts (the per-agent
  cost parts of the last step are the arrays ``last_step``); ``terminal_observation`` on the final step.
  The task's ParallelEnv wrappers declare what the adapter reproduces (an ``array_form`` property,
  :data:`ARRAY_FORM_KEYS`: ``ScaledActions`` and ``SharedShaping`` do); a task with any other wrapper raises
  :class:`NotVectorizedError`, and ``make_shared_vec_env`` then takes the SuperSuit route.

:class:`ArrayVecMonitor` is SB3's ``VecMonitor`` without its per-sub-env Python loop at every step (the same
``episode`` infos), the monitor of both routes of :func:`agents.shared.make_shared_vec_env` and of
:func:`make_native_vec_env`.

Normalization used by the project's learners: SB3's ``VecNormalize`` (observations, and rewards with
``norm_reward``) on top of either adapter, its statistics frozen and saved with the model; the deviation env
also has ``reward_scale`` (rewards −c × cost, infos unscaled).
"""

from __future__ import annotations

import copy
import time
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorWrapper
from gymnasium.vector.utils import batch_space
from stable_baselines3.common.vec_env import VecMonitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from envs.collective_choice.observations import field_slices

from .forms import RESIDUAL_BASES, closed_loop_control, target_features, value_potential

__all__ = [
    "ARRAY_FORM_KEYS",
    "ArrayVecMonitor",
    "DeviationSB3VecEnv",
    "NotVectorizedError",
    "SharedSB3VecEnv",
    "VectorEquilibriumFeatures",
    "VectorPotentialShaping",
    "VectorResidualAction",
    "VectorTargetOptions",
    "make_native_vec_env",
    "native_supported",
    "split_infos",
]


def split_infos(info: dict, n: int) -> list[dict]:
    """A Gymnasium vector info (arrays with ``_key`` masks) as n per-env dicts (SB3's list of infos)."""
    out: list[dict] = [{} for _ in range(n)]
    for key, val in info.items():
        if key.startswith("_"):
            continue
        mask = info.get(f"_{key}")
        if isinstance(val, dict):
            for b, sub in enumerate(split_infos(val, n)):
                if mask is None or mask[b]:
                    out[b][key] = sub
            continue
        rows = val.tolist() if isinstance(val, np.ndarray) and val.dtype != object else list(val)
        if mask is None or mask.all():
            for d, v in zip(out, rows, strict=True):
                d[key] = v
        else:
            for b in np.flatnonzero(mask):
                out[b][key] = rows[b]
    return out


class _Lockstep(VecEnv):
    """SB3 VecEnv plumbing shared by the two adapters (attributes resolve on ``self._target``)."""

    _target: Any

    def step_async(self, actions) -> None:
        self._actions = actions

    def get_attr(self, attr_name: str, indices=None) -> list:
        if attr_name == "render_mode":
            value = getattr(self._target, "render_mode", None)
        elif attr_name == "unwrapped":
            value = getattr(self._target, "unwrapped", self._target)
        else:
            value = getattr(self._target, attr_name)
        return [value] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value, indices=None) -> None:
        setattr(self._target, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        """Calls the method once on the batched env; its result is returned for every index."""
        result = getattr(self._target, method_name)(*method_args, **method_kwargs)
        return [result] * len(self._get_indices(indices))

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._get_indices(indices))

    def _seed_list(self):
        seeds = self._seeds
        self._reset_seeds()
        return None if all(s is None for s in seeds) else seeds


class ArrayVecMonitor(VecMonitor):
    """SB3's ``VecMonitor`` with its bookkeeping as array operations (used by
    :func:`agents.shared.make_shared_vec_env` on both of its routes and by :func:`make_native_vec_env`).

    ``VecMonitor.step_wait`` visits every sub-env in a Python loop at every step; here the returns and lengths
    are accumulated as arrays (as VecMonitor does), and only the sub-envs whose episode ended get VecMonitor's
    ``episode`` info ``{"r", "l", "t"}`` (plus ``info_keywords``; ``r`` and ``l`` the same numpy scalars), its
    episode count, the zeroed counters and the ``results_writer`` rows in the same order. The one difference:
    ``t`` (seconds since construction) is read once per step for all the episodes that end at that step, not
    once per episode. A subclass, so SB3's ``is_vecenv_wrapped(env, VecMonitor)`` (``evaluate_policy``'s
    monitor check) sees it.
    """

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self.episode_returns += rewards
        self.episode_lengths += 1
        new_infos = list(infos)
        if not dones.any():
            return obs, rewards, dones, new_infos
        ended = np.flatnonzero(dones)
        t = round(time.time() - self.t_start, 6)
        for i, r, n in zip(ended.tolist(), self.episode_returns[ended], self.episode_lengths[ended], strict=True):
            info = infos[i].copy()  # loop over the ended episodes only
            episode_info = {"r": r, "l": n, "t": t}
            for key in self.info_keywords:
                episode_info[key] = info[key]
            info["episode"] = episode_info
            if self.results_writer:
                self.results_writer.write_row(episode_info)
            new_infos[i] = info
        self.episode_count += ended.size
        self.episode_returns[ended] = 0
        self.episode_lengths[ended] = 0
        return obs, rewards, dones, new_infos


# ---------------------------------------------------------------------------- deviation env
class DeviationSB3VecEnv(_Lockstep):
    """SB3 VecEnv over a lockstep Gymnasium VectorEnv (autoreset DISABLED), e.g. the vector deviation env.

    Args:
        venv: a :class:`gymnasium.vector.VectorEnv` whose unwrapped env has
            ``metadata["autoreset_mode"] == AutoresetMode.DISABLED`` and whose episodes end together
            (:class:`envs.deviation_vector.DeviationVectorEnv`, possibly under vector wrappers).
    """

    def __init__(self, venv):
        mode = venv.unwrapped.metadata.get("autoreset_mode")
        if mode != AutoresetMode.DISABLED:
            raise ValueError(f"venv must be built with autoreset_mode=AutoresetMode.DISABLED, got {mode!r}")
        self.venv = venv
        self._target = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions = None

    def reset(self):
        obs, info = self.venv.reset(seed=self._seed_list(), options=self._options[0] or None)
        self._reset_options()
        self.reset_infos = split_infos(info, self.num_envs)
        return obs

    def step_wait(self):
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        done = terminated | truncated
        infos = split_infos(info, self.num_envs)
        if done.any():
            if not done.all():
                raise RuntimeError("the episodes of a lockstep vector env must end together")
            for b, d in enumerate(infos):
                d["terminal_observation"] = obs[b]
                d["TimeLimit.truncated"] = bool(truncated[b] and not terminated[b])
            obs, reset_info = self.venv.reset()
            self.reset_infos = split_infos(reset_info, self.num_envs)
        return obs, np.asarray(rewards, dtype=np.float32), done, infos

    def render(self, mode: str | None = None):
        return self.venv.render()

    def get_images(self):
        return [self.venv.render()]

    def close(self) -> None:
        self.venv.close()


class VectorResidualAction(VectorWrapper):
    """:class:`agents.deviators.ResidualAction` for B episodes: action a_eq + ρ ⊙ clip(a, −1, 1), (B, m)."""

    def __init__(self, env, scale=1.0, base: str = "feedback"):
        from .policies import MFGPolicy

        super().__init__(env)
        if base not in RESIDUAL_BASES:
            raise ValueError(f"base must be one of {RESIDUAL_BASES}, got {base!r}")
        m = env.single_action_space.shape[0]
        self.scale = np.broadcast_to(np.asarray(scale, dtype=np.float64), (m,)).copy()
        if not np.all(np.isfinite(self.scale)) or np.any(self.scale <= 0):
            raise ValueError(f"scale must be positive and finite, got {scale!r}")
        self.base = base
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, shape=(m,), dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, env.num_envs)
        self._mfg = MFGPolicy(env.unwrapped.equilibrium) if base == "closed_loop" else None
        self._nominal = None

    def reset(self, **kwargs):
        out = self.env.reset(**kwargs)
        if self.base == "nominal":
            base = self.env.unwrapped
            _, U = base.equilibrium.rollout(base.state)
            self._nominal = U / base.action_scale
        return out

    def base_action(self) -> np.ndarray:
        base = self.env.unwrapped
        if self.base == "feedback":
            return base.equilibrium_action()
        if self.base == "closed_loop":
            u = closed_loop_control(self._mfg, base.k, base.state, agent_types=base.deviator_type)
            return u / base.action_scale
        return self._nominal[min(base.k, len(self._nominal) - 1)]

    def step(self, actions):
        a = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0)
        return self.env.step(self.base_action() + self.scale * a)


class VectorEquilibriumFeatures(VectorWrapper):
    """:class:`agents.deviators.EquilibriumFeatures` for B episodes (appends (B, l m) features)."""

    def __init__(self, env):
        from .policies import MFGPolicy

        super().__init__(env)
        base = env.unwrapped
        self._mfg = MFGPolicy(base.equilibrium)
        sp = env.single_observation_space
        lm = base.game.l * base.game.m
        low = np.concatenate([sp.low, np.full(lm, -np.inf)]).astype(sp.dtype)
        high = np.concatenate([sp.high, np.full(lm, np.inf)]).astype(sp.dtype)
        self.single_observation_space = gym.spaces.Box(low, high, dtype=sp.dtype)
        self.observation_space = batch_space(self.single_observation_space, env.num_envs)

    def _features(self, obs):
        base = self.env.unwrapped
        f = target_features(self._mfg, base.k, base.state, base.action_scale, agent_types=base.deviator_type)
        return np.concatenate([obs, f], axis=1).astype(self.single_observation_space.dtype)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return self._features(obs), info

    def step(self, actions):
        obs, r, term, trunc, info = self.env.step(actions)
        return self._features(obs), r, term, trunc, info


class VectorPotentialShaping(VectorWrapper):
    """:class:`agents.deviators.PotentialShaping` for B episodes: r + Φ_{k+1}(x_{k+1}) − Φ_k(x_k)."""

    def __init__(self, env):
        from .policies import MFGPolicy

        super().__init__(env)
        self._mfg = MFGPolicy(env.unwrapped.equilibrium)
        self._phi = None

    def _potential(self) -> np.ndarray:
        base = self.env.unwrapped
        return value_potential(self._mfg, base.k, base.state, agent_types=base.deviator_type)

    def reset(self, **kwargs):
        out = self.env.reset(**kwargs)
        self._phi = self._potential()
        return out

    def step(self, actions):
        obs, reward, term, trunc, info = self.env.step(actions)
        phi = self._potential()
        shaped = np.asarray(reward, dtype=np.float64) + (phi - self._phi)
        self._phi = phi
        return obs, shaped, term, trunc, info


class VectorTargetOptions(VectorWrapper):
    """:class:`agents.target_options.TargetOptions` for B episodes: action (B,) targets, one decision per
    episode, the option played to the horizon with ``equilibrium_action(target=j)`` for all B at once."""

    def __init__(self, env):
        super().__init__(env)
        self.n_targets = env.unwrapped.game.l
        self.single_action_space = gym.spaces.Discrete(self.n_targets)
        self.action_space = batch_space(self.single_action_space, env.num_envs)

    def step(self, actions):
        j = np.asarray(actions).reshape(-1)
        B = self.num_envs
        if j.shape != (B,) or not np.issubdtype(j.dtype, np.integer) or j.min() < 0 or j.max() >= self.n_targets:
            raise ValueError(f"actions must be ({B},) target indices in [0, {self.n_targets}), got {actions!r}")
        base = self.env.unwrapped
        total = np.zeros(B)
        steps = 0
        while True:
            obs, r, term, trunc, info = self.env.step(base.equilibrium_action(target=j))
            total += r
            steps += 1
            if (term | trunc).all():
                break
        info = dict(info)
        info.update(option=j.astype(int), _option=np.ones(B, dtype=bool), env_steps=np.full(B, steps),
                    _env_steps=np.ones(B, dtype=bool))
        return obs, total, np.ones(B, dtype=bool), np.zeros(B, dtype=bool), info


def native_supported(task) -> bool:
    """Whether :func:`make_native_vec_env` vectorizes every form of ``task`` (else the DummyVecEnv route)."""
    known = {"target_options", "residual", "shaping", "features"}
    extra_forms = [f for f in ("hybrid",) if getattr(task, f, False)]
    return not extra_forms and all(hasattr(task, f) for f in known)


def make_native_vec_env(task, n_envs: int, *, reward_scale: float = 1.0):
    """The native route of :func:`agents.deviators.make_vec_env`: a VecMonitor (:class:`ArrayVecMonitor`, true
    returns) then the reward scale over :class:`DeviationSB3VecEnv` over the task's vectorized forms over the
    vector deviation env (oracle off, autoreset DISABLED)."""
    from envs.deviation_vector import DeviationVectorEnv

    if not native_supported(task):
        raise ValueError(f"the task's forms are not vectorized natively: {task!r}; use vectorization='dummy'")
    venv = DeviationVectorEnv(int(n_envs), task.n_agents, **task.env_kwargs(oracle=False),
                              autoreset_mode=AutoresetMode.DISABLED)
    if task.target_options:
        venv = VectorTargetOptions(venv)
    else:
        if task.residual is not None:
            venv = VectorResidualAction(venv, task.residual_scale, base=task.residual)
        if task.features:
            venv = VectorEquilibriumFeatures(venv)
        if task.shaping:
            venv = VectorPotentialShaping(venv)
    out = ArrayVecMonitor(DeviationSB3VecEnv(venv))
    if reward_scale != 1.0:
        out = _VecScaleReward(out, reward_scale)
    return out


def _VecScaleReward(venv, scale: float):
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class VecScaleReward(VecEnvWrapper):
        """Rewards × ``scale`` (after VecMonitor, which records the true returns)."""

        def reset(self):
            return self.venv.reset()

        def step_wait(self):
            obs, r, done, infos = self.venv.step_wait()
            return obs, (r * scale).astype(np.float32), done, infos

    return VecScaleReward(venv)


# ---------------------------------------------------------------------------- parameter sharing
ARRAY_FORM_KEYS = ("bound", "actions", "values")
"""What a ParallelEnv wrapper may declare in its ``array_form`` for :class:`SharedSB3VecEnv`:
``bound`` b (actions in [−1, 1], u = b · clip(a, −1, 1)), ``actions`` a map (k, X (N, n), a (N, m), *,
agent_types (N,)) ↦ U (N, m) of one copy's learner actions to physical controls (instead of ``bound``; the
copy's agent types as drawn at its reset), ``values`` a :class:`~agents.policies.TrackingPolicy` whose
potential −min_j V_k^{θ j} (each row's type θ) shapes the rewards."""


class NotVectorizedError(TypeError):
    """The task's env has a wrapper that the native adapter does not reproduce (use the SuperSuit route)."""


class SharedSB3VecEnv(_Lockstep):
    """N agents × E copies of ``collective_choice_v0`` as N · E SB3 sub-envs (module docstring).

    Args:
        task: an :class:`agents.shared.SharedTask` (its ``make_env()`` gives each copy, its action scaling and
            its reward shaping).
        n_copies: E ≥ 1.

    Attributes:
        envs: the E ParallelEnvs: they draw each episode's initial states (``reset_arrays``, their seeded
            Generators); the E N rows are then stepped here as one array, with the core's cost and transition
            functions and the env's observation builder, clipping and truncation rule (the envs' own states
            stay at k = 0; ``render`` is not supported).
        last_step: the cost parts of the last step, (E N,) arrays ``social``, ``control``, ``terminal``.
    """

    def __init__(self, task, n_copies: int = 1):
        from envs.collective_choice import CollectiveChoiceCore
        from envs.collective_choice.env import CollectiveChoiceEnv

        if isinstance(n_copies, bool) or not isinstance(n_copies, int | np.integer) or n_copies < 1:
            raise ValueError(f"n_copies must be an integer >= 1, got {n_copies!r}")
        E = int(n_copies)
        self.envs, bounds, values, self._action_maps = [], [], [], []
        for _ in range(E):  # loop over copies, each a vectorized N-agent core
            w = task.make_env()
            bound, value, action_map = None, None, None
            while not isinstance(w, CollectiveChoiceEnv):
                # wrappers declare what the adapter must reproduce (an ``array_form`` property of their own class:
                # wrappers forward unknown attributes to the env they wrap); any other wrapper is refused
                prop = type(w).__dict__.get("array_form")
                form = prop.fget(w) if isinstance(prop, property) else None
                if not isinstance(form, dict) or set(form) - set(ARRAY_FORM_KEYS) or \
                        ((action_map is not None or bound is not None) and ({"bound", "actions"} & set(form))):
                    raise NotVectorizedError(f"SharedSB3VecEnv reproduces wrappers with an array_form {ARRAY_FORM_KEYS}"
                                             f" (one action form); the task's env has {type(w).__name__}")
                bound = form.get("bound", bound)
                action_map = form.get("actions", action_map)
                value = form.get("values", value)
                w = w.env
            self.envs.append(w)
            bounds.append(bound)
            values.append(value)
            self._action_maps.append(action_map)
        base = self.envs[0]
        self.n_agents = N = base.num_agents_max
        self.n_copies = E
        self._scaled = bounds[0] is not None or self._action_maps[0] is not None
        self._bound = bounds[0]
        # b tiled to the (E N, m) controls: an elementwise product over whole arrays, not a broadcast of (m,) rows
        self._bound_rows = None if self._bound is None else \
            np.ascontiguousarray(np.broadcast_to(self._bound, (N * E, base.game.m)), dtype=np.float64)
        self._values = values[0]
        self._target = base
        m = base.game.m
        act = gym.spaces.Box(-1.0, 1.0, shape=(m,), dtype=np.float32) if self._scaled \
            else base.action_space(base.possible_agents[0])
        super().__init__(N * E, base.observation_space(base.possible_agents[0]), act)
        # one core of E N rows for the stateless pieces of the step (costs, transition: the single source of
        # the reward formula), and the copies' observation builder applied to all rows (modes without
        # per-copy constants: "local", "mean", with the type one-hot)
        types = base.core.agent_types
        self._core = CollectiveChoiceCore(base.game, N * E, types=base.core.types,
                                          agent_types=None if types is None else np.tile(types, E), check=False)
        self._obs = copy.copy(base.observation_builder)
        if self._obs.mode not in ("local", "mean"):
            raise NotVectorizedError(f"SharedSB3VecEnv supports the 'local' and 'mean' observations, got "
                                     f"{self._obs.mode!r}")
        self._obs_mean = "mean" in field_slices(self._obs.mode, base.game.n, base.game.l)
        self._X = None
        self._mean = None
        self._k = 0
        self._end = min(int(base.max_cycles), self._core.steps)
        self._phi = None
        # the env's own clip to its (read-only) action_bound can change a control unless every control is
        # b · clip(a, −1, 1) with |b| ≤ that bound
        self._env_clips = base.clip_actions and not (self._bound is not None and self._action_maps[0] is None
                                                     and bool(np.all(np.abs(self._bound) <= base.action_bound)))
        self.last_step: dict[str, np.ndarray] = {}

    def _row_means(self, X: np.ndarray) -> np.ndarray:
        """(E, n) each copy's mean x̄_k (the realized mean of its N agents, as the core computes it)."""
        N, E = self.n_agents, self.n_copies
        m = np.add.reduce(X.reshape(E, N, -1), axis=1)
        m /= N
        return m

    def reset(self):
        seeds = self._seed_list()
        seed = None if seeds is None else seeds[0]
        X0, types = [], []
        for c, env in enumerate(self.envs):  # loop over copies: each draws its X0 (SuperSuit seeds copy c with s + c)
            X0.append(env.reset_arrays(seed=None if seed is None else seed + c))
            types.append(env.core.agent_types)
        self._X = np.concatenate(X0)
        if types[0] is not None:
            t = np.concatenate(types)
            self._core.set_agent_types(t)
            self._obs.set_types(t)
        base = self.envs[0]
        self._k = 0
        self._end = min(int(base.max_cycles), self._core.steps)  # read at reset, as the env does
        self._mean = self._row_means(self._X)
        if self._values is not None:
            self._phi = self._potential()
        self._reset_options()
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return self._build_obs(self._X, 0, self._mean)

    def _potential(self) -> np.ndarray:
        return value_potential(self._values, self._k, self._X, agent_types=self._core.agent_types)

    def _build_obs(self, X: np.ndarray, k: int, mean: np.ndarray) -> np.ndarray:
        """The env's observation builder on all E N rows (x̄ repeated per copy only if the mode shows it)."""
        if self._obs_mean:
            mean = mean.repeat(self.n_agents, axis=0)
        return self._obs.build(X, k, mean)

    def step_wait(self):
        X = self._X
        if X is None:
            raise RuntimeError("step() called before reset()")
        base, core, n_envs = self.envs[0], self._core, self.num_envs
        U = np.array(self._actions, dtype=np.float64).reshape(n_envs, -1)
        if not np.isfinite(U).all():
            bad = np.flatnonzero(~np.isfinite(U).all(axis=1))
            raise ValueError(f"actions must be finite: sub-envs {bad[:10].tolist()} have NaN or inf actions")
        if self._action_maps[0] is not None:  # a wrapper's own map, per copy (it may use the copy's mean, types)
            N, k = self.n_agents, self._k
            U = np.concatenate([f(k, X[c * N:(c + 1) * N], U[c * N:(c + 1) * N],
                                  agent_types=self.envs[c].agent_types)
                                for c, f in enumerate(self._action_maps)])  # loop over copies
        elif self._scaled:  # ScaledActions: u = b · clip(a, −1, 1) (U is finite: min/max is np.clip)
            np.minimum(U, 1.0, out=U)
            np.maximum(U, -1.0, out=U)
            U *= self._bound_rows
        if self._env_clips:  # the env's own clip to its bound
            np.minimum(U, base.action_bound, out=U)
            np.maximum(U, -base.action_bound, out=U)
        social, control = core.stage_cost(X, U, self._mean.repeat(self.n_agents, axis=0))
        X = core.transition(X, U)
        self._k = k = self._k + 1
        terminated = k >= core.steps
        terminal = core.terminal_cost(X) if terminated else np.zeros(n_envs)
        rewards = social + control
        if terminated:
            rewards += terminal
        np.negative(rewards, out=rewards)
        self._X = X
        self._mean = self._row_means(X)
        obs = self._build_obs(X, k, self._mean)
        if self._values is not None:
            phi = self._potential()
            rewards += phi - self._phi  # SharedShaping: r + (Φ_{k+1} − Φ_k)
            self._phi = phi
        self.last_step = {"social": social, "control": control, "terminal": terminal}
        truncated = (not terminated) and k >= self._end
        if terminated or truncated:  # the copies end together (same K); SB3: reset at once
            infos = [{"terminal_observation": o, "TimeLimit.truncated": truncated} for o in obs]
            return self.reset(), rewards.astype(np.float32), np.ones(n_envs, dtype=bool), infos
        return obs, rewards.astype(np.float32), np.zeros(n_envs, dtype=bool), [{} for _ in range(n_envs)]

    def close(self) -> None:
        for env in self.envs:
            env.close()
