"""Basins of attraction as half-spaces and the affine split map (eq. (7) eq:da, eq. (13) eq:de0, theta1, theta2).

Substituting the fixed-point path y_λ = R1 x̄_0 + R2 p_λ (eq:fixpoint) into the tracking value
functions, the target-dependent part of agent x's cost-to-go towards p_j is the *score*

    s_j(x; x̄_0, λ) = w_jᵀ x + e_j + h^θ_jᵀ x̄_0 + h^ξ_jᵀ p_λ,        p_λ = Σ_k λ_k p_k,

and the agent picks argmin_j s_j (ties → lowest index, Assumption ``assum-rule``). In the
discrete game (``riccati`` module notation; Φ_K = I, Φ_k = Acl_kᵀ Φ_{k+1}; C^i_K = 0,
C^i_k = −Qd R_i,k + Acl_kᵀ C^i_{k+1}):

    w_j  = −M Φ_0 p_j,
    e_j  = ½ p_jᵀ (M I − M² Σ_k Φ_{k+1}ᵀ W_k Φ_{k+1}) p_j,
    h^θ_j = M Σ_k C^1_{k+1}ᵀ W_k Φ_{k+1} p_j,    h^ξ_j = M Σ_k C^2_{k+1}ᵀ W_k Φ_{k+1} p_j.

Hence basin j is the intersection of half-spaces of eq. (12) eq:dae, with the paper's coefficients

    β_jk = w_j − w_k = M Φ_0 (p_k − p_j),  δ_jk = e_k − e_j,  θ_jk = h^θ_k − h^θ_j,  ξ_jk = h^ξ_k − h^ξ_j,

    D_j = {x : β_jkᵀ x ≤ δ_jk + θ_jkᵀ x̄_0 + ξ_jkᵀ p_λ  ∀k}.

One evaluation of the split map after this precomputation costs O(l n) per agent (or one
Gaussian polytope probability per target), independent of the number of steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .riccati import MeanPathMap, RiccatiGains


@dataclass(frozen=True, eq=False)
class BasinCoefficients:
    """Half-space description of the basins along the fixed-point paths.

    Attributes (l targets, n states):
        targets: (l, n).
        w: (l, n) score slopes w_j.
        e: (l,) constant score parts e_j.
        h_theta: (l, n) rows h^θ_j (coefficient of x̄_0).
        h_xi: (l, n) rows h^ξ_j (coefficient of p_λ).
        beta, delta, theta, xi: the paper's β_jk (l,l,n), δ_jk (l,l), θ_jk (l,l,n), ξ_jk (l,l,n).
    """

    targets: np.ndarray
    w: np.ndarray
    e: np.ndarray
    h_theta: np.ndarray
    h_xi: np.ndarray

    @property
    def beta(self) -> np.ndarray:
        return self.w[:, None, :] - self.w[None, :, :]

    @property
    def delta(self) -> np.ndarray:
        return self.e[None, :] - self.e[:, None]

    @property
    def theta(self) -> np.ndarray:
        return self.h_theta[None, :, :] - self.h_theta[:, None, :]

    @property
    def xi(self) -> np.ndarray:
        return self.h_xi[None, :, :] - self.h_xi[:, None, :]

    @property
    def split_gain(self) -> np.ndarray:
        """(l, l) G with G[j, k] = h^ξ_j · p_k, so the offsets are affine in λ: c = c0 + G λ."""
        return self.h_xi @ self.targets.T

    def offsets(self, xbar0: np.ndarray, split: np.ndarray) -> np.ndarray:
        """Score offsets c_j(λ) = e_j + h^θ_j·x̄_0 + h^ξ_j·p_λ; ``split`` (..., l) → (..., l)."""
        return self.e + self.h_theta @ xbar0 + np.asarray(split) @ self.split_gain.T

    def scores(self, X: np.ndarray, xbar0: np.ndarray, split: np.ndarray) -> np.ndarray:
        """(N, l) scores s_j(x_i) for initial states ``X`` (N, n)."""
        return X @ self.w.T + self.offsets(xbar0, split)

    def choice(self, X: np.ndarray, xbar0: np.ndarray, split: np.ndarray) -> np.ndarray:
        """(N,) chosen target: argmin_j s_j(x_i), ties to the lowest index (assum-rule)."""
        return np.argmin(self.scores(X, xbar0, split), axis=1)


def basin_coefficients(gains: RiccatiGains, mpm: MeanPathMap, targets: np.ndarray, Qd: float,
                       M: float) -> BasinCoefficients:
    """Compute the score coefficients (module docstring) from the two Riccati solutions."""
    steps, n = gains.Acl.shape[0], gains.Acl.shape[1]
    phi = np.eye(n)
    c1 = np.zeros((n, n))
    c2 = np.zeros((n, n))
    E = np.zeros((n, n))
    Ht = np.zeros((n, n))
    Hx = np.zeros((n, n))
    # walk k = K-1 … 0; at loop entry phi = Φ_{k+1}, c1 = C1_{k+1}, c2 = C2_{k+1}
    for k in range(steps - 1, -1, -1):
        Wphi = gains.W[k] @ phi
        E += phi.T @ Wphi
        Ht += c1.T @ Wphi
        Hx += c2.T @ Wphi
        A_t = gains.Acl[k].T
        phi = A_t @ phi
        c1 = -Qd * mpm.R1[k] + A_t @ c1
        c2 = -Qd * mpm.R2[k] + A_t @ c2
    E = M * np.eye(n) - M**2 * E
    w = -M * targets @ phi.T
    e = 0.5 * np.einsum("ji,ik,jk->j", targets, E, targets)
    h_theta = M * targets @ Ht.T
    h_xi = M * targets @ Hx.T
    for a in (w, e, h_theta, h_xi):
        a.setflags(write=False)
    return BasinCoefficients(targets=targets, w=w, e=e, h_theta=h_theta, h_xi=h_xi)
