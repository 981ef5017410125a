"""Adapters from agents' policies (stable-baselines3 / torch, :class:`~agents.policies.Policy`) to the
numpy population policy U = f(k, X, xbar) that :mod:`equilibrium.oracle.policy` scores exactly.

* :class:`SB3PopulationPolicy` — a shared SB3 model (parameter sharing, or an RL best response of
  fictitious play) applied to every row: the observation of row i is built from (k, x_i, x̄_k) and
  its type one-hot with the env's :class:`~agents.policies.ObservationLayout` (the same vector the
  env would emit), normalized with the frozen ``VecNormalize`` statistics, passed through the
  deterministic policy; the control is

      u_i = b ⊙ clip(base_i / b + ρ ⊙ clip(a_i, −1, 1), −1, 1)

  with b the physical action scale, and either no base (base = 0, ρ = 1: u = b clip(a)) or a
  residual on a base population policy (the learner's correction around it).
* :func:`policy_of` — an :class:`~agents.policies.Policy` (it ignores x̄): f(k, X, xbar) =
  ``policy.control(k, X)`` clipped to its box, with ``reset()`` at k = 0 (a new episode).
* :class:`ClosedLoopTracking` — stateless u = −K_k x − k_k^{j*(k, x)} with the target re-chosen at
  every step by least cost-to-go of a :class:`~agents.policies.TrackingPolicy` (the q = 0 LQR
  of :class:`~agents.policies.NoSocialPolicy`, or an equilibrium's); on the policy's own path it
  equals the start-choice law (dynamic programming, see :mod:`agents.policies`). Row-wise, so it is
  a valid base for a single deviator and for the whole population at once.
* :class:`PolicyOthers` — ``rollout(X0)`` for the ``others=`` argument of the deviation env.

Everything here is row-wise: row i's control depends on (k, x_i, x̄_k) and its type only. A
population policy of a nonuniform game is bound to the (N,) types of its rows (``agent_types``);
``with_types(agent_types)`` returns the same law for other rows (another population, one deviator,
the E N rows of a vector env), sharing the models: :func:`with_types` applies it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from equilibrium.oracle.policy import policy_rollout

from . import _sb3
from .forms import closed_loop_control
from .policies import ObservationLayout, Policy, TrackingPolicy

__all__ = ["ClosedLoopTracking", "PolicyOthers", "SB3PopulationPolicy", "exploitability_callback", "observations",
           "policy_of", "with_types"]


def with_types(f: Callable, agent_types) -> Callable:
    """The population policy ``f`` bound to rows of types ``agent_types`` (N,): ``f.with_types(agent_types)``
    (None: ``f`` itself). A callable without ``with_types`` cannot be re-typed: TypeError."""
    if agent_types is None:
        return f
    own = getattr(f, "agent_types", None)
    if own is not None and np.array_equal(own, agent_types):  # already bound to them
        return f
    bind = getattr(f, "with_types", None)
    if not callable(bind):
        raise TypeError(f"the population policy {type(f).__name__} has no with_types(agent_types): it cannot be "
                        "evaluated for rows of given types (nonuniform games)")
    return bind(np.asarray(agent_types))


def observations(layout: ObservationLayout, k: int, X: np.ndarray, xbar: np.ndarray, agent_types=None,
                 dtype=np.float32) -> np.ndarray:
    """(N, d) the observation of every row at step k: own state, τ = k/K, x̄_k (if the layout has
    it) and the type one-hot (if it has one; ``agent_types`` (N,))."""
    obs = layout.encode(k, X, dtype=np.float64, agent_types=agent_types)
    if layout.mean_start is not None:
        obs[:, layout.mean_start:layout.mean_start + layout.n] = np.asarray(xbar, dtype=np.float64)
    return obs.astype(dtype, copy=False)


class SB3PopulationPolicy:
    """A deterministic SB3 policy applied to every agent as f(k, X, xbar) (module docstring).

    Args:
        model: an SB3 model (``predict``).
        vecnorm: frozen ``VecNormalize`` (or None).
        layout: the observation layout of the env the model was trained on.
        action_scale: b, scalar or (m,).
        agent_types: (N,) types written into the one-hot (nonuniform games), or None.
        base: optional population policy f_base(k, X, xbar) (physical units) the model corrects; with
            ``agent_types`` it is bound to them (:func:`with_types`: a base without ``with_types`` is
            taken to be typed already).
        residual_scale: ρ, scalar or (m,) (with ``base``).
    """

    def __init__(self, model, vecnorm, layout: ObservationLayout, action_scale, *, agent_types=None,
                 base: Callable | None = None, residual_scale=1.0):
        self.model, self.vecnorm, self.layout = model, vecnorm, layout
        self.bound = np.asarray(action_scale, dtype=np.float64)
        self.rho = np.asarray(residual_scale, dtype=np.float64)
        if np.any(self.bound <= 0) or np.any(self.rho <= 0):
            raise ValueError(f"action_scale and residual_scale must be > 0, got {action_scale!r}, {residual_scale!r}")
        self.agent_types = None if agent_types is None else np.asarray(agent_types, dtype=np.int64)
        if base is not None and self.agent_types is not None and callable(getattr(base, "with_types", None)):
            base = with_types(base, self.agent_types)
        self.base = base

    def with_types(self, agent_types) -> SB3PopulationPolicy:
        """The same model (and base) for rows of types ``agent_types`` (N,)."""
        return SB3PopulationPolicy(self.model, self.vecnorm, self.layout, self.bound, agent_types=agent_types,
                                   base=self.base, residual_scale=self.rho)

    def action(self, k: int, X: np.ndarray, xbar: np.ndarray) -> np.ndarray:
        """(N, m) the model's deterministic action a ∈ [−1, 1]^m of every row."""
        obs = observations(self.layout, k, X, xbar, self.agent_types)
        if self.vecnorm is not None:
            obs = _sb3.normalize_obs(self.vecnorm, obs)
        a, _ = self.model.predict(obs, deterministic=True)
        return np.clip(np.asarray(a, dtype=np.float64).reshape(X.shape[0], -1), -1.0, 1.0)

    def __call__(self, k: int, X: np.ndarray, xbar: np.ndarray) -> np.ndarray:
        a = self.action(k, X, xbar)
        if self.base is None:
            return self.bound * a
        B = np.asarray(self.base(k, X, xbar), dtype=np.float64)
        return self.bound * np.clip(B / self.bound + self.rho * a, -1.0, 1.0)


