"""Gaussian probabilities and moments of regions bounded by quadric surfaces (paper section 5).

With target-dependent terminal weights M_j the cost-to-go of an agent of type θ towards target j
is V_j(x) = ½ xᵀΓ_j x + β_jᵀx + δ_j with a target-dependent Γ_j, so the basins
D_j = {x : V_j(x) ≤ V_k(x) ∀k} (eq. (33) eq:daeinit) are bounded by quadric surfaces. Under an initial
distribution x = μ + F z, z ~ N(0, I_d) (F F ᵀ = Σ, d = rank Σ), the basins are the cells of the
argmin partition of

    f_j(z) = ½ zᵀ A_j z + b_jᵀ z + c_j,        j = 1 … l,

(ties go to the lowest index, Assumption ``assum-rule``; a tie set has measure zero unless two f_j
coincide). This module computes, for every cell, P(D_j), E[z 1_{D_j}] and E[z zᵀ 1_{D_j}].

Method (:func:`argmin_cells`). Rotate z = R w, w = (t, s) ∈ R^{d−1} × R, with the last axis s
chosen so that every pairwise difference f_j − f_k depends on s as strongly as possible. For fixed
t each f_j is a quadratic in s, so the s-line splits into at most l(l−1)+1 elementary intervals at
the (stable, closed-form) roots of the pairwise differences; on each elementary interval the argmin
is constant (decided at its midpoint) and the s-integrals of φ(s)·{1, s, s²} are closed forms
(Φ(b) − Φ(a), φ(a) − φ(b), Φ(b) − Φ(a) + aφ(a) − bφ(b)). What remains is an integral over t:

* d = 0: a point mass; d = 1: nothing remains — exact up to rounding (error 0).
* d = 2: a 1-D integral ∫ φ(t) g(t) dt over |t| ≤ 9 (truncation ≤ 2Φ(−9) ≈ 2e-19), split at the
  break points of g (zeros of the discriminants of the pairwise quadratics, where s-intervals
  appear or vanish, and real roots of the resultants of two pairwise quadratics, where two
  endpoints cross), each piece mapped by t = a + (b − a)(3v² − 2v³) (which removes the square-root
  behaviour of g at discriminant zeros) and integrated by vectorized adaptive Gauss–Kronrod
  (G7/K15) bisection until Σ|K15 − G7| ≤ ``tol``. The returned ``error`` is that sum (the
  error estimate of the embedded Gauss rule, which bounds the Kronrod result's error in practice
  by orders of magnitude) plus the truncation bound. Default ``tol`` 1e-11.
* d ≥ 3: randomized quasi-Monte Carlo over t (``reps`` independent scrambled Sobol sequences of
  2^``qmc_log2`` points, seeded deterministically from ``seed`` via numpy Generators), with the
  s-direction still integrated in closed form (conditional Monte Carlo, so the integrand is
  continuous in t). ``error`` is the standard error of the replicate means (max over the returned
  probabilities); the value is a deterministic function of the inputs (common random numbers),
  which keeps finite differences of it meaningful.

:func:`gaussian_quadric_probability` wraps it for one region {x : xᵀQx + gᵀx + c ≤ 0} under
N(μ, Σ); when Q = 0 the region is a half-space and the exact half-space result
(:class:`~equilibrium.gaussian_polytope.StandardPolytope`) is used unless ``method`` forces the
quadrature.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import polynomial as npoly
from scipy import special, stats

from ._validation import as_float_array, as_psd, as_vector

__all__ = ["CellMoments", "QuadricProbability", "argmin_cells", "gaussian_quadric_probability"]

_SQRT_2PI = np.sqrt(2.0 * np.pi)
_INITIAL = 6  # initial Gauss-Kronrod intervals per smooth piece
_LIMIT = 9.0  # |t| ≤ 9: the neglected Gaussian mass is 2Φ(−9) ≈ 2.3e-19

# Gauss–Kronrod 7/15 nodes on [−1, 1] (QUADPACK qk15): xgk[1::2] are the Gauss nodes.
_XGK = np.array([0.991455371120812639206854697526329, 0.949107912342758524526189684047851,
                 0.864864423359769072789712788640926, 0.741531185599394439863864773280788,
                 0.586087235467691130294144845693013, 0.405845151377397166906606412076961,
                 0.207784955007898467600689403773245, 0.0])
_WGK = np.array([0.022935322010529224963732008058970, 0.063092092629978553290700663189204,
                 0.104790010322250183839876322541518, 0.140653259715525918745189590510238,
                 0.169004726639267902826583426598550, 0.190350578064785409913256402421014,
                 0.204432940075298892414161999234649, 0.209482141084727828012999174891714])
_WG = np.array([0.129484966168869693270611432679082, 0.279705391489276667901467771423780,
                0.381830050505118944950369775488975, 0.417959183673469387755102040816327])
_NODES = np.concatenate([-_XGK[:-1], _XGK[::-1]])          # 15 nodes, ascending
_WK = np.concatenate([_WGK[:-1], _WGK[::-1]])
_WG15 = np.zeros(15)
_WG15[[1, 3, 5]] = _WG[:3]
_WG15[[9, 11, 13]] = _WG[2::-1]
_WG15[7] = _WG[3]


def _phi(x):
    with np.errstate(over="ignore", invalid="ignore"):
        return np.where(np.isfinite(x), np.exp(-0.5 * np.square(x)) / _SQRT_2PI, 0.0)


@dataclass(frozen=True, eq=False)
class CellMoments:
    """Gaussian moments of the cells of an argmin partition, z ~ N(0, I_d).

    Attributes:
        prob: (l,) P(z ∈ D_j).
        first: (l, d) E[z 1_{D_j}].
        second: (l, d, d) E[z zᵀ 1_{D_j}].
        error: absolute error estimate of ``prob`` and of the moments (see the module docstring:
            0 for d ≤ 1, the quadrature estimate for d = 2, the RQMC standard error for d ≥ 3).
        error_kind: "exact", "quadrature estimate" or "standard error".
        method: "point mass", "closed form", "adaptive Gauss-Kronrod" or "RQMC (Sobol)".
        n_points: number of evaluations of the closed-form line kernel.
        converged: False if the quadrature stopped at its interval budget above ``tol``.
        rotation: (d, d) the orthogonal change of coordinates z = R w used (pass it back as
            ``rotation`` to reuse it).
    """

    prob: np.ndarray
    first: np.ndarray
    second: np.ndarray
    error: float
    error_kind: str
    method: str
    n_points: int
    converged: bool = True
    rotation: np.ndarray | None = None


# ---------------------------------------------------------------------------------------------
# closed-form kernel along the s-line
# ---------------------------------------------------------------------------------------------
def _quadratic_roots(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Real roots of a s² + b s + c (a (p,), b, c (P, p)), shape (P, p, 2), +inf for 'no root'.

    Stable form: q = −½(b + sign(b)√disc), roots q/a and c/q; a = 0 gives the linear root −c/b.
    """
    a = np.broadcast_to(a, b.shape)
    out = np.full((*b.shape, 2), np.inf)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        quad = a != 0
        disc = b * b - 4.0 * a * c
        ok = quad & (disc >= 0)
        sq = np.sqrt(np.where(ok, disc, 0.0))
        q = -0.5 * (b + np.where(b >= 0, sq, -sq))
        qz = ok & (q == 0)  # b = 0 and c = 0: the double root 0
        r1 = np.where(qz, 0.0, q / a)
        r2 = np.where(qz, 0.0, c / q)
        out[..., 0] = np.where(ok, r1, out[..., 0])
        out[..., 1] = np.where(ok, r2, out[..., 1])
        lin = ~quad & (b != 0)
        out[..., 0] = np.where(lin, -c / b, out[..., 0])
    out[np.isnan(out)] = np.inf
    return out


