"""A mean-field equilibrium: the split λ, the path x̂ it sustains, and the feedback laws.

Given a fixed point λ of F (Empirical) or F_s (distributions), the anticipated mean path is
x̂ = y_λ = R1 x̄_0 + R2 p_λ (Theorem 4 (``theorem:fixedl``), Theorem 6 (``lemma:existance11``)), every agent
picks the target of its basin (eq. (7) eq:da) and applies u_k = −K_k x_k − k_k^j (eq. (8) eq:ctr).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ._validation import as_choice, as_index, as_states
from .protocol import TypedTracking
from .riccati import TrackingSolution


@dataclass(frozen=True, eq=False)
class Equilibrium:
    """One fixed point of the split map and everything needed to play it.

    Attributes:
        game: the :class:`~equilibrium.game.Game`.
        population: the population it was computed for (Empirical, Gaussian, GaussianMixture).
        split: (l,) λ, fractions summing to 1 (Empirical: counts / N exactly).
        mean_path: (K+1, n) x̂ = y_λ.
        xbar0: (n,) the population mean x̄_0 (or μ_0) the path starts from.
        residual: max_j |F(λ)_j − λ_j| (0 for an Empirical fixed point found by exact counting).
        social_cost: population-average optimal cost (sections 3–4), the selection criterion.
        counts: (l,) integer counts for Empirical populations, else None.
        stability: spectral radius of the Jacobian of F_s on the simplex at λ (< 1: stable under
            best-response iteration λ ← F_s(λ)); None for Empirical populations.
        method: how it was found.
    """

    game: object
    population: object
    split: np.ndarray
    mean_path: np.ndarray
    xbar0: np.ndarray
    residual: float
    social_cost: float = float("nan")
    counts: np.ndarray | None = None
    stability: float | None = None
    method: str = ""
    info: dict = field(default_factory=dict)

    #: the Empirical population's agents' types (nonuniform equilibria); None for a uniform game
    agent_types = None

    def _types(self, agent_types, N: int) -> np.ndarray:
        """(N,) the agents' types: ``agent_types``, else the equilibrium's own (an Empirical population
        of N agents), else type 0 of a single-type game (:mod:`equilibrium.protocol`)."""
        if agent_types is None and self.agent_types is not None and N == self.agent_types.size:
            return self.agent_types
        return self.game.check_agent_types(agent_types, N)

    @cached_property
    def tracking(self) -> TrackingSolution:
        """β_k^j, δ_k^j and feedforwards k_k^j for tracking x̂ (Lemma 1 (lemma: tracking))."""
        return self.game.track(self.mean_path)

    @cached_property
    def typed_tracking(self) -> TypedTracking:
        """:attr:`tracking` with a type axis first (one type; gains broadcast over the targets;
        ``Game.typed_track``)."""
        return self.game._typed(self.tracking)

    @cached_property
    def closed_loop_affine(self) -> tuple[np.ndarray, np.ndarray]:
        """(Φ (T, l, K+1, n, n), o (T, l, K+1, n)), read-only: an agent of type θ in basin j playing the
        equilibrium's law from x_0 is at x_k = Φ_j^θ(k) x_0 + o_j^θ(k) (:mod:`equilibrium.protocol`).

        One type here: x_{k+1} = Acl_k x_k − Bd k_k^j (eq. (8) eq:ctr), so Φ(k) = Acl_{k−1} ⋯ Acl_0 is the same
        for every target (broadcast over j, no copy) and o_j(k) = g^j_k with g^j_0 = 0.
        """
        game = self.game
        K, n, l = game.steps, game.n, game.l
        G = game.gains
        ff = self.tracking.feedforward
        Phi = np.empty((K + 1, n, n))
        g = np.empty((K + 1, l, n))
        Phi[0], g[0] = np.eye(n), 0.0
        for k in range(K):
            Phi[k + 1] = G.Acl[k] @ Phi[k]
            g[k + 1] = g[k] @ G.Acl[k].T - ff[k] @ game.Bd.T
        off = np.ascontiguousarray(np.swapaxes(g, 0, 1))[None]
        Phi.setflags(write=False)
        off.setflags(write=False)
        return np.broadcast_to(Phi, (1, l, K + 1, n, n)), off

    def choice(self, X0, *, agent_types=None) -> np.ndarray:
        """(N,) index of the target each initial state picks when tracking x̂ (ties → lowest)."""
        X0 = self.game._check_states(X0)
        self._types(agent_types, X0.shape[0])
        return self.game.basins.choice(X0, self.xbar0, self.split)

    def cost_to_go(self, X0, *, agent_types=None) -> np.ndarray:
        """(N, l) optimal tracking cost of each target: ½xᵀΓ_0x + β_0^jᵀx + δ_0^j."""
        X0 = self.game._check_states(X0)
        self._types(agent_types, X0.shape[0])
        G0 = self.game.gains.Gamma[0]
        tr = self.tracking
        quad = 0.5 * np.einsum("ni,ij,nj->n", X0, G0, X0)
        return quad[:, None] + X0 @ tr.beta[0].T + tr.delta[0][None, :]

    def anticipated_cost(self, X0, *, agent_types=None) -> np.ndarray:
        """(N,) cost each agent expects when the population mean is exactly x̂."""
        return self.cost_to_go(X0, agent_types=agent_types)[np.arange(len(X0)), self.choice(X0)]

    def control(self, k: int, X, *, choice, agent_types=None) -> np.ndarray:
        """(N, m) equilibrium control at step k: u = −K_k x − k_k^{choice} (eq. (8) eq:ctr)."""
        game = self.game
        k = as_index(k, "k", game.steps)
        X = as_states(X, "X", game.n)
        a = self._types(agent_types, X.shape[0])
        return self._control(k, X, as_choice(choice, X.shape[0], game.l), a)

    def _control(self, k: int, X: np.ndarray, choice: np.ndarray, agent_types: np.ndarray) -> np.ndarray:
        """:meth:`control` of checked arguments (one type: ``agent_types`` unused)."""
        return -X @ self.game.gains.K[k].T - self.tracking.feedforward[k, choice]

    def rollout(self, X0, *, choice=None, agent_types=None) -> tuple[np.ndarray, np.ndarray]:
        """Every agent plays its equilibrium feedback law from X0 (N, n).

        Returns:
            X: (K+1, N, n) states, U: (K, N, m) controls.
        """
        game = self.game
        X0 = game._check_states(X0)
        a = self._types(agent_types, X0.shape[0])
        K, N = game.steps, X0.shape[0]
        ch = self.choice(X0, agent_types=a) if choice is None else as_choice(choice, N, game.l)
        X = np.empty((K + 1, N, game.n))
        U = np.empty((K, N, game.m))
        X[0] = X0
        for k in range(K):
            U[k] = self._control(k, X[k], ch, a)  # arguments checked once, above
            X[k + 1] = game._step(X[k], U[k], a)
        return X, U

    def __repr__(self) -> str:
        stab = "" if self.stability is None else f", stability={self.stability:.3g}"
        return (f"Equilibrium(split={np.array2string(self.split, precision=4)}, "
                f"social_cost={self.social_cost:.6g}, residual={self.residual:.2e}{stab}, "
                f"method={self.method!r})")


@dataclass(frozen=True)
class Coverage:
    """How the starts of a multi-start search spread over the fixed points it found.

    Attributes:
        n_starts: number of starts run.
        n_reached: starts that ended at a fixed point (the others failed or cycled).
        hits: per returned fixed point (in the list's order), how many starts reached it.
        missed_probability: Good–Turing estimate f₁ / n_reached (f₁: fixed points reached by
            exactly one start) of the chance that one more start would reach a fixed point not
            in the list; 1.0 when no start reached any. A heuristic (the starts are a lattice,
            not a random sample): 0 does not certify that the list is complete.
    """

    n_starts: int
    n_reached: int
    hits: tuple
    missed_probability: float

    @classmethod
    def from_hits(cls, n_starts: int, hits) -> Coverage:
        hits = tuple(int(h) for h in hits)
        reached = sum(hits)
        f1 = sum(1 for h in hits if h == 1)
        return cls(n_starts=int(n_starts), n_reached=reached, hits=hits,
                   missed_probability=f1 / reached if reached else 1.0)

    def __str__(self) -> str:
        return (f"{self.n_reached} of {self.n_starts} starts reached a fixed point, hits per fixed point "
                f"{list(self.hits)}, Good-Turing estimate of a missed one {self.missed_probability:.2g}")


class Equilibria(list):
    """The list of fixed points found (sorted by social cost), with a solver report.

    Attributes:
        message: what was searched and found.
        n_evaluations: number of split-map evaluations.
        method: the search method.
        complete: True when the search is exhaustive (the list holds every fixed point), False
            when it is not (a scan or multi-start search: every returned point is a fixed point,
            but one may have been missed).
        coverage: :class:`Coverage` of a multi-start search, else None.
    """

    def __init__(self, items, *, method: str, message: str, n_evaluations: int, complete: bool,
                 coverage: Coverage | None = None):
        super().__init__(items)
        self.method = method
        self.message = message
        self.n_evaluations = n_evaluations
        self.complete = complete
        self.coverage = coverage
