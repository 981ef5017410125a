"""Gaussian probabilities and moments of quadric regions (equilibrium.nonuniform_quadric).

Independent references: Monte Carlo with 10^6 samples (4 standard errors), the noncentral χ²
distribution for balls, the closed-form half-space formula and the exact Gaussian polytope
probabilities (Owen's T) of equilibrium.gaussian_polytope for linear partitions.
"""

import numpy as np
import pytest
from scipy import special, stats

from equilibrium.gaussian_polytope import StandardPolytope
from equilibrium.nonuniform_quadric import _NODES, _WG15, _WK, argmin_cells, gaussian_quadric_probability


def test_gauss_kronrod_rules_are_exact_for_polynomials_of_their_degree():
    for deg in range(30):
        exact = 2.0 / (deg + 1) if deg % 2 == 0 else 0.0
        kron = np.sum(_WK * _NODES**deg)
        gauss = np.sum(_WG15 * _NODES**deg)
        if deg <= 22:
            assert abs(kron - exact) < 1e-14, deg
        if deg <= 13:
            assert abs(gauss - exact) < 1e-14, deg
        if deg in (14, 16):  # the embedded Gauss rule is not exact beyond 13: the error estimate is real
            assert abs(gauss - exact) > 1e-6


def _random_partition(d, l, seed):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((l, d, d))
    A = A + np.swapaxes(A, 1, 2)
    b = 2.0 * rng.standard_normal((l, d))
    c = rng.standard_normal(l)
    return A, b, c


def _monte_carlo(A, b, c, size, seed):
    """P, E[z 1], and their standard errors by sampling z ~ N(0, I) and taking the argmin."""
    l, d = b.shape
    rng = np.random.default_rng(seed)
    P, M1, seP, seM = [], [], [], []
    for _ in range(size // 250_000):
        Z = rng.standard_normal((250_000, d))
        f = 0.5 * np.einsum("ni,jik,nk->nj", Z, A, Z) + Z @ b.T + c
        ind = np.argmin(f, axis=1)[:, None] == np.arange(l)
        P.append(ind.mean(axis=0))
        M1.append(np.einsum("nj,ni->ji", ind, Z) / Z.shape[0])
        seP.append(ind.var(axis=0))
        seM.append(np.einsum("nj,ni->ji", ind, Z**2) / Z.shape[0])
    P, M1 = np.mean(P, axis=0), np.mean(M1, axis=0)
    varP = np.mean(seP, axis=0)
    varM = np.mean(seM, axis=0) - M1**2
    return P, M1, np.sqrt(varP / size), np.sqrt(varM / size)


@pytest.mark.parametrize("d, l, seed", [(1, 3, 0), (2, 2, 1), (2, 3, 2), (2, 4, 5), (3, 2, 3)])
def test_argmin_cells_agree_with_monte_carlo(d, l, seed):
    A, b, c = _random_partition(d, l, seed)
    cm = argmin_cells(A, b, c)
    P, M1, seP, seM = _monte_carlo(A, b, c, 1_000_000, seed + 100)
    assert np.isclose(cm.prob.sum(), 1.0, atol=1e-9)
    assert np.all(np.abs(cm.prob - P) <= 4 * seP + cm.error + 1e-12), (cm.prob, P, seP)
    assert np.all(np.abs(cm.first - M1) <= 4 * seM + cm.error + 1e-12), (cm.first, M1, seM)
    # the cells partition the space: total first moment 0, total second moment I
    assert np.allclose(cm.first.sum(axis=0), 0.0, atol=1e-9 + 10 * cm.error)
    assert np.allclose(cm.second.sum(axis=0), np.eye(d), atol=1e-9 + 10 * cm.error)
    expected = {1: "exact", 2: "quadrature estimate", 3: "standard error"}[d]
    assert cm.error_kind == expected


def test_linear_partition_equals_exact_polytope_probabilities():
    """Equal quadratic parts cancel: the cells are polygons, computed exactly by Owen's T."""
    rng = np.random.default_rng(7)
    l, d = 3, 2
    common = rng.standard_normal((d, d))
    A = np.repeat((common + common.T)[None], l, axis=0)
    b = 1.5 * rng.standard_normal((l, d))
    c = 0.5 * rng.standard_normal(l)
    cm = argmin_cells(A, b, c, tol=1e-12)
    for j in range(l):
        others = [k for k in range(l) if k != j]
        poly = StandardPolytope(b[j] - b[others])
        rhs = c[others] - c[j]
        assert abs(cm.prob[j] - float(poly.prob(rhs))) < 1e-10
        assert np.allclose(cm.first[j], poly.first_moment(rhs), atol=1e-10)


def test_quadric_probability_of_a_half_space_equals_the_closed_form():
    mean = np.array([0.3, -1.0])
    cov = np.array([[2.0, 0.6], [0.6, 1.0]])
    g = np.array([1.0, -2.0])
    c = 0.7
    s = np.sqrt(g @ cov @ g)
    t = -(g @ mean + c) / s
    p = special.ndtr(t)
    first = mean * p - cov @ g / s * np.exp(-0.5 * t * t) / np.sqrt(2 * np.pi)
    exact = gaussian_quadric_probability(mean, cov, np.zeros((2, 2)), g, c)
    quad = gaussian_quadric_probability(mean, cov, np.zeros((2, 2)), g, c, method="quadric", tol=1e-13)
    assert exact.error_kind == "exact" and quad.error_kind == "quadrature estimate"
    assert abs(exact.prob - p) < 1e-14 and abs(quad.prob - p) < 1e-11
    assert np.allclose(exact.first, first, atol=1e-14) and np.allclose(quad.first, first, atol=1e-11)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_ball_probability_is_the_noncentral_chi2_cdf(n):
    mean = np.linspace(0.4, 1.2, n)
    radius2 = 2.0
    res = gaussian_quadric_probability(mean, np.eye(n), np.eye(n), np.zeros(n), -radius2)
    exact = stats.ncx2.cdf(radius2, df=n, nc=mean @ mean)
    tol = {1: 1e-12, 2: 1e-10, 3: 4 * res.error}[n]
    assert abs(res.prob - exact) <= tol, (res.prob, exact, res.error)


def test_degenerate_distributions():
    # rank-one covariance in 2-D: the region reduces to an interval of the 1-D Gaussian coordinate
    u = np.array([0.6, 0.8])
    cov = 2.0 * np.outer(u, u)
    Q = np.eye(2)
    res = gaussian_quadric_probability(np.zeros(2), cov, Q, np.zeros(2), -1.0)  # |x|² ≤ 1, x = √2 t u
    assert abs(res.prob - (2 * special.ndtr(1 / np.sqrt(2)) - 1)) < 1e-13
    # zero covariance: a point mass
    pm = gaussian_quadric_probability(np.array([0.1, 0.2]), np.zeros((2, 2)), Q, np.zeros(2), -1.0)
    assert pm.prob == 1.0 and np.allclose(pm.first, [0.1, 0.2])


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="Q must have shape"):
        gaussian_quadric_probability(np.zeros(2), np.eye(2), np.eye(3), np.zeros(2), 0.0)
    with pytest.raises(ValueError, match="method"):
        gaussian_quadric_probability(np.zeros(2), np.eye(2), np.eye(2), np.zeros(2), 0.0, method="mc")
    with pytest.raises(ValueError, match="rotation"):
        argmin_cells(np.zeros((2, 2, 2)), np.zeros((2, 2)), np.zeros(2), rotation=np.eye(3))
