"""Continuous-time formulas of the uniform collective-choice game (paper, sections 2–3).

This module is the continuous-time counterpart of the discrete recursions in ``riccati`` and
``basins``: the discrete game converges to these formulas as dt → 0 (the running cost of the
discrete game is a left Riemann sum, so the error is O(dt) for everything that involves q; the
q = 0 quantities P, R_1, R_2 converge at O(dt²) on the grid, see the tests).

The game (``eq: agents dynamics``, eq. (2) ``eq:sysinde``): ẋ = A x + B u and, for a tracked path x̂,

    J_k(u, x̂, x⁰) = ∫_0^T q/2 |x − x̂|² + r/2 |u|² dt + M/2 |x(T) − p_k|²       (indivi_cost)

Everything is obtained from linear or Riccati ODEs integrated with ``scipy.integrate.solve_ivp``
(DOP853, ``rtol`` = 1e-12 by default; the tests find agreement with closed forms to about 1e-11
relative) and kept as dense (continuous) output:

* Γ(t): Γ̇ − Γ BBᵀ Γ / r + Γ A + Aᵀ Γ + q I = 0, Γ(T) = M I                         (eq. (6a) eq:abd-1)
* Π(t) = Γ(t) BBᵀ / r − Aᵀ and its transition matrix Φ(t, η): ∂_t Φ = Π Φ, Φ(η, η) = I (TM),
  Ψ(η1, η2, η3, η4) = Φ(η1, η2)ᵀ BBᵀ Φ(η3, η4)                                     (exp-psi)
* for a tracked path x̂ and each target k (eq. (6b) eq:abd-2, eq. (6c) eq:abd-3):
  β̇_k = Π β_k + q x̂, β_k(T) = −M p_k;  δ̇_k = β_kᵀ BBᵀ β_k / (2r) − q |x̂|² / 2,
  δ_k(T) = M |p_k|² / 2; the optimal cost-to-go is ½ xᵀΓ(0)x + β_k(0)ᵀx + δ_k(0) and the optimal
  control u = −Bᵀ(Γ x + β_k) / r                                                   (eq. (8) eq:ctr)
* P(t): the Riccati equation with q = 0 (aux_riccati), its closed loop A_P(t) = A − BBᵀP(t)/r,
  R_1(t) = Φ_P(t, 0) and R_2(t) = M/r ∫_0^t Φ_P(t, σ) BBᵀ Φ_P(T, σ)ᵀ dσ (eq:r1r2), so that the
  self-replicating mean path is y_λ(t) = R_1(t) x̄_0 + R_2(t) p_λ (eq:fixpoint).
* basin coefficients (eq. (13) eq:de0, theta1, theta2), basin j being
  {x : β_jkᵀ x ≤ δ_jk + θ_jkᵀ x̄_0 + ξ_jkᵀ p_λ  ∀k}.

Note on Φ_P. ``aux_riccati`` defines Φ_P through ∂_t Φ_P = −(A − BBᵀP/r)ᵀ Φ_P, but the formulas
(eq:r1r2) for R_1, R_2 are the solution of the proof's forward-backward system (``f-b``) only if
Φ_P is the transition matrix of the closed loop A_P = A − BBᵀP/r itself. Here ``Phi_P`` is the
transition matrix of A_P (so eq:r1r2 holds as printed); the matrix of the printed ODE is
Φ_P(T, t)ᵀ as a function of t. The tests check R_1, R_2 against the closed-form minimum-energy
solution (controllability Gramian), which settles the reading.

All solution methods return for a scalar t an (n, n) matrix (or (l, n), (l,) ...), and for a 1-D
array t of length K the stacked (K, ...) array (time on axis 0).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from ._validation import as_matrix, as_scalar, as_split, as_system, as_vector

__all__ = [
    "ContinuousBasinCoefficients",
    "ContinuousGame",
    "ContinuousTracking",
    "from_game",
]

_METHOD = "DOP853"


def _flat(mats: list[np.ndarray]) -> np.ndarray:
    return np.concatenate([m.ravel() for m in mats])


# --------------------------------------------------------------------------- result objects


@dataclass(frozen=True, eq=False)
class ContinuousBasinCoefficients:
    """Basin coefficients of eq. (13) eq:de0, theta1, theta2 (indices [j, k] as in the paper).

    Basin j along the fixed-point path y_λ = R_1 x̄_0 + R_2 p_λ is
    H_j^λ = {x : β_jk·x ≤ δ_jk + θ_jk·x̄_0 + ξ_jk·p_λ  ∀k}, where (∫_T^0 = −∫_0^T)

        β_jk = M Φ(0, T)(p_k − p_j)
        δ_jk = M/2 (|p_k|² − |p_j|²) + M²/(2r) (p_kᵀ S p_k − p_jᵀ S p_j),
               S = ∫_T^0 Ψ(η, T, η, T) dη
        θ_jk = Mq/r (p_j − p_k)ᵀ ∫_T^0 ∫_T^η Ψ(η, T, η, σ) R_1(σ) dσ dη
        ξ_jk = Mq/r (p_j − p_k)ᵀ ∫_T^0 ∫_T^η Ψ(η, T, η, σ) R_2(σ) dσ dη

    (θ_jk and ξ_jk are the row vectors of the paper, stored as length-n arrays).

    Attributes:
        beta: (l, l, n) β_jk.   delta: (l, l) δ_jk.   theta: (l, l, n) θ_jk.   xi: (l, l, n) ξ_jk.
        S: (n, n) the matrix S above (negative semi-definite).
    """

    beta: np.ndarray
    delta: np.ndarray
    theta: np.ndarray
    xi: np.ndarray
    S: np.ndarray

    def rhs(self, xbar0, p_lambda) -> np.ndarray:
        """(l, l) right-hand sides δ_jk + θ_jk·x̄_0 + ξ_jk·p_λ of the basin inequalities."""
        n = self.beta.shape[2]
        xbar0 = as_vector(xbar0, "xbar0", n)
        p_lambda = as_vector(p_lambda, "p_lambda", n)
        return self.delta + self.theta @ xbar0 + self.xi @ p_lambda

    def choice(self, X, xbar0, p_lambda) -> np.ndarray:
        """(N,) basin index of each row of ``X`` (N, n), ties to the lowest index (assum-rule).

        β_jk·x − (δ_jk + θ_jk·x̄_0 + ξ_jk·p_λ) is the cost to p_j minus the cost to p_k, so the
        basin of x is argmin_j of s_j = β_j1·x − (δ_j1 + θ_j1·x̄_0 + ξ_j1·p_λ) (s_1 = 0); this
        avoids testing all l² inequalities with rounding at the boundaries.
        """
        n = self.beta.shape[2]
        X = as_matrix(X, "X", (None, n))
        s = X @ self.beta[:, 0, :].T - self.rhs(xbar0, p_lambda)[:, 0]
        return np.argmin(s, axis=1)


@dataclass(frozen=True, eq=False)
class ContinuousTracking:
    """Solution of the tracking problem (eq. (6b) eq:abd-2, eq. (6c) eq:abd-3) for one path x̂ and all targets.

    Attributes:
        game: the ContinuousGame.
        path: the tracked path, a callable t ↦ x̂(t) of shape (n,).
        solution: dense scipy OdeSolution of the stacked state (β_1 … β_l, δ_1 … δ_l).
    """

    game: ContinuousGame
    path: Callable[[float], np.ndarray]
    solution: object

    def _eval(self, t) -> np.ndarray:
        t = self.game._times(t)
        return self.solution(np.atleast_1d(t)).T  # (K, state)

    def beta(self, t) -> np.ndarray:
        """β_k(t) for all targets: (l, n) for scalar t, (K, l, n) for t of shape (K,)."""
        l, n = self.game.targets.shape
        y = self._eval(t)[:, : l * n].reshape(-1, n, l).transpose(0, 2, 1)
        return y[0] if np.ndim(t) == 0 else y

    def delta(self, t) -> np.ndarray:
        """δ_k(t) for all targets: (l,) for scalar t, (K, l) for t of shape (K,)."""
        l, n = self.game.targets.shape
        y = self._eval(t)[:, l * n :]
        return y[0] if np.ndim(t) == 0 else y

    def cost_to_go(self, x) -> np.ndarray:
        """Optimal costs J*_k = ½ xᵀΓ(0)x + β_k(0)ᵀx + δ_k(0) of every target k (lemma: tracking).

        ``x`` (n,) → (l,); ``x`` (N, n) → (N, l).
        """
        n = self.game.A.shape[0]
        X = np.asarray(x, dtype=float)
        if X.shape[-1:] != (n,) or X.ndim > 2:
            raise ValueError(f"x must have shape ({n},) or (N, {n}), got shape {X.shape}")
        G0, b0, d0 = self.game.gamma(0.0), self.beta(0.0), self.delta(0.0)
        quad = 0.5 * np.einsum("...i,ij,...j->...", X, G0, X)
        return quad[..., None] + X @ b0.T + d0

    def control(self, t: float, x, k: int) -> np.ndarray:
        """Optimal feedback toward target k: u = −Bᵀ(Γ(t) x + β_k(t)) / r, shape (m,) (eq. (8) eq:ctr)."""
        g = self.game
        return -(g.B.T @ (g.gamma(t) @ np.asarray(x, dtype=float) + self.beta(t)[k])) / g.r


# --------------------------------------------------------------------------- the game


@dataclass(frozen=True, eq=False)
class ContinuousGame:
    """The continuous-time uniform collective-choice game and its equilibrium formulas.

    Arguments:
        A: (n, n), B: (n, m) dynamics ẋ = A x + B u (eq: agents dynamics).
        targets: (l, n) destination points p_1 … p_l (rows).
        q >= 0 social weight, r > 0 control weight, M > 0 terminal weight, T > 0 horizon
        (eq. (2) eq:sysinde).
        rtol, atol: tolerances of every ODE solve (DOP853, dense output).

    The solutions are computed lazily on first use and cached. See the module docstring for the
    formulas; each method cites its equation.
    """

    A: np.ndarray
    B: np.ndarray
    targets: np.ndarray
    q: float
    r: float
    M: float
    T: float
    rtol: float = 1e-12
    atol: float = 1e-14

    def __post_init__(self) -> None:
        A, B, targets = as_system(self.A, self.B, self.targets)
        set_ = object.__setattr__
        set_(self, "A", A)
        set_(self, "B", B)
        set_(self, "targets", targets)
        set_(self, "q", as_scalar(self.q, "q", low=0.0))
        for name in ("r", "M", "T", "rtol", "atol"):
            set_(self, name, as_scalar(getattr(self, name), name, low=0.0, low_open=True))

    # ---------------------------------------------------------------- basic quantities

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @cached_property
    def _BBt(self) -> np.ndarray:
        return self.B @ self.B.T

    def _times(self, t) -> np.ndarray:
        arr = np.asarray(t, dtype=float)
        if arr.ndim > 1:
            raise ValueError(f"t must be a scalar or a 1-D array, got shape {arr.shape}")
        slack = 1e-12 * self.T
        if not np.all(np.isfinite(arr)) or np.any(arr < -slack) or np.any(arr > self.T + slack):
            raise ValueError(f"t must lie in [0, T] = [0, {self.T:g}], got {t!r}")
        return np.clip(arr, 0.0, self.T)

    def _eval(self, sol, t, start: int, count: int, shape: tuple[int, ...]) -> np.ndarray:
        tt = self._times(t)
        y = sol(np.atleast_1d(tt))[start : start + count].T.reshape((-1, *shape))
        return y[0] if np.ndim(t) == 0 else y

    def _solve(self, rhs, t_span, y0, **kw):
        res = solve_ivp(rhs, t_span, y0, method=_METHOD, rtol=self.rtol, atol=self.atol,
                        dense_output=True, **kw)
        if not res.success:
            raise RuntimeError(f"ODE solve failed on {t_span}: {res.message}")
        return res.sol

    # ---------------------------------------------------------------- Riccati solutions

    def _riccati(self, q: float):
        """Backward solve of (X, F, S) with Ẋ = X BBᵀX/r − XA − AᵀX − qI, X(T) = M I,
        Ḟ = (X BBᵀ/r − Aᵀ) F, F(T) = I, Ṡ = Fᵀ BBᵀ F, S(T) = 0 (so F(t) = Φ(t, T) of TM and
        S(t) = ∫_T^t Ψ(η, T, η, T) dη)."""
        n, A, BBt, r = self.n, self.A, self._BBt, self.r
        nn = n * n
        qI = q * np.eye(n)

        def rhs(_t, y):
            X = y[:nn].reshape(n, n)
            F = y[nn : 2 * nn].reshape(n, n)
            XB = X @ BBt / r
            dX = XB @ X - X @ A - A.T @ X - qI
            dF = (XB - A.T) @ F
            dS = F.T @ BBt @ F
            return _flat([dX, dF, dS])

        y0 = _flat([self.M * np.eye(n), np.eye(n), np.zeros((n, n))])
        return self._solve(rhs, (self.T, 0.0), y0)

    @cached_property
    def _gamma_sol(self):
        return self._riccati(self.q)

    @cached_property
    def _P_sol(self):
        return self._riccati(0.0)

    def gamma(self, t) -> np.ndarray:
        """Γ(t), solution of eq. (6a) eq:abd-1 with Γ(T) = M I; (n, n) or (K, n, n)."""
        G = self._eval(self._gamma_sol, t, 0, self.n**2, (self.n, self.n))
        return 0.5 * (G + np.swapaxes(G, -1, -2))

    def Pi(self, t) -> np.ndarray:
        """Π(t) = Γ(t) BBᵀ / r − Aᵀ (section separation); (n, n) or (K, n, n)."""
        return self.gamma(t) @ self._BBt / self.r - self.A.T

    def _PhiT(self, t) -> np.ndarray:
        n = self.n
        return self._eval(self._gamma_sol, t, n * n, n * n, (n, n))

    def Phi(self, t, eta) -> np.ndarray:
        """Transition matrix Φ(t, η) of Π (TM): ∂_t Φ(t, η) = Π(t) Φ(t, η), Φ(η, η) = I.

        Computed as Φ(t, T) Φ(η, T)⁻¹; t and η broadcast (scalars or equal-length 1-D arrays).
        """
        return self._PhiT(t) @ np.linalg.inv(self._PhiT(eta))

    def Psi(self, eta1, eta2, eta3, eta4) -> np.ndarray:
        """Ψ(η1, η2, η3, η4) = Φ(η1, η2)ᵀ BBᵀ Φ(η3, η4) (exp-psi)."""
        return np.swapaxes(self.Phi(eta1, eta2), -1, -2) @ self._BBt @ self.Phi(eta3, eta4)

    def P(self, t) -> np.ndarray:
        """P(t) of aux_riccati: Ṗ = −PA − AᵀP + P BBᵀ P / r, P(T) = M I (eq. (6a) eq:abd-1 with q = 0)."""
        P = self._eval(self._P_sol, t, 0, self.n**2, (self.n, self.n))
        return 0.5 * (P + np.swapaxes(P, -1, -2))

    def _G(self, t) -> np.ndarray:
        """Φ_P(T, t)ᵀ (solves Ġ = −A_Pᵀ G, G(T) = I: the matrix printed in aux_riccati)."""
        n = self.n
        return self._eval(self._P_sol, t, n * n, n * n, (n, n))

    def Phi_P(self, t, eta) -> np.ndarray:
        """Transition matrix Φ_P(t, η) of the closed loop A_P(t) = A − BBᵀP(t)/r (aux_riccati;
        see the module note). Computed as Φ_P(T, t)⁻¹ Φ_P(T, η)."""
        return np.linalg.inv(np.swapaxes(self._G(t), -1, -2)) @ np.swapaxes(self._G(eta), -1, -2)

    # ---------------------------------------------------------------- mean path (eq:r1r2)

    @cached_property
    def _R_sol(self):
        """Forward solve Ṙ_1 = A_P R_1, R_1(0) = I; Ṙ_2 = A_P R_2 + M/r BBᵀ Φ_P(T, t)ᵀ, R_2(0) = 0
        (the derivative of eq:r1r2)."""
        n, A, BBt, r, M = self.n, self.A, self._BBt, self.r, self.M
        nn = n * n
        sol = self._P_sol

        def rhs(t, y):
            s = sol(t)
            P = s[:nn].reshape(n, n)
            G = s[nn : 2 * nn].reshape(n, n)
            Acl = A - BBt @ P / r
            R1 = y[:nn].reshape(n, n)
            R2 = y[nn:].reshape(n, n)
            return _flat([Acl @ R1, Acl @ R2 + (M / r) * BBt @ G])

        return self._solve(rhs, (0.0, self.T), _flat([np.eye(n), np.zeros((n, n))]))

    def R1(self, t) -> np.ndarray:
        """R_1(t) = Φ_P(t, 0) (eq:r1r2); (n, n) or (K, n, n)."""
        return self._eval(self._R_sol, t, 0, self.n**2, (self.n, self.n))

    def R2(self, t) -> np.ndarray:
        """R_2(t) = M/r ∫_0^t Φ_P(t, σ) BBᵀ Φ_P(T, σ)ᵀ dσ (eq:r1r2); (n, n) or (K, n, n)."""
        n = self.n
        return self._eval(self._R_sol, t, n * n, n * n, (n, n))

    def p_lambda(self, split) -> np.ndarray:
        """p_λ = Σ_j λ_j p_j for a split λ (l,) of non-negative fractions summing to 1."""
        return as_split(split, self.targets.shape[0]) @ self.targets

    def mean_path(self, xbar0, split, t) -> np.ndarray:
        """y_λ(t) = R_1(t) x̄_0 + R_2(t) p_λ (eq:fixpoint): (n,) or (K, n).

        y_λ is the unique fixed point of T_λ (Lemma 3 (lemma:existance1)): the optimal state of the
        q = 0 LQR from x̄_0 with terminal point p_λ.
        """
        xbar0 = as_vector(xbar0, "xbar0", self.n)
        p = self.p_lambda(split)
        return self.R1(t) @ xbar0 + self.R2(t) @ p

    # ---------------------------------------------------------------- tracking (eq. (6b) eq:abd-2, -3)

    def tracking(self, path, times=None, kind: str = "cubic") -> ContinuousTracking:
        """Solve eq. (6b) eq:abd-2 and eq. (6c) eq:abd-3 backward for every target, tracking the path x̂.

        Arguments:
            path: a callable t ↦ x̂(t) (shape (n,)), or samples (K+1, n) of x̂ at ``times``.
            times: (K+1,) increasing sample times covering [0, T]; default the uniform grid
                t_k = k T / K.
            kind: interpolation of samples, "cubic" (not-a-knot spline) or "linear". "linear"
                has a kink at every sample, where the adaptive solver must shrink its steps:
                it is markedly slower for many samples.

        β_k(T) = −M p_k, δ_k(T) = M |p_k|² / 2.  Explicitly (eq. (11) eq:beta)
        β_k(t) = −M Φ(t, T) p_k + q ∫_T^t Φ(t, σ) x̂(σ) dσ.
        """
        n = self.n
        func = self._path_callable(path, times, kind)
        l = self.targets.shape[0]
        ln = l * n
        BBt, r, q = self._BBt, self.r, self.q
        gsol = self._gamma_sol
        nn = n * n

        def rhs(t, y):
            G = gsol(t)[:nn].reshape(n, n)
            Pi = G @ BBt / r - self.A.T
            beta = y[:ln].reshape(n, l)
            xh = func(t)
            dbeta = Pi @ beta + q * xh[:, None]
            ddelta = 0.5 / r * np.einsum("ik,ij,jk->k", beta, BBt, beta) - 0.5 * q * (xh @ xh)
            return np.concatenate([dbeta.ravel(), ddelta])

        y0 = np.concatenate([(-self.M * self.targets.T).ravel(),
                             0.5 * self.M * np.einsum("ki,ki->k", self.targets, self.targets)])
        sol = self._solve(rhs, (self.T, 0.0), y0)
        return ContinuousTracking(game=self, path=func, solution=sol)

    def _path_callable(self, path, times, kind):
        n = self.n
        if callable(path):
            x0 = np.asarray(path(0.0), dtype=float)
            if x0.shape != (n,):
                raise ValueError(f"path(t) must return shape ({n},), got shape {x0.shape}")
            return lambda t: np.asarray(path(t), dtype=float)
        X = as_matrix(path, "path", (None, n))
        K1 = X.shape[0]
        if K1 < 2:
            raise ValueError(f"path must have at least 2 samples, got shape {X.shape}")
        if times is None:
            ts = np.linspace(0.0, self.T, K1)
        else:
            ts = np.array(times, dtype=float)
            if ts.shape != (K1,):
                raise ValueError(f"times must have shape ({K1},), got shape {ts.shape}")
            if np.any(np.diff(ts) <= 0):
                raise ValueError("times must be strictly increasing")
            if ts[0] > 1e-12 * self.T or ts[-1] < self.T * (1 - 1e-12):
                raise ValueError(f"times must cover [0, T] = [0, {self.T:g}], got "
                                 f"[{ts[0]:g}, {ts[-1]:g}]")
        if kind == "cubic":
            if K1 < 4:
                raise ValueError(f"kind='cubic' needs at least 4 samples, got {K1}")
            spline = CubicSpline(ts, X, axis=0)
            return lambda t: spline(t)
        if kind == "linear":
            return lambda t: np.array([np.interp(t, ts, X[:, i]) for i in range(n)])
        raise ValueError(f"kind must be 'cubic' or 'linear', got {kind!r}")

    # ---------------------------------------------------------------- basins (eq. (13) eq:de0, theta)

    @cached_property
    def _basin_sol(self):
        """Backward solve, from W_i(T) = 0, C_i(T) = 0 (i = 1, 2), of
        Ẇ_i = Π W_i + R_i,  Ċ_i = Φ(η, T)ᵀ BBᵀ W_i, so that W_i(η) = ∫_T^η Φ(η, σ) R_i(σ) dσ and
        C_i(0) = ∫_T^0 ∫_T^η Ψ(η, T, η, σ) R_i(σ) dσ dη."""
        n, BBt, r = self.n, self._BBt, self.r
        nn = n * n
        gsol, Rsol = self._gamma_sol, self._R_sol

        def rhs(t, y):
            g = gsol(t)
            G = g[:nn].reshape(n, n)
            F = g[nn : 2 * nn].reshape(n, n)
            R = Rsol(t)
            R1 = R[:nn].reshape(n, n)
            R2 = R[nn:].reshape(n, n)
            Pi = G @ BBt / r - self.A.T
            W1 = y[:nn].reshape(n, n)
            W2 = y[nn : 2 * nn].reshape(n, n)
            FB = F.T @ BBt
            return _flat([Pi @ W1 + R1, Pi @ W2 + R2, FB @ W1, FB @ W2])

        return self._solve(rhs, (self.T, 0.0), np.zeros(4 * nn))

    def basin_coefficients(self) -> ContinuousBasinCoefficients:
        """β_jk, δ_jk (eq. (13) eq:de0), θ_jk (theta1), ξ_jk (theta2); see ContinuousBasinCoefficients."""
        n, M, r, q = self.n, self.M, self.r, self.q
        nn = n * n
        p = self.targets
        g0 = self._gamma_sol(0.0)
        F0 = g0[nn : 2 * nn].reshape(n, n)
        S = g0[2 * nn :].reshape(n, n)
        S = 0.5 * (S + S.T)
        b0 = self._basin_sol(0.0)
        C1 = b0[2 * nn : 3 * nn].reshape(n, n)
        C2 = b0[3 * nn :].reshape(n, n)
        dp = p[None, :, :] - p[:, None, :]  # dp[j, k] = p_k − p_j
        beta = M * dp @ F0.T
        e = 0.5 * M * np.einsum("ki,ki->k", p, p) + 0.5 * M**2 / r * np.einsum(
            "ki,ij,kj->k", p, S, p)
        delta = e[None, :] - e[:, None]
        theta = -(M * q / r) * dp @ C1
        xi = -(M * q / r) * dp @ C2
        for a in (beta, delta, theta, xi, S):
            a.setflags(write=False)
        return ContinuousBasinCoefficients(beta=beta, delta=delta, theta=theta, xi=xi, S=S)


def from_game(game, **kwargs) -> ContinuousGame:
    """Build the ContinuousGame of a discrete ``equilibrium.Game`` (or any object with attributes
    A, B, targets, q, r, M, T); ``kwargs`` go to ContinuousGame (rtol, atol)."""
    missing = [a for a in ("A", "B", "targets", "q", "r", "M", "T") if not hasattr(game, a)]
    if missing:
        raise TypeError(f"game must have attributes A, B, targets, q, r, M, T; missing {missing}")
    return ContinuousGame(A=game.A, B=game.B, targets=game.targets, q=game.q, r=game.r,
                          M=game.M, T=game.T, **kwargs)
