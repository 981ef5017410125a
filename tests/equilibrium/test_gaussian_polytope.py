"""Gaussian polytope probabilities and first moments (equilibrium/gaussian_polytope.py).

References: scipy.stats.multivariate_normal.cdf, one-dimensional adaptive quadrature of the
defining integrals (scipy.integrate.quad with the integrand's kink as a break point), closed forms,
partitions of space whose cell probabilities must sum to one, and Monte Carlo with ≥ 10^6 samples
(agreement within 4 standard errors).
"""

from __future__ import annotations

import itertools
import warnings
import zlib

import numpy as np
import pytest
from scipy import integrate, special, stats

from equilibrium.gaussian_polytope import StandardPolytope, bivariate_normal_cdf

N_MC = 1_000_000


def _phi(t):
    return np.exp(-0.5 * t * t) / np.sqrt(2 * np.pi)


def bvn_quad(h: float, k: float, rho: float) -> float:
    """Φ₂(h, k; ρ) = ∫_{−∞}^h φ(t) Φ((k − ρt)/√(1−ρ²)) dt, break points at the kink t = k/ρ."""
    s = np.sqrt(1 - rho * rho)
    f = lambda t: _phi(t) * special.ndtr((k - rho * t) / s)  # noqa: E731
    lo = -40.0
    pts = [lo]
    if rho != 0:
        t0 = k / rho
        pts += [t for t in (t0 - 12 * s, t0, t0 + 12 * s) if lo < t < h]
    pts = [*sorted(pts), h]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", integrate.IntegrationWarning)  # asks for more than rounding allows
        return float(sum(integrate.quad(f, a, b, epsabs=1e-16, epsrel=1e-14, limit=500)[0]
                         for a, b in itertools.pairwise(pts)))


def trivariate_quad(b: np.ndarray, R: np.ndarray) -> float:
    """Φ₃(b; R) by conditioning on the first coordinate and nested adaptive quadrature."""
    r12, r13, r23 = R[0, 1], R[0, 2], R[1, 2]
    s2, s3 = np.sqrt(1 - r12**2), np.sqrt(1 - r13**2)
    rho = (r23 - r12 * r13) / (s2 * s3)
    f = lambda t: _phi(t) * bvn_quad((b[1] - r12 * t) / s2, (b[2] - r13 * t) / s3, rho)  # noqa: E731
    return float(integrate.quad(f, -12.0, b[0], epsabs=1e-13, epsrel=1e-12, limit=200)[0])


def mc_prob(A: np.ndarray, b: np.ndarray, seed: int) -> tuple[float, np.ndarray]:
    """MC estimate of P(Az ≤ b) and E[z 1{Az ≤ b}] (with per-coordinate standard errors)."""
    Z = np.random.default_rng(seed).standard_normal((N_MC, A.shape[1]))
    ind = np.all(Z @ A.T <= b, axis=1)
    zi = Z * ind[:, None]
    return float(ind.mean()), np.stack([zi.mean(axis=0), zi.std(axis=0) / np.sqrt(N_MC)])


# ---------------------------------------------------------------------- bivariate normal CDF
def test_bivariate_matches_scipy_and_quadrature():
    rng = np.random.default_rng(0)
    h, k = rng.normal(0, 1.5, (2, 300))
    rho = rng.uniform(-0.99, 0.99, 300)
    ours = np.array([bivariate_normal_cdf(h[i], k[i], rho[i]) for i in range(300)])
    ref = np.array([stats.multivariate_normal.cdf([h[i], k[i]], mean=[0, 0], cov=[[1, rho[i]], [rho[i], 1]])
                    for i in range(300)])
    assert np.max(np.abs(ours - ref)) < 1e-12
    quad = np.array([bvn_quad(h[i], k[i], rho[i]) for i in range(0, 300, 10)])
    assert np.max(np.abs(ours[::10] - quad)) < 1e-13


def test_bivariate_vectorized_over_h_k():
    rng = np.random.default_rng(1)
    h, k = rng.normal(0, 1, (2, 4, 5))
    vec = bivariate_normal_cdf(h, k, 0.37)
    assert vec.shape == (4, 5)
    loop = np.array([[bivariate_normal_cdf(h[i, j], k[i, j], 0.37) for j in range(5)] for i in range(4)])
    np.testing.assert_allclose(vec, loop, rtol=0, atol=1e-15)


@pytest.mark.parametrize("h,k", [(0.3, -1.2), (-0.7, 0.4), (1.5, 2.0), (-2.0, -0.1)])
def test_bivariate_rho_zero_is_product(h, k):
    assert abs(bivariate_normal_cdf(h, k, 0.0) - special.ndtr(h) * special.ndtr(k)) < 1e-15


