"""Parameter-sharing learners: all N agents of ``collective_choice_v0`` learn one shared policy.

The standard PettingZoo → stable-baselines3 route: the ParallelEnv (actions rescaled to [−1, 1] by
:class:`ScaledActions`) becomes a vector env whose entries are the agents
(SuperSuit ``pettingzoo_env_to_vec_env_v1``), several copies are concatenated
(``concat_vec_envs_v1(..., base_class="stable_baselines3")``), wrapped by ``VecMonitor`` and
``VecNormalize`` (observations and rewards), and one PPO policy is trained on the experience of
every agent. SuperSuit 3.11's ConcatVecEnv has no ``seed()`` method, which stable-baselines3 2.x
calls; :class:`SeedableSB3VecEnv` (a subclass of SuperSuit's SB3 wrapper) adds it, passing the seed to
the next reset. The horizon is a termination in ``collective_choice_v0`` and SuperSuit does not
report ``TimeLimit.truncated``, so PPO does not bootstrap past step K (correct: the game ends).

Evaluation (:func:`evaluate_shared`) plays the learned policy deterministically for every agent from
fresh initial states X0 ~ P0 and reports, per episode, against the exact mean-field equilibria of
the same finite population (all fixed points of F for Empirical(X0), paper section 3):

* the learned split: fractions of agents ending nearest each target;
* the distance of the learned mean path x̄ to the MFG path x̂ = y_λ of the *closest* equilibrium
  (RMS over k of |x̄_k − x̂_k|, and the max over k), with that equilibrium's split;
* the exploitability of the learned joint behaviour from the ε oracle in trajectories mode
  (:func:`equilibrium.oracle.best_responses`): with "local" observations (x_i, τ) the
  learned policy ignores the others, so the oracle is exact; with "mean" observations it is the
  first-order (1/N-accurate) exploitability (the others would react to a deviation through x̄);
* for reference, the equilibrium's own ε and costs (lowest-social-cost fixed point) on the same X0.
"""

from __future__ import annotations

import functools
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from gymnasium import spaces
from pettingzoo.utils import BaseParallelWrapper

from equilibrium import Empirical
from equilibrium._validation import as_scalar
from equilibrium.presets import preset as get_preset

from . import _sb3
from .evaluation import mean_ci
from .policies import ObservationLayout, Policy, rollout_env
from .profiles import TrainingProfile
from .profiles import profile as get_profile

__all__ = [
    "ScaledActions",
    "SeedableSB3VecEnv",
    "SharedLearner",
    "SharedPolicy",
    "SharedResult",
    "SharedShaping",
    "SharedTask",
    "evaluate_shared",
    "make_shared_vec_env",
    "train_shared",
]


RESIDUAL_LAWS = (None, "mfg", "no_social")


class ScaledActions(BaseParallelWrapper):
    """Actions in [−1, 1]^m for every agent, mapped to physical units: u = b · clip(a, −1, 1).

    ``scale``: b (scalar or (m,)); default the env's action bound (the box of ``collective_choice_v0``).
    """

    def __init__(self, env, scale=None):
        super().__init__(env)
        base = env.unwrapped
        bound = np.asarray(base.action_bound, dtype=np.float64)
        self.bound = bound if scale is None else np.broadcast_to(np.asarray(scale, dtype=np.float64),
                                                                 bound.shape).copy()
        self._space = spaces.Box(-1.0, 1.0, shape=(base.game.m,), dtype=np.float32)

    @property
    def array_form(self) -> dict:
        """What an array-level adapter (``agents.vector.SharedSB3VecEnv``) must reproduce: u = b · clip(a)."""
        return {"bound": self.bound}

    def action_space(self, agent):
        self.env.action_space(agent)  # validates the agent name
        return self._space

    def reset(self, seed=None, options=None):
        return self.env.reset(seed=seed, options=options)

    def step(self, actions):
        b = self.bound
        return self.env.step({a: b * np.clip(np.asarray(u, dtype=np.float64), -1.0, 1.0)
                              for a, u in actions.items()})

    @property
    def agents(self):
        return self.env.agents

    @property
    def possible_agents(self):
        return self.env.possible_agents


