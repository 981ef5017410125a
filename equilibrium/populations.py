"""Initial-state populations: a finite one with known states, Gaussians and Gaussian mixtures.

A population provides what the split maps need:

* ``mean`` (n,): x̄_0 (Empirical) or μ_0 (distributions), the start of the mean path y_λ;
* ``basin_probabilities(basins, split)`` (…, l): F(λ)/N for Empirical (exact counting,
  finite-population map of eq:finiteop) or F_s(λ) for distributions (section 4);
* ``expected_min(values)``: the population average of min_j (½xᵀΓx + b_jᵀx + d_j), the social
  cost used to select among equilibria;
* ``sample(size, rng)`` for distributions.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ._validation import _to_float, as_float_array, as_psd, as_size, as_vector
from .basins import BasinCoefficients
from .gaussian_polytope import StandardPolytope


@dataclass(frozen=True, eq=False)
class Empirical:
    """A finite population whose initial states X0 (N, n) everyone knows (section 3)."""

    X0: np.ndarray

    def __post_init__(self):
        X0 = as_float_array(self.X0, "X0", ndim=2, bounded=True)
        if X0.shape[0] < 1:
            raise ValueError(f"X0 must hold at least one agent, got shape {X0.shape}")
        object.__setattr__(self, "X0", X0)

    @property
    def n(self) -> int:
        return self.X0.shape[1]

    @property
    def size(self) -> int:
        return self.X0.shape[0]

    @cached_property
    def mean(self) -> np.ndarray:
        m = self.X0.mean(axis=0)
        m.setflags(write=False)
        return m

    def counts(self, basins: BasinCoefficients, split: np.ndarray) -> np.ndarray:
        """F(λ): the number of agents in each basin (eq:finiteop); ``split`` (..., l) → ints."""
        split = np.asarray(split, dtype=float)
        c = basins.offsets(self.mean, split)  # (..., l)
        Z = self.X0 @ basins.w.T  # (N, l)
        choice = np.argmin(Z + c[..., None, :], axis=-1)  # (..., N)
        l = basins.w.shape[0]
        return np.stack([(choice == j).sum(axis=-1) for j in range(l)], axis=-1)

    def basin_probabilities(self, basins: BasinCoefficients, split: np.ndarray) -> np.ndarray:
        return self.counts(basins, split) / self.size

    def expected_min(self, Gamma0: np.ndarray, b: np.ndarray, d: np.ndarray) -> float:
        v = 0.5 * np.einsum("ni,ij,nj->n", self.X0, Gamma0, self.X0)[:, None] + self.X0 @ b.T + d
        return float(np.mean(v.min(axis=1)))


@dataclass(frozen=True, eq=False)
class Gaussian:
    """The initial distribution N(mean, cov), cov symmetric positive semi-definite (section 4)."""

    mean: np.ndarray
    cov: np.ndarray

    def __post_init__(self):
        mean = as_vector(self.mean, "mean", bounded=True)
        object.__setattr__(self, "mean", mean)
        cov = _to_float(self.cov, "cov")
        cov = cov if cov.ndim else cov * np.eye(mean.size)
        object.__setattr__(self, "cov", as_psd(cov, "cov", mean.size))

    @property
    def n(self) -> int:
        return self.mean.size

    @cached_property
    def factor(self) -> np.ndarray:
        """(n, ρ) L with LLᵀ = cov, ρ = rank(cov) (eigendecomposition; handles singular cov)."""
        vals, vecs = np.linalg.eigh(self.cov)
        tol = 1e-12 * max(1.0, float(vals.max(initial=0.0)))
        keep = vals > tol
        L = vecs[:, keep] * np.sqrt(vals[keep])
        L.setflags(write=False)
        return L

    def sample(self, size: int, rng: np.random.Generator) -> np.ndarray:
        """(size, n) i.i.d. draws, using only the generator passed in."""
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        size = as_size(size)
        z = rng.standard_normal((size, self.factor.shape[1]))
        return self.mean + z @ self.factor.T

    def _cells(self, basins: BasinCoefficients) -> list[tuple[np.ndarray, StandardPolytope]]:
        """Per basin j: the (l−1) constraint indices and the standardized polytope."""
        cache = self.__dict__.setdefault("_cell_cache", {})
        key = id(basins)
        if key not in cache:
            l = basins.w.shape[0]
            cells = []
            for j in range(l):
                others = np.array([k for k in range(l) if k != j], dtype=int)
                A = (basins.w[j] - basins.w[others]) @ self.factor  # (l-1, ρ)
                cells.append((others, StandardPolytope(A)))
            cache.clear()
            cache[key] = (basins, cells)
        return cache[key][1]

    def _rhs(self, basins: BasinCoefficients, split: np.ndarray, j: int, others: np.ndarray,
             xbar0: np.ndarray | None):
        """Right-hand sides of basin j's constraints in standardized coordinates.

        ``xbar0`` is the population mean entering the scores (this Gaussian's mean unless it is a
        mixture component).
        """
        c = basins.offsets(self.mean if xbar0 is None else xbar0, split)  # (..., l)
        return c[..., others] - c[..., [j]] - (basins.w[j] - basins.w[others]) @ self.mean

    def basin_probabilities(self, basins: BasinCoefficients, split: np.ndarray,
                            xbar0: np.ndarray | None = None) -> np.ndarray:
        """F_s(λ): the probability of each basin, a Gaussian polytope probability (section 4)."""
        split = np.asarray(split, dtype=float)
        cells = self._cells(basins)
        return np.stack(
            [poly.prob(self._rhs(basins, split, j, others, xbar0)) for j, (others, poly) in enumerate(cells)],
            axis=-1,
        )

    def basin_moments(self, basins: BasinCoefficients, split: np.ndarray,
                      xbar0: np.ndarray | None = None):
        """(P_j, E[x 1_{D_j}]) for a single split: shapes (l,), (l, n)."""
        split = np.asarray(split, dtype=float)
        cells = self._cells(basins)
        P = np.empty(len(cells))
        M1 = np.empty((len(cells), self.n))
        for j, (others, poly) in enumerate(cells):
            b = self._rhs(basins, split, j, others, xbar0)
            P[j] = poly.prob(b)
            M1[j] = self.mean * P[j] + self.factor @ poly.first_moment(b)
        return P, M1

    def expected_min(self, Gamma0, b, d, basins: BasinCoefficients, split,
                     xbar0: np.ndarray | None = None) -> float:
        """E min_j (½xᵀΓ0x + b_jᵀx + d_j) with the minimizer given by the basins at ``split``."""
        P, M1 = self.basin_moments(basins, split, xbar0)
        quad = 0.5 * (np.trace(Gamma0 @ self.cov) + self.mean @ Gamma0 @ self.mean)
        return float(quad + np.sum(M1 * b) + P @ d)


@dataclass(frozen=True, eq=False)
class GaussianMixture:
    """Σ_c weights_c N(means_c, covs_c); F_s is the weighted sum of the components' F_s."""

    weights: np.ndarray
    means: np.ndarray
    covs: np.ndarray

    def __post_init__(self):
        w = as_vector(self.weights, "weights")
        if np.any(w < 0) or not np.isclose(w.sum(), 1.0, atol=1e-12):
            raise ValueError(f"weights must be non-negative and sum to 1, got {w}")
        means = as_float_array(self.means, "means", ndim=2, bounded=True)
        if means.shape[0] != w.size:
            raise ValueError(f"means must have shape ({w.size}, n), got {means.shape}")
        covs = _to_float(self.covs, "covs")
        if covs.shape != (w.size, means.shape[1], means.shape[1]):
            raise ValueError(f"covs must have shape {(w.size, means.shape[1], means.shape[1])}, "
                             f"got {covs.shape}")
        comps = tuple(Gaussian(m, c) for m, c in zip(means, covs, strict=True))
        object.__setattr__(self, "weights", w)
        object.__setattr__(self, "means", means)
        object.__setattr__(self, "covs", np.stack([c.cov for c in comps]))
        object.__setattr__(self, "components", comps)

    @property
    def n(self) -> int:
        return self.means.shape[1]

    @cached_property
    def mean(self) -> np.ndarray:
        m = self.weights @ self.means
        m.setflags(write=False)
        return m

    @cached_property
    def cov(self) -> np.ndarray:
        d = self.means - self.mean
        c = np.einsum("c,cij->ij", self.weights, self.covs) + np.einsum("c,ci,cj->ij", self.weights, d, d)
        c.setflags(write=False)
        return c

    def sample(self, size: int, rng: np.random.Generator) -> np.ndarray:
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        size = as_size(size)
        comp = rng.choice(self.weights.size, size=size, p=self.weights)
        z = rng.standard_normal((size, self.n))
        out = np.empty((size, self.n))
        for c, g in enumerate(self.components):  # loop over components, not agents
            sel = comp == c
            out[sel] = g.mean + z[sel, : g.factor.shape[1]] @ g.factor.T
        return out

    def basin_probabilities(self, basins: BasinCoefficients, split: np.ndarray) -> np.ndarray:
        return sum(w * g.basin_probabilities(basins, split, xbar0=self.mean)
                   for w, g in zip(self.weights, self.components, strict=True))

    def expected_min(self, Gamma0, b, d, basins: BasinCoefficients, split) -> float:
        return float(sum(w * g.expected_min(Gamma0, b, d, basins, split, xbar0=self.mean)
                         for w, g in zip(self.weights, self.components, strict=True)))


Population = Empirical | Gaussian | GaussianMixture