def _line_cells(alpha: np.ndarray, beta: np.ndarray, gamma: np.ndarray):
    """∫ φ(s) {1, s, s²} 1{argmin_j (α_j s² + β_j s + γ_j) = j} ds for P lines at once.

    Args:
        alpha: (l,) s² coefficients (the same for every line).
        beta, gamma: (P, l).

    Returns:
        (P, l) arrays I0, I1, I2 (zeroth, first and second s-moments of each cell on each line).
    """
    P, l = beta.shape
    if l == 1:
        return np.ones((P, 1)), np.zeros((P, 1)), np.ones((P, 1))
    iu, ju = np.triu_indices(l, 1)
    roots = _quadratic_roots(alpha[iu] - alpha[ju], beta[:, iu] - beta[:, ju], gamma[:, iu] - gamma[:, ju])
    e = np.sort(roots.reshape(P, -1), axis=1)
    edges = np.concatenate([np.full((P, 1), -np.inf), e, np.full((P, 1), np.inf)], axis=1)
    lo, hi = edges[:, :-1], edges[:, 1:]
    flo, fhi = np.isfinite(lo), np.isfinite(hi)
    with np.errstate(invalid="ignore"):
        mid = np.where(flo & fhi, 0.5 * (lo + hi), np.where(flo, lo + 1.0, np.where(fhi, hi - 1.0, 0.0)))
    mid = np.where(np.isfinite(mid), mid, 0.0)
    vals = alpha * mid[..., None] ** 2 + beta[:, None, :] * mid[..., None] + gamma[:, None, :]
    cell = np.argmin(vals, axis=-1)  # (P, E+1), ties → lowest index
    Phi_lo, Phi_hi = special.ndtr(lo), special.ndtr(hi)
    ph_lo, ph_hi = _phi(lo), _phi(hi)
    xph_lo = np.where(flo, np.where(flo, lo, 0.0) * ph_lo, 0.0)
    xph_hi = np.where(fhi, np.where(fhi, hi, 0.0) * ph_hi, 0.0)
    d0 = Phi_hi - Phi_lo
    d1 = ph_lo - ph_hi
    d2 = d0 + xph_lo - xph_hi
    idx = (np.arange(P)[:, None] * l + cell).ravel()
    return tuple(np.bincount(idx, weights=w.ravel(), minlength=P * l).reshape(P, l) for w in (d0, d1, d2))