class ResidualActions(ScaledActions):
    """Residual form around a base population policy: u_i = b ⊙ clip(f_base(k, X, x̄)_i / b + ρ clip(a_i, −1, 1), −1, 1).

    ``base``: a row-wise f(k, X, xbar) (physical units) evaluated on the env's current states, e.g.
    :class:`~agents.population.ClosedLoopTracking` of the MFG policy; a = 0 reproduces it, so the
    learner starts from that structure and learns a correction of at most ρ (in units of b). The base
    is evaluated with the rows' types (:func:`~agents.population.with_types`: the env's current
    ``agent_types``, redrawn at every reset in a nonuniform task).
    """

    def __init__(self, env, base, scale=None, residual_scale=0.1):
        super().__init__(env, scale)
        self.base = base
        self.rho = as_scalar(residual_scale, "residual_scale", low=0.0, low_open=True)
        self._typed = env.unwrapped.game.n_types > 1  # one type: the base is called as given (any f)

    def controls(self, k: int, X: np.ndarray, A: np.ndarray, *, agent_types=None) -> np.ndarray:
        """(N, m) physical controls of one population: states X (N, n), learner actions A (N, m), the
        rows' types ``agent_types`` (N,) (None, or a one-type game: the base as given)."""
        from .population import with_types

        base = with_types(self.base, agent_types) if self._typed else self.base
        B = np.asarray(base(k, X, X.mean(axis=0)), dtype=np.float64)
        b = self.bound
        return b * np.clip(B / b + self.rho * np.clip(np.asarray(A, dtype=np.float64), -1.0, 1.0), -1.0, 1.0)

    @property
    def array_form(self) -> dict:
        """For an array-level adapter: the map (k, X, A, *, agent_types) ↦ U of :meth:`controls`."""
        return {"actions": self.controls}

    def step(self, actions):
        base = self.env.unwrapped
        names = [a for a in base.possible_agents if a in actions]
        pos = {a: i for i, a in enumerate(base.possible_agents)}
        rows = [pos[a] for a in names]
        X = np.asarray(base.states, dtype=np.float64)
        A = np.zeros((X.shape[0], base.game.m))
        A[rows] = np.stack([np.asarray(actions[a], dtype=np.float64) for a in names]) if names else 0.0
        U = self.controls(base.core.k, X, A, agent_types=base.agent_types)
        return self.env.step({a: U[i] for a, i in zip(names, rows, strict=True)})


class SharedShaping(BaseParallelWrapper):
    """Potential-based reward shaping for every agent: r_{i,k} + Φ_{k+1}(x_{i,k+1}) − Φ_k(x_{i,k}).

    Φ_k(x) = −min_j V_k^{θ j}(x) with the value functions of a :class:`~agents.policies.TrackingPolicy`
    (``NoSocialPolicy``: the q = 0 LQR cost-to-go, no knowledge of any equilibrium; ``MFGPolicy``:
    the equilibrium's tracking cost-to-go) for the agent's type θ (the env's current ``agent_types``),
    Φ_K ≡ 0. Each agent's shaped return is its true return
    plus −Φ_0(x_{i,0}), which no policy can change, and Φ depends on the agent's own state only, so
    the Nash equilibria of the game are preserved (Devlin & Kudenko 2011); only the learning signal
    becomes dense (credit at the step that earns it instead of at the terminal cost).
    """

    def __init__(self, env, values_policy):
        super().__init__(env)
        self._values = values_policy
        self._phi: np.ndarray | None = None

    @property
    def array_form(self) -> dict:
        """What an array-level adapter (``agents.vector.SharedSB3VecEnv``) must reproduce: the potential's values."""
        return {"values": self._values}

    def _potential(self) -> np.ndarray:
        from .forms import value_potential

        base = self.env.unwrapped
        return value_potential(self._values, base.core.k, base.states, agent_types=base.agent_types)

    def reset(self, seed=None, options=None):
        out = self.env.reset(seed=seed, options=options)
        self._phi = self._potential()
        return out

    def step(self, actions):
        obs, rewards, terms, truncs, infos = self.env.step(actions)
        phi = self._potential()
        names = self.env.unwrapped.possible_agents
        shaped = {a: float(rewards[a]) + float(phi[i] - self._phi[i]) for i, a in enumerate(names) if a in rewards}
        self._phi = phi
        return obs, shaped, terms, truncs, infos

    @property
    def agents(self):
        return self.env.agents

    @property
    def possible_agents(self):
        return self.env.possible_agents


