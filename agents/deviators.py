"""RL deviators: PPO, SAC and TD3 (stable-baselines3) trained against the MFG population.

One agent of the N-agent game learns while the other N − 1 play the mean-field equilibrium
(the Gymnasium deviation env ``envs.deviation``, id ``collective_choice/Deviation-v0``). The
learned policy is then evaluated *paired* (:mod:`agents.evaluation`): on the same initial states it
is compared with the equilibrium policy and with the exact best response of the ε oracle, so its
gain and its share of the exact gain ε are known with confidence intervals.

Pipeline (all switchable):

* :class:`DeviationTask` — what is played: preset, N, initial states ("resample": section 4,
  a fresh X0 ~ P0 per episode, the others playing the distribution's equilibrium; "fixed":
  section 3, one X0 and the equilibrium of Empirical(X0)), observation mode, residual form.
* Residual form (:class:`ResidualAction`): the learner outputs a correction a ∈ [−1, 1]^m and the
  env receives a_eq + ρ a, a_eq the deviator's equilibrium action at its current state (both in the
  env's scaled units, u = b ⊙ clip(·, −1, 1)); a = 0 is the equilibrium, so the learner starts at
  gain 0 and only has to find the improvement (the exact gain is ≲ 1 % of the cost at N ≥ 5).
* Target options (``DeviationTask.target_options``, :mod:`agents.target_options`): the learner's
  action is the target to head for, chosen once at k = 0, the equilibrium's tracking law towards it
  then steering to the horizon (``Discrete(l)``, one decision per episode, PPO). At small N the
  exact gain is mostly a target switch, which per-step Gaussian exploration never finds; as a
  choice it is a contextual bandit that PPO learns in 10⁴ decisions.
* Observation and reward normalization (``VecNormalize``; the statistics are frozen and saved
  with the model), γ = 1 (finite horizon, :mod:`agents.profiles`), seeds for torch, numpy and the
  env draws, TensorBoard logging and a progress bar (optional, off by default).
* :func:`evaluate_deviator` → :class:`~agents.evaluation.PairedEvaluation` over evaluation episodes
  whose seeds are disjoint from training's (``eval_seed``).

``python -m agents.rl_table`` produces the measured table of ``docs/rl_table.md``.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np

from . import _sb3
from .evaluation import PairedEvaluation, paired_evaluation
from .forms import RESIDUAL_BASES, closed_loop_control, target_features, value_potential
from .profiles import TrainingProfile
from .profiles import profile as get_profile

__all__ = [
    "HYBRID_FORM",
    "PLAIN_FORM",
    "TARGET_OPTIONS_FORM",
    "DeviationTask",
    "Deviator",
    "EquilibriumFeatures",
    "PotentialShaping",
    "ResidualAction",
    "evaluate_deviator",
    "evaluate_policy_deviation",
    "train_deviator",
]


class ResidualAction(gym.ActionWrapper):
    """Residual policy form: env action = a_eq + ρ ⊙ a, with the correction a ∈ [−1, 1]^m learned.

    Two choices of the base action a_eq (both in the env's [−1, 1] units, both giving exactly the
    equilibrium when a = 0):

    * ``base="feedback"``: ``env.unwrapped.equilibrium_action()``, the deviator's equilibrium
      feedback u = −K_k x − k_k^c at its *current* state (eq. (8) eq:ctr). The feedback fights any lasting
      deviation: K_k grows to ≈ M Bdᵀ/(r dt + M|Bd|²) at the horizon, so holding the agent near
      another target than c needs a correction of the size of the whole action box (ρ ≳ 1.1 on the
      paper's binary set-up); ρ = 2 makes every action reachable.
    * ``base="closed_loop"``: the equilibrium feedback with the target re-chosen at every step,
      u = −K_k x − k_k^{j*}, j* = argmin_j V_k^j(x), V_k^j(x) = ½xᵀΓ_k x + β_k^jᵀx + δ_k^j the
      cost-to-go of tracking x̂ towards p_j (Lemma 1 (``lemma: tracking``)): the dynamic-programming
      feedback of the agent's best response to x̂, identical to the equilibrium law on its path (the
      start choice stays optimal, see :mod:`agents.policies`). Off the path it re-targets, so a small
      correction that carries the agent across a basin boundary is completed by the base, instead of
      being fought: switching targets becomes a small, learnable correction.
    * ``base="nominal"``: the equilibrium control sequence along the deviator's own equilibrium
      trajectory from its initial state (open loop, computed at reset with
      ``Equilibrium.rollout``); corrections accumulate instead of being fought, and the exact best
      response needs |a_br − a_nom| ≲ 0.3 there.

    ρ = ``scale`` (scalar or (m,)); the env clips a_eq + ρ a to [−1, 1] and scales to physical units.
    """

    BASES = RESIDUAL_BASES

    def __init__(self, env: gym.Env, scale=1.0, base: str = "feedback"):
        super().__init__(env)
        if base not in self.BASES:
            raise ValueError(f"base must be one of {self.BASES}, got {base!r}")
        m = env.action_space.shape[0]
        self.scale = np.broadcast_to(np.asarray(scale, dtype=np.float64), (m,)).copy()
        if not np.all(np.isfinite(self.scale)) or np.any(self.scale <= 0):
            raise ValueError(f"scale must be positive and finite, got {scale!r}")
        self.base = base
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(m,), dtype=np.float32)
        self._nominal: np.ndarray | None = None
        self._mfg = None
        if base == "closed_loop":
            from .policies import MFGPolicy

            self._mfg = MFGPolicy(env.unwrapped.equilibrium)

    def reset(self, **kwargs):
        out = self.env.reset(**kwargs)
        if self.base == "nominal":
            env = self.env.unwrapped
            _, U = env.equilibrium.rollout(env.state[None])
            self._nominal = U[:, 0] / env.action_scale
        return out

    def base_action(self) -> np.ndarray:
        """(m,) a_eq at the current step."""
        env = self.env.unwrapped
        if self.base == "feedback":
            return env.equilibrium_action()
        if self.base == "closed_loop":
            return closed_loop_control(self._mfg, env.k, env.state[None],
                                       agent_types=np.array([env.deviator_type]))[0] / env.action_scale
        return self._nominal[min(env.k, len(self._nominal) - 1)]

    def action(self, action):
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        return self.base_action() + self.scale * a


class EquilibriumFeatures(gym.ObservationWrapper):
    """Appends the equilibrium feedback towards every target to the observation.

    Feature j (m values, in the env's [−1, 1] action units) is u^j = (−K_k x − k_k^j) / b: the control
    the equilibrium's tracking law (eq. (8) eq:ctr) would apply at the current state if the agent were
    heading to p_j. A policy that learns the whole control can then copy the law of the target it
    chooses and learn the choice and a correction, instead of re-learning the time-varying LQR gains
    (K_k grows like M/(r + M (T − t_k)) towards the horizon). The features are a function of the
    observed (x, τ) only: no information is added, the learning problem is reparametrized.
    """

    def __init__(self, env: gym.Env):
        super().__init__(env)
        from .policies import MFGPolicy

        base = env.unwrapped
        self._mfg = MFGPolicy(base.equilibrium)
        l, m = base.game.l, base.game.m
        low = np.concatenate([env.observation_space.low, np.full(l * m, -np.inf)])
        high = np.concatenate([env.observation_space.high, np.full(l * m, np.inf)])
        self.observation_space = gym.spaces.Box(low.astype(env.observation_space.dtype),
                                                high.astype(env.observation_space.dtype),
                                                dtype=env.observation_space.dtype)

    def features(self) -> np.ndarray:
        base = self.env.unwrapped
        return target_features(self._mfg, base.k, base.state[None], base.action_scale,
                               agent_types=np.array([base.deviator_type]))[0]

    def observation(self, observation):
        return np.concatenate([observation, self.features()]).astype(self.observation_space.dtype)


class PotentialShaping(gym.Wrapper):
    """Potential-based reward shaping with the equilibrium's cost-to-go (Ng, Harada & Russell 1999).

    With Φ_k(x) = −min_j V_k^j(x), V_k^j(x) = ½xᵀΓ_k x + β_k^jᵀx + δ_k^j the cost-to-go of tracking
    the anticipated mean x̂ towards p_j (Lemma 1 (``lemma: tracking``)), and Φ_K ≡ 0, the shaped reward
    of step k is r_k + Φ_{k+1}(x_{k+1}) − Φ_k(x_k). Over an episode the shaped return is the true
    return −J plus the constant min_j V_0^j(x_0), which the policy cannot change: optimal policies
    (and the costs in ``info``) are unchanged. Each shaped reward is the step's cost *relative to
    what the mean-field model predicts*: 0 in expectation along the equilibrium when x̄ = x̂, and
    non-zero exactly where the finite population departs from the model, which is where a deviator
    gains. Credit is assigned at the step that earns it instead of at the terminal cost.
    """

    def __init__(self, env: gym.Env):
        super().__init__(env)
        from .policies import MFGPolicy

        self._mfg = MFGPolicy(env.unwrapped.equilibrium)
        self._phi = 0.0

    def _potential(self) -> float:
        env = self.env.unwrapped
        return float(value_potential(self._mfg, env.k, env.state[None], agent_types=np.array([env.deviator_type]))[0])

    def reset(self, **kwargs):
        out = self.env.reset(**kwargs)
        self._phi = self._potential()
        return out

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        phi = self._potential()
        shaped = float(reward) + phi - self._phi
        self._phi = phi
        return obs, shaped, terminated, truncated, info


TARGET_OPTIONS_FORM: dict = {"target_options": True, "residual": None, "shaping": False, "features": False,
                             "hybrid": False}
"""The :class:`DeviationTask` fields of a target-options learner (``replace(task, **TARGET_OPTIONS_FORM)``)."""

PLAIN_FORM: dict = {"target_options": False, "residual": None, "shaping": False, "features": False,
                    "hybrid": False}
"""The :class:`DeviationTask` fields of the bare deviation env (no learner wrapper, no shaping)."""

HYBRID_FORM: dict = {"target_options": False, "residual": None, "shaping": False, "features": False, "hybrid": True,
                     "hybrid_plan": True}
"""The :class:`DeviationTask` fields of a hybrid learner (:class:`~agents.hybrid.HybridTargetResidual`)."""


@dataclass(frozen=True)
class DeviationTask:
    """The deviation problem an RL deviator is trained and evaluated on.

    Attributes:
        n_agents: N ≥ 2.
        preset: preset name (:mod:`equilibrium.presets`), default the paper's binary set-up.
        initial_states: "resample" (section 4) or "fixed" (section 3), see the module docstring.
        observation: a mode of the deviation env ("local", "mean", "paper", "full", "target").
        residual: None (the learner outputs the env's action) or the base of the residual form,
            "feedback" or "nominal" (:class:`ResidualAction`).
        residual_scale: ρ, the largest correction in the env's [−1, 1] units.
        action_scale: the env's physical action scale b (u = b ⊙ clip(a, −1, 1)); None: the
            env's default, 1.5 × the largest equilibrium control over all splits and (w.p. 1 − 10⁻⁹)
            initial states, about 8 × the typical equilibrium control on paper_binary.
        deviator: fixed deviator index, or None (a uniform draw per episode; agents are exchangeable
            in distribution in "resample" mode).
        selection: which equilibrium the others play (index among fixed points sorted by social cost).
        steps: optional override of the preset's K.
        x0_seed: seed of the fixed X0 ("fixed" mode).
        shaping: potential-based reward shaping with the equilibrium's cost-to-go
            (:class:`PotentialShaping`; policy-invariant, only the learning signal changes).
        features: append the equilibrium feedback towards every target to the observation
            (:class:`EquilibriumFeatures`).
        target_options: the learner's action is the target to head for, chosen once at k = 0, the
            equilibrium's tracking law towards it then steering to the horizon
            (:class:`~agents.target_options.TargetOptions`, ``Discrete(l)``, one decision per episode;
            PPO only). Needs ``residual=None``, ``shaping=False`` and ``features=False``.
        hybrid: the learner chooses a target at k = ``hybrid_decision_step`` and corrects that target's
            equilibrium law by a residual held for ``hybrid_hold`` steps, bounded by
            ``hybrid_scale`` / √(N − 1) (:class:`~agents.hybrid.HybridTargetResidual`; one Box action,
            any algorithm). Needs ``residual=None``, ``shaping=False``, ``features=False`` and
            ``target_options=False``.
        hybrid_value: with ``hybrid``, the observation also carries the model-based value features of
            :mod:`agents.hybrid_value` (each target's one-step-ceiling cost against the others' mean
            path predicted causally from x̄_0, x̄_1; ``ppo_hybrid_value``).
    """

    n_agents: int
    preset: str = "paper_binary"
    initial_states: str = "resample"
    observation: str = "target"
    residual: str | None = "closed_loop"
    residual_scale: float = 0.3
    action_scale: float | None = None
    deviator: int | None = None
    selection: int = 0
    steps: int | None = None
    x0_seed: int = 0
    shaping: bool = True
    features: bool = False
    target_options: bool = False
    hybrid: bool = False
    hybrid_scale: float = 0.1
    hybrid_hold: int = 10
    hybrid_decision_step: int = 1
    hybrid_plan: bool = False
    hybrid_value: bool = False

    def __post_init__(self):
        if isinstance(self.n_agents, bool) or not isinstance(self.n_agents, int) or self.n_agents < 2:
            raise ValueError(f"n_agents must be an integer >= 2, got {self.n_agents!r}")
        if self.initial_states not in ("resample", "fixed"):
            raise ValueError(f"initial_states must be 'resample' or 'fixed', got {self.initial_states!r}")
        if self.residual not in (None, *ResidualAction.BASES):
            raise ValueError(f"residual must be None or one of {ResidualAction.BASES}, got {self.residual!r}")
        if self.action_scale is not None and not (isinstance(self.action_scale, int | float)
                                                  and self.action_scale > 0):
            raise ValueError(f"action_scale must be None or > 0, got {self.action_scale!r}")
        if not (isinstance(self.residual_scale, int | float) and self.residual_scale > 0):
            raise ValueError(f"residual_scale must be > 0, got {self.residual_scale!r}")
        if self.target_options and (self.residual is not None or self.shaping or self.features):
            raise ValueError("target_options=True replaces the per-step action: it needs residual=None, "
                             f"shaping=False and features=False, got residual={self.residual!r}, "
                             f"shaping={self.shaping!r}, features={self.features!r}")
        if self.hybrid and (self.residual is not None or self.shaping or self.features or self.target_options):
            raise ValueError("hybrid=True replaces the per-step action: it needs residual=None, shaping=False, "
                             f"features=False and target_options=False, got residual={self.residual!r}, "
                             f"shaping={self.shaping!r}, features={self.features!r}, "
                             f"target_options={self.target_options!r}")
        if self.hybrid_value and not self.hybrid:
            raise ValueError("hybrid_value=True needs hybrid=True")

    def game(self):
        from equilibrium.presets import preset as get_preset

        p = get_preset(self.preset)
        return p.game() if self.steps is None else p.game(steps=self.steps)

    def env_kwargs(self, *, dtype=np.float32, oracle: bool = True) -> dict:
        """The deviation env's keyword arguments of this task (besides N), for the single and vector envs."""
        return dict(game=self.game(), population=_population(self.preset), initial_states=self.initial_states,
                    x0_seed=self.x0_seed, deviator=self.deviator, selection=self.selection,
                    observation=self.observation, dtype=dtype, action_scale=self.action_scale, oracle=oracle)

    def make_env(self, *, learner_action: bool = True, dtype=np.float32, oracle: bool = True) -> gym.Env:
        """A fresh deviation env with the task's wrappers.

        ``learner_action``: wrap the env's action in the learner's form (:class:`ResidualAction` for a
        residual task, :class:`~agents.target_options.TargetOptions` for ``target_options``); False gives
        the env's own scaled control as the action (for playing a :class:`~agents.policies.Policy`).
        ``oracle``: compute the exact best response of every episode (off for training envs, see
        ``envs.deviation``).
        """
        from envs.deviation import CollectiveChoiceDeviationEnv

        env = CollectiveChoiceDeviationEnv(self.n_agents, **self.env_kwargs(dtype=dtype, oracle=oracle))
        if learner_action and self.target_options:
            from .target_options import TargetOptions

            return TargetOptions(env)
        if learner_action and self.hybrid:
            from .hybrid import HybridTargetResidual

            return HybridTargetResidual(env, scale=self.hybrid_scale, hold=self.hybrid_hold,
                                        decision_step=self.hybrid_decision_step, plan=self.hybrid_plan,
                                        value_features=self.hybrid_value)
        if learner_action and self.residual is not None:
            env = ResidualAction(env, self.residual_scale, base=self.residual)
        if self.features:
            env = EquilibriumFeatures(env)
        if self.shaping:
            env = PotentialShaping(env)
        return env


def _population(name: str):
    from equilibrium.presets import preset as get_preset

    return get_preset(name).population()


def make_vec_env(task: DeviationTask, n_envs: int, seed: int | None, *, normalize: bool = True,
                 norm_reward: bool = True, reward_scale: float = 1.0, gamma: float = 1.0, env=None,
                 vectorization: str = "native"):
    """``n_envs`` deviation episodes for SB3, seeded seed, seed+1, …, + VecNormalize.

    ``vectorization="native"`` (default): one natively vectorized env (:mod:`envs.deviation_vector`)
    behind :class:`agents.vector.DeviationSB3VecEnv`, with the task's forms vectorized
    (:func:`agents.vector.make_native_vec_env`; the same episodes as the DummyVecEnv route, seed for
    seed). Forms it does not vectorize, or a given ``env``, use the ``"dummy"`` route: a
    ``DummyVecEnv`` of ``n_envs`` Monitor-wrapped single envs (the tested fallback).

    The envs are built without the ε oracle (``oracle=False``): training needs only the rewards. A hybrid
    plan task (``hybrid_plan``) trains on :class:`~agents.hybrid_vec.HybridPlanVecEnv` instead: the
    ``n_envs`` episodes of one natively vectorized deviation env (no Monitor; ``reward_scale`` unused).

    Rewards are multiplied by ``reward_scale`` (after the Monitor, which records the true returns);
    VecNormalize normalizes observations and, with ``norm_reward``, rewards. ``env``: an optional
    already-built env reused as the first one (the equilibria of the task are computed once per env).
    """
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    if task.hybrid and task.hybrid_plan and env is None:  # one-decision episodes, B at a time
        from .hybrid_vec import HybridPlanVecEnv

        venv = HybridPlanVecEnv(task, int(n_envs), seed)
        return VecNormalize(venv, norm_obs=True, norm_reward=norm_reward, gamma=gamma) if normalize else venv
    if vectorization not in ("native", "dummy"):
        raise ValueError(f"vectorization must be 'native' or 'dummy', got {vectorization!r}")
    if vectorization == "native" and env is None:
        from .vector import make_native_vec_env, native_supported

        if native_supported(task):
            venv = make_native_vec_env(task, int(n_envs), reward_scale=reward_scale)
            if seed is not None:
                venv.seed(seed)
            if normalize:
                venv = VecNormalize(venv, norm_obs=True, norm_reward=norm_reward, gamma=gamma)
            return venv

    def factory(i):
        def make():
            e = Monitor(env if (env is not None and i == 0) else task.make_env(oracle=False))
            if reward_scale != 1.0:
                e = gym.wrappers.TransformReward(e, lambda r: reward_scale * r)
            return e
        return make

    venv = DummyVecEnv([factory(i) for i in range(int(n_envs))])
    if seed is not None:
        venv.seed(seed)
    if normalize:
        venv = VecNormalize(venv, norm_obs=True, norm_reward=norm_reward, gamma=gamma)
    return venv


@dataclass
class Deviator:
    """A trained RL deviator: the SB3 model, its frozen VecNormalize statistics and its record.

    ``method`` and ``recipe``: the registry name (:mod:`agents.methods`) and the full resolved recipe
    (algorithm, task, budget, every hyper-parameter) when trained through
    :func:`agents.methods.train_method`; both are saved in ``meta.json``.

    :meth:`predict` maps a raw observation of ``task.make_env()`` to that env's action (the residual
    correction when ``task.residual``), deterministically.
    """

    task: DeviationTask
    algo: str
    model: object
    vecnorm: object
    seed: int
    timesteps: int
    wall_time: float
    profile: str
    extra: dict = field(default_factory=dict)
    method: str | None = None
    recipe: dict = field(default_factory=dict)

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True) -> tuple[np.ndarray, None]:
        """stable-baselines3's signature: obs (d,) or (N, d) → (action, None), observations normalized
        with the training statistics."""
        obs = np.asarray(obs, dtype=np.float32)
        single = obs.ndim == 1
        a, _ = self.model.predict(_sb3.normalize_obs(self.vecnorm, obs[None] if single else obs),
                                  deterministic=deterministic)
        return (a[0] if single else a), None

    def save(self, path) -> Path:
        """Write ``model.zip``, ``vecnormalize.pkl`` and ``meta.json`` into the directory ``path``."""
        meta = {"kind": "deviator", "task": asdict(self.task), "algo": self.algo, "seed": self.seed,
                "timesteps": self.timesteps, "wall_time": self.wall_time, "profile": self.profile,
                "extra": self.extra, "method": self.method, "recipe": self.recipe}
        return _sb3.save_learner(path, self.model, self.vecnorm, meta)

    @classmethod
    def load(cls, path, env=None) -> Deviator:
        """Load a deviator written by :meth:`save` (``env``: optional env to attach VecNormalize to)."""
        _sb3.configure_torch(1)
        path = Path(path)
        meta = _sb3.read_meta(path, "deviator")
        task = DeviationTask(**meta["task"])
        if meta.get("extra", {}).get("two_stage"):
            from .hybrid import STAY_BIAS
            from .hybrid_train import HybridModel

            g = task.game()
            vecnorm = None
            model = HybridModel.load(path, lambda: make_vec_env(task, 1, None, normalize=False, env=env),
                                     n=g.n, l=g.l, stay_bias=STAY_BIAS)
        else:
            vecnorm = _sb3.load_vecnormalize(path, lambda: make_vec_env(task, 1, None, normalize=False, env=env))
            model = _sb3.algorithm_class(meta["algo"]).load(path / "model.zip", device="cpu")
        return cls(task=task, algo=meta["algo"], model=model, vecnorm=vecnorm, seed=meta["seed"],
                   timesteps=meta["timesteps"], wall_time=meta["wall_time"], profile=meta["profile"],
                   extra=meta.get("extra", {}), method=meta.get("method"), recipe=meta.get("recipe", {}))


def train_deviator(task: DeviationTask, algo: str = "ppo", profile: str | TrainingProfile = "quick", seed: int = 0,
                   *, timesteps: int | None = None, tensorboard_log: str | None = None, progress_bar: bool = False,
                   verbose: int = 0, torch_threads: int = 1, callback=None) -> Deviator:
    """Train an RL deviator on ``task`` with ``algo`` ("ppo", "sac", "td3") and ``profile``'s budget.

    Args:
        task: the :class:`DeviationTask`.
        algo: stable-baselines3 algorithm.
        profile: a :class:`~agents.profiles.TrainingProfile` or its name ("test", "quick", "full").
        seed: seeds the algorithm (torch, numpy, action noise) and env e's draws with seed + e.
        timesteps: override of the profile's budget (env steps).
        tensorboard_log: TensorBoard directory (None: off; ignored with a warning if not installed).
        progress_bar: SB3's progress bar (needs tqdm and rich; ignored with a warning otherwise).
        torch_threads: ``torch.set_num_threads`` (1: the machine's cores are shared).
        callback: an optional SB3 callback.
    """
    algo = str(algo).lower()
    cls = _sb3.algorithm_class(algo)
    if task.target_options and algo != "ppo":
        raise ValueError(f"target_options has a discrete action (Discrete(l)): use algo='ppo' ({algo!r} needs "
                         "continuous actions)")
    key = budget_key(task, algo)
    prof = get_profile(profile)
    _sb3.configure_torch(torch_threads)
    kw = prof.kwargs(key)
    if task.hybrid and task.hybrid_plan and algo == "ppo":  # the two-stage ppo_hybrid recipe
        from .hybrid_train import train_hybrid

        total = int(prof.timesteps[key] if timesteps is None else timesteps)
        model, wall, stages = train_hybrid(task, kw, n_envs=prof.n_envs[key], total=total, seed=seed,
                                           norm_reward=prof.norm_reward.get(key, True), verbose=verbose,
                                           tensorboard_log=_sb3.tensorboard_log_dir(tensorboard_log),
                                           callback=callback)
        K = int(task.game().steps)
        done = stages["choose"] + stages["correct"]
        return Deviator(task=task, algo=algo, model=model, vecnorm=None, seed=seed, timesteps=done, wall_time=wall,
                        profile=prof.name, extra={"env_steps": done * K, "two_stage": True,
                                                  "choose_decisions": stages["choose"],
                                                  "correct_decisions": stages["correct"]})
    gamma = kw.get("gamma", 1.0)
    venv = make_vec_env(task, prof.n_envs[key], seed, gamma=gamma, norm_reward=prof.norm_reward.get(key, True),
                        reward_scale=prof.reward_scale.get(key, 1.0))
    if algo == "td3" and "action_noise" not in kw:
        from stable_baselines3.common.noise import NormalActionNoise

        m = venv.action_space.shape[0]
        kw["action_noise"] = NormalActionNoise(np.zeros(m), kw.pop("noise_std", 0.1) * np.ones(m))
    kw.pop("noise_std", None)
    score_log_std = kw.pop("score_log_std_init", None)
    kw_score_fraction = kw.pop("score_explore_fraction", None)
    end_log_std = kw.pop("score_end_log_std", -4.0)
    total = int(prof.timesteps[key] if timesteps is None else timesteps)
    model = cls("MlpPolicy", venv, seed=seed, verbose=verbose, device="cpu",
                tensorboard_log=_sb3.tensorboard_log_dir(tensorboard_log), **kw)
    explore_fraction = kw_score_fraction
    if score_log_std is not None:  # hybrid form, PPO: the target scores explore more than the residual
        import torch

        with torch.no_grad():
            model.policy.log_std[:task_targets(task)] = float(score_log_std)
        if explore_fraction is not None:  # then the scores stop exploring: the residual learns undisturbed
            callback = [c for c in (callback, _ScoreExplorationEnd(task_targets(task), explore_fraction * total,
                                                                   end_log_std)) if c is not None]
    t0 = time.perf_counter()
    model.learn(total_timesteps=total, progress_bar=_sb3.progress_bar_enabled(progress_bar),
                tb_log_name=f"{algo}_N{task.n_agents}_s{seed}", callback=callback)
    wall = time.perf_counter() - t0
    venv.training = False
    venv.norm_reward = False
    extra = {}
    if task.target_options:  # one learner step = one decision = one K-step episode
        extra["env_steps"] = int(model.num_timesteps) * int(venv.get_attr("unwrapped")[0].game.steps)
    elif task.hybrid:  # one learner step = one held correction (hybrid_hold env steps, the first longer)
        K = int(venv.get_attr("unwrapped")[0].game.steps)
        per_episode = 1 if task.hybrid_plan else -(-(K - task.hybrid_decision_step) // task.hybrid_hold)
        extra["env_steps"] = round(int(model.num_timesteps) * K / per_episode)
    return Deviator(task=task, algo=algo, model=model, vecnorm=venv, seed=seed, timesteps=int(model.num_timesteps),
                    wall_time=wall, profile=prof.name, extra=extra)


def _ScoreExplorationEnd(l: int, at_step: float, log_std: float):
    """SB3 callback: at ``at_step`` env steps, set the log-std of the first ``l`` action components (the
    hybrid's target scores) to ``log_std`` and freeze them (no gradient), once."""
    from stable_baselines3.common.callbacks import BaseCallback

    class _End(BaseCallback):
        done = False

        def _on_step(self) -> bool:
            if not self.done and self.model.num_timesteps >= at_step:
                import torch

                ls = self.model.policy.log_std
                with torch.no_grad():
                    ls[:l] = float(log_std)
                mask = torch.ones_like(ls)
                mask[:l] = 0.0
                ls.register_hook(lambda g: g * mask)
                self.done = True
            return True

    return _End()


def task_targets(task: DeviationTask) -> int:
    """l, the number of targets of the task's game (the hybrid action's score components)."""
    return int(task.game().l)


def budget_key(task: DeviationTask, algo: str) -> str:
    """The profile entry of ``algo`` on ``task``: "ppo_options" for target options (one step = one
    decision = one K-step episode, budgets counted in decisions), else ``algo``."""
    if task.target_options:
        return f"{algo}_options"
    return f"{algo}_hybrid" if task.hybrid else algo


def _run_episodes(act, env, n_episodes: int, seed: int):
    """Play ``act(obs, env) -> action`` for ``n_episodes`` episodes seeded seed, seed+1, …; final infos."""
    finals = []
    for e in range(int(n_episodes)):
        obs, _ = env.reset(seed=seed + e)
        done = False
        info = {}
        while not done:
            obs, _, terminated, truncated, info = env.step(act(obs, env))
            done = terminated or truncated
        finals.append(info)
    return finals


def _paired(finals, label: str, extra: dict, rng_seed: int) -> PairedEvaluation:
    dev = np.array([f["deviator_cost"] for f in finals])
    eqc = np.array([f["equilibrium_cost"] for f in finals])
    br = np.array([f["best_response_cost"] for f in finals])
    extra = dict(extra)
    extra["switch_rate"] = float(np.mean([f["nearest_target"] != f["equilibrium_target"] for f in finals]))
    extra["exact_switch_rate"] = float(np.mean([f["best_response_target"] != f["equilibrium_target"]
                                                for f in finals]))
    ceil = (np.array([f["ceiling_cost"] for f in finals]) if all("ceiling_cost" in f for f in finals) else None)
    return paired_evaluation(dev, eqc, br, label=label, rng=np.random.default_rng(rng_seed), extra=extra,
                             ceiling_cost=ceil)


def evaluate_deviator(deviator: Deviator, n_episodes: int | None = None, eval_seed: int = 10**6,
                      env=None) -> PairedEvaluation:
    """Paired evaluation of ``deviator`` over ``n_episodes`` episodes seeded eval_seed + e.

    The same seeds give the same initial states and deviator index for every deviator of the same
    task (common random numbers across algorithms). ``extra`` of the result records the algorithm,
    N, training steps and wall time, and the rates at which the deviator (``switch_rate``: ends
    nearest another target than its equilibrium one) and the exact best response
    (``exact_switch_rate``) switch targets.
    """
    prof = get_profile(deviator.profile) if deviator.profile in ("test", "quick", "full") else None
    E = int(n_episodes if n_episodes is not None else (prof.eval_episodes if prof else 100))
    env = deviator.task.make_env() if env is None else env
    finals = _run_episodes(lambda obs, _env: deviator.predict(obs)[0], env, E, eval_seed)
    extra = {"algo": deviator.algo, "method": deviator.method, "n_agents": deviator.task.n_agents,
             "timesteps": deviator.timesteps,
             "wall_time": deviator.wall_time, "seed": deviator.seed, "profile": deviator.profile,
             "residual": deviator.task.residual, "observation": deviator.task.observation,
             "initial_states": deviator.task.initial_states, "target_options": deviator.task.target_options,
             **deviator.extra}
    return _paired(finals, f"{deviator.method or deviator.algo} N={deviator.task.n_agents}", extra, eval_seed)


def evaluate_policy_deviation(policy, task: DeviationTask, n_episodes: int = 100, eval_seed: int = 10**6,
                              label: str = "") -> PairedEvaluation:
    """Paired evaluation of an :class:`~agents.policies.Policy` used as the deviator (e.g. a baseline).

    The policy's physical control for the deviator's (state, step) is mapped to the env's scaled
    action u / b (b = ``action_scale``), in the env without the residual wrapper.
    """
    env = task.make_env(learner_action=False, dtype=np.float64)
    base = env.unwrapped
    if hasattr(policy, "reset"):
        policy.reset()

    def act(obs, env):
        u = policy.control(base.k, base.state[None])[0]
        return u / base.action_scale

    finals = _run_episodes(act, env, n_episodes, eval_seed)
    return _paired(finals, label or type(policy).__name__, {"n_agents": task.n_agents}, eval_seed)
