"""Gaussian probability and first moment of a polyhedron {z : A z ≤ b}, z ~ N(0, I_d).

This is what F_s needs (section 4): under x ~ N(μ, Σ) the basin D_j is an intersection of l − 1
half-spaces, i.e. the value of a multivariate normal CDF of dimension l − 1. The constraint matrix
A is fixed per basin while b moves with the split λ, so the class precomputes everything that
depends on A and evaluates batches of b.

Methods, chosen from the rank r of A (rows normalized to unit length) and the number m of rows:

* r = 0: every row is zero; the event is deterministic.
* r = 1: all rows are ±u: an interval for t = uᵀz ~ N(0, 1); exact with ``ndtr``.
* r = 2, m = 2: the bivariate normal CDF Φ₂(h, k; ρ) in closed form through Owen's T function
  (Owen 1956), exact to rounding.
* r = 2, m > 2: a polygon; P = ∫ φ(t) [Φ(U(t)) − Φ(L(t))]₊ dt over a coordinate t of the plane,
  with U, L piecewise linear; adaptive Gauss–Kronrod (``scipy.integrate.quad``) with the kinks as
  break points, absolute tolerance 1e-13.
* r ≥ 3, m = r: Genz's algorithm (``scipy.stats.multivariate_normal.cdf``) with abseps 1e-10
  (a randomized quasi-Monte Carlo method; its error estimate is below 1e-8 here).
* r ≥ 3, m > r: randomized quasi-Monte Carlo (scrambled Sobol, 2^18 points); the standard error
  is about 1e-4 or less and is reported by :meth:`StandardPolytope.prob_with_error`.

The first moment E[z 1{Az ≤ b}] uses Tallis' identity (divergence theorem):
E[z 1_S] = −Σ_k a_k φ(b_k) P(A_{−k} z ≤ b_{−k} | a_kᵀ z = b_k), the conditional being again a
polytope probability, of one rank less.
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy import integrate, special, stats

_SQRT_2PI = np.sqrt(2.0 * np.pi)


def _phi(x):
    return np.exp(-0.5 * np.square(x)) / _SQRT_2PI


def bivariate_normal_cdf(h, k, rho: float) -> np.ndarray:
    """Φ₂(h, k; ρ) = P(X ≤ h, Y ≤ k) for standard normals of correlation ρ, |ρ| < 1.

    Owen (1956): Φ₂ = ½Φ(h) + ½Φ(k) − T(h, a_h) − T(k, a_k) − β with
    a_h = (k − ρh)/(h√(1−ρ²)), a_k = (h − ρk)/(k√(1−ρ²)), β = ½ if hk < 0 or (hk = 0 and
    h + k < 0), else 0; T(0, ±∞) is the limit ±¼ used when h or k is 0.
    """
    h, k = np.broadcast_arrays(np.asarray(h, dtype=float), np.asarray(k, dtype=float))
    s = np.sqrt(1.0 - rho * rho)
    out = np.empty(h.shape)
    fin = np.isfinite(h) & np.isfinite(k)
    # infinite limits: Φ₂(∞, k) = Φ(k), Φ₂(−∞, k) = 0.
    inf_case = ~fin
    if np.any(inf_case):
        hh, kk = h[inf_case], k[inf_case]
        val = np.where(hh == np.inf, special.ndtr(kk), 0.0)
        val = np.where(kk == np.inf, np.where(hh == np.inf, 1.0, special.ndtr(hh)), val)
        val = np.where((hh == -np.inf) | (kk == -np.inf), 0.0, val)
        out[inf_case] = val
    if np.any(fin):
        hh, kk = h[fin], k[fin]
        with np.errstate(divide="ignore", invalid="ignore"):
            ah = np.where(hh != 0, (kk - rho * hh) / (hh * s), np.inf * np.sign(kk - rho * hh))
            ak = np.where(kk != 0, (hh - rho * kk) / (kk * s), np.inf * np.sign(hh - rho * kk))
        th = _owens_t(hh, ah)
        tk = _owens_t(kk, ak)
        beta = np.where((hh * kk < 0) | ((hh * kk == 0) & (hh + kk < 0)), 0.5, 0.0)
        val = 0.5 * special.ndtr(hh) + 0.5 * special.ndtr(kk) - th - tk - beta
        out[fin] = np.clip(val, 0.0, 1.0)
    return out


def _owens_t(h: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Owen's T(h, a), with T(h, ±∞) = ±½Φ(−|h|) and T(h, 0) = 0 (a = nan means 0/0 → 0)."""
    a = np.where(np.isnan(a), 0.0, a)
    inf = np.isinf(a)
    out = np.empty(np.shape(h))
    out[~inf] = special.owens_t(h[~inf], a[~inf])
    out[inf] = np.sign(a[inf]) * 0.5 * special.ndtr(-np.abs(h[inf]))
    return out