def _seedable_class():
    from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

    class SeedableSB3VecEnv(SB3VecEnvWrapper):
        """SuperSuit's SB3 wrapper with the ``seed()`` stable-baselines3 2.x expects.

        The seed is applied at the next reset (SB3 semantics): copy c of the concatenated env is
        reset with seed + c, and within a copy the env draws all N initial states from its Generator.
        """

        def __init__(self, venv):
            super().__init__(venv)
            self._pending_seed = None

        def seed(self, seed=None):
            self._pending_seed = seed
            return [None if seed is None else seed + i for i in range(self.num_envs)]

        def get_attr(self, attr_name, indices=None):
            if attr_name == "render_mode":  # SuperSuit's ConcatVecEnv raises here; it has one mode
                return [self.render_mode] * self.num_envs
            return super().get_attr(attr_name, indices)

        def reset(self, seed=None, options=None):
            seed = self._pending_seed if seed is None else seed
            self._pending_seed = None
            observations, self.reset_infos = self.venv.reset(seed=seed, options=options)
            return observations

    return SeedableSB3VecEnv


def SeedableSB3VecEnv(venv):
    """Wrap a SuperSuit ConcatVecEnv for stable-baselines3 (with a working ``seed()``)."""
    return _seedable_class()(venv)


@dataclass(frozen=True)
class SharedTask:
    """What the shared learner plays: preset, N, observation mode and optional game overrides.

    Attributes:
        n_agents: N.
        preset: a preset name of :mod:`equilibrium.presets`, or of :mod:`equilibrium.presets_nonuniform`
            (section 5: the agents' types are redrawn at every reset with the game's weights and the
            observation ends with the type one-hot; the shaping potentials and residual base laws are
            those of each agent's type).
        observation: "local" (x_i, τ) or "mean" (x_i, τ, x̄_k).
        steps: optional override of the preset's number of steps K.
        action_scale: physical size b of the learner's action a ∈ [−1, 1]^m (u = b a); None: the
            env's action bound (≈ 8 × the typical equilibrium control on paper_binary, which makes
            precise control hard to learn); 50 covers every equilibrium and best-response control
            of paper_binary (their largest |u| component is ≈ 40).
        shaping: None, "no_social" or "mfg": potential-based reward shaping (:class:`SharedShaping`)
            with the q = 0 LQR cost-to-go or the equilibrium's (lowest social cost, of the population).
        residual: None, "mfg" or "no_social": the learner outputs a correction around a base law with
            the target re-chosen by cost-to-go (:class:`ResidualActions` with
            :class:`~agents.population.ClosedLoopTracking`, evaluated with each agent's type). "mfg": the
            MFG law of P0's lowest-cost equilibrium — a learner that starts from the mean-field structure (it knows
            that equilibrium); "no_social": the q = 0 LQR towards the nearest target (it knows the
            dynamics and the targets, not the social term nor any equilibrium).
        residual_scale: ρ of the residual form (the largest correction, in units of ``action_scale``).
            0.1 by default, chosen on validation draws of X0 (``default_rng(5·10⁶ + s)``, never the
            evaluation populations of ``collective-choice learn``) among {0.05, 0.1, 0.3} with the
            profile's ``shared_residual_kwargs`` (docs/learned_populations.md).
    """

    n_agents: int
    preset: str = "paper_binary"
    observation: str = "local"
    steps: int | None = None
    action_scale: float | None = 50.0
    shaping: str | None = "no_social"
    residual: str | None = None
    residual_scale: float = 0.1

    def __post_init__(self):
        if isinstance(self.n_agents, bool) or not isinstance(self.n_agents, int) or self.n_agents < 1:
            raise ValueError(f"n_agents must be an integer >= 1, got {self.n_agents!r}")
        if self.shaping not in (None, "no_social", "mfg"):
            raise ValueError(f"shaping must be None, 'no_social' or 'mfg', got {self.shaping!r}")
        if self.observation not in ("local", "mean"):
            raise ValueError(f"observation must be 'local' or 'mean', got {self.observation!r}")
        if self.residual not in RESIDUAL_LAWS:
            raise ValueError(f"residual must be one of {RESIDUAL_LAWS}, got {self.residual!r}")
        as_scalar(self.residual_scale, "residual_scale", low=0.0, low_open=True)
        self._preset()  # checks the preset name

    @property
    def n_types(self) -> int:
        """T, the number of agent types of the preset's game (1 for a uniform preset)."""
        return self._preset().game().n_types

    def _preset(self):
        return get_preset(self.preset)  # a uniform or a nonuniform (section 5) preset

    def game(self):
        p = self._preset()
        return p.game() if self.steps is None else p.game(steps=self.steps)

    def population(self):
        return self._preset().population()

    def p0_equilibrium(self):
        """P0's lowest-cost equilibrium (``fixed_points(population)[0]``; computed once per preset and K)."""
        return _p0_equilibrium(self.preset, self.steps)

    def residual_base(self):
        """The base population policy of the residual form (None without residual)."""
        if self.residual is None:
            return None
        from .policies import MFGPolicy, NoSocialPolicy
        from .population import ClosedLoopTracking

        game = self.game()
        if self.residual == "no_social":
            return ClosedLoopTracking(NoSocialPolicy(game))
        return ClosedLoopTracking(MFGPolicy(self.p0_equilibrium()))

    def make_env(self, scaled: bool = True, **kw):
        """The ParallelEnv (float32 observations); for training (``scaled``): actions in [−1, 1] and
        the reward shaping of the task."""
        from envs import collective_choice_v0

        from .policies import MFGPolicy, NoSocialPolicy

        game = self.game()
        if game.n_types > 1:  # section 5: the types are redrawn at every reset (one type: nothing to draw)
            kw.setdefault("agent_types", "sample")
        env = collective_choice_v0.parallel_env(n_agents=self.n_agents, game=game,
                                                population=self.population(), observation=self.observation, **kw)
        if not scaled:
            return env
        if self.residual is None:
            env = ScaledActions(env, self.action_scale)
        else:
            env = ResidualActions(env, self.residual_base(), self.action_scale, self.residual_scale)
        if self.shaping == "no_social":
            env = SharedShaping(env, NoSocialPolicy(game))
        elif self.shaping == "mfg":
            env = SharedShaping(env, MFGPolicy(self.p0_equilibrium()))
        return env


