"""Fixed points of the path operator G_p of the nonuniform game (eq:meaninit, Theorem
Theorem 8 (``lemma:existanceinit``)), on the discretized path x̂ ∈ R^{(K+1)×n}.

G_p(x̂) = Σ_θ w_θ Σ_j [Φ_j^θ m_j^θ(x̂) + P_j^θ(x̂) o_j^θ(x̂)] (module :mod:`equilibrium.nonuniform`)
with the basin statistics P_j^θ = P_θ(D_j^θ(x̂)), m_j^θ = E_θ[x0 1_{D_j^θ(x̂)}]. The offsets o_j^θ
are affine in x̂ and the basins depend on x̂ only through the (l − 1)(n + 1) coefficient
differences (β_j − β_1, δ_j − δ_1) of each type, which are affine (β) and quadratic (δ) in x̂.

Distributions (Gaussian, GaussianMixture; types independent of initial states). Newton's
method on x̂ − G_p(x̂) = 0 with the Jacobian assembled from its structure: the affine part
Σ w P_j O_j exactly, plus, per type, a low-rank term (basin statistics differentiated with respect
to the coefficient differences by central finite differences, times the exact derivative of the
coefficients in x̂). Steps are damped by backtracking on |x̂ − G_p(x̂)|_∞. It converges
quadratically up to the accuracy of the basin statistics (exact for half-space types; the
quadrature error of :mod:`equilibrium.nonuniform_quadric` otherwise). Starts, to find several
equilibria: the equilibria of each type's uniform game (``uniform_starts``), and for each split λ
of a simplex lattice the path sustained when every agent of every type splits λ regardless of its
state (the fixed point of the affine map with P_j^θ = λ_j, m_j^θ = λ_j E_θ[x0]); results are
deduplicated (|Δx̂|_∞ ≤ ``dedupe`` · scale).

Empirical (finite population, each agent's type given). G_p is piecewise affine: given the
agents' choices c the mean path is the solution of a linear system, x̂(c). An equilibrium is an
assignment whose path reproduces it.

* If every type is a half-space type (one M per type), the choices of a type depend on x̂ only
  through score offsets that are affine in the per-type counts, and every assignment consistent
  with some path is a threshold assignment. All per-type count vectors are enumerated
  (Π_θ C(N_θ + l − 1, l − 1) candidates, the nonuniform analogue of Theorem 5 (``theorem:fixed1``) and
  of eq:finiteop) and each candidate is verified by exact counting: this finds *every* fixed point.
* Otherwise (quadric basins), the lifted-partition enumeration of
  :mod:`equilibrium.nonuniform_exhaustive`: the candidate assignments are the labelings that
  some path can produce (interval runs for n = 1, cells of a lifted hyperplane arrangement for
  n ≥ 2, l = 2; all lᴺ labelings for l ≥ 3), each screened and verified: also *every* fixed point.
* When the exhaustive search has more than ``max_lattice`` candidates (or ``exhaustive=False``):
  best-response iteration c ← choices(x̂(c)) from the starts above, with cycle detection; it finds
  the fixed points that attract some start, not necessarily all (``complete`` is False).

Completeness. The result's ``complete`` is True exactly when an exhaustive search ran (Empirical
only). Multi-start searches (Newton for distributions, best response for Empirical) report a
:class:`~equilibrium.result.Coverage`: how many starts reached each fixed point and the
Good–Turing estimate f₁/n of the chance that one more start would find a new one (a heuristic;
tests check the default starts against families whose answer is known otherwise).

Every returned equilibrium is re-verified: Empirical fixed points reproduce their own choices
exactly and have residual |G_p(x̂) − x̂|_∞ at rounding level.
"""

from __future__ import annotations

import itertools
from math import comb, prod

import numpy as np

from ._blas import single_threaded_blas
from .fixed_points import NoFixedPointError, simplex_lattice
from .gaussian_polytope import StandardPolytope
from .nonuniform_exhaustive import DegenerateArrangement, consistent_assignments, count_text, plan_search
from .nonuniform_quadric import argmin_cells
from .nonuniform_result import BasinStatistics, NonuniformEquilibrium, PathCoefficients
from .populations import Empirical, Gaussian, GaussianMixture
from .result import Coverage, Equilibria

__all__ = ["make_statistics", "nonuniform_fixed_points"]


