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
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

from . import _sb3
from .policies import NoSocialPolicy, ObservationLayout
from .population import ClosedLoopTracking, PolicyOthers, SB3PopulationPolicy
from .profiles import TrainingProfile
from .profiles import profile as get_profile

__all__ = ["PolicyAverage", "PolicyResidual", "RLFictitiousPlayResult", "rl_fictitious_play"]


class PolicyResidual(gym.ActionWrapper):
    """Deviation-env action = f_base(x_d)/b + ρ a (the env clips to [−1, 1] and scales by b).

    f_base is a row-wise population policy evaluated on the deviator's current state and the
    realized mean x̄_k (the others' precomputed sum plus the deviator's own state).
    """

    def __init__(self, env: gym.Env, base, scale):
        super().__init__(env)
        m = env.action_space.shape[0]
        self.base = base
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
        return np.asarray(self.base(k, x[None], xbar), dtype=np.float64)[0] / env.action_scale

    def action(self, action):
        return self.base_action() + self.scale * np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)


class PolicyAverage:
    """π̄ = (1 − w) π_prev + w π_new evaluated with one call of π_prev (π_new's base is π_prev)."""

    def __init__(self, prev, new: SB3PopulationPolicy, w: float):
        self.prev, self.new, self.w = prev, new, float(w)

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
        X0: the population's initial states.  exact: ε exact (observations omit x̄).
        settings: the arguments.
    """

    policy: object
    curve: dict = field(repr=False)
    X0: np.ndarray = field(repr=False)
    exact: bool = True
    settings: dict = field(default_factory=dict)


def rl_fictitious_play(n_agents: int, *, preset: str = "paper_binary", iterations: int = 3, algo: str = "ppo",
                       profile: str | TrainingProfile = "quick", timesteps: int | None = None, seed: int = 0,
                       observation: str = "local", residual_scale: float = 0.3, x0_seed: int = 0,
                       steps: int | None = None, torch_threads: int = 1, verbose: int = 0) -> RLFictitiousPlayResult:
    """RL fictitious play on X0 ~ P0 (``default_rng(x0_seed)``), module docstring.

    Args:
        n_agents: N ≥ 2.
        preset: a uniform preset of :mod:`equilibrium.presets`.
        iterations: T.
        algo: "ppo", "sac" or "td3" (the profile's hyperparameters for it).
        profile: training profile; ``timesteps`` overrides its per-iteration budget (env steps).
        seed: seeds the learners (iteration t uses seed + t) and their env draws.
        observation: "local" (x, τ) or "mean" (x, τ, x̄).
        residual_scale: ρ.
        steps: optional override of the preset's K.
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
    X0 = pop.sample(int(n_agents), np.random.default_rng(x0_seed))
    layout = ObservationLayout.for_mode(observation, game.n, game.l, game.steps)
    fbar = ClosedLoopTracking(NoSocialPolicy(game))
    curve = {k: [] for k in ("iteration", "train_steps", "wall_time", "mean_eps", "max_eps", "mean_eps_lower",
                             "social_cost", "split")}
    total_steps, total_wall = 0, 0.0

    def record(t, f):
        r = policy_best_responses(game, f, X0, observes_mean=observation == "mean")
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
            env = CollectiveChoiceDeviationEnv(int(n_agents), game=game, population=pop, initial_states="fixed",
                                               X0=X0, others=PolicyOthers(base, game), observation=observation,
                                               oracle=False)
            return Monitor(PolicyResidual(env, base, residual_scale))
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
        br = SB3PopulationPolicy(model, venv, layout, scale, base=base, residual_scale=residual_scale)
        fbar = PolicyAverage(base, br, 1.0 / (t + 1))
        record(t, fbar)
    curve = {k: np.asarray(v) for k, v in curve.items()}
    settings = dict(n_agents=int(n_agents), preset=preset, iterations=iterations, algo=algo, profile=prof.name,
                    timesteps=budget, seed=seed, observation=observation, residual_scale=residual_scale,
                    x0_seed=x0_seed, steps=game.steps)
    return RLFictitiousPlayResult(policy=fbar, curve=curve, X0=X0, exact=observation == "local", settings=settings)