@functools.lru_cache(maxsize=8)
def _p0_equilibrium(preset: str, steps: int | None):
    p = get_preset(preset)
    game = p.game() if steps is None else p.game(steps=steps)
    return game.fixed_points(p.population())[0]


def make_shared_vec_env(task: SharedTask, n_envs: int = 1, seed: int | None = None, normalize: bool = True,
                        gamma: float = 1.0, vectorization: str = "native"):
    """``n_envs`` copies × N agents as N · n_envs SB3 sub-envs, with VecMonitor (:class:`agents.vector.ArrayVecMonitor`,
    SB3's VecMonitor without its per-sub-env loop) and VecNormalize.

    ``vectorization="native"`` (default): :class:`agents.vector.SharedSB3VecEnv`, one array step of each
    copy's vectorized core per call, no per-agent dicts (a task whose env has other wrappers than
    ``ScaledActions`` and ``SharedShaping`` falls back to SuperSuit); ``"supersuit"``: the standard PettingZoo route
    (SuperSuit's ``pettingzoo_env_to_vec_env_v1`` + ``concat_vec_envs_v1``). Both play the same episodes,
    seed for seed (copy c reset with seed + c), with the same observations, rewards and dones.
    """
    from stable_baselines3.common.vec_env import VecNormalize

    from .vector import ArrayVecMonitor

    if vectorization not in ("native", "supersuit"):
        raise ValueError(f"vectorization must be 'native' or 'supersuit', got {vectorization!r}")
    venv = None
    if vectorization == "native":
        from .vector import NotVectorizedError, SharedSB3VecEnv

        try:
            venv = SharedSB3VecEnv(task, int(n_envs))
        except NotVectorizedError:  # a wrapper the adapter does not reproduce: the SuperSuit route
            venv = None
    if venv is None:
        import supersuit as ss

        venv = ss.pettingzoo_env_to_vec_env_v1(task.make_env())
        venv = ss.concat_vec_envs_v1(venv, int(n_envs), num_cpus=0, base_class="stable_baselines3")
        venv = SeedableSB3VecEnv(venv.venv)
    venv = ArrayVecMonitor(venv)  # SB3's VecMonitor without its per-sub-env loop at every step (same infos)
    if seed is not None:
        venv.seed(seed)
    if normalize:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=gamma)
    return venv