# ---------------------------------------------------------------------------------------------
# the partition in rotated coordinates
# ---------------------------------------------------------------------------------------------
class _Partition:
    """f_j(w) = ½ wᵀA_j w + b_jᵀw + c_j in rotated coordinates w = (t, s)."""

    def __init__(self, A: np.ndarray, b: np.ndarray, c: np.ndarray, R: np.ndarray):
        self.l, self.d = b.shape
        self.R = R
        self.A = np.einsum("ai,jab,bk->jik", R, A, R)
        self.b = b @ R
        self.c = c
        d = self.d
        self.alpha = 0.5 * self.A[:, d - 1, d - 1]
        self.beta_t = self.A[:, d - 1, : d - 1]   # (l, d−1)
        self.beta_0 = self.b[:, d - 1]
        self.gam_tt = 0.5 * self.A[:, : d - 1, : d - 1]
        self.gam_t = self.b[:, : d - 1]

    def kernel(self, t: np.ndarray) -> np.ndarray:
        """(P, l, 1 + d + d(d+1)/2) conditional integrals at t (P, d−1), without the φ(t) weight.

        Components: I0, then E[w_a ·] for a < d (t-coordinates times I0, then I1), then the upper
        triangle of E[w_a w_b ·] in row-major order.
        """
        d = self.d
        beta = t @ self.beta_t.T + self.beta_0
        gamma = np.einsum("pa,jab,pb->pj", t, self.gam_tt, t) + t @ self.gam_t.T + self.c
        I0, I1, I2 = _line_cells(self.alpha, beta, gamma)
        first = [t[:, [a]] * I0 for a in range(d - 1)] + [I1]
        second = []
        for a in range(d):
            for b in range(a, d):
                if b < d - 1:
                    second.append(t[:, [a]] * t[:, [b]] * I0)
                elif a < d - 1:
                    second.append(t[:, [a]] * I1)
                else:
                    second.append(I2)
        return np.stack([I0, *first, *second], axis=-1)

    def unpack(self, v: np.ndarray):
        """(l, C) integrated components → prob (l,), first (l, d), second (l, d, d) in z coordinates."""
        d, R = self.d, self.R
        prob = v[:, 0]
        first_w = v[:, 1: 1 + d]
        sec_w = np.empty((self.l, d, d))
        idx = 1 + d
        for a in range(d):
            for b in range(a, d):
                sec_w[:, a, b] = sec_w[:, b, a] = v[:, idx]
                idx += 1
        first = first_w @ R.T
        second = np.einsum("ia,jab,kb->jik", R, sec_w, R)
        return prob, first, second

    def breakpoints(self) -> np.ndarray:
        """d = 2: t where the line kernel is not smooth (see the module docstring)."""
        iu, ju = np.triu_indices(self.l, 1)
        polys = []
        pts = []
        for j, k in zip(iu, ju, strict=True):
            a = self.alpha[j] - self.alpha[k]
            B = np.array([self.beta_0[j] - self.beta_0[k], self.beta_t[j, 0] - self.beta_t[k, 0]])
            C = np.array([self.c[j] - self.c[k], self.gam_t[j, 0] - self.gam_t[k, 0],
                          self.gam_tt[j, 0, 0] - self.gam_tt[k, 0, 0]])
            polys.append((a, B, C))
            pts.extend(_real_roots(npoly.polysub(npoly.polymul(B, B), 4.0 * a * C)))
            if a == 0:
                pts.extend(_real_roots(B))
                if np.all(B == 0):
                    pts.extend(_real_roots(C))
        for p1 in range(len(polys)):
            for p2 in range(p1 + 1, len(polys)):
                a1, B1, C1 = polys[p1]
                a2, B2, C2 = polys[p2]
                u = npoly.polysub(a1 * C2, a2 * C1)
                res = npoly.polysub(npoly.polymul(u, u),
                                    npoly.polymul(npoly.polysub(a1 * B2, a2 * B1),
                                                  npoly.polysub(npoly.polymul(B1, C2), npoly.polymul(B2, C1))))
                pts.extend(_real_roots(res))
        pts = np.asarray(pts, dtype=float)
        return np.unique(pts[(pts > -_LIMIT) & (pts < _LIMIT)])