# ---------------------------------------------------------------------------------------------
# basin statistics of a population
# ---------------------------------------------------------------------------------------------
class _Stats:
    """Common part: G_p and its Jacobian given per-type cell statistics."""

    def __init__(self, game, weights: np.ndarray, type_means: np.ndarray):
        self.game = game
        self.weights = weights
        self.type_means = type_means
        self.n_evaluations = 0
        self.max_error = 0.0

    # subclass API: cell(th, beta (l, n), delta (l,), second) -> (P, m1, m2 | None, err, method)
    def statistics(self, coef: PathCoefficients, second: bool = False) -> BasinStatistics:
        g = self.game
        P = np.full((g.n_types, g.l), np.nan)
        m1 = np.full((g.n_types, g.l, g.n), np.nan)
        m2 = np.full((g.n_types, g.l, g.n, g.n), np.nan) if second else None
        err = np.zeros(g.n_types)
        methods = []
        for th in range(g.n_types):
            if self.weights[th] == 0 and isinstance(self, _EmpiricalStats):
                methods.append("no agents")
                continue
            p, f, s, e, meth = self.cell(th, coef.beta[th], coef.delta[th], second)
            P[th], m1[th], err[th] = p, f, e
            if second and s is not None:
                m2[th] = s
            methods.append(meth)
        return BasinStatistics(prob=P, first=m1, second=m2, error=err, methods=tuple(methods))

    def G(self, x: np.ndarray):
        """G_p(x̂) flattened, and the intermediate quantities (for the Jacobian)."""
        g = self.game
        coef, Ox = g._coefficients(x)
        st = self.statistics(coef)
        self.n_evaluations += 1
        self.max_error = max(self.max_error, float(np.max(st.error)))
        out = np.zeros((g.steps + 1, g.n))
        for th, d in enumerate(g._data):
            w = self.weights[th]
            if w == 0:
                continue
            out += w * (np.einsum("jtab,jb->ta", d.Phi, st.first[th]) + np.einsum("j,jta->ta", st.prob[th],
                                                                               coef.offsets[th]))
        return out.ravel(), (coef, Ox, st)

    def linear_part(self, P: np.ndarray) -> np.ndarray:
        """((K+1)n, (K+1)n) Σ_θ w_θ Σ_j P_j^θ O_j^θ (zero columns for x̂_K)."""
        g = self.game
        K, n = g.steps, g.n
        L = np.zeros(((K + 1) * n, (K + 1) * n))
        for th, d in enumerate(g._data):
            w = self.weights[th]
            if w == 0:
                continue
            for gi, grp in enumerate(d.groups):
                L[:, : K * n] += w * P[th, d.group_of == gi].sum() * grp.Omap
        return L

    def solve_given(self, P: np.ndarray, m1: np.ndarray) -> np.ndarray:
        """The path sustained by fixed statistics: x̂ = Σ w Σ_j [Φ_j m_j + P_j o_j(x̂)] (affine in x̂)."""
        g = self.game
        a = np.zeros((g.steps + 1, g.n))
        for th, d in enumerate(g._data):
            w = self.weights[th]
            if w == 0:
                continue
            a += w * (np.einsum("jtab,jb->ta", d.Phi, m1[th]) + np.einsum("j,jta->ta", P[th], d.o0))
        L = self.linear_part(P)
        return np.linalg.solve(np.eye(L.shape[0]) - L, a.ravel())

    def jacobian(self, x: np.ndarray, aux, reuse: dict | None = None) -> tuple[np.ndarray, dict]:
        """((K+1)n, (K+1)n) Jacobian of G_p at x̂ (see the module docstring).

        ``reuse``: the per-type statistics derivatives of an earlier call (chord step); the affine
        part and the coefficient derivatives are always exact at x̂. Returns (J, derivatives used).
        """
        g = self.game
        coef, _Ox, st = aux
        K, n, l, Qd = g.steps, g.n, g.l, g.q * g.dt
        J = self.linear_part(st.prob)
        used = {}
        if l == 1:
            return J, used
        for th, d in enumerate(g._data):
            w = self.weights[th]
            if w == 0:
                continue
            if reuse is not None and th in reuse:
                D, use_beta = reuse[th]
            else:
                D, use_beta = self.cell_derivative(th, coef.beta[th], coef.delta[th])
            used[th] = (D, use_beta)
            if D is None:
                continue
            # derivative of the parameters (δ_j − δ_0, [β_j − β_0]) j ≥ 1 in x̂_{0..K−1}
            o_act = coef.offsets[th][:, :K].reshape(l, K * n)
            rows = [Qd * (o_act[0] - o_act[j]) for j in range(1, l)]
            if use_beta:
                B0 = d.groups[d.group_of[0]].Bx
                for j in range(1, l):
                    rows.extend(d.groups[d.group_of[j]].Bx - B0)
            dp = np.asarray(rows)                       # (npar, K n)
            ds = D @ dp                                 # (l + l n, K n)
            dP = ds[:l]
            dm = ds[l:].reshape(l, n, K * n)
            Phi_m = d.Phi.reshape(l, (K + 1) * n, n)
            contrib = np.einsum("jab,jbc->ac", Phi_m, dm) + np.einsum("ja,jc->ac",
                                                                     coef.offsets[th].reshape(l, -1), dP)
            J[:, : K * n] += w * contrib
        return J, used

    def cell_derivative(self, th, beta, delta):
        """Central differences of (P, m1) in the parameters (δ_j, [β_j]) j ≥ 1 (target 0 fixed)."""
        return None, False