def _shared_layout(game, observation: str) -> ObservationLayout:
    """The observation layout of every agent of ``collective_choice_v0`` in mode ``observation`` (with the type
    one-hot of a game with several types): what the shared learners see."""
    from .policies import _one_hot_types

    return ObservationLayout.for_mode(observation, game.n, game.l, game.steps, n_types=_one_hot_types(game))


class SharedPolicy(Policy):
    """The learned shared policy as a :class:`Policy`: obs → VecNormalize stats → PPO mean → b · a."""

    def __init__(self, game, model, vecnorm, observation: str, bound, base=None, residual_scale=1.0):
        super().__init__(game, layout=_shared_layout(game, observation))
        self.model = model
        self.vecnorm = vecnorm
        self.observation = observation
        self.bound = np.asarray(bound, dtype=np.float64)
        self.base, self.rho = base, float(residual_scale)

    def act(self, obs) -> np.ndarray:
        a, _ = self.model.predict(_sb3.normalize_obs(self.vecnorm, np.asarray(obs, dtype=np.float32)),
                                  deterministic=True)
        a = np.clip(np.asarray(a, dtype=np.float64), -1.0, 1.0)
        if self.base is None:
            return self.bound * a
        from .population import with_types

        k, X, _ = self.layout.decode(obs)
        base = with_types(self.base, self.layout.decode_types(obs))  # the rows' types, from the one-hot
        B = np.asarray(base(int(k[0]), X, X.mean(axis=0)), dtype=np.float64)
        return self.bound * np.clip(B / self.bound + self.rho * a, -1.0, 1.0)

    def control(self, k, X, *, agent_types=None) -> np.ndarray:
        X = np.asarray(X, dtype=np.float64)
        return self.act(self.layout.encode(k, X, dtype=np.float32))


