"""The hybrid plan deviator on the natively vectorized deviation env: B one-decision episodes per batch.

:class:`HybridPlanVecEnv` is a stable-baselines3 ``VecEnv`` whose B sub-environments are the B episode slots
of one :class:`envs.deviation_vector.DeviationVectorEnv`. It is the plan form of
:class:`agents.hybrid.HybridTargetResidual` (``plan=True``; same observation, action, decision rule and
costs): the B episodes start together, play their equilibrium laws for k < k_d, and each ``step`` takes
the B decisions (target scores and held corrections), plays the B episodes to the horizon in lockstep
(K − k_d vectorized env steps, each O(B (n + m)) array arithmetic through the vector env's simulator, the
single source of the reward formula), returns the B gains J_eq − J_dev (the env's own costs) as rewards,
``done`` = True, and starts the next B episodes. One decision costs ≈ 1/B of a single-env episode.

Episode slot b is seeded like sub-env b of a ``SyncVectorEnv`` (seed + b at the first reset, then its
generator continues), so the episodes differ from the evaluation's (single env, seeds ``eval_seed + e``).
The policy trained here is evaluated on the single env wrapper (same observations: tested).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv

from .hybrid import choose_targets, hybrid_observations, observation_size, with_target

__all__ = ["HybridPlanVecEnv"]


class HybridPlanVecEnv(VecEnv):
    """B hybrid-plan episodes per batch over a vectorized deviation env (module docstring).

    Args:
        task: a :class:`~agents.deviators.DeviationTask` with ``hybrid=True`` and ``hybrid_plan=True``.
        num_envs: B.
        seed: seed of the first batch (slot b: seed + b), or None.
        mode: "joint" (the wrapper's whole action: scores and corrections), "choose" (the action is the l
            target scores, the corrections are 0: the target-choice stage) or "correct" (the action is the
            m B corrections; the target is ``chooser(obs)`` (B,) and the observation carries its one-hot, the
            value features zeroed: :func:`~agents.hybrid.with_target`).
        chooser: with "correct", a function (B, d) raw observations → (B,) targets.

    With ``mode="correct"`` and a ``hybrid_value`` task (``ppo_hybrid_value``, whose chooser switches
    target in some episodes), the reward is the gain over the chosen target's *uncorrected* law,
    J(j, a = 0) − J(j, a), from a second vector env playing the same episodes (same seeds) with zero
    corrections: a per-episode baseline that does not depend on the corrections (the chooser is frozen),
    so the optimal corrections are unchanged, while the switch's own gain (independent of the corrections
    and 10–10³ times larger than theirs) no longer enters the corrector's policy-gradient estimate as noise.
    """

    MODES = ("joint", "choose", "correct")

    def __init__(self, task, num_envs: int, seed: int | None = None, *, mode: str = "joint", chooser=None):
        from envs.deviation_vector import DeviationVectorEnv

        if not (task.hybrid and task.hybrid_plan):
            raise ValueError("HybridPlanVecEnv needs a task with hybrid=True and hybrid_plan=True")
        single = task.make_env(oracle=False)  # the single-env wrapper: spaces, ρ_N, blocks (one source)
        self._wrapper = single
        venv = DeviationVectorEnv(int(num_envs), task.n_agents, **task.env_kwargs(oracle=False),
                                  autoreset_mode=AutoresetMode.DISABLED)
        self.venv = venv
        game = venv.game
        self.n, self.m, self.l, self.K = game.n, game.m, game.l, game.steps
        self.N = venv.n_agents
        self.rho, self.hold, self.blocks = single.rho, single.hold, single.blocks
        self.decision_step, self.stay_bias = single.decision_step, single.stay_bias
        self.value_features = single.value_features
        assert single.observation_space.shape == (observation_size(self.n, self.l,
                                                                    value_features=self.value_features),)
        if mode not in self.MODES:
            raise ValueError(f"mode must be one of {self.MODES}, got {mode!r}")
        if (mode == "correct") != (chooser is not None):
            raise ValueError("chooser is required with mode='correct' and only then")
        self.mode, self.chooser = mode, chooser
        self._ref = None
        if mode == "correct" and self.value_features:  # the corrector's baseline episodes (class docstring)
            self._ref = DeviationVectorEnv(int(num_envs), task.n_agents, **task.env_kwargs(oracle=False),
                                           autoreset_mode=AutoresetMode.DISABLED)
        width = {"joint": self.l + self.m * self.blocks, "choose": self.l, "correct": self.m * self.blocks}[mode]
        space = gym.spaces.Box(-1.0, 1.0, shape=(width,), dtype=np.float32)
        super().__init__(int(num_envs), single.observation_space, space)
        self._seed_next = seed
        self._actions = None
        self._start_info = None

    # ------------------------------------------------------------------ batches
    def _new_batch(self) -> np.ndarray:
        v = self.venv
        _, info = v.reset(seed=self._seed_next)
        if self._ref is not None:  # the same episodes (same seeds, generators advancing alike)
            self._ref.reset(seed=self._seed_next)
            if not np.array_equal(self._ref.episode_initial_states, v.episode_initial_states):
                raise RuntimeError("the corrector's baseline episodes diverged from the training episodes")
        self._seed_next = None  # later batches: each slot's generator continues
        while v.k < self.decision_step:  # equilibrium laws before the decision
            v.step(v.equilibrium_action())
            if self._ref is not None:
                self._ref.step(self._ref.equilibrium_action())
        self._eq_target = np.asarray(info["equilibrium_target"], dtype=np.int64)
        xhat = v.equilibrium.mean_path
        self._gaps = np.sqrt(self.N - 1) * (v.others_sum / (self.N - 1) - xhat[:, None, :])
        self._values = None
        if self.value_features:  # causal: own x_0, x_1 and the means x̄_0, x̄_1 only (agents.hybrid_value)
            from .hybrid_value import value_costs, value_features

            B = self.num_envs
            x0 = v.episode_initial_states[np.arange(B), v.deviator]
            x1 = v.state
            S = v.others_sum
            costs = value_costs(v.game, v.equilibrium, n_agents=self.N, x0=x0, x1=x1, xbar0=(S[0] + x0) / self.N,
                                xbar1=(S[1] + x1) / self.N, eq_target=self._eq_target)
            self._values = value_features(costs, self._eq_target)
        obs = self._obs(np.full(self.num_envs, -1))
        if self.mode == "correct":  # the target is chosen first; the corrector sees it
            self._chosen = np.asarray(self.chooser(obs), dtype=np.int64)
            obs = with_target(self._obs(self._chosen), self._chosen, self.n, self.l)
        return obs

    def _obs(self, chosen: np.ndarray) -> np.ndarray:
        v = self.venv
        return hybrid_observations(v.state, v.k, self.K, self._gaps, chosen, self._eq_target, self.l, self._values)

    def reset(self):
        return self._new_batch()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float64)

    def step_wait(self):
        B, l, v = self.num_envs, self.l, self.venv
        a = np.clip(self._actions.reshape(B, -1), -1.0, 1.0)
        if self.mode == "correct":
            target = self._chosen
        else:
            target = choose_targets(a[:, :l], self._eq_target, self.stay_bias)
        if self.mode == "choose":
            corr = np.zeros((B, self.blocks, self.m))
        else:
            corr = self.rho * a[:, -self.m * self.blocks:].reshape(B, self.blocks, self.m)
        info = None
        while v.k < self.K:
            b = (v.k - self.decision_step) // self.hold
            _, _, _, _, info = v.step(v.equilibrium_action(target=target) + corr[:, b])
        gain = np.asarray(info["gain"], dtype=np.float64)
        if self._ref is not None:  # reward relative to the chosen target's uncorrected law
            r = self._ref
            while r.k < self.K:
                _, _, _, _, rinfo = r.step(r.equilibrium_action(target=target))
            gain = gain - np.asarray(rinfo["gain"], dtype=np.float64)
        final_obs = self._obs(target)
        if self.mode == "correct":
            final_obs = with_target(final_obs, target, self.n, self.l)
        infos = [{"terminal_observation": final_obs[b], "episode": {"r": float(gain[b]), "l": 1, "t": 0.0},
                  "option": int(target[b])} for b in range(B)]
        obs = self._new_batch()
        return obs, gain.astype(np.float32), np.ones(B, dtype=bool), infos

    # ------------------------------------------------------------------ VecEnv plumbing
    def close(self) -> None:
        self.venv.close()
        if self._ref is not None:
            self._ref.close()

    def _indices(self, indices):
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else indices

    def get_attr(self, attr_name, indices=None):
        target = self._wrapper.unwrapped if attr_name == "unwrapped" else self._wrapper
        return [getattr(target, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name, value, indices=None) -> None:
        raise AttributeError("HybridPlanVecEnv does not support set_attr")

    def env_method(self, method_name, *method_args, indices=None, **method_kwargs):
        return [getattr(self._wrapper, method_name)(*method_args, **method_kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False for _ in self._indices(indices)]

    def seed(self, seed=None):
        self._seed_next = seed
        return [None if seed is None else seed + b for b in range(self.num_envs)]