class _GaussianStats(_Stats):
    """Gaussian or Gaussian-mixture initial states, independent of the types."""

    def __init__(self, game, population, *, tol: float = 1e-11, qmc_log2: int = 13, reps: int = 8,
                 seed: int = 0, fd_step: float = 1e-5):
        comps = ([(1.0, population)] if isinstance(population, Gaussian)
                 else list(zip(population.weights, population.components, strict=True)))
        self.comps = [(float(w), c.mean, c.factor) for w, c in comps if w > 0]
        self.pop = population
        super().__init__(game, game.weights, np.tile(population.mean, (game.n_types, 1)))
        self.opts = dict(tol=tol, qmc_log2=qmc_log2, reps=reps, seed=seed)
        self.fd_step = fd_step
        self._polys = {}
        self._rot = {}

    def _polytopes(self, th: int):
        if th not in self._polys:
            d = self.game._data[th]
            l = self.game.l
            out = []
            for _w, _mu, F in self.comps:
                cells = []
                for j in range(l):
                    others = np.array([k for k in range(l) if k != j], dtype=int)
                    cells.append((others, StandardPolytope((d.beta00[j] - d.beta00[others]) @ F)))
                out.append(cells)
            self._polys[th] = out
        return self._polys[th]

    def cell(self, th, beta, delta, second=False):
        g = self.game
        d = g._data[th]
        l, n = g.l, g.n
        P = np.zeros(l)
        m1 = np.zeros((l, n))
        m2 = np.zeros((l, n, n)) if second else None
        err = 0.0
        if l == 1:
            for w, mu, F in self.comps:
                P += w
                m1 += w * mu
                if second:
                    m2 += w * (F @ F.T + np.outer(mu, mu))
            return P, m1, m2, 0.0, "one target"
        if d.halfspace and not second:
            for ci, (w, mu, F) in enumerate(self.comps):
                for j, (others, poly) in enumerate(self._polytopes(th)[ci]):
                    b = delta[others] - delta[j] - (beta[j] - beta[others]) @ mu
                    pj = float(poly.prob(b))
                    P[j] += w * pj
                    m1[j] += w * (mu * pj + F @ poly.first_moment(b))
            return P, m1, None, 0.0, "half-space (exact polytope)"
        method = "quadric"
        for ci, (w, mu, F) in enumerate(self.comps):
            G0 = d.Gamma0
            A = np.einsum("ai,jab,bk->jik", F, G0, F)
            lin = np.einsum("jab,b->ja", G0, mu) + beta
            b = lin @ F
            c = 0.5 * np.einsum("a,jab,b->j", mu, G0, mu) + beta @ mu + delta
            key = (th, ci)
            cm = argmin_cells(A, b, c, rotation=self._rot.get(key), **self.opts)
            self._rot.setdefault(key, cm.rotation)
            Fm = cm.first @ F.T                                  # (l, n)
            P += w * cm.prob
            m1 += w * (np.outer(cm.prob, mu) + Fm)
            if second:
                S = np.einsum("ia,jab,kb->jik", F, cm.second, F)
                m2 += w * (cm.prob[:, None, None] * np.outer(mu, mu) + mu[None, :, None] * Fm[:, None, :]
                           + Fm[:, :, None] * mu[None, None, :] + S)
            err += w * cm.error
            method = f"quadric ({cm.method}, {cm.error_kind} {cm.error:.1e})"
        return P, m1, m2, err, method

    def cell_derivative(self, th, beta, delta):
        g = self.game
        d = g._data[th]
        l, n = g.l, g.n
        use_beta = not d.halfspace
        # scale of V_j − V_0 over one standard deviation of x0
        mu, cov = self.pop.mean, self.pop.cov
        sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        F = np.linalg.cholesky(cov + 1e-300 * np.eye(n)) if np.all(np.linalg.eigvalsh(cov) > 0) else None
        dG = d.Gamma0 - d.Gamma0[0]
        grad = np.einsum("jab,b->ja", dG, mu) + beta - beta[0]
        if F is not None:
            sV = np.max(np.linalg.norm(grad @ F, axis=1)) + np.max(np.abs(np.einsum("ai,jab,bk->jik", F, dG, F)))
        else:
            sV = np.max(np.abs(grad) @ sd) + np.max(np.abs(dG)) * (sd @ sd)
        sV = max(float(sV), 1e-12 * (1.0 + float(np.max(np.abs(delta)))))
        h_d = self.fd_step * sV
        h_b = h_d / np.maximum(np.abs(mu) + sd, 1e-8)
        cols = []

        def stats_vec(bb, dd):
            P, m1, _, _, _ = self.cell(th, bb, dd)
            return np.concatenate([P, m1.ravel()])

        for j in range(1, l):
            dp, dm = delta.copy(), delta.copy()
            dp[j] += h_d
            dm[j] -= h_d
            cols.append((stats_vec(beta, dp) - stats_vec(beta, dm)) / (2 * h_d))
        if use_beta:
            for j in range(1, l):
                for i in range(n):
                    bp, bm = beta.copy(), beta.copy()
                    bp[j, i] += h_b[i]
                    bm[j, i] -= h_b[i]
                    cols.append((stats_vec(bp, delta) - stats_vec(bm, delta)) / (2 * h_b[i]))
        self.n_evaluations += 2 * len(cols)
        return np.stack(cols, axis=1), use_beta

    def social_cost(self, coef: PathCoefficients) -> float:
        """Σ_θ w_θ E_θ[min_j V_j^θ(x0)]: ½ tr(Γ_j E[x0x0ᵀ1_D]) + β_j·E[x0 1_D] + δ_j P(D) summed over j
        (for a half-space type Γ_j is shared and E[x0ᵀΓx0] is used instead of second moments)."""
        g = self.game
        mu, cov = self.pop.mean, self.pop.cov
        total = 0.0
        for th, d in enumerate(g._data):
            quadric = not d.halfspace and g.l > 1
            P, m1, m2, _, _ = self.cell(th, coef.beta[th], coef.delta[th], second=quadric)
            lin = np.sum(m1 * coef.beta[th]) + P @ coef.delta[th]
            if quadric:
                quad = 0.5 * np.einsum("jab,jab->", d.Gamma0, m2)
            else:
                G0 = d.Gamma0[0]
                quad = 0.5 * (np.trace(G0 @ cov) + mu @ G0 @ mu)
            total += g.weights[th] * (quad + lin)
        return float(total)