def _real_roots(coef) -> list[float]:
    coef = np.trim_zeros(np.asarray(coef, dtype=float), "b")
    if coef.size < 2 or not np.all(np.isfinite(coef)):
        return []
    scale = np.max(np.abs(coef))
    big = np.flatnonzero(np.abs(coef) > 1e-14 * scale)
    coef = coef[: big[-1] + 1]
    if coef.size < 2:
        return []
    r = npoly.polyroots(coef)
    keep = np.abs(r.imag) <= 1e-7 * np.maximum(1.0, np.abs(r.real))
    return list(r.real[keep])


def _rotation(A: np.ndarray, b: np.ndarray, seed: int) -> np.ndarray:
    """Orthogonal R whose last column u maximizes min over pairs of the s-dependence of f_j − f_k."""
    l, d = b.shape
    if d == 1:
        return np.ones((1, 1))
    iu, ju = np.triu_indices(l, 1)
    G = b[iu] - b[ju]                                  # (pairs, d) linear parts
    H = A[iu] - A[ju]                                  # (pairs, d, d)
    if d == 2:
        ang = np.linspace(0.0, np.pi, 97)[:-1]
        cand = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    else:
        rng = np.random.default_rng(seed)
        cand = rng.standard_normal((128, d))
        cand /= np.linalg.norm(cand, axis=1, keepdims=True)
    gn = np.linalg.norm(G, axis=1)
    cand = np.concatenate([cand, G[gn > 0] / gn[gn > 0, None], np.eye(d)], axis=0)
    hn = np.linalg.norm(H, axis=(1, 2))
    lin = np.abs(cand @ G.T) / np.where(gn > 0, gn, 1.0)
    quad = np.abs(np.einsum("ca,pab,cb->cp", cand, H, cand)) / np.where(hn > 0, hn, 1.0)
    score = np.where(gn > 0, lin, quad)
    score = np.where((gn == 0) & (hn == 0), 1.0, score)
    u = cand[np.argmax(score.min(axis=1))]
    e = np.zeros(d)
    e[-1] = 1.0
    v = e - u
    nv = np.linalg.norm(v)
    if nv < 1e-15:
        return np.eye(d)
    v /= nv
    return np.eye(d) - 2.0 * np.outer(v, v)  # Householder: R e_d = u


