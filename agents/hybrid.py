"""Hybrid deviator: a target switch and a residual steering correction, one continuous action.

The exact gain ε of a deviator has two parts (``docs/rl_table.md``): heading for another target than
the equilibrium's (most of ε at small N) and steering differently once the target is chosen,
tracking the *realized* mean of the others instead of the anticipated x̂ (most of ε at large N).
:mod:`agents.target_options` learns only the first, the residual form of
:class:`~agents.deviators.ResidualAction` mostly the second. :class:`HybridTargetResidual` gives one
learner both, with the structure of the one-step ceiling (:mod:`equilibrium.oracle.ceiling`):

* at k < k_d (``decision_step``, 1 by default) the deviator plays its equilibrium law (eq. (8) eq:ctr), so
  at the decision it has seen x̄_0 and x̄_1, which reveal the others' mean initial state and how
  they split between the targets (they follow known linear laws);
* at k = k_d it chooses a target j, then, for the rest of the episode, plays the equilibrium
  tracking law towards p_j plus a learned correction,

      u_k = −K_k x_k − k_k^j + b ⊙ ρ_N a_k,        a_k ∈ [−1, 1]^m,

  (b the env's action scale, 1.5 × the largest equilibrium control; ρ_N = ``scale`` / √(N − 1)),
  the correction held for ``hold`` env steps (a piecewise-constant residual: one learner decision
  per ``hold`` steps, so an episode is ⌈(K − k_d)/hold⌉ decisions). a = 0 with j = c (the
  equilibrium target) is the equilibrium exactly.

Why one Box action (and not a hybrid space): stable-baselines3 has no native discrete + continuous
action space. The action is ``Box(−1, 1, (l + m,))``: its first l components are target scores, used
only at the decision step (j = argmax_j (a_j + β 1[j = c]), β = ``stay_bias`` so that a policy with
mean 0 keeps the equilibrium target and the initial Gaussian exploration switches in a minority of
episodes), the last m the correction. PPO's Gaussian policy over the scores is a valid stochastic
policy over targets (the env maps it deterministically), so one PPO / SAC / TD3 recipe trains both
parts; a two-stage env with a Discrete first step would need two policies or a Dict action.

Why ρ_N ∝ 1/√(N − 1): the correction the best response needs is driven by the gap between the
others' realized mean and x̂, which is O(σ0/√(N − 1)) for N − 1 i.i.d. initial states; with ρ_N the
learned correction is O(1) at every N. For the same reason the observation carries the others'
mean gaps scaled by √(N − 1):

    (x_k, τ_k, s (z_k − x̂_k), s (z_0 − x̂_0), s (z_1 − x̂_1), e_j, e_c),   s = √(N − 1),

x_k the own state, τ_k = k/K, z_k = (N x̄_k − x_k)/(N − 1) the others' realized mean (computed from
x̄_k and x_k, which the deviator observes), e_j the one-hot of the chosen target (zeros before the
decision) and e_c that of the equilibrium target. z_0 and z_1 (the others' means seen up to the
decision) summarize what the deviator knows about the others' future.

Rewards: the step's cost relative to the equilibrium's, r = Σ_{steps} (ℓ^eq_k − ℓ_k) (ℓ the
deviation env's own stage / terminal costs, ℓ^eq those of the deviator's equilibrium trajectory in the
same episode, from the env's simulator): a per-episode baseline that does not depend on the policy
(it is a function of X0), so the optimal policy is unchanged, while the return is the gain
J_eq − J itself (0 for the equilibrium) instead of −J, which varies across X0 by far more than the
gains do. The final info is the deviation env's (``gain``, ``exact_gain``, ``ceiling_gain`` …), plus
``option`` = j.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

__all__ = ["STAY_BIAS", "HybridTargetResidual", "choose_targets", "hybrid_observations", "observation_size",
           "with_target"]


STAY_BIAS = 0.5
"""β, the score bonus of the equilibrium target (a policy with mean 0 keeps it)."""


def choose_targets(scores: np.ndarray, eq_target: np.ndarray, stay_bias: float) -> np.ndarray:
    """(B,) j = argmax_j (a_j + β 1[j = c]) of the scores (B, l) in [−1, 1] (ties → lowest index)."""
    s = np.array(scores, dtype=np.float64, copy=True)
    s[np.arange(s.shape[0]), eq_target] += stay_bias
    return np.argmax(s, axis=1)


def observation_size(n: int, l: int, *, value_features: bool = False) -> int:
    """Length of the hybrid observation (module docstring; + 2 l with ``value_features``)."""
    return 4 * n + 1 + 2 * l + (2 * l if value_features else 0)


def hybrid_observations(x: np.ndarray, k: int, K: int, gaps: np.ndarray, chosen: np.ndarray,
                        eq_target: np.ndarray, l: int, values: np.ndarray | None = None) -> np.ndarray:
    """(B, d) float32 observations of B episodes at step k (module docstring).

    ``x`` (B, n) own states; ``gaps`` (K+1, B, n) √(N − 1)(z_k − x̂_k); ``chosen`` (B,) chosen targets
    (−1 before the decision); ``eq_target`` (B,) equilibrium targets; ``values`` (B, 2 l) the value
    features of :mod:`agents.hybrid_value` (appended last), or None.
    """
    B, n = x.shape
    o = np.zeros((B, observation_size(n, l, value_features=values is not None)), dtype=np.float32)
    if values is not None:
        o[:, 4 * n + 1 + 2 * l:] = values
    o[:, :n] = x
    o[:, n] = k / K
    o[:, n + 1:2 * n + 1] = gaps[k]
    o[:, 2 * n + 1:3 * n + 1] = gaps[0]
    if k >= 1:
        o[:, 3 * n + 1:4 * n + 1] = gaps[1]
    rows = np.arange(B)
    has = chosen >= 0
    o[rows[has], 4 * n + 1 + chosen[has]] = 1.0
    o[rows, 4 * n + 1 + l + eq_target] = 1.0
    return o


def with_target(obs: np.ndarray, target: np.ndarray, n: int, l: int) -> np.ndarray:
    """The corrector's view of observations (B, d): the chosen-target one-hot set to ``target`` (B,), and the
    value features of ``ppo_hybrid_value`` (:mod:`agents.hybrid_value`, the columns after the 4 n + 1 + 2 l
    of the hybrid observation) zeroed: they serve the target choice, and the corrector of both recipes sees
    the same inputs."""
    out = np.array(obs, dtype=np.float32, copy=True)
    out[:, 4 * n + 1 + 2 * l:] = 0.0
    out[:, 4 * n + 1:4 * n + 1 + l] = 0.0
    out[np.arange(out.shape[0]), 4 * n + 1 + target] = 1.0
    return out


class HybridTargetResidual(gym.Wrapper):
    """Target choice + held residual correction over the deviation env (module docstring).

    Args:
        env: an unwrapped :class:`envs.deviation.CollectiveChoiceDeviationEnv` (uniform game).
        scale: ρ_2, the correction bound at N = 2 in the env's action units; ρ_N = scale / √(N − 1).
        hold: env steps per correction (≥ 1).
        decision_step: k_d ∈ {0, 1}: the step at which the target is chosen.
        stay_bias: β ≥ 0, the score bonus of the equilibrium target.
        plan: one decision per episode: the action at k_d holds the target scores and the corrections of
            every block (``Box(l + m B)``, B = ⌈(K − k_d)/hold⌉), played open loop to the horizon (the
            env is deterministic given X0, so an open-loop plan chosen once x̄_1 is seen loses nothing).
        value_features: append the 2 l model-based value features of :mod:`agents.hybrid_value`
            (computed at k = 1 from x_0, x_1, x̄_0, x̄_1 only; needs ``decision_step`` = 1).
    """

    def __init__(self, env: gym.Env, *, scale: float = 0.1, hold: int = 10, decision_step: int = 1,
                 stay_bias: float = STAY_BIAS, plan: bool = False,
                 value_features: bool = False):
        super().__init__(env)
        from envs.deviation import CollectiveChoiceDeviationEnv

        base = env.unwrapped
        if env is not base or not isinstance(base, CollectiveChoiceDeviationEnv):
            raise TypeError(f"env must be an unwrapped CollectiveChoiceDeviationEnv, got {type(env).__name__}")
        from equilibrium import NonuniformGame

        if isinstance(base.game, NonuniformGame):  # an input check: the one-step ceiling is uniform-only
            raise TypeError("HybridTargetResidual supports uniform games only (got a NonuniformGame)")
        if not (isinstance(scale, int | float) and np.isfinite(scale) and scale > 0):
            raise ValueError(f"scale must be a positive number, got {scale!r}")
        if isinstance(hold, bool) or not isinstance(hold, int | np.integer) or hold < 1:
            raise ValueError(f"hold must be a positive integer, got {hold!r}")
        if decision_step not in (0, 1):
            raise ValueError(f"decision_step must be 0 or 1, got {decision_step!r}")
        if not (isinstance(stay_bias, int | float) and stay_bias >= 0):
            raise ValueError(f"stay_bias must be >= 0, got {stay_bias!r}")
        if value_features and decision_step != 1:
            raise ValueError(f"value_features needs decision_step=1 (x̄_1 observed), got {decision_step!r}")
        game = base.game
        self.value_features = bool(value_features)
        self._values = None
        self.n, self.m, self.l, self.K = game.n, game.m, game.l, game.steps
        N = base.n_agents
        self.rho = float(scale) / np.sqrt(N - 1)
        self.hold = int(hold)
        self.decision_step = int(decision_step)
        self.stay_bias = float(stay_bias)
        self._s = float(np.sqrt(N - 1))
        self.plan = bool(plan)
        self.blocks = -(-(self.K - self.decision_step) // self.hold)
        width = self.l + self.m * (self.blocks if self.plan else 1)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(width,), dtype=np.float32)
        size = observation_size(self.n, self.l, value_features=self.value_features)
        low, high = np.full(size, -np.inf, dtype=np.float32), np.full(size, np.inf, dtype=np.float32)
        low[self.n], high[self.n] = 0.0, 1.0
        low[4 * self.n + 1:4 * self.n + 1 + 2 * self.l] = 0.0
        high[4 * self.n + 1:4 * self.n + 1 + 2 * self.l] = 1.0
        self.observation_space = gym.spaces.Box(low, high, dtype=np.float32)
        self._target: int | None = None
        self._done = True

    # ------------------------------------------------------------------ episode quantities
    def _start(self, info: dict):
        base = self.env.unwrapped
        X, U = base.trajectories
        d, N = base.deviator, base.n_agents
        self._others = (X.sum(axis=1) - X[:, d]) / (N - 1)              # z_k (K+1, n)
        xhat = base.equilibrium.mean_path
        self._gap = self._s * (self._others - xhat)                      # s (z_k − x̂_k)
        K = self.K
        social, control = base.core.stage_cost(X[:K, d], U[:, d], X[:K].mean(axis=1))
        self._eq_cost = social + control                                 # ℓ^eq_k (K,)
        self._eq_cost[K - 1] += float(base.core.terminal_cost(X[K, d][None])[0])
        self._eq_target = int(info["equilibrium_target"])

    def _obs(self) -> np.ndarray:
        base = self.env.unwrapped
        chosen = np.array([-1 if self._target is None else self._target])
        return hybrid_observations(base.state[None], base.k, self.K, self._gap[:, None], chosen,
                                   np.array([self._eq_target]), self.l, self._values)[0]

    def _play(self, u_scaled: np.ndarray):
        """One env step with the scaled action; returns (relative reward, terminated, info)."""
        base = self.env.unwrapped
        k = base.k
        _, r, terminated, truncated, info = self.env.step(u_scaled)
        return float(r) + float(self._eq_cost[k]), terminated or truncated, info

    # ------------------------------------------------------------------ gym API
    def reset(self, **kwargs):
        _, info = self.env.reset(**kwargs)
        self._start(info)
        self._target = None
        base = self.env.unwrapped
        self._pre_reward = 0.0
        while base.k < self.decision_step:  # equilibrium law before the decision
            r, _, _ = self._play(base.equilibrium_action())
            self._pre_reward += r
        if self.value_features:  # causal: own x_0, x_1 and the others' means z_0, z_1 only
            from .hybrid_value import value_costs, value_features

            N, eqt = base.n_agents, np.array([self._eq_target])
            X = base.trajectories[0]
            xbar = (N - 1) / N * self._others[:2] + X[:2, base.deviator] / N
            costs = value_costs(base.game, base.equilibrium, n_agents=N, x0=X[0, base.deviator], x1=base.state,
                                xbar0=xbar[0], xbar1=xbar[1], eq_target=eqt)
            self._values = value_features(costs, eqt)
        self._done = False
        return self._obs(), info

    def step(self, action):
        if self._done:
            raise RuntimeError("step() called without an episode in progress; call reset()")
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != self.action_space.shape or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be a finite array of shape {self.action_space.shape}, got {action!r}")
        a = np.clip(a, -1.0, 1.0)
        base = self.env.unwrapped
        total = 0.0
        if self._target is None:
            self._target = int(choose_targets(a[None, :self.l], np.array([self._eq_target]), self.stay_bias)[0])
            total += self._pre_reward
        corrections = self.rho * a[self.l:].reshape(-1, self.m)
        info: dict = {}
        terminated = False
        for correction in corrections:  # one block (plan: every block, to the horizon)
            for _ in range(self.hold):
                r, terminated, info = self._play(base.equilibrium_action(target=self._target) + correction)
                total += r
                if terminated:
                    break
        if terminated:
            self._done = True
            info = dict(info)
            info["option"] = self._target
        return self._obs(), total, terminated, False, info