class _EmpiricalStats(_Stats):
    """A finite population with known initial states and types: exact counting."""

    def __init__(self, game, population: Empirical, agent_types: np.ndarray):
        self.X0 = population.X0
        self.agent_types = agent_types
        N = population.size
        self.sel = [np.flatnonzero(agent_types == th) for th in range(game.n_types)]
        counts = np.array([s.size for s in self.sel], dtype=float)
        means = np.array([self.X0[s].mean(axis=0) if s.size else np.zeros(game.n) for s in self.sel])
        super().__init__(game, counts / N, means)
        self.counts = counts

    def choices(self, coef: PathCoefficients) -> np.ndarray:
        return np.argmin(self.game._values(self.X0, self.agent_types, coef), axis=1)

    def cell(self, th, beta, delta, second=False):
        g = self.game
        d = g._data[th]
        X = self.X0[self.sel[th]]
        V = 0.5 * np.einsum("ni,jik,nk->nj", X, d.Gamma0, X) + X @ beta.T + delta
        ch = np.argmin(V, axis=1)
        return (*self._from_choice(X, ch, second), 0.0, "exact counting")

    def _from_choice(self, X, ch, second):
        l = self.game.l
        N = X.shape[0]
        onehot = (ch[:, None] == np.arange(l)).astype(float)
        P = onehot.sum(axis=0) / N
        m1 = onehot.T @ X / N
        m2 = np.einsum("nj,na,nb->jab", onehot, X, X) / N if second else None
        return P, m1, m2

    def stats_from_choices(self, ch: np.ndarray):
        g = self.game
        P = np.zeros((g.n_types, g.l))
        m1 = np.zeros((g.n_types, g.l, g.n))
        for th, s in enumerate(self.sel):
            if s.size:
                P[th], m1[th], _ = self._from_choice(self.X0[s], ch[s], False)
        return P, m1

    def social_cost(self, coef: PathCoefficients) -> float:
        V = self.game._values(self.X0, self.agent_types, coef)
        return float(np.mean(V.min(axis=1)))


def make_statistics(game, population, *, agent_types=None, **options) -> _Stats:
    """The basin-statistics engine of ``population`` for ``game`` (see the module docstring)."""
    if isinstance(population, Empirical):
        if population.n != game.n:
            raise ValueError(f"population has state dimension {population.n}, the game has n = {game.n}")
        a = game.check_agent_types(agent_types, population.size)
        return _EmpiricalStats(game, population, a)
    if isinstance(population, Gaussian | GaussianMixture):
        if population.n != game.n:
            raise ValueError(f"population has state dimension {population.n}, the game has n = {game.n}")
        if agent_types is not None:
            raise ValueError("agent_types is only for Empirical populations: with a Gaussian (or mixture) "
                             "population the types are drawn with the types' weights, independently of the "
                             "initial states")
        return _GaussianStats(game, population, **options)
    raise TypeError(f"population must be Empirical, Gaussian or GaussianMixture, got {type(population).__name__}")


