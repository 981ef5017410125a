"""Vectorized simulator of the discrete N-agent collective-choice game (docs/conventions.md §1).

Whole-population arrays in, arrays out; no Python loop over agents anywhere. With the states
X_k (N, n) and controls U_k (N, m) of step k = 0 … K−1,

    x_{i,k+1} = Ad_{τ(i)} x_{i,k} + Bd_{τ(i)} u_{i,k},
    c_{i,k}   = dt (q/2 |x_{i,k} − x̄_k|² + r/2 |u_{i,k}|²),          x̄_k = (1/N) Σ_i x_{i,k},
    g_i       = ½ min_j M_{τ(i) j} |x_{i,K} − p_j|²                   (paid at the last step only),

and the reward of agent i at step k is −c_{i,k} − [k = K−1] g_i, so Σ_k rewards = −J_i exactly
(eq. (2) eq:sysinde, discrete form; eq. (30) eq:sysininitial for nonuniform terminal weights). τ(i) is agent i's type:
a uniform population (paper sections 2–4) has a single type, (Ad, Bd, M) of the :class:`Game`; the
nonuniform population of section 5 (eq. (29) nonuniformdyna) has one (Ad_t, Bd_t, M_t1 … M_tl) per type,
stored stacked in a :class:`TypeTable`. All types share n, m, the targets, q, r, T and K.

Memory per step is O(N (n + m + l)): the state, the next state, the control and a few (N,) cost
arrays. No (N, N) array is formed and no history is stored unless ``record=True``.

Why the cost formula has two implementations: ``Game.cost_parts`` (``equilibrium.protocol``) scores
whole joint trajectories (K+1, N, n) at once, for the oracle and the tests; this core scores one step
of the live state in place (in-place products, no trajectory kept, the environments' hot path), and
its terminal distance is taken by differences (accurate far from the origin) where the game's uses
the expanded form. Both are the formula of docs/conventions.md §1; their agreement is tested to
rounding (tests/envs/test_collective_choice_exact.py ``test_core_uniform_matches_game_step_and_cost``,
``test_core_heterogeneous_types_against_per_agent_loop``, and every env rollout test whose summed
rewards are compared with −``Game.cost``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = ["CollectiveChoiceCore", "CoreStep", "TypeTable"]


@dataclass(frozen=True, eq=False)
class TypeTable:
    """Per-type discrete dynamics and terminal weights, stacked along axis 0 (T types).

    Attributes:
        Ad: (T, n, n) zero-order-hold state matrices.
        Bd: (T, n, m) zero-order-hold input matrices.
        M: (T, l) terminal weights M_tj (uniform population: every entry equals the game's M).
    """

    Ad: np.ndarray
    Bd: np.ndarray
    M: np.ndarray

    def __post_init__(self):
        Ad = np.array(self.Ad, dtype=np.float64)
        Bd = np.array(self.Bd, dtype=np.float64)
        M = np.array(self.M, dtype=np.float64)
        if Ad.ndim != 3 or Ad.shape[1] != Ad.shape[2]:
            raise ValueError(f"Ad must have shape (T, n, n), got {Ad.shape}")
        T, n = Ad.shape[0], Ad.shape[1]
        if T < 1:
            raise ValueError(f"a TypeTable needs at least one type, got Ad of shape {Ad.shape}")
        if Bd.ndim != 3 or Bd.shape[:2] != (T, n) or Bd.shape[2] < 1:
            raise ValueError(f"Bd must have shape ({T}, {n}, m) with m >= 1, got {Bd.shape}")
        if M.ndim != 2 or M.shape[0] != T or M.shape[1] < 1:
            raise ValueError(f"M must have shape ({T}, l) with l >= 1, got {M.shape}")
        for name, a in (("Ad", Ad), ("Bd", Bd), ("M", M)):
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{name} must be finite (no NaN or inf)")
        if np.any(M <= 0):
            t = int(np.argwhere(M <= 0)[0, 0])
            raise ValueError(f"M must be > 0, got {M[t]} for type {t}")
        for name, a in (("Ad", Ad), ("Bd", Bd), ("M", M)):
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @classmethod
    def from_game(cls, game) -> TypeTable:
        """The types of a game (``game.type_arrays``, :mod:`equilibrium.protocol`: one for a Game)."""
        return cls(*game.type_arrays)

    @property
    def n_types(self) -> int:
        return self.Ad.shape[0]


class CoreStep(NamedTuple):
    """The outcome of one step of :meth:`CollectiveChoiceCore.step` (arrays over the N agents).

    Attributes:
        X: (N, n) the new state x_{k+1} (read-only; a fresh array each step).
        rewards: (N,) −(social + control + terminal).
        social: (N,) dt q/2 |x_k − x̄_k|² of the step just taken.
        control: (N,) dt r/2 |u_k|².
        terminal: (N,) ½ min_j M_j |x_K − p_j|² at the game's last step, else zeros.
        k: the step index after the step (k_old + 1).
        done: True when k = K (the game's horizon).
    """

    X: np.ndarray
    rewards: np.ndarray
    social: np.ndarray
    control: np.ndarray
    terminal: np.ndarray
    k: int
    done: bool


class CollectiveChoiceCore:
    """Stateful vectorized simulator of the discrete game (module docstring) for N agents.

    Args:
        game: an :class:`equilibrium.Game` or :class:`equilibrium.NonuniformGame` (provides targets,
            q, r, dt, K and the types' Ad, Bd, M).
        n_agents: N ≥ 1.
        types: optional :class:`TypeTable` overriding the game's types; default
            ``TypeTable.from_game(game)`` (one type for a Game).
        agent_types: (N,) integer type index of each agent, required when there is more than one
            type (:meth:`set_agent_types` changes it later).
        record: keep the whole trajectory (:attr:`history`), O(K N n) memory.
        check: convert U to float64 and validate it (shape, finiteness) in :meth:`step` (one extra pass
            over U). With ``check=False`` U must already be a finite float64 (N, m) array.

    Usage::

        core = CollectiveChoiceCore(game, N)
        X = core.reset(X0)                       # (N, n)
        while not core.done:
            out = core.step(U)                   # U (N, m) → CoreStep
    """

    def __init__(self, game, n_agents: int, *, types: TypeTable | None = None, agent_types=None,
                 record: bool = False, check: bool = True):
        if isinstance(n_agents, bool) or not isinstance(n_agents, int | np.integer) or n_agents < 1:
            raise ValueError(f"n_agents must be an integer >= 1, got {n_agents!r}")
        self.game = game
        self.n_agents = int(n_agents)
        self.types = TypeTable.from_game(game) if types is None else types
        if not isinstance(self.types, TypeTable):
            raise TypeError(f"types must be a TypeTable, got {type(self.types).__name__}")
        n, m, l = game.n, game.m, game.l
        if self.types.Ad.shape[1:] != (n, n) or self.types.Bd.shape[1:] != (n, m) or \
                self.types.M.shape[1] != l:
            raise ValueError(f"types must have Ad (T, {n}, {n}), Bd (T, {n}, {m}), M (T, {l}); got "
                             f"{self.types.Ad.shape}, {self.types.Bd.shape}, {self.types.M.shape}")
        self.n, self.m, self.l = n, m, l
        self.steps = int(game.steps)
        self.dt = float(game.dt)
        self.targets = np.asarray(game.targets, dtype=np.float64)
        self._hq = 0.5 * float(game.q) * self.dt
        self._hr = 0.5 * float(game.r) * self.dt
        self.record = bool(record)
        self.check = bool(check)
        self.set_agent_types(agent_types)
        # nearest target by the expanded form: argmin_j (|p_j|² − 2 x·p_j) (|x|² does not change the argmin)
        self._m2P_T = np.ascontiguousarray(-2.0 * self.targets.T)
        self._P2 = np.einsum("ji,ji->j", self.targets, self.targets)
        self._X: np.ndarray | None = None
        self._k = 0
        self._mean_path = np.empty((self.steps + 1, n))
        self._X_hist: np.ndarray | None = None
        self._U_hist: np.ndarray | None = None

    def set_agent_types(self, agent_types) -> None:
        """Assign (or re-assign, e.g. at a reset) the (N,) type index of every agent.

        ``None`` is allowed with a single type; with a single type every agent is of type 0 and the
        step takes the fast path (one Ad, Bd for the whole population).
        """
        T = self.types.n_types
        if agent_types is None and T > 1:
            raise ValueError(f"agent_types (N,) is required with {T} types")
        at = np.zeros(self.n_agents, dtype=np.intp) if agent_types is None else np.asarray(agent_types)
        if at.shape != (self.n_agents,) or not np.issubdtype(at.dtype, np.integer):
            raise ValueError(f"agent_types must be an integer array of shape ({self.n_agents},), "
                             f"got {at.dtype} array of shape {at.shape}")
        if at.size and (at.min() < 0 or at.max() >= T):
            raise ValueError(f"agent_types must lie in 0 … {T - 1}, got range [{at.min()}, {at.max()}]")
        at = at.astype(np.intp)
        at.setflags(write=False)
        self.agent_types = at
        if T == 1:
            self._Ad = self.types.Ad[0]
            self._Bd = self.types.Bd[0]
            self._rows = None
            self._M_uniform = bool(np.all(self.types.M[0] == self.types.M[0, 0]))
            self._M_agents = None
            return
        self._rows = [np.flatnonzero(at == t) for t in range(T)]  # loop over types, not agents
        self._M_uniform = False
        self._M_agents = self.types.M[at]  # (N, l)

    # ------------------------------------------------------------------ state
    @property
    def X(self) -> np.ndarray:
        """(N, n) the current state x_k (read-only)."""
        self._require_reset()
        return self._X

    @property
    def k(self) -> int:
        """The current step index, 0 … K."""
        return self._k

    @property
    def done(self) -> bool:
        return self._X is not None and self._k >= self.steps

    @property
    def mean(self) -> np.ndarray:
        """(n,) the realized mean x̄_k of the current state."""
        self._require_reset()
        return self._mean_path[self._k]

    @property
    def mean_path(self) -> np.ndarray:
        """(k+1, n) the realized means x̄_0 … x̄_k so far (O(K n), always kept)."""
        self._require_reset()
        return self._mean_path[: self._k + 1]

    @property
    def history(self) -> tuple[np.ndarray, np.ndarray]:
        """(k+1, N, n) states and (k, N, m) controls so far; needs ``record=True``."""
        if not self.record:
            raise RuntimeError("history is only kept with record=True")
        self._require_reset()
        return self._X_hist[: self._k + 1], self._U_hist[: self._k]

    def _require_reset(self):
        if self._X is None:
            raise RuntimeError("call reset(X0) first")

    # ------------------------------------------------------------------ episode
    def reset(self, X0) -> np.ndarray:
        """Start an episode from X0 (N, n) (copied); returns the state (read-only view)."""
        X0 = np.array(X0, dtype=np.float64)
        if X0.shape != (self.n_agents, self.n):
            raise ValueError(f"X0 must have shape ({self.n_agents}, {self.n}), got {X0.shape}")
        if not np.all(np.isfinite(X0)):
            raise ValueError("X0 must be finite (no NaN or inf)")
        X0.setflags(write=False)
        self._X = X0
        self._k = 0
        m = np.add.reduce(X0, axis=0)
        m /= self.n_agents
        self._mean_path[0] = m
        if self.record:
            self._X_hist = np.empty((self.steps + 1, self.n_agents, self.n))
            self._U_hist = np.empty((self.steps, self.n_agents, self.m))
            self._X_hist[0] = X0
        return X0

    def step(self, U) -> CoreStep:
        """Apply U (N, m) at step k: stage costs at (x_k, u_k), then x_{k+1}; terminal cost at k = K−1."""
        X = self._X
        if X is None:
            raise RuntimeError("call reset(X0) first")
        k = self._k
        if k >= self.steps:
            raise RuntimeError(f"the episode has ended (k = K = {self.steps}); call reset()")
        if self.check:
            U = np.asarray(U, dtype=np.float64)
            if U.shape != (self.n_agents, self.m):
                raise ValueError(f"U must have shape ({self.n_agents}, {self.m}), got {U.shape}")
            if not np.isfinite(U).all():
                bad = np.flatnonzero(~np.isfinite(U).all(axis=1))
                raise ValueError(f"U must be finite: agents {bad[:10].tolist()} have NaN or inf controls")
        dev = X - self._mean_path[k]
        social = np.einsum("ij,ij->i", dev, dev)
        social *= self._hq
        control = np.einsum("ij,ij->i", U, U)
        control *= self._hr
        if self._rows is None:
            Xn = X @ self._Ad.T
            Xn += U @ self._Bd.T
        else:
            Xn = self.transition(X, U)
        Xn.setflags(write=False)
        k += 1
        done = k >= self.steps
        rewards = social + control
        if done:
            terminal = self.terminal_cost(Xn)
            rewards += terminal
        else:
            terminal = np.zeros(self.n_agents)
        np.negative(rewards, out=rewards)
        if self.record:
            self._U_hist[k - 1] = U
            self._X_hist[k] = Xn
        self._X = Xn
        self._k = k
        m = np.add.reduce(Xn, axis=0)
        m /= self.n_agents
        self._mean_path[k] = m
        return CoreStep(Xn, rewards, social, control, terminal, k, done)

    # ------------------------------------------------------------------ stateless pieces
    def transition(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """(N, n) x_{k+1} = Ad_τ x_k + Bd_τ u_k for X (N, n), U (N, m) (same arithmetic as Game.step)."""
        if self._rows is None:
            return X @ self._Ad.T + U @ self._Bd.T
        out = np.empty_like(X)
        for t, rows in enumerate(self._rows):  # loop over types
            out[rows] = X[rows] @ self.types.Ad[t].T + U[rows] @ self.types.Bd[t].T
        return out

    def stage_cost(self, X: np.ndarray, U: np.ndarray, mean: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
        """(social, control), each (N,): dt q/2 |x_i − x̄|², dt r/2 |u_i|² (x̄ = X.mean(0) by default)."""
        xbar = np.add.reduce(X, axis=0) / X.shape[0] if mean is None else mean
        dev = X - xbar
        social = np.einsum("ij,ij->i", dev, dev)
        social *= self._hq
        control = np.einsum("ij,ij->i", U, U)
        control *= self._hr
        return social, control

    def terminal_distance2(self, X: np.ndarray) -> np.ndarray:
        """(N, l) |x_i − p_j|² (computed by differences, one target at a time)."""
        d2 = np.empty((X.shape[0], self.l))
        for j, p in enumerate(self.targets):  # loop over targets
            dev = X - p
            d2[:, j] = np.einsum("ij,ij->i", dev, dev)
        return d2

    def weighted_terminal(self, X: np.ndarray) -> np.ndarray:
        """(N, l) ½ M_{τ(i) j} |x_i − p_j|², the terminal cost of each target."""
        d2 = self.terminal_distance2(X)
        if self._M_agents is None:
            d2 *= 0.5 * self.types.M[0]
        else:
            d2 *= 0.5 * self._M_agents
        return d2

    def terminal_cost(self, X: np.ndarray) -> np.ndarray:
        """(N,) ½ min_j M_{τ(i) j} |x_i − p_j|² (eq. (2) eq:sysinde / eq. (30) eq:sysininitial terminal term)."""
        if self._M_uniform:
            return (0.5 * self.types.M[0, 0]) * self.terminal_distance2(X).min(axis=1)
        return self.weighted_terminal(X).min(axis=1)

    def nearest_target(self, X: np.ndarray) -> np.ndarray:
        """(N,) argmin_j ½ M_{τ(i) j} |x_i − p_j|² (ties → lowest index, Assumption assum-rule).

        Uniform M: argmin_j (|p_j|² − 2 x_i·p_j), one (N, n)·(n, l) product; exact ties are broken
        towards the lowest index as in ``terminal_cost``, near-ties (|difference| ~ 1e-16 |x|²) may
        differ from the by-differences evaluation.
        """
        if self._M_uniform:
            s = X @ self._m2P_T
            s += self._P2
            return s.argmin(axis=1)
        return self.weighted_terminal(X).argmin(axis=1)
