"""The one protocol of games and equilibria: a uniform game is the one-type nonuniform game.

:class:`~equilibrium.game.Game` (sections 2–4) and :class:`~equilibrium.nonuniform.NonuniformGame`
(section 5) share these members (:class:`GameProtocol` implements the common part), so ``envs``,
``agents`` and the oracle call them without asking which kind they hold (docs/architecture.md):

* sizes ``n, m, l, steps, T, dt, times, targets, q, r``; types ``n_types``, ``weights`` (T,),
  ``type_arrays`` (:class:`TypeArrays`), ``check_agent_types(agent_types, N)``, ``check_type_index(θ)``;
* the discrete game of docs/conventions.md §1: ``step(X, U, *, agent_types=None)``,
  ``terminal_distance2(XK)``, ``cost_parts(X, U, *, mean=None, agent_types=None)``, ``cost(...)``;
* ``typed_track(path)``: the tracking solution of every type and target for a path (:class:`TypedTracking`);
* ``fixed_points(population, *, agent_types=None, **options)`` and ``same_game(other)``.

A uniform game has T = 1 and accepts ``agent_types=None`` or all zeros. Equilibria
(:class:`~equilibrium.result.Equilibrium`, :class:`~equilibrium.nonuniform_result.NonuniformEquilibrium`)
share ``game, population, split, mean_path, xbar0, residual, social_cost, counts, stability, method,
agent_types``, ``tracking`` and ``typed_tracking`` (:class:`TypedTracking`, a type axis first in both
cases) and, every argument after the first keyword-only: ``choice(X0, *, agent_types=None)``,
``cost_to_go(X0, *, agent_types=None)``, ``anticipated_cost(...)``, ``control(k, X, *, choice,
agent_types=None)``, ``rollout(X0, *, choice=None, agent_types=None)``. The two kinds implement a
member differently only where the mathematics differs (F / F_s against G_p, half-space against
quadric basins, one dynamics matrix against one per type).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ._validation import as_float_array, as_float_view, as_states

__all__ = ["GameMismatchError", "GameProtocol", "TimeGrid", "TypeArrays", "TypedTracking", "check_same_game"]


class TypeArrays(NamedTuple):
    """Per-type discrete dynamics and terminal weights, stacked along axis 0 (T types)."""

    Ad: np.ndarray  # (T, n, n)
    Bd: np.ndarray  # (T, n, m)
    M: np.ndarray   # (T, l)


class TypedTracking(NamedTuple):
    """A tracking solution with the type axis first (T types, K steps, l targets), as
    :class:`~equilibrium.nonuniform_result.NonuniformTracking`; ``Equilibrium.typed_tracking``."""

    path: np.ndarray         # (K+1, n)
    Gamma: np.ndarray        # (T, K+1, l, n, n)
    gain: np.ndarray         # (T, K, l, m, n)
    beta: np.ndarray         # (T, K+1, l, n)
    delta: np.ndarray        # (T, K+1, l)
    feedforward: np.ndarray  # (T, K, l, m)


class TimeGrid:
    """The time grid of a game with attributes ``T``, ``steps`` and (l, n) ``targets``: t_k = k dt."""

    @property
    def l(self) -> int:  # noqa: E743
        """Number of targets."""
        return self.targets.shape[0]

    @property
    def dt(self) -> float:
        """dt = T / K."""
        return self.T / self.steps

    @property
    def times(self) -> np.ndarray:
        """(K+1,) the grid t_k = k dt."""
        return np.arange(self.steps + 1) * self.dt


class GameProtocol(TimeGrid):
    """What :class:`~equilibrium.game.Game` and :class:`~equilibrium.nonuniform.NonuniformGame` share
    (module docstring). Subclasses provide ``A``, ``B``, ``_zoh``, ``n_types``, ``weights``,
    ``type_arrays``, ``step`` and ``_terminal_weights``."""

    #: the fields compared by :meth:`same_game`
    _SAME_FIELDS = ("A", "B", "targets", "M", "q", "r", "T", "steps")

    # ------------------------------------------------------------------ sizes and discretization
    @property
    def n(self) -> int:
        """State dimension."""
        return self.A.shape[-2]

    @property
    def m(self) -> int:
        """Control dimension."""
        return self.B.shape[-1]

    @property
    def Ad(self) -> np.ndarray:
        """Zero-order-hold state matrix: (n, n), or (types, n, n) stacked over the types."""
        return self._zoh[0]

    @property
    def Bd(self) -> np.ndarray:
        """Zero-order-hold input matrix: (n, m), or (types, n, m) stacked over the types."""
        return self._zoh[1]

    # ------------------------------------------------------------------ types
    def check_type_index(self, theta) -> int:
        """θ as an int, checked to lie in 0 … T−1 (always 0 for a uniform game)."""
        if isinstance(theta, bool) or not isinstance(theta, int | np.integer) or not 0 <= theta < self.n_types:
            raise ValueError(f"type index must be an integer in 0..{self.n_types - 1}, got {theta!r}")
        return int(theta)

    def check_agent_types(self, agent_types, N: int) -> np.ndarray:
        """(N,) int type indices; None is allowed for a single-type game (all agents type 0)."""
        if agent_types is None:
            if self.n_types == 1:
                return np.zeros(N, dtype=np.int64)
            raise ValueError(f"agent_types is required: the game has {self.n_types} types, so each of the "
                             f"{N} agents needs a type index in 0..{self.n_types - 1} (an (N,) integer array)")
        a = np.asarray(agent_types)
        if a.shape != (N,):
            raise ValueError(f"agent_types must have shape ({N},), got {a.shape}")
        if a.size and not np.issubdtype(a.dtype, np.integer):
            if not np.all(np.mod(a, 1) == 0):
                raise TypeError(f"agent_types must hold integer type indices, got dtype {a.dtype}")
        a = a.astype(np.int64)
        if a.size and (a.min() < 0 or a.max() >= self.n_types):
            raise ValueError(f"agent_types must be in 0..{self.n_types - 1}, got values in [{a.min()}, {a.max()}]"
                             + (" (a uniform Game has the single type 0)" if self.n_types == 1 else ""))
        return a

    # ------------------------------------------------------------------ the discrete game
    def terminal_distance2(self, XK) -> np.ndarray:
        """(N, l) |x_i − p_j|² for final states XK (N, n)."""
        return self._distance2(as_states(XK, "XK", self.n))

    def _distance2(self, XK: np.ndarray) -> np.ndarray:
        """:meth:`terminal_distance2` of checked states."""
        return (np.einsum("ni,ni->n", XK, XK)[:, None] - 2.0 * XK @ self.targets.T
                + np.einsum("ji,ji->j", self.targets, self.targets)[None, :]).clip(min=0.0)

    def cost_parts(self, X, U, *, mean=None, agent_types=None) -> dict[str, np.ndarray]:
        """Per-agent parts of J_i: ``social`` Σ dt q/2|x−x̄|², ``control`` Σ dt r/2|u|², ``terminal``
        min_j M_{θ_i j}/2 |x_{i,K} − p_j|² (eq. (2) eq:sysinde / eq. (30) eq:sysininitial, discrete).

        Args:
            X: (K+1, N, n) states.  U: (K, N, m) controls.
            mean: optional (K+1, n) path to use for x̄ (default: the realized mean of X), or (K+1, N, n),
                one path per agent (agents of independent episodes, e.g. the deviators of a vector env).
            agent_types: (N,) the agents' types (uniform game: None).
        """
        X, U = self._check_trajectory(X, U)
        M = self._terminal_weights(self.check_agent_types(agent_types, X.shape[1]))
        if mean is not None and np.ndim(mean) == 3:  # one mean path per agent (independent episodes)
            xbar = as_float_array(mean, "mean", ndim=3)
            if xbar.shape != X.shape:
                raise ValueError(f"a per-agent mean must have the shape of X {X.shape}, got {xbar.shape}")
            dev = X[:-1] - xbar[:-1]
        else:
            xbar = X.mean(axis=1) if mean is None else as_float_array(mean, "mean", ndim=2)
            if xbar.shape != (self.steps + 1, self.n):
                raise ValueError(f"mean must have shape ({self.steps + 1}, {self.n}), got {xbar.shape}")
            dev = X[:-1] - xbar[:-1, None, :]
        social = 0.5 * self.q * self.dt * np.einsum("kni,kni->n", dev, dev)
        control = 0.5 * self.r * self.dt * np.einsum("kni,kni->n", U, U)
        terminal = 0.5 * (M * self._distance2(X[-1])).min(axis=1)
        return {"social": social, "control": control, "terminal": terminal}

    def cost(self, X, U, *, mean=None, agent_types=None) -> np.ndarray:
        """(N,) J_i of the discrete game, x̄ the realized mean of the N agents in X (or ``mean``)."""
        parts = self.cost_parts(X, U, mean=mean, agent_types=agent_types)
        return parts["social"] + parts["control"] + parts["terminal"]

    def same_game(self, other) -> bool:
        """Same game by value: dynamics, targets, weights, horizon (a Game never equals a NonuniformGame)."""
        if other is self:
            return True
        if type(other) is not type(self):
            return False
        return all(np.array_equal(getattr(self, f), getattr(other, f)) for f in self._SAME_FIELDS)

    # ------------------------------------------------------------------ validation helpers
    def _check_states(self, X0, name: str = "X0") -> np.ndarray:
        return as_states(X0, name, self.n)

    def _check_step(self, X, U) -> tuple[np.ndarray, np.ndarray]:
        """The arguments of ``step``: X (N, n) states, U (N, m) controls, finite and bounded."""
        X = as_float_view(X, "X", 2)
        if X.shape[1] != self.n:
            raise ValueError(f"X must have shape (N, {self.n}), got {X.shape}")
        U = as_float_view(U, "U", 2)
        if U.shape != (X.shape[0], self.m):
            raise ValueError(f"U must have shape ({X.shape[0]}, {self.m}) (one control per row of X), got {U.shape}")
        return X, U

    def _check_trajectory(self, X, U) -> tuple[np.ndarray, np.ndarray]:
        X = as_float_array(X, "X", ndim=3, bounded=True)
        U = as_float_array(U, "U", ndim=3, bounded=True)
        K = self.steps
        if X.shape[0] != K + 1 or X.shape[2] != self.n:
            raise ValueError(f"X must have shape ({K + 1}, N, {self.n}), got {X.shape}")
        if U.shape != (K, X.shape[1], self.m):
            raise ValueError(f"U must have shape ({K}, {X.shape[1]}, {self.m}), got {U.shape}")
        return X, U


class GameMismatchError(ValueError, TypeError):
    """An equilibrium of a Game given with a NonuniformGame or the reverse (a wrong type and value)."""


def check_same_game(game, other, *, what: str = "equilibrium") -> None:
    """Raise unless ``other`` (the game ``what`` was computed for) equals ``game`` by value.

    :class:`GameMismatchError` (a ValueError and a TypeError) when one is a Game and the other a
    NonuniformGame; ValueError naming both games' parameters otherwise.
    """
    if other is game:
        return
    if type(other) is not type(game):
        raise GameMismatchError(f"{what} was computed for a different game than the one given: a "
                                f"{type(other).__name__}, the game given is a {type(game).__name__}")
    if not game.same_game(other):
        raise ValueError(f"{what} was computed for a different game than the one given (compare A, B, "
                         f"targets, q, r, M, T, steps; {what}.game: {_describe(other)}; game: {_describe(game)})")


def _describe(g) -> str:
    M = g.M.tolist() if isinstance(g.M, np.ndarray) else g.M
    return f"types={g.n_types}, n={g.n}, l={g.l}, q={g.q}, r={g.r}, M={M}, T={g.T}, steps={g.steps}"
