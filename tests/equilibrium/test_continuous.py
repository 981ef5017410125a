"""Tests of equilibrium.continuous against independent computations.

Second methods used here (none of them shares code with the module's ODE solves):
- the Hamiltonian matrix exponential for Γ(t) and Φ(t, T) (exact linear algebra),
- Van Loan's block exponential for controllability Gramians (closed forms of P(t)⁻¹ for q = 0
  and of the minimum-energy / terminal-penalty LQR solution y_λ),
- scipy's algebraic Riccati solver for long horizons,
- composite Gauss–Legendre quadrature of the paper's explicit integrals (eq:beta, eq:de0, theta1,
  theta2) with the closed-form Φ and R_1, R_2,
- direct simulation of the closed loop with the cost accumulated as an extra ODE state, and of an
  agent population (fixed-point property of Lemma lemma:existance1),
- the discrete game (equilibrium.Game), which must converge to the continuous formulas as dt → 0.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.polynomial.legendre import leggauss
from scipy.integrate import solve_ivp
from scipy.linalg import expm, solve_continuous_are

from equilibrium.continuous import ContinuousGame, from_game

PAPER_A = np.array([[0.0, 1.0], [0.02, -0.3]])
PAPER_B = np.array([[0.0], [0.3]])
PAPER_TARGETS = np.array([[-39.3, -10.0], [-27.0, 9.5], [0.0, 40.0]])


def _random_system(seed: int = 7):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(3, 3)) / np.sqrt(3)
    B = rng.normal(size=(3, 1))
    ctrb = np.hstack([B, A @ B, A @ A @ B])
    assert np.linalg.matrix_rank(ctrb) == 3
    targets = rng.normal(scale=10.0, size=(3, 3))
    return A, B, targets


# The paper's two examples (section 6) with the project's preset values of q, r, M, T (the
# paper does not state them), and a random controllable 3-state, single-input system.
SYSTEMS = {
    "paper_three_targets": dict(A=PAPER_A, B=PAPER_B, targets=PAPER_TARGETS,
                                q=1.0, r=1.0, M=50.0, T=10.0),
    "paper_binary": dict(A=np.eye(2), B=np.eye(2), targets=np.array([[-20.0, 0.0], [20.0, 0.0]]),
                         q=1.0, r=1.0, M=50.0, T=1.0),
    "random3": dict(zip(("A", "B", "targets"), _random_system(), strict=True),
                    q=2.0, r=0.5, M=30.0, T=2.0),
}


@pytest.fixture(scope="module", params=list(SYSTEMS))
def system(request):
    spec = SYSTEMS[request.param]
    return request.param, spec, ContinuousGame(**spec)


# --------------------------------------------------------------------------- independent references


def expm_batch(H: np.ndarray, s) -> np.ndarray:
    """(len(s), N, N) e^{H s_i} through the eigendecomposition H = V Λ V⁻¹ (exact for the
    diagonalizable matrices used here; checked against scipy's expm at the end points)."""
    s = np.atleast_1d(np.asarray(s, dtype=float))
    lam, V = np.linalg.eig(H)
    assert np.linalg.cond(V) < 1e6, "expm_batch needs a well-conditioned eigenbasis"
    Vinv = np.linalg.inv(V)
    E = np.real((V[None] * np.exp(lam[None, :] * s[:, None])[:, None, :]) @ Vinv)
    for i in (0, -1):
        np.testing.assert_allclose(E[i], expm(H * s[i]), rtol=1e-9, atol=1e-12 * np.abs(E[i]).max())
    return E


def hamiltonian_X_Y(spec, t):
    """[X; Y](t) = exp(H (t − T)) [I; M I] with H = [[A, −BBᵀ/r], [−q I, −Aᵀ]].

    (x, λ) = (X, Y) c solves the Hamiltonian system of the LQ problem, λ = Γ x, so Γ = Y X⁻¹;
    the closed-loop transition is X(t) X(T)⁻¹ = X(t), hence Φ(t, T) = X(t)⁻ᵀ (Π = −A_clᵀ).
    """
    A, B, q, r, M, T = (spec[k] for k in ("A", "B", "q", "r", "M", "T"))
    n = A.shape[0]
    H = np.block([[A, -B @ B.T / r], [-q * np.eye(n), -A.T]])
    t = np.atleast_1d(np.asarray(t, dtype=float))
    Z = expm_batch(H, t - T) @ np.vstack([np.eye(n), M * np.eye(n)])
    return Z[:, :n], Z[:, n:]


def gamma_closed(spec, t):
    X, Y = hamiltonian_X_Y(spec, t)
    return Y @ np.linalg.inv(X)


def phiT_closed(spec, t):
    """Φ(t, T) = X(t)⁻ᵀ."""
    X, _ = hamiltonian_X_Y(spec, t)
    return np.linalg.inv(np.swapaxes(X, 1, 2))


def gramian(A, Q, tau):
    """∫_0^τ e^{Au} Q e^{Aᵀu} du by Van Loan: expm([[−A, Q], [0, Aᵀ]] τ) = [[·, G], [0, F]],
    the integral is Fᵀ G. Batched over τ."""
    n = A.shape[0]
    C = np.zeros((2 * n, 2 * n))
    C[:n, :n], C[:n, n:], C[n:, n:] = -A, Q, A.T
    E = expm_batch(C, tau)
    return np.swapaxes(E[:, n:, n:], 1, 2) @ E[:, :n, n:]


def r1r2_closed(spec, t):
    """R_1, R_2 from the closed-form solution of min ∫ r/2|u|² + M/2|x(T) − p|², ẋ = Ax + Bu.

    The costate is n(t) = e^{Aᵀ(T−t)} M (x(T) − p) and u = −Bᵀn/r, so with
    W_t = ∫_0^t e^{Au}BBᵀe^{Aᵀu} du: x(T) = (I + M W_T / r)⁻¹ (e^{AT} x_0 + M W_T p / r) and
    x(t) = e^{At} x_0 − M/r W_t e^{Aᵀ(T−t)} (x(T) − p).
    """
    A, B, r, M, T = (spec[k] for k in ("A", "B", "r", "M", "T"))
    n = A.shape[0]
    t = np.atleast_1d(np.asarray(t, dtype=float))
    Wt = gramian(A, B @ B.T, t)
    WT = gramian(A, B @ B.T, [T])[0]
    K = np.linalg.inv(np.eye(n) + M / r * WT)
    eAt = expm_batch(A, t)
    eATs = expm_batch(A.T, T - t)
    R1 = eAt - (M / r) * Wt @ eATs @ K @ expm(A * T)
    R2 = (M / r) * Wt @ eATs @ K
    return R1, R2


class Panels:
    """Composite Gauss–Legendre rule on [a, b]: ``panels`` panels of ``order`` nodes, graded
    quadratically toward b (where Γ and Φ(·, T) have their fast terminal transient)."""

    def __init__(self, a: float, b: float, panels: int = 16, order: int = 10):
        self.x, self.w = leggauss(order)
        u = np.linspace(0.0, 1.0, panels + 1)
        self.edges = a + (b - a) * (1.0 - (1.0 - u) ** 2)
        h = np.diff(self.edges) / 2
        mid = (self.edges[1:] + self.edges[:-1]) / 2
        self.nodes = (mid[:, None] + h[:, None] * self.x).ravel()
        self.weights = (h[:, None] * self.w).ravel()
        self.panel = np.repeat(np.arange(panels), order)

    def integrate(self, values: np.ndarray) -> np.ndarray:
        """∫_a^b f from its values (N, ...) at ``nodes``."""
        return np.tensordot(self.weights, values, axes=(0, 0))

    def tail(self, g) -> np.ndarray:
        """(N, ...) the inner integrals ∫_{η_i}^b g(σ) dσ at every node η_i (g vectorized)."""
        P, o = len(self.edges) - 1, len(self.x)
        gv = g(self.nodes)
        full = np.einsum("po,po...->p...", self.weights.reshape(P, o), gv.reshape(P, o, *gv.shape[1:]))
        after = np.cumsum(full[::-1], axis=0)[::-1]
        after = np.concatenate([after[1:], np.zeros_like(after[:1])])
        h = (self.edges[self.panel + 1] - self.nodes) / 2
        sub = (self.nodes + h)[:, None] + h[:, None] * self.x
        gs = g(sub.ravel()).reshape(len(self.nodes), o, *gv.shape[1:])
        return after[self.panel] + np.einsum("io,io...->i...", h[:, None] * self.w, gs)


def explicit_basin_coefficients(spec, panels: int = 16, order: int = 10):
    """β_jk, δ_jk (eq:de0), θ_jk (theta1), ξ_jk (theta2) by quadrature of the printed integrals.

    With ∫_T^0 ∫_T^η = ∫_0^T ∫_η^T and Ψ(η, T, η, σ) = Φ(η, T)ᵀ BBᵀ Φ(η, T) Φ(T, σ):
    C_i = ∫_0^T Φ(η,T)ᵀBBᵀΦ(η,T) [∫_η^T Φ(T,σ) R_i(σ) dσ] dη, S = −∫_0^T Φ(η,T)ᵀBBᵀΦ(η,T) dη.
    """
    B, q, r, M, T, p = (spec[k] for k in ("B", "q", "r", "M", "T", "targets"))
    BB = B @ B.T
    quad = Panels(0.0, T, panels, order)
    F = phiT_closed(spec, quad.nodes)
    f = np.swapaxes(F, 1, 2) @ BB @ F

    def phi_T_sigma(s):  # Φ(T, σ) = Φ(σ, T)⁻¹ = X(σ)ᵀ
        return np.swapaxes(hamiltonian_X_Y(spec, s)[0], 1, 2)

    def inner(s):  # (N, 2, n, n): Φ(T, σ) R_1(σ) and Φ(T, σ) R_2(σ)
        return phi_T_sigma(s)[:, None] @ np.stack(r1r2_closed(spec, s), axis=1)

    C1, C2 = np.moveaxis(quad.integrate(f[:, None] @ quad.tail(inner)), 0, 0)
    S = -quad.integrate(f)
    F0 = phiT_closed(spec, [0.0])[0]
    dp = p[None, :, :] - p[:, None, :]  # p_k − p_j at [j, k]
    beta = M * dp @ F0.T
    e = 0.5 * M * np.sum(p * p, axis=1) + 0.5 * M**2 / r * np.einsum("ki,ij,kj->k", p, S, p)
    delta = e[None, :] - e[:, None]
    theta = (M * q / r) * (-dp) @ C1
    xi = (M * q / r) * (-dp) @ C2
    return beta, delta, theta, xi


def smooth_path(n: int, T: float):
    """A generic smooth tracked path x̂(t)."""
    c0 = np.linspace(-3.0, 4.0, n)
    c1 = np.linspace(2.0, -1.0, n)
    c2 = np.linspace(0.5, 1.5, n)

    def path(t):
        t = np.asarray(t, dtype=float)
        return (c0 + c1 * np.sin(2.0 * np.pi * t[..., None] / T) + c2 * t[..., None] / T)

    return path


def relerr(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / max(np.max(np.abs(b)), 1e-300))


# --------------------------------------------------------------------------- validation


def test_validation_errors_name_the_argument():
    spec = SYSTEMS["paper_binary"]
    with pytest.raises(ValueError, match="A"):
        ContinuousGame(**{**spec, "A": np.ones((2, 3))})
    with pytest.raises(ValueError, match="B"):
        ContinuousGame(**{**spec, "B": np.ones((3, 1))})
    with pytest.raises(ValueError, match="targets"):
        ContinuousGame(**{**spec, "targets": np.ones((2, 3))})
    for name, bad in (("r", 0.0), ("M", -1.0), ("T", 0.0), ("q", -0.5), ("rtol", 0.0)):
        with pytest.raises(ValueError, match=name):
            ContinuousGame(**{**spec, name: bad})
    g = ContinuousGame(**spec)
    with pytest.raises(ValueError, match="t must lie"):
        g.gamma(1.5 * spec["T"])
    with pytest.raises(ValueError, match="split"):
        g.mean_path([0.0, 0.0], [0.7, 0.7], 0.0)
    with pytest.raises(ValueError, match="xbar0"):
        g.mean_path([0.0, 0.0, 0.0], [0.5, 0.5], 0.0)
    with pytest.raises(ValueError, match="path"):
        g.tracking(np.zeros((10, 3)))
    with pytest.raises(ValueError, match="times"):
        g.tracking(np.zeros((10, 2)), times=np.linspace(0.0, 0.5, 10))
    with pytest.raises(ValueError, match="kind"):
        g.tracking(np.zeros((10, 2)), kind="quadratic")
    with pytest.raises(TypeError, match="missing"):
        from_game(object())


# --------------------------------------------------------------------------- Riccati solutions


def test_gamma_and_phi_match_hamiltonian_exponential(system):
    """Γ(t) (eq:abd-1) and Φ(t, η) (TM) against the Hamiltonian matrix exponential."""
    _, spec, g = system
    t = np.linspace(0.0, spec["T"], 37)
    assert relerr(g.gamma(t), gamma_closed(spec, t)) < 1e-9
    Gam = g.gamma(t)
    np.testing.assert_allclose(Gam, np.swapaxes(Gam, 1, 2), atol=0)
    # Φ(t, T) and a general Φ(t, η) = Φ(t, T) Φ(η, T)⁻¹
    FT = phiT_closed(spec, t)
    assert relerr(g.Phi(t, np.full_like(t, spec["T"])), FT) < 1e-9
    eta = t[::-1].copy()
    assert relerr(g.Phi(t, eta), FT @ np.linalg.inv(FT[::-1])) < 1e-8
    # Π is the generator of Φ: central difference in t
    h = 1e-5 * spec["T"]
    s = 0.37 * spec["T"]
    dPhi = (g.Phi(s + h, 0.2 * spec["T"]) - g.Phi(s - h, 0.2 * spec["T"])) / (2 * h)
    assert relerr(dPhi, g.Pi(s) @ g.Phi(s, 0.2 * spec["T"])) < 1e-6
    # Ψ (exp-psi)
    a, b, c, d = 0.1, 0.9, 0.4, 0.6
    a, b, c, d = (v * spec["T"] for v in (a, b, c, d))
    B = spec["B"]
    np.testing.assert_allclose(g.Psi(a, b, c, d), g.Phi(a, b).T @ B @ B.T @ g.Phi(c, d),
                               rtol=1e-12, atol=1e-14)


def test_P_matches_gramian_formula_for_its_inverse(system):
    """q = 0 (aux_riccati): S = P⁻¹ solves Ṡ = AS + SAᵀ − BBᵀ/r, S(T) = I/M, so with τ = T − t
    P(t)⁻¹ = e^{−Aτ} e^{−Aᵀτ} / M + (1/r) ∫_0^τ e^{−Au} BBᵀ e^{−Aᵀu} du."""
    _, spec, g = system
    A, B, r, M, T = (spec[k] for k in ("A", "B", "r", "M", "T"))
    t = np.linspace(0.0, T, 29)
    tau = T - t
    E = expm_batch(-A, tau)
    Sinv = E @ np.swapaxes(E, 1, 2) / M + gramian(-A, B @ B.T, tau) / r
    assert relerr(g.P(t), np.linalg.inv(Sinv)) < 1e-9
    # P is Γ of the same game with q = 0
    g0 = ContinuousGame(**{**spec, "q": 0.0})
    assert relerr(g0.gamma(t), g.P(t)) < 1e-9


@pytest.mark.parametrize("name", ["paper_three_targets", "paper_binary", "random3"])
def test_gamma_tends_to_care_solution_for_long_horizon(name):
    """Γ(0) → X of AᵀX + XA − XBBᵀX/r + qI = 0 as T → ∞ (error ~ e^{−2αT}, α the closed-loop
    decay rate; T is chosen so that e^{−2αT} < 1e-13)."""
    spec = SYSTEMS[name]
    A, B, q, r = spec["A"], spec["B"], spec["q"], spec["r"]
    X = solve_continuous_are(A, B, q * np.eye(A.shape[0]), r * np.eye(B.shape[1]))
    alpha = -np.max(np.linalg.eigvals(A - B @ B.T @ X / r).real)
    assert alpha > 0
    T = 30.0 / (2 * alpha)
    g = ContinuousGame(**{**spec, "T": T})
    assert relerr(g.gamma(0.0), X) < 1e-8
    # and it is not the finite-horizon value: the short-horizon Γ(0) differs from X
    assert relerr(ContinuousGame(**spec).gamma(0.0), X) > 1e-4


# --------------------------------------------------------------------------- mean path (eq:r1r2)


def test_R1_R2_match_minimum_energy_closed_form(system):
    """y_λ = R_1 x̄_0 + R_2 p_λ is the optimal state of the q = 0 LQR with terminal point p_λ."""
    _, spec, g = system
    t = np.linspace(0.0, spec["T"], 41)
    R1, R2 = r1r2_closed(spec, t)
    assert relerr(g.R1(t), R1) < 1e-9
    assert relerr(g.R2(t), R2) < 1e-9
    assert relerr(g.R1(t), g.Phi_P(t, np.zeros_like(t))) < 1e-9
    # the printed integral of eq:r1r2 for R_2, by quadrature with Φ_P
    T = spec["T"]
    quad = Panels(0.0, 0.6 * T, 8, 12)
    B = spec["B"]
    s = quad.nodes
    integrand = g.Phi_P(np.full_like(s, 0.6 * T), s) @ B @ B.T @ np.swapaxes(
        g.Phi_P(np.full_like(s, T), s), 1, 2)
    assert relerr(spec["M"] / spec["r"] * quad.integrate(integrand), g.R2(0.6 * T)) < 1e-9


def test_mean_path_is_replicated_by_tracking_population(system):
    """Fixed-point property (Lemma lemma:existance1): agents tracking y_λ with the law eq:ctr,
    split over the targets with mean target p_λ, have mean trajectory y_λ."""
    _, spec, g = system
    n, l = spec["A"].shape[0], spec["targets"].shape[0]
    rng = np.random.default_rng(3)
    N = 2 * l + 1
    X0 = rng.normal(scale=3.0, size=(N, n)) + np.linspace(-5, 5, n)
    assign = np.arange(N) % l  # arbitrary choices: T_λ's fixed point exists for every λ
    split = np.bincount(assign, minlength=l) / N
    xbar0 = X0.mean(axis=0)
    path = lambda t: g.mean_path(xbar0, split, t)  # noqa: E731
    tr = g.tracking(path)
    A, B, r = spec["A"], spec["B"], spec["r"]

    def rhs(t, y):
        X = y.reshape(N, n)
        U = -(X @ g.gamma(t) + tr.beta(t)[assign]) @ B / r
        return (X @ A.T + U @ B.T).ravel()

    ts = np.linspace(0.0, spec["T"], 21)
    sol = solve_ivp(rhs, (0.0, spec["T"]), X0.ravel(), method="DOP853", rtol=1e-11, atol=1e-12,
                    t_eval=ts)
    mean = sol.y.reshape(N, n, -1).mean(axis=0).T
    assert relerr(mean, g.mean_path(xbar0, split, ts)) < 1e-7
    # and y_λ ≠ a wrong split's path (the check can fail)
    other = np.roll(split, 1)
    if not np.allclose(other @ spec["targets"], split @ spec["targets"]):
        assert relerr(mean, g.mean_path(xbar0, other, ts)) > 1e-3


# --------------------------------------------------------------------------- tracking


def _closed_loop_cost(g, spec, tr, path, x0, k, perturb=None):
    """J_k of eq:indivi_cost along the closed loop u = control + perturbation, by solve_ivp."""
    A, B, q, r, M, T = (spec[key] for key in ("A", "B", "q", "r", "M", "T"))
    n = A.shape[0]

    def rhs(t, y):
        x = y[:n]
        u = tr.control(t, x, k) + (0.0 if perturb is None else perturb(t))
        e = x - path(t)
        return np.concatenate([A @ x + B @ u, [0.5 * q * e @ e + 0.5 * r * u @ u]])

    sol = solve_ivp(rhs, (0.0, T), np.concatenate([x0, [0.0]]), method="DOP853", rtol=1e-12,
                    atol=1e-12)
    xT = sol.y[:n, -1]
    d = xT - spec["targets"][k]
    return sol.y[n, -1] + 0.5 * M * d @ d


def test_cost_to_go_equals_closed_loop_cost_and_is_optimal(system):
    """½xᵀΓ(0)x + β_k(0)ᵀx + δ_k(0) equals the cost of the closed loop of eq:ctr (direct
    quadrature), and perturbing the control raises the cost quadratically (first variation 0)."""
    _, spec, g = system
    n, l = spec["A"].shape[0], spec["targets"].shape[0]
    path = smooth_path(n, spec["T"])
    tr = g.tracking(path)
    x0 = np.linspace(-4.0, 6.0, n)
    V = tr.cost_to_go(x0)
    assert V.shape == (l,)
    assert tr.cost_to_go(np.stack([x0, x0])).shape == (2, l)
    for k in range(l):
        J = _closed_loop_cost(g, spec, tr, path, x0, k)
        assert abs(J - V[k]) < 1e-8 * abs(V[k])
    m = spec["B"].shape[1]
    v = lambda t: np.full(m, np.cos(3.0 * t / spec["T"]) + 0.5)  # noqa: E731
    J0 = V[0]
    for eps in (1e-2, 2e-2):
        J = _closed_loop_cost(g, spec, tr, path, x0, 0, perturb=lambda t, e=eps: e * v(t))
        assert J > J0
    J1 = _closed_loop_cost(g, spec, tr, path, x0, 0, perturb=lambda t: 1e-2 * v(t)) - J0
    J2 = _closed_loop_cost(g, spec, tr, path, x0, 0, perturb=lambda t: 2e-2 * v(t)) - J0
    assert J2 / J1 == pytest.approx(4.0, rel=1e-3)


def test_tracking_matches_explicit_formula(system):
    """β_k(t), δ_k(t) from the ODEs (eq:abd-2, eq:abd-3) against eq:beta by quadrature, with
    the closed-form Φ. With ∫_T^t = −∫_t^T and u(η) = ∫_η^T Φ(T,σ) x̂(σ) dσ:
    β_k(t) = −M Φ(t,T) p_k − q Φ(t,T) u(t),
    δ_k(t) = M|p_k|²/2 + q/2 ∫_t^T |x̂|² − M²/(2r) p_kᵀ[∫_t^T FᵀBBᵀF] p_k
             − Mq/r p_kᵀ ∫_t^T FᵀBBᵀF u − q²/(2r) ∫_t^T uᵀFᵀBBᵀF u,  F(η) = Φ(η, T)."""
    _, spec, g = system
    A, B, q, r, M, T, p = (spec[k] for k in ("A", "B", "q", "r", "M", "T", "targets"))
    n = A.shape[0]
    path = smooth_path(n, T)
    tr = g.tracking(path)

    def phi_T_sigma(s):
        return np.swapaxes(hamiltonian_X_Y(spec, s)[0], 1, 2)

    for t0 in (0.0, 0.35 * T):
        quad = Panels(t0, T)
        u = quad.tail(lambda s: np.einsum("sij,sj->si", phi_T_sigma(s), path(s)))
        u0 = quad.integrate(phi_T_sigma(quad.nodes) @ path(quad.nodes)[..., None])[:, 0]
        F = phiT_closed(spec, quad.nodes)
        f = np.swapaxes(F, 1, 2) @ B @ B.T @ F
        Ft = phiT_closed(spec, [t0])[0]
        beta = -M * p @ Ft.T - q * (Ft @ u0)[None, :]
        xh = path(quad.nodes)
        fu = np.einsum("sij,sj->si", f, u)
        delta = (0.5 * M * np.sum(p * p, 1) + 0.5 * q * quad.integrate(np.sum(xh * xh, 1))
                 - 0.5 * M**2 / r * np.einsum("ki,ij,kj->k", p, quad.integrate(f), p)
                 - M * q / r * p @ quad.integrate(fu)
                 - 0.5 * q**2 / r * quad.integrate(np.sum(u * fu, 1)))
        assert relerr(tr.beta(t0), beta) < 1e-8
        assert relerr(tr.delta(t0), delta) < 1e-8


def test_sampled_path_matches_callable(system):
    """A path given as samples on a grid (spline-interpolated) gives the callable's solution up to
    the interpolation error; linear interpolation is a coarser but still close approximation."""
    _, spec, g = system
    n, T = spec["A"].shape[0], spec["T"]
    path = smooth_path(n, T)
    ref = g.tracking(path)
    ts = np.linspace(0.0, T, 401)
    cub = g.tracking(path(ts))
    ts_lin = ts[::10]  # linear interpolation has a kink at every sample: the solver slows there
    lin = g.tracking(path(ts_lin), times=ts_lin, kind="linear")
    x0 = np.linspace(1.0, -2.0, n)
    V = ref.cost_to_go(x0)
    e_cub = relerr(cub.cost_to_go(x0), V)
    e_lin = relerr(lin.cost_to_go(x0), V)
    assert e_cub < 1e-9
    assert 10 * e_cub < e_lin < 1e-2
    assert relerr(cub.beta(ts[::20]), ref.beta(ts[::20])) < 1e-8


# --------------------------------------------------------------------------- basins


def test_basin_coefficients_match_explicit_integrals(system):
    """eq:de0, theta1, theta2 by quadrature of the printed integrals vs the module's ODEs."""
    _, spec, g = system
    bc = g.basin_coefficients()
    l, n = spec["targets"].shape
    assert bc.beta.shape == (l, l, n) and bc.delta.shape == (l, l)
    assert bc.theta.shape == (l, l, n) and bc.xi.shape == (l, l, n)
    beta, delta, theta, xi = explicit_basin_coefficients(spec)
    assert relerr(bc.beta, beta) < 1e-9
    scale = 0.5 * spec["M"] * np.max(np.sum(spec["targets"] ** 2, axis=1))
    assert np.max(np.abs(bc.delta - delta)) < 1e-9 * scale
    assert relerr(bc.theta, theta) < 1e-8
    assert relerr(bc.xi, xi) < 1e-8


def test_basin_coefficients_agree_with_tracking_the_mean_path(system):
    """Third route: track y_λ (eq:abd-2/3) and read the basin inequalities of eq:da,
    (β_j(0) − β_k(0))ᵀx ≤ δ_k(0) − δ_j(0); they must equal β_jk and δ_jk + θ_jk·x̄_0 + ξ_jk·p_λ."""
    _, spec, g = system
    l, n = spec["targets"].shape
    bc = g.basin_coefficients()
    xbar0 = np.linspace(-6.0, 3.0, n)
    split = np.arange(1, l + 1) / np.arange(1, l + 1).sum()
    tr = g.tracking(lambda t: g.mean_path(xbar0, split, t))
    b0, d0 = tr.beta(0.0), tr.delta(0.0)
    assert relerr(b0[:, None, :] - b0[None, :, :], bc.beta) < 1e-9
    rhs = bc.rhs(xbar0, g.p_lambda(split))
    scale = np.max(np.abs(d0))
    assert np.max(np.abs((d0[None, :] - d0[:, None]) - rhs)) < 1e-9 * scale
    # choice() is the argmin of the tracking costs (ties to the lowest index)
    X = np.random.default_rng(0).normal(scale=15.0, size=(200, n))
    np.testing.assert_array_equal(bc.choice(X, xbar0, g.p_lambda(split)),
                                  np.argmin(tr.cost_to_go(X), axis=1))


# --------------------------------------------------------------------------- discrete → continuous


STEPS = (100, 200, 400, 800, 1600, 3200)


def _fit_order(steps, errors) -> float:
    return float(-np.polyfit(np.log(steps), np.log(errors), 1)[0])


def _discrete_quantities(game, times=None):
    b = game.basins
    mpm = game.mean_path_map
    return {"Gamma0": game.gains.Gamma[0], "P": mpm.P, "R1": mpm.R1, "R2": mpm.R2,
            "beta": b.beta, "delta": b.delta, "theta": b.theta, "xi": b.xi}


def _continuous_quantities(cg, times):
    bc = cg.basin_coefficients()
    return {"Gamma0": cg.gamma(0.0), "P": cg.P(times), "R1": cg.R1(times), "R2": cg.R2(times),
            "beta": bc.beta, "delta": bc.delta, "theta": bc.theta, "xi": bc.xi}


# Expected orders. The running cost is a left Riemann sum: O(dt) for everything involving q.
# P, R1, R2 (q = 0) converge at O(dt²) on the grid: with Qd = 0 the discrete problem is the
# continuous one restricted to piecewise-constant controls, whose optimum is the cell average of
# a smooth function, and cell-average errors integrate to O(dt²) against smooth kernels.
ORDER_BANDS = {"Gamma0": (0.8, 1.2), "P": (1.8, 2.2), "R1": (1.8, 2.2), "R2": (1.8, 2.2),
               "beta": (0.8, 1.2), "delta": (0.8, 1.2), "theta": (0.8, 1.2), "xi": (0.8, 1.2)}
# θ of the three-target paper system: its O(dt) coefficient is ~1e-3 of θ and the O(dt²) term
# has the opposite sign, so the error changes sign near K ≈ 300 and only reaches its
# asymptotic slope for K ≳ 10⁴. There the Richardson check below carries the test.
PRE_ASYMPTOTIC = {("paper_three_targets", "theta")}


def test_discrete_game_converges_to_continuous_formulas(system):
    """Errors of the discrete game (equilibrium.Game, steps K) against the continuous formulas for
    K = 100 … 3200 (relative max-errors; P, R_1, R_2 as the max over the grid t_k = k dt).

    Observed fitted orders (printed with -s): Γ_0 1.00–1.01, δ_jk 1.00–1.02, ξ_jk 0.99–1.00,
    θ_jk 1.03–1.04 (0.82 for the three-target system, pre-asymptotic, see PRE_ASYMPTOTIC),
    β_jk 1.06–1.12 (a large O(dt²) term: local orders fall from 1.3 to 1.02 over the range),
    and 2.000 for P, R_1, R_2. A second check that does not need the asymptotic regime: the
    Richardson extrapolation 2 X(2K) − X(K) removes the O(dt) term, so its error must converge
    at order ≈ 2 (observed 2.00; asserted in [1.7, 2.3]) for every first-order quantity; this
    fails if the discrete and continuous limits differ."""
    game_mod = pytest.importorskip("equilibrium.game")
    name, spec, cg = system
    errors: dict[str, list[float]] = {}
    rich: dict[str, list[float]] = {}
    cont = None
    prev = None
    for K in STEPS:
        game = game_mod.Game(spec["A"], spec["B"], spec["targets"], q=spec["q"], r=spec["r"],
                             M=spec["M"], T=spec["T"], steps=K)
        assert game.dt == pytest.approx(spec["T"] / K)
        times = np.arange(K + 1) * game.dt
        disc = _discrete_quantities(game)
        cont = _continuous_quantities(cg, times)
        for key, val in disc.items():
            scale = np.max(np.abs(cont[key]))
            if scale == 0.0:  # e.g. δ_jk = 0 for targets symmetric about the origin
                assert np.max(np.abs(val)) < 1e-12 * max(1.0, spec["M"])
                continue
            errors.setdefault(key, []).append(np.max(np.abs(val - cont[key])) / scale)
            if prev is not None and val.shape == cont[key].shape and key in ("Gamma0", "beta",
                                                                             "delta", "theta", "xi"):
                rich.setdefault(key, []).append(
                    np.max(np.abs(2 * val - prev[key] - cont[key])) / scale)
        prev = disc
    report = []
    for key, errs in errors.items():
        order = _fit_order(STEPS, errs)
        report.append(f"{key}: order {order:.3f} (errors {errs[0]:.2e} → {errs[-1]:.2e})")
        lo, hi = ORDER_BANDS[key]
        if (name, key) in PRE_ASYMPTOTIC:
            assert errs[-1] < 0.1 * errs[0], (key, errs)
        else:
            assert lo <= order <= hi, (name, key, order, errs)
    for key, errs in rich.items():
        order = _fit_order(STEPS[1:], errs)
        report.append(f"{key} (Richardson): order {order:.3f}")
        assert 1.7 <= order <= 2.3, (name, key, order, errs)
    print(f"\n[{name}] " + "; ".join(report))


def test_from_game_reads_the_discrete_game():
    game_mod = pytest.importorskip("equilibrium.game")
    spec = SYSTEMS["paper_three_targets"]
    game = game_mod.Game(spec["A"], spec["B"], spec["targets"], q=spec["q"], r=spec["r"],
                         M=spec["M"], T=spec["T"], steps=10)
    cg = from_game(game)
    for key in ("A", "B", "targets"):
        np.testing.assert_array_equal(getattr(cg, key), spec[key])
    assert (cg.q, cg.r, cg.M, cg.T) == (spec["q"], spec["r"], spec["M"], spec["T"])


@settings(max_examples=15, deadline=None)
@given(a=st.floats(-1.0, 1.0), b=st.floats(0.2, 2.0), q=st.floats(0.1, 5.0),
       r=st.floats(0.2, 5.0), M=st.floats(1.0, 100.0), T=st.floats(0.2, 3.0))
def test_scalar_game_xi_sign_remark(a, b, q, r, M, T):
    """Remark after Theorem theorem:fixed1: for n = 1, ξ_12 (p_1 − p_2) ≥ 0 (Φ, Φ_P are positive
    exponentials), and θ_12, β_12 have the signs the explicit formulas give for scalars:
    β_12 = M Φ(0,T)(p_2 − p_1) and ξ_12 (p_1 − p_2) = Mq/r (p_1 − p_2)² ∫∫ Ψ R_2 with Ψ, R_2 > 0."""
    g = ContinuousGame(A=[[a]], B=[[b]], targets=[[-1.0], [1.5]], q=q, r=r, M=M, T=T)
    bc = g.basin_coefficients()
    p1, p2 = -1.0, 1.5
    assert bc.xi[0, 1, 0] * (p1 - p2) > 0
    assert bc.beta[0, 1, 0] * (p2 - p1) > 0
    assert g.R2(T)[0, 0] > 0 and g.R1(T)[0, 0] > 0