@dataclass
class SharedLearner:
    """A trained shared policy with its task and training record (see :func:`train_shared`)."""

    task: SharedTask
    model: object
    vecnorm: object
    seed: int
    timesteps: int
    wall_time: float
    profile: str
    extra: dict = field(default_factory=dict)
    algo: str = "ppo"

    def policy(self, env=None) -> SharedPolicy:
        base = (env or self.task.make_env(scaled=False)).unwrapped
        scale = base.action_bound if self.task.action_scale is None else self.task.action_scale
        return SharedPolicy(base.game, self.model, self.vecnorm, self.task.observation, scale,
                            base=self.task.residual_base(), residual_scale=self.task.residual_scale)

    def population_policy(self, agent_types=None, env=None):
        """The shared policy as the numpy population policy f(k, X, xbar) of
        :mod:`equilibrium.oracle.policy` (:class:`~agents.population.SB3PopulationPolicy`); a nonuniform
        task needs the agents' ``agent_types`` (N,) for the type one-hot."""
        from .population import SB3PopulationPolicy

        pol = self.policy(env)
        if pol.layout.n_types and agent_types is None:
            raise ValueError(f"agent_types (N,) is required: the observation of {self.task.preset!r} ends with a "
                             f"one-hot of {pol.layout.n_types} types")
        return SB3PopulationPolicy(self.model, self.vecnorm, pol.layout, pol.bound, agent_types=agent_types,
                                   base=pol.base, residual_scale=pol.rho)

    def save(self, path) -> Path:
        """Write ``model.zip``, ``vecnormalize.pkl`` and ``meta.json`` into the directory ``path``."""
        meta = {"kind": "shared", "task": asdict(self.task), "seed": self.seed, "timesteps": self.timesteps,
                "wall_time": self.wall_time, "profile": self.profile, "extra": self.extra, "algo": self.algo}
        return _sb3.save_learner(path, self.model, self.vecnorm, meta)

    @classmethod
    def load(cls, path) -> SharedLearner:
        _sb3.configure_torch(1)
        path = Path(path)
        meta = _sb3.read_meta(path, "shared")
        task = SharedTask(**meta["task"])
        vecnorm = _sb3.load_vecnormalize(path, lambda: make_shared_vec_env(task, normalize=False))
        algo = meta.get("algo", "ppo")
        model = _algorithm_class(algo).load(path / "model.zip", device="cpu")
        return cls(task=task, model=model, vecnorm=vecnorm, seed=meta["seed"], timesteps=meta["timesteps"],
                   wall_time=meta["wall_time"], profile=meta["profile"], extra=meta.get("extra", {}), algo=algo)


SHARED_ALGOS = ("ppo", "mappo", "sac")


def _algorithm_class(algo: str):
    """The SB3 class of a shared algorithm ("mappo" is PPO with :class:`~agents.mean_critic.MeanCriticPolicy`)."""
    return _sb3.algorithm_class("ppo" if algo == "mappo" else algo)


def _merged(kw: dict, overrides: dict) -> dict:
    """``kw`` updated by ``overrides``, ``policy_kwargs`` merged key by key (fresh dicts)."""
    out = {**kw, **overrides}
    out["policy_kwargs"] = {**kw.get("policy_kwargs", {}), **overrides.get("policy_kwargs", {})}
    return out


