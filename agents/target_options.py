"""Target options: the deviator chooses which target to head for, the equilibrium's law steers there.

The deviation game's exact gain at small N comes mostly from *switching targets*: at N = 2 on the
paper's binary set-up the exact best response heads for another target than its basin's in about one
episode in six, and those episodes carry nearly all of ε (``docs/rl_table.md``). A learner that
outputs the control at every step (or a small correction of it) has to discover a switch by a long,
consistent run of exploratory actions, which Gaussian exploration almost never produces.

:class:`TargetOptions` makes the choice itself the action, with temporal abstraction in the sense of
options (Sutton, Precup & Singh 1999): at k = 0 the learner picks j ∈ {0, …, l − 1} from the first
observation, and the option "head for p_j" then runs to the horizon with the equilibrium's optimal
tracking law towards p_j,

    u_k = −K_k x_k − k_k^j    (eq. (8) eq:ctr; eq. (31) eq:ctrinit with the deviator's type in a NonuniformGame),

the control an agent heading to p_j applies against the anticipated mean x̂. The wrapped episode is
one decision long; its reward is the whole episode's return, −J_d, summed from the deviation env's
own step rewards (the single source of the cost), and its final info is the deviation env's (paired
costs and, with the oracle on, the exact best response). Choosing the equilibrium target c every
time reproduces the equilibrium exactly, so the learner starts from gain 0 as in the residual form.

What the option learner can reach: the *switching ceiling* E[J_eq − min(J_eq, min_j J^j)], J^j the
cost of following option j for the whole episode (:func:`switching_ceiling`); what it cannot reach is
the part of ε that comes from steering differently from the equilibrium law once the target is
chosen (tracking the realized x̄ instead of x̂). This is a learning problem over the first observation
only (a contextual bandit whose contexts are the observation at k = 0, e.g. (x_0, x̄_0, e_c) for the
"target" mode), which PPO solves with one decision per K env steps.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

__all__ = ["TargetOptions", "option_costs", "switching_ceiling"]


class TargetOptions(gym.Wrapper):
    """One-decision episodes over the deviation env: action j = the target to head for (module docstring).

    Args:
        env: a ``collective_choice/Deviation-v0`` env (:class:`envs.deviation.CollectiveChoiceDeviationEnv`),
            unwrapped or wrapped only by observation-preserving wrappers; its actions must be the env's own
            scaled controls (no :class:`~agents.deviators.ResidualAction` below this wrapper).

    Action space ``Discrete(l)``; observation space the env's (the observation at k = 0). ``step(j)``
    plays the option to the end of the episode and returns (the env's final observation, Σ_k r_k,
    terminated=True, truncated=False, the env's final info plus ``option`` = j and ``env_steps`` = K).
    """

    def __init__(self, env: gym.Env):
        super().__init__(env)
        from envs.deviation import CollectiveChoiceDeviationEnv

        base = env.unwrapped
        if not isinstance(base, CollectiveChoiceDeviationEnv):
            raise TypeError(f"env must wrap a CollectiveChoiceDeviationEnv, got {type(base).__name__}")
        inner = env
        while isinstance(inner, gym.Wrapper):
            if isinstance(inner, gym.ActionWrapper) or inner.action_space != base.action_space:
                raise ValueError("env must take the deviation env's own actions (no action wrapper below "
                                 f"TargetOptions), got {type(inner).__name__}")
            inner = inner.env
        self.n_targets = base.game.l
        self.action_space = gym.spaces.Discrete(self.n_targets)
        self._done = True

    def reset(self, **kwargs):
        out = self.env.reset(**kwargs)
        self._done = False
        return out

    def step(self, action):
        if self._done:
            raise RuntimeError("step() called without an episode in progress; call reset()")
        a = np.asarray(action)
        if a.size != 1 or not np.issubdtype(a.dtype, np.integer) or not 0 <= int(a.reshape(-1)[0]) < self.n_targets:
            raise ValueError(f"action must be one target index in [0, {self.n_targets}), got {action!r}")
        j = int(a.reshape(-1)[0])
        base = self.env.unwrapped
        total, steps = 0.0, 0
        while True:
            obs, reward, terminated, truncated, info = self.env.step(base.equilibrium_action(target=j))
            total += float(reward)
            steps += 1
            if terminated or truncated:
                break
        self._done = True
        info = dict(info)
        info.update(option=j, env_steps=steps)
        return obs, total, True, False, info


def option_costs(env: gym.Env, n_episodes: int, seed: int) -> dict[str, np.ndarray]:
    """Paired costs of every option on ``n_episodes`` episodes seeded seed, seed + 1, …

    ``env``: a deviation env (its oracle on). Returns ``option`` (E, l): J_d of following option j from
    k = 0; ``equilibrium``, ``best_response`` (E,): the equilibrium's and the exact best response's
    costs of the same episodes. Each option is played by replaying the episode with the same seed.
    """
    opts = TargetOptions(env)
    E, l = int(n_episodes), opts.n_targets
    J = np.empty((E, l))
    eq = np.empty(E)
    br = np.empty(E)
    for e in range(E):  # loop over episodes and options (each one K-step episode)
        for j in range(l):
            opts.reset(seed=seed + e)
            _, _, _, _, info = opts.step(j)
            J[e, j] = info["deviator_cost"]
        eq[e] = info["equilibrium_cost"]
        br[e] = info["best_response_cost"]
    return {"option": J, "equilibrium": eq, "best_response": br}


def switching_ceiling(env: gym.Env, n_episodes: int, seed: int) -> dict[str, float]:
    """The best an option learner can do on these episodes: always pick the cheapest option.

    Returns ``gain`` = mean_e (J_eq − min_j J^j) (≥ 0: the equilibrium target is one of the options),
    ``exact_gain`` = mean_e ε_d, ``share`` = gain / exact_gain and ``switch_rate``, the fraction of
    episodes whose cheapest option is not the equilibrium one by more than 10⁻⁹ J_eq.
    """
    c = option_costs(env, n_episodes, seed)
    best = c["option"].min(axis=1)
    gain = float(np.mean(c["equilibrium"] - best))
    exact = float(np.mean(c["equilibrium"] - c["best_response"]))
    return {"gain": gain, "exact_gain": exact, "share": gain / exact if exact > 0 else float("nan"),
            "switch_rate": float(np.mean(best < c["equilibrium"] * (1 - 1e-9)))}