@pytest.mark.parametrize("rho", [-0.8, -0.3, 0.0, 0.4, 0.95])
def test_bivariate_zero_arguments(rho):
    # Φ₂(0, 0; ρ) = 1/4 + arcsin(ρ)/(2π) (Sheppard); h or k = 0 against quadrature.
    assert abs(bivariate_normal_cdf(0.0, 0.0, rho) - (0.25 + np.arcsin(rho) / (2 * np.pi))) < 1e-15
    for other in (-1.3, 0.6):
        assert abs(bivariate_normal_cdf(0.0, other, rho) - bvn_quad(0.0, other, rho)) < 1e-13
        assert abs(bivariate_normal_cdf(other, 0.0, rho) - bvn_quad(other, 0.0, rho)) < 1e-13


@pytest.mark.parametrize("rho", [-0.6, 0.0, 0.7])
def test_bivariate_infinite_arguments(rho):
    for x in (-1.1, 0.0, 0.8):
        assert bivariate_normal_cdf(np.inf, x, rho) == pytest.approx(special.ndtr(x), abs=1e-15)
        assert bivariate_normal_cdf(x, np.inf, rho) == pytest.approx(special.ndtr(x), abs=1e-15)
        assert bivariate_normal_cdf(-np.inf, x, rho) == 0.0
        assert bivariate_normal_cdf(x, -np.inf, rho) == 0.0
    assert bivariate_normal_cdf(np.inf, np.inf, rho) == 1.0
    assert bivariate_normal_cdf(-np.inf, np.inf, rho) == 0.0


def test_bivariate_rho_exactly_plus_minus_one():
    for h, k in [(0.3, 0.5), (1.0, -1.0), (-0.4, -0.2)]:
        assert bivariate_normal_cdf(h, k, 1.0) == pytest.approx(special.ndtr(min(h, k)), abs=1e-15)
        lim = max(0.0, special.ndtr(h) + special.ndtr(k) - 1)
        assert bivariate_normal_cdf(h, k, -1.0) == pytest.approx(lim, abs=1e-15)


@pytest.mark.parametrize("eps", [1e-4, 1e-7, 1e-10])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_bivariate_rho_near_one(eps, sign):
    rho = sign * (1 - eps)
    for h, k in [(0.3, 0.5), (0.5, 0.5), (1.0, -1.0), (-0.2, 0.4), (-1.0, 1.0)]:
        assert abs(bivariate_normal_cdf(h, k, rho) - bvn_quad(h, k, rho)) < 1e-11
    # the limits ρ → ±1: Φ(min(h, k)) and (Φ(h) + Φ(k) − 1)₊, with an O(√(1−ρ²)) gap
    s = np.sqrt(1 - rho * rho)
    lim = special.ndtr(min(0.3, 0.5)) if sign > 0 else max(0.0, special.ndtr(0.3) + special.ndtr(0.5) - 1)
    assert abs(bivariate_normal_cdf(0.3, 0.5, rho) - lim) < 2 * s


# ---------------------------------------------------------------------- StandardPolytope.prob
def _rot(theta):
    return np.array([np.cos(theta), np.sin(theta)])