# ---------------------------------------------------------------------------------------------
# the search
# ---------------------------------------------------------------------------------------------
def nonuniform_fixed_points(game, population, *, agent_types=None, tol: float = 1e-9, max_iter: int = 40,
                            lattice: int | None = None, uniform_starts: bool = True, starts=(),
                            dedupe: float = 1e-6, exhaustive: bool | None = None, max_lattice: int = 2_000_000,
                            allow_empty: bool = False, stability: bool = True, **stat_options) -> Equilibria:
    """The fixed points x̂ = G_p(x̂) found (module docstring), sorted by social cost (ascending): all
    of them when the result's ``complete`` is True (exhaustive Empirical search), else those the
    starts reached (``coverage`` says how well).

    Args:
        game: the :class:`~equilibrium.nonuniform.NonuniformGame`.
        population: :class:`Gaussian` / :class:`GaussianMixture` (types drawn with the types'
            weights, independent of the initial states) or :class:`Empirical` with
            ``agent_types`` (N,) (required when the game has several types).
        tol: acceptance threshold on |G_p(x̂) − x̂|_∞ / max(1, |x̂|_∞).
        max_iter: Newton iterations (distributions) or best-response rounds (Empirical) per start.
        lattice: resolution of the simplex lattice of split starts (default 4 for l = 2, 2 else).
        uniform_starts: also start from the equilibria of each type's uniform game (M = the mean
            of the type's M_j; for Empirical populations with the Gaussian fitted to X0).
        starts: extra start paths, each (K+1, n).
        dedupe: two fixed points are the same if their paths differ by ≤ dedupe · scale.
        exhaustive: Empirical only: True: the exhaustive search (count enumeration for half-space
            types, lifted-partition enumeration otherwise; ValueError beyond ``max_lattice``
            candidates); False: multi-start best response; None: exhaustive whenever it has at
            most ``max_lattice`` candidates.
        max_lattice: the largest number of candidates of an exhaustive search run by default.
        allow_empty: return an empty list instead of raising :class:`NoFixedPointError`.
        stability: compute the spectral radius of the Jacobian (distributions).
        stat_options: quadric method options (tol, qmc_log2, reps, seed, fd_step).

    Returns:
        :class:`~equilibrium.result.Equilibria` of :class:`NonuniformEquilibrium`, with
        ``complete`` (True: exhaustive), ``coverage`` (multi-start searches, else None),
        ``method`` and a ``message`` that says which search ran and why.
    """
    with single_threaded_blas():
        return _fixed_points(game, population, agent_types, tol, max_iter, lattice, uniform_starts, starts, dedupe,
                             exhaustive, max_lattice, allow_empty, stability, stat_options)


