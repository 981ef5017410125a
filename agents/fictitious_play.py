"""RL fictitious play: the best response of every iteration is an RL deviator, scored by the exact oracle.

The model-based reference is :func:`equilibrium.fictitious_play` (its best response is exact). Here,
on the fixed population X0 (section 3, ``initial_states="fixed"``), iteration t = 1 … T:

1. the deviation env ``collective_choice/Deviation-v0`` is built with ``others=`` the current
   population policy π̄^{t−1} (:class:`~agents.population.PolicyOthers`: the N − 1 others play it,
   their trajectories precomputed once for the fixed X0; the deviator index is drawn per episode);
2. an SB3 learner (PPO by default) is trained there in *residual* form around π̄^{t−1}: the env's
   action is π̄^{t−1}(x_d)/b + ρ a, a ∈ [−1, 1]^m the learned correction (:class:`PolicyResidual`),
   so a = 0 reproduces the population and the learner only has to find the improvement;
3. the best response BR^t (same residual form, :class:`~agents.population.SB3PopulationPolicy`) is
   averaged into the population in action space, π̄^t = (1 − w_t) π̄^{t−1} + w_t BR^t, w_t = 1/(t + 1)
   (π̄^0 counts as the first member). For the affine policies of the model-based FP, action
   averaging is policy averaging exactly (the trajectories average); for networks it is the usual
   approximation of the mixture;
4. π̄^t is scored by :func:`equilibrium.oracle.policy_best_responses` on X0: exact ε if the
   observations omit x̄ ("local"), first-order value and reaction-aware lower bound if they include
   it ("mean") — the exploitability-vs-iteration curve, with cumulative training steps and wall time.

π̄^0 (``initial="no_social"``) is the q = 0 LQR with the target re-chosen by cost-to-go
(:class:`~agents.population.ClosedLoopTracking` of :class:`~agents.policies.NoSocialPolicy`): it knows
the dynamics and the targets, not the social term nor any equilibrium.

Nonuniform games (section 5): the population's types are fixed with X0 (``agent_types``); every
population policy is bound to them (π̄⁰ is each type's q = 0 LQR), the deviation env plays the others
with their types and the deviator with its own (dynamics, terminal weights), and the deviator's
observation ends with its type one-hot (:class:`DeviatorTypeObservation`), the layout of
``collective_choice_v0``, so one network serves every type and applies to the whole population.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

from . import _sb3
from .policies import NoSocialPolicy, ObservationLayout, _one_hot_types
from .population import ClosedLoopTracking, PolicyOthers, SB3PopulationPolicy, with_types
from .profiles import TrainingProfile
from .profiles import profile as get_profile

__all__ = ["DeviatorTypeObservation", "PolicyAverage", "PolicyResidual", "RLFictitiousPlayResult",
           "rl_fictitious_play"]


class DeviatorTypeObservation(gym.ObservationWrapper):
    """The deviation env's observation followed by the one-hot of the deviator's type (T entries), as
    ``collective_choice_v0`` appends it for a game with T > 1 types (the layout
    ``ObservationLayout.for_mode(mode, n, l, K, n_types=T)``)."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        T = env.unwrapped.game.n_types
        sp = env.observation_space
        self._eye = np.eye(T, dtype=sp.dtype)
        self.observation_space = gym.spaces.Box(np.concatenate([sp.low, np.zeros(T, dtype=sp.dtype)]),
                                                np.concatenate([sp.high, np.ones(T, dtype=sp.dtype)]), dtype=sp.dtype)

    def observation(self, observation):
        return np.concatenate([observation, self._eye[self.env.unwrapped.deviator_type]])