def policy_of(policy: Policy) -> Callable:
    """f(k, X, xbar) = ``policy.control(k, X)`` (clipped to its box), reset at k = 0; ignores x̄."""
    if not isinstance(policy, Policy):
        raise TypeError(f"policy must be an agents.Policy, got {type(policy).__name__}")

    def f(k, X, xbar):
        if k == 0:
            policy.reset()
        return policy._clip(policy.control(k, X))
    return f


class ClosedLoopTracking:
    """Stateless u = −K_{j*,k}^θ x − f_{j*,k}^θ, j* = argmin_j V_{j,k}^θ(x), of a :class:`TrackingPolicy`
    (rows of type ``agent_types``, or the policy's own types)."""

    def __init__(self, policy: TrackingPolicy, *, agent_types=None):
        if not isinstance(policy, TrackingPolicy):
            raise TypeError(f"policy must be a TrackingPolicy, got {type(policy).__name__}")
        self.policy = policy
        self.agent_types = agent_types

    def with_types(self, agent_types) -> ClosedLoopTracking:
        """The same law for rows of types ``agent_types`` (N,) (shares the tracking policy)."""
        return ClosedLoopTracking(self.policy, agent_types=agent_types)

    def __call__(self, k: int, X: np.ndarray, xbar: np.ndarray) -> np.ndarray:
        return closed_loop_control(self.policy, k, X, agent_types=self.agent_types)


class PolicyOthers:
    """``rollout(X0, *, agent_types=None)`` of a population policy f in ``game`` (the deviation env's
    ``others=``, the signature of :meth:`Equilibrium.rollout`)."""

    def __init__(self, f: Callable, game):
        if not callable(f):
            raise TypeError(f"f must be a callable f(k, X, xbar) -> U, got {type(f).__name__}")
        self.f, self.game = f, game

    def rollout(self, X0, *, agent_types=None):
        return policy_rollout(self.game, self.f, X0, agent_types=agent_types)


def exploitability_callback(game, X0, policy_from_model, every: int, *, agent_types=None, observes_mean=None):
    """An SB3 callback recording the exact (or first-order) ε of the current shared policy on X0
    every ``every`` training steps: ``callback.curve`` lists dicts (``train_steps``, ``mean_eps``,
    ``max_eps``, ``social_cost``, ``wall_time``); ``policy_from_model(model, venv)`` → f(k, X, xbar).
    The evaluation time is excluded from ``wall_time``."""
    import time

    from stable_baselines3.common.callbacks import BaseCallback

    from equilibrium.oracle.policy import policy_best_responses

    every = int(every)
    if every < 1:
        raise ValueError(f"every must be a positive integer, got {every!r}")
    kw = {} if agent_types is None else {"agent_types": agent_types}

    class ExploitabilityCallback(BaseCallback):
        def __init__(self):
            super().__init__()
            self.curve: list[dict] = []
            self._next = 0
            self._t0 = None
            self._spent = 0.0

        def _evaluate(self):
            t = time.perf_counter()
            f = policy_from_model(self.model, self.training_env)
            r = policy_best_responses(game, f, X0, observes_mean=observes_mean, lower_bound=False, **kw)
            self._spent += time.perf_counter() - t
            self.curve.append({"train_steps": int(self.num_timesteps), "mean_eps": r.mean_eps, "max_eps": r.max_eps,
                               "social_cost": r.mean_cost,
                               "wall_time": time.perf_counter() - self._t0 - self._spent})

        def _on_training_start(self) -> None:
            self._t0 = time.perf_counter()

        def _on_step(self) -> bool:
            if self.num_timesteps >= self._next:
                self._evaluate()
                self._next = self.num_timesteps + every
            return True

        def _on_training_end(self) -> None:
            self._evaluate()

    return ExploitabilityCallback()