def _fixed_points(game, population, agent_types, tol, max_iter, lattice, uniform_starts, starts, dedupe,
                  exhaustive, max_lattice, allow_empty, stability, stat_options) -> Equilibria:
    st = make_statistics(game, population, agent_types=agent_types, **stat_options)
    l = game.l
    start_paths = []
    found: list[tuple[np.ndarray, float, int, str]] = []
    reached_known: list[np.ndarray] = []   # Newton starts stopped next to a fixed point already found
    notes: list[str] = []
    best = (np.inf, "")
    complete = False
    why = ""
    if isinstance(st, _EmpiricalStats):
        all_half = all(d.halfspace for d in game._data)
        if all_half:
            size = prod(comb(int(c) + l - 1, l - 1) for c in st.counts)
            use_exh = size <= max_lattice if exhaustive is None else bool(exhaustive)
            if use_exh and size > max_lattice:
                raise ValueError(f"the exhaustive search has {size} count vectors, more than max_lattice = "
                                 f"{max_lattice}")
            if use_exh:
                method = f"exhaustive count enumeration ({size} candidates)"
                for x, res in _empirical_exhaustive(game, st):
                    found.append((x, res, 0, "enumeration"))
            else:
                why = ("exhaustive=False" if exhaustive is not None else
                       f"the count enumeration has {size} candidates > max_lattice = {max_lattice}")
        else:
            plan = plan_search(game, st)
            use_exh = plan.candidates <= max_lattice if exhaustive is None else bool(exhaustive)
            if use_exh and plan.candidates > max_lattice:
                raise ValueError(f"the exhaustive quadric search has {count_text(plan.candidates)} candidate "
                                 f"assignments, more than max_lattice = {max_lattice} ({plan.description})")
            if use_exh:
                method = plan.description
                try:
                    hits, screened = consistent_assignments(game, st, plan)
                except DegenerateArrangement as err:
                    if exhaustive:
                        raise
                    use_exh, why = False, str(err)
                else:
                    notes.append(f"{screened} candidate(s) passed the screen")
                    for x, res, _ch in hits:
                        found.append((x, res, 0, "enumeration"))
            else:
                why = ("exhaustive=False" if exhaustive is not None else
                       f"the exhaustive quadric search has {count_text(plan.candidates)} candidate assignments "
                       f"> max_lattice = {max_lattice}")
        complete = use_exh
        if not use_exh:
            method = "best-response iteration on assignments (multi-start)"
            start_paths = _starts(game, st, population, lattice, uniform_starts, starts)
            for name, x0 in start_paths:
                x, res, it, note = _best_response(game, st, x0, max_iter)
                if x is not None:
                    found.append((x, res, it, name))
                else:
                    notes.append(f"{name}: {note}")
    else:
        if exhaustive:
            raise ValueError("exhaustive=True is for Empirical populations: there is no certified search for "
                             "Gaussian / mixture populations (multi-start Newton with a coverage report)")
        method = "Newton (structured Jacobian), multi-start"
        why = "no certified search for Gaussian / mixture populations"
        start_paths = _starts(game, st, population, lattice, uniform_starts, starts)
        for name, x0 in start_paths:
            x, res, it, status = _newton(st, x0, tol, max_iter, [f[0] for f in found])
            scale = max(1.0, float(np.max(np.abs(x))))
            if status == "converged":
                found.append((x, res, it, name))
            elif status == "duplicate":
                reached_known.append(x)
            elif res / scale < best[0]:
                best = (res / scale, f"{name} ({it} iterations: {status})")
    eqs = []
    paths = []
    hits = []
    for x, _res, it, name in found:
        scale = max(1.0, float(np.max(np.abs(x))))
        near = [k for k, p in enumerate(paths) if np.max(np.abs(x - p)) <= dedupe * scale]
        if near:
            hits[near[0]] += 1
            continue
        paths.append(x)
        hits.append(1)
        eqs.append(_build(game, st, population, x, method, it, name, stability))
    for x in reached_known:     # _newton's "duplicate": within 1e-4 · scale of a found fixed point
        if paths:
            hits[int(np.argmin([np.max(np.abs(x - p)) for p in paths]))] += 1
    order = sorted(range(len(eqs)), key=lambda k: eqs[k].social_cost)
    eqs = [eqs[k] for k in order]
    coverage = None if complete else Coverage.from_hits(len(start_paths), [hits[k] for k in order])
    origin = f" from {len(start_paths)} start(s)" if start_paths else ""
    if complete:
        status = "complete: every fixed point of G_p (exhaustive search"
        status += f"; {notes[0]})" if notes else ")"
    else:
        status = (f"not certified complete ({why}): {coverage}")
    msg = (f"{len(eqs)} fixed point(s) of G_p found by {method}{origin} "
           f"({st.n_evaluations} G_p / statistics evaluations); {status}")
    if not eqs:
        if isinstance(st, _EmpiricalStats):
            detail = "; ".join(notes[:6]) if notes else "no consistent count vector"
            msg = (f"no fixed point of G_p found by {method}: {detail}. "
                   + ("The search is exhaustive: this finite population has no equilibrium. " if complete else
                      f"The search is not exhaustive ({why}). ")
                   + "A finite population may have no equilibrium (Theorem 5 (theorem:fixed1) (iii) in the uniform "
                     "case)")
        else:
            msg = (f"no fixed point of G_p found by {method} from {len(start_paths)} start(s): best relative residual "
                   f"{best[0]:.3g} from start {best[1]}, above tol = {tol:g}. Try more starts (lattice=, starts=) "
                   "or a looser tol if the quadric quadrature error is the limit")
        if not allow_empty:
            raise NoFixedPointError(msg)
    return Equilibria(eqs, method=method, message=msg, n_evaluations=st.n_evaluations, complete=complete,
                      coverage=coverage)


def _starts(game, st: _Stats, population, lattice, uniform_starts, extra):
    K, n, l = game.steps, game.n, game.l
    out = []
    for i, p in enumerate(extra):
        p = np.asarray(p, dtype=float)
        if p.shape != (K + 1, n):
            raise ValueError(f"starts[{i}] must have shape ({K + 1}, {n}), got {p.shape}")
        out.append((f"given start {i}", p.ravel()))
    if uniform_starts:
        pop = population
        if isinstance(population, Empirical):
            X = population.X0
            cov = np.cov(X.T).reshape(n, n) if X.shape[0] > 1 else np.zeros((n, n))
            pop = Gaussian(X.mean(axis=0), cov + 1e-9 * max(1.0, float(np.trace(cov))) * np.eye(n))
        for th in range(game.n_types):
            if st.weights[th] == 0:
                continue
            try:
                ug = game.type_game(th, M=float(np.mean(game.M[th])))
                for e in ug.fixed_points(pop, allow_empty=True):
                    out.append((f"uniform game of type {th}, split {np.round(e.split, 4)}", e.mean_path.ravel()))
            except (ValueError, RuntimeError, np.linalg.LinAlgError):
                pass
    res = lattice if lattice is not None else (4 if l == 2 else 2)
    for lam in simplex_lattice(l, max(1, int(res))) if l > 1 else np.ones((1, 1)):
        P = np.tile(lam, (game.n_types, 1))
        m1 = P[:, :, None] * st.type_means[:, None, :]
        out.append((f"split {np.round(lam, 4)} for every type", st.solve_given(P, m1)))
    uniq = []
    for name, x in out:
        scale = max(1.0, float(np.max(np.abs(x))))
        if not any(np.max(np.abs(x - y)) <= 1e-9 * scale for _, y in uniq):
            uniq.append((name, x))
    return uniq


