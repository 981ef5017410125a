"""The discrete-time collective-choice game (docs/conventions.md §1).

Continuous time (eq: agents dynamics, eq. (2) eq:sysinde):
    dx_i/dt = A x_i + B u_i,
    J_i = ∫_0^T q/2 |x_i − x̄|² + r/2 |u_i|² dt + M/2 min_j |x_i(T) − p_j|².

Discrete time, the game every part of the project simulates and measures: dt = T/steps,
(Ad, Bd) the exact zero-order-hold discretization of (A, B),
    x_{i,k+1} = Ad x_{i,k} + Bd u_{i,k},                           k = 0 … K−1,
    J_i = Σ_k dt (q/2 |x_{i,k} − x̄_k|² + r/2 |u_{i,k}|²) + M/2 min_j |x_{i,K} − p_j|²,
with x̄_k the mean over all N agents, agent i included.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.linalg import expm

from ._validation import as_float_array, as_scalar, as_split, as_system
from .basins import BasinCoefficients, basin_coefficients
from .protocol import GameProtocol, TypeArrays, TypedTracking
from .riccati import (
    MeanPathMap,
    RiccatiGains,
    TrackingSolution,
    mean_path_map,
    riccati_gains,
    track,
)


class UncontrollableWarning(UserWarning):
    """(A, B) is not controllable: Lemma ``contr`` (agents reach the targets) may fail."""


def controllability_rank(A: np.ndarray, B: np.ndarray) -> int:
    """Rank of the Kalman controllability matrix [B, AB, …, A^{n−1}B] (SVD, relative tol 1e-10)."""
    n = A.shape[0]
    blocks = [B]
    for _ in range(n - 1):
        blocks.append(A @ blocks[-1])
    C = np.hstack(blocks)
    sv = np.linalg.svd(C, compute_uv=False)
    return int(np.sum(sv > 1e-10 * max(sv[0], 1e-300)))


def warn_if_uncontrollable(A: np.ndarray, B: np.ndarray, who: str = "(A, B)", stacklevel: int = 4) -> None:
    """Emit :class:`UncontrollableWarning` naming ``who`` if (A, B) is not controllable."""
    rank = controllability_rank(A, B)
    n = A.shape[0]
    if rank < n:
        warnings.warn(f"{who} is not controllable (controllability rank {rank} < n = {n}); Lemma 'contr' does not "
                      "apply: agents may not reach the targets", UncontrollableWarning, stacklevel=stacklevel)


def zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretization: expm([[A, B], [0, 0]] dt) = [[Ad, Bd], [0, I]]."""
    n, m = B.shape
    blk = np.zeros((n + m, n + m))
    blk[:n, :n], blk[:n, n:] = A, B
    E = expm(blk * dt)
    return E[:n, :n].copy(), E[:n, n:].copy()