class PolicyResidual(gym.ActionWrapper):
    """Deviation-env action = f_base(x_d)/b + ρ a (the env clips to [−1, 1] and scales by b).

    f_base is a row-wise population policy evaluated on the deviator's current state and the
    realized mean x̄_k (the others' precomputed sum plus the deviator's own state); in a nonuniform
    game for a row of the deviator's type (:func:`~agents.population.with_types`).
    """

    def __init__(self, env: gym.Env, base, scale):
        super().__init__(env)
        m = env.action_space.shape[0]
        self.base = base
        self._typed: dict[int, object] = {}  # the base bound to one row of each deviator type
        self.scale = np.broadcast_to(np.asarray(scale, dtype=np.float64), (m,)).copy()
        if not np.all(np.isfinite(self.scale)) or np.any(self.scale <= 0):
            raise ValueError(f"scale must be positive and finite, got {scale!r}")
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(m,), dtype=np.float32)

    def base_action(self) -> np.ndarray:
        env = self.env.unwrapped
        k = min(env.k, env.game.steps - 1)
        X, _ = env.trajectories
        d, x = env.deviator, env.state
        xbar = (X[k].sum(axis=0) - X[k, d] + x) / X.shape[1]
        base = self.base
        if env.game.n_types > 1:
            theta = int(env.deviator_type)
            if theta not in self._typed:
                self._typed[theta] = with_types(base, np.array([theta]))
            base = self._typed[theta]
        return np.asarray(base(k, x[None], xbar), dtype=np.float64)[0] / env.action_scale

    def action(self, action):
        return self.base_action() + self.scale * np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)


class PolicyAverage:
    """π̄ = (1 − w) π_prev + w π_new evaluated with one call of π_prev (π_new's base is π_prev)."""

    def __init__(self, prev, new: SB3PopulationPolicy, w: float):
        self.prev, self.new, self.w = prev, new, float(w)

    @property
    def agent_types(self):
        """The rows' types the average is bound to (those of π_new), or None."""
        return self.new.agent_types

    def with_types(self, agent_types) -> PolicyAverage:
        """The same average for rows of types ``agent_types`` (N,) (π_prev re-typed once, shared as π_new's base)."""
        prev = with_types(self.prev, agent_types)
        nb = self.new
        new = SB3PopulationPolicy(nb.model, nb.vecnorm, nb.layout, nb.bound, agent_types=agent_types, base=prev,
                                  residual_scale=nb.rho)
        return PolicyAverage(prev, new, self.w)

    def __call__(self, k, X, xbar):
        B = np.asarray(self.prev(k, X, xbar), dtype=np.float64)
        nb = self.new
        U_new = nb.bound * np.clip(B / nb.bound + nb.rho * nb.action(k, X, xbar), -1.0, 1.0)
        return (1.0 - self.w) * B + self.w * U_new


@dataclass
class RLFictitiousPlayResult:
    """Outcome of :func:`rl_fictitious_play`.

    Attributes:
        policy: π̄^T, a population policy f(k, X, xbar).
        curve: per iteration t = 0 … T (0: π̄^0): ``iteration``, ``train_steps`` (cumulative env steps),
            ``wall_time`` (cumulative training seconds), ``mean_eps``, ``max_eps``, ``mean_eps_lower``
            (NaN when exact), ``social_cost``, ``split`` (t, l).
        X0: the population's initial states.  agent_types: their types (nonuniform games), else None.
        exact: ε exact (observations omit x̄).
        settings: the arguments.
    """

    policy: object
    curve: dict = field(repr=False)
    X0: np.ndarray = field(repr=False)
    agent_types: np.ndarray | None = field(default=None, repr=False)
    exact: bool = True
    settings: dict = field(default_factory=dict)


