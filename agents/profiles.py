"""Training budgets sized for a 2-core CPU machine (torch threads = 1).

Measured on the project machine (2 shared cores, ``torch.set_num_threads(1)``): SB3 PPO runs about
1.2e3 env steps/s with one env and 2e3–2.5e3 with 8 envs; SAC with its defaults (one gradient
step of batch 256 through 256×256 networks per env step) only about 60 steps/s, while SAC / TD3
with 64×64 networks and one gradient step per 4 env steps (``train_freq=16, gradient_steps=4``)
run at roughly 7e2–9e2 steps/s. The profiles below use these affordable settings:

* ``quick``: minutes per deviator (PPO 1e6 steps ≈ 3–4 min, SAC / TD3 1e5 steps ≈ 3 min, PPO over
  target options 1e4 decisions ≈ 3 min: each decision is a whole K-step episode, ≈ 19 ms at K = 100;
  measured one training at a time; with three trainings sharing the 2 cores of a slower machine the
  same runs took 20, 23 and 5 min, docs/rl_table.md);
* ``quick`` ``ppo_hybrid`` and the default ``ppo_hybrid_value`` (:mod:`agents.hybrid_train`): 4·10⁴ decisions (one
  per episode, 64 episodes per batch of the vectorized env, = 4·10⁶ env steps) in 70–90 s with two
  trainings sharing the 2 cores; ``sac_hybrid`` / ``td3_hybrid``: 2·10⁴ decisions, 16 episodes per batch,
  4 gradient steps per batch (``train_freq=1, gradient_steps=4``);
* ``full``: tens of minutes per deviator (PPO 5e6 steps, SAC / TD3 4e5 steps, target options 2e5 decisions);
* ``test``: seconds, for the test-suite only (nothing is expected to be learned).

All algorithms use γ = 1: the game has a finite horizon K with the normalized time in the
observation, so the undiscounted return is the negated cost J_i itself; a discount would weight
the terminal cost M/2 min_j |x_K − p_j|² by γ^K (0.37 for γ = 0.99, K = 100) and bias the deviator.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

__all__ = ["PROFILES", "TrainingProfile", "profile"]


@dataclass(frozen=True)
class TrainingProfile:
    """A training budget and the hyper-parameters of every algorithm.

    Attributes:
        name: registry key.
        timesteps: env steps per algorithm, e.g. {"ppo": 2e5, "sac": 4e4, "td3": 4e4}; the entry
            "ppo_options" (PPO over :mod:`agents.target_options`) counts decisions (episodes).
        n_envs: parallel envs (DummyVecEnv) per algorithm.
        algo_kwargs: keyword arguments of the SB3 constructors, per algorithm (``policy_kwargs``
            included).
        norm_reward: per algorithm, whether VecNormalize also normalizes rewards (observations always
            are). Off for SAC / TD3: VecNormalize's return statistics never forget the huge returns of
            the first random episodes, which shrinks later rewards below SAC's entropy bonus.
        reward_scale: per algorithm, a fixed factor applied to the rewards before VecNormalize.
        eval_episodes: paired evaluation episodes.
        shared_timesteps: budget of the parameter-sharing PPO learner (agent-steps).
        shared_n_envs: copies of the N-agent env concatenated by SuperSuit.
        shared_kwargs: PPO keyword arguments of the parameter-sharing learner.
        shared_residual_kwargs: what changes in ``shared_kwargs`` for the residual form
            (``SharedTask(residual=...)``): the corrections explore with std e⁻³ of the action scale
            (the base law is already close; a wide Gaussian degrades it while PPO shrinks its std).
    """

    name: str
    timesteps: dict
    n_envs: dict
    algo_kwargs: dict
    norm_reward: dict = field(default_factory=lambda: {"ppo": True, "sac": False, "td3": False, "sac_hybrid": False,
                                                       "td3_hybrid": False})
    reward_scale: dict = field(default_factory=lambda: {"ppo": 1.0, "sac": 0.1, "td3": 0.1})
    eval_episodes: int = 200
    shared_timesteps: int = 200_000
    shared_n_envs: int = 2
    shared_kwargs: dict = field(default_factory=dict)
    shared_residual_kwargs: dict = field(default_factory=lambda: {"policy_kwargs": {"log_std_init": -3.0}})

    def __post_init__(self):
        for algo, t in self.timesteps.items():
            if not isinstance(t, int) or t < 1:
                raise ValueError(f"timesteps[{algo!r}] must be a positive int, got {t!r}")
        if set(self.timesteps) != set(self.algo_kwargs) or set(self.timesteps) != set(self.n_envs):
            raise ValueError("timesteps, n_envs and algo_kwargs must have the same algorithms, got "
                             f"{sorted(self.timesteps)}, {sorted(self.n_envs)}, {sorted(self.algo_kwargs)}")

    def kwargs(self, algo: str) -> dict:
        """A fresh copy of the constructor keyword arguments of ``algo``."""
        try:
            kw = self.algo_kwargs[algo]
        except KeyError:
            raise ValueError(f"profile {self.name!r} has no algorithm {algo!r}; it has {sorted(self.algo_kwargs)}") \
                from None
        out = dict(kw)
        if "policy_kwargs" in out:
            out["policy_kwargs"] = dict(out["policy_kwargs"])
        return out

    def with_values(self, **changes) -> TrainingProfile:
        return replace(self, **changes)


def _ppo(n_steps: int, batch: int, epochs: int, lr: float, net: list[int]) -> dict:
    return dict(n_steps=n_steps, batch_size=batch, n_epochs=epochs, learning_rate=lr, gamma=1.0,
                gae_lambda=0.95, clip_range=0.2, ent_coef=0.0, max_grad_norm=0.5,
                policy_kwargs=dict(net_arch=dict(pi=net, vf=net), log_std_init=-1.5))


def _ppo_options(n_steps: int, batch: int, epochs: int, lr: float, net: list[int], ent: float) -> dict:
    """PPO for one-decision episodes (agents.target_options): the advantage is R − V(s_0) (λ = 1)."""
    return dict(n_steps=n_steps, batch_size=batch, n_epochs=epochs, learning_rate=lr, gamma=1.0,
                gae_lambda=1.0, clip_range=0.2, ent_coef=ent, max_grad_norm=0.5,
                policy_kwargs=dict(net_arch=dict(pi=net, vf=net)))


def _ppo_hybrid(n_steps: int, batch: int, epochs: int, lr: float, net: list[int], choose_fraction: float = 0.4
                ) -> dict:
    """PPO for the two-stage ``ppo_hybrid`` recipe (:mod:`agents.hybrid_train`): one decision per episode
    (advantage R − V(s), λ = 1); the corrections explore with std e⁻³ (the attainable correction is a few %
    of the action box), the target scores of the choice stage with std e⁻¹."""
    return dict(n_steps=n_steps, batch_size=batch, n_epochs=epochs, learning_rate=lr, gamma=1.0,
                gae_lambda=1.0, clip_range=0.2, ent_coef=0.0, max_grad_norm=0.5,
                choose_fraction=choose_fraction, choose_log_std_init=-1.0,
                policy_kwargs=dict(net_arch=dict(pi=net, vf=net), log_std_init=-3.0))


def _off(lr: float, buffer: int, starts: int, net: list[int], tf: int, gs: int, batch: int) -> dict:
    return dict(learning_rate=lr, buffer_size=buffer, learning_starts=starts, batch_size=batch, gamma=1.0,
                tau=0.01, train_freq=tf, gradient_steps=gs, policy_kwargs=dict(net_arch=net))


def _sac(**kw) -> dict:
    d = _off(**kw)
    d.update(ent_coef="auto", target_entropy="auto")
    return d


PROFILES: dict[str, TrainingProfile] = {
    "test": TrainingProfile(
        name="test",
        timesteps={"ppo": 2048, "sac": 600, "td3": 600, "ppo_options": 64, "ppo_hybrid": 256,
                   "sac_hybrid": 256, "td3_hybrid": 256},
        n_envs={"ppo": 2, "sac": 1, "td3": 1, "ppo_options": 2, "ppo_hybrid": 8, "sac_hybrid": 8, "td3_hybrid": 8},
        algo_kwargs={"ppo": _ppo(256, 128, 2, 3e-4, [32, 32]),
                     "ppo_hybrid": _ppo_hybrid(4, 32, 2, 3e-4, [32, 32]),
                     "sac_hybrid": _sac(lr=1e-3, buffer=10_000, starts=64, net=[32, 32], tf=1, gs=1, batch=64),
                     "td3_hybrid": _off(lr=1e-3, buffer=10_000, starts=64, net=[32, 32], tf=1, gs=1, batch=64),
                     "ppo_options": _ppo_options(16, 32, 2, 3e-4, [32, 32], ent=0.0),
                     "sac": _sac(lr=1e-3, buffer=10_000, starts=200, net=[32, 32], tf=16, gs=2, batch=64),
                     "td3": _off(lr=1e-3, buffer=10_000, starts=200, net=[32, 32], tf=16, gs=2, batch=64)},
        eval_episodes=8, shared_timesteps=2048, shared_n_envs=1,
        shared_kwargs=_ppo(128, 128, 2, 3e-4, [32, 32])),
    "quick": TrainingProfile(
        name="quick",
        timesteps={"ppo": 1_000_000, "sac": 100_000, "td3": 100_000, "ppo_options": 10_000,
                   "ppo_hybrid": 40_000, "sac_hybrid": 20_000, "td3_hybrid": 20_000},
        n_envs={"ppo": 8, "sac": 1, "td3": 1, "ppo_options": 8, "ppo_hybrid": 64, "sac_hybrid": 16,
                "td3_hybrid": 16},
        algo_kwargs={"ppo": _ppo(512, 512, 10, 3e-4, [64, 64]),
                     "ppo_hybrid": _ppo_hybrid(4, 64, 10, 3e-4, [64, 64]),
                     # one decision per episode, 16 episodes per vector step: 4 gradient steps per 16 decisions
                     "sac_hybrid": _sac(lr=3e-4, buffer=100_000, starts=1000, net=[64, 64], tf=1, gs=4, batch=256),
                     "td3_hybrid": _off(lr=3e-4, buffer=100_000, starts=1000, net=[64, 64], tf=1, gs=4, batch=256),
                     "ppo_options": _ppo_options(64, 128, 10, 3e-4, [64, 64], ent=0.0),
                     "sac": _sac(lr=1e-3, buffer=200_000, starts=2000, net=[64, 64], tf=16, gs=4, batch=256),
                     "td3": _off(lr=1e-3, buffer=200_000, starts=2000, net=[64, 64], tf=16, gs=4, batch=256)},
        eval_episodes=200, shared_timesteps=200_000, shared_n_envs=2,
        shared_kwargs=_ppo(256, 512, 10, 3e-4, [64, 64])),
    "full": TrainingProfile(
        name="full",
        timesteps={"ppo": 5_000_000, "sac": 400_000, "td3": 400_000, "ppo_options": 200_000,
                   "ppo_hybrid": 200_000, "sac_hybrid": 100_000, "td3_hybrid": 100_000},
        n_envs={"ppo": 8, "sac": 1, "td3": 1, "ppo_options": 8, "ppo_hybrid": 64, "sac_hybrid": 16,
                "td3_hybrid": 16},
        algo_kwargs={"ppo": _ppo(1024, 1024, 10, 3e-4, [128, 128]),
                     "ppo_hybrid": _ppo_hybrid(4, 64, 10, 3e-4, [128, 128]),
                     "sac_hybrid": _sac(lr=3e-4, buffer=200_000, starts=1000, net=[128, 128], tf=1, gs=4, batch=256),
                     "td3_hybrid": _off(lr=3e-4, buffer=200_000, starts=1000, net=[128, 128], tf=1, gs=4, batch=256),
                     "ppo_options": _ppo_options(128, 256, 10, 3e-4, [128, 128], ent=0.0),
                     "sac": _sac(lr=3e-4, buffer=1_000_000, starts=5000, net=[128, 128], tf=16, gs=4, batch=256),
                     "td3": _off(lr=3e-4, buffer=1_000_000, starts=5000, net=[128, 128], tf=16, gs=4, batch=256)},
        eval_episodes=1000, shared_timesteps=2_000_000, shared_n_envs=4,
        shared_kwargs=_ppo(512, 1024, 10, 3e-4, [128, 128])),
}


def profile(name: str | TrainingProfile) -> TrainingProfile:
    """The registered profile ``name`` ("test", "quick", "full"), or a profile passed through."""
    if isinstance(name, TrainingProfile):
        return name
    try:
        return PROFILES[name]
    except KeyError:
        raise ValueError(f"unknown training profile {name!r}; known: {sorted(PROFILES)}") from None