@dataclass(frozen=True, eq=False)
class Game(GameProtocol):
    """The exact discrete-time collective-choice game (the one-type case of :mod:`equilibrium.protocol`).

    Args:
        A: (n, n) drift matrix. A scalar is a 1×1 system.
        B: (n, m) input matrix.
        targets: (l, n) destinations p_1 … p_l (l ≥ 1).
        q: weight of the social term, q ≥ 0.
        r: control weight, r > 0.
        M: terminal weight, M > 0.
        T: horizon, T > 0.
        steps: number of control steps K ≥ 1; dt = T/K.
        check_controllable: if (A, B) is not controllable, emit an
            :class:`UncontrollableWarning` (the game is still solved exactly; only Lemma ``contr``,
            reaching the targets for large M, needs controllability).
    """

    A: np.ndarray
    B: np.ndarray
    targets: np.ndarray
    q: float = 1.0
    r: float = 1.0
    M: float = 50.0
    T: float = 1.0
    steps: int = 100
    check_controllable: bool = True

    def __post_init__(self):
        A, B, targets = as_system(self.A, self.B, self.targets)
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "targets", targets)
        object.__setattr__(self, "q", as_scalar(self.q, "q", low=0.0))
        object.__setattr__(self, "r", as_scalar(self.r, "r", low=0.0, low_open=True))
        object.__setattr__(self, "M", as_scalar(self.M, "M", low=0.0, low_open=True))
        object.__setattr__(self, "T", as_scalar(self.T, "T", low=0.0, low_open=True))
        object.__setattr__(self, "steps", as_scalar(self.steps, "steps", low=1, integer=True))
        if self.check_controllable:
            warn_if_uncontrollable(A, B)

    # ------------------------------------------------------------------ discretization
    @cached_property
    def _zoh(self) -> tuple[np.ndarray, np.ndarray]:
        Ad, Bd = zoh(self.A, self.B, self.dt)
        Ad.setflags(write=False)
        Bd.setflags(write=False)
        return Ad, Bd

    # ------------------------------------------------------------------ Riccati solutions
    @cached_property
    def gains(self) -> RiccatiGains:
        """The tracking Riccati recursion Γ_k (eq. (6a) eq:abd-1), shared by all targets."""
        return riccati_gains(self.Ad, self.Bd, self.q * self.dt, self.r * self.dt, self.M, self.steps)

    @cached_property
    def mean_path_map(self) -> MeanPathMap:
        """R1, R2 of the fixed-point path y_λ = R1 x̄_0 + R2 p_λ (eq:fixpoint)."""
        return mean_path_map(self.Ad, self.Bd, self.r * self.dt, self.M, self.steps)

    @cached_property
    def basins(self) -> BasinCoefficients:
        """β_jk, δ_jk, θ_jk, ξ_jk of the basins along fixed-point paths (eq. (13) eq:de0, theta1/2)."""
        return basin_coefficients(self.gains, self.mean_path_map, self.targets, self.q * self.dt,
                                  self.M)

    def track(self, path) -> TrackingSolution:
        """β_k^j, δ_k^j and feedforwards for tracking ``path`` (K+1, n) (Lemma 1 (lemma: tracking))."""
        path = as_float_array(path, "path", ndim=2, bounded=True)
        if path.shape != (self.steps + 1, self.n):
            raise ValueError(f"path must have shape ({self.steps + 1}, {self.n}), got {path.shape}")
        return track(self.gains, path, self.targets, self.q * self.dt, self.M)

    def typed_track(self, path) -> TypedTracking:
        """:meth:`track` with a type axis first (one type; gains broadcast over the targets): the layout of
        :meth:`NonuniformGame.track <equilibrium.nonuniform.NonuniformGame.track>` (:mod:`equilibrium.protocol`)."""
        return self._typed(self.track(path))

    def _typed(self, tr: TrackingSolution) -> TypedTracking:
        G = self.gains
        K, l, n, m = self.steps, self.l, self.n, self.m
        return TypedTracking(path=tr.path, Gamma=np.broadcast_to(G.Gamma[None, :, None], (1, K + 1, l, n, n)),
                             gain=np.broadcast_to(G.K[None, :, None], (1, K, l, m, n)), beta=tr.beta[None],
                             delta=tr.delta[None], feedforward=tr.feedforward[None])

    def mean_path(self, xbar0, split) -> np.ndarray:
        """(K+1, n) the fixed-point path y_λ for initial mean x̄_0 and split λ (eq:fixpoint)."""
        split = self._check_split(split)
        xbar0 = self._check_state(xbar0, "xbar0")
        return self.mean_path_map.path(xbar0, split @ self.targets)

    # ------------------------------------------------------------------ types (one)
    n_types = 1

    @property
    def weights(self) -> np.ndarray:
        """(1,) the single type's weight."""
        return np.ones(1)

    @cached_property
    def type_arrays(self) -> TypeArrays:
        """The single type: Ad[None], Bd[None], M (1, l) (:mod:`equilibrium.protocol`)."""
        out = TypeArrays(self.Ad[None], self.Bd[None], np.full((1, self.l), float(self.M)))
        out.M.setflags(write=False)
        return out

    def _terminal_weights(self, agent_types: np.ndarray):
        return self.M

    def step(self, X, U, *, agent_types=None) -> np.ndarray:
        """One step of the dynamics for the whole population: X (N, n), U (N, m) → (N, n)."""
        X, U = self._check_step(X, U)
        self.check_agent_types(agent_types, X.shape[0])  # one type: None or all 0
        return self._step(X, U)

    def _step(self, X: np.ndarray, U: np.ndarray, agent_types=None) -> np.ndarray:
        """:meth:`step` of checked arguments (internal loops over k)."""
        return X @ self.Ad.T + U @ self.Bd.T

    # ------------------------------------------------------------------ equilibria
    def fixed_points(self, population, *, agent_types=None, **options):
        """Every fixed point of the split map, sorted by social cost (ascending).

        See :func:`equilibrium.fixed_points.fixed_points` for the methods and options.
        ``agent_types``: protocol argument (None or all 0: the game has one type).
        """
        from .fixed_points import fixed_points

        self.check_agent_types(agent_types, np.size(agent_types))
        return fixed_points(self, population, **options)

    # ------------------------------------------------------------------ validation helpers
    def _check_split(self, split) -> np.ndarray:
        return as_split(split, self.l)

    def _check_state(self, x, name: str) -> np.ndarray:
        x = as_float_array(x, name, ndim=1, bounded=True)
        if x.shape != (self.n,):
            raise ValueError(f"{name} must have shape ({self.n},), got {x.shape}")
        return x