# ---------------------------------------------------------------------------------------------
# public entry point
# ---------------------------------------------------------------------------------------------
def argmin_cells(A, b, c, *, tol: float = 1e-11, qmc_log2: int = 13, reps: int = 8, seed: int = 0,
                 max_intervals: int = 20000, rotation: np.ndarray | None = None) -> CellMoments:
    """P(D_j), E[z 1_{D_j}], E[zzᵀ 1_{D_j}] for the cells of argmin_j f_j(z), z ~ N(0, I_d).

    Args:
        A: (l, d, d) symmetric matrices of f_j(z) = ½ zᵀA_j z + b_jᵀz + c_j.
        b: (l, d).
        c: (l,).
        tol: target of the summed quadrature error estimate (d = 2).
        qmc_log2, reps, seed: RQMC design for d ≥ 3 (reps × 2^qmc_log2 points).
        max_intervals: quadrature interval budget (d = 2); beyond it ``converged`` is False.
        rotation: an orthogonal (d, d) matrix to use instead of choosing one (any orthogonal
            matrix gives the same result; the choice only affects speed and robustness).

    See the module docstring for the method and the meaning of ``error``.
    """
    A = np.asarray(A, dtype=float)
    b = np.asarray(b, dtype=float)
    c = np.asarray(c, dtype=float)
    l, d = b.shape
    if A.shape != (l, d, d) or c.shape != (l,):
        raise ValueError(f"A must have shape ({l}, {d}, {d}) and c shape ({l},), got {A.shape}, {c.shape}")
    A = 0.5 * (A + np.swapaxes(A, 1, 2))
    if d == 0:
        j = int(np.argmin(c))
        prob = np.zeros(l)
        prob[j] = 1.0
        return CellMoments(prob, np.zeros((l, 0)), np.zeros((l, 0, 0)), 0.0, "exact", "point mass", 1)
    if l == 1:
        return CellMoments(np.ones(1), np.zeros((1, d)), np.eye(d)[None], 0.0, "exact", "one cell", 0)
    # differences only matter: subtract f_0 to keep magnitudes small
    A, b, c = A - A[0], b - b[0], c - c[0]
    R = _rotation(A, b, seed) if rotation is None else np.asarray(rotation, dtype=float)
    if R.shape != (d, d):
        raise ValueError(f"rotation must have shape ({d}, {d}), got {R.shape}")
    part = _Partition(A, b, c, R)
    if d == 1:
        v = part.kernel(np.zeros((1, 0)))[0]
        prob, first, second = part.unpack(v)
        return CellMoments(prob, first, second, 0.0, "exact", "closed form", 1, rotation=R)
    if d == 2:
        v, err, npts, conv = _gk_adaptive(part, tol, max_intervals)
        prob, first, second = part.unpack(v)
        return CellMoments(prob, first, second, err + 2.0 * special.ndtr(-_LIMIT), "quadrature estimate",
                           "adaptive Gauss-Kronrod", npts, conv, rotation=R)
    v, se, npts = _rqmc(part, qmc_log2, reps, seed)
    prob, first, second = part.unpack(v)
    return CellMoments(prob, first, second, se, "standard error", "RQMC (Sobol)", npts, rotation=R)


def _gk_adaptive(part: _Partition, tol: float, max_intervals: int):
    edges = np.concatenate([[-_LIMIT], part.breakpoints(), [_LIMIT]])
    edges = edges[np.concatenate([[True], np.diff(edges) > 1e-13])]
    # each piece starts as _INITIAL intervals in v ∈ [0, 1]
    seg_lo = np.repeat(edges[:-1], _INITIAL)
    seg_hi = np.repeat(edges[1:], _INITIAL)
    va = np.tile(np.arange(_INITIAL) / _INITIAL, edges.size - 1)
    vb = va + 1.0 / _INITIAL
    done_val = np.zeros(part.l * _ncomp(part.d))
    done_err = 0.0
    npts = 0
    total_len = 2.0 * _LIMIT
    converged = True
    for _ in range(80):
        half = 0.5 * (vb - va)
        v = 0.5 * (va + vb)[:, None] + half[:, None] * _NODES[None, :]     # (I, 15)
        span = (seg_hi - seg_lo)[:, None]
        t = seg_lo[:, None] + span * (3.0 * v * v - 2.0 * v ** 3)
        jac = span * 6.0 * v * (1.0 - v)
        vals = part.kernel(t.reshape(-1, 1)).reshape((*t.shape, -1))     # (I, 15, C)
        w = (_phi(t) * jac)[..., None] * vals
        Kq = half[:, None] * np.einsum("q,iqc->ic", _WK, w)
        Gq = half[:, None] * np.einsum("q,iqc->ic", _WG15, w)
        err = np.max(np.abs(Kq - Gq), axis=1)
        npts += t.size
        tlen = (seg_hi - seg_lo) * ((3 * vb ** 2 - 2 * vb ** 3) - (3 * va ** 2 - 2 * va ** 3))
        allowed = tol * tlen / total_len
        bad = err > allowed
        if done_err + err.sum() <= tol:
            bad[:] = False
        elif not bad.any():
            bad = err >= np.quantile(err, 0.5)
        done_val += Kq[~bad].sum(axis=0)
        done_err += err[~bad].sum()
        if not bad.any():
            break
        if 2 * bad.sum() > max_intervals:
            done_val += Kq[bad].sum(axis=0)
            done_err += err[bad].sum()
            converged = False
            break
        mid = 0.5 * (va[bad] + vb[bad])
        seg_lo, seg_hi = np.repeat(seg_lo[bad], 2), np.repeat(seg_hi[bad], 2)
        va, vb = np.stack([va[bad], mid], 1).ravel(), np.stack([mid, vb[bad]], 1).ravel()
    else:
        converged = False
    return done_val.reshape(part.l, -1), float(done_err), npts, converged