class StandardPolytope:
    """P(A z ≤ b) and E[z 1{A z ≤ b}] for z ~ N(0, I_d), A fixed, b batched.

    Args:
        A: (m, d) constraint matrix. Zero rows are allowed (the row holds iff b ≥ 0).
        rank_tol: relative singular-value threshold for the rank decision.
    """

    def __init__(self, A: np.ndarray, rank_tol: float = 1e-10):
        A = np.atleast_2d(np.asarray(A, dtype=float))
        self.m, self.d = A.shape
        norms = np.linalg.norm(A, axis=1)
        scale = max(norms.max(initial=0.0), 1e-300)
        self.zero_rows = norms <= rank_tol * scale
        self.norms = np.where(self.zero_rows, 1.0, norms)
        self.U = A / self.norms[:, None]
        self.U[self.zero_rows] = 0.0
        live = ~self.zero_rows
        Ul = self.U[live]
        if Ul.shape[0] == 0:
            self.rank = 0
        else:
            sv = np.linalg.svd(Ul, compute_uv=False)
            self.rank = int(np.sum(sv > rank_tol * sv[0]))
        self.live = live
        self.n_live = int(live.sum())
        if self.rank == 1:
            _, _, vt = np.linalg.svd(Ul)
            u = vt[0]
            self.signs = np.sign(Ul @ u)
        elif self.rank == 2:
            _, _, vt = np.linalg.svd(Ul)
            self.basis = vt[:2]  # (2, d) orthonormal basis of the row space
            self.U2 = Ul @ self.basis.T  # (m_live, 2) unit rows in plane coordinates
            if self.n_live == 2:
                self.rho = float(np.clip(Ul[0] @ Ul[1], -1.0, 1.0))
        elif self.rank >= 3:
            self.corr = Ul @ Ul.T
            self.Vbasis = np.linalg.svd(Ul)[2][: self.rank]
            self.Ur = Ul @ self.Vbasis.T
        self.method = self._method_name()

    def _method_name(self) -> str:
        if self.rank == 0:
            return "deterministic"
        if self.rank == 1:
            return "interval (exact)"
        if self.rank == 2:
            return "bivariate Owen's T (exact)" if self.n_live == 2 else "polygon quadrature"
        return "Genz (scipy)" if self.n_live == self.rank else "quasi-Monte Carlo"

    # ------------------------------------------------------------------ probability
    def prob(self, b) -> np.ndarray:
        """P(A z ≤ b) for ``b`` of shape (..., m)."""
        return self.prob_with_error(b)[0]

    def prob_with_error(self, b) -> tuple[np.ndarray, np.ndarray]:
        """Probability and an absolute error estimate (0 for the exact methods)."""
        b = np.asarray(b, dtype=float)
        if b.shape[-1] != self.m:
            raise ValueError(f"b must have last dimension {self.m}, got shape {b.shape}")
        shape = b.shape[:-1]
        bf = b.reshape(-1, self.m)
        ok = np.all(bf[:, self.zero_rows] >= 0.0, axis=1) if self.zero_rows.any() else None
        bn = (bf / self.norms)[:, self.live]
        err = np.zeros(bf.shape[0])
        if self.rank == 0:
            p = np.ones(bf.shape[0])
        elif self.rank == 1:
            p = self._interval(bn)
        elif self.rank == 2 and self.n_live == 2:
            p = bivariate_normal_cdf(bn[:, 0], bn[:, 1], self.rho)
        elif self.rank == 2:
            p = np.array([self._polygon(row) for row in bn])
        elif self.n_live == self.rank:
            p = np.array([self._genz(row) for row in bn])
            err[:] = 1e-8
        else:
            out = [self._qmc(row) for row in bn]
            p = np.array([o[0] for o in out])
            err = np.array([o[1] for o in out])
        if ok is not None:
            p = np.where(ok, p, 0.0)
        return p.reshape(shape), err.reshape(shape)

    def _interval(self, bn: np.ndarray) -> np.ndarray:
        up = np.where(self.signs > 0, bn, np.inf).min(axis=1)
        lo = np.where(self.signs < 0, -bn, -np.inf).max(axis=1)
        return np.where(up > lo, special.ndtr(up) - special.ndtr(lo), 0.0)

    def _polygon(self, bn: np.ndarray) -> float:
        """Rank-2 polygon: integrate over t = first plane coordinate (see module docstring)."""
        U = self.U2
        a1, a2 = U[:, 0], U[:, 1]
        vert = np.abs(a2) <= 1e-13
        # constraints with a2 == 0 bound t directly
        t_hi, t_lo = np.inf, -np.inf
        for j in np.flatnonzero(vert):
            if a1[j] > 0:
                t_hi = min(t_hi, bn[j] / a1[j])
            elif a1[j] < 0:
                t_lo = max(t_lo, bn[j] / a1[j])
        up = np.flatnonzero(~vert & (a2 > 0))
        dn = np.flatnonzero(~vert & (a2 < 0))
        if t_hi <= t_lo:
            return 0.0

        def bounds(t):
            U_ = np.min((bn[up] - a1[up] * t) / a2[up]) if up.size else np.inf
            L_ = np.max((bn[dn] - a1[dn] * t) / a2[dn]) if dn.size else -np.inf
            return U_, L_

        def f(t):
            U_, L_ = bounds(t)
            return _phi(t) * max(0.0, special.ndtr(U_) - special.ndtr(L_))

        # kinks: intersections of pairs of non-vertical lines
        idx = np.flatnonzero(~vert)
        pts = []
        for i in range(idx.size):
            for j in range(i + 1, idx.size):
                p, q = idx[i], idx[j]
                det = a1[p] * a2[q] - a1[q] * a2[p]
                if abs(det) > 1e-14:
                    pts.append((bn[p] * a2[q] - bn[q] * a2[p]) / det)
        lo = max(t_lo, -40.0)
        hi = min(t_hi, 40.0)
        if hi <= lo:
            return 0.0
        pts = sorted(p for p in pts if lo < p < hi)
        edges = [lo, *pts, hi]
        total = 0.0
        for x0, x1 in itertools.pairwise(edges):
            val, _ = integrate.quad(f, x0, x1, epsabs=1e-14, epsrel=1e-12, limit=200)
            total += val
        return float(min(max(total, 0.0), 1.0))

    def _genz(self, bn: np.ndarray) -> float:
        mvn = stats.multivariate_normal(mean=np.zeros(self.rank), cov=self.corr, allow_singular=True)
        return float(mvn.cdf(bn, abseps=1e-10, releps=1e-10, maxpts=200_000 * self.rank))

    def _qmc(self, bn: np.ndarray, log2_points: int = 18) -> tuple[float, float]:
        reps = []
        for seed in range(8):
            sob = stats.qmc.Sobol(d=self.rank, scramble=True, seed=seed)
            z = special.ndtri(np.clip(sob.random_base2(log2_points - 3), 1e-16, 1 - 1e-16))
            reps.append(np.mean(np.all(z @ self.Ur.T <= bn, axis=1)))
        reps = np.asarray(reps)
        return float(reps.mean()), float(reps.std(ddof=1) / np.sqrt(reps.size))

    # ------------------------------------------------------------------ first moment
    def first_moment(self, b) -> np.ndarray:
        """E[z 1{A z ≤ b}] (..., d) by Tallis' identity (module docstring)."""
        b = np.asarray(b, dtype=float)
        shape = b.shape[:-1]
        bf = b.reshape(-1, self.m)
        out = np.zeros((bf.shape[0], self.d))
        bn = bf / self.norms
        live = np.flatnonzero(self.live)
        ok = np.all(bf[:, self.zero_rows] >= 0.0, axis=1) if self.zero_rows.any() else None
        for k in live:
            a = self.U[k]
            others = [j for j in range(self.m) if j != k]
            if others:
                proj = np.eye(self.d) - np.outer(a, a)
                sub = StandardPolytope(self.A_rows(others) @ proj)
                rho = self.U[others] @ a  # zero rows give 0
                b_sub = bf[:, others] - (bn[:, [k]] * rho[None, :]) * self.norms[others]
                cond = sub.prob(b_sub)
            else:
                cond = np.ones(bf.shape[0])
            out -= (_phi(bn[:, k]) * cond)[:, None] * a[None, :]
        if ok is not None:
            out[~ok] = 0.0
        return out.reshape(*shape, self.d)

    def A_rows(self, rows) -> np.ndarray:
        """The original (unnormalized) rows of A."""
        return self.U[rows] * self.norms[rows, None]
