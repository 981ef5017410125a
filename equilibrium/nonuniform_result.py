"""What the nonuniform solver returns (section 5): the equilibrium and the per-path statistics.

Kept apart from :mod:`equilibrium.nonuniform` (the game) so that the solver
(:mod:`equilibrium.nonuniform_solver`) can build them without importing the game module back.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ._validation import as_choice, as_index, as_states
from .result import Equilibrium

__all__ = ["BasinStatistics", "NonuniformEquilibrium", "NonuniformTracking", "PathCoefficients"]


@dataclass(frozen=True, eq=False)
class PathCoefficients:
    """Cost-to-go coefficients and optimal-state offsets of every type for one tracked path.

    Attributes:
        beta: (types, l, n) β_{j,0}^θ(x̂).  delta: (types, l) δ_{j,0}^θ(x̂).
        offsets: (types, l, K+1, n) o_j^θ(t; x̂).
        Ox: per type, per group: Omap x̂ ((K+1) n,) (internal, for the Jacobian).
    """

    beta: np.ndarray
    delta: np.ndarray
    offsets: np.ndarray


@dataclass(frozen=True, eq=False)
class BasinStatistics:
    """Per-type basin probabilities and moments of the initial states for one tracked path.

    Attributes:
        prob: (types, l) P_θ(D_j^θ) (within-type fractions; rows sum to 1).
        first: (types, l, n) E_θ[x0 1_{D_j^θ}].
        second: (types, l, n, n) E_θ[x0 x0ᵀ 1_{D_j^θ}], or None when not requested (Gaussian
            populations compute them with the quadric method, also for half-space types).
        error: (types,) absolute error estimate of the numerical quadric method (0: exact).
        methods: per type, how the statistics were computed.
    """

    prob: np.ndarray
    first: np.ndarray
    second: np.ndarray | None
    error: np.ndarray
    methods: tuple


@dataclass(frozen=True, eq=False)
class NonuniformTracking:
    """Tracking solution of every type and target for one path x̂ (type on axis 0).

    Attributes (K steps, T types):
        path: (K+1, n) x̂.
        Gamma: (T, K+1, l, n, n) Γ_{j,k}^θ.
        gain: (T, K, l, m, n) feedback gains K_{j,k}^θ.
        beta: (T, K+1, l, n) β_{j,k}^θ.
        delta: (T, K+1, l) δ_{j,k}^θ.
        feedforward: (T, K, l, m) f_{j,k}^θ, so u_k = −K_{j,k}^θ x_k − f_{j,k}^θ (eq. (31) eq:ctrinit).

    Unlike the uniform :class:`~equilibrium.riccati.TrackingSolution`, gains and feedforwards
    carry a type axis first: index them with the agents' types and choices,
    ``gain[agent_types, k, choice]`` (N, m, n), ``feedforward[agent_types, k, choice]`` (N, m).
    """

    path: np.ndarray
    Gamma: np.ndarray
    gain: np.ndarray
    beta: np.ndarray
    delta: np.ndarray
    feedforward: np.ndarray



@dataclass(frozen=True, eq=False)
class NonuniformEquilibrium(Equilibrium):
    """A fixed point x̂ = G_p(x̂) of the nonuniform game and everything needed to play it.

    Same surface as :class:`~equilibrium.result.Equilibrium` (``split``, ``mean_path``, ``xbar0``,
    ``residual``, ``social_cost``, ``counts``, ``stability``, ``method``, ``choice``, ``control``,
    ``rollout``, ``cost_to_go``, ``anticipated_cost``, ``tracking``), plus:

    Attributes:
        split: (l,) overall split Σ_θ w_θ split_by_type[θ] (Empirical: counts / N exactly).
        split_by_type: (types, l) fraction of each type's agents choosing each target (rows sum
            to 1; a type with no agents in an Empirical population has a row of NaN).
        counts_by_type: (types, l) integer counts (Empirical), else None.
        agent_types: (N,) the Empirical population's agent types, else None.
        weights: (types,) the type weights used (Empirical: N_θ / N).
        residual: |G_p(x̂) − x̂|_∞.
        stability: spectral radius of the Jacobian of G_p at x̂ (< 1: locally attracting under
            Picard iteration x̂ ← G_p(x̂)); None for Empirical populations.
        iterations: Newton iterations (Gaussian) or best-response rounds (Empirical).

    Agent types: ``choice``, ``cost_to_go``, ``control`` and ``rollout`` take ``agent_types``
    ((N,) ints). If omitted: all agents are type 0 in a single-type game; for an Empirical
    equilibrium, the population's own ``agent_types`` are used when the number of rows matches
    the population size (the rows are taken to be the population's agents, in order); otherwise
    a ValueError asks for them.
    """

    split_by_type: np.ndarray | None = None
    counts_by_type: np.ndarray | None = None
    agent_types: np.ndarray | None = None
    weights: np.ndarray | None = None
    iterations: int = 0

    @cached_property
    def tracking(self) -> NonuniformTracking:
        """Per-type, per-target β, δ, gains and feedforwards tracking x̂ (eq. (32a) eq:abd-1init – eq. (32c)
        eq:abd-3init)."""
        return self.game.track(self.mean_path)

    @property
    def typed_tracking(self) -> NonuniformTracking:
        """:attr:`tracking` (already with the type axis first; :mod:`equilibrium.protocol`)."""
        return self.tracking

    @cached_property
    def _coef(self) -> PathCoefficients:
        return self.game.coefficients(self.mean_path)

    @property
    def closed_loop_affine(self) -> tuple[np.ndarray, np.ndarray]:
        """(Φ (T, l, K+1, n, n), o (T, l, K+1, n)): x_k = Φ_j^θ(k) x_0 + o_j^θ(k; x̂) for an agent of type θ
        in basin j (``game.closed_loop_transitions`` and the offsets of ``game.coefficients``)."""
        return self.game.closed_loop_transitions, self._coef.offsets

    def cost_to_go(self, X0, *, agent_types=None) -> np.ndarray:
        """(N, l) V_j^{θ_i}(x_i) = ½xᵀΓ_{j,0}^θx + β_{j,0}^θᵀx + δ_{j,0}^θ."""
        X0 = self.game._check_states(X0)
        return self.game._values(X0, self._types(agent_types, X0.shape[0]), self._coef)

    def choice(self, X0, *, agent_types=None) -> np.ndarray:
        """(N,) target picked by each agent (argmin_j V_j^{θ_i}, ties → lowest index; eq. (33) eq:daeinit)."""
        return np.argmin(self.cost_to_go(X0, agent_types=agent_types), axis=1)

    def anticipated_cost(self, X0, *, agent_types=None) -> np.ndarray:
        """(N,) cost each agent expects when the population mean is exactly x̂."""
        return np.min(self.cost_to_go(X0, agent_types=agent_types), axis=1)

    def control(self, k: int, X, *, choice, agent_types=None) -> np.ndarray:
        """(N, m) equilibrium control u = −K_{j,k}^θ x − f_{j,k}^θ (eq. (31) eq:ctrinit), θ: agent_types, j: choice."""
        k = as_index(k, "k", self.game.steps)
        X = as_states(X, "X", self.game.n)
        a = self._types(agent_types, X.shape[0])
        return self._control(k, X, as_choice(choice, X.shape[0], self.game.l), a)

    def _control(self, k: int, X: np.ndarray, choice: np.ndarray, agent_types: np.ndarray) -> np.ndarray:
        """:meth:`control` of checked arguments."""
        a, ch = agent_types, choice
        tr = self.tracking
        return -np.einsum("nij,nj->ni", tr.gain[a, k, ch], X) - tr.feedforward[a, k, ch]

    def __repr__(self) -> str:
        stab = "" if self.stability is None else f", stability={self.stability:.3g}"
        sbt = np.array2string(self.split_by_type, precision=4).replace("\n", "")
        return (f"NonuniformEquilibrium(split={np.array2string(self.split, precision=4)}, split_by_type={sbt}, "
                f"social_cost={self.social_cost:.6g}, residual={self.residual:.2e}{stab}, method={self.method!r})")