CASES = {
    # name: (A, b, expected method)
    "rank0": (np.zeros((2, 2)), np.array([0.5, 0.0]), "deterministic"),
    "rank1_interval": (np.array([[1.0, 1.0], [-2.0, -2.0]]), np.array([0.4, 0.9]), "interval (exact)"),
    "rank1_same_side": (np.array([[0.0, 1.0, 0.0], [0.0, 3.0, 0.0]]), np.array([0.4, 0.9]), "interval (exact)"),
    "rank2_bivariate": (np.array([[1.0, 0.3], [-0.5, 2.0]]), np.array([0.2, -0.4]), "bivariate Owen's T (exact)"),
    "rank2_bivariate_3d": (np.array([[1.0, 0.3, 0.0], [-0.5, 2.0, 0.0]]), np.array([0.2, 0.6]),
                           "bivariate Owen's T (exact)"),
    "polygon_triangle": (np.stack([_rot(0.1), _rot(2.2), _rot(4.1)]), np.array([0.8, 0.5, 0.9]),
                         "polygon Owen's T (exact)"),
    "polygon_open": (np.stack([_rot(0.0), _rot(0.7), _rot(1.2)]) * np.array([[1.0], [2.0], [0.5]]),
                     np.array([-0.3, 0.4, 0.2]), "polygon Owen's T (exact)"),
    "polygon_near_parallel": (np.array([[-0.99974851, 0.02242584], [-0.99495747, -0.1002977],
                                        [-0.99698412, 0.0776058]]),
                              np.array([-0.12128616, -1.23632543, -0.61681742]), "polygon Owen's T (exact)"),
    "polygon_rank2_in_3d": (np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [-1.0, -1.0, -2.0]]),
                            np.array([0.5, 0.7, 0.6]), "polygon Owen's T (exact)"),
    "rank3_trivariate": (np.array([[1.0, 0.2, -0.3], [0.1, 1.0, 0.5], [-0.7, 0.4, 1.0]]),
                         np.array([0.3, -0.2, 0.9]), "trivariate quadrature (exact)"),
    "rank3_qmc": (np.array([[1.0, 0.2, -0.3], [0.1, 1.0, 0.5], [-0.7, 0.4, 1.0], [0.3, -1.0, 0.2]]),
                  np.array([0.8, 0.5, 0.9, 0.7]), "quasi-Monte Carlo"),
    "rank4_genz": (np.eye(4) + 0.3 * np.ones((4, 4)), np.array([0.5, 0.2, 1.0, -0.1]), "Genz (scipy)"),
    "zero_row_mixed": (np.array([[1.0, 0.5], [0.0, 0.0], [-0.3, 1.0]]), np.array([0.4, 0.1, 0.3]),
                       "bivariate Owen's T (exact)"),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_prob_every_branch_vs_monte_carlo(name):
    A, b, method = CASES[name]
    poly = StandardPolytope(A)
    assert poly.method == method
    p, err = poly.prob_with_error(b)
    mc, _ = mc_prob(A, b, seed=zlib.crc32(name.encode()))
    se = np.sqrt(max(p * (1 - p), 0.0) / N_MC)
    assert abs(p - mc) <= 4 * se + 4 * err + 1e-12, (name, p, mc, se, err)


def test_prob_rank0_deterministic():
    poly = StandardPolytope(np.zeros((3, 2)))
    assert poly.prob(np.array([0.0, 1.0, 2.0])) == 1.0
    assert poly.prob(np.array([0.0, -1e-9, 2.0])) == 0.0


def test_prob_batched_shapes():
    A, b, _ = CASES["polygon_triangle"]
    poly = StandardPolytope(A)
    bb = b + np.random.default_rng(2).normal(0, 0.3, (4, 5, 3))
    out = poly.prob(bb)
    assert out.shape == (4, 5)
    loop = np.array([[poly.prob(bb[i, j]) for j in range(5)] for i in range(4)])
    np.testing.assert_allclose(out, loop, atol=1e-15, rtol=0)


def test_rank1_interval_closed_form():
    u = np.array([0.6, 0.8])
    poly = StandardPolytope(np.stack([2 * u, -u, 3 * u]))
    b = np.array([1.0, 0.5, 2.4])  # uᵀz ≤ 0.5, uᵀz ≥ −0.5, uᵀz ≤ 0.8 → [−0.5, 0.5]
    assert abs(poly.prob(b) - (special.ndtr(0.5) - special.ndtr(-0.5))) < 1e-15
    assert poly.prob(np.array([-1.0, -0.6, 2.4])) == 0.0  # empty interval


def test_polygon_with_redundant_row_equals_bivariate():
    rng = np.random.default_rng(3)
    for _ in range(20):
        U = np.stack([_rot(t) for t in rng.uniform(0, 2 * np.pi, 2)])
        b = rng.normal(0.3, 1.0, 2)
        # a third constraint that never binds inside {U z ≤ b}: a positive combination, loosened
        extra = U[0] + U[1]
        poly = StandardPolytope(np.vstack([U, extra]))
        assert poly.method == "polygon Owen's T (exact)"
        p = poly.prob(np.append(b, b.sum() + 1e-3))
        assert abs(p - bvn_quad(b[0], b[1], float(U[0] @ U[1]))) < 1e-13


def _argmin_cells_sum(W: np.ndarray, c: np.ndarray) -> float:
    """Σ_j P(z in cell j) for the partition of R^d into cells argmin_j (W_j·z + c_j)."""
    total = 0.0
    for j in range(W.shape[0]):
        others = [k for k in range(W.shape[0]) if k != j]
        total += float(StandardPolytope(W[j] - W[others]).prob(c[others] - c[j]))
    return total


