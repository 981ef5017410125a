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
* ``policy.rollout(X0, *, game=None, agent_types=None)`` → ``X (K+1, N, n), U (K, N, m)`` (the
  signature of ``Equilibrium.rollout``): every agent plays the policy in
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

import dataclasses
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from envs.collective_choice.observations import field_slices
from equilibrium import Game, NonuniformGame

__all__ = [
    "MFGPolicy",
    "MajorityPolicy",
    "NoSocialPolicy",
    "ObservationLayout",
    "Policy",
    "RandomPolicy",
    "TrackingPolicy",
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
        n_types: length of the one-hot of the agent's type θ_i that a ``collective_choice_v0`` env of
            a :class:`~equilibrium.NonuniformGame` with T > 1 types appends (0: no one-hot).
        type_start: index of the one-hot's first entry (default: right after the other entries).
    """

    n: int
    steps: int
    state_start: int = 0
    time_index: int | None = None
    mean_start: int | None = None
    size: int | None = None
    n_types: int = 0
    type_start: int | None = None

    def __post_init__(self):
        for name in ("n", "steps"):
            v = getattr(self, name)
            if not isinstance(v, int | np.integer) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        if self.time_index is None:
            object.__setattr__(self, "time_index", self.state_start + self.n)
        if not isinstance(self.n_types, int | np.integer) or isinstance(self.n_types, bool) or self.n_types < 0:
            raise ValueError(f"n_types must be an integer >= 0, got {self.n_types!r}")
        if self.n_types and self.type_start is None:
            ends = [self.state_start + self.n, self.time_index + 1]
            if self.mean_start is not None:
                ends.append(self.mean_start + self.n)
            base = max(ends) if self.size is None else self.size - self.n_types
            object.__setattr__(self, "type_start", base)
        if self.size is None:
            ends = [self.state_start + self.n, self.time_index + 1]
            if self.mean_start is not None:
                ends.append(self.mean_start + self.n)
            if self.n_types:
                ends.append(self.type_start + self.n_types)
            object.__setattr__(self, "size", max(ends))

    @classmethod
    def for_game(cls, game: Game) -> ObservationLayout:
        """The minimal layout [x (n), t] of a game (plus the type one-hot of a NonuniformGame with
        T > 1 types: the env's ``local`` mode)."""
        return cls(n=game.n, steps=game.steps, n_types=_one_hot_types(game))

    @classmethod
    def for_mode(cls, mode: str, n: int, l: int, steps: int, n_types: int = 0) -> ObservationLayout:
        """The layout of an observation mode of ``collective_choice_v0`` and the deviation env (the
        table ``envs.collective_choice.observations.LAYOUTS``), with ``n_types`` one-hot entries of the
        agent's type appended (nonuniform games, T > 1)."""
        sl = field_slices(mode, n, l, n_types)
        return cls(n=n, steps=steps, state_start=sl["x"].start, time_index=sl["tau"].start,
                   mean_start=sl["mean"].start if "mean" in sl else None,
                   size=max(s.stop for s in sl.values()), n_types=n_types,
                   type_start=sl["types"].start if n_types else None)

    @classmethod
    def from_env(cls, env) -> ObservationLayout:
        """The layout of an env that has ``game`` and ``observation_mode`` attributes (unwrapped)."""
        base = getattr(env, "unwrapped", env)
        game = base.game
        return cls.for_mode(base.observation_mode, game.n, game.l, game.steps, n_types=_one_hot_types(game))

    def decode_types(self, obs) -> np.ndarray | None:
        """``obs`` (N, d) → (N,) type indices θ_i read from the one-hot, or None if the layout has none."""
        if not self.n_types:
            return None
        obs = np.asarray(obs)
        if obs.ndim != 2 or obs.shape[1] != self.size:
            raise ValueError(f"observations must have shape (N, {self.size}), got {obs.shape}")
        H = np.asarray(obs[:, self.type_start:self.type_start + self.n_types], dtype=np.float64)
        if not np.all((H == 0.0) | (H == 1.0)) or not np.all(H.sum(axis=1) == 1.0):
            raise ValueError(f"observation entries {self.type_start}:{self.type_start + self.n_types} must be a "
                             "one-hot of the agent's type")
        return np.argmax(H, axis=1).astype(np.int64)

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

    def encode(self, k: int, X: np.ndarray, *, dtype=np.float64, agent_types=None) -> np.ndarray:
        """Minimal observations [x, t] (plus x̄_k if the layout has it) for a batch X (N, n).

        With a type one-hot in the layout, ``agent_types`` (N,) fills it (left zero if None).
        """
        X = np.asarray(X, dtype=np.float64)
        obs = np.zeros((X.shape[0], self.size), dtype=dtype)
        obs[:, self.state_start:self.state_start + self.n] = X
        obs[:, self.time_index] = k / self.steps
        if self.mean_start is not None:
            obs[:, self.mean_start:self.mean_start + self.n] = X.mean(axis=0)
        if self.n_types and agent_types is not None:
            obs[:, self.type_start:self.type_start + self.n_types] = np.eye(self.n_types)[np.asarray(agent_types)]
        return obs


def _one_hot_types(game) -> int:
    """Number of one-hot type entries ``collective_choice_v0`` appends for ``game`` (T > 1 types)."""
    return game.n_types if game.n_types > 1 else 0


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
        if not isinstance(game, Game | NonuniformGame):
            raise TypeError(f"game must be an equilibrium.Game or NonuniformGame, got {type(game).__name__}")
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
    def control(self, k, X: np.ndarray, *, agent_types=None) -> np.ndarray:
        """(N, m) physical controls of a batch at step ``k`` (int or (N,) ints), states X (N, n);
        ``agent_types`` (N,) the rows' types (policies that do not depend on the type ignore it)."""

    def types(self, N: int, *, agent_types=None) -> np.ndarray:
        """(N,) the type indices of a batch of N rows (default: ``agent_types``, all 0 in a one-type game)."""
        return self.game.check_agent_types(agent_types, N)

    def reset(self) -> None:
        """Forget per-episode memory (chosen targets, random streams keep their state)."""
        self._names = None

    # -------------------------------------------------------------- adapters
    def act(self, obs) -> np.ndarray:
        """Batch of observations (N, d) → (N, m) physical controls (clipped to the action box)."""
        k, X, _ = self.layout.decode(obs)
        U = self.control(_uniform(k), X, agent_types=self.layout.decode_types(obs))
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

    def rollout(self, X0, *, game=None, agent_types=None) -> tuple[np.ndarray, np.ndarray]:
        """Every agent plays this policy from X0 (N, n) in the exact discrete game (``game.step``), the
        signature of :meth:`Equilibrium.rollout` (``game``: default the policy's; ``agent_types``: (N,)
        the agents' types, default :meth:`types`).

        Returns:
            X: (K+1, N, n) states, U: (K, N, m) controls (after clipping to the action box, if any).
        """
        game = self.game if game is None else game
        if not isinstance(game, Game | NonuniformGame):
            raise TypeError(f"rollout game must be an equilibrium.Game or NonuniformGame, got {type(game).__name__}")
        if game.steps != self.game.steps or game.n != self.game.n or game.m != self.game.m:
            raise ValueError("rollout game must have the policy game's steps, n and m")
        X0 = game._check_states(X0)
        a = game.check_agent_types(self.types(X0.shape[0], agent_types=agent_types), X0.shape[0])
        self.reset()
        K, N = game.steps, X0.shape[0]
        X = np.empty((K + 1, N, game.n))
        U = np.empty((K, N, game.m))
        X[0] = X0
        for k in range(K):
            U[k] = self._clip(self.control(k, X[k], agent_types=a))
            X[k + 1] = game.step(X[k], U[k], agent_types=a)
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
    """``k`` as an int (one step for the batch) or an (N,) int array, checked to lie in 0…K."""
    if isinstance(k, int | np.integer) or np.ndim(k) == 0:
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
class TrackingPolicy(Policy):
    """u_k = −K_{j,k}^θ x − f_{j,k}^θ (eq. (8) eq:ctr / eq. (31) eq:ctrinit), with target j fixed at the episode start.

    Args:
        game: the game (dimensions, steps, dynamics for :meth:`rollout`).
        tracking: a :class:`~equilibrium.protocol.TypedTracking` (type axis first): ``gain``
            (T, K, l, m, n), ``feedforward`` (T, K, l, m) and the value-function coefficients ``Gamma``,
            ``beta``, ``delta`` of V_{j,k}^θ(x) = ½xᵀΓ_{j,k}^θx + β_{j,k}^θᵀx + δ_{j,k}^θ.
        chooser: X0 (N, n), types (N,) → (N,) targets at k = 0 (default: argmin_j V_{j,0}^θ).
        agent_types: (N,) the rows' types (default: all 0 in a one-type game).

    A row met first at k > 0 gets argmin_j V_{j,k}^θ(x) (module docstring). At the terminal step
    k = K (no control is applied there) the control of step K − 1 is returned.
    """

    def __init__(self, game, tracking, *, chooser=None, agent_types=None, **kw):
        super().__init__(game, **kw)
        if agent_types is not None:
            agent_types = np.asarray(agent_types)
            agent_types = game.check_agent_types(agent_types, agent_types.shape[0] if agent_types.ndim else -1)
        self.agent_types = agent_types
        self.gains, self.feedforward = tracking.gain, tracking.feedforward
        self.Gamma, self.beta, self.delta = tracking.Gamma, tracking.beta, tracking.delta
        self._chooser = chooser
        self._control = None  # an exact per-step law (MFGPolicy: the equilibrium's control)
        self._choice: np.ndarray | None = None
        self._value_form: tuple[np.ndarray, np.ndarray] | None = None  # one-type fast path of values()

    def reset(self) -> None:
        super().reset()
        self._choice = None

    def types(self, N: int, *, agent_types=None) -> np.ndarray:
        """(N,) type indices of a batch of N rows (``agent_types``, else those given at construction)."""
        return self.game.check_agent_types(self.agent_types if agent_types is None else agent_types, N)

    def values(self, k, X: np.ndarray, *, agent_types=None) -> np.ndarray:
        """(N, l) cost-to-go V_{j,k}^{θ_i}(x_i) = ½xᵀΓ_{j,k}^θx + β_{j,k}^θᵀx + δ_{j,k}^θ (per-row k allowed;
        Lemma 1 (``lemma: tracking``)).

        One type and one step k for the whole batch (the shaping potentials' case, every step of every
        shared-learner env) take :meth:`_values_one_type`: the same quadratic forms as one (n² + n, l) matrix
        of step k applied to the rows' features (x xᵀ, x); otherwise the coefficients are gathered per row.
        """
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[1] != self.game.n:
            raise ValueError(f"X must have shape (N, {self.game.n}), got {X.shape}")
        a = self.types(X.shape[0], agent_types=agent_types)
        k = _steps(k, X.shape[0], self.game.steps)
        if isinstance(k, int) and self.Gamma.shape[0] == 1:
            return self._values_one_type(k, X)
        G, b, d = self.Gamma[a, k], self.beta[a, k], self.delta[a, k]   # (N, l, n, n), (N, l, n), (N, l)
        return 0.5 * np.einsum("ni,njik,nk->nj", X, G, X) + np.einsum("nji,ni->nj", b, X) + d

    def _values_one_type(self, k: int, X: np.ndarray) -> np.ndarray:
        """:meth:`values` of a one-type policy at one step k: V_{j,k}(x) = Σ_f W_{k,f,j} φ_f(x) + δ_{j,k} with the
        features φ(x) = (vec(x xᵀ), x) ∈ R^{n² + n} and W_k = [½ vec(Γ_{j,k}), β_{j,k}]_j (n² + n, l).

        The agents sit on the last axis (features (n² + n, 1, N), products (n² + n, l, N), values (l, N),
        returned transposed as (N, l)), so every product runs along the N agents rather than the short n or l
        axes, and the sum over f is a plain sequential reduction: no BLAS call, so a row's value does not depend
        on how many rows are evaluated with it (the native and SuperSuit shared routes evaluate E N and N rows).
        """
        if getattr(self, "_value_form", None) is None:  # built once (also for policies unpickled from before it)
            G, b, d = self.Gamma[0], self.beta[0], self.delta[0]  # (K+1, l, n, n), (K+1, l, n), (K+1, l)
            K1, l, n = b.shape
            W = np.concatenate([0.5 * np.reshape(G, (K1, l, n * n)), b], axis=2)  # (K+1, l, n² + n)
            self._value_form = (np.ascontiguousarray(W.transpose(0, 2, 1)[..., None]),
                                np.ascontiguousarray(d[:, :, None]))
        W, d = self._value_form  # (K+1, n² + n, l, 1), (K+1, l, 1)
        N, n = X.shape
        XT = X.T[:, None, :]  # (n, 1, N)
        F = np.empty((n * n + n, 1, N))
        np.multiply(XT[:, None], XT[None, :], out=F[: n * n].reshape(n, n, 1, N))
        F[n * n:] = XT
        V = np.add.reduce(W[k] * F, axis=0)  # (l, N)
        V += d[k]
        return V.T

    def target_controls(self, k, X: np.ndarray, *, agent_types=None) -> np.ndarray:
        """(N, l, m) the tracking control towards every target, −K_{j,k}^θ x − f_{j,k}^θ (k < K)."""
        X = np.asarray(X, dtype=float)
        a = self.types(X.shape[0], agent_types=agent_types)
        k = np.minimum(_steps(k, X.shape[0], self.game.steps), self.game.steps - 1)
        return -np.einsum("njmi,ni->njm", self.gains[a, k], X) - self.feedforward[a, k]

    def choice(self, k, X: np.ndarray, *, agent_types=None) -> np.ndarray:
        """(N,) remembered targets; rows at k = 0 choose afresh (``chooser``), unknown rows argmin V_k."""
        X = np.asarray(X, dtype=float)
        N = X.shape[0]
        a = self.types(N, agent_types=agent_types)
        k = _steps(k, N, self.game.steps)
        if self._choice is None or self._choice.shape != (N,):
            self._choice = np.full(N, -1, dtype=np.int64)
        start = np.broadcast_to(np.asarray(k) == 0, (N,))
        if np.any(start):
            X0, a0 = X[start], a[start]
            self._choice[start] = (np.argmin(self.values(0, X0, agent_types=a0), axis=1) if self._chooser is None
                                   else self._chooser(X0, a0))
        unknown = self._choice < 0
        if np.any(unknown):
            kk = k if np.ndim(k) == 0 else k[unknown]
            self._choice[unknown] = np.argmin(self.values(kk, X[unknown], agent_types=a[unknown]), axis=1)
        return self._choice

    def control(self, k, X, *, agent_types=None) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        a = self.types(X.shape[0], agent_types=agent_types)
        j = self.choice(k, X, agent_types=a)
        k = _steps(k, X.shape[0], self.game.steps)
        if np.ndim(k) == 0 and self._control is not None:
            return self._control(min(k, self.game.steps - 1), X, choice=j, agent_types=a)
        kc = np.minimum(k, self.game.steps - 1)
        return -np.einsum("nmi,ni->nm", self.gains[a, kc, j], X) - self.feedforward[a, kc, j]


class MFGPolicy(TrackingPolicy):
    """The mean-field equilibrium policy of an :class:`~equilibrium.Equilibrium` (uniform or nonuniform).

    Each agent i of type θ_i picks at k = 0 the target of its basin, j = argmin_j V_j^{θ_i}(x_0)
    (eq. (7) eq:da / eq. (33) eq:daeinit, ``eq.choice``: ties to the lowest index, Assumption ``assum-rule``), then
    applies u_k = −K_{j,k}^θ x_k − f_{j,k}^θ (eq. (8) eq:ctr / eq. (31) eq:ctrinit), the optimal tracking control of the
    anticipated mean path x̂. For a single step k shared by the batch the control is
    ``eq.control(k, X, choice=j, agent_types=θ)``: identical, operation for operation, to
    :meth:`Equilibrium.rollout`. A uniform equilibrium is the one-type case (:mod:`equilibrium.protocol`).

    The types of a batch come, in this order, from the type one-hot of the observations (when the
    layout has one: the env appends it for T > 1 types), from ``agent_types`` given here ((N,) ints,
    the rows of :meth:`rollout` and of the PettingZoo dict), from the equilibrium's own
    ``agent_types`` (Empirical populations, when the batch has the population's size), or are all 0 in
    a single-type game. The mid-episode fallback uses V_{j,k}^θ(x) = ½xᵀΓ_{j,k}^θx + β_{j,k}^θᵀx + δ_{j,k}^θ.

    Attributes (type axis first, ``eq.typed_tracking``): ``gains`` (T, K, l, m, n), ``feedforward``
    (T, K, l, m), ``Gamma`` (T, K+1, l, n, n), ``beta`` (T, K+1, l, n), ``delta`` (T, K+1, l).
    """

    def __init__(self, eq, *, agent_types=None, **kw):
        super().__init__(eq.game, eq.typed_tracking, agent_types=agent_types,
                         chooser=lambda X0, a: eq.choice(X0, agent_types=a), **kw)
        self.equilibrium = eq
        self._control = eq.control

    def types(self, N: int, *, agent_types=None) -> np.ndarray:
        """(N,) type indices of a batch of N rows (see the class docstring for the order of sources)."""
        if agent_types is None:
            agent_types = self.agent_types
        if agent_types is None:
            eq_types = self.equilibrium.agent_types
            if eq_types is not None and eq_types.size == N:
                agent_types = eq_types
        return self.game.check_agent_types(agent_types, N)


def no_social_game(game: Game | NonuniformGame) -> Game | NonuniformGame:
    """The same game with q = 0 (dynamics, targets, r, terminal weights, T, steps unchanged; a
    :class:`~equilibrium.NonuniformGame` keeps its types, each with its own A_θ, B_θ and M_θj)."""
    if not isinstance(game, Game | NonuniformGame):
        raise TypeError(f"game must be an equilibrium.Game or NonuniformGame, got {type(game).__name__}")
    return dataclasses.replace(game, q=0.0, check_controllable=False)


class NoSocialPolicy(TrackingPolicy):
    """Best response when there is no social effect (q = 0): LQR to the cheapest target.

    With q = 0 the agent's cost is Σ_k dt r/2|u_k|² + M_θj/2 |x_K − p_j|² for the chosen target j; for
    each type θ and target it is the LQR of the Riccati recursion with q = 0 (Γ_{j,K}^θ = M_θj I; one
    recursion per type and distinct M_θj: ``typed_track`` of :func:`no_social_game` on any path, since
    q = 0 makes the tracked path irrelevant), with value
    ½xᵀΓ_{j,0}^θx + β_{j,0}^θᵀx + δ_{j,0}^θ independent of the others. The agent picks at k = 0 the
    target of least value (ties → lowest index) and applies u_k = −K_{j,k}^θ x_k − f_{j,k}^θ. It
    ignores x̄ entirely; it is the policy of :func:`no_social_game`. A uniform game is the one-type
    case; in a nonuniform game the rows' types come from ``agent_types`` (here or per call) or the
    observations' type one-hot.
    """

    def __init__(self, game: Game | NonuniformGame, **kw):
        g0 = no_social_game(game)
        path = np.zeros((game.steps + 1, game.n))  # q = 0: the tracked path does not matter
        super().__init__(game, g0.typed_track(path), **kw)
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

    def control(self, k, X, *, agent_types=None) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        if np.ndim(k) != 0:
            raise ValueError("MajorityPolicy needs one population at one step: k must be an int")
        return self._ns.target_controls(_steps(k, X.shape[0], self.game.steps), X)[:, self.majority(X)]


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

    def control(self, k, X, *, agent_types=None) -> np.ndarray:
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
