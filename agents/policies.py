"""Population policies: one interface for the PettingZoo env, the deviation env and the ε oracle.

A :class:`Policy` controls a *batch* of agents at once. Its core is :meth:`Policy.control`,

    U = policy.control(k, X)          k: step (int, or (N,) ints), X: (N, n) states → U: (N, m),

one array operation for the whole batch (no Python loop over agents). Everything else is an
adapter around it:

* ``policy(observations)`` — a PettingZoo ``ParallelEnv`` dict ``{agent: obs}`` → ``{agent: action}``:
  the observations are stacked in the dict's order, decoded to (k, X) by an
  :class:`ObservationLayout`, passed through :meth:`control` and split back;
* ``policy.predict(obs)`` — stable-baselines3's signature (``(action, state)``), for one
  observation (d,) or a batch (N, d), e.g. the single-agent deviation env;
* ``policy.rollout(game, X0)`` → ``X (K+1, N, n), U (K, N, m)``: every agent plays the policy in
  the exact discrete game (``Game.step``), so the ε oracle can score the joint behaviour of any
  policy (:func:`equilibrium.exploitability` in trajectories mode).

Policies that fix a target at the start (:class:`MFGPolicy`, :class:`NoSocialPolicy`) remember
each row's choice when they see it at step k = 0 (an episode start) and keep it until the next
k = 0 of that row. A row met first at k > 0 (a policy created mid-episode) gets the target that
minimizes its cost-to-go V_k^j(x) = ½xᵀΓ_k x + β_k^jᵀx + δ_k^j at (k, x); by dynamic programming
this is the start choice on the equilibrium path (if j was optimal at step 0, following its
optimal control keeps V_k^j(x_k) ≤ V_k^i(x_k) for every i), so the fallback only matters off-path.

Rows are agents of one population in the PettingZoo dict and in :meth:`rollout`; in a
stable-baselines3 VecEnv batch they are independent environments (each row has its own k and its
own memory), which every policy here supports except :class:`MajorityPolicy`, whose rule needs the
whole population in one batch.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from equilibrium import Game

__all__ = [
    "LinearFeedbackPolicy",
    "MFGPolicy",
    "MajorityPolicy",
    "NoSocialPolicy",
    "ObservationLayout",
    "Policy",
    "RandomPolicy",
    "no_social_game",
    "rollout_env",
]


# ---------------------------------------------------------------------------------------------
# Observations
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ObservationLayout:
    """Where the agent's own state and the normalized time sit in an observation vector.

    Every observation mode of ``collective_choice_v0`` and of the deviation env starts with the
    agent's own state x (n entries); the normalized time t = k / K sits at ``time_index``; a
    mode with the realized mean x̄_k has it at ``mean_slice``. Decoding recovers the integer
    step exactly, k = rint(t K), also from float32 observations (K < 2^24).

    Attributes:
        n: state dimension.
        steps: K, the number of control steps of the game.
        state_start: index of x_1 (x occupies ``state_start : state_start + n``).
        time_index: index of t = k / K.
        mean_start: index of x̄_1, or None if the mode has no realized mean.
        size: total length d of the observation vector.
    """

    n: int
    steps: int
    state_start: int = 0
    time_index: int | None = None
    mean_start: int | None = None
    size: int | None = None

    def __post_init__(self):
        for name in ("n", "steps"):
            v = getattr(self, name)
            if not isinstance(v, int | np.integer) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if self.time_index is None:
            object.__setattr__(self, "time_index", self.state_start + self.n)
        if self.size is None:
            ends = [self.state_start + self.n, self.time_index + 1]
            if self.mean_start is not None:
                ends.append(self.mean_start + self.n)
            object.__setattr__(self, "size", max(ends))

    @classmethod
    def for_game(cls, game: Game) -> ObservationLayout:
        """The minimal layout [x (n), t] of a game."""
        return cls(n=game.n, steps=game.steps)

    @classmethod
    def for_mode(cls, mode: str, n: int, l: int, steps: int) -> ObservationLayout:
        """The layout of an observation mode of ``collective_choice_v0`` (and the deviation env).

        ``local`` (x, τ); ``mean`` (x, τ, x̄); ``paper`` (x, τ, z, λ); ``full`` (x, τ, x̄, z, λ, x̂).
        """
        sizes = {"local": n + 1, "mean": 2 * n + 1, "paper": 2 * n + l + 1, "full": 4 * n + l + 1}
        if mode not in sizes:
            raise ValueError(f"mode must be one of {sorted(sizes)}, got {mode!r}")
        mean_start = n + 1 if mode in ("mean", "full") else None
        return cls(n=n, steps=steps, state_start=0, time_index=n, mean_start=mean_start, size=sizes[mode])

    @classmethod
    def from_env(cls, env) -> ObservationLayout:
        """The layout of an env that has ``game`` and ``observation_mode`` attributes (unwrapped)."""
        base = getattr(env, "unwrapped", env)
        game = base.game
        return cls.for_mode(base.observation_mode, game.n, game.l, game.steps)

    def decode(self, obs) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """``obs`` (N, d) → k (N,) ints in 0…K, X (N, n) float64, x̄ (N, n) or None."""
        obs = np.asarray(obs)
        if obs.ndim != 2 or obs.shape[1] != self.size:
            raise ValueError(f"observations must have shape (N, {self.size}), got {obs.shape}")
        X = np.asarray(obs[:, self.state_start:self.state_start + self.n], dtype=np.float64)
        t = np.asarray(obs[:, self.time_index], dtype=np.float64)
        k = np.rint(t * self.steps).astype(np.int64)
        mean = None
        if self.mean_start is not None:
            mean = np.asarray(obs[:, self.mean_start:self.mean_start + self.n], dtype=np.float64)
        return k, X, mean

    def encode(self, k: int, X: np.ndarray, dtype=np.float64) -> np.ndarray:
        """Minimal observations [x, t] (plus x̄_k if the layout has it) for a batch X (N, n)."""
        X = np.asarray(X, dtype=np.float64)
        obs = np.zeros((X.shape[0], self.size), dtype=dtype)
        obs[:, self.state_start:self.state_start + self.n] = X
        obs[:, self.time_index] = k / self.steps
        if self.mean_start is not None:
            obs[:, self.mean_start:self.mean_start + self.n] = X.mean(axis=0)
        return obs


# ---------------------------------------------------------------------------------------------
# The interface
# ---------------------------------------------------------------------------------------------
class Policy(ABC):
    """A policy for a batch of agents of ``game`` (see the module docstring).

    Subclasses implement :meth:`control`; :meth:`reset` forgets per-episode memory.

    Attributes:
        game: the :class:`~equilibrium.Game` whose steps, dimensions and dynamics it plays.
        layout: how observations are decoded (default: [x, t] of ``game``).
        action_low, action_high: optional (m,) bounds; when given, :meth:`act` and the adapters
            clip physical controls into them (the env's action box).
    """

    def __init__(self, game: Game, layout: ObservationLayout | None = None,
                 action_low=None, action_high=None):
        if not isinstance(game, Game):
            raise TypeError(f"game must be an equilibrium.Game, got {type(game).__name__}")
        self.game = game
        self.layout = ObservationLayout.for_game(game) if layout is None else layout
        if self.layout.n != game.n or self.layout.steps != game.steps:
            raise ValueError(f"layout is for n={self.layout.n}, K={self.layout.steps}; the game has "
                             f"n={game.n}, K={game.steps}")
        self.action_low = None if action_low is None else _bound(action_low, game.m, "action_low")
        self.action_high = None if action_high is None else _bound(action_high, game.m, "action_high")
        self._names: tuple | None = None

    # -------------------------------------------------------------- core
    @abstractmethod
    def control(self, k, X: np.ndarray) -> np.ndarray:
        """(N, m) physical controls of a batch at step ``k`` (int or (N,) ints), states X (N, n)."""

    def reset(self) -> None:
        """Forget per-episode memory (chosen targets, random streams keep their state)."""
        self._names = None

    # -------------------------------------------------------------- adapters
    def act(self, obs) -> np.ndarray:
        """Batch of observations (N, d) → (N, m) physical controls (clipped to the action box)."""
        k, X, _ = self.layout.decode(obs)
        U = self.control(_uniform(k), X)
        return self._clip(U)

    def __call__(self, observations: Mapping) -> dict:
        """PettingZoo Parallel API: ``{agent: obs}`` → ``{agent: action}`` (one batched op)."""
        if not isinstance(observations, Mapping):
            raise TypeError(f"observations must be a dict {{agent: obs}}, got {type(observations).__name__}")
        names = tuple(observations)
        if names != self._names:
            self.reset()
            self._names = names
        if not names:
            return {}
        U = self.act(np.stack([np.asarray(observations[a]) for a in names]))
        return {a: U[i] for i, a in enumerate(names)}

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        """stable-baselines3 signature: obs (d,) or (N, d) → (action, None)."""
        obs = np.asarray(observation)
        single = obs.ndim == 1
        U = self.act(obs[None] if single else obs)
        return (U[0] if single else U), None

    def rollout(self, game: Game | None = None, X0=None) -> tuple[np.ndarray, np.ndarray]:
        """Every agent plays this policy from X0 (N, n) in the exact discrete game.

        Returns:
            X: (K+1, N, n) states, U: (K, N, m) controls (after clipping to the action box, if any).
        """
        game = self.game if game is None else game
        if game.steps != self.game.steps or game.n != self.game.n or game.m != self.game.m:
            raise ValueError("rollout game must have the policy game's steps, n and m")
        X0 = game._check_states(X0)
        self.reset()
        K, N = game.steps, X0.shape[0]
        X = np.empty((K + 1, N, game.n))
        U = np.empty((K, N, game.m))
        X[0] = X0
        for k in range(K):
            U[k] = self._clip(self.control(k, X[k]))
            X[k + 1] = game.step(X[k], U[k])
        return X, U

    # -------------------------------------------------------------- helpers
    def _clip(self, U: np.ndarray) -> np.ndarray:
        if self.action_low is None and self.action_high is None:
            return U
        return np.clip(U, self.action_low, self.action_high)


def _bound(value, m: int, name: str) -> np.ndarray:
    b = np.broadcast_to(np.asarray(value, dtype=float), (m,)).copy()
    if not np.all(np.isfinite(b)):
        raise ValueError(f"{name} must be finite, got {b}")
    return b


def _uniform(k: np.ndarray):
    """A scalar step when the whole batch is at the same step (the common case), else the array."""
    k = np.asarray(k)
    if k.ndim == 0:
        return int(k)
    if k.size and np.all(k == k[0]):
        return int(k[0])
    return k


def _steps(k, N: int, K: int) -> np.ndarray | int:
    if np.ndim(k) == 0:
        k = int(k)
        if not 0 <= k <= K:
            raise ValueError(f"k must be in 0..{K}, got {k}")
        return k
    k = np.asarray(k, dtype=np.int64)
    if k.shape != (N,):
        raise ValueError(f"k must be an int or have shape ({N},), got {k.shape}")
    if np.any((k < 0) | (k > K)):
        raise ValueError(f"k must be in 0..{K}, got values in [{k.min()}, {k.max()}]")
    return k


# ---------------------------------------------------------------------------------------------
# Linear feedback towards a target chosen at the start
# ---------------------------------------------------------------------------------------------
class LinearFeedbackPolicy(Policy):
    """u_k = −K_k x − f_k^{j}, with target j fixed at the episode start (eq:ctr).

    Args:
        game: the game (dimensions, steps, dynamics for :meth:`rollout`).
        gains: (K, m, n) feedback gains K_k.
        feedforward: (K, l, m) feedforward f_k^j of each target.
        Gamma, beta, delta: value-function coefficients (K+1, n, n), (K+1, l, n), (K+1, l) of
            V_k^j(x) = ½xᵀΓ_k x + β_k^jᵀx + δ_k^j, used for the mid-episode fallback choice.
        chooser: X0 (N, n) → (N,) target indices at k = 0 (default: argmin_j V_0^j).

    At the terminal step k = K (no control is applied there) the control of step K − 1 is returned.
    """

    def __init__(self, game: Game, gains, feedforward, Gamma, beta, delta, chooser=None, **kw):
        super().__init__(game, **kw)
        self.gains = np.asarray(gains)
        self.feedforward = np.asarray(feedforward)
        self.Gamma = np.asarray(Gamma)
        self.beta = np.asarray(beta)
        self.delta = np.asarray(delta)
        K, l, m, n = game.steps, game.l, game.m, game.n
        for name, arr, shape in (("gains", self.gains, (K, m, n)), ("feedforward", self.feedforward, (K, l, m)),
                                 ("Gamma", self.Gamma, (K + 1, n, n)), ("beta", self.beta, (K + 1, l, n)),
                                 ("delta", self.delta, (K + 1, l))):
            if arr.shape != shape:
                raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
        self._chooser = chooser
        self._choice: np.ndarray | None = None

    def reset(self) -> None:
        super().reset()
        self._choice = None

    def values(self, k, X: np.ndarray) -> np.ndarray:
        """(N, l) cost-to-go V_k^j(x_i) = ½xᵀΓ_k x + β_k^jᵀx + δ_k^j (per-row k allowed)."""
        X = np.asarray(X, dtype=float)
        k = _steps(k, X.shape[0], self.game.steps)
        if np.ndim(k) == 0:
            quad = 0.5 * np.einsum("ni,ij,nj->n", X, self.Gamma[k], X)
            return quad[:, None] + X @ self.beta[k].T + self.delta[k][None, :]
        quad = 0.5 * np.einsum("ni,nij,nj->n", X, self.Gamma[k], X)
        return quad[:, None] + np.einsum("nji,ni->nj", self.beta[k], X) + self.delta[k]

    def initial_choice(self, X0: np.ndarray) -> np.ndarray:
        """(N,) target of each initial state X0 (N, n)."""
        if self._chooser is not None:
            return np.asarray(self._chooser(X0), dtype=np.int64)
        return np.argmin(self.values(0, X0), axis=1)

    def choice(self, k, X: np.ndarray) -> np.ndarray:
        """(N,) remembered targets; rows at k = 0 choose afresh, unknown rows use argmin V_k."""
        N = X.shape[0]
        k = _steps(k, N, self.game.steps)
        if self._choice is None or self._choice.shape != (N,):
            self._choice = np.full(N, -1, dtype=np.int64)
        start = np.broadcast_to(np.asarray(k) == 0, (N,))
        if np.any(start):
            self._choice[start] = self.initial_choice(X[start])
        unknown = self._choice < 0
        if np.any(unknown):
            kk = k if np.ndim(k) == 0 else k[unknown]
            self._choice[unknown] = np.argmin(self.values(kk, X[unknown]), axis=1)
        return self._choice

    def control(self, k, X) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        j = self.choice(k, X)
        k = _steps(k, X.shape[0], self.game.steps)
        if np.ndim(k) == 0:
            kc = min(k, self.game.steps - 1)
            return -X @ self.gains[kc].T - self.feedforward[kc, j]
        kc = np.minimum(k, self.game.steps - 1)
        return -np.einsum("nmi,ni->nm", self.gains[kc], X) - self.feedforward[kc, j]


class MFGPolicy(LinearFeedbackPolicy):
    """The mean-field equilibrium policy of an :class:`~equilibrium.Equilibrium`.

    Each agent picks at k = 0 the target of its basin, j = argmin_j s_j(x_0; x̄_0, λ) (eq:da,
    :meth:`Equilibrium.choice`: ties to the lowest index, Assumption ``assum-rule``), then applies
    u_k = −K_k x_k − k_k^j (eq:ctr), the optimal tracking control of the anticipated mean path
    x̂ = y_λ. Identical, operation for operation, to :meth:`Equilibrium.rollout`.
    """

    def __init__(self, eq, **kw):
        game = eq.game
        tr = eq.tracking
        super().__init__(game, game.gains.K, tr.feedforward, game.gains.Gamma, tr.beta, tr.delta,
                         chooser=eq.choice, **kw)
        self.equilibrium = eq


def no_social_game(game: Game) -> Game:
    """The same game with q = 0 (A, B, targets, r, M, T, steps unchanged)."""
    if not isinstance(game, Game):
        raise TypeError(f"game must be an equilibrium.Game, got {type(game).__name__}")
    return Game(game.A, game.B, game.targets, q=0.0, r=game.r, M=game.M, T=game.T, steps=game.steps,
                check_controllable=False)


class NoSocialPolicy(LinearFeedbackPolicy):
    """Best response when there is no social effect (q = 0): LQR to the cheapest target.

    With q = 0 the agent's cost is Σ_k dt r/2|u_k|² + M/2 min_j |x_K − p_j|²; for each target it
    is the LQR of ``aux_riccati`` (the Riccati recursion with q = 0, P_k), with value
    ½xᵀP_0x + β_0^jᵀx + δ_0^j independent of the others. The agent picks at k = 0 the target of
    least value (ties → lowest index) and applies u_k = −K⁰_k x_k − k⁰_k^j. It ignores x̄
    entirely; it is the policy of :func:`no_social_game`.
    """

    def __init__(self, game: Game, **kw):
        g0 = no_social_game(game)
        tr = g0.track(np.zeros((game.steps + 1, game.n)))
        super().__init__(game, g0.gains.K, tr.feedforward, g0.gains.Gamma, tr.beta, tr.delta, **kw)
        self.no_social = g0


class MajorityPolicy(Policy):
    """"Follow the majority": everyone heads for the target most agents are currently nearest to.

    At every step k each agent i is counted at its Euclidean-nearest target
    argmin_j |x_{i,k} − p_j| (ties → lowest index); the majority target j* = argmax_j count_j
    (ties → lowest index) is re-evaluated at every step from the current batch, and every agent
    applies the q = 0 LQR law towards it, u = −K⁰_k x − k⁰_k^{j*} (as :class:`NoSocialPolicy`,
    but with the target imposed by the crowd). The batch must be one whole population (the
    PettingZoo dict, :meth:`rollout`); it is a herding heuristic, not a best response.
    """

    def __init__(self, game: Game, **kw):
        super().__init__(game, **kw)
        self._ns = NoSocialPolicy(game)

    def majority(self, X: np.ndarray) -> int:
        """Index j* of the target most rows of X (N, n) are nearest to."""
        nearest = np.argmin(self.game.terminal_distance2(X), axis=1)
        return int(np.argmax(np.bincount(nearest, minlength=self.game.l)))

    def control(self, k, X) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        if np.ndim(k) != 0:
            raise ValueError("MajorityPolicy needs one population at one step: k must be an int")
        k = min(_steps(k, X.shape[0], self.game.steps), self.game.steps - 1)
        return -X @ self._ns.gains[k].T - self._ns.feedforward[k, self.majority(X)][None, :]


class RandomPolicy(Policy):
    """Controls drawn i.i.d. uniformly in the action box [low, high]^m (seeded numpy Generator).

    Args:
        game: the game.
        low, high: (m,) or scalar bounds (required: the box is the env's action space).
        seed: seed of the generator; :meth:`reset` does not reseed (use :meth:`seed`).
    """

    def __init__(self, game: Game, low, high, seed: int | None = None, **kw):
        super().__init__(game, **kw)
        self.low = _bound(low, game.m, "low")
        self.high = _bound(high, game.m, "high")
        if np.any(self.high <= self.low):
            raise ValueError(f"need low < high, got low={self.low}, high={self.high}")
        self.seed(seed)

    def seed(self, seed: int | None = None) -> None:
        self.rng = np.random.default_rng(seed)

    def control(self, k, X) -> np.ndarray:
        N = np.asarray(X).shape[0]
        return self.rng.uniform(self.low, self.high, size=(N, self.game.m))


def rollout_env(policy, env, X0=None, seed: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Play ``policy`` (a dict → dict callable) for every agent of a ``collective_choice_v0`` ParallelEnv.

    Resets ``env`` (from ``X0`` (N, n) if given, through ``options={"X0": X0}``), steps until the
    episode ends and returns the realized trajectory, as the env simulated it:

    Returns:
        X: (k_end+1, N, n) states, U: (k_end, N, m) applied controls (after the env's clipping),
        R: (k_end, N) rewards.
    """
    observations, _ = env.reset(seed=seed, options=None if X0 is None else {"X0": np.asarray(X0)})
    names = list(env.agents)
    base = getattr(env, "unwrapped", env)
    Xs = [np.array(base.states, dtype=np.float64)]
    Us, Rs = [], []
    bound = np.asarray(getattr(base, "action_bound", np.inf), dtype=np.float64)
    clip = bool(getattr(base, "clip_actions", False))
    while env.agents:
        actions = policy(observations)
        U = np.stack([np.asarray(actions[a], dtype=np.float64) for a in names])
        observations, rewards, _, _, _ = env.step(actions)
        Us.append(np.clip(U, -bound, bound) if clip else U)
        Rs.append(np.array([rewards[a] for a in names]))
        Xs.append(np.array(base.states, dtype=np.float64))
    return np.stack(Xs), np.stack(Us), np.stack(Rs)