def _newton(st: _Stats, x0: np.ndarray, tol: float, max_iter: int, known=()):
    """Damped Newton on x − G_p(x) = 0; returns (x, residual, iterations, status).

    status: "converged", "duplicate" (the iterate came within 1e-4 · scale of a fixed point in
    ``known``), or a failure reason. The statistics derivative is recomputed only when the
    previous step reduced the residual by less than a factor 20 (otherwise a chord step reuses it).
    """
    x = x0.copy()
    Gx, aux = st.G(x)
    r = Gx - x
    res = float(np.max(np.abs(r)))
    reuse = None
    it = 0
    status = f"no convergence in {max_iter} iterations"
    while it < max_iter:
        scale = max(1.0, float(np.max(np.abs(x))))
        if res <= 1e-3 * tol * scale:
            break
        if any(np.max(np.abs(x - y)) <= 1e-4 * scale for y in known):
            return x, res, it, "duplicate"
        it += 1
        J, used = st.jacobian(x, aux, reuse)
        try:
            dx = np.linalg.solve(np.eye(J.shape[0]) - J, r)
        except np.linalg.LinAlgError:
            status = "singular Newton system"
            break
        if not np.all(np.isfinite(dx)):
            status = "non-finite Newton step"
            break
        t = 1.0
        improved = False
        while t >= 1.0 / 256:
            xn = x + t * dx
            Gn, auxn = st.G(xn)
            rn = Gn - xn
            resn = float(np.max(np.abs(rn)))
            if resn < (1.0 - 1e-4 * t) * res or (resn <= tol * scale and resn < res):
                improved = True
                break
            t *= 0.5
        if not improved:
            if reuse is not None:      # retry once with a fresh statistics derivative
                reuse = None
                continue
            status = f"line search failed at residual {res:.3g}"
            break
        reuse = used if (t == 1.0 and resn < 0.05 * res) else None
        x, Gx, aux, r, res = xn, Gn, auxn, rn, resn
    scale = max(1.0, float(np.max(np.abs(x))))
    ok = res <= tol * scale
    return x, res, it, "converged" if ok else status


def _best_response(game, st: _EmpiricalStats, x0: np.ndarray, max_iter: int):
    """Iterate assignments c ← choices(x̂(c)); returns (x, residual, rounds, note)."""
    coef, _ = game._coefficients(x0)
    ch = st.choices(coef)
    seen = {ch.tobytes(): 0}
    for it in range(1, max_iter + 1):
        P, m1 = st.stats_from_choices(ch)
        x = st.solve_given(P, m1)
        coef, _ = game._coefficients(x)
        ch_new = st.choices(coef)
        if np.array_equal(ch_new, ch):
            Gx, _ = st.G(x)
            return x, float(np.max(np.abs(Gx - x))), it, ""
        key = ch_new.tobytes()
        if key in seen:
            return None, np.inf, it, f"cycle of length {it - seen[key]} after {it} rounds"
        seen[key] = it
        ch = ch_new
    return None, np.inf, max_iter, f"no convergence in {max_iter} rounds"


def _compositions(N: int, l: int) -> np.ndarray:
    """All (C(N+l−1, l−1), l) non-negative integer vectors summing to N."""
    bars = np.array(list(itertools.combinations(range(N + l - 1), l - 1)), dtype=np.int64).reshape(-1, l - 1)
    edges = np.concatenate([np.full((bars.shape[0], 1), -1), bars, np.full((bars.shape[0], 1), N + l - 1)], axis=1)
    return np.diff(edges, axis=1) - 1


