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
* r = 2, m > 2: a convex polygon S, in closed form through Owen's T function (exact to rounding,
  vectorized over b). In polar coordinates the mass of a ray from the origin inside S is
  e^{−r_in²/2} − e^{−r_out²/2}; integrating over the angle, each edge i (on the line a_iᵀy = b_i,
  parametrized by y = b_i a_i + s d_i, s ∈ [s_lo, s_hi]) contributes
  E_i = T(|b_i|, s_hi/|b_i|) − T(|b_i|, s_lo/|b_i|), entering edges (b_i < 0) with sign +, leaving
  edges (b_i ≥ 0) with sign −:  P(S) = 1{0 ∈ S} − Σ_i sign(b_i) E_i.
* r = 3, m = 3: the trivariate normal CDF as a one-dimensional integral of bivariate CDFs,
  Φ₃(b; R) = ∫_{−∞}^{b_c} φ(t) Φ₂((b_a − r_ca t)/s_a, (b_b − r_cb t)/s_b; ρ_ab·c) dt, conditioning on
  the coordinate c whose integrand has the widest narrow feature; composite 12-point
  Gauss–Legendre on [−10, b_c] with 20 uniform panels plus break points around each narrow feature
  (the steps of the two arguments, the near-kink of Φ₂ when ρ_ab·c ≈ ±1) placed per b
  (deterministic, vectorized, error ≲ 1e-14 even for nearly coplanar rows).
* r ≥ 4, m = r: Genz's algorithm (``scipy.stats.multivariate_normal.cdf``) with abseps 1e-10
  (a randomized quasi-Monte Carlo method, seeded for reproducibility; error below ~1e-8).
* r ≥ 3, m > r: randomized quasi-Monte Carlo (scrambled Sobol, 2^18 points); the standard error
  is about 1e-4 or less and is reported by :meth:`StandardPolytope.prob_with_error`.