def rl_fictitious_play(n_agents: int, *, preset: str = "paper_binary", iterations: int = 3, algo: str = "ppo",
                       profile: str | TrainingProfile = "quick", timesteps: int | None = None, seed: int = 0,
                       observation: str = "local", residual_scale: float = 0.3, x0_seed: int = 0,
                       steps: int | None = None, X0=None, agent_types=None, torch_threads: int = 1,
                       verbose: int = 0) -> RLFictitiousPlayResult:
    """RL fictitious play on X0 ~ P0 (``default_rng(x0_seed)``), module docstring.

    Args:
        n_agents: N ≥ 2.
        preset: a preset of :mod:`equilibrium.presets`, uniform or nonuniform (section 5).
        iterations: T.
        algo: "ppo", "sac" or "td3" (the profile's hyperparameters for it).
        profile: training profile; ``timesteps`` overrides its per-iteration budget (env steps).
        seed: seeds the learners (iteration t uses seed + t) and their env draws.
        observation: "local" (x, τ) or "mean" (x, τ, x̄).
        residual_scale: ρ.
        steps: optional override of the preset's K.
        X0: optional (N, n) initial states (instead of the draw from ``x0_seed``).
        agent_types: nonuniform presets: optional (N,) types of the population (default: drawn i.i.d.
            with the game's weights from ``default_rng([x0_seed, 1])``, the deviation env's convention
            for fixed types); for a uniform preset None (or all 0).
    """
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from envs.deviation import CollectiveChoiceDeviationEnv
    from equilibrium.oracle.policy import policy_best_responses
    from equilibrium.presets import preset as get_preset

    if observation not in ("local", "mean"):
        raise ValueError(f"observation must be 'local' or 'mean', got {observation!r}")
    if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
        raise ValueError(f"iterations must be a positive integer, got {iterations!r}")
    algo = str(algo).lower()
    cls = _sb3.algorithm_class(algo)
    prof = get_profile(profile)
    _sb3.configure_torch(torch_threads)
    p = get_preset(preset)
    game = p.game() if steps is None else p.game(steps=steps)
    pop = p.population()
    N = int(n_agents)
    X0 = pop.sample(N, np.random.default_rng(x0_seed)) if X0 is None else game._check_states(X0)
    if X0.shape[0] != N:
        raise ValueError(f"X0 must have n_agents = {N} rows, got shape {X0.shape}")
    n_types = _one_hot_types(game)
    if n_types:
        types = (np.random.default_rng([x0_seed, 1]).choice(game.n_types, size=N, p=game.weights)
                 if agent_types is None else game.check_agent_types(agent_types, N))
    else:
        game.check_agent_types(agent_types, N)
        types = None
    tkw = {} if types is None else {"agent_types": types}
    layout = ObservationLayout.for_mode(observation, game.n, game.l, game.steps, n_types=n_types)
    fbar = ClosedLoopTracking(NoSocialPolicy(game), **tkw)
    curve = {k: [] for k in ("iteration", "train_steps", "wall_time", "mean_eps", "max_eps", "mean_eps_lower",
                             "social_cost", "split")}
    total_steps, total_wall = 0, 0.0

    def record(t, f):
        r = policy_best_responses(game, f, X0, observes_mean=observation == "mean", **tkw)
        split = np.bincount(game.terminal_distance2(r.states[-1]).argmin(axis=1), minlength=game.l) / X0.shape[0]
        for key, v in (("iteration", t), ("train_steps", total_steps), ("wall_time", total_wall),
                       ("mean_eps", r.mean_eps), ("max_eps", r.max_eps), ("mean_eps_lower", r.mean_eps_lower),
                       ("social_cost", r.mean_cost), ("split", split)):
            curve[key].append(v)
        return r

    record(0, fbar)
    kw = prof.kwargs(algo)
    gamma = kw.get("gamma", 1.0)
    kw.pop("noise_std", None)
    budget = int(prof.timesteps[algo] if timesteps is None else timesteps)
    for t in range(1, iterations + 1):
        base = fbar

        def make(base=base):
            env = CollectiveChoiceDeviationEnv(N, game=game, population=pop, initial_states="fixed",
                                               X0=X0, others=PolicyOthers(base, game), observation=observation,
                                               oracle=False, **tkw)
            env = PolicyResidual(env, base, residual_scale)
            return Monitor(DeviatorTypeObservation(env) if n_types else env)
        venv = DummyVecEnv([make for _ in range(int(prof.n_envs.get(algo, 1)))])
        venv.seed(seed + 1000 * t)
        venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=gamma)
        model = cls("MlpPolicy", venv, seed=seed + t, verbose=verbose, device="cpu", **kw)
        t0 = time.perf_counter()
        model.learn(total_timesteps=budget)
        total_wall += time.perf_counter() - t0
        total_steps += int(model.num_timesteps)
        venv.training = False
        venv.norm_reward = False
        scale = venv.get_attr("unwrapped")[0].action_scale
        br = SB3PopulationPolicy(model, venv, layout, scale, base=base, residual_scale=residual_scale, **tkw)
        fbar = PolicyAverage(base, br, 1.0 / (t + 1))
        record(t, fbar)
    curve = {k: np.asarray(v) for k, v in curve.items()}
    settings = dict(n_agents=N, preset=preset, iterations=iterations, algo=algo, profile=prof.name,
                    timesteps=budget, seed=seed, observation=observation, residual_scale=residual_scale,
                    x0_seed=x0_seed, steps=game.steps)
    return RLFictitiousPlayResult(policy=fbar, curve=curve, X0=X0, agent_types=types, exact=observation == "local",
                                  settings=settings)