def train_shared(task: SharedTask, profile: str | TrainingProfile = "quick", seed: int = 0, *, algo: str = "ppo",
                 timesteps: int | None = None, tensorboard_log: str | None = None, progress_bar: bool = False,
                 verbose: int = 0, torch_threads: int = 1, callback=None) -> SharedLearner:
    """Train one policy shared by all N agents (module docstring).

    ``algo="ppo"``: IPPO-style parameter sharing (each agent's experience is an independent PPO
    sample of the one policy; the critic sees the agent's own observation). ``algo="mappo"``: the same
    PPO with a MAPPO-style critic that also sees the realized mean x̄_k while the actor sees only the
    agent's own (x_i, τ) (:mod:`agents.mean_critic`; needs ``task.observation == "mean"``; the learned
    policy ignores x̄, so its ε is exact). ``algo="sac"``: shared
    SAC, one replay buffer filled by every agent (off-policy; the profile's ``sac`` hyperparameters
    of the deviators, with ``gradient_steps`` per vector step).

    Args:
        task: the :class:`SharedTask`.
        profile: a :class:`TrainingProfile` or its name; uses ``shared_timesteps``, ``shared_n_envs``,
            ``shared_kwargs`` (PPO; updated by ``shared_residual_kwargs`` for a residual task) or
            ``algo_kwargs["sac"]`` (SAC).
        seed: seeds the learner (torch, numpy) and the envs' initial-state draws.
        algo: "ppo", "mappo" or "sac".
        timesteps: override of the budget (agent-steps: each env step of the N-agent game counts N).
        tensorboard_log: directory for TensorBoard (None: off; ignored with a warning if not installed).
        progress_bar: show SB3's progress bar (needs tqdm and rich; else ignored with a warning).
        callback: an optional SB3 callback (e.g. for learning curves).
    """
    algo = str(algo).lower()
    if algo not in SHARED_ALGOS:
        raise ValueError(f"algo must be one of {SHARED_ALGOS}, got {algo!r}")
    if algo == "mappo" and task.observation != "mean":
        raise ValueError(f"algo='mappo' needs task.observation='mean' (its critic sees x̄), got {task.observation!r}")
    cls = _algorithm_class(algo)
    prof = get_profile(profile)
    _sb3.configure_torch(torch_threads)
    on_policy = algo in ("ppo", "mappo")
    kw = dict(prof.shared_kwargs) if on_policy else prof.kwargs("sac")
    kw.pop("noise_std", None)
    kw = _merged(kw, prof.shared_residual_kwargs if task.residual is not None and on_policy else {})
    policy = "MlpPolicy"
    if algo == "mappo":
        from .mean_critic import MeanCriticPolicy

        layout = _shared_layout(task.game(), task.observation)
        kw["policy_kwargs"]["actor_hidden"] = list(range(layout.mean_start, layout.mean_start + layout.n))
        policy = MeanCriticPolicy
    gamma = kw.get("gamma", 1.0)
    venv = make_shared_vec_env(task, prof.shared_n_envs, seed=seed, gamma=gamma)
    total = int(prof.shared_timesteps if timesteps is None else timesteps)
    model = cls(policy, venv, seed=seed, verbose=verbose, device="cpu",
                tensorboard_log=_sb3.tensorboard_log_dir(tensorboard_log), **kw)
    t0 = time.perf_counter()
    model.learn(total_timesteps=total, progress_bar=_sb3.progress_bar_enabled(progress_bar),
                tb_log_name=f"shared_{algo}_N{task.n_agents}_s{seed}", callback=callback)
    wall = time.perf_counter() - t0
    venv.training = False
    venv.norm_reward = False
    return SharedLearner(task=task, model=model, vecnorm=venv, seed=seed, timesteps=int(model.num_timesteps),
                         wall_time=wall, profile=prof.name, algo=algo)


@dataclass(frozen=True)
class SharedResult:
    """Evaluation of a shared policy (stable field names; arrays are per episode).

    Attributes:
        n_agents, n_episodes, timesteps, wall_time: sizes and training record.
        learned_split: (l,) mean fraction of agents ending nearest each target.
        mfg_split: (l,) mean split of the closest equilibrium (by mean-path distance).
        mean_path_rms: mean over episodes of RMS_k |x̄_k − x̂_k| to the closest equilibrium path.
        mean_path_max: mean over episodes of max_k |x̄_k − x̂_k|.
        exploitability_mean, exploitability_ci_low, exploitability_ci_high: mean ε over agents and
            episodes of the learned joint behaviour (t-interval over episodes).
        exploitability_max: mean over episodes of max_i ε_i.
        mfg_exploitability_mean: mean ε of the equilibrium policy on the same X0.
        learned_cost_mean, mfg_cost_mean: mean J_i of the learned behaviour and of the equilibrium.
        per_episode: dict of (E,) arrays: rms, eps_mean, eps_max, mfg_eps_mean, learned_cost, mfg_cost.
    """

    n_agents: int
    n_episodes: int
    timesteps: int
    wall_time: float
    learned_split: np.ndarray
    mfg_split: np.ndarray
    mean_path_rms: float
    mean_path_max: float
    exploitability_mean: float
    exploitability_ci_low: float
    exploitability_ci_high: float
    exploitability_max: float
    mfg_exploitability_mean: float
    learned_cost_mean: float
    mfg_cost_mean: float
    per_episode: dict = field(default_factory=dict, repr=False)

    def summary(self) -> dict:
        d = {k: v for k, v in asdict(self).items() if k != "per_episode"}
        d["learned_split"] = np.asarray(self.learned_split).tolist()
        d["mfg_split"] = np.asarray(self.mfg_split).tolist()
        return d