def _ncomp(d: int) -> int:
    return 1 + d + d * (d + 1) // 2


def _rqmc(part: _Partition, log2: int, reps: int, seed: int):
    k = part.d - 1
    means = []
    for rep in range(int(reps)):
        sob = stats.qmc.Sobol(d=k, scramble=True, seed=np.random.default_rng([int(seed), rep]))
        u = sob.random_base2(int(log2))
        t = special.ndtri(np.clip(u, 1e-16, 1.0 - 1e-16))
        means.append(part.kernel(t).mean(axis=0))
    means = np.asarray(means)  # (reps, l, C)
    se = means.std(axis=0, ddof=1) / np.sqrt(means.shape[0])
    return means.mean(axis=0), float(np.max(se[:, 0])), means.shape[0] * 2 ** int(log2)


# ---------------------------------------------------------------------------------------------
# one quadric region in x coordinates
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class QuadricProbability:
    """P(x ∈ S) and E[x 1_S] for S = {x : xᵀQx + gᵀx + c ≤ 0}, x ~ N(μ, Σ).

    Attributes:
        prob: P(x ∈ S).
        first: (n,) E[x 1_S].
        error: absolute error estimate (0 when exact), ``error_kind`` says which kind.
        method: the method used.
    """

    prob: float
    first: np.ndarray
    error: float
    error_kind: str
    method: str


def gaussian_quadric_probability(mean, cov, Q, g, c: float, *, method: str = "auto",
                                 **options) -> QuadricProbability:
    """Probability and first moment of the quadric region {x : xᵀQx + gᵀx + c ≤ 0} under N(mean, cov).

    Args:
        mean: (n,) μ.  cov: (n, n) Σ, symmetric positive semi-definite.
        Q: (n, n) symmetric (the symmetric part is used).  g: (n,).  c: scalar.
        method: "auto" (exact half-space formula when Q = 0, else :func:`argmin_cells`) or
            "quadric" (always :func:`argmin_cells`).
        options: passed to :func:`argmin_cells` (tol, qmc_log2, reps, seed).
    """
    mean = as_vector(mean, "mean")
    n = mean.size
    cov = as_psd(cov, "cov", n)
    Q = as_float_array(np.atleast_2d(Q), "Q", ndim=2)
    if Q.shape != (n, n):
        raise ValueError(f"Q must have shape ({n}, {n}), got {Q.shape}")
    Q = 0.5 * (Q + Q.T)
    g = as_vector(g, "g", n)
    if method not in ("auto", "quadric"):
        raise ValueError(f"method must be 'auto' or 'quadric', got {method!r}")
    vals, vecs = np.linalg.eigh(cov)
    keep = vals > 1e-12 * max(1.0, float(vals.max(initial=0.0)))
    F = vecs[:, keep] * np.sqrt(vals[keep])
    lin = g + 2.0 * Q @ mean
    const = float(mean @ Q @ mean + g @ mean + c)
    if method == "auto" and not np.any(Q):
        from .gaussian_polytope import StandardPolytope

        poly = StandardPolytope((lin @ F)[None, :])
        b = np.array([-const])
        p = float(poly.prob(b))
        first = mean * p + F @ poly.first_moment(b)
        return QuadricProbability(p, first, 0.0, "exact", "half-space (exact)")
    d = F.shape[1]
    A = np.stack([2.0 * F.T @ Q @ F, np.zeros((d, d))])
    bb = np.stack([F.T @ lin, np.zeros(d)])
    cm = argmin_cells(A, bb, np.array([const, 0.0]), **options)
    p = float(cm.prob[0])
    return QuadricProbability(p, mean * p + F @ cm.first[0], cm.error, cm.error_kind, cm.method)