@pytest.mark.parametrize("d", [2, 3])
def test_cells_of_a_partition_sum_to_one(d):
    """Exactness: the cells argmin_j (W_j·z + c_j) partition R^d, their probabilities sum to 1.

    Half the instances have nearly parallel score differences (W close to rank one), the hard case
    for a quadrature over one plane coordinate.
    """
    rng = np.random.default_rng(d)
    for trial in range(120 if d == 2 else 30):
        l = int(rng.integers(3, 6)) if d == 2 else 4
        W = rng.normal(0, 1, (l, d))
        if trial % 2:
            W = np.outer(rng.uniform(-3, 3, l), rng.normal(0, 1, d)) + 10 ** rng.uniform(-5, 0) * W
        if d == 3 and trial % 3 == 0:  # nearly coplanar score differences
            W[:, 2] = W[:, 0] - 2 * W[:, 1] + 10 ** rng.uniform(-6, -1) * W[:, 2]
        c = rng.normal(0, 1, l)
        assert abs(_argmin_cells_sum(W, c) - 1.0) < 1e-13, (trial, W, c)


def test_trivariate_vs_nested_quadrature():
    rng = np.random.default_rng(4)
    for trial in range(4):
        A = rng.normal(0, 1, (3, 3))
        if trial == 3:
            A[1] = A[0] + 0.05 * A[1]
        poly = StandardPolytope(A)
        assert poly.method == "trivariate quadrature (exact)"
        U = A / np.linalg.norm(A, axis=1, keepdims=True)
        b = rng.normal(0.3, 1.0, 3)
        ref = trivariate_quad(b / np.linalg.norm(A, axis=1), U @ U.T)
        assert abs(poly.prob(b) - ref) < 1e-11


def test_trivariate_deterministic_and_batched():
    A, b, _ = CASES["rank3_trivariate"]
    poly = StandardPolytope(A)
    bb = b + np.random.default_rng(5).normal(0, 0.5, (7, 3))
    out = poly.prob(bb)
    np.testing.assert_array_equal(out, poly.prob(bb))
    np.testing.assert_allclose(out, [poly.prob(x) for x in bb], atol=1e-15, rtol=0)


# ---------------------------------------------------------------------- first moments (Tallis)
@pytest.mark.parametrize("name", ["rank1_interval", "rank2_bivariate", "rank2_bivariate_3d", "polygon_triangle",
                                  "polygon_open", "polygon_rank2_in_3d", "rank3_trivariate", "zero_row_mixed"])
def test_first_moment_vs_monte_carlo(name):
    A, b, _ = CASES[name]
    m1 = StandardPolytope(A).first_moment(b)
    _, (mc, se) = mc_prob(A, b, seed=1 + zlib.crc32(name.encode()))
    assert np.all(np.abs(m1 - mc) <= 4 * se + 1e-12), (name, m1, mc, se)


def test_first_moment_interval_closed_form():
    u = np.array([0.6, 0.8, 0.0])
    poly = StandardPolytope(np.stack([u, -2 * u]))
    lo, up = -0.25, 0.5  # uᵀz ∈ [−0.25, 0.5]
    m1 = poly.first_moment(np.array([up, -2 * lo]))
    np.testing.assert_allclose(m1, u * (_phi(lo) - _phi(up)), atol=1e-15, rtol=0)


def test_first_moment_bivariate_closed_form():
    # E[z_1 1{z_1 ≤ h, z_2 ≤ k}] for independent coordinates = −φ(h) Φ(k)
    poly = StandardPolytope(np.eye(2))
    m1 = poly.first_moment(np.array([0.3, -0.7]))
    np.testing.assert_allclose(m1, [-_phi(0.3) * special.ndtr(-0.7), -_phi(-0.7) * special.ndtr(0.3)],
                               atol=1e-15, rtol=0)


def test_first_moment_of_whole_space_partition_is_zero():
    """Σ_j E[z 1{cell j}] = E[z] = 0 over a partition (exact identity)."""
    rng = np.random.default_rng(6)
    W, c = rng.normal(0, 1, (4, 2)), rng.normal(0, 1, 4)
    total = np.zeros(2)
    for j in range(4):
        others = [k for k in range(4) if k != j]
        total += StandardPolytope(W[j] - W[others]).first_moment(c[others] - c[j])
    np.testing.assert_allclose(total, 0.0, atol=1e-13)


def test_prob_rejects_wrong_b_shape():
    poly = StandardPolytope(np.eye(2))
    with pytest.raises(ValueError, match="b"):
        poly.prob(np.zeros(3))


def test_no_constraints_is_the_whole_space():
    poly = StandardPolytope(np.zeros((0, 2)))
    assert poly.prob(np.zeros(0)) == 1.0
    np.testing.assert_array_equal(poly.prob(np.zeros((3, 0))), np.ones(3))
    np.testing.assert_array_equal(poly.first_moment(np.zeros(0)), np.zeros(2))