def evaluate_shared(learner: SharedLearner, n_episodes: int | None = None, seed: int = 12345) -> SharedResult:
    """Play the shared policy for every agent on ``n_episodes`` fresh X0 ~ P0 (module docstring)."""
    from equilibrium.oracle import best_responses

    prof = get_profile(learner.profile) if learner.profile in ("test", "quick", "full") else None
    E = int(n_episodes if n_episodes is not None else (prof.eval_episodes if prof else 20))
    if E < 2:
        raise ValueError(f"n_episodes must be >= 2, got {E}")
    env = learner.task.make_env(scaled=False, dtype=np.float32)
    base = env.unwrapped
    game, pop, N = base.game, base.population, learner.task.n_agents
    policy = learner.policy(env)
    rng = np.random.default_rng(seed)
    l = game.l
    split = np.zeros((E, l))
    mfg_split = np.zeros((E, l))
    rms, mx, eps_mean, eps_max, mfg_eps, cost, mfg_cost = (np.zeros(E) for _ in range(7))
    for e in range(E):
        X0 = pop.sample(N, rng)
        X, U, _ = rollout_env(policy, env, X0)
        tk = {"agent_types": np.array(base.agent_types)} if game.n_types > 1 else {}  # this episode's types
        split[e] = np.bincount(game.terminal_distance2(X[-1]).argmin(axis=1), minlength=l) / N
        xbar = X.mean(axis=1)
        eqs = game.fixed_points(Empirical(X0), **tk)
        d = [np.linalg.norm(xbar - q.mean_path, axis=1) for q in eqs]
        best = int(np.argmin([np.sqrt(np.mean(di ** 2)) for di in d]))
        rms[e], mx[e] = np.sqrt(np.mean(d[best] ** 2)), d[best].max()
        mfg_split[e] = eqs[best].split
        br = best_responses(game, trajectories=(X, U), **tk)
        eps_mean[e], eps_max[e] = br.eps.mean(), br.eps.max()
        cost[e] = br.equilibrium_cost.mean()
        ref = best_responses(game, eqs[0], X0, **tk)
        mfg_eps[e], mfg_cost[e] = ref.eps.mean(), ref.equilibrium_cost.mean()
    m, lo, hi = mean_ci(eps_mean)
    return SharedResult(
        n_agents=N, n_episodes=E, timesteps=learner.timesteps, wall_time=learner.wall_time,
        learned_split=split.mean(axis=0), mfg_split=mfg_split.mean(axis=0),
        mean_path_rms=float(rms.mean()), mean_path_max=float(mx.mean()),
        exploitability_mean=m, exploitability_ci_low=lo, exploitability_ci_high=hi,
        exploitability_max=float(eps_max.mean()), mfg_exploitability_mean=float(mfg_eps.mean()),
        learned_cost_mean=float(cost.mean()), mfg_cost_mean=float(mfg_cost.mean()),
        per_episode={"rms": rms, "eps_mean": eps_mean, "eps_max": eps_max, "mfg_eps_mean": mfg_eps,
                     "learned_cost": cost, "mfg_cost": mfg_cost})
