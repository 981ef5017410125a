"""Discrete-time Riccati recursions of the collective-choice game.

The discrete game (docs/conventions.md §1) has stage cost ``dt·(q/2|x-x̂_k|² + r/2|u|²)``,
terminal cost ``M/2|x_K - p_j|²`` and dynamics ``x_{k+1} = Ad x_k + Bd u_k``. With
``Qd = q·dt`` and ``Rd = r·dt·I_m`` the value function of the tracking problem towards target j is
``V_k^j(x) = ½ xᵀΓ_k x + β_k^jᵀ x + δ_k^j`` (discrete form of Lemma 1 (``lemma: tracking``)) where

    S_k   = Rd + Bdᵀ Γ_{k+1} Bd,      K_k = S_k⁻¹ Bdᵀ Γ_{k+1} Ad,      Acl_k = Ad − Bd K_k
    Γ_k   = Qd I + Adᵀ Γ_{k+1} Acl_k,                                   Γ_K = M I   (eq. (6a) eq:abd-1)
    β_k^j = −Qd x̂_k + Acl_kᵀ β_{k+1}^j,                                β_K^j = −M p_j   (eq. (6b) eq:abd-2)
    δ_k^j = Qd/2 |x̂_k|² + δ_{k+1}^j − ½ β_{k+1}^jᵀ W_k β_{k+1}^j,       δ_K^j = M/2 |p_j|²  (eq. (6c) eq:abd-3)

with ``W_k = Bd S_k⁻¹ Bdᵀ``; the optimal control is ``u_k = −K_k x_k − k_k^j`` with feedforward
``k_k^j = S_k⁻¹ Bdᵀ β_{k+1}^j`` (eq. (8) eq:ctr). Γ and K do not depend on the target (one Riccati recursion
shared by all targets). The same recursion with q = 0 gives P_k of ``aux_riccati``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _readonly(*arrays: np.ndarray) -> None:
    for a in arrays:
        a.setflags(write=False)


@dataclass(frozen=True, eq=False)
class RiccatiGains:
    """Solution of the discrete Riccati recursion (eq. (6a) eq:abd-1, or aux_riccati when q = 0).

    Attributes (K = number of steps):
        Gamma: (K+1, n, n) Γ_k, with Γ_K = M I.
        K: (K, m, n) feedback gains, u_k = −K_k x_k − k_k.
        SinvBT: (K, m, n) S_k⁻¹ Bdᵀ, maps β_{k+1} to the feedforward k_k.
        Acl: (K, n, n) closed-loop matrices Ad − Bd K_k.
        W: (K, n, n) Bd S_k⁻¹ Bdᵀ.
    """

    Gamma: np.ndarray
    K: np.ndarray
    SinvBT: np.ndarray
    Acl: np.ndarray
    W: np.ndarray


def riccati_gains(Ad: np.ndarray, Bd: np.ndarray, Qd: float, Rd: float, M: float,
                  steps: int) -> RiccatiGains:
    """Backward Riccati recursion Γ_k (see the module docstring) for ``steps`` steps."""
    n, m = Bd.shape
    Gamma = np.empty((steps + 1, n, n))
    K = np.empty((steps, m, n))
    SinvBT = np.empty((steps, m, n))
    Acl = np.empty((steps, n, n))
    W = np.empty((steps, n, n))
    G = M * np.eye(n)
    Gamma[steps] = G
    eye_m = np.eye(m)
    for k in range(steps - 1, -1, -1):
        S = Rd * eye_m + Bd.T @ G @ Bd
        S = 0.5 * (S + S.T)
        cho = np.linalg.cholesky(S)
        SinvBT[k] = np.linalg.solve(cho.T, np.linalg.solve(cho, Bd.T))
        K[k] = SinvBT[k] @ G @ Ad
        Acl[k] = Ad - Bd @ K[k]
        W[k] = Bd @ SinvBT[k]
        G = Qd * np.eye(n) + Ad.T @ G @ Acl[k]
        G = 0.5 * (G + G.T)
        Gamma[k] = G
    _readonly(Gamma, K, SinvBT, Acl, W)
    return RiccatiGains(Gamma=Gamma, K=K, SinvBT=SinvBT, Acl=Acl, W=W)


@dataclass(frozen=True, eq=False)
class TrackingSolution:
    """Affine and scalar parts of the tracking value functions for one path x̂ and all targets.

    Attributes:
        path: (K+1, n) the tracked path x̂ (x̂_K enters no cost; kept for plotting).
        beta: (K+1, l, n) β_k^j (eq. (6b) eq:abd-2).
        delta: (K+1, l) δ_k^j (eq. (6c) eq:abd-3).
        feedforward: (K, l, m) k_k^j = S_k⁻¹ Bdᵀ β_{k+1}^j, so u_k = −K_k x_k − k_k^j (eq. (8) eq:ctr).
    """

    path: np.ndarray
    beta: np.ndarray
    delta: np.ndarray
    feedforward: np.ndarray


def track(gains: RiccatiGains, path: np.ndarray, targets: np.ndarray, Qd: float,
          M: float | np.ndarray) -> TrackingSolution:
    """Backward recursions for β_k^j, δ_k^j (module docstring) tracking ``path`` (K+1, n).

    ``M`` may be a scalar or an (l,) vector of per-target terminal weights (section 5).
    """
    steps = gains.K.shape[0]
    l, n = targets.shape
    Mv = np.broadcast_to(np.asarray(M, dtype=float), (l,))
    beta = np.empty((steps + 1, l, n))
    delta = np.empty((steps + 1, l))
    ff = np.empty((steps, l, gains.K.shape[1]))
    b = -Mv[:, None] * targets
    d = 0.5 * Mv * np.einsum("ji,ji->j", targets, targets)
    beta[steps], delta[steps] = b, d
    for k in range(steps - 1, -1, -1):
        xk = path[k]
        ff[k] = b @ gains.SinvBT[k].T
        d = 0.5 * Qd * (xk @ xk) + d - 0.5 * np.einsum("ji,ik,jk->j", b, gains.W[k], b)
        b = -Qd * xk[None, :] + b @ gains.Acl[k]
        beta[k], delta[k] = b, d
    _readonly(beta, delta, ff)
    return TrackingSolution(path=path, beta=beta, delta=delta, feedforward=ff)


@dataclass(frozen=True, eq=False)
class MeanPathMap:
    """The self-replicating mean path y_λ = R1_k x̄_0 + R2_k p_λ (eq:fixpoint, eq:r1r2).

    y_λ is the optimal state of the q = 0 LQR from x̄_0 with terminal point p_λ (Lemma
    Lemma 3 (``lemma:existance1``)), computed with the q = 0 Riccati matrices P_k (aux_riccati).

    Attributes:
        P: (K+1, n, n) P_k.
        R1, R2: (K+1, n, n).
        gains: the q = 0 RiccatiGains.
    """

    P: np.ndarray
    R1: np.ndarray
    R2: np.ndarray
    gains: RiccatiGains

    def path(self, xbar0: np.ndarray, p_lambda: np.ndarray) -> np.ndarray:
        """(K+1, n) y_λ for initial mean ``xbar0`` (n,) and mean target ``p_lambda`` (n,)."""
        return self.R1 @ xbar0 + self.R2 @ p_lambda


def mean_path_map(Ad: np.ndarray, Bd: np.ndarray, Rd: float, M: float, steps: int) -> MeanPathMap:
    """Affine structure of the fixed-point path (Lemma 3 (``lemma:existance1``), discrete time).

    With the q = 0 gains, the costate feedforward is g_k = G_k p with G_K = −M I and
    G_k = Acl_kᵀ G_{k+1}; the optimal state obeys y_{k+1} = Acl_k y_k − Bd S_k⁻¹ Bdᵀ G_{k+1} p,
    so R1_{k+1} = Acl_k R1_k, R2_{k+1} = Acl_k R2_k − Bd S_k⁻¹ Bdᵀ G_{k+1}, R1_0 = I, R2_0 = 0.
    """
    n = Ad.shape[0]
    g0 = riccati_gains(Ad, Bd, 0.0, Rd, M, steps)
    G = np.empty((steps + 1, n, n))
    G[steps] = -M * np.eye(n)
    for k in range(steps - 1, -1, -1):
        G[k] = g0.Acl[k].T @ G[k + 1]
    R1 = np.empty((steps + 1, n, n))
    R2 = np.empty((steps + 1, n, n))
    R1[0], R2[0] = np.eye(n), np.zeros((n, n))
    for k in range(steps):
        R1[k + 1] = g0.Acl[k] @ R1[k]
        R2[k + 1] = g0.Acl[k] @ R2[k] - Bd @ g0.SinvBT[k] @ G[k + 1]
    _readonly(R1, R2)
    return MeanPathMap(P=g0.Gamma, R1=R1, R2=R2, gains=g0)
