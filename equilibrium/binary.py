"""The binary choice case (l = 2): uniqueness tests and the multiplicity region S(Σ0).

Basin 1 along the fixed-point paths is the half-space (eq. (12) eq:dae with eq:fixpoint)

    β_12ᵀ x ≤ δ_12 + θ_12ᵀ x̄_0 + ξ_12ᵀ p_λ,     p_λ = p_2 + α (p_1 − p_2),  λ = (α, 1 − α),

so the threshold moves with α at the rate s = ξ_12ᵀ(p_1 − p_2):

* s ≥ 0: positive feedback (more agents at p_1 attract more); a finite population always has a
  fixed point (Theorem 5 (``theorem:fixed1``) (2)), possibly several;
* s < 0: at most one fixed point for finite N (Theorem 5 (``theorem:fixed1``) (3)) and exactly one
  for distributions (Theorem 6 (``lemma:existance11``) (iii), stated there for s ≤ 0).

For x⁰ ~ N(μ_0, Σ_0), with σ² = β_12ᵀ Σ_0 β_12, F_s(α)_1 = Φ((δ_12 + θ_12ᵀμ_0 + ξ_12ᵀp_2 + α s −
β_12ᵀμ_0)/σ), whose slope in α is at most s/(σ√(2π)). Theorem ``Flat``: the fixed point is unique
if σ² ≥ s²/(2π), or if μ_0 ∉ S(Σ_0) = {μ : (β_12 − θ_12)ᵀ μ ∈ (a(Σ_0), b(Σ_0))} with

    a = δ_12 + ξ_12ᵀp_2 − √(2σ²) √(log s − ½ log(2πσ²)),
    b = δ_12 + ξ_12ᵀp_1 + √(2σ²) √(log s − ½ log(2πσ²)).

Inside S(Σ_0) several fixed points may exist (they need not). Everything here uses the exact
discrete-time coefficients of :attr:`Game.basins`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import special

from .populations import Gaussian


@dataclass(frozen=True, eq=False)
class BinaryAnalysis:
    """Binary-choice quantities of a game and (optionally) a Gaussian initial distribution.

    Attributes:
        beta12, theta12, xi12: (n,) coefficients of basin 1 (eq. (13) eq:de0, theta1, theta2).
        delta12: the constant δ_12.
        slope: s = ξ_12ᵀ(p_1 − p_2), the sign that decides Theorems fixed1 and existance11(iii).
        sigma2: β_12ᵀ Σ_0 β_12 (None without a covariance).
        flat: σ² ≥ s²/(2π), condition 1 of Theorem ``Flat`` (None without a covariance).
        a, b: the ends of the interval defining S(Σ_0), or None when S(Σ_0) is empty
            (s ≤ 0 or condition 1 holds).
    """

    beta12: np.ndarray
    delta12: float
    theta12: np.ndarray
    xi12: np.ndarray
    slope: float
    p1: np.ndarray
    p2: np.ndarray
    sigma2: float | None = None
    a: float | None = None
    b: float | None = None

    @property
    def flat(self) -> bool | None:
        if self.sigma2 is None:
            return None
        return self.slope <= 0 or self.sigma2 >= self.slope**2 / (2 * np.pi)

    @property
    def normal(self) -> np.ndarray:
        """(n,) the direction (β_12 − θ_12) whose projection of μ_0 defines S(Σ_0)."""
        return self.beta12 - self.theta12

    def in_S(self, mu0) -> bool:
        """Whether μ_0 lies in the multiplicity region S(Σ_0) (never, if it is empty)."""
        if self.a is None:
            return False
        v = float(self.normal @ np.asarray(mu0, dtype=float))
        return self.a < v < self.b

    def unique_guaranteed(self, mu0=None) -> bool:
        """True when a theorem guarantees a unique distribution fixed point.

        Theorem 6 (``lemma:existance11``) (iii) (s ≤ 0) or Theorem ``Flat`` (σ² ≥ s²/(2π), or
        μ_0 ∉ S(Σ_0)); ``mu0`` is needed for the last test.
        """
        if self.slope <= 0:
            return True
        if self.sigma2 is None:
            return False
        if self.flat:
            return True
        return mu0 is not None and not self.in_S(mu0)

    def fs1(self, alpha, mu0) -> np.ndarray:
        """Closed form of F_s(α, 1−α)_1 for N(μ_0, Σ_0) (requires σ² > 0)."""
        if not self.sigma2:
            raise ValueError("fs1 needs a non-degenerate projected variance sigma2 > 0")
        mu0 = np.asarray(mu0, dtype=float)
        alpha = np.asarray(alpha, dtype=float)
        thr = self.delta12 + self.theta12 @ mu0 + self.xi12 @ self.p2 + alpha * self.slope
        return special.ndtr((thr - self.beta12 @ mu0) / np.sqrt(self.sigma2))


def binary_analysis(game, population: Gaussian | None = None) -> BinaryAnalysis:
    """Compute :class:`BinaryAnalysis` for a two-target ``game`` and optional Gaussian ``population``.

    ``game`` is a discrete :class:`~equilibrium.game.Game` (exact coefficients of the simulated
    game) or a :class:`~equilibrium.continuous.ContinuousGame` (the paper's formulas). The
    covariance of ``population`` defines σ² and S(Σ_0); its mean is not used (S is a region of
    means).
    """
    l = game.targets.shape[0]
    if l != 2:
        raise ValueError(f"binary_analysis needs a game with l = 2 targets, got l = {l}")
    bc = game.basins if hasattr(game, "basins") else game.basin_coefficients()
    p1, p2 = game.targets
    beta12 = bc.beta[0, 1].copy()
    theta12 = bc.theta[0, 1].copy()
    xi12 = bc.xi[0, 1].copy()
    delta12 = float(bc.delta[0, 1])
    slope = float(xi12 @ (p1 - p2))
    sigma2 = a = b = None
    if population is not None:
        if not isinstance(population, Gaussian):
            raise TypeError(f"population must be a Gaussian, got {type(population).__name__}")
        if population.n != game.targets.shape[1]:
            raise ValueError(f"population has dimension {population.n}, the game has n = {game.targets.shape[1]}")
        sigma2 = float(beta12 @ population.cov @ beta12)
        if slope > 0 and sigma2 < slope**2 / (2 * np.pi):
            if sigma2 > 0:
                width = np.sqrt(2 * sigma2) * np.sqrt(np.log(slope) - 0.5 * np.log(2 * np.pi * sigma2))
            else:  # the limit σ → 0 of the width is 0
                width = 0.0
            a = float(delta12 + xi12 @ p2 - width)
            b = float(delta12 + xi12 @ p1 + width)
    return BinaryAnalysis(beta12=beta12, delta12=delta12, theta12=theta12, xi12=xi12, slope=slope,
                          p1=p1.copy(), p2=p2.copy(), sigma2=sigma2, a=a, b=b)