The first moment E[z 1{Az ≤ b}] uses Tallis' identity (divergence theorem):
E[z 1_S] = −Σ_k a_k φ(b_k) P(A_{−k} z ≤ b_{−k} | a_kᵀ z = b_k), the conditional being again a
polytope probability, of one rank less.
"""

from __future__ import annotations

import numpy as np
from scipy import special, stats

_SQRT_2PI = np.sqrt(2.0 * np.pi)


def _phi(x):
    return np.exp(-0.5 * np.square(x)) / _SQRT_2PI


def bivariate_normal_cdf(h, k, rho: float) -> np.ndarray:
    """Φ₂(h, k; ρ) = P(X ≤ h, Y ≤ k) for standard normals of correlation ρ, |ρ| ≤ 1.

    Owen (1956): Φ₂ = ½Φ(h) + ½Φ(k) − T(h, a_h) − T(k, a_k) − β with
    a_h = (k − ρh)/(h√(1−ρ²)), a_k = (h − ρk)/(k√(1−ρ²)), β = ½ if hk < 0 or (hk = 0 and
    h + k < 0), else 0; T(0, ±∞) is the limit ±¼ used when h or k is 0.
    """
    h, k = np.broadcast_arrays(np.asarray(h, dtype=float), np.asarray(k, dtype=float))
    if abs(rho) >= 1.0:  # the limits: Φ(min(h, k)) for ρ = 1, (Φ(h) + Φ(k) − 1)₊ for ρ = −1
        if rho > 0:
            return special.ndtr(np.minimum(h, k))
        return np.clip(special.ndtr(h) - special.ndtr(-k), 0.0, 1.0)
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
            # h = k = 0: the 0/0 above is the limit along h = k → 0, a = √((1−ρ)/(1+ρ)), which
            # gives Sheppard's Φ₂(0, 0; ρ) = ¼ + arcsin(ρ)/(2π).
            both = (hh == 0) & (kk == 0)
            ah = np.where(both, np.sqrt((1.0 - rho) / (1.0 + rho)), ah)
            ak = np.where(both, np.sqrt((1.0 - rho) / (1.0 + rho)), ak)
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


def polygon_prob(U2: np.ndarray, bn: np.ndarray, par_tol: float = 1e-12) -> np.ndarray:
    """P(U2 y ≤ b) for y ~ N(0, I_2): ``U2`` (m, 2) unit rows, ``bn`` (B, m) → (B,).

    Edge decomposition with Owen's T (module docstring). Parallel lines (|a_jᵀd_i| ≤ par_tol):
    of two equal half-planes only the tighter one (ties: lower index) carries the edge; of two
    opposite ones the edge exists only if the strip between them is non-empty.
    """
    bn = np.atleast_2d(np.asarray(bn, dtype=float))
    m, B = U2.shape[0], bn.shape[0]
    D = np.stack([-U2[:, 1], U2[:, 0]], axis=1)  # d_i: a_i rotated by +90°
    rho = U2 @ U2.T  # rho[j, i] = a_j·a_i
    c = U2 @ D.T  # c[j, i] = a_j·d_i
    s_lo = np.full((B, m), -np.inf)
    s_hi = np.full((B, m), np.inf)
    alive = np.ones((B, m), dtype=bool)
    for i in range(m):
        for j in range(m):
            if j == i:
                continue
            num = bn[:, j] - bn[:, i] * rho[j, i]  # constraint j on line i: s·c[j, i] ≤ num
            if c[j, i] > par_tol:
                s_hi[:, i] = np.minimum(s_hi[:, i], num / c[j, i])
            elif c[j, i] < -par_tol:
                s_lo[:, i] = np.maximum(s_lo[:, i], num / c[j, i])
            elif rho[j, i] > 0:
                alive[:, i] &= (bn[:, i] < bn[:, j]) | ((bn[:, i] == bn[:, j]) & (i < j))
            else:
                alive[:, i] &= num >= 0
    alive &= s_hi > s_lo
    h = np.abs(bn)
    with np.errstate(divide="ignore", invalid="ignore"):
        a_hi = np.where(h > 0, s_hi / h, np.sign(s_hi) * np.inf)
        a_lo = np.where(h > 0, s_lo / h, np.sign(s_lo) * np.inf)
    hf = h.ravel()
    E = (_owens_t(hf, a_hi.ravel()) - _owens_t(hf, a_lo.ravel())).reshape(B, m)
    E = np.where(alive, E, 0.0)
    sign = np.where(bn >= 0, 1.0, -1.0)
    inside = np.all(bn >= 0, axis=1).astype(float)
    return np.clip(inside - np.sum(sign * E, axis=1), 0.0, 1.0)


_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(12)
_TRI_LIMIT = 10.0
_TRI_LADDER = 0.5 * np.arange(-16, 17)  # break points at ±8 feature widths, every half width


def _trivariate_setup(R: np.ndarray) -> dict:
    """Conditioning order and the integrand's narrow features for Φ₃(·; R) (module docstring).

    In t the integrand φ(t) Φ₂(x(t), y(t); ρ), x = (b_a − r_ca t)/s_a, y = (b_b − r_cb t)/s_b, has
    three possible narrow features: the steps of x and y (at b_a/r_ca, b_b/r_cb, widths
    s_a/|r_ca|, s_b/|r_cb|) and, for ρ near ±1, the smoothed kink of Φ₂(·, ·; ±1) where x = ±y
    (width √(1−ρ²)/|r_ca/s_a ∓ r_cb/s_b|). The conditioning coordinate with the widest narrowest
    feature is used; features narrower than 1 get break points of their own.
    """
    tiny = 1e-300
    best = None
    for c in range(3):
        a, b = (i for i in range(3) if i != c)
        ra, rb = float(R[c, a]), float(R[c, b])
        sa, sb = np.sqrt(max(1.0 - ra * ra, tiny)), np.sqrt(max(1.0 - rb * rb, tiny))
        rho = float(np.clip((R[a, b] - ra * rb) / (sa * sb), -1.0, 1.0))
        sig = 1.0 if rho >= 0 else -1.0
        kink = ra / sa - sig * rb / sb
        widths = (sa / max(abs(ra), tiny), sb / max(abs(rb), tiny),
                  np.sqrt(max(1.0 - rho * rho, 0.0)) / max(abs(kink), tiny))
        if best is None or min(widths) > min(best[0]):
            best = (widths, (c, a, b), (ra, rb), (sa, sb), rho, sig, kink)
    widths, order, r, sd, rho, sig, kink = best
    return dict(order=order, r=r, s=sd, rho=rho, sig=sig, kink=kink, widths=widths)


def _trivariate(setup: dict, bn: np.ndarray) -> np.ndarray:
    """Φ₃(b; R) for ``bn`` (B, 3): composite Gauss–Legendre on [−10, b_c] with 20 uniform panels
    plus, per narrow feature, break points every half width over ±8 widths (vectorized over B)."""
    c, a, b = setup["order"]
    (ra, rb), (sa, sb), rho = setup["r"], setup["s"], setup["rho"]
    lo = -_TRI_LIMIT
    out = np.empty(bn.shape[0])
    narrow = [k for k, w in enumerate(setup["widths"]) if w < 1.0]
    n_break = 21 + len(narrow) * _TRI_LADDER.size
    step = max(1, 1_000_000 // (n_break * _GL_NODES.size))
    for s0 in range(0, bn.shape[0], step):
        blk = bn[s0:s0 + step]
        hi = np.clip(blk[:, c], lo, _TRI_LIMIT)
        brk = [lo + (hi - lo)[:, None] * np.linspace(0.0, 1.0, 21)[None, :]]
        for k in narrow:
            if k == 0:
                center = blk[:, a] / ra
            elif k == 1:
                center = blk[:, b] / rb
            else:
                center = (blk[:, a] / sa - setup["sig"] * blk[:, b] / sb) / setup["kink"]
            brk.append(center[:, None] + setup["widths"][k] * _TRI_LADDER[None, :])
        brk = np.sort(np.clip(np.concatenate(brk, axis=1), lo, hi[:, None]), axis=1)
        mid, half = 0.5 * (brk[:, 1:] + brk[:, :-1]), 0.5 * (brk[:, 1:] - brk[:, :-1])
        t = (mid[:, :, None] + half[:, :, None] * _GL_NODES).reshape(len(blk), -1)
        w = (half[:, :, None] * _GL_WEIGHTS).reshape(len(blk), -1)
        f2 = bivariate_normal_cdf((blk[:, [a]] - ra * t) / sa, (blk[:, [b]] - rb * t) / sb, rho)
        out[s0:s0 + step] = np.sum(w * _phi(t) * f2, axis=1)
    return np.clip(out, 0.0, 1.0)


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
            if self.rank == 3 and self.n_live == 3:
                self._tri = _trivariate_setup(self.corr)
            self.Vbasis = np.linalg.svd(Ul)[2][: self.rank]
            self.Ur = Ul @ self.Vbasis.T
        self.method = self._method_name()

    def _method_name(self) -> str:
        if self.rank == 0:
            return "deterministic"
        if self.rank == 1:
            return "interval (exact)"
        if self.rank == 2:
            return "bivariate Owen's T (exact)" if self.n_live == 2 else "polygon Owen's T (exact)"
        if self.rank == 3 and self.n_live == 3:
            return "trivariate quadrature (exact)"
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
        bf = b.reshape(int(np.prod(shape)), self.m)  # explicit size: m = 0 (one target) is R^d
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
            p = self._polygon(bn)
        elif self.rank == 3 and self.n_live == 3:
            p = _trivariate(self._tri, bn)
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

    def _polygon(self, bn: np.ndarray) -> np.ndarray:
        """Rank-2 polygon, exact via Owen's T (module docstring); ``bn`` (B, m_live) → (B,)."""
        return polygon_prob(self.U2, bn)

    def _genz(self, bn: np.ndarray) -> float:
        mvn = stats.multivariate_normal(mean=np.zeros(self.rank), cov=self.corr, allow_singular=True,
                                        abseps=1e-10, releps=1e-10, maxpts=200_000 * self.rank)
        return float(mvn.cdf(bn, rng=np.random.default_rng(0)))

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
        bf = b.reshape(int(np.prod(shape)), self.m)  # explicit size: m = 0 (one target) is R^d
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