def _empirical_exhaustive(game, st: _EmpiricalStats):
    """All fixed points when every type has half-space basins (module docstring)."""
    K, n, l, Qd = game.steps, game.n, game.l, game.q * game.dt
    Tn = game.n_types
    if l == 1:
        P = np.ones((Tn, 1))
        x = st.solve_given(P, P[:, :, None] * st.type_means[:, None, :])
        Gx, _ = st.G(x)
        return [(x, float(np.max(np.abs(Gx - x))))]
    data = game._data
    live = [th for th in range(Tn) if st.counts[th] > 0]
    L = st.linear_part(np.tile(np.full(l, 1.0 / l), (Tn, 1)))   # Σ_j P_j = 1: independent of P
    Minv = np.linalg.inv(np.eye(L.shape[0]) - L)
    base = sum(st.weights[th] * np.einsum("tab,b->ta", data[th].Phi[0], st.type_means[th]) for th in live)
    xbase = Minv @ np.asarray(base).ravel()
    # Y[(θ, j)] = Minv w_θ o0_j^θ
    Y = np.zeros((Tn, l, (K + 1) * n))
    for th in live:
        Y[th] = st.weights[th] * (data[th].o0.reshape(l, -1) @ Minv.T)
    # offsets c_j^θ(P) = δ00_j − Qd x_act · o0_{j,act}
    c0 = np.zeros((Tn, l))
    C = np.zeros((Tn, l, Tn, l))
    for th in live:
        oa = data[th].o0[:, :K].reshape(l, K * n)
        c0[th] = data[th].delta00 - Qd * oa @ xbase[: K * n]
        C[th] = -Qd * np.einsum("ja,tka->jtk", oa, Y[:, :, : K * n])
    Z = [st.X0[st.sel[th]] @ data[th].beta00.T for th in range(Tn)]
    comps = [_compositions(int(st.counts[th]), l) for th in live]
    sizes = [c.shape[0] for c in comps]
    total = prod(sizes)
    chunk = max(1, int(4_000_000 // max(1, int(st.counts.sum()) * l)))
    found = []
    for start in range(0, total, chunk):
        flat = np.arange(start, min(total, start + chunk))
        idx = np.unravel_index(flat, sizes)
        P = np.zeros((flat.size, Tn, l))
        for k, th in enumerate(live):
            P[:, th] = comps[k][idx[k]] / st.counts[th]
        cc = c0[None] + np.einsum("jtk,btk->bj", C.reshape(Tn * l, Tn, l), P).reshape(-1, Tn, l)
        ok = np.ones(flat.size, dtype=bool)
        for k, th in enumerate(live):
            ch = np.argmin(Z[th][None, :, :] + cc[:, th, None, :], axis=-1)      # (B, N_θ)
            cnt = np.stack([(ch == j).sum(axis=1) for j in range(l)], axis=1)
            ok &= np.all(cnt == comps[k][idx[k]], axis=1)
        for b in np.flatnonzero(ok):
            Pb = P[b]
            m1 = np.zeros((Tn, l, n))
            x = xbase + np.einsum("tj,tja->a", Pb, Y)
            # verify with the general machinery (exact counting on the full cost-to-go)
            coef, _ = game._coefficients(x)
            chv = st.choices(coef)
            Pv, m1 = st.stats_from_choices(chv)
            if not np.allclose(Pv[live], Pb[live], atol=0.0, rtol=0.0):
                continue
            x = st.solve_given(Pv, m1)
            Gx, _ = st.G(x)
            found.append((x, float(np.max(np.abs(Gx - x)))))
    return found


def _build(game, st: _Stats, population, x: np.ndarray, method: str, iterations: int, start: str,
           stability: bool) -> NonuniformEquilibrium:
    K, n, l = game.steps, game.n, game.l
    Gx, aux = st.G(x)
    coef, _Ox, stt = aux
    residual = float(np.max(np.abs(Gx - x)))
    path = x.reshape(K + 1, n).copy()
    path.setflags(write=False)
    if isinstance(st, _EmpiricalStats):
        ch = st.choices(coef)
        counts_by_type = np.zeros((game.n_types, l), dtype=np.int64)
        for th, s in enumerate(st.sel):
            counts_by_type[th] = np.bincount(ch[s], minlength=l)
        counts = counts_by_type.sum(axis=0)
        split = counts / population.size
        with np.errstate(invalid="ignore", divide="ignore"):
            sbt = counts_by_type / st.counts[:, None]
        sbt[st.counts == 0] = np.nan
        stab = None
        agent_types = st.agent_types
        xbar0 = population.mean
    else:
        sbt = stt.prob.copy()
        split = st.weights @ sbt
        counts = counts_by_type = None
        agent_types = None
        xbar0 = population.mean
        stab = None
        if stability:
            J, _ = st.jacobian(x, aux)
            stab = float(np.max(np.abs(np.linalg.eigvals(J))))
    for a in (split, sbt):
        a.setflags(write=False)
    info = {"start": start, "statistics_error": float(np.max(stt.error)), "statistics": stt.methods}
    return NonuniformEquilibrium(
        game=game, population=population, split=split, mean_path=path, xbar0=xbar0, residual=residual,
        social_cost=st.social_cost(coef), counts=counts, stability=stab, method=method, info=info,
        split_by_type=sbt, counts_by_type=counts_by_type, agent_types=agent_types,
        weights=st.weights.copy(), iterations=iterations)
